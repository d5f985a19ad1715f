"""Anisotropic GGX (native/kernels/microfacet.py: ggx_D_aniso, ggx_lambda_aniso, sample_vndf_aniso,
eval_ggx_aniso) in the local frame (x = tangent, y = bitangent, z = normal): its identities, a χ²
test of visible-normal sampling + reflection against eval's pdf (tests/chi2.py), and a
white-furnace energy check (E[f cos θi / pdf] against the quadrature of f cos θi, and ≤ 1)."""
from __future__ import annotations

import numpy as np
import pytest
from numba import njit
from scipy import stats

from native.kernels.microfacet import (eval_ggx_aniso, ggx_D, ggx_D_aniso, ggx_lambda, ggx_lambda_aniso,
                                       reflect, sample_vndf, sample_vndf_aniso)
from tests.chi2 import chi2_directions, cos_edges_theta, integrate_bins, make_frame, sidak
from tests.test_coat_normal import pdf_of

LOCAL = make_frame([0, 0, 1.0], hint=[1.0, 0, 0])       # (t, b, n) = (x, y, z)


def local_dir(theta_deg, phi_deg):
    th, ph = np.radians(theta_deg), np.radians(phi_deg)
    return np.array([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)])


@njit(cache=True)
def _sample_n(wo, ax, ay, u):
    """wi (N, 3) and weight f cos θi / pdf (N,) of N VNDF samples (wi·z ≤ 0: weight 0)."""
    n = u.shape[0]
    wi = np.zeros((n, 3))
    w = np.zeros(n)
    o = (wo[0], wo[1], wo[2])
    for i in range(n):
        h = sample_vndf_aniso(o, ax, ay, u[i, 0], u[i, 1])
        d = reflect(o, h)
        wi[i, 0], wi[i, 1], wi[i, 2] = d
        f, p = eval_ggx_aniso(d, o, ax, ay)
        if p > 0:
            w[i] = f * d[2] / p
    return wi, w


@njit(cache=True)
def _eval_n(wo, ax, ay, wi):
    """f (N,), pdf (N,) of eval_ggx_aniso at directions wi (N, 3)."""
    n = wi.shape[0]
    f = np.zeros(n)
    p = np.zeros(n)
    o = (wo[0], wo[1], wo[2])
    for i in range(n):
        f[i], p[i] = eval_ggx_aniso((wi[i, 0], wi[i, 1], wi[i, 2]), o, ax, ay)
    return f, p


@njit(cache=True)
def _D_n(h, ax, ay):
    out = np.zeros(h.shape[0])
    for i in range(h.shape[0]):
        out[i] = ggx_D_aniso((h[i, 0], h[i, 1], h[i, 2]), ax, ay)
    return out


@njit(cache=True)
def _lambda_n(w, ax, ay):
    out = np.zeros(w.shape[0])
    for i in range(w.shape[0]):
        out[i] = ggx_lambda_aniso((w[i, 0], w[i, 1], w[i, 2]), ax, ay)
    return out


def test_isotropic_case_is_bit_identical_to_the_isotropic_functions():
    """αx = αy = α: the same D, Λ and visible normals as ggx_D, ggx_lambda, sample_vndf, to the bit
    (the anisotropic code is a drop-in for isotropic lobes)."""
    rng = np.random.default_rng(140)
    for a in (0.05, 0.3, 0.8):
        for _ in range(200):
            v = rng.normal(size=3)
            v /= np.linalg.norm(v)
            v[2] = abs(v[2]) + 1e-3
            v /= np.linalg.norm(v)
            t = (v[0], v[1], v[2])
            assert ggx_D_aniso(t, a, a) == pytest.approx(ggx_D(v[2], a * a), rel=1e-13)
            assert ggx_lambda_aniso(t, a, a) == pytest.approx(ggx_lambda(v[2], a * a), rel=1e-12, abs=1e-15)
            u0, u1 = rng.random(2)
            assert sample_vndf_aniso(t, a, a, u0, u1) == sample_vndf(t, a, u0, u1)


ANISO = [(0.1, 0.5), (0.6, 0.15), (0.3, 0.9)]


@pytest.mark.parametrize("ax,ay", ANISO)
def test_aniso_D_normalised_and_visible_normals_identity(ax, ay):
    """∫ D(h) cos θh dω = 1 (Heitz 2014 Eq. 4) and ∫ G1(ωo) max(0, ωo·h) D(h) dω_h = cos θo
    (Eq. 14, G1 = 1 / (1 + Λ)) at azimuths off the axes, so Λ's anisotropy is checked with D's."""
    edges = cos_edges_theta(48, np.pi / 2)       # 48 × 48 bins: quadrature error ~1e-7, far below 2e-4
    p, _ = integrate_bins(lambda h: _D_n(h, ax, ay) * h[:, 2], LOCAL, edges, 48, 1e7, k0=4, k_max=32)
    assert abs(p.sum() - 1.0) < 2e-4, p.sum()
    for th, ph in ((40.0, 30.0), (75.0, 110.0)):
        wo = local_dir(th, ph)
        G1 = 1.0 / (1.0 + ggx_lambda_aniso(tuple(wo), ax, ay))
        p, _ = integrate_bins(lambda h: G1 * np.maximum(h @ wo, 0.0) * _D_n(h, ax, ay), LOCAL, edges, 48, 1e7,
                              k0=4, k_max=32)
        assert abs(p.sum() - wo[2]) < 2e-4 * max(wo[2], 0.05), (th, ph, p.sum(), wo[2])


def test_aniso_lambda_closed_form_and_swap_symmetry():
    """Λ = (√(1 + (αx² x² + αy² y²)/z²) − 1)/2 (Heitz 2014 Eq. 86), and turning ω by 90° about z
    while swapping αx, αy leaves D and Λ unchanged."""
    rng = np.random.default_rng(141)
    w = rng.normal(size=(500, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    w[:, 2] = np.abs(w[:, 2]) + 0.02
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    ax, ay = 0.2, 0.7
    ref = 0.5 * (np.sqrt(1 + (ax ** 2 * w[:, 0] ** 2 + ay ** 2 * w[:, 1] ** 2) / w[:, 2] ** 2) - 1)
    assert np.allclose(_lambda_n(w, ax, ay), ref, rtol=1e-12)
    rot = np.stack([-w[:, 1], w[:, 0], w[:, 2]], axis=1)
    assert np.allclose(_lambda_n(rot, ay, ax), _lambda_n(w, ax, ay), rtol=1e-12)
    assert np.allclose(_D_n(rot, ay, ax), _D_n(w, ax, ay), rtol=1e-12)


CHI2 = [(0.1, 0.5, 30.0, 20.0, 1400), (0.6, 0.15, 60.0, 70.0, 1401), (0.3, 0.9, 80.0, 135.0, 1402)]
N = 1 << 19                                          # samples per χ² case
ALPHA_CHI2 = sidak(len(CHI2))


@pytest.mark.parametrize("ax,ay,theta,phi,seed", CHI2)
def test_aniso_sampling_chi2_and_white_furnace(ax, ay, theta, phi, seed):
    """χ² of VNDF-sampled reflections against eval's pdf (seeded, Šidák over the cases), weight =
    f cos θi / pdf, and energy: the mean weight (= E[G2/G1]) agrees with the quadrature of
    f cos θi within z·SE, and is ≤ 1 (a white lobe without Fresnel only loses energy)."""
    wo = local_dir(theta, phi)
    rng = np.random.default_rng(seed)
    wi, w = _sample_n(wo, ax, ay, rng.random((N, 2)))
    assert np.isfinite(wi).all() and np.isfinite(w).all() and (w >= 0).all()
    up = wi[:, 2] > 0
    edges = cos_edges_theta(90)
    res = chi2_directions(wi[up], N, lambda d: _eval_n(wo, ax, ay, d)[1], LOCAL, edges, 180, k_edge=16)
    assert res.quadrature_ok(), res.describe()
    assert res.pvalue >= ALPHA_CHI2, res.describe()
    # The pdf integrates to the fraction of reflections that stay above the surface.
    assert abs(res.binned_fraction - res.integral) < 4.5 * np.sqrt(res.integral * (1 - res.integral) / N) + 1e-4

    f, p = _eval_n(wo, ax, ay, wi[up][:4096])
    assert np.allclose(w[up][:4096], f * wi[up][:4096, 2] / p, rtol=1e-12)

    albedo, _ = integrate_bins(lambda d: _eval_n(wo, ax, ay, d)[0] * np.maximum(d[:, 2], 0.0), LOCAL,
                               cos_edges_theta(48, np.pi / 2), 48, 1e7, k0=4, k_max=32)
    E = albedo.sum()
    z = stats.norm.isf(sidak(2 * len(CHI2)) / 2)
    se = w.std() / np.sqrt(N)
    assert abs(w.mean() - E) < z * se + 2e-4, (w.mean(), se, E)
    assert E <= 1.0 and w.mean() <= 1.0 + z * se, (E, w.mean())


# -- the anisotropic glossy lobe in bsdfs.Closure (kernels/bsdf.orient_lobes) -----------------------
NG = np.array([0.3, -0.2, 0.93])
NG = NG / np.linalg.norm(NG)
TANGENT = np.cross(NG, [0.0, 0.0, 1.0]) + 0.4 * NG     # not orthogonal to n: orient_lobes projects it
N_CL = 1 << 18


def _closure(mats, wo, tangent, n_rows=N_CL):
    from native.bsdfs import Closure, MaterialTable
    return Closure(MaterialTable(mats), np.zeros(n_rows, np.int64), np.tile(NG, (n_rows, 1)),
                   np.tile(NG, (n_rows, 1)), np.tile(wo, (n_rows, 1)), tangent=tangent)


def _world(theta_deg, phi_deg, frame):
    t, b, n = frame
    d = local_dir(theta_deg, phi_deg)
    return d[0] * t + d[1] * b + d[2] * n


def test_closure_with_tangent_matches_the_local_lobe_and_isotropic_rows_are_unchanged():
    """A Principled-like conductor with aspect 2.5, rotation 0.1 turn: Closure.eval equals
    F · eval_ggx_aniso in the frame of the tangent rotated by 36° about n (F at the half vector),
    its samples pass χ² against that pdf, and the same material with aspect 1, or without a
    tangent, gives bit-identical state and f to the isotropic lobe."""
    from native.records import Material
    from native.kernels.fresnel import f82
    base = dict(glossy=(0.9, 0.6, 0.3), glossy_alpha=0.3, glossy_fresnel="CONDUCTOR", diffuse=(0.0, 0.0, 0.0),
                glossy_distribution="GGX")
    aniso = Material(glossy_aspect=2.5, glossy_rotation=0.1, **base)
    frame = make_frame(NG, hint=TANGENT)
    wo = _world(50.0, 200.0, frame)
    cl = _closure([aniso], wo, TANGENT)
    # Reference: the tangent's frame, rotated by 0.1 turn about n.
    t0, b0, n0 = frame
    r = 2 * np.pi * 0.1
    ta = np.cos(r) * t0 + np.sin(r) * b0
    ba = np.cross(n0, ta)
    rng = np.random.default_rng(1403)
    wi = rng.normal(size=(2000, 3))
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    wi[wi @ NG < 0] *= -1
    f, pdf = cl.eval(np.ascontiguousarray(np.concatenate([wi, np.tile(wi[:1], (N_CL - 2000, 1))]), np.float64))
    loc = lambda v: (v @ ta, v @ ba, v @ n0)
    ax, ay = 0.3 / 2.5, 0.3 * 2.5
    wo_a = loc(wo)
    for k in range(0, 2000, 97):
        w = tuple(float(x) for x in loc(wi[k]))
        fr, pr = eval_ggx_aniso(w, tuple(float(x) for x in wo_a), ax, ay)
        h = wi[k] + wo
        h /= np.linalg.norm(h)
        F = f82((0.9, 0.6, 0.3), tuple(cl.g_b[0]), float(h @ wo))
        assert np.allclose(f[k], np.array(F) * fr, rtol=1e-9, atol=1e-14), k
        assert np.isclose(pdf[k], pr, rtol=1e-9, atol=1e-14), k

    s = cl.sample(rng.random(N_CL), rng.random((N_CL, 2)))
    alive = s.kind != 0
    res = chi2_directions(s.wi[alive], N_CL, pdf_of(_closure([aniso], wo, TANGENT, 1 << 15)), make_frame(NG),
                          cos_edges_theta(60), 120, k_edge=16)
    assert res.quadrature_ok(), res.describe()
    assert res.pvalue >= sidak(1), res.describe()

    iso = [Material(**base), Material(glossy_aspect=2.5, glossy_rotation=0.1, **base)]
    c_iso = _closure(iso[:1], wo, TANGENT, 4096)
    for other in (_closure(iso[:1], wo, None, 4096), _closure(iso[1:], wo, None, 4096)):
        assert (other._state() == c_iso._state()).all()
    d = np.ascontiguousarray(wi[:4096] if len(wi) >= 4096 else np.resize(wi, (4096, 3)))
    assert (c_iso.eval(d)[0] == _closure(iso[1:], wo, None, 4096).eval(d)[0]).all()


# -- against Cycles: the exported anisotropic Principled and a coat with its own normal ---------------
ROW = {"world": [0.1, 0.1, 0.1], "sun": [3.0, 1.0, -0.5], "spheres": [
    {"node": "PRINCIPLED", "color": [0.9, 0.6, 0.3], "metallic": 1.0, "roughness": 0.4, "anisotropic": [0.8, 0.0]},
    {"node": "PRINCIPLED", "color": [0.9, 0.6, 0.3], "metallic": 1.0, "roughness": 0.4, "anisotropic": [0.8, 0.125]},
    {"node": "PRINCIPLED", "color": [0.8, 0.3, 0.2], "roughness": 0.6, "coat": [1.0, 0.25, 1.5, [1, 1, 1]],
     "coat_normal_map": [1.0, [0.8, 0.5, 0.8]]},
    {"node": "PRINCIPLED", "color": [0.9, 0.6, 0.3], "metallic": 1.0, "roughness": 0.4,
     "anisotropic_generated": [0.0, 0.5]},
    {"node": "PRINCIPLED", "color": [0.9, 0.6, 0.3], "metallic": 1.0, "roughness": 0.4, "anisotropic": [0.9, 0.0],
     "tangent_uv": True, "scale": [1.25, 0.5, 1.0]}]}
REPS, SPP, PX = 6, 64, 32
T_CRIT = 6.869            # Student t, 5 df, two-sided p = 0.001 (tests/test_shader_nodes.py)
BOUNCES = dict(max_bounces=8, diffuse=4, glossy=4, transmission=8)


def _transmission_row(amount):
    base = {"node": "PRINCIPLED", "color": [0.9, 0.9, 0.9], "roughness": 0.4}
    return {"world": [0.1, 0.1, 0.1], "sun": [3.0, 1.0, -0.5],
            "spheres": [dict(base, transmission=1.0, anisotropic=[amount, 0.0]),
                        dict(base, transmission=0.5, anisotropic=[amount, 0.0])]}


TRANSMISSION_SPP = 16


@pytest.fixture(scope="module")
def cycles_rows(tmp_path_factory):
    """{name: (our images, Cycles' images, exporter's output)}: ROW at REPS seeds × SPP and the two
    transmission rows (Anisotropic 0, 0.9) at seed 0 × TRANSMISSION_SPP, written by one
    tests/bpy_scripts/sphere_row.py process, exported by one (tests/export_batch.py) and rendered
    by one Cycles process."""
    import concurrent.futures
    import json
    import os
    import subprocess
    import sys

    from tests.cycles_ref import render_cycles_batch
    from tests.export_batch import export_files

    d = tmp_path_factory.mktemp("aniso_rows")
    here = os.path.dirname(os.path.abspath(__file__))
    specs = {"row": (ROW, range(REPS), SPP), "t0": (_transmission_row(0.0), [0], TRANSMISSION_SPP),
             "t9": (_transmission_row(0.9), [0], TRANSMISSION_SPP)}
    blends = {k: str(d / f"{k}.blend") for k in specs}
    outs = {k: str(d / f"{k}.npz") for k in specs}
    subprocess.run([sys.executable, os.path.join(here, "bpy_scripts", "sphere_row.py")]
                   + [a for k, (spec, _, _) in specs.items() for a in (blends[k], json.dumps(spec))],
                   check=True, capture_output=True, timeout=600)
    log = export_files([(blends[k], outs[k]) for k in specs])
    with concurrent.futures.ThreadPoolExecutor(1) as pool:      # Cycles' process renders while PT does
        cyc = pool.submit(render_cycles_batch, [dict(blend_path=blends[k], width=PX * len(spec["spheres"]), height=PX,
                                                     samples=spp, seeds=seeds, **BOUNCES)
                                                for k, (spec, seeds, spp) in specs.items()])
        ours = {k: _render_ours(outs[k], seeds, spp) for k, (spec, seeds, spp) in specs.items()}
        cyc = cyc.result()
    return {k: (ours[k], np.stack([im.astype(np.float64) for im, _ in c]), log) for k, c in zip(specs, cyc)}


def _render_ours(path, seeds, spp):
    """(len(seeds), H, W, 3) float64 PT images of the scene file at `path`, BOUNCES, box filter."""
    import dataclasses

    from native import Scene, Settings, render
    scene = Scene.load(path)
    st = Settings(method="PT", samples=spp, filter_type="BOX", max_bounces=BOUNCES["max_bounces"],
                  diffuse_bounces=BOUNCES["diffuse"], glossy_bounces=BOUNCES["glossy"],
                  transmission_bounces=BOUNCES["transmission"])
    return np.stack([render(scene, dataclasses.replace(st, seed=r)).rgb.astype(np.float64) for r in seeds])


def test_anisotropic_principled_and_coat_normal_match_cycles(cycles_rows):
    """tests/bpy_scripts/sphere_row.py's spheres exported (gistyle_addon.export) and rendered
    by PT and by Cycles, REPS seeds each (0..REPS−1), under a dim world and a sun: a metal with
    Anisotropic 0.8 at Rotation 0 and 0.125 (the Tangent unlinked: Cycles' radial tangent about the
    object's Z from its Generated coordinates), a coated dielectric whose Coat Normal is a
    tangent-space Normal Map of a constant colour (the coat's highlight moves, the base's does not),
    the metal with Anisotropic and Rotation driven per hit (Generated z, and 0.5 × Generated x:
    program.O_ANISO, O_ANISO_ROT), and an anisotropic metal on the UV map's tangent (Tangent node)
    of a sphere scaled (1.25, 0.5, 1): Cycles turns the UV tangent to world space by the normal
    matrix (svm_node_tangent: object_normal_transform), as export/attributes.place_corners.
    As tests/test_shader_nodes.py: per sphere (inner 90 % by radius) the means agree within 1 % with
    the standard error of the difference below 0.3 %, and per pixel Welch's t stays below T_CRIT at
    ≥ 99 % of the pixels. Rendered isotropic, or with the coat on the surface's normal, spheres 0–2
    are 1–5 % off and 11–38 % of the pixels within t; the scaled one with its tangent turned by M₃
    was 2.9 % off with 79 % of the pixels within t (checked by hand, docs/materials.md)."""
    ours, cyc, log = cycles_rows["row"]
    assert "gistyle: warning" not in log, log[-2000:]
    K = len(ROW["spheres"])
    y, x = np.mgrid[0:PX, 0:PX] + 0.5
    inner = (x - PX / 2) ** 2 + (y - PX / 2) ** 2 < (0.9 * PX / 3) ** 2
    fails = []
    for k in range(K):
        o = ours[:, :, k * PX:(k + 1) * PX][:, inner]
        c = cyc[:, :, k * PX:(k + 1) * PX][:, inner]
        mo, mc = o.mean(axis=(0, 1)), c.mean(axis=(0, 1))
        se = np.sqrt(o.mean(axis=1).var(axis=0, ddof=1) / REPS + c.mean(axis=1).var(axis=0, ddof=1) / REPS)
        var = o.var(axis=0, ddof=1) / REPS + c.var(axis=0, ddof=1) / REPS + (1e-4 * mc) ** 2
        ok_px = float((np.abs(o.mean(axis=0) - c.mean(axis=0)) / np.sqrt(var) < T_CRIT).all(axis=1).mean())
        line = (f"sphere {k}: ours {np.round(mo, 4).tolist()} Cycles {np.round(mc, 4).tolist()} "
                f"se {np.round(se / mc, 4).tolist()} pixels within t: {ok_px:.3f}")
        print(line)
        if not (np.all(se < 0.003 * mc) and np.all(np.abs(mo - mc) < 0.01 * mc) and ok_px >= 0.99):
            fails.append(line)
    assert not fails, "\n".join(fails)


# -- the Principled's transmission stays isotropic, as in Cycles -----------------------------------
def test_principled_transmission_ignores_anisotropic_as_cycles(cycles_rows):
    """Cycles 4.5 (and 5.x) sets the Principled's transmission closure up isotropic (svm
    closure.h: T = 0, αx = αy = roughness²) and its Glass BSDF has no Anisotropic input: only the
    specular layer above the base is anisotropic. Two rows, Anisotropic 0 and 0.9, the same seed:
    at Transmission 1 (no specular layer) both renderers' images agree to float rounding (measured
    max 7.1e-3 Cycles, 6.2e-3 ours at 16 spp: the anisotropic row takes the per-hit path; a path
    that samples another lobe or direction moves its pixel by its radiance / 16, ≥ 0.1 under this
    sun); at Transmission 0.5 the anisotropic specular layer changes both renderers' images (the
    control: measured 10.3 Cycles, 2.7 ours)."""
    (o0, c0, _), (o9, c9, _) = cycles_rows["t0"], cycles_rows["t9"]
    t1, t05 = slice(0, PX), slice(PX, 2 * PX)
    assert np.abs(c9[..., t1, :] - c0[..., t1, :]).max() < 1e-2
    assert np.abs(o9[..., t1, :] - o0[..., t1, :]).max() < 1e-2
    assert np.abs(c9[..., t05, :] - c0[..., t05, :]).max() > 0.1
    assert np.abs(o9[..., t05, :] - o0[..., t05, :]).max() > 0.1
