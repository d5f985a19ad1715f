"""FTV (paper §5, Method 2): fidelity for texture values.

The image is split into the non-target part — paths with no vertex on a remapping object — and,
per remapping object, the target paths classified to it (§5.1, Fig. 7). Each target path keeps
exactly one remapping vertex x; the pixel receives attenuation × w · t(u(y(L(x)))) (Eq. 1, 2, 5)
with L(x) a converged radiance estimate, so a remapping object shows only its ramp's colours.

Phase 1 — ray tracing (§5.2 step 1, §5.3). ftv_rays_per_pixel eye paths per pixel (Sobol
sampler, the same dimensions and estimator as the path tracer). A path scatters on non-target
objects exactly as PT does (NEE + BSDF sampling with MIS, Russian roulette, Cycles' bounce
limits) and its non-target contribution is PT's estimate restricted to paths that contain no
remapping vertex: it ends where it meets a remapping object (NEE toward an emissive triangle of
a remapping object is discarded, that light belongs to the object's own radiance). At the first
remapping object x the path picks one lobe group by the sampler's lobe number:
  case 1  with probability p_d (the closure's diffuse-lobe probability): x is stored as a
          photon-mapping vertex, attenuation β / p_d, radiance Le + L_diffuse(x).
  case 3  otherwise (glossy / glass lobes, renormalised): the specular lobes are sampled, the ray
          continues with β / (1 − p_d) · f cos / pdf, and at the next hit x':
     3a   x' on a remapping object: x' is classified the same way (case 1 stores x' — a mirror
          shows the ramp colours of the remapping object it reflects; case 3 continues = 3b);
     3c   x' on a non-target object (or a light, or the world): the LAST specular remapping vertex
          of the chain is stored as a path-tracing vertex (§5.6).
  A pure diffuse object always takes case 1, a pure mirror always case 3: the paper's cases.
  In 3b/3c the paper's text stores the first specular vertex; we store the last one, following
  §5.1 ("store the points on the object in the reflection"): a mirror reflecting a mirror that
  reflects a wall shows the second mirror's ramp (mapped from the wall), as seen in the first.
  A path whose ray is past a bounce limit when it reaches a remapping object keeps only that
  object's emission (an emission-only vertex), as PT does; a chain past the glossy limit stops.

Phase 2 — radiance at the remapping vertices.
  Photon-mapping vertices: progressive photon mapping (native/ppm.py, Hachisuka 2008) with
  photons from every emitter ∝ power (native/photons.py), deposited on the diffuse surfaces of
  the remapping objects. Radiance = Le + ρ_d/π · E, ρ_d the vertex's diffuse weight (including
  the Principled layer's 1 − F(ωo)). E's direct part: with ftv_direct_samples = M = 0 (the
  default) from photons too, as the paper; with M > 0 by next-event estimation, M light samples
  per vertex with shadow rays, and the photons skip their first hit (they carry the indirect
  light only). NEE lowers the RMSE but leaves per-vertex noise that dithers the ramp's steps,
  where the photon estimate, shared by neighbouring vertices, keeps them sharp (direct_phase;
  measured by bench/bench_ftv_radius.py --direct-samples and bench/evaluate.py, README).
  Initial radius: ftv_radius in scene units, or ftv_radius_relative × the bounding-box diagonal
  of the vertex's object. Radius schedule (ftv_radius_schedule): PROGRESSIVE, the paper's PPM
  update; PROBABILISTIC, Knaus & Zwicker 2011 (pass i gathers within r_i, a function of i and α
  alone, and the image averages the passes' estimates: independent passes; native/ppm.py).
  Path-tracing vertices (3c, glossy or mirror remapping surfaces, where photon density
  estimation cannot work): M sub-paths of BSDF-sampled path tracing with NEE/MIS through the
  specular lobes, M = ftv_glossy_samples (default 8). A sub-path whose first hit is a remapping
  object belongs to case 3a, not to this vertex, so the vertex's radiance is the conditional
  mean R = (Σ_j c_j + M · Le) / Σ_j [sub-path j leaves toward a non-target], with c_j the
  sub-path's one-sample estimate (0 beyond a remapping first hit); sub-path 0 re-uses the eye
  path's own direction (so the denominator is ≥ 1). Then E[contribution] = P(3c) · R = the
  specular radiance from non-target directions: the sum over all cases is PT's estimate. For a
  mirror R is exact per sub-path; for rough glossy R is a ratio estimator (bias O(1/M)).
  Le is carried by case 1 when p_d > 0, else by the 3c vertex.

Phase 3 — accumulation (Eq. 1, 2, 5): per pixel, the non-target sum plus, per remapping object,
Σ attenuation · w · t(u) over its vertices, divided by the pixel's ray count. Passes
"NonTarget" and "Remap <object name>". `Result.state` (an FTVState) keeps every vertex's pixel,
object, attenuation and converged radiance, so `reapply(state, objects)` re-textures with new
ramps / y_min / y_max / w_min without tracing.

Consistency: in a grey scene with a white ramp (t ≡ 1) and w_min = 0, w · t(u) = y = L, so FTV
converges to PT (up to PPM's vanishing bias). Photon paths have their own bounce limit
(max_bounces scatterings), so scenes where PT's bounce limits cut a visible share of light differ.
Documented limits: remapping vertices are assumed in air (IOR 1); spot/soft-falloff photon
emission and the Principled layer's non-reciprocity are approximated as photons.py describes.

Implementation: the eye phase, the 3c sub-paths and CEL run PT bounces through path.py's fused
numba kernel (kernels.path.shade, driven here bounce by bounce with the §5.3 classification in
between); trace_eye / pt_rays are the numpy reference loops of the same estimator (same sampler
dimensions; a test checks both give the same image), used when the scene has emissive remapping
objects (NEE must skip their triangles) or when the kernel cannot be called.
"""
from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import bsdfs, ppm
from .. import photons as photon_mod
from ..bsdfs import KIND_DIFFUSE, KIND_GLOSSY, KIND_NONE, KIND_TRANSMISSION
from ..geometry import dot, normalize
from ..image_io import luminance
from ..kernels.sched import run as _run
from ..remap import RemapTable
from ..result import Result
from ..settings import SPEC_BY_NAME
from ..tracer import offset_origin
from . import path, warmup
from .path import SurfaceHit, mis_power

CHUNK = 1 << 16                       # glossy-vertex sub-paths per stop check
# Eye paths per stop check: ~0.13 s at 512² here (0.25 s for 1 << 16; the image does not depend
# on it; the cost of the smaller chunk is within the machine's noise, < 3%).
EYE_CHUNK = 1 << 15
DIMS_PER_BOUNCE = path.DIMS_PER_BOUNCE
_D_LIGHT_SEL, _D_LIGHT_POS, _D_LOBE, _D_BSDF, _D_RR = 0, 1, 3, 4, 6   # as in path.py
# The sampler's "pixel" of photon-mapping vertex v's light samples (ftv_direct_samples): above the
# image pixels and photon passes (photons.PASS_PIXEL_BASE = 2^30); the sampler keeps 32 bits.
DIRECT_PIXEL_BASE = 1 << 31
INTERACTIVE_SLICE_SECONDS = 0.05      # gather slices between stop checks for an interactive caller
PHOTON_BATCH = 1 << 16                # photons traced together (several passes when passes are small)
# Vertex kinds.
V_PPM, V_PT, V_EMIT = 0, 1, 2


# ------------------------------------------------------------------------------------------------
# Shared path-tracing pieces (the same estimator as native/integrators/path.py)
# ------------------------------------------------------------------------------------------------

def _remap_emitters(ctx) -> bool:
    """Does any remapping object carry emissive triangles (NEE must then skip them)?"""
    if not ctx.remap.any or not len(ctx.emissive_mat):
        return False
    em = ctx.emissive_mat[ctx.tri_mat]
    return bool((em & ctx.remap.is_remap(ctx.tri_obj)).any())


def _light_hits(ctx, o, d, t_surf, camera: bool):
    """lights.intersect; camera rays do not see lights hidden from the camera (Blender's
    Visibility > Camera), as in path.trace."""
    return ctx.lights.intersect(o, d, t_surf, camera=camera)


def _escape_terms(ctx, d, camera: bool):
    """lights.escape terms for rays leaving the scene (camera rays: hidden suns give 0)."""
    return ctx.lights.escape(d, camera=camera)


def _shadow_test(ctx, p, ng, ls, m):
    """Shadow rays from points p[m] (offset off their surface along ng[m]) toward the light
    samples ls[m]: (origins (K, 3) float32, visible (K,) bool)."""
    org = offset_origin(p[m], ng[m], ls.wi[m])
    tmax = np.where(np.isfinite(ls.dist[m]), ls.dist[m] * (1 - 1e-4) - 1e-4, 1e30)
    return org, ~ctx.tracer.occluded(org, ls.wi[m].astype(np.float32), tmax.astype(np.float32))


def _nee(ctx, cl, p, P, I, dim, block_remap_emitters=False) -> np.ndarray:
    """Next-event estimate (A, 3) at points p through closure cl: one light sample, one shadow
    ray, MIS against the BSDF. block_remap_emitters: emissive triangles of remapping objects
    count as blocked (their light is part of the object's own radiance)."""
    lights, tracer = ctx.lights, ctx.tracer
    A = len(p)
    D = np.zeros((A, 3))
    if not lights.has_lights or A == 0:
        return D
    u_sel = ctx.sampler.get1(P, I, dim + _D_LIGHT_SEL).astype(np.float64)
    u_pos = ctx.sampler.get2(P, I, dim + _D_LIGHT_POS).astype(np.float64)
    ls = lights.sample(p, u_sel, u_pos)
    f, pdf_b = cl.eval(ls.wi)
    cos = np.abs(dot(ls.wi, cl.n))
    ok = (ls.pdf > 0) & (luminance(f) > 0)
    if not ok.any():
        return D
    m = np.nonzero(ok)[0]
    org, vis = _shadow_test(ctx, p, cl.ng, ls, m)
    if block_remap_emitters:
        mesh = np.nonzero(vis & (lights.select(u_sel[m]) == lights.count))[0]
        if len(mesh):
            # The first surface a little beyond the sampled point: is it a remapping object?
            far = (ls.dist[m][mesh] * (1 + 1e-3) + 1e-4).astype(np.float32)
            h = tracer.intersect(org[mesh], ls.wi[m][mesh].astype(np.float32), far)
            hit_rm = h.hit & ctx.remap.is_remap(ctx.hit_objects(h))
            vis[mesh[hit_rm]] = False
    w = np.where(ls.delta[m], 1.0, mis_power(ls.pdf[m], pdf_b[m]))
    D[m] = f[m] * ls.Li[m] * (cos[m] * w * vis / ls.pdf[m])[:, None]
    return D


def _limits(st, k, kind, nd, ngl, ntr):
    """Cycles' bounce limits after sampling `kind` at vertex k: new counters and `terminal`."""
    nd = nd + (kind == KIND_DIFFUSE)
    ngl = ngl + (kind == KIND_GLOSSY)
    ntr = ntr + (kind == KIND_TRANSMISSION)
    term = (k + 1 > st.max_bounces) | (nd > st.diffuse_bounces) | (ngl > st.glossy_bounces) | \
           (ntr > st.transmission_bounces)
    return nd, ngl, ntr, term


def _scatter(ctx, cl, P, I, dim, k, beta):
    """BSDF sample with Russian roulette (as path.trace). Returns bs, weight (A, 3), alive (A,)."""
    st = ctx.settings
    bs = cl.sample(ctx.sampler.get1(P, I, dim + _D_LOBE).astype(np.float64),
                   ctx.sampler.get2(P, I, dim + _D_BSDF).astype(np.float64))
    weight = bs.weight
    if k >= st.rr_depth:
        q = np.minimum(np.max(beta * weight, axis=1), 1.0)
        u_rr = ctx.sampler.get1(P, I, dim + _D_RR).astype(np.float64)
        survive = u_rr < q
        weight = np.where(survive[:, None], weight / np.maximum(q, 1e-30)[:, None], 0.0)
    alive = (bs.kind != KIND_NONE) & (np.max(weight, axis=1) > 0) & np.isfinite(weight).all(axis=1)
    return bs, weight, alive


def _specular_part(cl):
    """The closure with its diffuse lobe removed and the other lobes renormalised (case 3)."""
    s = copy.copy(cl)
    tot = cl.p_g + cl.p_s + cl.p_c
    inv = np.divide(1.0, tot, out=np.zeros_like(tot), where=tot > 0)
    s.p_d = np.zeros_like(cl.p_d)
    s.p_g = cl.p_g * inv
    s.p_s = cl.p_s * inv
    s.p_c = cl.p_c * inv
    return s


def _emission_hits(ctx, sh, prev_pdf, prev_p):
    """Mesh emission (K, 3) found by rays at surface hits sh, MIS-weighted against NEE."""
    K = len(sh.mat)
    out = np.zeros((K, 3))
    if not len(ctx.emissive_mat):
        return out
    e = np.nonzero(ctx.emissive_mat[sh.mat])[0]
    if len(e):
        Le = ctx.materials.emission[sh.mat[e]]
        pdf_e = ctx.lights.pdf_mesh(sh.prim[e], prev_p[e], sh.p[e], sh.ng[e])
        w = np.where(prev_pdf[e] > 0, mis_power(prev_pdf[e], pdf_e), 1.0)
        out[e] = Le * w[:, None]
    return out


def pt_rays(ctx, o, d, prev_pdf, prev_p, pix, idx, k0, nd, ngl, ntr, terminal, dim_base,
            stop_first_remap=False, cel=None):
    """Path-trace N rays (o, d) leaving vertex k0 − 1: radiance (N, 3) they bring back.

    prev_pdf (N,): BSDF pdf of each ray (0: camera or delta); prev_p (N, 3): its origin; pix, idx:
    sampler pixel and index; nd/ngl/ntr (N,) bounce counters and terminal (N,) bool as after the
    sample that made the ray; dim_base: sampler dimension of vertex 0.
    stop_first_remap: a ray whose first hit is a remapping object returns 0; the second return
    value first_nt (N,) tells which rays' first hit was not a remapping object.
    cel(p, n, ng, wo, obj) -> (K, 3): CEL hook (K hits: position, shading and geometric normal
    as stored, direction to the viewer, object); a path still made only of delta bounces (or
    the camera ray) that reaches a remapping object ends there with β · cel(...).
    """
    st = ctx.settings
    tracer, lights, remap = ctx.tracer, ctx.lights, ctx.remap
    N = len(o)
    L = np.zeros((N, 3))
    first_nt = np.ones(N, bool)
    act = np.arange(N)
    beta = np.ones((N, 3))
    chain = np.ones(N, bool)                  # CEL: only delta bounces so far
    for k in range(k0, st.max_bounces + 2):
        if len(act) == 0:
            break
        hits = tracer.intersect(o.astype(np.float32), d.astype(np.float32))
        t_surf = np.where(hits.hit, hits.t.astype(np.float64), np.inf)                 # (N,) float64
        camera = k == 0
        t_light, Le_light, pdf_light = _light_hits(ctx, o, d, t_surf, camera)
        light_first = np.isfinite(t_light)
        surf = hits.hit & ~light_first
        escaped = ~hits.hit & ~light_first
        bsdf_ray = prev_pdf > 0
        if light_first.any():
            w = np.where(bsdf_ray, mis_power(prev_pdf, pdf_light), 1.0)
            m = np.nonzero(light_first)[0]
            L[act[m]] += beta[m] * Le_light[m] * w[m, None]
        if escaped.any():
            rows = np.nonzero(escaped)[0]
            for Le, pdf_e in _escape_terms(ctx, d[rows], camera):
                w = np.where(bsdf_ray[rows], mis_power(prev_pdf[rows], pdf_e), 1.0)
                L[act[rows]] += beta[rows] * Le * w[:, None]
        rows = np.nonzero(surf)[0]
        if len(rows) == 0:
            break
        sh = SurfaceHit(ctx, hits, rows, o[rows], d[rows])
        is_rm = remap.is_remap(sh.obj)
        stop = np.zeros(len(rows), bool)
        if stop_first_remap and k == k0:
            first_nt[act[rows[is_rm]]] = False
            stop |= is_rm
        if cel is not None:
            c = is_rm & chain[rows]
            if c.any():
                ci = np.nonzero(c)[0]
                L[act[rows[ci]]] += beta[rows[ci]] * cel(sh.p[ci], sh.n[ci], sh.ng[ci], -d[rows[ci]], sh.obj[ci])
                stop |= c
        Em = _emission_hits(ctx, sh, prev_pdf[rows], prev_p[rows])
        ok = ~stop
        L[act[rows[ok]]] += beta[rows[ok]] * Em[ok]
        live = ok & ~terminal[rows]
        keep_sh = np.nonzero(live)[0]
        rows = rows[keep_sh]
        if len(rows) == 0:
            break
        p, n, ng, mat = sh.p[keep_sh], sh.n[keep_sh], sh.ng[keep_sh], sh.mat[keep_sh]
        wo = -d[rows]
        cl = bsdfs.Closure(ctx.materials, mat, n, ng, wo)
        P, I = pix[rows], idx[rows]
        dim = dim_base + DIMS_PER_BOUNCE * k
        b = beta[rows]
        L[act[rows]] += b * _nee(ctx, cl, p, P, I, dim)
        bs, weight, alive = _scatter(ctx, cl, P, I, dim, k, b)
        nd2, ngl2, ntr2, term = _limits(st, k, bs.kind, nd[rows], ngl[rows], ntr[rows])
        keep = np.nonzero(alive)[0]
        act = act[rows[keep]]
        beta = b[keep] * weight[keep]
        chain = chain[rows[keep]] & bs.delta[keep]
        wi = bs.wi[keep]
        o = offset_origin(p[keep], cl.ng[keep], wi).astype(np.float64)
        d = wi
        prev_pdf = np.where(bs.delta[keep], 0.0, bs.pdf[keep])
        prev_p = p[keep]
        nd, ngl, ntr, terminal = nd2[keep], ngl2[keep], ntr2[keep], term[keep]
        pix, idx = P[keep], I[keep]
    return L, first_nt


# ------------------------------------------------------------------------------------------------
# Phase 1: eye paths with the §5.3 classification
# ------------------------------------------------------------------------------------------------

# Chain (case 3) vertex columns: floats and ints, one row per path in a chain.
_CF = {"p": slice(0, 3), "n": slice(3, 6), "ng": slice(6, 9), "wo": slice(9, 12), "atten": slice(12, 15),
       "wi0": slice(15, 18), "w0": slice(18, 21), "Le": slice(21, 24), "pdf0": 24, "delta0": 25}
_NCF = 26
_CI = {"mat": 0, "obj": 1, "k": 2, "nd": 3, "ngl": 4, "ntr": 5, "kind0": 6}
_NCI = 7


class _EyeOut:
    """Vertices found by one chunk of eye paths (lists of arrays, appended to _Columns)."""

    def __init__(self):
        self.ppm = []      # tuples (pix, idx, obj, p, ngs, ns, rho, Le, atten)
        self.pt = []       # tuples (pix, idx, cf (K, _NCF), ci (K, _NCI))
        self.emit = []     # tuples (pix, obj, atten, Le)


class _Columns:
    """Rows of fixed columns, appended chunk by chunk into buffers sized ahead.

    columns: per tuple position, (shape tail, dtype), or None for a column that is not kept.
    The buffers are np.empty, so a page is touched only when rows reach it: the cost of fresh
    memory (high here: ~0.5 s for the ~250 MB of vertex columns of a 512² FTV render) is paid
    chunk by chunk in the eye phase, between stop checks, not in one step after it. The rows and
    their order are those of concatenating the tuples.
    """

    def __init__(self, columns):
        self.columns = columns
        self.bufs = None
        self.n = 0

    def add(self, parts, expect: int) -> None:
        """Append the tuples of `parts`; expect: how many rows the buffers should end up holding."""
        k = sum(len(p[0]) for p in parts)
        if k == 0:
            return
        need = self.n + k
        cap = 0 if self.bufs is None else len(next(b for b in self.bufs if b is not None))
        if need > cap:
            cap = max(2 * need, int(expect))      # doubling: each row is copied at most once more
            new = [None if c is None else np.empty((cap,) + c[0], c[1]) for c in self.columns]
            if self.bufs is not None:
                for nb, ob in zip(new, self.bufs):
                    if nb is not None:
                        nb[:self.n] = ob[:self.n]
            self.bufs = new
        for p in parts:
            m = len(p[0])
            for i, c in enumerate(self.columns):
                if c is not None:
                    self.bufs[i][self.n:self.n + m] = p[i]     # casts to the column's dtype
            self.n += m

    def column(self, i) -> np.ndarray:
        c = self.columns[i]
        if self.bufs is None:
            return np.zeros((0,) + c[0], c[1])
        return self.bufs[i][:self.n]


# Photon-mapping vertex columns, in the dtypes they are used in (HitPoints keeps float32 positions
# and normals, the state int32 pixels and float32 attenuations); the eye index keys the vertex's
# light samples (direct_phase).
_PPM_COLUMNS = (("pix", (), np.int32), ("idx", (), np.int32), ("obj", (), np.int32), ("p", (3,), np.float32),
                ("ngs", (3,), np.float32), ("ns", (3,), np.float32), ("rho", (3,), np.float64),
                ("Le", (3,), np.float64), ("atten", (3,), np.float32))
_PT_COLUMNS = (("pix", (), np.int64), ("idx", (), np.int64), ("cf", (_NCF,), np.float64), ("ci", (_NCI,), np.int64))
_EMIT_COLUMNS = (("pix", (), np.int64), ("obj", (), np.int32), ("atten", (3,), np.float64), ("Le", (3,), np.float64))


def _columns(spec) -> _Columns:
    return _Columns([None if tail is None else (tail, dt) for _name, tail, dt in spec])


def _classify(ctx, out, k, sh, wo, beta, P, I, terminal):
    """§5.3 at K hits sh on remapping objects reached with throughput beta (K, 3).

    Returns (rows, cf, ci, bs, weight) of the hits that continue as a specular chain (case 3):
    the chain vertex data and the specular sample taken there.
    """
    st = ctx.settings
    K = len(sh.mat)
    mt = ctx.materials
    Le = mt.emission[sh.mat] if len(mt.emission) else np.zeros((K, 3))
    # Rays past a bounce limit only collect emission (as in PT).
    t = np.nonzero(terminal)[0]
    if len(t):
        e = t[luminance(Le[t]) > 0]
        if len(e):
            out.emit.append((P[e], sh.obj[e], beta[e], Le[e]))
    live = np.nonzero(~terminal)[0]
    empty = (np.zeros(0, np.int64), None, None, None, None)
    if len(live) == 0:
        return empty
    cl = bsdfs.Closure(mt, sh.mat[live], sh.n[live], sh.ng[live], wo[live])
    dim = 2 + DIMS_PER_BOUNCE * k
    Pl, Il = P[live], I[live]
    u_lobe = ctx.sampler.get1(Pl, Il, dim + _D_LOBE).astype(np.float64)
    u_dir = ctx.sampler.get2(Pl, Il, dim + _D_BSDF).astype(np.float64)
    p_d = cl.p_d
    p_sp = cl.p_g + cl.p_s + cl.p_c
    case1 = (u_lobe < p_d) | (p_sp <= 0)
    b = beta[live]
    # Case 1: a photon-mapping vertex (or emission-only if it has no diffuse lobe).
    c1 = np.nonzero(case1)[0]
    if len(c1):
        atten = b[c1] / np.where(p_sp[c1] > 0, p_d[c1], 1.0)[:, None]
        rho = cl.diffuse[c1]
        has_d = luminance(rho) > 0
        r = live[c1]
        if has_d.any():
            h = np.nonzero(has_d)[0]
            out.ppm.append((Pl[c1[h]], Il[c1[h]], sh.obj[r[h]], sh.p[r[h]],
                            cl.ng[c1[h]], cl.n[c1[h]], rho[h], Le[r[h]], atten[h]))
        nh = np.nonzero(~has_d & (luminance(Le[r]) > 0))[0]
        if len(nh):
            out.emit.append((Pl[c1[nh]], sh.obj[r[nh]], atten[nh], Le[r[nh]]))
    # Case 3: sample the specular lobes; the path continues as a chain.
    c3 = np.nonzero(~case1)[0]
    if len(c3) == 0:
        return empty
    r = live[c3]
    spec = _specular_part(cl)
    sub = _subset_closure(spec, c3)
    u2 = np.clip((u_lobe[c3] - p_d[c3]) / np.maximum(p_sp[c3], 1e-30), 0.0, 1.0 - 1e-12)
    bs = sub.sample(u2, u_dir[c3])
    atten = b[c3] / p_sp[c3][:, None]
    cf = np.zeros((len(c3), _NCF))
    cf[:, _CF["p"]] = sh.p[r]
    cf[:, _CF["n"]] = sh.n[r]
    cf[:, _CF["ng"]] = sh.ng[r]
    cf[:, _CF["wo"]] = wo[r]
    cf[:, _CF["atten"]] = atten
    cf[:, _CF["wi0"]] = bs.wi
    cf[:, _CF["w0"]] = bs.weight
    cf[:, _CF["Le"]] = np.where((p_d[c3] > 0)[:, None], 0.0, Le[r])       # Le of case 1 if it has one
    cf[:, _CF["pdf0"]] = bs.pdf
    cf[:, _CF["delta0"]] = bs.delta
    ci = np.zeros((len(c3), _NCI), np.int64)
    ci[:, _CI["mat"]] = sh.mat[r]
    ci[:, _CI["obj"]] = sh.obj[r]
    ci[:, _CI["k"]] = k
    ci[:, _CI["kind0"]] = bs.kind
    return r, cf, ci, bs, sub


def _subset_closure(cl, rows):
    """A closure restricted to rows (copies the per-point arrays)."""
    s = copy.copy(cl)
    for name, v in vars(cl).items():
        if isinstance(v, np.ndarray) and v.shape[:1] == (cl.N,):
            setattr(s, name, v[rows])
    s.N = len(rows)
    return s


def trace_eye(ctx, pixel, index, block_emit):
    """Phase 1 for N eye paths (pixel, index (N,)): non-target radiance (N, 3) and the vertices."""
    st = ctx.settings
    tracer, lights, remap = ctx.tracer, ctx.lights, ctx.remap
    N = len(pixel)
    L = np.zeros((N, 3))
    out = _EyeOut()
    o, d = path.camera_rays(ctx, pixel, index)
    act = np.arange(N)
    beta = np.ones((N, 3))
    prev_pdf = np.zeros(N)
    prev_p = o.copy()
    nd = np.zeros(N, np.int64)
    ngl = np.zeros(N, np.int64)
    ntr = np.zeros(N, np.int64)
    terminal = np.zeros(N, bool)
    pix, idx = pixel, index
    chain = np.zeros(N, bool)
    cf = np.zeros((N, _NCF))
    ci = np.zeros((N, _NCI), np.int64)

    def store_pt(rows):
        """3c: the chain's last specular vertex becomes a path-tracing vertex."""
        if len(rows):
            c = ci[rows].copy()
            out.pt.append((pix[rows], idx[rows], cf[rows].copy(), c))

    for k in range(st.max_bounces + 2):
        if len(act) == 0:
            break
        hits = tracer.intersect(o.astype(np.float32), d.astype(np.float32))
        t_surf = np.where(hits.hit, hits.t.astype(np.float64), np.inf)                 # (N,) float64
        t_light, Le_light, pdf_light = _light_hits(ctx, o, d, t_surf, k == 0)
        light_first = np.isfinite(t_light)
        surf = hits.hit & ~light_first
        escaped = ~hits.hit & ~light_first
        bsdf_ray = prev_pdf > 0
        nt = ~chain
        # Non-target paths: emission of lights and the world (MIS as in PT).
        m = np.nonzero(light_first & nt)[0]
        if len(m):
            w = np.where(bsdf_ray[m], mis_power(prev_pdf[m], pdf_light[m]), 1.0)
            L[act[m]] += beta[m] * Le_light[m] * w[:, None]
        m = np.nonzero(escaped & nt)[0]
        if len(m):
            for Le, pdf_e in _escape_terms(ctx, d[m], k == 0):
                w = np.where(bsdf_ray[m], mis_power(prev_pdf[m], pdf_e), 1.0)
                L[act[m]] += beta[m] * Le * w[:, None]
        # Chains that leave toward a light or the world: case 3c.
        store_pt(np.nonzero(chain & ~surf)[0])
        rows = np.nonzero(surf)[0]
        if len(rows) == 0:
            break
        sh = SurfaceHit(ctx, hits, rows, o[rows], d[rows])
        is_rm = remap.is_remap(sh.obj)
        ch = chain[rows]
        # Chains that reach a non-target surface: case 3c.
        store_pt(rows[ch & ~is_rm])
        # A chain past its glossy limit that reaches a remapping object stops there as 3c too.
        over = ch & is_rm & terminal[rows]
        store_pt(rows[over])
        # Remapping hits: classify (cases 1, 3, 3a, 3b).
        g_rm = np.nonzero(is_rm & ~over)[0]
        next_parts = []
        if len(g_rm):
            r = rows[g_rm]
            shr = _subset_hit(sh, g_rm)
            res = _classify(ctx, out, k, shr, -d[r], beta[r], pix[r], idx[r], terminal[r] & ~chain[r])
            r3, cf3, ci3, bs3, _ = res
            if len(r3):
                rr = r[r3]
                # Counters: inherited, plus the specular sample.
                ci3[:, _CI["nd"]] = nd[rr]
                ci3[:, _CI["ngl"]] = ngl[rr]
                ci3[:, _CI["ntr"]] = ntr[rr]
                nd3, ngl3, ntr3, term3 = _limits(st, k, bs3.kind, nd[rr], ngl[rr], ntr[rr])
                alive = (bs3.kind != KIND_NONE) & np.isfinite(bs3.weight).all(axis=1) & \
                        (np.max(bs3.weight, axis=1) > 0)
                kk = np.nonzero(alive)[0]
                if len(kk):
                    p0 = cf3[kk, _CF["p"]]
                    ng0 = shr.ng[r3[kk]]
                    wi = bs3.wi[kk]
                    next_parts.append(dict(
                        act=act[rr[kk]], beta=cf3[kk, _CF["atten"]] * bs3.weight[kk],
                        o=offset_origin(p0, ng0, wi).astype(np.float64), d=wi,
                        prev_pdf=np.where(bs3.delta[kk], 0.0, bs3.pdf[kk]), prev_p=p0,
                        nd=nd3[kk], ngl=ngl3[kk], ntr=ntr3[kk], terminal=term3[kk],
                        pix=pix[rr[kk]], idx=idx[rr[kk]], chain=np.ones(len(kk), bool),
                        cf=cf3[kk], ci=ci3[kk]))
        # Non-target surfaces on non-target paths: emission, NEE, continuation (as PT).
        g_nt = np.nonzero(~is_rm & ~ch)[0]
        if len(g_nt):
            r = rows[g_nt]
            shn = _subset_hit(sh, g_nt)
            Em = _emission_hits(ctx, shn, prev_pdf[r], prev_p[r])
            L[act[r]] += beta[r] * Em
            lv = np.nonzero(~terminal[r])[0]
            r, shn = r[lv], _subset_hit(shn, lv)
            if len(r):
                wo = -d[r]
                cl = bsdfs.Closure(ctx.materials, shn.mat, shn.n, shn.ng, wo)
                P, I = pix[r], idx[r]
                dim = 2 + DIMS_PER_BOUNCE * k
                b = beta[r]
                L[act[r]] += b * _nee(ctx, cl, shn.p, P, I, dim, block_emit)
                bs, weight, alive = _scatter(ctx, cl, P, I, dim, k, b)
                nd2, ngl2, ntr2, term = _limits(st, k, bs.kind, nd[r], ngl[r], ntr[r])
                kk = np.nonzero(alive)[0]
                if len(kk):
                    wi = bs.wi[kk]
                    next_parts.append(dict(
                        act=act[r[kk]], beta=b[kk] * weight[kk],
                        o=offset_origin(shn.p[kk], cl.ng[kk], wi).astype(np.float64), d=wi,
                        prev_pdf=np.where(bs.delta[kk], 0.0, bs.pdf[kk]), prev_p=shn.p[kk],
                        nd=nd2[kk], ngl=ngl2[kk], ntr=ntr2[kk], terminal=term[kk],
                        pix=P[kk], idx=I[kk], chain=np.zeros(len(kk), bool),
                        cf=np.zeros((len(kk), _NCF)), ci=np.zeros((len(kk), _NCI), np.int64)))
        if not next_parts:
            break
        cat = {key: np.concatenate([q[key] for q in next_parts]) for key in next_parts[0]}
        act, beta, o, d = cat["act"], cat["beta"], cat["o"], cat["d"]
        prev_pdf, prev_p = cat["prev_pdf"], cat["prev_p"]
        nd, ngl, ntr, terminal = cat["nd"], cat["ngl"], cat["ntr"], cat["terminal"]
        pix, idx, chain, cf, ci = cat["pix"], cat["idx"], cat["chain"], cat["cf"], cat["ci"]
    else:
        # Loop ran to the bounce limit with chains still open: they end as 3c.
        store_pt(np.nonzero(chain)[0])
    return L, out


def _subset_hit(sh, rows):
    s = SurfaceHit.__new__(SurfaceHit)
    for name in SurfaceHit.__slots__:
        setattr(s, name, getattr(sh, name)[rows])
    return s


# ------------------------------------------------------------------------------------------------
# Phase 2b: path-tracing vertices (3c)
# ------------------------------------------------------------------------------------------------

def subpath_round(ctx, V, j, M, block_emit, index_base):
    """Sub-path j of every path-tracing vertex. V: dict of vertex arrays (see _FTV._build_vertices).

    Sampler: the vertex's pixel, index index_base + eye index · M + j (never an eye path's index:
    index_base = rays per pixel), dimensions 2 + 8k from the vertex's bounce k on (as PT).
    Returns c (K, 3), the one-sample estimate of the specular radiance from non-target
    directions, and nt (K,) bool, whether the sub-path left toward a non-target.
    """
    st = ctx.settings
    K = len(V["pix"])
    if K == 0:
        return np.zeros((0, 3)), np.zeros(0, bool)
    cl = _specular_part(bsdfs.Closure(ctx.materials, V["mat"], V["n"], V["ng"], V["wo"]))
    P = V["pix"].astype(np.int64)
    I = index_base + V["idx"].astype(np.int64) * M + j
    k = V["k"]
    c = np.zeros((K, 3))
    nt = np.zeros(K, bool)
    for kv in np.unique(k):
        m = np.nonzero(k == kv)[0]
        clm = _subset_closure(cl, m)
        dim = 2 + DIMS_PER_BOUNCE * int(kv)
        p = V["p"][m]
        c[m] = _nee(ctx, clm, p, P[m], I[m], dim, block_emit)
        if j == 0:
            wi, w = V["wi0"][m], V["w0"][m]
            pdf, delta, kind = V["pdf0"][m], V["delta0"][m] > 0.5, V["kind0"][m]
        else:
            bs = clm.sample(ctx.sampler.get1(P[m], I[m], dim + _D_LOBE).astype(np.float64),
                            ctx.sampler.get2(P[m], I[m], dim + _D_BSDF).astype(np.float64))
            wi, w, pdf, delta, kind = bs.wi, bs.weight, bs.pdf, bs.delta, bs.kind
        alive = (kind != KIND_NONE) & np.isfinite(w).all(axis=1) & (np.max(w, axis=1) > 0)
        a = np.nonzero(alive)[0]
        if len(a):
            nd, ngl, ntr, term = _limits(st, int(kv), kind[a], V["nd"][m[a]], V["ngl"][m[a]], V["ntr"][m[a]])
            o = offset_origin(p[a], clm.ng[a], wi[a]).astype(np.float64)
            Lr, first_nt = trace_rays(ctx, o, wi[a], np.where(delta[a], 0.0, pdf[a]), p[a], P[m[a]], I[m[a]],
                                      int(kv) + 1, nd, ngl, ntr, term, stop_first_remap=True)
            c[m[a]] += w[a] * Lr
            nt[m[a]] = first_nt
    if j == 0:
        nt[:] = True                     # the eye path's own direction left toward a non-target
    return c, nt


# ------------------------------------------------------------------------------------------------
# Fast drivers: the same estimators on path.py's fused numba bounce kernel (kernels.path.shade)
# ------------------------------------------------------------------------------------------------

FAST = True                              # tests switch it off to compare with the reference loops
_FAST_BROKEN = []                        # the message, once a call into the kernel failed
FAST_CALLS = [0]                         # bounces run on the fused kernel (tests check it is used)
_E3 = np.zeros((0, 3))
_E1K = np.zeros(0, np.int8)
_E1I = np.zeros(0, np.int64)
_E1B = np.zeros(0, np.bool_)


class _FastUnavailable(Exception):
    """path.py's fused kernel could not be called (its interface changed): use the reference loops."""


def fast_available(ctx) -> bool:
    """Can this context drive path.py's fused kernel? (The kernel is path.py's private
    kernels.path.shade; if a call into it fails, FTV falls back to its numpy reference loops for
    the rest of the process and says so in Result.warnings.)"""
    return FAST and not _FAST_BROKEN and hasattr(path, "_K") and hasattr(path._K, "shade") and \
        all(hasattr(ctx, a) for a in ("_limits", "_emissive", "_emission", "_mt", "_lt"))


def _shade(ctx, k, S, hits, sel):
    """Bounce k of PT (kernels.path.shade, then the shadow rays) for the rays sel of state S.

    S: dict of (A, ...) arrays o, d, beta, prev_pdf, prev_p, cnt (A, 3) int32, terminal, pix, idx,
    rows. Returns the radiance gathered at this bounce (K, 3) (β · (E_k + D_k)), the hit objects
    (K,), the continuation state of the surviving rays (dict) and their indices in sel.
    """
    K = len(sel)
    g = lambda name, dt: np.ascontiguousarray(S[name][sel], dt)
    o, d, beta = g("o", np.float64), g("d", np.float64), g("beta", np.float64)
    prev_pdf, prev_p = g("prev_pdf", np.float64), g("prev_p", np.float64)
    cnt, terminal = g("cnt", np.int32), g("terminal", np.bool_)
    pix, idx = g("pix", np.int64), g("idx", np.int64)
    hit = np.ascontiguousarray(hits.hit[sel], np.bool_)
    t = np.ascontiguousarray(hits.t[sel], np.float32)
    prim = np.ascontiguousarray(hits.prim[sel], np.int64)
    b1 = np.ascontiguousarray(hits.b1[sel], np.float32)
    b2 = np.ascontiguousarray(hits.b2[sel], np.float32)
    Ek = np.zeros((K, 3))
    Wk = np.zeros((K, 3))
    objk = np.full(K, -1, np.int64)
    want = np.zeros(6, np.bool_)             # no extras, no accumulation, no stack: E_k, W_k, obj_k per row
    sh_on = np.empty(K, np.bool_)
    sh_o = np.empty((K, 3), np.float32)
    sh_d = np.empty((K, 3), np.float32)
    sh_t = np.empty(K, np.float32)
    sh_c = np.empty((K, 3))
    alive = np.empty(K, np.bool_)
    live = np.empty(K, np.bool_)
    nx_o, nx_d, nx_beta, nx_p = (np.empty((K, 3)) for _ in range(4))
    nx_pdf = np.empty(K)
    nx_cnt = np.empty((K, 3), np.int32)
    nx_term = np.empty(K, np.bool_)
    try:
        _run(path._K.shade, K, k, ctx.sampler.seed, ctx._limits, o, d, np.arange(K, dtype=np.int64), beta,
             prev_pdf, prev_p, cnt, terminal, pix, idx, hit, t, prim, b1, b2, ctx.tri_p, ctx.tri_n, ctx.tri_ng,
             ctx.tri_mat, ctx.tri_obj, ctx._emissive, ctx._emission, ctx._mt, ctx._lt, ctx._sh, Ek, Wk, objk, want,
             _E3, _E3, _E3, _E1K, _E1I, 0, _E1B, sh_on, sh_o, sh_d, sh_t, sh_c, alive, live, nx_o, nx_d,
             nx_beta, nx_pdf, nx_p, nx_cnt, nx_term)
        FAST_CALLS[0] += 1
    except Exception as e:                    # an interface change in path.py's private kernel
        _FAST_BROKEN.append(f"FTV: path.py's fused kernel could not be used ({type(e).__name__}: {e}); "
                            "the numpy reference loops were used instead (slower, same estimator)")
        raise _FastUnavailable() from e
    m = np.flatnonzero(sh_on)
    if len(m):
        vis = ~ctx.tracer.occluded(sh_o[m], sh_d[m], sh_t[m])
        Ek[m[vis]] += sh_c[m[vis]]                              # D_k = contribution × visibility
    Lk = beta * Ek
    keep = np.flatnonzero(alive)
    nxt = dict(o=nx_o[keep], d=nx_d[keep], beta=nx_beta[keep], prev_pdf=nx_pdf[keep], prev_p=nx_p[keep],
               cnt=nx_cnt[keep], terminal=nx_term[keep], pix=pix[keep], idx=idx[keep], rows=S["rows"][sel][keep])
    return Lk, objk, nxt, keep


def _lights_in_front(ctx, S, hits, rows, camera):
    """(A,) bool: for the rays `rows`, an analytic emitter lies before the surface hit."""
    lf = np.zeros(len(S["rows"]), bool)
    if len(rows):
        t_surf = np.where(hits.hit[rows], hits.t[rows].astype(np.float64), np.inf)   # (A,) float64
        t_l, _, _ = ctx.lights.intersect(S["o"][rows], S["d"][rows], t_surf, camera=camera)
        lf[rows] = np.isfinite(t_l)
    return lf


def _cat(parts):
    keys = parts[0].keys()
    return {key: np.concatenate([q[key] for q in parts]) for key in keys}


def pt_rays_fast(ctx, o, d, prev_pdf, prev_p, pix, idx, k0, cnt, terminal, stop_first_remap=False, cel=None):
    """pt_rays on the fused kernel (same estimator and sampler dimensions 2 + 8k)."""
    st = ctx.settings
    N = len(o)
    L = np.zeros((N, 3))
    first_nt = np.ones(N, bool)
    S = dict(o=np.asarray(o, np.float64), d=np.asarray(d, np.float64), beta=np.ones((N, 3)),
             prev_pdf=np.asarray(prev_pdf, np.float64), prev_p=np.asarray(prev_p, np.float64),
             cnt=np.asarray(cnt, np.int32), terminal=np.asarray(terminal, bool), pix=np.asarray(pix, np.int64),
             idx=np.asarray(idx, np.int64), rows=np.arange(N), chain=np.ones(N, bool))
    remap = ctx.remap
    for k in range(k0, st.max_bounces + 2):
        A = len(S["rows"])
        if A == 0:
            break
        hits = ctx.tracer.intersect(S["o"].astype(np.float32), S["d"].astype(np.float32))
        stop = np.zeros(A, bool)
        first = stop_first_remap and k == k0
        if first or cel is not None:
            obj_hit = ctx.hit_objects(hits)
            rm = hits.hit & remap.is_remap(obj_hit)
            cand = rm & (True if first else S["chain"])
            lf = _lights_in_front(ctx, S, hits, np.flatnonzero(cand), k == 0)
            hit_rm = cand & ~lf
            if first:
                first_nt[S["rows"][hit_rm]] = False
                stop |= hit_rm
            if cel is not None:
                c = np.flatnonzero(hit_rm & S["chain"])
                if len(c):
                    sh = SurfaceHit(ctx, hits, c, S["o"][c], S["d"][c])
                    L[S["rows"][c]] += S["beta"][c] * cel(sh.p, sh.n, sh.ng, -S["d"][c], sh.obj)
                    stop[c] = True
        sel = np.flatnonzero(~stop)
        if len(sel) == 0:
            break
        Lk, _, nxt, keep = _shade(ctx, k, S, hits, sel)
        L[S["rows"][sel]] += Lk
        nxt["chain"] = S["chain"][sel][keep] & (nxt["prev_pdf"] == 0)
        S = nxt
    return L, first_nt


def trace_rays(ctx, o, d, prev_pdf, prev_p, pix, idx, k0, nd, ngl, ntr, terminal, stop_first_remap=False,
               cel=None):
    """PT from rays (o, d) leaving vertex k0 − 1 (see pt_rays), on the fused kernel when it can."""
    if fast_available(ctx):
        cnt = np.stack([nd, ngl, ntr], axis=1).astype(np.int32)
        try:
            return pt_rays_fast(ctx, o, d, prev_pdf, prev_p, pix, idx, k0, cnt, terminal, stop_first_remap, cel)
        except _FastUnavailable:
            pass
    return pt_rays(ctx, o, d, prev_pdf, prev_p, pix, idx, k0, nd, ngl, ntr, terminal, 2, stop_first_remap, cel)


def trace_eye_fast(ctx, pixel, index):
    """trace_eye on the fused kernel: non-target radiance (N, 3) and the vertices (no NEE skip of
    remapping emitters: callers use trace_eye when the scene has them)."""
    st = ctx.settings
    remap = ctx.remap
    N = len(pixel)
    L = np.zeros((N, 3))
    out = _EyeOut()
    o, d = path.camera_rays(ctx, pixel, index)
    S = dict(o=o, d=d, beta=np.ones((N, 3)), prev_pdf=np.zeros(N), prev_p=o.copy(), cnt=np.zeros((N, 3), np.int32),
             terminal=np.zeros(N, bool), pix=np.asarray(pixel, np.int64), idx=np.asarray(index, np.int64),
             rows=np.arange(N), chain=np.zeros(N, bool), cf=np.zeros((N, _NCF)), ci=np.zeros((N, _NCI), np.int64))

    def store_pt(r):
        if len(r):
            out.pt.append((S["pix"][r], S["idx"][r], S["cf"][r].copy(), S["ci"][r].copy()))

    for k in range(st.max_bounces + 2):
        A = len(S["rows"])
        if A == 0:
            break
        hits = ctx.tracer.intersect(S["o"].astype(np.float32), S["d"].astype(np.float32))
        obj_hit = ctx.hit_objects(hits)
        rm_surf = hits.hit & remap.is_remap(obj_hit)
        chain = S["chain"]
        lf = _lights_in_front(ctx, S, hits, np.flatnonzero(rm_surf | chain), k == 0)
        g_rm = rm_surf & ~lf                                       # reaches a remapping surface
        store_pt(np.flatnonzero(chain & ~g_rm))                    # 3c: a chain leaves toward a non-target
        parts = []
        sel = np.flatnonzero(~chain & ~g_rm)                       # non-target paths: one PT bounce
        if len(sel):
            Lk, _, nxt, _ = _shade(ctx, k, S, hits, sel)
            L[S["rows"][sel]] += Lk
            K = len(nxt["rows"])
            nxt.update(chain=np.zeros(K, bool), cf=np.zeros((K, _NCF)), ci=np.zeros((K, _NCI), np.int64))
            parts.append(nxt)
        sel = np.flatnonzero(g_rm)
        over = chain[sel] & S["terminal"][sel]                     # a chain past its glossy limit
        store_pt(sel[over])
        sel = sel[~over]
        if len(sel):
            sh = SurfaceHit(ctx, hits, sel, S["o"][sel], S["d"][sel])
            cnt = S["cnt"][sel]
            r3, cf3, ci3, bs3, _ = _classify(ctx, out, k, sh, -S["d"][sel], S["beta"][sel], S["pix"][sel],
                                             S["idx"][sel], S["terminal"][sel])
            if len(r3):
                ci3[:, _CI["nd"]] = cnt[r3, 0]
                ci3[:, _CI["ngl"]] = cnt[r3, 1]
                ci3[:, _CI["ntr"]] = cnt[r3, 2]
                nd3, ngl3, ntr3, term3 = _limits(st, k, bs3.kind, cnt[r3, 0], cnt[r3, 1], cnt[r3, 2])
                alive = (bs3.kind != KIND_NONE) & np.isfinite(bs3.weight).all(axis=1) & \
                    (np.max(bs3.weight, axis=1) > 0)
                kk = np.flatnonzero(alive)
                if len(kk):
                    p0 = cf3[kk, _CF["p"]]
                    wi = bs3.wi[kk]
                    rr = sel[r3[kk]]
                    parts.append(dict(
                        o=offset_origin(p0, sh.ng[r3[kk]], wi).astype(np.float64), d=wi,
                        beta=cf3[kk, _CF["atten"]] * bs3.weight[kk],
                        prev_pdf=np.where(bs3.delta[kk], 0.0, bs3.pdf[kk]), prev_p=p0,
                        cnt=np.stack([nd3[kk], ngl3[kk], ntr3[kk]], axis=1).astype(np.int32), terminal=term3[kk],
                        pix=S["pix"][rr], idx=S["idx"][rr], rows=S["rows"][rr], chain=np.ones(len(kk), bool),
                        cf=cf3[kk], ci=ci3[kk]))
        if not parts:
            break
        S = _cat(parts)
    else:
        store_pt(np.flatnonzero(S["chain"]))
    return L, out


# ------------------------------------------------------------------------------------------------
# State, accumulation, re-texturing
# ------------------------------------------------------------------------------------------------

@dataclass
class FTVState:
    """What `reapply` needs: every remapping vertex and the non-target image.

    width, height; counts (H·W,) int64 eye paths per pixel; nontarget (H·W, 3) float64 sums;
    per vertex, sorted by object (object o owns rows obj_start[o]:obj_start[o + 1]):
    pixel (V,) int32, obj (V,) int32, kind (V,) int8 (V_PPM, V_PT, V_EMIT), atten (V, 3)
    float32, radiance (V, 3) float32 (the converged estimate), y (V,) float64 its luminance;
    order (V,) int64: row r of the sorted table is row order[r] of the order vertices were found
    in; names: object names; info: counts of vertices, photons, passes.
    """
    width: int
    height: int
    counts: np.ndarray
    nontarget: np.ndarray
    pixel: np.ndarray
    obj: np.ndarray
    kind: np.ndarray
    atten: np.ndarray
    radiance: np.ndarray
    y: np.ndarray
    names: list
    order: np.ndarray = None
    obj_start: np.ndarray = None
    info: dict = field(default_factory=dict)
    # accumulate's per-object sums (n, 3) float64 and passes by remap record, for the radiance
    # they were made from: re-texturing after one object's ramp changed recomputes that object alone.
    contributions: dict = field(default_factory=dict, repr=False, compare=False)

    def sort(self):
        """Permute the vertex arrays so that each object's vertices are one slice."""
        self.contributions.clear()
        order = np.argsort(self.obj, kind="stable")
        for name in ("pixel", "obj", "kind", "atten", "radiance", "y"):
            if getattr(self, name) is not None:
                setattr(self, name, np.ascontiguousarray(getattr(self, name)[order]))
        self.order = order if self.order is None else self.order[order]
        self.obj_start = np.searchsorted(self.obj, np.arange(len(self.names) + 1))

    def set_radiance(self, rad_found_order: np.ndarray):
        """Set the radiance (V, 3), given in the order vertices were found in."""
        rad = np.take(np.asarray(rad_found_order, np.float64), self.order, axis=0)
        self.radiance = rad.astype(np.float32)
        self.y = np.maximum(luminance(rad), 0.0)
        self.contributions.clear()

    @property
    def nbytes(self) -> int:
        return int(sum(getattr(self, n).nbytes for n in ("counts", "nontarget", "pixel", "obj", "kind", "atten",
                                                           "radiance", "y", "order")))


def _frozen(a: np.ndarray) -> np.ndarray:
    """a, read-only: kept in FTVState.contributions and shared by the Results made from it."""
    a.flags.writeable = False
    return a


def accumulate(state: FTVState, remap: RemapTable, timings=None, stopped=False, warnings=None,
               nan_count=0) -> Result:
    """Phase 3: pixel = non-target + Σ attenuation · w · t(u) over the pixel's vertices / rays.

    The conversion is RemapTable's (Eq. 1, 2, 5: u_of_y, ramp_lookup, w = max(y, w_min)), fused
    into one numba kernel per object (native.ppm.retexture; tests check it against
    RemapTable.convert). Each object's sum and pass are kept in state.contributions by its remap
    record, so only objects whose record changed are re-textured; the passes are read-only
    arrays shared with earlier Results of the same state.
    """
    W, H = state.width, state.height
    n = W * H
    if state.obj_start is None:
        state.sort()
    cache = state.contributions
    nt_key = (id(state.nontarget), id(state.counts))
    if cache.get("NonTarget", (None,))[0] != nt_key:
        cnt = np.maximum(state.counts, 1).astype(np.float64)[:, None]
        cache["NonTarget"] = (nt_key, cnt, _frozen((state.nontarget / cnt).reshape(H, W, 3).astype(np.float32)))
    _, cnt, nt_pass = cache["NonTarget"]
    total = state.nontarget.copy()
    passes = {"NonTarget": nt_pass}
    for o, name in enumerate(state.names):
        a, b = int(state.obj_start[o]), int(state.obj_start[o + 1])
        if b <= a:
            continue
        key = (id(state.y), bool(remap.enabled[o]), np.asarray(remap.ramps[o]).tobytes(), remap.lookup[o],
               float(remap.y_min[o]), float(remap.y_max[o]), float(remap.w_min[o]))
        hit = cache.get(o)
        if hit is None or hit[0] != key:
            if remap.enabled[o]:
                v = ppm.retexture(state.pixel[a:b], state.y[a:b], state.atten[a:b], remap.ramps[o], remap.lookup[o],
                                  remap.y_min[o], remap.y_max[o], remap.w_min[o], n)
            else:
                # The object is no longer remapped: its vertices show their radiance unconverted.
                val = state.atten[a:b].astype(np.float64) * state.radiance[a:b]
                v = np.stack([np.bincount(state.pixel[a:b], weights=val[:, ch], minlength=n) for ch in range(3)],
                             axis=1)
            hit = cache[o] = (key, _frozen(v), _frozen((v / cnt).reshape(H, W, 3).astype(np.float32)))
        total += hit[1]
        passes[f"Remap {name}"] = hit[2]
    img = (total / cnt).reshape(H, W, 3)
    bad = ~np.isfinite(img)
    if bad.any():
        nan_count += int(bad.any(axis=2).sum())
        img[bad] = 0.0
    rgba = np.ones((H, W, 4), np.float32)
    rgba[..., :3] = img
    return Result(image=rgba, passes=passes, samples=int(state.counts.min()) if n else 0, stopped=stopped,
                  nan_count=nan_count, timings=dict(timings or {}), warnings=list(warnings or []), state=state)


def reapply(state: FTVState, objects) -> Result:
    """Re-texture an FTV render with changed ramps / y_min / y_max / w_min, without tracing.

    objects: list of native.scene.Object in the scene's order (the remapping set itself cannot
    change, §5.6: vertices keep the object they were classified to; an object whose remap is
    now disabled shows its vertices' radiance unconverted).
    """
    from ..scene import Scene, SceneError
    t0 = time.perf_counter()
    objs = list(objects)
    if len(objs) != len(state.names):
        raise SceneError(f"re-applying ramps needs {len(state.names)} objects (got {len(objs)})")
    checked = Scene(objects=objs)
    warnings = checked.validate()                  # repaired records (one-stop ramps) are new objects
    res = accumulate(state, RemapTable(checked.objects), warnings=warnings)
    res.timings["Re-texturing"] = time.perf_counter() - t0
    return res


# ------------------------------------------------------------------------------------------------
# The renderer
# ------------------------------------------------------------------------------------------------

def _object_diagonals(ctx) -> np.ndarray:
    """(O,) bounding-box diagonal of each object's triangles."""
    O = len(ctx.scene.objects)
    out = np.zeros(O)
    p = ctx.tri_p
    for o in range(O):
        m = ctx.tri_obj == o
        if m.any():
            q = p[m].reshape(-1, 3)
            out[o] = float(np.linalg.norm(q.max(axis=0) - q.min(axis=0)))
    return out


def _direct_light(ctx, p, ngs, ns, pixel, j):
    """One light sample per point (K,): Li max(ω·ns', 0) V / pdf, ω toward the light, zero unless
    ω is on the side of the oriented geometric normal ngs; ns' = ns turned to that side.
    p, ngs, ns: (K, 3) float32; pixel (K,) int64 the sampler's pixel, j the sample number.
    Returns (K, 3) float64."""
    K = len(p)
    p = np.asarray(p, np.float64)
    ngs = np.asarray(ngs, np.float64)
    ns = np.asarray(ns, np.float64)
    ns = ns * np.where(dot(ns, ngs) >= 0, 1.0, -1.0)[:, None]
    index = np.full(K, j, np.int64)
    u_sel = ctx.sampler.get1(pixel, index, 0).astype(np.float64)
    u2 = ctx.sampler.get2(pixel, index, 1).astype(np.float64)
    ls = ctx.lights.sample(p, u_sel, u2)
    cos_s = np.maximum(dot(ls.wi, ns), 0.0)
    ok = (ls.pdf > 0) & (dot(ls.wi, ngs) > 0) & (cos_s > 0) & (luminance(ls.Li) > 0)
    out = np.zeros((K, 3))
    m = np.flatnonzero(ok)
    if len(m):
        v = m[_shadow_test(ctx, p, ngs, ls, m)[1]]
        out[v] = ls.Li[v] * (cos_s[v] / ls.pdf[v])[:, None]
    return out


class _FTV:
    # Share of the progress bar per phase.
    F_EYE, F_PT, F_DIRECT, F_PHOTON = 0.15, 0.10, 0.05, 0.67

    def __init__(self, ctx, reporter, compile_seconds=0.0):
        self.ctx = ctx
        self.reporter = reporter
        self.st = ctx.settings
        # The path kernels' first compilation in this process (warmup.ensure, before the Context).
        self.timings = {"Compiling": float(compile_seconds)}
        self.stopped = False
        self.nan_count = 0
        self.warnings = []
        self.direct_n = None                    # samples per vertex of the NEE direct light, or None

    def report(self, frac, phase, step=0, steps=0, result=None) -> bool:
        if self.reporter(frac, phase, step, steps, result=result):
            self.stopped = True
        return self.stopped

    # -- phase 1 ---------------------------------------------------------------------------------
    def eye_phase(self, p0=0, p1=None):
        """The eye paths of pixels [p0, p1) (flat; default all): a cluster traces blocks apart,
        every path depending only on its pixel and number."""
        ctx, st = self.ctx, self.st
        s = ctx.scene
        n_img = s.width * s.height
        p1 = n_img if p1 is None else p1
        n_pix = p1 - p0
        rpp = st.ftv_rays_per_pixel
        total = n_pix * rpp
        self.counts = np.zeros(n_img, np.int64)
        self.nontarget = np.zeros((n_img, 3))
        block = _remap_emitters(ctx)
        cols = _columns(_PPM_COLUMNS), _columns(_PT_COLUMNS), _columns(_EMIT_COLUMNS)
        t0 = time.perf_counter()
        n_chunks = (total + EYE_CHUNK - 1) // EYE_CHUNK
        for c_i, c0 in enumerate(range(0, total, EYE_CHUNK)):
            c1 = min(total, c0 + EYE_CHUNK)
            j = np.arange(c0, c1, dtype=np.int64)
            pixel = p0 + j % n_pix                                # (N,) flat pixel, row 0 top
            index = (j // n_pix).astype(np.uint32)                # (N,) ray number in the pixel
            L = None
            if fast_available(ctx) and not block:
                try:
                    L, out = trace_eye_fast(ctx, pixel, index)
                except _FastUnavailable:
                    L = None
            if L is None:
                L, out = trace_eye(ctx, pixel, index, block)
            fin = np.isfinite(L).all(axis=1)
            if not fin.all():
                self.nan_count += int((~fin).sum())
                L[~fin] = 0.0
            for ch in range(3):
                self.nontarget[:, ch] += np.bincount(pixel, weights=L[:, ch], minlength=n_img)
            self.counts += np.bincount(pixel, minlength=n_img)
            # Rows so far scaled to the whole render (+ a chunk), to size the buffers once.
            for col, parts in zip(cols, (out.ppm, out.pt, out.emit)):
                col.add(parts, expect=(col.n + sum(len(q[0]) for q in parts)) * total // c1 + EYE_CHUNK)
            if self.report(self.F_EYE * (c_i + 1) / n_chunks, "FTV ray tracing", c_i + 1, n_chunks):
                break
        self._build_vertices(*cols)
        self.timings["Ray tracing"] = time.perf_counter() - t0

    def _build_vertices(self, ppm_cols, pt_cols, emit_cols):
        # Photon-mapping vertices.
        self.ppm_v = {name: ppm_cols.column(i) for i, (name, tail, _dt) in enumerate(_PPM_COLUMNS)
                      if tail is not None}
        # Path-tracing vertices.
        cf = pt_cols.column(2)
        ci = pt_cols.column(3)
        V = {"pix": pt_cols.column(0), "idx": pt_cols.column(1)}
        for key, sl in _CF.items():
            V[key] = cf[:, sl]
        for key, c in _CI.items():
            V[key] = ci[:, c]
        self.pt_v = V
        self.emit_v = {name: emit_cols.column(i) for i, (name, _tail, _dt) in enumerate(_EMIT_COLUMNS)}
        self.set_vertices(self.ppm_v, self.pt_v, self.emit_v)

    def set_vertices(self, ppm_v, pt_v, emit_v):
        """Take the remapping vertices (dicts of column arrays: photon-mapping, path-tracing,
        emission-only) and make the state's vertex table (a cluster client passes the blocks'
        vertices concatenated)."""
        self.ppm_v, self.pt_v, self.emit_v = ppm_v, pt_v, emit_v
        n1, n2, n3 = len(self.ppm_v["pix"]), len(self.pt_v["pix"]), len(self.emit_v["pix"])
        self.pt_num = np.zeros((n2, 3))
        self.pt_den = np.zeros(n2)
        self.pt_rounds = 0                      # rounds every PT vertex has had
        self.pt_rounds_v = np.zeros(n2, np.int64)  # per vertex (a stop can end a round part-way)
        self._rad = None                        # radiance buffer, reused by previews
        self._rho_pi = None                     # rho / pi of the PPM vertices, for the same
        # The state's vertex table: PPM rows, then PT rows, then emission-only rows.
        atten = np.concatenate([self.ppm_v["atten"], self.pt_v["atten"], self.emit_v["atten"]], dtype=np.float32,
                               casting="unsafe")
        bad = ~np.isfinite(atten).all(axis=1)
        if bad.any():
            self.nan_count += int(bad.sum())
            atten[bad] = 0.0
        V_all = n1 + n2 + n3
        self.state = FTVState(
            width=self.ctx.scene.width, height=self.ctx.scene.height, counts=self.counts,
            nontarget=self.nontarget,
            pixel=np.concatenate([self.ppm_v["pix"], self.pt_v["pix"], self.emit_v["pix"]], dtype=np.int32,
                                 casting="unsafe"),
            obj=np.concatenate([self.ppm_v["obj"], self.pt_v["obj"], self.emit_v["obj"]], dtype=np.int32,
                               casting="unsafe"),
            kind=np.concatenate([np.full(n1, V_PPM, np.int8), np.full(n2, V_PT, np.int8), np.full(n3, V_EMIT, np.int8)]),
            atten=atten, radiance=None, y=None, names=list(self.ctx.remap.names))
        self.state.sort()
        self.state.radiance = np.zeros((V_all, 3), np.float32)
        self.state.y = np.zeros(V_all)
        self.state.info.update(ppm_vertices=n1, pt_vertices=n2, emission_vertices=n3)

    # -- phase 2b: path-tracing vertices -----------------------------------------------------------
    def pt_phase(self):
        V = self.pt_v
        if len(V["pix"]) == 0 or self.stopped:
            return
        rpp = self.st.ftv_rays_per_pixel
        M = max(1, int(self.st.ftv_glossy_samples))
        # A stop check after building the vertex tables (up to ~1 s at 512²).
        if self.report(self.F_EYE, "FTV glossy vertices", 0, M):
            return
        self.pt_M = M
        block = _remap_emitters(self.ctx)
        t0 = time.perf_counter()
        K = len(V["pix"])
        for j in range(M):
            for a in range(0, K, CHUNK):
                b = min(K, a + CHUNK)
                sub = {key: v[a:b] for key, v in V.items()}
                c, nt = subpath_round(self.ctx, sub, j, M, block, rpp)
                fin = np.isfinite(c).all(axis=1)
                if not fin.all():
                    self.nan_count += int((~fin).sum())
                    c[~fin] = 0.0
                self.pt_num[a:b] += c
                self.pt_den[a:b] += nt
                self.pt_rounds_v[a:b] += 1
                # A stop check per chunk (a round over every vertex can take seconds); a round
                # stopped part-way counts for the vertices it reached (pt_rounds_v).
                if b < K and self.report(self.F_EYE + self.F_PT * (j + b / K) / M, "FTV glossy vertices", j, M):
                    break
            if self.stopped:
                break
            self.pt_rounds = j + 1
            if self.report(self.F_EYE + self.F_PT * (j + 1) / M, "FTV glossy vertices", j + 1, M):
                break
        self.timings["Glossy vertices (PT)"] = time.perf_counter() - t0
        self.state.info["pt_samples_per_vertex"] = self.pt_rounds

    # -- phase 2a': direct light by next-event estimation (optional) ----------------------------
    def direct_phase(self):
        """ftv_direct_samples > 0: the direct part of each photon-mapping vertex's irradiance by
        light sampling, E_d = mean_j Li max(ωj·ns, 0) V / pdf over ωj on the side of the vertex's
        oriented geometric normal (the quantity the photon deposits estimate, photons.py); the
        photons then skip their first hit (photons.trace skip_direct), so E = E_d + E_photons.
        Samples: the sampler's 'pixel' DIRECT_PIXEL_BASE + (pixel · rays per pixel + eye index) of
        the vertex's eye path, index = sample number: a stratified set per vertex that does not
        depend on the order the vertices were found in."""
        M = self.st.ftv_direct_samples
        Vp = self.ppm_v
        n1 = len(Vp["pix"])
        if M <= 0 or n1 == 0 or self.stopped:
            return
        ctx = self.ctx
        base = self.F_EYE + self.F_PT
        self.direct_sum = np.zeros((n1, 3))                      # (V, 3) float64 Σ_j Li cos V / pdf
        self.direct_n = np.zeros(n1, np.int64)                   # (V,) samples taken per vertex
        t0 = time.perf_counter()
        if not ctx.lights.has_lights:
            self.direct_n[:] = M
            return
        steps = M * ((n1 + CHUNK - 1) // CHUNK)
        step = 0
        for j in range(M):
            for a in range(0, n1, CHUNK):
                b = min(n1, a + CHUNK)
                key = Vp["pix"][a:b].astype(np.int64) * self.st.ftv_rays_per_pixel + Vp["idx"][a:b]
                self.direct_sum[a:b] += _direct_light(ctx, Vp["p"][a:b], Vp["ngs"][a:b], Vp["ns"][a:b],
                                                      key + DIRECT_PIXEL_BASE, j)
                self.direct_n[a:b] += 1
                step += 1
                if self.report(base + self.F_DIRECT * step / steps, "FTV direct light", j + 1, M):
                    break
            if self.stopped:
                break
        self.timings["Direct light (NEE)"] = time.perf_counter() - t0
        self.state.info["direct_samples_per_vertex"] = int(self.direct_n.min())

    # -- phase 2a: photons -------------------------------------------------------------------------
    def photon_phase(self):
        ctx, st = self.ctx, self.st
        Vp = self.ppm_v
        self.hp = None
        if len(Vp["pix"]) == 0 or self.stopped:
            return
        base = self.F_EYE + self.F_PT + self.F_DIRECT
        t0 = time.perf_counter()
        self.report(base, "Compiling")
        ppm.set_threads(st.threads)
        ppm.compile()
        self.timings["Compiling"] = self.timings.get("Compiling", 0.0) + time.perf_counter() - t0
        if self.stopped:
            return
        self.hp = self.hit_points()
        if not ctx.lights.has_lights:
            return
        deposit = self.deposit()
        n_ph, n_pass = st.ftv_photons, st.ftv_iterations
        # Small passes are traced several at a time (throughput); an interactive caller gets one
        # pass between stop checks (Reporter.interactive).
        interactive = getattr(self.reporter, "interactive", False)
        per_batch = 1 if interactive else max(1, PHOTON_BATCH // n_ph)
        t_trace = t_gather = t_preview = 0.0
        last_preview = time.perf_counter()
        done = 0
        while done < n_pass and not self.stopped:
            passes = np.arange(done, min(n_pass, done + per_batch))
            ta = time.perf_counter()
            pass_ids = np.repeat(passes, n_ph)
            photon_ids = np.tile(np.arange(n_ph, dtype=np.int64), len(passes))
            dep = photon_mod.trace(ctx, pass_ids, photon_ids, deposit, st.max_bounces,
                                   skip_direct=self.direct_n is not None)
            tb = time.perf_counter()
            t_trace += tb - ta
            # Stop checks: after tracing a batch (a stopped batch is dropped, never gathered),
            # between slices of a long gather (add_pass), and before a preview.
            if self.report(base + self.F_PHOTON * done / n_pass, "Photon pass", done, n_pass):
                break
            order = np.argsort(dep.pass_id, kind="stable")
            dep = dep.select(order)
            edges = np.searchsorted(dep.pass_id, np.append(passes, passes[-1] + 1))
            for q, pid in enumerate(passes):
                a, b = edges[q], edges[q + 1]
                tg = time.perf_counter()
                frac = base + self.F_PHOTON * done / n_pass
                whole = self.hp.add_pass(dep.pos[a:b], dep.ngs[a:b], dep.power[a:b], dep.obj[a:b], n_ph,
                                         should_stop=lambda: self.report(frac, "Photon pass", done, n_pass),
                                         slice_seconds=INTERACTIVE_SLICE_SECONDS if interactive else None)
                t_gather += time.perf_counter() - tg
                if not whole:
                    self.state.info["photon_pass_partial"] = True
                    break
                done = int(pid) + 1
                frac = base + self.F_PHOTON * done / n_pass
                preview = None
                if time.perf_counter() - last_preview >= getattr(self.reporter, "preview_seconds", 2.0) and done < n_pass:
                    if self.report(frac, "Photon pass", done, n_pass):
                        break
                    tp = time.perf_counter()
                    preview = self.result(check=lambda: self.report(frac, "Photon pass", done, n_pass))
                    last_preview = time.perf_counter()
                    t_preview += last_preview - tp
                    if preview is None:  # stopped between the radiance and the accumulation
                        break
                if self.report(frac, "Photon pass", done, n_pass, result=preview):
                    break
        self.timings["Photon tracing"] = t_trace
        self.timings["Photon gather"] = t_gather
        self.timings["Previews"] = t_preview
        self.state.info.update(photon_passes=done, photons_emitted=self.hp.emitted)

    def hit_points(self) -> ppm.HitPoints:
        """The photon-mapping vertices as PPM hit points with their initial radii."""
        ctx, st, Vp = self.ctx, self.st, self.ppm_v
        diag = _object_diagonals(ctx)
        rel = st.ftv_radius_relative if st.ftv_radius_relative > 0 else SPEC_BY_NAME["ftv_radius_relative"].default
        r0 = np.full(len(Vp["obj"]), st.ftv_radius) if st.ftv_radius > 0 else rel * diag[Vp["obj"]]
        r0 = np.maximum(r0, 1e-9)
        self.r0 = r0                                              # (V,) float64, for a cluster's workers
        self.state.info["initial_radius"] = float(np.median(r0))
        if not ctx.lights.has_lights:
            self.warnings.append("FTV: the scene has no lights, remapping objects receive no photons")
        return ppm.HitPoints(Vp["p"], Vp["ngs"], Vp["obj"], r0, st.ftv_alpha, st.ftv_radius_schedule)

    def deposit(self) -> np.ndarray:
        """(O,) bool: the objects photons are deposited on (those with photon-mapping vertices)."""
        deposit = np.zeros(len(self.ctx.scene.objects), bool)
        deposit[np.unique(self.ppm_v["obj"])] = True
        return deposit

    # -- phase 3 -----------------------------------------------------------------------------------
    def radiance(self):
        """Fill state.radiance / state.y from the current estimates."""
        s = self.state
        n1 = len(self.ppm_v["pix"])
        n2 = len(self.pt_v["pix"])
        # In place, into a buffer kept between calls (the final result after a stop and the
        # previews pay for this; fresh pages are slow here). Same arithmetic as
        # Le + rho / pi * E and (num + rounds * Le) / den.
        if self._rad is None or len(self._rad) != len(s.kind):
            self._rad = np.empty((len(s.kind), 3))
        rad = self._rad
        if n1:
            E = rad[:n1]
            if self.hp is not None:
                self.hp.flux_density(out=E)
            else:
                E[:] = 0.0
            if self.direct_n is not None:
                # E_d (next-event estimation) + the indirect irradiance from photons.
                E += self.direct_sum / np.maximum(self.direct_n, 1)[:, None]
            if self._rho_pi is None:
                self._rho_pi = self.ppm_v["rho"] / np.pi
            E *= self._rho_pi
            E += self.ppm_v["Le"]
        if n2:
            Le = self.pt_v["Le"]
            den = self.pt_den
            num = self.pt_rounds_v[:, None] * Le
            num += self.pt_num
            out = rad[n1:n1 + n2]
            out[:] = Le
            np.divide(num, den[:, None], out=out, where=den[:, None] > 0)
        rad[n1 + n2:] = self.emit_v["Le"]
        bad = ~np.isfinite(rad).all(axis=1)
        if bad.any():
            self.nan_count += int(bad.sum())
            rad[bad] = 0.0
        s.set_radiance(rad)

    def result(self, check=None) -> Result:
        """The image of the current estimates; None if check() (a stop check between the
        radiance and the accumulation, for previews) returns True."""
        self.radiance()
        if check is not None and check():
            return None
        for w in _FAST_BROKEN[:1]:
            if w not in self.warnings:
                self.warnings.append(w)
        return accumulate(self.state, self.ctx.remap, self.timings, self.stopped, self.warnings, self.nan_count)

    def run(self) -> Result:
        self.eye_phase()
        self.pt_phase()
        self.direct_phase()
        self.photon_phase()
        t0 = time.perf_counter()
        self.report(0.98, "Accumulation")
        res = self.result()
        res.timings["Accumulation"] = time.perf_counter() - t0
        self.report(1.0, "Accumulation", 1, 1, result=res)
        res.stopped = self.stopped
        return res


def render_ftv(scene, settings, reporter):
    seconds = warmup.ensure(reporter)
    ctx = path.Context(scene, settings, reporter=reporter)
    try:
        return _FTV(ctx, reporter, seconds).run()
    finally:
        ctx.close()


def independent_photon_passes(ctx, hp: ppm.HitPoints, deposit, passes, n_photons: int, skip_direct: bool) -> None:
    """Photon passes `passes` (ascending pass numbers) gathered into PROBABILISTIC hit points as
    pass_index (independent passes: what a cluster worker runs for a block of passes; the same
    photons and gather as _FTV.photon_phase, without its stop checks and previews)."""
    passes = np.asarray(passes, np.int64)
    per_batch = max(1, PHOTON_BATCH // n_photons)
    for c in range(0, len(passes), per_batch):
        batch = passes[c:c + per_batch]
        dep = photon_mod.trace(ctx, np.repeat(batch, n_photons), np.tile(np.arange(n_photons, dtype=np.int64),
                               len(batch)), deposit, ctx.settings.max_bounces, skip_direct=skip_direct)
        dep = dep.select(np.argsort(dep.pass_id, kind="stable"))
        edges = np.searchsorted(dep.pass_id, np.append(batch, batch[-1] + 1))
        for q, pid in enumerate(batch):
            a, b = edges[q], edges[q + 1]
            hp.add_pass(dep.pos[a:b], dep.ngs[a:b], dep.power[a:b], dep.obj[a:b], n_photons, pass_index=int(pid))
