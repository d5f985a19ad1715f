"""Morton order of points (Morton 1966; the Z-order curve): points sorted by the interleaved bits
of their grid cells, so that neighbours in space are mostly neighbours in the order. The
per-hit-point PPM gather (native/ppm.py) visits its hit points in this order: consecutive hit
points then look up the same photon cells, which the caches and the branch predictor keep.
"""
from __future__ import annotations

import numpy as np

# Morton cells per largest initial radius of the hit points (docs/benchmarks.md, "fig11's gather
# and photon tracing": 1 to 16 gave fig11's gather 0.79–0.74 of the input order's CPU).
SPATIAL_CELLS_PER_RADIUS = 16
_MORTON_BITS = 21


def _spread_bits(v: np.ndarray) -> np.ndarray:
    """(V,) uint64: the low 21 bits of v (V,) uint64 spread to every third bit (Morton code)."""
    v = (v | (v << np.uint64(32))) & np.uint64(0x1F00000000FFFF)
    v = (v | (v << np.uint64(16))) & np.uint64(0x1F0000FF0000FF)
    v = (v | (v << np.uint64(8))) & np.uint64(0x100F00F00F00F00F)
    v = (v | (v << np.uint64(4))) & np.uint64(0x10C30C30C30C30C3)
    return (v | (v << np.uint64(2))) & np.uint64(0x1249249249249249)


def spatial_order(pos: np.ndarray, h: float) -> np.ndarray:
    """(V,) int64: the hit points pos (V, 3) float32 sorted by the Morton code of their cells of
    size h / SPATIAL_CELLS_PER_RADIUS (at least the bounding box / 2^21), ties in input order."""
    V = len(pos)
    if V == 0:
        return np.zeros(0, np.int64)
    lo = pos.min(axis=0).astype(np.float64)
    extent = float((pos.max(axis=0).astype(np.float64) - lo).max())
    top = float((1 << _MORTON_BITS) - 1)
    cell = max(h / SPATIAL_CELLS_PER_RADIUS, extent / top, 1e-30)
    key = np.zeros(V, np.uint64)
    for axis in range(3):
        c = np.clip(np.floor((pos[:, axis] - lo[axis]) / cell), 0.0, top).astype(np.uint64)
        key |= _spread_bits(c) << np.uint64(axis)
    return np.argsort(key, kind="stable").astype(np.int64)
