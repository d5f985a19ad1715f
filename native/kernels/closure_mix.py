"""A Mix Shader of two closures at one hit, evaluated on both sides as Cycles evaluates every
closure of a shader (kernel/closure/ and integrator/surface_shader.h):

    f(ωi)   = (1 − w) f_a(ωi) + w f_b(ωi)                       (surface_shader_bsdf_eval)
    pdf(ωi) = Σ_k s_k pdf_k(ωi) / Σ_k s_k                        (_surface_shader_bsdf_eval_mis)
    sample: one lobe k with probability s_k / Σ s, its direction, then f and pdf of the whole
            closure at it                                       (surface_shader_bsdf_sample_closure)

Our closure of one point is already such a sum of lobes (bsdf.Lobes: diffuse, glossy, glass,
coat, sheen with selection probabilities p_*), so the two sides' Lobes, set up in one frame, are
merged into one: every lobe keeps its side's parameters and takes its side's weight, and its
selection probability is its side's times the side's weight (s_k = w_side p_k; any positive
choice keeps the estimator unbiased, sample and eval use the same ones). Two sides may share
only a Lambert diffuse lobe (their colours add); shading/mix_pairs.py says which Mix Shaders
qualify, the others keep one side per hit; kernels/shaded.mix_lobes_at sets the two up.
"""
from __future__ import annotations

from numba import njit

from .bsdf import Lobes

_J = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_J)
def _scale(v, k):
    return (v[0] * k, v[1] * k, v[2] * k)


@njit(**_J)
def _add(u, v):
    return (u[0] + v[0], u[1] + v[1], u[2] + v[2])


@njit(**_J)
def mix_lobes(a, wa, b, wb):
    """Lobes a × wa + b × wb (the same frame and wo; see the module docstring). A lobe present on
    both sides must be a Lambert diffuse one (mix_pairs): every other lobe's parameters come from
    the side that has it."""
    ka = wa if a.p_d + a.p_g + a.p_s + a.p_c + a.p_sh > 0.0 else 0.0
    kb = wb if b.p_d + b.p_g + b.p_s + b.p_c + b.p_sh > 0.0 else 0.0
    tot = ka + kb
    inv = 1.0 / tot if tot > 0.0 else 0.0
    g, wg = (a, wa) if a.p_g > 0.0 else (b, wb)          # the glossy lobe's side
    s = a if a.p_s > 0.0 else b                           # glass
    c, wc = (a, wa) if a.p_c > 0.0 else (b, wb)          # coat
    h, wh = (a, wa) if a.p_sh > 0.0 else (b, wb)         # sheen
    d = a if a.p_d > 0.0 or a.p_sh > 0.0 else b           # diffuse-type lobes (bump term)
    ior, eta = (s.ior, s.eta) if s.p_s > 0.0 else (g.ior, g.eta)
    # glossy_F weighs the glossy lobe by base_w (diffuse and glass carry theirs already)
    return Lobes(_add(_scale(a.diffuse, wa), _scale(b.diffuse, wb)), g.glossy, g.g_a2, g.g_fres,
                 _add(_scale(a.glass, wa), _scale(b.glass, wb)), s.s_a2, ior, eta, g.g_mirror, s.s_smooth,
                 (ka * a.p_d + kb * b.p_d) * inv, (ka * a.p_g + kb * b.p_g) * inv, (ka * a.p_s + kb * b.p_s) * inv,
                 g.g_b, g.g_ms, s.s_ms, d.d_a, d.d_b, d.d_ms, c.c_w * wc, c.c_a2, c.c_ior, c.c_mirror,
                 (ka * a.p_c + kb * b.p_c) * inv, _scale(g.base_w, wg), _scale(h.sh_w, wh), h.sh_a, h.sh_b, h.sh_cx,
                 h.sh_cy, (ka * a.p_sh + kb * b.p_sh) * inv, g.g_ax, g.g_ay, g.g_tc, g.g_ts, c.c_n, d.d_ba2, d.d_ns,
                 d.d_n, h.sh_v, _add(_scale(a.s_r, wa), _scale(b.s_r, wb)))
