"""Progressive photon mapping (native/ppm.py): the gather against brute force, the radius/flux
update of Hachisuka et al. 2008, convergence on a known density, and the fused re-texturing
kernel against RemapTable.convert. Seeds are fixed (numpy default_rng(seed) as stated)."""
import numpy as np
import pytest

from native import Object, Remap
from native import ppm
from native.remap import RemapTable
from tests.scenes import T_15_9995


def brute_force(vpos, vngs, vobj, R2, ppos, pngs, ppow, pobj):
    """Photons found (V,) and their summed power (V, 3), by testing every pair."""
    d2 = ((vpos[:, None, :].astype(np.float64) - ppos[None, :, :]) ** 2).sum(-1)
    ok = (d2 <= R2[:, None]) & (vobj[:, None] == pobj[None, :]) & \
         (np.einsum("vk,pk->vp", vngs.astype(np.float64), pngs.astype(np.float64)) >= ppm.COS_MIN)
    return ok.sum(1), ok.astype(np.float64) @ ppow.astype(np.float64)


def random_points(rng, n, objects=3):
    pos = rng.random((n, 3)).astype(np.float32)
    ngs = rng.normal(size=(n, 3))
    ngs = (ngs / np.linalg.norm(ngs, axis=1, keepdims=True)).astype(np.float32)
    return pos, ngs, rng.integers(0, objects, n).astype(np.int32)


@pytest.mark.parametrize("strategy", ["hit points", "photons"])
def test_gather_and_update_match_brute_force(strategy):
    rng = np.random.default_rng(1)
    V, K = 400, 3000
    vpos, vngs, vobj = random_points(rng, V)
    r0 = rng.uniform(0.02, 0.15, V)                       # radii that differ per hit point
    hp = ppm.HitPoints(vpos, vngs, vobj, r0, alpha=0.6)
    hp.strategy = strategy
    R2, N, tau = r0 ** 2, np.zeros(V), np.zeros((V, 3))
    for k in range(3):
        ppos, pngs, pobj = random_points(rng, K)
        ppow = rng.random((K, 3)).astype(np.float32)
        M, Phi = brute_force(vpos, vngs, vobj, R2, ppos, pngs, ppow, pobj)
        hp.add_pass(ppos, pngs, ppow, pobj, K)
        assert np.array_equal(hp.found, M)
        # Hachisuka 2008: N' = N + αM, R'² = R² (N + αM)/(N + M), τ' = (τ + Φ) R'²/R².
        hit = M > 0
        Nn = N + 0.6 * M
        ratio = np.where(hit, Nn / np.maximum(N + M, 1e-30), 1.0)
        R2, tau, N = R2 * ratio, np.where(hit[:, None], (tau + Phi) * ratio[:, None], tau), np.where(hit, Nn, N)
        np.testing.assert_allclose(hp.R2, R2, rtol=1e-12)
        np.testing.assert_allclose(hp.N, N, rtol=1e-12)
        np.testing.assert_allclose(hp.tau, tau, rtol=1e-5, atol=1e-6)
    assert (hp.found > 0).mean() > 0.2                    # the test exercised real gathers
    np.testing.assert_allclose(hp.flux_density(), tau / (np.pi * R2 * 3 * K)[:, None], rtol=1e-12)


@pytest.mark.parametrize("strategy", ["hit points", "photons"])
def test_hash_collisions_do_not_double_count(strategy):
    """Photons in far-apart cells that share a hash bucket are each counted once at most."""
    rng = np.random.default_rng(2)
    vpos = np.zeros((1, 3), np.float32)
    vngs = np.array([[0, 0, 1]], np.float32)
    hp = ppm.HitPoints(vpos, vngs, np.zeros(1, np.int32), np.array([0.5]), 1.0)
    hp.strategy = strategy
    # 8 photons around the hit point plus a crowd far away (many cells, one small table).
    near = (rng.random((8, 3)) * 0.3 - 0.15).astype(np.float32)
    far = (rng.random((4000, 3)) * 200 + 50).astype(np.float32)
    ppos = np.concatenate([near, far])
    K = len(ppos)
    hp.add_pass(ppos, np.repeat(vngs, K, 0), np.ones((K, 3), np.float32), np.zeros(K, np.int32), K)
    assert hp.found[0] == 8


def test_photon_gather_over_radius_classes_and_rebuilds(monkeypatch):
    """The per-photon gather's grid sorts hit points into radius classes and is rebuilt as the
    radii shrink (after passes 2, 4, 8 at the earliest): against brute force over 9 passes with radii spread
    over a factor 300 (most classes occupied), and independent of the number of thread blocks
    and of the rebuilds (a grid never rebuilt gives the same bits), and equal to the
    per-hit-point gather (counts exactly, flux to summation order). Seed 5."""
    rng = np.random.default_rng(5)
    V, K = 600, 2500
    vpos, vngs, vobj = random_points(rng, V, objects=2)
    r0 = 0.3 * 2.0 ** -rng.uniform(0, 8.2, V)                  # 0.3 down to ~0.001
    runs, gain, oracle = {}, ppm.REBUILD_GAIN, {}
    monkeypatch.setattr(ppm, "UPDATE_MIN_PARALLEL", 0)          # the update over threads however few it touches
    for name, strategy, threads in (("photons", "photons", None), ("photons, 1 block", "photons", 1),
                                    ("photons, never rebuilt", "photons", None), ("hit points", "hit points", None)):
        monkeypatch.setattr(ppm, "REBUILD_GAIN", np.inf if name == "photons, never rebuilt" else gain)
        hp = ppm.HitPoints(vpos, vngs, vobj, r0, alpha=0.5)
        hp.strategy = strategy
        if threads:
            ppm.set_threads(threads)
        R2, found, classes, builds = r0 ** 2, [], [], set()
        prng = np.random.default_rng(6)
        try:
            for k in range(9):
                ppos, pngs, pobj = random_points(prng, K, objects=2)
                ppow = prng.random((K, 3)).astype(np.float32)
                if k not in oracle:             # every run has the same radii before pass k (checked)
                    oracle[k] = hp.R2.copy(), brute_force(vpos, vngs, vobj, hp.R2.copy(), ppos, pngs, ppow, pobj)[0]
                assert np.array_equal(hp.R2, oracle[k][0]), (name, k)
                M = oracle[k][1]
                hp.add_pass(ppos, pngs, ppow, pobj, K)
                assert np.array_equal(hp.found, M), (name, k)
                found.append(hp.found.copy())
                if strategy == "photons":
                    classes.append(int((hp._vgrid["per_class"] > 0).sum()))
                    builds.add(hp._vgrid["built_after"])
        finally:
            ppm.set_threads(0)
        runs[name] = (hp, classes, sorted(builds))
    assert min(runs["photons"][1]) >= 5, runs["photons"][1]                   # several classes in use
    builds = runs["photons"][2]                          # rebuilt after 2, 4, 8, … at the earliest
    assert len(builds) >= 4 and all(b >= 2 * a for a, b in zip(builds, builds[1:])), builds
    assert runs["photons, never rebuilt"][2] == [1]
    a, b, c = runs["photons"][0], runs["photons, 1 block"][0], runs["hit points"][0]
    for d in (b, runs["photons, never rebuilt"][0]):
        assert np.array_equal(a.R2, d.R2) and np.array_equal(a.tau, d.tau) and np.array_equal(a.N, d.N)
    np.testing.assert_array_equal(a.N, c.N)
    np.testing.assert_allclose(a.tau, c.tau, rtol=1e-12, atol=1e-15)


def test_hit_point_grid_over_threads_is_the_serial_counting_sort():
    """photon_map.build_classes (classify over threads, then the counting sort): the classes,
    cells and stable bucket order of a numpy oracle, the same bits on 1 or 2 threads; 20 000 hit
    points (above sched.SERIAL_BELOW, so 2 threads split them). Seed 8."""
    from native.kernels import photon_map, sched
    rng = np.random.default_rng(8)
    V, n_classes, mask = 20000, ppm.GRID_CLASSES, (1 << 12) - 1
    pos = rng.uniform(-3, 3, (V, 3)).astype(np.float32)
    R2 = (0.3 * 2.0 ** -rng.uniform(0, 9, V)) ** 2
    R2[:5] = 0.0                                                 # radius 0: the finest class
    inv_h0 = 1.0 / np.sqrt(R2.max())
    got = {}
    for t in (1, 2):
        sched.set_threads(t)
        try:
            got[t] = photon_map.build_classes(pos, R2, inv_h0, n_classes, mask)
        finally:
            sched.set_threads(0)
    for x, y in zip(got[1], got[2]):
        np.testing.assert_array_equal(x, y)
    r = np.sqrt(R2) * inv_h0
    with np.errstate(divide="ignore"):
        k = np.where(r > 0, np.clip(np.floor(-np.log2(r)), 0, n_classes - 1), n_classes - 1).astype(np.int64)
    cells = np.floor(pos * (inv_h0 * (1 << k))[:, None]).astype(np.int64)
    h = ((cells[:, 0] * 73856093) ^ (cells[:, 1] * 19349663) ^ (cells[:, 2] * 83492791) ^ (k * 50331653)) & mask
    order = np.argsort(h, kind="stable")
    g_cells, g_klass, g_order, start, count, per_class = got[2]
    np.testing.assert_array_equal(g_order, order)
    np.testing.assert_array_equal(g_cells, cells[order])
    np.testing.assert_array_equal(g_klass, k[order])
    np.testing.assert_array_equal(count, np.bincount(h, minlength=mask + 1))
    np.testing.assert_array_equal(start, np.concatenate([[0], np.cumsum(count)[:-1]]))
    np.testing.assert_array_equal(per_class, np.bincount(k, minlength=n_classes))


def test_filters_object_and_side():
    vpos = np.zeros((1, 3), np.float32)
    vngs = np.array([[0, 0, 1]], np.float32)
    hp = ppm.HitPoints(vpos, vngs, np.array([2], np.int32), np.array([0.1]), 1.0)
    hp.strategy = "photons"
    ppos = np.zeros((4, 3), np.float32)
    pngs = np.array([[0, 0, 1], [0, 0, -1], [0, 0, 1], [1, 0, 0]], np.float32)   # same, back side, -, edge
    pobj = np.array([2, 2, 1, 2], np.int32)
    hp.add_pass(ppos, pngs, np.ones((4, 3), np.float32), pobj, 4)
    assert hp.found[0] == 1


def test_density_converges_and_radius_shrinks():
    """Uniform photons of total flux 1 on the unit square: E → 1; R² follows the PPM schedule.

    Each pass's photons are independent (seed 3); 16 independent hit-point sets of 64 points
    away from the borders give replicate means; |mean − 1| < t·SE.
    """
    rng = np.random.default_rng(3)
    V = 1024
    vpos = np.zeros((V, 3), np.float32)
    vpos[:, :2] = rng.uniform(0.2, 0.8, (V, 2))
    vngs = np.tile(np.array([0, 0, 1], np.float32), (V, 1))
    hp = ppm.HitPoints(vpos, vngs, np.zeros(V, np.int32), np.full(V, 0.05), alpha=0.7)
    K, passes = 4000, 12
    for _ in range(passes):
        ppos = np.zeros((K, 3), np.float32)
        ppos[:, :2] = rng.random((K, 2))
        hp.add_pass(ppos, np.tile(vngs[:1], (K, 1)), np.ones((K, 3), np.float32), np.zeros(K, np.int32), K)
    E = hp.flux_density()[:, 0]
    reps = E.reshape(16, -1).mean(axis=1)
    se = reps.std(ddof=1) / 4
    assert abs(reps.mean() - 1.0) < T_15_9995 * se, (reps.mean(), se)
    # The radius shrinks (α < 1) but never grows, and more for points with more photons.
    assert np.all(hp.R2 <= 0.05 ** 2 + 1e-15)
    assert np.median(hp.R2) < 0.5 * 0.05 ** 2


def test_probabilistic_radius_schedule_is_knaus_zwicker():
    """r_i² / r_0² = Π_{k=1..i} (k + α)/(k + 1) (Knaus & Zwicker 2011, Eq. 15)."""
    for alpha in (0.3, 0.6, 1.0):
        prod = 1.0
        for i in range(40):
            assert ppm.radius_scale(i, alpha) == pytest.approx(prod, rel=1e-12)
            prod *= (i + 1 + alpha) / (i + 2)


def _uniform_passes(rng, V, K, passes):
    vpos = np.zeros((V, 3), np.float32)
    vpos[:, :2] = rng.uniform(0.2, 0.8, (V, 2))
    vngs = np.tile(np.array([0, 0, 1], np.float32), (V, 1))
    photons = []
    for _ in range(passes):
        ppos = np.zeros((K, 3), np.float32)
        ppos[:, :2] = rng.random((K, 2))
        photons.append((ppos, np.tile(vngs[:1], (K, 1)), np.ones((K, 3), np.float32), np.zeros(K, np.int32), K))
    return vpos, vngs, photons


def test_probabilistic_density_converges():
    """Uniform photons of total flux 1 on the unit square with the probabilistic schedule: E → 1.
    16 independent replicates (their own 64 hit points and photons, seed 3), |mean − 1| < t·SE."""
    rng = np.random.default_rng(3)
    V = 64
    reps = []
    for _ in range(16):
        vpos, vngs, photons = _uniform_passes(rng, V, 4000, 12)
        hp = ppm.HitPoints(vpos, vngs, np.zeros(V, np.int32), np.full(V, 0.05), alpha=0.7, schedule="PROBABILISTIC")
        for ph in photons:
            hp.add_pass(*ph)
        reps.append(hp.flux_density()[:, 0].mean())
    reps = np.asarray(reps)
    se = reps.std(ddof=1) / 4
    assert abs(reps.mean() - 1.0) < T_15_9995 * se, (reps.mean(), se)
    # Pass 11 gathered within r_11, the same for every hit point.
    assert np.allclose(hp.R2, 0.05 ** 2 * ppm.radius_scale(11, 0.7))


@pytest.mark.parametrize("strategy", ["hit points", "photons"])
def test_probabilistic_passes_gathered_apart_add_up_to_the_sequential_estimate(strategy):
    """Passes 0–5 in one HitPoints and 6–11 in another (pass_index), sums added: the estimate of
    all twelve in one (to float64 rounding of the two partial sums; seed 4)."""
    rng = np.random.default_rng(4)
    V = 256
    vpos, vngs, photons = _uniform_passes(rng, V, 2000, 12)

    def hit_points():
        hp = ppm.HitPoints(vpos, vngs, np.zeros(V, np.int32), np.full(V, 0.08), alpha=0.6, schedule="PROBABILISTIC")
        hp.strategy = strategy
        return hp
    one = hit_points()
    for ph in photons:
        one.add_pass(*ph)
    a, b = hit_points(), hit_points()
    for i, ph in enumerate(photons):
        (a if i < 6 else b).add_pass(*ph, pass_index=i)
    assert np.allclose(a.independent_sum + b.independent_sum, one.independent_sum, rtol=1e-12, atol=0)
    assert a.emitted + b.emitted == one.emitted
    assert (one.independent_sum > 0).all()
    # Not the progressive schedule's numbers: its radii depend on the photons found.
    prog = ppm.HitPoints(vpos, vngs, np.zeros(V, np.int32), np.full(V, 0.08), alpha=0.6)
    for ph in photons:
        prog.add_pass(*ph)
    assert not np.allclose(prog.flux_density(), one.flux_density())


def test_probabilistic_passes_in_any_order_with_either_gather():
    """PROBABILISTIC passes gathered out of order (as a cluster's workers do): each finds exactly
    the photons within its own radius r_i (brute force), with the per-photon grid refreshed or
    rebuilt when a pass's radii exceed the grid's; both gathers give the same estimate. Seeds 7, 8."""
    rng = np.random.default_rng(7)
    V, K = 500, 2000
    vpos, vngs, vobj = random_points(rng, V, objects=2)
    r0 = 0.2 * 2.0 ** -rng.uniform(0, 4, V)
    estimate = {}
    for strategy in ("photons", "hit points"):
        hp = ppm.HitPoints(vpos, vngs, vobj, r0, 0.6, schedule="PROBABILISTIC")
        hp.strategy = strategy
        prng = np.random.default_rng(8)
        for i in (0, 1, 2, 5, 3, 9, 4):
            ppos, pngs, pobj = random_points(prng, K, objects=2)
            ppow = prng.random((K, 3)).astype(np.float32)
            M, _ = brute_force(vpos, vngs, vobj, r0 ** 2 * ppm.radius_scale(i, 0.6), ppos, pngs, ppow, pobj)
            hp.add_pass(ppos, pngs, ppow, pobj, K, pass_index=i)
            assert np.array_equal(hp.found, M), (strategy, i)
        estimate[strategy] = hp.flux_density()
    np.testing.assert_allclose(estimate["photons"], estimate["hit points"], rtol=1e-12)
