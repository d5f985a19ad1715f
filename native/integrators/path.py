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

Implementation: `drive` is the one path tracer (Mitsuba 3's path.cpp loop, as a wavefront): per
bounce an embree query (tracer.intersect, which releases the GIL), one fused numba kernel
(kernels/path.py: emission + MIS, hit attributes, light sampling, BSDF evaluation for NEE, BSDF
sampling, Russian roulette, bounce limits, shadow and continuation rays), the shadow rays, and
the compaction to the surviving rays. Its loop state is the kernels' named records
(kernels/state.py: Rays, Hits, Bounce, Terms, Scene), allocated here. Where the terms go is a
sink (PathRecord vertices, PT's sum, ACP's stacks, or a forward sum per path for FTV); a caller's
`on_bounce` hook sees rays that ended at a remapping surface (ray flags) and may add rays: FTV's
classification, CEL, and sub-paths that stop at their first remapping hit are such hooks.
"""
from __future__ import annotations

import numpy as np

from .. import bsdfs, camera as cameras, film as films, kernels
from ..bsdfs import KIND_DIFFUSE, KIND_GLOSSY, KIND_NONE, KIND_TRANSMISSION  # noqa: F401 (re-exported)
from ..geometry import normalize
from ..image_io import luminance
from ..kernels import path as path_kernels
from ..kernels import remap as remap_kernels
from ..kernels import state
from ..kernels.sched import run as _run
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
        self.materials = bsdfs.MaterialTable(scene.materials)
        self.lights = LightSet(scene, self.materials.emission)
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
        self.limits = np.array([st.max_bounces, st.diffuse_bounces, st.glossy_bounces, st.transmission_bounces,
                                st.rr_depth], np.int64)
        self._packed = (np.ascontiguousarray(self.emissive_mat, np.bool_),
                        np.ascontiguousarray(self.materials.emission, np.float64).reshape(-1, 3),
                        self.materials.packed(), self.lights.packed())
        self._camera = None

    def arrays(self, skip_remap_emitters: bool = False) -> state.Scene:
        """The kernels' Scene record (kernels/state.py) with the current remapping objects."""
        emissive, emission, mt, lt = self._packed
        return state.Scene(self.tri_p, self.tri_n, self.tri_ng, self.tri_mat, self.tri_obj, emissive, emission, mt,
                           lt, np.ascontiguousarray(self.remap.enabled, np.bool_), bool(skip_remap_emitters),
                           self.limits)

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


# -- the records (kernels/state.py), allocated here -----------------------------------------------

def new_rays(n: int) -> state.Rays:
    """An uninitialised wavefront of n rays (dtypes as state.Rays states)."""
    return state.Rays(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3), np.float32), np.empty((n, 3), np.float32),
                      np.empty((n, 3)), np.empty(n), np.empty((n, 3)), np.empty((n, 3), np.int32),
                      np.empty(n, np.bool_), np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, np.int64),
                      np.empty(n, np.int8))


def start_rays(o, d, pix, idx, prev_pdf=None, prev_p=None, cnt=None, terminal=None, flags=0) -> state.Rays:
    """A wavefront of paths 0..N−1 starting with rays (o, d) (N, 3): throughput 1; prev_pdf (N,)
    the rays' BSDF pdf (default 0: camera or delta), prev_p (N, 3) their origin (default o),
    cnt (N, 3) bounce counters (default 0), terminal (N,) (default False), flags (int8)."""
    N = len(o)
    r = new_rays(N)
    r.o[:] = o
    r.d[:] = d
    r.o32[:] = o
    r.d32[:] = d
    r.beta[:] = 1.0
    r.prev_pdf[:] = 0.0 if prev_pdf is None else prev_pdf
    r.prev_p[:] = o if prev_p is None else prev_p
    r.cnt[:] = 0 if cnt is None else cnt
    r.terminal[:] = False if terminal is None else terminal
    r.pix[:] = pix
    r.idx[:] = idx
    r.row[:] = np.arange(N)
    r.flags[:] = flags
    return r


def camera_wavefront(ctx, pixel, index, flags=0) -> state.Rays:
    """The camera rays of paths (pixel, index) as a wavefront."""
    o, d = camera_rays(ctx, pixel, index)
    return start_rays(o, d, pixel, index, flags=flags)


def select_rays(rays: state.Rays, rows) -> state.Rays:
    """The rays `rows` of a wavefront (copies)."""
    return state.Rays(*(np.ascontiguousarray(f[rows]) for f in rays))


def concat_rays(parts) -> state.Rays:
    parts = [p for p in parts if p is not None]
    if len(parts) == 1:
        return parts[0]
    return state.Rays(*(np.concatenate(f) for f in zip(*parts)))


def bounce_outputs(n: int) -> state.Bounce:
    """Uninitialised outputs of one bounce for n rays (dtypes as state.Bounce states)."""
    return state.Bounce(np.empty(n, np.bool_), np.empty((n, 3), np.float32), np.empty((n, 3), np.float32),
                        np.empty(n, np.float32), np.empty((n, 3)), np.empty(n, np.bool_), np.empty((n, 3)),
                        np.empty((n, 3)), np.empty((n, 3)), np.empty(n), np.empty((n, 3)), np.empty((n, 3), np.int32),
                        np.empty(n, np.bool_), np.empty(n, np.bool_), np.empty(n, np.int8))


def continuation(rays: state.Rays, out: state.Bounce, keep, flags=None) -> state.Rays:
    """The next wavefront: the continuation rays `out` of rays[keep] (K,) (flags: theirs, or this int8)."""
    nxt = new_rays(len(keep))
    path_kernels.gather(np.ascontiguousarray(keep, np.int64), rays, out, nxt, 0)
    if flags is not None:
        nxt.flags[:] = flags
    return nxt


def hits_record(h) -> state.Hits:
    """A tracer.Hits as the kernels' state.Hits (the dtypes it states)."""
    if isinstance(h, state.Hits):
        return h
    return state.Hits(np.ascontiguousarray(h.hit, np.bool_), np.ascontiguousarray(h.t, np.float32),
                      np.ascontiguousarray(h.prim, np.int64), np.ascontiguousarray(h.b1, np.float32),
                      np.ascontiguousarray(h.b2, np.float32))


_NONE3 = np.zeros((0, 3))
_NONE_KIND = np.zeros(0, np.int8)
_NONE_INT = np.zeros(0, np.int64)
_NONE_BOOL = np.zeros(0, np.bool_)


def terms_record(E, W=_NONE3, obj=_NONE_INT, depth=_NONE_INT, stride=0, extras=None, accumulate=False,
                 stack=False) -> state.Terms:
    ex = extras or {}
    want = np.array([w in ex for w in ("n", "wi", "light_wi", "kind")] + [accumulate, stack], np.bool_)
    return state.Terms(E, W, obj, depth, int(stride), ex.get("n", _NONE3), ex.get("wi", _NONE3),
                       ex.get("light_wi", _NONE3), ex.get("kind", _NONE_KIND), want)


# -- where a bounce's terms go --------------------------------------------------------------------

class RecordSink:
    """trace(): E_k, D_k, W_k, obj_k and the extras of every vertex into a PathRecord."""

    def __init__(self, rec, want):
        self.rec, self.want = rec, want

    def vertex(self, k):
        rec, N = self.rec, self.rec.N
        E, self.D, W, obj = rec.add_vertex()                 # (N, 3) float64 zeros; (N,) −1
        self.ex = {w: (np.zeros((N, 3)) if w in ("n", "wi", "light_wi", "direct") else np.zeros(N, np.int8)
                       if w == "kind" else np.zeros(N, bool)) for w in self.want}
        for w in self.want:
            rec.extras[w].append(self.ex[w])
        self.terms = terms_record(E, W, obj, extras=self.ex)
        return self.terms

    def visibility(self, rows, occluded, rays, out):
        # Rows without a counted light sample keep D_k = 0 (and "direct" = 0, "light_vis" False).
        ex = self.ex
        path_kernels.apply_visibility(rows, occluded, rays, out.sh_c, self.terms, self.D, "light_vis" in ex,
                                      ex.get("light_vis", _NONE_BOOL), "direct" in ex, ex.get("direct", _NONE3))

    def bounce_done(self, k, rays, out):
        pass


class SumSink(RecordSink):
    """radiance(): L (N, 3) += β_k ⊙ (E_k + D_k), in the kernels."""

    def __init__(self, N):
        self.L = np.zeros((N, 3))                             # (N, 3) float64 radiance so far
        self.D, self.ex = self.L, {}
        self.terms = terms_record(self.L, accumulate=True)

    def vertex(self, k):
        return self.terms


class StackSink:
    """radiance_acp(): ACP's per-path stacks of levels (see radiance_acp), folded by `result`."""

    def __init__(self, ctx, N):
        # Level l of path R at row l·N + R (level-major: level 0 of all paths is one block, as PT's
        # L); l = 0 the eye, then one per remapping vertex, and a path has at most max_bounces + 2
        # vertices. Reused between calls: every row read is written first.
        n_lv = ctx.settings.max_bounces + 3
        buf = getattr(ctx, "_stack", None)
        if buf is None or buf[0].shape[0] < N * n_lv:
            buf = ctx._stack = (np.empty((N * n_lv, 3)), np.empty((N * n_lv, 3)),  # P, T (L·N, 3) float64
                                np.empty(N * n_lv, np.int64), np.empty(N, np.int64))  # objects (L·N,), depth (N,)
        self.terms = terms_record(buf[0][:N * n_lv], buf[1][:N * n_lv], buf[2][:N * n_lv], buf[3][:N], stride=N,
                                  stack=True)
        self.ctx, self.N = ctx, N

    def vertex(self, k):
        return self.terms

    def visibility(self, rows, occluded, rays, out):
        path_kernels.apply_visibility_stack(rows, occluded, rays, out.sh_c, self.terms)

    def bounce_done(self, k, rays, out):
        pass

    def result(self):
        L = np.empty((self.N, 3))
        if self.N:
            _run(remap_kernels.unwind, self.N, self.terms, self.ctx.remap.record, L)
        return L


class ForwardSink(RecordSink):
    """For a caller's own path loop (FTV, CEL, sub-paths): per bounce E_k + D_k of each path,
    added to L (N, 3) with the path's throughput β: L += β ⊙ (E_k + D_k) for the rays the kernel
    traced (state.TRACED); rays that ended at an event add nothing."""

    def __init__(self, N):
        self.N = N
        self.L = np.zeros((N, 3))
        self.E, self.D, self.W = np.zeros((3, N, 3))
        self.obj = np.full(N, -1, np.int64)
        self.ex = {}
        self.terms = terms_record(self.E, self.W, self.obj)

    def vertex(self, k):
        self.E[:] = 0.0
        self.D[:] = 0.0
        return self.terms

    def bounce_done(self, k, rays, out):
        m = np.flatnonzero(out.event == state.TRACED)
        rows = rays.row[m]
        self.L[rows] += rays.beta[m] * (self.E[rows] + self.D[rows])


# -- the driver -----------------------------------------------------------------------------------

def drive(ctx: Context, rays: state.Rays, sink, k0: int = 0, scene: state.Scene | None = None, on_bounce=None,
          on_next=None):
    """The path tracer: bounces k0, k0 + 1, ... of the wavefront `rays` until no ray is left or
    the bounce limit (max_bounces + 2 vertices) is reached.

    sink: where the terms go (RecordSink, SumSink, StackSink, ForwardSink). scene: the kernels'
    Scene record (default ctx.arrays()). on_bounce(k, rays, hits, out) -> state.Rays or None: after
    the kernel and the shadow rays of bounce k, sees the rays that ended at an event
    (out.event) and may add rays to the next wavefront. on_next(k, rays): may change the next
    wavefront's flags. Returns the wavefront left when the bounce limit was reached (None when
    every path ended before)."""
    scene = scene or ctx.arrays()
    tracer, seed = ctx.tracer, ctx.sampler.seed
    for k in range(k0, ctx.settings.max_bounces + 2):
        terms = sink.vertex(k)
        A = len(rays.row)
        if A == 0:
            return None
        # The closest surface (embree), then everything up to the next rays in one kernel.
        hits = hits_record(tracer.intersect(rays.o32, rays.d32))
        out = bounce_outputs(A)
        _run(path_kernels.shade, A, k, seed, scene, rays, hits, terms, out)
        # Shadow rays of the next-event estimates (D_k = contribution × visibility).
        m = np.flatnonzero(out.sh_on)
        if len(m):
            sink.visibility(m, np.ascontiguousarray(tracer.occluded(out.sh_o[m], out.sh_d[m], out.sh_t[m]), np.bool_),
                            rays, out)
        sink.bounce_done(k, rays, out)
        extra = on_bounce(k, rays, hits, out) if on_bounce is not None else None
        if extra is not None and len(extra.row) == 0:
            extra = None
        if extra is None and not out.live.any():
            return None
        # Compact to the surviving paths and their continuation rays.
        rays = concat_rays([continuation(rays, out, np.flatnonzero(out.alive)), extra])
        if on_next is not None:
            on_next(k, rays)
    return rays


def camera_rays(ctx: Context, pixel: np.ndarray, index: np.ndarray):
    """Camera rays for flat pixel ids (N,) (row 0 = top) and sample indices (N,).

    Returns o, d (N, 3) float64 (float32-rounded values, as camera.generate_rays gives): the pixel
    position from film.filter_offsets of the sampler's dimensions 0-1, the ray from
    camera.generate_rays (both in one kernel, native/kernels/path.py)."""
    s = ctx.scene
    view, table = ctx.camera_setup()
    pixel = np.ascontiguousarray(pixel, np.int64).reshape(-1)
    index = np.ascontiguousarray(index).reshape(-1).astype(np.int64)
    N = len(pixel)
    o = np.empty((N, 3))
    d = np.empty((N, 3))
    if N:
        _run(path_kernels.camera_rays, N, ctx.sampler.seed, pixel, index, np.array([s.width, s.height], np.int64),
             table, view, o, d)
    return o, d


def trace(ctx: Context, pixel: np.ndarray, index: np.ndarray, want=(), scratch=False) -> PathRecord:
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
    drive(ctx, camera_wavefront(ctx, pixel, index), RecordSink(rec, want))
    return rec


def radiance(ctx: Context, pixel: np.ndarray, index: np.ndarray) -> np.ndarray:
    """L_0 (N, 3) of N camera paths: trace(...).sweep() without the record.

    The same paths, samples and terms; the kernel adds β_k ⊙ (E_k + D_k) as it goes (β_k = Π_{j<k}
    W_j, the throughput the path carries to vertex k), which is the sweep's sum
    E_0 + D_0 + W_0 (E_1 + D_1 + W_1 (...)) expanded: equal up to float rounding (~1e-16 relative),
    with no per-vertex (N, 3) arrays to clear, fill and read back.
    """
    pixel, index = _paths(pixel, index)
    sink = SumSink(len(pixel))
    drive(ctx, camera_wavefront(ctx, pixel, index), sink)
    return sink.L


STACK_MAX_BOUNCES = RECORD_CAPACITY     # radiance_acp's stacks up to here; beyond, ACP sweeps a PathRecord


def radiance_acp(ctx: Context, pixel: np.ndarray, index: np.ndarray) -> np.ndarray:
    """ACP's estimates L_0 (N, 3) of N camera paths: trace(...).sweep(ctx.remap) without the record.

    The same paths, samples and terms (the same Russian roulette on the path's whole throughput);
    instead of E_k, D_k, W_k of every vertex, each path keeps a stack of levels, the eye and one
    per remapping vertex it reached: the level's partial sum Σ T_k ⊙ (E_k + D_k) of the vertices
    from its own up to the next remapping vertex, T_k the throughput from the level's vertex. When
    the paths end, kernels.remap.unwind folds the levels back, innermost first, L = P + T ⊙ L and
    Eq. 1, 2, 5 at each level's vertex: PathRecord.sweep's conversion at every remapping vertex,
    equal up to float rounding, with PT's memory traffic (path.radiance) instead of the record's.
    Needs max_bounces ≤ STACK_MAX_BOUNCES (acp.estimate falls back to the record beyond)."""
    pixel, index = _paths(pixel, index)
    sink = StackSink(ctx, len(pixel))
    drive(ctx, camera_wavefront(ctx, pixel, index), sink)
    return sink.result()


def _paths(pixel, index):
    return (np.ascontiguousarray(pixel, np.int64).reshape(-1),
            np.ascontiguousarray(index).reshape(-1).astype(np.int64))
