"""Fuzz the inputs a user hands GI Stylise: damaged .npz scene files and damaged .blend files.

    .venv/bin/python bench/fuzz_inputs.py --seconds 120 --seed 1            # both kinds, half each
    .venv/bin/python bench/fuzz_inputs.py --kind npz --seconds 60 --seed 1

Bounded time, fixed seed: case k of a run draws its mutation from numpy's default_rng(seed, k), so
the same seed gives the same sequence of files (how many fit in the time depends on the machine).

npz   Seeds: sample_blends/fig02 and fig10 exported at 16×16 (bench/common.scene_file). A case
      either flips 1–8 random bytes of the file ("raw": most land in deflate data, refused by
      the CRC check) or flips 1–4 bytes inside one uncompressed member and writes a valid zip
      again ("member": reaches the .npy headers, dtypes, shapes, the JSON header and the values).
      Each case goes to a long-lived worker process (restarted after a crash or a hang) that runs
      Scene.load and a 1-sample render with the next method of native.methods (FTV with
      2 photon passes), 30 s timeout.
blend Seeds: the sample .blend files, saved once uncompressed (a flip then reaches Blender's
      data blocks, not only the zstd frame) and as they are (zstd). A case flips 1–6 bytes and
      runs the headless command in its own process, 120 s timeout:
      python -m gistyle_addon.render F -o OUT.png --width 16 --height 16 --samples 1

Outcomes: ok (rendered), clean (a one-line error: SceneError / SettingsError / "gistyle: error"),
traceback ("Traceback" in the output), hang (timeout), crash (killed by a signal). A crash is
placed by the innermost Python frame faulthandler prints (PYTHONFAULTHANDLER=1): Blender's
loader (wm.open_mainfile), Blender's render pipeline (render.render before the engine's own
code), the exporter (gistyle_addon/export), the engine, or the core (native/). Crashed and hung
inputs are kept in --keep (default .cache/fuzz/) to reproduce them.
"""
from __future__ import annotations

import argparse
import io
import json
import os
import re
import selectors
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
import zipfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "bench"))

NPZ_TIMEOUT = 30.0
BLEND_TIMEOUT = 120.0
FAST = dict(samples=1, ftv_rays_per_pixel=1, ftv_photons=500, ftv_iterations=2, ftv_glossy_samples=1)
OUTCOMES = ("ok", "clean", "traceback", "hang", "crash")


# -- the workers (child processes) --------------------------------------------------------------------

def _stage(name):
    """Say on stderr what the worker is about to do: a crash is placed by the last stage said."""
    print(f"STAGE {name}", file=sys.stderr, flush=True)


def _load_blend(path):
    import bpy
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False)
    r = bpy.context.scene.render
    r.resolution_x = r.resolution_y = 16
    r.resolution_percentage = 100
    _stage("Blender's depsgraph evaluation (evaluated_depsgraph_get)")
    return bpy.context.evaluated_depsgraph_get()


def worker(kind: str) -> int:
    """Read 'PATH METHOD' lines; answer one JSON line each: {"outcome", "message"}.

    npz: Scene.load + render. blend: open the file in bpy, export_scene + render (the engine's
    path without the engine class).
    """
    import faulthandler
    faulthandler.enable()
    import native
    clean = (native.SceneError, native.SettingsError)
    if kind == "blend":
        from gistyle_addon import properties
        from gistyle_addon.export import ExportError, export_scene
        properties.register()
        clean += (ExportError,)
    for line in sys.stdin:
        path, method = line.split()
        try:
            if kind == "npz":
                _stage("core: Scene.load")
                scene = native.Scene.load(path)
            else:
                _stage("Blender's .blend loader (wm.open_mainfile)")
                try:
                    depsgraph = _load_blend(path)
                except RuntimeError as e:      # Blender's own "cannot read" report
                    raise native.SceneError(str(e).strip().splitlines()[-1]) from None
                _stage("exporter: export_scene")
                scene, _ = export_scene(depsgraph)
            _stage(f"core: render {method}")
            r = native.render(scene, native.Settings(method=method, **FAST))
            bad = not np.isfinite(r.image).all()
            out = {"outcome": "traceback" if bad else "ok", "message": "non-finite image" if bad else ""}
        except clean as e:
            out = {"outcome": "clean", "message": str(e)}
        except Exception:  # what the fuzz looks for
            out = {"outcome": "traceback", "message": traceback.format_exc()}
        print("RESULT " + json.dumps(out), flush=True)   # bpy prints to stdout too
    sys.stdout.flush()
    os._exit(0)  # bpy: skip its exit handlers (a registered class would hang the exit)


class Worker:
    """A worker process fed one case at a time; its stderr goes to a log file (stages, faulthandler)."""

    def __init__(self, kind, log_path):
        self.log_path = log_path
        self.log = open(log_path, "w")
        env = dict(os.environ, PYTHONFAULTHANDLER="1")
        self.p = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--worker", kind], cwd=ROOT, env=env,
                                  stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self.log, bufsize=0)
        self.sel = selectors.DefaultSelector()
        self.sel.register(self.p.stdout, selectors.EVENT_READ)
        self.buf = b""

    def ask(self, path, method, timeout):
        """(outcome, message): crash / hang when the worker dies or does not answer in time."""
        self.log.flush()
        start = os.path.getsize(self.log_path)
        self.p.stdin.write(f"{path} {method}\n".encode())
        deadline = time.perf_counter() + timeout
        while True:
            while b"\n" in self.buf:
                line, self.buf = self.buf.split(b"\n", 1)
                if line.startswith(b"RESULT "):
                    r = json.loads(line[len(b"RESULT "):])
                    return r["outcome"], r["message"]
            left = deadline - time.perf_counter()
            if left <= 0 or not self.sel.select(left):
                stage = self._stage(start)
                self.close(kill=True)
                return "hang", "in " + stage
            chunk = os.read(self.p.stdout.fileno(), 65536)
            if not chunk:  # the worker died
                rc = self.p.wait()
                stage = self._stage(start)
                with open(self.log_path) as f:
                    f.seek(start)
                    frame = where(f.read())
                self.close()
                return ("crash" if rc < 0 else "traceback"), f"exit {rc} in {stage} {frame[frame.find('['):]}"
            self.buf += chunk

    def _stage(self, start):
        self.log.flush()
        with open(self.log_path) as f:
            f.seek(start)
            stages = [ln[6:].strip() for ln in f if ln.startswith("STAGE ")]
        return stages[-1] if stages else "start-up"

    def close(self, kill=False):
        if kill and self.p.poll() is None:
            self.p.kill()
        try:
            self.p.stdin.close()
        except OSError:
            pass
        self.p.wait()
        self.log.close()


# -- mutations ------------------------------------------------------------------------------------------

def flip(data: bytes, rng, lo: int, hi: int) -> bytes:
    d = bytearray(data)
    for _ in range(int(rng.integers(lo, hi + 1))):
        d[int(rng.integers(len(d)))] ^= int(rng.integers(1, 256))
    return bytes(d)


def mutate_npz(data: bytes, rng) -> tuple:
    if rng.random() < 0.4:
        return "raw", flip(data, rng, 1, 8)
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        members = {n: z.read(n) for n in z.namelist()}
    name = sorted(members)[int(rng.integers(len(members)))]
    members[name] = flip(members[name], rng, 1, 4)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        for n, m in members.items():
            z.writestr(n, m)
    return f"member {name}", buf.getvalue()


# -- where a crash happened ---------------------------------------------------------------------------------

_FRAME = re.compile(r'File "([^"]+)", line (\d+) in (\S+)')


def where(stderr: str) -> str:
    """The area of a crash from faulthandler's stack (innermost frame first), and that frame."""
    frames = _FRAME.findall(stderr)
    if not frames:
        return "area unknown (no Python stack)"
    path, line, func = frames[0]
    short = os.path.relpath(path, ROOT) if path.startswith(ROOT) else os.path.basename(path)
    if "/gistyle_addon/export/" in path:
        area = "exporter"
    elif "/native/" in path:
        area = "core"
    elif "/gistyle_addon/engine.py" in path:
        area = "engine"
    else:
        area = "Blender, called from"
    return f"{area} [{short}:{line} {func}]"


def blend_area(stderr: str, stdout: str) -> str:
    """Like `where`, placing the crash by how far the headless command got (its printed stages)."""
    w = where(stderr)
    if w.startswith(("exporter", "core", "engine")):
        return w
    frame = w[w.index("["):] if "[" in w else "(no Python stack)"
    if "gistyle: rendering" not in stdout:
        return f"Blender's .blend loader (wm.open_mainfile) {frame}"
    if "Exporting" not in stdout:
        return f"Blender's render pipeline before the engine (depsgraph evaluation) {frame}"
    return f"inside the engine's render, in Blender code {frame}"


# -- the runs -----------------------------------------------------------------------------------------------

def _keep(notes, keep, path, tag, k, label, outcome, msg):
    kept = os.path.join(keep, f"{tag}_case{k}{os.path.splitext(path)[1]}")
    shutil.copy(path, kept)
    last = msg.strip().splitlines()[-1] if msg.strip() else ""
    notes.append(f"case {k} ({label}): {outcome}: {last} -> {os.path.relpath(kept, ROOT)}")


def _npz_seeds(work):
    from common import scene_file
    return [(n, open(scene_file(n, 16, 16), "rb").read()) for n in ("fig02", "fig10")]


def _blend_seeds(work):
    """(name, bytes) of every sample .blend: first as saved (zstd), then re-saved uncompressed."""
    names = sorted(f for f in os.listdir(os.path.join(ROOT, "sample_blends")) if f.endswith(".blend"))
    raw = [os.path.join(work, n.replace(".blend", "_raw.blend")) for n in names]
    if not all(os.path.exists(r) for r in raw):
        script = ("import bpy, sys\n"
                  "for src, dst in zip(sys.argv[1::2], sys.argv[2::2]):\n"
                  "    bpy.ops.wm.open_mainfile(filepath=src, load_ui=False)\n"
                  "    bpy.ops.wm.save_as_mainfile(filepath=dst, compress=False, copy=True)\n"
                  "import os; os._exit(0)\n")
        pairs = [x for n, r in zip(names, raw) for x in (os.path.join(ROOT, "sample_blends", n), r)]
        subprocess.run([sys.executable, "-c", script, *pairs], cwd=ROOT, capture_output=True, timeout=300,
                       check=True)
    out = [(n + " (zstd)", open(os.path.join(ROOT, "sample_blends", n), "rb").read()) for n in names]
    return out + [(n + " (uncompressed)", open(r, "rb").read()) for n, r in zip(names, raw)]


def _pick_blend(seeds, rng):
    """Uncompressed seeds two times in three: their flips reach Blender's data, not only the zstd frame."""
    half = len(seeds) // 2
    return seeds[int(rng.integers(half)) + (half if rng.random() < 2 / 3 else 0)]


def run_worker(kind, seconds, seed, work, keep):
    """npz or blend cases through a worker process (restarted after a crash or hang)."""
    from native.methods import names as method_names
    seeds = _npz_seeds(work) if kind == "npz" else _blend_seeds(work)
    counts = {k: 0 for k in OUTCOMES}
    notes = []
    log = os.path.join(work, f"{kind}_worker.log")
    w = Worker(kind, log)
    t_end = time.perf_counter() + seconds
    k = 0
    while time.perf_counter() < t_end:
        rng = np.random.default_rng([seed, k])
        if kind == "npz":
            name, base = seeds[k % len(seeds)]
            mode, data = mutate_npz(base, rng)
        else:
            name, base = _pick_blend(seeds, rng)
            mode, data = "raw", flip(base, rng, 1, 6)
        path = os.path.join(work, f"case{k}.{kind}")
        with open(path, "wb") as f:
            f.write(data)
        method = method_names()[k % len(method_names())]
        if w.p.poll() is not None:
            w = Worker(kind, log)
        outcome, msg = w.ask(path, method, NPZ_TIMEOUT if kind == "npz" else BLEND_TIMEOUT)
        counts[outcome] += 1
        if outcome in ("traceback", "hang", "crash"):
            _keep(notes, keep, path, f"{kind}_seed{seed}", k, f"{name}, {mode}, {method}", outcome, msg)
            if w.p.poll() is not None or outcome == "hang":
                w = Worker(kind, log)
        os.remove(path)
        k += 1
    w.close(kill=True)
    return {"cases": k, "counts": counts, "notes": notes}


def run_cli(seconds, seed, work, keep):
    """.blend cases through the headless command, one process each."""
    seeds = _blend_seeds(work)
    counts = {k: 0 for k in OUTCOMES}
    notes = []
    env = dict(os.environ, PYTHONFAULTHANDLER="1")
    t_end = time.perf_counter() + seconds
    k = 0
    while time.perf_counter() < t_end:
        rng = np.random.default_rng([seed, 10 ** 6 + k])
        name, base = _pick_blend(seeds, rng)
        path = os.path.join(work, f"cli{k}.blend")
        with open(path, "wb") as f:
            f.write(flip(base, rng, 1, 6))
        png = os.path.join(work, f"cli{k}.png")
        cmd = [sys.executable, "-m", "gistyle_addon.render", path, "-o", png, "--width", "16", "--height", "16",
               "--samples", "1"]
        try:
            p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=BLEND_TIMEOUT)
        except subprocess.TimeoutExpired as e:
            out = e.stdout.decode() if isinstance(e.stdout, bytes) else (e.stdout or "")
            outcome = "hang"
            msg = "after writing the image (at exit)" if "gistyle: wrote" in out else "during the run"
        else:
            msg = ""
            if p.returncode < 0:
                outcome, msg = "crash", f"signal {-p.returncode}: " + blend_area(p.stderr, p.stdout)
            elif "Traceback" in p.stderr or "Traceback" in p.stdout:
                outcome = "traceback"
                frames = re.findall(r'File "([^"]+)", line (\d+), in (\S+)', p.stderr)
                msg = (p.stderr.strip().splitlines() or [""])[-1]
                if frames:
                    msg += f" [{os.path.relpath(frames[-1][0], ROOT)}:{frames[-1][1]}]"
            elif p.returncode == 0:
                outcome = "ok"
            else:
                outcome = "clean"
        counts[outcome] += 1
        if outcome in ("traceback", "hang", "crash"):
            _keep(notes, keep, path, f"cli_seed{seed}", k, name, outcome, msg)
        for f in (path, png):
            if os.path.exists(f):
                os.remove(f)
        k += 1
    return {"cases": k, "counts": counts, "notes": notes}


SHARES = {"npz": 0.3, "blend": 0.45, "cli": 0.25}   # of --seconds when --kind all


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=120.0,
                    help="fuzzing time in all (with --kind all: 30%% npz, 45%% blend, 25%% cli)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--kind", choices=("npz", "blend", "cli", "all"), default="all")
    ap.add_argument("--keep", default=os.path.join(ROOT, ".cache", "fuzz"), help="where failing inputs are kept")
    ap.add_argument("--json", help="also write the summary here")
    ap.add_argument("--worker", choices=("npz", "blend"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        return worker(a.worker)
    os.makedirs(a.keep, exist_ok=True)
    kinds = tuple(SHARES) if a.kind == "all" else (a.kind,)
    summary = {"seed": a.seed, "seconds": a.seconds,
               "command": " ".join([".venv/bin/python bench/fuzz_inputs.py"] + (argv or sys.argv[1:]))}
    with tempfile.TemporaryDirectory(prefix="gistyle_fuzz_") as work:
        if "blend" in kinds or "cli" in kinds:
            _blend_seeds(work)                   # preparation, not counted in the fuzzing time
        if "npz" in kinds:
            _npz_seeds(work)
        for kind in kinds:
            t0 = time.perf_counter()
            share = a.seconds * (SHARES[kind] if len(kinds) > 1 else 1.0)
            res = run_cli(share, a.seed, work, a.keep) if kind == "cli" else run_worker(kind, share, a.seed, work,
                                                                                        a.keep)
            res["wall_seconds"] = round(time.perf_counter() - t0, 1)
            summary[kind] = res
            c = res["counts"]
            print(f"{kind}: {res['cases']} cases in {res['wall_seconds']} s: " +
                  ", ".join(f"{c[o]} {o}" for o in OUTCOMES), flush=True)
            for n in res["notes"]:
                print("   ", n, flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(summary, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
