"""The lobes of a per-hit material (native/shading/hit.py): a white material-table row's
bsdf.Lobes with the hit's colours."""
from __future__ import annotations

from numba import njit

from .bsdf import Lobes

_J = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_J)
def tint_lobes(lb, dt, gt, f0, e_avg):
    """bsdf.Lobes lb (set up from a white row) with the hit's colours: diffuse × dt, glass × gt,
    glossy F0 = f0 unless f0[0] < 0, and then the Multiscatter GGX factor of that F0: with
    F_ss = F0 + (1 − F0)/21 (∫ 2μ Schlick dμ) and the row's Ē = e_avg, F_ms = F_ss Ē / (1 − F_ss (1 − Ē))
    (albedo.multiscatter_fms), factor 1 + F_ms (1 − E)/E = 1 + F_ms (g_ms_white − 1). Lobe selection
    probabilities stay the white row's (any positive choice keeps the estimator unbiased: sample
    and eval use the same ones)."""
    g = lb.glossy
    g_ms = lb.g_ms
    if f0[0] >= 0:
        g = f0
        ms = [0.0, 0.0, 0.0]
        for c in range(3):
            fss = min(max(f0[c] + (1.0 - f0[c]) / 21.0, 0.0), 1.0)
            fms = 1.0 if fss == 1.0 else fss * e_avg / max(1.0 - fss * (1.0 - e_avg), 1e-12)
            ms[c] = 1.0 + fms * (lb.g_ms[c] - 1.0)
        g_ms = (ms[0], ms[1], ms[2])
    return Lobes((lb.diffuse[0] * dt[0], lb.diffuse[1] * dt[1], lb.diffuse[2] * dt[2]), g, lb.g_a2, lb.g_fres,
                 (lb.glass[0] * gt[0], lb.glass[1] * gt[1], lb.glass[2] * gt[2]), lb.s_a2, lb.ior, lb.eta,
                 lb.g_mirror, lb.s_smooth, lb.p_d, lb.p_g, lb.p_s, lb.g_b, g_ms, lb.s_ms, lb.d_a, lb.d_b,
                 lb.d_ms, lb.c_w, lb.c_a2, lb.c_ior, lb.c_mirror, lb.p_c, lb.base_w, lb.sh_w, lb.sh_a, lb.sh_b,
                 lb.sh_cx, lb.sh_cy, lb.p_sh)
