"""The library entry point: `render(scene, settings, progress) -> Result`.

Plain data in, plain data out. The CLI, the Blender add-on and the benchmarks are thin clients.
"""
from __future__ import annotations

import copy
import dataclasses

from .result import PREVIEW_SECONDS, Progress, Reporter, Result  # noqa: F401  (the public names)
from .scene import Scene
from .settings import Settings


def render(scene: Scene, settings: Settings | None = None, progress=None) -> Result:
    """Render `scene` with `settings`.

    progress: optional callable(Progress) -> bool; returning True asks the render to stop, and
    the render then returns what it has (Result.stopped = True) within one pass.
    Raises SceneError / SettingsError with a user-readable message for input that cannot render
    (native/validation.py lists the checks); nothing else for bad input.
    """
    from .integrators import get_integrator
    from .scene import SceneError
    from .settings import SettingsError

    if not isinstance(scene, Scene):
        raise SceneError(f"render() needs a native.Scene, got {type(scene).__name__}")
    if settings is not None and not isinstance(settings, Settings):
        raise SettingsError(f"render() needs native.Settings, got {type(settings).__name__}")
    settings = (settings or Settings()).validated()
    # Validate a copy: repairs (skipped triangles, a one-stop ramp) never touch the caller's scene.
    scene = dataclasses.replace(scene, objects=copy.deepcopy(scene.objects))
    warnings = scene.validate()
    reporter = Reporter(progress)
    integrator = get_integrator(settings.method)
    result = integrator(scene, settings, reporter)
    result.warnings = warnings + result.warnings
    return result


def reapply(state, objects) -> Result:
    """The kept render `state` (Result.state of a method whose native.methods entry can_reapply)
    with new remap records `objects` (one native.Object per object of the rendered scene, in its
    order): the image and passes a render with those records gives, without tracing.

    Raises SceneError for a state no method kept or records that do not match it.
    """
    from .integrators.ftv import reapply as reapply_ftv
    from .scene import SceneError

    if state is None:
        raise SceneError("this render kept no state to re-apply ramps to (only FTV does)")
    return reapply_ftv(state, objects)
