"""Statistical and exact tests of native/bsdfs.py (sampling, pdfs, weights, Fresnel, GGX).

Method (../shared/notes/ppm-and-tests.md, "How trusted renderers test themselves"): χ² goodness of
fit of Closure.sample's directions against Closure.eval's pdf (tests/chi2.py: 1M samples per
case, bins in (cos θ, φ) about the geometric normal, uniform in θ where the pdf is peaky, cells
with expected count < 5 pooled, α = 0.01 Šidák-corrected over the suite's χ² cases), the weights
against f |cos| / pdf recomputed with eval, white-furnace energy bounds with tolerances from the
sample variance, exact delta lobes, closed-form Fresnel and GGX identities, hostile input.

Seeds: every case names its numpy default_rng seed; all tests are deterministic.
Closures are built directly from native.scene.Material rows (no scene, no tracer).
"""
from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import integrate, stats

from native.bsdfs import (ALPHA2_MIRROR, KIND_DIFFUSE, KIND_GLOSSY, KIND_NONE, KIND_TRANSMISSION, Closure,
                          MaterialTable, fresnel_dielectric, ggx_D, ggx_lambda)
from native import albedo
from native.albedo import dielectric_albedo_table, lookup
from native.image_io import luminance
from native.scene import Material
from tests.chi2 import (chi2_directions, chunked, cos_edges_theta, cos_edges_uniform, integrate_bins, make_frame,
                        sidak)

# A tilted geometric normal, so that every test also goes through the closure's own frame.
NG = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
FRAME = make_frame(NG)                     # (t, b, n = NG), the tests' own frame for binning
N_CHI2 = 1 << 20                           # samples per χ² case (~1M)
N_EVAL = 1 << 18                           # rows of the closure used to evaluate the pdf on bin grids
BLACK = (0.0, 0.0, 0.0)
WHITE = (1.0, 1.0, 1.0)


def direction(theta_deg, phi=0.4, side=1.0, frame=FRAME):
    """Unit vector (3,) at polar angle θ from frame's n (side −1: mirrored below), azimuth φ."""
    t, b, n = frame
    th = np.radians(theta_deg)
    return np.sin(th) * np.cos(phi) * t + np.sin(th) * np.sin(phi) * b + side * np.cos(th) * n


def tilted_normal(amount):
    """A shading normal tilted from NG toward the frame's t by `amount` (3,)."""
    v = NG + amount * FRAME[0]
    return v / np.linalg.norm(v)


def closure(materials, mat, wo, n=None, ng=None):
    """Closure of len(mat) rows; wo, n, ng: (3,) or (N, 3) (n defaults to ng, ng to NG)."""
    mat = np.asarray(mat, np.int64)
    N = len(mat)
    ng = np.broadcast_to(NG if ng is None else ng, (N, 3)).astype(np.float64)
    n = ng if n is None else np.broadcast_to(n, (N, 3)).astype(np.float64)
    wo = np.broadcast_to(wo, (N, 3)).astype(np.float64)
    return Closure(MaterialTable(materials), mat, n.copy(), ng.copy(), wo.copy())


def lambert(c=(0.8, 0.8, 0.8), sigma=0.0):
    return Material(diffuse=c, diffuse_roughness=sigma)


def ggx(roughness, color=WHITE, fresnel="NONE", ior=1.5, diffuse=BLACK, dist="GGX", tint=WHITE):
    return Material(diffuse=diffuse, glossy=color, glossy_alpha=roughness ** 2, glossy_fresnel=fresnel, ior=ior,
                    glossy_distribution=dist, glossy_f82_tint=tint)


def glass(roughness, tint=WHITE, ior=1.5, diffuse=BLACK, dist="GGX"):
    return Material(diffuse=diffuse, glass=tint, glass_alpha=roughness ** 2, ior=ior, glass_distribution=dist)


# -- χ² of the sampled directions against eval's pdf -------------------------------------------------
# (id, material, θo in degrees, side of wo (−1: exiting, below NG), shading-normal tilt, θ bins,
#  expected ∫pdf (None: not known in closed form), seed)
CHI2_CASES = [
    ("lambert-grazing85", lambert(), 85, 1, 0.0, "cos", 1.0, 11),
    ("ggx-r0.2-normal", ggx(0.2), 0, 1, 0.0, "theta", None, 12),
    ("ggx-r0.2-60", ggx(0.2), 60, 1, 0.0, "theta", None, 13),
    ("ggx-r0.5-30", ggx(0.5), 30, 1, 0.0, "theta", None, 14),
    ("ggx-r0.5-grazing87", ggx(0.5), 87, 1, 0.0, "theta", None, 15),
    ("ggx-r0.9-45", ggx(0.9), 45, 1, 0.0, "cos", None, 16),
    ("ggx-r0.9-grazing85", ggx(0.9), 85, 1, 0.0, "cos", None, 17),
    ("glass-enter-r0.3-40", glass(0.3), 40, 1, 0.0, "theta", None, 18),
    ("glass-enter-r0.7-70", glass(0.7), 70, 1, 0.0, "theta", None, 19),
    ("glass-exit-r0.3-30", glass(0.3), 30, -1, 0.0, "theta", None, 20),
    ("glass-exit-r0.7-60-tir", glass(0.7), 60, -1, 0.0, "theta", None, 21),
    ("principled-r0.3-20", ggx(0.3, fresnel="DIELECTRIC", diffuse=(0.8, 0.8, 0.8)), 20, 1, 0.0, "theta", None, 22),
    ("diffuse+metal-r0.4-75", ggx(0.4, color=(0.9, 0.6, 0.3), fresnel="CONDUCTOR", diffuse=(0.5, 0.3, 0.2)),
     75, 1, 0.0, "theta", None, 23),
    # Smooth glass under a diffuse lobe: the delta samples (probability p_s) have no density.
    ("diffuse+smooth-glass-45", glass(0.0, tint=(0.9, 0.9, 0.9), diffuse=(0.5, 0.5, 0.5)), 45, 1, 0.0, "cos",
     "1-p_s", 24),
    ("principled-shading-normal-40", ggx(0.3, fresnel="DIELECTRIC", diffuse=(0.8, 0.8, 0.8)), 40, 1, 0.3,
     "theta", None, 25),
    ("glass-exit-shading-normal-60", glass(0.7), 60, -1, 0.3, "theta", None, 26),
    # a Principled glass: its refraction tinted, its reflection white (records.Material.glass_reflect)
    ("glass-tinted-refraction-r0.3-40", dataclasses.replace(glass(0.3, tint=(0.5, 0.7, 0.9)), glass_reflect=(1, 1, 1)),
     40, 1, 0.0, "theta", None, 63),
    # Multiscatter GGX and F82 tint change weights, not sampling: the pdf must still be eval's.
    ("ms-f82-metal-r0.7-50", ggx(0.7, color=(0.95, 0.7, 0.3), fresnel="CONDUCTOR", dist="MULTI_GGX",
                                 tint=(0.5, 0.8, 1.0)), 50, 1, 0.0, "cos", None, 27),
    ("ms-glass-exit-r0.6-40", glass(0.6, tint=(0.9, 0.9, 0.9), dist="MULTI_GGX"), 40, -1, 0.0, "theta", None, 28),
    ("ms-principled-r0.8-70", ggx(0.8, fresnel="DIELECTRIC", diffuse=(0.8, 0.8, 0.8), dist="MULTI_GGX"), 70, 1, 0.0,
     "cos", None, 29),
    # Clear coat over the base lobes (a fourth lobe).
    ("coat-over-metal-r0.3-55", Material(diffuse=BLACK, glossy=(0.9, 0.6, 0.3), glossy_alpha=0.25,
                                         glossy_fresnel="CONDUCTOR", coat=0.8, coat_alpha=0.09, coat_ior=1.6,
                                         coat_tint=(0.6, 0.8, 1.0)), 55, 1, 0.0, "theta", None, 32),
    ("coat-smooth-over-diffuse-40", Material(diffuse=(0.8, 0.8, 0.8), coat=1.0, coat_alpha=0.0), 40, 1, 0.0,
     "cos", None, 33),
    # Oren–Nayar: cosine-weighted sampling, so ∫ pdf = 1 (but for what a tilted shading normal loses).
    ("oren-nayar-s1-60", lambert(sigma=1.0), 60, 1, 0.0, "cos", 1.0, 30),
    ("oren-nayar-s0.4-grazing85-shading-normal", lambert(c=(0.9, 0.5, 0.2), sigma=0.4), 85, 1, 0.2, "cos", None, 31),
    # Sheen (an LTC above the shading normal: ∫ pdf = 1 where n = ng), alone, over a diffuse base and
    # a coated metal, and a Sheen BSDF node's (added) lobe with a tilted shading normal.
    ("sheen-r0.3-60", Material(diffuse=BLACK, sheen=WHITE, sheen_roughness=0.3), 60, 1, 0.0, "cos", 1.0, 34),
    ("sheen-r0.05-grazing80", Material(diffuse=BLACK, sheen=WHITE, sheen_roughness=0.05), 80, 1, 0.0, "theta", 1.0,
     35),
    ("sheen-r1-over-diffuse-20", Material(diffuse=(0.5, 0.5, 0.5), sheen=(0.9, 0.6, 0.3), sheen_roughness=1.0), 20,
     1, 0.0, "cos", 1.0, 36),
    ("sheen-over-coated-metal-70", Material(diffuse=BLACK, glossy=(0.9, 0.6, 0.3), glossy_alpha=0.16,
                                            glossy_fresnel="CONDUCTOR", coat=0.7, coat_alpha=0.04,
                                            sheen=(0.8, 0.8, 0.8), sheen_roughness=0.5), 70, 1, 0.0, "theta",
     None, 37),
    ("sheen-node-r0.6-45-shading-normal", Material(diffuse=(0.3, 0.3, 0.3), sheen=(0.7, 0.7, 0.7),
                                                   sheen_roughness=0.6, sheen_layered=False), 45, 1, 0.25,
     "cos", None, 38),
    # A shading normal tilted away from the viewer far enough that the specular lobes' normal is
    # bent (shading_normal.closure_normals): the diffuse lobe keeps the unbent one (bsdf.Lobes.d_n).
    ("principled-r0.4-45-bent-normal-diffuse", ggx(0.4, fresnel="DIELECTRIC", diffuse=(0.8, 0.8, 0.8)), 45, 1,
     -0.6, "cos", None, 41),
    # The Sheen BSDF's Ashikhmin velvet: h sampled from its D (sheen.velvet_sample), reflections
    # below the horizon die (∫ pdf < 1); alone near grazing, and added to a diffuse base.
    ("velvet-s0.3-75", Material(diffuse=BLACK, sheen=WHITE, sheen_roughness=0.3, sheen_layered=False,
                                sheen_distribution="ASHIKHMIN"), 75, 1, 0.0, "theta", None, 39),
    ("velvet-s0.8-over-diffuse-35", Material(diffuse=(0.5, 0.5, 0.5), sheen=(0.9, 0.6, 0.3), sheen_roughness=0.8,
                                             sheen_layered=False, sheen_distribution="ASHIKHMIN"), 35, 1, 0.0,
     "cos", None, 40),
]
ALPHA_CHI2 = sidak(len(CHI2_CASES))


def sample_chunked(cl, u_lobe, u2):
    """cl.sample over len(u_lobe) draws, cl.N at a time (all rows of cl share material and wo).
    Returns a BSDFSample-like namespace of the concatenated arrays."""
    parts = [cl.sample(u_lobe[s:s + cl.N], u2[s:s + cl.N]) for s in range(0, len(u_lobe), cl.N)]
    assert all(len(p.pdf) == cl.N for p in parts), "draw count must be a multiple of cl.N"
    return SimpleNamespace(**{k: np.concatenate([getattr(p, k) for p in parts])
                              for k in ("wi", "weight", "pdf", "kind", "delta")})


def test_smooth_glass_tints_reflection_and_refraction_apart():
    """Smooth glass with glass_reflect r and glass t: it reflects with probability
    P = F lum(r) / (F lum(r) + (1 − F) lum(t)) (Cycles weighs the choice by the tints), weight
    r F / P, else t (1 − F) / (1 − P): the mean weight is F r + (1 − F) t per channel (4.5 standard
    errors of that two-valued weight, seed 5; the share reflected within 4.5 binomial ones)."""
    mat = dataclasses.replace(glass(0.0, tint=(0.5, 0.7, 0.9)), glass_reflect=(1.0, 0.9, 0.8))
    wo = direction(40.0)
    n = 1 << 16
    rng = np.random.default_rng(5)
    s = sample_chunked(closure([mat], np.zeros(n), wo), rng.random(n), rng.random((n, 2)))
    F = float(np.ravel(fresnel_dielectric(np.cos(np.radians(40.0)), 1.5))[0])
    r, t = np.array(mat.glass_reflect), np.array(mat.glass)
    P = F * luminance(r) / (F * luminance(r) + (1 - F) * luminance(t))
    a, b = r * F / P, t * (1 - F) / (1 - P)
    refl = s.kind == KIND_GLOSSY
    assert s.delta.all() and np.allclose(s.weight[refl], a) and np.allclose(s.weight[~refl], b)
    assert abs(refl.mean() - P) < 4.5 * np.sqrt(P * (1 - P) / n)
    se = np.sqrt(P * (1 - P) / n) * np.abs(a - b)
    assert np.all(np.abs(s.weight.mean(axis=0) - (F * r + (1 - F) * t)) < 4.5 * se + 1e-12)


def albedo_bound(mat):
    """(3,) upper bound of the directional albedo of a material: its lobes add (Lambert ρ, GGX and
    glass weights, a conductor's Schlick ≤ 1), the Principled layer shares 1 − F / F between them."""
    d, g, s = (np.array(x, float) for x in (mat.diffuse, mat.glossy, mat.glass))
    if mat.glass_reflect is not None:
        s = np.maximum(s, mat.glass_reflect)
    if mat.glossy_fresnel == "CONDUCTOR":
        g = np.where(g > 0, 1.0, 0.0)                 # Schlick runs from F0 up to 1 at grazing
    lay = np.maximum(d, g) if mat.glossy_fresnel == "DIELECTRIC" else d + g
    if mat.coat > 0 or max(mat.sheen) > 0:   # base × (1 − w A) + the layer's albedo (≤ w A): ≤ max(base, 1)
        return np.maximum(lay + s, 1.0)
    return lay + s


def _edges(kind):
    return (cos_edges_theta(90), 180) if kind == "theta" else (cos_edges_uniform(40), 80)


@pytest.mark.parametrize("case", CHI2_CASES, ids=[c[0] for c in CHI2_CASES])
def test_sampling_chi2_weights_and_energy(case):
    name, mat, theta, side, tilt, bins, want_integral, seed = case
    wo = direction(theta, side=side)
    # The shading normal is oriented like NG (as a mesh gives it); the closure flips both to wo.
    n_sh = tilted_normal(tilt) if tilt else None
    if n_sh is not None:
        assert np.dot(n_sh * side, wo) > 0.05                      # a usable shading normal
    # One closure of N_EVAL rows (same wo everywhere) serves the N_CHI2 samples in chunks and the
    # pdf on the bin grids.
    ev = closure([mat], np.zeros(N_EVAL), wo, n=n_sh)
    rng = np.random.default_rng(seed)
    s = sample_chunked(ev, rng.random(N_CHI2), rng.random((N_CHI2, 2)))
    alive = s.kind != KIND_NONE
    dens = alive & ~s.delta                                          # samples with a density
    assert np.isfinite(s.wi).all() and np.isfinite(s.weight).all() and np.isfinite(s.pdf).all()
    assert np.allclose(np.linalg.norm(s.wi[alive], axis=1), 1.0, atol=1e-9)
    assert (s.pdf[dens] > 0).all() and (s.weight >= 0).all()
    assert (s.weight[~alive] == 0).all() and (s.pdf[~alive] == 0).all()

    # χ² of the directions against eval's pdf.
    edges, n_phi = _edges(bins)
    res = chi2_directions(s.wi[dens], N_CHI2, chunked(lambda d: ev.eval(d)[1], N_EVAL), FRAME, edges, n_phi,
                          k_edge=16)                          # smooth pdfs: edges only at the horizon
    assert res.quadrature_ok(), res.describe()
    assert res.pvalue >= ALPHA_CHI2, f"{name}: {res.describe()}"

    # ∫ pdf dω = 1 − (delta part) − (absorbed part). Known exactly for Lambert and the delta mix;
    # otherwise it must match the fraction of samples that got a density (binomial, 4.5 σ).
    if want_integral == "1-p_s":
        lum_d = luminance(np.array(mat.diffuse, float))
        lum_s = luminance(np.array(mat.glass, float))
        want_integral = lum_d / (lum_d + lum_s)
        z = (s.delta.mean() - (1 - want_integral)) / np.sqrt(want_integral * (1 - want_integral) / N_CHI2)
        assert abs(z) < 4.5, (s.delta.mean(), 1 - want_integral)
    if want_integral is not None:
        assert abs(res.integral - want_integral) < 1e-3, res.describe()
    p = res.integral
    sd = np.sqrt(max(p * (1 - p), 1e-12) / N_CHI2)
    assert abs(res.binned_fraction - p) < 4.5 * sd + 1e-4, res.describe()
    assert res.integral <= 1.0 + 1e-3

    # Weight = f |cos θi| / pdf and pdf = eval's pdf, for the non-delta samples (first N_EVAL draws).
    k = N_EVAL
    f, pdf = ev.eval(s.wi[:k])
    cos = np.abs(s.wi[:k] @ (ev.n[0]))
    d = dens[:k]
    assert np.allclose(s.pdf[:k][d], pdf[d], rtol=1e-7, atol=0), name
    w_eval = f[d] * (cos[d] / pdf[d])[:, None]
    assert np.allclose(s.weight[:k][d], w_eval, rtol=1e-7, atol=1e-12), name
    # Where eval says 0 (below the surface, TIR, ...), sampling must not have produced a density.
    assert not (dens[:k] & (pdf == 0)).any()

    # Energy: E[weight] ≤ the lobes' summed colours per channel (lobes add; 1 for the single white
    # lobes), within z·SE (one-sided, Šidák over the suite's 3 channels × cases).
    z = stats.norm.isf(sidak(3 * len(CHI2_CASES)))
    mean = s.weight.mean(axis=0)
    se = s.weight.std(axis=0) / np.sqrt(N_CHI2)
    bound = albedo_bound(mat)
    assert (mean <= bound * (1 + 1e-9) + z * se).all(), (name, mean, se, bound)


# -- white furnace: every lobe and Fresnel mode at many angles, one vectorised closure ---------------
FURNACE_ROUGH = (0.05, 0.2, 0.5, 0.9)
FURNACE_THETA = (0.0, 45.0, 75.0, 89.0)


def _furnace(mats, per, seed, thetas=FURNACE_THETA):
    """White-furnace means: for each (label, roughness, material) and θo (both sides for glass),
    `per` samples. Returns labels [(label, r, θ, side)], mean (L, 3), SE (L, 3)."""
    rows, wos, labels = [], [], []
    for mi, (label, r, m) in enumerate(mats):
        for th in thetas:
            for side in ((1, -1) if m.glass != BLACK else (1,)):
                rows.append(np.full(per, mi))
                wos.append(np.tile(direction(th, side=side), (per, 1)))
                labels.append((label, r, th, side))
    mat = np.concatenate(rows)
    cl = closure([m for _, _, m in mats], mat, np.concatenate(wos))
    rng = np.random.default_rng(seed)
    s = cl.sample(rng.random(len(mat)), rng.random((len(mat), 2)))
    w = s.weight.reshape(len(labels), per, 3)
    return labels, w.mean(axis=1), w.std(axis=1) / np.sqrt(per)


def test_white_furnace_energy_bounds():
    """E[weight] ≤ 1 (+ z·SE, one-sided, Šidák over all rows × channels) for every white lobe:
    GGX with each Fresnel mode, rough glass from both sides (no 1/η² scaling: an importance
    albedo, ≤ 1), at normal to grazing incidence."""
    mats = []
    for r in FURNACE_ROUGH:
        mats += [("ggx-none", r, ggx(r)),
                 ("ggx-conductor-F0=1", r, ggx(r, fresnel="CONDUCTOR")),
                 ("ggx-conductor-gold", r, ggx(r, color=(1.0, 0.78, 0.34), fresnel="CONDUCTOR")),
                 ("ggx-dielectric-only", r, ggx(r, fresnel="DIELECTRIC")),
                 ("glass-ior1.5", r, glass(r)),
                 ("glass-ior1.33", r, glass(r, ior=1.33))]
    labels, mean, se = _furnace(mats, 8_000, 31)
    z = stats.norm.isf(sidak(3 * len(labels)))
    over = mean > 1.0 + z * se + 1e-12
    assert not over.any(), [(labels[i], mean[i], se[i]) for i in np.nonzero(over.any(axis=1))[0]]
    # Sanity of the estimator itself: a near-smooth white conductor at normal incidence keeps
    # almost everything (single-scatter GGX at α = 0.0025 loses ≪ 1%).
    i = labels.index(("ggx-conductor-F0=1", 0.05, 0.0, 1))
    assert (mean[i] > 0.99).all(), mean[i]


PRINCIPLED = [(f"principled-ior{ior}", r, ggx(r, fresnel="DIELECTRIC", diffuse=WHITE, ior=ior))
              for r in FURNACE_ROUGH for ior in (1.5, 2.5)]


def test_white_furnace_principled_layer_within_documented_approximation():
    """The Principled layer (diffuse × (1 − A(n·ωo)) under GGX × F(ωo·h), native/albedo.py) loses
    energy where the single-scattering lobe does (as in Cycles) and must never gain more than the
    table's interpolation error (1e-3) plus the estimator's noise."""
    labels, mean, se = _furnace(PRINCIPLED, 20_000, 40, thetas=(0.0, 20.0, 45.0, 60.0, 75.0, 89.0))
    z = stats.norm.isf(sidak(3 * len(labels)))
    over = mean > 1.0 + 1e-3 + z * se
    assert not over.any(), [(labels[i], mean[i], se[i]) for i in np.nonzero(over.any(axis=1))[0]]


def test_white_furnace_principled_layer_exact_bound():
    """With the diffuse weighted by 1 − A(μo), A the lobe-averaged Fresnel ≥ the lobe's albedo
    (native/albedo.py, as Cycles), the layer never gains energy."""
    labels, mean, se = _furnace([PRINCIPLED[2]], 200_000, 41, thetas=(45.0,))
    assert PRINCIPLED[2][1] == 0.2
    z = stats.norm.isf(ALPHA_CHI2)
    assert (mean <= 1.0 + z * se).all(), (mean, se)


def test_lambert_white_is_exactly_one_and_delta_lobes_keep_their_colour():
    N = 20_000
    rng = np.random.default_rng(32)
    mats = [lambert(WHITE), ggx(0.0, color=WHITE), glass(0.0, tint=WHITE)]
    for mi, sides in ((0, (1,)), (1, (1,)), (2, (1, -1))):
        for th in (0.0, 30.0, 60.0, 85.0, 89.5):
            for side in sides:
                cl = closure(mats, np.full(N, mi), direction(th, side=side))
                s = cl.sample(rng.random(N), rng.random((N, 2)))
                assert (s.kind != KIND_NONE).all(), (mi, th, side)
                assert np.allclose(s.weight, 1.0, rtol=1e-12), (mi, th, side, s.weight.min(), s.weight.max())


# -- delta lobes ------------------------------------------------------------------------------------

def reflect_about(wo, n):
    return 2 * (wo @ n) * n - wo


def schlick_ref(f0, cos):
    f0 = np.asarray(f0, float)
    return f0 + (1 - f0) * (1 - cos) ** 5


def fresnel_ref(cos_i, eta):
    """Unpolarised dielectric Fresnel from the s and p amplitudes (Born & Wolf), eta = n_t / n_i."""
    cos_i = abs(cos_i)
    sin_t2 = (1 - cos_i ** 2) / eta ** 2
    if sin_t2 >= 1:
        return 1.0
    cos_t = np.sqrt(1 - sin_t2)
    rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t)
    rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t)
    return 0.5 * (rs * rs + rp * rp)


@pytest.mark.parametrize("theta", [0.0, 35.0, 70.0, 88.0])
def test_mirror_reflection_law_and_weights(theta):
    wo = direction(theta, phi=1.1)
    c = np.cos(np.radians(theta))
    F0 = (0.9, 0.6, 0.3)
    cases = [(ggx(0.0, color=(0.9, 0.7, 0.5)), np.array([0.9, 0.7, 0.5])),
             (ggx(np.sqrt(np.sqrt(ALPHA2_MIRROR)) * 0.9, color=(0.9, 0.7, 0.5)), np.array([0.9, 0.7, 0.5])),
             (ggx(0.0, color=F0, fresnel="CONDUCTOR"), schlick_ref(F0, c)),
             (ggx(0.0, color=WHITE, fresnel="DIELECTRIC", ior=1.5), np.full(3, fresnel_ref(c, 1.5)))]
    N = 1000
    rng = np.random.default_rng(33)
    for mat, want in cases:
        cl = closure([mat], np.zeros(N), wo)
        s = cl.sample(rng.random(N), rng.random((N, 2)))
        assert s.delta.all() and (s.kind == KIND_GLOSSY).all() and (s.pdf == 0).all()
        assert np.allclose(s.wi, reflect_about(wo, NG), atol=1e-9)
        assert np.allclose(s.weight, want, rtol=1e-9), (mat, s.weight[0], want)
        f, pdf = cl.eval(s.wi)                                         # delta lobes: nothing to evaluate
        assert (f == 0).all() and (pdf == 0).all()


def test_mirror_under_diffuse_lobe_probabilities():
    """Mirror + Lambert: the mirror is chosen with p_g ∝ luminance, its weight is colour / p_g."""
    g, dcol = np.array([0.6, 0.5, 0.4]), np.array([0.2, 0.3, 0.4])
    p_g = luminance(g) / (luminance(g) + luminance(dcol))
    N = 200_000
    wo = direction(50.0)
    cl = closure([ggx(0.0, color=tuple(g), diffuse=tuple(dcol))], np.zeros(N), wo)
    rng = np.random.default_rng(34)
    s = cl.sample(rng.random(N), rng.random((N, 2)))
    z = (s.delta.mean() - p_g) / np.sqrt(p_g * (1 - p_g) / N)
    assert abs(z) < 4.5, (s.delta.mean(), p_g)
    assert np.allclose(s.weight[s.delta], g / p_g, rtol=1e-9)
    nd = ~s.delta
    assert (s.kind[nd] == KIND_DIFFUSE).all()
    assert np.allclose(s.weight[nd], dcol / (1 - p_g), rtol=1e-9)


@pytest.mark.parametrize("theta,side", [(0.0, 1), (50.0, 1), (85.0, 1), (0.0, -1), (30.0, -1), (41.0, -1),
                                        (50.0, -1), (80.0, -1)])
def test_smooth_glass_snell_fresnel_and_tint(theta, side):
    ior, tint = 1.5, np.array([0.9, 0.8, 0.7])
    N = 200_000
    wo = direction(theta, phi=2.0, side=side)
    cl = closure([glass(0.0, tint=tuple(tint), ior=ior)], np.zeros(N), wo)
    rng = np.random.default_rng(35 + int(theta) + (side < 0) * 100)
    s = cl.sample(rng.random(N), rng.random((N, 2)))
    assert s.delta.all() and (s.pdf == 0).all()
    n = NG * side                                                    # the normal on wo's side
    eta = ior if side > 0 else 1 / ior
    c = np.cos(np.radians(theta))
    F = fresnel_ref(c, eta)
    refl = s.kind == KIND_GLOSSY
    tran = s.kind == KIND_TRANSMISSION
    assert (refl | tran).all()
    # Reflection probability = Fresnel (binomial, 4.5 σ; exact where F is 0 or 1).
    if 0 < F < 1:
        z = (refl.mean() - F) / np.sqrt(F * (1 - F) / N)
        assert abs(z) < 4.5, (refl.mean(), F)
    else:
        assert refl.mean() == F
    # Directions: the reflection law and Snell's law in the plane of incidence.
    assert np.allclose(s.wi[refl], reflect_about(wo, n), atol=1e-9)
    if tran.any():
        wt = s.wi[tran]
        sin_i = np.sqrt(max(0.0, 1 - c * c))
        cos_t = -(wt @ n)
        sin_t = np.linalg.norm(wt - np.outer(wt @ n, n), axis=1)
        assert (cos_t > 0).all()
        assert np.allclose(eta * sin_t, sin_i, atol=1e-9)            # η_i sin θi = η_t sin θt
        assert np.allclose(wt @ np.cross(n, wo), 0.0, atol=1e-9)     # coplanar with n and wo
        if sin_i > 1e-9:                                             # on the far side of n from wo
            assert ((wt - np.outer(wt @ n, n)) @ (wo - (wo @ n) * n) < 0).all()
    # Weights: the tint on both events (no 1/η² scaling, lobe chosen ∝ F).
    assert np.allclose(s.weight, tint, rtol=1e-9)


# -- Fresnel ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("n", [1.33, 1.45, 1.5, 2.4])
def test_fresnel_normal_incidence(n):
    want = ((n - 1) / (n + 1)) ** 2
    got = fresnel_dielectric(np.array([1.0, -1.0]), np.array([n, n]))
    assert np.allclose(got, want, rtol=1e-12)
    # From inside (η = 1/n) the normal-incidence reflectance is the same.
    assert np.allclose(fresnel_dielectric(np.array([1.0]), np.array([1 / n])), want, rtol=1e-12)


def test_fresnel_against_s_and_p_amplitudes_tir_and_brewster():
    cos = np.linspace(0.0, 1.0, 2001)
    for eta in (1.5, 1 / 1.5, 1.33, 1 / 1.33, 2.4):
        got = fresnel_dielectric(cos, np.full_like(cos, eta))
        want = np.array([fresnel_ref(c, eta) for c in cos])
        assert np.allclose(got, want, rtol=1e-9, atol=1e-12), eta
        assert ((got >= 0) & (got <= 1)).all()
    # Total internal reflection beyond the critical angle, from inside glass.
    crit = np.arcsin(1 / 1.5)
    th = np.linspace(crit + 1e-6, np.pi / 2, 50)
    assert (fresnel_dielectric(np.cos(th), np.full_like(th, 1 / 1.5)) == 1.0).all()
    th = np.linspace(0, crit - 1e-3, 50)
    assert (fresnel_dielectric(np.cos(th), np.full_like(th, 1 / 1.5)) < 1.0).all()
    # Brewster's angle: the p component vanishes, F = Rs / 2.
    tb = np.arctan(1.5)
    ci, ct = np.cos(tb), np.sqrt(1 - np.sin(tb) ** 2 / 1.5 ** 2)
    rs = ((ci - 1.5 * ct) / (ci + 1.5 * ct)) ** 2
    assert np.isclose(fresnel_dielectric(np.array([ci]), np.array([1.5]))[0], rs / 2, rtol=1e-9)
    # Grazing incidence reflects everything.
    assert np.isclose(fresnel_dielectric(np.array([0.0]), np.array([1.5]))[0], 1.0)


# -- GGX identities -----------------------------------------------------------------------------------

@pytest.mark.parametrize("alpha", [0.01, 0.04, 0.25, 0.5, 0.81, 1.0])
def test_ggx_D_is_normalised(alpha):
    """∫ D(h) cos θh dω = 2π ∫₀¹ D(μ) μ dμ = 1 (projected microfacet area = macro area)."""
    a2 = alpha * alpha
    f = lambda mu: 2 * np.pi * ggx_D(np.array([mu]), np.array([a2]))[0] * mu
    # The peak sits at μ = 1 with width ~α² in μ: split the interval there.
    pts = sorted({max(0.0, 1 - k * a2) for k in (1, 10, 100)})
    val = sum(integrate.quad(f, a, b, limit=200, epsabs=1e-12, epsrel=1e-10)[0]
              for a, b in zip([0.0] + pts, pts + [1.0]) if b > a)
    assert abs(val - 1.0) < 1e-6, val


@pytest.mark.parametrize("alpha,theta", [(0.04, 30.0), (0.25, 0.0), (0.25, 70.0), (0.81, 85.0), (1.0, 50.0)])
def test_ggx_visible_normals_normalised_with_smith_G1(alpha, theta):
    """Heitz 2014 Eq. (the visible-normal identity): ∫ G1(ωo) max(0, ωo·h) D(h) dω_h = cos θo, with
    G1 = 1 / (1 + Λ) and Λ of the notes — checks ggx_lambda and ggx_D together."""
    a2 = alpha * alpha
    wo = np.array([np.sin(np.radians(theta)), 0.0, np.cos(np.radians(theta))])
    G1 = 1.0 / (1.0 + ggx_lambda(np.array([wo[2]]), np.array([a2]))[0])
    fr = make_frame([0, 0, 1.0], hint=[1.0, 0, 0])

    def dens(h):
        return G1 * np.maximum(h @ wo, 0.0) * ggx_D(h[:, 2], np.full(len(h), a2))
    # Integrate to 1e-4 relative: use the χ² helper's adaptive bin quadrature, as if for 1e8 samples.
    p, unresolved = integrate_bins(dens, fr, cos_edges_theta(120, np.pi / 2), 120, 1e7, k0=4, k_max=32)
    assert abs(p.sum() - wo[2]) < 2e-4 * max(wo[2], 0.05), (p.sum(), wo[2])


def test_smith_lambda_and_height_correlated_G2_formula():
    rng = np.random.default_rng(36)
    cos = rng.uniform(0.02, 1.0, 1000)
    a2 = rng.uniform(1e-4, 1.0, 1000)
    tan2 = (1 - cos ** 2) / cos ** 2
    lam = (np.sqrt(1 + a2 * tan2) - 1) / 2                            # the notes' Λ
    assert np.allclose(ggx_lambda(cos, a2), lam, rtol=1e-10)
    # Equivalent closed form of G1 = 1 / (1 + Λ) = 2 / (1 + √(1 + α² tan²θ)).
    assert np.allclose(1 / (1 + ggx_lambda(cos, a2)), 2 / (1 + np.sqrt(1 + a2 * tan2)), rtol=1e-10)
    assert np.allclose(ggx_lambda(np.ones(3), np.array([0.01, 0.5, 1.0])), 0.0)


def _random_pairs(rng, K, lower=False):
    """K random (wo above NG, wi above or below) world direction pairs."""
    def hemi(k, sgn):
        v = rng.normal(size=(k, 3))
        v /= np.linalg.norm(v, axis=1, keepdims=True)
        return v * np.where(v @ NG * sgn < 0, -1, 1)[:, None]
    wo = hemi(K, 1)
    wi = hemi(K, -1 if lower else 1)
    keep = (np.abs(wo @ NG) > 0.02) & (np.abs(wi @ NG) > 0.02)
    return wo[keep], wi[keep]


def _ggx_ref(wo, wi, a2):
    """Independent GGX reflection D·G2 / (4 cos_i cos_o) and the half vector (notes' formulas)."""
    ci, co = wi @ NG, wo @ NG
    h = wo + wi
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    ch = h @ NG
    D = a2 / (np.pi * (1 + (a2 - 1) * ch * ch) ** 2)
    lam = lambda c: (np.sqrt(1 + a2 * (1 - c * c) / (c * c)) - 1) / 2
    G2 = 1 / (1 + lam(ci) + lam(co))
    return D * G2 / (4 * ci * co), h


@pytest.mark.parametrize("roughness", [0.2, 0.5, 0.9])
def test_eval_matches_closed_forms_and_reciprocity(roughness):
    rng = np.random.default_rng(37)
    wo, wi = _random_pairs(rng, 4000)
    K = len(wo)
    a2 = roughness ** 4
    base, h = _ggx_ref(wo, wi, a2)
    F0 = np.array([0.9, 0.6, 0.3])
    g = np.array([0.7, 0.8, 0.9])
    dcol = np.array([0.5, 0.4, 0.3])
    mats = [lambert(tuple(dcol)), ggx(roughness, color=tuple(g)), ggx(roughness, color=tuple(F0), fresnel="CONDUCTOR"),
            ggx(roughness, color=tuple(g), fresnel="DIELECTRIC", ior=1.5, diffuse=tuple(dcol))]
    co = wo @ NG
    oh = np.sum(wo * h, axis=1)
    Fd = np.array([fresnel_ref(c, 1.5) for c in oh])
    # The diffuse under the Principled layer is weighted by 1 − A(n·ωo), A the layer's lobe-averaged
    # Fresnel table (native/albedo.py, tested in tests/test_albedo.py), linear in μ between nodes.
    A = lookup(dielectric_albedo_table(roughness ** 2, 1.5), co)
    wants = [np.tile(dcol / np.pi, (K, 1)),
             base[:, None] * g,
             base[:, None] * (F0 + (1 - F0) * (1 - oh[:, None]) ** 5),
             base[:, None] * g * Fd[:, None] + dcol * (1 - A)[:, None] / np.pi]
    for mi, want in enumerate(wants):
        f, pdf = closure(mats, np.full(K, mi), wo).eval(wi)
        assert np.allclose(f, want, rtol=1e-9, atol=1e-14), (mi, np.abs(f - want).max())
        assert (pdf > 0).all()
        # Reciprocity f(ωo, ωi) = f(ωi, ωo) — not for the Principled layer, whose diffuse part is
        # weighted by 1 − A(n·ωo) (native/albedo.py; Cycles' is not reciprocal either).
        if mi < 3:
            f2, _ = closure(mats, np.full(K, mi), wi).eval(wo)
            assert np.allclose(f, f2, rtol=1e-9, atol=1e-14), mi
        # Directions below the surface have no reflection.
        f3, p3 = closure(mats, np.full(K, mi), wo).eval(wi - 2 * np.outer(wi @ NG, NG))
        assert (f3 == 0).all() and (p3 == 0).all()


@pytest.mark.parametrize("roughness", [0.3, 0.7])
def test_rough_glass_eval_closed_form_and_generalised_reciprocity(roughness):
    """Walter et al. 2007 without the 1/η² radiance scaling: reflection symmetric; transmission
    f(ωo → ωi; η) = η² f(ωi → ωo; 1/η) (the swapped pair sees the interface from the other side)."""
    rng = np.random.default_rng(38)
    ior = 1.5
    a2 = roughness ** 4
    tint = np.array([0.9, 0.8, 0.7])
    mats = [glass(roughness, tint=tuple(tint), ior=ior)]
    lam = lambda c: (np.sqrt(1 + a2 * (1 - c * c) / (c * c)) - 1) / 2
    D = lambda ch: np.where(ch > 0, a2 / (np.pi * (1 + (a2 - 1) * ch * ch) ** 2), 0.0)
    # Reflection (both sides of the interface).
    for side in (1, -1):
        wo, wi = _random_pairs(rng, 3000)
        wo, wi = wo * side, wi * side
        eta = ior if side > 0 else 1 / ior
        K = len(wo)
        n = NG * side
        h = (wo + wi) / np.linalg.norm(wo + wi, axis=1, keepdims=True)
        ci, co, oh = wi @ n, wo @ n, np.sum(wo * h, axis=1)
        F = np.array([fresnel_ref(c, eta) for c in oh])
        want = (F * D(h @ n) / (1 + lam(ci) + lam(co)) / (4 * ci * co))[:, None] * tint
        f, _ = closure(mats, np.zeros(K), wo).eval(wi)
        assert np.allclose(f, want, rtol=1e-9, atol=1e-14), side
        f2, _ = closure(mats, np.zeros(K), wi).eval(wo)
        assert np.allclose(f, f2, rtol=1e-9, atol=1e-14)
    # Transmission from outside (η = 1.5) and the swapped pair from inside.
    wo, wi = _random_pairs(rng, 4000, lower=True)
    K = len(wo)
    eta = ior
    h = -(wi * eta + wo)
    h /= np.linalg.norm(h, axis=1, keepdims=True)
    h *= np.where(h @ NG < 0, -1, 1)[:, None]
    ci, co = wi @ NG, wo @ NG
    oh, ih = np.sum(wo * h, axis=1), np.sum(wi * h, axis=1)
    ok = (oh > 0) & (ih < 0)
    F = np.array([fresnel_ref(c, eta) for c in oh])
    ft = (1 - F) * D(h @ NG) / (1 + lam(ci) + lam(co)) * np.abs(ih * oh) / (np.abs(ci) * co * (ih + oh / eta) ** 2)
    want = np.where(ok, ft, 0.0)[:, None] * tint
    f, pdf = closure(mats, np.zeros(K), wo).eval(wi)
    assert np.allclose(f, want, rtol=1e-8, atol=1e-14), np.abs(f - want).max()
    assert ok.sum() > 500 and (pdf[ok] > 0).all()
    f2, _ = closure(mats, np.zeros(K), wi).eval(wo)
    assert np.allclose(f, eta * eta * f2, rtol=1e-8, atol=1e-14)


def test_rough_glass_at_ior_one_passes_straight_through():
    """IOR 1 (index-matched): the refraction is a delta, wi = −wo with the tint (as in Cycles)."""
    N = 1000
    rng = np.random.default_rng(39)
    for side in (1, -1):
        wo = direction(40.0, side=side)
        cl = closure([glass(0.5, tint=(0.9, 0.8, 0.7), ior=1.0)], np.zeros(N), wo)
        s = cl.sample(rng.random(N), rng.random((N, 2)))
        assert (s.kind == KIND_TRANSMISSION).all() and s.delta.all()
        assert np.allclose(s.wi, -wo, atol=1e-9)
        assert np.allclose(s.weight, [0.9, 0.8, 0.7])


# -- hostile input ------------------------------------------------------------------------------------

def test_hostile_input_gives_finite_or_zero_output():
    nan, inf = np.nan, np.inf
    mats = [lambert(), ggx(0.5, fresnel="CONDUCTOR"), ggx(0.0, fresnel="DIELECTRIC", diffuse=(0.5,) * 3),
            glass(0.5), glass(0.0), glass(0.5, ior=1.0), glass(0.0, ior=1.0),
            Material(diffuse=(0.3,) * 3, glossy=WHITE, glossy_alpha=1.0, glass=WHITE, glass_alpha=1.0, ior=0.5),
            Material(diffuse=(nan, inf, -1.0), glossy=(inf,) * 3, glossy_alpha=0.3, ior=1.5)]
    vecs = [[0, 0, 1], [nan, 0, 1], [0, 0, 0], [nan, nan, nan], [inf, 0, 0], [1e-300, 0, 0], [0, 0, -1],
            [1, 0, 0], [0.6, 0, 0.8]]
    rows = [(m, n, g, w) for m in range(len(mats)) for n in vecs for g in vecs for w in vecs]
    mat = np.array([r[0] for r in rows])
    n, ng, wo = (np.array([r[i] for r in rows], float) for i in (1, 2, 3))
    with np.errstate(all="ignore"):
        cl = Closure(MaterialTable(mats), mat, n, ng, wo)
        M = len(mat)
        for ul in (0.0, 0.5, 1 - 1e-12, 1.0):
            for u2 in (0.0, 0.5, 1.0):
                s = cl.sample(np.full(M, ul), np.full((M, 2), u2))
                for a in (s.wi, s.weight, s.pdf):
                    assert np.isfinite(a).all(), (ul, u2)
                assert (s.weight >= 0).all() and (s.pdf >= 0).all()
        for wi in vecs:
            f, pdf = cl.eval(np.tile(np.array(wi, float), (M, 1)))
            assert np.isfinite(f).all() and np.isfinite(pdf).all(), wi
            assert (f >= 0).all() and (pdf >= 0).all()


def test_oren_nayar_closed_form_reciprocity_and_white_furnace():
    """Oren–Nayar (Cycles 4.3+: Fujii's improved model plus OpenPBR's multiple scattering) against
    its closed form written out here, f(ωo, ωi) = f(ωi, ωo), and a white lobe's albedo is 1 at
    every angle (seed 51, 2^17 samples per angle: standard error < 1e-3, bound 4.5 SE)."""
    rng = np.random.default_rng(50)
    K = 64
    wo = np.array([direction(t, phi=p) for t, p in zip(rng.uniform(0, 85, K), rng.uniform(0, 6.28, K))])
    wi = np.array([direction(t, phi=p) for t, p in zip(rng.uniform(0, 85, K), rng.uniform(0, 6.28, K))])
    rho, sig = np.array([0.9, 0.5, 0.2]), 0.7
    mats = [lambert(tuple(rho), sigma=sig), lambert(WHITE, sigma=1.0)]
    a = 1 / (np.pi + sig * (np.pi / 2 - 2 / 3))
    b = sig * a

    def G(c):
        s, th = np.sqrt(1 - c * c), np.arccos(c)
        return s * (th - 2 / 3 - s * c) + 2 / 3 * (s / c) * (1 - s ** 3)
    co, ci = wo @ NG, wi @ NG
    s = np.sum(wo * wi, axis=1) - co * ci
    s = np.where(s > 0, s / np.maximum(co, ci), s)
    e_avg = a * np.pi + (2 * np.pi - 5.6) / 3 * b
    ems = rho ** 2 * (e_avg / (1 - e_avg)) / (np.pi * (1 - rho * (1 - e_avg)))
    want = rho * ((a + b * s)[:, None] + ems * ((1 - (a * np.pi + b * G(co))) * (1 - (a * np.pi + b * G(ci))))[:, None])
    f, pdf = closure(mats, np.zeros(K), wo).eval(wi)
    assert np.allclose(f, want, rtol=1e-9, atol=1e-14)
    assert np.allclose(pdf, ci / np.pi, rtol=1e-12)
    f2, _ = closure(mats, np.zeros(K), wi).eval(wo)
    assert np.allclose(f, f2, rtol=1e-9, atol=1e-14)
    rng = np.random.default_rng(51)
    N = 1 << 17
    for th in (0.0, 45.0, 80.0, 89.0):
        smp = closure(mats, np.ones(N), direction(th)).sample(rng.random(N), rng.random((N, 2)))
        mean, se = smp.weight.mean(axis=0), smp.weight.std(axis=0) / np.sqrt(N)
        assert (np.abs(mean - 1) < 4.5 * se + 1e-9).all(), (th, mean, se)


def test_sheen_closed_form_table_and_layering():
    """Sheen (Cycles' microfiber LTC, native/kernels/sheen.py) against its closed form written out
    here with (A, a, b) read bilinearly from the table at (μo, roughness): f cos θi = A D(ωi),
    pdf = D; D integrates to 1 over the hemisphere (so every sample of a lone sheen lobe weighs
    exactly A); a Principled sheen takes 1 − max(colour × A) from the lobes beneath, a Sheen BSDF
    node's lobe takes nothing. Seed 52."""
    tab = albedo.sheen_table()
    Nn = tab.shape[-1]

    def bilinear(r, mu):
        y, x = np.clip(r, 1e-3, 1) * (Nn - 1), np.clip(mu, 0, 1) * (Nn - 1)
        iy, ix = min(int(y), Nn - 2), min(int(x), Nn - 2)
        ty, tx = y - iy, x - ix
        t = tab[:, iy:iy + 2, ix:ix + 2]
        return ((1 - ty) * ((1 - tx) * t[:, 0, 0] + tx * t[:, 0, 1]) + ty * ((1 - tx) * t[:, 1, 0] + tx * t[:, 1, 1]))

    rng = np.random.default_rng(52)
    col = np.array([0.9, 0.6, 0.3])
    for r in (0.05, 0.37, 1.0):
        for th in (10.0, 55.0, 84.0):
            wo = direction(th)
            A, a, b = bilinear(r, np.cos(np.radians(th)))
            K = 4096
            wi = rng.normal(size=(K, 3))
            wi /= np.linalg.norm(wi, axis=1)[:, None]
            t, bt, n = FRAME
            # The sheen frame's x axis: ωo's projection on the tangent plane.
            xo = wo - n * (wo @ n)
            xo /= np.linalg.norm(xo)
            yo = np.cross(n, xo)
            x, y, z = wi @ xo, wi @ yo, wi @ n
            L = (a * x + b * z) ** 2 + (a * y) ** 2 + z ** 2
            D = np.where(z > 0, z / np.pi * (a / L) ** 2, 0.0)
            cl = closure([Material(diffuse=BLACK, sheen=tuple(col), sheen_roughness=r)], np.zeros(K), wo)
            f, pdf = cl.eval(wi)
            if A < 1e-5:                       # no lobe where the table's albedo vanishes (as Cycles)
                assert (f == 0).all() and (pdf == 0).all() and cl.p_sh[0] == 0, (r, th, A)
                continue
            up = z > 0
            assert np.allclose(f[up] * z[up, None], A * col * D[up, None], rtol=1e-9, atol=1e-14), (r, th)
            assert np.allclose(pdf, D, rtol=1e-9, atol=1e-14)
            # ∫ D dω over the hemisphere = 1 (midpoint rule in (cos θ, φ), 400 × 400).
            cg, pg = np.meshgrid((np.arange(400) + 0.5) / 400, (np.arange(400) + 0.5) / 400 * 2 * np.pi)
            sg = np.sqrt(1 - cg * cg)
            xg, yg = sg * np.cos(pg), sg * np.sin(pg)
            Lg = (a * xg + b * cg) ** 2 + (a * yg) ** 2 + cg ** 2
            integral = np.sum(cg / np.pi * (a / Lg) ** 2) * (1 / 400) * (2 * np.pi / 400)
            assert abs(integral - 1) < 2e-3, (r, th, integral)
            s = cl.sample(rng.random(K), rng.random((K, 2)))
            assert (s.kind == KIND_DIFFUSE).all()
            assert np.allclose(s.weight, A * col, rtol=1e-9), (r, th)
            # Layering: a Principled sheen over a diffuse takes 1 − max(colour A); a node's adds.
            base = (0.5, 0.4, 0.3)
            cl2 = closure([Material(diffuse=base, sheen=tuple(col), sheen_roughness=r),
                           Material(diffuse=base, sheen=tuple(col), sheen_roughness=r, sheen_layered=False)],
                          [0, 1], wo)
            assert np.allclose(cl2.diffuse[0], np.array(base) * (1 - col.max() * A), rtol=1e-12)
            assert np.allclose(cl2.diffuse[1], base, rtol=1e-12)


def test_velvet_closed_form_and_albedo_table():
    """The Ashikhmin velvet (Cycles' bsdf_ashikhmin_velvet.h) against its formula written out here,
    f cos θi = colour D G / (4 cos θo) with D = exp(−cot²θh/σ²) / (π σ² sin⁴θh), G = min(1,
    2 cosθh cosθi / (ωo·h), 2 cosθh cosθo / (ωo·h)), σ = max(roughness, 0.01); the albedo table
    (albedo.velvet_table, tools/measure_velvet_albedo.py, used for the lobe choice only) against
    a uniform-hemisphere estimate of ∫ f cos θi dω, within 4.5 SE + 1 % (the table's
    bilinear read between nodes); and every sample weighs at most 2 × colour. Seed 53."""
    rng = np.random.default_rng(53)
    col = np.array([0.9, 0.6, 0.3])
    for r in (0.0, 0.35, 1.0):
        sig = max(r, 0.01)
        for th in (20.0, 60.0, 85.0):
            wo = direction(th)
            K = 1 << 16
            z = rng.random(K)
            ph = 2 * np.pi * rng.random(K)
            t, bt, n = FRAME
            wi = (np.sqrt(1 - z * z) * np.cos(ph))[:, None] * t + (np.sqrt(1 - z * z) * np.sin(ph))[:, None] * bt \
                + z[:, None] * n
            h = wi + wo
            h /= np.linalg.norm(h, axis=1)[:, None]
            ch, ho, co = h @ n, h @ wo, wo @ n
            s2 = 1 - ch * ch
            D = np.exp(-ch * ch / s2 / sig ** 2) / (np.pi * sig ** 2 * s2 * s2)
            G = np.minimum(1, np.minimum(2 * ch * z / ho, 2 * ch * co / ho))
            fc = D * G / (4 * co)
            mat = Material(diffuse=BLACK, sheen=tuple(col), sheen_roughness=r, sheen_layered=False,
                           sheen_distribution="ASHIKHMIN")
            cl = closure([mat], np.zeros(K), wo)
            f, pdf = cl.eval(wi)
            E = float(np.interp(r, np.linspace(0, 1, albedo.SHEEN_N), [np.interp(
                np.cos(np.radians(th)), np.linspace(0, 1, albedo.SHEEN_N), row) for row in albedo.velvet_table()]))
            est = fc * 2 * np.pi
            if E < 1e-5:                         # no lobe (as the microfiber's where its albedo vanishes)
                assert (f == 0).all() and cl.p_sh[0] == 0 and est.mean() < 1e-4, (r, th, E, est.mean())
                continue
            assert np.allclose(f * z[:, None], col * fc[:, None], rtol=1e-9, atol=1e-14), (r, th)
            assert abs(est.mean() - E) < 4.5 * est.std() / np.sqrt(K) + 0.01, (r, th, est.mean(), E)
            smp = cl.sample(rng.random(K), rng.random((K, 2)))
            assert (smp.weight <= 2 * col * (1 + 1e-9)).all() and (smp.kind[smp.pdf > 0] == KIND_DIFFUSE).all()


def test_shading_normal_into_the_surface_is_black_as_in_cycles():
    """A shading normal pointing into the surface (n·ng < 0, e.g. a World normal map's) reflects
    nothing, for a diffuse and a diffuse-over-GGX material: every front direction evaluates to 0
    and every sample dies (Cycles: its diffuse lobe's cosine / bump_shadowing_term and its
    microfacet lobes' view cosine are ≤ 0). The same materials with n = ng are not black."""
    rng = np.random.default_rng(13)
    N = 512
    wo = direction(20.0)
    n_in = -tilted_normal(0.3)                    # n·NG < 0; the viewer wo is in front of NG
    wi = np.array([direction(th, phi=ph) for th, ph in zip(np.degrees(np.arccos(rng.uniform(0.05, 1.0, N))),
                                                           rng.uniform(0, 2 * np.pi, N))])
    u_lobe, u2 = rng.random(N), rng.random((N, 2))
    mats = [lambert(), ggx(0.4, fresnel="DIELECTRIC", diffuse=(0.6, 0.5, 0.3))]
    for m in range(2):
        black = closure(mats, np.full(N, m), wo, n=n_in)
        f, _ = black.eval(wi)
        s = black.sample(u_lobe, u2)
        assert np.all(f == 0.0) and np.all(s.weight == 0.0)
        lit = closure(mats, np.full(N, m), wo)
        assert lit.eval(wi)[0].sum() > 0 and lit.sample(u_lobe, u2).weight.sum() > 0
