"""The Principled coat with its own normal (kernels/bsdf.setup_coat, bsdfs.Closure(coat_normal=...)):
the coat lobe equals the same coat set up about that normal (f cos θ to each closure's normal, pdf,
its albedo and tint taken at ωo·n_coat), and its samples pass a χ² test against eval's pdf
(tests/chi2.py, seeded)."""
from __future__ import annotations

import numpy as np

from native.bsdfs import Closure, MaterialTable
from native.records import Material
from tests.chi2 import chi2_directions, cos_edges_theta, make_frame, sidak

NG = np.array([0.0, 0.0, 1.0])
N_C = np.array([np.sin(np.radians(20.0)) * np.cos(0.7), np.sin(np.radians(20.0)) * np.sin(0.7),
                np.cos(np.radians(20.0))])                           # the coat's normal, 20° from n
WO = np.array([-0.5, 0.2, 0.84])
WO = WO / np.linalg.norm(WO)
N_ROWS = 1 << 18
N_EQ = 1 << 15                                      # directions of the equality test


def _closure(mats, n, coat_normal=None, rows=N_ROWS):
    t = lambda v: np.tile(v, (rows, 1))
    return Closure(MaterialTable(mats), np.zeros(rows, np.int64), t(n), t(NG), t(WO),
                   coat_normal=None if coat_normal is None else t(coat_normal))


def _dirs(rng, k):
    d = rng.normal(size=(k, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[:, 2] = np.abs(d[:, 2])
    return d


def test_coat_about_its_own_normal_equals_the_coat_set_up_there():
    """Coat only (black base): f cos θi and pdf with coat_normal = N_C equal those of a closure whose
    shading normal is N_C, wherever ωi is above both normals; the coat's weight and what it leaves
    of a diffuse base (its albedo at ωo·N_C, the tint along the refracted path) are the same too."""
    rng = np.random.default_rng(1410)
    wi = _dirs(rng, N_EQ)
    for alpha in (0.0, 0.2, 0.6):
        for tint in ((1.0, 1.0, 1.0), (0.5, 0.8, 1.0)):
            coat = Material(diffuse=(0.0, 0.0, 0.0), coat=0.8, coat_alpha=alpha, coat_ior=1.6, coat_tint=tint)
            own = _closure([coat], NG, N_C, N_EQ)
            ref = _closure([coat], N_C, None, N_EQ)
            assert np.allclose(own.c_w, ref.c_w, rtol=1e-12) and np.allclose(own.base_w, ref.base_w, rtol=1e-12)
            base = Material(diffuse=(0.6, 0.5, 0.4), coat=0.8, coat_alpha=alpha, coat_ior=1.6, coat_tint=tint)
            assert np.allclose(_closure([base], NG, N_C, 64).base_w, _closure([base], N_C, None, 64).base_w,
                               rtol=1e-12)
            if alpha == 0.0:
                continue
            f, p = own.eval(wi)
            fr, pr = ref.eval(wi)
            both = (wi @ NG > 1e-3) & (wi @ N_C > 1e-3)
            assert both.sum() > N_EQ // 3
            assert np.allclose((f * (wi @ NG)[:, None])[both], (fr * (wi @ N_C)[:, None])[both], rtol=1e-9,
                               atol=1e-14)
            assert np.allclose(p[both], pr[both], rtol=1e-9, atol=1e-14)
            assert (f[wi @ N_C <= 0] == 0).all() and (p[wi @ N_C <= 0] == 0).all()


def test_coat_normal_sampling_chi2_and_delta_weight():
    """Coat (α 0.15) with its own normal over a diffuse base: χ² of Closure.sample against eval's
    pdf (seed 1411, Šidák over 1 case); a smooth coat's delta samples leave along the mirror of ωo
    about N_C, weighted by the coat's Fresnel there / its probability."""
    mat = Material(diffuse=(0.5, 0.4, 0.3), coat=1.0, coat_alpha=0.15, coat_ior=1.5)
    cl = _closure([mat], NG, N_C)
    rng = np.random.default_rng(1411)
    s = cl.sample(rng.random(N_ROWS), rng.random((N_ROWS, 2)))
    dens = (s.kind != 0) & ~s.delta
    assert np.isfinite(s.weight).all()
    res = chi2_directions(s.wi[dens], N_ROWS, pdf_of(_closure([mat], NG, N_C, N_EQ)), make_frame(NG),
                          cos_edges_theta(60), 120, k_edge=16)
    assert res.quadrature_ok(), res.describe()
    assert res.pvalue >= sidak(1), res.describe()

    smooth = _closure([Material(diffuse=(0.5, 0.4, 0.3), coat=1.0, coat_alpha=0.0, coat_ior=1.5)], NG, N_C, 4096)
    s = smooth.sample(rng.random(4096), rng.random((4096, 2)))
    d = s.delta
    assert d.any()
    mirror = 2 * (WO @ N_C) * N_C - WO
    assert np.allclose(s.wi[d], mirror, atol=1e-9)
    from native.bsdfs import fresnel_dielectric
    F = fresnel_dielectric(np.array([WO @ N_C]), np.array([1.5]))[0]
    assert np.allclose(s.weight[d], smooth.c_w[0] * F / smooth.p_c[0], rtol=1e-9)


def pdf_of(cl):
    """Closure.eval's pdf, d (M, 3) -> (M,), of closure cl whose rows are all one point, cl.N
    directions at a time: the kernel Closure.eval runs, over the closure's state built once (a
    state per call was most of a χ² test's time; a closure of a few rows serves any M)."""
    from native.kernels import closure as KC
    from native.kernels.sched import run
    S = cl._state()

    def pdf(d):
        out = np.empty(len(d))
        for s in range(0, len(d), cl.N):
            part = np.ascontiguousarray(d[s:s + cl.N], np.float64)
            k = len(part)
            run(KC.closure_eval, k, S[:k], part, True, np.empty((k, 3)), out[s:s + k])
        return out
    return pdf
