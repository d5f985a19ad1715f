"""ACP's per-path stacks of levels (paper §4, Eq. 5 at every remapping vertex), fused into the
bounce kernel (kernels/path.shade's `stack` mode, integrators/path.radiance_acp).

A path's levels are the eye (level 0) and one per remapping vertex it has reached. A level holds
its partial sum P = Σ_k T_k ⊙ (E_k + D_k) over the vertices from its own up to the next remapping
vertex and its throughput T from its vertex; everything after the next remapping vertex is that
vertex's level. Until a path reaches a remapping vertex its one level is the eye's, whose T is the
path's throughput β and whose P is PT's sum: it lives in terms.E (N, 3), PT's L, and the bounce
kernel treats the path as PT does. The levels of remapping vertices are rows of S = terms.W
(rows, 8) float64, 64-byte aligned (driver.StackSink): P in columns 0-2, T in T0..T0 + 2, the
object in OBJ (−1: the eye's saved T) and in LINK the vertex k of the push that saved the level
below it, small integers held exactly as float64, so that a level is one cache line. Only the
innermost level is ever added to, so it lives in row R (a contiguous block, as PT's L). A
remapping vertex at wavefront vertex k `push`es it to row (k + 1) · stride + R (stride = N paths;
the first push saves only the eye's T = β there, its P staying in E) and opens an empty level in
row R: the rows a bounce pushes are one block, written in path order, and nothing is written
where no remapping vertex is. depth (N,) int64 counts the levels above the eye's. When the paths
end, `unwind` folds the levels of the paths that have any back into E, innermost first:
L = P_l + T_l ⊙ L, converted (Eq. 1, 2, 5) at every level but the eye's (L is then the one-sample
estimate at level l's remapping vertex: PathRecord.sweep's L_k there), and E = P_0 + T_0 ⊙ L.
"""
from __future__ import annotations

from numba import njit

from .remap import convert
from .sched import claim, done

_J = dict(cache=True, nogil=True, error_model="numpy")

T0, OBJ, LINK, WIDTH = 3, 6, 7, 8            # S's columns: P 0-2, T 3-5, object, link; row width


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
def push(S, depth, stride, R, ob, k, beta, i):
    """A remapping vertex of object ob at wavefront vertex k of path R, ray i (§4): its innermost
    level moves to row (k + 1) · stride + R (from the eye's level, only its T: the ray's β) and a
    new level of ob (sum 0, throughput 1) becomes the innermost, row R."""
    q = (k + 1) * stride + R
    if depth[R] == 0:
        for c in range(3):
            S[q, T0 + c] = beta[i, c]
        S[q, OBJ] = -1.0
    else:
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
    """The visible next-event contributions D_k of rays `rows` into the innermost level's partial
    sum: a remapping level's (sh_c already times its throughput, in shade), or the eye's, times β
    (PT's path.apply_visibility)."""
    act, beta, L, S, depth = ray.row, ray.beta, terms.E, terms.W, terms.depth
    for j in range(len(rows)):
        if not occluded[j]:
            i = rows[j]
            R = act[i]
            if depth[R] > 0:
                S[R, 0] += sh_c[i, 0]
                S[R, 1] += sh_c[i, 1]
                S[R, 2] += sh_c[i, 2]
            else:
                L[R, 0] += beta[i, 0] * sh_c[i, 0]
                L[R, 1] += beta[i, 1] * sh_c[i, 1]
                L[R, 2] += beta[i, 2] * sh_c[i, 2]


@njit(**_J)
def unwind(ctr, chunk, nrows, terms, ramps):
    """ACP's estimates L_0 in terms.E (N, 3) from the stacks (a state.Terms): for each path with a
    remapping level, innermost level first, L = P_l + T_l ⊙ L converted (Eq. 1, 2, 5), and at the
    eye's level E = P_0 + T_0 ⊙ L. A sched.run kernel."""
    L, S, depth, stride = terms.E, terms.W, terms.depth, terms.stride
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for R in range(a_, b_):
            if depth[R] == 0:
                continue
            r = g = b = 0.0
            q = R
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
                q = (int(S[q, LINK]) + 1) * stride + R
        done(ctr, b_ - a_)
