"""One frame over a Dask cluster: 1 against 2 workers here, where the time goes, and N machines on paper.

    .venv/bin/python bench/bench_distributed.py [--scene fig02] [--size 160] [--spp 64] [--tasks 16] [--reps 2]
    .venv/bin/python bench/bench_distributed.py --method FTV --scene fig10 [--passes 32]   # FTV, probabilistic

A local cluster on loopback (tests/dask_cluster.py: `dask scheduler` and `dask worker --nthreads 1`
processes). Each worker renders with threads=1, so one worker stands for one machine's worth of
cores and 2 workers use the 2 cores of this machine; the one-process baseline is native.render
with threads=1. The workers are warmed first (core imported, kernels loaded) and every render is
a fresh one (tracer built again on each worker), as a farm's next frame would be. Medians of
--reps runs.

Reported from Result.timings: Connecting (client, scheduler, the worker probe), Shipping scene
(Client.scatter to every worker), Worker setup (tracer and tables built, summed over workers),
Worker tracing (summed over tiles), Merging (adding tiles and finishing the image, client), and
the wall time. The paper estimate for N machines:

    T(N) = c + N·s + u + w + t/N + m + r·(tiles)

c: connecting; s: shipping the scene to one worker (scatter is serial per worker from the client;
here over loopback, and at 1 Gbit/s its bytes/125 MB/s); u: one worker's setup (every worker
builds its tracer in parallel); w: the rest of the 1-worker wall time (the client's own phases —
FTV's glossy and direct-light vertices, its tracer — and Dask's scheduling); t: the tracing work (Worker tracing with 1 worker); m: merging;
r: fetching one tile's result (bytes/125 MB/s at 1 Gbit/s). Speed-up S(N) = T(1)/T(N), against
the one-process render for the ideal.
"""
from __future__ import annotations

import argparse
import os
import pickle
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import ROOT, load, machine, median  # noqa: E402

sys.path.insert(0, ROOT)
from native import Settings, render  # noqa: E402
from native import distributed as nd  # noqa: E402
from tests.dask_cluster import Cluster  # noqa: E402

GBIT = 125e6                    # bytes/s of a 1 Gbit/s network


def run_cluster(scene, st, workers, tasks, reps, tmp):
    os.makedirs(tmp, exist_ok=True)
    c = Cluster(tmp)
    try:
        c.start_scheduler()
        for i in range(workers):
            c.start_worker(f"w{i + 1}")
        c.wait_for_workers(workers)
        nd.render(scene, st, c.address, tasks=max(tasks, workers))      # warm: core imported, kernels loaded
        runs = []
        for _ in range(reps):
            t0 = time.perf_counter()
            r = nd.render(scene, st, c.address, tasks=tasks)
            runs.append(dict(r.timings, wall=time.perf_counter() - t0))
        return r, {k: median([x[k] for x in runs]) for k in runs[0]}
    finally:
        c.close()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="fig02")
    ap.add_argument("--size", type=int, default=160)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--tasks", type=int, default=16)
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--method", default="PT", help="PT, ACP, A1-A3, B, CEL, IMAGE or FTV")
    ap.add_argument("--passes", type=int, default=32, help="FTV photon passes (20 000 photons each, 4 rays/px)")
    a = ap.parse_args()
    scene = load(a.scene, a.size, a.size * 3 // 4)
    st = Settings(method=a.method, samples=a.spp, seed=1, threads=1, ftv_rays_per_pixel=4, ftv_photons=20000,
                  ftv_iterations=a.passes, ftv_radius_schedule="PROBABILISTIC")
    render(scene, st)                                                   # kernels compiled / loaded
    one = []
    for _ in range(a.reps):
        t0 = time.perf_counter()
        ref = render(scene, st)
        one.append(time.perf_counter() - t0)
    t_one = median(one)
    print(f"# {machine()}")
    what = f"{a.spp} spp" if a.method != "FTV" else f"4 rays/px, {a.passes} x 20000 photons, PROBABILISTIC"
    print(f"# {a.scene} {scene.width}x{scene.height}, {a.method} {what}, {a.tasks} tiles, threads=1 per worker, "
          f"medians of {a.reps}")
    print(f"one process: {t_one:.2f} s")
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        for n in (1, 2):
            r, t = run_cluster(scene, st, n, a.tasks, a.reps, os.path.join(tmp, f"c{n}"))
            same = bool((r.image == ref.image).all())
            res[n] = t
            print(f"{n} worker(s): wall {t['wall']:.2f} s | " + " | ".join(
                f"{k} {v:.3f}" for k, v in t.items() if k != "wall") + f" | image == one process: {same}")
    s2 = res[1]["wall"] / res[2]["wall"]
    print(f"speed-up 2 workers over 1: {s2:.2f}x; over the one-process render: {t_one / res[2]['wall']:.2f}x")

    scene_bytes = len(pickle.dumps(scene, protocol=5))
    tile_bytes = (24 + 8) * scene.width * scene.height                  # Combined sums + counts, all rows
    c = res[1]["Connecting"]
    s_loop = res[1]["Shipping scene"]
    u = res[1]["Worker setup"]
    t = res[1]["Worker tracing"]
    m = res[1]["Merging"]
    w = max(0.0, res[1]["wall"] - c - s_loop - u - t - m)
    print(f"scene {scene_bytes / 1e6:.2f} MB pickled; one tile's result {tile_bytes / 1e6:.3f} MB")
    print("paper estimate, T(N) = c + N*s + u + w + t/N + m + tiles*r  (tiles = max(--tasks, 4N))")
    print(f"  c={c:.2f} s, s={s_loop:.3f} s (loopback) / {scene_bytes / GBIT:.3f} s (1 Gbit/s), u={u:.2f} s, w={w:.2f} s, "
          f"t={t:.2f} s, m={m:.3f} s, r={tile_bytes / GBIT * 1e3:.2f} ms (1 Gbit/s)")
    for k in (1, 100):
        print(f"  this frame with {k}x the samples (t x {k}):")
        T1 = c + s_loop + u + w + k * t + m
        for N in (1, 2, 4, 8, 16, 32, 64):
            tiles = max(a.tasks, 4 * N)
            TN = (c + N * max(s_loop, scene_bytes / GBIT) + u + w + k * t / N + m * tiles / a.tasks
                  + tiles * tile_bytes / GBIT)
            print(f"    N={N:3d}: T={TN:8.2f} s  speed-up {T1 / TN:6.2f}x")


if __name__ == "__main__":
    main()
