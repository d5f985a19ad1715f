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
