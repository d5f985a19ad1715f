"""numba scalar form of native/sampler.py (hash-based Owen-scrambled Sobol, Burley 2020).

Every function here is the per-value twin of the numpy construction documented in
native/sampler.py; `Sampler.get1` / `get2` call the fillers below (run over threads by sched.py), and the path kernel
(native/kernels/path.py) calls `get1` / `get2` per ray. Bit arithmetic runs in uint64 with the
low 32 bits kept (numba promotes uint32 arithmetic to 64 bits): `& M32` after every product or
sum reproduces numpy's uint32 wrap-around exactly, so both paths give bit-identical values.
"""
from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from .sched import claim, done

_F = dict(cache=True, nogil=True, error_model="numpy")
U = np.uint64
M32 = U(0xFFFFFFFF)
_S1, _S2, _S4, _S8, _S15, _S16 = U(1), U(2), U(4), U(8), U(15), U(16)
_ONE = U(1)
# Positions j with bit b of j clear, b = 0..4 (sobol1_reversed).
_Z1, _Z2, _Z4, _Z8, _Z16 = U(0x55555555), U(0x33333333), U(0x0F0F0F0F), U(0x00FF00FF), U(0x0000FFFF)
_ZERO = U(0)
_K_MIX1, _K_MIX2 = U(0x7FEB352D), U(0x846CA68B)
_K_O1, _K_O2, _K_O3 = U(0x3D20ADEA), U(0x05526C56), U(0x53A22864)
_KEY0 = U(0x632BE5AB)
_GOLD = U(0x9E3779B9)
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


@njit(**_F)
def mix(h):
    """lowbias32 (Wellons) on a uint64 holding 32 bits."""
    h ^= h >> _S16
    h = (h * _K_MIX1) & M32
    h ^= h >> _S15
    h = (h * _K_MIX2) & M32
    h ^= h >> _S16
    return h


@njit(**_F)
def key2(w0, w1):
    """sampler._key(w0, w1)."""
    h = mix(_KEY0 ^ mix(((w0 & M32) + _GOLD) & M32))
    return mix(h ^ mix(((w1 & M32) + _GOLD) & M32))


@intrinsic
def _bitreverse32(typingctx, x):
    """LLVM's bitreverse of the low 32 bits of a uint64 (x86: bswap plus three swap steps)."""
    sig = types.uint64(types.uint64)

    def codegen(context, builder, signature, args):
        return builder.zext(builder.bitreverse(builder.trunc(args[0], ir.IntType(32))), ir.IntType(64))
    return sig, codegen


@njit(**_F)
def reverse_bits(x):
    """32-bit reversal of x (uint64 holding 32 bits)."""
    return _bitreverse32(x & M32)


@njit(**_F)
def owen_reversed(n, seed):
    """Vegdahl's reversed-bit Owen hash (sampler._owen_reversed)."""
    n ^= (n * _K_O1) & M32
    n = (n + seed) & M32
    n = (n * ((seed >> _S16) | _ONE)) & M32
    n ^= (n * _K_O2) & M32
    n ^= (n * _K_O3) & M32
    return n


@njit(**_F)
def sobol1_reversed(i):
    """Reversed-bit Sobol dimension-1 coordinate of index i (32 bits).

    Dimension 1's generator matrix is Pascal's triangle mod 2 (v_k = v_{k-1} ^ v_{k-1} >> 1), and by
    Lucas' theorem C(k, j) is odd iff the bits of j are a subset of those of k. So bit j of the
    reversed-bit coordinate is the parity of the set bits k of i with j ⊆ k: a superset-sum
    (zeta) transform over the 5-bit positions, five xor-shift steps."""
    w = i & M32
    w ^= (w >> _S1) & _Z1
    w ^= (w >> _S2) & _Z2
    w ^= (w >> _S4) & _Z4
    w ^= (w >> _S8) & _Z8
    w ^= (w >> _S16) & _Z16
    return w


@njit(**_F)
def reversed_to_float(y):
    """float32 reverse_bits(y) / 2^32 truncated to 24 bits (exact; never 1.0)."""
    return np.float32(reverse_bits(y) >> _S8) * _INV24


@njit(**_F)
def dim_key(seed, dim):
    """The per-(seed, dim) key of sampler.Sampler._seeds: _key(seed, dim). Constant over a
    wavefront, so callers compute it once per dimension."""
    return key2(U(seed), U(dim))


@njit(**_F)
def get1k(key, pixel, index):
    """Sampler.get1 for one (pixel, index) with key = dim_key(seed, dim): float32 in [0, 1)."""
    h = mix((U(pixel) & M32) ^ key)
    shuffle = mix(h ^ _K_SH1)
    s0 = mix(h ^ _K_C0_SH1)
    rev_i = owen_reversed(reverse_bits(U(index) & M32), shuffle)
    return reversed_to_float(owen_reversed(reverse_bits(rev_i), s0))


@njit(**_F)
def get2k(key, pixel, index):
    """Sampler.get2 for one (pixel, index) with key = dim_key(seed, dim): two float32 in [0, 1)."""
    h = mix((U(pixel) & M32) ^ key)
    shuffle = mix(h ^ _K_SH2)
    s0 = mix(h ^ _K_C0_SH2)
    s1 = mix(h ^ _K_C1_SH2)
    i_shuf = reverse_bits(owen_reversed(reverse_bits(U(index) & M32), shuffle))
    return (reversed_to_float(owen_reversed(i_shuf, s0)),
            reversed_to_float(owen_reversed(sobol1_reversed(i_shuf), s1)))


@njit(**_F)
def get1(seed, pixel, index, dim):
    """Sampler.get1 for one (pixel, index, dim)."""
    return get1k(dim_key(seed, dim), pixel, index)


@njit(**_F)
def get2(seed, pixel, index, dim):
    """Sampler.get2 for one (pixel, index, dim)."""
    return get2k(dim_key(seed, dim), pixel, index)


@njit(**_F)
def fill1(ctr, chunk, nrows, seed, pixel, index, dim, out):
    """out[i] = get1(seed, pixel[i], index[i], dim). pixel (N,) int64, index (N,) int64, out (N,) float32."""
    key = dim_key(seed, dim)
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            out[i] = get1k(key, pixel[i], index[i])
        done(ctr, b_ - a_)


@njit(**_F)
def fill2(ctr, chunk, nrows, seed, pixel, index, dim, out):
    """out[i] = get2(seed, pixel[i], index[i], dim). out (N, 2) float32."""
    key = dim_key(seed, dim)
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            a, b = get2k(key, pixel[i], index[i])
            out[i, 0] = a
            out[i, 1] = b
        done(ctr, b_ - a_)
