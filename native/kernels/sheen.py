"""numba sheen: Cycles' microfiber sheen (Zeltner, Burley and Chiang 2022, "Practical Multiple-
Scattering Sheen Using Linearly Transformed Cosines").

The lobe is f cos θi = A · D(ωi), D a linearly transformed clamped cosine: with ω = (x, y, z) in
the sheen frame (z the normal, x toward ωo's projection),

    D(ω) = (z / π) (a / L)²,   L = (a x + b z)² + (a y)² + z²,

the density of normalize(M ω_c), ω_c cosine-distributed and M = [[1, 0, −b], [0, 1, 0], [0, 0, a]]
(so D integrates to 1 over the hemisphere and is its own sampling pdf). A (the albedo), a, b are
read at (μo, roughness) from the table native/data/sheen_ltc.npz (tools/measure_sheen_ltc.py).
"""
from __future__ import annotations

import math

from numba import njit

from .geom import PI, concentric_disk, normalize

_J = dict(cache=True, nogil=True, error_model="numpy")
SHEEN_MIN = 1e-5              # A or a below: no sheen lobe (as Cycles)


@njit(**_J)
def sheen_frame(wo_l):
    """(cx, cy): the unit direction of ωo's projection on the tangent plane ((1, 0) at normal view)."""
    r2 = wo_l[0] * wo_l[0] + wo_l[1] * wo_l[1]
    if r2 < 1e-20:
        return 1.0, 0.0
    r = math.sqrt(r2)
    return wo_l[0] / r, wo_l[1] / r


@njit(**_J)
def sheen_D(a, b, cx, cy, wi_l):
    """D(ωi) (= f cos θi / A and the sampling pdf) for a local wi; 0 below the horizon."""
    z = wi_l[2]
    if not z > 0:
        return 0.0
    x = wi_l[0] * cx + wi_l[1] * cy
    y = wi_l[1] * cx - wi_l[0] * cy
    L = (a * x + b * z) * (a * x + b * z) + a * a * y * y + z * z
    k = a / L
    return z / PI * k * k


@njit(**_J)
def sheen_sample(a, b, cx, cy, u0, u1):
    """A local direction distributed as D: a cosine sample transformed by M, then out of the frame."""
    d = concentric_disk(u0, u1)
    dz = math.sqrt(max(0.0, 1.0 - d[0] * d[0] - d[1] * d[1]))
    w = normalize((d[0] - dz * b, d[1], dz * a))
    return (w[0] * cx - w[1] * cy, w[0] * cy + w[1] * cx, w[2])


# -- Ashikhmin velvet ------------------------------------------------------------------------------
# Cycles' "Ashikhmin" Sheen BSDF (closure/bsdf_ashikhmin_velvet.h, after Ashikhmin, Premože and
# Shirley 2000), σ = max(Roughness, VELVET_SIGMA_MIN) clamped to 1: with h the half vector,
#
#     D(h) = exp(−cot²θh / σ²) / (π σ² sin⁴θh),
#     G    = min(1, 2 cosθh cosθo / |ωo·h|, 2 cosθh cosθi / |ωo·h|),
#     f cos θi = D G / (4 cos θo).
#
# D is a normalised microfacet distribution (∫ D cosθh dω = 1: with c = cot θh, cosθh sinθh dθ / sin⁴θh
# = −c dc, and 2/σ² ∫₀^∞ exp(−c²/σ²) c dc = 1), so h is sampled from D cosθh exactly, cot θh =
# σ √(−ln(1 − u0)), and reflected: pdf(ωi) = D cosθh / (4 |ωo·h|). The sample weight f cos θi / pdf
# = G |ωo·h| / (cosθo cosθh) is at most 2 (Cycles samples the hemisphere uniformly; the weights
# are the same function, this pdf follows D). Its albedo E(μo, σ) is tabulated for the lobe
# selection only (native/albedo.velvet_table, tools/measure_velvet_albedo.py).
VELVET_SIGMA_MIN = 0.01


@njit(**_J)
def velvet_eval(inv_s2, wo_l, wi_l):
    """(f cos θi (no colour), pdf) of the velvet of 1/σ² = inv_s2 for local wo, wi; 0 below the
    horizon and where Cycles' cut-offs drop it (cosθh ≥ 1 − 1e-5, |ωo·h| ≤ 1e-5)."""
    co = wo_l[2]
    ci = wi_l[2]
    if not (co > 0 and ci > 0):
        return 0.0, 0.0
    h = normalize((wi_l[0] + wo_l[0], wi_l[1] + wo_l[1], wi_l[2] + wo_l[2]))
    ch = h[2]
    ho = abs(wo_l[0] * h[0] + wo_l[1] * h[1] + wo_l[2] * h[2])
    if not (abs(ch) < 1.0 - 1e-5 and ho > 1e-5):
        return 0.0, 0.0
    r = max(ch / ho, 1e-5)
    G = min(1.0, min(2.0 * r * ci, 2.0 * r * co))
    s2 = 1.0 - ch * ch
    D = math.exp(-ch * ch / s2 * inv_s2) * inv_s2 / (PI * s2 * s2)
    return 0.25 * D * G / co, D * ch / (4.0 * ho)


@njit(**_J)
def velvet_sample(inv_s2, wo_l, u0, u1):
    """A local direction: h from D cosθh (cot θh = σ √(−ln(1 − u0)), φ = 2π u1), ωo reflected about it
    (below the horizon where ωo·h < 0: the caller's pdf of it is 0)."""
    c = math.sqrt(-math.log(max(1.0 - u0, 1e-300)) / inv_s2)
    s = 1.0 / math.sqrt(1.0 + c * c)
    phi = 2.0 * PI * u1
    h = (s * math.cos(phi), s * math.sin(phi), c * s)
    k = 2.0 * (wo_l[0] * h[0] + wo_l[1] * h[1] + wo_l[2] * h[2])
    return (k * h[0] - wo_l[0], k * h[1] - wo_l[1], k * h[2] - wo_l[2])


@njit(**_J)
def sheen_eval(a, b, cx, cy, inv_s2, wo_l, wi_l):
    """(f cos θi / the lobe's weight sh_w, pdf) of the sheen lobe: the velvet where inv_s2 > 0
    (weight: its colour), else the microfiber LTC (weight: colour × A; f cos θi / weight = D = pdf)."""
    if inv_s2 > 0.0:
        return velvet_eval(inv_s2, wo_l, wi_l)
    D = sheen_D(a, b, cx, cy, wi_l)
    return D, D


@njit(**_J)
def sheen_sample_any(a, b, cx, cy, inv_s2, wo_l, u0, u1):
    """sheen_sample, or velvet_sample where inv_s2 > 0."""
    if inv_s2 > 0.0:
        return velvet_sample(inv_s2, wo_l, u0, u1)
    return sheen_sample(a, b, cx, cy, u0, u1)


@njit(**_J)
def sheen_lobe(col, A, a, b, sigma):
    """The sheen lobe of colour col at ωo, A, a, b its table values there (microfiber: the LTC;
    velvet, sigma > 0: A its albedo E(μo), a and b unread): (sh_w, sh_a, sh_b, 1/σ² (0:
    microfiber), layer, w): sh_w the weight eval scales by (sheen_eval), layer the largest channel
    of its albedo (what a Principled's lobes beneath lose, Cycles), w the luminance of its albedo
    (its selection weight). No lobe (all zero) where the colour is black or A, a below SHEEN_MIN
    (Cycles drops it there)."""
    if not (col[0] > 0 or col[1] > 0 or col[2] > 0) or not A >= SHEEN_MIN or (sigma <= 0.0 and abs(a) < SHEEN_MIN):
        return (0.0, 0.0, 0.0), 1.0, 0.0, 0.0, 0.0, 0.0
    alb = (col[0] * A, col[1] * A, col[2] * A)
    w = 0.2126 * alb[0] + 0.7152 * alb[1] + 0.0722 * alb[2]
    layer = max(alb[0], max(alb[1], alb[2]))
    if sigma > 0.0:
        s = min(max(sigma, VELVET_SIGMA_MIN), 1.0)
        return col, 1.0, 0.0, 1.0 / (s * s), layer, w
    return alb, a, b, 0.0, layer, w


@njit(**_J)
def sheen_table_at(tab, k, r, mu):
    """Bilinear read of table tab[k] (tab (4, N, N): the microfiber's A, a, b and the velvet's E
    at roughness nodes i/(N − 1) × μo nodes j/(N − 1); native/albedo.sheen_hit_tables) at
    roughness r (the microfiber's clamped to [1e-3, 1], as Cycles) and μo = mu, as a material row
    reads it (albedo.sheen_rows, then materials.node_lookup)."""
    n = tab.shape[1]
    r = min(max(r, 1e-3 if k < 3 else 0.0), 1.0) if r == r else 1e-3
    mu = min(max(mu, 0.0), 1.0) if mu == mu else 1.0
    x = r * (n - 1)
    i = min(int(x), n - 1)
    i1 = min(i + 1, n - 1)
    fx = x - i
    y = mu * (n - 1)
    j = min(int(y), n - 2)
    fy = y - j
    lo = tab[k, i, j] * (1 - fx) + tab[k, i1, j] * fx
    hi = tab[k, i, j + 1] * (1 - fx) + tab[k, i1, j + 1] * fx
    return lo * (1 - fy) + hi * fy
