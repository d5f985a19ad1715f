"""Photon emission and one bounce of photon tracing, as sched.run kernels (native/photons.py drives them).

The radiometry is native/photons.py's module docstring: emission through the lights' own
sample_le (light_types.py, chosen ∝ power by lights.sample_le), the adjoint BSDF with Veach's
shading-normal factor, deposits weighted by max(ωi·ns, 0) / |ωi·ng|, Russian roulette on the
power ratio. Between two bounces the caller traces the photons' rays with embree, as the path
tracer's driver does between two `shade` calls (integrators/driver.py).

Records (arrays C-contiguous, dtypes as stated, as in state.py):

    Photons        a wavefront of photons
    PhotonTargets  where photons are recorded
    PhotonBounce   what one bounce writes per photon: its deposit and whether it goes on

Sampler dimensions of a photon, in its own sampler pixel PASS_PIXEL_BASE + pass (index = the
photon's number): emission uses EMIT_SELECT.. EMIT_TRIANGLE, bounce b the PER_BOUNCE dimensions
from photon_dim(b): + SCATTER_LOBE, + SCATTER_DIRECTION (2), + SCATTER_ROULETTE; a per-hit
material's program (its Alpha, its variant rows) at bounce b draws SHADER_DIM_BASE + b.

Every photon writes only its own rows, so the result does not depend on the thread count.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from . import bsdf as B
from . import lights as LK
from . import sampler as S
from .geom import dot, finite3, luminance, normalize, offset_origin
from .light_layout import POS, row
from .light_types import spot_factor
from .path import hit_attributes
from .sched import claim, done
from .shaded import NO_TINT, closure_at, material_at

MAX_SHADING_FACTOR = 10.0
# The sampler's "pixel" of photon pass k (far from any image pixel index).
PASS_PIXEL_BASE = 1 << 30
EMIT_SELECT, EMIT_POSITION, EMIT_DIRECTION, EMIT_SIDE, EMIT_TRIANGLE, EMIT_GUIDE = 0, 1, 3, 5, 6, 7
EMIT_DIMS = 8
# The emission uniforms a guide's cells partition, in cell-index order (most significant first):
# u_sel, u_pos (2), u_dir (2) (native/photon_guide.py).
GUIDED_DIMS = 5
SCATTER_LOBE, SCATTER_DIRECTION, SCATTER_ROULETTE = 0, 1, 3
PER_BOUNCE = 4
# The sampler dimension of a per-hit material's choices at bounce b: SHADER_DIM_BASE + b, past
# any bounce's own dimensions.
SHADER_DIM_BASE = 1 << 20

# o, d (A, 3) float64 origin and unit direction; o32, d32 (A, 3) float32 (embree's copy); beta
# (A, 3) float64 the photon's power; pix, idx (A,) int64 sampler pixel and index; pass_id (A,)
# int32; spot (A,) int64 the spot light whose cone factor applies at the first hit (−1: none;
# SCATTERED: the photon has scattered, its light is no longer direct).
SCATTERED = -2
Photons = namedtuple("Photons", ["o", "d", "o32", "d32", "beta", "pix", "idx", "pass_id", "spot"])

# objects (O,) bool: record on these objects; diffuse (M,) bool: materials whose hits may have a
# diffuse lobe (a per-hit material's variant rows included; the only ones recorded on); skip_first: no record at a photon's first hit (the direct light,
# which the caller estimates by next-event estimation).
PhotonTargets = namedtuple("PhotonTargets", ["objects", "diffuse", "skip_first"])

# Per photon (A): on bool a record at this hit, pos, ngs (A, 3) float32 its position and the
# geometric normal turned toward the side the photon arrived from, power (A, 3) float32, obj (A,)
# int32; alive bool: the photon goes on (its next ray and power in the next wavefront, same row).
PhotonBounce = namedtuple("PhotonBounce", ["on", "pos", "ngs", "power", "obj", "alive"])

# An emission guide (native/photon_guide.py): bins (GUIDED_DIMS,) int64 cells per guided uniform
# (C = their product); cdf (C,) float64 the learned cells' cumulative probabilities (empty: the
# uniform emission, every photon weight 1); density (C,) float64 the mixture's density p(u) in
# each cell (uniform = 1); eps the defensive uniform share of the mixture.
EmissionGuide = namedtuple("EmissionGuide", ["bins", "cdf", "density", "eps"])

_J = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_J)
def photon_dim(b):
    """First sampler dimension of bounce b of a photon."""
    return EMIT_DIMS + PER_BOUNCE * b


@njit(**_J)
def put_photon(ph, i, o, d, beta, spot):
    """Row i of the wavefront ph: a photon at o (float32-rounded by the caller) toward d."""
    for c in range(3):
        ph.o[i, c] = o[c]
        ph.d[i, c] = d[c]
        ph.o32[i, c] = o[c]
        ph.d32[i, c] = d[c]
        ph.beta[i, c] = beta[c]
    ph.spot[i] = spot


@njit(**_J)
def emit(ctr, chunk, nrows, seed, lt, guide, ph, alive, cell):
    """Emit the photons of ph (pix, idx, pass_id set): o, d, beta, spot from lights.sample_le;
    alive (A,) bool: the photon carries power; cell (A,) int32: the guide cell of its uniforms.

    Guided (guide.cdf not empty): with probability 1 − eps the uniforms u = (u_sel, u_pos, u_dir)
    are moved into a cell c drawn from the learned cdf (u_k ← (c_k + u_k) / bins_k), else kept;
    the density of u is then the mixture p(u) = eps + (1 − eps) C P(c(u)) = guide.density[c(u)],
    and the power is divided by it: E[β(u) / p(u)] = ∫ β du, the uniform emission's flux."""
    k_sel = S.dim_key(seed, EMIT_SELECT)
    k_pos = S.dim_key(seed, EMIT_POSITION)
    k_dir = S.dim_key(seed, EMIT_DIRECTION)
    k_side = S.dim_key(seed, EMIT_SIDE)
    k_tri = S.dim_key(seed, EMIT_TRIANGLE)
    k_guide = S.dim_key(seed, EMIT_GUIDE)
    pix, idx = ph.pix, ph.idx
    bins, cdf, density, eps = guide.bins, guide.cdf, guide.density, guide.eps
    guided = len(cdf) > 0
    u = np.empty(GUIDED_DIMS)
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            P = pix[i]
            I = idx[i]
            up0, up1 = S.get2k(k_pos, P, I)
            ud0, ud1 = S.get2k(k_dir, P, I)
            u[0] = np.float64(S.get1k(k_sel, P, I))
            u[1], u[2], u[3], u[4] = np.float64(up0), np.float64(up1), np.float64(ud0), np.float64(ud1)
            if guided:
                ug = np.float64(S.get1k(k_guide, P, I))
                if ug >= eps:
                    c = np.searchsorted(cdf, (ug - eps) / (1.0 - eps), side="right")
                    c = min(c, len(cdf) - 1)
                    for k in range(GUIDED_DIMS - 1, -1, -1):
                        u[k] = min((c % bins[k] + u[k]) / bins[k], 1.0 - 1e-12)
                        c //= bins[k]
            ci = 0
            for k in range(GUIDED_DIMS):
                ci = ci * bins[k] + min(int(u[k] * bins[k]), bins[k] - 1)
            cell[i] = ci
            o, d, power, spot = LK.sample_le(lt, u[0], u[1], u[2], u[3], u[4], np.float64(S.get1k(k_side, P, I)),
                                             np.float64(S.get1k(k_tri, P, I)))
            if guided:
                w = 1.0 / density[ci]
                power = (power[0] * w, power[1] * w, power[2] * w)
            put_photon(ph, i, o, d, power, spot)
            alive[i] = luminance(power) > 0
        done(ctr, b_ - a_)


@njit(**_J)
def _shading_factor(wo, wi, n, ng):
    """Veach's adjoint correction |ωo·ns| |ωi·ng| / (|ωo·ng| |ωi·ns|), clamped (1 where degenerate)."""
    num = abs(dot(wo, n)) * abs(dot(wi, ng))
    den = abs(dot(wo, ng)) * abs(dot(wi, n))
    return min(num / den, MAX_SHADING_FACTOR) if den > 1e-12 else 1.0


@njit(**_J)
def _program_at(shaders, m, pr, b1, b2, p, n, ng, wo, u):
    """shaded.material_at for a photon (no camera ray), out of line: scatter's loop stays as
    small as without programs."""
    camera = pr < 0             # False as a runtime bool (a literal would compile closure_inputs twice)
    through, rw, nn, tint, _em, _a1 = material_at(shaders, m, pr, b1, b2, p, n, ng, wo, camera, u)
    return through, rw, nn, tint


@njit(cache=True, nogil=True, error_model="numpy")
def scatter(ctr, chunk, nrows, bounce, last, seed, scene, targets, ph, hits, out, nxt):
    """Bounce `bounce` of the photons ph (Photons) with their embree hits (state.Hits): the
    analytic emitters absorb, surfaces record (targets) and, unless `last`, scatter by the
    closure seen from where the photon came, with Russian roulette. A per-hit material's program
    (kernels/shaded.material_at) gives the normal and colours of that closure, or lets the photon
    through (Alpha) after its record. Writes out (PhotonBounce) and row i of nxt (Photons) for
    every photon i that goes on."""
    tri_p, tri_n, tri_ng, tri_mat, tri_obj = scene.tri_p, scene.tri_n, scene.tri_ng, scene.tri_mat, scene.tri_obj
    mt, lt, shaders = scene.materials, scene.lights, scene.shaders
    per_hit = shaders[5]
    dep_obj, dep_mat, skip_first = targets.objects, targets.diffuse, targets.skip_first
    o, d, beta, spot = ph.o, ph.d, ph.beta, ph.spot
    hit, t_hit, prim, b1, b2 = hits.hit, hits.t, hits.prim, hits.b1, hits.b2
    on, pos, ngs_out, power, obj_out, alive = out.on, out.pos, out.ngs, out.power, out.obj, out.alive
    n_obj = len(dep_obj)
    dim = photon_dim(bounce)
    k_lobe = S.dim_key(seed, dim + SCATTER_LOBE)
    k_dir = S.dim_key(seed, dim + SCATTER_DIRECTION)
    k_rr = S.dim_key(seed, dim + SCATTER_ROULETTE)
    k_shader = S.dim_key(seed, SHADER_DIM_BASE + bounce)
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            on[i] = False
            alive[i] = False
            if not hit[i]:
                continue
            oi = (o[i, 0], o[i, 1], o[i, 2])
            di = (d[i, 0], d[i, 1], d[i, 2])
            t_l, _, _ = LK.intersect(lt, oi, di, np.float64(t_hit[i]), False)
            if math.isfinite(t_l):
                continue                                    # an analytic emitter absorbs it
            pr = prim[i]
            p, ns, ng = hit_attributes(tri_p, tri_n, tri_ng, pr, b1[i], b2[i])
            n_s = ns
            m = tri_mat[pr]
            ob = tri_obj[pr]
            wo = (-di[0], -di[1], -di[2])
            P = ph.pix[i]
            I = ph.idx[i]
            through = False
            rw = m
            tint = NO_TINT
            if per_hit[m]:
                # The material's program at this hit: its row, normal and colours, or Alpha's pass.
                through, rw, ns, tint = _program_at(shaders, m, pr, b1[i], b2[i], p, ns, ng, wo,
                                                    np.float64(S.get1k(k_shader, P, I)))
            bt = (beta[i, 0], beta[i, 1], beta[i, 2])
            if spot[i] >= 0:
                c = row(lt, POS, spot[i])
                f = spot_factor(lt, spot[i], normalize((p[0] - c[0], p[1] - c[1], p[2] - c[2])))
                bt = (bt[0] * f, bt[1] * f, bt[2] * f)
            # A record: position, arrival side, power × max(ωi·ns, 0) / |ωi·ng|.
            gn = dot(wo, ng)
            sg = 1.0 if gn >= 0 else -1.0
            ngs = (ng[0] * sg, ng[1] * sg, ng[2] * sg)
            # (skip_first: not while the light is direct, transparent surfaces crossed included)
            direct = spot[i] != SCATTERED
            if not (skip_first and direct) and ob >= 0 and ob < n_obj and dep_obj[ob] and dep_mat[m]:
                sn = 1.0 if dot(ns, ngs) >= 0 else -1.0
                fac = min(max(dot(wo, (ns[0] * sn, ns[1] * sn, ns[2] * sn)), 0.0) / max(abs(gn), 1e-12),
                          MAX_SHADING_FACTOR)
                on[i] = True
                for c in range(3):
                    pos[i, c] = p[c]
                    ngs_out[i, c] = ngs[c]
                    power[i, c] = bt[c] * fac
                obj_out[i] = ob
            if last:
                continue
            if through:
                # Transparent here: the photon goes on times the Transparent BSDF's colour (its
                # direction; no roulette).
                alive[i] = True
                put_photon(nxt, i, offset_origin(p, ng, di), di, (bt[0] * tint[0], bt[1] * tint[1], bt[2] * tint[2]),
                           -1 if direct else SCATTERED)
                continue
            # Scatter: the closure as it is is the flux-transport kernel (native/photons.py).
            if per_hit[m]:
                lb, cn, cng, ct, cb, wo_l, _ent, _fl = closure_at(shaders, mt, rw, ns, ng, wo, tint, n_s)
            else:
                lb, cn, cng, ct, cb, wo_l, _ent, _fl = B.setup(m, ns, ng, wo, mt)
            u_lobe = np.float64(S.get1k(k_lobe, P, I))
            ua, ub = S.get2k(k_dir, P, I)
            wi, weight, _pdf, kind, _delta = B.sample(lb, cn, ct, cb, cng, wo_l, u_lobe, np.float64(ua), np.float64(ub))
            corr = _shading_factor(wo, wi, cn, cng)
            bn = (bt[0] * weight[0] * corr, bt[1] * weight[1] * corr, bt[2] * weight[2] * corr)
            if kind == B.KIND_NONE or not finite3(bn):
                continue
            # Russian roulette on the power ratio (pbrt's SPPM): survivors keep their power's scale.
            mb = max(bt[0], max(bt[1], bt[2]))
            q = min(1.0, max(bn[0], max(bn[1], bn[2])) / mb) if mb > 0 else 0.0
            if not (q > 0 and np.float64(S.get1k(k_rr, P, I)) < q):
                continue
            alive[i] = True
            put_photon(nxt, i, offset_origin(p, cng, wi), wi, (bn[0] / q, bn[1] / q, bn[2] / q), SCATTERED)
        done(ctr, b_ - a_)
