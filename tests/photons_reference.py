"""Oracle for native/photons.py: photon tracing vectorised over photons in numpy, the same
radiometry (native/photons.py's module docstring) written with bsdfs.Closure and LightSet's
vectorised operations instead of the numba kernels (tests/test_photons.py compares the two).
"""
from __future__ import annotations

import numpy as np

from native import bsdfs
from native.bsdfs import KIND_NONE
from native.geometry import dot, normalize
from native.image_io import luminance
from native.kernels.photons import (EMIT_DIMS, EMIT_DIRECTION, EMIT_POSITION, EMIT_SELECT, EMIT_SIDE, EMIT_TRIANGLE,
                                    MAX_SHADING_FACTOR, PASS_PIXEL_BASE, PER_BOUNCE, SCATTER_DIRECTION, SCATTER_LOBE,
                                    SCATTER_ROULETTE)
from native.photons import Deposits, PhotonBatch
from native.tracer import offset_origin


def emit_pass(ctx, pass_ids: np.ndarray, photon_ids: np.ndarray) -> PhotonBatch:
    """Photons numbered photon_ids (N,) of passes pass_ids (N,): ctx's sampler values drawn
    vectorised, then LightSet.sample_le."""
    P = PASS_PIXEL_BASE + pass_ids.astype(np.int64)
    I = photon_ids.astype(np.uint32)
    s = ctx.sampler
    return PhotonBatch(*ctx.lights.sample_le(s.get1(P, I, EMIT_SELECT), s.get2(P, I, EMIT_POSITION),
                                             s.get2(P, I, EMIT_DIRECTION), s.get1(P, I, EMIT_SIDE),
                                             s.get1(P, I, EMIT_TRIANGLE)))


def trace(ctx, pass_ids: np.ndarray, photon_ids: np.ndarray, deposit_obj: np.ndarray,
          max_bounces: int, skip_direct: bool = False) -> Deposits:
    """Emit and trace photons (pass_ids, photon_ids: (N,) int); record them on objects where
    deposit_obj (O,) bool is set and the material has a diffuse lobe. skip_direct: no records at
    a photon's first hit (the direct light, which the caller estimates by next-event estimation).

    ctx: a native.integrators.path.Context (tracer, materials, lights, sampler, triangle arrays).
    (native.photons.trace's contract, the same photons.)"""
    batch = emit_pass(ctx, pass_ids, photon_ids)
    live = np.nonzero(luminance(batch.power) > 0)[0]
    o, d, beta = batch.o[live], batch.d[live], batch.power[live]
    spot = batch.spot[live]
    P = PASS_PIXEL_BASE + pass_ids[live].astype(np.int64)
    I = photon_ids[live].astype(np.uint32)
    pid = pass_ids[live].astype(np.int32)
    out = []
    has_diffuse = ctx.materials.has_diffuse
    deposit_obj = np.asarray(deposit_obj, bool)
    for bounce in range(max_bounces + 1):
        if len(o) == 0:
            break
        hits = ctx.tracer.intersect(o.astype(np.float32), d.astype(np.float32))
        t_surf = np.where(hits.hit, hits.t.astype(np.float64), np.inf)                 # (N,) float64
        t_light, _, _ = ctx.lights.intersect(o, d, t_surf)
        surf = hits.hit & ~np.isfinite(t_light)                       # light hit first: absorbed
        rows = np.nonzero(surf)[0]
        if len(rows) == 0:
            break
        prim = hits.prim[rows]
        b1 = hits.b1[rows].astype(np.float64)[:, None]
        b2 = hits.b2[rows].astype(np.float64)[:, None]
        tp = ctx.tri_p[prim]
        p = (1.0 - b1 - b2) * tp[:, 0] + b1 * tp[:, 1] + b2 * tp[:, 2]
        tn = ctx.tri_n[prim]
        ns = normalize((1.0 - b1 - b2) * tn[:, 0] + b1 * tn[:, 1] + b2 * tn[:, 2])
        ng = ctx.tri_ng[prim]
        mat = ctx.tri_mat[prim]
        obj = ctx.tri_obj[prim]
        wo = -d[rows]                                                    # toward where it came from
        b = beta[rows]
        if bounce == 0 and (spot[rows] >= 0).any():
            sm = np.nonzero(spot[rows] >= 0)[0]
            i = spot[rows][sm]
            f = ctx.lights._spot_factor(i, normalize(p[sm] - ctx.lights.pos[i]))
            b = b.copy()
            b[sm] *= f[:, None]

        # Deposit (position, arrival side, power × shading-normal factor).
        gn = dot(wo, ng)
        ngs = ng * np.where(gn >= 0, 1.0, -1.0)[:, None]
        dep = deposit_obj[obj] & has_diffuse[mat] if len(deposit_obj) else np.zeros(len(rows), bool)
        if dep.any() and not (skip_direct and bounce == 0):
            m = np.nonzero(dep)[0]
            nso = ns[m] * np.where(dot(ns[m], ngs[m]) >= 0, 1.0, -1.0)[:, None]
            fac = np.minimum(np.maximum(dot(wo[m], nso), 0.0) / np.maximum(np.abs(gn[m]), 1e-12),
                             MAX_SHADING_FACTOR)
            out.append(Deposits(p[m].astype(np.float32), ngs[m].astype(np.float32),
                                (b[m] * fac[:, None]).astype(np.float32), obj[m].astype(np.int32),
                                pid[rows[m]], I[rows[m]].astype(np.int64)))
        if bounce == max_bounces:
            break

        # Scatter: sample the closure seen from where the photon came (see the module docstring).
        cl = bsdfs.Closure(ctx.materials, mat, ns, ng, wo)
        dim = EMIT_DIMS + PER_BOUNCE * bounce
        Pr, Ir = P[rows], I[rows]
        bs = cl.sample(ctx.sampler.get1(Pr, Ir, dim + SCATTER_LOBE).astype(np.float64),
                       ctx.sampler.get2(Pr, Ir, dim + SCATTER_DIRECTION).astype(np.float64))
        # Veach's shading-normal correction for the adjoint: |ωo·ns| |ωi·ng| / (|ωo·ng| |ωi·ns|);
        # bs.weight already holds f |ωi·ns| / pdf.
        wi = bs.wi
        num = np.abs(dot(wo, cl.n)) * np.abs(dot(wi, cl.ng))
        den = np.abs(dot(wo, cl.ng)) * np.abs(dot(wi, cl.n))
        corr = np.minimum(np.divide(num, den, out=np.ones_like(num), where=den > 1e-12), MAX_SHADING_FACTOR)
        bnew = b * bs.weight * corr[:, None]
        # Russian roulette on the power ratio.
        mb = np.max(b, axis=1)
        q = np.minimum(1.0, np.divide(np.max(bnew, axis=1), mb, out=np.zeros_like(mb), where=mb > 0))
        u_rr = ctx.sampler.get1(Pr, Ir, dim + SCATTER_ROULETTE).astype(np.float64)
        alive = (bs.kind != KIND_NONE) & (u_rr < q) & np.isfinite(bnew).all(axis=1) & (q > 0)
        keep = np.nonzero(alive)[0]
        beta = bnew[keep] / q[keep, None]
        o = offset_origin(p[keep], cl.ng[keep], wi[keep]).astype(np.float64)
        d = wi[keep]
        P, I, pid = Pr[keep], Ir[keep], pid[rows[keep]]
        spot = np.full(len(keep), -1, np.int64)
    if not out:
        return Deposits.empty()
    return Deposits(*(np.concatenate([getattr(x, f) for x in out]) for f in Deposits.__slots__))
