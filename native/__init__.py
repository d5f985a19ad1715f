"""GI Stylise render core: numpy + embreex, no bpy.

    from native import Scene, Settings, render
    result = render(scene, Settings(method="ACP", samples=64), progress=callback)

Plain data in (native.scene), image and named passes out (native.result.Result).
"""
from .scene import Scene, Material, Light, Camera, Object, Remap, SceneError
from .settings import Settings, SettingsError, SPECS, METHODS
from .render import render
from .result import Progress, Result

__all__ = ["Scene", "Material", "Light", "Camera", "Object", "Remap", "SceneError", "Settings",
           "SettingsError", "SPECS", "METHODS", "render", "Result", "Progress"]
