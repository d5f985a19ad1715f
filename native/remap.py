"""Colour remapping: radiance → w · t(u) (paper §4, Eq. 1, 2, 5), shared by ACP, FTV and the comparisons.

The arithmetic is kernels/remap.py's (numba, one implementation); this module holds the records.

Defined behaviour at the edges (documented in the README):
- y is the CIE Y luminance of the linear Rec.709 radiance (colour-science, native.image_io).
- Negative y is treated as 0; a non-finite estimate becomes 0 before conversion (and is counted
  by the film's NaN guard upstream), so w · t(u) is always finite.
- y_min == y_max: u is a step, 0 below y_min and 1 at or above it (the limit of Eq. 2).
- w = max(y, w_min) (Eq. 1); w_min = 0 and y = 0 give black.
"""
from __future__ import annotations

import numpy as np

from .kernels import remap as _kernels
from .kernels.sched import run as _run
from .kernels.state import Ramps


class RemapTable:
    """Remap records of all objects, as arrays indexed by object id.

    enabled: (O,) bool; y_min, y_max, w_min: (O,) float64; ramps: list of (K_i, 3) float64 tables;
    lookup: list of "LINEAR" / "CONSTANT".
    """

    def __init__(self, objects):
        self.enabled = np.array([o.remap.enabled for o in objects], bool)
        self.y_min = np.array([o.remap.y_min for o in objects], np.float64)
        self.y_max = np.array([o.remap.y_max for o in objects], np.float64)
        self.w_min = np.array([o.remap.w_min for o in objects], np.float64)
        self.ramps = [np.asarray(o.remap.ramp, np.float64).reshape(-1, 3) for o in objects]
        self.lookup = [o.remap.lookup for o in objects]
        self.names = [o.name for o in objects]
        # The same records for the kernels (kernels/remap.py; a kernels.state.Ramps record).
        lens = np.array([len(r) for r in self.ramps], np.int64)                      # (O,)
        self.ramp_len = lens
        self.ramp_off = np.concatenate([[0], np.cumsum(lens)[:-1]]).astype(np.int64) if len(lens) else lens
        self.ramp_flat = (np.ascontiguousarray(np.concatenate(self.ramps), np.float64) if self.ramps
                          else np.zeros((0, 3)))                                    # (ΣK_o, 3)
        self.constant = np.array([lk == "CONSTANT" for lk in self.lookup], np.bool_)  # (O,)
        self.record = Ramps(self.enabled, self.y_min, self.y_max, self.w_min, self.ramp_flat, self.ramp_off,
                            self.ramp_len, self.constant)

    @property
    def any(self) -> bool:
        return bool(self.enabled.any())

    def is_remap(self, obj: np.ndarray) -> np.ndarray:
        """(N,) bool: object ids obj (N,) (−1 = none) are remapping objects."""
        if len(self.enabled) == 0:
            return np.zeros(len(obj), bool)
        return (obj >= 0) & self.enabled[np.maximum(obj, 0)]

    def u_of_y(self, y: np.ndarray, obj: np.ndarray) -> np.ndarray:
        """Eq. 2: u = clamp((y − y_min) / (y_max − y_min), 0, 1); a step where y_min == y_max."""
        y, obj = _rows(y, obj)
        out = np.empty(len(y))
        if len(y):
            _run(_kernels.u_rows, len(y), np.ascontiguousarray(y, np.float64), obj, self.record, out)
        return out

    def texture(self, u: np.ndarray, obj: np.ndarray) -> np.ndarray:
        """t(u) (N, 3) from each object's table."""
        u, obj = _rows(u, obj)
        out = np.empty((len(u), 3))
        if len(u):
            _run(_kernels.texture_rows, len(u), np.ascontiguousarray(u, np.float64), obj, self.record, out)
        return out

    def convert_where(self, L: np.ndarray, obj: np.ndarray) -> np.ndarray:
        """L (N, 3) with the rows on remapping objects (obj (N,), −1 = none) converted (Eq. 1, 2, 5)."""
        m = self.is_remap(obj)
        if m.any():
            L = L.copy()
            L[m] = self.convert(L[m], obj[m])
        return L

    def convert(self, L: np.ndarray, obj: np.ndarray) -> np.ndarray:
        """Eq. 1, 2, 5: radiance estimates L (N, 3) on objects obj (N,) → w · t(u) (N, 3)
        (kernels/remap.py's convert, the one implementation)."""
        L = np.ascontiguousarray(L, np.float64).reshape(-1, 3)
        _, obj = _rows(L[:, 0], obj)
        out = np.empty((len(L), 3))
        if len(L):
            _run(_kernels.convert_rows, len(L), L, obj, self.record, out)
        return out


def _rows(x, obj):
    x = np.asarray(x).reshape(-1)
    return x, np.ascontiguousarray(np.broadcast_to(np.asarray(obj, np.int64), x.shape))


def ramp_lookup(table: np.ndarray, lookup: str, u: np.ndarray) -> np.ndarray:
    """Sample a (K, 3) ramp table at u (N,) in [0, 1]: entry k sits at u = k / (K − 1).

    LINEAR interpolates; CONSTANT takes the entry at or below u, so a table sampled from a
    constant-interpolation ColorRamp returns exactly the ramp's colours (kernels/remap.ramp_at).
    """
    table = np.ascontiguousarray(table, np.float64).reshape(-1, 3)
    one = Ramps(np.ones(1, np.bool_), np.zeros(1), np.ones(1), np.zeros(1), table, np.zeros(1, np.int64),
                np.array([len(table)], np.int64), np.array([lookup == "CONSTANT"], np.bool_))
    u = np.ascontiguousarray(u, np.float64).reshape(-1)
    out = np.empty((len(u), 3))
    if len(u):
        _run(_kernels.texture_rows, len(u), u, np.zeros(len(u), np.int64), one, out)
    return out
