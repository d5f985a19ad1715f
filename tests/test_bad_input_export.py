"""Bad input through the exporter and the engine: damaged meshes, non-finite Blender values, ramps.

Damaged meshes run in a child process (tests/bpy_scripts/bad_meshes.py): before the exporter's
range checks, Blender's triangulation of such a mesh crashed the process. The other cases run
in this process on factory-fresh scenes (8×8 pixels, 1 sample).
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import bpy  # noqa: E402

import native  # noqa: E402
from gistyle_addon.export import export_scene  # noqa: E402
from tests.bpy_scripts.bad_meshes import camera_and_lamp  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
NAN = float("nan")
MESH_CASES = ["corner_vert_big", "corner_vert_negative", "corner_vert_off_by_one", "corner_edge_big",
              "edge_vert_big", "face_offset_past_end", "face_offset_negative", "face_offset_last_short",
              "face_offset_two_corners"]


# ==== damaged meshes (child process) ==================================================================

@pytest.fixture(scope="module")
def mesh_results(tmp_path_factory):
    env = dict(os.environ, TMPDIR=str(tmp_path_factory.mktemp("bad_meshes")))
    p = subprocess.run([sys.executable, os.path.join(HERE, "bpy_scripts", "bad_meshes.py"), "none", *MESH_CASES,
                        "engine"], capture_output=True, text=True, timeout=600, env=env)
    results = {}
    for line in p.stdout.splitlines():
        if line.startswith("RESULT "):
            r = json.loads(line[len("RESULT "):])
            results[r["case"]] = r
    return p, results


def _result(mesh_results, case):
    p, results = mesh_results
    assert p.returncode == 0, f"the child process ended with {p.returncode} (a crash is negative):\n{p.stderr[-2000:]}"
    assert "Traceback" not in p.stderr, p.stderr[-2000:]
    return results[case]


def test_undamaged_mesh_exports_whole(mesh_results):
    r = _result(mesh_results, "none")
    assert r["error"] is None and r["warnings"] == [] and r["finite"] and r["triangles"] == 960 + 12


@pytest.mark.parametrize("case", MESH_CASES)
def test_damaged_mesh_is_skipped_by_name(mesh_results, case):
    r = _result(mesh_results, case)
    assert r["error"] is None, r["error"]
    assert r["triangles"] == 12, "the good cube is exported, the damaged sphere skipped"
    assert len(r["warnings"]) == 1 and "object 'Bad'" in r["warnings"][0] and "damaged" in r["warnings"][0]
    assert r["finite"], "the rest renders"
    assert r["unchanged"], "the exporter leaves the user's (damaged) mesh as it was"


def test_engine_reports_a_damaged_mesh_and_renders_the_rest(mesh_results):
    r = _result(mesh_results, "engine")
    p, _ = mesh_results
    assert r["error"] is None and r["finite"] and r["unchanged"]
    assert any(ln.startswith("Warning: GI Stylise: object 'Bad'") and "damaged" in ln for ln in p.stdout.splitlines())


# ==== non-finite Blender values (this process) ==========================================================

def _scene():
    """A camera, a point light, a Principled cube and a floor; 8×8."""
    sc = bpy.context.scene
    camera_and_lamp(sc, "SPOT", height=1.0)
    bpy.ops.mesh.primitive_cube_add(location=(0.0, 0.0, 1.0))
    cube = bpy.context.active_object
    mat = bpy.data.materials.new("Paint")
    mat.use_nodes = True
    cube.data.materials.append(mat)
    bpy.ops.mesh.primitive_plane_add(size=10.0)
    bpy.context.active_object.name = "Floor"
    world = bpy.data.worlds.new("World")
    sc.world = world
    world.use_nodes = True
    sc.render.resolution_x = sc.render.resolution_y = 8
    sc.render.resolution_percentage = 100
    return sc


def _bsdf(sc):
    return bpy.data.materials["Paint"].node_tree.nodes["Principled BSDF"]


def _export_and_render(method="PT"):
    scene, warnings = export_scene(bpy.context.evaluated_depsgraph_get())
    r = native.render(scene, native.Settings(method=method, samples=1))
    return r, warnings


BAD_VALUES = {
    # case: (what to break, the name the error must carry)
    "light_energy": (lambda sc: setattr(bpy.data.lights["Lamp"], "energy", NAN), "light 'Lamp'"),
    "light_colour": (lambda sc: setattr(bpy.data.lights["Lamp"], "color", (NAN, 1, 1)), "light 'Lamp'"),
    "light_radius": (lambda sc: setattr(bpy.data.lights["Lamp"], "shadow_soft_size", NAN), "light 'Lamp'"),
    "light_spot_size": (lambda sc: setattr(bpy.data.lights["Lamp"], "spot_blend", NAN), "light 'Lamp'"),
    "light_location": (lambda sc: setattr(bpy.data.objects["Lamp"], "location", (NAN, 0, 0)), "light 'Lamp'"),
    "world_colour": (lambda sc: sc.world.node_tree.nodes["Background"].inputs["Color"].__setattr__(
        "default_value", (NAN, 0, 0, 1)), "world colour"),
    "world_strength": (lambda sc: sc.world.node_tree.nodes["Background"].inputs["Strength"].__setattr__(
        "default_value", NAN), "world colour"),
    "emission_strength": (lambda sc: _bsdf(sc).inputs["Emission Strength"].__setattr__("default_value", NAN),
                          "material 'Paint'"),
    "base_colour": (lambda sc: _bsdf(sc).inputs["Base Color"].__setattr__("default_value", (NAN, 0, 0, 1)),
                    "material 'Paint'"),
    "glossy_roughness": (lambda sc: _bsdf(sc).inputs["Roughness"].__setattr__("default_value", NAN),
                         "material 'Paint'"),
    "ior": (lambda sc: _bsdf(sc).inputs["IOR"].__setattr__("default_value", NAN), "material 'Paint'"),
    "camera_zero_scale": (lambda sc: setattr(sc.camera, "scale", (0, 0, 0)), "zero scale"),
    "camera_location": (lambda sc: setattr(sc.camera, "location", (NAN, 0, 0)), "camera matrix"),
    "camera_lens": (lambda sc: setattr(sc.camera.data, "lens", NAN), "focal length"),
    "camera_shift": (lambda sc: setattr(sc.camera.data, "shift_x", NAN), "shift"),
}


@pytest.mark.parametrize("case", sorted(BAD_VALUES))
def test_non_finite_blender_value_is_a_named_scene_error(bpy_factory, case):
    sc = _scene()
    breaks, name = BAD_VALUES[case]
    breaks(sc)
    with pytest.raises(native.SceneError, match=name) as info:
        _export_and_render()
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("how", ["location", "scale0"])
def test_collapsed_or_non_finite_object_is_skipped_by_name(bpy_factory, how):
    sc = _scene()
    cube = sc.objects["Cube"]
    if how == "location":
        cube.location = (NAN, 0, 0)
    else:
        cube.scale = (0, 0, 0)
    r, _ = _export_and_render()
    assert np.isfinite(r.image).all()
    assert any("'Cube'" in w and "skipped" in w for w in r.warnings), r.warnings
    assert "'Floor'" not in " ".join(r.warnings)


@pytest.mark.parametrize("method", ["PT", "FTV", "CEL"])
def test_every_object_hidden_renders_the_world(bpy_factory, method):
    sc = _scene()
    sc.world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.2, 0.3, 0.4, 1)
    bpy.data.objects.remove(sc.objects["Lamp"])     # its shape would be seen by the camera
    for obj in sc.objects:
        if obj.type == "MESH":
            obj.hide_render = obj.hide_viewport = True     # (the test depsgraph is the viewport's)
    r, _ = _export_and_render(method)
    assert np.allclose(r.rgb, (0.2, 0.3, 0.4), rtol=1e-5)


def test_non_finite_remap_values_name_the_object(gistyle_props):
    sc = _scene()
    cube = sc.objects["Cube"]
    cube.gistyle.remap = True
    cube.gistyle.y_max = NAN
    with pytest.raises(native.SceneError, match="object 'Cube'.*y_max"):
        _export_and_render("ACP")
    cube.gistyle.y_max = 1.0
    ramp = gistyle_props.ensure_ramp(cube)
    ramp.elements[0].color = (NAN, 0, 0, 1)          # a damaged file can hold this; set_ramp refuses it
    with pytest.raises(native.SceneError, match="object 'Cube'.*ramp"):
        _export_and_render("ACP")


# ==== the engine: the report bar and a clean stop ==========================================================

@pytest.mark.parametrize("case", ["light_energy", "camera_zero_scale", "glossy_roughness"])
def test_engine_reports_bad_values_as_one_line_errors(bpy_factory, case, tmp_path):
    import gistyle_addon
    gistyle_addon.register()
    sc = _scene()
    sc.render.engine = "GISTYLE"
    sc.gistyle.samples = 1
    breaks, name = BAD_VALUES[case]
    breaks(sc)
    with pytest.raises(RuntimeError) as info:
        bpy.ops.render.render(write_still=False)
    msg = str(info.value).strip()
    assert msg.startswith("Error: GI Stylise:") and name in msg and "unexpected" not in msg and "\n" not in msg


# ==== ramp edits validate first ===========================================================================

def _stops(ramp):
    return [(round(e.position, 6), tuple(round(c, 6) for c in e.color)) for e in ramp.elements], \
        (ramp.interpolation, ramp.color_mode, ramp.hue_interpolation)


@pytest.mark.parametrize("bad,kw,match", [
    ([(k / 32, (k / 32, 0, 0)) for k in range(33)], {}, "at most 32"),
    ([(0.0, (0, 0, 0)), (0.5, (NAN, 0, 0))], {}, "not finite"),
    ([(0.0, (0, 0, 0)), (NAN, (1, 1, 1))], {}, "outside"),
    ([(0.0, (0, 0, 0)), (0.5, "red")], {}, "pairs"),
    ([0.5], {}, "pairs"),
    ([(0.0, (0, 0, 0))], {"hue_interpolation": "SIDEWAYS", "color_mode": "HSV"}, "hue_interpolation"),
    ([(0.0, (0, 0, 0))], {"color_mode": "CMYK"}, "color_mode"),
    ([(0.0, (0, 0, 0))], {"interpolation": "SMOOTH"}, "interpolation"),
])
def test_a_refused_ramp_edit_changes_nothing(gistyle_props, bad, kw, match):
    sc = _scene()
    cube = sc.objects["Cube"]
    gistyle_props.set_ramp(cube, [(0.0, (0.1, 0.2, 0.3)), (0.4, (0.5, 0.6, 0.7)), (1.0, (1, 1, 1))],
                           interpolation="EASE")
    before = _stops(cube.gistyle.ramp.color_ramp)
    textures = len(bpy.data.textures)
    with pytest.raises(ValueError, match=match):
        gistyle_props.set_ramp(cube, bad, **kw)
    assert _stops(cube.gistyle.ramp.color_ramp) == before and len(bpy.data.textures) == textures


def test_a_refused_first_ramp_creates_nothing(gistyle_props):
    cube = _scene().objects["Cube"]
    with pytest.raises(ValueError):
        gistyle_props.set_ramp(cube, [(k / 40, (1, 1, 1)) for k in range(40)])
    assert cube.gistyle.ramp is None


def test_thirty_two_stops_fit(gistyle_props):
    cube = _scene().objects["Cube"]
    ramp = gistyle_props.set_ramp(cube, [(k / 31, (k / 31, 0, 0)) for k in range(32)])
    assert len(ramp.elements) == 32
