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
from .nodes_math import _safe_div, blend, hsl_to_rgb, hsv_to_rgb, math_op, rgb_to_hsl, rgb_to_hsv
from .textures import lookup

_J = dict(cache=True, nogil=True, error_model="numpy")
PI = math.pi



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
def _mat3(attrs, o, v):
    """The row-major 3 × 3 matrix attrs[o:o + 9] times v."""
    return (attrs[o] * v[0] + attrs[o + 1] * v[1] + attrs[o + 2] * v[2],
            attrs[o + 3] * v[0] + attrs[o + 4] * v[1] + attrs[o + 5] * v[2],
            attrs[o + 6] * v[0] + attrs[o + 7] * v[1] + attrs[o + 8] * v[2])


@njit(**_J)
def _tangent_normal(col, N, T, sg, attrs):
    """Cycles' tangent-space Normal Map (svm_node_normal_map): N' = normalise(A (c_x t + c_y σ n × t
    + c_z n)) with t, n, σ the hit's tangent, normal and bitangent sign in object space and A = M₃⁻ᵀ
    the object's normal matrix (attrs[A_OBJN]). N, T: the world normal and tangent (unit, T ⊥ N,
    hit.py), which are A n and A t normalised; so n = normalise(A⁻¹ N) and t is A⁻¹ T made
    orthogonal to n (A⁻¹ T = t − k n) and normalised; σ carries the world sign, which
    attributes.place_corners flips where det A < 0. Without A (zero) the same in world space
    (exact for a rotation and uniform scale)."""
    o = P.A_OBJN
    a = attrs
    c0 = (a[o + 4] * a[o + 8] - a[o + 5] * a[o + 7], a[o + 2] * a[o + 7] - a[o + 1] * a[o + 8],
          a[o + 1] * a[o + 5] - a[o + 2] * a[o + 4])               # adjugate row 0, then rows 1, 2
    det = a[o] * c0[0] + a[o + 3] * c0[1] + a[o + 6] * c0[2]
    if det == 0.0 or not math.isfinite(det):
        B = _cross(N, T)
        return _safe_normalize((col[0] * T[0] + col[1] * sg * B[0] + col[2] * N[0],
                                col[0] * T[1] + col[1] * sg * B[1] + col[2] * N[1],
                                col[0] * T[2] + col[1] * sg * B[2] + col[2] * N[2]))
    c1 = (a[o + 5] * a[o + 6] - a[o + 3] * a[o + 8], a[o] * a[o + 8] - a[o + 2] * a[o + 6],
          a[o + 2] * a[o + 3] - a[o] * a[o + 5])
    c2 = (a[o + 3] * a[o + 7] - a[o + 4] * a[o + 6], a[o + 1] * a[o + 6] - a[o] * a[o + 7],
          a[o] * a[o + 4] - a[o + 1] * a[o + 3])
    n = _safe_normalize((_dot(c0, N) / det, _dot(c1, N) / det, _dot(c2, N) / det))   # A⁻¹ = adj A / det A
    t = (_dot(c0, T) / det, _dot(c1, T) / det, _dot(c2, T) / det)
    tn = _dot(t, n)
    t = _safe_normalize((t[0] - tn * n[0], t[1] - tn * n[1], t[2] - tn * n[2]))
    if det < 0.0:
        sg = -sg
    b = _cross(n, t)
    return _safe_normalize(_mat3(attrs, o, (col[0] * t[0] + col[1] * sg * b[0] + col[2] * n[0],
                                            col[0] * t[1] + col[1] * sg * b[1] + col[2] * n[1],
                                            col[0] * t[2] + col[1] * sg * b[2] + col[2] * n[2])))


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
                nm = _tangent_normal(col, N, (attrs[o], attrs[o + 1], attrs[o + 2]), attrs[o + 3], attrs)
            else:
                if p >= 3:                                 # Blender's convention: y, z negated
                    col = (col[0], -col[1], -col[2])
                if p == 1 or p == 3:                       # object space: N' = M₃⁻ᵀ N (object_normal_transform)
                    col = _mat3(attrs, P.A_OBJN, col)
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
        elif op == P.OP_BUMP:
            # Cycles' svm_node_set_bump: the surface gradient of the height from its differences
            # along dPdx, dPdy (Mikkelsen 2010, "Bump Mapping Unparametrized Surfaces on the GPU")
            nin = _safe_normalize(_v(regs, b))
            dx = _v(regs, c)
            dy = _v(regs, c + 3)
            rx = _cross(dy, nin)
            ry = _cross(nin, dx)
            det = _dot(dx, rx)
            hc = regs[a + 2]
            gx = regs[a + 3] - hc
            gy = regs[a + 4] - hc
            dist = -regs[a + 1] if p != 0 else regs[a + 1]
            sd = 1.0 if det > 0.0 else (-1.0 if det < 0.0 else 0.0)
            ad = abs(det)
            nout = _safe_normalize((ad * nin[0] - dist * sd * (gx * rx[0] + gy * ry[0]),
                                    ad * nin[1] - dist * sd * (gx * rx[1] + gy * ry[1]),
                                    ad * nin[2] - dist * sd * (gx * rx[2] + gy * ry[2])))
            st = max(regs[a], 0.0)
            if _dot(nout, nout) == 0.0 or not ad > 0.0:
                nout = nin
            else:
                nout = _safe_normalize((st * nout[0] + (1.0 - st) * nin[0], st * nout[1] + (1.0 - st) * nin[1],
                                        st * nout[2] + (1.0 - st) * nin[2]))
            _put(regs, d, nout)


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
