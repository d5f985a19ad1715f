"""Directional albedo of a GGX dielectric specular layer, for the Principled diffuse beneath it.

Cycles' Principled BSDF (v2) weights its diffuse base by 1 − A(μo), A the albedo estimate of
the dielectric specular layer above it. The layer's true directional albedo is

    E_F(μo) = ∫ F(ωo·h) D(h) G2(ωo, ωi) / (4 μo μi) μi dωi = E_{h ~ VNDF(ωo)} [ F(ωo·h) G2 / G1(ωo) ]

(the VNDF form follows from pdf(ωi) = G1 D (ωo·h) / (4 μo (ωo·h))). Cycles' estimate is not E_F
but the lobe-averaged Fresnel A = E_F / E_1, E_1 the same lobe's albedo with F = 1 (the energy a
single-scattering GGX lobe loses is not handed to the diffuse layer). Measured with Cycles 4.5
(roughness 0.3, IOR 1.5, white world, max bounces 0): at μo = 0.15, 0.3, 0.5, 0.8 Cycles' lobe
albedo is 0.2884, 0.1759, 0.0868, 0.0443 (our E_F: 0.2887, 0.1764, 0.0870, 0.0444) and its diffuse
loses 0.324, 0.186, 0.0892, 0.0448 (our A: see tests/test_albedo.py). Cycles reads A from a
precomputed table; we integrate it per material with a fixed stratified rule (deterministic,
accurate to ~1e-3) and look it up by linear interpolation in μo.
"""
from __future__ import annotations

import functools

import numpy as np

MU_STEPS = 33            # table resolution in μo
STRATA = 48              # STRATA² visible-normal samples per μo


def dielectric_albedo_table(alpha: float, ior: float) -> np.ndarray:
    """(MU_STEPS,) A(μo) at μo = linspace(0, 1)² for GGX α and relative IOR `ior` (outside → inside).

    A pure function of (α, ior), kept per pair: every render (and every viewport restart) builds
    its material table, and one table costs ~0.1 s."""
    return _table(float(alpha), float(ior)).copy()


@functools.lru_cache(maxsize=1024)
def _table(alpha: float, ior: float) -> np.ndarray:
    from .bsdfs import fresnel_dielectric, ggx_lambda, reflect, sample_vndf

    mu = np.linspace(0.0, 1.0, MU_STEPS) ** 2                       # dense near grazing
    mu_eval = np.maximum(mu, 1e-4)
    if alpha * alpha < 5e-7:
        # A perfect mirror: E = F(μo).
        return fresnel_dielectric(mu_eval, np.full(MU_STEPS, ior))
    g = (np.arange(STRATA) + 0.5) / STRATA
    u = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)       # (S², 2)
    S = len(u)
    out = np.zeros(MU_STEPS)
    a2 = alpha * alpha
    for i, m in enumerate(mu_eval):
        wo = np.tile([np.sqrt(max(0.0, 1 - m * m)), 0.0, m], (S, 1))
        h = sample_vndf(wo, np.full(S, alpha), u)
        wi = reflect(wo, h)
        above = wi[:, 2] > 0
        F = fresnel_dielectric(np.einsum("ij,ij->i", wo, h), np.full(S, ior))
        lo = ggx_lambda(np.full(S, m), np.full(S, a2))
        li = ggx_lambda(wi[:, 2], np.full(S, a2))
        g = np.where(above, (1.0 + lo) / (1.0 + lo + li), 0.0)          # G2 / G1(ωo)
        # The lobe-averaged Fresnel: E_F / E_1, E_1 the albedo of the same lobe with F = 1.
        out[i] = (F * g).mean() / max(g.mean(), 1e-12)
    return out


def lookup(table: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """A at μ (N,) in [0, 1] by linear interpolation in a (MU_STEPS,) table (nodes at μ = (k/(K−1))²)."""
    return np.interp(np.sqrt(np.clip(mu, 0.0, 1.0)), np.linspace(0.0, 1.0, len(table)), table)
