"""A progressive interactive render: the core of a viewport, no bpy.

    session = Session()
    session.update(scene=scene, settings=settings)   # (re)starts rendering in a worker thread
    frame = session.latest(width, height)             # the newest image, resized, or None
    session.stop()                                     # the render ends within one stop check
    session.close()                                    # ends the worker thread

A session owns one scene and one settings record. Every `update` starts a new *generation*: the
render in progress sees the change at its next stop check (native.render's progress callback,
which returns True) and the worker starts again. A generation renders a ladder of resolutions
(`scales`, e.g. 1/4 then full): every rung but the last is a quick preview (one sample per pixel;
FTV with one eye ray per pixel and one photon pass), the last rung is the scene's own settings,
shown pass by pass (FTV: its photon passes, once a second; see Reporter.preview_seconds and
Reporter.interactive, which also makes the units of work between two stop checks finer).

`update_remaps(objects)` changes only the objects' remap records: for FTV with a kept state of
the current geometry the ramps are re-applied to it (native.integrators.ftv.reapply, no tracing);
otherwise it is an ordinary update.

Thread safety: the public methods may be called from any thread; the image a Frame holds is never
written after the frame is published.
"""
from __future__ import annotations

import dataclasses
import logging
import threading
import time
from dataclasses import dataclass

import numpy as np

from .render import render
from .scene import SceneError
from .settings import Settings, SettingsError

log = logging.getLogger("gistyle")

PREVIEW_METHODS_FTV = ("FTV",)


@dataclass
class Frame:
    """One published image.

    image: (h, w, 4) float32 linear RGBA, row 0 at the top; scale: the resolution divisor it was
    rendered at (1: full); generation: the update it belongs to; phase, step, steps: what the
    render was doing; final: the last pass of the last rung; result: the native Result (FTV keeps
    its state there).
    """
    image: np.ndarray
    scale: int
    generation: int
    phase: str = ""
    step: int = 0
    steps: int = 0
    final: bool = False
    result: object = None
    seconds: float = 0.0


def resize_nearest(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """(h, w, C) -> (height, width, C) by nearest pixel centres (an upscale repeats pixels)."""
    h, w = image.shape[:2]
    if (w, h) == (width, height):
        return image
    rows = np.minimum(((np.arange(height) + 0.5) * h / height).astype(np.int64), h - 1)  # (height,)
    cols = np.minimum(((np.arange(width) + 0.5) * w / width).astype(np.int64), w - 1)    # (width,)
    return image[rows[:, None], cols[None, :]]


def preview_settings(settings: Settings) -> Settings:
    """Settings of a quick preview rung: one sample per pixel, FTV one eye ray and one photon pass."""
    return dataclasses.replace(settings, samples=1, passes=1, ftv_rays_per_pixel=1, ftv_iterations=1,
                               ftv_glossy_samples=1, ftv_direct_samples=min(settings.ftv_direct_samples, 1))


def scaled_scene(scene, scale: int):
    """The scene at resolution / scale (at least 1 × 1); the camera frames the same view."""
    if scale <= 1:
        return scene
    return dataclasses.replace(scene, width=max(1, int(round(scene.width / scale))),
                               height=max(1, int(round(scene.height / scale))))


class _Watch:
    """The progress callback of one rung: publishes pass images, asks to stop on any change."""
    interactive = True     # finer units of work between stop checks (Reporter)
    keep_stopped = False   # a stopped rung is discarded (_render): no final image after a stop

    def __init__(self, session, generation: int, scale: int, last_rung: bool, t0: float):
        self.session, self.generation, self.scale, self.last_rung, self.t0 = session, generation, scale, last_rung, t0
        self.preview_seconds = session.preview_seconds  # FTV's previews (Reporter)

    def __call__(self, p) -> bool:
        s = self.session
        with s._cond:
            s.phase = p.phase
            s.step, s.steps = p.step, p.steps
            s.scale = self.scale
        if p.result is not None:
            s._publish(Frame(np.asarray(p.result.image, np.float32), self.scale, self.generation, p.phase,
                             p.step, p.steps, False, p.result, time.perf_counter() - self.t0))
        return s._should_stop(self.generation)


class Session:
    """A progressive render of one scene in a background thread (see the module docstring).

    scales: resolution divisors of the rungs, last = 1 (full resolution); a rung whose image
    would be no smaller than the next one's is skipped. on_frame: optional callable(Frame),
    called from the worker thread after each new image (e.g. to ask a viewport to redraw).
    preview_seconds: least time between two FTV previews of its photon passes (0: every pass;
    a preview at 512² costs about as much as a pass's gather).
    """

    def __init__(self, scales=(4, 1), on_frame=None, preview_seconds: float = 1.0):
        scales = tuple(int(s) for s in scales)
        if not scales or scales[-1] != 1 or any(s < 1 for s in scales):
            raise ValueError(f"scales must be >= 1 and end with 1, got {scales}")
        self.scales = scales
        self.on_frame = on_frame
        self.preview_seconds = float(preview_seconds)
        self._cond = threading.Condition()
        self._scene = None
        self._settings = Settings()
        self._generation = 0          # bumped by every update
        self._done = 0                # the last generation rendered to the end
        self._halted = -1             # a generation stop() ended: not restarted until an update
        self._running = None          # the generation being rendered, or None
        self._closed = False
        self._frame: Frame | None = None
        self._thread = None
        self.error = ""               # the last SceneError / SettingsError, for the user
        self.phase, self.step, self.steps, self.scale = "Idle", 0, 0, 0
        self.renders = 0              # rungs started (tests count restarts)
        self.reapplied = 0            # remap-only updates served from FTV's kept state

    # -- the public side ---------------------------------------------------------------------------
    def update(self, scene=None, settings: Settings | None = None) -> int:
        """Replace the scene and/or settings and restart. Returns the new generation number."""
        with self._cond:
            if scene is not None:
                self._scene = scene
            if settings is not None:
                self._settings = settings
            self._generation += 1
            self.error = ""
            self._cond.notify_all()
            gen = self._generation
        self._ensure_thread()
        return gen

    def update_remaps(self, objects) -> int:
        """New remap records for the scene's objects (same order). FTV with a kept state of this
        scene: re-applied at once, no tracing; otherwise a restart. Returns the generation."""
        from .integrators import ftv
        with self._cond:
            scene, frame, settings, gen = self._scene, self._frame, self._settings, self._generation
        if scene is None:
            raise ValueError("update_remaps needs a scene (call update first)")
        objects = list(objects)
        new_scene = dataclasses.replace(scene, objects=objects)
        state = getattr(frame.result, "state", None) if frame is not None else None
        # Only the finished image of the current generation (a newer view or scene is rendering
        # otherwise, and its render must go on).
        if (settings.method in PREVIEW_METHODS_FTV and frame is not None and frame.final and frame.scale == 1
                and frame.generation == gen
                and isinstance(state, ftv.FTVState) and len(state.names) == len(objects)
                and (state.width, state.height) == (scene.width, scene.height)):
            t0 = time.perf_counter()
            try:
                res = ftv.reapply(state, objects)
            except (SceneError, ValueError) as e:
                with self._cond:
                    self.error = str(e)
                return self._generation
            with self._cond:
                if self._generation != gen:  # an update came in meanwhile: render, do not re-apply
                    self._scene = new_scene
                    self._generation += 1
                    self._cond.notify_all()
                    return self._generation
                self._scene = new_scene
                self._generation += 1
                self._done = self._generation   # nothing to trace for this generation
                gen = self._generation
                self.reapplied += 1
                self.error = ""
                self._cond.notify_all()
            self._publish(Frame(np.asarray(res.image, np.float32), 1, gen, "Ramps re-applied", 0, 0, True, res,
                                time.perf_counter() - t0))
            return gen
        return self.update(scene=new_scene)

    def stop(self, timeout: float = 5.0) -> bool:
        """Stop the render in progress (it is not restarted until the next update); waits until
        the worker has let go of it. Returns True if it did within `timeout` seconds."""
        with self._cond:
            self._halted = self._generation
            self._cond.notify_all()
            return self._cond.wait_for(lambda: self._running is None, timeout)

    def close(self, timeout: float = 5.0) -> None:
        """Stop rendering and end the worker thread."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        t = self._thread
        if t is not None and t is not threading.current_thread():
            t.join(timeout)
        self._thread = None

    @property
    def busy(self) -> bool:
        """True while a render runs or a restart is pending."""
        with self._cond:
            return self._running is not None or self._pending()

    @property
    def generation(self) -> int:
        return self._generation

    def frame(self) -> Frame | None:
        """The newest published Frame (of any generation), or None before the first one."""
        with self._cond:
            return self._frame

    def latest(self, width: int | None = None, height: int | None = None):
        """The newest image as (height, width, 4) float32 (nearest-pixel resize), or None."""
        f = self.frame()
        if f is None:
            return None
        if width is None or height is None:
            return f.image
        return resize_nearest(f.image, int(width), int(height))

    def wait(self, predicate=None, timeout: float = 30.0) -> bool:
        """Block until predicate(frame) holds (default: the current generation is final)."""
        if predicate is None:
            def predicate(f):
                return f is not None and f.final and f.generation == self._generation
        with self._cond:
            return self._cond.wait_for(lambda: predicate(self._frame) or (self.error and not self.busy_locked()),
                                       timeout)

    def status(self) -> str:
        """One line for a status bar: what the session is doing."""
        with self._cond:
            if self.error:
                return f"Error: {self.error}"
            if self._running is None and not self._pending():
                f = self._frame
                if f is not None and f.final and f.generation == self._generation:
                    return "Done"
                return "Stopped" if self._halted == self._generation else "Idle"
            s = self.phase
            if self.steps > 1:
                s += f" | pass {self.step}/{self.steps}"
            if self.scale > 1:
                s += f" | 1/{self.scale} resolution"
            return s

    # -- the worker side ---------------------------------------------------------------------------
    def busy_locked(self) -> bool:
        return self._running is not None or self._pending()

    def _pending(self) -> bool:
        g = self._generation
        return (not self._closed and self._scene is not None and g != self._done and g != self._halted)

    def _should_stop(self, generation: int) -> bool:
        # Read without the lock: ints are replaced atomically; a stale read costs one stop check.
        return self._closed or self._generation != generation or self._halted == generation

    def _publish(self, frame: Frame) -> None:
        with self._cond:
            if self._frame is not None and frame.generation < self._frame.generation:
                return  # a late image of an older generation never replaces a newer one
            self._frame = frame
            self._cond.notify_all()
        if self.on_frame is not None:
            try:
                self.on_frame(frame)
            except Exception:  # a viewport callback must never kill the worker
                log.exception("GI Stylise: session on_frame callback failed")

    def _ensure_thread(self) -> None:
        with self._cond:
            if self._thread is not None and self._thread.is_alive():
                return
            self._closed = False
            self._thread = threading.Thread(target=self._loop, name="gistyle-session", daemon=True)
            self._thread.start()

    def _loop(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._closed or self._pending())
                if self._closed:
                    return
                gen, scene, settings = self._generation, self._scene, self._settings
                self._running = gen
            try:
                self._render(gen, scene, settings)
            finally:
                with self._cond:
                    self._running = None
                    self._cond.notify_all()

    def _render(self, gen: int, scene, settings: Settings) -> None:
        t0 = time.perf_counter()
        rungs = []
        for s in self.scales:
            sc = scaled_scene(scene, s)
            if rungs and (sc.width, sc.height) == (rungs[-1][1].width, rungs[-1][1].height):
                rungs[-1] = (s, sc)
            elif s == 1 or (sc.width, sc.height) != (scene.width, scene.height):
                rungs.append((s, sc))
        for i, (scale, sc) in enumerate(rungs):
            last = i == len(rungs) - 1
            st = settings if last else preview_settings(settings)
            watch = _Watch(self, gen, scale, last, t0)
            with self._cond:
                self.renders += 1
            try:
                res = render(sc, st, progress=watch)
            except (SceneError, SettingsError) as e:
                with self._cond:
                    self.error = str(e)
                    self._done = gen
                return
            except Exception as e:  # a bug: the session survives, the message names it
                log.exception("GI Stylise: viewport render failed")
                with self._cond:
                    self.error = f"unexpected error: {type(e).__name__}: {e}"
                    self._done = gen
                return
            if res.stopped or self._should_stop(gen):
                return
            self._publish(Frame(np.asarray(res.image, np.float32), scale, gen, "Done" if last else "Preview",
                                0, 0, last, res, time.perf_counter() - t0))
        with self._cond:
            if self._generation == gen:
                self._done = gen
