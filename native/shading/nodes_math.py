"""The scalar Math and colour operations of the shader program interpreter (numba): Cycles'
svm_math (math_util.h, with its safe variants) and the Mix node's colour blends (mix.h,
util/color.h), one value at a time. eval.py dispatches the program's instructions to them."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

_J = dict(cache=True, nogil=True, error_model="numpy")
PI = math.pi


# -- scalar Math (Cycles svm_math) ------------------------------------------------------------------

@njit(**_J)
def _safe_div(a, b):
    return a / b if b != 0.0 else 0.0


@njit(**_J)
def _safe_pow(a, b):
    if a < 0.0 and b != math.floor(b):
        return 0.0
    if a == 0.0 and b < 0.0:
        return 0.0
    return math.pow(a, b)


@njit(**_J)
def _safe_log(a, b):
    if a <= 0.0 or b <= 0.0:
        return 0.0
    lb = math.log(b)
    return math.log(a) / lb if lb != 0.0 else 0.0


@njit(**_J)
def _fmod(a, b):
    return np.fmod(a, b) if b != 0.0 else 0.0


@njit(**_J)
def _wrapf(a, hi, lo):
    r = hi - lo
    return a - r * math.floor((a - lo) / r) if r != 0.0 else lo


@njit(**_J)
def _smoothmin(a, b, c):
    if c != 0.0:
        h = max(c - abs(a - b), 0.0) / c
        return min(a, b) - h * h * h * c * (1.0 / 6.0)
    return min(a, b)


@njit(**_J)
def _sign(a):
    return 1.0 if a > 0.0 else (-1.0 if a < 0.0 else 0.0)


@njit(**_J)
def math_op(p, a, b, c):
    """Math node operation p (program.MATH_OPS) of a, b, c."""
    if p == 0:
        return a + b
    if p == 1:
        return a - b
    if p == 2:
        return a * b
    if p == 3:
        return _safe_div(a, b)
    if p == 4:
        return a * b + c
    if p == 5:
        return _safe_pow(a, b)
    if p == 6:
        return _safe_log(a, b)
    if p == 7:
        return math.sqrt(a) if a > 0.0 else 0.0
    if p == 8:
        return 1.0 / math.sqrt(a) if a > 0.0 else 0.0
    if p == 9:
        return abs(a)
    if p == 10:
        return math.exp(min(a, 700.0))
    if p == 11:
        return min(a, b)
    if p == 12:
        return max(a, b)
    if p == 13:
        return 1.0 if a < b else 0.0
    if p == 14:
        return 1.0 if a > b else 0.0
    if p == 15:
        return _sign(a)
    if p == 16:
        return 1.0 if abs(a - b) <= max(c, 1e-5) else 0.0
    if p == 17:
        return _smoothmin(a, b, c)
    if p == 18:
        return -_smoothmin(-a, -b, c)
    if p == 19:
        return math.floor(a + 0.5)
    if p == 20:
        return math.floor(a)
    if p == 21:
        return math.ceil(a)
    if p == 22:
        return np.trunc(a)
    if p == 23:
        return a - math.floor(a)
    if p == 24:
        return _fmod(a, b)
    if p == 25:
        return a - math.floor(a / b) * b if b != 0.0 else 0.0
    if p == 26:
        return _wrapf(a, b, c)
    if p == 27:
        return math.floor(_safe_div(a, b)) * b
    if p == 28:
        if b == 0.0:
            return 0.0
        x = (a - b) / (b * 2.0)
        return abs((x - math.floor(x)) * b * 2.0 - b)
    if p == 29:
        return math.sin(a) if math.isfinite(a) else math.nan
    if p == 30:
        return math.cos(a) if math.isfinite(a) else math.nan
    if p == 31:
        return math.tan(a) if math.isfinite(a) else math.nan
    if p == 32:
        return math.asin(a) if abs(a) <= 1.0 else 0.0
    if p == 33:
        return math.acos(a) if abs(a) <= 1.0 else 0.0
    if p == 34:
        return math.atan(a)
    if p == 35:
        return math.atan2(a, b)
    if p == 36:
        return math.sinh(min(max(a, -700.0), 700.0))
    if p == 37:
        return math.cosh(min(max(a, -700.0), 700.0))
    if p == 38:
        return math.tanh(a)
    if p == 39:
        return a * (PI / 180.0)
    if p == 40:
        return a * (180.0 / PI)
    if p == 41:
        return min(max(a, 0.0), 1.0)
    if p == 42:
        return math.pow(a, b) if a > 0.0 else a
    if p == 43:
        return min(max(a, b), c)
    return 0.0


# -- colour (Cycles util/color.h) ---------------------------------------------------------------------

@njit(**_J)
def rgb_to_hsv(r, g, b):
    cmax = max(r, max(g, b))
    cmin = min(r, min(g, b))
    cd = cmax - cmin
    v = cmax
    s = cd / cmax if cmax != 0.0 else 0.0
    h = 0.0
    if s != 0.0:
        cr = (cmax - r) / cd
        cg = (cmax - g) / cd
        cb = (cmax - b) / cd
        if r == cmax:
            h = cb - cg
        elif g == cmax:
            h = 2.0 + cr - cb
        else:
            h = 4.0 + cg - cr
        h /= 6.0
        if h < 0.0:
            h += 1.0
    return h, s, v


@njit(**_J)
def hsv_to_rgb(h, s, v):
    if s == 0.0:
        return v, v, v
    if h == 1.0:
        h = 0.0
    h *= 6.0
    i = math.floor(h)
    f = h - i
    p = v * (1.0 - s)
    q = v * (1.0 - s * f)
    t = v * (1.0 - s * (1.0 - f))
    if i == 0.0:
        return v, t, p
    if i == 1.0:
        return q, v, p
    if i == 2.0:
        return p, v, t
    if i == 3.0:
        return p, q, v
    if i == 4.0:
        return t, p, v
    return v, p, q


@njit(**_J)
def rgb_to_hsl(r, g, b):
    cmax = max(r, max(g, b))
    cmin = min(r, min(g, b))
    l = 0.5 * (cmax + cmin)
    if cmax == cmin:
        return 0.0, 0.0, l
    d = cmax - cmin
    s = d / (2.0 - cmax - cmin) if l > 0.5 else d / (cmax + cmin)
    if cmax == r:
        h = (g - b) / d + (6.0 if g < b else 0.0)
    elif cmax == g:
        h = (b - r) / d + 2.0
    else:
        h = (r - g) / d + 4.0
    return h / 6.0, s, l


@njit(**_J)
def hsl_to_rgb(h, s, l):
    nr = min(max(abs(h * 6.0 - 3.0) - 1.0, 0.0), 1.0)
    ng = min(max(2.0 - abs(h * 6.0 - 2.0), 0.0), 1.0)
    nb = min(max(2.0 - abs(h * 6.0 - 4.0), 0.0), 1.0)
    chroma = (1.0 - abs(2.0 * l - 1.0)) * s
    return (nr - 0.5) * chroma + l, (ng - 0.5) * chroma + l, (nb - 0.5) * chroma + l


@njit(**_J)
def _lerp3(a, b, t):
    return (a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t)


@njit(**_J)
def _dodge(c1, c2, t):
    if c1 == 0.0:
        return c1
    tmp = 1.0 - t * c2
    if tmp <= 0.0:
        return 1.0
    tmp = c1 / tmp
    return 1.0 if tmp > 1.0 else tmp


@njit(**_J)
def _burn(c1, c2, t):
    tmp = (1.0 - t) + t * c2
    if tmp <= 0.0:
        return 0.0
    tmp = 1.0 - (1.0 - c1) / tmp
    return 0.0 if tmp < 0.0 else (1.0 if tmp > 1.0 else tmp)


@njit(**_J)
def _overlay(c1, c2, t):
    tm = 1.0 - t
    if c1 < 0.5:
        return c1 * (tm + 2.0 * t * c2)
    return 1.0 - (tm + 2.0 * t * (1.0 - c2)) * (1.0 - c1)


@njit(**_J)
def blend(p, t, a, b):
    """Mix node colour blend p (program.BLEND_OPS) of colours a (A) and b (B) at factor t."""
    tm = 1.0 - t
    if p == 0:
        return _lerp3(a, b, t)
    if p == 1:
        return _lerp3(a, (min(a[0], b[0]), min(a[1], b[1]), min(a[2], b[2])), t)
    if p == 2:
        return (a[0] * (tm + t * b[0]), a[1] * (tm + t * b[1]), a[2] * (tm + t * b[2]))
    if p == 3:
        return (_burn(a[0], b[0], t), _burn(a[1], b[1], t), _burn(a[2], b[2], t))
    if p == 4:
        return _lerp3(a, (max(a[0], b[0]), max(a[1], b[1]), max(a[2], b[2])), t)
    if p == 5:
        return (1.0 - (tm + t * (1.0 - b[0])) * (1.0 - a[0]), 1.0 - (tm + t * (1.0 - b[1])) * (1.0 - a[1]),
                1.0 - (tm + t * (1.0 - b[2])) * (1.0 - a[2]))
    if p == 6:
        return (_dodge(a[0], b[0], t), _dodge(a[1], b[1], t), _dodge(a[2], b[2], t))
    if p == 7:
        return (a[0] + t * b[0], a[1] + t * b[1], a[2] + t * b[2])
    if p == 8:
        return (_overlay(a[0], b[0], t), _overlay(a[1], b[1], t), _overlay(a[2], b[2], t))
    if p == 9:
        return (a[0] - t * b[0], a[1] - t * b[1], a[2] - t * b[2])
    if p == 10:
        return (tm * a[0] + t * a[0] / b[0] if b[0] != 0.0 else a[0],
                tm * a[1] + t * a[1] / b[1] if b[1] != 0.0 else a[1],
                tm * a[2] + t * a[2] / b[2] if b[2] != 0.0 else a[2])
    if p == 11:
        return _lerp3(a, (abs(a[0] - b[0]), abs(a[1] - b[1]), abs(a[2] - b[2])), t)
    if p == 12:
        e = _lerp3(a, (a[0] + b[0] - 2.0 * a[0] * b[0], a[1] + b[1] - 2.0 * a[1] * b[1],
                       a[2] + b[2] - 2.0 * a[2] * b[2]), t)
        return (max(e[0], 0.0), max(e[1], 0.0), max(e[2], 0.0))
    if p == 13:
        s0 = 1.0 - (1.0 - b[0]) * (1.0 - a[0])
        s1 = 1.0 - (1.0 - b[1]) * (1.0 - a[1])
        s2 = 1.0 - (1.0 - b[2]) * (1.0 - a[2])
        return (tm * a[0] + t * ((1.0 - a[0]) * b[0] * a[0] + a[0] * s0),
                tm * a[1] + t * ((1.0 - a[1]) * b[1] * a[1] + a[1] * s1),
                tm * a[2] + t * ((1.0 - a[2]) * b[2] * a[2] + a[2] * s2))
    if p == 14:
        return (a[0] + t * (2.0 * b[0] - 1.0), a[1] + t * (2.0 * b[1] - 1.0), a[2] + t * (2.0 * b[2] - 1.0))
    h2, s2_, v2 = rgb_to_hsv(b[0], b[1], b[2])
    h1, s1_, v1 = rgb_to_hsv(a[0], a[1], a[2])
    if p == 15:
        if s2_ == 0.0:
            return a
        return _lerp3(a, hsv_to_rgb(h2, s1_, v1), t)
    if p == 16:
        if s1_ == 0.0:
            return a
        return hsv_to_rgb(h1, tm * s1_ + t * s2_, v1)
    if p == 17:
        return hsv_to_rgb(h1, s1_, tm * v1 + t * v2)
    if p == 18:
        if s2_ == 0.0:
            return a
        return _lerp3(a, hsv_to_rgb(h2, s2_, v1), t)
    return a
