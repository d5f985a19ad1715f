"""The headless command never loses a file, never hangs, never crashes (issue 18, the command's part).

Every case runs `python -m gistyle_addon.render` (or `export.to_file`) in a subprocess with a
timeout, so a hang fails the test instead of hanging the suite, and asserts:
  - the exit status (2 refused argument or file, 1 render or write failure, 130/143 signal),
  - exactly one `gistyle: error:` line, the last of stderr, naming the problem, no traceback,
  - the input's bytes unchanged, no temporary (`.NAME.*.part.EXT`) or partial file left, and
    an old output file left as it was whenever the command fails.
Renders are 16×16 at 1 sample of sample_blends/fig02.blend (a few seconds each).
"""
from __future__ import annotations

import glob
import hashlib
import os
import queue
import resource
import shutil
import signal
import subprocess
import sys
import threading
import time

import pytest

from native.image_io import check_image  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIG02 = os.path.join(ROOT, "sample_blends", "fig02.blend")
RENDER = [sys.executable, "-m", "gistyle_addon.render"]
TO_FILE = [sys.executable, "-m", "gistyle_addon.export.to_file"]
TINY = ["--width", "16", "--height", "16", "--samples", "1"]

# Made in a subprocess with bpy: fig02 with a Python-evaluated driver (the expression the issue
# names) and fig02 without a camera (a render that fails).
MAKE_BLENDS = r"""
import os, sys, bpy
src, driver_out, nocam_out = sys.argv[1:4]
bpy.ops.wm.open_mainfile(filepath=src)
ob = next(o for o in bpy.context.scene.objects if o.type == "MESH")
fc = ob.driver_add("location", 0)
fc.driver.type = "SCRIPTED"
fc.driver.expression = "[0.0][0]"
bpy.ops.wm.save_as_mainfile(filepath=driver_out, copy=True)
bpy.ops.wm.open_mainfile(filepath=src)
for o in [o for o in bpy.data.objects if o.type == "CAMERA"]:
    bpy.data.objects.remove(o)
bpy.context.scene.camera = None
bpy.ops.wm.save_as_mainfile(filepath=nocam_out, copy=True)
sys.stdout.flush()
os._exit(0)
"""


def _env():
    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


def run(cmd, *args, timeout=180, cwd=ROOT, **kw):
    env = _env()
    if cwd != ROOT:  # the command run from another folder still finds the repository
        env["PYTHONPATH"] = ROOT
    return subprocess.run(cmd + [str(a) for a in args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=env, **kw)


def render(*args, **kw):
    return run(RENDER, *args, **kw)


def digest(path) -> str:
    with open(path, "rb") as f:
        return hashlib.sha256(f.read()).hexdigest()


def assert_refused(proc, code: int, *words):
    """Exit `code`, one `gistyle: error:` line (the last of stderr) containing every word."""
    out = proc.stdout + proc.stderr
    assert proc.returncode == code, (proc.returncode, out[-3000:])
    assert "Traceback" not in out, out[-3000:]
    errors = [ln for ln in proc.stderr.splitlines() if ln.startswith("gistyle: error:")]
    assert len(errors) == 1, proc.stderr
    assert proc.stderr.strip().splitlines()[-1] == errors[0]
    for w in words:
        assert w.lower() in errors[0].lower(), (w, errors[0])
    return errors[0]


def leftovers(*folders):
    """Temporary files of the command left in `folders`."""
    return [p for d in folders for p in glob.glob(os.path.join(glob.escape(str(d)), ".*.part.*"))]


@pytest.fixture(scope="module")
def blends(tmp_path_factory):
    d = tmp_path_factory.mktemp("inputs")
    driver, nocam = d / "driver.blend", d / "nocam.blend"
    proc = run([sys.executable, "-c", MAKE_BLENDS], FIG02, driver, nocam, timeout=180)
    assert proc.returncode == 0 and driver.exists() and nocam.exists(), proc.stderr[-2000:]
    return {"driver": driver, "nocam": nocam}


@pytest.fixture
def victim(tmp_path):
    """A copy of fig02.blend named like an image (Blender opens a .blend whatever its name)."""
    v = tmp_path / "scene.exr"
    shutil.copyfile(FIG02, v)
    return v


# ---- 1. the input is never an output ------------------------------------------------------------
@pytest.mark.parametrize("shape", ["itself", "hard link", "symlink", "other spelling", "//", "--also"])
def test_the_input_is_never_overwritten(victim, tmp_path, shape):
    before = digest(victim)
    sub = tmp_path / "sub"
    sub.mkdir()
    if shape == "itself":
        args = ["-o", victim]
    elif shape == "hard link":
        os.link(victim, tmp_path / "link.exr")
        args = ["-o", tmp_path / "link.exr"]
    elif shape == "symlink":
        os.symlink(victim, tmp_path / "sym.exr")
        args = ["-o", tmp_path / "sym.exr"]
    elif shape == "other spelling":
        args = ["-o", f"{tmp_path}/./sub/../scene.exr"]
    elif shape == "//":
        args = ["-o", "//scene.exr"]
    else:
        args = ["-o", tmp_path / "fine.exr", "--also", victim]
    proc = render(victim, *args, *TINY, timeout=60)
    assert_refused(proc, 2, "input file")
    assert digest(victim) == before
    assert not (tmp_path / "fine.exr").exists()
    assert os.path.islink(tmp_path / "sym.exr") or shape != "symlink"
    assert leftovers(tmp_path, sub) == []


def test_blend1_backup_is_never_an_output(victim, tmp_path):
    backup = tmp_path / "scene.exr1"   # Blender's backup name of scene.exr
    shutil.copyfile(FIG02, backup)
    os.link(backup, tmp_path / "b.png")
    proc = render(victim, "-o", tmp_path / "b.png", *TINY, timeout=60)
    assert_refused(proc, 2, "backup")
    assert digest(backup) == digest(FIG02)


# ---- output paths of every shape ----------------------------------------------------------------
def test_output_path_shapes_refused_before_rendering(victim, tmp_path):
    before = digest(victim)
    afile = tmp_path / "afile"
    afile.write_text("keep")
    (tmp_path / "adir.exr").mkdir()
    os.symlink("/dev/null", tmp_path / "null.exr")
    cases = [
        (["-o", afile / "x.exr"], "is a file"),                         # parent is a file
        (["-o", afile / "deeper" / "x.exr"], "is a file"),              # an ancestor is a file
        (["-o", tmp_path / "adir.exr"], "folder"),                      # output is a folder
        (["-o", tmp_path / "null.exr"], "not a regular file"),          # a device behind a link
        (["-o", tmp_path / "a.exr", "--also", tmp_path / "a.exr"], "named twice"),
        (["-o", tmp_path / "a.exr", "--also", f"{tmp_path}/sub/../a.exr"], "named twice"),
        (["-o", tmp_path / "a.bmpx"], "extension"),
    ]
    for args, word in cases:
        proc = render(victim, *args, *TINY, timeout=60)
        assert_refused(proc, 2, word)
    assert afile.read_text() == "keep" and (tmp_path / "adir.exr").is_dir()
    assert os.path.exists("/dev/null") and not os.path.isfile("/dev/null")
    assert digest(victim) == before
    assert not (tmp_path / "a.exr").exists() and leftovers(tmp_path) == []


def _without_root_override(cmd):
    """`cmd` run so that permission bits apply: root normally ignores them (CAP_DAC_OVERRIDE)."""
    if os.geteuid() != 0:
        return cmd
    if shutil.which("setpriv") is None:
        pytest.skip("running as root without setpriv: permission bits cannot be tested")
    return ["setpriv", "--bounding-set=-dac_override,-dac_read_search,-fowner"] + cmd


def test_read_only_folder(tmp_path):
    blend = tmp_path / "in.blend"
    shutil.copyfile(FIG02, blend)
    ro = tmp_path / "ro"
    ro.mkdir()
    old = ro / "x.exr"
    old.write_text("old")
    os.chmod(ro, 0o555)
    try:
        for args in (["-o", old], ["-o", tmp_path / "ok.exr", "--also", ro / "y.png"],
                     ["-o", ro / "new" / "x.exr"]):
            proc = run(_without_root_override(RENDER), blend, *args, *TINY, timeout=60)
            assert_refused(proc, 2, "cannot", "permission denied")
        assert old.read_text() == "old"
        assert sorted(os.listdir(ro)) == ["x.exr"] and not (tmp_path / "ok.exr").exists()
        assert digest(blend) == digest(FIG02) and leftovers(tmp_path) == []
    finally:
        os.chmod(ro, 0o755)


def test_read_only_filesystem(tmp_path):
    """EROFS: a read-only tmpfs mounted in a private mount namespace (needs unshare + mount rights)."""
    ro = tmp_path / "rofs"
    ro.mkdir()
    probe = subprocess.run(["unshare", "--mount", "sh", "-c", 'mount -t tmpfs -o ro tmpfs "$0"', str(ro)],
                           capture_output=True, timeout=30) if shutil.which("unshare") else None
    if probe is None or probe.returncode != 0:
        pytest.skip("cannot mount a read-only filesystem here")
    cmd = ["unshare", "--mount", "sh", "-c", 'mount -t tmpfs -o ro tmpfs "$0" && exec "$@"', str(ro)] + RENDER
    proc = run(cmd, FIG02, "-o", ro / "x.exr", *TINY, timeout=60)
    assert_refused(proc, 2, "cannot", "read-only file system")
    proc = run(cmd, FIG02, "-o", ro / "sub" / "x.exr", *TINY, timeout=60)
    assert_refused(proc, 2, "cannot create the folder", "read-only file system")


# ---- bad inputs ---------------------------------------------------------------------------------
def test_corrupt_truncated_and_missing_inputs(tmp_path):
    with open(FIG02, "rb") as f:
        data = f.read()
    inputs = {
        "truncated.blend": (data[: len(data) // 3], "cannot open"),
        "garbage.blend": (os.urandom(4096), "cannot open"),
        "empty.blend": (b"", "cannot open"),
        "header_only.blend": (data[:12], "cannot open"),
    }
    out = tmp_path / "out" / "x.exr"
    for name, (content, word) in inputs.items():
        p = tmp_path / name
        p.write_bytes(content)
        proc = render(p, "-o", out, *TINY, timeout=60)
        assert_refused(proc, 2, word, name)
        assert p.read_bytes() == content
    assert_refused(render(tmp_path / "nothing.blend", "-o", out, timeout=60), 2, "no such file")
    assert_refused(render(tmp_path, "-o", out, timeout=60), 2, "folder")
    # The output's folder was made for the render and removed again, empty, when it failed.
    assert not (tmp_path / "out").exists() and leftovers(tmp_path) == []


# ---- 10. values Blender would change are refused, with their name ----------------------------------
def test_out_of_range_and_non_finite_arguments(victim, tmp_path):
    out = tmp_path / "x.exr"
    cases = [
        (["--width", "100000"], "--width", "65536"),
        (["--height", "3"], "--height", "[4, 65536]"),
        (["--percentage", "100000"], "--percentage", "32767"),
        (["--percentage", "0"], "--percentage", "[1, 32767]"),
        (["--frame", "2000000"], "--frame", "1048574"),
        (["--filter-width", "nan"], "--filter-width", "finite"),
        (["--ftv-alpha", "inf"], "--ftv-alpha", "finite"),
        (["--ftv-radius=-inf"], "--ftv-radius", "finite"),
        (["--samples", "0"], "--samples", "outside"),
        (["--samples", "many"], "--samples", "invalid int"),
        (["--method", "NOPE"], "--method", "invalid choice"),
        (["--scene", "Nope"], "no scene", "Nope"),
        ([], "required", "-o"),
    ]
    for extra, *words in cases:
        args = [victim] + (["-o", out] if words[0] != "required" else []) + extra
        proc = render(*args, timeout=90)
        assert_refused(proc, 2, *words)
    assert not out.exists() and leftovers(tmp_path) == []


# ---- a real render: paths, //, folders, links, modes, reported size --------------------------------
@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """One render writing through every path shape that must work."""
    d = tmp_path_factory.mktemp("render")
    blend = d / "proj" / "shot.blend"
    blend.parent.mkdir()
    shutil.copyfile(FIG02, blend)
    keep = d / "keep.png"
    keep.write_bytes(b"old")
    os.chmod(keep, 0o640)
    os.symlink(keep, d / "link.png")
    folder = f"renders-{os.getpid()}-{time.time_ns()}"   # a name nothing else uses, at / too
    old_umask = os.umask(0o022)
    try:
        proc = render(blend, "-o", f"//{folder}/new/x.exr", "--also", d / "link.png",
                      "--also", d / ("n" * 240 + ".tif"), *TINY,
                      cwd=tmp_path_factory.mktemp("cwd"))
    finally:
        os.umask(old_umask)
    return {"dir": d, "blend": blend, "keep": keep, "proc": proc, "folder": folder,
            "exr": blend.parent / folder / "new" / "x.exr"}


def test_render_writes_relative_to_the_blend_folder(rendered):
    proc = rendered["proc"]
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Traceback" not in proc.stdout + proc.stderr
    exr = rendered["exr"]
    assert check_image(exr)[:2] == (16, 16)          # `//` is the .blend's folder; folders made
    assert "at 16x16" in proc.stdout and f"wrote {exr} (16x16" in proc.stdout
    assert os.stat(exr).st_mode & 0o777 == 0o644      # a new file gets the umask's mode
    assert digest(rendered["blend"]) == digest(FIG02)
    assert leftovers(exr.parent, rendered["dir"]) == []


def test_render_follows_a_symlinked_output_and_keeps_its_mode(rendered):
    assert rendered["proc"].returncode == 0, rendered["proc"].stderr[-3000:]
    d, keep = rendered["dir"], rendered["keep"]
    assert os.path.islink(d / "link.png") and os.readlink(d / "link.png") == str(keep)
    assert check_image(keep)[:2] == (16, 16)          # the file the link names was replaced
    assert os.stat(keep).st_mode & 0o777 == 0o640     # with the mode it had


def test_long_output_name(rendered):
    """A name near the 255-byte limit: its temporary file's name must still fit."""
    assert rendered["proc"].returncode == 0, rendered["proc"].stderr[-3000:]
    assert check_image(rendered["dir"] / ("n" * 240 + ".tif"))[:2] == (16, 16)


def test_double_slash_never_touches_the_filesystem_root(rendered, tmp_path):
    # Before: os.path.abspath('//x.exr') is '//x.exr', which POSIX reads as '/x.exr' (removed).
    assert rendered["proc"].returncode == 0
    assert not os.path.exists("/" + rendered["folder"])


# ---- 3. a Python driver: the command still exits; the reported size is the final one ---------------
def test_python_driver_blend_exits(blends, tmp_path):
    before = digest(blends["driver"])
    out = tmp_path / "d.exr"
    t0 = time.monotonic()
    proc = render(blends["driver"], "-o", out, "--width", 32, "--height", 16, "--percentage", 50,
                  "--samples", 1, timeout=150)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert check_image(out)[:2] == (16, 8)
    assert "at 16x8" in proc.stdout and "(16x8," in proc.stdout
    assert digest(blends["driver"]) == before and leftovers(tmp_path) == []
    assert time.monotonic() - t0 < 150


# ---- a failed render keeps the old file -----------------------------------------------------------
def test_render_error_keeps_the_old_output(blends, tmp_path):
    old = tmp_path / "x.exr"
    old.write_bytes(b"old render")
    proc = render(blends["nocam"], "-o", old, "--also", tmp_path / "new" / "x.png", *TINY)
    assert_refused(proc, 1, "camera")
    assert old.read_bytes() == b"old render"           # before: removed before rendering
    assert not (tmp_path / "new").exists() and leftovers(tmp_path) == []


# ---- 4. a full disk (RLIMIT_FSIZE: write() fails with EFBIG, as on ENOSPC) ----------------------------
def _file_size_limit(limit):
    def pre():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # else the kernel kills the writer
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return pre


def test_full_disk_main_output(rendered, tmp_path):
    limit = os.path.getsize(rendered["exr"]) // 2
    old = tmp_path / "x.exr"
    old.write_bytes(b"old")
    proc = render(FIG02, "-o", old, *TINY, preexec_fn=_file_size_limit(limit))
    assert_refused(proc, 1, "incomplete", str(old), "not changed")
    assert old.read_bytes() == b"old" and leftovers(tmp_path) == []
    assert "wrote" not in proc.stdout


def test_full_disk_also_output(rendered, tmp_path):
    """The PNG fits under the limit, the EXR does not: neither is written (all or nothing)."""
    png, exr = os.path.getsize(rendered["keep"]), os.path.getsize(rendered["exr"])
    assert png < exr, f"the test needs the PNG smaller than the EXR ({png} vs {exr} bytes)"
    limit = (png + exr) // 2
    proc = render(FIG02, "-o", tmp_path / "a.png", "--also", tmp_path / "b.exr", *TINY,
                  preexec_fn=_file_size_limit(limit))
    assert_refused(proc, 1, "incomplete", "b.exr")
    assert not (tmp_path / "a.png").exists() and not (tmp_path / "b.exr").exists()
    assert leftovers(tmp_path) == []


# ---- Ctrl-C and SIGTERM during a render --------------------------------------------------------------
@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)])
def test_signal_during_render(tmp_path, sig, code):
    old = tmp_path / "x.exr"
    old.write_bytes(b"old")
    p = subprocess.Popen(RENDER + [FIG02, "-o", str(old), "--also", str(tmp_path / "new" / "y.png"),
                                   "--width", "64", "--height", "64", "--samples", "1000000"],
                         cwd=ROOT, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(ln) for ln in p.stdout], daemon=True).start()
    seen, deadline = [], time.monotonic() + 150
    try:
        while time.monotonic() < deadline:
            try:
                seen.append(lines.get(timeout=1))
            except queue.Empty:
                continue
            if "path tracing" in seen[-1]:   # the render is running its passes
                break
        else:
            pytest.fail("the render never started: " + "".join(seen[-20:]))
        p.send_signal(sig)
        t0 = time.monotonic()
        p.wait(timeout=30)
        stopped_in = time.monotonic() - t0
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    stderr = p.stderr.read()

    class Proc:  # the shape assert_refused reads
        returncode, stdout = p.returncode, "".join(seen)
    Proc.stderr = stderr
    assert_refused(Proc, code, "interrupted")
    assert stopped_in < 5, stopped_in
    assert old.read_bytes() == b"old"
    assert not (tmp_path / "new").exists() and leftovers(tmp_path) == []


# ---- export.to_file: same files, same errors ---------------------------------------------------------
def test_to_file_never_overwrites_its_input_and_writes_exactly_the_name(victim, blends, tmp_path):
    before = digest(victim)
    assert_refused(run(TO_FILE, victim, victim, timeout=60), 2, "input file")
    assert_refused(run(TO_FILE, victim, tmp_path / "s.npz", "--width", 2, timeout=60), 2, "--width", "[4, 65536]")
    assert digest(victim) == before
    # A Python driver: the export finishes and exits; `//` is the .blend's folder; the name is
    # used as given (np.savez alone would append .npz).
    proc = run(TO_FILE, blends["driver"], "//scene.data", "--width", 16, "--height", 16, timeout=150)
    assert proc.returncode == 0, proc.stderr[-3000:]
    out = blends["driver"].parent / "scene.data"
    from native import Scene
    s = Scene.load(str(out))
    assert (s.width, s.height) == (16, 16)
    assert leftovers(blends["driver"].parent, tmp_path) == []
