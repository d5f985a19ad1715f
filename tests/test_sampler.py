"""Tests of native/sampler.py (with the oracle tests/sampler_oracle.py): range, determinism, uniformity, (0,m,2)-net stratification,
decorrelation across dimensions and pixels, and the integration error against white noise.

Statistical tests use fixed sampler seeds (stated in each test) and χ² thresholds at the 1e-4
upper quantile of the χ² distribution, so a correct sampler fails them with probability ~1e-4
each; stratified samples give χ² *below* the white-noise expectation, so only the upper tail is
tested for uniformity.
"""
import numpy as np
import pytest
from scipy import stats

from native.sampler import Sampler
from tests import sampler_oracle as S
from tests.sampler_oracle import random_uniform

P_FAIL = 1e-4


def chi2_upper(observed, expected):
    """χ² statistic and its 1 - P_FAIL threshold (df = bins - 1)."""
    observed = np.asarray(observed, float).ravel()
    expected = np.broadcast_to(np.asarray(expected, float), observed.shape).ravel()
    chi2 = float(((observed - expected) ** 2 / expected).sum())
    return chi2, float(stats.chi2.ppf(1 - P_FAIL, observed.size - 1))


def pixels_and_indices(n_pixels, spp, first_pixel=0):
    """(n_pixels*spp,) int64 pixels and uint32 indices, every pixel taking samples 0..spp-1."""
    pixel = np.repeat(np.arange(first_pixel, first_pixel + n_pixels, dtype=np.int64), spp)
    index = np.tile(np.arange(spp, dtype=np.uint32), n_pixels)
    return pixel, index


# ---- bit-level building blocks ---------------------------------------------------------------

def test_reverse_bits_and_sobol_generators():
    rng = np.random.default_rng(1)
    x = rng.integers(0, 2**32, 5000, dtype=np.uint64).astype(np.uint32)
    ref = np.array([int(f"{int(v):032b}"[::-1], 2) for v in x], np.uint64).astype(np.uint32)
    assert np.array_equal(S.reverse_bits(x), ref)
    # Sobol dim 0 is van der Corput, dim 1 starts 0, 1/2, 3/4, 1/4, 3/8, 7/8, 5/8, 1/8 (Joe–Kuo m = 1, 3, 5).
    i = np.arange(8)
    assert np.allclose(S.sobol(i, 0) / 2**32, [0, .5, .25, .75, .125, .625, .375, .875])
    assert np.allclose(S.sobol(i, 1) / 2**32, [0, .5, .75, .25, .625, .125, .375, .875])
    # The first 2^k unscrambled points of dims (0, 1) are a (0, k, 2)-net.
    assert_net(np.stack([S.sobol(np.arange(1024), 0), S.sobol(np.arange(1024), 1)], 1) / 2**32, 10)


def test_owen_scramble_is_nested():
    """Owen scrambling keeps intervals [k/2^m, (k+1)/2^m) whole: values sharing their top m bits
    still share them after the scramble (and it is a bijection)."""
    rng = np.random.default_rng(2)
    seed = np.uint32(0x1234567)
    x = rng.integers(0, 2**32, 20000, dtype=np.uint64).astype(np.uint32)
    y = S.nested_uniform_scramble(x, np.full_like(x, seed))
    assert len(np.unique(y)) == len(np.unique(x))
    for m in (1, 4, 12):
        sh = np.uint32(32 - m)
        # top-m-bit prefix of the output depends only on the top-m-bit prefix of the input
        order = np.argsort(x >> sh)
        px, py = (x >> sh)[order], (y >> sh)[order]
        same = px[1:] == px[:-1]
        assert np.array_equal(py[1:][same], py[:-1][same])


def test_float_conversion_never_reaches_one():
    top = np.array([0xFFFFFFFF, 0xFFFFFF00, 0, 1], np.uint32)
    f = S._reversed_to_float(top)          # reverse(0xFFFFFFFF) = 0xFFFFFFFF, the largest value
    assert f.dtype == np.float32 and f[0] < 1.0 and f[0] == np.float32(1 - 2**-24)
    assert f[2] == 0.0


# ---- interface, range, determinism -----------------------------------------------------------

def test_shapes_range_and_determinism():
    pixel, index = pixels_and_indices(300, 64)
    a, b = Sampler(7), Sampler(7)
    for dim in (0, 1, 2, 17, 1000):
        v1, v2 = a.get1(pixel, index, dim), a.get2(pixel, index, dim)
        assert v1.shape == (len(pixel),) and v1.dtype == np.float32
        assert v2.shape == (len(pixel), 2) and v2.dtype == np.float32
        assert v1.min() >= 0 and v1.max() < 1 and v2.min() >= 0 and v2.max() < 1
        assert np.array_equal(v1, b.get1(pixel, index, dim))
        assert np.array_equal(v2, b.get2(pixel, index, dim))
        # dtype of the inputs does not matter, only their values
        assert np.array_equal(v2, b.get2(pixel.astype(np.uint32), index.astype(np.int64), dim))
        # element order does not matter: each value is a function of its own (pixel, index, dim)
        perm = np.random.default_rng(dim).permutation(len(pixel))
        assert np.array_equal(v2[perm], a.get2(pixel[perm], index[perm], dim))
    # another seed gives other values
    assert np.mean(Sampler(8).get2(pixel, index, 2) == a.get2(pixel, index, 2)) < 0.01
    w = random_uniform(7, pixel, index, 3)
    assert w.dtype == np.float32 and w.min() >= 0 and w.max() < 1
    assert np.array_equal(w, random_uniform(7, pixel, index, 3))


# ---- uniformity ------------------------------------------------------------------------------

@pytest.mark.parametrize("dim", [0, 5])
def test_uniform_across_pixels(dim):
    """Sample 0 of 2^16 different pixels (seed 3): independent draws, so χ² on a 32×32 grid
    follows χ²(1023) — this tests that the pixel hash randomises the sequences."""
    pixel = np.arange(1 << 16)
    index = np.zeros(1 << 16, np.uint32)
    p = Sampler(3).get2(pixel, index, dim)
    h = np.histogram2d(p[:, 0], p[:, 1], bins=32, range=[[0, 1], [0, 1]])[0]
    chi2, thr = chi2_upper(h, len(p) / 1024)
    assert chi2 < thr, (chi2, thr)
    q = Sampler(3).get1(pixel, index, dim)
    chi2, thr = chi2_upper(np.histogram(q, 256, (0, 1))[0], len(q) / 256)
    assert chi2 < thr, (chi2, thr)


def test_uniform_pooled_over_indices():
    """256 pixels × 256 samples (seed 4), dim 9: pooled 2D and 1D histograms are uniform."""
    pixel, index = pixels_and_indices(256, 256)
    p = Sampler(4).get2(pixel, index, 9)
    h = np.histogram2d(p[:, 0], p[:, 1], bins=64, range=[[0, 1], [0, 1]])[0]
    chi2, thr = chi2_upper(h, len(p) / 64**2)
    assert chi2 < thr
    q = Sampler(4).get1(pixel, index, 9)
    chi2, thr = chi2_upper(np.histogram(q, 1024, (0, 1))[0], len(q) / 1024)
    assert chi2 < thr


# ---- stratification --------------------------------------------------------------------------

def assert_net(points, k):
    """points: (2^k, 2) in [0,1): exactly one point in every 2^a × 2^(k-a) elementary interval."""
    assert len(points) == 2**k
    for a in range(k + 1):
        cx = np.floor(points[:, 0] * 2**a).astype(np.int64)
        cy = np.floor(points[:, 1] * 2**(k - a)).astype(np.int64)
        counts = np.bincount(cx * 2**(k - a) + cy, minlength=2**k)
        assert (counts == 1).all(), f"not a (0,{k},2)-net at {2**a}×{2**(k - a)}"


@pytest.mark.parametrize("k", [1, 4, 7, 10])
def test_get2_is_a_net_per_pixel(k):
    s = Sampler(11)
    for pixel_id, dim in [(0, 0), (5, 2), (12345, 3), (2**31 + 17, 40), (99, 1001)]:
        pixel = np.full(2**k, pixel_id, np.int64)
        pts = s.get2(pixel, np.arange(2**k, dtype=np.uint32), dim)
        assert_net(pts.astype(np.float64), k)
        # get1: one value in each of the 2^k intervals
        v = s.get1(pixel, np.arange(2**k, dtype=np.uint32), dim)
        assert (np.bincount(np.floor(v * 2**k).astype(int), minlength=2**k) == 1).all()


def test_every_aligned_block_is_a_net():
    """Progressive rendering: samples [j·2^k, (j+1)·2^k) of a pixel are a net too."""
    s = Sampler(12)
    k = 6
    for j in (1, 3, 100):
        idx = np.arange(j * 2**k, (j + 1) * 2**k, dtype=np.uint32)
        assert_net(s.get2(np.full(2**k, 42), idx, 7).astype(np.float64), k)


# ---- decorrelation ---------------------------------------------------------------------------

def pair_chi2(a, b, bins=16):
    h = np.histogram2d(a, b, bins=bins, range=[[0, 1], [0, 1]])[0]
    return chi2_upper(h, len(a) / bins**2)


def test_dimensions_are_decorrelated():
    """Seed 5, 1024 pixels × 64 samples. For the same (pixel, index), values of different dims
    (get2 coordinates and get1) are jointly uniform (χ² on 16×16) and uncorrelated
    (|r| < 4.5/√N: the standard error of r is 1/√N for independent values)."""
    pixel, index = pixels_and_indices(1024, 64)
    s = Sampler(5)
    n = len(pixel)
    streams = {
        "get2(2).x": s.get2(pixel, index, 2)[:, 0], "get2(2).y": s.get2(pixel, index, 2)[:, 1],
        "get2(3).x": s.get2(pixel, index, 3)[:, 0], "get2(10).y": s.get2(pixel, index, 10)[:, 1],
        "get1(2)": s.get1(pixel, index, 2), "get1(4)": s.get1(pixel, index, 4),
        "get1(5)": s.get1(pixel, index, 5),
    }
    names = list(streams)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if {a, b} == {"get2(2).x", "get2(2).y"}:
                continue                       # the two coordinates of one point: a net, tested above
            r = np.corrcoef(streams[a], streams[b])[0, 1]
            assert abs(r) < 4.5 / np.sqrt(n), (a, b, r)
            chi2, thr = pair_chi2(streams[a], streams[b])
            assert chi2 < thr, (a, b, chi2, thr)


def test_pixels_are_decorrelated():
    """Seed 6: the same index and dim in neighbouring pixels (p, p + 1) and (p, p + W) give
    independent values."""
    pixel, index = pixels_and_indices(2048, 32)
    s = Sampler(6)
    a = s.get2(pixel, index, 4)
    for offset in (1, 640):
        b = s.get2(pixel + offset, index, 4)
        for c in (0, 1):
            r = np.corrcoef(a[:, c], b[:, c])[0, 1]
            assert abs(r) < 4.5 / np.sqrt(len(pixel))
            chi2, thr = pair_chi2(a[:, c], b[:, c])
            assert chi2 < thr


# ---- integration error -----------------------------------------------------------------------

def per_pixel_estimates(points, f, n_pixels, spp):
    """(n_pixels,) per-pixel mean of f over each pixel's spp points."""
    return f(points[:, 0].astype(np.float64), points[:, 1].astype(np.float64)).reshape(n_pixels, spp).mean(1)


def test_integration_error_beats_white_noise():
    """1024 pixels × 256 samples, sampler seed 9, dim 2; white noise from random_uniform (seed 9,
    dims 100/101). Measured here: RMSE ratio white/Sobol ≈ 95 for ∫∫ x·y (smooth: Owen-scrambled
    nets converge as N^-1.5) and ≈ 3.6 for a disk indicator (discontinuous: N^-0.75, so the ratio
    is ~N^0.25 = 4). The white-noise RMSE itself must match its closed form √(Var f / 256)."""
    n_pix, spp = 1024, 256
    pixel, index = pixels_and_indices(n_pix, spp)
    sob = Sampler(9).get2(pixel, index, 2)
    white = np.stack([random_uniform(9, pixel, index, 100), random_uniform(9, pixel, index, 101)], 1)
    r2 = 0.4**2
    cases = [
        ("xy", lambda x, y: x * y, 0.25, 1 / 9 - 1 / 16, 30.0),
        ("disk", lambda x, y: ((x - .5)**2 + (y - .5)**2 < r2).astype(float), np.pi * r2,
         np.pi * r2 * (1 - np.pi * r2), 2.0),
    ]
    for name, f, exact, var, min_ratio in cases:
        e_s = per_pixel_estimates(sob, f, n_pix, spp) - exact
        e_w = per_pixel_estimates(white, f, n_pix, spp) - exact
        rmse_s, rmse_w = np.sqrt(np.mean(e_s**2)), np.sqrt(np.mean(e_w**2))
        # white noise: RMSE² estimated from 1024 pixels has relative s.d. ≈ √(2/1024) = 4.4%
        assert abs(rmse_w / np.sqrt(var / spp) - 1) < 0.15, (name, rmse_w)
        assert rmse_w / rmse_s > min_ratio, (name, rmse_w / rmse_s)
        # unbiased: the mean error over pixels is within 4.5 standard errors of 0
        assert abs(e_s.mean()) < 4.5 * rmse_s / np.sqrt(n_pix) + 1e-12, (name, e_s.mean())
