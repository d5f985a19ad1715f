"""numba scalar BSDFs: the one implementation behind native/bsdfs.py's Closure and the path kernel.

The formulas and conventions are native/bsdfs.py's module docstring (Cycles' Lambert, GGX with
height-correlated Smith G2 and visible-normal sampling (Heitz 2018), exact dielectric Fresnel,
rough glass after Walter et al. 2007 without 1/η² scaling, lobe selection ∝ luminance at ωo).
Everything is per shading point, in float64:

    setup(...)           -> Lobes (the closure of one point) and its frame
    eval_local(lb, wo_l, wi_l)          -> f (3-tuple), pdf     (non-delta lobes; no cosine)
    eval_world(lb, frame, ng, wi)       -> f, pdf   (+ the geometric-side and finiteness checks)
    sample(lb, frame, ng, u_lobe, u0, u1) -> wi, weight, pdf, kind, delta

Local coordinates: +z is the shading normal flipped to ωo's side (as in bsdfs.Closure).
"""
from __future__ import annotations

import math
from collections import namedtuple

from numba import njit

from .geom import (PI, cosine_hemisphere, cross, dot, finite3, frame, luminance, normalize, to_local,
                   to_world)
from .sched import claim, done

ALPHA2_MIRROR = 5e-7
KIND_NONE, KIND_DIFFUSE, KIND_GLOSSY, KIND_TRANSMISSION = 0, 1, 2, 3
FRESNEL_NONE, FRESNEL_DIELECTRIC, FRESNEL_CONDUCTOR = 0, 1, 2
# Fields of the packed material array (bsdfs.MaterialTable.packed()); M_NF + 1 header offsets.
M_DIFFUSE, M_GLOSSY, M_GALPHA, M_GFRES, M_GLASS, M_SALPHA, M_IOR, M_LAYER, M_GB, M_GE, M_GFMS, M_SE, M_SFMS, \
    M_DROUGH, M_DMS, M_CW, M_CA, M_CIOR, M_CTINT, M_CLAYER, M_CE, M_CFMS = range(22)
M_NF = 22
ON_MIN_ROUGHNESS = 1e-5           # below: Lambert (as Cycles)
_MAXF = 1.7976931348623157e308

_J = dict(cache=True, nogil=True, error_model="numpy")
_F = dict(cache=True, nogil=True, error_model="numpy")
# setup reads the material arrays: inlined at numba-IR level (see kernels/lights.py, _I).
_I = dict(cache=True, nogil=True, error_model="numpy", inline="always")

# The lobes of one shading point (bsdfs.Closure's per-row fields).
# g_b: the F82-tint b (conductors); g_ms, s_ms: the Multiscatter GGX factors (per channel, at ωo;
# 1 for single scattering) of the glossy and glass lobes (native/albedo.py); d_a, d_b, d_ms: the
# Oren–Nayar A, B and E_ms (1 − E(μo)) (oren_nayar; Lambert: 1/π, 0, 0); c_*: the clear coat (its
# weight × Multiscatter factor, α², IOR, mirror flag), p_c its selection probability, base_w (3)
# what it leaves of the lobes beneath at ωo.
Lobes = namedtuple("Lobes", ["diffuse", "glossy", "g_a2", "g_fres", "glass", "s_a2", "ior", "eta", "g_mirror",
                             "s_smooth", "p_d", "p_g", "p_s", "g_b", "g_ms", "s_ms", "d_a", "d_b", "d_ms",
                             "c_w", "c_a2", "c_ior", "c_mirror", "p_c", "base_w"])


# -- Fresnel and GGX ---------------------------------------------------------------------------

@njit(**_J)
def fresnel_dielectric(cos_i, eta):
    """Unpolarised Fresnel reflectance, relative IOR eta = η_t / η_i; 1 under total reflection."""
    c = abs(cos_i)
    g2 = eta * eta - 1.0 + c * c
    if not g2 > 0:
        return 1.0
    g = math.sqrt(g2)
    den_a = g + c
    den_b = c * (g - c) + 1.0
    if den_a == 0.0 or den_b == 0.0:
        # numpy: x / 0 -> ±inf or NaN; f is then NaN (-> 1) or +inf (-> the largest float).
        a = (g - c) / den_a if den_a != 0.0 else (math.nan if g - c == 0.0 else math.copysign(math.inf, g - c))
        b = (c * (g + c) - 1.0) / den_b if den_b != 0.0 else \
            (math.nan if c * (g + c) - 1.0 == 0.0 else math.copysign(math.inf, c * (g + c) - 1.0))
    else:
        a = (g - c) / den_a
        b = (c * (g + c) - 1.0) / den_b
    f = 0.5 * a * a * (1.0 + b * b)
    if f != f:
        return 1.0
    if f == math.inf:
        return _MAXF
    return f


@njit(**_J)
def schlick(f0, cos):
    """Schlick's Fresnel (3-tuple) for conductors, F0 = base colour."""
    m = min(max(1.0 - abs(cos), 0.0), 1.0)
    m2 = m * m
    m5 = m2 * m2 * m                                    # (x ** k calls libm pow: ~40 ns)
    return (f0[0] + (1.0 - f0[0]) * m5, f0[1] + (1.0 - f0[1]) * m5, f0[2] + (1.0 - f0[2]) * m5)


@njit(**_J)
def f82(f0, b, cos):
    """F82-tint conductor Fresnel (3-tuple): Schlick(F0, μ) − b μ (1 − μ)⁶, clamped to [0, 1]
    (Kutz et al. 2021; b = 0 is Schlick's)."""
    m = min(max(1.0 - abs(cos), 0.0), 1.0)
    m2 = m * m
    m5 = m2 * m2 * m
    c = abs(cos) * m5 * m
    return (min(max(f0[0] + (1.0 - f0[0]) * m5 - b[0] * c, 0.0), 1.0),
            min(max(f0[1] + (1.0 - f0[1]) * m5 - b[1] * c, 0.0), 1.0),
            min(max(f0[2] + (1.0 - f0[2]) * m5 - b[2] * c, 0.0), 1.0))


@njit(**_J)
def oren_nayar_G(c):
    """G(μ) of the Oren–Nayar directional albedo E(μ) = A π + B G(μ) (Fujii's improved model):
    sinθ (θ − 2/3 − sinθ cosθ) + (2/3) tanθ (1 − sin³θ); its expansion below μ = 1e-6."""
    if c < 1e-6:
        return (0.5 * PI - 2.0 / 3.0) - c
    s = math.sqrt(max(0.0, 1.0 - c * c))
    th = math.acos(min(c, 1.0))
    return s * (th - 2.0 / 3.0 - s * c) + 2.0 / 3.0 * (s / c) * (1.0 - s * s * s)


@njit(**_J)
def oren_nayar(sigma):
    """(A, B) of Fujii's improved Oren–Nayar f_ss = ρ (A + B s), s = ωi·ωo − μi μo, divided by
    max(μi, μo) where positive: A = 1 / (π + σ (π/2 − 2/3)), B = σ A. Cycles (4.3+) adds OpenPBR's
    multiple scattering, ρ E_ms (1 − E(μi)) (1 − E(μo)) with E(μ) = A π + B G(μ) and
    E_ms = ρ² Ē/(1 − Ē) / (π (1 − ρ (1 − Ē))), Ē = A π + (2π − 5.6)/3 B (bsdfs.MaterialTable): the
    white lobe's albedo is then 1 at every angle. σ < ON_MIN_ROUGHNESS: Lambert (1/π, 0)."""
    if sigma < ON_MIN_ROUGHNESS:
        return 1.0 / PI, 0.0
    a = 1.0 / (PI + sigma * (0.5 * PI - 2.0 / 3.0))
    return a, sigma * a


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
def sample_vndf(wo, alpha, u0, u1):
    """Visible-normal sample of isotropic GGX for local wo with wo.z > 0 (Heitz 2018)."""
    vh = normalize((alpha * wo[0], alpha * wo[1], wo[2]))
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
    return normalize((alpha * nh[0], alpha * nh[1], max(nh[2], 1e-7)))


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
def _mg(mt, f, j):
    """Element j of field f of the packed material array."""
    return mt[int(mt[f]) + j]


@njit(**_J)
def _m3(mt, f, m):
    """Row m of the (M, 3) field f of the packed material array."""
    o = int(mt[f]) + 3 * m
    return (mt[o], mt[o + 1], mt[o + 2])


@njit(**_I)
def node_lookup(mt, f, m, rows, row, mu):
    """Linear interpolation at μ ∈ [0, 1] of row `row` (of `rows` per material) of material m's
    part of field f, its S entries at nodes μ = s/(S − 1) (the layer albedo, the Multiscatter E
    rows); NaN reads μ = 1."""
    M = int(mt[M_IOR + 1]) - int(mt[M_IOR])
    S = (int(mt[f + 1]) - int(mt[f])) // (M * rows)
    o = int(mt[f]) + (m * rows + row) * S
    if mu != mu:
        mu = 1.0
    x = min(max(mu, 0.0), 1.0) * (S - 1)
    i = min(int(x), S - 2)
    t = x - i
    return mt[o + i] * (1 - t) + mt[o + i + 1] * t


@njit(**_J)
def ms_factor(E, fms):
    """Multiscatter GGX factor (3-tuple) 1 + F_ms (1 − E)/E of a lobe of albedo E at ωo."""
    k = (1.0 - E) / max(E, 1e-3)
    return (1.0 + fms[0] * k, 1.0 + fms[1] * k, 1.0 + fms[2] * k)


@njit(**_J)
def valid_specular_normal(ng, wo, n):
    """bsdfs.valid_specular_normal for one point: n bent toward ng until reflect(wo, n')·ng ≥
    min(0.9 (wo·ng), 0.01), by 40 bisection steps on the angle from ng."""
    wz = dot(wo, ng)
    t = min(0.9 * wz, 0.01)
    r_n = 2.0 * dot(n, wo) * dot(n, ng) - wz
    if not r_n < t:
        return n
    dn = dot(n, ng)
    x = (n[0] - dn * ng[0], n[1] - dn * ng[1], n[2] - dn * ng[2])
    xl = math.sqrt(dot(x, x))
    if xl > 1e-12:
        x = (x[0] / max(xl, 1e-12), x[1] / max(xl, 1e-12), x[2] / max(xl, 1e-12))
    else:
        x = (0.0, 0.0, 0.0)
    phi_n = math.atan2(xl, dn)
    wx = dot(wo, x)
    lo = 0.0
    hi = phi_n
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        c = math.cos(mid)
        s = math.sin(mid)
        if 2.0 * (wx * s + wz * c) * c - wz >= t:
            lo = mid
        else:
            hi = mid
    s = math.sin(lo)
    c = math.cos(lo)
    return (s * x[0] + c * ng[0], s * x[1] + c * ng[1], s * x[2] + c * ng[2])


# -- the closure of one point ------------------------------------------------------------------

@njit(**_I)
def setup(m, n, ng, wo, mt):
    """bsdfs.Closure.__init__ for one point of material m with normals n, ng and viewer wo.
    mt = MaterialTable.packed(): one flat float64 array, a header of M_NF + 1 offsets, then the
    fields diffuse (3M), glossy (3M), glossy_alpha, glossy_fresnel, glass (3M), glass_alpha, ior
    (M each), layer_albedo (M·S); field f is mt[mt[f]:mt[f + 1]].

    Returns (lobes, n', ng', t, b, wo_l, entering, F_layer): normals flipped to wo's side
    (n' possibly bent: bsdfs.valid_specular_normal), the frame and wo in it."""
    side = 1.0 if dot(ng, wo) >= 0 else -1.0
    entering = side > 0
    ng = (ng[0] * side, ng[1] * side, ng[2] * side)
    n = (n[0] * side, n[1] * side, n[2] * side)
    diffuse = _m3(mt, M_DIFFUSE, m)
    glossy = _m3(mt, M_GLOSSY, m)
    glass = _m3(mt, M_GLASS, m)
    # Materials with a glossy or glass lobe: the specular-valid normal (bsdfs.Closure).
    if luminance(glossy) > 0 or luminance(glass) > 0:
        n = valid_specular_normal(ng, wo, n)
    # A shading normal facing away from wo falls back to ng.
    if dot(n, wo) < 1e-4:
        n = ng
    t, b = frame(n)
    wo_l = to_local(wo, t, b, n)
    wo_l = (wo_l[0], wo_l[1], max(wo_l[2], 1e-7))
    cos_o = wo_l[2]
    ga = _mg(mt, M_GALPHA, m)
    g_a2 = ga * ga
    g_fres = int(_mg(mt, M_GFRES, m))
    sa = _mg(mt, M_SALPHA, m)
    s_a2 = sa * sa
    ior = _mg(mt, M_IOR, m)
    eta = ior if entering else 1.0 / ior
    g_mirror = g_a2 < ALPHA2_MIRROR
    s_smooth = (s_a2 < ALPHA2_MIRROR) or (abs(ior - 1.0) < 1e-4)
    # Oren–Nayar diffuse: A, B and the multiple-scattering colour × (1 − E(μo)).
    d_a, d_b = oren_nayar(_mg(mt, M_DROUGH, m))
    ems = _m3(mt, M_DMS, m)
    kv = 1.0 - (d_a * PI + d_b * oren_nayar_G(cos_o)) if d_b > 0 else 0.0
    d_ms = (ems[0] * kv, ems[1] * kv, ems[2] * kv)
    # Multiscatter GGX: the glossy and glass lobes' factors at wo (E = 1 rows: single scattering).
    E_g = node_lookup(mt, M_GE, m, 1, 0, cos_o)
    g_ms = ms_factor(E_g, _m3(mt, M_GFMS, m))
    side = 0 if entering else 1
    E_s = node_lookup(mt, M_SE, m, 2, side, cos_o)
    s_ms = ms_factor(E_s, _m3(mt, M_SFMS, 2 * m + side))
    g_b = _m3(mt, M_GB, m)
    # Principled dielectric layer: diffuse × (1 − E(μo)), E the layer's lobe-averaged albedo
    # (with Multiscatter GGX times its compensation: native/albedo.layer_albedo_table).
    F_layer = 0.0
    if g_fres == FRESNEL_DIELECTRIC:
        F_layer = node_lookup(mt, M_LAYER, m, 1, 0, cos_o)
    k = 1.0 - F_layer
    diffuse = (diffuse[0] * k, diffuse[1] * k, diffuse[2] * k)
    # Clear coat (Cycles' Principled): the lobes beneath lose its albedo A_c (E + F_ms (1 − E)) and
    # are tinted by tint^(1/cos θt) (Beer's law along the refracted view ray), blended by its weight.
    cw = _mg(mt, M_CW, m)
    ca = _mg(mt, M_CA, m)
    c_a2 = ca * ca
    c_ior = _mg(mt, M_CIOR, m)
    c_mirror = c_a2 < ALPHA2_MIRROR
    base_w = (1.0, 1.0, 1.0)
    c_w = 0.0
    w_c = 0.0
    if cw > 0:
        A_c = node_lookup(mt, M_CLAYER, m, 1, 0, cos_o)
        lay = min(max(1.0 - cw * A_c, 0.0), 1.0)
        tint = _m3(mt, M_CTINT, m)
        cos_t = math.sqrt(max(1.0 - (1.0 - cos_o * cos_o) / (c_ior * c_ior), 1e-12))
        tt = (1.0, 1.0, 1.0)
        if not (tint[0] == 1.0 and tint[1] == 1.0 and tint[2] == 1.0):
            tt = (math.pow(tint[0], 1.0 / cos_t), math.pow(tint[1], 1.0 / cos_t), math.pow(tint[2], 1.0 / cos_t))
        base_w = (lay * (1.0 - cw + cw * tt[0]), lay * (1.0 - cw + cw * tt[1]), lay * (1.0 - cw + cw * tt[2]))
        E_c = node_lookup(mt, M_CE, m, 1, 0, cos_o)
        fc = _mg(mt, M_CFMS, m)
        c_w = cw * ms_factor(E_c, (fc, fc, fc))[0]
        w_c = cw * A_c
    diffuse = (diffuse[0] * base_w[0], diffuse[1] * base_w[1], diffuse[2] * base_w[2])
    glass = (glass[0] * base_w[0], glass[1] * base_w[1], glass[2] * base_w[2])
    # Lobe selection ∝ luminance of each lobe's weight at wo (with Multiscatter GGX, times its
    # albedo E · factor, which is 1 for a white lobe).
    w_d = luminance(diffuse)
    if g_fres == FRESNEL_DIELECTRIC:
        w_g = luminance((glossy[0] * F_layer * base_w[0], glossy[1] * F_layer * base_w[1],
                         glossy[2] * F_layer * base_w[2]))
    else:
        Fo = f82(glossy, g_b, cos_o) if g_fres == FRESNEL_CONDUCTOR else glossy
        w_g = luminance((Fo[0] * g_ms[0] * E_g * base_w[0], Fo[1] * g_ms[1] * E_g * base_w[1],
                         Fo[2] * g_ms[2] * E_g * base_w[2]))
    w_s = luminance((glass[0] * s_ms[0] * E_s, glass[1] * s_ms[1] * E_s, glass[2] * s_ms[2] * E_s))
    tot = w_d + w_g + w_s + w_c
    inv = 1.0 / tot if tot > 0 else 0.0
    lb = Lobes(diffuse, glossy, g_a2, g_fres, glass, s_a2, ior, eta, g_mirror, s_smooth,
               w_d * inv, w_g * inv, w_s * inv, g_b, g_ms, s_ms, d_a, d_b, d_ms, c_w, c_a2, c_ior, c_mirror,
               w_c * inv, base_w)
    return lb, n, ng, t, b, wo_l, entering, F_layer


@njit(**_J)
def glossy_F(lb, cos_h):
    """Glossy lobe colour × Fresnel at a microfacet cosine cos_h, × the Multiscatter factor."""
    if lb.g_fres == FRESNEL_CONDUCTOR:
        F = f82(lb.glossy, lb.g_b, cos_h)
    elif lb.g_fres == FRESNEL_DIELECTRIC:
        Fd = fresnel_dielectric(cos_h, lb.ior)
        F = (lb.glossy[0] * Fd, lb.glossy[1] * Fd, lb.glossy[2] * Fd)
    else:
        F = lb.glossy
    return (F[0] * lb.g_ms[0] * lb.base_w[0], F[1] * lb.g_ms[1] * lb.base_w[1], F[2] * lb.g_ms[2] * lb.base_w[2])


@njit(**_J)
def eval_rough_glass(wi, wo, a2, eta):
    """Microfacet dielectric (Walter et al. 2007, pbrt-v4 form without 1/η² scaling): (f, pdf)
    before the tint and the lobe probability."""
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
    if refl:
        f = F * D * G2 / max(4.0 * abs(ci) * co, 1e-30)
        p = F * dvis / max(4.0 * doh, 1e-30)
    else:
        dd = dih + doh / eta
        denom = dd * dd
        f = (1.0 - F) * D * G2 * abs(dih * doh) / max(abs(ci) * co * denom, 1e-30)
        p = (1.0 - F) * dvis * abs(dih) / max(denom, 1e-30)
    return f, p


@njit(**_F)
def eval_local(lb, wo_l, wi_l):
    """f (3-tuple, no cosine) and pdf of the non-delta lobes for local wi (bsdfs.Closure.eval_local)."""
    ci = wi_l[2]
    co = wo_l[2]
    refl = ci > 0
    f0 = 0.0
    f1 = 0.0
    f2 = 0.0
    pdf = 0.0
    # Lambert (f = ρ/π) or Oren–Nayar (oren_nayar); pdf = cos/π.
    if refl and lb.p_d > 0:
        if lb.d_b > 0:
            s = dot(wi_l, wo_l) - ci * co
            if s > 0:
                s /= max(ci, co)
            k = lb.d_a + lb.d_b * s
            km = 1.0 - (lb.d_a * PI + lb.d_b * oren_nayar_G(ci))
            f0 += lb.diffuse[0] * (k + lb.d_ms[0] * km)
            f1 += lb.diffuse[1] * (k + lb.d_ms[1] * km)
            f2 += lb.diffuse[2] * (k + lb.d_ms[2] * km)
        else:
            f0 += lb.diffuse[0] / PI
            f1 += lb.diffuse[1] / PI
            f2 += lb.diffuse[2] / PI
        pdf += lb.p_d * ci / PI
    # GGX reflection.
    if refl and lb.p_g > 0 and not lb.g_mirror:
        a2 = lb.g_a2
        h = normalize((wi_l[0] + wo_l[0], wi_l[1] + wo_l[1], wi_l[2] + wo_l[2]))
        D = ggx_D(h[2], a2)
        lo = ggx_lambda(co, a2)
        li = ggx_lambda(ci, a2)
        G2 = 1.0 / (1.0 + lo + li)
        G1o = 1.0 / (1.0 + lo)
        F = glossy_F(lb, dot(wo_l, h))
        s = D * G2 / (4.0 * ci * co)
        f0 += F[0] * s
        f1 += F[1] * s
        f2 += F[2] * s
        pdf += lb.p_g * G1o * D / (4.0 * co)
    # Clear coat: GGX reflection × dielectric Fresnel at its IOR.
    if refl and lb.p_c > 0 and not lb.c_mirror:
        a2 = lb.c_a2
        h = normalize((wi_l[0] + wo_l[0], wi_l[1] + wo_l[1], wi_l[2] + wo_l[2]))
        D = ggx_D(h[2], a2)
        lo = ggx_lambda(co, a2)
        s = lb.c_w * fresnel_dielectric(dot(wo_l, h), lb.c_ior) * D / (4.0 * ci * co * (1.0 + lo + ggx_lambda(ci, a2)))
        f0 += s
        f1 += s
        f2 += s
        pdf += lb.p_c * D / (4.0 * co * (1.0 + lo))
    # Rough glass: reflection and refraction.
    if lb.p_s > 0 and not lb.s_smooth and ci != 0:
        fs, ps = eval_rough_glass(wi_l, wo_l, lb.s_a2, lb.eta)
        f0 += lb.glass[0] * lb.s_ms[0] * fs
        f1 += lb.glass[1] * lb.s_ms[1] * fs
        f2 += lb.glass[2] * lb.s_ms[2] * fs
        pdf += lb.p_s * ps
    return (f0, f1, f2), pdf


@njit(**_F)
def eval_world(lb, n, t, b, ng, wo_l, wi):
    """bsdfs.Closure.eval for one world direction wi: f, pdf (0 for leaks through ng, non-finite)."""
    wi_l = to_local(wi, t, b, n)
    f, pdf = eval_local(lb, wo_l, wi_l)
    g = dot(wi, ng)
    bad = (wi_l[2] > 0) != (g > 0)
    if bad or not (finite3(f) and math.isfinite(pdf)):
        return (0.0, 0.0, 0.0), 0.0
    return f, pdf


@njit(**_F)
def sample(lb, n, t, b, ng, wo_l, u_lobe, u0, u1):
    """bsdfs.Closure.sample for one point: choose a lobe by u_lobe, a direction by (u0, u1).

    Returns wi (world, unit), weight = f |cos| / pdf (delta: weight / lobe probability), pdf
    (0 for delta), kind (KIND_*), delta."""
    p_d, p_g, p_s, p_c = lb.p_d, lb.p_g, lb.p_s, lb.p_c
    lobe_d = u_lobe < p_d
    lobe_g = (not lobe_d) and (u_lobe < p_d + p_g)
    lobe_s = (not lobe_d) and (not lobe_g) and (u_lobe < p_d + p_g + p_s)
    lobe_c = (not lobe_d) and (not lobe_g) and (not lobe_s) and (u_lobe < p_d + p_g + p_s + p_c)
    wi_l = (0.0, 0.0, 0.0)
    kind = KIND_NONE
    delta = False
    dweight = (0.0, 0.0, 0.0)
    if lobe_d:
        # Diffuse: cosine-weighted hemisphere.
        wi_l = cosine_hemisphere(u0, u1)
        kind = KIND_DIFFUSE
    elif lobe_g:
        kind = KIND_GLOSSY
        if lb.g_mirror:
            wi_l = (-wo_l[0], -wo_l[1], wo_l[2])
            delta = True
            F = glossy_F(lb, wo_l[2])
            dweight = (F[0] / p_g, F[1] / p_g, F[2] / p_g)
        else:
            h = sample_vndf(wo_l, math.sqrt(lb.g_a2), u0, u1)
            wi_l = reflect(wo_l, h)
    elif lobe_s:
        # Glass: reflect or refract ∝ Fresnel (smooth: about n; rough: about a sampled h).
        if lb.s_smooth:
            h = (0.0, 0.0, 1.0)
        else:
            h = sample_vndf(wo_l, math.sqrt(lb.s_a2), u0, u1)
        eta = lb.eta
        F = fresnel_dielectric(dot(wo_l, h), eta)
        # The lobe number's remaining digits choose reflection or refraction.
        u_r = min(max((u_lobe - (p_d + p_g)) / max(p_s, 1e-30), 0.0), 1.0)
        do_refl = u_r < F
        if do_refl:
            wi_l = reflect(wo_l, h)
            kind = KIND_GLOSSY
        else:
            wt, valid = refract(wo_l, h, eta)
            wi_l = wt if valid else (0.0, 0.0, 0.0)
            kind = KIND_TRANSMISSION
        if lb.s_smooth:
            delta = True
            dweight = (lb.glass[0] * lb.s_ms[0] / p_s, lb.glass[1] * lb.s_ms[1] / p_s,
                       lb.glass[2] * lb.s_ms[2] / p_s)
    elif lobe_c:
        kind = KIND_GLOSSY
        if lb.c_mirror:
            wi_l = (-wo_l[0], -wo_l[1], wo_l[2])
            delta = True
            c = lb.c_w * fresnel_dielectric(wo_l[2], lb.c_ior) / p_c
            dweight = (c, c, c)
        else:
            h = sample_vndf(wo_l, math.sqrt(lb.c_a2), u0, u1)
            wi_l = reflect(wo_l, h)
    absorbed = not (lobe_d or lobe_g or lobe_s or lobe_c)
    wi = normalize(to_world(wi_l, t, b, n))

    # Non-delta samples: weight = (Σ f) |cos| / (Σ p · pdf) over all non-delta lobes.
    weight = dweight
    pdf = 0.0
    if not delta and not absorbed:
        f, p = eval_local(lb, wo_l, wi_l)
        if p > 0:
            c = abs(wi_l[2]) / p
            weight = (f[0] * c, f[1] * c, f[2] * c)
            pdf = p
        else:
            kind = KIND_NONE
    # Samples on the wrong side of ng or of n for their event die (bsdfs.Closure.sample).
    if kind != KIND_NONE:
        g = dot(wi, ng)
        if kind == KIND_TRANSMISSION:
            wrong = g >= 0 or wi_l[2] >= 0
        else:
            wrong = g <= 0 or wi_l[2] <= 0
        if wrong or not (finite3(wi) and finite3(weight) and math.isfinite(pdf)):
            kind = KIND_NONE
    if kind == KIND_NONE:
        weight = (0.0, 0.0, 0.0)
        pdf = 0.0
        delta = False
    if not finite3(wi):
        wi = (0.0, 0.0, 0.0)
    return wi, weight, pdf, kind, delta


# -- loops behind bsdfs.Closure (sched.run kernels, one row per shading point) --------------------
# The closure's state (bsdfs.Closure._state()) comes as 30 flat C-contiguous float64 arguments (not a
# tuple: reading arrays out of a tuple costs atomic reference counts per row): n_, ng_, t_, bt_, wol_
# (3N each); dif_, glo_ (3N); ga2_ (N); gf_ (N, the FRESNEL_* code); gla_ (3N); sa2_, ior_, eta_ (N);
# gm_, ss_ (N, 0/1); pd_, pg_, ps_ (N); gb_, gms_, sms_ (3N); da_, db_ (N), dms_ (3N); cw_, ca2_, cior_,
# cm_ (0/1), pc_ (N), bw_ (3N).

@njit(**_J)
def _row(a, i):
    """Row i of an (N, 3) array."""
    return (a[i, 0], a[i, 1], a[i, 2])


@njit(**_J)
def _f3(a, i):
    """Row i of a flattened (N, 3) field."""
    return (a[3 * i], a[3 * i + 1], a[3 * i + 2])


@njit(**_J)
def lobes_at(dif_, glo_, ga2_, gf_, gla_, sa2_, ior_, eta_, gm_, ss_, pd_, pg_, ps_, gb_, gms_, sms_, da_, db_, dms_,
             cw_, ca2_, cior_, cm_, pc_, bw_, i):
    """Lobes of row i of the closure state."""
    return Lobes(_f3(dif_, i), _f3(glo_, i), ga2_[i], int(gf_[i]), _f3(gla_, i), sa2_[i], ior_[i], eta_[i],
                 gm_[i] != 0.0, ss_[i] != 0.0, pd_[i], pg_[i], ps_[i], _f3(gb_, i), _f3(gms_, i), _f3(sms_, i),
                 da_[i], db_[i], _f3(dms_, i), cw_[i], ca2_[i], cior_[i], cm_[i] != 0.0, pc_[i], _f3(bw_, i))


@njit(**_F)
def closure_setup(ctr, chunk, nrows, mat, n_in, ng_in, wo, mt, n_, ng_, t_, bt_, wol_, dif_, glo_, ga2_, gf_, gla_,
                  sa2_, ior_, eta_, gm_, ss_, pd_, pg_, ps_, gb_, gms_, sms_, da_, db_, dms_,
                  cw_, ca2_, cior_, cm_, pc_, bw_, entering, F_layer):
    """bsdfs.Closure.__init__: fill the state arrays (and entering, F_layer (N,)) for N points.
    mat (N,) int64; n_in, ng_in, wo (N, 3) float64; mt = MaterialTable.packed()."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            m = mat[i]
            lb, n, ng, t, b, wo_l, ent, FL = setup(m, _row(n_in, i), _row(ng_in, i), _row(wo, i), mt)
            for c in range(3):
                n_[3 * i + c] = n[c]
                ng_[3 * i + c] = ng[c]
                t_[3 * i + c] = t[c]
                bt_[3 * i + c] = b[c]
                wol_[3 * i + c] = wo_l[c]
                dif_[3 * i + c] = lb.diffuse[c]
                glo_[3 * i + c] = lb.glossy[c]
                gla_[3 * i + c] = lb.glass[c]
                gb_[3 * i + c] = lb.g_b[c]
                gms_[3 * i + c] = lb.g_ms[c]
                sms_[3 * i + c] = lb.s_ms[c]
                dms_[3 * i + c] = lb.d_ms[c]
                bw_[3 * i + c] = lb.base_w[c]
            cw_[i] = lb.c_w
            ca2_[i] = lb.c_a2
            cior_[i] = lb.c_ior
            cm_[i] = 1.0 if lb.c_mirror else 0.0
            pc_[i] = lb.p_c
            da_[i] = lb.d_a
            db_[i] = lb.d_b
            ga2_[i] = lb.g_a2
            gf_[i] = lb.g_fres
            sa2_[i] = lb.s_a2
            ior_[i] = lb.ior
            eta_[i] = lb.eta
            gm_[i] = 1.0 if lb.g_mirror else 0.0
            ss_[i] = 1.0 if lb.s_smooth else 0.0
            pd_[i] = lb.p_d
            pg_[i] = lb.p_g
            ps_[i] = lb.p_s
            entering[i] = ent
            F_layer[i] = FL
        done(ctr, b_ - a_)


@njit(**_F)
def closure_eval(ctr, chunk, nrows, n_, ng_, t_, bt_, wol_, dif_, glo_, ga2_, gf_, gla_, sa2_, ior_, eta_, gm_, ss_,
                 pd_, pg_, ps_, gb_, gms_, sms_, da_, db_, dms_, cw_, ca2_, cior_, cm_, pc_, bw_,
                 wi, world, f_out, pdf_out):
    """f (N, 3), pdf (N,) for directions wi (N, 3): world (eval) or local (eval_local)."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            lb = lobes_at(dif_, glo_, ga2_, gf_, gla_, sa2_, ior_, eta_, gm_, ss_, pd_, pg_, ps_, gb_, gms_, sms_, da_,
                          db_, dms_, cw_, ca2_, cior_, cm_, pc_, bw_, i)
            w = _row(wi, i)
            if world:
                f, p = eval_world(lb, _f3(n_, i), _f3(t_, i), _f3(bt_, i), _f3(ng_, i), _f3(wol_, i),
                                  w)
            else:
                f, p = eval_local(lb, _f3(wol_, i), w)
            f_out[i, 0] = f[0]
            f_out[i, 1] = f[1]
            f_out[i, 2] = f[2]
            pdf_out[i] = p
        done(ctr, b_ - a_)


@njit(**_F)
def closure_sample(ctr, chunk, nrows, n_, ng_, t_, bt_, wol_, dif_, glo_, ga2_, gf_, gla_, sa2_, ior_, eta_, gm_, ss_,
                   pd_, pg_, ps_, gb_, gms_, sms_, da_, db_, dms_, cw_, ca2_, cior_, cm_, pc_, bw_,
                   u_lobe, u2, wi_out, weight_out, pdf_out, kind_out, delta_out):
    """bsdfs.Closure.sample for N points: u_lobe (N,), u2 (N, 2) float64."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            lb = lobes_at(dif_, glo_, ga2_, gf_, gla_, sa2_, ior_, eta_, gm_, ss_, pd_, pg_, ps_, gb_, gms_, sms_, da_,
                          db_, dms_, cw_, ca2_, cior_, cm_, pc_, bw_, i)
            wi, w, p, k, dl = sample(lb, _f3(n_, i), _f3(t_, i), _f3(bt_, i), _f3(ng_, i),
                                     _f3(wol_, i), u_lobe[i], u2[i, 0], u2[i, 1])
            for c in range(3):
                wi_out[i, c] = wi[c]
                weight_out[i, c] = w[c]
            pdf_out[i] = p
            kind_out[i] = k
            delta_out[i] = dl
        done(ctr, b_ - a_)


# -- elementwise loops behind bsdfs' vectorised helpers -----------------------------------------

@njit(**_F)
def fresnel_dielectric_n(ctr, chunk, nrows, c, eta, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            out[i] = fresnel_dielectric(c[i], eta[i])
        done(ctr, b_ - a_)


@njit(**_F)
def ggx_D_n(ctr, chunk, nrows, hz, a2, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            out[i] = ggx_D(hz[i], a2[i])
        done(ctr, b_ - a_)


@njit(**_F)
def ggx_lambda_n(ctr, chunk, nrows, wz, a2, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            out[i] = ggx_lambda(wz[i], a2[i])
        done(ctr, b_ - a_)


@njit(**_F)
def sample_vndf_n(ctr, chunk, nrows, wo, alpha, u, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            h = sample_vndf(_row(wo, i), alpha[i], u[i, 0], u[i, 1])
            out[i, 0] = h[0]
            out[i, 1] = h[1]
            out[i, 2] = h[2]
        done(ctr, b_ - a_)


@njit(**_F)
def reflect_n(ctr, chunk, nrows, wo, h, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            r = reflect(_row(wo, i), _row(h, i))
            out[i, 0] = r[0]
            out[i, 1] = r[1]
            out[i, 2] = r[2]
        done(ctr, b_ - a_)


@njit(**_F)
def refract_n(ctr, chunk, nrows, wo, h, eta, out, valid):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            r, v = refract(_row(wo, i), _row(h, i), eta[i])
            out[i, 0] = r[0]
            out[i, 1] = r[1]
            out[i, 2] = r[2]
            valid[i] = v
        done(ctr, b_ - a_)


@njit(**_F)
def valid_specular_normal_n(ctr, chunk, nrows, ng, wo, n, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            r = valid_specular_normal(_row(ng, i), _row(wo, i), _row(n, i))
            out[i, 0] = r[0]
            out[i, 1] = r[1]
            out[i, 2] = r[2]
        done(ctr, b_ - a_)
