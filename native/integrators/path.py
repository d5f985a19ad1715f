"""The shared path-tracing kernel: wavefront over a chunk of camera paths, per-vertex terms kept.

A path's estimate is summed from its far end back to the eye (paper Eq. 4 at every vertex):

    L_k = E_k + D_k + W_k · L_{k+1}

E_k: emission arriving at vertex k−1 along its sampled ray (its MIS weight against NEE applied),
i.e. Le of the surface or light that ray found; D_k: next-event estimate at vertex k (MIS
weighted); W_k: f |cos| / p of the sampled continuation (Russian roulette included). Storing the
per-vertex terms and sweeping backwards once lets ACP replace L_k by w · t(u) at vertices on
remapping objects (§4) with no change to the tracing: PT is the same sweep without conversion.

Conventions: vertex 0 is the camera ray's first hit; E_0 is what the camera ray sees directly.
Bounce limits follow Cycles: a vertex reached after the limit only collects emission.
Camera rays do not see lights whose Visibility > Camera is off (per light, Light.visible_camera);
reflected and refracted rays see every light.

Implementation: driver.drive is the one path tracer (Mitsuba 3's path.cpp loop, as a wavefront):
per bounce an embree query (tracer.intersect, which releases the GIL), one fused numba kernel
(kernels/path.py: emission + MIS, hit attributes, light sampling, BSDF evaluation for NEE, BSDF
sampling, Russian roulette, bounce limits, shadow and continuation rays), the shadow rays, and
the compaction to the surviving rays, on the kernels' named records (kernels/state.py). trace,
radiance and radiance_acp are drive with a RecordSink, a SumSink and a StackSink.
"""
from __future__ import annotations

import numpy as np

from .. import albedo, bsdfs, camera as cameras, film as films, kernels
from ..bsdfs import KIND_DIFFUSE, KIND_GLOSSY, KIND_NONE, KIND_TRANSMISSION  # noqa: F401 (re-exported)
from ..geometry import normalize
from ..shading import hit as shading_hit
from ..image_io import luminance
from ..kernels import holdout as holdout_kernels
from ..kernels import path as path_kernels
from ..kernels import remap as remap_kernels
from ..kernels import state
from ..kernels.sched import run as _run
from .driver import (RecordSink, StackSink, SumSink, camera_rays, camera_wavefront, drive, hits_record,  # noqa: F401
                     transparency)
from ..lights import LightSet
from ..remap import RemapTable
from ..sampler import Sampler
from ..tracer import Tracer

EXTRAS = ("n", "wi", "light_wi", "kind", "light_vis", "direct")
RECORD_CAPACITY = 64                     # vertices kept in PathRecord's buffer (the rest: own arrays)


class Context:
    """Everything the kernel needs that does not change during a render.

    reporter: the render's progress reporter (the integrators run warmup.ensure(reporter) first,
    so a process's first render reports "Compiling" before anything else).
    """

    def __init__(self, scene, settings, tracer: Tracer | None = None, reporter=None):
        kernels.set_threads(settings.threads)
        self.scene = scene
        self.settings = settings
        self.tracer = tracer or Tracer(scene.positions, settings.threads)
        # Materials with per-hit shader programs add white variant rows (native/shading/hit.py).
        mats, rows, em_var = shading_hit.variants(scene.materials, scene.shading)
        self.materials = bsdfs.MaterialTable(mats)
        self.lights = LightSet(scene, self.materials.emission)
        # Ē of each material-table row's glossy lobe (Multiscatter GGX conductors; 1 otherwise),
        # with which a per-hit base colour re-weights the lobe (kernels/shaded.tint_lobes).
        e_avg = np.ones(len(mats))
        for r, mat in enumerate(mats):
            if mat.glossy_distribution == "MULTI_GGX" and mat.glossy_fresnel == "CONDUCTOR":
                e_avg[r] = albedo.ggx_E_row(float(mat.glossy_alpha))[1]
        self._shaders = shading_hit.pack(scene.shading, rows, em_var, mats, len(scene.positions), e_avg,
                                         albedo.sheen_hit_tables())
        self.remap = RemapTable(scene.objects)
        self.sampler = Sampler(settings.seed)
        p = np.ascontiguousarray(scene.positions, np.float64).reshape(-1, 3, 3)
        # Per triangle (T, 3) geometric normals; (T, 3, 3) corners for interpolation.
        self.tri_p = p
        e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        self.tri_ng = np.ascontiguousarray(normalize(np.cross(e1, e2))) if len(p) else np.zeros((0, 3))
        self.tri_n = np.ascontiguousarray(scene.normals, np.float64).reshape(-1, 3, 3)
        self.tri_mat = np.ascontiguousarray(scene.material_id, np.int64)
        self.tri_obj = np.ascontiguousarray(scene.object_id, np.int64)
        # Does any light show its shape to camera rays (Blender's Visibility > Camera)? The kernels
        # decide per light (LightSet.visible_camera); this summary is kept for other integrators.
        self.camera_sees_lights = any(lt.visible_camera for lt in scene.lights)
        self.emissive_mat = luminance(self.materials.emission) > 0 if len(self.materials.emission) \
            else np.zeros(0, bool)
        st = settings
        # Surfaces rays may pass through (Alpha, Transparent BSDF) and Cycles' Transparent limit.
        sh = scene.shading
        self.pass_through = np.array(sh.passable()
                                     + [False] * (len(mats) - len(sh.programs)), np.bool_)[:len(mats)] \
            if sh is not None else np.zeros(len(mats), np.bool_)                  # (M',) per table row
        self.transparent = bool(self.pass_through.any())
        self.limits = np.array([st.max_bounces, st.diffuse_bounces, st.glossy_bounces, st.transmission_bounces,
                                st.rr_depth, sh.transparent_max if sh is not None else 8,
                                int(bool(scene.film_transparent)), holdout_kernels.glass_limit(scene.film_transparent, scene.film_transparent_glass)], np.int64)
        # Does a camera path's transparency (kernels/holdout.py) reach the image's alpha?
        self.held = np.array([bool(o.holdout) for o in scene.objects], np.bool_)     # (O,) held-out objects
        self.alpha = bool(scene.film_transparent) or bool((self.materials.holdout > 0).any()) or bool(self.held.any())
        self._packed = (np.ascontiguousarray(self.emissive_mat, np.bool_),
                        np.ascontiguousarray(self.materials.emission, np.float64).reshape(-1, 3),
                        self.materials.packed(), self.lights.packed())
        self._camera = None

    def arrays(self, skip_remap_emitters: bool = False) -> state.Scene:
        """The kernels' Scene record (kernels/state.py) with the current remapping objects."""
        emissive, emission, mt, lt = self._packed
        return state.Scene(self.tri_p, self.tri_n, self.tri_ng, self.tri_mat, self.tri_obj, emissive, emission, mt,
                           lt, np.ascontiguousarray(self.remap.enabled, np.bool_), bool(skip_remap_emitters),
                           self.limits, self._shaders, self.held)

    def camera_setup(self):
        """(view (8, 3) float64: the view frame's top-left corner, right and down edges, the
        camera-to-world rotation (3 rows), position, (perspective, clip start, 0); the filter
        table (1024,)), computed on first use (camera.frame / camera_to_world, film.filter_table)."""
        if self._camera is None:
            s, st = self.scene, self.settings
            f = cameras.frame(s.camera, s.width, s.height, s.pixel_aspect)
            rot, pos = cameras.camera_to_world(s.camera)
            view = np.zeros((8, 3))
            view[0], view[1], view[2] = f[3], f[0] - f[3], f[2] - f[3]
            view[3:6] = rot
            view[6] = pos
            view[7, :2] = (1.0 if s.camera.type == "PERSP" else 0.0, float(s.camera.clip_start))
            table = np.ascontiguousarray(films.filter_table(st.filter_type, st.filter_width), np.float64)
            self._camera = (view, table)
        return self._camera

    def hit_objects(self, hits) -> np.ndarray:
        """(N,) int64 object id of each ray's hit, −1 where it missed (a scene may have no triangle)."""
        if len(self.tri_obj) == 0:
            return np.full(len(hits.hit), -1, np.int64)
        return np.where(hits.hit, self.tri_obj[np.maximum(hits.prim, 0)], -1)

    def close(self):
        self.tracer.close()


class SurfaceHit:
    """Hit records of K rays. p, n, ng: (K, 3) float64; mat, obj, prim: (K,) int64.
    hits: a tracer.Hits or a state.Hits record; rows (K,) the rays among them."""
    __slots__ = ("p", "n", "ng", "mat", "obj", "prim")

    def __init__(self, ctx: Context, hits, rows, o=None, d=None):
        rows = np.ascontiguousarray(rows, np.int64).reshape(-1)
        prim = hits.prim[rows]
        K = len(rows)
        self.p = np.empty((K, 3))
        self.n = np.empty((K, 3))
        self.ng = np.empty((K, 3))
        if K:
            _run(path_kernels.surface_hits, K, rows, hits_record(hits), ctx.arrays(), self.p, self.n, self.ng)
        self.mat = ctx.tri_mat[prim]
        self.obj = ctx.tri_obj[prim]
        self.prim = prim


_NO_REMAP = RemapTable([])              # the sweep kernel's remap arguments when nothing converts
_NO_OBJS = np.zeros((0, 0), np.int64)


class PathRecord:
    """Per-vertex terms of N paths, depth-major lists (one entry per vertex k).

    E, D, W: lists of (N, 3) float64; obj: list of (N,) int64 object id of vertex k (−1: none);
    extras: dict of per-vertex lists that methods asked for (see `trace`).

    `trace` keeps E, D, W of the first vertices as views of one (K, 3, N, 3) buffer, so that
    `sweep()` without conversion is one kernel over it (as long as the lists still hold those
    views; in-place edits of them are fine).
    """

    def __init__(self, N, capacity=0, buf=None):
        self.N = N
        self.E, self.D, self.W, self.obj = [], [], [], []
        self.extras = {}
        # (K, 3, N, 3) float64: E, D, W of vertex k are _buf[k, 0..2], zeroed when the vertex is
        # added (np.zeros would clear all K vertices of a reused heap block on every trace).
        # `buf`: a caller's reusable block of at least that shape (trace(..., scratch=True)).
        if buf is not None:
            self._buf = buf[:capacity, :, :N]
        else:
            self._buf = np.empty((capacity, 3, N, 3)) if capacity else None

    def add_vertex(self):
        """Append zero E, D, W (N, 3) and obj (N,) = −1 for the next vertex; returns them."""
        k = len(self.E)
        if self._buf is not None and k < len(self._buf):
            self._buf[k] = 0.0
            Ek, Dk, Wk = self._buf[k]
        else:
            Ek, Dk, Wk = np.zeros((3, self.N, 3))
        objk = np.full(self.N, -1, np.int64)
        self.E.append(Ek)
        self.D.append(Dk)
        self.W.append(Wk)
        self.obj.append(objk)
        return Ek, Dk, Wk, objk

    def _buffered(self) -> bool:
        K = len(self.E)
        if self._buf is None or K > len(self._buf) or not (len(self.D) == len(self.W) == K):
            return False
        b = self._buf
        return all(self.E[k] is not None and self.E[k].base is b and self.D[k].base is b and self.W[k].base is b
                   and self.E[k].ctypes.data == b[k, 0].ctypes.data and self.D[k].ctypes.data == b[k, 1].ctypes.data
                   and self.W[k].ctypes.data == b[k, 2].ctypes.data for k in range(K))

    def sweep(self, convert=None) -> np.ndarray:
        """Sum the terms from the far end back to the eye: L_k = E_k + D_k + W_k L_{k+1}.

        convert(k, L_k, obj_k) -> L_k', applied at each vertex after its sum; or a RemapTable: ACP's
        Eq. 1, 2, 5 at the vertices on its remapping objects (§4), in one numba kernel.
        Returns L_0 (N, 3). (E of the vertex after the last is folded into the last E.)
        """
        K = len(self.E)
        table = convert if isinstance(convert, RemapTable) else None
        if (convert is None or table is not None) and K and self._buffered():
            # The same sums in one kernel; with a RemapTable, ACP's Eq. 1, 2, 5 in it too.
            L = np.empty((self.N, 3))
            r = table if table is not None else _NO_REMAP
            objs = np.ascontiguousarray(np.stack(self.obj[:K]), np.int64) if table is not None else _NO_OBJS
            _run(remap_kernels.sweep, self.N, self._buf, K, table is not None, objs, r.record, L)
            return L
        if table is not None:
            convert = lambda k, L, obj: table.convert_where(L, obj)  # noqa: E731
        L = np.zeros((self.N, 3))
        for k in range(K - 1, -1, -1):
            L = self.E[k] + self.D[k] + self.W[k] * L
            if convert is not None:
                L = convert(k, L, self.obj[k])
        return L


def mis_power(a, b):
    """Power heuristic weight of a against b (both pdfs, (N,)); 1 where b is 0."""
    a2, b2 = a * a, b * b
    return np.divide(a2, a2 + b2, out=np.ones_like(a), where=(a2 + b2) > 0)


def trace(ctx: Context, pixel: np.ndarray, index: np.ndarray, want=(), scratch=False, T=None) -> PathRecord:
    """Trace N camera paths; return their per-vertex terms.

    scratch: keep E, D, W in the Context's reusable buffer instead of a fresh one (a fresh 47 MB
    block per 65 536-path chunk costs its page faults every time): the record is then valid only
    until the next scratch trace on this Context (ACP sweeps it at once).

    want: extra per-vertex quantities to record, for the comparison methods:
      "n"      — (N, 3) shading normal at vertex k,
      "wi"     — (N, 3) the BSDF-sampled direction leaving vertex k,
      "light_wi" — (N, 3) the NEE direction at vertex k and "light_vis" (N,) its visibility,
      "direct" — (N, 3) the NEE estimate D_k alone (direct light at k),
      "kind"   — (N,) int8 lobe kind sampled at k.
    T: (N,) float64 the paths' transparency is added to (driver.transparency), or None; so in
    radiance and radiance_acp.
    """
    want = tuple(want)
    for w in want:
        if w not in EXTRAS:
            raise ValueError(f"unknown extra '{w}' (expected some of {EXTRAS})")
    pixel, index = _paths(pixel, index)
    N = len(pixel)
    cap = min(ctx.settings.max_bounces + 2, RECORD_CAPACITY)
    buf = None
    if scratch:
        buf = getattr(ctx, "_scratch", None)
        if buf is None or buf.shape[0] < cap or buf.shape[2] < N:
            buf = ctx._scratch = np.empty((cap, 3, N, 3))               # (K, 3, N, 3) float64
    rec = PathRecord(N, capacity=cap, buf=buf)
    for w in want:
        rec.extras[w] = []
    drive(ctx, camera_wavefront(ctx, pixel, index), RecordSink(rec, want, T))
    return rec


def radiance(ctx: Context, pixel: np.ndarray, index: np.ndarray, T=None) -> np.ndarray:
    """L_0 (N, 3) of N camera paths: trace(...).sweep() without the record.

    The same paths, samples and terms; the kernel adds β_k ⊙ (E_k + D_k) as it goes (β_k = Π_{j<k}
    W_j, the throughput the path carries to vertex k), which is the sweep's sum
    E_0 + D_0 + W_0 (E_1 + D_1 + W_1 (...)) expanded: equal up to float rounding (~1e-16 relative),
    with no per-vertex (N, 3) arrays to clear, fill and read back.
    """
    pixel, index = _paths(pixel, index)
    sink = SumSink(len(pixel), T)
    drive(ctx, camera_wavefront(ctx, pixel, index), sink)
    return sink.L


STACK_MAX_BOUNCES = RECORD_CAPACITY     # radiance_acp's stacks up to here; beyond, ACP sweeps a PathRecord


def radiance_acp(ctx: Context, pixel: np.ndarray, index: np.ndarray, T=None) -> np.ndarray:
    """ACP's estimates L_0 (N, 3) of N camera paths: trace(...).sweep(ctx.remap) without the record.

    The same paths, samples and terms (the same Russian roulette on the path's whole throughput);
    instead of E_k, D_k, W_k of every vertex, each path keeps a stack of levels, the eye and one
    per remapping vertex it reached: the level's partial sum Σ T_k ⊙ (E_k + D_k) of the vertices
    from its own up to the next remapping vertex, T_k the throughput from the level's vertex. When
    the paths end, kernels.acp_stack.unwind folds the levels back, innermost first, L = P + T ⊙ L and
    Eq. 1, 2, 5 at each level's vertex: PathRecord.sweep's conversion at every remapping vertex,
    equal up to float rounding, with PT's memory traffic (path.radiance) instead of the record's.
    Needs max_bounces ≤ STACK_MAX_BOUNCES (acp.estimate falls back to the record beyond)."""
    pixel, index = _paths(pixel, index)
    sink = StackSink(ctx, len(pixel), T)
    drive(ctx, camera_wavefront(ctx, pixel, index), sink)
    return sink.result()


def _paths(pixel, index):
    return (np.ascontiguousarray(pixel, np.int64).reshape(-1),
            np.ascontiguousarray(index).reshape(-1).astype(np.int64))
