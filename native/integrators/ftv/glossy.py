"""FTV phase 2b (paper §5.6): the radiance of path-tracing vertices (3c) by sub-paths.

Each round j takes one sub-path from every vertex: next-event estimation through the vertex's
specular lobes and a specular sample (the eye path's own sample for j = 0), kernels/ftv.py's
vertex_scatter; then driver.drive from the continuation, which stops a sub-path whose first hit is
a remapping object (that direction belongs to case 3a, not to this vertex).
"""
from __future__ import annotations

import numpy as np

from ...kernels import ftv as ftv_kernels
from ...kernels import state
from ...kernels.sched import run as _run
from .. import driver, shadows
from . import vertices


def trace_stopping_at_remap(ctx, rays, k0, should_stop=None):
    """driver.drive from rays leaving vertex k0 − 1: radiance (N, 3) they bring back, and (N,) bool
    whether the first hit was not a remapping object (those rays return 0). should_stop: as
    subpath_round's."""
    N = len(rays.row)
    first_nt = np.ones(N, bool)
    sink = driver.ForwardSink(N)

    def on_bounce(k, rays, hits, out):
        if should_stop is not None and should_stop():
            raise vertices.Dropped
        if k == k0:
            first_nt[rays.row[out.event == state.REMAPPING]] = False

    def on_next(k, rays):
        rays.flags[:] = 0

    driver.drive(ctx, rays, sink, k0=k0, on_bounce=on_bounce, on_next=on_next)
    return sink.L, first_nt


def kernel_rows(verts, M, index_base):
    """The vertices as the kernels' records, one per bounce k: [(k, m (Kk,) their rows in verts,
    ftv_kernels.Vertices with index = index_base + eye index · M, round 0's)]. Made once and kept
    in verts under "_kernel_rows" (the rounds of one vertex chunk share them: ~300 bytes a vertex
    while the glossy phase runs)."""
    got = verts.get("_kernel_rows")
    if got is not None and got[0] == (M, index_base):
        return got[1]
    P = verts["pix"].astype(np.int64)
    I = index_base + verts["idx"].astype(np.int64) * M
    k = verts["k"]
    cnt = np.stack([verts["nd"], verts["ngl"], verts["ntr"]], axis=1).astype(np.int32)
    f64 = lambda a: np.ascontiguousarray(a, np.float64)  # noqa: E731
    rows = []
    for kv in np.unique(k):
        m = np.flatnonzero(k == kv)
        rows.append((kv, m, ftv_kernels.Vertices(
            f64(verts["p"][m]), f64(verts["n"][m]), f64(verts["ng"][m]), f64(verts["wo"][m]),
            np.ascontiguousarray(verts["mat"][m], np.int64), cnt[m], P[m], I[m], f64(verts["wi0"][m]),
            f64(verts["w0"][m]), f64(verts["pdf0"][m]), verts["delta0"][m] > 0.5,
            np.ascontiguousarray(verts["kind0"][m], np.int64), f64(verts["tint"][m]))))
    verts["_kernel_rows"] = ((M, index_base), rows)
    return rows


def subpath_round(ctx, verts, j, M, scene, index_base, should_stop=None):
    """Sub-path j of every path-tracing vertex. verts: dict of vertex columns (render._FTV.pt_v).

    Sampler: the vertex's pixel, index index_base + eye index · M + j (never an eye path's index:
    index_base = rays per pixel), dimensions state.bounce_dim(k) from the vertex's bounce k on.
    scene: the kernels' Scene record of the eye phase (its NEE skip of remapping emitters).
    Returns c (K, 3), the one-sample estimate of the specular radiance from non-target
    directions, and nt (K,) bool, whether the sub-path left toward a non-target; None when
    should_stop() (optional, asked after every bounce) returned True (the round is dropped).
    """
    K = len(verts["pix"])
    if K == 0:
        return np.zeros((0, 3)), np.zeros(0, bool)
    c = np.zeros((K, 3))
    nt = np.zeros(K, bool)
    for kv, m, v0 in kernel_rows(verts, M, index_base):
        P = v0.pix
        v = v0._replace(index=v0.index + j)
        out = driver.bounce_outputs(len(m))
        _run(ftv_kernels.vertex_scatter, len(m), int(kv), ctx.sampler.seed, j == 0, scene, v, out)
        s = np.flatnonzero(out.sh_on)
        if len(s):
            # through transparent surfaces as PT's shadow rays (the vertex's own transparent
            # crossings are not kept: the limit counts from 0)
            occ, (th, tr) = shadows.transmit(ctx, scene, out.sh_o[s], out.sh_d[s], out.sh_t[s], np.zeros_like)
            out.sh_c[s[th]] *= tr
            vis = s[~occ]
            c[m[vis]] = out.sh_c[vis]
        a = np.flatnonzero(out.alive)
        if len(a):
            rays = driver.start_rays(out.o[a], out.d[a], P[a], v.index[a], prev_pdf=out.pdf[a], prev_p=out.p[a],
                                   cnt=out.cnt[a], terminal=out.terminal[a], flags=state.STOP_AT_REMAP)
            try:
                L, first_nt = trace_stopping_at_remap(ctx, rays, int(kv) + 1, should_stop)
            except vertices.Dropped:
                return None
            c[m[a]] += out.beta[a] * L
            nt[m[a]] = first_nt
    if j == 0:
        nt[:] = True                     # the eye path's own direction left toward a non-target
    return c, nt
