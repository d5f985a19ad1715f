"""Peak resident memory of one FTV render of fig12 at 512² with Table 1's settings.

    .venv/bin/python bench/ftv_peak_memory.py 20       # 20 photon passes (Table 1: 200)

Prints this process's VmHWM after `native.render`, the render's time, the load average and the
phase timings. Run it from the checkout to measure (it imports that checkout's native/).
"""
from __future__ import annotations

import os
import sys
import time

sys.path.insert(0, os.getcwd())
sys.path.insert(0, os.path.join(os.getcwd(), "bench"))


def main(argv=None):
    from common import load
    import native
    passes = int((argv or sys.argv[1:] or ["200"])[0])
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
