"""Test oracle of native/sampler.py: the same hash-based Owen-scrambled Sobol construction
(Burley 2020; Vegdahl's reversed-bit Owen hash; the lowbias32 finaliser), composed from readable
numpy uint32 building blocks, plus a white-noise generator.

    reference_get1(seed, pixel, index, dim) -> (N,) float32   what Sampler.get1 must return
    reference_get2(seed, pixel, index, dim) -> (N, 2) float32  what Sampler.get2 must return
    random_uniform(seed, pixel, index, dim) -> (N,) float32   white noise: a hash of all four
                                                               arguments, no stratification
    sobol, nested_uniform_scramble, reverse_bits               the building blocks

native/sampler.py's docstring describes the method; tests/test_kernels.py checks that the numba
sampler and this oracle give bit-identical values.
"""
from __future__ import annotations

import numpy as np

from native.sampler import _MASK32

U32 = np.uint32


# ---- bit tricks -------------------------------------------------------------------------------

def _u32(x) -> np.ndarray:
    """Any integer array -> uint32 array: the low 32 bits (astype wraps modulo 2^32)."""
    x = np.asarray(x)
    if x.dtype.kind not in "iub":
        raise TypeError(f"integer array expected, got {x.dtype}")
    return x.astype(np.uint32, copy=False)


def _reverse_swap(x: np.ndarray) -> np.ndarray:
    """(N,) uint32 bit reversal by five swap steps (used to build the tables)."""
    x = ((x >> U32(1)) & U32(0x55555555)) | ((x & U32(0x55555555)) << U32(1))
    x = ((x >> U32(2)) & U32(0x33333333)) | ((x & U32(0x33333333)) << U32(2))
    x = ((x >> U32(4)) & U32(0x0F0F0F0F)) | ((x & U32(0x0F0F0F0F)) << U32(4))
    x = ((x >> U32(8)) & U32(0x00FF00FF)) | ((x & U32(0x00FF00FF)) << U32(8))
    return (x >> U32(16)) | (x << U32(16))


def _reverse_int(v: int) -> int:
    return int(f"{v & _MASK32:032b}"[::-1], 2)


def _linear_tables(directions) -> tuple:
    """Two (65536,) uint32 tables for the GF(2)-linear map x -> XOR of directions[k] over the
    bits k set in x: M·x = lo[x & 0xFFFF] ^ hi[x >> 16] (two look-ups instead of 32 steps)."""
    v = np.arange(1 << 16, dtype=np.uint64)
    lo = np.zeros(1 << 16, np.uint64)
    hi = np.zeros(1 << 16, np.uint64)
    for j in range(16):
        bit = ((v >> np.uint64(j)) & np.uint64(1)).astype(bool)
        lo[bit] ^= np.uint64(directions[j])
        hi[bit] ^= np.uint64(directions[16 + j])
    return lo.astype(np.uint32), hi.astype(np.uint32)


def _apply_linear(tables: tuple, x: np.ndarray) -> np.ndarray:
    """(N,) uint32 -> (N,) uint32, the GF(2)-linear map given by `_linear_tables`."""
    r = tables[0][x & U32(0xFFFF)]
    r ^= tables[1][x >> U32(16)]
    return r


def _sobol1_directions() -> list:
    """Direction numbers of Sobol dimension 1 (primitive polynomial x + 1, m_k = 1, 3, 5, 15, ...):
    v_0 = 2^31, v_k = v_{k-1} ^ (v_{k-1} >> 1) — the Pascal matrix mod 2."""
    v = [1 << 31]
    for _ in range(31):
        v.append(v[-1] ^ (v[-1] >> 1))
    return v


# Bit reversal is linear too (the generator matrix of Sobol dimension 0, van der Corput); two
# 16-bit look-ups measured ~20% faster here than the five swap steps.
_REVERSE = _linear_tables([1 << (31 - k) for k in range(32)])


def reverse_bits(x) -> np.ndarray:
    """(N,) uint32 -> (N,) uint32 with bit k moved to bit 31 - k."""
    return _apply_linear(_REVERSE, _u32(x))


# Sobol dimension 1 composed with bit reversal: maps an index straight to the *reversed-bit*
# representation of its Sobol-1 coordinate (the form reversed_bit_owen takes as input).
_SOBOL1_REV = _linear_tables([_reverse_int(v) for v in _sobol1_directions()])

# Float conversion of a reversed-bit value y: the float of reverse_bits(y) >> 8 is
# (rev16(y & 0xFFFF) << 8 | rev8((y >> 16) & 0xFF)) / 2^24, a sum of two exact float32 terms.
_REV16 = _reverse_swap(np.arange(1 << 16, dtype=np.uint32)) >> U32(16)
_FLOAT_LO = (_REV16.astype(np.float64) / (1 << 16)).astype(np.float32)             # (65536,)
_FLOAT_HI = ((_reverse_swap(np.arange(256, dtype=np.uint32)) >> U32(24)).astype(np.float64)
             / (1 << 24)).astype(np.float32)


def _reversed_to_float(y: np.ndarray, out=None) -> np.ndarray:
    """(N,) uint32 reversed-bit value -> (N,) float32 reverse_bits(y) / 2^32 truncated to 24 bits:
    in [0, 1 - 2^-24], so 1.0 is never produced."""
    r = np.take(_FLOAT_LO, y & U32(0xFFFF), out=out)
    r += _FLOAT_HI[(y >> U32(16)) & U32(0xFF)]
    return r


def _owen_reversed(n: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """Base-2 Owen scrambling of reversed-bit integers (Vegdahl 2021; Cycles' reversed_bit_owen).

    n, seed: (N,) uint32; returns a new array. Each output bit depends only on the same and lower
    input bits, which in the reversed representation means: on the same and *more significant*
    digits of the value — a nested uniform scramble (Burley 2020).
    """
    n = n ^ (n * U32(0x3D20ADEA))
    n += seed
    n *= (seed >> U32(16)) | U32(1)
    n ^= n * U32(0x05526C56)
    n ^= n * U32(0x53A22864)
    return n


def nested_uniform_scramble(x, seed) -> np.ndarray:
    """(N,) uint32 -> (N,) uint32: Owen scrambling of x read as a binary fraction x / 2^32."""
    with np.errstate(over="ignore"):
        return reverse_bits(_owen_reversed(reverse_bits(x), _u32(seed)))


def _mix(h: np.ndarray) -> np.ndarray:
    """lowbias32 (Wellons, hash-prospector): a bijective uint32 finaliser with low bias.
    h: (N,) uint32; returns a new array."""
    h = h ^ (h >> U32(16))
    h *= U32(0x7FEB352D)
    h ^= h >> U32(15)
    h *= U32(0x846CA68B)
    h ^= h >> U32(16)
    return h


def _mix_int(h: int) -> int:
    """`_mix` on one Python int (for scalar seeds: no numpy overflow warnings)."""
    h &= _MASK32
    h ^= h >> 16
    h = (h * 0x7FEB352D) & _MASK32
    h ^= h >> 15
    h = (h * 0x846CA68B) & _MASK32
    h ^= h >> 16
    return h


def _key(*words: int) -> int:
    """A 32-bit hash of a few Python ints."""
    h = 0x632BE5AB
    for w in words:
        h = _mix_int(h ^ _mix_int((w & _MASK32) + 0x9E3779B9))
    return h


def _hash(keyed: int, values) -> np.ndarray:
    """(N,) uint32 hash of a scalar key and (N,) integer values (low 32 bits of each)."""
    with np.errstate(over="ignore"):
        return _mix(_u32(values) ^ U32(keyed))


def sobol(index, dim: int) -> np.ndarray:
    """(N,) uint32 unscrambled Sobol coordinate of dimension 0 or 1 (x = value / 2^32)."""
    index = _u32(index)
    if dim == 0:
        return reverse_bits(index)
    if dim == 1:
        return reverse_bits(_apply_linear(_SOBOL1_REV, index))
    raise ValueError("only Sobol dimensions 0 and 1 are used (padding replaces the others)")


# Tags that make the shuffle and coordinate seeds of one (pixel, dim) independent streams.
_TAG_SHUFFLE_2D = 0x0BFF95BF
_TAG_SHUFFLE_1D = 0x5A1D0C37
_TAG_COORD = (0x68E31DA4, 0xB5297A4D)
_TAG_WHITE = 0x1B56C4E9


def _seeds(seed: int, pixel, dim: int, shuffle_tag: int, coords: int):
    """(N,) uint32 seeds: the index-shuffle seed, and one scramble seed per coordinate, each a
    hash of (seed, pixel, dim, tag)."""
    h = _hash(_key(int(seed) & _MASK32, dim), pixel)                 # (N,) uint32
    with np.errstate(over="ignore"):
        shuffle = _mix(h ^ U32(_key(shuffle_tag)))
        scr = [_mix(h ^ U32(_key(_TAG_COORD[c], shuffle_tag))) for c in range(coords)]
    return shuffle, scr


def reference_get1(seed: int, pixel, index, dim: int) -> np.ndarray:
    """Sampler(seed).get1 composed from the numpy building blocks."""
    shuffle, (s0,) = _seeds(seed, pixel, dim, _TAG_SHUFFLE_1D, 1)
    with np.errstate(over="ignore"):
        # Shuffled index i' in reversed-bit form (Burley's index shuffle): rev(i') = owen_rev(rev(i)).
        rev_i = _owen_reversed(reverse_bits(index), shuffle)
        # Sobol dim 0 of i' is rev(i'), whose reversed-bit form is i' = rev(rev_i).
        return _reversed_to_float(_owen_reversed(reverse_bits(rev_i), s0))


def reference_get2(seed: int, pixel, index, dim: int) -> np.ndarray:
    """Sampler(seed).get2 composed from the numpy building blocks."""
    shuffle, (s0, s1) = _seeds(seed, pixel, dim, _TAG_SHUFFLE_2D, 2)
    with np.errstate(over="ignore"):
        i_shuf = reverse_bits(_owen_reversed(reverse_bits(index), shuffle))   # (N,) uint32 i'
        out = np.empty((i_shuf.shape[0], 2), np.float32)
        # Coordinate 0: Sobol dim 0 = van der Corput; the reversed-bit form of rev(i') is i'.
        out[:, 0] = _reversed_to_float(_owen_reversed(i_shuf, s0))
        # Coordinate 1: reversed-bit form of Sobol dim 1 of i', by table look-up.
        out[:, 1] = _reversed_to_float(_owen_reversed(_apply_linear(_SOBOL1_REV, i_shuf), s1))
    return out


def random_uniform(seed: int, pixel, index, dim: int) -> np.ndarray:
    """(N,) float32 white noise in [0, 1): a hash of (seed, pixel, index, dim), no stratification.
    pixel, index: (N,) integers."""
    with np.errstate(over="ignore"):
        h = _hash(_key(seed, dim, _TAG_WHITE), pixel)
        h = _mix(h ^ _mix(_u32(index) + U32(0x9E3779B9)))
    return (h >> U32(8)).astype(np.float32) * np.float32(1.0 / (1 << 24))
