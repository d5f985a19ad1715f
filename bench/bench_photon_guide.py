"""FTV's photon emission, UNIFORM (the paper) against GUIDED (native/photon_guide.py), at equal budgets.

    .venv/bin/python bench/bench_photon_guide.py                      # fig10-fig13, 128² (fig13 128×64), Table 1
    .venv/bin/python bench/bench_photon_guide.py --scale 0.5 --seeds 5 --scenes fig13
    .venv/bin/python bench/bench_photon_guide.py --iterations-scale 0.25   # fewer photon passes than Table 1
    .venv/bin/python bench/bench_photon_guide.py --chart docs/photon_guide_width.png
    .venv/bin/python bench/bench_photon_guide.py --guided-passes 0.6   # GUIDED with 60 % of the passes (equal time)

Each scene: Table 1's rays per pixel, photons per pass and passes (bench_ftv.TABLE1; passes
times --iterations-scale) with the evaluation harness's settings (eval_lib/refcache.make_settings:
box filter, its bounce limits). Renders of the two emissions alternate, seed by seed, in this
process (time = total − compiling). The error is the harness's (eval_lib/measures.errors): the
RMSE over the remapping objects' pixels against FTV's own reference, the mean of two renders
(seeds REF_SEEDS) at --ref-rays × the rays per pixel and --ref-passes × the passes, emitted as
--ref-emission; the reference's own noise on those pixels (its half difference) is printed beside
it. "At equal time" scales the GUIDED RMSE by √(t_G / t_U) (conservative while the error falls
no faster than t^−½). The eye-path floor: the test's rays per pixel with the reference's photon
passes (seed 7): the error photons cannot remove; "photons' part" = √(RMSE² − floor²). Two-colour boundary width (measures.
boundary_width, 10–90 % in pixels) per render, with its reference's. References are cached in
.cache/photon_guide/ by scene, size and settings.
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import sys
import time

import numpy as np

_BENCH = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, _BENCH)
from common import ROOT, load, machine  # noqa: E402

sys.path.insert(0, ROOT)
from bench_ftv import TABLE1  # noqa: E402
from eval_lib import measures  # noqa: E402
from eval_lib.refcache import make_settings, scene_hash  # noqa: E402

from native import render  # noqa: E402

REF_SEEDS = (100_001, 100_002)


def settings(name, emission, seed, iterations_scale=1.0, rays=1, passes=1):
    c = TABLE1[name]
    budget = dict(ftv_rays_per_pixel=c["rpp"] * rays, ftv_photons=c["photons"],
                  ftv_iterations=max(1, int(round(c["iterations"] * iterations_scale)) * passes))
    return dataclasses.replace(make_settings("FTV", budget, seed), ftv_alpha=0.6, ftv_photon_emission=emission)


def reference(name, scene, a):
    sts = [settings(name, a.ref_emission, s, a.iterations_scale, a.ref_rays, a.ref_passes) for s in REF_SEEDS]
    key = hashlib.sha256(json.dumps([scene_hash(scene), [dataclasses.asdict(s) for s in sts]],
                                    sort_keys=True).encode()).hexdigest()[:20]
    path = os.path.join(ROOT, ".cache", "photon_guide", f"{name}_{scene.width}x{scene.height}_{key}.npz")
    if os.path.exists(path):
        z = np.load(path)
        return z["mean"], z["half"], float(z["seconds"])
    t0 = time.perf_counter()
    h = [render(scene, st).rgb.astype(np.float64) for st in sts]
    secs = time.perf_counter() - t0
    os.makedirs(os.path.dirname(path), exist_ok=True)
    np.savez(path, mean=(h[0] + h[1]) / 2, half=(h[0] - h[1]) / 2, seconds=secs)
    return (h[0] + h[1]) / 2, (h[0] - h[1]) / 2, secs


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default="fig10,fig11,fig12,fig13")
    ap.add_argument("--scale", type=float, default=0.25, help="resolution scale of Table 1's sizes")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--iterations-scale", type=float, default=1.0, help="photon passes × this (Table 1: 1)")
    ap.add_argument("--guided-passes", type=float, default=1.0,
                    help="GUIDED renders take this share of the passes (equal time: about t_U / t_G)")
    ap.add_argument("--ref-rays", type=int, default=4)
    ap.add_argument("--ref-passes", type=int, default=8)
    ap.add_argument("--ref-emission", default="GUIDED", choices=("UNIFORM", "GUIDED"))
    ap.add_argument("--no-floor", action="store_true", help="skip the eye-path floor's render")
    ap.add_argument("--chart", help="PNG: boundary width and error per scene, both emissions")
    ap.add_argument("--json", help="write the per-render rows here")
    ap.add_argument("--replot", help="the table and chart of a --json file's rows, without rendering")
    a = ap.parse_args()
    print(f"{machine()}; scale {a.scale}, {a.seeds} seeds, passes × {a.iterations_scale} (GUIDED × {a.guided_passes}), reference "
          f"{a.ref_rays}× rays, {a.ref_passes}× passes, {a.ref_emission}", flush=True)
    rows = []
    if a.replot:
        with open(a.replot) as f:
            rows = json.load(f)
    for name in ([] if a.replot else a.scenes.split(",")):
        res = TABLE1[name]["res"]
        scene = load(name, max(8, int(res[0] * a.scale)), max(8, int(res[1] * a.scale)))
        render(scene, settings(name, "GUIDED", 0, 0.02))               # warm-up: kernels compiled / loaded
        ref, half, ref_s = reference(name, scene, a)
        ids = measures.object_ids(scene)
        mask = measures.remap_mask(scene, ids)
        noise = float(np.sqrt(np.mean(half[mask] ** 2)))
        w_ref = measures.boundary_width(ref, scene, ids)
        # The eye paths' share of the error: the test's rays per pixel with the reference's photons.
        floor = float("nan") if a.no_floor else measures.errors(
            render(scene, settings(name, a.ref_emission, 7, a.iterations_scale, 1, a.ref_passes)).rgb, ref, mask)["rmse_mask"]
        for seed in range(a.seeds):
            order = ("UNIFORM", "GUIDED") if seed % 2 == 0 else ("GUIDED", "UNIFORM")
            for em in order:
                st = settings(name, em, seed, a.iterations_scale * (a.guided_passes if em == "GUIDED" else 1.0))
                t0 = time.perf_counter()
                r = render(scene, st)
                t = time.perf_counter() - t0 - r.timings.get("Compiling", 0.0)
                e = measures.errors(r.rgb, ref, mask)["rmse_mask"]
                rows.append(dict(scene=name, emission=em, seed=seed, seconds=t, rmse_mask=e,
                                 width=measures.boundary_width(r.rgb, scene, ids), width_ref=w_ref,
                                 noise_ref=noise, floor=floor, load=os.getloadavg()[0],
                                 photon_s=r.timings.get("Photon tracing", 0.0), gather_s=r.timings.get("Photon gather", 0.0)))
                print(f"{name} {em} seed {seed}: {t:.1f} s, RMSE remap px {e:.5f}, width {rows[-1]['width']:.2f} px, "
                      f"load {rows[-1]['load']:.1f}", flush=True)
        print(f"{name}: reference {ref_s:.0f} s, its noise on remap px {noise:.5f}, its boundary width {w_ref:.2f} px; "
              f"RMSE with the reference's photons at the test's rays {floor:.5f}", flush=True)
    print()
    print("| scene | size | RMSE remap px UNIFORM | GUIDED | GUIDED / UNIFORM | time G / U | G / U at equal time "
          "| eye-path floor | photons' part G / U | boundary width U / G / ref (px) | ref noise |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    summary = {}
    for name in a.scenes.split(","):
        R = {em: [x for x in rows if x["scene"] == name and x["emission"] == em] for em in ("UNIFORM", "GUIDED")}
        e = {em: float(np.sqrt(np.mean([x["rmse_mask"] ** 2 for x in R[em]]))) for em in R}
        tm = {em: float(np.median([x["seconds"] for x in R[em]])) for em in R}
        w = {em: float(np.nanmean([x["width"] for x in R[em]])) for em in R}
        nz, fl = R["UNIFORM"][0]["noise_ref"], R["UNIFORM"][0]["floor"]
        part = {em: np.sqrt(max(e[em] ** 2 - fl ** 2, 0.0)) for em in e}
        ratio, tr = e["GUIDED"] / e["UNIFORM"], tm["GUIDED"] / tm["UNIFORM"]
        res = TABLE1[name]["res"]
        summary[name] = dict(e=e, t=tm, w=w, w_ref=R["UNIFORM"][0]["width_ref"], noise=nz)
        print(f"| {name} | {int(res[0] * a.scale)}×{int(res[1] * a.scale)} | {e['UNIFORM']:.5f} | {e['GUIDED']:.5f} | "
              f"{ratio:.2f} | {tr:.2f} | {ratio * np.sqrt(tr):.2f} | {fl:.5f} | "
              f"{part['GUIDED'] / max(part['UNIFORM'], 1e-12):.2f} | {w['UNIFORM']:.2f} / {w['GUIDED']:.2f} / "
              f"{summary[name]['w_ref']:.2f} | {nz:.5f} |")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    if a.chart:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        names = list(summary)
        x = np.arange(len(names))
        fig, ax = plt.subplots(1, 2, figsize=(9, 3.4))
        for k, (em, c) in enumerate((("UNIFORM", "tab:gray"), ("GUIDED", "tab:blue"))):
            ax[0].bar(x + (k - 0.5) * 0.35, [summary[n]["w"][em] for n in names], 0.35, label=em, color=c)
            ax[1].bar(x + (k - 0.5) * 0.35, [summary[n]["e"][em] for n in names], 0.35, label=em, color=c)
        ax[0].plot(x, [summary[n]["w_ref"] for n in names], "k_", ms=20, label="reference")
        ax[0].set_ylabel("two-colour boundary width (px, 10–90 %)")
        ax[1].set_ylabel("RMSE on remapping pixels")
        for q in ax:
            q.set_xticks(x, names)
            q.legend(fontsize=8)
        fig.suptitle(f"FTV photon emission: Table 1 rays and photons per pass, {a.scale:g}× size, "
                     f"{a.iterations_scale:g}× passes (GUIDED {a.guided_passes:g}× that)", fontsize=10)
        fig.tight_layout()
        fig.savefig(a.chart, dpi=110)
        print(f"\nchart: {a.chart}")


if __name__ == "__main__":
    main()
