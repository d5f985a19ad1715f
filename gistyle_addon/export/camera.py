"""The scene camera -> native.scene.Camera, and the render resolution."""
from __future__ import annotations

from native import scene as native_scene

from .light import _normalized


def render_resolution(render) -> tuple:
    """(width, height) in pixels: resolution × percentage / 100, as Blender rounds it (down)."""
    pct = render.resolution_percentage
    return max(int(render.resolution_x * pct / 100), 1), max(int(render.resolution_y * pct / 100), 1)


def convert_camera(cam_obj, warnings: list, error_type=ValueError) -> "native_scene.Camera":
    """An evaluated camera object as a native Camera (matrix with the scale removed, as Cycles).

    A panoramic camera cannot be rendered: raises `error_type` with a user-readable message.
    """
    cam = cam_obj.data
    if cam.type not in ("PERSP", "ORTHO"):
        raise error_type(f"camera '{cam_obj.name}': {cam.type.lower()} cameras are not supported; "
                         "use a perspective or orthographic camera")
    if getattr(cam.dof, "use_dof", False):
        warnings.append(f"camera '{cam_obj.name}': depth of field is not supported and ignored")
    return native_scene.Camera(
        matrix=_normalized(cam_obj.matrix_world), type=cam.type, lens=float(cam.lens),
        sensor_width=float(cam.sensor_width), sensor_height=float(cam.sensor_height),
        sensor_fit=cam.sensor_fit, shift_x=float(cam.shift_x), shift_y=float(cam.shift_y),
        ortho_scale=float(cam.ortho_scale), clip_start=float(cam.clip_start), clip_end=float(cam.clip_end))


def view_camera(view_matrix, window_matrix, clip_end_fallback: float = 1000.0) -> "native_scene.Camera":
    """The camera of a 3D viewport (RegionView3D.view_matrix, .window_matrix) as a native Camera.

    view_matrix: (4, 4) world -> view; window_matrix P: (4, 4) the OpenGL projection of the
    region (any region: free view, camera view with its zoom and offset, orthographic).
    The camera fits its frame horizontally (sensor_fit HORIZONTAL, sensor 36 mm), so the frame
    spans x ∈ [-1/2, 1/2] + shift_x in units of its width:
      perspective  P00 = 2 lens / sensor, shift_x = P02 / 2, shift_y = P12 P00 / (2 P11),
                   clip_start = P23 / (P22 - 1), clip_end = P23 / (P22 + 1);
      orthographic ortho_scale = 2 / P00, shift_x = -P03 / 2, shift_y = -P13 P00 / (2 P11),
                   clip_start = (P23 + 1) / P22, clip_end = (P23 - 1) / P22.
    The image's aspect comes from the render size (width / height = P11 / P00 for a viewport).
    """
    import numpy as np
    P = np.asarray(window_matrix, np.float64)
    V = np.asarray(view_matrix, np.float64)
    matrix = _normalized(np.linalg.inv(V))
    sensor = 36.0
    if abs(P[3, 3]) < 1e-12:  # perspective
        lens = P[0, 0] * sensor / 2.0
        shift_x, shift_y = P[0, 2] / 2.0, P[1, 2] * P[0, 0] / (2.0 * P[1, 1])
        clip_start = P[2, 3] / (P[2, 2] - 1.0)
        clip_end = P[2, 3] / (P[2, 2] + 1.0) if abs(P[2, 2] + 1.0) > 1e-12 else clip_end_fallback
        return native_scene.Camera(matrix=matrix, type="PERSP", lens=float(lens), sensor_width=sensor,
                                   sensor_height=sensor, sensor_fit="HORIZONTAL", shift_x=float(shift_x),
                                   shift_y=float(shift_y), clip_start=float(clip_start), clip_end=float(clip_end))
    ortho_scale = 2.0 / P[0, 0]
    shift_x, shift_y = -P[0, 3] / 2.0, -P[1, 3] * P[0, 0] / (2.0 * P[1, 1])
    clip_start = (P[2, 3] + 1.0) / P[2, 2]
    clip_end = (P[2, 3] - 1.0) / P[2, 2]
    return native_scene.Camera(matrix=matrix, type="ORTHO", ortho_scale=float(ortho_scale), sensor_width=sensor,
                               sensor_height=sensor, sensor_fit="HORIZONTAL", shift_x=float(shift_x),
                               shift_y=float(shift_y), clip_start=float(clip_start), clip_end=float(clip_end))
