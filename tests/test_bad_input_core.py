"""Bad input to the core: damaged scene files, non-finite scene values, empty geometry, stops.

Every case asserts the exception type (SceneError / SettingsError, never anything else), that
the message names what is wrong, and that the caller's scene is unchanged. Images are at most
8×8 pixels at 1 sample, so the whole module runs in well under a minute once the kernels are
compiled (the numba cache).
"""
from __future__ import annotations

import copy
import dataclasses
import io
import json
import pickle
import zipfile

import numpy as np
import pytest

from native import Light, Remap, Scene, SceneError, Settings, SettingsError, render
from native.methods import names as method_names
from native.settings import SPECS
from tests.scenes import sphere_on_floor

NAN, INF = float("nan"), float("inf")
ALL_METHODS = list(method_names())
# The cheapest settings that still run every phase of every method.
FAST = dict(samples=1, ftv_rays_per_pixel=1, ftv_photons=200, ftv_iterations=2, ftv_glossy_samples=1)


def small_scene(res=6):
    """sphere_on_floor with the sphere a remapping object, a spot light added: every record kind."""
    s = sphere_on_floor(remap=True, ramp=[[0, 0, 1], [1, 0.5, 0]], res=res)
    m = np.eye(4)
    m[:3, 3] = [0, 0, 3]
    s.lights.append(Light(type="SPOT", color=(50.0,) * 3, matrix=m, radius=0.1, name="Spot"))
    s.world = (0.05, 0.05, 0.05)
    return s


def snapshot(scene):
    """A deep copy to compare against after a render."""
    return copy.deepcopy(scene)


def assert_same(a, b):
    """Scenes a and b hold equal data (NaN equal to NaN), field by field."""
    for f in dataclasses.fields(Scene):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"), f.name
        elif isinstance(x, list):
            assert len(x) == len(y), f.name
            for p, q in zip(x, y):
                _same_record(p, q, f.name)
        elif dataclasses.is_dataclass(x):
            _same_record(x, y, f.name)
        else:
            assert repr(x) == repr(y), f.name


def _same_record(p, q, where):
    for f in dataclasses.fields(p):
        x, y = getattr(p, f.name), getattr(q, f.name)
        if dataclasses.is_dataclass(x):
            _same_record(x, y, where)
        elif isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            x, y = np.asarray(x), np.asarray(y)
            assert np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"), f"{where}.{f.name}"
        else:
            assert repr(x) == repr(y), f"{where}.{f.name}"


def rejects(scene, match, method="PT"):
    """render(scene) raises SceneError matching `match`; the scene is unchanged afterwards."""
    before = snapshot(scene)
    with pytest.raises(SceneError, match=match) as info:
        render(scene, Settings(method=method, **FAST))
    assert "\n" not in str(info.value)
    assert_same(scene, before)
    return str(info.value)


def renders(scene, method="PT"):
    """render(scene) succeeds with a finite image; the scene is unchanged. Returns the Result."""
    before = snapshot(scene)
    r = render(scene, Settings(method=method, **FAST))
    assert r.image.shape == (scene.height, scene.width, 4) and np.isfinite(r.image).all()
    assert_same(scene, before)
    return r


# ==== scene files ===================================================================================

@pytest.fixture(scope="module")
def good_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "good.npz"
    small_scene().save(path)
    return path


def _members(path):
    with zipfile.ZipFile(path) as z:
        return {n: z.read(n) for n in z.namelist()}


def _write(path, members):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for n, data in members.items():
            z.writestr(n, data)
    return path


def _npy(a) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a, allow_pickle=False)
    return buf.getvalue()


def _header(path):
    return json.loads(np.load(io.BytesIO(_members(path)["header.npy"])).tobytes().decode())


def _with_header(good, out, edit):
    members = _members(good)
    h = _header(good)
    edit(h)
    members["header.npy"] = _npy(np.frombuffer(json.dumps(h).encode(), np.uint8))
    return _write(out, members)


def load_fails(path, match):
    with pytest.raises(SceneError, match=match) as info:
        Scene.load(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_good_file_loads_and_renders(good_file):
    renders(Scene.load(good_file))


@pytest.mark.parametrize("cut", [0, 1, 22, 100, 0.5, -200, -22, -1])
def test_truncated_file(good_file, tmp_path, cut):
    data = good_file.read_bytes()
    n = int(len(data) * cut) if isinstance(cut, float) else cut % len(data) if cut < 0 else cut
    p = tmp_path / "cut.npz"
    p.write_bytes(data[:n])
    load_fails(p, "damaged|not a GI Stylise|truncated")


def test_flipped_bytes_load_cleanly_or_are_refused(good_file, tmp_path):
    """60 files with one to three random bytes changed (seed 18): each loads and then renders (or
    is refused by render's checks) or is refused by load — never another exception."""
    data = bytearray(good_file.read_bytes())
    rng = np.random.default_rng(18)
    refused = 0
    for k in range(60):
        d = bytearray(data)
        for _ in range(1 + k % 3):
            d[int(rng.integers(len(d)))] ^= int(rng.integers(1, 256))
        p = tmp_path / f"flip{k}.npz"
        p.write_bytes(bytes(d))
        try:
            s = Scene.load(p)
        except SceneError:
            refused += 1
            continue
        try:
            r = render(s, Settings(**FAST))
            assert np.isfinite(r.image).all()
        except SceneError:
            refused += 1
    assert refused > 0   # most flips land in compressed data: the CRC check refuses them


@pytest.mark.parametrize("member", ["header", "positions", "normals", "material_id", "object_id",
                                    "camera_matrix", "ramp_1", "light_matrix_0"])
def test_missing_array(good_file, tmp_path, member):
    members = _members(good_file)
    del members[member + ".npy"]
    load_fails(_write(tmp_path / "missing.npz", members), f"'{member}' is missing")


@pytest.mark.parametrize("key", ["world", "width", "height", "pixel_aspect", "materials", "objects", "lights",
                                 "camera", "version"])
def test_missing_header_key(good_file, tmp_path, key):
    load_fails(_with_header(good_file, tmp_path / "h.npz", lambda h: h.pop(key)), key if key != "version" else "version")


@pytest.mark.parametrize("member,value,match", [
    ("positions", np.array([["a"] * 3] * 3), "real numbers"),
    ("positions", np.zeros((4, 3), np.float32), "shape"),
    ("normals", np.zeros((1, 3, 3), np.float32), "shape"),
    ("material_id", None, "integers"),            # float ids
    ("object_id", None, "0 .. 2"),                # int64 ids past int32: refused, never wrapped
    ("camera_matrix", np.eye(3), "shape"),
    ("light_matrix_0", np.ones((4, 4), np.complex64), "real numbers"),
    ("ramp_1", np.zeros((2, 4), np.float32), "shape"),
    ("header", np.zeros(3, np.float32), "bytes"),
])
def test_wrong_dtype_or_shape(good_file, tmp_path, member, value, match):
    members = _members(good_file)
    if member == "material_id":
        value = np.load(io.BytesIO(members["material_id.npy"])).astype(np.float64)
    if member == "object_id":
        value = np.load(io.BytesIO(members["object_id.npy"])).astype(np.int64) + 2 ** 32
    members[member + ".npy"] = _npy(value)
    load_fails(_write(tmp_path / "bad.npz", members), match)


@pytest.mark.parametrize("edit", [
    lambda b: b.replace(b"}", b" ", 1),              # unbalanced: numpy's literal parser (TokenError)
    lambda b: b.replace(b"'descr'", b"'desc:'", 1),  # a bad key
    lambda b: b.replace(b"(", b"[(", 1),             # a bad shape literal (SyntaxError)
    lambda b: b[:9],                                 # header length past the end
], ids=["unbalanced", "key", "syntax", "short"])
def test_damaged_npy_header(good_file, tmp_path, edit):
    members = _members(good_file)
    members["positions.npy"] = edit(members["positions.npy"])
    load_fails(_write(tmp_path / "npy.npz", members), "damaged|truncated|not a GI Stylise")


@pytest.mark.parametrize("raw,match", [
    (b"{not json", "JSON"),
    (b"\xff\xfe\x00{", "JSON"),
    (b"[1, 2, 3]", "JSON object"),
])
def test_bad_json_header(good_file, tmp_path, raw, match):
    members = _members(good_file)
    members["header.npy"] = _npy(np.frombuffer(raw, np.uint8))
    load_fails(_write(tmp_path / "json.npz", members), match)


@pytest.mark.parametrize("edit,match", [
    (lambda h: h.update(version=2), "version"),
    (lambda h: h.update(width=1.5), "width"),
    (lambda h: h.update(height="16"), "height"),
    (lambda h: h.update(world=[1, 2]), "world"),
    (lambda h: h.update(materials={}), "materials"),
    (lambda h: h["materials"][0].update(colour=1), "unknown field 'colour'"),
    (lambda h: h["materials"][0].update(diffuse=[1, 1]), "diffuse"),
    (lambda h: h["materials"][0].update(ior="1.5"), "ior"),
    (lambda h: h["lights"][0].update(type=3), "type"),
    (lambda h: h["lights"][0].update(soft_falloff=1), "soft_falloff"),
    (lambda h: h["camera"].update(lens=None), "lens"),
    (lambda h: h["objects"][1].update(name=7), "object 1"),
    (lambda h: h["objects"][1]["remap"].update(y_min=[0]), "y_min"),
])
def test_mistyped_header_fields(good_file, tmp_path, edit, match):
    load_fails(_with_header(good_file, tmp_path / "typed.npz", edit), match)


def test_non_finite_header_values_load_then_are_refused_by_render(good_file, tmp_path):
    p = _with_header(good_file, tmp_path / "nan.npz", lambda h: h.update(world=[NAN, 0, 0]))
    s = Scene.load(p)               # JSON allows NaN; the value check is render's
    rejects(s, "world colour")


class _Boom:
    """Unpickling this would create a file: proof that nothing is ever unpickled."""
    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def test_pickles_are_refused_and_never_run(good_file, tmp_path):
    sentinel = tmp_path / "pickle_ran"
    raw = tmp_path / "raw.npz"
    raw.write_bytes(pickle.dumps(_Boom(str(sentinel))))
    load_fails(raw, "pickled")
    members = _members(good_file)
    buf = io.BytesIO()
    np.save(buf, np.array([_Boom(str(sentinel))], dtype=object), allow_pickle=True)
    members["positions.npy"] = buf.getvalue()
    load_fails(_write(tmp_path / "obj.npz", members), "pickled")
    assert not sentinel.exists()


def test_not_a_scene_file(tmp_path):
    load_fails(tmp_path / "nope.npz", "no such file")
    load_fails(tmp_path, "directory")
    npy = tmp_path / "one.npy"
    np.save(npy, np.zeros(3))
    load_fails(npy, "single array")
    txt = tmp_path / "text.npz"
    txt.write_text("hello")
    load_fails(txt, "not a GI Stylise scene file")
    load_fails(_write(tmp_path / "empty.npz", {}), "'header' is missing")


# ==== non-finite and out-of-range scene values ========================================================

def test_non_finite_triangles_are_skipped_by_name():
    s = small_scene()
    s.positions = s.positions.copy()
    sphere = s.object_id == 1
    s.positions[np.flatnonzero(sphere)[:5], 1] = [NAN, 0, INF]
    r = renders(s)
    assert any("5 degenerate or non-finite" in w and "'Sphere'" in w for w in r.warnings), r.warnings


def test_non_finite_normals_are_replaced_by_name():
    s = small_scene()
    s.normals = s.normals.copy()
    s.normals[s.object_id == 0] = NAN
    r = renders(s)
    assert any("normals replaced" in w and "'Floor'" in w for w in r.warnings), r.warnings


@pytest.mark.parametrize("field,value", [
    ("diffuse", (NAN, 0.5, 0.5)), ("glossy", (0, INF, 0)), ("glass", (0, 0, -1.0)),
    ("emission", (NAN, NAN, NAN)), ("emission", (1.0, 1.0)), ("glossy_alpha", NAN), ("glass_alpha", -INF),
    ("ior", 0.0), ("ior", NAN), ("glossy_fresnel", "SCHLICK"),
])
def test_bad_material_values_are_named(field, value):
    s = small_scene()
    setattr(s.materials[1], field, value)
    msg = rejects(s, "material 'Sphere'")
    assert field.split("_")[0] in msg.lower() or "ior" in msg.lower() or "fresnel" in msg


@pytest.mark.parametrize("field,value", [
    ("color", (NAN, 1, 1)), ("color", (-1, 1, 1)), ("matrix", np.full((4, 4), NAN)), ("matrix", np.eye(3)),
    ("radius", NAN), ("spot_size", INF), ("spot_blend", NAN), ("angle", NAN), ("size_x", NAN), ("size_y", -1.0),
    ("type", "LASER"),
])
def test_bad_light_values_are_named(field, value):
    s = small_scene()
    setattr(s.lights[1], field, value)
    rejects(s, "light 'Spot'")


def test_zero_scale_directional_light_is_skipped_with_a_warning():
    s = small_scene()
    s.lights[1].matrix = np.diag([0.0, 0.0, 0.0, 1.0])
    r = renders(s)
    assert any("light 'Spot'" in w and "zero scale" in w for w in r.warnings)


@pytest.mark.parametrize("value", [(NAN, 0, 0), (INF, 1, 1), (-0.1, 0, 0), (1, 1)])
def test_bad_world_colour(value):
    s = small_scene()
    s.world = value
    rejects(s, "world colour")


@pytest.mark.parametrize("field,value,match", [
    ("matrix", np.diag([0.0, 0.0, 0.0, 1.0]), "zero scale"),
    ("matrix", np.full((4, 4), NAN), "camera matrix"),
    ("lens", NAN, "focal length"), ("lens", 0.0, "focal length"), ("sensor_width", INF, "sensor width"),
    ("sensor_height", -1.0, "sensor height"), ("ortho_scale", 0.0, "orthographic"), ("shift_x", NAN, "shift"),
    ("clip_start", NAN, "clip start"), ("clip_end", NAN, "clip end"), ("type", "PANO", "type"),
    ("sensor_fit", "DIAGONAL", "sensor fit"),
])
def test_bad_camera_values(field, value, match):
    s = small_scene()
    setattr(s.camera, field, value)
    rejects(s, match)


@pytest.mark.parametrize("field,value", [
    ("ramp", np.array([[0, NAN, 0], [1, 1, 1]], np.float32)), ("ramp", np.zeros((0, 3))),
    ("ramp", np.zeros((2, 2))), ("y_min", NAN), ("y_max", INF), ("w_min", NAN), ("lookup", "CUBIC"),
])
def test_bad_remap_records_are_named(field, value):
    s = small_scene()
    setattr(s.objects[1].remap, field, value)
    rejects(s, "object 'Sphere'", method="ACP")


def test_a_broken_disabled_remap_record_is_reset_with_a_warning():
    s = small_scene()
    s.objects[0].remap = Remap(enabled=False, y_min=NAN, ramp=np.zeros((0, 3)))
    r = renders(s, method="ACP")
    assert any("object 'Floor'" in w and "reset" in w for w in r.warnings)


@pytest.mark.parametrize("field,value,match", [
    ("width", 0, "width"), ("height", 70000, "height"), ("width", 6.0, "width"), ("width", True, "width"),
    ("pixel_aspect", NAN, "pixel aspect"), ("pixel_aspect", 0.0, "pixel aspect"),
])
def test_bad_resolution(field, value, match):
    s = small_scene()
    setattr(s, field, value)
    rejects(s, match)


@pytest.mark.parametrize("field,make,match", [
    ("object_id", lambda a: a.astype(np.int64) + 2 ** 32, "object that does not exist"),   # would wrap to valid
    ("material_id", lambda a: a.astype(np.int64) - 2 ** 32, "material that does not exist"),
    ("object_id", lambda a: a.astype(np.float32), "integers"),
    ("material_id", lambda a: a[:-1], "one entry per triangle"),
    ("positions", lambda a: a.reshape(-1, 9), "shape"),
    ("normals", lambda a: a.astype(str), "real numbers"),
])
def test_bad_triangle_arrays(field, make, match):
    s = small_scene()
    setattr(s, field, make(getattr(s, field)))
    rejects(s, match)


@pytest.mark.parametrize("spec", [sp for sp in SPECS if sp.type in (int, float)], ids=lambda sp: sp.name)
def test_non_finite_settings(spec):
    s = small_scene()
    for bad in (NAN, INF, -INF):
        with pytest.raises(SettingsError, match=spec.name):
            render(s, Settings(**{spec.name: bad}))


# ==== empty and degenerate geometry, every method ======================================================

def _geometry(kind):
    """A scene whose triangles are all gone after validation (or that has none)."""
    s = small_scene(res=4)
    s.world = (0.25, 0.5, 0.75)
    s.lights = s.lights[:1]
    if kind == "none":
        s.positions = np.zeros((0, 3, 3), np.float32)
        s.normals = np.zeros((0, 3, 3), np.float32)
        s.material_id = np.zeros(0, np.int32)
        s.object_id = np.zeros(0, np.int32)
    elif kind == "degenerate":                    # every triangle has two equal corners (zero area)
        p = s.positions.copy()
        p[:, 2] = p[:, 0]
        s.positions = p
    elif kind == "nan":
        s.positions = np.full_like(s.positions, NAN)
    elif kind == "scale0":                        # what an object scale of 0 exports
        s.positions = np.zeros_like(s.positions) + np.float32(0.5)
    return s


@pytest.mark.parametrize("kind", ["none", "degenerate", "nan", "scale0"])
@pytest.mark.parametrize("method", ALL_METHODS)
def test_no_triangle_left_renders_the_background(method, kind):
    s = _geometry(kind)
    r = renders(s, method=method)
    assert np.allclose(r.rgb, s.world, rtol=1e-5), method          # the camera sees the world
    assert not r.stopped
    if kind != "none":
        assert any("only the background is rendered" in w for w in r.warnings), r.warnings


@pytest.mark.parametrize("method", ALL_METHODS)
def test_remapping_object_with_no_triangle_left(method):
    s = small_scene(res=4)
    s.positions = s.positions.copy()
    s.positions[s.object_id == 1] = NAN           # the sphere (the remapping object) is gone
    r = renders(s, method=method)
    assert any("'Sphere'" in w for w in r.warnings)


# ==== a stop at every phase of every method ===============================================================

def _phases(method):
    """The phases a render of `method` reports (the kernels warm first: "Compiling" is tested apart)."""
    from native.integrators import warmup
    warmup.ensure()
    seen = []

    def record(p):
        if p.phase not in seen:
            seen.append(p.phase)
        return False
    render(small_scene(res=4), Settings(method=method, **FAST), progress=record)
    return seen


@pytest.mark.parametrize("method", ALL_METHODS)
def test_stop_at_every_phase(method):
    phases = _phases(method)
    assert phases, "every method reports progress"
    for phase in phases:
        s = small_scene(res=4)
        before = snapshot(s)
        calls = []

        def stop_here(p):
            calls.append(p.phase)
            return p.phase == phase

        r = render(s, Settings(method=method, **FAST), progress=stop_here)
        assert r.stopped, (method, phase)
        assert r.image.shape == (4, 4, 4) and np.isfinite(r.image).all(), (method, phase)
        assert calls.count(phase) == 1 and calls[-1] == phase, (method, phase, calls)   # stops right there
        assert_same(s, before)


def test_stop_while_compiling(monkeypatch):
    """A stop asked during the once-per-process kernel warm-up ends the render at its first check."""
    from native.integrators import warmup
    warmup.ensure()
    monkeypatch.setattr(warmup, "_warm", set())         # this render warms up again (from the cache)
    calls = []

    def stop(p):
        calls.append(p.phase)
        return p.phase == "Compiling"
    s = small_scene(res=4)
    r = render(s, Settings(**FAST), progress=stop)
    assert calls == ["Compiling"] and r.stopped and r.samples == 0 and np.isfinite(r.image).all()


def test_progress_callback_that_raises_is_not_swallowed():
    """A callback's own exception is the caller's bug: it propagates unchanged (not a SceneError)."""
    def bad(p):
        raise KeyError("from the callback")
    with pytest.raises(KeyError, match="from the callback"):
        render(small_scene(res=4), Settings(**FAST), progress=bad)


def test_wrong_argument_types():
    with pytest.raises(SceneError, match="native.Scene"):
        render({"positions": []})
    with pytest.raises(SettingsError, match="native.Settings"):
        render(small_scene(res=4), {"samples": 1})


def test_ftv_reapply_checks_the_new_records():
    from native.integrators import ftv
    s = small_scene(res=4)
    res = render(s, Settings(method="FTV", **FAST))
    one_stop = [dataclasses.replace(o, remap=dataclasses.replace(o.remap, ramp=np.array([[0.2, 0.4, 0.8]], np.float32)))
                for o in s.objects]
    before = copy.deepcopy(one_stop)
    again = ftv.reapply(res.state, one_stop)
    assert np.isfinite(again.image).all()
    assert np.array_equal(one_stop[1].remap.ramp, before[1].remap.ramp)        # the caller's records as given
    nan = [dataclasses.replace(o, remap=dataclasses.replace(o.remap, y_max=NAN)) for o in s.objects]
    with pytest.raises(SceneError, match="object 'Sphere'.*y_max"):
        ftv.reapply(res.state, nan)
    with pytest.raises(SceneError, match="objects"):
        ftv.reapply(res.state, s.objects[:1])


@pytest.mark.parametrize("material,obj", [(2 ** 32, 0), (0, -1)])
def test_add_mesh_refuses_indices_that_would_wrap(material, obj):
    s = small_scene(res=4)
    before = snapshot(s)
    with pytest.raises(SceneError, match="out of range"):
        s.add_mesh(s.positions[:1], s.normals[:1], material, obj)
    assert_same(s, before)
