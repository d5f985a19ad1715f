"""Transparent shadows (Cycles' __TRANSPARENT_SHADOWS__, integrator/intersect_shadow.h and
shade_shadow.h): a shadow ray blocked by a surface that can let light through (Alpha below 1, a
Transparent BSDF) continues past it, its contribution times 1 − Alpha of every such surface it
crosses (evaluated per hit by the material's program, shading/transmittance.py; a
Transparent BSDF's colour per channel).

One `cross` call handles the closest hits of the shadow rays still in flight: an opaque surface
or more transparent crossings than Cycles allows (max(L − transparent bounces of the path, 0),
L the Transparent bounces setting: integrators/shadows.transmit) blocks the ray; a
miss lets it through; otherwise the ray's transmittance is scaled and it restarts just past the
hit with the rest of its length. The caller (integrators/shadows.py) traces and repeats.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..shading.transmittance import shadow_transmittance
from .geom import offset_origin
from .path import hit_attributes
from .sched import claim, done

# state of a shadow ray in flight (int8)
FLYING, CLEAR, BLOCKED = 0, 1, 2


@njit(cache=True, nogil=True, error_model="numpy")
def cross(ctr, chunk, nrows, hits, scene, passable, ray, walk):
    """Rows of status FLYING: their closest hits (state.Hits over the same rows) against
    ray = (o, d (K, 3) float32, tmax (K,) float32); passable (M',) bool per material-table row;
    walk = (trans (K, 3) float64 transmittance so far, crossed (K,) int64 transparent surfaces
    crossed, max_hits (K,) int64, status (K,) int8). Updates o, tmax, trans, crossed and status
    in place."""
    o, d, tmax = ray
    trans, crossed, max_hits, status = walk
    tri_p, tri_n, tri_ng, tri_mat, shaders = scene.tri_p, scene.tri_n, scene.tri_ng, scene.tri_mat, scene.shaders
    hit, t_hit, prim, b1, b2 = hits.hit, hits.t, hits.prim, hits.b1, hits.b2
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for j in range(a_, b_):
            if status[j] != FLYING:
                continue
            if not hit[j]:
                status[j] = CLEAR
                continue
            pr = prim[j]
            m = tri_mat[pr]
            crossed[j] += 1
            if not passable[m] or crossed[j] > max_hits[j]:
                status[j] = BLOCKED
                continue
            p, n, ng = hit_attributes(tri_p, tri_n, tri_ng, pr, b1[j], b2[j])
            dj = (np.float64(d[j, 0]), np.float64(d[j, 1]), np.float64(d[j, 2]))
            tr = shadow_transmittance(shaders, m, pr, b1[j], b2[j], p, n, ng, (-dj[0], -dj[1], -dj[2]))
            for c in range(3):
                trans[j, c] *= tr[c]
            if not (trans[j, 0] > 0.0 or trans[j, 1] > 0.0 or trans[j, 2] > 0.0):
                status[j] = BLOCKED
                continue
            q = offset_origin(p, ng, dj)
            # the rest of the ray: its end point stays where it was
            rest = tmax[j] - np.float64(t_hit[j])
            if not rest > 0.0:
                status[j] = CLEAR
                continue
            o[j, 0] = q[0]
            o[j, 1] = q[1]
            o[j, 2] = q[2]
            tmax[j] = rest
        done(ctr, b_ - a_)
