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

Implementation: each bounce is one fused numba kernel (native/kernels/path.py: emission + MIS,
hit attributes, light selection and sampling, BSDF evaluation for NEE, BSDF sampling, Russian
roulette, bounce limits, shadow and continuation rays) between the embree queries
(tracer.intersect / occluded, which release the GIL); the kernel calls the same scalar BSDF, light
and sampler functions as bsdfs.Closure, lights.LightSet and sampler.Sampler.
"""
from __future__ import annotations

import numpy as np

from .. import bsdfs, camera as cameras, film as films, kernels
from ..bsdfs import KIND_DIFFUSE, KIND_GLOSSY, KIND_NONE, KIND_TRANSMISSION  # noqa: F401 (re-exported)
from ..geometry import normalize
from ..shading import hit as shading_hit
from ..image_io import luminance
from ..kernels import path as _K
from ..kernels.sched import run as _run
from ..lights import LightSet
from ..remap import RemapTable
from ..sampler import Sampler
from ..tracer import Tracer

# Sampler dimensions: 0-1 pixel filter; then DIMS_PER_BOUNCE per vertex.
DIMS_PER_BOUNCE = _K.DIMS_PER_BOUNCE
_D_LIGHT_SEL, _D_LIGHT_POS, _D_LOBE, _D_BSDF, _D_RR = (_K.D_LIGHT_SEL, _K.D_LIGHT_POS, _K.D_LOBE, _K.D_BSDF,
                                                        _K.D_RR)
_EXTRAS = ("n", "wi", "light_wi", "kind", "light_vis", "direct")
_RECORD_CAPACITY = 64                    # vertices kept in PathRecord's buffer (the rest: own arrays)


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
        self._sh = shading_hit.pack(scene.shading, rows, em_var, mats, len(scene.positions))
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
        self._emissive = np.ascontiguousarray(self.emissive_mat, np.bool_)
        self._emission = np.ascontiguousarray(self.materials.emission, np.float64).reshape(-1, 3)
        self._mt = self.materials.packed()
        self._lt = self.lights.packed()
        st = settings
        self._limits = np.array([st.max_bounces, st.diffuse_bounces, st.glossy_bounces, st.transmission_bounces,
                                 st.rr_depth], np.int64)
        self._camera = None

    def camera_setup(self):
        """(frame3 (3, 3): top-left corner, right and down edges of the view frame; rot (3, 3);
        pos (3,); perspective; clip_start; filter table (1024,)), computed on first use
        (camera.frame / camera_to_world, film.filter_table)."""
        if self._camera is None:
            s, st = self.scene, self.settings
            f = cameras.frame(s.camera, s.width, s.height, s.pixel_aspect)
            rot, pos = cameras.camera_to_world(s.camera)
            frame3 = np.ascontiguousarray(np.stack([f[3], f[0] - f[3], f[2] - f[3]]), np.float64)
            table = np.ascontiguousarray(films.filter_table(st.filter_type, st.filter_width), np.float64)
            self._camera = (frame3, np.ascontiguousarray(rot, np.float64), np.ascontiguousarray(pos, np.float64),
                            s.camera.type == "PERSP", float(s.camera.clip_start), table)
        return self._camera

    def hit_objects(self, hits) -> np.ndarray:
        """(N,) int64 object id of each ray's hit, −1 where it missed (a scene may have no triangle)."""
        if len(self.tri_obj) == 0:
            return np.full(len(hits.hit), -1, np.int64)
        return np.where(hits.hit, self.tri_obj[np.maximum(hits.prim, 0)], -1)

    def close(self):
        self.tracer.close()


class SurfaceHit:
    """Hit records of K rays. p, n, ng: (K, 3) float64; mat, obj, prim: (K,) int64."""
    __slots__ = ("p", "n", "ng", "mat", "obj", "prim")

    def __init__(self, ctx: Context, hits, rows, o, d):
        rows = np.ascontiguousarray(rows, np.int64).reshape(-1)
        prim = hits.prim[rows]
        K = len(rows)
        self.p = np.empty((K, 3))
        self.n = np.empty((K, 3))
        self.ng = np.empty((K, 3))
        if K:
            _run(_K.surface_hits, K, rows, np.ascontiguousarray(hits.prim, np.int64),
                 np.ascontiguousarray(hits.b1, np.float32), np.ascontiguousarray(hits.b2, np.float32), ctx.tri_p,
                 ctx.tri_n, ctx.tri_ng, self.p, self.n, self.ng)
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
            _run(_K.sweep, self.N, self._buf, K, table is not None, objs, r.enabled, r.y_min, r.y_max, r.w_min,
                 r.ramp_flat, r.ramp_off, r.ramp_len, r.constant, L)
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


def camera_rays(ctx: Context, pixel: np.ndarray, index: np.ndarray):
    """Camera rays for flat pixel ids (N,) (row 0 = top) and sample indices (N,).

    Returns o, d (N, 3) float64 (float32-rounded values, as camera.generate_rays gives): the pixel
    position from film.filter_offsets of the sampler's dimensions 0-1, the ray from
    camera.generate_rays (both in one kernel, native/kernels/path.py)."""
    s = ctx.scene
    frame3, rot, pos, persp, clip, table = ctx.camera_setup()
    pixel = np.ascontiguousarray(pixel, np.int64).reshape(-1)
    index = np.ascontiguousarray(index).reshape(-1).astype(np.int64)
    N = len(pixel)
    o = np.empty((N, 3))
    d = np.empty((N, 3))
    if N:
        _run(_K.camera_rays, N, ctx.sampler.seed, pixel, index, s.width, s.height, table, frame3, rot, pos, persp,
             clip, o, d)
    return o, d


_E3 = np.zeros((0, 3))
_E1B = np.zeros(0, bool)
_E1K = np.zeros(0, np.int8)
_E1I = np.zeros(0, np.int64)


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
        if w not in _EXTRAS:
            raise ValueError(f"unknown extra '{w}' (expected some of {_EXTRAS})")
    return _trace(ctx, pixel, index, want, accumulate=False, scratch=scratch)


def radiance(ctx: Context, pixel: np.ndarray, index: np.ndarray) -> np.ndarray:
    """L_0 (N, 3) of N camera paths: trace(...).sweep() without the record.

    The same paths, samples and terms; the kernel adds β_k ⊙ (E_k + D_k) as it goes (β_k = Π_{j<k}
    W_j, the throughput the path carries to vertex k), which is the sweep's sum
    E_0 + D_0 + W_0 (E_1 + D_1 + W_1 (...)) expanded: equal up to float rounding (~1e-16 relative),
    with no per-vertex (N, 3) arrays to clear, fill and read back.
    """
    return _trace(ctx, pixel, index, (), accumulate=True)


STACK_MAX_BOUNCES = _RECORD_CAPACITY    # radiance_acp's stacks up to here; beyond, ACP sweeps a PathRecord


def radiance_acp(ctx: Context, pixel: np.ndarray, index: np.ndarray) -> np.ndarray:
    """ACP's estimates L_0 (N, 3) of N camera paths: trace(...).sweep(ctx.remap) without the record.

    The same paths, samples and terms (the same Russian roulette on the path's whole throughput);
    instead of E_k, D_k, W_k of every vertex, each path keeps a stack of levels, the eye and one
    per remapping vertex it reached: the level's partial sum Σ T_k ⊙ (E_k + D_k) of the vertices
    from its own up to the next remapping vertex, T_k the throughput from the level's vertex. When
    the paths end, kernels.path.unwind folds the levels back, innermost first, L = P + T ⊙ L and
    Eq. 1, 2, 5 at each level's vertex: PathRecord.sweep's conversion at every remapping vertex,
    equal up to float rounding, with PT's memory traffic (path.radiance) instead of the record's.
    Needs max_bounces ≤ STACK_MAX_BOUNCES (acp.estimate falls back to the record beyond)."""
    return _trace(ctx, pixel, index, (), accumulate=False, scratch=True, stack=True)


def _trace(ctx: Context, pixel, index, want, accumulate, scratch=False, stack=False):
    """trace (accumulate False: returns the PathRecord), radiance (True: returns L (N, 3)) or
    radiance_acp (stack True: returns ACP's L (N, 3))."""
    st = ctx.settings
    pixel = np.ascontiguousarray(pixel, np.int64).reshape(-1)
    index = np.ascontiguousarray(index).reshape(-1).astype(np.int64)
    N = len(pixel)
    depth, stride, remap_on = _E1I, 0, _E1B
    if stack:
        # Level l of path R at row l·N + R (level-major: level 0 of all paths is one block, as PT's
        # L); l = 0 the eye, then one per remapping vertex, and a path has at most max_bounces + 2
        # vertices. Reused between calls: every row read is written first.
        rec = None
        n_lv = st.max_bounces + 3
        stride = N                                             # the kernels' row stride per level
        buf = getattr(ctx, "_stack", None)
        if buf is None or buf[0].shape[0] < N * n_lv:
            buf = ctx._stack = (np.empty((N * n_lv, 3)), np.empty((N * n_lv, 3)),  # P, T (L·N, 3) float64
                                np.empty(N * n_lv, np.int64), np.empty(N, np.int64))  # objects (L·N,), depth (N,)
        Ek, Wk, objk, depth = buf[0][:N * n_lv], buf[1][:N * n_lv], buf[2][:N * n_lv], buf[3][:N]
        remap_on = np.ascontiguousarray(ctx.remap.enabled, np.bool_)
        Dk = Ek
    elif accumulate:
        rec = None
        L = np.zeros((N, 3))                                 # (N, 3) float64 radiance so far
        Ek = Dk = L
        Wk, objk = _E3, _E1I
    else:
        cap = min(st.max_bounces + 2, _RECORD_CAPACITY)
        buf = None
        if scratch:
            buf = getattr(ctx, "_scratch", None)
            if buf is None or buf.shape[0] < cap or buf.shape[2] < N:
                buf = ctx._scratch = np.empty((cap, 3, N, 3))               # (K, 3, N, 3) float64
        rec = PathRecord(N, capacity=cap, buf=buf)
        for w in want:
            rec.extras[w] = []
    tracer, lt, seed = ctx.tracer, ctx._lt, ctx.sampler.seed
    want_flags = np.array([w in want for w in ("n", "wi", "light_wi", "kind")] + [accumulate, stack], np.bool_)

    # Path state of the active paths (compacted each bounce): `act` maps to record rows.
    o, d = camera_rays(ctx, pixel, index)                    # (A, 3) float64
    o32, d32 = o.astype(np.float32), d.astype(np.float32)    # (A, 3) what embree gets
    act = np.arange(N, dtype=np.int64)
    beta = np.ones((N, 3))                   # (A, 3) throughput up to the current vertex
    prev_pdf = np.zeros(N)                   # (A,) BSDF pdf of the ray that reached here (0: delta/camera)
    prev_p = o.copy()                        # (A, 3) where that ray started
    cnt = np.zeros((N, 3), np.int32)         # (A, 3) diffuse / glossy / transmission bounces so far
    terminal = np.zeros(N, bool)             # this ray only collects emission, then the path ends
    pix, idx = pixel, index

    for k in range(st.max_bounces + 2):
        A = len(act)
        extras_k = {}
        if rec is not None:
            Ek, Dk, Wk, objk = rec.add_vertex()              # (N, 3) float64 zeros; (N,) −1
            extras_k = {w: (np.zeros((N, 3)) if w in ("n", "wi", "light_wi", "direct") else np.zeros(N, np.int8)
                            if w == "kind" else np.zeros(N, bool)) for w in want}
            for w in want:
                rec.extras[w].append(extras_k[w])
        if A == 0:
            break

        # The closest surface (embree), then everything up to the next rays in one kernel.
        hits = tracer.intersect(o32, d32)
        sh_on = np.empty(A, np.bool_)
        sh_o = np.empty((A, 3), np.float32)
        sh_d = np.empty((A, 3), np.float32)
        sh_t = np.empty(A, np.float32)
        sh_c = np.empty((A, 3))
        alive = np.empty(A, np.bool_)
        live = np.empty(A, np.bool_)
        nx_o, nx_d, nx_beta, nx_p = (np.empty((A, 3)) for _ in range(4))
        nx_pdf = np.empty(A)
        nx_cnt = np.empty((A, 3), np.int32)
        nx_term = np.empty(A, np.bool_)
        _run(_K.shade, A, k, seed, ctx._limits, o, d, act, beta, prev_pdf, prev_p, cnt, terminal, pix, idx,
             np.ascontiguousarray(hits.hit, np.bool_), np.ascontiguousarray(hits.t, np.float32),
             np.ascontiguousarray(hits.prim, np.int64), np.ascontiguousarray(hits.b1, np.float32),
             np.ascontiguousarray(hits.b2, np.float32),
             ctx.tri_p, ctx.tri_n, ctx.tri_ng, ctx.tri_mat, ctx.tri_obj, ctx._emissive, ctx._emission,
             ctx._mt, lt, ctx._sh, Ek, Wk, objk, want_flags,
             extras_k.get("n", _E3), extras_k.get("wi", _E3), extras_k.get("light_wi", _E3),
             extras_k.get("kind", _E1K), depth, stride, remap_on,
             sh_on, sh_o, sh_d, sh_t, sh_c, alive, live, nx_o, nx_d, nx_beta, nx_pdf, nx_p, nx_cnt, nx_term)
        if not live.any():
            break

        # Shadow rays of the next-event estimates (D_k = contribution × visibility).
        m = np.flatnonzero(sh_on)
        if len(m):
            occ = tracer.occluded(sh_o[m], sh_d[m], sh_t[m])
            if stack:
                _K.apply_visibility_stack(m, np.ascontiguousarray(occ, np.bool_), act, sh_c, Dk, depth, stride)
            else:
                # Rows without a counted light sample keep D_k = 0 (and "direct" = 0, "light_vis" False).
                _K.apply_visibility(m, np.ascontiguousarray(occ, np.bool_), act, sh_c, Dk, "light_vis" in want,
                                    extras_k.get("light_vis", _E1B), "direct" in want, extras_k.get("direct", _E3),
                                    accumulate, beta)

        # Compact to the surviving paths and their continuation rays.
        keep = np.flatnonzero(alive)
        K = len(keep)
        act2, pix2, idx2 = np.empty(K, np.int64), np.empty(K, np.int64), np.empty(K, np.int64)
        o, d, beta, prev_p = (np.empty((K, 3)) for _ in range(4))
        o32, d32 = np.empty((K, 3), np.float32), np.empty((K, 3), np.float32)
        prev_pdf = np.empty(K)
        cnt2 = np.empty((K, 3), np.int32)
        term2 = np.empty(K, np.bool_)
        _K.gather(keep, act, pix, idx, nx_o, nx_d, nx_beta, nx_pdf, nx_p, nx_cnt, nx_term,
                  act2, pix2, idx2, o, d, o32, d32, beta, prev_pdf, prev_p, cnt2, term2)
        act, pix, idx, cnt, terminal = act2, pix2, idx2, cnt2, term2
    if stack:
        L = np.empty((N, 3))
        r = ctx.remap
        if N:
            _run(_K.unwind, N, Ek, Wk, objk, depth, stride, r.y_min, r.y_max, r.w_min, r.ramp_flat, r.ramp_off,
                 r.ramp_len, r.constant, L)
        return L
    return L if accumulate else rec
