"""The per-photon gather's grid rebuilds on a recorded render (bench_gather.py --scene records it):
at every pass that may rebuild, the estimate of HitPoints._rebuild_pays (candidates of this grid
against a rebuilt one's, from the last update) and the decision; then each pass's CPU seconds.

    .venv/bin/python bench/gather_rebuilds.py                 # fig12, 40 passes (.cache/gather/fig12_40.npz)
    .venv/bin/python bench/gather_rebuilds.py --scene fig12 --passes 40
"""
from __future__ import annotations

import argparse
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "bench"))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", default="fig12")
    ap.add_argument("--passes", type=int, default=40)
    a = ap.parse_args()
    from bench_gather import record, recorded
    from native import ppm
    (pos, ngs, obj, r0, alpha), passes = recorded(record(a.scene, a.passes))
    ppm.compile()
    pays = ppm.HitPoints._rebuild_pays

    def logged(self):
        r = pays(self)
        cur, fit = self._vgrid["gain"].sum(axis=0)
        print(f"pass {self._passes}: this grid / rebuilt {cur / fit if fit > 0 else float('nan'):.3f} -> "
              f"{'rebuild' if r else 'keep'}", flush=True)
        return r

    ppm.HitPoints._rebuild_pays = logged
    hp = ppm.HitPoints(pos, ngs, obj, r0, alpha)
    hp.strategy = "photons"
    cpu = []
    for pp, pn, pw, po, ne in passes:
        c = time.process_time()
        hp.add_pass(pp, pn, pw, po, ne)
        cpu.append(time.process_time() - c)
    print("CPU per pass (ms): " + " ".join(f"{1000 * t:.0f}" for t in cpu))
    print(f"total CPU {sum(cpu):.2f} s, load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
