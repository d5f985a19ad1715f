"""Live ramps: after an FTV render, editing a remapping object's ramp, y_min, y_max or w_min
re-textures the Render Result by itself (no tracing, no operator press).

Two paths report an edit, both fired by Blender itself:
  - the update callbacks of remap / y_min / y_max / w_min (properties.REMAP_LISTENERS);
  - a depsgraph_update_post handler, for edits of a ramp texture's colour ramp (the UI tags the
    texture) or of a remapping object.
An edit marks its scene; the re-application is coalesced: in the UI a timer fires DEBOUNCE
seconds after the first edit of a burst and applies the values current then (a drag re-textures
at most every DEBOUNCE seconds); in background mode (scripts: no event loop runs timers) the edit
applies at once. The re-application compares each object's remap record with
the one last shown and does nothing when they are equal; it calls last_render.reapply_ramps (the
same path as the Re-apply ramps button), so the image lands in Render Result with its passes. Nothing
of the user's data is written.

The listener also tags the edited object's ramp texture so a viewport in Rendered shading syncs
and re-applies the ramps to its own FTV state (viewport.Viewport.sync) without re-reading a mesh.
"""
from __future__ import annotations

import logging
import time

import bpy

from . import last_render
from .properties import ENGINE_ID, RAMP_OWNER_KEY

log = logging.getLogger("gistyle")

DEBOUNCE = 0.05            # seconds between two re-applications during a drag
_pending: dict = {}        # scene name -> time of the first edit not yet applied
EDITED: dict = {}          # object name -> time of its last remap edit (the viewport's sync reads it)
APPLIED: list = []         # (scene name, seconds) of every live re-application (tests, bench)


def forget() -> None:
    _pending.clear()
    EDITED.clear()


_applying = [False]         # a re-application runs (its render's own depsgraph updates are not edits)


def _note(scene_name: str) -> None:
    if _applying[0]:
        return
    last = last_render.LAST_RENDER.get(scene_name)
    if last is None or not last.can_reapply:
        return
    _pending.setdefault(scene_name, time.perf_counter())
    if not has_event_loop():  # nothing would run a timer: apply now
        apply_pending()
    elif not bpy.app.timers.is_registered(_timer):
        bpy.app.timers.register(_timer, first_interval=DEBOUNCE)


def has_event_loop() -> bool:
    """True when Blender runs its UI's event loop (and so its timers): not in background mode."""
    return not bpy.app.background


def remap_edits_since(t: float) -> set:
    """Names of the objects whose remap settings were edited after perf_counter time t."""
    return {name for name, te in EDITED.items() if te > t}


def _on_remap_edit(obj) -> None:
    """properties.REMAP_LISTENERS: an object's remap settings changed."""
    EDITED[obj.name] = time.perf_counter()
    for scene in getattr(obj, "users_scene", ()):
        _note(scene.name)
    # Tag the object's ramp texture so a viewport in Rendered shading syncs: a texture update
    # re-reads no mesh (tagging the object itself would mark its geometry as changed).
    props = getattr(obj, "gistyle", None)
    target = props.ramp if props is not None and props.ramp is not None else obj
    try:
        target.update_tag()
    except (AttributeError, RuntimeError, TypeError, ReferenceError):
        pass


def _timer():
    if bpy.app.is_job_running("RENDER"):
        return DEBOUNCE  # an F12 in progress: try again
    apply_pending()
    return None


def apply_pending() -> int:
    """Re-apply the ramps of every marked scene whose remap records changed. Returns how many."""
    done = 0
    for name in list(_pending):
        _pending.pop(name, None)
        scene = bpy.data.scenes.get(name)
        last = last_render.LAST_RENDER.get(name)
        if scene is None or last is None or not last.can_reapply or scene.render.engine != ENGINE_ID:
            continue
        objects = last.objects(scene)                 # read once: compared, then re-applied
        keys = [last_render.remap_key(o.remap) for o in objects]
        if keys == last_render.shown_keys(name):
            continue
        t0 = time.perf_counter()
        _applying[0] = True
        try:
            last_render.reapply_ramps(scene, objects=objects, keys=keys)
        except RuntimeError as e:  # e.g. the resolution changed: the engine reported it
            log.info("GI Stylise: live ramps: %s", str(e).strip())
            last_render.shown(name, objects, keys)  # do not retry the same values on every update
            continue
        finally:
            _applying[0] = False
        APPLIED.append((name, time.perf_counter() - t0))
        done += 1
    return done


@bpy.app.handlers.persistent
def _depsgraph_post(scene, depsgraph=None):
    last = last_render.LAST_RENDER.get(scene.name)
    if last is not None and last.can_reapply and depsgraph is not None:
        names = set(last.object_names)
        for u in depsgraph.updates:
            idb = getattr(u.id, "original", None) or u.id
            kind = idb.bl_rna.identifier
            if (kind == "Object" and idb.name in names) or (kind.endswith("Texture") and RAMP_OWNER_KEY in idb):
                _note(scene.name)
                break


def register():
    from . import properties
    if _on_remap_edit not in properties.REMAP_LISTENERS:
        properties.REMAP_LISTENERS.append(_on_remap_edit)
    if _depsgraph_post not in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.append(_depsgraph_post)


def unregister():
    from . import properties
    while _on_remap_edit in properties.REMAP_LISTENERS:
        properties.REMAP_LISTENERS.remove(_on_remap_edit)
    while _depsgraph_post in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(_depsgraph_post)
    if bpy.app.timers.is_registered(_timer):
        bpy.app.timers.unregister(_timer)
    forget()
