"""Cost of the comparison methods (§4.2 A1, A2, A3, B; §5.4 CEL, IMAGE) against PT.

    .venv/bin/python bench/bench_comparisons.py [--scene fig12] [--size 256] [--spp 16] [--reps 5]
                                                [--methods A1 A2 A3 B CEL IMAGE] [--threads 0] [--estimators]

Each rep renders PT and every method once, in that order (interleaved, one process, kernels
compiled by a 1-spp warm-up), so all see the same drift of the machine. Prints each method's
median time and the median of its per-rep ratio to that rep's PT (target ≤ 1.15, issue 15), in
wall-clock seconds and in the process's CPU seconds (time.process_time, all threads): on a machine
shared by many jobs the wall clock mostly measures the others, the CPU time the work done.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import time  # noqa: E402

from common import load, machine, median  # noqa: E402

from native import Settings, render  # noqa: E402

METHODS = ("A1", "A2", "A3", "B", "CEL", "IMAGE")


def estimators(scene, methods, reps):
    """--estimators: each method's estimate alone on one 65 536-path chunk (sample 0 onwards of
    every pixel), one thread, CPU seconds of the calling thread (time.thread_time: embree and the
    kernels run on it), the methods in turn per rep; the film and the finish are not timed."""
    import numpy as np
    from native.integrators import path, registry, warmup
    warmup.ensure()
    ctx = path.Context(scene, Settings(samples=16, seed=0, threads=1).validated())
    j = np.arange(1 << 16)
    n = scene.width * scene.height
    pixel, index = j % n, (j // n).astype(np.uint32)
    order = ["PT"] + list(methods)
    cpu = {m: [] for m in order}
    try:
        for m in order:
            registry.per_sample(m).estimate(ctx, pixel, index)                   # first call: buffers
        for _ in range(reps):
            for m in order:
                t0 = time.thread_time()
                registry.per_sample(m).estimate(ctx, pixel, index)
                cpu[m].append(time.thread_time() - t0)
    finally:
        ctx.close()
    print(f"\n## Estimators alone against PT's (65 536 paths, 1 thread, {reps} interleaved reps; load at the end "
          f"{os.getloadavg()[0]:.1f})\n")
    print("| method | CPU s (min) | CPU / PT (ratio of minima) | CPU / PT (median of per-rep ratios) |\n|---|---|---|---|")
    for m in order:
        r = median([t / p for t, p in zip(cpu[m], cpu["PT"])])
        print(f"| {m} | {min(cpu[m]):.4f} | **{min(cpu[m]) / min(cpu['PT']):.3f}** | {r:.3f} |")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--scene", default="fig12")
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--spp", type=int, default=16)
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--methods", nargs="+", default=list(METHODS))
    p.add_argument("--threads", type=int, default=0, help="render threads (0: one per core)")
    p.add_argument("--estimators", action="store_true", help="time the estimators alone (see `estimators`)")
    a = p.parse_args()
    print(f"machine: {machine()}; load {os.getloadavg()[0]:.1f}")
    scene = load(a.scene, a.size, a.size)
    if a.estimators:
        return estimators(scene, a.methods, a.reps)
    st = Settings(samples=a.spp, seed=0, threads=a.threads)
    order = ["PT"] + list(a.methods)
    for m in order:
        render(scene, dataclasses.replace(st, method=m, samples=1))   # warm-up (JIT, BVH)
    times = {m: [] for m in order}
    cpu = {m: [] for m in order}
    for _ in range(a.reps):
        for m in order:
            t0, c0 = time.perf_counter(), time.process_time()
            render(scene, dataclasses.replace(st, method=m))
            times[m].append(time.perf_counter() - t0)
            cpu[m].append(time.process_time() - c0)
    print(f"\n## Comparison methods against PT ({a.scene}, {a.size}², {a.spp} spp, {a.reps} interleaved reps, "
          f"{a.threads or 'all'} thread(s); load at the end {os.getloadavg()[0]:.1f})\n")
    print("| method | wall s (median) | wall / PT | CPU s (median) | CPU / PT (median of per-rep ratios) | CPU runs |\n"
          "|---|---|---|---|---|---|")
    for m in order:
        r = median([t / p for t, p in zip(times[m], times["PT"])])
        rc = median([t / p for t, p in zip(cpu[m], cpu["PT"])])
        print(f"| {m} | {median(times[m]):.2f} | {r:.3f} | {median(cpu[m]):.2f} | **{rc:.3f}** | "
              f"{', '.join(f'{t:.2f}' for t in cpu[m])} |")


if __name__ == "__main__":
    main()
