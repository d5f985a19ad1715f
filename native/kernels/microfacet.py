"""numba GGX microfacet terms: D, Smith Λ (height-correlated G2 = 1 / (1 + Λo + Λi)), visible-normal
sampling (Heitz 2018), their anisotropic forms (αx along the tangent, αy along the bitangent of the
local frame; Heitz 2014 Eqs. 83 and 86), reflection and refraction about a microfacet normal, rough glass (Walter et
al. 2007 without 1/η² scaling) and the Multiscatter GGX factor (native/albedo.py)."""
from __future__ import annotations

import math

from numba import njit

_J = dict(cache=True, nogil=True, error_model="numpy")

from .fresnel import fresnel_dielectric
from .geom import PI, cross, dot, normalize

ALPHA2_MIRROR = 5e-7


@njit(**_J)
def ggx_D(hz, a2):
    """GGX normal distribution of a local half vector with cosine hz."""
    if not hz > 0:
        return 0.0
    d = 1.0 + (a2 - 1.0) * hz * hz
    return a2 / (PI * d * d)


@njit(**_J)
def ggx_lambda(wz, a2):
    """Smith Λ of a direction with local cosine wz."""
    c2 = max(wz * wz, 1e-12)
    tan2 = max(1.0 - c2, 0.0) / c2
    return 0.5 * (math.sqrt(1.0 + a2 * tan2) - 1.0)


@njit(**_J)
def ggx_D_aniso(h, ax, ay):
    """Anisotropic GGX distribution of a local half vector h (Heitz 2014 Eq. 85):
    D = 1 / (π αx αy (hx²/αx² + hy²/αy² + hz²)²). Equals ggx_D(hz, α²) at αx = αy = α."""
    if not h[2] > 0:
        return 0.0
    sx = h[0] / ax
    sy = h[1] / ay
    d = sx * sx + sy * sy + h[2] * h[2]
    return 1.0 / (PI * ax * ay * d * d)


@njit(**_J)
def ggx_lambda_aniso(w, ax, ay):
    """Smith Λ of a local direction w for anisotropic GGX (Heitz 2014 Eq. 86): the isotropic Λ
    with α² tan²θ replaced by (αx² wx² + αy² wy²) / wz²."""
    c2 = max(w[2] * w[2], 1e-12)
    s = (ax * ax * w[0] * w[0] + ay * ay * w[1] * w[1]) / c2
    return 0.5 * (math.sqrt(1.0 + s) - 1.0)


@njit(**_J)
def sample_vndf_aniso(wo, ax, ay, u0, u1):
    """Visible-normal sample of anisotropic GGX for local wo with wo.z > 0 (Heitz 2018: stretch wo
    by (αx, αy, 1), sample the hemisphere's visible normals, unstretch)."""
    vh = normalize((ax * wo[0], ay * wo[1], wo[2]))
    lensq = vh[0] * vh[0] + vh[1] * vh[1]
    if lensq > 1e-14:
        inv = 1.0 / math.sqrt(max(lensq, 1e-30))
        t1 = (-vh[1] * inv, vh[0] * inv, 0.0)
    else:
        t1 = (1.0, 0.0, 0.0)
    t2 = cross(vh, t1)
    r = math.sqrt(u0)
    phi = 2.0 * PI * u1
    p1 = r * math.cos(phi)
    p2 = r * math.sin(phi)
    s = 0.5 * (1.0 + vh[2])
    p2 = (1.0 - s) * math.sqrt(max(0.0, 1.0 - p1 * p1)) + s * p2
    p3 = math.sqrt(max(0.0, 1.0 - p1 * p1 - p2 * p2))
    nh = (p1 * t1[0] + p2 * t2[0] + p3 * vh[0], p1 * t1[1] + p2 * t2[1] + p3 * vh[1],
          p1 * t1[2] + p2 * t2[2] + p3 * vh[2])
    return normalize((ax * nh[0], ay * nh[1], max(nh[2], 1e-7)))


@njit(**_J)
def eval_ggx_aniso(wi, wo, ax, ay):
    """Anisotropic GGX reflection in the local frame, Fresnel left out: (D G2 / (4 cos θi cos θo),
    pdf of sample_vndf_aniso + reflect = G1(ωo) D / (4 cos θo))."""
    ci = wi[2]
    co = wo[2]
    if not (ci > 0 and co > 0):
        return 0.0, 0.0
    h = normalize((wi[0] + wo[0], wi[1] + wo[1], wi[2] + wo[2]))
    D = ggx_D_aniso(h, ax, ay)
    lo = ggx_lambda_aniso(wo, ax, ay)
    li = ggx_lambda_aniso(wi, ax, ay)
    f = D / (4.0 * ci * co * (1.0 + lo + li))
    p = D / (4.0 * co * (1.0 + lo))
    return f, p


@njit(**_J)
def sample_vndf(wo, alpha, u0, u1):
    """Visible-normal sample of isotropic GGX for local wo with wo.z > 0 (Heitz 2018)."""
    return sample_vndf_aniso(wo, alpha, alpha, u0, u1)


@njit(**_J)
def reflect(wo, h):
    c = 2.0 * dot(wo, h)
    return (c * h[0] - wo[0], c * h[1] - wo[1], c * h[2] - wo[2])


@njit(**_J)
def refract(wo, h, eta):
    """Refract wo about h (wo·h > 0), eta = η_t / η_i. Returns (wi, valid)."""
    c = dot(wo, h)
    sin2_t = max(0.0, 1.0 - c * c) / (eta * eta)
    valid = sin2_t < 1.0
    cos_t = math.sqrt(max(0.0, 1.0 - sin2_t))
    k = c / eta - cos_t
    return (-wo[0] / eta + k * h[0], -wo[1] / eta + k * h[1], -wo[2] / eta + k * h[2]), valid


@njit(**_J)
def ms_factor(E, fms):
    """Multiscatter GGX factor (3-tuple) 1 + F_ms (1 − E)/E of a lobe of albedo E at ωo."""
    k = (1.0 - E) / max(E, 1e-3)
    return (1.0 + fms[0] * k, 1.0 + fms[1] * k, 1.0 + fms[2] * k)



@njit(**_J)
def eval_rough_glass(wi, wo, a2, eta, lr=1.0, lt=1.0):
    """Microfacet dielectric (Walter et al. 2007, pbrt-v4 form without 1/η² scaling): (f, pdf)
    before the tint and the lobe probability; the pdf of reflection chosen with probability
    refl_prob(F, lr, lt) (lr, lt: the luminances of the reflection's and the refraction's tints)."""
    ci = wi[2]
    co = wo[2]
    refl = ci > 0
    etap = 1.0 if refl else eta
    h = normalize((wi[0] * etap + wo[0], wi[1] * etap + wo[1], wi[2] * etap + wo[2]))
    if h[2] < 0:
        h = (-h[0], -h[1], -h[2])
    doh = dot(wo, h)
    dih = dot(wi, h)
    if not ((doh > 0) and (dih * ci > 0) and (h[2] > 0)):
        return 0.0, 0.0
    F = fresnel_dielectric(doh, eta)
    D = ggx_D(h[2], a2)
    lo = ggx_lambda(co, a2)
    li = ggx_lambda(ci, a2)
    G2 = 1.0 / (1.0 + lo + li)
    G1o = 1.0 / (1.0 + lo)
    dvis = G1o * max(doh, 0.0) * D / co
    P = refl_prob(F, lr, lt)
    if refl:
        f = F * D * G2 / max(4.0 * abs(ci) * co, 1e-30)
        p = P * dvis / max(4.0 * doh, 1e-30)
    else:
        dd = dih + doh / eta
        denom = dd * dd
        f = (1.0 - F) * D * G2 * abs(dih * doh) / max(abs(ci) * co * denom, 1e-30)
        p = (1.0 - P) * dvis * abs(dih) / max(denom, 1e-30)
    return f, p


@njit(**_J)
def refl_prob(F, lr, lt):
    """The probability that a glass sample reflects: F for equal tints, else ∝ F · lr against
    (1 − F) · lt (Cycles' microfacet glass weighs its choice by the tints' luminances)."""
    if lr == lt:
        return F
    den = F * lr + (1.0 - F) * lt
    return F * lr / den if den > 0.0 else F

