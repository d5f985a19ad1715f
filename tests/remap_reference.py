"""Plain-Python oracle of the conversion (paper Eq. 1, 2, 5), one estimate at a time.

The renderer's one implementation is native/kernels/remap.py (numba); the tests compare it,
and everything built on it (ACP's sweeps and stacks, FTV's accumulation and re-apply, method B
and IMAGE), with these loops.
"""
from __future__ import annotations

import math

import numpy as np

from native.image_io import LUMINANCE_COEFFICIENTS as Y709           # CIE Y of linear Rec.709


def u_of_y(y, y_min, y_max):
    """Eq. 2; a step at y_min when y_min == y_max."""
    if y_max - y_min > 0:
        return min(max((y - y_min) / (y_max - y_min), 0.0), 1.0)
    return 1.0 if y >= y_min else 0.0


def ramp_at(table, lookup, u):
    """t(u): entry k at u = k / (K − 1); CONSTANT takes the entry at or below u."""
    K = len(table)
    x = min(max(u, 0.0), 1.0) * (K - 1)
    if lookup == "CONSTANT":
        return [float(c) for c in table[min(int(math.floor(x + 1e-9)), K - 1)]]
    if K == 1:
        return [float(c) for c in table[0]]
    j = min(int(math.floor(x)), K - 2)
    f = x - j
    return [float(table[j][c]) * (1.0 - f) + float(table[j + 1][c]) * f for c in range(3)]


def convert_y(y, remap):
    """w · t(u(y)) for luminance y ≥ 0 on an object with Remap record `remap` (Eq. 1, 2, 5)."""
    w = max(y, remap.w_min)                                            # Eq. 1
    t = ramp_at(np.asarray(remap.ramp, np.float64).reshape(-1, 3), remap.lookup, u_of_y(y, remap.y_min, remap.y_max))
    return [w * c for c in t]


def convert(rgb, remap):
    """w · t(u) of one estimate rgb (non-finite -> 0, y = max(Y, 0))."""
    if not all(math.isfinite(c) for c in rgb):
        rgb = (0.0, 0.0, 0.0)
    return convert_y(max(sum(float(k) * float(c) for k, c in zip(Y709, rgb)), 0.0), remap)


def convert_rows(L, obj, objects):
    """(N, 3): rows of L on enabled remapping objects converted, the others unchanged."""
    out = np.array(L, np.float64, copy=True)
    for i in range(len(out)):
        o = int(obj[i])
        if o >= 0 and objects[o].remap.enabled:
            out[i] = convert(out[i], objects[o].remap)
    return out
