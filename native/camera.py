"""Camera rays with Blender's framing: perspective and orthographic, sensor fit, shift, aspect.

    frame(camera, width, height, pixel_aspect=1.0) -> (4, 3) float64
    generate_rays(camera, width, height, pixel_aspect, px, py) -> origins (N, 3) float32,
                                                                  dirs (N, 3) float32 (unit)

`frame` returns exactly what bpy's `camera.data.view_frame(scene=scene)` returns (Blender's
BKE_camera_view_frame with display size 1 and unit object scale), in camera space (the camera
looks down -Z, +Y up), corners in bpy's order:

    0: top-right, 1: bottom-right, 2: bottom-left, 3: top-left.

    Perspective: the frame lies on the plane z = -lens / sensor, where `sensor` is sensor_height
                 for sensor_fit VERTICAL and sensor_width otherwise (AUTO too), and the fitted
                 image dimension spans [-0.5, 0.5] (+ shift): a frame at unit "sensor distance".
                 Only its directions matter for rays.
    Orthographic: the frame lies on z = -1, in metres; the fitted dimension spans ortho_scale.

Sensor fit (Blender's BKE_camera_sensor_fit; Cycles' blender_camera_viewplane agrees): with
aspx = width·pixel_aspect and aspy = height, AUTO fits horizontally when aspx >= aspy and
vertically otherwise (but keeps sensor_width as the sensor size); HORIZONTAL and VERTICAL fit
that dimension. The other dimension is scaled by the aspect ratio. shift_x and shift_y are in
units of the fitted dimension's full size, for both axes.

Pixel coordinates: px ∈ [0, width) left to right, py ∈ [0, height) with py = 0 at the TOP of
the image; pixel (i, j) (column i, row j from the top) has its centre at (i + 0.5, j + 0.5).
The pixel is mapped linearly onto the frame: u = px / width, v = py / height,
P = top_left + u·(top_right - top_left) + v·(bottom_left - top_left).

Rays start on the near clip plane, as in Cycles: perspective origin = cam + d·clip_start/(-d_z)
(d in camera space, so every origin lies on the plane z = -clip_start); orthographic origin =
(P_x, P_y, -clip_start) with d = -Z. The camera matrix's scale is removed (Cycles ignores object
scale on cameras), so a scaled camera frames the same image.
"""
from __future__ import annotations

import numpy as np

from .scene import Camera, SceneError

SENSOR_FITS = ("AUTO", "HORIZONTAL", "VERTICAL")
CAMERA_TYPES = ("PERSP", "ORTHO")


def _fit(camera: Camera, width: int, height: int, pixel_aspect: float):
    """The fitted axis and the aspect factors (asp_x, asp_y) of Blender's view frame."""
    if camera.sensor_fit not in SENSOR_FITS:
        raise SceneError(f"unknown sensor fit '{camera.sensor_fit}' (expected one of {SENSOR_FITS})")
    if width < 1 or height < 1 or not pixel_aspect > 0:
        raise SceneError(f"invalid resolution {width}×{height} or pixel aspect {pixel_aspect}")
    aspx = float(width) * float(pixel_aspect)
    aspy = float(height)
    fit = camera.sensor_fit
    if fit == "AUTO":
        fit = "HORIZONTAL" if aspx >= aspy else "VERTICAL"
    if fit == "HORIZONTAL":
        return fit, 1.0, aspy / aspx
    return fit, aspx / aspy, 1.0


def frame(camera: Camera, width: int, height: int, pixel_aspect: float = 1.0) -> np.ndarray:
    """(4, 3) float64 frame corners in camera space, as bpy's camera.data.view_frame(scene=...).

    Order: top-right, bottom-right, bottom-left, top-left (see the module docstring).
    """
    _, asp_x, asp_y = _fit(camera, width, height, pixel_aspect)
    if camera.type == "ORTHO":
        fac_x = 0.5 * camera.ortho_scale * asp_x
        fac_y = 0.5 * camera.ortho_scale * asp_y
        shift_x = camera.shift_x * camera.ortho_scale
        shift_y = camera.shift_y * camera.ortho_scale
        depth = -1.0
    elif camera.type == "PERSP":
        # BKE_camera_view_frame_ex with drawsize 1: half size 0.5, depth = 0.5·lens / (-half_sensor).
        # The sensor is sensor_height only for an explicit VERTICAL fit (AUTO keeps sensor_width).
        sensor = camera.sensor_height if camera.sensor_fit == "VERTICAL" else camera.sensor_width
        if not (camera.lens > 0 and sensor > 0):
            raise SceneError(f"invalid lens {camera.lens} mm or sensor {sensor} mm")
        half = 0.5
        depth = half * camera.lens / (-0.5 * sensor)
        fac_x, fac_y = half * asp_x, half * asp_y
        shift_x = camera.shift_x * half * 2.0
        shift_y = camera.shift_y * half * 2.0
    else:
        raise SceneError(f"unknown camera type '{camera.type}' (expected one of {CAMERA_TYPES})")
    return np.array([
        [shift_x + fac_x, shift_y + fac_y, depth],
        [shift_x + fac_x, shift_y - fac_y, depth],
        [shift_x - fac_x, shift_y - fac_y, depth],
        [shift_x - fac_x, shift_y + fac_y, depth],
    ], np.float64)


def camera_to_world(camera: Camera) -> tuple:
    """(3, 3) float64 rotation (columns normalised: scale removed) and (3,) float64 position."""
    m = np.asarray(camera.matrix, np.float64)
    r = m[:3, :3]
    norms = np.linalg.norm(r, axis=0)
    if not (np.isfinite(m).all() and (norms > 1e-12).all()):
        raise SceneError("the camera matrix is degenerate or not finite")
    return r / norms, m[:3, 3].copy()


def generate_rays(camera: Camera, width: int, height: int, pixel_aspect: float,
                  px, py) -> tuple:
    """Primary rays through image positions (px, py) (see the module docstring for conventions).

    px, py: (N,) float64 pixel coordinates, py = 0 at the top.
    Returns origins (N, 3) float32 and unit directions (N, 3) float32, world space.
    """
    px = np.asarray(px, np.float64)
    py = np.asarray(py, np.float64)
    f = frame(camera, width, height, pixel_aspect)
    top_left, right, down = f[3], f[0] - f[3], f[2] - f[3]
    u = (px / width)[:, None]                          # (N, 1) in [0, 1) across
    v = (py / height)[:, None]                         # (N, 1) in [0, 1) down
    p = top_left + u * right + v * down                # (N, 3) float64, on the frame plane
    rot, pos = camera_to_world(camera)
    if camera.type == "PERSP":
        d = p / np.linalg.norm(p, axis=1, keepdims=True)            # (N, 3) camera space
        o = d * (camera.clip_start / -d[:, 2:3])                    # on the plane z = -clip_start
    else:
        o = p.copy()
        o[:, 2] = -camera.clip_start
        d = np.broadcast_to(np.array([0.0, 0.0, -1.0]), p.shape)
    origins = o @ rot.T + pos                          # (N, 3) float64 world
    dirs = d @ rot.T
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    return origins.astype(np.float32), dirs.astype(np.float32)
