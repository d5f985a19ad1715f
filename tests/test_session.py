"""native.session: the viewport's progressive render, without Blender.

Tiny scenes (16² to 24²) and few samples; the long renders that test stopping are stopped, never
run to the end.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from native import Settings, render
from native.integrators import ftv
from native.session import Session, preview_settings, resize_nearest, scaled_scene
from scenes import sphere_on_floor

RES = 24
FTV_SMALL = dict(method="FTV", ftv_photons=1000, ftv_iterations=3, ftv_rays_per_pixel=2, ftv_glossy_samples=1)


@pytest.fixture
def session():
    s = Session(scales=(4, 1))
    yield s
    s.close()


def _scene(**kw):
    return sphere_on_floor(remap=True, res=RES, **kw)


def test_final_image_is_the_render_of_the_scene_and_repeats(session):
    """Determinism: the session's last rung is native.render with the same scene and settings."""
    sc, st = _scene(), Settings(samples=4, seed=3)
    session.update(sc, st)
    assert session.wait(timeout=300)
    first = session.frame()
    assert first.final and first.scale == 1 and first.image.shape == (RES, RES, 4)
    ref = render(sc, st).image
    assert np.array_equal(first.image, ref)
    session.update(sc, st)  # the same again: the same image
    assert session.wait(timeout=300)
    assert np.array_equal(session.frame().image, first.image)
    assert session.status() == "Done"


def test_first_image_is_a_quarter_resolution_preview(session):
    seen = []
    session.on_frame = seen.append
    sc = _scene()
    session.update(sc, Settings(samples=2))
    assert session.wait(timeout=300)
    assert seen[0].scale == 4 and seen[0].image.shape == (RES // 4, RES // 4, 4)
    # The preview rung is the scaled scene with the preview settings.
    assert np.array_equal(seen[0].image, render(scaled_scene(sc, 4), preview_settings(Settings(samples=2))).image)
    assert seen[-1].scale == 1 and seen[-1].final


def test_latest_image_at_the_viewport_size(session):
    session.update(_scene(), Settings(samples=1))
    assert session.wait(timeout=300)
    img = session.latest(37, 53)
    assert img.shape == (53, 37, 4) and img.dtype == np.float32
    small = np.arange(2 * 3 * 4, dtype=np.float32).reshape(2, 3, 4)
    big = resize_nearest(small, 6, 4)  # every source pixel becomes a 2 × 2 block
    assert np.array_equal(big, np.repeat(np.repeat(small, 2, axis=0), 2, axis=1))
    assert session.latest(RES, RES) is session.frame().image  # the right size: no copy


def test_restarts_on_a_change(session):
    """A change during a long render ends it and renders the new scene (restart, not queue)."""
    sc = _scene()
    g1 = session.update(sc, Settings(samples=1 << 20))
    assert session.wait(lambda f: f is not None and f.generation == g1 and f.scale == 1, timeout=300)
    renders = session.renders
    moved = dataclasses.replace(sc, positions=sc.positions + np.float32(0.3))
    st = Settings(samples=2, seed=1)
    g2 = session.update(moved, st)
    assert g2 == g1 + 1
    assert session.wait(timeout=60)
    f = session.frame()
    assert f.generation == g2 and session.renders == renders + 2  # preview rung + full rung
    assert np.array_equal(f.image, render(moved, st).image)


@pytest.mark.parametrize("method", ["PT", "FTV"])
def test_stops_within_0_2_s(session, method):
    # The latency is one unit of the integrator's work (tests/test_ftv_stop.py bounds those) plus
    # the session's own; the units are kept small here (fig12's at the defaults: docs/interactive.md).
    if method == "FTV":
        st = Settings(**{**FTV_SMALL, "ftv_iterations": 1 << 20, "ftv_photons": 5000})
        phase = "Photon pass"
    else:
        st = Settings(samples=1 << 20)
        phase = "Path tracing"
    session.update(_scene(), st)
    deadline = time.perf_counter() + 300
    while not (session.phase == phase and session.scale == 1 and session.step >= 1):
        assert time.perf_counter() < deadline
        time.sleep(0.01)
    t0 = time.perf_counter()
    assert session.stop(timeout=5.0)
    latency = time.perf_counter() - t0
    assert latency < 0.2, f"{method}: stopped after {latency:.3f} s"
    assert not session.busy and session.status() == "Stopped"
    time.sleep(0.05)
    assert not session.busy  # a stopped generation is not restarted by itself


def test_ftv_shows_photon_passes_and_reapplies_ramps(session):
    sc = _scene()
    frames = []
    session.on_frame = frames.append
    session.preview_seconds = 0.0  # every photon pass
    st = Settings(**FTV_SMALL)
    session.update(sc, st)
    assert session.wait(timeout=300)
    passes = [f.step for f in frames if f.scale == 1 and f.phase == "Photon pass"]
    assert passes == [1, 2]  # a preview after every photon pass but the last (then the final image)
    final = session.frame()
    assert isinstance(final.result.state, ftv.FTVState)
    renders = session.renders
    objs = [dataclasses.replace(o, remap=dataclasses.replace(o.remap)) for o in sc.objects]
    objs[1].remap.y_max = 0.25
    objs[1].remap.ramp = np.array([[1, 0, 0], [0, 0, 1]], np.float32)
    session.update_remaps(objs)
    assert session.reapplied == 1 and session.renders == renders  # nothing traced
    f = session.frame()
    assert f.final and f.generation == session.generation
    assert np.array_equal(f.image, ftv.reapply(final.result.state, objs).image)
    assert not np.array_equal(f.image, final.image)


def test_remap_update_without_ftv_state_restarts(session):
    sc = _scene()
    session.update(sc, Settings(samples=1))
    assert session.wait(timeout=300)
    objs = [dataclasses.replace(o, remap=dataclasses.replace(o.remap, y_max=0.5)) for o in sc.objects]
    g = session.update_remaps(objs)
    assert session.reapplied == 0
    assert session.wait(timeout=60) and session.frame().generation == g


def test_bad_scene_is_a_message_not_a_dead_thread(session):
    sc = _scene()
    objs = [dataclasses.replace(o, remap=dataclasses.replace(o.remap, y_min=2.0, y_max=1.0)) for o in sc.objects]
    session.update(dataclasses.replace(sc, objects=objs), Settings(samples=1))
    deadline = time.perf_counter() + 300
    while not session.error:
        assert time.perf_counter() < deadline
        time.sleep(0.01)
    assert "y_max" in session.status()
    session.update(sc)  # the worker still serves the next update
    assert session.wait(timeout=60) and session.frame().final


def test_remap_update_never_cancels_a_newer_render(session):
    """A kept FTV state of an older view is not re-applied over a render of a newer one."""
    sc = _scene()
    session.update(sc, Settings(**FTV_SMALL))
    assert session.wait(timeout=300)
    moved = dataclasses.replace(sc, positions=sc.positions + np.float32(0.2))
    g = session.update(moved)  # a new view/scene: renders
    objs = [dataclasses.replace(o, remap=dataclasses.replace(o.remap, y_max=0.5)) for o in sc.objects]
    g2 = session.update_remaps(objs)
    assert session.reapplied == 0 and g2 == g + 1
    assert session.wait(timeout=120)
    f = session.frame()
    assert f.generation == g2 and f.final and f.result.state is not None
    assert np.array_equal(f.image, render(dataclasses.replace(moved, objects=objs), Settings(**FTV_SMALL)).image)


class _Interactive:
    """A progress callback that asks for the interactive units of work (as the session does)."""
    interactive = True
    preview_seconds = 0.0

    def __call__(self, p):
        return False


@pytest.mark.parametrize("st", [Settings(samples=16, passes=1, seed=2),     # 16 samples per pixel in one chunk
                                Settings(**FTV_SMALL, seed=2)],             # one photon pass per trace
                         ids=["PT", "FTV"])
def test_interactive_units_give_the_same_image(st):
    sc = dataclasses.replace(_scene(), width=64, height=64)
    assert np.array_equal(render(sc, st, progress=_Interactive()).image, render(sc, st).image)


@pytest.mark.parametrize("method", ["ACP", "A1", "A2", "A3", "B", "CEL", "IMAGE"])
def test_every_other_method_refines_from_a_preview_to_its_render(session, method):
    """The viewport renders ACP and the §4.2 / §5.4 comparisons too: a 1/4-resolution preview
    first, then the method's own render (PT and FTV: the tests above)."""
    sc = _scene()
    st = Settings(**{**FTV_SMALL, "method": method, "samples": 2, "seed": 5})
    frames = []
    session.on_frame = frames.append
    session.update(sc, st)
    assert session.wait(timeout=300), session.status()
    assert frames[0].scale == 4 and frames[0].image.shape == (RES // 4, RES // 4, 4)
    assert frames[-1].final and frames[-1].scale == 1
    assert np.array_equal(frames[-1].image, render(sc, st).image)
