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
