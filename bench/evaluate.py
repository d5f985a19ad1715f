"""Speed against accuracy for every method (issue 6), as one reproducible harness.

    .venv/bin/python bench/evaluate.py              # quick: 32² images, 3 budgets, 2 scenes (minutes)
    .venv/bin/python bench/evaluate.py --medium     # 64², 6 scenes, ladders to 64 spp (about 20 min)
    .venv/bin/python bench/evaluate.py --full       # what docs/results.md shows: 128², ladders to 256 spp
    options: --out DIR (charts, results.md, eval_results.json; default: docs/ for --medium/--full,
             .cache/eval/out_quick for quick), --cache DIR (references; default .cache/eval),
             --scenes fig02,fig10  --methods PT,ACP,FTV  --parts convergence,stability,cost
             --no-cycles

Parts (levels and budgets: bench/eval_lib/levels.py; measures: bench/eval_lib/measures.py):
1. convergence — for each sample scene (sample_blends/*.blend via bench/common.load, at the
   level's width and the scene's own aspect) and each method in
   native.integrators.registry.INTEGRATORS (a missing or failing method is skipped with a note),
   renders at a ladder of budgets (spp; FTV: rays per pixel × photons × iterations), interleaved
   over methods, `reps` seeds per point, each render timed (native.render alone, after a warm-up
   render per method). Errors against the method's own converged reference
   (eval_lib/refcache.py, cached on disk with the exact settings and scene hash): RMSE and
   relative MSE on the whole image and on the remapping objects' pixels (object-id mask from
   path.trace). Texture fidelity, two-colour boundary width (§4.3), and for PT the RMSE to a
   Cycles reference (tests/cycles_ref.py, two seeds). Time to a target error per method.
2. stability — eval_lib/variants.py: the paper's failure cases and extreme inputs, each method
   run with `stab_seeds` seeds; finite output checked, metrics reported as mean, s.d., range.
   Plus the quantised-ramp boundary width against budget for ACP and FTV.
1b. ftv_split — FTV's rays per pixel and photon passes swept one at a time (two scenes).
3. cost — eval_lib/cost.py: time and peak RSS against resolution and triangle count for PT, ACP
   and FTV, one fresh subprocess per point.

Writes <out>/eval_*.png, <out>/eval_results.json and the generated part of <out>/results.md
(between the GENERATED markers; text outside them is kept). `run(argv)` returns the results
dict (tests/test_evaluate.py).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time

import numpy as np

_BENCH = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, _BENCH)
from common import ROOT, load, machine, scene_file  # noqa: E402

sys.path.insert(0, ROOT)
from eval_lib import measures, variants  # noqa: E402
from eval_lib.levels import LEVELS, budget_label  # noqa: E402
from eval_lib.refcache import RefCache, git_commit, make_settings, native_source_hash  # noqa: E402

from native import render  # noqa: E402
from native.image_io import luminance  # noqa: E402
from native.metrics import rmse  # noqa: E402

CYCLES_SEEDS = (1000, 1001)


def code_state() -> str:
    """The commit, and whether native/ differs from it (others edit the tree while we run)."""
    import subprocess
    c = git_commit()
    try:
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "native"], cwd=ROOT, capture_output=True,
                               text=True, timeout=10).stdout.strip()
    except Exception:
        dirty = ""
    return c + (f" + uncommitted changes in native/ (source hash {native_source_hash()})" if dirty else "")


def log(*a):
    print(*a, flush=True)


# ---- helpers -------------------------------------------------------------------------------------

def available_methods(wanted, notes):
    from native.integrators.registry import INTEGRATORS
    out = []
    for m in wanted:
        if m in INTEGRATORS:
            out.append(m)
        else:
            notes.append(f"method {m} is not in native.integrators.registry.INTEGRATORS: skipped")
    return out


_ASPECT = {}


def scene_size(name, width):
    """(width, height) keeping the scene's own aspect ratio (read from its native-size export)."""
    if name not in _ASPECT:
        s = load(name)
        _ASPECT[name] = s.height / s.width
    return width, max(1, int(round(width * _ASPECT[name])))


def ladder(level, method):
    return list(level.ftv) if method == "FTV" else [{"samples": n} for n in level.spp]


def ref_budget(level, method):
    return dict(level.ref_ftv) if method == "FTV" else {"samples": level.ref_spp}


def stab_budget(level, method):
    return dict(level.stab_ftv) if method == "FTV" else {"samples": level.stab_spp}


def timed_render(scene, settings):
    t0 = time.perf_counter()
    r = render(scene, settings)
    return r, time.perf_counter() - t0


def warm_up(scene, method, budget):
    """One tiny render so imports, numba compilation and first-use costs stay out of the timings."""
    small = dataclasses.replace(scene, width=min(16, scene.width), height=min(16, scene.height))
    render(small, make_settings(method, budget, seed=0))


def measure(img, ref, mask, scene, ids):
    out = measures.errors(img, ref.image, mask)
    if measures.remap_ids(scene):
        f = measures.fidelity(img, scene, ids)
        out["fidelity"], out["fidelity_n"], out["fidelity_median_d"] = f["share"], f["n"], f["median_d"]
    else:
        out["fidelity"] = float("nan")
    out["blur_px"] = measures.boundary_width(img, scene, ids)
    out["finite"] = bool(np.isfinite(img).all())
    return out


def median_y(img, mask) -> float:
    """Median luminance on the mask, rounded to 2 significant digits."""
    y = luminance(np.asarray(img, np.float64))[mask]
    v = float(np.median(y)) if y.size else 0.5
    return float(f"{max(v, 1e-3):.2g}")


# ---- 1. convergence ------------------------------------------------------------------------------

def convergence(level, scenes, methods, cache, args, notes):
    records, refs_out, cycles_out = [], [], {}
    warmed = set()
    for name in scenes:
        w, h = scene_size(name, level.width)
        scene = load(name, w, h)
        log(f"\n[{name}] {w}×{h}, {scene.triangle_count} triangles")
        ids = measures.object_ids(scene)
        mask = measures.remap_mask(scene, ids)
        refs = {}
        for m in methods:
            try:
                refs[m] = cache.get(scene, m, ref_budget(level, m), tag=f"{name}/base", log=log)
            except Exception as e:                                       # a method being finished
                notes.append(f"{name}: reference of {m} failed ({type(e).__name__}: {e}); method skipped")
                continue
        for m, ref in refs.items():
            row = {"scene": name, "method": m, "cached": ref.cached, "seconds": ref.seconds,
                   "load_seconds": ref.load_seconds, "noise_rmse": ref.noise_rmse,
                   "noise_rmse_mask": ref.noise_rmse_on(mask), "stale_code": ref.info.get("stale_code", False),
                   "budget": ref_budget(level, m)}
            # Stylisation of ONE render at the reference budget (h1 = mean + half difference): the
            # mean of two FTV renders would soften boundaries that each render has sharp.
            h1 = ref.image + ref.half_diff
            if measures.remap_ids(scene):
                row["fidelity"] = measures.fidelity(h1, scene, ids)["share"]
            row["blur_px"] = measures.boundary_width(h1, scene, ids)
            refs_out.append(row)
        # Cycles: two seeds; their mean is the reference, their half difference its noise.
        cyc = None
        if level.cycles_spp and "PT" in refs and not args.no_cycles:
            try:
                from tests.cycles_ref import render_cycles
                blend = os.path.join(ROOT, "sample_blends", f"{name}.blend")
                imgs, secs, cached = [], 0.0, []
                for sd in CYCLES_SEEDS:
                    im, info = render_cycles(blend, w, h, level.cycles_spp // 2, seed=sd, max_bounces=8, diffuse=4,
                                             glossy=4, transmission=8, return_info=True)
                    imgs.append(im.astype(np.float64))
                    secs += info["render_seconds"]
                    cached.append(info["cached"])
                cyc = ((imgs[0] + imgs[1]) / 2).astype(np.float32)
                c_noise = float(np.sqrt(np.mean(((imgs[0] - imgs[1]) / 2) ** 2)))
                pt_noise = refs["PT"].noise_rmse
                rv = rmse(refs["PT"].image, cyc)
                cycles_out[name] = {"spp": level.cycles_spp, "seconds": secs, "cached": all(cached),
                                    "ref_vs_cycles": rv, "cycles_noise": c_noise, "pt_noise": pt_noise,
                                    "floor": float(np.hypot(c_noise, pt_noise)),
                                    "bias_rmse": float(np.sqrt(max(rv ** 2 - c_noise ** 2 - pt_noise ** 2, 0.0)))}
                log(f"    Cycles {level.cycles_spp} spp: PT ref vs Cycles ref RMSE {rv:.4g} "
                    f"(noise floor {cycles_out[name]['floor']:.4g})")
            except Exception as e:
                notes.append(f"{name}: Cycles reference failed ({type(e).__name__}: {e})")
        active = [m for m in methods if m in refs]
        for m in active:
            if m not in warmed:
                try:
                    warm_up(scene, m, ladder(level, m)[0])
                    warmed.add(m)
                except Exception as e:
                    notes.append(f"{name}: warm-up of {m} failed ({type(e).__name__}: {e})")
        n_steps = max(len(ladder(level, m)) for m in active) if active else 0
        for rep in range(level.reps):
            seed = 1 + rep
            for i in range(n_steps):
                for m in active:
                    lad = ladder(level, m)
                    if i >= len(lad):
                        continue
                    b = lad[i]
                    try:
                        r, dt = timed_render(scene, make_settings(m, b, seed))
                    except Exception as e:
                        notes.append(f"{name}: {m} at {budget_label(b)} failed ({type(e).__name__}: {e})")
                        continue
                    img = r.rgb
                    rec = {"scene": name, "method": m, "budget": b, "label": budget_label(b), "index": i,
                           "seed": seed, "seconds": dt, "nan_count": int(r.nan_count)}
                    rec.update(measure(img, refs[m], mask, scene, ids))
                    if m == "PT" and cyc is not None:
                        rec["rmse_cycles"] = rmse(img, cyc)
                    records.append(rec)
                    log(f"    {m:5s} {budget_label(b):28s} seed {seed}: {dt:6.2f} s  rmse {rec['rmse']:.4g}  "
                        f"mask {rec['rmse_mask']:.4g}  fid {rec['fidelity']:.3f}")
    return {"records": records, "refs": refs_out, "cycles": cycles_out}


def aggregate(records, keys=("rmse", "rel_mse", "rmse_mask", "rel_mse_mask", "fidelity", "blur_px",
                              "rmse_cycles")):
    """Per (scene, method, ladder index): median seconds and the mean of each metric over seeds."""
    groups = {}
    for r in records:
        groups.setdefault((r["scene"], r["method"], r["index"]), []).append(r)
    out = []
    for (sc, m, i), rr in sorted(groups.items()):
        row = {"scene": sc, "method": m, "index": i, "label": rr[0]["label"], "budget": rr[0]["budget"],
               "seconds": float(np.median([r["seconds"] for r in rr])), "n": len(rr)}
        for k in keys:
            v = [r[k] for r in rr if k in r and np.isfinite(r[k])]
            row[k] = float(np.mean(v)) if v else float("nan")
        out.append(row)
    return out


def falls(records, refs, scene, method, key="rmse"):
    """The harness's invariant: the error falls as the budget grows, tested on the mean squared
    error over the seeds (E[MSE] = bias² + variance falls with the budget for every consistent
    estimator). Consecutive ladder points are compared seed by seed (the same seeds at every
    point): the pair fails only if the MSE rises by more than t standard errors of the mean
    per-seed difference (one-sided 99.5 % Student t with seeds − 1 degrees of freedom), because
    caustics and small bright reflections make one render's MSE heavy-tailed (one 32² seed of
    fig12 can be several times another's) and a few seeds cannot order two close points. Pairs
    whose first point is within twice the reference's own noise are not informative (there the
    reference, not the render, sets the error). And the last point's mean MSE must be below the
    first's. Returns (ok, informative pairs)."""
    from scipy.stats import t as student_t
    by = {}
    for r in records:
        if r["scene"] == scene and r["method"] == method and np.isfinite(r.get(key, np.nan)):
            by.setdefault(r["index"], {})[r["seed"]] = r[key] ** 2
    idx = sorted(by)
    ref = next((r for r in refs if r["scene"] == scene and r["method"] == method), {})
    floor = ref.get("noise_rmse_mask" if key == "rmse_mask" else "noise_rmse", 0.0)
    floor = floor if np.isfinite(floor) else 0.0
    ok, pairs = True, 0
    for a, b in zip(idx, idx[1:]):
        seeds = sorted(set(by[a]) & set(by[b]))
        if len(seeds) < 2 or np.sqrt(np.mean([by[a][s] for s in seeds])) <= 2 * floor:
            continue
        pairs += 1
        d = np.array([by[b][s] - by[a][s] for s in seeds])
        se = d.std(ddof=1) / np.sqrt(len(d))
        if d.mean() > student_t.ppf(0.995, len(d) - 1) * se:
            ok = False
    if len(idx) >= 2 and pairs:
        ok = ok and bool(np.mean(list(by[idx[-1]].values())) < np.mean(list(by[idx[0]].values())))
    return ok, pairs


def derive_convergence(conv, scenes, methods, notes):
    """Aggregates, the falls-check and the time-to-target table, from the records and refs
    (recomputed by --merge and --report-only, so a changed rule applies to stored runs)."""
    agg = aggregate(conv["records"])
    conv["agg"] = agg
    conv["falls"] = {}
    for sc in scenes:
        for m in methods:
            if any(r["scene"] == sc and r["method"] == m for r in agg):
                (ok_w, n_w), (ok_m, n_m) = (falls(conv["records"], conv["refs"], sc, m, k)
                                            for k in ("rmse", "rmse_mask"))
                conv["falls"][f"{sc}/{m}"] = {"ok": ok_w and ok_m, "whole": ok_w, "pairs_whole": n_w,
                                              "mask": ok_m, "pairs_mask": n_m}
    add_corrected(agg, conv["refs"])
    conv["targets"] = time_to_target(agg, scenes, methods, "rmse_c", conv["falls"]) + \
        time_to_target(agg, scenes, methods, "rmse_mask_c", conv["falls"])
    for k, v in conv["falls"].items():
        msg = f"error does not fall monotonically along the ladder: {k}"
        if not v["ok"] and msg not in notes:
            notes.append(msg)
    return conv


def add_corrected(agg, refs):
    """rmse_c / rmse_mask_c: the error with the reference's own noise taken out,
    sqrt(RMSE² − noise²), an estimate of the render's RMSE to its method's expectation; nan
    where RMSE ≤ 2 · noise (there the reference's noise decides the number)."""
    noise = {(r["scene"], r["method"]): r for r in refs}
    for row in agg:
        ref = noise.get((row["scene"], row["method"]), {})
        for key, nk in (("rmse", "noise_rmse"), ("rmse_mask", "noise_rmse_mask")):
            e, n = row.get(key, np.nan), ref.get(nk, np.nan)
            ok = np.isfinite(e) and np.isfinite(n) and e > 2 * n
            row[key + "_c"] = float(np.sqrt(e * e - n * n)) if ok else float("nan")
    return agg


def time_to_target(agg, scenes, methods, key="rmse_c", falls_by=None):
    """Per scene, target = PT's mean `key` (noise-corrected RMSE) at the middle of its ladder (or
    the nearest usable point below the middle); for each method the time at which its log–log
    error/time curve reaches it (bench_cycles.time_at: interpolated, or extrapolated with the
    fitted slope — flagged). Scenes where PT's own error does not fall are left out (a heavy-
    tailed PT error is no target)."""
    from bench_cycles import time_at
    rows = []
    for sc in scenes:
        f = (falls_by or {}).get(f"{sc}/PT")
        if f and not f["whole" if key == "rmse_c" else "mask"]:
            continue
        pt = sorted([r for r in agg if r["scene"] == sc and r["method"] == "PT"], key=lambda r: r["index"])
        usable = [r for r in pt[:len(pt) // 2 + 1] if np.isfinite(r[key]) and r[key] > 0]
        if not usable:
            continue
        target = usable[-1][key]
        for m in methods:
            rr = sorted([r for r in agg if r["scene"] == sc and r["method"] == m], key=lambda r: r["index"])
            ok = [r for r in rr if np.isfinite(r[key]) and r[key] > 0]
            if len(ok) < 2:
                continue
            e, t = [r[key] for r in ok], [r["seconds"] for r in ok]
            row = {"scene": sc, "method": m, "target": target, "key": key, "extrapolated": False,
                   "bound": None, "seconds": float("nan")}
            if min(e) <= target <= max(e):
                row["seconds"] = time_at(e, t, target)
            else:
                # Outside the measured errors: extrapolate along the fitted log–log slope only
                # when the error does fall (slope < −0.1) and not beyond 4× the measured times;
                # otherwise report a bound ("< first time" / "> last time").
                slope = float(np.polyfit(np.log(t), np.log(e), 1)[0])
                tt = time_at(e, t, target) if slope < -0.1 else float("nan")
                if np.isfinite(tt) and min(t) / 4 <= tt <= 4 * max(t):
                    row["seconds"], row["extrapolated"] = tt, True
                elif target > max(e):
                    row["bound"], row["seconds"] = "<", min(t)
                else:
                    row["bound"], row["seconds"] = ">", max(t)
            rows.append(row)
    return rows


# ---- 1b. FTV: which budget matters --------------------------------------------------------------

def ftv_split(level, scenes, cache, notes):
    """FTV's two budgets apart (Table 1: rays per pixel; photons × iterations): on each scene,
    rays per pixel swept at the ladder's top photon budget, and photon passes swept at its top
    rays per pixel; errors against the same FTV reference as the convergence part."""
    top = dict(level.ftv[-1])
    rpps = sorted({b["ftv_rays_per_pixel"] for b in level.ftv})
    iters = sorted({b["ftv_iterations"] for b in level.ftv})
    rows = []
    for name in scenes:
        w, h = scene_size(name, level.width)
        scene = load(name, w, h)
        ids = measures.object_ids(scene)
        mask = measures.remap_mask(scene, ids)
        ref = cache.get(scene, "FTV", ref_budget(level, "FTV"), tag=f"{name}/base", log=log)
        log(f"\n[FTV budget split] {name} {w}×{h}")
        sweeps = [("rays per pixel", dict(top, ftv_rays_per_pixel=r)) for r in rpps] + \
                 [("photon passes", dict(top, ftv_iterations=i)) for i in iters]
        for sweep, b in sweeps:
            for rep in range(level.reps):
                r, dt = timed_render(scene, make_settings("FTV", b, 1 + rep))
                rec = {"scene": name, "sweep": sweep, "budget": b, "label": budget_label(b), "seed": 1 + rep,
                       "seconds": dt}
                rec.update(measure(r.rgb, ref, mask, scene, ids))
                rows.append(rec)
                log(f"    {sweep:15s} {budget_label(b):28s}: {dt:6.2f} s rmse {rec['rmse']:.4g} mask {rec['rmse_mask']:.4g}")
    return rows


# ---- 2. stability --------------------------------------------------------------------------------

def stability(level, methods, cache, notes, case_names=None):
    cases = [c for c in variants.CASES if not case_names or c.name in case_names]
    records, blur_rows, ladder_rows = [], [], []
    bases = {}
    for case in cases:
        if case.scene not in bases:
            w, h = scene_size(case.scene, level.stab_width)
            base = load(case.scene, w, h)
            ids = measures.object_ids(base)
            mask = measures.remap_mask(base, ids)
            pt = cache.get(base, "PT", ref_budget(level, "PT"), tag=f"{case.scene}/stability-base", log=log)
            bases[case.scene] = (base, {"median_y": median_y(pt.image, mask)})
        base, info = bases[case.scene]
        scene = case.edit(base, info)
        log(f"\n[stability: {case.name}] {case.what} ({scene.width}×{scene.height})")
        ids = measures.object_ids(scene)
        mask = measures.remap_mask(scene, ids)
        expect = variants.expected_unlit(scene) if case.name == "unlit" else None
        # The dark half of the remapping pixels (PT luminance below their median): where PPM has
        # the fewest photons (§5.6). PT ignores remap records, so its reference is shared.
        pt_ref = cache.get(scene, "PT", ref_budget(level, "PT"), tag=f"{case.scene}/{case.name}", log=log)
        y_pt = luminance(pt_ref.image.astype(np.float64))
        dark = mask & (y_pt < np.median(y_pt[mask])) if mask.any() else mask
        for m in case.methods:
            if m not in methods:
                continue
            try:
                ref = cache.get(scene, m, ref_budget(level, m), tag=f"{case.scene}/{case.name}", log=log)
            except Exception as e:
                notes.append(f"stability {case.name}: reference of {m} failed ({type(e).__name__}: {e})")
                continue
            b = stab_budget(level, m)
            for seed in range(1, level.stab_seeds + 1):
                try:
                    r, dt = timed_render(scene, make_settings(m, b, seed))
                except Exception as e:
                    records.append({"case": case.name, "method": m, "seed": seed, "error": f"{type(e).__name__}: {e}",
                                    "finite": False})
                    continue
                rec = {"case": case.name, "method": m, "seed": seed, "seconds": dt, "label": budget_label(b),
                       "nan_count": int(r.nan_count), "warnings": list(r.warnings)}
                rec.update(measure(r.rgb, ref, mask, scene, ids))
                if dark.any():
                    rec["rmse_dark"] = rmse(r.rgb, ref.image, dark)
                    rec["rmse_bright"] = rmse(r.rgb, ref.image, mask & ~dark)
                if expect:
                    # Interior pixels only: an edge pixel's render samples may miss the object.
                    dev = [np.abs(r.rgb[measures.interior(ids == o)] - c[None]).max() for o, c in expect.items()
                           if measures.interior(ids == o).any()]
                    rec["unlit_max_dev"] = float(max(dev)) if dev else float("nan")
                records.append(rec)
            ok = all(x.get("finite") for x in records if x["case"] == case.name and x["method"] == m)
            log(f"    {m:5s} {budget_label(b)} × {level.stab_seeds} seeds: finite {ok}")
            if case.name in level.stab_ladder_cases:
                ladder_rows += stab_ladder(level, case, m, scene, ref, mask, dark)
    # Boundary width of the quantised ramp against budget (ACP and FTV), at the main width.
    if not case_names or "quantised" in case_names:
        w, h = scene_size("fig02", level.width)
        base = load("fig02", w, h)
        ids = measures.object_ids(base)
        mask = measures.remap_mask(base, ids)
        pt = cache.get(base, "PT", ref_budget(level, "PT"), tag="fig02/base", log=log)
        scene = variants.quantised(base, {"median_y": median_y(pt.image, mask)})
        log(f"\n[stability: quantised-ramp boundary width against budget] fig02 {w}×{h}")
        for m in ("ACP", "FTV"):
            if m not in methods:
                continue
            for i, b in enumerate(ladder(level, m)):
                ws, ts = [], []
                for seed in range(1, level.blur_seeds + 1):
                    r, dt = timed_render(scene, make_settings(m, b, seed))
                    ws.append(measures.boundary_width(r.rgb, scene, ids))
                    ts.append(dt)
                ws = np.asarray(ws, float)
                fin = ws[np.isfinite(ws)]
                blur_rows.append({"method": m, "index": i, "label": budget_label(b), "seconds": float(np.median(ts)),
                                  "blur_mean": float(fin.mean()) if fin.size else float("nan"),
                                  "blur_sd": float(fin.std(ddof=1)) if fin.size > 1 else float("nan"),
                                  "blur_min": float(fin.min()) if fin.size else float("nan"),
                                  "blur_max": float(fin.max()) if fin.size else float("nan"), "n": int(fin.size)})
                log(f"    {m:5s} {budget_label(b):28s}: width {blur_rows[-1]['blur_mean']:.2f} ± "
                    f"{blur_rows[-1]['blur_sd']:.2f} px")
    return {"records": records, "blur": blur_rows, "ladder": ladder_rows,
            "ladder_summary": summarise_ladder(ladder_rows), "summary": summarise_stability(records)}


def stab_ladder(level, case, method, scene, ref, mask, dark):
    """Error against budget for one §5.6 case: the method's whole ladder (FTV: rays × photons ×
    passes; the others: spp) at the suite's width, `stab_ladder_seeds` seeds per point, against
    the same reference as the suite's rows. The error that matters is on the remapping pixels
    (the whole image where none is visible, as for the enclosed object), and on their dark half."""
    rows = []
    floor_key = ref.noise_rmse_on(mask) if mask.any() else ref.noise_rmse
    floor_dark = ref.noise_rmse_on(dark) if dark.any() else float("nan")
    for i, b in enumerate(ladder(level, method)):
        for seed in range(1, level.stab_ladder_seeds + 1):
            rec = {"case": case.name, "method": method, "index": i, "label": budget_label(b), "budget": b,
                   "seed": seed, "key": "rmse_mask" if mask.any() else "rmse", "floor": floor_key,
                   "floor_dark": floor_dark}
            try:
                r, dt = timed_render(scene, make_settings(method, b, seed))
            except Exception as e:
                rec.update(error=f"{type(e).__name__}: {e}", finite=False)
                rows.append(rec)
                continue
            rec.update(seconds=dt, finite=bool(np.isfinite(r.rgb).all()), nan_count=int(r.nan_count),
                       rmse=rmse(r.rgb, ref.image))
            rec["rmse_mask"] = rmse(r.rgb, ref.image, mask) if mask.any() else float("nan")
            if dark.any():
                rec["rmse_dark"] = rmse(r.rgb, ref.image, dark)
                rec["rmse_bright"] = rmse(r.rgb, ref.image, mask & ~dark)
            rows.append(rec)
        done = [x for x in rows if x["index"] == i and "seconds" in x]
        if done:
            e = np.median([x[x["key"]] for x in done])
            log(f"    {method:5s} ladder {budget_label(b):28s}: {np.median([x['seconds'] for x in done]):6.2f} s, "
                f"{done[0]['key']} {e:.4g} (median of {len(done)})")
    return rows


def summarise_ladder(rows):
    """Per (case, method, ladder index): median seconds and median of each error over seeds;
    per (case, method): whether the median error falls from the first budget to the last."""
    groups = {}
    for r in rows:
        groups.setdefault((r["case"], r["method"], r["index"]), []).append(r)
    points = []
    for (case, m, i), rr in sorted(groups.items()):
        ok = [r for r in rr if "seconds" in r]
        row = {"case": case, "method": m, "index": i, "label": rr[0]["label"], "key": rr[0]["key"],
               "floor": rr[0]["floor"], "floor_dark": rr[0]["floor_dark"], "n": len(ok),
               "all_finite": all(r.get("finite") for r in rr), "errors": [r["error"] for r in rr if "error" in r],
               "seconds": float(np.median([r["seconds"] for r in ok])) if ok else float("nan")}
        for k in ("rmse", "rmse_mask", "rmse_dark", "rmse_bright"):
            v = np.asarray([r[k] for r in ok if k in r and np.isfinite(r[k])], float)
            row[k] = float(np.median(v)) if v.size else float("nan")
        points.append(row)
    trend = []
    for case, m in dict.fromkeys((p["case"], p["method"]) for p in points):
        pp = sorted([p for p in points if p["case"] == case and p["method"] == m], key=lambda p: p["index"])
        k = pp[0]["key"]
        first, last = pp[0][k], pp[-1][k]
        trend.append({"case": case, "method": m, "key": k, "first": first, "last": last,
                      "ratio": last / first if first > 0 else float("nan"), "floor": pp[0]["floor"],
                      "dark_ratio": pp[-1]["rmse_dark"] / pp[0]["rmse_dark"] if pp[0]["rmse_dark"] > 0 else float("nan"),
                      "falls": bool(last < first), "time_ratio": pp[-1]["seconds"] / pp[0]["seconds"]
                      if pp[0]["seconds"] > 0 else float("nan")})
    return {"points": points, "trend": trend}


def summarise_stability(records, keys=("rmse", "rel_mse_mask", "rmse_dark", "rmse_bright", "fidelity", "blur_px",
                                       "unlit_max_dev")):
    groups = {}
    for r in records:
        groups.setdefault((r["case"], r["method"]), []).append(r)
    out = []
    for (case, m), rr in groups.items():
        row = {"case": case, "method": m, "seeds": len(rr), "all_finite": all(r.get("finite") for r in rr),
               "errors": [r["error"] for r in rr if "error" in r], "nan_count": sum(r.get("nan_count", 0) for r in rr),
               "label": rr[0].get("label", ""), "warnings": sorted({w for r in rr for w in r.get("warnings", [])})}
        for k in keys:
            v = np.asarray([r[k] for r in rr if k in r and np.isfinite(r[k])], float)
            if v.size:
                row[k] = {"mean": float(v.mean()), "sd": float(v.std(ddof=1)) if v.size > 1 else 0.0,
                          "min": float(v.min()), "max": float(v.max())}
        out.append(row)
    return out


# ---- 3. cost -------------------------------------------------------------------------------------

def cost(level, methods, cache_root, notes, only=None):
    from eval_lib import cost as cost_mod
    rows = {"resolution": [], "triangles": []}
    meths = [m for m in level.cost_methods if m in methods and (not only or m in only)]
    w0, h0 = scene_size("fig02", level.cost_widths[0])
    base_file = scene_file("fig02", w0, h0)
    aspect = h0 / w0
    log("\n[cost: resolution] fig02")
    for w in level.cost_widths:
        for m in meths:
            b = dict(level.cost_ftv) if m == "FTV" else {"samples": level.cost_spp}
            job = {"kind": "resolution", "scene_file": base_file, "width": w, "height": max(1, round(w * aspect)),
                   "method": m, "budget": b, "label": budget_label(b)}
            rec = cost_mod.run_point(job)
            rows["resolution"].append(rec)
            _log_cost(rec, notes)
    log("\n[cost: triangles] sphere on a floor, 64×64")
    os.makedirs(os.path.join(cache_root, "cost"), exist_ok=True)
    for seg in level.cost_segments:
        f = os.path.join(cache_root, "cost", f"sphere_{seg}.npz")
        if not os.path.exists(f):
            cost_mod.sphere_scene(seg).save(f)
        for m in meths:
            b = dict(level.cost_ftv) if m == "FTV" else {"samples": level.cost_spp}
            rec = cost_mod.run_point({"kind": "triangles", "scene_file": f, "segments": seg, "method": m,
                                      "budget": b, "label": budget_label(b)})
            rows["triangles"].append(rec)
            _log_cost(rec, notes)
    rows["slopes"] = {kind: cost_slopes(rows[kind], "pixels" if kind == "resolution" else "triangles")
                      for kind in ("resolution", "triangles")}
    return rows


def _log_cost(rec, notes):
    if "error" in rec:
        notes.append(f"cost point {rec['kind']} {rec['method']} failed: {rec['error'][:300]}")
        log(f"    {rec['method']:5s} FAILED")
        return
    log(f"    {rec['method']:5s} {rec['pixels']:8d} px {rec['triangles']:8d} tris: {rec['seconds']:7.2f} s, "
        f"peak RSS {rec['peak_rss_mb']:.0f} MB (before render {rec['pre_rss_mb']:.0f} MB)")


def cost_slopes(rows, xkey):
    """Log–log slope of time and of (peak − pre-render) RSS against xkey, per method, fitted
    over the upper half of the points (the small ones are dominated by fixed costs)."""
    out = {}
    for m in sorted({r["method"] for r in rows if "seconds" in r}):
        rr = sorted([r for r in rows if r["method"] == m and "seconds" in r], key=lambda r: r[xkey])
        rr = rr[len(rr) // 2 - (1 if len(rr) % 2 == 0 and len(rr) > 2 else 0):] if len(rr) > 2 else rr
        if len(rr) < 2:
            continue
        x = np.log([r[xkey] for r in rr])
        t = np.log([r["seconds"] for r in rr])
        mem = np.log([max(r["peak_rss_mb"] - r["pre_rss_mb"], 1.0) for r in rr])
        out[m] = {"time": float(np.polyfit(x, t, 1)[0]), "memory": float(np.polyfit(x, mem, 1)[0]),
                  "points": len(rr)}
    return out


# ---- main ----------------------------------------------------------------------------------------

def parse(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quick", action="store_true", help="the default")
    g.add_argument("--medium", action="store_true")
    g.add_argument("--full", action="store_true")
    p.add_argument("--out")
    p.add_argument("--cache", default=os.path.join(ROOT, ".cache", "eval"))
    p.add_argument("--scenes")
    p.add_argument("--methods")
    p.add_argument("--parts", default="convergence,ftv_split,stability,cost")
    p.add_argument("--stability-cases", help="comma-separated names from eval_lib/variants.CASES")
    p.add_argument("--cost-methods", help="subset of PT,ACP,FTV for the cost part")
    p.add_argument("--no-cycles", action="store_true")
    p.add_argument("--refresh-stale", action="store_true",
                   help="render again the cached references that other native/ code made")
    p.add_argument("--no-report", action="store_true", help="skip charts and results.md")
    p.add_argument("--report-only", action="store_true",
                   help="redraw the charts and results.md from <out>/eval_results.json, render nothing")
    p.add_argument("--merge", action="store_true",
                   help="keep the parts of <out>/eval_results.json this run does not redo (same level); "
                        "results.md then names the command of each part")
    return p.parse_args(argv)


def run(argv=None) -> dict:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse(argv)
    level = LEVELS["full" if args.full else "medium" if args.medium else "quick"]
    out = args.out or (os.path.join(ROOT, "docs") if level.name != "quick"
                       else os.path.join(args.cache, "out_quick"))
    os.makedirs(out, exist_ok=True)
    parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    if args.report_only:
        from eval_lib import report
        with open(os.path.join(out, "eval_results.json")) as f:
            res = json.load(f)
        if "convergence" in res:
            derive_convergence(res["convergence"], res["scenes"], res["methods"], res["notes"])
        res["redrawn"] = {"command": " ".join([".venv/bin/python bench/evaluate.py"] + argv),
                          "git": code_state(), "when": time.strftime("%Y-%m-%d %H:%M")}
        res["charts"] = report.charts(res, out)
        report.write_markdown(res, out)
        with open(os.path.join(out, "eval_results.json"), "w") as f:
            json.dump(res, f, indent=1, default=_json_default)
        log(f"charts and results.md redrawn from {os.path.relpath(out, ROOT)}/eval_results.json")
        return res
    notes = []
    scenes = [s.strip() for s in args.scenes.split(",")] if args.scenes else list(level.scenes)
    methods = available_methods([m.strip() for m in args.methods.split(",")] if args.methods else level.methods, notes)
    cache = RefCache(args.cache, refresh_stale=args.refresh_stale)
    t0 = time.perf_counter()
    res = {"level": level.name, "level_params": dataclasses.asdict(level),
           "command": " ".join([".venv/bin/python bench/evaluate.py"] + argv), "machine": machine(),
           "git": code_state(), "started": time.strftime("%Y-%m-%d %H:%M"), "scenes": scenes, "methods": methods,
           "notes": notes, "loadavg_start": list(os.getloadavg())}
    log(f"GI Stylise evaluation, level {level.name}: {res['machine']}, commit {res['git']}")
    part_t = res["part_seconds"] = {}
    if "convergence" in parts:
        tp = time.perf_counter()
        conv = convergence(level, scenes, methods, cache, args, notes)
        derive_convergence(conv, scenes, methods, notes)
        res["convergence"] = conv
        part_t["convergence"] = time.perf_counter() - tp
    if "ftv_split" in parts and "FTV" in methods:
        tp = time.perf_counter()
        res["ftv_split"] = ftv_split(level, [s for s in level.ftv_split_scenes if s in scenes] or scenes[:1], cache,
                                     notes)
        part_t["ftv_split"] = time.perf_counter() - tp
    if "stability" in parts:
        cases = [c.strip() for c in args.stability_cases.split(",")] if args.stability_cases else \
            list(level.stab_cases)
        tp = time.perf_counter()
        res["stability"] = stability(level, methods, cache, notes, cases or None)
        part_t["stability"] = time.perf_counter() - tp
    if "cost" in parts:
        only = [m.strip() for m in args.cost_methods.split(",")] if args.cost_methods else None
        tp = time.perf_counter()
        res["cost"] = cost(level, methods, args.cache, notes, only)
        part_t["cost"] = time.perf_counter() - tp
    res["seconds"] = time.perf_counter() - t0
    res["loadavg_end"] = list(os.getloadavg())
    run_info = {k: res[k] for k in ("command", "machine", "git", "started", "seconds", "loadavg_start", "loadavg_end")}
    res["part_runs"] = {p: run_info for p in PARTS if p in res}
    if args.merge:
        merge_previous(res, os.path.join(out, "eval_results.json"), notes)
    res["ref_cache"] = {"hits": cache.hits, "misses": cache.misses}
    res["out"] = out
    if not args.no_report:
        from eval_lib import report
        res["charts"] = report.charts(res, out)
        report.write_markdown(res, out)
    with open(os.path.join(out, "eval_results.json"), "w") as f:
        json.dump(res, f, indent=1, default=_json_default)
    parts_s = ", ".join(f"{k} {v:.0f} s" for k, v in part_t.items())
    log(f"\ndone in {res['seconds'] / 60:.1f} min ({parts_s}); reference cache: {cache.hits} hits, "
        f"{cache.misses} rendered; outputs in {os.path.relpath(out, ROOT)}")
    for n in notes:
        log(f"note: {n}")
    return res


PARTS = ("convergence", "ftv_split", "stability", "cost")


def _part_run(old, part) -> dict:
    """How the stored `part` of an earlier results file was produced."""
    return old.get("part_runs", {}).get(part) or {k: old.get(k) for k in ("command", "machine", "git", "started",
                                                                           "seconds")}


def merge_previous(res, path, notes):
    """Take the parts this run did not produce from an earlier results file of the same level; a
    convergence run of some of its methods (--methods) replaces just their rows."""
    if not os.path.exists(path):
        return
    with open(path) as f:
        old = json.load(f)
    if old.get("level") != res["level"]:
        notes.append(f"--merge: {path} is level {old.get('level')}, not {res['level']}: nothing merged")
        return
    if ("convergence" in res and "convergence" in old and set(res["methods"]) < set(old["methods"])
            and set(res["scenes"]) <= set(old["scenes"])):
        # Some methods re-run (--methods): their rows replace the stored ones, the rest is kept.
        new, prev = res["convergence"], old["convergence"]
        redo = {(r["scene"], r["method"]) for r in new["refs"] + new["records"]}
        res["convergence"] = {k: [r for r in prev[k] if (r["scene"], r["method"]) not in redo] + new[k]
                              for k in ("records", "refs")}
        res["convergence"]["cycles"] = {**prev.get("cycles", {}), **new.get("cycles", {})}
        rerun = ", ".join(res["methods"])
        notes.append(f"--merge: convergence of {rerun} re-run by `{res['command']}` ({res['git']}, "
                     f"{res['started']}); the other methods' rows are from the earlier run")
        res["part_runs"]["convergence"] = _part_run(old, "convergence")
        res["scenes"], res["methods"] = old["scenes"], old["methods"]
        derive_convergence(res["convergence"], res["scenes"], res["methods"], notes)
    for p in PARTS:
        if p not in res and p in old:
            res[p] = old[p]
            res["part_runs"][p] = _part_run(old, p)
            if p == "convergence":
                res["scenes"], res["methods"] = old["scenes"], old["methods"]
                derive_convergence(res["convergence"], res["scenes"], res["methods"], notes)
    res["notes"] = notes + [n for n in old.get("notes", []) if n not in notes]


def _json_default(v):
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    return str(v)


if __name__ == "__main__":
    run()
