"""The conversion of paper §4 (Eq. 1, 2, 5) in numba: its one implementation, and the sums that apply it.

    u_of_y(y, o, ramps)          Eq. 2: u = clamp((y − y_min) / (y_max − y_min), 0, 1), a step at y_min when equal
    ramp_at(u, o, ramps)         t(u): the object's table, LINEAR or CONSTANT
    convert_y(y, o, ramps)       w · t(u(y)) with w = max(y, w_min) (Eq. 1, 5)
    convert(r, g, b, o, ramps)   the same for one one-sample estimate: non-finite -> 0, y = max(Y, 0)
    sweep                        the backward sum of ACP over a PathRecord (PathRecord.sweep; the
                                 per-path stacks' unwind is kernels/acp_stack.py's)
    retexture                    FTV's accumulation Σ atten · w · t(u(y)) per pixel (ftv/state.py)
    sum_blocks, compose          its block sums and the image: non-target + Σ objects, per eye path
    convert_rows, texture_rows, u_rows   the row-wise forms behind remap.RemapTable

Edge behaviour (README): y is the CIE Y luminance of linear Rec.709; negative y counts as 0;
w_min = 0 and y = 0 give black. ramps: a state.Ramps record (remap.RemapTable.record).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .geom import luminance
from .sched import claim, done

_I = dict(cache=True, nogil=True, error_model="numpy", inline="always")
_K = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_I)
def u_of_y(y, o, ramps):
    """Eq. 2 for luminance y on object o."""
    lo = ramps.y_min[o]
    span = ramps.y_max[o] - lo
    if span > 0:
        return min(max((y - lo) / span, 0.0), 1.0)
    return 1.0 if y >= lo else 0.0


@njit(**_I)
def ramp_at(u, o, ramps):
    """t(u) of object o's table (entry k at u = k / (K − 1)): LINEAR interpolates, CONSTANT takes
    the entry at or below u (so a constant ColorRamp gives exactly its colours)."""
    table = ramps.table
    n = ramps.length[o]
    base = ramps.offset[o]
    x = min(max(u, 0.0), 1.0) * (n - 1)
    if ramps.constant[o]:
        j = base + min(int(math.floor(x + 1e-9)), n - 1)
        return (table[j, 0], table[j, 1], table[j, 2])
    if n == 1:
        return (table[base, 0], table[base, 1], table[base, 2])
    j = min(int(math.floor(x)), n - 2)
    f = x - j
    j += base
    return (table[j, 0] * (1.0 - f) + table[j + 1, 0] * f,
            table[j, 1] * (1.0 - f) + table[j + 1, 1] * f,
            table[j, 2] * (1.0 - f) + table[j + 1, 2] * f)


@njit(**_I)
def convert_y(y, o, ramps):
    """w · t(u(y)) (Eq. 1, 2, 5) for luminance y ≥ 0 on object o."""
    w = max(y, ramps.w_min[o])                                          # Eq. 1
    t = ramp_at(u_of_y(y, o, ramps), o, ramps)                          # Eq. 2
    return (w * t[0], w * t[1], w * t[2])                               # Eq. 5


@njit(**_I)
def convert(r, g, b, o, ramps):
    """w · t(u) of the one-sample estimate (r, g, b) on object o (non-finite -> 0, y = max(Y, 0))."""
    if not (math.isfinite(r) and math.isfinite(g) and math.isfinite(b)):
        r = g = b = 0.0
    return convert_y(max(luminance((r, g, b)), 0.0), o, ramps)


@njit(**_K)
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


# Vertices converted per step of retexture before their products are summed: the step's
# products (RETEXTURE_STEP, 3) float64 stay in the L1 cache, and the conversion loop, free of the
# scattered stores, runs without waiting on them.
RETEXTURE_STEP = 1024


@njit(**_K)
def retexture(ctr, chunk, nblocks, pixel, y, atten, o, ramps, out):
    """out[b, pixel] += atten · w · t(u(y)) over the vertices of object o (V,), in nblocks
    contiguous blocks of vertices: block b sums its vertices in order into its own out[b]
    ((nblocks, n, 3) float64), so the sum does not depend on which thread ran which block.
    pixel (V,) int32, y (V,) float64 luminance, atten (V, 3) float32."""
    V = len(pixel)
    prod = np.empty((RETEXTURE_STEP, 3))                                # (S, 3) float64
    while True:
        a_ = claim(ctr, chunk, nblocks)
        if a_ < 0:
            break
        b_ = min(nblocks, a_ + chunk)
        for tb in range(a_, b_):
            end = V * (tb + 1) // nblocks
            for s0 in range(V * tb // nblocks, end, RETEXTURE_STEP):
                s1 = min(s0 + RETEXTURE_STEP, end)
                for i in range(s0, s1):
                    c = convert_y(y[i], o, ramps)
                    k = i - s0
                    prod[k, 0] = atten[i, 0] * c[0]                          # Eq. 5
                    prod[k, 1] = atten[i, 1] * c[1]
                    prod[k, 2] = atten[i, 2] * c[2]
                for i in range(s0, s1):                                     # in vertex order
                    p = pixel[i]
                    k = i - s0
                    out[tb, p, 0] += prod[k, 0]
                    out[tb, p, 1] += prod[k, 1]
                    out[tb, p, 2] += prod[k, 2]
        done(ctr, b_ - a_)


@njit(**_K)
def sum_blocks(ctr, chunk, n, blocks, cnt, total, mean):
    """Per pixel p < n: total[p] = Σ_b blocks[b, p] in block order (the order numpy's
    blocks.sum(axis=0) adds in) and mean[p] = float32(total[p] / cnt[p]).
    blocks (B, n, 3) float64, cnt (n,) float64 ≥ 1, total (n, 3) float64, mean (n, 3) float32."""
    B = blocks.shape[0]
    while True:
        a_ = claim(ctr, chunk, n)
        if a_ < 0:
            break
        b_ = min(n, a_ + chunk)
        for p in range(a_, b_):
            for c in range(3):
                s = blocks[0, p, c]
                for b in range(1, B):
                    s += blocks[b, p, c]
                total[p, c] = s
                mean[p, c] = s / cnt[p]
        done(ctr, b_ - a_)


@njit(**_K)
def compose(ctr, chunk, n, nontarget, parts, cnt, rgba, bad):
    """FTV's image: rgba[p] = (nontarget[p] + Σ_k parts[k, p]) / cnt[p], summed in k order, with
    alpha 1; a non-finite channel becomes 0 and its pixel is flagged in bad[p].
    nontarget (n, 3) float64, parts (K, n, 3) float64, cnt (n,) float64 ≥ 1, rgba (n, 4)
    float32, bad (n,) bool."""
    K = parts.shape[0]
    while True:
        a_ = claim(ctr, chunk, n)
        if a_ < 0:
            break
        b_ = min(n, a_ + chunk)
        for p in range(a_, b_):
            flag = False
            for c in range(3):
                s = nontarget[p, c]
                for k in range(K):
                    s += parts[k, p, c]
                v = s / cnt[p]
                if not math.isfinite(v):
                    v = 0.0
                    flag = True
                rgba[p, c] = v
            rgba[p, 3] = 1.0
            bad[p] = flag
        done(ctr, b_ - a_)


@njit(**_K)
def convert_rows(ctr, chunk, nrows, L, obj, ramps, out):
    """out[i] = convert(L[i]) on object obj[i] (remap.RemapTable.convert)."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            c = convert(L[i, 0], L[i, 1], L[i, 2], obj[i], ramps)
            out[i, 0] = c[0]
            out[i, 1] = c[1]
            out[i, 2] = c[2]
        done(ctr, b_ - a_)


@njit(**_K)
def texture_rows(ctr, chunk, nrows, u, obj, ramps, out):
    """out[i] = t(u[i]) of object obj[i] (remap.RemapTable.texture)."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            t = ramp_at(u[i], obj[i], ramps)
            out[i, 0] = t[0]
            out[i, 1] = t[1]
            out[i, 2] = t[2]
        done(ctr, b_ - a_)


@njit(**_K)
def u_rows(ctr, chunk, nrows, y, obj, ramps, out):
    """out[i] = u(y[i]) on object obj[i] (remap.RemapTable.u_of_y)."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            out[i] = u_of_y(y[i], obj[i], ramps)
        done(ctr, b_ - a_)
