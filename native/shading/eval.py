"""The shader program interpreter (numba): one material's program for one hit.

    run(code, init, table, outs, curves, m, attrs, meta, u8, f16, f32, out)   # out (O_N,) float64
    execute(code, c0, n, regs, attrs, meta, u8, f16, f32, curves)            # n instructions

The instruction set is program.py's; each operation follows the Cycles SVM node of the same
name (intern/cycles/kernel/svm/: math_util.h, mix.h / color_util.h, mapping_util.h,
normal_map.h, checker.h, ramp.h, brightness.h, hsv.h, map_range.h, fresnel.h) with Cycles'
safe variants (division by zero gives 0, a negative base to a fractional power gives 0, ...).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import program as P
from .textures import lookup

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


# -- geometry helpers ---------------------------------------------------------------------------------

@njit(**_J)
def _v(regs, i):
    return (regs[i], regs[i + 1], regs[i + 2])


@njit(**_J)
def _put(regs, i, v):
    regs[i] = v[0]
    regs[i + 1] = v[1]
    regs[i + 2] = v[2]


@njit(**_J)
def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(**_J)
def _safe_normalize(v):
    ln = math.sqrt(_dot(v, v))
    if not ln > 0.0:
        return v
    return (v[0] / ln, v[1] / ln, v[2] / ln)


@njit(**_J)
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(**_J)
def _euler_rows(rx, ry, rz):
    """Rows of Blender's XYZ Euler rotation Rz·Ry·Rx (Cycles euler_to_transform)."""
    cx, cy, cz = math.cos(rx), math.cos(ry), math.cos(rz)
    sx, sy, sz = math.sin(rx), math.sin(ry), math.sin(rz)
    return ((cy * cz, sy * sx * cz - cx * sz, sy * cx * cz + sx * sz),
            (cy * sz, sy * sx * sz + cx * cz, sy * cx * sz - sx * cz),
            (-sy, cy * sx, cy * cx))


@njit(**_J)
def _mapping(t, v, loc, rot, sc):
    R = _euler_rows(rot[0], rot[1], rot[2])
    if t == 0:      # POINT: R (v ⊙ s) + loc
        w = (v[0] * sc[0], v[1] * sc[1], v[2] * sc[2])
        return (_dot(R[0], w) + loc[0], _dot(R[1], w) + loc[1], _dot(R[2], w) + loc[2])
    if t == 1:      # TEXTURE: Rᵀ (v − loc) ⊘ s
        w = (v[0] - loc[0], v[1] - loc[1], v[2] - loc[2])
        x = (R[0][0] * w[0] + R[1][0] * w[1] + R[2][0] * w[2],
             R[0][1] * w[0] + R[1][1] * w[1] + R[2][1] * w[2],
             R[0][2] * w[0] + R[1][2] * w[1] + R[2][2] * w[2])
        return (_safe_div(x[0], sc[0]), _safe_div(x[1], sc[1]), _safe_div(x[2], sc[2]))
    if t == 2:      # VECTOR: R (v ⊙ s)
        w = (v[0] * sc[0], v[1] * sc[1], v[2] * sc[2])
        return (_dot(R[0], w), _dot(R[1], w), _dot(R[2], w))
    w = (_safe_div(v[0], sc[0]), _safe_div(v[1], sc[1]), _safe_div(v[2], sc[2]))    # NORMAL
    return _safe_normalize((_dot(R[0], w), _dot(R[1], w), _dot(R[2], w)))


@njit(**_J)
def _fresnel_cos(cosi, eta):
    """Cycles' fresnel_dielectric_cos."""
    c = abs(cosi)
    g = eta * eta - 1.0 + c * c
    if g > 0.0:
        g = math.sqrt(g)
        A = (g - c) / (g + c)
        B = (c * (g + c) - 1.0) / (c * (g - c) + 1.0)
        return 0.5 * A * A * (1.0 + B * B)
    return 1.0


@njit(**_J)
def _checker(v, sc):
    px = (v[0] * sc + 1e-6) * 0.999999
    py = (v[1] * sc + 1e-6) * 0.999999
    pz = (v[2] * sc + 1e-6) * 0.999999
    if not (abs(px) < 1e15 and abs(py) < 1e15 and abs(pz) < 1e15):
        return 0.0
    xi = abs(int(math.floor(px)))
    yi = abs(int(math.floor(py)))
    zi = abs(int(math.floor(pz)))
    return 1.0 if ((xi % 2 == yi % 2) == (zi % 2 == 1)) else 0.0


@njit(**_J)
def _curve(curves, k, x, interp, extrap, ch):
    """Channel ch of table k (CURVE_N rows of curves) at x ∈ [0, 1] (Cycles rgb_ramp_lookup)."""
    n = P.CURVE_N
    o = k * n
    if not math.isfinite(x):
        x = 0.0
    if extrap and x < 0.0:
        return curves[o, ch] + (curves[o, ch] - curves[o + 1, ch]) * (-x * (n - 1))
    if extrap and x > 1.0:
        return curves[o + n - 1, ch] + (curves[o + n - 1, ch] - curves[o + n - 2, ch]) * ((x - 1.0) * (n - 1))
    f = min(max(x, 0.0), 1.0) * (n - 1)
    i = min(max(int(f), 0), n - 1)
    t = f - i
    if interp and t > 0.0 and i < n - 1:
        return curves[o + i, ch] * (1.0 - t) + curves[o + i + 1, ch] * t
    return curves[o + i, ch]


@njit(**_J)
def _smoothstep(e0, e1, x):
    if x < e0:
        return 0.0
    if x >= e1:
        return 1.0
    t = (x - e0) / (e1 - e0)
    return (3.0 - 2.0 * t) * t * t


@njit(**_J)
def _map_range(t, x, fmin, fmax, tmin, tmax, steps, clamp):
    if t == 0 or t == 1:
        f = _safe_div(x - fmin, fmax - fmin)
        if t == 1:
            f = math.floor(f * (steps + 1.0)) / steps if steps > 0.0 else 0.0
    elif t == 2:
        f = 1.0 - _smoothstep(fmax, fmin, x) if fmin > fmax else _smoothstep(fmin, fmax, x)
    else:
        if fmin > fmax:
            y = min(max(_safe_div(x - fmax, fmin - fmax), 0.0), 1.0)
            f = 1.0 - y * y * y * (y * (y * 6.0 - 15.0) + 10.0)
        else:
            y = min(max(_safe_div(x - fmin, fmax - fmin), 0.0), 1.0)
            f = y * y * y * (y * (y * 6.0 - 15.0) + 10.0)
    r = tmin + f * (tmax - tmin)
    if clamp and (t == 0 or t == 1):
        r = min(max(r, tmax), tmin) if tmin > tmax else min(max(r, tmin), tmax)
    return r


# -- the interpreter ----------------------------------------------------------------------------------

@njit(**_J)
def execute(code, c0, n, regs, attrs, meta, u8, f16, f32, curves):
    """Run instructions code[c0 : c0 + n] over regs (see program.py for the opcodes)."""
    for k in range(c0, c0 + n):
        op = code[k, 0]
        d = code[k, 1]
        a = code[k, 2]
        b = code[k, 3]
        c = code[k, 4]
        p = code[k, 5]
        if op == P.OP_ATTR:
            for j in range(b):
                regs[d + j] = attrs[a + j]
        elif op == P.OP_COPY:
            for j in range(b):
                regs[d + j] = regs[a + j]
        elif op == P.OP_MATH:
            regs[d] = math_op(p, regs[a], regs[b], regs[c])
        elif op == P.OP_VMATH:
            va = _v(regs, a)
            vb = _v(regs, b)
            if p == 0:
                _put(regs, d, _cross(va, vb))
            elif p == 1:
                bb = _dot(vb, vb)
                s = _dot(va, vb) / bb if bb != 0.0 else 0.0
                _put(regs, d, (vb[0] * s, vb[1] * s, vb[2] * s))
            elif p == 2:
                nn = _safe_normalize(vb)
                s = 2.0 * _dot(nn, va)
                _put(regs, d, (va[0] - s * nn[0], va[1] - s * nn[1], va[2] - s * nn[2]))
            elif p == 3:
                nn = _safe_normalize(vb)
                eta = regs[c]
                cs = _dot(nn, va)
                kk = 1.0 - eta * eta * (1.0 - cs * cs)
                if kk < 0.0:
                    _put(regs, d, (0.0, 0.0, 0.0))
                else:
                    s = eta * cs + math.sqrt(kk)
                    _put(regs, d, (eta * va[0] - s * nn[0], eta * va[1] - s * nn[1], eta * va[2] - s * nn[2]))
            elif p == 4:
                vc = _v(regs, c)
                s = 1.0 if _dot(vc, vb) < 0.0 else -1.0
                _put(regs, d, (va[0] * s, va[1] * s, va[2] * s))
            elif p == 5:
                regs[d] = _dot(va, vb)
            elif p == 6:
                regs[d] = math.sqrt((va[0] - vb[0]) ** 2 + (va[1] - vb[1]) ** 2 + (va[2] - vb[2]) ** 2)
            elif p == 7:
                regs[d] = math.sqrt(_dot(va, va))
            else:
                ln = math.sqrt(_dot(va, va))
                _put(regs, d, (va[0] / ln, va[1] / ln, va[2] / ln) if ln != 0.0 else (0.0, 0.0, 0.0))
        elif op == P.OP_MIX:
            _put(regs, d, blend(p, regs[a], _v(regs, b), _v(regs, c)))
        elif op == P.OP_TEX:
            r, g, bl, al = lookup(meta, u8, f16, f32, p, regs[a], regs[a + 1], b, c)
            regs[d] = r
            regs[d + 1] = g
            regs[d + 2] = bl
            regs[d + 3] = al
        elif op == P.OP_ENV:
            v = _safe_normalize(_v(regs, a))
            u = -math.atan2(v[1], v[0]) / (2.0 * PI) + 0.5
            w = math.asin(min(max(v[2], -1.0), 1.0)) / PI + 0.5
            r, g, bl, al = lookup(meta, u8, f16, f32, p, u, w, b, c)
            regs[d] = r
            regs[d + 1] = g
            regs[d + 2] = bl
            regs[d + 3] = al
        elif op == P.OP_COLOR:
            if p == P.COL_RGB2HSV:
                _put(regs, d, rgb_to_hsv(regs[a], regs[a + 1], regs[a + 2]))
            elif p == P.COL_HSV2RGB:
                _put(regs, d, hsv_to_rgb(regs[a], regs[a + 1], regs[a + 2]))
            elif p == P.COL_RGB2HSL:
                _put(regs, d, rgb_to_hsl(regs[a], regs[a + 1], regs[a + 2]))
            else:
                _put(regs, d, hsl_to_rgb(regs[a], regs[a + 1], regs[a + 2]))
        elif op == P.OP_HSV:
            h, s, v = rgb_to_hsv(regs[a], regs[a + 1], regs[a + 2])
            h = (h + regs[b] + 0.5) - math.floor(h + regs[b] + 0.5)
            s = min(max(s * regs[b + 1], 0.0), 1.0)
            v = v * regs[b + 2]
            col = hsv_to_rgb(h, s, v)
            f = regs[b + 3]
            for j in range(3):
                regs[d + j] = max(f * col[j] + (1.0 - f) * regs[a + j], 0.0)
        elif op == P.OP_BRICON:
            ka = 1.0 + regs[c]
            kb = regs[b] - regs[c] * 0.5
            for j in range(3):
                regs[d + j] = max(ka * regs[a + j] + kb, 0.0)
        elif op == P.OP_MAPPING:
            _put(regs, d, _mapping(p, _v(regs, a), _v(regs, b), _v(regs, b + 3), _v(regs, b + 6)))
        elif op == P.OP_NORMALMAP:
            col = (2.0 * (regs[b] - 0.5), 2.0 * (regs[b + 1] - 0.5), 2.0 * (regs[b + 2] - 0.5))
            N = (attrs[P.A_N], attrs[P.A_N + 1], attrs[P.A_N + 2])
            if p == 0:
                o = P.A_TANGENT + 4 * c
                T = (attrs[o], attrs[o + 1], attrs[o + 2])
                B = _cross(N, T)
                sg = attrs[o + 3]
                nm = _safe_normalize((col[0] * T[0] + col[1] * sg * B[0] + col[2] * N[0],
                                      col[0] * T[1] + col[1] * sg * B[1] + col[2] * N[1],
                                      col[0] * T[2] + col[1] * sg * B[2] + col[2] * N[2]))
            else:
                nm = _safe_normalize(col)
            st = regs[a]
            if st != 1.0:
                st = max(st, 0.0)
                nm = _safe_normalize((N[0] + (nm[0] - N[0]) * st, N[1] + (nm[1] - N[1]) * st,
                                      N[2] + (nm[2] - N[2]) * st))
            _put(regs, d, nm)
        elif op == P.OP_CHECKER:
            f = _checker(_v(regs, a), regs[b + 6])
            src = b if f == 1.0 else b + 3
            for j in range(3):
                regs[d + j] = regs[src + j]
            regs[d + 3] = f
        elif op == P.OP_CURVE:
            interp = (c & 1) == 0
            extrap = (c & 2) != 0
            if b >= 0:
                f = regs[a]
                for j in range(3):
                    x = regs[b + j]
                    regs[d + j] = (1.0 - f) * x + f * _curve(curves, p, x, interp, extrap, j)
                regs[d + 3] = 1.0
            else:
                for j in range(4):
                    regs[d + j] = _curve(curves, p, regs[a], interp, extrap, j)
        elif op == P.OP_FRESNEL or op == P.OP_LAYER:
            I = (attrs[P.A_I], attrs[P.A_I + 1], attrs[P.A_I + 2])
            Ng = (attrs[P.A_NG], attrs[P.A_NG + 1], attrs[P.A_NG + 2])
            back = _dot(Ng, I) < 0.0
            N = _v(regs, b)
            cosi = _dot(I, N)
            if op == P.OP_FRESNEL:
                eta = max(regs[a], 1e-5)
                regs[d] = _fresnel_cos(cosi, 1.0 / eta if back else eta)
            else:
                bl = min(max(regs[a], 0.0), 1.0 - 1e-5)
                eta = max(1.0 - bl, 1e-5)
                regs[d] = _fresnel_cos(cosi, eta if back else 1.0 / eta)
                f = abs(cosi)
                if bl != 0.5:
                    e = 2.0 * bl if bl < 0.5 else 0.5 / (1.0 - bl)
                    f = math.pow(f, e)
                regs[d + 1] = 1.0 - f
        elif op == P.OP_MAPRANGE:
            regs[d] = _map_range(p, regs[a], regs[b], regs[b + 1], regs[b + 2], regs[b + 3], regs[b + 4], c != 0)
        elif op == P.OP_INVERT:
            f = regs[a]
            for j in range(3):
                x = regs[b + j]
                regs[d + j] = x + (1.0 - 2.0 * x) * f
        elif op == P.OP_BW:
            regs[d] = 0.2126 * regs[a] + 0.7152 * regs[a + 1] + 0.0722 * regs[a + 2]
        elif op == P.OP_SELECT:
            regs[d] = regs[b] if regs[a] > 0.5 else regs[c]


@njit(**_J)
def run(code, init, table, outs, curves, m, attrs, meta, u8, f16, f32, out):
    """Material m's program for one hit: out (O_N,) float64 = its outputs (program.O_*)."""
    c0 = table[m, 0]
    n = table[m, 1]
    i0 = table[m, 2]
    nr = table[m, 3]
    regs = np.empty(nr, np.float64)
    for j in range(nr):
        regs[j] = init[i0 + j]
    execute(code, c0, n, regs, attrs, meta, u8, f16, f32, curves)
    for j in range(P.O_N):
        out[j] = regs[outs[m, j]]
