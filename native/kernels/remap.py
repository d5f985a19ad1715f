"""The conversion of paper §4 (Eq. 1, 2, 5) in numba, and the two backward sums that apply it.

    convert(r, g, b, o, ramps)   one one-sample estimate at a vertex on remapping object o -> w · t(u)
    sweep                        PathRecord.sweep: L_k = E_k + D_k + W_k L_{k+1}, converted at remapping vertices
    unwind                       ACP's per-path stacks of shade's `stack` mode folded back to L_0

ramps: a state.Ramps record (remap.RemapTable.record).
"""
from __future__ import annotations

import math

from numba import njit

from .geom import luminance
from .sched import claim, done


@njit(cache=True, nogil=True, error_model="numpy", inline="always")
def convert(r, g, b, o, ramps):
    """w · t(u) of the estimate (r, g, b) on object o (Eq. 1, 2, 5, as remap.RemapTable.convert):
    non-finite -> 0, y = max(Y, 0), w = max(y, w_min), u = clamp((y - y_min) / (y_max - y_min),
    0, 1), a step at y_min when y_min == y_max; t from the object's table, LINEAR or CONSTANT as
    remap.ramp_lookup."""
    y_min, y_max, w_min, table = ramps.y_min, ramps.y_max, ramps.w_min, ramps.table
    if not (math.isfinite(r) and math.isfinite(g) and math.isfinite(b)):
        r = g = b = 0.0
    y = max(luminance((r, g, b)), 0.0)
    w = max(y, w_min[o])                                                # Eq. 1
    span = y_max[o] - y_min[o]
    if span > 0:
        u = min(max((y - y_min[o]) / span, 0.0), 1.0)                   # Eq. 2
    else:
        u = 1.0 if y >= y_min[o] else 0.0
    n = ramps.length[o]
    base = ramps.offset[o]
    x = u * (n - 1)
    if ramps.constant[o]:
        j = min(int(math.floor(x + 1e-9)), n - 1)
        return (w * table[base + j, 0], w * table[base + j, 1], w * table[base + j, 2])     # Eq. 5
    if n == 1:
        return (w * table[base, 0], w * table[base, 1], w * table[base, 2])
    j = min(int(math.floor(x)), n - 2)
    f = x - j
    return (w * (table[base + j, 0] * (1.0 - f) + table[base + j + 1, 0] * f),
            w * (table[base + j, 1] * (1.0 - f) + table[base + j + 1, 1] * f),
            w * (table[base + j, 2] * (1.0 - f) + table[base + j + 1, 2] * f))


@njit(cache=True, nogil=True, error_model="numpy")
def unwind(ctr, chunk, nrows, terms, ramps, out):
    """ACP's estimate L_0 (N, 3) from the stacks of shade's `stack` mode (a state.Terms),
    innermost level first: L = P_l + T_l ⊙ L, converted (Eq. 1, 2, 5) at every level but the
    eye's (the one-sample estimate at level l's remapping vertex is everything after it:
    PathRecord.sweep's L_k)."""
    P, T, objs, depth, stride = terms.E, terms.W, terms.obj, terms.depth, terms.stride
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for R in range(a_, b_):
            r = g = b = 0.0
            for lv in range(depth[R], -1, -1):
                q = lv * stride + R
                r = P[q, 0] + T[q, 0] * r
                g = P[q, 1] + T[q, 1] * g
                b = P[q, 2] + T[q, 2] * b
                if lv > 0:
                    r, g, b = convert(r, g, b, objs[q], ramps)
            out[R, 0] = r
            out[R, 1] = g
            out[R, 2] = b
        done(ctr, b_ - a_)


@njit(cache=True, nogil=True, error_model="numpy")
def sweep(ctr, chunk, nrows, buf, K, do_convert, objs, ramps, out):
    """PathRecord.sweep: L_k = E_k + D_k + W_k L_{k+1} for vertices k < K of buf (K', 3, N, 3) =
    (E, D, W) per vertex, the same operation order as the numpy form; L_0 into out (N, 3). A
    sched.run kernel over rows (vertex-major inside each chunk).
    do_convert: `convert` after each sum at a vertex on an enabled remapping object; objs (K', N)
    int64 is the object of vertex k (-1: none); unread without do_convert."""
    enabled = ramps.enabled
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            for c in range(3):
                out[i, c] = 0.0
        for k in range(K - 1, -1, -1):
            for i in range(a_, b_):
                for c in range(3):
                    out[i, c] = buf[k, 0, i, c] + buf[k, 1, i, c] + buf[k, 2, i, c] * out[i, c]
                if not do_convert:
                    continue
                o = objs[k, i]
                if o < 0 or not enabled[o]:
                    continue
                # Eq. 1, 2, 5 on this vertex's one-sample estimate.
                r, g, b = convert(out[i, 0], out[i, 1], out[i, 2], o, ramps)
                out[i, 0] = r
                out[i, 1] = g
                out[i, 2] = b
        done(ctr, b_ - a_)
