"""Ray–triangle queries: the only module that talks to embree.

The scene is built through Embree 4's C API (the library embreex ships, called with ctypes): the
triangles' corners are shared with embree as one (3T, 4) float32 buffer and (T, 3) uint32 indices,
so the build is a copy and embree's own BVH build; embreex's TriangleMesh copies the corners one
Python index at a time (26 ms for 20 000 triangles). The queries are the numba kernels of
kernels/embree.py over sched.run, one rtcIntersect1 / rtcOccluded1 per ray as embreex runs them,
so a batch is split over the kernels' threads by chunks claimed as they go and the hits land in a
state.Hits record. The scene flags are embreex's (robust) and so is the device (default
configuration): the hits are embreex's bit for bit. Where the library cannot be found (`_library`),
embreex's own EmbreeScene does the same queries, a batch split in one part per thread.

embree's tnear is fixed at 0: callers offset ray origins (see `offset_origin`).
"""
from __future__ import annotations

import ctypes
import glob
import os
import threading
import weakref
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from .kernels import embree as embree_kernels
from .kernels import state
from .kernels.sched import run as _run

# Relative and absolute parts of the origin offset along the geometric normal.
_EPS_REL = 1e-5
_EPS_ABS = 1e-5
# Embree 4's enums (rtcore_common.h, rtcore_scene.h, rtcore_geometry.h).
_SCENE_FLAG_ROBUST = 1 << 2
_GEOMETRY_TRIANGLE = 0
_BUFFER_INDEX, _BUFFER_VERTEX = 0, 1
_FORMAT_UINT3, _FORMAT_FLOAT3 = 0x5003, 0x9003

Hits = state.Hits
"""Closest hits of N rays: hit (N,) bool; t (N,) float32 (inf on miss); prim (N,) int64 (−1 on
miss); b1, b2 (N,) float32 barycentrics of corners 1 and 2 (kernels/state.py)."""


def offset_origin(p: np.ndarray, ng: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Move p (N, 3) off its surface along ±ng (N, 3) to the side that d (N, 3) leaves towards."""
    side = np.sign(np.einsum("ij,ij->i", ng, d))[:, None]
    side[side == 0] = 1.0
    eps = _EPS_ABS + _EPS_REL * np.abs(p).max(axis=1, keepdims=True)
    return (p + ng * (side * eps)).astype(np.float32)


_lib = None
_lib_lock = threading.Lock()


def _library():
    """The embree library embreex loads, as a ctypes.CDLL with the calls used here typed (its
    device: `_device`; its queries' addresses: .queries), or None where no file of it is found next
    to embreex."""
    global _lib
    with _lib_lock:
        if _lib is None:
            _lib = (_open(),)
        return _lib[0]


def _open():
    import embreex
    from embreex import rtcore_scene  # noqa: F401  (loads the library into the process)
    pkg = os.path.dirname(os.path.abspath(embreex.__file__))
    # The wheels' vendored copies: Linux embreex.libs/ (auditwheel), Windows embreex.libs/ or the
    # package (delvewheel), macOS embreex/.dylibs (delocate).
    names = [p for d in (os.path.join(pkg, "..", "embreex.libs"), pkg, os.path.join(pkg, ".dylibs"))
             for p in sorted(glob.glob(os.path.join(d, "*embree4*"))) if p.endswith((".dll", ".dylib")) or ".so" in p]
    for name in names:
        try:
            lib = ctypes.CDLL(name)
        except OSError:
            continue
        v, u, z = ctypes.c_void_p, ctypes.c_uint, ctypes.c_size_t
        for fn, res, args in (("rtcNewDevice", v, [ctypes.c_char_p]), ("rtcNewScene", v, [v]),
                              ("rtcSetSceneFlags", None, [v, u]), ("rtcNewGeometry", v, [v, u]),
                              ("rtcSetSharedGeometryBuffer", None, [v, u, u, u, v, z, z, z]),
                              ("rtcCommitGeometry", None, [v]), ("rtcAttachGeometry", u, [v, v]),
                              ("rtcReleaseGeometry", None, [v]), ("rtcCommitScene", None, [v]),
                              ("rtcReleaseScene", None, [v]), ("rtcGetDeviceError", ctypes.c_int, [v])):
            getattr(lib, fn).restype, getattr(lib, fn).argtypes = res, args
        lib.device, lib.pid = None, None
        if not _device(lib):
            continue
        lib.queries = (ctypes.cast(lib.rtcIntersect1, v).value, ctypes.cast(lib.rtcOccluded1, v).value)
        return lib
    return None


def _device(lib):
    """The process's embree device (default configuration, as embreex's), made anew in a forked child."""
    if lib.pid != os.getpid():
        lib.device, lib.pid = lib.rtcNewDevice(None), os.getpid()
    return lib.device


class Tracer:
    """Closest-hit and occlusion queries against the scene's triangles.

    positions: (T, 3, 3) float32 world-space corners. threads: threads a batch is split over
    (0 = the kernels' setting, kernels.set_threads).
    """

    def __init__(self, positions: np.ndarray, threads: int = 0):
        self.threads = threads or None
        self.empty = len(positions) == 0
        self._lib = None if self.empty else _library()
        self._pool = None
        if self.empty:
            return
        if self._lib is None:
            from embreex import rtcore_scene
            from embreex.mesh_construction import TriangleMesh
            self._parts = threads or os.cpu_count() or 1
            self._pool = ThreadPoolExecutor(self._parts) if self._parts > 1 else None
            self._scene = rtcore_scene.EmbreeScene()
            TriangleMesh(self._scene, np.ascontiguousarray(positions, np.float32))
            return
        lib, T = self._lib, len(positions)
        device = _device(lib)
        # embree reads the buffers in place for the scene's life: (3T, 4) float32 corners (the
        # fourth word pads each to 16 bytes, as embreex's copy does), (T, 3) uint32 corner indices.
        self._vertices = np.zeros((3 * T, 4), np.float32)
        self._vertices[:, :3] = np.asarray(positions, np.float32).reshape(-1, 3)
        self._indices = np.arange(3 * T, dtype=np.uint32).reshape(T, 3)
        scene = lib.rtcNewScene(device)
        lib.rtcSetSceneFlags(scene, _SCENE_FLAG_ROBUST)
        geom = lib.rtcNewGeometry(device, _GEOMETRY_TRIANGLE)
        lib.rtcSetSharedGeometryBuffer(geom, _BUFFER_VERTEX, 0, _FORMAT_FLOAT3, self._vertices.ctypes.data, 0, 16, 3 * T)
        lib.rtcSetSharedGeometryBuffer(geom, _BUFFER_INDEX, 0, _FORMAT_UINT3, self._indices.ctypes.data, 0, 12, T)
        lib.rtcCommitGeometry(geom)
        lib.rtcAttachGeometry(scene, geom)
        lib.rtcReleaseGeometry(geom)
        lib.rtcCommitScene(scene)
        if lib.rtcGetDeviceError(device):
            lib.rtcReleaseScene(scene)
            raise RuntimeError("embree could not build the scene")
        self._handle = scene
        self._release = weakref.finalize(self, lib.rtcReleaseScene, scene)

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        if self._lib is not None:
            self._release()

    # -- queries -------------------------------------------------------------------------------
    def intersect(self, o: np.ndarray, d: np.ndarray, tmax: np.ndarray | None = None) -> Hits:
        """Closest hit of rays o + t d, 0 < t < tmax. o, d: (N, 3) float32 (d need not be unit)."""
        n = len(o)
        if self.empty or n == 0:
            return Hits(np.zeros(n, bool), np.full(n, np.inf, np.float32), np.full(n, -1, np.int64),
                        np.zeros(n, np.float32), np.zeros(n, np.float32))
        o = np.ascontiguousarray(o, np.float32)
        d = np.ascontiguousarray(d, np.float32)
        if self._lib is None:
            return self._embreex_intersect(o, d, tmax)
        tm = _NO_TMAX if tmax is None else np.ascontiguousarray(tmax, np.float32)
        hits = Hits(np.empty(n, np.bool_), np.empty(n, np.float32), np.empty(n, np.int64), np.empty(n, np.float32),
                    np.empty(n, np.float32))
        _run(embree_kernels.intersect, n, self._lib.queries[0], self._handle, o, d, tm, hits, threads=self.threads)
        return hits

    def occluded(self, o: np.ndarray, d: np.ndarray, tmax: np.ndarray) -> np.ndarray:
        """(N,) bool: is anything hit on o + t d, 0 < t < tmax."""
        n = len(o)
        if self.empty or n == 0:
            return np.zeros(n, bool)
        o = np.ascontiguousarray(o, np.float32)
        d = np.ascontiguousarray(d, np.float32)
        tm = np.ascontiguousarray(tmax, np.float32)
        if self._lib is None:
            outs = self._map(lambda a, b: self._scene.run(o[a:b], d[a:b], dists=tm[a:b].copy(), query="OCCLUDED"), n)
            return np.concatenate(outs) == 0
        out = np.empty(n, np.bool_)
        _run(embree_kernels.occluded, n, self._lib.queries[1], self._handle, o, d, tm, out, threads=self.threads)
        return out

    def occluded_rows(self, rows: np.ndarray, o: np.ndarray, d: np.ndarray, tmax: np.ndarray) -> np.ndarray:
        """(K,) bool: `occluded` of the rays rows (K,) int64 of o, d (M, 3) and tmax (M,) (float32,
        as a bounce's shadow rays are: state.Bounce), without gathering them first."""
        rows = np.ascontiguousarray(rows, np.int64)
        if self._lib is None or len(rows) == 0:
            return self.occluded(o[rows], d[rows], tmax[rows])
        out = np.empty(len(rows), np.bool_)
        _run(embree_kernels.occluded_rows, len(rows), self._lib.queries[1], self._handle, rows,
             np.ascontiguousarray(o, np.float32), np.ascontiguousarray(d, np.float32),
             np.ascontiguousarray(tmax, np.float32), out, threads=self.threads)
        return out

    # -- embreex's queries, where the library is not found ----------------------------------------
    def _map(self, fn, n):
        k = self._parts if (self._pool is not None and n >= 4096) else 1
        edges = np.linspace(0, n, k + 1).astype(np.int64)
        if k == 1:
            return [fn(0, n)]
        return list(self._pool.map(lambda i: fn(edges[i], edges[i + 1]), range(k)))

    def _embreex_intersect(self, o, d, tmax) -> Hits:
        # embreex overwrites a dists array it is given: a fresh copy per part.
        tm = None if tmax is None else np.asarray(tmax, np.float32)
        outs = self._map(lambda a, b: self._scene.run(o[a:b], d[a:b], output=1,
                                                      **({} if tm is None else {"dists": tm[a:b].copy()})), len(o))
        prim = np.concatenate([r["primID"] for r in outs]).astype(np.int64)
        hit = prim >= 0
        t = np.where(hit, np.concatenate([r["tfar"] for r in outs]), np.inf).astype(np.float32)
        b1 = np.where(hit, np.concatenate([r["u"] for r in outs]), 0).astype(np.float32)
        b2 = np.where(hit, np.concatenate([r["v"] for r in outs]), 0).astype(np.float32)
        return Hits(hit, t, prim, b1, b2)


_NO_TMAX = np.zeros(0, np.float32)
