"""numba scalar form of native/sampler.py (hash-based Owen-scrambled Sobol, Burley 2020).

Every function here is the per-value twin of the numpy construction documented in
native/sampler.py; `Sampler.get1` / `get2` call the parallel fillers below, and the path kernel
(native/kernels/path.py) calls `get1` / `get2` per ray. Bit arithmetic runs in uint64 with the
low 32 bits kept (numba promotes uint32 arithmetic to 64 bits): `& M32` after every product or
sum reproduces numpy's uint32 wrap-around exactly, so both paths give bit-identical values.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

U = np.uint64
M32 = U(0xFFFFFFFF)
_S1, _S2, _S4, _S8, _S15, _S16 = U(1), U(2), U(4), U(8), U(15), U(16)
_B1, _B2, _B4, _B8 = U(0x55555555), U(0x33333333), U(0x0F0F0F0F), U(0x00FF00FF)
_ONE = U(1)
_ZERO = U(0)
_K_MIX1, _K_MIX2 = U(0x7FEB352D), U(0x846CA68B)
_K_O1, _K_O2, _K_O3 = U(0x3D20ADEA), U(0x05526C56), U(0x53A22864)
_KEY0 = U(0x632BE5AB)
_GOLD = U(0x9E3779B9)
_TOP = U(1 << 31)
# Constant keys of the tags of native/sampler.py (_TAG_SHUFFLE_2D = 0x0BFF95BF,
# _TAG_SHUFFLE_1D = 0x5A1D0C37, _TAG_COORD = (0x68E31DA4, 0xB5297A4D)), defined below.
_INV24 = np.float32(1.0 / (1 << 24))


def _mix_py(h: int) -> int:
    h &= 0xFFFFFFFF
    h ^= h >> 16
    h = (h * 0x7FEB352D) & 0xFFFFFFFF
    h ^= h >> 15
    h = (h * 0x846CA68B) & 0xFFFFFFFF
    return h ^ (h >> 16)


def _key_py(*words: int) -> int:
    """sampler._key, for the constant keys (folded into the compiled code)."""
    h = 0x632BE5AB
    for w in words:
        h = _mix_py(h ^ _mix_py((w & 0xFFFFFFFF) + 0x9E3779B9))
    return h


_K_SH1 = U(_key_py(0x5A1D0C37))
_K_SH2 = U(_key_py(0x0BFF95BF))
_K_C0_SH1 = U(_key_py(0x68E31DA4, 0x5A1D0C37))
_K_C0_SH2 = U(_key_py(0x68E31DA4, 0x0BFF95BF))
_K_C1_SH2 = U(_key_py(0xB5297A4D, 0x0BFF95BF))


@njit(cache=True, nogil=True, error_model="numpy")
def mix(h):
    """lowbias32 (Wellons) on a uint64 holding 32 bits."""
    h ^= h >> _S16
    h = (h * _K_MIX1) & M32
    h ^= h >> _S15
    h = (h * _K_MIX2) & M32
    h ^= h >> _S16
    return h


@njit(cache=True, nogil=True, error_model="numpy")
def key2(w0, w1):
    """sampler._key(w0, w1)."""
    h = mix(_KEY0 ^ mix(((w0 & M32) + _GOLD) & M32))
    return mix(h ^ mix(((w1 & M32) + _GOLD) & M32))


@njit(cache=True, nogil=True, error_model="numpy")
def reverse_bits(x):
    """32-bit reversal of x (uint64 holding 32 bits)."""
    x = ((x >> _S1) & _B1) | ((x & _B1) << _S1)
    x = ((x >> _S2) & _B2) | ((x & _B2) << _S2)
    x = ((x >> _S4) & _B4) | ((x & _B4) << _S4)
    x = ((x >> _S8) & _B8) | ((x & _B8) << _S8)
    return ((x >> _S16) | (x << _S16)) & M32


@njit(cache=True, nogil=True, error_model="numpy")
def owen_reversed(n, seed):
    """Vegdahl's reversed-bit Owen hash (sampler._owen_reversed)."""
    n ^= (n * _K_O1) & M32
    n = (n + seed) & M32
    n = (n * ((seed >> _S16) | _ONE)) & M32
    n ^= (n * _K_O2) & M32
    n ^= (n * _K_O3) & M32
    return n


@njit(cache=True, nogil=True, error_model="numpy")
def sobol1_reversed(i):
    """Reversed-bit Sobol dimension-1 coordinate of index i (v_0 = 2^31, v_k = v_{k-1} ^ v_{k-1} >> 1)."""
    r = _ZERO
    v = _TOP
    while i != _ZERO:
        r ^= v & ((_ZERO - (i & _ONE)) & M32)                  # branch-free: v if bit set
        i >>= _S1
        v ^= v >> _S1
    return reverse_bits(r)


@njit(cache=True, nogil=True, error_model="numpy")
def reversed_to_float(y):
    """float32 reverse_bits(y) / 2^32 truncated to 24 bits (exact; never 1.0)."""
    return np.float32(reverse_bits(y) >> _S8) * _INV24


@njit(cache=True, nogil=True, error_model="numpy")
def pixel_hash(seed, pixel, dim):
    """h = mix(u32(pixel) ^ key(seed, dim)) of sampler.Sampler._seeds."""
    return mix((U(pixel) & M32) ^ key2(U(seed), U(dim)))


@njit(cache=True, nogil=True, error_model="numpy")
def get1(seed, pixel, index, dim):
    """Sampler.get1 for one (pixel, index, dim): float32 in [0, 1)."""
    h = pixel_hash(seed, pixel, dim)
    shuffle = mix(h ^ _K_SH1)
    s0 = mix(h ^ _K_C0_SH1)
    rev_i = owen_reversed(reverse_bits(U(index) & M32), shuffle)
    return reversed_to_float(owen_reversed(reverse_bits(rev_i), s0))


@njit(cache=True, nogil=True, error_model="numpy")
def get2(seed, pixel, index, dim):
    """Sampler.get2 for one (pixel, index, dim): two float32 in [0, 1)."""
    h = pixel_hash(seed, pixel, dim)
    shuffle = mix(h ^ _K_SH2)
    s0 = mix(h ^ _K_C0_SH2)
    s1 = mix(h ^ _K_C1_SH2)
    i_shuf = reverse_bits(owen_reversed(reverse_bits(U(index) & M32), shuffle))
    return (reversed_to_float(owen_reversed(i_shuf, s0)),
            reversed_to_float(owen_reversed(sobol1_reversed(i_shuf), s1)))


@njit(cache=True, nogil=True, error_model="numpy", parallel=True)
def fill1(seed, pixel, index, dim, out):
    """out[i] = get1(seed, pixel[i], index[i], dim). pixel (N,) int64, index (N,) int64, out (N,) float32."""
    for i in prange(len(pixel)):
        out[i] = get1(seed, pixel[i], index[i], dim)


@njit(cache=True, nogil=True, error_model="numpy", parallel=True)
def fill2(seed, pixel, index, dim, out):
    """out[i] = get2(seed, pixel[i], index[i], dim). out (N, 2) float32."""
    for i in prange(len(pixel)):
        a, b = get2(seed, pixel[i], index[i], dim)
        out[i, 0] = a
        out[i, 1] = b
