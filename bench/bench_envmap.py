"""World map importance sampling against uniform sampling of the same map, at equal time.

    .venv/bin/python bench/bench_envmap.py [--size 80x60] [--spp 32] [--seeds 4] [--rounds 2]

The scene is tests/bpy_scripts/env_world.py's (floor, a diffuse and a rough metal sphere, lit only
by a 64 × 32 HDR sky with a small sun), exported once. Each round renders PT with `--seeds`
seeds under each sampling, interleaved: "importance" is the map's own distribution
(native/envmap.py: ∝ mean(L) sin θ per pixel, MIS with BSDF sampling); "uniform" samples next-event
directions uniformly on the sphere (the same map for the radiance, the same MIS). Noise is the
per-pixel variance across the seeds, averaged over the image relative to the mean's square;
efficiency is 1 / (noise × seconds per render), so the ratio is the speed-up at equal error.
"""
from __future__ import annotations

import argparse
import functools
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from common import ROOT, machine


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="80x60")
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args()
    w, h = (int(x) for x in a.size.split("x"))
    from native import Scene, Settings, envmap, render
    tmp = tempfile.mkdtemp()
    blend, out = os.path.join(tmp, "env.blend"), os.path.join(tmp, "env.npz")
    subprocess.run([sys.executable, os.path.join(ROOT, "tests", "bpy_scripts", "env_world.py"), blend, str(w), str(h)],
                   check=True, capture_output=True)
    subprocess.run([sys.executable, "-m", "gistyle_addon.export.to_file", blend, out], check=True, cwd=ROOT,
                   capture_output=True)
    scene = Scene.load(out)
    pack = envmap.pack

    def run(uniform, seed):
        envmap.pack = functools.partial(pack, uniform=uniform)
        try:
            t0 = time.perf_counter()
            img = render(scene, Settings(method="PT", samples=a.spp, seed=seed, filter_type="BOX")).rgb
            return img.astype(np.float64), time.perf_counter() - t0
        finally:
            envmap.pack = pack

    run(False, 99)                      # compile / warm up
    stats = {False: ([], []), True: ([], [])}
    for r in range(a.rounds):
        for uniform in (False, True):
            for s in range(a.seeds):
                img, t = run(uniform, 1000 * r + s)
                stats[uniform][0].append(img)
                stats[uniform][1].append(t)
    load = os.getloadavg()[0]
    print(f"# {machine()}, load {load:.1f}; {w}x{h}, {a.spp} spp, {a.seeds} seeds x {a.rounds} rounds")
    eff = {}
    for uniform in (False, True):
        imgs, times = stats[uniform]
        imgs = np.stack(imgs).reshape(a.rounds, a.seeds, h, w, 3)
        noise = float(np.mean([x.var(axis=0, ddof=1).mean() / x.mean() ** 2 for x in imgs]))
        sec = float(np.median(times))
        eff[uniform] = 1.0 / (noise * sec)
        print(f"{'uniform' if uniform else 'importance':10s}: relative variance {noise:.3e}, {sec:.2f} s per render, "
              f"mean {np.stack(imgs).mean():.4f}")
    print(f"speed-up at equal error (importance / uniform): {eff[False] / eff[True]:.2f}")


if __name__ == "__main__":
    main()
