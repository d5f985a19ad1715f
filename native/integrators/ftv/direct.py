"""FTV phase 2a' (optional, ftv_direct_samples > 0): the direct light at photon-mapping vertices
by next-event estimation, E_d = mean_j Li max(ωj·ns, 0) V / pdf (render._FTV.direct_phase)."""
from __future__ import annotations

import numpy as np

from ...geometry import cosine_hemisphere, dot, frame, to_world
from ...image_io import luminance
from ...kernels import state
from ...tracer import offset_origin
from .. import shadows

# The sampler's "pixel" of photon-mapping vertex v's light samples: above the image pixels and
# photon passes (photons.PASS_PIXEL_BASE = 2^30); the sampler keeps 32 bits.
DIRECT_PIXEL_BASE = 1 << 31


def direct_light(ctx, p, ngs, ns, pixel, j):
    """One light sample per point (K,): Li max(ω·ns', 0) V / pdf, ω toward the light (V: its
    transmittance through transparent surfaces, integrators/shadows.transmit), zero unless
    ω is on the side of the oriented geometric normal ngs; ns' = ns turned to that side.
    p, ngs, ns: (K, 3) float32; pixel (K,) int64 the sampler's pixel, j the sample number.
    Returns (K, 3) float64."""
    K = len(p)
    p = np.asarray(p, np.float64)
    ngs = np.asarray(ngs, np.float64)
    ns = np.asarray(ns, np.float64)
    ns = ns * np.where(dot(ns, ngs) >= 0, 1.0, -1.0)[:, None]
    index = np.full(K, j, np.int64)
    u_sel = ctx.sampler.get1(pixel, index, state.LIGHT_SELECT).astype(np.float64)
    u2 = ctx.sampler.get2(pixel, index, state.LIGHT_POSITION).astype(np.float64)
    ls = ctx.lights.sample(p, u_sel, u2)
    cos_s = np.maximum(dot(ls.wi, ns), 0.0)
    ok = (ls.pdf > 0) & (dot(ls.wi, ngs) > 0) & (cos_s > 0) & (luminance(ls.Li) > 0)
    out = np.zeros((K, 3))
    m = np.flatnonzero(ok)
    if len(m):
        org = offset_origin(p[m], ngs[m], ls.wi[m])
        tmax = np.where(np.isfinite(ls.dist[m]), ls.dist[m] * (1 - 1e-4) - 1e-4, 1e30)
        out[m] = ls.Li[m] * (cos_s[m] / ls.pdf[m])[:, None] * _visibility(ctx, org, ls.wi[m], tmax)
    if ctx.lights.world_unsampled:
        # A constant world, which next-event estimation does not pick (native/lights.py, as
        # Cycles): one cosine-weighted direction about ns', Li cos / pdf = L V pi where it leaves
        # the scene on the side of ngs.
        t, b = frame(ns)
        w = to_world(cosine_hemisphere(ctx.sampler.get2(pixel, index, state.DIRECTION).astype(np.float64)), t, b, ns)
        up = np.flatnonzero(dot(w, ngs) > 0)
        if len(up):
            org = offset_origin(p[up], ngs[up], w[up])
            out[up] += np.pi * np.asarray(ctx.lights.world, np.float64) * _visibility(ctx, org, w[up],
                                                                                      np.full(len(up), 1e30))
    return out


def _visibility(ctx, org, d, tmax):
    """V (J, 3) float64 of shadow rays org, d (J, 3), tmax (J,): 0 if blocked, else the
    transmittance through transparent surfaces as PT's shadow rays (integrators/shadows.transmit;
    the limit counts from the vertex)."""
    scene = ctx.arrays() if getattr(ctx, "transparent", False) else None
    occ, (th, tr) = shadows.transmit(ctx, scene, org, np.asarray(d, np.float32), np.asarray(tmax, np.float32),
                                     np.zeros_like)
    v = np.ones((len(org), 3))
    v[th] = tr
    v[occ] = 0.0
    return v
