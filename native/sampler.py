"""Low-discrepancy sample values: hash-based Owen-scrambled Sobol, padded by dimension pairs.

Shapes: `pixel` (N,) integer (flat pixel index, any integer dtype), `index` (N,) integer (the
sample number within that pixel), `dim` a Python int (the integrator's dimension counter).
`Sampler.get1` returns (N,) float32, `Sampler.get2` returns (N, 2) float32, all in [0, 1) —
never exactly 1.0. Every value is a pure function of (seed, pixel, index, dim): no state, so
chunks of rays can be generated in any order, by any process, and give the same image.

Method (Burley 2020, "Practical Hash-based Owen Scrambling", JCGT 9(4)):
  * A 2D point is taken from Sobol dimensions 0 and 1 (a (0,2)-sequence in base 2).
  * Its sample index is first Owen-shuffled: i' = nested_uniform_scramble(i, h_shuffle) with a
    seed hashed from (seed, pixel, dim) (Burley's shuffling: a nested uniform scramble of the
    index). Different dims of the same pixel therefore walk the same (0,2)-sequence in
    independent random orders: this is the padding (one independent shuffle per dimension
    pair); it decorrelates dimensions while each 2D pair keeps its stratification.
  * Each coordinate is then Owen-scrambled with its own hashed seed (hash-based Owen scrambling):
    x = nested_uniform_scramble(sobol_d(i'), h_d), d = 0, 1.
  Because the Owen permutation of the index maps every aligned block {k·2^m, ..., k·2^m + 2^m - 1}
  onto an aligned block, samples 0..2^m-1 of one pixel are an aligned block of the Sobol
  sequence and so form a (0, m, 2)-net (one point in each 2^a × 2^(m-a) elementary interval),
  which Owen scrambling preserves.
  1D values (`get1`) use the same construction on Sobol dimension 0 (van der Corput): samples
  0..2^m-1 of one pixel fall one in each interval [k/2^m, (k+1)/2^m).

The Owen permutation is the "reversed_bit_owen" hash of Vegdahl (2021, "Building a better LK
hash", psychopath.io), the one Cycles uses in intern/cycles/kernel/sample/util.h; it replaces
Burley's Laine–Karras-style hash, which Vegdahl found to scramble poorly. Seeds are mixed with the
"lowbias32" finaliser (Wellons, hash-prospector).

Implementation: `Sampler.get1` / `get2` run the numba scalar form of this construction
(native/kernels/sampler.py, the same functions the path kernel calls per ray), in uint64 with the
low 32 bits kept, which wraps modulo 2^32 exactly as the C code does. The test oracle
tests/sampler_oracle.py composes the same construction from readable numpy uint32 building
blocks, and tests/test_kernels.py checks that both give bit-identical values.
"""
from __future__ import annotations

import numpy as np

from .kernels import sampler as sampler_kernels
from .kernels.sched import run as _run

_MASK32 = 0xFFFFFFFF


def _ints(x) -> np.ndarray:
    """(N,) int64 C-contiguous copy of an integer array (the kernels keep its low 32 bits)."""
    x = np.asarray(x)
    if x.dtype.kind not in "iub":
        raise TypeError(f"integer array expected, got {x.dtype}")
    return np.ascontiguousarray(x.reshape(-1), np.int64) if x.dtype != np.uint64 else \
        np.ascontiguousarray((x.reshape(-1) & np.uint64(_MASK32)).astype(np.int64))


class Sampler:
    """Owen-scrambled, index-shuffled Sobol (0,2)-sequence values; see the module docstring.

    seed: the render seed (any Python int; only its low 32 bits matter).
    Flat pixel indices are hashed by their low 32 bits (images below 2^32 pixels).
    """

    def __init__(self, seed: int):
        self.seed = int(seed) & _MASK32

    def get1(self, pixel, index, dim: int) -> np.ndarray:
        """(N,) float32 in [0, 1): Owen-scrambled van der Corput value of the shuffled index.

        pixel: (N,) integer flat pixel index; index: (N,) integer sample number; dim: int.
        Samples 0..2^m-1 of one pixel and dim fall one in each [k/2^m, (k+1)/2^m).
        """
        pixel, index = _ints(pixel), _ints(index)
        out = np.empty(pixel.shape[0], np.float32)
        _run(sampler_kernels.fill1, pixel.shape[0], self.seed, pixel, index, int(dim), out)
        return out

    def get2(self, pixel, index, dim: int) -> np.ndarray:
        """(N, 2) float32 in [0, 1): a point of the shuffled, scrambled Sobol (0,2)-sequence.

        pixel: (N,) integer flat pixel index; index: (N,) integer sample number; dim: int.
        Samples 0..2^m-1 of one pixel and dim form a (0, m, 2)-net.
        """
        pixel, index = _ints(pixel), _ints(index)
        out = np.empty((pixel.shape[0], 2), np.float32)
        _run(sampler_kernels.fill2, pixel.shape[0], self.seed, pixel, index, int(dim), out)
        return out
