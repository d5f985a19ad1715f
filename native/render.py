"""The library entry point: `render(scene, settings, progress) -> Result`.

Plain data in, plain data out. The CLI, the Blender add-on and the benchmarks are thin clients.
"""
from __future__ import annotations

import copy
import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np

from .scene import Scene
from .settings import Settings


@dataclass
class Progress:
    """What a progress callback is told after each step of a render.

    fraction: 0..1 of the whole render; phase: e.g. "Export", "Path tracing", "Photon pass";
    step/steps: pass k of n within the phase; elapsed: seconds since render() started;
    result: the image so far (a Result) after a pass that refined it, else None.
    """
    fraction: float
    phase: str
    step: int = 0
    steps: int = 0
    elapsed: float = 0.0
    result: "Result | None" = None

    def message(self) -> str:
        s = f"{self.phase}"
        if self.steps:
            s += f" {self.step}/{self.steps}"
        return s + f" | {self.elapsed:.1f} s"


@dataclass
class Result:
    """A rendered image and its passes.

    image:   (H, W, 4) float32 linear Rec.709 RGBA, row 0 at the top of the image.
    passes:  name -> (H, W, 3) float32 (e.g. FTV's "NonTarget", "Remap <object>").
    samples: samples per pixel actually taken (fewer than asked when stopped).
    stopped: True if the progress callback asked to stop.
    nan_count: non-finite sample values that were discarded (never reach the image).
    timings: phase name -> seconds.
    warnings: messages for the user (degenerate triangles skipped, ...).
    state:   method-specific data kept after the render (FTV keeps its remapping vertices so
             ramps can be re-applied without tracing; see native.integrators.ftv.reapply).
    """
    image: np.ndarray
    passes: dict = field(default_factory=dict)
    samples: int = 0
    stopped: bool = False
    nan_count: int = 0
    timings: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    state: object = None

    @property
    def rgb(self) -> np.ndarray:
        return self.image[..., :3]


PREVIEW_SECONDS = 2.0


class StopRender(Exception):
    """Raised inside an integrator when the progress callback asks to stop."""


class Reporter:
    """Wraps the user's progress callback: timing, phases, and the stop request.

    A callback object may set two attributes of the same names (the viewport's session does):
    preview_seconds: least time between two preview images of a method whose previews cost
    (FTV's photon passes; default PREVIEW_SECONDS);
    interactive: finer units of work between two stop checks, for a stop within ~0.1 s rather
    than within a second (per-sample methods: chunks of CHUNK / 4 paths; FTV: one photon pass per
    trace, gather slices of ~0.05 s). The image is the same.
    """

    def __init__(self, callback=None):
        self.callback = callback
        self.preview_seconds = float(getattr(callback, "preview_seconds", PREVIEW_SECONDS))
        self.interactive = bool(getattr(callback, "interactive", False))
        self.t0 = time.perf_counter()
        self.stop_requested = False

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def __call__(self, fraction, phase, step=0, steps=0, result=None) -> bool:
        """Report; returns True when the render should stop."""
        if self.callback is not None and not self.stop_requested:
            p = Progress(float(min(max(fraction, 0.0), 1.0)), phase, step, steps, self.elapsed(), result)
            if self.callback(p):
                self.stop_requested = True
        return self.stop_requested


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
