"""The export across the frames of an animation: only what changed between frames is read again.

    nscene, warnings = animation.export(depsgraph)     # the engine's final-render export

With the scene's *Persistent Data* on (Render Properties > Performance, `render.use_persistent_data`;
the headless command turns it on for a frame range) the export keeps an export.SceneSync per scene
between renders, as Cycles keeps its scene: an object that only moved keeps its triangles (they are
placed again with its new matrix), a mesh whose evaluated vertices changed (an armature, a shape
key, a Wave modifier, a driver) is read again, and what did not change at all is neither read nor
placed. With Persistent Data off every render exports the whole scene (export_scene).

A render depsgraph is a new one for each frame, so its updates say that everything changed; the
change is found instead by a fingerprint of each real mesh object's evaluated mesh (a BLAKE2 hash
of its vertex positions and its vertex, edge, face and corner counts, read with one foreach_get:
a fraction of a read, which also triangulates and computes the corner normals). What changes a
mesh without moving a vertex or changing a count (an animated material index, custom normals
alone) is not seen. Other geometry (curves, text, metaballs: converted to a mesh on every export)
and instances (made anew by each depsgraph) are read every frame.

SYNCS holds the caches; `forget()` drops them (a file opened, the add-on unregistered).
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from .export import SceneSync, export_scene
from .export.mesh import GEOMETRY_TYPES


@dataclass
class _Cache:
    sync: SceneSync
    shapes: dict          # object name -> fingerprint of its evaluated mesh at the last export


SYNCS: dict = {}          # scene name -> _Cache


@dataclass(frozen=True)
class _GeometryChanged:
    """A DepsgraphUpdate-shaped record (what SceneSync.export reads): this object's geometry changed."""
    id: object
    is_updated_geometry: bool = True


def fingerprint(mesh) -> bytes:
    """BLAKE2 digest of an evaluated mesh's vertex positions and element counts."""
    n = len(mesh.vertices)
    co = np.empty(n * 3, np.float32)               # (V * 3,) object-space positions
    mesh.vertices.foreach_get("co", co)
    h = hashlib.blake2b(co.tobytes(), digest_size=16)
    h.update(np.array([n, len(mesh.edges), len(mesh.polygons), len(mesh.loops)], np.int64).tobytes())
    return h.digest()


def changed_objects(depsgraph, shapes: dict) -> tuple:
    """([_GeometryChanged] of the real geometry objects whose mesh may differ from the one
    `shapes` fingerprinted, {object name: fingerprint} now)."""
    changed, now = [], {}
    for inst in depsgraph.object_instances:
        if inst.is_instance:
            continue
        obj = inst.object
        if obj.type not in GEOMETRY_TYPES:
            continue
        fp = fingerprint(obj.data) if obj.type == "MESH" and obj.data is not None else None
        now[obj.name] = fp
        if fp is None or shapes.get(obj.name) != fp:
            changed.append(_GeometryChanged(obj.original if obj.is_evaluated else obj))
    return changed, now


def export(depsgraph):
    """export_scene(depsgraph), re-reading only what changed since this scene's last render when
    its Persistent Data is on (see the module docstring)."""
    scene = depsgraph.scene
    if not scene.render.use_persistent_data:
        SYNCS.pop(scene.name, None)
        return export_scene(depsgraph)
    cache = SYNCS.get(scene.name)
    if cache is None:
        cache = SYNCS[scene.name] = _Cache(SceneSync(), {})
    changed, cache.shapes = changed_objects(depsgraph, cache.shapes)
    try:
        return cache.sync.export(depsgraph, changed)
    except Exception:
        SYNCS.pop(scene.name, None)            # a failed export leaves no half-updated cache
        raise


def forget() -> None:
    SYNCS.clear()
