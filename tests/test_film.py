"""Tests of native/film.py: Cycles' filter table, the distribution of filter offsets, and the
film's accumulation (mean, NaN guard, layout).

Uniform inputs come from numpy's default_rng with the seeds stated; χ² thresholds are the
1 - 1e-4 quantiles, so a correct implementation fails each with probability ~1e-4.
"""
import numpy as np
import pytest
from scipy import stats

from native.film import (FILTER_TABLE_SIZE, Film, filter_density, filter_function, filter_offsets,
                         filter_table)

P_FAIL = 1e-4
FILTERS = [("BOX", 1.0), ("BLACKMAN_HARRIS", 1.5), ("BLACKMAN_HARRIS", 1.0), ("GAUSSIAN", 1.5)]


def chi2_test(counts, probs):
    counts = np.asarray(counts, float)
    n = counts.sum()
    expected = n * np.asarray(probs, float)
    chi2 = float(((counts - expected) ** 2 / expected).sum())
    return chi2, float(stats.chi2.ppf(1 - P_FAIL, len(counts) - 1))


def table_bin_probabilities(table, edges):
    """Exact bin probabilities of lookup(table, u) - 0.5 for u ~ U[0, 1]: u is uniform over the
    1023 segments, and within segment k the value runs linearly from table[k] to table[k+1]."""
    a, b = table[:-1, None] - 0.5, table[1:, None] - 0.5
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    e = np.asarray(edges)[None, :]
    span = np.where(hi > lo, hi - lo, 1.0)
    below = np.where(hi > lo, np.clip((e - lo) / span, 0, 1), (e >= lo).astype(float))
    return np.diff(below.mean(axis=0))


def filter_bin_probabilities(filter_type, width, edges):
    """Bin probabilities of the normalised analytic filter (fine trapezoid integration)."""
    half = filter_function(filter_type, width)[1] / 2
    xs = np.linspace(-half, half, 400001)
    d = filter_density(filter_type, width, xs)
    cdf = np.concatenate([[0], np.cumsum((d[1:] + d[:-1]) / 2 * np.diff(xs))])
    return np.diff(np.interp(edges, xs, cdf))


# ---- the table ---------------------------------------------------------------------------------

def test_table_has_cycles_layout():
    for ft, w in FILTERS:
        t = filter_table(ft, w)
        half = filter_function(ft, w)[1] / 2       # BOX 0.5, BH ±filter_width, Gaussian ±1.5·width
        assert t.shape == (FILTER_TABLE_SIZE,)
        assert t[511] == pytest.approx(0.5, abs=1e-7)              # centre entry: the pixel centre
        assert t[0] == pytest.approx(0.5 - half) and t[1022] == pytest.approx(0.5 + half)
        assert t[1023] == 0.0                                      # Cycles never fills the last entry
        assert np.all(np.diff(t[:1023]) > 0)
        assert np.allclose(t[511 - np.arange(512)] - 0.5, -(t[511 + np.arange(512)] - 0.5), atol=1e-6)
    assert filter_function("BLACKMAN_HARRIS", 1.5)[1] == 3.0       # Cycles: width *= 2
    assert filter_function("GAUSSIAN", 1.5)[1] == 4.5              # Cycles: width *= 3
    # Blackman–Harris as in film.cpp: ~0 at the table ends, 1 at the centre (0.35875+0.48829+0.14128+0.01168)
    f, w = filter_function("BLACKMAN_HARRIS", 1.5)
    assert f(np.array([0.0]))[0] == pytest.approx(1.0, abs=1e-12)
    assert f(np.array([w / 2]))[0] == pytest.approx(0.35875 - 0.48829 + 0.14128 - 0.01168)
    with pytest.raises(ValueError):
        filter_table("MITCHELL", 1.0)
    with pytest.raises(ValueError):
        filter_table("BOX", 0.0)


@pytest.mark.parametrize("filter_type,width", FILTERS)
def test_offsets_follow_the_cycles_table(filter_type, width):
    """2^20 offsets from white-noise u (seed 30): per-axis 64-bin χ² against the exact
    distribution of Cycles' table, and a 12×12 χ² of (x, y) against the product of marginals."""
    u = np.random.default_rng(30).random((1 << 20, 2))
    off = filter_offsets(filter_type, width, u)
    assert off.shape == u.shape and off.dtype == np.float64
    table = filter_table(filter_type, width)
    half = filter_function(filter_type, width)[1] / 2
    edges = np.linspace(-max(half, 0.5), max(half, 0.5), 65)
    probs = table_bin_probabilities(table, edges)
    for axis in (0, 1):
        counts = np.histogram(off[:, axis], len(edges) - 1, (edges[0], edges[-1]))[0]   # uniform bins: fast
        keep = probs * len(u) >= 5
        chi2, thr = chi2_test(counts[keep], probs[keep] / probs[keep].sum())
        assert chi2 < thr, (axis, chi2, thr)
    e2 = np.linspace(-max(half, 0.5), max(half, 0.5), 13)
    p1 = table_bin_probabilities(table, e2)
    h = np.histogram2d(off[:, 0], off[:, 1], [e2, e2])[0]
    p2 = np.outer(p1, p1)
    keep = p2 * len(u) >= 5
    chi2, thr = chi2_test(h[keep], p2[keep] / p2[keep].sum())
    assert chi2 < thr


@pytest.mark.parametrize("filter_type,width", [("BLACKMAN_HARRIS", 1.5), ("GAUSSIAN", 1.5)])
def test_offsets_follow_the_filter(filter_type, width):
    """χ² of 2^20 offsets (seed 31) against the normalised filter f itself, in 40 bins over the
    region where f > 2% of its peak (|v| < 1.13 px for BH 1.5, < 1.05 px for Gaussian 1.5).
    There Cycles' piecewise-linear inverse CDF matches f to ~0.1% (noncentrality ~1, invisible);
    in the tails it does not (one table cell holds 1/1023 of the mass where f is ~0: the outer
    bins get up to ~12× their share, 0.1% of all samples), so over the whole support we bound
    the total variation distance instead, measured 0.11% (BH 1.5) and 0.18% (Gaussian 1.5).
    The same χ² rejects a filter 5% too wide."""
    f, table_width = filter_function(filter_type, width)
    half = table_width / 2
    v = np.linspace(0, half, 100001)
    c = v[np.argmax(f(v) < 0.02 * f(np.zeros(1))[0])]
    u = np.random.default_rng(31).random((1 << 20, 2))
    inner = np.linspace(-c, c, 41)
    for w_check, should_pass in ((width, True), (width * 1.05, False)):
        off = filter_offsets(filter_type, w_check, u)[:, 0]
        counts = np.histogram(off, len(inner) - 1, (inner[0], inner[-1]))[0]          # uniform bins: fast
        probs = filter_bin_probabilities(filter_type, width, inner)
        chi2, thr = chi2_test(counts, probs / probs.sum())
        assert (chi2 < thr) == should_pass, (w_check, chi2, thr)
    edges = np.linspace(-half, half, 61)
    tv = 0.5 * np.abs(table_bin_probabilities(filter_table(filter_type, width), edges)
                      - filter_bin_probabilities(filter_type, width, edges)).sum()
    assert tv < 2.5e-3, tv


def test_box_offsets_are_uniform():
    """BOX: offsets stay in the pixel ([-0.5, 0.5]) and are uniform (the unfilled last table entry
    interpolates from +0.5 back to -0.5 and exactly supplies the missing mass). Seed 32."""
    u = np.random.default_rng(32).random((1 << 20, 2))
    off = filter_offsets("BOX", 1.0, u)
    assert off.min() >= -0.5 and off.max() <= 0.5
    for axis in (0, 1):
        counts = np.histogram(off[:, axis], 100, (-0.5, 0.5))[0]
        chi2, thr = chi2_test(counts, np.full(100, 0.01))
        assert chi2 < thr
    # the edges of u map to the pixel edges and the centre to the centre
    edge = filter_offsets("BOX", 1.0, np.array([[0.0, 511 / 1023], [1022 / 1023, 1.0]]))
    assert np.allclose(edge, [[-0.5, 0.0], [0.5, -0.5]], atol=1e-9)


# ---- the film ----------------------------------------------------------------------------------

def test_image_is_the_mean():
    rng = np.random.default_rng(33)
    w, h = 7, 5
    film = Film(w, h, passes=("Combined", "Extra"))
    pixel = rng.integers(0, w * h - 3, 2000)          # the last 3 pixels never get samples
    rgb = rng.random((2000, 3)).astype(np.float32)
    film.add_count(pixel)
    assert film.add(pixel[:1000], rgb[:1000]) == 0
    assert film.add(pixel[1000:], rgb[1000:]) == 0
    film.add(pixel, 2 * rgb, "Extra")
    img = film.image()
    assert img.shape == (h, w, 3) and img.dtype == np.float32
    counts = np.bincount(pixel, minlength=w * h)
    for p in range(w * h):
        row, col = divmod(p, w)                       # flat index = row * W + col, row 0 at the top
        expect = rgb[pixel == p].astype(np.float64).mean(0) if counts[p] else np.zeros(3)
        assert np.allclose(img[row, col], expect, rtol=1e-6, atol=1e-7)
    assert np.allclose(film.image("Extra"), 2 * img, rtol=1e-6)
    assert (img[-1, -3:] == 0).all()
    # The same bits as a per-call, per-channel np.bincount (each call's samples of a pixel summed
    # in order, then added to the pass's sum).
    ref = np.zeros((w * h, 3))
    for part in (slice(0, 1000), slice(1000, None)):
        for c in range(3):
            ref[:, c] += np.bincount(pixel[part], weights=rgb[part, c], minlength=w * h)
    assert np.array_equal(film.sums["Combined"], ref)
    assert np.array_equal(film.counts, counts)
    rgba = film.rgba()
    assert rgba.shape == (h, w, 4) and rgba.dtype == np.float32
    assert (rgba[..., 3] == 1).all() and np.array_equal(rgba[..., :3], img)


def test_several_contributions_per_sample():
    """Two contributions (e.g. emission and a light sample) to one camera sample: their sum, not
    their mean, is the sample's value."""
    film = Film(2, 1)
    film.add_count(np.array([0, 0, 1]))
    film.add(np.array([0, 0, 1]), np.array([[1, 1, 1], [3, 3, 3], [2, 2, 2]], np.float32))
    film.add(np.array([0, 1]), np.array([[2, 2, 2], [1, 1, 1]], np.float32))
    assert np.allclose(film.image()[0, :, 0], [(1 + 3 + 2) / 2, 3])


def test_nan_guard():
    film = Film(4, 4)
    pixel = np.array([0, 1, 2, 3, 0])
    rgb = np.array([[1, 1, 1], [np.nan, 0, 0], [0, np.inf, 0], [0, 0, -np.inf], [3, 3, 3]], np.float32)
    film.add_count(np.array([0, 0, 1, 2, 3]))
    assert film.add(pixel, rgb) == 3
    assert film.add(np.array([5]), np.array([[np.nan] * 3], np.float32)) == 1
    assert film.nan_count == 4
    img = film.image()
    assert np.isfinite(img).all()
    assert np.allclose(img[0, 0], 2) and (img[0, 1:] == 0).all()


def test_bad_input():
    film = Film(3, 3)
    with pytest.raises(KeyError):
        film.add(np.array([0]), np.ones((1, 3), np.float32), "Nope")
    with pytest.raises(ValueError):
        film.add(np.array([0, 1]), np.ones((1, 3), np.float32))
    with pytest.raises(IndexError):
        film.add(np.array([9]), np.ones((1, 3), np.float32))
    with pytest.raises(ValueError):
        Film(0, 3)
    with pytest.raises(ValueError):
        filter_offsets("BOX", 1.0, np.zeros(4))


def test_alpha_is_one_minus_the_mean_transparency():
    """Film.alpha: saturate(1 − Σ t / count) per pixel (Cycles' film_transparency_to_alpha), 1
    without samples; non-finite t dropped and counted."""
    film = Film(3, 1)
    film.add_count(np.array([0, 0, 1, 1]))
    film.add_transparent(np.array([0, 0, 1, 1, 1]), np.array([0.25, 0.5, 1.0, 1.5, np.nan]))
    assert film.nan_count == 1
    np.testing.assert_allclose(film.alpha()[0], [1 - 0.375, 0.0, 1.0], rtol=0, atol=1e-7)
    assert film.rgba()[0, :, 3].tolist() == film.alpha()[0].tolist()
    with pytest.raises(IndexError):
        film.add_transparent(np.array([3]), np.zeros(1))


@pytest.fixture(scope="module")
def holdout_renders(tmp_path_factory):
    """The furnace sphere (tests/scenes.py, 12², world 1) with a constant Holdout of weight 0.4
    (its diffuse scaled by 0.6, as a Mix Shader reduces it), Film > Transparent on: {method: image}
    for PT, ACP, B and CEL (the sphere a remapping object), 4 spp, seed 2, and PT again of the scene
    saved and loaded (Scene.save keeps both); "CEL opaque": CEL without the Holdout; "held": PT of
    the sphere, plain diffuse, its object a holdout and Film > Transparent off, saved and loaded,
    "held CEL": CEL of it, the sphere a remapping object."""
    import dataclasses
    from native import Scene, Settings, render
    from tests.scenes import furnace_scene
    s = furnace_scene(albedo=0.5, res=12)
    s.film_transparent = True
    s.materials[0] = dataclasses.replace(s.materials[0], diffuse=(0.3, 0.3, 0.3), holdout=0.4)
    path = str(tmp_path_factory.mktemp("holdout") / "s.npz")
    s.save(path)
    out = {"PT": render(s, Settings(method="PT", samples=4, seed=2)).image,
           "PT again": render(Scene.load(path), Settings(method="PT", samples=4, seed=2)).image}
    held = furnace_scene(albedo=0.5, res=12)
    held.objects[0] = dataclasses.replace(held.objects[0], holdout=True)
    held.save(path)
    out["held"] = render(Scene.load(path), Settings(method="PT", samples=4, seed=2)).image
    held.objects[0].remap.enabled = True
    out["held CEL"] = render(held, Settings(method="CEL", samples=4, seed=2)).image
    s.objects[0].remap.enabled = True
    for m in ("ACP", "B", "CEL"):
        out[m] = render(s, Settings(method=m, samples=4, seed=2)).image
    s.materials[0] = dataclasses.replace(s.materials[0], holdout=0.0)
    out["CEL opaque"] = render(s, Settings(method="CEL", samples=4, seed=2)).image
    return out


@pytest.mark.parametrize("method", ["PT", "ACP", "B", "CEL"])
def test_holdout_and_film_transparent_alpha(holdout_renders, method):
    """kernels/holdout.py: a camera path on the sphere (throughput 1 there) takes 0.4 off the
    alpha, one that escapes takes all of it and adds no colour (the world is left out); the same
    seed gives the same image. CEL's cel colour there is 0.6 of the one without the Holdout."""
    img = holdout_renders[method]
    a = img[..., 3]
    np.testing.assert_allclose(a[5:7, 5:7], 0.6, rtol=0, atol=1e-6)          # the sphere's centre
    assert (a[0, 0] == 0.0) and (img[0, 0, :3] == 0.0).all()                 # the world
    assert img[5:7, 5:7, :3].mean() > 0.02                                    # the sphere stays lit
    if method == "PT":
        assert np.array_equal(img, holdout_renders["PT again"])
    if method == "CEL":
        np.testing.assert_allclose(img[5:7, 5:7, :3], 0.6 * holdout_renders["CEL opaque"][5:7, 5:7, :3], rtol=1e-5)


def test_object_holdout_alpha(holdout_renders):
    """An object held out (records.Object.holdout, kept by Scene.save): where the camera sees it
    alpha 0 and no colour, without Film > Transparent; the world around stays, opaque (PT, and
    CEL on the sphere as a remapping object)."""
    for img in (holdout_renders["held"], holdout_renders["held CEL"]):
        assert (img[5:7, 5:7] == 0.0).all()                                  # the sphere: RGBA 0
        np.testing.assert_allclose(img[0, 0], 1.0, rtol=0, atol=1e-6)        # the world (radiance 1), alpha 1
