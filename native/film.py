"""Pixel filter sampling and sample accumulation, the way Cycles does it.

    filter_offsets(filter_type, width, u: (N, 2) float) -> (N, 2) float64 offsets from the pixel
        centre, in pixels (x to the right, y in the direction of the pixel's row index; the
        filters are symmetric, so the sign convention of y does not matter).
    Film(width, height, passes=("Combined",))
        .add(pixel: (N,) int64 flat index, rgb: (N, 3) float32, pass_name="Combined") -> int
        .add_count(pixel: (N,) int64)          one call per camera sample
        .add_transparent(pixel: (N,) int64, t: (N,) float)   the samples' transparency
        .image(pass_name="Combined") -> (H, W, 3) float32 mean
        .alpha() -> (H, W) float32, .rgba() -> (H, W, 4) float32 Combined with its alpha

Cycles does not weight samples by the filter: it importance-samples it. The camera ray of pixel
(x, y) goes through raster position (x + T(u_x), y + T(u_y)), with T a 1D inverse-CDF table of
the filter (kernel/camera/camera.h: camera_sample; lookup_table_read), and the sample then counts
with weight 1 in pixel (x, y). The image is the plain mean of the samples of each pixel. So a
film here is only sums and counts; the filter lives entirely in where the rays go.

The table is built as in intern/cycles/scene/film.cpp (filter_table) and
intern/cycles/util/math_cdf.{h,cpp} (util_cdf_inverted with make_symmetric = true), read from the
Blender sources via the project's code search:

  * filter functions, with `width` the value filter_table() passes on:
      box:             f(v) = 1                                     (table width = filter width)
      gaussian:        f(v) = exp(-2 (6 v / width)^2)               (table width = 3 × filter width)
      blackman_harris: v' = 2π (v / width + 0.5),
                       f = 0.35875 - 0.48829 cos v' + 0.14128 cos 2v' - 0.01168 cos 3v'
                                                                    (table width = 2 × filter width)
    The brief's "over [-width/2, width/2]" is right for the *table* width; since filter_table()
    doubles Blackman–Harris's width first, the support is ±filter_width: Blender's default
    Blackman–Harris of width 1.5 px reaches 1.5 px from the pixel centre (3 px across), with
    f evaluated at v ∈ [0, filter_width] and width = 2·filter_width. Blender passes width 1 for
    BOX whatever the UI value (blender/sync.cpp).
  * CDF: 1023 samples f(i · (w/2) / 1022), i = 0..1022, summed (left Riemann sum), normalised.
  * Inversion (make_symmetric, resolution 1024, half_size 511): for x = i/511, i = 0..511,
    index = upper_bound(cdf, x), t = (x - cdf[index]) / (cdf[index+1] - cdf[index]),
    y = (index + t) / 1023 · w; table[511 ± i] = 0.5 (1 ± y) (raster offset from the pixel corner).
  * Look-up: s = clamp(u, 0, 1) · 1023, linear interpolation between table[⌊s⌋] and
    table[min(⌊s⌋ + 1, 1023)].
  Quirk kept on purpose: the table has 1024 entries but the loop fills only 0..1022, so
  table[1023] stays 0. For u > 1022/1023 (0.1% of samples per axis) the offset is interpolated
  between +w/2 and the pixel corner (-0.5 from the centre). For BOX this exactly fills in the
  mass the two halves lack (the offsets stay uniform); for Blackman–Harris it puts 0.1% of the
  samples roughly uniformly over [-0.5, +1.5]. Kept so that our images converge to Cycles'.
The centre of the table is at u = 511/1023, not 1/2: harmless, both halves have equal mass.
"""
from __future__ import annotations

import numpy as np

from .kernels import film as film_kernels

FILTER_TYPES = ("BOX", "GAUSSIAN", "BLACKMAN_HARRIS")
FILTER_TABLE_SIZE = 1024                        # Cycles' kernel/types.h


def filter_function(filter_type: str, width: float):
    """(f, table_width): Cycles' 1D filter f(v) (v in pixels from the centre, v >= 0) and the
    table width w it is tabulated over ([0, w/2] per half)."""
    ft = filter_type.upper()
    if ft == "BOX":
        # Blender hands Cycles width 1 for BOX whatever the UI value (blender/sync.cpp).
        return (lambda v: np.ones_like(v)), 1.0
    if ft == "GAUSSIAN":
        w = 3.0 * width
        return (lambda v: np.exp(-2.0 * (v * 6.0 / w) ** 2)), w
    if ft == "BLACKMAN_HARRIS":
        w = 2.0 * width

        def bh(v):
            v = 2.0 * np.pi * (v / w + 0.5)
            return 0.35875 - 0.48829 * np.cos(v) + 0.14128 * np.cos(2 * v) - 0.01168 * np.cos(3 * v)
        return bh, w
    raise ValueError(f"unknown filter type '{filter_type}' (expected one of {FILTER_TYPES})")


def filter_table(filter_type: str, width: float) -> np.ndarray:
    """(1024,) float64 inverse-CDF table of raster offsets from the pixel corner (Cycles'
    filter_table + util_cdf_inverted with make_symmetric; see the module docstring)."""
    if not (np.isfinite(width) and width > 0):
        raise ValueError(f"filter width must be positive, got {width}")
    f, w = filter_function(filter_type, width)
    res = FILTER_TABLE_SIZE
    rng = 0.5 * w                                        # `to - from` of util_cdf_inverted
    # util_cdf_evaluate(res - 1, 0, w/2): res - 1 samples, cdf of res entries.
    n = res - 1
    x = rng * np.arange(n) / (n - 1)                     # (1023,) sample positions
    cdf = np.concatenate([[0.0], np.cumsum(np.abs(f(x)))])
    cdf /= cdf[-1]                                       # (1024,)
    # util_cdf_invert(res, ..., make_symmetric=true)
    half = (res - 1) // 2                                # 511
    xs = np.arange(half + 1) / half                      # (512,)
    index = np.searchsorted(cdf, xs, side="right")       # upper_bound
    inside = index < len(cdf) - 1
    safe = np.minimum(index, len(cdf) - 2)
    t = np.where(inside, (xs - cdf[safe]) / (cdf[safe + 1] - cdf[safe]), 0.0)
    index = np.where(inside, index, len(cdf) - 1)
    y = (index + t) / (res - 1) * (2.0 * rng)
    table = np.zeros(res)
    table[half + np.arange(half + 1)] = 0.5 * (1.0 + y)
    table[half - np.arange(half + 1)] = 0.5 * (1.0 - y)
    return table                                         # table[1023] stays 0, as in Cycles


_TABLES: dict = {}


def _cached_table(filter_type: str, width: float) -> np.ndarray:
    key = (filter_type.upper(), float(width))
    if key not in _TABLES:
        _TABLES[key] = filter_table(*key)
    return _TABLES[key]


def lookup(table: np.ndarray, u) -> np.ndarray:
    """Cycles' lookup_table_read: linear interpolation of `table` at clamp(u, 0, 1)·(size - 1).
    u: any shape; returns float64 of the same shape."""
    size = len(table)
    s = np.clip(np.asarray(u, np.float64), 0.0, 1.0) * (size - 1)
    i = np.minimum(s.astype(np.int64), size - 1)
    j = np.minimum(i + 1, size - 1)
    t = s - i
    return (1.0 - t) * table[i] + t * table[j]


def filter_offsets(filter_type: str, width: float, u) -> np.ndarray:
    """(N, 2) float64 sample offsets from the pixel centre, in pixels, for uniform u (N, 2).

    The ray of pixel (i, j) then goes through (i + 0.5 + off_x, j + 0.5 + off_y).
    """
    u = np.asarray(u)
    if u.ndim != 2 or u.shape[1] != 2:
        raise ValueError(f"u must be (N, 2), got {u.shape}")
    return lookup(_cached_table(filter_type, width), u) - 0.5


def filter_density(filter_type: str, width: float, v) -> np.ndarray:
    """The normalised 1D filter density at offsets v (pixels from the centre), zero outside
    [-w/2, w/2]: what the offsets would follow if the table were exact."""
    f, w = filter_function(filter_type, width)
    v = np.asarray(v, np.float64)
    xs = np.linspace(0.0, 0.5 * w, 20001)
    fx = np.abs(f(xs))
    norm = 2.0 * float(np.sum((fx[1:] + fx[:-1]) * 0.5) * (xs[1] - xs[0]))   # trapezoid
    return np.where(np.abs(v) <= 0.5 * w, np.abs(f(np.abs(v))) / norm, 0.0)


class Film:
    """Per-pixel sums of sample values and one shared sample count.

    width, height: the image size; passes: names of the (H·W, 3) float64 sum buffers.
    Pixels are flat indices row * width + column, row 0 at the TOP of the image.
    Samples are counted separately (`add_count`), once per camera sample, because one camera
    sample contributes several times (emission, next-event estimation at each bounce).
    Sums are float64: float32 sums lose digits after ~10^5 samples per pixel.
    transparent: (H·W,) float64 sums of the samples' transparency t (Cycles' combined pass's fourth
    channel: a Holdout, Film > Transparent; kernels/holdout.py); alpha = saturate(1 − sum / count).
    """

    def __init__(self, width: int, height: int, passes=("Combined",)):
        if width < 1 or height < 1:
            raise ValueError(f"film size {width}×{height} is empty")
        self.width, self.height = int(width), int(height)
        self.n = self.width * self.height
        self.sums = {name: np.zeros((self.n, 3), np.float64) for name in passes}
        self.counts = np.zeros(self.n, np.int64)
        self.transparent = np.zeros(self.n, np.float64)
        self.nan_count = 0

    def add_pass(self, name: str) -> None:
        if name not in self.sums:
            self.sums[name] = np.zeros((self.n, 3), np.float64)

    def add(self, pixel, rgb, pass_name: str = "Combined") -> int:
        """Accumulate rgb (N, 3) into pixels (N,) of pass `pass_name`.

        Rows with any NaN/Inf component are dropped (never accumulated) and counted; returns
        that number (also added to self.nan_count). Sums in one numba pass (kernels/film.py: the
        same bits as np.bincount per channel, which costs a film-sized array per channel and call).
        """
        if pass_name not in self.sums:
            raise KeyError(f"unknown pass '{pass_name}' (film has {list(self.sums)})")
        pixel = np.asarray(pixel, np.int64)
        rgb = np.asarray(rgb)
        if rgb.shape != (len(pixel), 3):
            raise ValueError(f"rgb must be ({len(pixel)}, 3), got {rgb.shape}")
        if not len(pixel):
            return 0
        if getattr(self, "_tmp", None) is None:
            self._tmp = np.zeros((self.n, 3))                 # (n, 3) float64 per-call bins, kept zeroed
        if rgb.dtype not in (np.float32, np.float64):
            rgb = rgb.astype(np.float64)
        bad = film_kernels.add(self.sums[pass_name], self._tmp, np.ascontiguousarray(pixel),
                               np.ascontiguousarray(rgb))
        if bad < 0:
            raise IndexError("pixel index outside the film")
        self.nan_count += bad
        return bad

    def add_count(self, pixel) -> None:
        """Count one camera sample for each entry of pixel (N,) (repeats count repeatedly)."""
        pixel = np.ascontiguousarray(pixel, np.int64)
        if len(pixel):
            if pixel.min() < 0 or pixel.max() >= self.n:
                raise IndexError("pixel index outside the film")
            film_kernels.count(self.counts, pixel)

    def add_transparent(self, pixel, t) -> None:
        """Accumulate the transparency t (N,) of samples in pixels (N,); non-finite values are
        dropped (and counted in nan_count)."""
        pixel = np.ascontiguousarray(pixel, np.int64)
        t = np.ascontiguousarray(t, np.float64)
        if t.shape != pixel.shape:
            raise ValueError(f"t must be ({len(pixel)},), got {t.shape}")
        if len(pixel):
            if pixel.min() < 0 or pixel.max() >= self.n:
                raise IndexError("pixel index outside the film")
            self.nan_count += film_kernels.add1(self.transparent, pixel, t)

    def alpha(self) -> np.ndarray:
        """(H, W) float32: 1 − mean transparency, clamped to [0, 1] (Cycles'
        film_transparency_to_alpha); 1 where no sample was counted."""
        c = self.counts.astype(np.float64)
        t = np.divide(self.transparent, c, out=np.zeros(self.n), where=c > 0)
        return np.clip(1.0 - t, 0.0, 1.0).reshape(self.height, self.width).astype(np.float32)

    def image(self, pass_name: str = "Combined") -> np.ndarray:
        """(H, W, 3) float32: sum / count per pixel, 0 where no sample was counted."""
        s = self.sums[pass_name]
        c = self.counts[:, None].astype(np.float64)
        mean = np.divide(s, c, out=np.zeros_like(s), where=c > 0)
        return mean.reshape(self.height, self.width, 3).astype(np.float32)

    def rgba(self, rgb=None) -> np.ndarray:
        """(H, W, 4) float32: the Combined image (or rgb (H, W, 3)) with the film's alpha (row 0
        at the top)."""
        out = np.empty((self.height, self.width, 4), np.float32)
        out[..., :3] = self.image("Combined") if rgb is None else rgb
        out[..., 3] = self.alpha()
        return out
