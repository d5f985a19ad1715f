"""The path-tracing driver: the kernels' records (kernels/state.py), where a bounce's terms go, and
the loop over bounces (Mitsuba 3's path.cpp loop state, as a wavefront).

    new_rays, start_rays, camera_wavefront, select_rays, continuation                 wavefronts
    Wavefronts                                                                        drive's reused records
    bounce_outputs, hits_record, terms_record                                         the other records
    RecordSink, SumSink, FirstVertexSink, PathSink, StackSink, ForwardSink            where terms go
    drive(ctx, rays, sink, k0, scene, on_bounce, on_next)                              the one path tracer

A method is a small function on top: PT's radiance is drive with a SumSink; ACP's with a
StackSink; A1, A2 with a FirstVertexSink, A3, B and IMAGE with a PathSink (per-path sums, no
vertex records); FTV's eye phase and its sub-paths are drive with a ForwardSink, CEL with a SumSink, and an on_bounce
hook for the rays that ended at a remapping surface (ray flags, kernels/state.py).
"""
from __future__ import annotations

import os

import numpy as np

from ..kernels import acp_stack as acp_kernels
from ..kernels import camera as camera_kernels
from ..kernels import path as path_kernels
from ..kernels import per_path as per_path_kernels
from ..kernels import state
from ..kernels import wavefront as wavefront_kernels
from ..kernels.sched import run as _run, threads as _threads
from . import shadows


# -- the records (kernels/state.py), allocated here -----------------------------------------------

def new_rays(n: int) -> state.Rays:
    """An uninitialised wavefront of n rays (dtypes as state.Rays states)."""
    return state.Rays(np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3), np.float32), np.empty((n, 3), np.float32),
                      np.empty((n, 3)), np.empty(n), np.empty((n, 3)), np.empty((n, 5), np.int32),
                      np.empty(n, np.bool_), np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n, np.int64),
                      np.empty(n, np.int8))


def start_rays(o, d, pix, idx, prev_pdf=None, prev_p=None, cnt=None, terminal=None, flags=0) -> state.Rays:
    """A wavefront of paths 0..N−1 starting with rays (o, d) (N, 3): throughput 1; prev_pdf (N,)
    the rays' BSDF pdf (default 0: camera or delta), prev_p (N, 3) their origin (default o),
    cnt (N, 3 or 4) bounce counters (default 0; state.Rays), terminal (N,) (default False), flags (int8)."""
    N = len(o)
    r = new_rays(N)
    r.o[:] = o
    r.d[:] = d
    r.o32[:] = o
    r.d32[:] = d
    r.beta[:] = 1.0
    r.prev_pdf[:] = 0.0 if prev_pdf is None else prev_pdf
    r.prev_p[:] = o if prev_p is None else prev_p
    r.cnt[:] = 0
    if cnt is not None:
        r.cnt[:, :np.shape(cnt)[1]] = cnt
    r.terminal[:] = False if terminal is None else terminal
    r.pix[:] = pix
    r.idx[:] = idx
    r.row[:] = np.arange(N)
    r.flags[:] = flags
    return r


def camera_wavefront(ctx, pixel, index, flags=0) -> state.Rays:
    """The camera rays of paths (pixel, index) as a wavefront (start_rays' defaults), written by the
    camera kernel and kernels/wavefront.start."""
    pixel = np.ascontiguousarray(pixel, np.int64).reshape(-1)
    index = np.ascontiguousarray(index).reshape(-1).astype(np.int64)
    r = new_rays(len(pixel))
    camera_rays(ctx, pixel, index, r.o, r.d)
    if len(pixel):
        _run(wavefront_kernels.start, len(pixel), pixel, index, np.int8(flags), r)
    return r


def select_rays(rays: state.Rays, rows) -> state.Rays:
    """The rays `rows` of a wavefront (copies)."""
    return state.Rays(*(np.ascontiguousarray(f[rows]) for f in rays))


def bounce_outputs(n: int) -> state.Bounce:
    """Uninitialised outputs of one bounce for n rays (dtypes as state.Bounce states)."""
    return state.Bounce(np.empty(n, np.bool_), np.empty((n, 3), np.float32), np.empty((n, 3), np.float32),
                        np.empty(n, np.float32), np.empty((n, 3)), np.empty(n, np.bool_), np.empty((n, 3)),
                        np.empty((n, 3)), np.empty((n, 3)), np.empty(n), np.empty((n, 3)), np.empty((n, 5), np.int32),
                        np.empty(n, np.bool_), np.empty(n, np.bool_), np.empty(n, np.int8))


def continuation(rays: state.Rays, out: state.Bounce, keep, flags=None, nxt: state.Rays | None = None) -> state.Rays:
    """The next wavefront: the continuation rays `out` of rays[keep] (K,) (flags: theirs, or this int8).
    nxt: K rows to write them into (default: new arrays); must not share memory with `rays`."""
    if nxt is None:
        nxt = new_rays(len(keep))
    if len(keep):
        _run(wavefront_kernels.gather, len(keep), np.ascontiguousarray(keep, np.int64), rays, out, nxt, 0)
    if flags is not None:
        nxt.flags[:] = flags
    return nxt


class Wavefronts:
    """The drive loop's records, allocated once per drive call and reused by its bounces: the
    bounce outputs (state.Bounce) and two wavefronts (state.Rays) that the continuations
    alternate between. rows(n) are the first n rows of each array (a C-contiguous prefix, so the
    kernels see the dtypes and layout new_rays / bounce_outputs state); a larger wavefront than
    any before (rays a hook added) gets new arrays. Fresh arrays per bounce cost their page
    faults on first write, every bounce of every chunk."""

    def __init__(self):
        self._out = None
        self._rays = [None, None]
        self._turn = 0

    def outputs(self, n: int) -> state.Bounce:
        if self._out is None or len(self._out.sh_on) < n:
            self._out = bounce_outputs(n)
        return state.Bounce(*(f[:n] for f in self._out))

    def next_rays(self, n: int) -> state.Rays:
        """n rows of the wavefront not returned last time (the current one stays intact)."""
        self._turn ^= 1
        r = self._rays[self._turn]
        if r is None or len(r.row) < n:
            r = self._rays[self._turn] = new_rays(n)
        return state.Rays(*(f[:n] for f in r))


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
_NONE1 = np.zeros(0)


def transparency(ctx, N: int):
    """(N,) float64 zeros for the camera paths' transparency (kernels/holdout.py) when the image
    has an alpha to lower (a Holdout, Film > Transparent: path.Context.alpha), else None."""
    return np.zeros(N) if getattr(ctx, "alpha", False) else None


def terms_record(E, W=_NONE3, obj=_NONE_INT, top=_NONE_INT, free=_NONE_INT, extras=None, accumulate=False,
                 stack=False, T=None) -> state.Terms:
    """T: (N,) float64 the paths' transparency (`transparency`), None: not kept."""
    ex = extras or {}
    want = np.array([w in ex for w in ("n", "wi", "light_wi", "kind")] + [accumulate, stack], np.bool_)
    return state.Terms(E, W, obj, top, free, ex.get("n", _NONE3), ex.get("wi", _NONE3),
                       ex.get("light_wi", _NONE3), ex.get("kind", _NONE_KIND), want, _NONE1 if T is None else T)


# -- where a bounce's terms go --------------------------------------------------------------------

class RecordSink:
    """trace(): E_k, D_k, W_k, obj_k and the extras of every vertex into a PathRecord. Every sink
    takes T: (N,) float64 the paths' transparency to add to (`transparency`), or None."""

    def __init__(self, rec, want, T=None):
        self.rec, self.want, self.T = rec, want, T

    def vertex(self, k):
        rec, N = self.rec, self.rec.N
        E, self.D, W, obj = rec.add_vertex()                 # (N, 3) float64 zeros; (N,) −1
        self.ex = {w: (np.zeros((N, 3)) if w in ("n", "wi", "light_wi", "direct") else np.zeros(N, np.int8)
                       if w == "kind" else np.zeros(N, bool)) for w in self.want}
        for w in self.want:
            rec.extras[w].append(self.ex[w])
        self.terms = terms_record(E, W, obj, extras=self.ex, T=self.T)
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

    def __init__(self, N, T=None):
        self.L = np.zeros((N, 3))                             # (N, 3) float64 radiance so far
        self.D, self.ex, self.T = self.L, {}, T
        self.terms = terms_record(self.L, accumulate=True, T=T)

    def vertex(self, k):
        return self.terms


class FirstVertexSink(SumSink):
    """PT's sum (SumSink) plus what methods A1 and A2 read at vertex 0, the camera ray's first
    hit: its object obj0 (N,) (−1: none), the extras asked for (N, 3), and with `direct` its direct
    light D_0 + W_0 ⊙ E_1 (the next-event estimate and the emission its BSDF ray finds)."""

    def __init__(self, N, extras=(), direct=False, T=None):
        super().__init__(N, T)
        self.obj0 = np.full(N, -1, np.int64)
        self.ex0 = {w: np.zeros((N, 3)) for w in extras}
        self.first = terms_record(self.L, obj=self.obj0, extras=self.ex0, accumulate=True, T=T)
        self.direct = np.zeros((N, 3)) if direct else None       # D_0, then + β_1 ⊙ E_1 (β_1 = W_0)
        self._E1 = np.zeros((N, 3)) if direct else None
        self.k = 0

    def vertex(self, k):
        self.k = k
        if k == 0:
            return self.first
        if k == 1 and self.direct is not None:
            return terms_record(self._E1, accumulate=True, T=self.T)
        return self.terms

    def visibility(self, rows, occluded, rays, out):
        # β_0 = 1: D_0 alone goes to `direct` (it joins L in bounce_done).
        D = self.direct if self.k == 0 and self.direct is not None else self.L
        path_kernels.apply_visibility(rows, occluded, rays, out.sh_c, self.terms, D, False, _NONE_BOOL, False, _NONE3)

    def bounce_done(self, k, rays, out):
        if self.direct is None:
            return
        if k == 0:
            self.L += self.direct
        elif k == 1:
            self.direct += self._E1
            self.L += self._E1


class PathSink:
    """Per-path accumulation for methods A3, B and IMAGE (kernels/per_path.py): each bounce's
    β_k ⊙ (E_k + D_k) into a buffer, folded into L (N, 3), with

    rho (O, 3): method A3's factor s_k = t(u) / ρ at the vertices on remapping objects
    (per_path.a3_scales, from the extras n and wi), applied to D_k and to the throughput of
    everything after vertex k (A3: PathRecord's D_k, W_k scaled alike; the kernels' β and so
    Russian roulette are unchanged); ids (J,): objects whose part of L is kept, Lo (J, N, 3) (the
    first vertex on o and everything after it) and depth (J, N) float64 that vertex's index (0
    where the path never reached o)."""

    def __init__(self, ctx, N, extras=(), rho=None, ids=(), T=None):
        self.ctx, self.N, self.T = ctx, N, T
        self.L = np.zeros((N, 3))
        self._C = np.zeros((N, 3))                           # this bounce's β ⊙ (E + D) per path
        self._obj = np.full(N, -1, np.int64)                 # this bounce's vertex object per path
        self.ex = {w: np.zeros((N, 3)) for w in extras}
        self.terms = terms_record(self._C, obj=self._obj, extras=self.ex, accumulate=True, T=T)
        self.rho = None if rho is None else np.ascontiguousarray(rho, np.float64)
        if self.rho is not None:
            self._S = np.ones((N, 3))                        # Π s_j of the vertices so far, per path
            self._s, self._on = np.empty((N, 3)), np.empty(N, np.bool_)  # this bounce's s_k per ray
        else:
            self._S, self._s, self._on = _NONE3, _NONE3, _NONE_BOOL
        self.ids = np.ascontiguousarray(ids, np.int64)
        J = len(self.ids)
        self._reached = np.zeros((J, N), np.bool_)
        self.depth = np.zeros((J, N))
        self.Lo = np.zeros((J, N, 3))
        self._scaled = False

    def vertex(self, k):
        self._scaled = False
        return self.terms

    def _scales(self, rays):
        """This bounce's s_k, on_k (A,) of rays `rays`, computed once per bounce."""
        A = len(rays.row)
        s, on = self._s[:A], self._on[:A]
        if not self._scaled:
            per_path_kernels.a3_scales(rays.row, self._obj, self.ex["n"], self.ex["wi"], self.ctx.remap.record,
                                       self.rho, s, on)
            self._scaled = True
        return s, on

    def visibility(self, rows, occluded, rays, out):
        if self.rho is not None:
            s, on = self._scales(rays)
            per_path_kernels.scale_rows(rows, on, s, out.sh_c)
        path_kernels.apply_visibility(rows, occluded, rays, out.sh_c, self.terms, self._C, False, _NONE_BOOL, False,
                                      _NONE3)

    def bounce_done(self, k, rays, out):
        s, on = self._scales(rays) if self.rho is not None else (self._s, self._on)
        per_path_kernels.fold(rays.row, k, self._C, self.L, self._obj, self._S, s, on, self.ids, self._reached,
                              self.depth, self.Lo)


def _lines(n: int, width: int) -> np.ndarray:
    """An uninitialised (n, width) float64 array whose rows start on 64-byte boundaries (width 8:
    a row is one cache line)."""
    raw = np.empty(n * width + 8)
    off = (-raw.ctypes.data % 64) // 8
    return raw[off:off + n * width].reshape(n, width)


def vertex_end(ctx, limits) -> int:
    """The wavefront vertices `drive` traces (k < this): max_bounces + 2, and with transparent
    surfaces (ctx.transparent) up to Transparent bounces (limits[5]) + 1 more, since surfaces
    passed through are vertices of the wavefront but not bounces (state.Rays.cnt, kernels/path.py)."""
    return ctx.settings.max_bounces + 2 + (int(limits[5]) + 1 if getattr(ctx, "transparent", False) else 0)


class StackSink:
    """radiance_acp(): ACP's per-path stacks of levels (kernels/acp_stack.py), folded by `result`."""

    def __init__(self, ctx, N, T=None):
        # The eye's level (PT's sum) in L; the remapping levels in a pool S of rows appended per
        # push, reused between calls (every row read is written first), top (N,) the innermost
        # row + 1 of each path, free (1,) the pool's next row.
        rows = self.pool_rows(ctx, N)
        buf = getattr(ctx, "_stack", None)
        if buf is None or buf[0].shape[0] < rows or buf[1].shape[0] < N:
            buf = ctx._stack = (_lines(rows, acp_kernels.WIDTH), np.empty(N, np.int64), np.zeros(1, np.int64))
        buf[2][0] = 0
        self.L = np.zeros((N, 3))                    # (N, 3) float64: the eye's level, then ACP's L_0
        self.terms = terms_record(self.L, buf[0], top=buf[1][:N], free=buf[2], stack=True, T=T)
        self.ctx, self.N, self.T = ctx, N, T

    @staticmethod
    def pool_rows(ctx, N: int) -> int:
        """Rows of S that N paths can fill: a path pushes at most once at each of drive's k_end
        vertices, k_end + 1 rows with the eye's saved T; a block of acp_stack.BLOCK rows is left
        with at most one row unused when a thread claims the next (a first push takes two rows
        together), and each thread leaves the tail of its last block at each of the k_end bounces."""
        k_end = vertex_end(ctx, ctx.limits)
        B = acp_kernels.BLOCK
        threads = max(_threads(), os.cpu_count() or 1)
        return -(-N * (k_end + 1) * B // (B - 1)) + B * k_end * threads

    def vertex(self, k):
        return self.terms

    def visibility(self, rows, occluded, rays, out):
        acp_kernels.apply_visibility(rows, occluded, rays, out.sh_c, self.terms)

    def bounce_done(self, k, rays, out):
        pass

    def result(self):
        if self.N:
            _run(acp_kernels.unwind, self.N, self.terms, self.ctx.remap.record)
        return self.L


class ForwardSink(RecordSink):
    """For a caller's own path loop (FTV, CEL, sub-paths): per bounce E_k + D_k of each path,
    added to L (N, 3) with the path's throughput β: L += β ⊙ (E_k + D_k) for the rays the kernel
    traced (state.TRACED); rays that ended at an event add nothing (kernels/per_path.fold_forward,
    which also clears the wavefront's rows of E and D for the next bounce)."""

    def __init__(self, N, T=None):
        self.N, self.T = N, T
        self.L = np.zeros((N, 3))
        self.E, self.D, self.W = np.zeros((3, N, 3))
        self.obj = np.full(N, -1, np.int64)
        self.ex = {}
        self.terms = terms_record(self.E, self.W, self.obj, T=T)

    def vertex(self, k):
        return self.terms

    def bounce_done(self, k, rays, out):
        _run(per_path_kernels.fold_forward, len(rays.row), rays.row, out.event, rays.beta, self.E, self.D, self.L)


# -- the driver -----------------------------------------------------------------------------------

def drive(ctx, rays: state.Rays, sink, k0: int = 0, scene: state.Scene | None = None, on_bounce=None,
          on_next=None):
    """The path tracer: bounces k0, k0 + 1, ... of the wavefront `rays` until no ray is left or
    the bounce limit (max_bounces + 2 vertices, and the Transparent limit more where surfaces let
    rays through) is reached.

    sink: where the terms go (RecordSink, SumSink, StackSink, ForwardSink). scene: the kernels'
    Scene record (default ctx.arrays()). on_bounce(k, rays, hits, out) -> state.Rays or None: after
    the kernel and the shadow rays of bounce k, sees the rays that ended at an event
    (out.event) and may add rays to the next wavefront. on_next(k, rays): may change the next
    wavefront's flags. Returns the wavefront left when the bounce limit was reached (None when
    every path ended before)."""
    scene = scene or ctx.arrays()
    tracer, seed = ctx.tracer, ctx.sampler.seed
    k_end = vertex_end(ctx, scene.limits)
    # ctx.wavefronts: a list where a caller that renders chunk after chunk keeps the records of the
    # last call that left none of them to its caller (`_done`), reused with no page faults.
    pool = getattr(ctx, "wavefronts", None)
    buffers = pool.pop() if pool else Wavefronts()
    for k in range(k0, k_end):
        terms = sink.vertex(k)
        A = len(rays.row)
        if A == 0:
            return _done(pool, buffers)
        # The closest surface (embree), then everything up to the next rays in one kernel.
        hits = hits_record(tracer.intersect(rays.o32, rays.d32))
        out = buffers.outputs(A)
        _run(path_kernels.shade, A, k, seed, scene, rays, hits, terms, out)
        # Shadow rays of the next-event estimates (D_k = contribution × visibility).
        m = np.flatnonzero(out.sh_on)
        if len(m):
            sink.visibility(m, shadows.visibility(ctx, scene, rays, out, m), rays, out)
        sink.bounce_done(k, rays, out)
        extra = on_bounce(k, rays, hits, out) if on_bounce is not None else None
        if extra is not None and len(extra.row) == 0:
            extra = None
        if extra is None and not out.live.any():
            return _done(pool, buffers)
        # Compact to the surviving paths and their continuation rays, the hook's rays after them
        # in the same reused wavefront.
        keep = np.flatnonzero(out.alive)
        K = len(keep)
        nxt = buffers.next_rays(K + (0 if extra is None else len(extra.row)))
        continuation(rays, out, keep, nxt=state.Rays(*(f[:K] for f in nxt)))
        if extra is not None:
            for f, e in zip(nxt, extra):
                f[K:] = e
        rays = nxt
        if on_next is not None:
            on_next(k, rays)
    return rays


def _done(pool, buffers):
    """None, once the finished drive call's records are kept in `pool` (a list of at most one, or
    None: not kept)."""
    if pool is not None and not pool:
        pool.append(buffers)
    return None


def camera_rays(ctx, pixel: np.ndarray, index: np.ndarray, o=None, d=None):
    """Camera rays for flat pixel ids (N,) (row 0 = top) and sample indices (N,).

    Returns o, d (N, 3) float64 (float32-rounded values, as camera.generate_rays gives; written
    into the given o, d where given): the pixel position from film.filter_offsets of the sampler's
    dimensions 0-1, the ray from camera.generate_rays (both in one kernel, native/kernels/camera.py)."""
    s = ctx.scene
    view, table = ctx.camera_setup()
    pixel = np.ascontiguousarray(pixel, np.int64).reshape(-1)
    index = np.ascontiguousarray(index).reshape(-1).astype(np.int64)
    N = len(pixel)
    o = np.empty((N, 3)) if o is None else o
    d = np.empty((N, 3)) if d is None else d
    if N:
        _run(camera_kernels.camera_rays, N, ctx.sampler.seed, pixel, index, np.array([s.width, s.height], np.int64),
             table, view, o, d)
    return o, d
