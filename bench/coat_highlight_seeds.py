"""The coat-and-sheen Cycles test's spheres under a sun, over many seeds: how often its "too noisy
to decide" gate (tests/test_cycles_materials.py, assert_row: SE of the difference over 4 seeds < 0.3 % of the
mean) fails for a renderer whose estimator is fixed, and for Cycles against itself.

    .venv/bin/python bench/coat_highlight_seeds.py [--seeds 32] [--spp 256] [--sun-angle RAD] [--cache-dir DIR]

Renders the spheres of test_default_principled_coat_and_sheen_variants_match_cycles under the
white world and the grid's sun (strength 1; its Angle --sun-angle, radians: 0, a delta light, by
default; the test's row has no sun, for the reason this measures) with PT and with Cycles for
seeds 0..S−1, and prints per sphere: the per-seed standard deviation of the inner-sphere mean
(% of the mean), the mean of ours / Cycles' over all seeds, the brightest pixel per seed of each
coat sphere, and the fraction of random draws of 4 of our seeds and 4 of Cycles' that the gate
calls too noisy (seed 0 of the draws: fixed).
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from native import Settings, render                                          # noqa: E402
from tests import test_cycles_materials as T                                 # noqa: E402
from tests.cycles_ref import render_cycles_seeds                             # noqa: E402

SPHERES = [{"node": "PRINCIPLED", "color": [0.8, 0.3, 0.2], "roughness": 0.5, "coat": [1.0, 0.03, 1.5, [1, 1, 1]]},
           {"node": "PRINCIPLED", "color": [1.0, 0.766, 0.336], "metallic": 1.0, "roughness": 0.5,
            "coat": [1.0, 0.03, 1.5, [1, 1, 1]]},
           {"node": "PRINCIPLED", "color": [0.8, 0.3, 0.2], "roughness": 0.5, "sheen": [1.0, 0.5, [1, 1, 1]]},
           {"node": "PRINCIPLED", "color": [1.0, 0.766, 0.336], "metallic": 1.0, "roughness": 1.0,
            "sheen": [1.0, 0.5, [1, 1, 1]]}]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=32)
    ap.add_argument("--spp", type=int, default=256)
    ap.add_argument("--sun-angle", type=float, default=0.0)
    ap.add_argument("--cache-dir", default=None)
    a = ap.parse_args()
    K, PX = len(SPHERES), T.PX
    with tempfile.TemporaryDirectory() as tmp:
        import pathlib
        blend, scene = T.sphere_rows(pathlib.Path(tmp), {"row": {"world": [1, 1, 1], "sun": [1.0, 0.9, -0.5, a.sun_angle],
                                                                 "spheres": SPHERES}})["row"]
        st = Settings(method="PT", samples=a.spp, filter_type="BOX", max_bounces=T.BOUNCES["max_bounces"],
                      diffuse_bounces=T.BOUNCES["diffuse"], glossy_bounces=T.BOUNCES["glossy"],
                      transmission_bounces=T.BOUNCES["transmission"])
        ours_img = [render(scene, dataclasses.replace(st, seed=s)).rgb.astype(np.float64) for s in range(a.seeds)]
        cyc_img = [im.astype(np.float64) for im, _ in
                   render_cycles_seeds(blend, PX * K, PX, a.spp, range(a.seeds), cache_dir=a.cache_dir, **T.BOUNCES)]
    for name, imgs in (("ours", ours_img), ("Cycles", cyc_img)):
        peak = [[float(im[:, k * PX:(k + 1) * PX].mean(-1).max()) for k in (0, 1)] for im in imgs]
        print(name, "brightest pixel per seed, coat spheres:", np.round(np.array(peak).T, 2).tolist())
    o = np.stack([T.sphere_means(im, K) for im in ours_img])
    c = np.stack([T.sphere_means(im, K) for im in cyc_img])
    for name, x in (("ours", o), ("Cycles", c)):
        print(name, "per-seed sd / mean per sphere (%, largest channel):",
              np.round(np.max(x.std(0, ddof=1) / x.mean(0), axis=1) * 100, 3).tolist())
    print("ours / Cycles, mean over seeds:", np.round((o.mean(0) / c.mean(0)).mean(1), 4).tolist())
    rng = np.random.default_rng(0)
    for name, x in (("ours vs Cycles", o), ("Cycles vs Cycles", c)):
        draws, fails = 2000, 0
        for _ in range(draws):
            i = rng.choice(len(x), 4, replace=False)
            j = rng.choice(len(c), 4, replace=False)
            if name.startswith("Cycles"):
                j = rng.choice(np.setdiff1d(np.arange(len(c)), i), 4, replace=False)
            se = np.sqrt(x[i].var(0, ddof=1) / 4 + c[j].var(0, ddof=1) / 4)
            fails += bool(np.any(se >= 0.003 * c[j].mean(0)))
        print(f"{name}: P(too noisy to decide) over {draws} draws of 4 + 4 seeds: {fails / draws:.2f}")


if __name__ == "__main__":
    main()
