"""Esc in FTV: a stop request ends the render after at most one unit of work.

The add-on's test_break() is polled in the progress callback (engine.on_progress), so how soon a
stop request takes effect is set by how much work runs between two callbacks, plus what runs
after the callback that returned True. These tests count that work instead of timing it (the
machine is shared, timings are not reproducible): the units are a bounce of an eye-path chunk or
of a chunk of glossy-vertex sub-paths or direct-light samples (the chunk is dropped when a stop comes inside
it), a bounce of a chunk of traced photons (a stop drops the batch), a slice of a photon gather
(of hit points or of photons), the hit-point grid's two kernels and the vertex table's sort. The
phases yield between units (integrators/ftv/steps.py) and the path driver's hook polls between
bounces, so each unit is bounded in size (ftv.render.EYE_CHUNK eye paths, CHUNK sub-paths,
PHOTON_CHUNK photons, ~ppm.GATHER_SLICE_SECONDS per slice); their time at 512² is a benchmark
(bench/ftv_stop_latency.py, docs/benchmarks.md). Here the chunk sizes are made small so that a
32² scene has many units in every phase.
"""
from __future__ import annotations

import numpy as np
import pytest

from native import ppm, render
from native.integrators import ftv
from tests.test_ftv import fig12_scene, ftv_settings

HEAVY = ("eye", "pt", "direct", "photons", "gather")
UNITS = {"CHUNK": 128, "EYE_CHUNK": 128, "PHOTON_BATCH": 1000, "PHOTON_CHUNK": 256}


@pytest.fixture
def events(monkeypatch):
    """Record every unit of work and every progress callback, in order (after the process's
    kernel warm-up, which runs FTV's phases on a tiny scene and is not a render's work)."""
    from native.integrators import warmup
    warmup.ensure()
    log = []
    quiet = [False]

    def wrap(owner, name, kind, size=lambda a: 0):
        orig = getattr(owner, name)

        def f(*a, **kw):
            if not quiet[0]:
                log.append((kind, size(a)))
            return orig(*a, **kw)
        monkeypatch.setattr(owner, name, f)

    wrap(ftv.vertices, "eye_paths", "eye", lambda a: len(a[1]))
    wrap(ftv.glossy, "subpath_round", "pt", lambda a: len(a[1]["pix"]))
    wrap(ftv.photon_phase.photon_mod, "bounce_photons", "photons", lambda a: len(a[3].idx))
    wrap(ftv.photon_phase.photon_mod, "emitted", "emit", lambda a: len(a[1]))
    wrap(ftv.direct, "direct_light", "direct", lambda a: len(a[1]))
    wrap(ppm, "_gather_update", "gather", lambda a: len(a[0].obj))
    wrap(ppm, "_gather_photons", "gather", lambda a: len(a[1].obj))
    wrap(ppm.photon_map, "classify", "gather")                  # the per-photon gather's hit-point grid,
    wrap(ppm.photon_map, "bucket_classes", "gather")            # in two parts
    wrap(ftv.state.FTVState, "sort", "table")                  # the vertex table's sort by object
    wrap(ftv._FTV, "result", "result")
    wrap(ftv._FTV, "preview_steps", "result")
    orig_compile = ppm.compile

    def compile_quietly():  # its tiny warm-up gathers are not work
        quiet[0] = True
        try:
            orig_compile()
        finally:
            quiet[0] = False
    monkeypatch.setattr(ppm, "compile", compile_quietly)
    # Many small units at 32²: 32 eye chunks, several glossy-vertex chunks per round, one photon
    # pass per batch traced in chunks of 256, gather slices of 64 hit points.
    for name, size in UNITS.items():
        monkeypatch.setattr(ftv.photon_phase if name.startswith("PHOTON_") else ftv.render, name, size)
    monkeypatch.setattr(ppm, "GATHER_FIRST_SLICE", 64)
    monkeypatch.setattr(ppm, "GATHER_MIN_SLICE", 64)
    monkeypatch.setattr(ppm, "GATHER_FIRST_PHOTONS", 64)
    monkeypatch.setattr(ppm, "GATHER_MIN_PHOTONS", 64)
    monkeypatch.setattr(ppm, "GATHER_SLICE_SECONDS", 0.0)
    return log


def scene_and_settings():
    return fig12_scene(32), ftv_settings(ftv_photons=1000, ftv_iterations=4, ftv_direct_samples=1)


def run(events, stop_when=None, keep_stopped=True):
    """Render; stop_when(progress, events so far) -> bool decides the stop request;
    keep_stopped: the callback's Reporter.keep_stopped (False: the viewport's session)."""
    class Callback:
        def __call__(self, p):
            events.append(("cb", p.phase, p.step))
            return bool(stop_when and stop_when(p, events))
    cb = Callback()
    cb.keep_stopped = keep_stopped
    s, st = scene_and_settings()
    return render(s, st, progress=cb)


def last_work(events):
    return next((e[0] for e in reversed(events) if e[0] != "cb"), None)


def test_at_most_one_unit_of_work_between_callbacks(events, monkeypatch):
    res = run(events)
    assert not res.stopped
    kinds = {e[0] for e in events}
    assert set(HEAVY) <= kinds, kinds        # every phase ran, in several units
    assert sum(e[0] == "eye" for e in events) == 32
    # Each unit no larger than its chunk: the bound on the work a stop request waits for.
    size = {"eye": UNITS["EYE_CHUNK"], "pt": UNITS["CHUNK"], "direct": UNITS["CHUNK"], "photons": UNITS["PHOTON_CHUNK"]}
    for kind, n, *_ in events:
        assert kind not in size or 0 < n <= size[kind], (kind, n)
    # 4 passes of 1000 photons, each emitted in 4 chunks (3 × 256 + 232) traced bounce by bounce.
    assert [e[1] for e in events if e[0] == "emit"] == [256, 256, 256, 232] * 4
    assert sum(e[0] == "photons" for e in events) > 2 * 16
    n_slices = sum(e[0] == "gather" for e in events)
    assert n_slices > 4 * 4, "gathers were not sliced"
    between = 0
    for e in events:
        if e[0] == "cb":
            between = 0
        elif e[0] in HEAVY or e[0] in ("result", "table"):
            between += 1
            assert between <= 1, f"two units of work without a stop check: {events}"
    # The units' sizes do not change the image (the chunks' deposits, sums and sub-paths are
    # those of whole passes, bit for bit).
    monkeypatch.undo()
    s, st = scene_and_settings()
    np.testing.assert_array_equal(res.image, render(s, st).image)


@pytest.mark.parametrize("where", ["eye", "pt", "direct", "photons", "gather"])
def test_stop_ends_after_the_callback_that_asked(events, where):
    """Stop at the 2nd callback after a unit of `where` began: nothing but the final accumulation
    runs after. Eye paths and glossy sub-paths are polled between bounces, so there the stop
    comes inside a unit (the 3rd eye chunk, the 1st glossy chunk), which is dropped."""
    state = {"seen": 0, "at": None}

    def stop_when(p, ev):
        if where == "eye":
            if sum(e[0] == "eye" for e in ev) == 3:
                state["at"] = len(ev)
                return True
            return False
        if last_work(ev[:-1]) == where:
            state["seen"] += 1
            if state["seen"] == 2:
                state["at"] = len(ev)
                return True
        return False
    res = run(events, stop_when)
    assert state["at"] is not None, f"no callback after a unit of {where}"
    after = events[state["at"]:]
    # The final accumulation, once (after an eye-phase stop, the vertex table of the paths traced).
    assert [e[0] for e in after] == (["table", "result"] if where == "eye" else ["result"]), after
    assert res.stopped
    img = res.image[..., :3]
    assert np.isfinite(img).all() and img.mean() > 0
    info = res.state.info
    if where == "eye":
        assert res.samples == 0 and res.state.counts.max() == 1   # 2 of 32 chunks of 128 paths, the 3rd dropped
    elif where == "pt":
        assert info["pt_samples_per_vertex"] <= 1 and "photon_passes" not in info
    elif where == "direct":
        assert info["pt_samples_per_vertex"] == 8 and "direct_samples_per_vertex" in info
        assert "photon_passes" not in info
    elif where == "photons":
        assert info["photon_passes"] == 0           # the 1st batch's trace was dropped part-way
    else:
        # Stopped inside the first pass's gather: the hit points it did not reach leave that
        # pass's photons out of their estimate, the others keep it.
        assert info["photon_passes"] == 0 and info.get("photon_pass_partial")


@pytest.mark.parametrize("where", ["eye", "photons"])
def test_a_discarded_stopped_render_makes_no_image(events, where):
    """The session discards a stopped render (Reporter.keep_stopped False): after the callback
    that asked, no unit of work runs, not even the vertex table or the final accumulation."""
    at = []

    def stop_when(p, ev):
        if not at and sum(e[0] == where for e in ev) == (3 if where == "eye" else 1):
            at.append(len(ev))
            return True
        return False
    res = run(events, stop_when, keep_stopped=False)
    assert at and events[at[0]:] == [] and res.stopped
    assert res.state is None and not res.image.any()


def test_stop_mid_gather_keeps_estimates_consistent(monkeypatch):
    """A pass ended part-way: reached hit points count its photons, the rest do not."""
    rng = np.random.default_rng(3)
    V = 4000
    pos = rng.uniform(-1, 1, (V, 3)).astype(np.float32)
    ngs = np.tile(np.float32([0, 0, 1]), (V, 1))
    obj = np.zeros(V, np.int32)
    K = 3000
    ppos = rng.uniform(-1, 1, (K, 3)).astype(np.float32)
    pngs = np.tile(np.float32([0, 0, 1]), (K, 1))
    ppow = np.ones((K, 3), np.float32)
    pobj = np.zeros(K, np.int32)
    full = ppm.HitPoints(pos, ngs, obj, np.full(V, 0.2), 0.7)
    full.strategy = "hit points"
    full.add_pass(ppos, pngs, ppow, pobj, K)
    cut = ppm.HitPoints(pos, ngs, obj, np.full(V, 0.2), 0.7)
    cut.strategy = "hit points"
    monkeypatch.setattr(ppm, "GATHER_SLICE_SECONDS", 0.0)     # slices of GATHER_MIN_SLICE
    monkeypatch.setattr(ppm, "GATHER_FIRST_SLICE", 1000)
    monkeypatch.setattr(ppm, "GATHER_MIN_SLICE", 1000)
    polls = []
    whole = cut.add_pass(ppos, pngs, ppow, pobj, K, should_stop=lambda: polls.append(1) or len(polls) == 2)
    assert not whole and len(polls) == 2
    reached = np.zeros(V, bool)                                   # the first two slices, in gather order
    reached[cut.gather_order()[:2 * 1000]] = True
    E_full, E_cut = full.flux_density(), cut.flux_density()
    np.testing.assert_array_equal(E_cut[reached], E_full[reached])
    assert (E_cut[~reached] == 0).all() and (cut.N[~reached] == 0).all()
    # A later whole pass is then one pass for the unreached hit points, two for the others.
    cut.add_pass(ppos, pngs, ppow, pobj, K)
    full.add_pass(ppos, pngs, ppow, pobj, K)
    np.testing.assert_array_equal(cut.flux_density()[reached], full.flux_density()[reached])
    once = ppm.HitPoints(pos, ngs, obj, np.full(V, 0.2), 0.7)
    once.add_pass(ppos, pngs, ppow, pobj, K)
    np.testing.assert_array_equal(cut.flux_density()[~reached], once.flux_density()[~reached])
    # Sliced without a stop: the same as one call.
    sliced = ppm.HitPoints(pos, ngs, obj, np.full(V, 0.2), 0.7)
    sliced.strategy = "hit points"
    monkeypatch.setattr(ppm, "GATHER_FIRST_SLICE", 700)
    monkeypatch.setattr(ppm, "GATHER_MIN_SLICE", 700)
    polls.clear()
    assert sliced.add_pass(ppos, pngs, ppow, pobj, K, should_stop=lambda: polls.append(1) or False)
    assert len(polls) == 5                                      # 700 x 5 + the last 500
    one = ppm.HitPoints(pos, ngs, obj, np.full(V, 0.2), 0.7)
    one.strategy = "hit points"
    one.add_pass(ppos, pngs, ppow, pobj, K)
    for a in ("R2", "N", "tau", "found"):
        np.testing.assert_array_equal(getattr(sliced, a), getattr(one, a))
    # The per-photon gather, sliced over the photons: the same bits as one call; stopped part-way,
    # the pass is dropped (no hit point counts it), and the next pass is as if it had been the first.
    monkeypatch.setattr(ppm, "GATHER_FIRST_PHOTONS", 500)
    monkeypatch.setattr(ppm, "GATHER_MIN_PHOTONS", 500)
    per = {}
    for name in ("one", "sliced", "cut"):
        per[name] = ppm.HitPoints(pos, ngs, obj, np.full(V, 0.2), 0.7)
        per[name].strategy = "photons"
    per["one"].add_pass(ppos, pngs, ppow, pobj, K)
    polls.clear()
    assert per["sliced"].add_pass(ppos, pngs, ppow, pobj, K, should_stop=lambda: polls.append(1) or False)
    assert len(polls) == 5 + 5                                  # 5 in the grid's build, 5 between 500 x 6 photons
    polls.clear()
    assert not per["cut"].add_pass(ppos, pngs, ppow, pobj, K, should_stop=lambda: polls.append(1) or len(polls) == 4)
    assert per["cut"].emitted == 0 and (per["cut"].N == 0).all() and (per["cut"].tau == 0).all()
    per["cut"].add_pass(ppos, pngs, ppow, pobj, K)
    for a in ("R2", "N", "tau", "found"):
        np.testing.assert_array_equal(getattr(per["sliced"], a), getattr(per["one"], a))
        np.testing.assert_array_equal(getattr(per["cut"], a), getattr(per["one"], a))
    np.testing.assert_allclose(per["one"].tau, one.tau, rtol=1e-12)   # the per-hit-point gather's sums
