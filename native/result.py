"""What a render gives back and tells as it goes: Result, Progress, and the Reporter that wraps
a caller's progress callback. A leaf: every integrator and driver imports these, nothing here
imports them."""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np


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


class Reporter:
    """Wraps the user's progress callback: timing, phases, and the stop request.

    A callback object may set three attributes of the same names (the viewport's session does):
    preview_seconds: least time between two preview images of a method whose previews cost
    (FTV's photon passes; default PREVIEW_SECONDS);
    interactive: finer units of work between two stop checks, for a stop within ~0.1 s rather
    than within a second (per-sample methods: chunks of CHUNK / 4 paths; FTV: one photon pass per
    trace, gather slices of ~0.05 s). The image is the same;
    keep_stopped: False when the caller discards a stopped render (the session restarts): a
    stopped render may then skip making its image (FTV's final accumulation), which is black.
    Without a callback nobody sees the images of the passes (`previews` False): a method then
    makes only its final one.
    """

    def __init__(self, callback=None):
        self.callback = callback
        self.preview_seconds = float(getattr(callback, "preview_seconds", PREVIEW_SECONDS))
        self.interactive = bool(getattr(callback, "interactive", False))
        self.keep_stopped = bool(getattr(callback, "keep_stopped", True))
        self.previews = callback is not None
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
