"""Where PT's time goes, per phase, in several checkouts: single-thread CPU seconds of one radiance call.

    .venv/bin/python bench/pt_phases.py [--scenes fig12,fig10,fig12:acp] [--reps 9] [--size 128x128] [--white]
                                        DIR0 DIR1 [DIR2 ...]

One worker process per checkout (its own `native`), each rendering the same 131 072 camera paths
(two of PT's 65 536-path chunks, pixels of the 128² export or --size's, sample indices 7..) of each scene with
path.radiance on one thread (threads=1: embree and the kernels run on the calling thread, so
time.thread_time is the whole CPU cost, page faults included, and the other processes of a shared
machine change it far less than wall time). Every kernel call through kernels.sched.run and every
embree query is timed by name; "python" is the rest (the driver, allocations, numpy glue). The
workers take turns per repetition, the order rotated. Prints per phase the minimum over the
repetitions and the median of the per-repetition ratios to DIR0, and whether each radiance equals
the worker's first one (determinism). A scene named `fig12:acp` times ACP's estimate
(path.radiance_acp, the scene's own remapping objects, with --white bench_acp's white ramps) instead of PT's.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import numpy as np

from common import load_average

WORKER = r'''
import collections, json, os, sys, time
sys.path.insert(0, os.getcwd())
sys.path.insert(0, os.path.join(os.getcwd(), "bench"))
import numpy as np
from common import load
from native import Remap, Settings, kernels, tracer
from native.integrators import path
from native.kernels import sched

BOUNCES = dict(max_bounces=8, diffuse_bounces=4, glossy_bounces=4, transmission_bounces=8)
T = collections.defaultdict(float)
run = sched.run


def timed_run(kernel, n, *a, **kw):
    t0 = time.thread_time()
    r = run(kernel, n, *a, **kw)
    T["k:" + kernel.__name__] += time.thread_time() - t0
    return r


for mod in [m for name, m in sys.modules.items() if name.startswith("native") and m is not None]:
    for attr in dir(mod):
        if getattr(mod, attr, None) is run:
            setattr(mod, attr, timed_run)
for query in ("intersect", "occluded"):
    def timed(self, *a, _q=getattr(tracer.Tracer, query), _n=query, **kw):
        t0 = time.thread_time()
        r = _q(self, *a, **kw)
        T["embree:" + _n] += time.thread_time() - t0
        return r
    setattr(tracer.Tracer, query, timed)
W, H = (int(v) for v in sys.argv[1].split("x"))
contexts = {}
for line in sys.stdin:
    name = line.strip()
    scene, _, method = name.partition(":")
    estimate = path.radiance_acp if method == "acp" else path.radiance
    if name not in contexts:
        sc = load(scene, W, H)
        if sys.argv[2] == "white":
            for o in sc.objects:
                if o.remap.enabled:
                    o.remap = Remap(enabled=True, ramp=np.ones((2, 3), np.float32), y_min=0, y_max=1, w_min=0)
        ctx = path.Context(sc, Settings(samples=64, filter_type="BOX", threads=1, seed=0, **BOUNCES))
        j = np.arange(2 * 65536)
        pixel, index = j % (W * H), j // (W * H) + 7
        contexts[name] = (ctx, pixel, index, estimate(ctx, pixel, index))
    ctx, pixel, index, first = contexts[name]
    kernels.set_threads(1)
    T.clear()
    t0 = time.thread_time()
    L = estimate(ctx, pixel, index)
    T["total"] = time.thread_time() - t0
    T["python"] = T["total"] - sum(v for k, v in T.items() if k.startswith(("k:", "embree:")))
    T["same"] = float(np.array_equal(L, first))
    print(json.dumps(T), flush=True)
'''


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dirs", nargs="+")
    ap.add_argument("--scenes", default="fig12,fig10")
    ap.add_argument("--reps", type=int, default=9)
    ap.add_argument("--size", default="128x128", help="the export's WxH (the paths are the first 131 072 of it)")
    ap.add_argument("--white", action="store_true", help="white ramps on the remapping objects (bench_acp's)")
    a = ap.parse_args()
    names = a.scenes.split(",")
    args = [a.size, "white" if a.white else "own"]
    workers = [subprocess.Popen([sys.executable, "-c", WORKER] + args, cwd=os.path.abspath(d), text=True,
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE) for d in a.dirs]
    res = {n: [[] for _ in a.dirs] for n in names}
    loads = []
    try:
        for rep in range(a.reps):
            for n in names:
                order = list(range(len(a.dirs)))
                order = order[rep % len(order):] + order[:rep % len(order)]
                for s in order:
                    workers[s].stdin.write(n + "\n")
                    workers[s].stdin.flush()
                    res[n][s].append(json.loads(workers[s].stdout.readline()))
                loads.append(load_average())
                print(f"rep {rep} {n} " + " ".join(f"{res[n][s][-1]['total']:.3f}" for s in range(len(a.dirs))) +
                      f"   load {loads[-1]:.1f}", flush=True)
    finally:
        for w in workers:
            w.stdin.close()
            w.wait()
    print(f"\nload {min(loads):.1f}-{max(loads):.1f}, {a.reps} repetitions; CPU s, min; ratio = median of ratios to "
          f"{a.dirs[0]}")
    for n in names:
        print(f"\n{n}: " + " | ".join(a.dirs))
        keys = sorted(set().union(*(r.keys() for side in res[n] for r in side)) - {"same"}) + ["same"]
        for k in keys:
            base = np.array([r.get(k, 0.0) for r in res[n][0]])
            row = f"  {k:18s} {base.min():8.4f}"
            for s in range(1, len(a.dirs)):
                x = np.array([r.get(k, 0.0) for r in res[n][s]])
                ratio = np.median(x / base) if (base > 0).all() else float("nan")
                row += f" | {x.min():8.4f} ({ratio:.3f})"
            print(row)


if __name__ == "__main__":
    main()
