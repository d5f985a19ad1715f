"""FTV's initial gather radius and direct-light samples: which defaults converge the Table 1
scenes in the paper's budgets.

    .venv/bin/python bench/bench_ftv_radius.py [--scale 0.25] [--radii 0.01,0.02,0.05,0.1] [--seeds 2]
    .venv/bin/python bench/bench_ftv_radius.py --radii 0.05 --direct-samples 0,4,16,64   # NEE or photons
    .venv/bin/python bench/bench_ftv_radius.py --scenes fig02,fig13 --budget 16,20000,100 ...  # other scenes
    .venv/bin/python bench/bench_ftv_radius.py --radii 0.05 --schedules PROGRESSIVE,PROBABILISTIC  # radius schedules

For each of the sample scenes fig10, fig11, fig12 (sample_blends/*.blend, exported through the
add-on, at Table 1's size × --scale) FTV runs with Table 1's rays per pixel, photons per pass and
passes (α = 0.6) at each relative initial radius (fraction of the remapping object's bounding-box
diagonal, `ftv_radius_relative`), --seeds seeds each. Error: RMSE on the remapping objects' pixels
against a reference FTV render of the same scene with 8× the passes at the smallest radius of the
list (8× the passes shrink its radius to about two thirds of the smallest candidate's final one: PPM's bias falls with
the radius, Hachisuka et al. 2008), averaged over two reference seeds; the two reference halves give
the reference's own noise, printed beside. Prints a markdown table (mean RMSE ± s.d. over seeds),
with the texture fidelity (share of remapping pixels on the ramp) and the two-colour boundary
width of the same renders (bench/eval_lib/measures.py; means over seeds).

--direct-samples: each radius also runs with those `ftv_direct_samples` (0: all light from
photons, the paper's method; M > 0: the direct light by M light samples per vertex, photons for
the indirect light). The reference then takes --ref-direct-samples (default 4 × the largest M):
both forms converge to the same radiance, and next-event estimation has no radius bias in the
direct part, so the NEE reference is the closer of the two to the limit.

--schedules: each candidate also runs with those `ftv_radius_schedule` values (PROGRESSIVE: the
paper's PPM; PROBABILISTIC: Knaus & Zwicker 2011, independent passes, what a cluster can split),
at the same passes (a pass costs the same in both: the same photons and the same gather kernel;
the times are printed). With more than one schedule the reference's two halves are one of each,
so both converge to it alike.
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



def ftv(scene, rpp, photons, iters, rel, seed, direct=0, schedule="PROGRESSIVE"):
    """One FTV render: (rgb (H, W, 3) float64, seconds)."""
    st = Settings(method="FTV", ftv_rays_per_pixel=rpp, ftv_photons=photons, ftv_iterations=iters,
                  ftv_alpha=0.6, ftv_radius_relative=rel, seed=seed, ftv_direct_samples=direct,
                  ftv_radius_schedule=schedule)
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
    p.add_argument("--direct-samples", default="0", help="ftv_direct_samples values to compare")
    p.add_argument("--budget", help="rays per pixel,photons,passes for every scene instead of Table 1's "
                                    "(needed for scenes Table 1 does not list, e.g. fig02, fig13: 512 px wide)")
    p.add_argument("--ref-direct-samples", type=int, help="the reference's (default: 4 × the largest)")
    p.add_argument("--schedules", default="PROGRESSIVE", help="ftv_radius_schedule values to compare")
    a = p.parse_args()
    schedules = a.schedules.split(",")
    radii = [float(x) for x in a.radii.split(",")]
    directs = [int(x) for x in a.direct_samples.split(",")]
    ref_direct = a.ref_direct_samples if a.ref_direct_samples is not None else 4 * max(directs)
    print(f"machine: {machine()}", flush=True)
    rows = []
    for name in a.scenes.split(","):
        if a.budget:
            rpp, photons, iters = (int(x) for x in a.budget.split(","))
            native = load(name)
            w, h = 512, round(512 * native.height / native.width)
        else:
            cfg = TABLE1[name]
            (w, h), rpp, photons, iters = cfg["res"], cfg["rpp"], cfg["photons"], cfg["iterations"]
        scene = load(name, max(8, int(w * a.scale)), max(8, int(h * a.scale)))
        ids = measures.object_ids(scene)
        mask = measures.remap_mask(scene, ids)
        halves = [ftv(scene, rpp, photons, iters * a.ref_factor, min(radii), 100 + s, ref_direct,
                      schedules[s % len(schedules)])[0] for s in range(2)]
        ref = 0.5 * (halves[0] + halves[1])
        ref_noise = 0.5 * rmse(halves[0], halves[1], mask)
        print(f"{name}: reference done, noise {ref_noise:.4f}", flush=True)
        # Interleaved over the candidates, seed by seed (the machine drifts).
        errs = {(rel, dm, sc): [] for rel in radii for dm in directs for sc in schedules}
        times, fid, blur = ({k: [] for k in errs} for _ in range(3))
        for s in range(a.seeds):
            for key in errs:
                img, dt = ftv(scene, rpp, photons, iters, key[0], s, key[1], key[2])
                errs[key].append(rmse(img, ref, mask))
                times[key].append(dt)
                fid[key].append(measures.fidelity(img, scene, ids)["share"])
                blur[key].append(measures.boundary_width(img, scene, ids))
        for key, e in errs.items():
            rel, dm, sc = key
            b = [x for x in blur[key] if np.isfinite(x)]
            rows.append((name, rel, dm, sc, float(np.mean(e)), float(np.std(e)), float(np.median(times[key])),
                         ref_noise, float(np.mean(fid[key])), float(np.mean(b)) if b else float("nan")))
            print(f"  r_rel {rel:5.3f} direct {dm:3d} {sc}: RMSE remap px {rows[-1][4]:.4f} ± {rows[-1][5]:.4f}, "
                  f"{rows[-1][6]:.1f} s, fidelity {rows[-1][8]:.3f}, boundary {rows[-1][9]:.2f} px", flush=True)
    print(f"\n## FTV initial radius and direct samples at Table 1 budgets ({a.scale:g} × Table 1 size, "
          f"{a.seeds} seeds; reference: {a.ref_factor}× passes, radius {min(radii):g}, direct samples {ref_direct})\n")
    print("| scene | ftv_radius_relative | ftv_direct_samples | ftv_radius_schedule | RMSE remap px (mean ± s.d.) | "
          "s (median) | reference noise | fidelity | boundary px |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, rel, dm, sc, m, sd, t, rn, f, w in rows:
        print(f"| {name} | {rel:g} | {dm} | {sc} | {m:.4f} ± {sd:.4f} | {t:.1f} | {rn:.4f} | {f:.3f} | "
              f"{'–' if not np.isfinite(w) else f'{w:.2f}'} |")


if __name__ == "__main__":
    main()
