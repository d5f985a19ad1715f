"""The GISTYLE render engine inside bpy: registration, F12 == native.render, clean errors, stop.

Every test renders a tiny scene (at most 24×16 pixels, 2–4 spp) so the module runs in seconds.
The add-on is registered once for the module and unregistered at teardown (a class left
registered makes bpy hang at exit).
"""
from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest

import bpy  # noqa: E402

import native  # noqa: E402

W, H = 24, 16


# ---- Scene building (bpy.data only, no operators, so it works headless) ---------------------------
def clear_scene(scene=None):
    """Remove every object and orphan datablock the builders make."""
    for obj in list(bpy.data.objects):
        bpy.data.objects.remove(obj)
    for coll in (bpy.data.meshes, bpy.data.materials, bpy.data.cameras, bpy.data.lights,
                 bpy.data.textures, bpy.data.node_groups, bpy.data.worlds):
        for block in list(coll):
            if block.users == 0 or coll is not bpy.data.node_groups:
                try:
                    coll.remove(block)
                except (RuntimeError, ReferenceError):
                    pass


def _mesh_object(scene, name, verts, faces, material=None):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    if material is not None:
        mesh.materials.append(material)
    return obj


def diffuse_material(name="Grey", color=(0.8, 0.8, 0.8, 1.0)):
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nt = mat.node_tree
    for n in list(nt.nodes):
        nt.nodes.remove(n)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    bsdf = nt.nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = color
    nt.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    return mat


def cube(scene, name="Cube", center=(0.0, 0.0, 1.0), half=0.7, material=None):
    cx, cy, cz = center
    v = [(cx + sx * half, cy + sy * half, cz + sz * half)
         for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    f = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return _mesh_object(scene, name, v, f, material)


def build_tiny_scene(scene=None, camera=True, light=True, width=W, height=H, samples=4, seed=7):
    """A floor, a cube, a point light and a camera: the smallest scene with shadows and bounces."""
    import mathutils
    scene = scene or bpy.context.scene
    clear_scene(scene)
    grey = diffuse_material()
    _mesh_object(scene, "Floor", [(-4, -4, 0), (4, -4, 0), (4, 4, 0), (-4, 4, 0)], [(0, 1, 2, 3)], grey)
    cube(scene, material=diffuse_material("Red", (0.8, 0.2, 0.1, 1.0)))
    if camera:
        cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
        scene.collection.objects.link(cam)
        loc = mathutils.Vector((0.0, -6.0, 3.0))
        direction = mathutils.Vector((0.0, 0.0, 0.8)) - loc
        cam.matrix_world = mathutils.Matrix.LocRotScale(loc, direction.to_track_quat("-Z", "Y"), None)
        scene.camera = cam
    else:
        scene.camera = None
    if light:
        ld = bpy.data.lights.new("Lamp", "POINT")
        ld.energy = 800.0
        ld.shadow_soft_size = 0.2
        lamp = bpy.data.objects.new("Lamp", ld)
        lamp.location = (2.0, -2.0, 4.0)
        scene.collection.objects.link(lamp)
    scene.render.engine = "GISTYLE"
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.gistyle.method = "PT"
    scene.gistyle.samples = samples
    scene.gistyle.seed = seed
    return scene


def exr_settings(scene, path):
    im = scene.render.image_settings
    im.file_format = "OPEN_EXR"
    im.color_depth = "32"
    im.exr_codec = "ZIP"
    im.color_mode = "RGBA"
    scene.render.filepath = path
    scene.render.use_file_extension = False


def read_exr(path):
    import OpenImageIO as oiio
    inp = oiio.ImageInput.open(path)
    assert inp is not None, oiio.geterror()
    try:
        spec = inp.spec()
        px = inp.read_image(0, 0, 0, spec.nchannels, "float")
        return np.asarray(px, np.float32).reshape(spec.height, spec.width, spec.nchannels), list(spec.channelnames)
    finally:
        inp.close()


def f12(scene, path):
    """Render like F12 + save: returns (image (H, W, C) float32 from the file, error message or None)."""
    exr_settings(scene, path)
    if os.path.exists(path):
        os.remove(path)
    try:
        bpy.ops.render.render(write_still=True, scene=scene.name)
    except RuntimeError as e:
        return None, str(e).strip()
    return read_exr(path)[0], None


# ---- Fixtures -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def addon():
    import gistyle_addon
    gistyle_addon.register()
    try:
        yield gistyle_addon
    finally:
        clear_scene()
        gistyle_addon.unregister()


@pytest.fixture
def scene(addon):
    s = build_tiny_scene()
    yield s
    from gistyle_addon import engine
    engine.clear_cache()
    clear_scene(s)


# ---- Registration ---------------------------------------------------------------------------------
def test_engine_registered_and_panels(addon, scene):
    from gistyle_addon import engine, ui
    assert "GISTYLE" in [getattr(e, "bl_idname", "") for e in bpy.types.RenderEngine.__subclasses__()]
    assert engine.GISTYLE_RenderEngine.bl_label == "GI Stylise"
    assert scene.render.engine == "GISTYLE"
    # Blender's own panels shown for our engine: output, dimensions (format), colour
    # management, camera, light and world.
    for name in ("RENDER_PT_format", "RENDER_PT_output", "RENDER_PT_frame_range", "RENDER_PT_color_management",
                 "DATA_PT_lens", "DATA_PT_camera", "DATA_PT_EEVEE_light", "WORLD_PT_context_world",
                 "EEVEE_MATERIAL_PT_surface"):
        assert "GISTYLE" in getattr(bpy.types, name).COMPAT_ENGINES, name
    # Our panels: one per settings-table group, plus the object remap panel.
    groups = {s.group for s in native.SPECS}
    names = {c.__name__ for c in ui.classes}
    assert len([n for n in names if n.startswith("GISTYLE_RENDER_PT_")]) == len(groups)
    assert "GISTYLE_OBJECT_PT_remap" in names
    for cls in ui.classes:
        assert cls.COMPAT_ENGINES == {"GISTYLE"}
        assert hasattr(bpy.types, cls.__name__), cls.__name__
    drawn = {spec.name for c in ui.RENDER_PANELS for spec in c.specs}
    assert drawn == {s.name for s in native.SPECS}, "every setting is on a panel"


def test_unregister_leaves_nothing(addon):
    from gistyle_addon import engine, ui
    panels = engine.compat_panels()
    addon.unregister()
    try:
        assert not any("GISTYLE" in p.COMPAT_ENGINES for p in panels)
        assert "GISTYLE" not in [getattr(e, "bl_idname", "") for e in bpy.types.RenderEngine.__subclasses__()
                                 if getattr(e, "is_registered", False)]
        for cls in ui.classes:
            assert not hasattr(bpy.types, cls.__name__), cls.__name__
        assert not hasattr(bpy.types, "GISTYLE_OT_ramp_preset")
        assert not hasattr(bpy.types.Scene, "gistyle")
        assert engine._clear_cache_on_load not in bpy.app.handlers.load_pre
    finally:
        addon.register()


# ---- F12 equals the library call ------------------------------------------------------------------
def test_f12_equals_native_render(scene, tmp_path):
    from gistyle_addon.export import export_scene
    from gistyle_addon.properties import settings_from_scene

    img, err = f12(scene, str(tmp_path / "f12.exr"))
    assert err is None, err
    depsgraph = bpy.context.evaluated_depsgraph_get()
    nscene, _ = export_scene(depsgraph)
    ref = native.render(nscene, settings_from_scene(scene))
    assert img.shape == (H, W, 4)
    assert np.isfinite(img).all()
    assert img[..., :3].max() > 0, "the scene is lit"
    # Same scene, settings and seed: bit-identical pixels (the file holds 32-bit floats).
    np.testing.assert_array_equal(img, ref.image)
    # Row 0 of the file is the top of the image, like Result.image: the floor (bottom) is lit,
    # the sky above it is black.
    assert img[-1, :, :3].mean() > img[0, :, :3].mean()


def test_render_passes_reach_the_compositor(scene, tmp_path):
    """FTV registers NonTarget and one 'Remap <object>' pass per remapping object, before rendering."""
    from gistyle_addon import engine
    scene.objects["Cube"].gistyle.remap = True
    scene.gistyle.method = "FTV"
    assert engine.expected_passes(scene) == ["NonTarget", "Remap Cube"]
    scene.use_nodes = True
    tree = scene.node_tree
    node = tree.nodes.get("Render Layers") or tree.nodes.new("CompositorNodeRLayers")
    bpy.context.view_layer.update_render_passes()
    outputs = {o.name for o in node.outputs if o.enabled}
    assert {"Image", "NonTarget", "Remap Cube"} <= outputs
    scene.gistyle.method = "PT"
    bpy.context.view_layer.update_render_passes()
    assert "NonTarget" not in {o.name for o in node.outputs if o.enabled}
    scene.use_nodes = False


def _small_ftv(scene):
    g = scene.gistyle
    g.ftv_rays_per_pixel, g.ftv_photons, g.ftv_iterations = 2, 2000, 3


def test_registered_passes_match_what_each_method_produces(scene):
    """For every method, expected_passes (known before rendering) == Result.passes' names."""
    from native.integrators import registry
    from gistyle_addon import engine
    from gistyle_addon.export import export_scene
    from gistyle_addon.properties import settings_from_scene
    scene.objects["Cube"].gistyle.remap = True
    scene.gistyle.samples = 1
    _small_ftv(scene)
    checked = []
    for method in sorted(registry.INTEGRATORS):
        scene.gistyle.method = method
        nscene, _ = export_scene(bpy.context.evaluated_depsgraph_get())
        res = native.render(nscene, settings_from_scene(scene))
        assert sorted(res.passes) == sorted(engine.expected_passes(scene)), method
        checked.append(method)
    assert "PT" in checked


def test_a_method_added_to_the_core_reaches_the_menu_panels_and_passes(addon, scene):
    """The add-on names no method: one registered in native.methods (before the add-on registers,
    as an extension's would be) is in the method menu, its description and settings on the
    panels, its passes in the compositor's list, and Settings accepts it."""
    from native import methods
    from gistyle_addon import engine, ui
    from gistyle_addon.properties import settings_from_scene
    toon = methods.MethodInfo("TOON", "Toon (test)", "A method only this test knows",
                          groups=("Method", "Sampling", "FTV"), ignores=("samples", "ftv_photons"), passes=("Ink",),
                          object_passes=("Toon ", "Edge "))
    scene_name = scene.name
    addon.unregister()
    methods.register(toon)
    try:
        addon.register()
        scene = bpy.data.scenes[scene_name]
        items = bpy.types.Scene.bl_rna.properties["gistyle"].fixed_type.bl_rna.properties["method"].enum_items
        assert ("TOON", "Toon (test)") in [(i.identifier, i.name) for i in items]
        scene.gistyle.method = "TOON"
        scene.objects["Cube"].gistyle.remap = True
        assert engine.expected_passes(scene) == ["Ink", "Toon Cube", "Edge Cube"]
        assert settings_from_scene(scene).method == "TOON"
        ctx = FakeContext(scene)
        assert ("label", "A method only this test knows") in _draw(ui.GISTYLE_RENDER_PT_method, ctx)
        assert ui.GISTYLE_RENDER_PT_ftv.poll(ctx), "its settings' panels show"
        drawn = [n for k, n in _draw(ui.GISTYLE_RENDER_PT_ftv, ctx) if k == "prop"]
        assert "ftv_alpha" in drawn and "ftv_photons" not in drawn
        assert [n for k, n in _draw(ui.GISTYLE_RENDER_PT_sampling, ctx) if k == "prop"] == ["seed", "use_animated_seed"]   # Cycles' seed row
        assert not ui.GISTYLE_RENDER_PT_light_paths.poll(ctx), "a panel of settings it does not read hides"
        with pytest.raises(RuntimeError, match="not available"):   # no integrator: a clear error
            bpy.ops.render.render(scene=scene.name)
        scene.gistyle.method = "PT"
        scene.objects["Cube"].gistyle.remap = False
    finally:
        addon.unregister()
        methods.unregister("TOON")
        addon.register()
    items = bpy.types.Scene.bl_rna.properties["gistyle"].fixed_type.bl_rna.properties["method"].enum_items
    assert "TOON" not in items.keys()


def test_ftv_passes_and_reapply(scene, tmp_path):
    """FTV through F12: its passes are filled; Re-apply ramps re-textures the kept state and puts
    exactly what native.reapply gives in Render Result, without tracing."""
    from gistyle_addon import engine, properties
    cube = scene.objects["Cube"]
    cube.gistyle.remap = True
    properties.set_ramp(cube, [(0.0, (0.0, 0.0, 1.0)), (1.0, (1.0, 1.0, 0.0))])
    scene.gistyle.method = "FTV"
    _small_ftv(scene)
    path = str(tmp_path / "ftv.exr")
    exr_settings(scene, path)
    scene.render.image_settings.file_format = "OPEN_EXR_MULTILAYER"
    bpy.ops.render.render(write_still=True, scene=scene.name)
    img, channels = read_exr(path)
    for name in ("NonTarget", "Remap Cube"):
        idx = [channels.index(f"ViewLayer.{name}.{c}") for c in "RGB"]
        assert np.isfinite(img[..., idx]).all() and img[..., idx].max() > 0, name
    last = engine.LAST_RENDER[scene.name]
    assert last.method == "FTV" and last.state is not None and last.can_reapply
    combined = img[..., [channels.index(f"ViewLayer.Combined.{c}") for c in "RGBA"]]

    properties.set_ramp(cube, [(0.0, (1.0, 0.0, 0.0)), (1.0, (0.0, 1.0, 0.0))])
    t0 = time.perf_counter()
    with bpy.context.temp_override(scene=scene):
        assert bpy.ops.gistyle.reapply_ramps() == {"FINISHED"}
    t_reapply = time.perf_counter() - t0
    assert engine.LAST_RENDER[scene.name] is last and last.info["reapplied"]
    assert last.to_show is None, "the re-applied image was shown once; the next F12 renders"
    from gistyle_addon.properties import remap_record
    expected = native.reapply(last.state, [native.Object(n, remap_record(scene.objects[n]))
                                           for n in last.object_names])
    assert not np.array_equal(expected.image, combined), "a new ramp changes the image"
    # What the operator put in Render Result, every pass.
    path2 = str(tmp_path / "reapplied.exr")
    bpy.data.images["Render Result"].save_render(path2, scene=scene)
    img2, ch2 = read_exr(path2)
    np.testing.assert_array_equal(img2[..., [ch2.index(f"ViewLayer.Combined.{c}") for c in "RGBA"]], expected.image)
    for name in ("NonTarget", "Remap Cube"):
        np.testing.assert_array_equal(img2[..., [ch2.index(f"ViewLayer.{name}.{c}") for c in "RGB"]],
                                      expected.passes[name])
    print(f"re-apply through the operator: {t_reapply * 1000:.0f} ms")


def test_method_b_fills_its_passes(scene, tmp_path):
    """B's passes (PT, Weight <object>) are registered, filled from Result.passes and saved."""
    from gistyle_addon import engine
    scene.objects["Cube"].gistyle.remap = True
    scene.gistyle.method = "B"
    assert engine.expected_passes(scene) == ["PT", "Weight Cube"]
    path = str(tmp_path / "b.exr")
    exr_settings(scene, path)
    scene.render.image_settings.file_format = "OPEN_EXR_MULTILAYER"
    bpy.ops.render.render(write_still=True, scene=scene.name)
    img, channels = read_exr(path)
    names = {c.rsplit(".", 1)[0] for c in channels}
    assert {"ViewLayer.Combined", "ViewLayer.PT", "ViewLayer.Weight Cube"} <= names, channels
    weight = img[..., [channels.index(f"ViewLayer.Weight Cube.{c}") for c in "RGB"]]
    assert np.isfinite(weight).all() and weight.max() > 0, "the pass was filled"
    assert 0.0 <= weight.min() and weight.max() <= 1.0 + 1e-6, "B's weights f are in [0, 1]"


# ---- Bad scenes: a clear message, no traceback, no hang -------------------------------------------
def _render_messages(scene, tmp_path, capfd):
    """(image or None, error or None, console text, the engine's reports as one string)."""
    img, err = f12(scene, str(tmp_path / "bad.exr"))
    out, errout = capfd.readouterr()
    log = out + errout
    reports = [ln for ln in log.splitlines() if ln.startswith(("Warning:", "Error:"))]
    return img, err, log, "\n".join(reports + [err or ""])


def test_no_camera(addon, tmp_path, capfd):
    s = build_tiny_scene(camera=False)
    try:
        img, err, log, reports = _render_messages(s, tmp_path, capfd)
        assert img is None and err is not None
        assert "camera" in err.lower()
        assert err.count("\n") == 0, "one line"
        assert "Traceback" not in log
    finally:
        clear_scene(s)


def test_no_lights_is_reported(addon, tmp_path, capfd):
    s = build_tiny_scene(light=False)
    try:
        img, err, log, reports = _render_messages(s, tmp_path, capfd)
        assert "Traceback" not in log
        assert "light" in reports.lower(), "an unlit scene is an error or a warning, never silent"
        if img is not None:
            assert np.isfinite(img).all()
    finally:
        clear_scene(s)


def test_unsupported_node_is_named(scene, tmp_path, capfd):
    mat = scene.objects["Cube"].data.materials[0]
    nt = mat.node_tree
    out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    toon = nt.nodes.new("ShaderNodeBsdfToon")   # no Cycles-compatible lobe in our core
    nt.links.new(toon.outputs["BSDF"], out.inputs["Surface"])
    img, err, log, reports = _render_messages(scene, tmp_path, capfd)
    assert "Traceback" not in log
    assert "toon" in reports.lower(), "the unsupported node is named in the error or warning"


def test_empty_mesh(scene, tmp_path, capfd):
    _mesh_object(scene, "Empty", [], [], None)
    img, err, log, reports = _render_messages(scene, tmp_path, capfd)
    assert "Traceback" not in log
    if err is None:  # an empty mesh is skipped; the rest renders
        assert img is not None and np.isfinite(img).all()


def test_remap_degenerate_interval(scene, tmp_path, capfd):
    obj = scene.objects["Cube"]
    obj.gistyle.remap = True
    obj.gistyle.y_min = obj.gistyle.y_max = 0.5
    scene.gistyle.method = "ACP"
    img, err, log, reports = _render_messages(scene, tmp_path, capfd)
    assert "Traceback" not in log
    assert "y_min" in reports or "y min" in reports.lower(), reports
    assert "Cube" in reports


def test_remap_inverted_interval_is_an_error(scene, tmp_path, capfd):
    obj = scene.objects["Cube"]
    obj.gistyle.remap = True
    obj.gistyle.y_min, obj.gistyle.y_max = 0.7, 0.5
    scene.gistyle.method = "ACP"
    img, err, log, reports = _render_messages(scene, tmp_path, capfd)
    assert img is None and "Cube" in err and "y_max" in err and "\n" not in err
    assert "Traceback" not in log


def test_remap_ramp_with_one_stop(scene, tmp_path, capfd):
    from gistyle_addon import properties
    obj = scene.objects["Cube"]
    obj.gistyle.remap = True
    ramp = properties.set_ramp(obj, [(0.3, (0.2, 0.4, 0.9))])
    assert len(ramp.elements) == 1
    scene.gistyle.method = "ACP"
    img, err, log, reports = _render_messages(scene, tmp_path, capfd)
    assert "Traceback" not in log
    if err is None:  # a one-stop ramp is a constant colour: it renders
        assert img is not None and np.isfinite(img).all()
    else:
        assert "Cube" in err and "ramp" in err.lower()


def test_unavailable_method_is_a_clear_error(scene, tmp_path, capfd, monkeypatch):
    """A method listed in the settings table but not in the integrator registry."""
    from native.integrators import registry
    monkeypatch.delitem(registry.INTEGRATORS, "CEL", raising=False)
    scene.gistyle.method = "CEL"
    img, err, log, reports = _render_messages(scene, tmp_path, capfd)
    assert img is None and "CEL" in err and "not available" in err and "\n" not in err
    assert "Traceback" not in log


def test_unexpected_error_is_one_line(scene, tmp_path, capfd, monkeypatch):
    """A bug in the core: one-line report for the user, the traceback only in the log."""
    def boom(*a, **k):
        raise ZeroDivisionError("synthetic failure")
    monkeypatch.setattr(native, "render", boom)
    img, err, log, reports = _render_messages(scene, tmp_path, capfd)
    assert img is None
    assert "unexpected error" in err and "ZeroDivisionError" in err and "\n" not in err


# ---- Stop (Esc) -----------------------------------------------------------------------------------
def test_stop_after_first_pass(scene, tmp_path, monkeypatch):
    from gistyle_addon import engine
    scene.gistyle.samples = 64
    writes = []
    real_write = engine._ResultWriter.write

    def counting_write(self, res):
        writes.append(res.samples)
        return real_write(self, res)

    monkeypatch.setattr(engine._ResultWriter, "write", counting_write)
    # Esc pressed once the first pass is on screen.
    monkeypatch.setattr(engine, "_test_break", lambda eng: len(writes) >= 1)
    img, err = f12(scene, str(tmp_path / "stopped.exr"))
    assert err is None, err
    info = engine.LAST_RENDER[scene.name].info
    assert info["stopped"] and info["samples"] < 64
    assert writes[0] >= 1, "the first pass reached the screen"
    assert np.isfinite(img).all()


def test_esc_latency(scene, tmp_path, monkeypatch):
    """From the moment test_break turns True to the render's return: well under a second."""
    from gistyle_addon import engine
    scene.render.resolution_x, scene.render.resolution_y = 160, 120
    scene.gistyle.samples = 256   # ~15 s if the stop were ignored; the stop comes at 0.5 s
    t_press, start = [], []

    def esc(eng):
        now = time.perf_counter()
        if not start:
            start.append(now)
        if not t_press and now - start[0] > 0.5:
            t_press.append(now)
        return bool(t_press)

    monkeypatch.setattr(engine, "_test_break", esc)
    img, err = f12(scene, str(tmp_path / "esc.exr"))
    t_end = time.perf_counter()
    assert err is None, err
    assert t_press, "the render was still running when Esc was pressed"
    latency = t_end - t_press[0]   # includes writing the 160×120 EXR
    print(f"Esc latency {latency * 1000:.0f} ms")
    assert latency < 1.0
    assert engine.LAST_RENDER[scene.name].info["stopped"]


# ---- Operators ------------------------------------------------------------------------------------
def test_ramp_presets(scene):
    from gistyle_addon import operators, properties
    obj = scene.objects["Cube"]
    with bpy.context.temp_override(object=obj, active_object=obj, scene=scene):
        assert bpy.ops.gistyle.ramp_preset(preset="TWO_TONE") == {"FINISHED"}
        ramp = properties.ensure_ramp(obj)
        assert ramp.interpolation == "CONSTANT" and len(ramp.elements) == 2
        before = operators.read_ramp(ramp)
        bpy.ops.gistyle.ramp_preset(preset="INVERT")
        bpy.ops.gistyle.ramp_preset(preset="INVERT")
        after = operators.read_ramp(ramp)
        assert after[0] == before[0]
        for (p0, c0), (p1, c1) in zip(before[1], after[1]):
            assert p0 == pytest.approx(p1, abs=1e-6) and c0 == pytest.approx(c1, abs=1e-6)
        bpy.ops.gistyle.ramp_preset(preset="WHITE")
        table, _ = properties.ramp_table(obj)
        assert table.shape[-1] == 3 and np.allclose(table, 1.0)
        bpy.ops.gistyle.ramp_preset(preset="HUE")
        table, lookup = properties.ramp_table(obj)
        assert lookup == "LINEAR"
        assert table[0, 2] > table[0, 0] and table[-1, 0] > table[-1, 2], "blue at u = 0, red at u = 1"


def test_invert_constant_ramp_keeps_intervals():
    from gistyle_addon.operators import preset_stops
    c = [(1, 0, 0, 1), (0, 1, 0, 1), (0, 0, 1, 1)]
    interp, stops = preset_stops("INVERT", ("CONSTANT", [(0.0, c[0]), (0.25, c[1]), (0.75, c[2])]))

    def lookup(stops, u):  # Blender's CONSTANT ramp: the last stop at or below u
        col = stops[0][1]
        for p, cc in stops:
            if p <= u:
                col = cc
        return col
    orig = [(0.0, c[0]), (0.25, c[1]), (0.75, c[2])]
    for u in np.linspace(0.01, 0.99, 50):
        if abs(u - 0.25) > 0.02 and abs(u - 0.75) > 0.02:
            assert lookup(stops, u) == lookup(orig, 1 - u)


def test_opening_a_file_drops_the_kept_state(scene, tmp_path):
    from gistyle_addon import engine
    path = str(tmp_path / "kept.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    engine.LAST_RENDER[scene.name] = engine.LastRender("FTV", object(), ["Cube"], W, H)
    bpy.ops.wm.open_mainfile(filepath=path)
    assert engine.LAST_RENDER == {}


def test_reapply_polls_false_without_ftv_state(scene):
    from gistyle_addon import engine
    engine.clear_cache()
    with bpy.context.temp_override(scene=scene):
        assert not bpy.ops.gistyle.reapply_ramps.poll()


class RecordingLayout:
    """Records what a panel draws and checks every prop() names a real RNA property."""

    def __init__(self, log):
        self.log = log
        self.use_property_split = self.use_property_decorate = False
        self.active = self.enabled = True

    def _sub(self, *a, **k):
        return RecordingLayout(self.log)

    column = row = box = split = _sub

    def prop(self, data, name, **kw):
        assert name in data.bl_rna.properties, f"{type(data).__name__} has no property {name!r}"
        self.log.append(("prop", name))

    def label(self, text="", **kw):
        self.log.append(("label", text))

    def operator(self, idname, **kw):
        mod, _, op = idname.partition(".")
        assert hasattr(getattr(bpy.ops, mod), op), idname
        self.log.append(("operator", idname))
        return type("OpProps", (), {})()

    def template_color_ramp(self, owner, name, **kw):
        assert name == "color_ramp" and owner.color_ramp is not None
        self.log.append(("ramp", owner.name))


class FakeContext:
    def __init__(self, scene, obj=None):
        self.scene, self.object, self.engine = scene, obj, scene.render.engine


def _draw(panel_cls, context, header=False):
    """Run a panel's draw()/draw_header() with a recording layout; returns what was drawn."""
    log = []
    # bpy Panel instances only exist inside Blender's UI: call the function on a stand-in.
    attrs = {"layout": RecordingLayout(log), "specs": getattr(panel_cls, "specs", ())}
    for name in ("draw_specs", "draw_luminance", "luminance_lines"):  # helpers draw() calls
        for klass in panel_cls.__mro__:
            if name in vars(klass):
                attrs[name] = vars(klass)[name]
                break
    stand_in = type("PanelStandIn", (), attrs)()
    (panel_cls.draw_header if header else panel_cls.draw)(stand_in, context)
    return log


def test_panels_draw(scene):
    from gistyle_addon import properties, ui
    ctx = FakeContext(scene)
    for cls in ui.RENDER_PANELS:
        scene.gistyle.method = "FTV" if cls.group == "FTV" else "PT"
        assert cls.poll(ctx), cls.__name__
        log = _draw(cls, ctx)
        drawn = [name for kind, name in log if kind == "prop"]
        # Not core settings: where and how frames render, how the seed follows the frame; Blender's
        # own Film > Transparent and the Cycles add-on's Transparent Glass.
        extra = {"Performance": ["cluster", "use_persistent_data"],
                 "Film": ["film_transparent", "film_transparent_glass", "film_transparent_roughness"]}.get(cls.group, [])
        names = [n for s in cls.specs for n in ((s.name, "use_animated_seed") if s.name == "seed" else (s.name,))]
        assert drawn == names + extra, cls.__name__
    scene.gistyle.method = "PT"
    assert not ui.GISTYLE_RENDER_PT_ftv.poll(ctx), "the FTV panel only shows for FTV"
    assert ("operator", "gistyle.reapply_ramps") not in _draw(ui.GISTYLE_RENDER_PT_method, ctx)
    scene.gistyle.method = "FTV"
    assert ("operator", "gistyle.reapply_ramps") in _draw(ui.GISTYLE_RENDER_PT_method, ctx)
    # A panel shows the settings the method reads (native.methods): FTV has no samples or passes.
    drawn = [n for k, n in _draw(ui.GISTYLE_RENDER_PT_sampling, ctx) if k == "prop"]
    assert drawn == ["seed", "use_animated_seed"]
    scene.gistyle.method = "ACP"
    assert any(k == "label" and "No remapping object" in n for k, n in _draw(ui.GISTYLE_RENDER_PT_method, ctx))
    scene.objects["Cube"].gistyle.remap = True
    assert not any("No remapping object" in n for k, n in _draw(ui.GISTYLE_RENDER_PT_method, ctx))
    scene.objects["Cube"].gistyle.remap = False
    scene.gistyle.method = "PT"

    cube = scene.objects["Floor"]  # never ticked (ticking the checkbox makes the ramp)
    octx = FakeContext(scene, cube)
    assert ui.GISTYLE_OBJECT_PT_remap.poll(octx)
    assert _draw(ui.GISTYLE_OBJECT_PT_remap, octx, header=True) == [("prop", "remap")]
    log = _draw(ui.GISTYLE_OBJECT_PT_remap, octx)
    assert not any(k == "ramp" for k, _ in log), "no ramp yet: draw() must not create one"
    assert properties.ramp_owner(cube) is None
    properties.ensure_ramp(cube)
    cube.gistyle.y_min = cube.gistyle.y_max = 0.3
    log = _draw(ui.GISTYLE_OBJECT_PT_remap, octx)
    assert any(k == "ramp" for k, _ in log)
    assert {("prop", "y_min"), ("prop", "y_max"), ("prop", "w_min")} <= set(log)
    assert sum(1 for k, n in log if k == "operator" and n == "gistyle.ramp_preset") == 4
    assert any(k == "label" and "step" in n for k, n in log)
    scene.render.engine = "CYCLES"
    assert not ui.GISTYLE_OBJECT_PT_remap.poll(FakeContext(scene, cube))
    scene.render.engine = "GISTYLE"
