"""numba scalar BSDFs: the one implementation behind native/bsdfs.py's Closure and the path kernel.

The formulas and conventions are native/bsdfs.py's module docstring (Cycles' Lambert, GGX with height-correlated
Smith G2 and visible-normal sampling (Heitz 2018), exact dielectric Fresnel, rough glass after Walter et al. 2007
without 1/η² scaling, lobe selection ∝ luminance at ωo). The lobe formulas live in fresnel.py, microfacet.py and
diffuse.py, the material table in materials.py; this file layers them. Everything is per shading point, in float64:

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

from .diffuse import diffuse_f, oren_nayar, oren_nayar_G
from .fresnel import f82, fresnel_dielectric
from .geom import PI, cosine_hemisphere, dot, finite3, frame, luminance, max3, normalize, to_local, to_world
from .materials import (M_CA, M_CE, M_CFMS, M_CIOR, M_CLAYER, M_CTINT, M_CW, M_DIFFUSE, M_DMS, M_DROUGH, M_GALPHA,
                        M_GASP, M_GB, M_GROT, M_GE, M_GFMS, M_GFRES, M_GLASS, M_GLASSR, M_GLOSSY, M_IOR, M_LAYER, M_SALPHA, M_SE, M_SFMS, M_SHEEN,
                        M_SHLAYER, M_SHLTC, M_SHSIG, _m3, _mg, node_lookup)
from .microfacet import (ALPHA2_MIRROR, eval_ggx_aniso, eval_rough_glass, ggx_D, ggx_lambda, ms_factor, reflect, refl_prob, refract,
                         sample_vndf, sample_vndf_aniso)
from .shading_normal import bump_shadowing, closure_normals, valid_specular_normal
from .sheen import sheen_eval, sheen_frame, sheen_lobe, sheen_sample_any

KIND_NONE, KIND_DIFFUSE, KIND_GLOSSY, KIND_TRANSMISSION = 0, 1, 2, 3
FRESNEL_NONE, FRESNEL_DIELECTRIC, FRESNEL_CONDUCTOR = 0, 1, 2

_J = dict(cache=True, nogil=True, error_model="numpy")
_F = dict(cache=True, nogil=True, error_model="numpy")
# setup reads the material arrays: inlined at numba-IR level (see kernels/lights.py, _I).
_I = dict(cache=True, nogil=True, error_model="numpy", inline="always")

# The lobes of one shading point (bsdfs.Closure's per-row fields). g_b: the F82-tint b (conductors); g_ms, s_ms: the
# Multiscatter GGX factors (per channel, at ωo; 1 for single scattering) of the glossy and glass lobes
# (native/albedo.py); d_a, d_b, d_ms: the Oren–Nayar A, B and E_ms (1 − E(μo)) (oren_nayar; Lambert: 1/π, 0, 0); c_*:
# the clear coat (its weight × Multiscatter factor, α², IOR, mirror flag), p_c its selection probability, base_w (3)
# what it and the sheen leave of the lobes beneath at ωo; sh_w (3) the sheen's colour × its albedo A(μo), sh_a, sh_b
# its LTC (sheen.py), (sh_cx, sh_cy) its frame's x axis, p_sh its probability; g_ax, g_ay the glossy lobe's α along
# its tangent and bitangent, (g_tc, g_ts) that tangent in the local frame (cos, sin of its angle from t): isotropic
# (g_ax = g_ay) until orient_lobes_at; c_n the coat's own normal in the local frame ((0, 0, 1): the closure's); d_ba2,
# d_ns: the bump shadowing term of the diffuse-type lobes (shading_normal.bump_shadowing: its GGX α², −1 for none, and
# the smooth normal in the frame); d_n the diffuse lobe's normal in the frame ((0, 0, 1): the closure's; the shading
# normal where the specular lobes' frame is bent, as Cycles' diffuse keeps N); sh_v: 1/σ² of an Ashikhmin velvet sheen
# (0: the microfiber LTC); s_r (3) the glass lobe's reflection tint (glass: its refraction's;
# records.Material.glass_reflect: Cycles' Principled reflects white, its Glass BSDF alike).
Lobes = namedtuple("Lobes", ["diffuse", "glossy", "g_a2", "g_fres", "glass", "s_a2", "ior", "eta", "g_mirror",
                             "s_smooth", "p_d", "p_g", "p_s", "g_b", "g_ms", "s_ms", "d_a", "d_b", "d_ms",
                             "c_w", "c_a2", "c_ior", "c_mirror", "p_c", "base_w", "sh_w", "sh_a", "sh_b", "sh_cx",
                             "sh_cy", "p_sh", "g_ax", "g_ay", "g_tc", "g_ts", "c_n", "d_ba2", "d_ns", "d_n",
                             "sh_v", "s_r"])
NO_BUMP = (-1.0, (0.0, 0.0, 1.0))


# -- the closure of one point ------------------------------------------------------------------

@njit(**_I)
def setup(m, n, ng, wo, mt):
    """setup_coat without a coat normal of its own (the coat shares the closure's normal)."""
    return setup_coat(m, n, ng, wo, mt, (0.0, 0.0, 0.0))


@njit(**_I)
def setup_coat(m, n, ng, wo, mt, n_coat):
    """bsdfs.Closure.__init__ for one point of material m with normals n, ng and viewer wo.
    mt = MaterialTable.packed(): one flat float64 array, a header of M_NF + 1 offsets, then the
    fields diffuse (3M), glossy (3M), glossy_alpha, glossy_fresnel, glass (3M), glass_alpha, ior
    (M each), layer_albedo (M·S); field f is mt[mt[f]:mt[f + 1]].

    n_coat: the Principled's Coat Normal (world, oriented like n; zero: n). As Cycles', it is made
    specular-valid on its own, and the coat's albedo and tint path are taken at wo·n_coat.

    Returns (lobes, n', ng', t, b, wo_l, entering, F_layer): normals flipped to wo's side
    (n' possibly bent: shading_normal.closure_normals, whose lobes that cannot reflect are black),
    the frame and wo in it."""
    side = 1.0 if dot(ng, wo) >= 0 else -1.0
    entering = side > 0
    ng = (ng[0] * side, ng[1] * side, ng[2] * side)
    n = (n[0] * side, n[1] * side, n[2] * side)
    diffuse = _m3(mt, M_DIFFUSE, m)
    glossy = _m3(mt, M_GLOSSY, m)
    glass = _m3(mt, M_GLASS, m)
    s_r = _m3(mt, M_GLASSR, m)
    # The frame's normal (specular-valid where there are glossy or glass lobes) and which lobes
    # reflect: shading_normal.closure_normals, as Cycles sets its closures up.
    n_d = n
    n, k_d, k_s = closure_normals(ng, wo, n, luminance(glossy) > 0 or luminance(glass) > 0 or luminance(s_r) > 0)
    if k_d == 0.0:
        diffuse = (0.0, 0.0, 0.0)
    t, b = frame(n)
    wo_l = to_local(wo, t, b, n)
    wo_l = (wo_l[0], wo_l[1], max(wo_l[2], 1e-7))
    cos_o = wo_l[2]
    d_n = (0.0, 0.0, 1.0)
    if n_d != n and k_d != 0.0:
        d_n = normalize(to_local(n_d, t, b, n))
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
    kv = 1.0 - (d_a * PI + d_b * oren_nayar_G(max(dot(wo_l, d_n), 0.0))) if d_b > 0 else 0.0
    d_ms = (ems[0] * kv, ems[1] * kv, ems[2] * kv)
    # Multiscatter GGX: the lobes' factors at wo (E = 1 rows: single scattering); zero colours
    # weigh 0 wherever the factor multiplies (F82 at F0 = 0 does not): their tables are not read.
    E_g, g_ms, E_s, s_ms = 1.0, (1.0, 1.0, 1.0), 1.0, (1.0, 1.0, 1.0)
    if g_fres == FRESNEL_CONDUCTOR or glossy != (0.0, 0.0, 0.0):
        E_g = node_lookup(mt, M_GE, m, 1, 0, cos_o)
        g_ms = ms_factor(E_g, _m3(mt, M_GFMS, m))
    if glass != (0.0, 0.0, 0.0) or s_r != (0.0, 0.0, 0.0):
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
    c_n = (0.0, 0.0, 1.0)
    cos_oc = cos_o
    if cw > 0 and (n_coat[0] != 0.0 or n_coat[1] != 0.0 or n_coat[2] != 0.0):
        sg = 1.0 if entering else -1.0
        nc = normalize((n_coat[0] * sg, n_coat[1] * sg, n_coat[2] * sg))
        if dot(nc, ng) > 0:
            nc = valid_specular_normal(ng, wo, nc)
            c_n = normalize(to_local(nc, t, b, n))
            if c_n[2] == 1.0 and c_n[0] == 0.0 and c_n[1] == 0.0:
                c_n = (0.0, 0.0, 1.0)
            cos_oc = max(dot(wo_l, c_n), 1e-7)
    ca = _mg(mt, M_CA, m)
    c_a2 = ca * ca
    c_ior = _mg(mt, M_CIOR, m)
    c_mirror = c_a2 < ALPHA2_MIRROR
    base_w = (1.0, 1.0, 1.0)
    c_w = 0.0
    w_c = 0.0
    if cw > 0:
        A_c = node_lookup(mt, M_CLAYER, m, 1, 0, cos_oc)
        lay = min(max(1.0 - cw * A_c, 0.0), 1.0)
        tint = _m3(mt, M_CTINT, m)
        cos_t = math.sqrt(max(1.0 - (1.0 - cos_oc * cos_oc) / (c_ior * c_ior), 1e-12))
        tt = (1.0, 1.0, 1.0)
        if not (tint[0] == 1.0 and tint[1] == 1.0 and tint[2] == 1.0):
            tt = (math.pow(tint[0], 1.0 / cos_t), math.pow(tint[1], 1.0 / cos_t), math.pow(tint[2], 1.0 / cos_t))
        base_w = (lay * (1.0 - cw + cw * tt[0]), lay * (1.0 - cw + cw * tt[1]), lay * (1.0 - cw + cw * tt[2]))
        E_c = node_lookup(mt, M_CE, m, 1, 0, cos_oc)
        fc = _mg(mt, M_CFMS, m)
        c_w = cw * ms_factor(E_c, (fc, fc, fc))[0]
        w_c = cw * A_c
    # Sheen (sheen.py): as the Principled's top layer everything beneath keeps 1 − the largest
    # channel of its albedo (Cycles), as a Sheen BSDF node it is added.
    sh = _m3(mt, M_SHEEN, m) if k_d != 0.0 else (0.0, 0.0, 0.0)
    sh_w, sh_a, sh_b, sh_v, sh_layer, w_sh, sh_cx, sh_cy = (0.0, 0.0, 0.0), 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0
    if sh[0] > 0 or sh[1] > 0 or sh[2] > 0:
        sh_cx, sh_cy = sheen_frame(wo_l)
        sh_w, sh_a, sh_b, sh_v, sh_layer, w_sh = sheen_lobe(
            sh, node_lookup(mt, M_SHLTC, m, 3, 0, cos_o), node_lookup(mt, M_SHLTC, m, 3, 1, cos_o),
            node_lookup(mt, M_SHLTC, m, 3, 2, cos_o), _mg(mt, M_SHSIG, m))
    if w_sh > 0.0 and _mg(mt, M_SHLAYER, m) != 0.0:
        k = 1.0 - min(max(sh_layer, 0.0), 1.0)
        base_w = (base_w[0] * k, base_w[1] * k, base_w[2] * k)
        c_w *= k
        w_c *= k
    if k_s == 0.0:
        # No specular lobe reflects (and k_s = 0 implies k_d = 0 for them): the closure is black.
        base_w = (0.0, 0.0, 0.0)
        c_w = 0.0
        w_c = 0.0
    diffuse = (diffuse[0] * base_w[0], diffuse[1] * base_w[1], diffuse[2] * base_w[2])
    glass = (glass[0] * base_w[0], glass[1] * base_w[1], glass[2] * base_w[2])
    s_r = (s_r[0] * base_w[0], s_r[1] * base_w[1], s_r[2] * base_w[2])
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
    w_s = luminance((max(glass[0], s_r[0]) * s_ms[0] * E_s, max(glass[1], s_r[1]) * s_ms[1] * E_s,
                     max(glass[2], s_r[2]) * s_ms[2] * E_s))
    tot = w_d + w_g + w_s + w_c + w_sh
    inv = 1.0 / tot if tot > 0 else 0.0
    lb = Lobes(diffuse, glossy, g_a2, g_fres, glass, s_a2, ior, eta, g_mirror, s_smooth,
               w_d * inv, w_g * inv, w_s * inv, g_b, g_ms, s_ms, d_a, d_b, d_ms, c_w, c_a2, c_ior, c_mirror,
               w_c * inv, base_w, sh_w, sh_a, sh_b, sh_cx, sh_cy, w_sh * inv, ga, ga, 1.0, 0.0, c_n, NO_BUMP[0],
               NO_BUMP[1], d_n, sh_v, s_r)
    return lb, n, ng, t, b, wo_l, entering, F_layer


ALPHA_ANISO_MIN = 1e-4


@njit(**_J)
def orient_lobes_at(lb, mt, m, n, t, b, tangent, aniso):
    """Lobes lb of material-table row m (set up in the frame t, b, n) with the hit's tangent
    (world, any length): the glossy lobe's α becomes α / aspect along the tangent rotated about n
    by the rotation (turns) and α · aspect along n × it (Blender's Anisotropic and Rotation;
    records.Material.glossy_aspect). aniso = (aspect, rotation) of this hit (a textured
    anisotropy, shading/hit.closure_inputs); aspect < 0: the row's. A tangent along n, a mirror
    or aspect 1 leave lb as it is."""
    asp = _mg(mt, M_GASP, m)
    rot = _mg(mt, M_GROT, m)
    if aniso[0] >= 0.0:
        asp = aniso[0]
        rot = aniso[1]
    x = dot(tangent, t)
    y = dot(tangent, b)
    r = math.sqrt(x * x + y * y)
    if asp == 1.0 or lb.g_mirror or not r > 1e-9:
        return lb
    phi = 2.0 * PI * rot
    c0 = math.cos(phi)
    s0 = math.sin(phi)
    x /= r
    y /= r
    tc = x * c0 - y * s0
    ts = y * c0 + x * s0
    ga = math.sqrt(lb.g_a2)
    ax = max(ga / asp, ALPHA_ANISO_MIN)
    ay = max(ga * asp, ALPHA_ANISO_MIN)
    return Lobes(lb.diffuse, lb.glossy, lb.g_a2, lb.g_fres, lb.glass, lb.s_a2, lb.ior, lb.eta, lb.g_mirror,
                 lb.s_smooth, lb.p_d, lb.p_g, lb.p_s, lb.g_b, lb.g_ms, lb.s_ms, lb.d_a, lb.d_b, lb.d_ms, lb.c_w,
                 lb.c_a2, lb.c_ior, lb.c_mirror, lb.p_c, lb.base_w, lb.sh_w, lb.sh_a, lb.sh_b, lb.sh_cx, lb.sh_cy,
                 lb.p_sh, ax, ay, tc, ts, lb.c_n, lb.d_ba2, lb.d_ns, lb.d_n, lb.sh_v, lb.s_r)


@njit(**_J)
def _to_tangent(v, c, s):
    """Local v in the frame whose x axis is (c, s, 0) (rotation by −φ about z)."""
    return (c * v[0] + s * v[1], c * v[1] - s * v[0], v[2])


@njit(**_J)
def _from_tangent(v, c, s):
    return (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])


@njit(**_I)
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


@njit(**_F)
def eval_local(lb, wo_l, wi_l):
    """f (3-tuple, no cosine) and pdf of the non-delta lobes for local wi (bsdfs.Closure.eval_local)."""
    return _eval_local(lb, wo_l, wi_l)


# eval_world and sample inline the lobes' evaluation: numba passes Lobes (~60 scalars) by value.
@njit(**_I)
def _eval_local(lb, wo_l, wi_l):
    ci = wi_l[2]
    co = wo_l[2]
    refl = ci > 0
    f0 = 0.0
    f1 = 0.0
    f2 = 0.0
    pdf = 0.0
    # Lambert (f = ρ/π) or Oren–Nayar (diffuse.diffuse_f) about the diffuse normal d_n, pdf =
    # cos/π; f per unit cos θi to the closure's normal, as every lobe here (× cd / ci). Diffuse-type
    # lobes (diffuse, sheen) × Cycles' bump shadowing term (1 without a bump).
    cd = dot(wi_l, lb.d_n)
    if refl and lb.p_d > 0 and cd > 0:
        fd = diffuse_f(lb.diffuse, lb.d_a, lb.d_b, lb.d_ms, cd, dot(wo_l, lb.d_n), dot(wi_l, wo_l))
        k = bump_shadowing(lb.d_ba2, lb.d_ns, wi_l, lb.d_n) * cd / ci
        f0 += fd[0] * k
        f1 += fd[1] * k
        f2 += fd[2] * k
        pdf += lb.p_d * cd / PI
    # GGX reflection (anisotropic: microfacet.eval_ggx_aniso in the tangent's frame).
    if refl and lb.p_g > 0 and not lb.g_mirror and lb.g_ax != lb.g_ay:
        h = normalize((wi_l[0] + wo_l[0], wi_l[1] + wo_l[1], wi_l[2] + wo_l[2]))
        s, pg = eval_ggx_aniso(_to_tangent(wi_l, lb.g_tc, lb.g_ts), _to_tangent(wo_l, lb.g_tc, lb.g_ts),
                               lb.g_ax, lb.g_ay)
        F = glossy_F(lb, dot(wo_l, h))
        f0 += F[0] * s
        f1 += F[1] * s
        f2 += F[2] * s
        pdf += lb.p_g * pg
    elif refl and lb.p_g > 0 and not lb.g_mirror:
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
    # Clear coat: GGX reflection × dielectric Fresnel at its IOR; with its own normal c_n, the
    # same lobe in c_n's frame (isotropic GGX reads only cosines to its normal).
    if refl and lb.p_c > 0 and not lb.c_mirror and lb.c_n[2] != 1.0:
        cc = dot(wi_l, lb.c_n)
        oc = dot(wo_l, lb.c_n)
        if cc > 0 and oc > 0:
            a2 = lb.c_a2
            h = normalize((wi_l[0] + wo_l[0], wi_l[1] + wo_l[1], wi_l[2] + wo_l[2]))
            D = ggx_D(dot(h, lb.c_n), a2)
            lo = ggx_lambda(oc, a2)
            s = lb.c_w * fresnel_dielectric(dot(wo_l, h), lb.c_ior) * D / (4.0 * cc * oc * (1.0 + lo + ggx_lambda(cc, a2)))
            # f is per unit cos θi to the closure's normal, as every lobe here: × cc / ci.
            s *= cc / ci
            f0 += s
            f1 += s
            f2 += s
            pdf += lb.p_c * D / (4.0 * oc * (1.0 + lo))
    elif refl and lb.p_c > 0 and not lb.c_mirror:
        a2 = lb.c_a2
        h = normalize((wi_l[0] + wo_l[0], wi_l[1] + wo_l[1], wi_l[2] + wo_l[2]))
        D = ggx_D(h[2], a2)
        lo = ggx_lambda(co, a2)
        s = lb.c_w * fresnel_dielectric(dot(wo_l, h), lb.c_ior) * D / (4.0 * ci * co * (1.0 + lo + ggx_lambda(ci, a2)))
        f0 += s
        f1 += s
        f2 += s
        pdf += lb.p_c * D / (4.0 * co * (1.0 + lo))
    # Sheen: f = sh_w × (f cos θi / sh_w) / cos θi (microfiber: A D(ωi) / cos θi, pdf D(ωi)).
    if refl and lb.p_sh > 0:
        fc, ps = sheen_eval(lb.sh_a, lb.sh_b, lb.sh_cx, lb.sh_cy, lb.sh_v, wo_l, wi_l)
        k = fc / ci * bump_shadowing(lb.d_ba2, lb.d_ns, wi_l, (0.0, 0.0, 1.0))
        f0 += lb.sh_w[0] * k
        f1 += lb.sh_w[1] * k
        f2 += lb.sh_w[2] * k
        pdf += lb.p_sh * ps
    # Rough glass: reflection (tint s_r) and refraction (glass).
    if lb.p_s > 0 and not lb.s_smooth and ci != 0:
        fs, ps = eval_rough_glass(wi_l, wo_l, lb.s_a2, lb.eta, luminance(lb.s_r), luminance(lb.glass))
        tc = lb.s_r if refl else lb.glass
        f0 += tc[0] * lb.s_ms[0] * fs
        f1 += tc[1] * lb.s_ms[1] * fs
        f2 += tc[2] * lb.s_ms[2] * fs
        pdf += lb.p_s * ps
    return (f0, f1, f2), pdf


@njit(**_I)
def eval_world(lb, n, t, b, ng, wo_l, wi):
    """bsdfs.Closure.eval for one world direction wi: f, pdf (0 for leaks through ng, non-finite)."""
    wi_l = to_local(wi, t, b, n)
    f, pdf = _eval_local(lb, wo_l, wi_l)
    g = dot(wi, ng)
    bad = (wi_l[2] > 0) != (g > 0)
    if bad or not (finite3(f) and math.isfinite(pdf)):
        return (0.0, 0.0, 0.0), 0.0
    return f, pdf


@njit(**_I)
def sample(lb, n, t, b, ng, wo_l, u_lobe, u0, u1):
    """bsdfs.Closure.sample for one point: choose a lobe by u_lobe, a direction by (u0, u1).

    Returns wi (world, unit), weight = f |cos| / pdf (delta: weight / lobe probability), pdf
    (0 for delta), kind (KIND_*), delta."""
    p_d, p_g, p_s, p_c, p_sh = lb.p_d, lb.p_g, lb.p_s, lb.p_c, lb.p_sh
    lobe_d = u_lobe < p_d
    lobe_g = (not lobe_d) and (u_lobe < p_d + p_g)
    lobe_s = (not lobe_d) and (not lobe_g) and (u_lobe < p_d + p_g + p_s)
    lobe_c = (not lobe_d) and (not lobe_g) and (not lobe_s) and (u_lobe < p_d + p_g + p_s + p_c)
    lobe_sh = (not lobe_d) and (not lobe_g) and (not lobe_s) and (not lobe_c) and \
        (u_lobe < p_d + p_g + p_s + p_c + p_sh)
    wi_l = (0.0, 0.0, 0.0)
    kind = KIND_NONE
    delta = False
    dweight = (0.0, 0.0, 0.0)
    if lobe_d:
        # Diffuse: cosine-weighted hemisphere about d_n.
        wi_l = cosine_hemisphere(u0, u1)
        if lb.d_n[2] != 1.0:
            dt, db = frame(lb.d_n)
            wi_l = to_world(wi_l, dt, db, lb.d_n)
        kind = KIND_DIFFUSE
    elif lobe_g:
        kind = KIND_GLOSSY
        if lb.g_mirror:
            wi_l = (-wo_l[0], -wo_l[1], wo_l[2])
            delta = True
            F = glossy_F(lb, wo_l[2])
            dweight = (F[0] / p_g, F[1] / p_g, F[2] / p_g)
        elif lb.g_ax != lb.g_ay:
            ha = sample_vndf_aniso(_to_tangent(wo_l, lb.g_tc, lb.g_ts), lb.g_ax, lb.g_ay, u0, u1)
            wi_l = reflect(wo_l, _from_tangent(ha, lb.g_tc, lb.g_ts))
        else:
            h = sample_vndf(wo_l, math.sqrt(lb.g_a2), u0, u1)
            wi_l = reflect(wo_l, h)
    elif lobe_s:
        # Glass: reflect or refract ∝ Fresnel × the tints (refl_prob; smooth: about n; rough: about a sampled h).
        if lb.s_smooth:
            h = (0.0, 0.0, 1.0)
        else:
            h = sample_vndf(wo_l, math.sqrt(lb.s_a2), u0, u1)
        eta = lb.eta
        F = fresnel_dielectric(dot(wo_l, h), eta)
        # The lobe number's remaining digits choose reflection or refraction.
        u_r = min(max((u_lobe - (p_d + p_g)) / max(p_s, 1e-30), 0.0), 1.0)
        P = refl_prob(F, luminance(lb.s_r), luminance(lb.glass))
        do_refl = u_r < P
        if do_refl:
            wi_l = reflect(wo_l, h)
            kind = KIND_GLOSSY
        else:
            wt, valid = refract(wo_l, h, eta)
            wi_l = wt if valid else (0.0, 0.0, 0.0)
            kind = KIND_TRANSMISSION
        if lb.s_smooth:
            delta = True
            tc = lb.s_r if do_refl else lb.glass
            k = (F / P if do_refl else (1.0 - F) / max(1.0 - P, 1e-30)) / p_s
            dweight = (tc[0] * lb.s_ms[0] * k, tc[1] * lb.s_ms[1] * k, tc[2] * lb.s_ms[2] * k)
    elif lobe_c and lb.c_n[2] != 1.0:
        # The coat about its own normal: in c_n's frame (geom.frame), as below.
        kind = KIND_GLOSSY
        ct, cb = frame(lb.c_n)
        if lb.c_mirror:
            wi_l = reflect(wo_l, lb.c_n)
            delta = True
            c = lb.c_w * fresnel_dielectric(dot(wo_l, lb.c_n), lb.c_ior) / p_c
            dweight = (c, c, c)
        else:
            hc = sample_vndf(to_local(wo_l, ct, cb, lb.c_n), math.sqrt(lb.c_a2), u0, u1)
            wi_l = reflect(wo_l, to_world(hc, ct, cb, lb.c_n))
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
    elif lobe_sh:
        # Sheen: its LTC or velvet (a diffuse event, as Cycles labels both).
        wi_l = sheen_sample_any(lb.sh_a, lb.sh_b, lb.sh_cx, lb.sh_cy, lb.sh_v, wo_l, u0, u1)
        kind = KIND_DIFFUSE
    absorbed = not (lobe_d or lobe_g or lobe_s or lobe_c or lobe_sh)
    wi = normalize(to_world(wi_l, t, b, n))

    # Non-delta samples: weight = (Σ f) |cos| / (Σ p · pdf) over all non-delta lobes.
    weight = dweight
    pdf = 0.0
    if not delta and not absorbed:
        f, p = _eval_local(lb, wo_l, wi_l)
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

