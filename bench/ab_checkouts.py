"""Before / after: the renderer's time in two checkouts, on the workloads of the other benchmarks.

    .venv/bin/python bench/ab_checkouts.py BEFORE_DIR AFTER_DIR [--reps 3] [--ftv-scale 0.5]
                                           [--only acp,ftv,cycles,kernel] [--fresh]

One worker process per checkout (its own `native`, kernels compiled or loaded and every scene
rendered once before timing; --fresh: a new pair of workers for every run, so no run inherits
another's memory), driven in turn: for each repetition and workload, before then after, so both
see the same drift of the shared machine. Prints per workload the medians and the
median of the per-pair ratios after / before, of wall time and of the worker's CPU time (all its
threads; less disturbed by the other processes of a shared machine than wall time). The load
average is printed beside each run.
Workloads (the render() call, as the benchmarks time it):
  acp_pt, acp_acp   bench_acp.py's cost: fig04 at 960×540, 16 spp, white ramp
  ftv_<scene>       bench_ftv.py's Table 1 settings (fig10, fig11, fig12) at --ftv-scale × 512²
  cycles_<scene>    bench_cycles.py's side of ours: PT at 256², 32 spp (the ladder's middle), its bounces
  kernel_<scene>    bench_kernel.py's side of ours: PT at 128², 64 spp (fig02, fig10, fig12)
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
import dataclasses, json, os, sys, time
sys.path.insert(0, os.getcwd())
sys.path.insert(0, os.path.join(os.getcwd(), "bench"))
import numpy as np
from common import load
from native import Remap, Settings, render

BOUNCES = dict(max_bounces=8, diffuse_bounces=4, glossy_bounces=4, transmission_bounces=8)
TABLE1 = {"fig10": (4, 20000, 100), "fig11": (16, 20000, 100), "fig12": (16, 1000, 200)}
FTV_SCALE = float(sys.argv[1])
jobs = {}


def acp_scene():
    s = load("fig04", 960, 540)
    for o in s.objects:
        if o.remap.enabled:
            o.remap = Remap(enabled=True, ramp=np.ones((2, 3), np.float32), y_min=0, y_max=1, w_min=0)
    return s


for m in ("PT", "ACP"):
    jobs["acp_" + m.lower()] = (acp_scene, Settings(method=m, samples=16, seed=0))
for name, (rpp, photons, its) in TABLE1.items():
    r = int(round(512 * FTV_SCALE))
    jobs["ftv_" + name] = ((lambda n=name, r=r: load(n, r, r)),
                           Settings(method="FTV", ftv_rays_per_pixel=rpp, ftv_photons=photons, ftv_iterations=its,
                                    seed=0))
for name in ("fig12", "fig10"):
    jobs["cycles_" + name] = ((lambda n=name: load(n, 256, 256)),
                              Settings(samples=32, filter_type="BOX", threads=2, seed=0, **BOUNCES))
for name in ("fig02", "fig10", "fig12"):
    jobs["kernel_" + name] = ((lambda n=name: load(n, 128, 128)),
                              Settings(samples=64, filter_type="BOX", threads=2, seed=0, **BOUNCES))
scenes = {}
for line in sys.stdin:
    name = line.strip()
    make, st = jobs[name]
    if name not in scenes:
        scenes[name] = make()
        render(scenes[name], dataclasses.replace(st, samples=1, ftv_iterations=1))     # compile / load, BVH
    t0, c0 = time.perf_counter(), time.process_time()
    render(scenes[name], st)
    print(json.dumps({"name": name, "seconds": time.perf_counter() - t0, "cpu": time.process_time() - c0}), flush=True)
'''


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--ftv-scale", type=float, default=0.5)
    ap.add_argument("--only", default="acp,ftv,cycles,kernel")
    ap.add_argument("--fresh", action="store_true", help="new worker processes for every run")
    a = ap.parse_args()
    groups = a.only.split(",")
    names = [n for n in ("acp_pt", "acp_acp", "ftv_fig10", "ftv_fig11", "ftv_fig12", "cycles_fig12", "cycles_fig10",
                         "kernel_fig02", "kernel_fig10", "kernel_fig12") if n.split("_")[0] in groups]
    dirs = {"before": a.before, "after": a.after}

    def start(side):
        return subprocess.Popen([sys.executable, "-c", WORKER, str(a.ftv_scale)], cwd=os.path.abspath(dirs[side]),
                                text=True, stdin=subprocess.PIPE, stdout=subprocess.PIPE)

    def stop(w):
        w.stdin.close()
        w.wait()

    workers = {} if a.fresh else {side: start(side) for side in dirs}
    times = {n: {"before": [], "after": []} for n in names}
    cpu = {n: {"before": [], "after": []} for n in names}
    try:
        for rep in range(a.reps):
            for n in names:
                for side in ("before", "after"):
                    w = start(side) if a.fresh else workers[side]
                    w.stdin.write(n + "\n")
                    w.stdin.flush()
                    r = json.loads(w.stdout.readline())
                    t = r["seconds"]
                    if a.fresh:
                        stop(w)
                    times[n][side].append(t)
                    cpu[n][side].append(r["cpu"])
                    print(f"rep {rep} {n:14s} {side:6s} {t:8.2f} s  cpu {r['cpu']:8.2f} s   load {load_average():.1f}",
                          flush=True)
    finally:
        for w in workers.values():
            stop(w)
    print("\n| workload | before (median s) | after (median s) | after / before (median of pairs) | pairs "
          "| CPU after / before (median of pairs) |")
    print("|---|---|---|---|---|---|")
    for n in names:
        b, f = np.array(times[n]["before"]), np.array(times[n]["after"])
        cb, cf = np.array(cpu[n]["before"]), np.array(cpu[n]["after"])
        print(f"| {n} | {np.median(b):.2f} | {np.median(f):.2f} | {np.median(f / b):.3f} | "
              f"{', '.join(f'{x:.2f}' for x in f / b)} | {np.median(cf / cb):.3f} |")
    print(json.dumps({"seconds": times, "cpu": cpu}))


if __name__ == "__main__":
    main()
