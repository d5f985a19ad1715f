"""numba scalar vector helpers: the per-ray twins of native/geometry.py and tracer.offset_origin.

Vectors are UniTuple(float64, 3) (kept in registers); every function matches its numpy
counterpart's formula and edge cases (zero vectors stay zero, the concentric map's centre, ...).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .colour import LUMINANCE_COEFFICIENTS

PI = math.pi
_Y0, _Y1, _Y2 = (float(v) for v in LUMINANCE_COEFFICIENTS)
# tracer.offset_origin: relative and absolute parts of the origin offset along ±ng.
EPS_REL = 1e-5
EPS_ABS = 1e-5

_J = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_J)
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]







@njit(**_J)
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(**_J)
def normalize(v):
    """Unit vector; a zero vector stays zero (geometry.normalize)."""
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if n > 0:
        return (v[0] / n, v[1] / n, v[2] / n)
    return (0.0 * v[0], 0.0 * v[1], 0.0 * v[2])


@njit(**_J)
def finite3(v):
    return math.isfinite(v[0]) and math.isfinite(v[1]) and math.isfinite(v[2])



@njit(**_J)
def max3(v):
    """The largest of a 3-tuple's components."""
    return max(v[0], max(v[1], v[2]))


@njit(**_J)
def luminance(c):
    """CIE Y of linear Rec.709 c (colour.LUMINANCE_COEFFICIENTS, compiled in as constants: an
    array argument would cost two atomic reference-count updates per use)."""
    return c[0] * _Y0 + c[1] * _Y1 + c[2] * _Y2


@njit(**_J)
def frame(n):
    """Orthonormal (t, b) with t × b = n (Duff et al. 2017; geometry.frame)."""
    x, y, z = n
    s = 1.0 if z >= 0 else -1.0
    a = -1.0 / (s + z)
    bb = x * y * a
    return (1.0 + s * x * x * a, s * bb, -s * x), (bb, s + y * y * a, -y)


@njit(**_J)
def to_local(v, t, b, n):
    return (dot(v, t), dot(v, b), dot(v, n))


@njit(**_J)
def to_world(v, t, b, n):
    return (v[0] * t[0] + v[1] * b[0] + v[2] * n[0],
            v[0] * t[1] + v[1] * b[1] + v[2] * n[1],
            v[0] * t[2] + v[1] * b[2] + v[2] * n[2])


@njit(**_J)
def concentric_disk(u0, u1):
    """Shirley–Chiu concentric map of (u0, u1) to the unit disk (geometry.concentric_disk)."""
    a = 2.0 * u0 - 1.0
    b = 2.0 * u1 - 1.0
    if a == 0.0 and b == 0.0:
        return 0.0, 0.0
    if abs(a) > abs(b):
        r = a
        phi = (PI / 4) * (b / a)
    else:
        r = b
        phi = (PI / 2) - (PI / 4) * (a / b)
    return r * math.cos(phi), r * math.sin(phi)


@njit(**_J)
def cosine_hemisphere(u0, u1):
    """Cosine-weighted direction about +z (Malley's method)."""
    x, y = concentric_disk(u0, u1)
    return (x, y, math.sqrt(max(0.0, 1.0 - (x * x + y * y))))


@njit(**_J)
def uniform_cone(u0, u1, cos_max):
    """Uniform direction about +z within cos θ ≥ cos_max."""
    cos_t = 1.0 - u0 * (1.0 - cos_max)
    sin_t = math.sqrt(max(0.0, 1.0 - cos_t * cos_t))
    phi = 2.0 * PI * u1
    return (sin_t * math.cos(phi), sin_t * math.sin(phi), cos_t)


@njit(**_J)
def uniform_sphere(u0, u1):
    z = 1.0 - 2.0 * u0
    r = math.sqrt(max(0.0, 1.0 - z * z))
    phi = 2.0 * PI * u1
    return (r * math.cos(phi), r * math.sin(phi), z)


@njit(**_J)
def uniform_triangle(u0, u1):
    """Barycentrics (b0, b1, b2), Heitz 2019 low-distortion map (geometry.uniform_triangle)."""
    if u0 < u1:
        b0 = u0 / 2
        b1 = u1 - u0 / 2
    else:
        b0 = u0 - u1 / 2
        b1 = u1 / 2
    return b0, b1, 1.0 - b0 - b1


@njit(**_J)
def offset_origin(p, ng, d):
    """tracer.offset_origin for one point: p moved off its surface along ±ng toward d's side,
    rounded to float32 (what embree receives) and returned as float64."""
    s = dot(ng, d)
    side = 1.0 if s >= 0 else -1.0                 # np.sign, with 0 -> +1
    if s != s:                                     # NaN: np.sign gives NaN
        side = s
    eps = EPS_ABS + EPS_REL * max(abs(p[0]), max(abs(p[1]), abs(p[2])))
    e = side * eps
    return (np.float64(np.float32(p[0] + ng[0] * e)), np.float64(np.float32(p[1] + ng[1] * e)),
            np.float64(np.float32(p[2] + ng[2] * e)))


@njit(**_J)
def mis_power(a, b):
    """Power heuristic a² / (a² + b²), 1 where both are 0 (path.mis_power)."""
    a2 = a * a
    b2 = b * b
    if a2 + b2 > 0:
        return a2 / (a2 + b2)
    return 1.0



@njit(**_J)
def row3(a, i):
    """Row i of an (N, 3) array as a tuple."""
    return (a[i, 0], a[i, 1], a[i, 2])


@njit(**_J)
def upper_bound_at(a, lo, n, u):
    """upper_bound of the sorted slice a[lo:lo + n]: count of its entries <= u."""
    left = 0
    right = n
    while left < right:
        mid = (left + right) >> 1
        if a[lo + mid] <= u:
            left = mid + 1
        else:
            right = mid
    return left
