"""The interactive side of the add-on, headless: the viewport's sync and session (everything but
the GPU drawing, which Blender refuses in background mode), live ramps through Blender's own
property-update and depsgraph handlers, auto range, the ramp made by the remap checkbox.

Tiny scenes (24 × 16 pixels, 1–4 spp, FTV with a few thousand photons).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import bpy  # noqa: E402

import native  # noqa: E402
from test_addon_engine import W, H, addon, build_tiny_scene, clear_scene, read_exr, scene  # noqa: E402,F401


@pytest.fixture
def viewport(addon):
    from gistyle_addon.viewport import Viewport
    vp = Viewport()
    yield vp
    vp.close()


class DepsgraphHook:
    """Runs fn(depsgraph) from Blender's own depsgraph_update_post (depsgraph.updates is only
    valid there), then removes itself."""

    def __init__(self, fn):
        self.fn, self.results = fn, []

    def __call__(self, scene, depsgraph):
        self.results.append(self.fn(depsgraph))

    def __enter__(self):
        bpy.app.handlers.depsgraph_update_post.append(self)
        return self

    def __exit__(self, *exc):
        bpy.app.handlers.depsgraph_update_post.remove(self)


def camera_view(scene):
    """(view_matrix, window_matrix) of the scene camera, as a viewport in camera view has them."""
    dg = bpy.context.evaluated_depsgraph_get()
    cam = scene.camera.evaluated_get(dg)
    return (np.array(cam.matrix_world.inverted()),
            np.array(cam.calc_matrix_camera(dg, x=W, y=H)))


def _small_ftv(scene):
    g = scene.gistyle
    g.method = "FTV"
    g.ftv_rays_per_pixel, g.ftv_photons, g.ftv_iterations = 2, 2000, 3


# ---- the viewport ---------------------------------------------------------------------------------
def test_view_camera_matches_the_scene_camera(scene):
    """A viewport in camera view renders the camera's rays (perspective with shift, orthographic)."""
    from native import camera as cameras
    from gistyle_addon.export.camera import convert_camera, view_camera
    cam = scene.camera
    cam.data.shift_x, cam.data.shift_y, cam.data.clip_start = 0.1, -0.05, 0.3
    px, py = np.array([0.5, 11.0, 23.5]), np.array([0.5, 8.0, 15.5])
    for kind in ("PERSP", "ORTHO"):
        cam.data.type = kind
        V, P = camera_view(scene)
        a = convert_camera(cam.evaluated_get(bpy.context.evaluated_depsgraph_get()), [])
        b = view_camera(V, P)
        oa, da = cameras.generate_rays(a, W, H, 1.0, px, py)
        ob, db = cameras.generate_rays(b, W, H, 1.0, px, py)
        np.testing.assert_allclose(db, da, atol=1e-5)
        np.testing.assert_allclose(ob, oa, atol=1e-4)
        # P is float32: clip_start comes back to ~eps32 · clip_end / clip_start ≈ 4e-5 relative.
        assert b.clip_start == pytest.approx(0.3, rel=1e-3)


def test_viewport_renders_the_view_and_reexports_only_what_changed(scene, viewport):
    from gistyle_addon.export import export_scene
    from gistyle_addon.properties import settings_from_scene
    scene.gistyle.samples = 2
    assert viewport.sync(bpy.context.evaluated_depsgraph_get(), first=True) == "restart"
    assert dict(viewport.sync_cache.reads) == {"Floor": 1, "Cube": 1}
    V, P = camera_view(scene)
    assert viewport.set_view(W, H, V, P)
    assert not viewport.set_view(W, H, V, P), "the same view does not restart"
    assert viewport.session.wait(timeout=300)
    # Determinism: the image is native.render of the exported scene seen by the view's camera;
    # in camera view that is the F12 image up to float32 rounding of the camera's rays.
    img = viewport.image(W, H)
    assert img.shape == (H, W, 4)
    full = export_scene(bpy.context.evaluated_depsgraph_get())[0]
    st = settings_from_scene(scene)
    view = native.render(dataclasses.replace(full, camera=viewport.camera), st).image
    np.testing.assert_array_equal(img[::-1], view)
    np.testing.assert_allclose(img[::-1], native.render(full, st).image, atol=1e-5)

    cube = scene.objects["Cube"]
    with DepsgraphHook(viewport.sync) as hook:
        cube.location.x += 0.25
        bpy.context.view_layer.update()
    assert hook.results == ["restart"]
    assert dict(viewport.sync_cache.reads) == {"Floor": 1, "Cube": 1}, "a move must not re-read a mesh"
    assert viewport.sync_cache.placements["Cube"] == 2 and viewport.sync_cache.placements["Floor"] == 1
    full, _ = export_scene(bpy.context.evaluated_depsgraph_get())
    np.testing.assert_array_equal(viewport.scene.positions, full.positions)

    floor = scene.objects["Floor"]
    with DepsgraphHook(viewport.sync) as hook:
        floor.data.vertices[0].co.z = 0.1
        floor.data.update()
        bpy.context.view_layer.update()
    assert hook.results == ["restart"]
    assert dict(viewport.sync_cache.reads) == {"Floor": 2, "Cube": 1}
    full, _ = export_scene(bpy.context.evaluated_depsgraph_get())
    np.testing.assert_array_equal(viewport.scene.positions, full.positions)
    assert viewport.session.wait(timeout=60)
    assert viewport.status().startswith("Done")


def _instancing_scene(scene):
    """Two collection instances of 'Thing' and a geometry-node instancer 'Scatter' that puts an
    instance of 'Thing' (Object Info) and of an Ico Sphere it makes on each of its 4 points."""
    from test_export import instance_collection
    coll = bpy.data.collections.new("Source")
    thing = bpy.data.objects.new("Thing", bpy.data.meshes.new("ThingMesh"))
    thing.data.from_pydata([(-0.3, -0.3, 0.0), (0.3, -0.3, 0.0), (0.0, 0.3, 0.5)], [], [(0, 1, 2)])
    coll.objects.link(thing)
    instance_collection(scene, coll, [(-1.5, 0.0, 0.5), (1.5, 0.0, 0.5)])
    plane = bpy.data.objects.new("Scatter", bpy.data.meshes.new("ScatterMesh"))
    plane.data.from_pydata([(-2, 2, 0.2), (2, 2, 0.2), (2, 3, 0.2), (-2, 3, 0.2)], [], [(0, 1, 2, 3)])
    scene.collection.objects.link(plane)
    tree = bpy.data.node_groups.new("Scatter", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    n = tree.nodes
    gin, gout, join = n.new("NodeGroupInput"), n.new("NodeGroupOutput"), n.new("GeometryNodeJoinGeometry")
    ico = n.new("GeometryNodeMeshIcoSphere")
    ico.inputs["Radius"].default_value = 0.2
    info = n.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = thing
    info.inputs["As Instance"].default_value = True
    for source in (ico.outputs["Mesh"], info.outputs["Geometry"]):
        on_points = n.new("GeometryNodeInstanceOnPoints")
        tree.links.new(gin.outputs[0], on_points.inputs["Points"])
        tree.links.new(source, on_points.inputs["Instance"])
        tree.links.new(on_points.outputs[0], join.inputs[0])
    tree.links.new(join.outputs[0], gout.inputs[0])
    plane.modifiers.new("Scatter", "NODES").node_group = tree
    return thing, plane, ico


def test_instances_are_read_once_per_source_and_placed_once_per_move(scene):
    """The per-object cache also holds instances: collection instances and geometry-node
    instances of an object share its one read; geometry a node tree makes is read once until
    that tree changes; moving one instancer re-places its instances alone."""
    from gistyle_addon.export import SceneSync, export_scene
    thing, plane, ico = _instancing_scene(scene)
    sync = SceneSync()
    dg = bpy.context.evaluated_depsgraph_get()
    first, _ = sync.export(dg)
    assert first.triangle_count == export_scene(dg)[0].triangle_count == 12 + 1 * 2 + 1 * 4 + 20 * 4 + 2
    assert dict(sync.reads) == {"Floor": 1, "Cube": 1, "Scatter": 2, "Thing": 1}  # Scatter: plane + ico

    def step(change, reads, placements):
        before_r, before_p = dict(sync.reads), dict(sync.placements)
        with DepsgraphHook(lambda d: sync.export(d, d.updates)) as hook:
            change()
            bpy.context.view_layer.update()
        assert len(hook.results) == 1
        got_r = {k: v - before_r.get(k, 0) for k, v in sync.reads.items() if v != before_r.get(k, 0)}
        got_p = {k: v - before_p.get(k, 0) for k, v in sync.placements.items() if v != before_p.get(k, 0)}
        assert (got_r, got_p) == (reads, placements)
        full, _ = export_scene(bpy.context.evaluated_depsgraph_get())
        np.testing.assert_array_equal(hook.results[0][0].positions, full.positions)
        np.testing.assert_array_equal(hook.results[0][0].object_id, full.object_id)

    # One collection instancer moved: its one instance re-placed, nothing read.
    step(lambda: setattr(bpy.data.objects["Instancer0"].location, "x", -2.0), {}, {"Thing": 1})
    # The node-tree instancer moved: its 8 instances re-placed (its own mesh, the points, has no
    # face), nothing read.
    step(lambda: setattr(plane.location, "z", 0.3), {}, {"Scatter": 4, "Thing": 4})
    # Thing's mesh edited: read once for its 6 instances, all of them re-placed (Scatter's tree
    # reads Thing, so Blender evaluates it again and flags its geometry: its ico sphere too).
    def edit_thing():
        thing.data.vertices[2].co.z = 0.7
        thing.data.update()
    step(edit_thing, {"Thing": 1, "Scatter": 2}, {"Thing": 6, "Scatter": 4})
    # The tree's own geometry changed: the instancer's geometry re-read, Thing's is kept.
    step(lambda: setattr(ico.inputs["Subdivisions"], "default_value", 2), {"Scatter": 2}, {"Scatter": 4})
    assert len(sync.generated["Scatter"]) == 1  # the old ico sphere's entry went with its tree's update


def test_viewport_restarts_on_any_change_of_scene_view_or_settings(scene, viewport):
    """Each change starts a new generation (a render in progress stops at its next check) and
    reads no mesh unless one changed; the same view or no change starts nothing."""
    scene.gistyle.samples = 1 << 20  # renders until stopped
    viewport.sync(bpy.context.evaluated_depsgraph_get(), first=True)
    V, P = camera_view(scene)
    viewport.set_view(W, H, V, P)
    reads = dict(viewport.sync_cache.reads)

    def synced(change):
        g = viewport.session.generation
        with DepsgraphHook(viewport.sync) as hook:
            change()
            bpy.context.view_layer.update()
        return hook.results, viewport.session.generation - g

    assert synced(lambda: setattr(scene.gistyle, "samples", (1 << 20) - 1)) == (["restart"], 1)
    assert viewport.session._settings.samples == (1 << 20) - 1
    assert synced(lambda: setattr(scene.objects["Lamp"].data, "energy", 500.0)) == (["restart"], 1)
    assert viewport.session._scene.lights[0].color[0] == pytest.approx(500.0)  # colour × energy, white
    assert synced(lambda: scene.objects["Lamp"].location.__setitem__(2, 3.5)) == (["restart"], 1)
    assert viewport.session._scene.lights[0].matrix[2, 3] == pytest.approx(3.5)
    red = bpy.data.materials["Red"].node_tree.nodes["Diffuse BSDF"].inputs["Color"]
    assert synced(lambda: setattr(red, "default_value", (0.1, 0.8, 0.1, 1.0))) == (["restart"], 1)
    assert [m.diffuse for m in viewport.session._scene.materials if m.name == "Red"][0][1] == pytest.approx(0.8)
    world = scene.world
    scene.world = bpy.data.worlds.new("Plain")  # the fixture's Scene keeps its world: a new one
    try:
        scene.world.use_nodes = False
        assert synced(lambda: setattr(scene.world, "color", (0.2, 0.3, 0.4))) == (["restart"], 1)
        assert tuple(viewport.session._scene.world) == pytest.approx((0.2, 0.3, 0.4))
    finally:
        plain, scene.world = scene.world, world
        bpy.data.worlds.remove(plain)
    assert dict(viewport.sync_cache.reads) == reads, "scene and settings changes read no mesh"
    g = viewport.session.generation
    V2 = V.copy()
    V2[0, 3] += 0.1  # the view moved
    assert viewport.set_view(W, H, V2, P) and viewport.session.generation == g + 1
    assert viewport.set_view(2 * W, 2 * H, V2, P) and viewport.session.generation == g + 2  # region resized
    assert not viewport.set_view(2 * W, 2 * H, V2, P) and viewport.session.generation == g + 2
    assert viewport.session.wait(lambda f: f is not None and f.generation == g + 2 and f.scale == 1, timeout=300)
    assert viewport.session.frame().image.shape == (2 * H, 2 * W, 4)
    assert viewport.image(2 * W, 2 * H).shape == (2 * H, 2 * W, 4)


def test_viewport_status_says_exporting_compiling_and_the_pass(scene, viewport, monkeypatch):
    """The status-bar text at each stage (view_draw shows it with update_stats)."""
    from native.integrators import warmup
    seen = {}
    export = viewport.sync_cache.export

    def export_and_look(*a, **kw):
        seen["export"] = viewport.status()
        return export(*a, **kw)

    def compile_and_look(parts):
        seen["compile"] = viewport.status()

    monkeypatch.setattr(viewport.sync_cache, "export", export_and_look)
    monkeypatch.setattr(warmup, "_warm", set())   # as in a fresh Blender: the kernels compile first
    monkeypatch.setattr(warmup, "run", compile_and_look)
    scene.gistyle.samples = 8
    scene.gistyle.passes = 4
    try:
        viewport.sync(bpy.context.evaluated_depsgraph_get(), first=True)
        assert seen["export"] == "Exporting"
        steps = []
        viewport.session.on_frame = lambda f: steps.append(viewport.status())
        viewport.set_view(W, H, *camera_view(scene))
        assert viewport.session.wait(timeout=300)
    finally:
        scene.gistyle.passes = 0  # the scene fixture keeps the Scene's settings
    assert seen["compile"] == "Compiling | 1/4 resolution"
    assert "Path tracing | pass 1/4" in steps and "Path tracing | pass 3/4" in steps
    assert viewport.status().startswith("Done | ")


def test_viewport_without_scene_camera_and_with_an_error(scene, viewport):
    scene.camera = None
    scene.gistyle.samples = 1
    assert viewport.sync(bpy.context.evaluated_depsgraph_get(), first=True) == "restart"
    assert viewport.status() == "Waiting for the view"
    V = np.eye(4)
    V[:3, 3] = (0.0, 0.0, -12.0)  # looking down at the scene from 12 m
    P = np.array([[2.0, 0, 0, 0], [0, 2.0 * W / H, 0, 0], [0, 0, -1.0002, -0.2], [0, 0, -1.0, 0]])
    viewport.set_view(W, H, V, P)
    assert viewport.session.wait(timeout=300)
    assert viewport.image(W, H).max() > 0
    cube = scene.objects["Cube"]
    cube.gistyle.remap = True
    cube.gistyle.y_min, cube.gistyle.y_max = 1.0, 0.5  # the core refuses this: a message, no traceback
    viewport.sync(bpy.context.evaluated_depsgraph_get(), first=True)
    assert viewport.session.wait(lambda f: bool(viewport.session.error), timeout=60)
    assert "y_max" in viewport.status()


def test_viewport_ftv_ramp_edit_reapplies_without_tracing(scene, viewport):
    cube = scene.objects["Cube"]
    cube.gistyle.remap = True
    _small_ftv(scene)
    viewport.sync(bpy.context.evaluated_depsgraph_get(), first=True)
    viewport.set_view(W, H, *camera_view(scene))
    assert viewport.session.wait(timeout=300)
    before = viewport.image(W, H)
    renders = viewport.session.renders
    with DepsgraphHook(viewport.sync) as hook:
        cube.gistyle.y_max = 0.05  # the update callback tags the ramp texture (no geometry)
        bpy.context.view_layer.update()
    assert hook.results and hook.results[-1] == "remaps"
    assert viewport.session.reapplied == 1 and viewport.session.renders == renders
    assert not np.array_equal(viewport.image(W, H), before)
    # A colour-ramp edit: Blender's RNA update tags the ramp texture, the viewport's sync sees it.
    before, reads = viewport.image(W, H), dict(viewport.sync_cache.reads)
    with DepsgraphHook(viewport.sync) as hook:
        cube.gistyle.ramp.color_ramp.elements[1].color = (0.0, 1.0, 0.0, 1.0)
        bpy.context.view_layer.update()
    assert hook.results == ["remaps"]
    assert viewport.session.reapplied == 2 and viewport.session.renders == renders
    assert dict(viewport.sync_cache.reads) == reads
    img = viewport.image(W, H)
    assert not np.array_equal(img, before)
    state = viewport.session.frame().result.state
    np.testing.assert_array_equal(img[::-1], native.reapply(state, viewport.session._scene.objects).image)


# ---- live ramps -----------------------------------------------------------------------------------
def _render_result(tmp_path, name):
    path = str(tmp_path / f"{name}.exr")
    scene = bpy.context.scene
    im = scene.render.image_settings
    im.file_format, im.color_depth, im.color_mode = "OPEN_EXR", "32", "RGBA"
    bpy.data.images["Render Result"].save_render(path, scene=scene)
    return read_exr(path)[0]


def _user_data(scene):
    out = {}
    for obj in scene.objects:
        g = obj.gistyle
        ramp = g.ramp.color_ramp if g.ramp is not None else None
        out[obj.name] = (g.remap, g.y_min, g.y_max, g.w_min, None if ramp is None else
                         (ramp.interpolation, [(e.position, tuple(e.color)) for e in ramp.elements]))
    return out, len(bpy.data.textures), len(bpy.data.images)


def test_live_ramps_update_the_render_result(scene, tmp_path):
    from gistyle_addon import engine, live, properties
    cube = scene.objects["Cube"]
    cube.gistyle.remap = True
    properties.set_ramp(cube, [(0.0, (0.0, 0.0, 1.0)), (1.0, (1.0, 1.0, 0.0))])
    _small_ftv(scene)
    bpy.ops.render.render(scene=scene.name)
    last = engine.LAST_RENDER[scene.name]
    first = _render_result(tmp_path, "f12")
    live.APPLIED.clear()

    def expected():
        objs = [native.Object(n, properties.remap_record(scene.objects[n])) for n in last.object_names]
        return native.reapply(last.state, objs).image

    cube.gistyle.y_max = 0.3  # Blender calls the property's update callback: no operator, no extra call
    assert len(live.APPLIED) == 1
    img = _render_result(tmp_path, "ymax")
    np.testing.assert_array_equal(img, expected())
    assert not np.array_equal(img, first)

    # Colour-ramp edits: Blender's RNA update of the colour ramp tags the ramp texture, the
    # depsgraph update (evaluated as a redraw would) reaches the handler. Nothing else is called.
    ramp = cube.gistyle.ramp.color_ramp
    edits = [lambda: setattr(ramp.elements[0], "color", (1.0, 0.0, 0.0, 1.0)),
             lambda: setattr(ramp.elements[1], "position", 0.6),
             lambda: setattr(ramp, "interpolation", "CONSTANT")]
    for k, edit in enumerate(edits):
        edit()
        data_before = _user_data(scene)
        bpy.context.view_layer.update()
        assert len(live.APPLIED) == 2 + k
        np.testing.assert_array_equal(_render_result(tmp_path, f"ramp{k}"), expected())
        assert _user_data(scene) == data_before, "re-applying changes nothing of the user's data"

    bpy.context.view_layer.update()  # nothing changed since: nothing re-applied
    cube.gistyle.y_max = 0.3         # the same value again: the picture is already right
    assert len(live.APPLIED) == 4


def test_live_ramps_debounce_a_drag_with_the_ui_timer(scene, monkeypatch, tmp_path):
    """With Blender's UI running, the edits of a drag re-texture once, when the timer fires
    DEBOUNCE s after the first edit, with the values current then (the timer is Blender's own
    bpy.app.timers registration; background mode never runs timers, the test fires it)."""
    from gistyle_addon import engine, live, properties
    cube = scene.objects["Cube"]
    cube.gistyle.remap = True
    _small_ftv(scene)
    bpy.ops.render.render(scene=scene.name)
    last = engine.LAST_RENDER[scene.name]
    live.APPLIED.clear()
    monkeypatch.setattr(live, "has_event_loop", lambda: True)
    try:
        for y in (0.5, 0.4, 0.3, 0.2):  # a drag: four updates of y_max
            cube.gistyle.y_max = y
        assert live.APPLIED == [] and bpy.app.timers.is_registered(live._timer)
        assert live._timer() is None  # what Blender runs DEBOUNCE s after the first edit
        assert len(live.APPLIED) == 1
    finally:
        if bpy.app.timers.is_registered(live._timer):
            bpy.app.timers.unregister(live._timer)
    objs = [native.Object(n, properties.remap_record(scene.objects[n])) for n in last.object_names]
    np.testing.assert_array_equal(_render_result(tmp_path, "drag"), native.reapply(last.state, objs).image)
    assert objs[last.object_names.index("Cube")].remap.y_max == pytest.approx(0.2)


def test_live_ramps_need_an_ftv_render(scene):
    from gistyle_addon import live
    cube = scene.objects["Cube"]
    cube.gistyle.remap = True
    scene.gistyle.samples = 1
    bpy.ops.render.render(scene=scene.name)  # PT: no state to re-texture
    live.APPLIED.clear()
    cube.gistyle.y_max = 0.4
    assert live.APPLIED == []


# ---- the remap checkbox ---------------------------------------------------------------------------
def test_ticking_remap_creates_the_ramp(scene):
    from gistyle_addon import properties
    cube = scene.objects["Cube"]
    assert properties.ramp_owner(cube) is None
    cube.gistyle.remap = True
    tex = properties.ramp_owner(cube)
    assert tex is not None and tex[properties.RAMP_OWNER_KEY] == "Cube"
    assert [tuple(e.color)[:3] for e in tex.color_ramp.elements] == [(0.0, 0.0, 0.0), (1.0, 1.0, 1.0)]
    cube.gistyle.remap = False
    cube.gistyle.remap = True  # ticking again keeps the ramp the user made
    assert properties.ramp_owner(cube) == tex and len(bpy.data.textures) == 1


# ---- auto range -----------------------------------------------------------------------------------
def _remap_pass_colours(state, objs, name):
    """Distinct colours of the pixels the object covers in its Remap pass (per unit weight)."""
    res = native.reapply(state, objs)
    return res.passes[f"Remap {name}"]


def _two_tone_counts(img, cube_mask, dark, light):
    """Pixels of the cube nearer the dark tone's hue vs the light tone's (w = y scales both)."""
    rgb = img[cube_mask]
    rgb = rgb / np.maximum(rgb.sum(axis=1, keepdims=True), 1e-12)  # chromaticity: w cancels
    d = np.asarray(dark[:3]) / sum(dark[:3])
    li = np.asarray(light[:3]) / sum(light[:3])
    near_dark = np.linalg.norm(rgb - d, axis=1) < np.linalg.norm(rgb - li, axis=1)
    return int(near_dark.sum()), int((~near_dark).sum())


@pytest.mark.parametrize("kept_state", [True, False])
def test_auto_range_puts_both_ramp_colours_on_the_object(scene, kept_state):
    """A dim scene: with y_max = 1 the two-tone ramp shows only its dark tone; Auto Range (from
    the kept FTV state, or from a quick pass) brings the light tone onto the object too."""
    from gistyle_addon import engine, operators, properties
    scene.objects["Lamp"].data.energy = 60.0  # the cube's luminance stays well below 0.5
    cube = scene.objects["Cube"]
    cube.gistyle.remap = True
    interp, stops = operators.preset_stops("TWO_TONE")
    properties.set_ramp(cube, stops, interpolation=interp)
    dark, light = operators.TWO_TONE_DARK, operators.TWO_TONE_LIGHT
    _small_ftv(scene)
    if kept_state:
        bpy.ops.render.render(scene=scene.name)
    else:
        engine.clear_cache()
    with bpy.context.temp_override(object=cube, active_object=cube, scene=scene):
        if kept_state:
            last = engine.LAST_RENDER[scene.name]
            y = engine.LUMINANCE[scene.name]["Cube"]
            assert y["p95"] < 0.5 * cube.gistyle.y_max, "the test scene must be dim"
            objs = [native.Object(n, properties.remap_record(scene.objects[n])) for n in last.object_names]
            img = native.reapply(last.state, objs).passes["Remap Cube"]
            mask = img.sum(axis=2) > 0
            n_dark, n_light = _two_tone_counts(img, mask, dark, light)
            assert n_dark > 0 and n_light == 0, "before: only the dark tone"
        assert bpy.ops.gistyle.auto_range(low=5.0, high=95.0) == {"FINISHED"}
    g = cube.gistyle
    assert 0.0 <= g.y_min < g.y_max < 0.5
    summ = engine.LUMINANCE[scene.name]["Cube"]
    assert summ["p5"] == pytest.approx(g.y_min, rel=1e-6) and summ["p95"] == pytest.approx(g.y_max, rel=1e-6)
    bpy.ops.render.render(scene=scene.name)  # FTV with the fitted range
    last = engine.LAST_RENDER[scene.name]
    objs = [native.Object(n, properties.remap_record(scene.objects[n])) for n in last.object_names]
    img = native.reapply(last.state, objs).passes["Remap Cube"]
    n_dark, n_light = _two_tone_counts(img, img.sum(axis=2) > 0, dark, light)
    assert n_dark > 0 and n_light > 0, f"after: both tones ({n_dark} dark, {n_light} light pixels)"


def test_auto_range_needs_a_remapping_object(scene):
    cube = scene.objects["Cube"]
    with bpy.context.temp_override(object=cube, active_object=cube, scene=scene):
        assert not bpy.ops.gistyle.auto_range.poll()


def test_remap_panel_shows_where_the_stops_fall(scene):
    from native import autorange
    from gistyle_addon import ui
    summ = autorange.summary(np.linspace(0.0, 0.4, 1001))
    lines = ui.GISTYLE_OBJECT_PT_remap.luminance_lines(summ, 0.0, 0.4, [0.0, 0.5])
    assert lines[0].startswith("Y received: 0 – 0.4")
    assert "Stop 2 (u 0.50) at Y 0.2: 50% of the object below" == lines[2]


def test_live_ramps_only_while_gi_stylise_is_the_engine(scene):
    from gistyle_addon import live
    cube = scene.objects["Cube"]
    cube.gistyle.remap = True
    _small_ftv(scene)
    bpy.ops.render.render(scene=scene.name)
    live.APPLIED.clear()
    scene.render.engine = "BLENDER_WORKBENCH"
    try:
        cube.gistyle.y_max = 0.4  # another engine renders this scene now: no re-render behind its back
        assert live.APPLIED == []
    finally:
        scene.render.engine = "GISTYLE"


def test_closing_the_viewport_stops_its_render_at_once(scene, viewport):
    """What the engine's __del__ (viewport closed, engine changed) and unregister() do."""
    import time
    from gistyle_addon import viewport as vpmod
    scene.gistyle.samples = 1 << 20
    viewport.sync(bpy.context.evaluated_depsgraph_get(), first=True)
    viewport.set_view(W, H, *camera_view(scene))
    assert viewport.session.wait(lambda f: f is not None and f.scale == 1, timeout=300)
    assert "Path tracing | pass" in viewport.status()
    thread = viewport.session._thread
    assert viewport in vpmod._OPEN
    t0 = time.perf_counter()
    vpmod.close_all()
    assert not thread.is_alive() and time.perf_counter() - t0 < 0.2
    assert viewport not in vpmod._OPEN



def _diagnosis(viewport) -> str:
    """What a viewport that produced no image was doing (for a failed wait)."""
    import sys
    import traceback
    se = viewport.session
    t = se._thread
    stack = "".join(traceback.format_stack(sys._current_frames()[t.ident])) if t is not None and t.is_alive() else ""
    return (f"viewport: {viewport.status()!r} error={viewport.error!r} scene={viewport.scene is not None} "
            f"settings={viewport.settings is not None} camera={viewport.camera is not None}; session: "
            f"gen={se._generation} done={se._done} halted={se._halted} running={se._running} "
            f"closed={se._closed} thread alive={t is not None and t.is_alive()}\n{stack}")


def test_freeing_the_engine_stops_its_viewport_render(scene, viewport):
    """Blender frees a viewport's RenderEngine when the viewport closes or the engine changes;
    the engine's __del__ ends the render at once. A real RenderEngine instance (an F12's) holds
    a rendering viewport here and is freed by Blender when its render returns."""
    from gistyle_addon.engine import GISTYLE_RenderEngine
    scene.gistyle.samples = 1 << 20
    viewport.sync(bpy.context.evaluated_depsgraph_get(), first=True)
    viewport.set_view(W, H, *camera_view(scene))
    assert viewport.session.wait(lambda f: f is not None and f.scale == 1, timeout=300), _diagnosis(viewport)
    thread = viewport.session._thread

    def hold(engine, depsgraph):
        engine._vp = viewport

    orig = GISTYLE_RenderEngine.render
    GISTYLE_RenderEngine.render = hold
    try:
        bpy.ops.render.render(scene=scene.name)
    finally:
        GISTYLE_RenderEngine.render = orig
    assert not thread.is_alive(), "the worker thread outlived its engine"
    assert not viewport.busy


# ---- view_draw on the GPU -------------------------------------------------------------------------
def _gpu_or_skip():
    """Blender's GPU module refuses to draw in background mode until Blender has started its GPU
    context, which it does for the first render that needs one: a Workbench render of a 4 × 4
    scratch scene (EGL; Mesa's llvmpipe on the test machine, ~1-3 s). Skips without a GPU."""
    import gpu
    try:
        gpu.platform.backend_type_get()
        return
    except Exception:  # noqa: BLE001 - "GPU functions for drawing are not available in background mode"
        pass
    import ctypes.util
    if ctypes.util.find_library("EGL") is None:  # Blender's headless GPU context is EGL's
        pytest.skip("no libEGL: Blender cannot start a GPU context in background mode")
    sc = bpy.data.scenes.new("gistyle-gpu-start")
    cam = bpy.data.objects.new("gistyle-gpu-start", bpy.data.cameras.new("gistyle-gpu-start"))
    try:
        sc.collection.objects.link(cam)
        sc.camera = cam
        sc.render.engine = "BLENDER_WORKBENCH"
        sc.render.resolution_x = sc.render.resolution_y = 4
        bpy.ops.render.render(scene=sc.name)
    finally:
        bpy.data.scenes.remove(sc)
        bpy.data.objects.remove(cam)
    try:
        gpu.platform.backend_type_get()
    except Exception as e:  # noqa: BLE001
        pytest.skip("Blender started no GPU context: " + str(e))


def test_view_draw_draws_the_session_image_on_the_gpu(scene, viewport):
    """The engine's own view_draw, run by a real RenderEngine instance (Blender's
    bind_display_space_shader, update_stats, tag_redraw) into an offscreen framebuffer set up as
    a 3D view's region pixel space: the pixels read back are the session's image. Only the
    region itself (a window) is missing in background mode."""
    import threading
    import gpu
    from types import SimpleNamespace
    from mathutils import Matrix
    from gistyle_addon.engine import GISTYLE_RenderEngine
    _gpu_or_skip()
    scene.gistyle.samples = 2
    dg = bpy.context.evaluated_depsgraph_get()
    viewport.sync(dg, first=True)
    V, P = camera_view(scene)
    region = SimpleNamespace(width=W, height=H)
    ctx = SimpleNamespace(region=region, region_data=SimpleNamespace(view_matrix=Matrix(V), window_matrix=Matrix(P)))
    out = {}

    def draw(engine):
        off = gpu.types.GPUOffScreen(W, H, format="RGBA32F")
        with off.bind():
            fb = gpu.state.active_framebuffer_get()
            fb.clear(color=(0.0, 0.0, 0.0, 0.0))
            with gpu.matrix.push_pop(), gpu.matrix.push_pop_projection():
                gpu.matrix.load_identity()  # region pixel space: (0, 0)-(W, H)
                gpu.matrix.load_projection_matrix(Matrix(((2 / W, 0, 0, -1), (0, 2 / H, 0, -1), (0, 0, -1, 0),
                                                          (0, 0, 0, 1))))
                GISTYLE_RenderEngine.view_draw(engine, ctx, dg)
            px = np.array(fb.read_color(0, 0, W, H, 4, 0, "FLOAT").to_list(), np.float32).reshape(H, W, 4)
        off.free()
        return px  # row 0 at the bottom, as Viewport.image

    def fake_render(engine, depsgraph):  # the F12 engine instance draws the viewport's frames
        engine._vp = viewport
        draw(engine)  # set_view starts the session on this view
        out["started"] = viewport.session.generation
        assert viewport.session.wait(timeout=300)
        out["final"] = draw(engine)
        out["image"] = viewport.image(W, H)
        out["status"] = viewport.status()
        engine._vp = None  # the viewport's owner is the test

    orig = GISTYLE_RenderEngine.render
    GISTYLE_RenderEngine.render = fake_render
    try:
        assert threading.current_thread() is threading.main_thread()
        bpy.ops.render.render(scene=scene.name)
    finally:
        GISTYLE_RenderEngine.render = orig
    assert out["started"] >= 1 and out["status"].startswith("Done")
    img = out["image"]
    assert img.max() > 0
    # What the GPU may change: the half-float texture (RGBA16F: 11 significant bits, below one
    # unit in the last place, 2^-10 relative) and the bilinear sampler's sub-texel position
    # (8 bits on Mesa's llvmpipe: a weight off by <= 2^-8 on a neighbouring texel).
    assert _drawn_matches(out["final"], img)
    assert not _drawn_matches(out["final"], img[::-1]), "the test must tell a flipped image apart"


def _drawn_matches(px, img) -> bool:
    px, img = px.astype(np.float64), img.astype(np.float64)
    pad = np.pad(img, ((1, 1), (1, 1), (0, 0)), mode="edge")
    h, w = img.shape[:2]
    contrast = np.max([np.abs(pad[1 + dy:1 + dy + h, 1 + dx:1 + dx + w] - img)
                       for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)  # (h, w, 4)
    return bool((np.abs(px - img) <= 2.0 ** -10 * np.abs(img) + 2.0 ** -8 * contrast + 2.0 ** -24).all())
