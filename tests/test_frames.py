"""Frame ranges, output patterns, Overwrite/Placeholders and the lines farm managers read
(`python -m gistyle_addon.render --frames …`, gistyle_addon/frames.py, gistyle_addon/stats.py).

The patterns checked are the ones the managers' own sources use (docs/farms.md):
  Deadline's Blender plugin (Blender.py): `.*Sample ([0-9]+)/([0-9]+).*`, `.*Tile ([0-9]+)/([0-9]+).*`
  for a frame's progress, `.*Saved:.*` for a frame done;
  Flamenco's worker (internal/worker/command_blender.go): `^Saved: '(.*)'` (the file produced),
  `^Time: ([0-9:.]+)` (a frame rendered), `^skipping existing frame` (a frame skipped).
Renders are 16×16 at 1–2 samples of sample_blends/fig02.blend.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys

import numpy as np
import pytest

from gistyle_addon import frames
from gistyle_addon.frames import FrameError
from gistyle_addon.stats import progress_info, timecode
from native import Progress, Settings
from native.image_io import check_image, read_image

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FIG02 = os.path.join(ROOT, "sample_blends", "fig02.blend")
RENDER = [sys.executable, "-m", "gistyle_addon.render"]
TINY = ["--width", "16", "--height", "16", "--samples", "2", "--method", "PT"]

DEADLINE_SAMPLE = re.compile(r".*Sample ([0-9]+)/([0-9]+).*")
DEADLINE_TILE = re.compile(r".*Tile ([0-9]+)/([0-9]+).*")
DEADLINE_SAVED = re.compile(r".*Saved:.*")
FLAMENCO_SAVED = re.compile(r"^Saved: '(.*)'")
FLAMENCO_TIME = re.compile(r"^Time: ([0-9:.]+)")
FLAMENCO_SKIPPED = re.compile(r"^skipping existing frame")


def _env():
    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


def render(*args, timeout=300):
    return subprocess.run(RENDER + [str(a) for a in args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, env=_env())


def ok(proc):
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
    assert "Traceback" not in proc.stdout + proc.stderr
    return proc


def saved(proc) -> list:
    return [m.group(1) for m in map(FLAMENCO_SAVED.match, proc.stdout.splitlines()) if m]


# -- without Blender ------------------------------------------------------------------------------
def test_frame_lists_read_as_blender_reads_them():
    assert frames.parse_frames("1-5") == [1, 2, 3, 4, 5]
    assert frames.parse_frames("1..5:2") == [1, 3, 5]
    assert frames.parse_frames("1-250:50") == [1, 51, 101, 151, 201]
    assert frames.parse_frames("3,1,10..12,3") == [3, 1, 10, 11, 12]
    assert frames.parse_frames("-3--1") == [-3, -2, -1]
    assert frames.frame_range(2, 7, 2) == [2, 4, 6]
    for bad in ("5-1", "1-5:0", "a", "1-", "2000000", ""):
        with pytest.raises(FrameError):
            frames.parse_frames(bad)
    with pytest.raises(FrameError, match="ends"):
        frames.frame_range(5, 1, 1)


def test_output_patterns():
    fp = frames.frame_path
    assert fp("//render_####", 7, True) == "//render_0007"
    assert fp("/o/shot_##_v#.exr", 12, True) == "/o/shot_##_v12.exr"     # the last run of #
    assert fp("/o/a##/b_###.png", 5, True) == "/o/a##/b_005.png"         # folders keep their #
    assert fp("/o/r_###", -4, True) == "/o/r_-004"                       # C's %.*d
    assert fp("/o/out.exr", 3, True) == "/o/out0003.exr"                 # an animation without #
    assert fp("/o/out.exr", 3, False) == "/o/out.exr"                    # a single frame: as given
    assert frames.with_extension("//render_0001", "OPEN_EXR") == "//render_0001.exr"
    assert frames.with_extension("//r.png", "PNG") == "//r.png"
    assert timecode(83.456) == "01:23.46" and timecode(3723.5) == "01:02:03.50"


def test_stats_info_reads_like_cycles():
    st = Settings(samples=64).validated()
    # Automatic passes 1, 1, 2, 4, 4, …: the 4th pass ends at sample 8.
    line = progress_info(Progress(0.1, "Path tracing", 4, 18, elapsed=1.0), st, "Scene, ViewLayer")
    assert line == "Remaining:00:09.00 | Scene, ViewLayer | Path tracing | Sample 8/64"
    assert DEADLINE_SAMPLE.match(line).groups() == ("8", "64")
    ftv = Settings(method="FTV", ftv_iterations=100).validated()
    line = progress_info(Progress(0.5, "Photon pass", 12, 100, elapsed=2.0), ftv, "S, V")
    assert line.endswith("S, V | FTV | Photon pass 12/100")
    line = progress_info(Progress(0.5, "Path tracing", 3, 16, elapsed=2.0), st, "S, V", cluster=True)
    assert DEADLINE_TILE.match(line).groups() == ("3", "16")


# -- the command ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    """fig02 frames 2, 4, 6 (-a -s 2 -e 6 -j 2) to //seq/f_### in PNG (-F), beside a copy of the
    .blend, with an EXR of each frame too (--also); seed 5, animated."""
    d = tmp_path_factory.mktemp("seq")
    blend = d / "shot.blend"
    blend.write_bytes(open(FIG02, "rb").read())
    proc = render(blend, "-o", "//seq/f_###", "-F", "PNG", "--also", d / "exr" / "f_###.exr",
                  "-a", "-s", 2, "-e", 6, "-j", 2, "--seed", 5, "--animated-seed", "on", *TINY)
    return d, ok(proc)


def test_an_animation_writes_blender_names_and_the_lines_managers_read(sequence):
    d, proc = sequence
    pngs = [d / "seq" / f"f_00{f}.png" for f in (2, 4, 6)]
    exrs = [d / "exr" / f"f_00{f}.exr" for f in (2, 4, 6)]
    assert sorted(os.listdir(d / "seq")) == [p.name for p in pngs]
    for p in pngs + exrs:
        assert check_image(p)[:2] == (16, 16)
    lines = proc.stdout.splitlines()
    # One `Saved:` per file once it is in place (the main output first), then one `Time:`.
    assert saved(proc) == [str(p) for pair in zip(pngs, exrs) for p in pair]
    assert sum(bool(DEADLINE_SAVED.match(ln)) for ln in lines) == 6
    assert sum(bool(FLAMENCO_TIME.match(ln)) for ln in lines) == 3
    # Blender's own stats line around our info: Fra:N … | Sample k/2, every frame up to 2/2.
    for f in (2, 4, 6):
        samples = [DEADLINE_SAMPLE.match(ln).groups() for ln in lines
                   if ln.startswith(f"Fra:{f} ") and DEADLINE_SAMPLE.match(ln)]
        assert samples and samples[-1] == ("2", "2"), lines
    assert not any(".part." in ln for ln in lines)             # never the temporary file's name


def test_fixed_and_animated_seed(sequence, tmp_path):
    """A static scene: with a fixed seed every frame is the same image; with the animated seed
    frame f renders with Cycles' hash_uint2(f, seed) (equal to --seed of that value). The
    animated frames are the sequence's (seed 5); the fixed ones are rendered with seed
    hash_uint2(2, 5), so their frame 2 is the explicit render of the animated seed's frame 2."""
    from gistyle_addon.properties import animated_seed
    d, _ = sequence
    ok(render(FIG02, "-o", tmp_path / "fixed_#.exr", "--frames", "1-2", "--seed", animated_seed(5, 2), *TINY))
    fixed = [read_image(str(tmp_path / f"fixed_{f}.exr")) for f in (1, 2)]
    anim = [read_image(str(d / "exr" / f"f_00{f}.exr")) for f in (2, 4)]
    np.testing.assert_array_equal(fixed[0], fixed[1])
    assert not np.array_equal(anim[0], anim[1])
    np.testing.assert_array_equal(anim[0], fixed[1])
    assert animated_seed(5, 1) != animated_seed(5, 2) and 0 <= animated_seed(2**31 - 1, -7) < 2**31


def test_two_processes_sharing_a_folder_render_every_frame_once(tmp_path):
    """Overwrite off + Placeholders on, two commands over the same 8 frames into one folder at
    once: every frame is written by exactly one of them, the other skips it."""
    args = ["-o", tmp_path / "out" / "f_####.png", "--frames", "1-8", "--overwrite", "off",
            "--placeholders", "on", "--width", 24, "--height", 24, "--samples", 8, "--method", "PT"]
    procs = [subprocess.Popen(RENDER + [FIG02] + [str(a) for a in args], cwd=ROOT, env=_env(), text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, (out + err)[-3000:]
    written = [m.group(1) for out, _ in outs for m in map(FLAMENCO_SAVED.match, out.splitlines()) if m]
    expected = [str(tmp_path / "out" / f"f_{f:04d}.png") for f in range(1, 9)]
    assert sorted(written) == expected                           # each frame once, by one process
    skipped = [ln for out, _ in outs for ln in out.splitlines() if FLAMENCO_SKIPPED.match(ln)]
    assert len(skipped) == 8                                     # and skipped by the other
    for p in expected:
        assert check_image(p)[:2] == (24, 24)
    assert sorted(os.listdir(tmp_path / "out")) == [os.path.basename(p) for p in expected]


def test_a_claimed_frame_is_left_alone_and_a_failed_frame_is_released(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "f_2.png").write_bytes(b"")                 # another machine's placeholder
    (out / "f_3.png").write_bytes(b"done elsewhere")   # another machine's frame
    proc = ok(render(FIG02, "-o", out / "f_#.png", "--frames", "1-4", "--overwrite", "off",
                     "--placeholders", "on", *TINY))
    assert saved(proc) == [str(out / "f_1.png"), str(out / "f_4.png")]
    assert (out / "f_2.png").read_bytes() == b"" and (out / "f_3.png").read_bytes() == b"done elsewhere"
    assert f'skipping existing frame "{out / "f_2.png"}"' in proc.stdout
    # Overwrite on: existing frames are rendered again (atomically), placeholders or not.
    proc = ok(render(FIG02, "-o", out / "f_#.png", "--frames", "2-3", "--overwrite", "on", *TINY))
    assert check_image(out / "f_3.png")[:2] == (16, 16)


def test_bad_frame_arguments_are_refused(tmp_path):
    cases = [(["--frames", "5-1"], "ends before it starts"),
             (["--frames", "1-3", "--frame", "2"], "give one of them"),
             (["-f", "1", "-a"], "give one of them"),
             (["-a", "-s", "9", "-e", "3"], "ends"),
             (["-a", "-j", "0"], "at least 1"),
             (["-F", "PNG", "-o", tmp_path / "x.exr"], "contradicts")]
    for extra, word in cases:
        args = extra if "-o" in extra else ["-o", tmp_path / "x_#.png"] + extra
        proc = render(FIG02, *args, "--samples", 1, timeout=120)
        assert proc.returncode == 2, (proc.stdout + proc.stderr)[-2000:]
        last = proc.stderr.strip().splitlines()[-1]
        assert last.startswith("gistyle: error:") and word in last, last
    assert not os.listdir(tmp_path)


def test_ftv_stats_show_its_phase_and_photon_pass(tmp_path):
    proc = ok(render(FIG02, "-o", tmp_path / "ftv.exr", "--width", 16, "--height", 16, "--method", "FTV",
                     "--ftv-rays-per-pixel", 1, "--ftv-photons", 500, "--ftv-iterations", 3))
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("Fra:1 ")]
    assert any(ln.endswith("| FTV | Photon pass 3/3") for ln in lines), lines
    assert any("| FTV | FTV ray tracing " in ln for ln in lines), lines
    assert saved(proc) == [str(tmp_path / "ftv.exr")]


def test_ctrl_c_in_a_sequence_keeps_the_frames_done_and_frees_the_one_under_way(tmp_path):
    """SIGINT during frame 2 of 1-3 (Placeholders on): exit 130, one `gistyle: error:` line naming
    what was written; frame 1 stays, frame 2's placeholder is removed, no temporary file is left."""
    import queue
    import signal
    import threading
    out = tmp_path / "out"
    p = subprocess.Popen(RENDER + [FIG02, "-o", str(out / "f_#.png"), "--frames", "1-3", "--placeholders", "on",
                                   "--width", "48", "--height", "48", "--samples", "512", "--method", "PT"],
                         cwd=ROOT, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(ln) for ln in p.stdout], daemon=True).start()
    seen = []
    try:
        while True:
            seen.append(lines.get(timeout=240))
            if seen[-1].startswith("Fra:2 ") and "Sample" in seen[-1]:     # frame 2 is rendering
                break
        p.send_signal(signal.SIGINT)
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    err = p.stderr.read()
    assert p.returncode == 130, err[-2000:]
    assert err.strip().splitlines()[-1] == "gistyle: error: interrupted at frame 2: frame 1 written, frame 2 not"
    assert [ln.strip() for ln in seen if FLAMENCO_SAVED.match(ln)] == [f"Saved: '{out / 'f_1.png'}'"]
    assert sorted(os.listdir(out)) == ["f_1.png"]             # no placeholder, no temporary
    assert check_image(out / "f_1.png")[:2] == (48, 48)
