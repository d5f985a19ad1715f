"""ACP's per-path stacks of levels (paper §4, Eq. 5 at every remapping vertex), fused into the
bounce kernel (kernels/path.shade's `stack` mode, integrators/path.radiance_acp).

A path's levels are the eye (level 0) and one per remapping vertex it has reached. A level holds
its partial sum P = Σ_k T_k ⊙ (E_k + D_k) over the vertices from its own up to the next remapping
vertex and its throughput T from its vertex; everything after the next remapping vertex is that
vertex's level. A level is one row of S (rows, 8) float64, 64-byte aligned (driver.StackSink):
P in columns 0-2, T in T0..T0 + 2, its object in OBJ (−1: the eye's) and in LINK the vertex k of
the push that saved the level below it (−1: none), both small integers held exactly as float64,
so that a level is one cache line. Only the innermost level is ever added to, so it lives in row
R (a contiguous block, as PT's radiance L): the bounce kernel reads and writes one line per path,
whatever its depth. A remapping vertex at wavefront vertex k `push`es it to row (k + 1) · stride
+ R (stride = N paths) and opens an empty level in row R: the rows a bounce pushes are one block,
written in path order (the pushes of bounce k all go to block k + 1, as a record's vertex k), and
nothing is written where no remapping vertex is. depth (N,) int64 counts the levels above the
eye's. When the paths end, `unwind` folds the levels back, innermost first: L = P_l + T_l ⊙ L,
converted (Eq. 1, 2, 5) at every level but the eye's (L is then the one-sample estimate at level
l's remapping vertex: PathRecord.sweep's L_k there).
"""
from __future__ import annotations

from numba import njit

from .remap import convert
from .sched import claim, done

_J = dict(cache=True, nogil=True, error_model="numpy")

T0, OBJ, LINK, WIDTH = 3, 6, 7, 8            # S's columns: P 0-2, T 3-5, object, link; row width


@njit(**_J)
def start(S, depth, R):
    """Path R's stack at its camera ray: level 0 (the eye's), sum 0, throughput 1."""
    depth[R] = 0
    for c in range(3):
        S[R, c] = 0.0
        S[R, T0 + c] = 1.0
    S[R, OBJ] = -1.0
    S[R, LINK] = -1.0


@njit(**_J)
def throughput(S, R):
    """The innermost level's throughput T of path R."""
    return (S[R, T0], S[R, T0 + 1], S[R, T0 + 2])


@njit(**_J)
def scale(S, R, w):
    """The innermost level's throughput of path R times w (3,): W_k, or a pass-through's tint."""
    S[R, T0] *= w[0]
    S[R, T0 + 1] *= w[1]
    S[R, T0 + 2] *= w[2]


@njit(**_J)
def push(S, depth, stride, R, ob, k):
    """A remapping vertex of object ob at wavefront vertex k of path R (§4): its innermost level
    moves to row (k + 1) · stride + R and a new level of ob (sum 0, throughput 1) becomes the
    innermost."""
    q = (k + 1) * stride + R
    for c in range(WIDTH):
        S[q, c] = S[R, c]
    for c in range(3):
        S[R, c] = 0.0
        S[R, T0 + c] = 1.0
    S[R, OBJ] = ob
    S[R, LINK] = k
    depth[R] += 1


@njit(cache=True, nogil=True, error_model="numpy")
def apply_visibility(rows, occluded, ray, sh_c, terms):
    """The visible next-event contributions D_k of rays `rows` (already times the innermost
    level's throughput, in shade) into that level's partial sum."""
    act, S = ray.row, terms.E
    for j in range(len(rows)):
        if not occluded[j]:
            i = rows[j]
            R = act[i]
            S[R, 0] += sh_c[i, 0]
            S[R, 1] += sh_c[i, 1]
            S[R, 2] += sh_c[i, 2]


@njit(**_J)
def unwind(ctr, chunk, nrows, terms, ramps, out):
    """ACP's estimate L_0 (N, 3) from the stacks (a state.Terms), innermost level first:
    L = P_l + T_l ⊙ L, converted (Eq. 1, 2, 5) at every level but the eye's. A sched.run kernel."""
    S, stride = terms.E, terms.stride
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for R in range(a_, b_):
            r = g = b = 0.0
            q = R
            while True:
                r = S[q, 0] + S[q, T0] * r
                g = S[q, 1] + S[q, T0 + 1] * g
                b = S[q, 2] + S[q, T0 + 2] * b
                ob = S[q, OBJ]
                if ob >= 0:
                    r, g, b = convert(r, g, b, int(ob), ramps)
                kk = S[q, LINK]
                if kk < 0:
                    break
                q = (int(kk) + 1) * stride + R
            out[R, 0] = r
            out[R, 1] = g
            out[R, 2] = b
        done(ctr, b_ - a_)
