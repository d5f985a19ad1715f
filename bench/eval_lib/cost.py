"""Cost growth: render time and peak memory against resolution and against triangle count.

Every point runs in a fresh `python bench/eval_lib/cost.py '<json job>'` subprocess, so its peak
resident set size is its own and counts numpy's buffers (tracemalloc does not). The peak is the
kernel's high-water mark: VmHWM after a reset (below), equal to getrusage's ru_maxrss for a
process started from a small parent; ru_maxrss itself is also reported but is not used, because
it keeps the RSS of the parent at fork time (the harness, hundreds of MB) across exec. The child loads the scene (.npz),
renders it once at 16×16 pixels with the same settings (imports, numba JIT, first-use costs), then
reads its current RSS (VmRSS), resets the peak-RSS mark (/proc/self/clear_refs, so the
warm-up's compilation peak does not hide the render's) and times one render at the requested
size. It prints one line
"COST {json}": seconds, peak_rss_mb, pre_rss_mb (RSS before the timed render: interpreter,
libraries, scene), triangles, pixels.

Scenes: resolution — a sample scene exported at each size by bench/common.scene_file;
triangles — `sphere_scene(segments)`: a diffuse floor, an area light and one remapping UV sphere
of `segments` × segments/2 quads (≈ segments² triangles), built with native.shapes.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

_HERE = os.path.dirname(os.path.abspath(__file__))
_BENCH = os.path.dirname(_HERE)
_ROOT = os.path.dirname(_BENCH)
for _p in (_ROOT, _BENCH):
    if _p not in sys.path:
        sys.path.insert(0, _p)


def sphere_scene(segments: int, width: int = 64, height: int = 64):
    """A remapping UV sphere (≈ segments² triangles) on a diffuse floor under an area light."""
    import numpy as np

    from native import Camera, Light, Material, Remap, Scene, shapes
    s = Scene(width=width, height=height)
    floor = s.add_object("Floor")
    ramp = np.array([[0.05, 0.05, 0.6], [1.0, 0.8, 0.3]], np.float32)
    sph = s.add_object("Sphere", Remap(enabled=True, ramp=ramp, lookup="CONSTANT", y_min=0.0, y_max=0.4))
    m_floor = s.add_material(Material("Floor", diffuse=(0.7, 0.7, 0.7)))
    m_sph = s.add_material(Material("Sphere", diffuse=(0.8, 0.8, 0.8)))
    p, n = shapes.quad((0, 0, 0), (5, 0, 0), (0, 5, 0))
    s.add_mesh(p, n, m_floor, floor)
    p, n = shapes.uv_sphere((0, 0, 1), 1.0, segments, max(3, segments // 2))
    s.add_mesh(p, n, m_sph, sph)
    m = np.eye(4)
    m[:3, 3] = [1.5, -1.5, 4.0]
    s.lights.append(Light(type="AREA", color=(300.0,) * 3, matrix=m, shape="SQUARE", size_x=1.5, name="Area"))
    s.camera = Camera(matrix=shapes.look_at((0, -6, 2.5), (0, 0, 0.8)), lens=40.0)
    return s


def run_point(job: dict, timeout: float = 3600) -> dict:
    """Run one cost point in a fresh interpreter; returns the child's COST record (+ job)."""
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, os.path.abspath(__file__), json.dumps(job)], cwd=_ROOT,
                          capture_output=True, text=True, timeout=timeout)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("COST ")]
    if proc.returncode != 0 or not lines:
        return dict(job, error=f"exit {proc.returncode}: {proc.stderr[-1500:]}", wall=time.perf_counter() - t0)
    rec = json.loads(lines[-1][5:])
    rec.update(job)
    rec["wall"] = time.perf_counter() - t0
    return rec


def _status_mb(field: str = "VmRSS") -> float:
    with open("/proc/self/status") as f:
        for ln in f:
            if ln.startswith(field + ":"):
                return int(ln.split()[1]) / 1024.0
    return float("nan")


def _vmrss_mb() -> float:
    return _status_mb("VmRSS")


def _child(job: dict) -> None:
    import dataclasses
    import resource

    from native import Scene, render
    from refcache import make_settings

    scene = Scene.load(job["scene_file"])
    if job.get("width"):
        scene.width, scene.height = int(job["width"]), int(job["height"])
    st = make_settings(job["method"], job["budget"], seed=1)
    # Warm-up: imports, numba JIT, FTV's photon kernels (16×16 so the remapping object is seen).
    render(dataclasses.replace(scene, width=min(16, scene.width), height=min(16, scene.height)), st)
    pre = _vmrss_mb()
    # Reset the kernel's peak-RSS mark (Linux ≥ 4.0: "5" > clear_refs) so ru_maxrss below is the
    # timed render's own peak, not numba's compilation peak during the warm-up.
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        reset = True
    except OSError:
        reset = False
    t0 = time.perf_counter()
    r = render(scene, st)
    dt = time.perf_counter() - t0
    maxrss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB → MB (Linux)
    # ru_maxrss also holds the RSS the process had when it was forked from the (large) parent
    # (kept across exec in signal->maxrss), so after a successful reset the peak is VmHWM, the
    # address space's own high-water mark since the reset.
    peak = _status_mb("VmHWM") if reset else maxrss
    import numpy as np
    print("COST " + json.dumps({"seconds": dt, "peak_rss_mb": peak, "pre_rss_mb": pre, "ru_maxrss_mb": maxrss,
                                "triangles": scene.triangle_count, "pixels": scene.width * scene.height,
                                "finite": bool(np.isfinite(r.rgb).all()), "peak_reset": reset}), flush=True)


if __name__ == "__main__":
    sys.path.insert(0, _HERE)
    _child(json.loads(sys.argv[1]))
