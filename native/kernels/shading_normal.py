"""numba shading-normal correction for specular lobes (bsdfs.valid_specular_normal)."""
from __future__ import annotations

import math

from numba import njit

_J = dict(cache=True, nogil=True, error_model="numpy")

from .geom import dot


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

