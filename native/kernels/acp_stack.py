"""ACP's per-path stacks of levels (paper §4, Eq. 5 at every remapping vertex), fused into the
bounce kernel (kernels/path.shade's `stack` mode, integrators/path.radiance_acp).

A path's levels are the eye (level 0) and one per remapping vertex it has reached. A level holds
its partial sum P = Σ_k T_k ⊙ (E_k + D_k) over the vertices from its own up to the next remapping
vertex and its throughput T from its vertex; everything after the next remapping vertex is that
vertex's level. Until a path reaches a remapping vertex its one level is the eye's, whose T is the
path's throughput β and whose P is PT's sum: it lives in terms.E (N, 3), PT's L, and the bounce
kernel treats the path as PT does.

The levels of remapping vertices are rows of one pool S = terms.W (rows, 8) float64, 64-byte
aligned (driver.StackSink), so that a level is one cache line: P in columns 0-2, T in T0..T0 + 2,
the object in OBJ (−1: a row holding only the eye's saved T) and in LINK the row of the level
below it, small integers held exactly as float64. terms.top (N,) int64 is 1 + the row of path R's
innermost level (0: the eye's level). A remapping vertex `push`es a level: it appends a row (sum
0, throughput 1, its object, the link to the innermost row so far) and makes it the innermost;
the first push of a path appends before it a row with the eye's T (= β there; its P stays in E).
Nothing is copied: the level below stays in the row it was added to. Rows are appended to blocks
of BLOCK rows that each thread claims from the pool's counter terms.free (1,) int64 (its next free
row), so the rows a thread pushes are contiguous in the order it pushed them: written in cache, and
read back by the next bounces and by `unwind` from a dense block (a path's rows land in whichever
block its thread held; their values, and so the image, do not depend on that). A path pushes at
most once per vertex, and k_end vertices hold k_end + 1 rows at most (driver.StackSink.pool_rows
sizes S for that and the blocks' unused tails; `claim_rows` raises before writing past S's end).

When the paths end, `unwind` folds the levels of the paths that have any back into E, innermost
first: L = P_l + T_l ⊙ L, converted (Eq. 1, 2, 5) at every level but the eye's (L is then the
one-sample estimate at level l's remapping vertex: PathRecord.sweep's L_k there), and
E = P_0 + T_0 ⊙ L.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from .remap import convert
from .sched import claim, done

_J = dict(cache=True, nogil=True, error_model="numpy")

T0, OBJ, LINK, WIDTH = 3, 6, 7, 8            # S's columns: P 0-2, T 3-5, object, link; row width
BLOCK = 64                                   # rows a thread claims from the pool at a time (4 KiB)


@njit(**_J)
def throughput(S, q):
    """The throughput T of the level in row q."""
    return (S[q, T0], S[q, T0 + 1], S[q, T0 + 2])


@njit(**_J)
def scale(S, q, w):
    """The throughput of the level in row q times w (3,): W_k, or a pass-through's tint."""
    S[q, T0] *= w[0]
    S[q, T0 + 1] *= w[1]
    S[q, T0 + 2] *= w[2]


@njit(**_J)
def claim_rows(S, free, cur, end, n):
    """n (≤ 2) free rows of S from the calling thread's block [cur, end), or from a new block
    claimed from the pool's counter free; returns (first row, the block's new cur, end)."""
    if cur + n > end:
        cur = claim(free, BLOCK, len(S))
        end = min(cur + BLOCK, len(S))
        if cur < 0 or cur + n > end:
            raise RuntimeError("ACP's level pool is full (driver.StackSink.pool_rows)")
    return cur, cur + n, end


@njit(**_J)
def push(S, top, free, R, ob, beta, i, cur, end):
    """A remapping vertex of object ob on path R, ray i (§4): a new innermost level of ob (sum 0,
    throughput 1, linked to the level below; from the eye's level, a row with its T, the ray's β,
    before it). cur, end: the thread's block (claim_rows). Returns (the new level's row, cur, end)."""
    t = top[R]
    q, cur, end = claim_rows(S, free, cur, end, 2 if t == 0 else 1)
    if t == 0:
        for c in range(3):
            S[q, T0 + c] = beta[i, c]
        S[q, OBJ] = -1.0
        below = q
        q += 1
    else:
        below = t - 1
    for c in range(3):
        S[q, c] = 0.0
        S[q, T0 + c] = 1.0
    S[q, OBJ] = ob
    S[q, LINK] = below
    top[R] = q + 1
    return q, cur, end


@njit(cache=True, nogil=True, error_model="numpy")
def apply_visibility(rows, occluded, ray, sh_c, terms):
    """The visible next-event contributions D_k of rays `rows` into the innermost level's partial
    sum: a remapping level's (sh_c already times its throughput, in shade), or the eye's, times β
    (PT's path.apply_visibility)."""
    act, beta, L, S, top = ray.row, ray.beta, terms.E, terms.W, terms.top
    for j in range(len(rows)):
        if not occluded[j]:
            i = rows[j]
            R = act[i]
            q = top[R] - 1
            if q >= 0:
                S[q, 0] += sh_c[i, 0]
                S[q, 1] += sh_c[i, 1]
                S[q, 2] += sh_c[i, 2]
            else:
                L[R, 0] += beta[i, 0] * sh_c[i, 0]
                L[R, 1] += beta[i, 1] * sh_c[i, 1]
                L[R, 2] += beta[i, 2] * sh_c[i, 2]


@njit(**_J)
def unwind(ctr, chunk, nrows, terms, ramps):
    """ACP's estimates L_0 in terms.E (N, 3) from the stacks (a state.Terms): for each path with a
    remapping level, innermost level first, L = P_l + T_l ⊙ L converted (Eq. 1, 2, 5), and at the
    eye's level E = P_0 + T_0 ⊙ L. A sched.run kernel."""
    L, S, top = terms.E, terms.W, terms.top
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for R in range(a_, b_):
            if top[R] == 0:
                continue
            r = g = b = 0.0
            q = top[R] - 1
            while True:
                if S[q, OBJ] < 0:
                    L[R, 0] = L[R, 0] + S[q, T0] * r
                    L[R, 1] = L[R, 1] + S[q, T0 + 1] * g
                    L[R, 2] = L[R, 2] + S[q, T0 + 2] * b
                    break
                r = S[q, 0] + S[q, T0] * r
                g = S[q, 1] + S[q, T0 + 1] * g
                b = S[q, 2] + S[q, T0 + 2] * b
                r, g, b = convert(r, g, b, int(S[q, OBJ]), ramps)
                q = int(S[q, LINK])
        done(ctr, b_ - a_)


def levels(S, top):
    """(N,) int64: the remapping levels of each path (the pushes it made), by its links."""
    out = np.zeros(len(top), np.int64)
    for R in np.flatnonzero(top):
        q = int(top[R]) - 1
        while S[q, OBJ] >= 0:
            out[R] += 1
            q = int(S[q, LINK])
    return out
