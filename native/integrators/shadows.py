"""Shadow rays of a bounce: occlusion, and Cycles' transparent shadows where a surface can let
light through (kernels/shadow.py: the crossing of one layer of hits; here the embree queries
between them).

    occluded = visibility(ctx, scene, rays, out, rows)

rows (K,): the rays of `rays` whose shadow ray is on (out.sh_on). Returns (K,) bool; the
unoccluded contribution out.sh_c of each shadow ray that crossed transparent surfaces is scaled
by its transmittance in place, so the sinks add contribution × visibility as for opaque scenes.
"""
from __future__ import annotations

import numpy as np

from ..kernels import shadow as shadow_kernels
from ..kernels import state
from ..kernels.sched import run as _run


def visibility(ctx, scene, rays, out, rows) -> np.ndarray:
    tracer = ctx.tracer
    occluded = np.ascontiguousarray(tracer.occluded(out.sh_o[rows], out.sh_d[rows], out.sh_t[rows]), np.bool_)
    if not getattr(ctx, "transparent", False) or not occluded.any():
        return occluded
    # The blocked ones again, hit by hit, while they cross surfaces that let light through.
    sel = rows[occluded]
    K = len(sel)
    o = np.ascontiguousarray(out.sh_o[sel], np.float32)                  # (K, 3) float32
    d = np.ascontiguousarray(out.sh_d[sel], np.float32)                  # (K, 3) float32
    tmax = np.ascontiguousarray(out.sh_t[sel], np.float32)               # (K,) float32
    trans = np.ones(K)                                                   # (K,) float64
    crossed = np.zeros(K, np.int64)
    # Cycles: at most transparent_max − (transparent bounces of the path) − 1 crossings.
    max_hits = np.maximum(int(scene.limits[5]) - rays.cnt[sel, 3].astype(np.int64) - 1, 0)
    status = np.zeros(K, np.int8)
    flying = np.arange(K)
    while len(flying):
        t = tracer.intersect(o[flying], d[flying], tmax[flying])
        h = state.Hits(np.ascontiguousarray(t.hit, np.bool_), np.ascontiguousarray(t.t, np.float32),
                       np.ascontiguousarray(t.prim, np.int64), np.ascontiguousarray(t.b1, np.float32),
                       np.ascontiguousarray(t.b2, np.float32))
        sub = [np.ascontiguousarray(a[flying]) for a in (o, tmax, trans, crossed, max_hits, status)]
        _run(shadow_kernels.cross, len(flying), h, scene, ctx.pass_through,
             (sub[0], np.ascontiguousarray(d[flying]), sub[1]), sub[2], sub[3], sub[4], sub[5])
        o[flying], tmax[flying], trans[flying], crossed[flying], status[flying] = sub[0], sub[1], sub[2], sub[3], \
            sub[5]
        flying = flying[sub[5] == shadow_kernels.FLYING]
    clear = status == shadow_kernels.CLEAR
    out.sh_c[sel[clear]] *= trans[clear, None]
    occluded[np.flatnonzero(occluded)[clear]] = False
    return occluded
