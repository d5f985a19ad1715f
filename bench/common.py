"""Shared helpers for the benchmarks: scene files exported from the sample .blend files, timing."""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CACHE = os.path.join(ROOT, ".cache", "scenes")
sys.path.insert(0, ROOT)


def blend_path(name: str) -> str:
    """sample_blends/<name>.blend, or `name` itself when it is a path to a .blend."""
    return name if name.endswith(".blend") else os.path.join(ROOT, "sample_blends", f"{name}.blend")


def scene_file(name: str, width: int | None = None, height: int | None = None) -> str:
    """Export blend_path(name) once (cached by its bytes and the size) to a scene .npz."""
    blend = blend_path(name)
    name = os.path.splitext(os.path.basename(blend))[0]
    with open(blend, "rb") as f:
        key = hashlib.sha256(f.read() + f"{width}x{height}".encode()).hexdigest()[:16]
    os.makedirs(CACHE, exist_ok=True)
    out = os.path.join(CACHE, f"{name}_{width}x{height}_{key}.npz")
    if not os.path.exists(out):
        cmd = [sys.executable, "-m", "gistyle_addon.export.to_file", blend, out]
        if width:
            cmd += ["--width", str(width)]
        if height:
            cmd += ["--height", str(height)]
        subprocess.run(cmd, check=True, cwd=ROOT, capture_output=True)
    return out


def load(name: str, width: int | None = None, height: int | None = None):
    from native import Scene
    return Scene.load(scene_file(name, width, height))


def timed(fn, *a, **kw):
    t0 = time.perf_counter()
    out = fn(*a, **kw)
    return out, time.perf_counter() - t0


def median(xs):
    return float(np.median(np.asarray(xs, float)))


def machine() -> str:
    import platform
    try:
        with open("/proc/cpuinfo") as f:
            model = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")), "?")
    except OSError:
        model = platform.processor()
    return f"{model}, {os.cpu_count()} cores, Python {platform.python_version()}"


def load_average() -> float:
    """The machine's one-minute load average (/proc/loadavg), printed beside interleaved timings."""
    with open("/proc/loadavg") as f:
        return float(f.read().split()[0])
