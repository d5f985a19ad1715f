"""Smoke test of bench/evaluate.py (issue 6): the quick level, in a temporary cache/output dir.

Asserts the harness's own invariants, never timings:
- for each consistent method (PT, ACP against its own reference, FTV) the error falls along the
  budget ladder on each quick scene (where it is above twice the reference's own noise);
- a second run reuses every reference from the disk cache (cached flag, a load much faster
  than the render, and the same errors for the same seeds);
- every chart and the generated block of results.md are written; stability runs are finite.
Plus unit checks of the measures on synthetic images (exact values, no rendering).

Runtime: about 1.5–2 minutes on 2 cores (a reduced method / case / cost set of the quick level;
the full quick level is `python bench/evaluate.py`).
"""
from __future__ import annotations

import os
import sys

import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, "bench"))

import evaluate  # noqa: E402
from eval_lib import measures, refcache  # noqa: E402

from native import Remap, Scene  # noqa: E402
from native.image_io import luminance  # noqa: E402

METHODS = "PT,ACP,FTV"
CONSISTENT = ("PT", "ACP", "FTV")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    cache = tmp_path_factory.mktemp("eval_cache")
    out = tmp_path_factory.mktemp("eval_out")
    argv = ["--quick", "--cache", str(cache), "--out", str(out), "--methods", METHODS,
            "--stability-cases", "quantised,unlit,inverted", "--cost-methods", "FTV"]
    return evaluate.run(argv), cache, out


def test_errors_fall_with_budget(quick):
    res, _, _ = quick
    conv = res["convergence"]
    for sc in res["scenes"]:
        for m in CONSISTENT:
            f = conv["falls"][f"{sc}/{m}"]
            assert f["pairs_whole"] + f["pairs_mask"] >= 1, (sc, m, f)      # the check is not vacuous
            assert f["ok"], (sc, m, f, [(r["label"], r["rmse"], r["rmse_mask"]) for r in conv["agg"]
                                        if r["scene"] == sc and r["method"] == m])


def test_falls_is_a_paired_test_on_the_mse():
    """evaluate.falls on synthetic records (no rendering): a heavy-tailed seed does not fail a
    falling ladder; a clear rise of the MSE fails; so does a ladder that ends above its start;
    pairs at the reference's noise are not counted."""
    def recs(errs):                      # errs[index][seed] = RMSE
        return [{"scene": "s", "method": "M", "index": i, "seed": sd + 1, "rmse": e}
                for i, row in enumerate(errs) for sd, e in enumerate(row)]
    refs = [{"scene": "s", "method": "M", "noise_rmse": 0.001}]
    # Seed 3 of the middle point is an outlier (the fig12 pattern): not a significant rise.
    assert evaluate.falls(recs([[0.20, 0.21, 0.19], [0.09, 0.10, 0.40], [0.11, 0.12, 0.12]]), refs, "s", "M") == \
        (True, 2)
    # Every seed rises from the second point to the third.
    assert evaluate.falls(recs([[0.20, 0.21, 0.19], [0.10, 0.11, 0.10], [0.15, 0.16, 0.155]]), refs, "s", "M")[0] \
        is False
    # Noisy all along, but it ends above where it started.
    assert evaluate.falls(recs([[0.10, 0.30, 0.10], [0.05, 0.05, 0.90]]), refs, "s", "M")[0] is False
    # At the reference's noise: nothing informative.
    assert evaluate.falls(recs([[0.001, 0.0015], [0.002, 0.001]]), refs, "s", "M") == (True, 0)


def test_references_reused_from_cache(quick):
    res, cache, out = quick
    first = {(r["scene"], r["method"]): r for r in res["convergence"]["refs"]}
    assert not any(r["cached"] for r in first.values())                  # a fresh cache: all rendered
    again = evaluate.run(["--quick", "--cache", str(cache), "--out", str(out / "again"), "--scenes", "fig02",
                          "--methods", METHODS, "--parts", "convergence", "--no-cycles", "--no-report"])
    refs = again["convergence"]["refs"]
    assert len(refs) == len(CONSISTENT)
    for r in refs:
        assert r["cached"], r
        assert r["load_seconds"] < 0.5 * first[(r["scene"], r["method"])]["seconds"], r
    assert again["ref_cache"] == {"hits": len(CONSISTENT), "misses": 0}
    # Same seeds, same reference: the same errors.
    a = {(r["method"], r["index"]): r["rmse"] for r in res["convergence"]["agg"] if r["scene"] == "fig02"}
    b = {(r["method"], r["index"]): r["rmse"] for r in again["convergence"]["agg"]}
    assert a.keys() == b.keys()
    for k in a:
        assert b[k] == pytest.approx(a[k], rel=1e-4), k


def test_charts_and_results_written(quick):
    res, _, out = quick
    for name in ("eval_error_rmse", "eval_error_rmse_mask", "eval_error_relmse", "eval_fidelity", "eval_blur",
                 "eval_cost_resolution", "eval_cost_triangles"):
        p = out / f"{name}.png"
        assert p.exists() and p.stat().st_size > 5000, name
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    text = (out / "results.md").read_text()
    assert text.count(evaluate_report().BEGIN) == 1 and text.count(evaluate_report().END) == 1
    assert res["command"] in text and res["machine"] in text
    assert (out / "eval_results.json").exists()


def test_stability_runs_finite(quick):
    res, _, _ = quick
    st = res["stability"]
    seeds = res["level_params"]["stab_seeds"]
    assert seeds >= 5
    cases = {(s["case"], s["method"]) for s in st["summary"]}
    assert {("quantised", "ACP"), ("quantised", "FTV"), ("unlit", "ACP"), ("unlit", "FTV")} <= cases
    for s in st["summary"]:
        assert s["seeds"] == seeds and s["all_finite"] and not s["errors"], s
        assert np.isfinite(s["rmse"]["mean"]), s
    assert st["blur"] and all(np.isfinite(b["blur_mean"]) for b in st["blur"])


def test_stability_ladder(quick):
    """A §5.6 case (the inverting ramp) over each method's whole ladder: every point of every seed
    is finite, measured on the remapping pixels and their dark half, and drawn."""
    res, _, out = quick
    lad = res["stability"]["ladder_summary"]
    lp = res["level_params"]
    assert "inverted" in lp["stab_ladder_cases"]
    for m, n in (("FTV", len(lp["ftv"])), ("ACP", len(lp["spp"]))):
        pts = [p for p in lad["points"] if p["case"] == "inverted" and p["method"] == m]
        assert [p["index"] for p in pts] == list(range(n)), (m, pts)
        for p in pts:
            assert p["all_finite"] and not p["errors"] and p["n"] == lp["stab_ladder_seeds"], p
            assert p["key"] == "rmse_mask" and np.isfinite(p["rmse_mask"]) and np.isfinite(p["rmse_dark"]), p
    assert {(t["case"], t["method"]) for t in lad["trend"]} >= {("inverted", "FTV"), ("inverted", "ACP")}
    assert (out / "eval_stability_ladder.png").stat().st_size > 5000


def evaluate_report():
    from eval_lib import report
    return report


# ---- the measures on synthetic input -------------------------------------------------------------

def _scene_with(ramp, lookup):
    s = Scene(width=4, height=1)
    s.add_object("Floor")
    s.add_object("Ball", Remap(enabled=True, ramp=np.asarray(ramp, np.float32), lookup=lookup))
    return s


def test_fidelity_exact_ramp_colours_and_mixes():
    ramp = np.array([[0.05, 0.05, 1.0]] * 4 + [[1.0, 0.05, 0.05]] * 4, np.float32)
    s = _scene_with(ramp, "CONSTANT")
    ids = np.array([[1, 1, 1, 1]])
    w = np.array([0.2, 1.0, 3.0, 0.7])[:, None]
    pure = np.stack([ramp[0], ramp[-1], ramp[0], ramp[-1]]) * w            # w · t(u): on the ramp
    assert measures.fidelity(pure[None], s, ids)["share"] == 1.0
    mixed = (0.5 * ramp[0] + 0.5 * ramp[-1])[None].repeat(4, 0) * w         # a blend of two stops
    assert measures.fidelity(mixed[None], s, ids)["share"] == 0.0
    # LINEAR: the same blend lies on the segment between the two stops.
    lin = _scene_with(np.array([ramp[0], ramp[-1]]), "LINEAR")
    assert measures.fidelity(mixed[None], lin, ids)["share"] == 1.0
    # Off the colour by 5 % (on the ramp) and 20 % (not), along a direction of zero luminance so
    # the unit-luminance colour moves by exactly that share.
    hat = ramp[0] / luminance(ramp[0].astype(np.float64))
    n = np.linalg.norm(hat)
    v = np.array([0.7152, -0.2126, 0.0])
    v /= np.linalg.norm(v)
    assert abs(luminance(v)) < 1e-3
    for off, want in ((0.05, 1.0), (0.2, 0.0)):
        c = (hat + off * n * v)[None].repeat(4, 0)
        assert measures.fidelity(c[None], s, ids)["share"] == want, off


def test_boundary_width_of_a_ramp_edge():
    """A linear transition from c0 to c1 over k columns on a 40×40 object, any weight: blur_width's
    value is band area / (straddling neighbour pairs / √2) = band columns · √2 here."""
    c0, c1 = np.array([0.05, 0.05, 1.0]), np.array([1.0, 0.05, 0.05])
    s = _scene_with(np.array([c0, c1]), "CONSTANT")
    s.width = s.height = 40
    ids = np.ones((40, 40), np.int64)
    for k in (1, 10):
        x = np.arange(40)
        f = np.clip((x - 20 + k / 2) / k, 0, 1)                             # share of c1 per column
        img = ((1 - f)[:, None] * c0 + f[:, None] * c1)[None].repeat(40, 0) * 0.7
        wdt = measures.boundary_width(img, s, ids)
        band = ((f > 0.1) & (f < 0.9)).sum()                                 # columns in the band
        assert wdt == pytest.approx(band * 38 / (38 / np.sqrt(2)), rel=1e-6)  # interior rows: 38


def test_scene_hash_tracks_what_changes_the_image():
    s = _scene_with([[0, 0, 0], [1, 1, 1]], "LINEAR")
    h = refcache.scene_hash(s)
    s2 = _scene_with([[0, 0, 0], [1, 0, 1]], "LINEAR")
    assert refcache.scene_hash(s2) != h
    assert refcache.scene_hash(s2, include_remap=False) == refcache.scene_hash(s, include_remap=False)
    s2.width = 5
    assert refcache.scene_hash(s2, include_remap=False) != refcache.scene_hash(s, include_remap=False)
