"""Photon emission from every emitter of a LightSet, and photon tracing through the scene.

Used by FTV (paper §5.2 phase 2) to estimate the radiance at remapping vertices by progressive
photon mapping (native/ppm.py). Everything is vectorised over photons.

Emission (`emit`, an operation of the lights: LightSet.sample_le, each light type's sample_le in
native/kernels/light_types.py): an emitter is chosen ∝ its power (LightSet.pmf), then a position
and a direction; the photon's power is β = Le |cos θ| / (p_sel · pdf_pos · pdf_dir)
(../shared/notes/ppm-and-tests.md), so that Σ β / N_emitted is an unbiased estimate of the flux:

  point, r = 0    origin the centre, direction uniform on the sphere: β = 4π I / p_sel (I = P/4π).
  point, r > 0    uniform point on the sphere, cosine direction about its normal:
                  β = L · 4π r² · π / p_sel (= P / p_sel). Soft falloff (Cycles: a disk facing the
                  shading point) is emitted as the sphere: same far field; near the light the
                  irradiance differs by d² / (d² + r²) (an approximation, documented).
  spot            as the point light, times Cycles' cone factor smoothstep(...) evaluated for the
                  direction from the light centre to the photon's FIRST surface hit (that is the
                  direction NEE evaluates it for, so it is exact for r > 0 too); r = 0 samples
                  directions uniformly inside the cone cos θ ≥ cos(size/2) only.
  sun             a disk perpendicular to the sun direction, of the scene's bounding radius R
                  (widened for an angular sun so tilted rays still cover the scene), just outside
                  the bounding sphere; delta: β = S π R² / p_sel; angle > 0: direction uniform in
                  the cone, β = L cos · π R_d² · 2π (1 − cos θmax) / p_sel.
  area rect/disk  uniform point, cosine direction about local −Z (one-sided): β = L π A / p_sel.
  emissive tris   a triangle ∝ area × luminance, uniform point, a side with probability ½,
                  cosine direction: β = Le · 2π / (p_sel · p_tri / A_tri) (two-sided).
  world           direction ω uniform on the sphere, origin on the disk of radius R facing ω
                  outside the bounding sphere: β = L · 4π · π R² / p_sel.

Tracing (`trace`): photons travel through the whole scene. Analytic emitters (area lights,
sphere lights) absorb a photon that hits them, as they end a camera path in the path tracer. At
every surface hit on a deposit object with a diffuse lobe the photon is recorded (position,
oriented geometric normal, power, object); then the BSDF is sampled with ωo = the direction the
photon came from.

The adjoint. Our BSDFs follow Cycles: refraction has no 1/η² radiance scaling, i.e. f(ωo, ωi) is
the BSDF of *basic* radiance L/η² (f_basic = f_phys · η_i² / η_o²). Evaluated with ωo toward the
light side and ωi the new direction, that same function is the physical flux-transport kernel:
f_basic(ωo = prev, ωi = new) = f_phys(prev → new). So photons use the closure as it is, with no η
factor, and carry physical flux; a deposit in air (η = 1) then estimates exactly the radiance
our path tracer computes (remapping vertices are assumed to sit in air). Shading normals make
the adjoint differ by Veach's factor |ωo·ns| |ωi·ng| / (|ωo·ng| |ωi·ns|), applied at every
scatter (clamped to MAX_SHADING_FACTOR), and a deposit is weighted by max(ωi·ns, 0) / |ωi·ng|
so that the gathered density estimates ∫ f Li |ωi·ns| dωi as the path tracer does.
Approximation: the Principled dielectric layer's diffuse weight (1 − F(ωo)) is not reciprocal;
photons apply it at their arrival direction instead of their departure direction (a few percent
at most, away from grazing angles).

Per-hit materials (native/shading/hit.py): at every hit on a material with a varying program
the program runs (`hit_materials`, kernels/shaded.material_at): its normal is the shading normal,
its colours tint the closure, and where its Alpha lets light through the photon goes on
unchanged (after its deposit: the deposit is the flux arriving at the surface, which an eye
vertex there, made with probability Alpha, gathers whole).

Russian roulette at every scatter keeps photon powers near constant: survival
q = min(1, max(β_new) / max(β_old)), survivors divided by q (as pbrt's SPPM does).
Paths are cut after `max_bounces` scatterings.
"""
from __future__ import annotations

import numpy as np

from . import bsdfs
from .bsdfs import KIND_NONE
from .geometry import dot, normalize
from .image_io import luminance
from .kernels import shaded
from .kernels.sched import run as _run
from .tracer import offset_origin

MAX_SHADING_FACTOR = 10.0
# Sampler dimensions of a photon: emission uses 0..5, bounce b uses EMIT_DIMS + DIMS_PER_BOUNCE·b.
EMIT_DIMS = 8
DIMS_PER_BOUNCE = 4
_D_SEL, _D_POS, _D_DIR, _D_EXTRA, _D_TRI = 0, 1, 3, 5, 6
_D_LOBE, _D_BSDF, _D_RR = 0, 1, 3
# The sampler's "pixel" of photon pass k (far from any image pixel index).
PASS_PIXEL_BASE = 1 << 30
# The sampler dimension of a per-hit material's choices (Alpha, variant rows) at bounce b:
# SHADER_DIM_BASE + b, past any bounce's own dimensions.
SHADER_DIM_BASE = 1 << 20


class PhotonBatch:
    """Emitted photons. o, d: (N, 3) float64 origin and unit direction; power: (N, 3) float64;
    spot: (N,) int64, the spot light whose cone factor applies at the first hit (−1: none)."""
    __slots__ = ("o", "d", "power", "spot")

    def __init__(self, o, d, power, spot):
        self.o, self.d, self.power, self.spot = o, d, power, spot


class Deposits:
    """Photons recorded on deposit surfaces. pos, ngs: (K, 3) float32 (ngs: geometric normal
    turned toward the side the photon arrived from); power: (K, 3) float32; obj: (K,) int32
    object id; pass_id: (K,) int32 the photon pass of each record."""
    __slots__ = ("pos", "ngs", "power", "obj", "pass_id")

    def __init__(self, pos, ngs, power, obj, pass_id):
        self.pos, self.ngs, self.power, self.obj, self.pass_id = pos, ngs, power, obj, pass_id

    @classmethod
    def empty(cls):
        z3 = np.zeros((0, 3), np.float32)
        return cls(z3, z3.copy(), z3.copy(), np.zeros(0, np.int32), np.zeros(0, np.int32))

    def select(self, mask):
        return Deposits(self.pos[mask], self.ngs[mask], self.power[mask], self.obj[mask], self.pass_id[mask])

    def __len__(self):
        return len(self.obj)


def emit(lights, u_sel: np.ndarray, u_pos: np.ndarray, u_dir: np.ndarray, u_extra: np.ndarray,
         u_tri: np.ndarray) -> PhotonBatch:
    """Emit N photons from `lights` (a LightSet: LightSet.sample_le, each light type's SampleLe).
    u_sel, u_extra (the side of an emissive triangle), u_tri: (N,); u_pos, u_dir: (N, 2)."""
    return PhotonBatch(*lights.sample_le(u_sel, u_pos, u_dir, u_extra, u_tri))


def emit_pass(ctx, pass_ids: np.ndarray, photon_ids: np.ndarray) -> PhotonBatch:
    """Emit photons numbered photon_ids (N,) of passes pass_ids (N,) with ctx's sampler."""
    P = PASS_PIXEL_BASE + pass_ids.astype(np.int64)
    I = photon_ids.astype(np.uint32)
    s = ctx.sampler
    return emit(ctx.lights, s.get1(P, I, _D_SEL), s.get2(P, I, _D_POS), s.get2(P, I, _D_DIR),
                s.get1(P, I, _D_EXTRA), s.get1(P, I, _D_TRI))


def deposit_materials(ctx) -> np.ndarray:
    """(M,) bool: materials whose hits may have a diffuse lobe (a varying material's variant rows
    included), where photons are recorded."""
    has = ctx.materials.has_diffuse
    rows = ctx.arrays().shaders[8]                                   # (M, 2, ROUGH_BINS) int64, −1 unused
    M = len(rows)
    out = has[:M].copy()
    for m in range(M):
        r = rows[m][rows[m] >= 0]
        out[m] |= bool(has[r].any()) if len(r) else False
    return out


def hit_materials(ctx, prim, b1, b2, p, ns, ng, wo, P, I, bounce):
    """The materials of photon hits (prim (N,) int64, b1, b2 (N,) barycentrics, p, ns, ng, wo
    (N, 3) float64; sampler pixel P, index I (N,) at `bounce`): through (N,) bool, row (N,) int64
    (the material-table row to set up), ns (N, 3) the shading normal, tint (N, 9) float64 or None
    where every hit's material is constant."""
    sh = ctx.arrays().shaders
    mat = ctx.tri_mat[prim]
    N = len(prim)
    if not sh[5][mat].any():
        return np.zeros(N, bool), mat, ns, None
    u = ctx.sampler.get1(P, I, SHADER_DIM_BASE + bounce).astype(np.float64)
    through, row = np.empty(N, np.bool_), np.empty(N, np.int64)
    n_out, tint = np.empty((N, 3)), np.empty((N, 9))
    f64 = lambda a: np.ascontiguousarray(a, np.float64)  # noqa: E731
    _run(shaded.photon_materials, N, sh, ctx.tri_mat, np.ascontiguousarray(prim, np.int64),
         np.ascontiguousarray(b1, np.float32), np.ascontiguousarray(b2, np.float32), f64(p), f64(ns), f64(ng), f64(wo),
         u, through, row, n_out, tint)
    return through, row, n_out, tint


def trace(ctx, pass_ids: np.ndarray, photon_ids: np.ndarray, deposit_obj: np.ndarray,
          max_bounces: int, skip_direct: bool = False) -> Deposits:
    """Emit and trace photons (pass_ids, photon_ids: (N,) int); record them on objects where
    deposit_obj (O,) bool is set and the material has a diffuse lobe. skip_direct: no records at
    a photon's first hit (the direct light, which the caller estimates by next-event estimation).

    ctx: a native.integrators.path.Context (tracer, materials, lights, sampler, triangle arrays).
    """
    batch = emit_pass(ctx, pass_ids, photon_ids)
    live = np.nonzero(luminance(batch.power) > 0)[0]
    o, d, beta = batch.o[live], batch.d[live], batch.power[live]
    spot = batch.spot[live]
    P = PASS_PIXEL_BASE + pass_ids[live].astype(np.int64)
    I = photon_ids[live].astype(np.uint32)
    pid = pass_ids[live].astype(np.int32)
    out = []
    has_diffuse = deposit_materials(ctx)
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
        through, row, ns, tint = hit_materials(ctx, prim, hits.b1[rows], hits.b2[rows], p, ns, ng, wo, P[rows],
                                               I[rows], bounce)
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
                                pid[rows[m]]))
        if bounce == max_bounces:
            break

        # Scatter: sample the closure seen from where the photon came (see the module docstring).
        cl = bsdfs.Closure(ctx.materials, row, ns, ng, wo)
        if tint is not None:
            shaded.tint_closure(cl.diffuse, cl.glossy, cl.glass, cl.g_ms, tint, ctx.arrays().shaders[16][row])
        dim = EMIT_DIMS + DIMS_PER_BOUNCE * bounce
        Pr, Ir = P[rows], I[rows]
        bs = cl.sample(ctx.sampler.get1(Pr, Ir, dim + _D_LOBE).astype(np.float64),
                       ctx.sampler.get2(Pr, Ir, dim + _D_BSDF).astype(np.float64))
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
        u_rr = ctx.sampler.get1(Pr, Ir, dim + _D_RR).astype(np.float64)
        alive = (bs.kind != KIND_NONE) & (u_rr < q) & np.isfinite(bnew).all(axis=1) & (q > 0)
        # Transparent hits: the photon goes on unchanged.
        alive |= through
        bnew[through] = b[through]
        q[through] = 1.0
        wi[through] = -wo[through]
        keep = np.nonzero(alive)[0]
        beta = bnew[keep] / q[keep, None]
        o = offset_origin(p[keep], np.where(through[keep, None], ng[keep], cl.ng[keep]), wi[keep]).astype(np.float64)
        d = wi[keep]
        P, I, pid = Pr[keep], Ir[keep], pid[rows[keep]]
        spot = np.full(len(keep), -1, np.int64)
    if not out:
        return Deposits.empty()
    return Deposits(*(np.concatenate([getattr(x, f) for x in out]) for f in Deposits.__slots__))
