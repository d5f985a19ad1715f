"""Ray–triangle queries: the only module that imports embreex.

embreex traces single rays on one core per call but releases the GIL, so a batch is split across
threads. Its tnear is fixed at 0: callers offset ray origins (see `offset_origin`).
"""
from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh

# Relative and absolute parts of the origin offset along the geometric normal.
_EPS_REL = 1e-5
_EPS_ABS = 1e-5


def offset_origin(p: np.ndarray, ng: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Move p (N, 3) off its surface along ±ng (N, 3) to the side that d (N, 3) leaves towards."""
    side = np.sign(np.einsum("ij,ij->i", ng, d))[:, None]
    side[side == 0] = 1.0
    eps = _EPS_ABS + _EPS_REL * np.abs(p).max(axis=1, keepdims=True)
    return (p + ng * (side * eps)).astype(np.float32)


class Hits:
    """Closest hits of N rays. hit: (N,) bool; t: (N,) float32 (inf on miss); prim: (N,) int64
    (-1 on miss); b1, b2: (N,) float32 barycentrics of corners 1 and 2."""
    __slots__ = ("hit", "t", "prim", "b1", "b2")

    def __init__(self, hit, t, prim, b1, b2):
        self.hit, self.t, self.prim, self.b1, self.b2 = hit, t, prim, b1, b2


class Tracer:
    """Closest-hit and occlusion queries against the scene's triangles.

    positions: (T, 3, 3) float32 world-space corners. threads: worker threads (0 = cores).
    """

    def __init__(self, positions: np.ndarray, threads: int = 0):
        self.threads = threads or os.cpu_count() or 1
        self.empty = len(positions) == 0
        self._pool = ThreadPoolExecutor(self.threads) if self.threads > 1 else None
        if not self.empty:
            self._scene = rtcore_scene.EmbreeScene()
            TriangleMesh(self._scene, np.ascontiguousarray(positions, np.float32))

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    # -- batching ------------------------------------------------------------------------------
    def _split(self, n):
        k = self.threads if (self._pool is not None and n >= 4096) else 1
        edges = np.linspace(0, n, k + 1).astype(np.int64)
        return [(edges[i], edges[i + 1]) for i in range(k)]

    def _map(self, fn, n):
        parts = self._split(n)
        if len(parts) == 1:
            return [fn(*parts[0])]
        return list(self._pool.map(lambda ab: fn(*ab), parts))

    # -- queries -------------------------------------------------------------------------------
    def intersect(self, o: np.ndarray, d: np.ndarray, tmax: np.ndarray | None = None) -> Hits:
        """Closest hit of rays o + t d, 0 < t < tmax. o, d: (N, 3) float32 (d need not be unit)."""
        n = len(o)
        if self.empty or n == 0:
            return Hits(np.zeros(n, bool), np.full(n, np.inf, np.float32), np.full(n, -1, np.int64),
                        np.zeros(n, np.float32), np.zeros(n, np.float32))
        o = np.ascontiguousarray(o, np.float32)
        d = np.ascontiguousarray(d, np.float32)
        # embreex overwrites a dists array it is given: pass a fresh copy per part.
        tm = None if tmax is None else np.asarray(tmax, np.float32)

        def run(a, b):
            kw = {}
            if tm is not None:
                kw["dists"] = tm[a:b].copy()
            return self._scene.run(o[a:b], d[a:b], output=1, **kw)

        outs = self._map(run, n)
        prim = np.concatenate([r["primID"] for r in outs]).astype(np.int64)
        t = np.concatenate([r["tfar"] for r in outs]).astype(np.float32)
        b1 = np.concatenate([r["u"] for r in outs]).astype(np.float32)
        b2 = np.concatenate([r["v"] for r in outs]).astype(np.float32)
        hit = prim >= 0
        t[~hit] = np.inf
        return Hits(hit, t, prim, b1, b2)

    def occluded(self, o: np.ndarray, d: np.ndarray, tmax: np.ndarray) -> np.ndarray:
        """(N,) bool: is anything hit on o + t d, 0 < t < tmax."""
        n = len(o)
        if self.empty or n == 0:
            return np.zeros(n, bool)
        o = np.ascontiguousarray(o, np.float32)
        d = np.ascontiguousarray(d, np.float32)
        tm = np.asarray(tmax, np.float32)

        def run(a, b):
            return self._scene.run(o[a:b], d[a:b], dists=tm[a:b].copy(), query="OCCLUDED")

        outs = self._map(run, n)
        return np.concatenate(outs) == 0
