"""An animation re-exports only what changed between frames (gistyle_addon/animation.py).

A floor that never changes, a cube whose location is keyframed (it moves), a subdivided cube
whose shape key is keyframed (its mesh deforms every frame) and a camera that moves: over frames 1..4 the floor is
read and placed once, the moving cube read once and placed on every frame, the waving cube read
on every frame; and every frame's exported scene equals a whole export of that frame.
"""
from __future__ import annotations

import numpy as np
import pytest

import bpy  # noqa: E402

from gistyle_addon import animation  # noqa: E402
from gistyle_addon.export import export_scene  # noqa: E402
from test_addon_engine import addon, build_tiny_scene, clear_scene, cube, f12  # noqa: E402,F401

FRAMES = (1, 2, 3, 4)


@pytest.fixture
def animated(addon):
    scene = build_tiny_scene(width=16, height=12, samples=1)
    mover = bpy.data.objects["Cube"]
    for f, x in ((1, -1.0), (4, 1.0)):
        mover.location = (x, 0.0, 0.0)
        mover.keyframe_insert("location", frame=f)
    wave = cube(scene, "Waving", center=(0.0, 2.0, 1.0), half=0.5)
    wave.shape_key_add(name="Basis")
    up = wave.shape_key_add(name="Up")
    for p in up.data:
        if p.co.z > 1.0:
            p.co.z += 0.8
    for f, v in ((1, 0.0), (4, 1.0)):            # the top rises a little every frame
        up.value = v
        up.keyframe_insert("value", frame=f)
    sub = wave.modifiers.new("Subdivide", "SUBSURF")
    sub.levels = sub.render_levels = 1
    cam = scene.camera
    for f, z in ((1, 3.0), (4, 3.5)):
        cam.location.z = z
        cam.keyframe_insert("location", frame=f)
    scene.render.use_persistent_data = True
    animation.forget()
    try:
        yield scene
    finally:
        animation.forget()
        scene.render.use_persistent_data = False
        clear_scene(scene)


def _same_scene(a, b):
    for k in ("positions", "normals", "material_id", "object_id"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    assert [o.name for o in a.objects] == [o.name for o in b.objects]
    np.testing.assert_array_equal(a.camera.matrix, b.camera.matrix)


def test_only_what_changed_is_read_again(animated):
    scene = animated
    cams = []
    for f in FRAMES:
        scene.frame_set(f)
        dg = bpy.context.evaluated_depsgraph_get()
        got, _ = animation.export(dg)
        whole, _ = export_scene(dg)
        _same_scene(got, whole)
        cams.append(got.camera.matrix[2, 3])
    assert cams[0] < cams[-1]                     # the camera moved, and each export has its matrix
    sync = animation.SYNCS[scene.name].sync
    assert sync.reads == {"Floor": 1, "Cube": 1, "Waving": len(FRAMES)}
    assert sync.placements == {"Floor": 1, "Cube": len(FRAMES), "Waving": len(FRAMES)}


def test_renders_of_frames_use_the_cache_and_equal_whole_exports(animated, tmp_path):
    scene = animated
    images = []
    for f in (1, 2):
        scene.frame_set(f)
        img, err = f12(scene, str(tmp_path / f"f{f}.exr"))
        assert err is None, err
        images.append(img)
    sync = animation.SYNCS[scene.name].sync
    assert sync.reads["Floor"] == 1 and sync.reads["Cube"] == 1 and sync.reads["Waving"] == 2
    # The same frame without Persistent Data (a whole export) renders the same image.
    scene.render.use_persistent_data = False
    img, err = f12(scene, str(tmp_path / "whole.exr"))
    assert err is None, err
    np.testing.assert_array_equal(img, images[-1])
    assert scene.name not in animation.SYNCS
