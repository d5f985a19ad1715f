"""One frame over a Dask cluster (native/distributed/).

The in-process tests render the tiles of a cluster render one by one (render_tile, the function a
worker runs) and merge them as the client does, for every per-sample method. The cluster tests
start a real dask.distributed cluster on loopback — `python -m distributed.cli.dask_scheduler`
and two `dask_worker` processes over TCP, the programs a user starts — and kill it at teardown.

Equality bound. A cluster render adds the same float32 sample values as a one-process render, in
another order (per tile, then tile by tile). Float64 sums of n terms in two orders differ by at
most about n·2^-53·Σ|x| (Higham, "Accuracy and Stability of Numerical Algorithms", §4.2): for
these images (n ≤ 64 samples) under 1e-14 relative, far below half a float32 ulp (3e-8), so each
pixel of the float32 mean image may differ by at most one float32 ulp, and only where the float64
mean lies within 1e-14 of a float32 rounding boundary. The tests assert ≤ 1 ulp; measured here:
every pixel bit-identical (0 ulp) for PT, ACP, A1–A3, B, CEL and IMAGE at 24×24 and 32×32,
and for FTV with the probabilistic schedule (its photon passes' sums Σ Φ_i / r_i² added in
blocks, the same bound).
"""
from __future__ import annotations

import os
import re
import signal
import socket
import threading
import time

import numpy as np
import pytest

from native import SettingsError, Settings, render
from native import distributed as nd
from native.integrators import progressive, registry
from tests.dask_cluster import START_TIMEOUT, Cluster
from tests.scenes import sphere_on_floor

RENDER_LIMIT = 120.0          # s after which a cluster test's progress callback stops its render


def ulps(a, b) -> int:
    """Largest distance between a and b in float32 units in the last place."""
    a, b = np.asarray(a, np.float32), np.asarray(b, np.float32)
    assert a.shape == b.shape and np.isfinite(a).all() and np.isfinite(b).all()
    ia = a.view(np.int32).astype(np.int64)
    ib = b.view(np.int32).astype(np.int64)
    ia = np.where(ia < 0, np.int64(-2**31) - ia, ia)        # monotone integer order of floats
    ib = np.where(ib < 0, np.int64(-2**31) - ib, ib)
    return int(np.abs(ia - ib).max())


def scene(res=24):
    return sphere_on_floor(remap=True, ramp=[[0, 0, 1], [1, 0, 0]], res=res)


# -- without a cluster ----------------------------------------------------------------------------

@pytest.mark.parametrize("w,h,spp,tasks", [(32, 32, 16, 8), (32, 20, 3, 12), (5, 7, 1, 1), (8, 8, 64, 0),
                                           (16, 4, 2, 100)])
def test_plan_covers_every_sample_of_every_pixel_once(w, h, spp, tasks):
    tiles = nd.plan(w, h, spp, tasks)
    cover = np.zeros((spp, h), int)
    for t in tiles:
        assert 0 <= t.a < t.b <= spp and 0 <= t.row0 < t.row1 <= h
        cover[t.a:t.b, t.row0:t.row1] += 1
    assert (cover == 1).all()
    if tasks:
        assert len(tiles) == min(tasks, spp * h)


def _merge_in_process(s, st, tasks):
    """What a cluster render computes, with the tiles rendered in this process."""
    method = registry.per_sample(st.method)
    fctx = progressive.FilmContext.of(s, st)
    tiles = nd.plan(s.width, s.height, st.samples, tasks)
    merged = nd._Merge(s.width, s.height, method.passes(fctx), tiles)
    key = f"in-process-{st.method}-{tasks}"
    try:
        for i in reversed(range(len(tiles))):                 # finishing out of order changes nothing
            merged.add(i, nd.render_tile(st, key, tiles[i], s))
    finally:
        nd.release(key)
    return merged.result(method.passes(fctx), method.finisher(fctx))


@pytest.mark.parametrize("method", ["PT", "ACP", "A1", "A2", "A3", "B", "CEL", "IMAGE"])
def test_merged_tiles_equal_the_one_process_render(method):
    s = scene(24)
    st = Settings(method=method, samples=6, seed=5).validated()
    one = render(s, st)
    for tasks in (4, 9):                 # 4 sample blocks; 6 sample blocks x 2 row blocks
        r = _merge_in_process(s, st, tasks)
        assert r.samples == one.samples == 6
        assert ulps(r.image, one.image) <= 1
        assert sorted(r.passes) == sorted(one.passes)
        for name in one.passes:
            assert ulps(r.passes[name], one.passes[name]) <= 1, name


def test_bad_address_and_unsplittable_method_are_rejected_before_connecting():
    s = scene(8)
    for bad in ("", "render-01", "http://render-01:8786", "tcp://render-01:port", "tcp://:8786"):
        with pytest.raises(nd.ClusterError, match="scheduler address|no scheduler address"):
            nd.render(s, Settings(samples=1), bad)
    with pytest.raises(SettingsError, match="FTV over a cluster needs ftv_radius_schedule = PROBABILISTIC"):
        nd.render(s, Settings(method="FTV"), "tcp://127.0.0.1:1")
    with pytest.raises(SettingsError, match="samples"):
        nd.render(s, Settings(samples=0), "tcp://127.0.0.1:1")


def test_unreachable_scheduler_fails_within_seconds_with_the_address():
    with socket.socket() as sock:                 # a loopback port nobody listens on
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    t0 = time.perf_counter()
    with pytest.raises(nd.ClusterError, match=f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port}"):
        nd.render(scene(8), Settings(samples=1), f"127.0.0.1:{port}", connect_timeout=2.0)
    assert time.perf_counter() - t0 < 10.0


# -- a real cluster on loopback -------------------------------------------------------------------

@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(str(tmp_path_factory.mktemp("dask")))
    try:
        c.start_scheduler()
        c.start_worker("w1")
        c.start_worker("w2")
        c.wait_for_workers(2)
        # Each worker imports the core and loads the compiled kernels once (not part of the tests).
        nd.render(scene(4), Settings(samples=2), c.address, tasks=2)
        yield c
    finally:
        c.close()


def _limit(seconds=RENDER_LIMIT, then=None):
    """A progress callback that stops the render after `seconds` (no cluster test can hang) and
    calls then(progress) on every report."""
    t0 = time.monotonic()

    def progress(p):
        if then is not None:
            then(p)
        return time.monotonic() - t0 > seconds
    return progress


def _tiles_per_worker(c):
    with c.client() as client:
        return client.run(nd.worker_stats)


def test_cluster_pt_equals_the_one_process_image(cluster):
    s = scene(32)
    st = Settings(samples=16, seed=7)
    one = render(s, st)
    before = _tiles_per_worker(cluster)
    reports = []
    r = nd.render(s, st, cluster.address, _limit(then=reports.append), tasks=8)
    assert not r.stopped and r.samples == 16 and r.warnings == []
    assert ulps(r.image, one.image) <= 1
    after = _tiles_per_worker(cluster)
    done = {w: after[w]["tiles"] - before.get(w, {"tiles": 0})["tiles"] for w in after}
    assert sum(done.values()) == 8 and all(n > 0 for n in done.values()), done
    # Progress: every tile reported; an image so far only while tiles remain. Whether one is shown
    # at all depends on the order the tiles land (a preview follows a merge that extends the image;
    # tiles this small can all land between two polls), so it is not asserted here.
    assert [p.step for p in reports if p.steps == 8][-1] == 8
    assert all(p.step < 8 for p in reports if p.result is not None and p.steps == 8)
    for k in ("Connecting", "Shipping scene", "Path tracing", "Worker tracing", "Merging"):
        assert r.timings[k] >= 0.0


def test_cluster_b_equals_the_one_process_image_and_passes(cluster):
    s = scene(24)
    st = Settings(method="B", samples=8, seed=2)
    one = render(s, st)
    r = nd.render(s, st, cluster.address, _limit(), tasks=5)
    assert ulps(r.image, one.image) <= 1
    for name in one.passes:
        assert ulps(r.passes[name], one.passes[name]) <= 1, name


def test_cluster_ftv_equals_the_one_process_image_and_its_state_retextures(cluster):
    """FTV with the probabilistic schedule: eye paths in 3 blocks of rows, photon passes in 3
    blocks; image, passes and re-textured image equal the one-process render's (≤ 1 ulp)."""
    import dataclasses
    from native.integrators import ftv
    s = sphere_on_floor(remap=True, ramp=[[0, 0, 1], [1, 0, 0]], res=24, floor_glossy=0.3)
    st = Settings(method="FTV", ftv_rays_per_pixel=4, ftv_photons=4000, ftv_iterations=9, seed=2,
                  ftv_radius_schedule="PROBABILISTIC")
    one = render(s, st)
    r = nd.render(s, st, cluster.address, _limit(), tasks=3)
    assert not r.stopped and r.state.info["photon_passes"] == 9 and r.state.info["photons_emitted"] == 36000
    assert r.state.info["ppm_vertices"] == one.state.info["ppm_vertices"] > 0
    assert ulps(r.image, one.image) <= 1
    for name in one.passes:
        assert ulps(r.passes[name], one.passes[name]) <= 1, name
    green = [dataclasses.replace(o, remap=dataclasses.replace(o.remap, ramp=np.array([[0, 1, 0], [1, 1, 1]],
             np.float32))) if o.name == "Sphere" else o for o in s.objects]
    a, b = ftv.reapply(one.state, green), ftv.reapply(r.state, green)
    assert ulps(a.image, b.image) <= 1
    assert not np.array_equal(a.image, one.image)


def test_a_stop_returns_the_merged_samples_within_a_second(cluster):
    s = scene(32)
    st = Settings(samples=64, seed=1)
    asked = []

    def stop(p):
        if p.steps == 64 and p.step >= 1 and not asked:
            asked.append(time.monotonic())
        return bool(asked)
    r = nd.render(s, st, cluster.address, stop, tasks=64)
    assert time.monotonic() - asked[0] < 1.0
    assert r.stopped and 1 <= r.samples < 64
    assert np.isfinite(r.image).all()


def test_ftv_stops_within_a_second_and_its_progress_only_grows(cluster):
    s = scene(24)
    st = Settings(method="FTV", ftv_rays_per_pixel=4, ftv_photons=4000, ftv_iterations=40, seed=1,
                  ftv_radius_schedule="PROBABILISTIC")
    seen, asked = [], []

    def stop(p):
        seen.append(p.fraction)
        if p.phase == "Photon pass" and p.step >= 1 and not asked:
            asked.append(time.monotonic())
        return bool(asked)
    r = nd.render(s, st, cluster.address, stop, tasks=20)
    assert asked and time.monotonic() - asked[0] < 1.0
    assert r.stopped and 1 <= r.state.info["photon_passes"] < 40 and np.isfinite(r.image).all()
    assert all(b >= a for a, b in zip(seen, seen[1:])), seen


def test_threads_of_the_client_are_left_clean(cluster):
    """A cluster render leaves no Dask client thread or connection behind in the caller."""
    before = {t.name for t in threading.enumerate()}
    nd.render(scene(8), Settings(samples=2), cluster.address, tasks=2)
    from distributed.client import _global_clients
    assert not _global_clients
    time.sleep(0.5)
    extra = {t.name for t in threading.enumerate()} - before
    assert not any("Dask" in n or "IO loop" in n for n in extra), extra


def test_no_worker_and_a_worker_without_the_core_give_clear_messages(tmp_path):
    c = Cluster(str(tmp_path))
    try:
        c.start_scheduler()
        s = scene(8)
        t0 = time.perf_counter()
        with pytest.raises(nd.ClusterError, match="has no worker after 1 s: start `dask worker"):
            nd.render(s, Settings(samples=1), c.address, worker_timeout=1.0)
        assert time.perf_counter() - t0 < 15.0
        c.start_worker("bare", with_core=False)
        c.wait_for_workers(1)
        with pytest.raises(nd.ClusterError, match=r"1 of 1 Dask workers cannot load this GI Stylise core: "
                                                  r"tcp://127\.0\.0\.1:\d+ \(ModuleNotFoundError\(\"No module "
                                                  r"named 'native'\"\)\)\. Start each worker with the core on its "
                                                  r"path"):
            nd.render(s, Settings(samples=1), c.address)
    finally:
        c.close()


def test_a_worker_killed_mid_render_is_replaced_and_the_image_is_unchanged(cluster):
    import psutil
    s = scene(32)
    st = Settings(samples=48, seed=9)
    one = render(s, st)
    with cluster.client() as client:
        old = client.run(nd.worker_stats)
    victim = sorted(old)[0]
    killed = []

    def kill_once(p):
        # After the first merged tile, SIGKILL one worker process (its nanny starts a new one).
        if p.steps == 24 and p.step >= 1 and not killed:
            os.kill(old[victim]["pid"], signal.SIGKILL)
            killed.append(p.step)
    r = nd.render(s, st, cluster.address, _limit(then=kill_once), tasks=24)
    assert killed and killed[0] < 24, "the worker was not killed mid-render"
    assert not r.stopped and r.samples == 48
    assert ulps(r.image, one.image) <= 1
    assert not psutil.pid_exists(old[victim]["pid"]) or psutil.Process(old[victim]["pid"]).status() == "zombie"
    cluster.wait_for_workers(2)
    with cluster.client() as client:
        now = client.run(nd.worker_stats)
    assert len(now) == 2 and victim not in now                 # a new worker took its place


def test_headless_command_renders_over_the_cluster(cluster, tmp_path):
    """`--cluster ADDRESS` on the headless command: the same EXR as without it (≤ 1 ulp, the
    bound above); an unreachable scheduler is one `gistyle: error:` line and exit 1."""
    import subprocess
    import sys
    from native.image_io import read_image
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    blend = os.path.join(root, "sample_blends", "fig02.blend")
    base = [sys.executable, "-m", "gistyle_addon.render", blend, "--width", "16", "--height", "16",
            "--samples", "4", "--method", "PT"]
    out = {}
    for name, extra in (("local", []), ("cluster", ["--cluster", cluster.address])):
        out[name] = tmp_path / f"{name}.exr"
        r = subprocess.run(base + ["-o", str(out[name])] + extra, cwd=root, capture_output=True, text=True,
                           timeout=300)
        assert r.returncode == 0, r.stderr[-2000:]
        if extra:      # the stats count merged tiles in the form Deadline reads (docs/farms.md)
            assert re.search(r"^Fra:1 .*Tile ([0-9]+)/\1$", r.stdout, re.M), r.stdout[-2000:]
    assert ulps(read_image(str(out["cluster"])), read_image(str(out["local"]))) <= 1
    with socket.socket() as s:                      # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    r = subprocess.run(base + ["-o", str(tmp_path / "never.exr"), "--cluster", f"tcp://127.0.0.1:{port}"],
                       cwd=root, capture_output=True, text=True, timeout=300)
    assert r.returncode == 1, r.stderr[-2000:]
    last = r.stderr.strip().splitlines()[-1]
    assert last.startswith("gistyle: error:") and "cannot reach the Dask scheduler" in last, r.stderr[-2000:]
    assert not (tmp_path / "never.exr").exists() and "Traceback" not in r.stderr
