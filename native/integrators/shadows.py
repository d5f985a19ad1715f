"""Shadow rays: occlusion, and Cycles' transparent shadows where a surface can let light through
(kernels/shadow.py: the crossing of one layer of hits; here the embree queries between them).

    occluded = visibility(ctx, scene, rays, out, rows)          # a bounce's shadow rays (PT, ACP)
    occluded, through = transmit(ctx, scene, o, d, tmax, n_tr)   # any shadow rays (FTV's too)

visibility: rows (K,) the rays of `rays` whose shadow ray is on (out.sh_on). Returns (K,) bool;
the unoccluded contribution out.sh_c of each shadow ray that crossed transparent surfaces is
scaled by its transmittance in place, so the sinks add contribution × visibility as for opaque
scenes.
"""
from __future__ import annotations

import numpy as np

from ..kernels import shadow as shadow_kernels
from ..kernels import state
from ..kernels.sched import run as _run


def visibility(ctx, scene, rays, out, rows) -> np.ndarray:
    occluded = np.ascontiguousarray(ctx.tracer.occluded_rows(rows, out.sh_o, out.sh_d, out.sh_t), np.bool_)
    if not getattr(ctx, "transparent", False) or not occluded.any():
        return occluded
    # The blocked ones again through `transmit`, which crosses what lets light through.
    sel = np.flatnonzero(occluded)
    r = rows[sel]
    occluded[sel], (clear, trans) = transmit(ctx, scene, out.sh_o[r], out.sh_d[r], out.sh_t[r],
                                             lambda k: rays.cnt[r[k], 3], occluded=np.ones(len(r), np.bool_))
    out.sh_c[r[clear]] *= trans
    return occluded


def transmit(ctx, scene, o, d, tmax, n_tr, occluded=None):
    """Shadow rays o, d (K, 3), tmax (K,) from path vertices that passed n_tr(k) transparent
    surfaces (n_tr: rows k (J,) -> (J,) int). Cycles allows max(T − n_tr − 1, 0) crossings
    (intersect_shadow.h, integrate_shadow_max_transparent_hits) with its kernel's limit T = the
    Transparent bounces setting L + 1 (scene/integrator.cpp): max(L − n_tr, 0). Returns occluded (K,) bool and (sel (J,) int64, trans (J, 3)
    float64): the rays that reach their light through transparent surfaces and their
    transmittance (the others' is 1). occluded (K,) bool: the rays' occlusion when known (default:
    traced here)."""
    tracer = ctx.tracer
    if occluded is None:
        occluded = np.ascontiguousarray(tracer.occluded(o, d, tmax), np.bool_)
    none = (np.zeros(0, np.int64), np.ones((0, 3)))
    if not getattr(ctx, "transparent", False) or not occluded.any():
        return occluded, none
    # The blocked ones again, hit by hit, while they cross surfaces that let light through.
    sel = np.flatnonzero(occluded)
    K = len(sel)
    o = np.ascontiguousarray(o[sel], np.float32)                         # (K, 3) float32
    d = np.ascontiguousarray(d[sel], np.float32)                         # (K, 3) float32
    tmax = np.ascontiguousarray(tmax[sel], np.float32)                   # (K,) float32
    trans = np.ones((K, 3))                                              # (K, 3) float64
    crossed = np.zeros(K, np.int64)
    max_hits = np.maximum(int(scene.limits[5]) - np.asarray(n_tr(sel)).astype(np.int64), 0)
    status = np.zeros(K, np.int8)
    flying = np.arange(K)
    while len(flying):
        t = tracer.intersect(o[flying], d[flying], tmax[flying])
        h = state.Hits(np.ascontiguousarray(t.hit, np.bool_), np.ascontiguousarray(t.t, np.float32),
                       np.ascontiguousarray(t.prim, np.int64), np.ascontiguousarray(t.b1, np.float32),
                       np.ascontiguousarray(t.b2, np.float32))
        sub = [np.ascontiguousarray(a[flying]) for a in (o, tmax, trans, crossed, max_hits, status)]
        _run(shadow_kernels.cross, len(flying), h, scene, ctx.pass_through,
             (sub[0], np.ascontiguousarray(d[flying]), sub[1]), (sub[2], sub[3], sub[4], sub[5]))
        o[flying], tmax[flying], trans[flying], crossed[flying], status[flying] = sub[0], sub[1], sub[2], sub[3], \
            sub[5]
        flying = flying[sub[5] == shadow_kernels.FLYING]
    clear = status == shadow_kernels.CLEAR
    occluded[sel[clear]] = False
    return occluded, (sel[clear], trans[clear])
