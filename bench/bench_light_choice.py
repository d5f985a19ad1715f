"""Next-event estimation's choice of light: efficiency of two choices per scene.

    .venv/bin/python bench/bench_light_choice.py [--compare tree|weight] [--scenes fig02 lights64 fig10 fig12]
                                                 [--size 128] [--spp 8] [--seeds 4] [--ref-spp 0]

--compare tree (default): PT with the light tree (native/light_tree.py) against every light
chosen flat by LightSet.nee_weight (light_tree.TREE_MIN raised past the scene's emitter count).
--compare weight: NEE by nee_weight (Cycles' light-tree energies: the irradiance an emitter can
give, native/lights.py) against NEE by the photons' power (nee_weight patched to `power`; a
constant world is left out of NEE in both, as Cycles).
Interleaved: per render the process's CPU seconds (time.process_time, all threads: the machine
is shared) and, over `seeds` renders of each, the mean per-pixel variance of the one-render
estimate (Σ over seeds of (x − mean)² / (S − 1)), and its median over pixels (fireflies move
the mean). Efficiency = 1 / (variance · time); printed: A / B of time, variance and efficiency
(> 1: A pays), the ratio of the two mean images' means (both unbiased: 1 within noise), and
fireflies: how many renders of each have a pixel (luminance) above FIREFLY × the mean image's
brightest.
--ref-spp N > 0: also each render's RMSE against a Cycles reference of N spp (tests/cycles_ref.py,
cached; bench_cycles.py's bounce limits, for both), median over seeds, A / B.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import load, machine, median  # noqa: E402

from native import Settings, light_tree, lights, render  # noqa: E402
from native.metrics import rmse  # noqa: E402

MODES = {"tree": ("tree", "flat"), "weight": ("nee_weight", "power")}
FIREFLY = 1.5


def run(scene, spp, seed, mode, **bounces):
    """(CPU s, image (H, W, 3) float64) of PT with NEE's choice `mode` (MODES' names)."""
    saved_min, saved_factor = light_tree.TREE_MIN, lights._nee_factor
    if mode == "flat":
        light_tree.TREE_MIN = 1 << 30
    if mode == "power":
        lights._nee_factor = lambda kind: np.ones(len(kind) + 2)
    try:
        c0 = time.process_time()
        img = render(scene, Settings(method="PT", samples=spp, seed=seed, filter_type="BOX", **bounces)).rgb
        return time.process_time() - c0, img.astype(np.float64)
    finally:
        light_tree.TREE_MIN, lights._nee_factor = saved_min, saved_factor


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--compare", choices=sorted(MODES), default="tree")
    p.add_argument("--scenes", nargs="+", default=["fig02", "lights64"])
    p.add_argument("--size", type=int, default=128)
    p.add_argument("--spp", type=int, default=8)
    p.add_argument("--seeds", type=int, default=4)
    p.add_argument("--ref-spp", type=int, default=0)
    a = p.parse_args()
    A, B = MODES[a.compare]
    print(f"machine: {machine()}; load {os.getloadavg()[0]:.1f}")
    print(f"\n| scene | local emitters | CPU s {A} / {B} | variance {A} / {B} | efficiency {A} / {B} "
          f"| median-pixel variance {A} / {B} | mean {A} / {B} | RMSE vs Cycles {A} / {B} | fireflies {A} / {B} |\n"
          f"|---|---|---|---|---|---|---|---|---|")
    for name in a.scenes:
        scene = load(name, a.size, a.size)
        ref, bounces = None, {}
        if a.ref_spp > 0:
            from bench_cycles import BOUNCES
            from common import blend_path
            from tests.cycles_ref import render_cycles
            bounces = BOUNCES
            ref = render_cycles(blend_path(name), scene.width, scene.height, a.ref_spp, seed=1000, max_bounces=8,
                                diffuse=4, glossy=4, transmission=8)
        run(scene, 1, 0, A, **bounces)
        run(scene, 1, 0, B, **bounces)                                # warm-up
        t = {A: [], B: []}
        imgs = {A: [], B: []}
        for s in range(a.seeds):
            for mode in (A, B):
                dt, img = run(scene, a.spp, 100 + s, mode, **bounces)
                t[mode].append(dt)
                imgs[mode].append(img)
        var = {k: float(np.mean(np.var(np.stack(v), axis=0, ddof=1))) for k, v in imgs.items()}
        mvar = {k: float(np.median(np.var(np.stack(v), axis=0, ddof=1).mean(axis=-1))) for k, v in imgs.items()}
        err = {k: median([rmse(x, ref) for x in v]) for k, v in imgs.items()} if ref is not None else None
        rt = median([x / y for x, y in zip(t[A], t[B])])
        rv = var[A] / max(var[B], 1e-300)
        top = FIREFLY * max(float(np.mean(np.stack(v), axis=0).mean(axis=-1).max()) for v in imgs.values())
        ff = {k: sum(int(x.mean(axis=-1).max() > top) for x in v) for k, v in imgs.items()}
        rm = float(np.mean(imgs[A])) / max(float(np.mean(imgs[B])), 1e-300)
        from native.integrators import path
        ctx = path.Context(scene, Settings().validated())
        n_local = len(light_tree._emitter_bounds(ctx.lights))
        ctx.close()
        re = f"{err[A]:.4f} / {err[B]:.4f} = {err[A] / err[B]:.3f}" if err else "—"
        print(f"| {name} | {n_local} | {rt:.3f} | {rv:.3f} | **{1 / (rt * rv):.3f}** | {mvar[A] / mvar[B]:.3f} "
              f"| {rm:.4f} | {re} | {ff[A]} / {ff[B]} |", flush=True)
    print(f"\nload at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
