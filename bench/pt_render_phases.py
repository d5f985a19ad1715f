"""A whole PT render's CPU per phase, in several checkouts: the fixed cost per render and the serial part.

    .venv/bin/python bench/pt_render_phases.py [--scenes principled,fig12] [--spp 8] [--size 128] [--reps 7]
                                               DIR0 DIR1 [DIR2 ...]

One worker process per checkout (its own `native`) renders each scene with native.render as
bench/bench_cycles.py times it (box filter, its bounce limits, seed = the repetition), on one
thread (threads=1, so time.thread_time is the render's whole CPU cost and the other processes of a
shared machine change it far less than wall time). Each phase's time is its own, exclusive of the
phases inside it:
  render        native.render outside the integrator (the scene's copy, validation)
  Context       path.Context outside the tracer's set-up; tracer:init the tracer's set-up (embree's scene)
  run           progressive.run outside the phases below: the driver, numpy glue, the film
  k:<kernel>    every kernel through kernels.sched.run (split over the threads at threads > 1)
  k1:<kernel>   the calls of it below sched.run's serial_below rows (the calling thread's alone)
  embree        embree's ray queries where the tracer splits a batch in parts itself (tracer.Tracer._map,
                embreex's path: from 4096 rays on), embree1 the smaller ones
  other         the rest of Method.render (warm-up check, FilmContext)
"serial" is every phase but k:* and embree; "2-thread bound" = serial + (k:* + embree) / 2, the wall
time two free cores could reach with the parallel phases perfectly split. The workers take turns per
repetition; prints per phase the minimum over the repetitions and the median ratio to DIR0, and
whether each image equals the worker's first of that seed (determinism across repetitions: every
repetition renders seed 0 once more at the end).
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
import native
from native import Settings, render, tracer
from native.integrators import path, progressive
from native.kernels import sched

BOUNCES = dict(max_bounces=8, diffuse_bounces=4, glossy_bounces=4, transmission_bounces=8)
T = collections.defaultdict(float)
stack = []


def enter(name):
    now = time.thread_time()
    if stack:
        T[stack[-1][0]] += now - stack[-1][1]
    stack.append([name, now])


def leave():
    now = time.thread_time()
    name, t0 = stack.pop()
    T[name] += now - t0
    if stack:
        stack[-1][1] = now


def wrap(fn, name):
    def g(*a, **kw):
        enter(name(a) if callable(name) else name)
        try:
            return fn(*a, **kw)
        finally:
            leave()
    return g


run = sched.run


def timed_run(kernel, n, *a, **kw):
    # A call below its serial_below runs on the calling thread alone at any thread count.
    small = n < kw.get("serial_below", sched.SERIAL_BELOW)
    enter(("k1:" if small else "k:") + kernel.__name__)
    try:
        return run(kernel, n, *a, **kw)
    finally:
        leave()


for mod in [m for n, m in sys.modules.items() if n.startswith("native") and m is not None]:
    for attr in dir(mod):
        if getattr(mod, attr, None) is run:
            setattr(mod, attr, timed_run)
path.Context.__init__ = wrap(path.Context.__init__, "Context")
tracer.Tracer.__init__ = wrap(tracer.Tracer.__init__, "tracer:init")
if hasattr(tracer.Tracer, "_map"):
    tracer.Tracer._map = wrap(tracer.Tracer._map, lambda a: "embree" if a[2] >= 4096 else "embree1")
progressive.run = wrap(progressive.run, "run")
native.render = render = wrap(render, "render")
size, spp = int(sys.argv[1]), int(sys.argv[2])
scenes = {}
for line in sys.stdin:
    name, seed = line.split()
    seed = int(seed)
    if name not in scenes:
        scenes[name] = load(name, size, size)
        render(scenes[name], Settings(samples=1, filter_type="BOX", threads=1, **BOUNCES))   # warm-up
        scenes[name + ":first"] = {}
    T.clear()
    t0 = time.thread_time()
    enter("other")
    r = render(scenes[name], Settings(samples=spp, seed=seed, filter_type="BOX", threads=1, **BOUNCES))
    leave()
    T["total"] = time.thread_time() - t0
    first = scenes[name + ":first"].setdefault(seed, r.image)
    T["same"] = float(np.array_equal(r.image, first))
    print(json.dumps(T), flush=True)
'''


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dirs", nargs="+")
    ap.add_argument("--scenes", default="principled,fig12")
    ap.add_argument("--spp", type=int, default=8)
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--reps", type=int, default=7)
    a = ap.parse_args()
    names = a.scenes.split(",")
    workers = [subprocess.Popen([sys.executable, "-c", WORKER, str(a.size), str(a.spp)], cwd=os.path.abspath(d),
                                text=True, stdin=subprocess.PIPE, stdout=subprocess.PIPE) for d in a.dirs]
    res = {n: [[] for _ in a.dirs] for n in names}
    loads = []
    try:
        for rep in range(a.reps + 1):
            for n in names:
                order = list(range(len(a.dirs)))
                order = order[rep % len(order):] + order[:rep % len(order)]
                for s in order:
                    workers[s].stdin.write(f"{n} {rep if rep < a.reps else 0}\n")
                    workers[s].stdin.flush()
                    res[n][s].append(json.loads(workers[s].stdout.readline()))
                loads.append(load_average())
                print(f"rep {rep} {n} " + " ".join(f"{res[n][s][-1]['total']:.3f}" for s in range(len(a.dirs))) +
                      f"   load {loads[-1]:.1f}", flush=True)
    finally:
        for w in workers:
            w.stdin.close()
            w.wait()
    print(f"\nload {min(loads):.1f}-{max(loads):.1f}, {a.reps} repetitions, {a.size}², {a.spp} spp, one thread; "
          f"CPU ms, min; (ratio) = median of ratios to {a.dirs[0]}")
    for n in names:
        print(f"\n{n}: " + " | ".join(a.dirs))
        for side in res[n]:
            same = all(r["same"] for r in side)
            for r in side:
                par = sum(v for k, v in r.items() if k.startswith("k:") or k == "embree")
                r["parallel"], r["serial"] = par, r["total"] - par
                r["2-thread bound"] = r["serial"] + par / 2
                r.pop("same")
            side.append(same)
        keys = sorted(set().union(*(r.keys() for side in res[n] for r in side[:-1])) - {"total", "parallel", "serial", "2-thread bound"})
        for k in keys + ["parallel", "serial", "total", "2-thread bound"]:
            base = np.array([r.get(k, 0.0) for r in res[n][0][:-1]])
            row = f"  {k:22s} {1e3 * base.min():8.1f}"
            for s in range(1, len(a.dirs)):
                x = np.array([r.get(k, 0.0) for r in res[n][s][:-1]])
                ratio = np.median(x / base) if (base > 0).all() else float("nan")
                row += f" | {1e3 * x.min():8.1f} ({ratio:.3f})"
            print(row)
        print("  same image for seed 0: " + " | ".join(str(side[-1]) for side in res[n]))


if __name__ == "__main__":
    main()
