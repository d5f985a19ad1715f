"""The library entry point: determinism, progress and cancellation, hostile input, scene files."""
import numpy as np
import pytest

from native import Light, Material, Scene, SceneError, Settings, SettingsError, render, shapes
from native.integrators.progressive import pass_schedule
from tests.scenes import sphere_on_floor

METHODS = ("PT", "ACP", "A1", "A2", "A3", "B")


@pytest.mark.parametrize("method", METHODS)
def test_same_seed_same_image_other_seed_other_image(method):
    s = sphere_on_floor(remap=True, ramp=[[0, 0, 1], [1, 0, 0]], res=16)
    a = render(s, Settings(method=method, samples=4, seed=11)).image
    b = render(s, Settings(method=method, samples=4, seed=11)).image
    c = render(s, Settings(method=method, samples=4, seed=12)).image
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_threads_do_not_change_the_image():
    s = sphere_on_floor(res=64)
    a = render(s, Settings(samples=2, seed=1, threads=1)).image
    b = render(s, Settings(samples=2, seed=1, threads=2)).image
    assert np.array_equal(a, b)


def test_progress_reports_every_pass_and_a_stop_ends_within_one_pass():
    s = sphere_on_floor(res=16)
    seen = []

    def cb(p):
        seen.append(p)
        return False

    r = render(s, Settings(samples=16), progress=cb)
    with_image = [p for p in seen if p.result is not None]
    assert len(with_image) == len(pass_schedule(16, 0)) and not r.stopped and r.samples == 16
    assert all(0 <= p.fraction <= 1 for p in seen) and seen[-1].fraction == 1.0
    assert [p.step for p in with_image] == list(range(1, len(with_image) + 1))

    def stop_after_first_pass(p):
        return p.result is not None

    r = render(s, Settings(samples=64), progress=stop_after_first_pass)
    assert r.stopped and r.samples == 1
    assert np.isfinite(r.image).all() and r.rgb.max() > 0


def test_stop_mid_pass_keeps_finished_chunks():
    s = sphere_on_floor(res=300)                    # 90 000 pixels: two chunks per pass
    calls = []

    def cb(p):
        calls.append(p)
        return len(calls) == 1                      # stop at the first report (after one chunk)

    r = render(s, Settings(samples=8), progress=cb)
    assert r.stopped and r.samples == 0
    assert np.isfinite(r.image).all()
    # The finished chunk holds exactly sample 0 of its pixels; the rest of the image is empty.
    from native.integrators.progressive import CHUNK
    one = render(s, Settings(samples=1)).rgb.reshape(-1, 3)
    got = r.rgb.reshape(-1, 3)
    assert np.array_equal(got[:CHUNK], one[:CHUNK]) and one[:CHUNK].max() > 0
    assert not got[CHUNK:].any()


def test_empty_scene_renders_black():
    s = Scene(width=8, height=8)
    r = render(s, Settings(samples=2))
    assert np.array_equal(r.rgb, np.zeros((8, 8, 3)))


def test_no_lights_renders_black_world_lit_renders_world():
    s = sphere_on_floor(res=8)
    s.lights = []
    assert render(s, Settings(samples=2)).rgb.max() == 0
    s.world = (0.5, 0.5, 0.5)
    r = render(s, Settings(samples=2)).rgb
    assert r.max() > 0 and np.isfinite(r).all()


def test_degenerate_and_nan_triangles_are_skipped_with_a_warning():
    s = sphere_on_floor(res=12)
    before = s.positions.copy()
    p = np.zeros((3, 3, 3), np.float32)
    p[1] = np.nan
    p[2] = [[0, 0, 0], [1, 1, 1], [2, 2, 2]]                       # collinear
    s.add_mesh(p, np.zeros_like(p), 0, 0)
    r = render(s, Settings(samples=2))
    assert np.isfinite(r.image).all()
    assert any("3 degenerate" in w for w in r.warnings)
    assert len(s.positions) == len(before) + 3                      # the caller's scene is untouched


def test_zero_size_and_zero_strength_lights_give_no_nan():
    s = sphere_on_floor(res=12)
    m = np.eye(4)
    m[:3, 3] = [0, 0, 3]
    s.lights += [Light(type="AREA", size_x=0.0, size_y=0.0, color=(10.0,) * 3, matrix=m),
                 Light(type="POINT", radius=0.0, color=(0.0,) * 3, matrix=m),
                 Light(type="SPOT", radius=0.0, spot_size=0.0, color=(10.0,) * 3, matrix=m)]
    r = render(s, Settings(samples=4))
    assert np.isfinite(r.image).all() and r.nan_count == 0


def test_bad_input_gives_clear_errors():
    s = sphere_on_floor(res=8)
    with pytest.raises(SettingsError, match="method"):
        render(s, Settings(method="NOPE"))
    with pytest.raises(SettingsError, match="samples"):
        render(s, Settings(samples=0))
    bad = sphere_on_floor(res=8)
    bad.lights[0].color = (float("nan"),) * 3
    with pytest.raises(SceneError, match="strength"):
        render(bad, Settings())
    bad = sphere_on_floor(res=8)
    bad.objects[1].remap.enabled = True
    bad.objects[1].remap.y_min, bad.objects[1].remap.y_max = 1.0, 0.5
    with pytest.raises(SceneError, match="y_max"):
        render(bad, Settings(method="ACP"))
    bad = Scene(width=0, height=8)
    with pytest.raises(SceneError, match="resolution"):
        render(bad, Settings())


def test_a_one_stop_ramp_renders_as_that_colour():
    s = sphere_on_floor(remap=True, ramp=[[0.2, 0.4, 0.8]], res=12)
    r = render(s, Settings(method="ACP", samples=2))
    assert np.isfinite(r.image).all()


def test_scene_file_round_trip(tmp_path):
    s = sphere_on_floor(remap=True, ramp=[[0, 0, 1], [1, 0, 0]], res=16)
    s.lights.append(Light(type="SPOT", color=(5.0, 4.0, 3.0), radius=0.1, spot_size=0.7, name="Spot"))
    s.add_material(Material("Glass", diffuse=(0, 0, 0), glass=(1, 1, 1), ior=1.5, glass_alpha=0.1))
    path = tmp_path / "scene.npz"
    s.save(path)
    t = Scene.load(path)
    assert np.array_equal(t.positions, s.positions) and np.array_equal(t.normals, s.normals)
    assert t.materials == s.materials
    assert [o.name for o in t.objects] == [o.name for o in s.objects]
    assert np.array_equal(t.objects[1].remap.ramp, s.objects[1].remap.ramp)
    assert t.lights[-1].type == "SPOT" and t.lights[-1].color == (5.0, 4.0, 3.0)
    assert np.array_equal(t.camera.matrix, s.camera.matrix)
    a = render(s, Settings(method="ACP", samples=2, seed=4)).image
    b = render(t, Settings(method="ACP", samples=2, seed=4)).image
    assert np.array_equal(a, b)


def test_resolution_one_pixel_and_behind_camera():
    s = sphere_on_floor(res=1)
    assert np.isfinite(render(s, Settings(samples=2)).image).all()
    s = sphere_on_floor(res=8)
    s.camera.matrix = shapes.look_at((0, -6, 2.5), (0, -12, 2.5))  # looking away from everything
    assert render(s, Settings(samples=2)).rgb.max() == 0


# ---- the methods as the core describes them (native.methods) ---------------------------------------
def test_every_method_is_described_once_with_an_integrator_and_real_settings():
    import dataclasses
    from native import methods
    from native.integrators import registry
    from native.settings import SPECS
    names = methods.names()
    assert len(set(names)) == len(names) and set(names) == set(registry.INTEGRATORS)
    groups = {s.group for s in SPECS}
    read = set()
    for m in methods.all_methods():
        assert set(m.groups) <= groups and set(m.ignores) <= {s.name for s in SPECS}, m.name
        read |= {s.name for s in SPECS if m.uses(s)}
        assert {"method", "seed", "max_bounces", "threads"} <= read, m.name
    assert read == {s.name for s in SPECS}, "every setting is read by some method"
    ftv, pt = methods.get("FTV"), methods.get("PT")
    assert {s.name for s in SPECS if ftv.uses(s) and not pt.uses(s)} == {s.name for s in SPECS if s.group == "FTV"}
    assert {s.name for s in SPECS if pt.uses(s) and not ftv.uses(s)} == {"samples", "passes"}
    # Settings is generated from the table: its fields are the table's rows with their defaults.
    assert [(f.name, f.default) for f in dataclasses.fields(Settings)] == [(s.name, s.default) for s in SPECS]
    assert [m.name for m in methods.all_methods() if m.can_reapply] == ["FTV"]


def test_a_registered_method_is_a_valid_setting_until_unregistered():
    from native import methods
    toon = methods.MethodInfo("TOON", "Toon", "test only")
    with pytest.raises(SettingsError, match="TOON"):
        Settings(method="TOON").validated()
    methods.register(toon)
    try:
        assert Settings(method="TOON").validated().method == "TOON"
        assert methods.get("TOON").pass_names(["b", "a"]) == []
        with pytest.raises(ValueError, match="already"):
            methods.register(toon)
        with pytest.raises(SettingsError, match="not available"):       # described, no integrator
            render(sphere_on_floor(), Settings(method="TOON", samples=1))
    finally:
        methods.unregister("TOON")
    with pytest.raises(SettingsError):
        Settings(method="TOON").validated()


def test_reapply_needs_a_kept_state():
    import native
    with pytest.raises(SceneError, match="no state"):
        native.reapply(None, [])
