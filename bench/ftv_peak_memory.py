"""Peak resident memory of one FTV render of fig12 at 512² with Table 1's settings.

    .venv/bin/python bench/ftv_peak_memory.py 20       # 20 photon passes (Table 1: 200)
    .venv/bin/python bench/ftv_peak_memory.py 20 --phases   # and VmRSS / VmHWM after each phase

Prints this process's VmHWM after `native.render`, the render's time, the load average and the
phase timings. Run it from the checkout to measure (it imports that checkout's native/).
"""
from __future__ import annotations

import os
import sys
import time

sys.path.insert(0, os.getcwd())
sys.path.insert(0, os.path.join(os.getcwd(), "bench"))


def _status() -> str:
    with open("/proc/self/status") as f:
        v = {ln.split(":")[0]: int(ln.split()[1]) / 1024 for ln in f if ln.startswith(("VmRSS", "VmHWM"))}
    return f"RSS {v['VmRSS']:.0f} MB, peak {v['VmHWM']:.0f} MB"


def _probe_phases() -> None:
    """Print the memory after each of FTV's phases (wrapping _FTV's phase methods)."""
    from native.integrators.ftv import render as ftv_render
    for name in ("eye_phase", "pt_phase", "direct_phase", "photon_phase", "finish"):
        def wrapped(self, *a, _f=getattr(ftv_render._FTV, name), _n=name, **k):
            out = _f(self, *a, **k)
            print(f"after {_n}: {_status()}", flush=True)
            return out
        setattr(ftv_render._FTV, name, wrapped)


def main(argv=None):
    from common import load
    import native
    args = list(argv or sys.argv[1:])
    if "--phases" in args:
        args.remove("--phases")
        _probe_phases()
    passes = int((args or ["200"])[0])
    scene = load("fig12", 512, 512)
    st = native.Settings(method="FTV", ftv_rays_per_pixel=16, ftv_photons=1000, ftv_iterations=passes,
                         ftv_alpha=0.6, seed=0)
    t = time.perf_counter()
    res = native.render(scene, st)
    with open("/proc/self/status") as f:
        hwm = next(ln for ln in f if ln.startswith("VmHWM")).split()[1]
    print(f"{os.getcwd()}: peak {int(hwm) / 1024:.1f} MB, render {time.perf_counter() - t:.1f} s, "
          f"load {os.getloadavg()[0]:.1f}; " + ", ".join(f"{k} {v:.2f}" for k, v in res.timings.items()))


if __name__ == "__main__":
    main()
