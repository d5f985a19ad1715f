"""FTV's photon passes split into blocks as a cluster splits them, in one process: is the split
what makes a Dask worker's FTV slower than a one-process render?

    .venv/bin/python bench/bench_ftv_blocks.py [--scene fig10] [--size 128] [--passes 32] [--blocks 8] [--reps 3]

After the eye, glossy and direct-light phases (4 rays per pixel, threads=1, probabilistic
schedule, 20 000 photons a pass), three timings of the same photon passes, interleaved --reps
times: the one-process photon phase (_FTV.photon_phase), --blocks blocks of
native.distributed.ftv_photon_tile (the function a worker runs, each block with its own hit-point
grid), and one block of all passes.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import ROOT, load, machine  # noqa: E402

sys.path.insert(0, ROOT)
from native import Settings  # noqa: E402
from native import distributed as nd  # noqa: E402
from native.integrators import ftv, path  # noqa: E402
from native.result import Reporter  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="fig10")
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--passes", type=int, default=32)
    ap.add_argument("--blocks", type=int, default=8)
    ap.add_argument("--reps", type=int, default=3)
    a = ap.parse_args()
    scene = load(a.scene, a.size, a.size * 3 // 4)
    st = Settings(method="FTV", seed=1, threads=1, ftv_rays_per_pixel=4, ftv_photons=20000,
                  ftv_iterations=a.passes, ftv_radius_schedule="PROBABILISTIC").validated()
    ctx = path.Context(scene, st)
    f = ftv._FTV(ctx, Reporter(None))
    f.eye_phase()
    f.pt_phase()
    f.direct_phase()
    f.hp = f.hit_points()
    v = f.ppm_v
    verts = {"p": v["p"], "ngs": v["ngs"], "obj": v["obj"], "r0": f.r0, "deposit": f.deposit()}
    skip = f.direct_n is not None
    edges = np.linspace(0, a.passes, a.blocks + 1).round().astype(int)
    print(f"# {machine()}; {a.scene} {scene.width}x{scene.height}, {len(v['p'])} photon-mapping vertices, "
          f"{a.passes} passes")
    try:
        for _ in range(a.reps):
            f.hp = f.hit_points()
            t0 = time.perf_counter()
            f.photon_phase()
            t_one = time.perf_counter() - t0
            t0 = time.perf_counter()
            for lo, hi in zip(edges[:-1], edges[1:]):
                nd.ftv_photon_tile(st, "bench", int(lo), int(hi), skip, scene, verts)
            t_blocks = time.perf_counter() - t0
            t0 = time.perf_counter()
            nd.ftv_photon_tile(st, "bench", 0, a.passes, skip, scene, verts)
            t_all = time.perf_counter() - t0
            print(f"photon_phase {t_one:.2f} s | {a.blocks} blocks {t_blocks:.2f} s ({t_blocks / t_one:.2f}x) | "
                  f"1 block {t_all:.2f} s ({t_all / t_one:.2f}x) | load {os.getloadavg()[0]:.1f}")
    finally:
        nd.release("bench")
        ctx.close()


if __name__ == "__main__":
    main()
