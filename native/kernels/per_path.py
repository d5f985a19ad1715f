"""Per-path accumulation for the comparison methods' sinks (integrators/driver.py's PathSink).

A bounce's terms β_k ⊙ (E_k + D_k) of each path go into a per-bounce buffer C (the shade kernel in
accumulate mode, kernels/path.py), and `fold` moves them on: into the radiance L, times a per-path
scale S (method A3's t(u) / ρ of the remapping vertices so far, `a3_scales`), and into the part L_o of each
tracked object o once the path has reached o (methods B and IMAGE: the first vertex on o and
everything after it, as PathRecord's backward sweep assigns it). `fold_forward` is the same step
for a caller's own path loop (driver.ForwardSink: FTV's eye paths and sub-paths), whose E_k, D_k
are kept apart and summed only for the rays the kernel traced on.
"""
from __future__ import annotations

from numba import njit

from .remap import ramp_at
from .sched import claim, done
from .state import TRACED


@njit(cache=True, nogil=True, error_model="numpy")
def a3_scales(act, obj, n, wi, ramps, rho, s, on):
    """Method A3's factor at the vertices of one bounce (rays of paths act (A,) int64): on[i] (A,)
    bool where the vertex is on a remapping object o = obj[R], and there s[i] (A, 3) = t(u) / ρ_o
    per channel (0 where ρ_o ≤ 1e-6), u = max(n[R] · wi[R], 0) with the shading normal and the
    sampled direction (N, 3) of the path's vertex, t the object's ramp (kernels/remap.ramp_at),
    ρ (O, 3) the object's diffuse colour. The dot product adds as numpy's einsum does ((x0 + x2) + x1)."""
    enabled = ramps.enabled
    for i in range(len(act)):
        R = act[i]
        o = obj[R]
        on[i] = o >= 0 and enabled[o]
        if not on[i]:
            continue
        d = (n[R, 0] * wi[R, 0] + n[R, 2] * wi[R, 2]) + n[R, 1] * wi[R, 1]
        t = ramp_at(max(d, 0.0), o, ramps)
        for c in range(3):
            s[i, c] = t[c] / rho[o, c] if rho[o, c] > 1e-6 else 0.0


@njit(cache=True, nogil=True, error_model="numpy")
def scale_rows(rows, on, s, sh_c):
    """sh_c[i] *= s[i] for the rays i = rows (K,) with on[i] (A3's factor on D_k before visibility)."""
    for j in range(len(rows)):
        i = rows[j]
        if on[i]:
            for c in range(3):
                sh_c[i, c] *= s[i, c]


@njit(cache=True, nogil=True, error_model="numpy")
def fold(act, k, C, L, obj, S, s, on, ids, reached, depth, Lo):
    """For the rays of bounce k, whose paths are act (A,) int64: c = C[R] (⊙ S[R] if S is not
    empty, then S[R] ⊙= s[i] where on[i]: a3_scales' factor of this vertex for everything after it),
    L[R] += c; per tracked object j (ids (J,) int64): if obj[R] == ids[j] the path reaches it here
    (reached (J, N) bool, depth (J, N) float64 = k, first time only), and a path that has reached
    it adds c to Lo (J, N, 3). C[R] is cleared and obj[R] set to −1 for the next bounce.
    C, L, S (N, 3) float64; s (A, 3) float64, on (A,) bool; obj (N,) int64."""
    J = len(ids)
    use_scale = len(S) > 0
    for i in range(len(act)):
        R = act[i]
        c0, c1, c2 = C[R, 0], C[R, 1], C[R, 2]
        if use_scale:
            c0 *= S[R, 0]
            c1 *= S[R, 1]
            c2 *= S[R, 2]
            if on[i]:
                S[R, 0] *= s[i, 0]
                S[R, 1] *= s[i, 1]
                S[R, 2] *= s[i, 2]
        L[R, 0] += c0
        L[R, 1] += c1
        L[R, 2] += c2
        ob = obj[R]
        for j in range(J):
            if not reached[j, R] and ob == ids[j]:
                reached[j, R] = True
                depth[j, R] = k
            if reached[j, R]:
                Lo[j, R, 0] += c0
                Lo[j, R, 1] += c1
                Lo[j, R, 2] += c2
        C[R, 0] = 0.0
        C[R, 1] = 0.0
        C[R, 2] = 0.0
        obj[R] = -1


@njit(cache=True, nogil=True, error_model="numpy")
def fold_forward(ctr, chunk, nrows, act, event, beta, E, D, L):
    """For the rays i < nrows of one bounce, whose paths are act (A,) int64: L[R] += β_i ⊙ (E[R] +
    D[R]) where event[i] == TRACED (rays that ended at an event add nothing), then E[R] = D[R] = 0
    for the next bounce (the shade kernel and the shadow rays write only rows of the wavefront).
    beta (A, 3), E, D, L (N, 3) float64; event (A,) int8. A sched.run kernel: a path is one ray."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            R = act[i]
            if event[i] == TRACED:
                for c in range(3):
                    L[R, c] += beta[i, c] * (E[R, c] + D[R, c])
            for c in range(3):
                E[R, c] = 0.0
                D[R, c] = 0.0
        done(ctr, b_ - a_)
