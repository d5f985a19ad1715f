"""Photon emission from every emitter of a LightSet, and photon tracing through the scene.

Used by FTV (paper §5.2 phase 2) to estimate the radiance at remapping vertices by progressive
photon mapping (native/ppm.py). The per-photon work is numba kernels (native/kernels/photons.py,
run under kernels/sched.py); this module allocates their records and traces each bounce's rays
with embree between two kernel calls, as integrators/driver.py does for camera paths.

Emission (`emit_pass`; kernels/photons.emit, an operation of the lights: kernels/lights.sample_le,
each light type's sample_le in native/kernels/light_types.py): an emitter is chosen ∝ its power (LightSet.pmf), then a position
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

Guided emission (`guide`, native/photon_guide.py): the same sample_le of emission uniforms
drawn from a learned mixture density p(u) over their unit cube, and β divided by p(u).

Tracing (`trace`, kernels/photons.py's `scatter` per bounce): photons travel through the whole
scene. Analytic emitters (area lights, sphere lights) absorb a photon that hits them, as they
end a camera path in the path tracer. At every surface hit on a deposit object with a diffuse
lobe the photon is recorded (position, oriented geometric normal, power, object); then the BSDF
is sampled with ωo = the direction the photon came from.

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
the program runs (kernels/photons.scatter, kernels/shaded.material_at): its normal is the shading
normal, its colours tint the closure, and where its Alpha lets light through the photon goes on
unchanged (after its deposit: the deposit is the flux arriving at the surface, which an eye
vertex there gathers whole, weighted by Alpha: kernels/ftv.classify). A Mix Shader of two shaders scatters
by the closure the path tracer sets up there (both sides merged where shading/mix_pairs allows:
each photon's weight is then f / pdf of the whole mixture, where one side per hit would give the
chosen side's alone; both are unbiased, the merged one has no variance from the side choice).
Constant materials run no program.

Russian roulette at every scatter keeps photon powers near constant: survival
q = min(1, max(β_new) / max(β_old)), survivors divided by q (as pbrt's SPPM does).
Paths are cut after `max_bounces` scatterings.
"""
from __future__ import annotations

import numpy as np

from .integrators.driver import hits_record
from .kernels import photons as photon_kernels
from .kernels.photons import PASS_PIXEL_BASE, PhotonBounce, Photons, PhotonTargets
from .photon_guide import UNIFORM_TABLE
from .kernels.sched import run as _run
from .kernels.wavefront import compact_photons
from .shading.hit import MAX_MIX_CHAIN


class PhotonBatch:
    """Emitted photons. o, d: (N, 3) float64 origin and unit direction; power: (N, 3) float64;
    spot: (N,) int64, the spot light whose cone factor applies at the first hit (−1: none)."""
    __slots__ = ("o", "d", "power", "spot")

    def __init__(self, o, d, power, spot):
        self.o, self.d, self.power, self.spot = o, d, power, spot


class Deposits:
    """Photons recorded on deposit surfaces. pos, ngs: (K, 3) float32 (ngs: geometric normal
    turned toward the side the photon arrived from); power: (K, 3) float32; obj: (K,) int32
    object id; pass_id: (K,) int32 the photon pass of each record; photon: (K,) int64 the photon's
    number in its pass."""
    __slots__ = ("pos", "ngs", "power", "obj", "pass_id", "photon")

    def __init__(self, pos, ngs, power, obj, pass_id, photon):
        self.pos, self.ngs, self.power, self.obj, self.pass_id, self.photon = pos, ngs, power, obj, pass_id, photon

    @classmethod
    def empty(cls):
        z3 = np.zeros((0, 3), np.float32)
        return cls(z3, z3.copy(), z3.copy(), np.zeros(0, np.int32), np.zeros(0, np.int32), np.zeros(0, np.int64))

    def select(self, mask):
        return Deposits(*(getattr(self, f)[mask] for f in Deposits.__slots__))

    def __len__(self):
        return len(self.obj)


def new_photons(n: int) -> Photons:
    """An uninitialised wavefront of n photons (dtypes as kernels/photons.Photons states)."""
    return Photons(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3), np.float32), np.empty((n, 3), np.float32),
                   np.empty((n, 3)), np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, np.int32),
                   np.empty(n, np.int64))


def bounce_outputs(n: int) -> PhotonBounce:
    """Uninitialised outputs of one photon bounce for n photons."""
    return PhotonBounce(np.empty(n, np.bool_), np.empty((n, 3), np.float32), np.empty((n, 3), np.float32),
                        np.empty((n, 3), np.float32), np.empty(n, np.int32), np.empty(n, np.bool_))


def emitted(ctx, pass_ids: np.ndarray, photon_ids: np.ndarray, guide=None):
    """The photons numbered photon_ids (N,) of passes pass_ids (N,), emitted by ctx's lights with
    ctx's sampler (kernels/photons.emit) from guide (a kernels/photons.EmissionGuide; None: the
    uniform emission): (Photons, alive (N,) bool: the photon carries power, cell (N,) int32 its
    guide cell)."""
    pass_ids = np.asarray(pass_ids).reshape(-1)
    N = len(pass_ids)
    ph = new_photons(N)
    ph.pix[:] = PASS_PIXEL_BASE + pass_ids.astype(np.int64)
    ph.idx[:] = np.asarray(photon_ids).reshape(-1).astype(np.uint32)
    ph.pass_id[:] = pass_ids
    alive = np.zeros(N, np.bool_)
    cell = np.zeros(N, np.int32)
    if N and ctx.lights.has_lights:
        _run(photon_kernels.emit, N, ctx.sampler.seed, ctx.lights.packed(), UNIFORM_TABLE if guide is None else guide,
             ph, alive, cell)
    else:
        for f in (ph.o, ph.o32, ph.beta):
            f[:] = 0.0
        ph.d[:], ph.d32[:], ph.spot[:] = (0.0, 0.0, 1.0), (0.0, 0.0, 1.0), -1
    return ph, alive, cell


def emit_pass(ctx, pass_ids: np.ndarray, photon_ids: np.ndarray, guide=None) -> PhotonBatch:
    """Emit photons numbered photon_ids (N,) of passes pass_ids (N,) with ctx's sampler."""
    ph, _, _ = emitted(ctx, pass_ids, photon_ids, guide)
    return PhotonBatch(ph.o, ph.d, ph.beta, ph.spot)


def _select(ph: Photons, rows: np.ndarray) -> Photons:
    """The photons rows (K,) int64 of ph, in a new wavefront (kernels/wavefront.compact_photons)."""
    out = new_photons(len(rows))
    _run(compact_photons, len(rows), rows, ph, out)
    return out


def deposit_materials(has_diffuse: np.ndarray, shaders: tuple) -> np.ndarray:
    """(R,) bool: material-table rows whose hits may have a diffuse lobe, where photons are
    recorded: has_diffuse (R,) bool, or'ed over a varying material's variant rows shaders[8] and,
    for a Mix Shader of two shaders (shaders[17]: its sides' materials), over its sides' (which
    its hits set up, kernels/shaded.material_at; its own row is only the constant reduction, whose
    factor is the socket's value: a side it drops may be the diffuse one)."""
    out = np.array(has_diffuse, np.bool_)
    rows, mixes = shaders[8], shaders[17]           # (M, 2, ROUGH_BINS), (M, 2) int64, −1 unused
    for m in np.flatnonzero(shaders[5][:len(rows)]):
        r = rows[m][rows[m] >= 0]
        out[m] |= bool(has_diffuse[r].any()) if len(r) else False
    for _ in range(MAX_MIX_CHAIN):                  # nested Mix Shaders: their sides' sides
        for m in np.flatnonzero(mixes[:, 0] >= 0):
            out[m] |= out[mixes[m, 0]] | out[mixes[m, 1]]
    return out


def trace(ctx, pass_ids: np.ndarray, photon_ids: np.ndarray, deposit_obj: np.ndarray,
          max_bounces: int, skip_direct: bool = False, guide=None, cells_out=None) -> Deposits:
    """Emit and trace photons (pass_ids, photon_ids: (N,) int); record them on objects where
    deposit_obj (O,) bool is set and the material has a diffuse lobe. skip_direct: no records at
    a photon's first hit (the direct light, which the caller estimates by next-event estimation).

    guide: the emission (kernels/photons.EmissionGuide, None: uniform); cells_out: optional (N,)
    int32 array, filled with each photon's guide cell.

    ctx: a native.integrators.path.Context (tracer, materials, lights, sampler, triangle arrays).
    Deposits come bounce by bounce, in photon order within a bounce (trace_steps in one piece)."""
    steps = trace_steps(ctx, pass_ids, photon_ids, deposit_obj, max_bounces, skip_direct, guide=guide,
                        cells_out=cells_out)
    try:
        while True:
            next(steps)
    except StopIteration as e:
        return e.value


def trace_steps(ctx, pass_ids: np.ndarray, photon_ids: np.ndarray, deposit_obj: np.ndarray,
                max_bounces: int, skip_direct: bool = False, chunk: int | None = None, guide=None,
                cells_out=None):
    """`trace` as a generator of FTV's step/stop protocol (integrators/ftv/steps.py): the photons
    in consecutive chunks of `chunk` (None: all at once), a stop check (yield None) after each
    bounce of a chunk; sent True, the photons are dropped and None returned.

    The deposits are those of `trace` in its order, whatever the chunk: a photon's samples depend
    only on its pass and number (sampler pixel PASS_PIXEL_BASE + pass, index the number), each
    photon writes only its own rows, and the chunks' records of a bounce are concatenated in
    chunk order, the bounces in order (bounce by bounce, photon order within a bounce)."""
    pass_ids = np.asarray(pass_ids).reshape(-1)
    photon_ids = np.asarray(photon_ids).reshape(-1)
    N = len(pass_ids)
    step = N if not chunk else int(chunk)
    scene = ctx.arrays()
    targets = PhotonTargets(np.ascontiguousarray(deposit_obj, np.bool_),
                            deposit_materials(ctx.materials.has_diffuse, scene.shaders), bool(skip_direct))
    by_bounce = [[] for _ in range(max_bounces + 1)]       # per bounce, the chunks' Deposits in chunk order
    for a in range(0, N, max(step, 1)):
        ph, alive, cell = emitted(ctx, pass_ids[a:a + step], photon_ids[a:a + step], guide)
        if cells_out is not None:
            cells_out[a:a + step] = cell
        ph = _select(ph, np.flatnonzero(alive))
        for bounce in range(max_bounces + 1):
            if len(ph.idx) == 0:
                break
            ph = bounce_photons(ctx, scene, targets, ph, bounce, max_bounces, by_bounce[bounce])
            if (yield None):
                return None
    parts = [d for per in by_bounce for d in per]
    if not parts:
        return Deposits.empty()
    return Deposits(*(np.concatenate([getattr(x, f) for x in parts]) for f in Deposits.__slots__))


def bounce_photons(ctx, scene, targets: PhotonTargets, ph: Photons, bounce: int, max_bounces: int,
                   out_parts: list) -> Photons:
    """Bounce `bounce` of the photons ph: their rays traced by embree, then kernels/photons.scatter;
    the records (Deposits, photon order) appended to out_parts. Returns the photons that go on."""
    A = len(ph.idx)
    hits = hits_record(ctx.tracer.intersect(ph.o32, ph.d32))
    out, nxt = bounce_outputs(A), new_photons(A)
    nxt.pix[:], nxt.idx[:], nxt.pass_id[:] = ph.pix, ph.idx, ph.pass_id
    _run(photon_kernels.scatter, A, bounce, bounce == max_bounces, ctx.sampler.seed, scene, targets, ph, hits, out,
         nxt)
    m = np.flatnonzero(out.on)
    if len(m):
        out_parts.append(Deposits(out.pos[m], out.ngs[m], out.power[m], out.obj[m], ph.pass_id[m],
                                  ph.idx[m].astype(np.int64)))
    return _select(nxt, np.flatnonzero(out.alive))
