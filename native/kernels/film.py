"""Film accumulation (native/film.py's Film.add, add_count) as one pass over the samples.

np.bincount with minlength allocates and adds a whole film-sized array per channel and call (at
960×540, 7 ms per chunk of 65 536 samples, about 7 % of a PT chunk); these loops touch only the
samples' pixels. The sums are the same bits as bincount's: each pixel's samples of the call are
added in order into a zeroed bin (float64), and the bin is then added to the pass's sum once.
"""
from __future__ import annotations

import math

from numba import njit


@njit(cache=True, nogil=True, error_model="numpy")
def add(sums, tmp, pixel, rgb):
    """sums (n, 3) float64 += the rows of rgb (N, 3) per pixel (N,) int64, rows with a NaN/Inf
    dropped; tmp (n, 3) float64 zeros (left zeroed). Returns the dropped rows' count, or −1 (and
    nothing added) if a pixel is outside [0, n)."""
    n = sums.shape[0]
    N = len(pixel)
    for i in range(N):
        if pixel[i] < 0 or pixel[i] >= n:
            if math.isfinite(rgb[i, 0]) and math.isfinite(rgb[i, 1]) and math.isfinite(rgb[i, 2]):
                return -1
    bad = 0
    for i in range(N):
        if not (math.isfinite(rgb[i, 0]) and math.isfinite(rgb[i, 1]) and math.isfinite(rgb[i, 2])):
            bad += 1
            continue
        p = pixel[i]
        for c in range(3):
            tmp[p, c] += rgb[i, c]
    for i in range(N):
        p = pixel[i]
        if p < 0 or p >= n:
            continue
        for c in range(3):
            sums[p, c] += tmp[p, c]
            tmp[p, c] = 0.0
    return bad


@njit(cache=True, nogil=True)
def add1(sums, pixel, t):
    """sums (n,) float64 += t (N,) per pixel (N,) int64 (all inside [0, n)), in order; non-finite
    values dropped. Returns their count."""
    bad = 0
    for i in range(len(pixel)):
        if math.isfinite(t[i]):
            sums[pixel[i]] += t[i]
        else:
            bad += 1
    return bad


@njit(cache=True, nogil=True)
def count(counts, pixel):
    """counts (n,) int64 += 1 per entry of pixel (N,) int64 (all inside [0, n))."""
    for i in range(len(pixel)):
        counts[pixel[i]] += 1
