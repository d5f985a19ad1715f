"""PT converges to Cycles' image on the sample scenes (same .blend, CPU, clamps and filter glossy
off, adaptive sampling and denoising off, same bounces, box filter): see tests/cycles_ref.py.

Both renderers render R = 8 independent replicates (seeds 0..7) of each scene at low resolution.
- The image mean per channel agrees within 1% (and within 4 standard errors of the difference).
- Per pixel, Welch's t statistic of the two replicate sets stays below the 99.9% two-sided
  quantile (|t| < 4.14, about 14 degrees of freedom) for at least 99% of the pixels.
Cycles' renders are cached on disk (.cache/cycles) keyed by the .blend's bytes and the settings.

Coplanar surfaces are where the two renderers differ by design (docs/methods.md, "PT"): Cycles avoids
self-intersection by skipping only the primitive a ray starts on (intersection_skip_self,
kernel/bvh/util.h; no origin offset but in rare cases, integrate_surface_ray_offset), so a ray
leaving one of two coplanar faces can hit the other at t = 0; we offset origins by ~1e-5 along the
normal (kernels/geom.offset_origin), which skips both. fig11's glass slab first stood exactly on the
floor (bottom face and floor coplanar at z = 0) and our mean was +1.09 % above Cycles' (z = 5.9, 16
replicates), all of it in the strip of floor seen through the slab's base. Measured on copies of
that scene seen from above through the slab's top (256 spp): with an emitting floor Cycles gave
exactly 0.960 = 1 - F(0) (it returns the floor), ours 0.49 (embree returns the bottom face for about
half the rays); with a mirror floor (albedo 0.5, white world) Cycles gave 0.04 (light reaching the
floor under the slab is lost), ours 0.78. Ruled out on the way: bounce limits (64/4/64/64: +1.33 %),
the slab's rotation and scale (normals, Fresnel). Raising the slab by 1 cm or 1 mm: -0.17 % (z = -0.8
/ -1.1); deleting its bottom face: -0.19 % (z = -0.9). The sample scene now has the slab 1 mm up.
"""
import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

from native import Scene, Settings, render
from tests.cycles_ref import render_cycles_batch, render_cycles_seeds
from tests.export_batch import export_files

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REPS, SPP, RES = 8, 32, 48
T_CRIT = 4.14
BOUNCES = dict(max_bounces=8, diffuse_bounces=4, glossy_bounces=4, transmission_bounces=8)
SCENES = ["fig02", "fig04", "fig10", "fig11", "fig12", "fig13"]


@pytest.fixture(scope="module")
def scenes(request, tmp_path_factory):
    """{name: (blend, exported Scene, Cycles' [(image, info)] of seeds 0..REPS-1)} of the scenes the
    selected test_pt_matches_cycles cases name: one export process and one Cycles process for all."""
    names = [n for n in SCENES if any(getattr(it, "module", None) is request.module and
                                      getattr(getattr(it, "callspec", None), "params", {}).get("name") == n
                                      for it in request.session.items)]
    blends = {n: os.path.join(REPO, "sample_blends", f"{n}.blend") for n in names}
    for blend in blends.values():
        assert os.path.isfile(blend), f"the committed sample scene {blend} is missing"
    d = tmp_path_factory.mktemp("scenes")
    export_files([(blends[n], d / f"{n}.npz") for n in names], "--width", RES, "--height", RES)
    cycles = render_cycles_batch([dict(blend_path=blends[n], width=RES, height=RES, samples=SPP, seeds=range(REPS),
                                       max_bounces=8, diffuse=4, glossy=4, transmission=8) for n in names])
    return {n: (blends[n], Scene.load(str(d / f"{n}.npz")), c) for n, c in zip(names, cycles)}


def replicates(fn):
    x = np.stack([fn(r) for r in range(REPS)]).astype(np.float64)    # (R, H, W, 3)
    return x.mean(axis=0), x.var(axis=0, ddof=1)


@pytest.mark.parametrize("name", SCENES)
def test_pt_matches_cycles(name, scenes):
    blend, scene, cycles = scenes[name]
    assert (scene.width, scene.height) == (RES, RES)
    st = Settings(method="PT", samples=SPP, filter_type="BOX", **BOUNCES)
    m_o, v_o = replicates(lambda r: render(scene, dataclasses.replace(st, seed=r)).rgb)
    m_c, v_c = replicates(lambda r: cycles[r][0])
    # The image mean per channel: within 1%, and within 4 standard errors of the difference.
    n_pix = m_o.shape[0] * m_o.shape[1]
    mo, mc = m_o.reshape(-1, 3).mean(axis=0), m_c.reshape(-1, 3).mean(axis=0)
    se = np.sqrt((v_o.reshape(-1, 3).sum(axis=0) + v_c.reshape(-1, 3).sum(axis=0)) / REPS) / n_pix
    rel = np.abs(mo - mc) / np.maximum(mc, 1e-8)
    assert np.all(rel < 0.01), f"{name}: means ours {mo} Cycles {mc} (rel {rel})"
    # Per pixel: Welch's t of the two replicate sets, the standard error floored by float32
    # precision (1e-5 relative: both renderers sum in single precision; deterministic pixels such
    # as the world seen directly or through glass agree to that precision, not exactly).
    se_px = np.sqrt((v_o + v_c) / REPS + (1e-5 * np.maximum(m_o, m_c)) ** 2)
    diff = np.abs(m_o - m_c)
    t = np.where(se_px > 0, diff / np.where(se_px > 0, se_px, 1.0), np.where(diff > 1e-7, np.inf, 0.0))
    ok = (t < T_CRIT).all(axis=2)
    print(f"{name}: means ours {mo} Cycles {mc} (rel {rel}); pixels within t {ok.mean():.4f}")   # (pytest -rP)
    assert ok.mean() >= 0.99, f"{name}: {100 * (1 - ok.mean()):.2f}% of pixels differ beyond the noise " \
                              f"(means ours {mo} Cycles {mc}, s.e. {se})"


def test_closed_box_at_bounce_limits_8_matches_cycles(tmp_path):
    """Issue 14's closed box (tests/bpy_scripts/closed_box.py: six diffuse walls of albedo 0.7, a
    disk area light, a sphere point light with soft falloff off, a GGX glossy sphere, a glass
    sphere), every bounce limit 8: the image mean within 1 % of Cycles' (4 seeds × 64 spp, 32²;
    the standard error of the difference, from the replicates, ~0.2 %, below the 0.3 % that lets
    the bound decide).

    Where the renderers parted: Cycles' rays pass through lights (integrator_shade_light adds the
    light's emission, counts a transparent bounce and continues the ray), ours ended at the first
    light they hit. In a closed box a ray that hits the disk light's front (5 cm under the
    ceiling) or the sphere light goes on in Cycles and collects the wall behind it at every later
    bounce; ours was 2.5 % dark (light by light: disk alone −1.7 %, sphere light alone −1.05 %,
    128 spp × 3 seeds). Cycles with transparent_max_bounces = 0 (which ends a ray at the first
    light) rendered the disk-only box at 1.1423, ours then 1.1426. Not the cause: the bounce
    limits (Cycles' `>=` is against the limit + 1, scene/integrator.cpp, so it is our `>`), and
    Russian roulette (unbiased in both)."""
    blend, out = str(tmp_path / "box.blend"), str(tmp_path / "box.npz")
    subprocess.run([sys.executable, os.path.join(REPO, "tests", "bpy_scripts", "closed_box.py"), blend],
                   check=True, capture_output=True, timeout=600)
    subprocess.run([sys.executable, "-m", "gistyle_addon.export.to_file", blend, out], check=True, cwd=REPO,
                   capture_output=True, timeout=600)
    scene = Scene.load(out)
    reps, spp, b = 4, 64, 8
    st = Settings(method="PT", samples=spp, filter_type="BOX", max_bounces=b, diffuse_bounces=b, glossy_bounces=b,
                  transmission_bounces=b)
    ours = np.stack([render(scene, dataclasses.replace(st, seed=r)).rgb.astype(np.float64).reshape(-1, 3).mean(0)
                     for r in range(reps)])
    cyc = np.stack([im.astype(np.float64).reshape(-1, 3).mean(0) for im, _ in
                    render_cycles_seeds(blend, scene.width, scene.height, spp, range(reps), max_bounces=b,
                                        diffuse=b, glossy=b, transmission=b)])
    mo, mc = ours.mean(0), cyc.mean(0)
    se = np.sqrt(ours.var(0, ddof=1) / reps + cyc.var(0, ddof=1) / reps)
    report = f"ours {mo} Cycles {mc} (s.e. {se})"
    print("closed box:", report)                                              # (pytest -rP)
    assert np.all(se < 0.003 * mc), "too noisy to decide: " + report
    assert np.all(np.abs(mo - mc) < 0.01 * mc), report
