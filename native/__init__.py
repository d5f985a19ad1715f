"""GI Stylise render core: numpy + embreex, no bpy.

    from native import Scene, Settings, render
    result = render(scene, Settings(method="ACP", samples=64), progress=callback)
    again = reapply(result.state, objects_with_new_ramps)   # FTV: new ramps, no tracing

native.methods describes the methods (settings, passes, re-apply) for clients.

Plain data in (native.scene), image and named passes out (native.result.Result).
"""
from .scene import Scene, Material, Light, Camera, Object, Remap, SceneError
from .settings import Settings, SettingsError, SPECS
from . import methods
from .render import reapply, render
from .result import Progress, Result

__all__ = ["Scene", "Material", "Light", "Camera", "Object", "Remap", "SceneError", "Settings",
           "SettingsError", "SPECS", "methods", "render", "reapply", "Result", "Progress"]
