"""Tests of native/camera.py against Blender itself (bpy) and against its stated conventions.

bpy tests start from factory settings with an empty scene and register nothing, so nothing can
stay registered at exit. Random camera parameters come from numpy seed 20 / 21.
"""
import itertools

import numpy as np
import pytest

from native.camera import frame, generate_rays
from native.scene import Camera


# ---- pure-numpy conventions ------------------------------------------------------------------

def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def test_centre_ray_and_orientation():
    cam = Camera(lens=50, sensor_width=36, clip_start=0.25)
    o, d = generate_rays(cam, 64, 48, 1.0, np.array([32.0, 32.0, 0.0, 63.99]),
                         np.array([24.0, 0.0, 24.0, 24.0]))
    assert o.dtype == np.float32 and d.dtype == np.float32 and o.shape == (4, 3)
    assert np.allclose(d[0], [0, 0, -1], atol=1e-7)          # image centre looks down -Z
    assert d[1, 1] > 0                                         # py = 0 is the top row (+Y)
    assert d[2, 0] < 0 and d[3, 0] > 0                         # px grows to the right (+X)
    assert np.allclose(np.linalg.norm(d, axis=1), 1, atol=1e-6)
    assert np.allclose(o[:, 2], -0.25, atol=1e-7)             # origins on the near plane
    # half the horizontal field of view: tan = (sensor/2)/lens at the left edge px = 0
    o, d = generate_rays(cam, 64, 48, 1.0, np.array([0.0]), np.array([24.0]))
    assert np.isclose(-d[0, 0] / -d[0, 2], 18 / 50, rtol=1e-6)


def test_orthographic_rays_are_parallel_on_the_near_plane():
    cam = Camera(type="ORTHO", ortho_scale=4.0, clip_start=0.5, shift_x=0.25)
    px = np.array([0.0, 100.0, 200.0]); py = np.array([0.0, 50.0, 100.0])
    o, d = generate_rays(cam, 200, 100, 1.0, px, py)
    assert np.allclose(d, [0, 0, -1])
    assert np.allclose(o[:, 2], -0.5)
    # fitted width 4 m, shifted by 0.25·4 = 1 m; height 2 m
    assert np.allclose(o[:, 0], [-2 + 1, 0 + 1, 2 + 1]) and np.allclose(o[:, 1], [1, 0, -1])


def test_world_transform_and_scale_removed():
    rot = rotation([1, 2, 3], 0.7)
    m = np.eye(4); m[:3, :3] = rot; m[:3, 3] = [1, -2, 5]
    ms = m.copy(); ms[:3, :3] = rot * np.array([2.0, 0.5, 3.0])   # scaled columns
    px, py = np.random.default_rng(0).random((2, 50)) * [[80], [60]]
    o0, d0 = generate_rays(Camera(), 80, 60, 1.0, px, py)
    for mat in (m, ms):
        o, d = generate_rays(Camera(matrix=mat), 80, 60, 1.0, px, py)
        assert np.allclose(d, d0 @ rot.T, atol=1e-6)
        assert np.allclose(o, o0 @ rot.T + [1, -2, 5], atol=1e-6)


def test_bad_input_is_reported():
    with pytest.raises(ValueError):
        frame(Camera(sensor_fit="DIAGONAL"), 10, 10)
    with pytest.raises(ValueError):
        frame(Camera(type="PANO"), 10, 10)
    with pytest.raises(ValueError):
        frame(Camera(), 0, 10)


# ---- against bpy -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def bpy_scene():
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    data = bpy.data.cameras.new("TestCamera")
    obj = bpy.data.objects.new("TestCamera", data)
    scene.collection.objects.link(obj)
    scene.camera = obj
    yield bpy, scene, obj
    bpy.ops.wm.read_factory_settings(use_empty=True)


def camera_from_bpy(obj) -> Camera:
    d = obj.data
    return Camera(matrix=np.array(obj.matrix_world, np.float64), type=d.type, lens=d.lens,
                  sensor_width=d.sensor_width, sensor_height=d.sensor_height,
                  sensor_fit=d.sensor_fit, shift_x=d.shift_x, shift_y=d.shift_y,
                  ortho_scale=d.ortho_scale, clip_start=d.clip_start, clip_end=d.clip_end)


def configure(bpy_scene, rng, cam_type, fit, res, pixel_aspect_xy):
    """Set random lens/sensor/shift/pose on the bpy camera; returns (Camera, w, h, pixel_aspect)."""
    bpy, scene, obj = bpy_scene
    d = obj.data
    d.type = cam_type
    d.sensor_fit = fit
    d.lens = float(rng.uniform(12, 200))
    d.sensor_width = float(rng.uniform(10, 50))
    d.sensor_height = float(rng.uniform(10, 50))
    d.shift_x, d.shift_y = (float(v) for v in rng.uniform(-0.6, 0.6, 2))
    d.ortho_scale = float(rng.uniform(0.5, 20))
    d.clip_start = float(rng.uniform(0.01, 1.0))
    scene.render.resolution_x, scene.render.resolution_y = res
    scene.render.resolution_percentage = 100
    scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = pixel_aspect_xy
    obj.location = tuple(rng.uniform(-5, 5, 3))
    obj.rotation_euler = tuple(rng.uniform(-np.pi, np.pi, 3))
    obj.scale = (1.0, 1.0, 1.0)
    bpy.context.view_layer.update()
    r = scene.render
    assert (r.pixel_aspect_x, r.pixel_aspect_y) == pytest.approx(pixel_aspect_xy)
    return camera_from_bpy(obj), r.resolution_x, r.resolution_y, r.pixel_aspect_x / r.pixel_aspect_y


CASES = list(itertools.product(
    ("PERSP", "ORTHO"), ("AUTO", "HORIZONTAL", "VERTICAL"),
    ((1920, 1080), (600, 900), (512, 512), (37, 211), (640, 480)),
    ((1.0, 1.0), (2.0, 1.0), (1.0, 1.7), (1.5, 3.0))))   # Blender clamps each to >= 1


def test_frame_matches_view_frame(bpy_scene):
    rng = np.random.default_rng(20)
    for cam_type, fit, res, pa in CASES:
        cam, w, h, aspect = configure(bpy_scene, rng, cam_type, fit, res, pa)
        ref = np.array([tuple(v) for v in bpy_scene[2].data.view_frame(scene=bpy_scene[1])])
        ours = frame(cam, w, h, aspect)
        assert np.allclose(ours, ref, rtol=1e-5, atol=1e-6), (cam_type, fit, res, pa, ours, ref)


def test_rays_hit_what_blender_projects(bpy_scene):
    """A world point that bpy projects to normalised view position (x, y) (world_to_camera_view,
    y = 0 at the bottom) lies on our ray through px = x·W, py = (1 - y)·H."""
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    rng = np.random.default_rng(21)
    for cam_type, fit, res, pa in CASES:
        cam, w, h, aspect = configure(bpy_scene, rng, cam_type, fit, res, pa)
        bpy, scene, obj = bpy_scene
        m = np.array(obj.matrix_world)
        # points in front of the camera, spread beyond the frame edges too
        local = np.column_stack([rng.uniform(-3, 3, 20), rng.uniform(-3, 3, 20), -rng.uniform(1, 30, 20)])
        world = local @ m[:3, :3].T + m[:3, 3]
        proj = np.array([tuple(world_to_camera_view(scene, obj, Vector(p))) for p in world])
        px, py = proj[:, 0] * w, (1 - proj[:, 1]) * h
        o, d = generate_rays(cam, w, h, aspect, px, py)
        o, d = o.astype(np.float64), d.astype(np.float64)
        rel = world - o
        t = (rel * d).sum(1)
        miss = np.linalg.norm(rel - t[:, None] * d, axis=1)
        assert (t > 0).all()
        # float32 rays: allow ~1e-5 relative to the distance along the ray
        assert (miss < 2e-5 * np.maximum(t, 1) + 1e-5).all(), (cam_type, fit, res, pa, miss.max())
        # the near plane: perspective origins at depth clip_start along the view axis
        view_axis = -m[:3, 2] / np.linalg.norm(m[:3, 2])
        depth = ((o - m[:3, 3]) * view_axis).sum(1)
        assert np.allclose(depth, cam.clip_start, atol=1e-5)
