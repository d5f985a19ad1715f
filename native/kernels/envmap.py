"""numba operations of an equirectangular world map (the ENVMAP field of the packed LightSet,
native/envmap.py builds it): its radiance along a direction, importance sampling ∝ its pixels and
that sampling's pdf, as Cycles samples a world map (kernel/light/background.h:
background_map_sample / background_map_pdf).

Directions and map coordinates (u, v) ∈ [0, 1]² are Blender's equirectangular projection
(Cycles' direction_to_equirectangular): u = 1/2 − atan2(y, x) / 2π, v = 1/2 + asin(z) / π, so
row 0 of the map is the bottom (z = −1) and θ = π (1 − v) from +Z. A pixel (i, j) covers
v ∈ [i, i + 1) / H, u ∈ [j, j + 1) / W; sampling picks a row by the marginal CDF, a column by that
row's conditional CDF (both over f_ij = mean(L_ij) sin θ_i, θ_i at the row's centre), and a
uniform point within the pixel, so

    pdf_uv(u, v) = f_ij / f̄          pdf_ω = pdf_uv / (2π² sin θ)       (dω = 2π² sin θ du dv)

The map may be turned: its pixels are indexed by R·d for a rotation R (the world's Mapping in
front of its Environment Texture, native/envmap.frame_of), so that they stay on the image's own
grid. Field layout (flat float64): [W, H, closest, 0, R (9, row-major), marginal CDF (H + 1),
conditional CDFs (H × (W + 1)), radiance (H × W × 3)]. Radiance between pixel centres is bilinear (closest = 0,
wrapping around in both u and v, as an image's REPEAT extension) or the pixel's own (closest = 1).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..shading import program as P
from ..shading.eval import run
from .geom import PI
from .sched import claim, done

_J = dict(cache=True, nogil=True, error_model="numpy")
HEAD = 13


@njit(**_J)
def _dims(lt, o):
    return int(lt[o]), int(lt[o + 1])


@njit(**_J)
def to_uv(d):
    """(u, v) of unit direction d."""
    u = 0.5 - math.atan2(d[1], d[0]) / (2.0 * PI)
    v = 0.5 + math.asin(min(max(d[2], -1.0), 1.0)) / PI
    return u - math.floor(u), v


@njit(**_J)
def to_direction(u, v):
    """The unit direction of map coordinates (u, v) (to_uv's inverse)."""
    phi = PI - 2.0 * PI * u
    z = -math.cos(PI * v)
    s = math.sqrt(max(0.0, 1.0 - z * z))
    return (s * math.cos(phi), s * math.sin(phi), z)


@njit(**_J)
def _turn(lt, o, d):
    """R·d (into the map's frame)."""
    r = o + 4
    return (lt[r] * d[0] + lt[r + 1] * d[1] + lt[r + 2] * d[2], lt[r + 3] * d[0] + lt[r + 4] * d[1] + lt[r + 5] * d[2],
            lt[r + 6] * d[0] + lt[r + 7] * d[1] + lt[r + 8] * d[2])


@njit(**_J)
def _back(lt, o, d):
    """Rᵀ·d (out of the map's frame)."""
    r = o + 4
    return (lt[r] * d[0] + lt[r + 3] * d[1] + lt[r + 6] * d[2], lt[r + 1] * d[0] + lt[r + 4] * d[1] + lt[r + 7] * d[2],
            lt[r + 2] * d[0] + lt[r + 5] * d[1] + lt[r + 8] * d[2])


@njit(**_J)
def _pixel(lt, o, W, H, i, j):
    i = i % H
    j = j % W
    q = o + HEAD + (H + 1) + H * (W + 1) + 3 * (i * W + j)
    return lt[q], lt[q + 1], lt[q + 2]


@njit(**_J)
def radiance(lt, o, d):
    """The map's radiance (3-tuple) along unit direction d; o: the field's offset."""
    W, H = _dims(lt, o)
    u, v = to_uv(_turn(lt, o, d))
    if lt[o + 2] != 0.0:
        return _pixel(lt, o, W, H, min(int(v * H), H - 1), min(int(u * W), W - 1))
    px = u * W - 0.5
    py = v * H - 0.5
    fx = math.floor(px)
    fy = math.floor(py)
    tx = px - fx
    ty = py - fy
    ix = int(fx)
    iy = int(fy)
    r = g = b = 0.0
    for jj in range(2):
        wy = ty if jj == 1 else 1.0 - ty
        for ii in range(2):
            w = wy * (tx if ii == 1 else 1.0 - tx)
            c = _pixel(lt, o, W, H, iy + jj, ix + ii)
            r += w * c[0]
            g += w * c[1]
            b += w * c[2]
    return r, g, b


@njit(**_J)
def _find(lt, start, n, x):
    """The interval k of a CDF c[0..n] (c[0] = 0, c[n] = 1) with c[k] <= x < c[k + 1], skipping
    empty intervals."""
    lo = 0
    hi = n
    while lo < hi - 1:
        mid = (lo + hi) // 2
        if lt[start + mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


@njit(**_J)
def pdf(lt, o, d):
    """Solid-angle pdf of `sample` for unit direction d."""
    W, H = _dims(lt, o)
    u, v = to_uv(_turn(lt, o, d))
    i = min(int(v * H), H - 1)
    j = min(int(u * W), W - 1)
    m = o + HEAD
    c = m + (H + 1) + i * (W + 1)
    p_uv = (lt[m + i + 1] - lt[m + i]) * H * (lt[c + j + 1] - lt[c + j]) * W
    s = math.sin(PI * v)
    if s <= 0.0 or p_uv <= 0.0:
        return 0.0
    return p_uv / (2.0 * PI * PI * s)


@njit(**_J)
def sample(lt, o, u0, u1):
    """A direction ∝ the map (u0 picks the row, u1 the column): (d, solid-angle pdf)."""
    W, H = _dims(lt, o)
    m = o + HEAD
    i = _find(lt, m, H, u0)
    lo = lt[m + i]
    w = lt[m + i + 1] - lo
    fv = (u0 - lo) / w if w > 0 else 0.5
    c = m + (H + 1) + i * (W + 1)
    j = _find(lt, c, W, u1)
    lo = lt[c + j]
    w2 = lt[c + j + 1] - lo
    fu = (u1 - lo) / w2 if w2 > 0 else 0.5
    v = (i + min(max(fv, 0.0), 1.0)) / H
    u = (j + min(max(fu, 0.0), 1.0)) / W
    p_uv = w * H * w2 * W
    s = math.sin(PI * v)
    d = _back(lt, o, to_direction(u, v))
    if s <= 0.0 or p_uv <= 0.0:
        return d, 0.0
    return d, p_uv / (2.0 * PI * PI * s)


@njit(**_J)
def bake_rows(ctr, chunk, nrows, pk, images, W, H, s, camera, R, out):
    """out (H, W, 3) float64: the world program (program 0 of pk = (code, init, table, outs,
    curves)) at s × s points of each pixel, averaged with weight sin θ (the solid angle each
    point stands for) of the map turned by R (3, 3) (the point of map direction e is d = Rᵀ e);
    its radiance is O_EMISSION × O_EMISSION_STRENGTH. The program sees
    the direction d as a background shader does in Cycles (shader_setup_from_background):
    Position, Generated and Object = d, Normal, True Normal and Incoming = −d; Light Path: a
    camera ray (camera) or a reflection ray. images: ImageStore.arrays() (meta, u8, f16, f32)."""
    code, init, table, outs, curves = pk
    meta, u8, f16, f32 = images
    attrs = np.zeros(P.ATTR_N)
    res = np.empty(P.O_N)
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            for j in range(W):
                acc0 = acc1 = acc2 = 0.0
                wsum = 0.0
                for si in range(s):
                    v = (i + (si + 0.5) / s) / H
                    wt = math.sin(PI * v)
                    for sj in range(s):
                        u = (j + (sj + 0.5) / s) / W
                        e = to_direction(u, v)
                        d = (R[0, 0] * e[0] + R[1, 0] * e[1] + R[2, 0] * e[2],
                             R[0, 1] * e[0] + R[1, 1] * e[1] + R[2, 1] * e[2],
                             R[0, 2] * e[0] + R[1, 2] * e[1] + R[2, 2] * e[2])
                        for k in range(3):
                            attrs[P.A_P + k] = d[k]
                            attrs[P.A_GEN + k] = d[k]
                            attrs[P.A_OBJ + k] = d[k]
                            attrs[P.A_N + k] = -d[k]
                            attrs[P.A_NG + k] = -d[k]
                            attrs[P.A_I + k] = -d[k]
                        attrs[P.A_RAY] = 1.0 if camera else 0.0
                        attrs[P.A_RAY + 5] = 0.0 if camera else 1.0
                        run(code, init, table, outs, curves, 0, attrs, meta, u8, f16, f32, res)
                        st = res[P.O_EMISSION_STRENGTH]
                        acc0 += wt * res[P.O_EMISSION] * st
                        acc1 += wt * res[P.O_EMISSION + 1] * st
                        acc2 += wt * res[P.O_EMISSION + 2] * st
                        wsum += wt
                out[i, j, 0] = acc0 / wsum
                out[i, j, 1] = acc1 / wsum
                out[i, j, 2] = acc2 / wsum
        done(ctr, b_ - a_)
