"""FTV's initial gather radius: which default converges the Table 1 scenes in the paper's budgets.

    .venv/bin/python bench/bench_ftv_radius.py [--scale 0.25] [--radii 0.01,0.02,0.05,0.1] [--seeds 2]

For each of the sample scenes fig10, fig11, fig12 (sample_blends/*.blend, exported through the
add-on, at Table 1's size × --scale) FTV runs with Table 1's rays per pixel, photons per pass and
passes (α = 0.6) at each relative initial radius (fraction of the remapping object's bounding-box
diagonal, `ftv_radius_relative`), --seeds seeds each. Error: RMSE on the remapping objects' pixels
against a reference FTV render of the same scene with 8× the passes at the smallest radius of the
list (8× the passes shrink its radius to about two thirds of the smallest candidate's final one: PPM's bias falls with
the radius, Hachisuka et al. 2008), averaged over two reference seeds; the two reference halves give
the reference's own noise, printed beside. Prints a markdown table (mean RMSE ± s.d. over seeds).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_ftv import TABLE1  # noqa: E402
from common import ROOT, load, machine  # noqa: E402

sys.path.insert(0, ROOT)
from eval_lib import measures  # noqa: E402

from native import Settings, render  # noqa: E402
from native.metrics import rmse  # noqa: E402



def ftv(scene, rpp, photons, iters, rel, seed):
    st = Settings(method="FTV", ftv_rays_per_pixel=rpp, ftv_photons=photons, ftv_iterations=iters,
                  ftv_alpha=0.6, ftv_radius_relative=rel, seed=seed)
    t0 = time.perf_counter()
    r = render(scene, st)
    return r.rgb.astype(np.float64), time.perf_counter() - t0


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--scenes", default="fig10,fig11,fig12")
    p.add_argument("--scale", type=float, default=0.25)
    p.add_argument("--radii", default="0.01,0.02,0.05,0.1")
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--ref-factor", type=int, default=8, help="reference passes = Table 1's × this")
    a = p.parse_args()
    radii = [float(x) for x in a.radii.split(",")]
    print(f"machine: {machine()}", flush=True)
    rows = []
    for name in a.scenes.split(","):
        cfg = TABLE1[name]
        (w, h), rpp, photons, iters = cfg["res"], cfg["rpp"], cfg["photons"], cfg["iterations"]
        scene = load(name, max(8, int(w * a.scale)), max(8, int(h * a.scale)))
        mask = measures.remap_mask(scene, measures.object_ids(scene))
        halves = [ftv(scene, rpp, photons, iters * a.ref_factor, min(radii), 100 + s)[0] for s in range(2)]
        ref = 0.5 * (halves[0] + halves[1])
        ref_noise = 0.5 * rmse(halves[0], halves[1], mask)
        print(f"{name}: reference done, noise {ref_noise:.4f}", flush=True)
        for rel in radii:
            errs, times = [], []
            for s in range(a.seeds):
                img, dt = ftv(scene, rpp, photons, iters, rel, s)
                errs.append(rmse(img, ref, mask))
                times.append(dt)
            rows.append((name, rel, float(np.mean(errs)), float(np.std(errs)), float(np.median(times)), ref_noise))
            print(f"  r_rel {rel:5.3f}: RMSE remap px {rows[-1][2]:.4f} ± {rows[-1][3]:.4f}, "
                  f"{rows[-1][4]:.1f} s", flush=True)
    print(f"\n## FTV initial radius at Table 1 budgets ({a.scale:g} × Table 1 size, {a.seeds} seeds)\n")
    print("| scene | ftv_radius_relative | RMSE remap px (mean ± s.d.) | s (median) | reference noise |")
    print("|---|---|---|---|---|")
    for name, rel, m, sd, t, rn in rows:
        print(f"| {name} | {rel:g} | {m:.4f} ± {sd:.4f} | {t:.1f} | {rn:.4f} |")


if __name__ == "__main__":
    main()
