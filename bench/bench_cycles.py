"""PT against Cycles: time to equal error, side by side on this machine (2 threads each).

    .venv/bin/python bench/bench_cycles.py [--scenes fig12,fig10] [--size 256] [--ref-spp 1024]
                                           [--ladder 8,16,32,64,128] [--reps 3]

--scenes: names in sample_blends/ or paths to .blend files (../shared/realworld/damaged_helmet.blend).

Both render each scene at increasing sample counts, interleaved (ours, then Cycles, per run);
error = RMSE against one shared high-sample reference (Cycles at --ref-spp, cached in
.cache/cycles). Two estimates of our time / Cycles' time at equal error:
- interpolated: for a target error (Cycles' mean RMSE at the middle of the ladder), the time each
  needs on its log–log curve of mean error against median time per step;
- per step: (t_ours / t_Cycles) · (e_ours / e_Cycles)² at each spp (the time ratio at equal error
  when error ∝ time^-1/2), median over the ladder — robust to one slow run.
Target: ≤ 1.5. Charts: docs/pt_vs_cycles_<scene>.png.

What each side's time holds: Cycles' is bpy.ops.render.render(write_still=True) in a process that
has loaded the .blend (no start-up, no file load): its scene sync from Blender's depsgraph, its BVH
build, the samples, the film and the EXR write. Ours is native.render on the scene exported once
before (bench/common.scene_file): the scene's validation, path.Context (materials, lights, embree's
BVH build), the samples and the film, in memory — no export from Blender and no file written, so
the comparison leaves out work on our side that it counts on Cycles'. Both render on 2 threads, and
each side's warm-up (ours: a 1-spp render; Cycles: none, each render is a fresh process's first)
is outside the time. Per side a least-squares line time = fixed + per-sample · spp over the ladder's
median times splits the time into a cost per render and one per sample.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import ROOT, blend_path, load, machine, timed  # noqa: E402

sys.path.insert(0, ROOT)
from native import Settings, render  # noqa: E402
from native.metrics import rmse  # noqa: E402
from tests.cycles_ref import render_cycles  # noqa: E402

BOUNCES = dict(max_bounces=8, diffuse_bounces=4, glossy_bounces=4, transmission_bounces=8)


def time_at(errors, times, target):
    """Time at which the log–log error/time curve crosses `target` (None outside the range)."""
    e, t = np.log(np.asarray(errors)), np.log(np.asarray(times))
    order = np.argsort(t)
    e, t = e[order], t[order]
    lt = np.log(target)
    for i in range(len(e) - 1):
        if (e[i] - lt) * (e[i + 1] - lt) <= 0 and e[i] != e[i + 1]:
            f = (lt - e[i]) / (e[i + 1] - e[i])
            return float(np.exp(t[i] + f * (t[i + 1] - t[i])))
    # Extrapolate with the fitted slope (Monte Carlo: error ∝ time^-1/2) from the nearest point.
    slope = np.polyfit(t, e, 1)[0] if len(t) > 1 else -0.5
    j = int(np.argmin(np.abs(e - lt)))
    return float(np.exp(t[j] + (lt - e[j]) / slope))


def bench_scene(name, size, ref_spp, ladder, reps):
    scene = load(name, size, size)
    blend = blend_path(name)
    name = os.path.splitext(os.path.basename(blend))[0]
    ref = render_cycles(blend, scene.width, scene.height, ref_spp, seed=1000, max_bounces=8, diffuse=4,
                        glossy=4, transmission=8)
    render(scene, Settings(samples=1, filter_type="BOX", **BOUNCES))          # warm-up: imports, JIT, BVH
    ours, cyc = {"t": [], "e": []}, {"t": [], "e": []}
    for spp in ladder:
        for rep in range(reps):
            r, dt = timed(render, scene, Settings(samples=spp, seed=rep, filter_type="BOX", **BOUNCES))
            ours["t"].append(dt)
            ours["e"].append(rmse(r.rgb, ref))
            with tempfile.TemporaryDirectory() as d:           # a fresh Cycles render, not the cache
                img, info = render_cycles(blend, scene.width, scene.height, spp, seed=rep, max_bounces=8,
                                          diffuse=4, glossy=4, transmission=8, cache_dir=d, return_info=True)
            cyc["t"].append(info["render_seconds"])
            cyc["e"].append(rmse(img, ref))
            print(f"  {name} {spp:5d} spp: ours {dt:7.2f} s rmse {ours['e'][-1]:.5f} | "
                  f"Cycles {info['render_seconds']:7.2f} s rmse {cyc['e'][-1]:.5f}", flush=True)
    ours, cyc = _per_step(ours, ladder, reps), _per_step(cyc, ladder, reps)
    target = cyc["e"][len(ladder) // 2]                       # Cycles' error at the middle of the ladder
    t_o, t_c = time_at(ours["e"], ours["t"], target), time_at(cyc["e"], cyc["t"], target)
    _chart(name, size, ours, cyc, target)
    # Per step, the time ours needs for Cycles' error at the same spp (error ∝ time^-1/2):
    # (t_ours / t_Cycles) · (e_ours / e_Cycles)²; the median over the ladder is robust to one slow run.
    step = np.asarray(ours["t"]) / np.asarray(cyc["t"]) * (np.asarray(ours["e"]) / np.asarray(cyc["e"])) ** 2
    fit_o, fit_c = np.polyfit(ladder, ours["t"], 1), np.polyfit(ladder, cyc["t"], 1)   # (per spp, fixed)
    return {"scene": name, "target": target, "ours": t_o, "cycles": t_c, "ratio": t_o / t_c,
            "fixed": (fit_o[1], fit_c[1]), "per_spp": (fit_o[0], fit_c[0]),
            "step_ratio": float(np.median(step)), "spp": list(ladder),
            "t_ratio": list(np.asarray(ours["t"]) / np.asarray(cyc["t"])),
            "e_ratio": list(np.asarray(ours["e"]) / np.asarray(cyc["e"])),
            "ours_rate": sum(ladder) * reps * size * size / sum(ours["all_t"]),
            "cycles_rate": sum(ladder) * reps * size * size / sum(cyc["all_t"])}


def _per_step(runs, ladder, reps):
    """Per ladder step: median time and mean RMSE over the reps (the runs are step-major)."""
    t = np.asarray(runs["t"]).reshape(len(ladder), reps)
    e = np.asarray(runs["e"]).reshape(len(ladder), reps)
    return {"t": list(np.median(t, axis=1)), "e": list(e.mean(axis=1)), "all_t": runs["t"], "all_e": runs["e"]}


def _chart(name, size, ours, cyc, target):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5, 3.4))
    for runs, mk, col, lab in ((ours, "o", "C0", "GI Stylise PT"), (cyc, "s", "C1", "Cycles (CPU)")):
        ax.loglog(runs["all_t"], runs["all_e"], mk, color=col, alpha=0.3, ms=4)
        ax.loglog(runs["t"], runs["e"], mk + "-", color=col, label=f"{lab} (median time, mean error)")
    ax.axhline(target, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("render time (s), 2 threads")
    ax.set_ylabel("RMSE vs reference")
    ax.set_title(f"{name}, {size}²: error against time")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = os.path.join(ROOT, "docs", f"pt_vs_cycles_{name}.png")
    fig.savefig(out, dpi=120)
    plt.close(fig)
    print(f"  chart: {os.path.relpath(out, ROOT)}")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--scenes", default="fig12,fig10")
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--ref-spp", type=int, default=1024)
    p.add_argument("--ladder", default="8,16,32,64,128")
    p.add_argument("--reps", type=int, default=3)
    a = p.parse_args()
    ladder = [int(x) for x in a.ladder.split(",")]
    print(f"machine: {machine()}")
    rows = [bench_scene(s.strip(), a.size, a.ref_spp, ladder, a.reps) for s in a.scenes.split(",")]
    print(f"\n## PT vs Cycles, time to equal RMSE ({a.size}², reference Cycles {a.ref_spp} spp)\n")
    print("| scene | target RMSE | ours (s) | Cycles (s) | ours / Cycles | per-step median | ours paths/s | Cycles paths/s |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scene']} | {r['target']:.4f} | {r['ours']:.2f} | {r['cycles']:.2f} | {r['ratio']:.2f} | "
              f"{r['step_ratio']:.2f} | "
              f"{r['ours_rate']:.3g} | {r['cycles_rate']:.3g} |")
    print("\nTime = fixed + per-sample · spp (least squares over the ladder's median times):\n")
    print("| scene | ours fixed (s) | Cycles fixed (s) | ours per spp (s) | Cycles per spp (s) | per-spp ratio |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scene']} | {r['fixed'][0]:.3f} | {r['fixed'][1]:.3f} | {r['per_spp'][0]:.4f} | "
              f"{r['per_spp'][1]:.4f} | {r['per_spp'][0] / r['per_spp'][1]:.2f} |")
    print("\nPer step (median time, mean RMSE over the runs), ours / Cycles:\n")
    print("| scene | spp | time ratio | error ratio |")
    print("|---|---|---|---|")
    for r in rows:
        for spp, tr, er in zip(r["spp"], r["t_ratio"], r["e_ratio"]):
            print(f"| {r['scene']} | {spp} | {tr:.2f} | {er:.3f} |")


if __name__ == "__main__":
    main()
