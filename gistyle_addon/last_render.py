"""What the engine keeps of each scene's last render, and re-applying its ramps (no tracing).

    LAST_RENDER[scene name]   LastRender: the kept state, the rendered objects, the image size
    LUMINANCE[scene name]     {object name: autorange.summary} (the remap panel's range)
    reapply_ramps(scene)      native.reapply with the scene's current remap records, shown in
                              Render Result through one render job (engine.render writes it)
    shown / shown_keys        the remap records of the image Render Result shows (live.py compares)

The engine (F12), the operators, the panels, live ramps and the viewport read this module; it
reads only properties, so every import between them points down.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import bpy
import numpy as np

import native


def remap_key(remap) -> tuple:
    """What of a native Remap changes the picture (its ramp table, lookup, interval, w_min)."""
    return (bool(remap.enabled), np.asarray(remap.ramp, np.float32).tobytes(), remap.lookup, float(remap.y_min),
            float(remap.y_max), float(remap.w_min))


@dataclass
class LastRender:
    """What the engine keeps of the last render of a scene.

    state: Result.state (what a method that can re-apply ramps keeps; None otherwise);
    object_names: the exported objects, in the order `state` indexes them; width, height: the
    image size; info: method, samples, stopped, timings (and reapplied) for scripts and tests;
    to_show: a Result made without tracing that the next render job of the scene writes
    instead of rendering (how `reapply_ramps` puts its image in Render Result).
    """
    method: str
    state: object
    object_names: list
    width: int
    height: int
    info: dict = field(default_factory=dict)
    to_show: object = None

    @property
    def can_reapply(self) -> bool:
        method = native.methods.get(self.method)
        return self.state is not None and method is not None and method.can_reapply

    def objects(self, scene) -> list:
        """The scene's current remap records for the rendered objects (native.Object, in order)."""
        from .properties import remap_record
        out = []
        for name in self.object_names:
            obj = scene.objects.get(name)
            out.append(native.Object(name, remap_record(obj) if obj is not None else native.Remap()))
        return out


LAST_RENDER: dict = {}        # scene name -> LastRender of its last finished render
LUMINANCE: dict = {}          # scene name -> {object name: native.autorange.summary} (remap panel)
_shown: dict = {}             # scene name -> remap keys of the image in Render Result


def shown(scene_name: str, objects, keys=None) -> None:
    """Record the remap records (or their remap_key `keys`) of the image now in Render Result."""
    _shown[scene_name] = list(keys) if keys is not None else [remap_key(o.remap) for o in objects]


def shown_keys(scene_name: str):
    """The remap keys of the image in Render Result (None before any)."""
    return _shown.get(scene_name)


def reapply_ramps(scene, invoke: bool = False, objects=None, keys=None) -> native.Result:
    """Re-texture the last render of `scene` with its objects' current ramps, y_min, y_max and
    w_min (native.reapply: no tracing) and show the image in Render Result with its passes.

    The Render Result can only be written by a render job (Blender has no other writer of it), so
    the finished Result rides on LastRender.to_show into one bpy.ops.render.render, whose
    render() writes it. invoke: run that job as the UI's F12 does (opens the render view).
    objects, keys: the scene's remap records (LastRender.objects) and their remap_key, when the
    caller already read them. Raises native.SceneError when the scene has no render to re-apply
    to; RuntimeError with the engine's report when the job failed (e.g. the resolution changed).
    """
    last = LAST_RENDER.get(scene.name)
    if last is None or not last.can_reapply:
        raise native.SceneError("there is no render of this scene whose ramps can be re-applied "
                                "(render it with a method that keeps its state, e.g. FTV)")
    t0 = time.perf_counter()
    if objects is None:
        objects, keys = last.objects(scene), None
    result = native.reapply(last.state, objects)
    last.info = {"method": last.method, "reapplied": True, "samples": result.samples, "stopped": False,
                 "timings": {"total": time.perf_counter() - t0}}
    last.to_show = result
    try:
        status = bpy.ops.render.render("INVOKE_DEFAULT" if invoke else "EXEC_DEFAULT", scene=scene.name)
    except RuntimeError:
        last.to_show = None
        raise
    if "RUNNING_MODAL" not in status:   # an invoked job writes it later; otherwise it is written or dropped
        last.to_show = None
    shown(scene.name, objects, keys)
    return result


def remember_luminance(scene_name: str, state, names) -> None:
    """Keep what the remap panel shows: the luminance each remapping object received."""
    from native import autorange
    out = LUMINANCE.setdefault(scene_name, {})
    for name in names:
        if name in state.names:
            out[name] = autorange.summary(autorange.object_luminance(state, name))


def forget() -> None:
    LAST_RENDER.clear()
    LUMINANCE.clear()
    _shown.clear()
