"""numba integrals of GGX lobe albedos (native/albedo.py builds its tables from these).

Every integral is over visible normals h ~ VNDF(ωo) (Heitz 2018) at the N points of a Fibonacci
lattice of the unit square, ((i + ½)/N, frac((i g + ½)/N)), N = F_k and g = F_{k−1} Fibonacci
numbers (deterministic; measured against N = 28657 at roughness 0.26, μ = 0.16 the error is 9e-5 at
N = 4181 and 3e-5 at N = 10946, where a 64 × 64 midpoint grid, which aliases with the
horizon cut, errs by 2e-3). With pdf(ωi) = G1(ωo) D (ωo·h) / (4 μo (ωo·h)) for reflection (and the
Walter et al. 2007 Jacobian for refraction) the estimators are, for one microfacet normal h:

    reflection lobe, F = 1:      G2(ωo, ωi) / G1(ωo)                          (ωi = reflect(ωo, h))
    lobe-averaged Fresnel:       F(ωo·h) G2 / G1 and G2 / G1 (the ratio of their sums)
    glass (reflection + refraction, white tint): f |cos θi| / pdf of each event, weighted by
                                 its Fresnel probability, from bsdf.eval_rough_glass itself,
                                 plus (1 − F) G2 / G1 for a refraction about h that leaves on
                                 ωo's side of the surface

That last term is not in the lobe (a renderer rejects such a sample) but it is in Cycles' glass
tables (scene/shader.tables), whose generator accepted it: with it our tables equal Cycles' (inside,
z node 1, μ node 1, roughness nodes 1–5: 0.9973, 0.9506, 0.8323, 0.7021, 0.6018 against Cycles'
0.9973, 0.9506, 0.8322, 0.7021, 0.6018, and z node 5, μ node 1, roughness node 11 0.7458 against 0.7458; without
it 0.9964 … 0.5754 and 0.5452), so Multiscatter glass
compensates as Cycles' does (docs/materials.md, "White furnace"). It matters only leaving a denser
medium at low μ; entering, such refractions are rare.

Local frame: +z the normal, ωo = (√(1 − μ²), 0, μ).
"""
from __future__ import annotations

import math

from numba import njit

from .fresnel import fresnel_dielectric
from .microfacet import ALPHA2_MIRROR, eval_rough_glass, ggx_lambda, reflect, refract, sample_vndf
from .geom import dot

_J = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_J)
def _wo(mu):
    m = min(max(mu, 1e-4), 1.0)
    return (math.sqrt(max(0.0, 1.0 - m * m)), 0.0, m)


@njit(**_J)
def lattice_step(N):
    """g of the Fibonacci lattice of N points (N must be a Fibonacci number ≥ 2)."""
    a = 1
    b = 2
    while b < N:
        a, b = b, a + b
    return a


@njit(**_J)
def lattice(i, N, g):
    """Point i of the N-point Fibonacci lattice with step g."""
    return (i + 0.5) / N, ((i * g) % N + 0.5) / N


@njit(**_J)
def ggx_reflection_albedo(alpha, mu, ior, N):
    """(E_1, E_F): the directional albedo at μ of a GGX reflection lobe of α with F = 1, and with
    the dielectric Fresnel F(ωo·h) of relative IOR `ior` (ior ≤ 0: E_F = E_1), from N lattice
    points. Perfect mirror (α² < ALPHA2_MIRROR): (1, F(μ))."""
    wo = _wo(mu)
    a2 = alpha * alpha
    if a2 < ALPHA2_MIRROR:
        return 1.0, (fresnel_dielectric(wo[2], ior) if ior > 0 else 1.0)
    lo = ggx_lambda(wo[2], a2)
    s1 = 0.0
    sf = 0.0
    step = lattice_step(N)
    for i in range(N):
        u0, u1 = lattice(i, N, step)
        h = sample_vndf(wo, alpha, u0, u1)
        wi = reflect(wo, h)
        if wi[2] > 0:
            g = (1.0 + lo) / (1.0 + lo + ggx_lambda(wi[2], a2))
            s1 += g
            sf += g * (fresnel_dielectric(dot(wo, h), ior) if ior > 0 else 1.0)
    return s1 / N, sf / N


@njit(**_J)
def ggx_glass_albedo(alpha, mu, eta, N):
    """Directional albedo at μ of the GGX glass lobe (reflection + refraction, white tint, exact
    Fresnel, no 1/η² scaling) of α and relative IOR eta = η_t / η_i. Smooth (α² < ALPHA2_MIRROR or
    |eta − 1| < 1e-4): 1. N lattice points."""
    wo = _wo(mu)
    a2 = alpha * alpha
    if a2 < ALPHA2_MIRROR or abs(eta - 1.0) < 1e-4:
        return 1.0
    s = 0.0
    step = lattice_step(N)
    for i in range(N):
        u0, u1 = lattice(i, N, step)
        h = sample_vndf(wo, alpha, u0, u1)
        F = fresnel_dielectric(dot(wo, h), eta)
        wr = reflect(wo, h)
        if wr[2] > 0 and F > 0:
            f, p = eval_rough_glass(wr, wo, a2, eta)
            if p > 0:
                s += F * f * wr[2] / p
        if F < 1:
            wt, valid = refract(wo, h, eta)
            if valid and wt[2] < 0:
                f, p = eval_rough_glass(wt, wo, a2, eta)
                if p > 0:
                    s += (1.0 - F) * f * (-wt[2]) / p
            elif valid:
                # A refraction about h that leaves on ωo's side: no lobe event, but Cycles'
                # tables count it with its sampling weight G2 / G1 (module docstring).
                lo = ggx_lambda(mu, a2)
                s += (1.0 - F) * (1.0 + lo) / (1.0 + lo + ggx_lambda(wt[2], a2))
    return s / N


@njit(**_J)
def ggx_reflection_table(rough, mu, N, out):
    """out[y, x] = E_1 at roughness rough[x] (α = rough²) and μ = mu[y]."""
    for y in range(len(mu)):
        for x in range(len(rough)):
            out[y, x] = ggx_reflection_albedo(rough[x] * rough[x], mu[y], -1.0, N)[0]


@njit(**_J)
def ggx_glass_table(rough, mu, eta, N, out):
    """out[z, y, x] = glass albedo at roughness rough[x], μ = mu[y], relative IOR eta[z]."""
    for z in range(len(eta)):
        for y in range(len(mu)):
            for x in range(len(rough)):
                out[z, y, x] = ggx_glass_albedo(rough[x] * rough[x], mu[y], eta[z], N)
