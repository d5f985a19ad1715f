"""Colour remapping: radiance → w · t(u) (paper §4, Eq. 1, 2, 5), shared by ACP and FTV.

Defined behaviour at the edges (documented in the README):
- y is the CIE Y luminance of the linear Rec.709 radiance (colour-science, native.image_io).
- Negative y is treated as 0; a non-finite estimate becomes 0 before conversion (and is counted
  by the film's NaN guard upstream), so w · t(u) is always finite.
- y_min == y_max: u is a step, 0 below y_min and 1 at or above it (the limit of Eq. 2).
- w = max(y, w_min) (Eq. 1); w_min = 0 and y = 0 give black.
"""
from __future__ import annotations

import numpy as np

from .image_io import luminance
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
        lo, hi = self.y_min[obj], self.y_max[obj]
        span = hi - lo
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.where(span > 0, (y - lo) / np.where(span > 0, span, 1.0), (y >= lo).astype(np.float64))
        return np.clip(u, 0.0, 1.0)

    def texture(self, u: np.ndarray, obj: np.ndarray) -> np.ndarray:
        """t(u) (N, 3) from each object's table."""
        out = np.zeros((len(u), 3))
        for o in np.unique(obj):
            m = obj == o
            out[m] = ramp_lookup(self.ramps[o], self.lookup[o], u[m])
        return out

    def convert_where(self, L: np.ndarray, obj: np.ndarray) -> np.ndarray:
        """L (N, 3) with the rows on remapping objects (obj (N,), −1 = none) converted (Eq. 1, 2, 5)."""
        m = self.is_remap(obj)
        if m.any():
            L = L.copy()
            L[m] = self.convert(L[m], obj[m])
        return L

    def convert(self, L: np.ndarray, obj: np.ndarray) -> np.ndarray:
        """Eq. 1, 2, 5: radiance estimates L (N, 3) on objects obj (N,) → w · t(u) (N, 3)."""
        L = np.where(np.isfinite(L), L, 0.0)
        y = np.maximum(luminance(L), 0.0)
        w = np.maximum(y, self.w_min[obj])                            # Eq. 1
        u = self.u_of_y(y, obj)                                       # Eq. 2
        return w[:, None] * self.texture(u, obj)                      # Eq. 5 (one sample)


def ramp_lookup(table: np.ndarray, lookup: str, u: np.ndarray) -> np.ndarray:
    """Sample a (K, 3) ramp table at u (N,) in [0, 1]: entry k sits at u = k / (K − 1).

    LINEAR interpolates; CONSTANT takes the entry at or below u, so a table sampled from a
    constant-interpolation ColorRamp returns exactly the ramp's colours.
    """
    K = len(table)
    x = np.clip(u, 0.0, 1.0) * (K - 1)
    if lookup == "CONSTANT":
        return table[np.minimum(np.floor(x + 1e-9).astype(np.int64), K - 1)]
    i0 = np.minimum(np.floor(x).astype(np.int64), K - 2) if K > 1 else np.zeros(len(u), np.int64)
    if K == 1:
        return np.repeat(table, len(u), axis=0)
    f = (x - i0)[:, None]
    return table[i0] * (1.0 - f) + table[i0 + 1] * f
