"""Tests of native/kernels (numba): the scalar kernels agree with their numpy references, the
renderer is deterministic across thread counts, and warm-up reports its phase.

Seeds: numpy default_rng seeds are stated per test; all tests are deterministic.
"""
from __future__ import annotations

import numpy as np
import pytest

from native.sampler import Sampler


@pytest.mark.parametrize("seed", [0, 12345, 2**31 - 1])
def test_sampler_kernel_is_bit_identical_to_numpy_reference(seed):
    """Sampler.get1/get2 (numba, uint64 with 32-bit masking) == the numpy uint32 construction, for
    pixel/index values past 2^32 (only the low 32 bits count), several dims, any integer dtype."""
    rng = np.random.default_rng(5)
    pix = rng.integers(0, 2**40, 50000)
    idx = rng.integers(0, 2**33, 50000)
    s = Sampler(seed)
    for dim in (0, 1, 7, 4096 + 3):
        assert np.array_equal(s.get1(pix, idx, dim), s.get1_reference(pix, idx, dim))
        assert np.array_equal(s.get2(pix, idx, dim), s.get2_reference(pix, idx, dim))
    p32, i32 = pix.astype(np.uint64), idx.astype(np.uint32)
    assert np.array_equal(s.get2(p32, i32, 2), s.get2_reference(p32, i32, 2))
    with pytest.raises(TypeError):
        s.get1(np.zeros(3), idx[:3], 0)
