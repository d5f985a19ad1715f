"""ACP's per-path stacks of levels (paper §4, Eq. 5 at every remapping vertex), fused into the
bounce kernel (kernels/path.shade's `stack` mode, integrators/path.radiance_acp).

A path's levels are the eye (level 0) and one per remapping vertex it has reached. A level holds
its partial sum P = Σ_k T_k ⊙ (E_k + D_k) over the vertices from its own up to the next remapping
vertex and its throughput T from its vertex; everything after the next remapping vertex is that
vertex's level. Only the innermost level is ever added to, so it lives in row R of P, T (rows, 3)
float64 (a contiguous block, as PT's radiance L): the bounce kernel reads and writes one row per
path, whatever its depth. A remapping vertex at wavefront vertex k `push`es it to row
(k + 1) · stride + R (stride = N paths) and opens an empty level in row R: the rows a bounce
pushes are one block, written in path order (the pushes of bounce k all go to block k + 1, as a
record's vertex k), and nothing is written where no remapping vertex is. obj (2 · rows,) int64:
obj[q] is the object of the level in row q (−1: the eye's) and obj[rows + q] the vertex k of the
push that saved the level below it (−1: none); depth (N,) int64 counts the levels above the
eye's. When the paths end, `unwind` folds the levels back, innermost first: L = P_l + T_l ⊙ L,
converted (Eq. 1, 2, 5) at every level but the eye's (L is then the one-sample estimate at level
l's remapping vertex: PathRecord.sweep's L_k there).
"""
from __future__ import annotations

from numba import njit

from .remap import convert
from .sched import claim, done

_J = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_J)
def start(P, T, obj, depth, R):
    """Path R's stack at its camera ray: level 0 (the eye's), sum 0, throughput 1."""
    depth[R] = 0
    for c in range(3):
        P[R, c] = 0.0
        T[R, c] = 1.0
    obj[R] = -1
    obj[len(P) + R] = -1


@njit(**_J)
def push(P, T, obj, depth, stride, R, ob, k):
    """A remapping vertex of object ob at wavefront vertex k of path R (§4): its innermost level
    moves to row (k + 1) · stride + R and a new level of ob (sum 0, throughput 1) becomes the
    innermost."""
    q = (k + 1) * stride + R
    n = len(P)
    for c in range(3):
        P[q, c] = P[R, c]
        T[q, c] = T[R, c]
        P[R, c] = 0.0
        T[R, c] = 1.0
    obj[q] = obj[R]
    obj[n + q] = obj[n + R]
    obj[R] = ob
    obj[n + R] = k
    depth[R] += 1


@njit(cache=True, nogil=True, error_model="numpy")
def apply_visibility(rows, occluded, ray, sh_c, terms):
    """The visible next-event contributions D_k of rays `rows` (already times the innermost
    level's throughput, in shade) into that level's partial sum."""
    act, P = ray.row, terms.E
    for j in range(len(rows)):
        if not occluded[j]:
            i = rows[j]
            R = act[i]
            P[R, 0] += sh_c[i, 0]
            P[R, 1] += sh_c[i, 1]
            P[R, 2] += sh_c[i, 2]


@njit(**_J)
def unwind(ctr, chunk, nrows, terms, ramps, out):
    """ACP's estimate L_0 (N, 3) from the stacks (a state.Terms), innermost level first:
    L = P_l + T_l ⊙ L, converted (Eq. 1, 2, 5) at every level but the eye's. A sched.run kernel."""
    P, T, objs, stride = terms.E, terms.W, terms.obj, terms.stride
    n = len(P)
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for R in range(a_, b_):
            r = g = b = 0.0
            q = R
            while True:
                r = P[q, 0] + T[q, 0] * r
                g = P[q, 1] + T[q, 1] * g
                b = P[q, 2] + T[q, 2] * b
                if objs[q] >= 0:
                    r, g, b = convert(r, g, b, objs[q], ramps)
                kk = objs[n + q]
                if kk < 0:
                    break
                q = (kk + 1) * stride + R
            out[R, 0] = r
            out[R, 1] = g
            out[R, 2] = b
        done(ctr, b_ - a_)
