"""Damaged meshes through the exporter and the engine, in their own process (a regression would
crash the process, not the test run). Prints one JSON line per case:

    {"case", "triangles", "warnings", "unchanged", "finite", "error"}

Each case builds a camera, a point light, a UV sphere "Bad" (whose mesh gets one damaged index)
and a cube "Good", writes the damage with foreach_set, then exports the depsgraph, renders the
export with native.render (8×8, 1 sample) and checks the damaged values are still in the mesh
(the exporter changes nothing of the user's data). The case "engine" renders through the
GISTYLE engine (bpy.ops.render.render) instead, so its report lines appear on stdout.

Usage: python bad_meshes.py CASE [CASE ...]
"""
import json
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, REPO)

import bpy  # noqa: E402
import numpy as np  # noqa: E402

BIG = 10 ** 9


def _ints(mesh, name):
    a = mesh.attributes[name]
    out = np.zeros(len(a.data) * (2 if a.data_type == "INT32_2D" else 1), np.int32)
    a.data.foreach_get("value", out)
    return out


def _set(mesh, name, index, value):
    v = _ints(mesh, name)
    v[index] = value
    mesh.attributes[name].data.foreach_set("value", v)


def _starts(mesh):
    s = np.zeros(len(mesh.polygons), np.int32)
    mesh.polygons.foreach_get("loop_start", s)
    return s


def _set_start(mesh, index, value):
    s = _starts(mesh)
    s[index] = value
    mesh.polygons.foreach_set("loop_start", s)


def damage(mesh, case):
    L = len(mesh.loops)
    if case == "corner_vert_big":
        _set(mesh, ".corner_vert", 5, BIG)
    elif case == "corner_vert_negative":
        _set(mesh, ".corner_vert", 5, -BIG)
    elif case == "corner_vert_off_by_one":
        _set(mesh, ".corner_vert", 7, len(mesh.vertices))
    elif case == "corner_edge_big":
        _set(mesh, ".corner_edge", 5, BIG)
    elif case == "edge_vert_big":
        _set(mesh, ".edge_verts", 7, BIG)
    elif case == "face_offset_past_end":
        _set_start(mesh, 3, L + 100)
    elif case == "face_offset_negative":
        _set_start(mesh, 10, -7)
    elif case == "face_offset_last_short":
        _set_start(mesh, len(mesh.polygons) - 1, L - 1)
    elif case == "face_offset_two_corners":
        s = _starts(mesh)
        _set_start(mesh, 4, s[5] - 2)
    elif case == "engine":
        _set(mesh, ".corner_vert", 5, BIG)
    elif case != "none":
        raise SystemExit(f"unknown case {case}")


def topology(mesh) -> dict:
    """The index arrays a case damages, as lists (to check the exporter left them alone)."""
    return {"corner_vert": _ints(mesh, ".corner_vert").tolist(), "corner_edge": _ints(mesh, ".corner_edge").tolist(),
            "edge_verts": _ints(mesh, ".edge_verts").tolist(), "starts": _starts(mesh).tolist()}


def camera_and_lamp(sc, lamp_type="POINT", height=0.0):
    """A camera at (0, -8, height) looking along +Y (the scene camera) and a 500 W lamp "Lamp"."""
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location, cam.rotation_euler = (0.0, -8.0, height), (1.5708, 0.0, 0.0)
    sc.collection.objects.link(cam)
    sc.camera = cam
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", lamp_type))
    lamp.data.energy = 500.0
    lamp.location = (0.0, -3.0, 3.0 + height)
    sc.collection.objects.link(lamp)


def build():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    camera_and_lamp(sc)
    bpy.ops.mesh.primitive_uv_sphere_add(location=(-1.5, 0.0, 0.0))
    bad = bpy.context.active_object
    bad.name = "Bad"
    bpy.ops.mesh.primitive_cube_add(location=(1.5, 0.0, 0.0))
    bpy.context.active_object.name = "Good"
    sc.render.resolution_x = sc.render.resolution_y = 8
    sc.render.resolution_percentage = 100
    return sc, bad


def run(case):
    import native
    from gistyle_addon.export import export_scene
    sc, bad = build()
    damage(bad.data, case)
    before = topology(bad.data)
    out = {"case": case, "error": None, "triangles": None, "warnings": [], "finite": None}
    if case == "engine":
        import gistyle_addon
        gistyle_addon.register()
        try:
            sc.render.engine = "GISTYLE"
            sc.gistyle.samples = 1
            sc.render.filepath = os.path.join(os.environ.get("TMPDIR", "/tmp"), f"bad_meshes_{os.getpid()}.png")
            bpy.ops.render.render(write_still=True)
            out["finite"] = os.path.isfile(sc.render.filepath)
            os.remove(sc.render.filepath)
        except RuntimeError as e:
            out["error"] = str(e).strip()
        finally:
            gistyle_addon.unregister()
    else:
        try:
            scene, warnings = export_scene(bpy.context.evaluated_depsgraph_get())
            out["triangles"], out["warnings"] = scene.triangle_count, warnings
            r = native.render(scene, native.Settings(samples=1))
            out["finite"] = bool(np.isfinite(r.image).all())
        except Exception as e:  # reported to the test, which fails on it
            out["error"] = f"{type(e).__name__}: {e}"
    out["unchanged"] = topology(bad.data) == before
    print("RESULT " + json.dumps(out), flush=True)


if __name__ == "__main__":
    for c in sys.argv[1:]:
        run(c)
    sys.stdout.flush()
    os._exit(0)  # nothing of ours stays registered; skip bpy's exit handlers
