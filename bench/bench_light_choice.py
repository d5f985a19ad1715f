"""Light tree against selection ∝ power: efficiency of next-event estimation per scene.

    .venv/bin/python bench/bench_light_choice.py [--scenes fig02 lights64 fig10 fig12] [--size 128]
                                                 [--spp 8] [--seeds 4] [--reps 3]

For each scene, PT with the light tree (native/light_tree.py) and with every light chosen ∝ power
(light_tree.TREE_MIN raised past the scene's emitter count), interleaved: per render the process's
CPU seconds (time.process_time, all threads: the machine is shared) and, over `seeds` renders of
each, the mean per-pixel variance of the one-render estimate (Σ over seeds of (x − mean)² / (S − 1)).
Efficiency = 1 / (variance · time); printed: tree / power of time, variance and efficiency
(> 1: the tree pays).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import load, machine, median  # noqa: E402

from native import Settings, light_tree, render  # noqa: E402


def run(scene, spp, seed, tree):
    saved = light_tree.TREE_MIN
    light_tree.TREE_MIN = saved if tree else 1 << 30
    try:
        c0 = time.process_time()
        img = render(scene, Settings(method="PT", samples=spp, seed=seed, filter_type="BOX")).rgb
        return time.process_time() - c0, img.astype(np.float64)
    finally:
        light_tree.TREE_MIN = saved


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--scenes", nargs="+", default=["fig02", "lights64"])
    p.add_argument("--size", type=int, default=128)
    p.add_argument("--spp", type=int, default=8)
    p.add_argument("--seeds", type=int, default=4)
    a = p.parse_args()
    print(f"machine: {machine()}; load {os.getloadavg()[0]:.1f}")
    print(f"\n| scene | local emitters | CPU s tree / power | variance tree / power | efficiency tree / power |\n"
          f"|---|---|---|---|---|")
    for name in a.scenes:
        scene = load(name, a.size, a.size)
        run(scene, 1, 0, True)
        run(scene, 1, 0, False)                                       # warm-up
        t = {True: [], False: []}
        imgs = {True: [], False: []}
        for s in range(a.seeds):
            for tree in (True, False):
                dt, img = run(scene, a.spp, 100 + s, tree)
                t[tree].append(dt)
                imgs[tree].append(img)
        var = {k: float(np.mean(np.var(np.stack(v), axis=0, ddof=1))) for k, v in imgs.items()}
        rt = median([x / y for x, y in zip(t[True], t[False])])
        rv = var[True] / max(var[False], 1e-300)
        from native.integrators import path
        ctx = path.Context(scene, Settings().validated())
        n_local = len(light_tree._emitter_bounds(ctx.lights))
        ctx.close()
        print(f"| {name} | {n_local} | {rt:.3f} | {rv:.3f} | **{1 / (rt * rv):.3f}** |", flush=True)
    print(f"\nload at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
