"""Hit attributes of a triangle hit: position, interpolated shading normal, geometric normal
(`hit_attributes`, which every kernel that shades a hit calls) and the kernel that fills
integrators/path.SurfaceHit records with them (`surface_hits`)."""
from __future__ import annotations

import numpy as np
from numba import njit

from .geom import normalize
from .sched import claim, done

_J = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_J)
def _put3(a, i, v):
    a[i, 0] = v[0]
    a[i, 1] = v[1]
    a[i, 2] = v[2]


@njit(**_J)
def hit_attributes(tri_p, tri_n, tri_ng, prim, b1, b2):
    """Position, interpolated shading normal and geometric normal of a hit (path.SurfaceHit).
    b1, b2: float32 barycentrics of corners 1 and 2 (taken as float64)."""
    u = np.float64(b1)
    v = np.float64(b2)
    w = 1.0 - u - v
    p = (w * tri_p[prim, 0, 0] + u * tri_p[prim, 1, 0] + v * tri_p[prim, 2, 0],
         w * tri_p[prim, 0, 1] + u * tri_p[prim, 1, 1] + v * tri_p[prim, 2, 1],
         w * tri_p[prim, 0, 2] + u * tri_p[prim, 1, 2] + v * tri_p[prim, 2, 2])
    n = normalize((w * tri_n[prim, 0, 0] + u * tri_n[prim, 1, 0] + v * tri_n[prim, 2, 0],
                   w * tri_n[prim, 0, 1] + u * tri_n[prim, 1, 1] + v * tri_n[prim, 2, 1],
                   w * tri_n[prim, 0, 2] + u * tri_n[prim, 1, 2] + v * tri_n[prim, 2, 2]))
    return p, n, (tri_ng[prim, 0], tri_ng[prim, 1], tri_ng[prim, 2])


@njit(cache=True, nogil=True, error_model="numpy")
def surface_hits(ctr, chunk, nrows, rows, hits, scene, p_out, n_out, ng_out):
    """path.SurfaceHit: attributes of the hits rows (K,) of a Hits record."""
    prim, b1, b2 = hits.prim, hits.b1, hits.b2
    tri_p, tri_n, tri_ng = scene.tri_p, scene.tri_n, scene.tri_ng
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for j in range(a_, b_):
            r = rows[j]
            p, n, ng = hit_attributes(tri_p, tri_n, tri_ng, prim[r], b1[r], b2[r])
            _put3(p_out, j, p)
            _put3(n_out, j, n)
            _put3(ng_out, j, ng)
        done(ctr, b_ - a_)
