"""Depsgraph -> native.Scene: the one-way bridge from Blender to the render core.

    scene, warnings = export_scene(depsgraph)

One pass over `depsgraph.object_instances` (modifiers applied, instances — Array modifiers,
collection instances, geometry-node instances — each with its matrix_world):

    geometry   mesh.py      one native Object per geometry instance (name = object name, so
                            instances of one object share a name; an empty mesh gives an
                            Object with no triangles; remap record from obj.gistyle if the
                            add-on's properties are registered, else a disabled Remap); its
                            triangles with corner normals. Geometry is read once per mesh and
                            placed per instance.
    materials  material.py  each material used, converted once (warnings name material and node)
    lights     light.py     POINT / SPOT / SUN / AREA with Cycles' radiometry
    world      world.py     a constant background (Background Color × Strength)
    camera     camera.py    scene.camera (none: ExportError); resolution × percentage / 100

A mesh whose topology is damaged (indices past the end of its arrays, mesh.check_topology) is
skipped with a warning naming it, before Blender's triangulation could read out of bounds.

Problems that still leave a renderable scene become messages in `warnings` (for the user);
those that do not (no camera, a panoramic camera) raise ExportError.
"""
from __future__ import annotations

import numpy as np

from native import scene as native_scene

from .camera import convert_camera, render_resolution
from .light import convert_light
from .material import convert_material, default_material
from .mesh import GEOMETRY_TYPES, BadMesh, place, read_mesh
from .world import convert_world

__all__ = ["ExportError", "export_scene"]

UNSUPPORTED_GEOMETRY = ("CURVES", "POINTCLOUD", "VOLUME", "GREASEPENCIL", "GPENCIL")


class ExportError(ValueError):
    """The scene cannot be exported (e.g. it has no camera); the message is meant for the user."""


def _remap_for(obj):
    """obj's remap record (disabled when the properties are not registered)."""
    src = obj.original if obj.is_evaluated else obj
    props = getattr(src, "gistyle", None)
    if props is None:
        return native_scene.Remap()
    if not props.remap:  # not a remapping object: its ramp is never read, skip sampling it
        return native_scene.Remap(enabled=False, y_min=float(props.y_min), y_max=float(props.y_max),
                                  w_min=float(props.w_min))
    try:
        from ..properties import remap_record
    except ImportError:  # pragma: no cover - properties.py is part of the add-on
        return native_scene.Remap()
    return remap_record(src)


class _Materials:
    """Materials converted once each; index 0.. in the order first used."""

    def __init__(self, warnings):
        self.warnings = warnings
        self.list = []
        self.index = {}

    def id_of(self, material) -> int:
        key = None if material is None else (material.original.name_full if material.is_evaluated
                                             else material.name_full)
        if key not in self.index:
            nm = convert_material(material, self.warnings) if material is not None else default_material()
            self.index[key] = len(self.list)
            self.list.append(nm)
        return self.index[key]

    def lut(self, obj) -> np.ndarray:
        """(S,) int32: material slot index -> scene material index (at least one entry)."""
        ids = [self.id_of(slot.material) for slot in obj.material_slots]
        return np.array(ids or [self.id_of(None)], np.int32)


def _checked_read(obj, mesh, warnings: list):
    """read_mesh(mesh), or None with a warning naming the object when its mesh is damaged."""
    try:
        return read_mesh(mesh)
    except BadMesh as e:
        warnings.append(f"object '{obj.name}': its mesh '{mesh.name}' is damaged ({e}): skipped")
        return None


def _local_mesh(obj, cache: dict, warnings: list):
    """The object-space triangles of an evaluated geometry object (cached per geometry; None: skip)."""
    if obj.type == "MESH":
        key = ("MESH", obj.data.as_pointer())
        if key not in cache:
            cache[key] = _checked_read(obj, obj.data, warnings)
        return cache[key]
    key = (obj.type, obj.as_pointer(), obj.data.as_pointer() if obj.data is not None else 0)
    if key not in cache:
        mesh = obj.to_mesh()
        try:
            cache[key] = _checked_read(obj, mesh, warnings) if mesh is not None else None
        finally:
            obj.to_mesh_clear()
    return cache[key]


def export_scene(depsgraph):
    """Export an evaluated depsgraph. Returns (native.scene.Scene, warnings: list[str]).

    Raises ExportError if the scene has no camera or a camera type we cannot render.
    """
    warnings: list = []
    scene = depsgraph.scene_eval
    cam_obj = scene.camera
    if cam_obj is None:
        raise ExportError(f"scene '{scene.name}' has no active camera: add a camera and make it the "
                          "scene camera (Scene Properties > Camera)")
    camera = convert_camera(cam_obj, warnings, ExportError)
    width, height = render_resolution(scene.render)
    pixel_aspect = float(scene.render.pixel_aspect_x) / float(scene.render.pixel_aspect_y)

    materials = _Materials(warnings)
    mesh_cache: dict = {}
    remap_cache: dict = {}
    lut_cache: dict = {}
    items = []  # (LocalMesh, (4, 4) float64 matrix, (S,) int32 slot -> material, object index)
    objects = []
    lights = []
    skipped_types = set()
    for inst in depsgraph.object_instances:
        obj = inst.object
        kind = obj.type
        if kind == "LIGHT":
            light = convert_light(obj, np.array(inst.matrix_world, np.float64), warnings)
            if light is not None:
                lights.append(light)
            continue
        if kind not in GEOMETRY_TYPES:
            if kind in UNSUPPORTED_GEOMETRY:
                skipped_types.add(kind)
            continue
        if not inst.show_self:
            continue
        local = _local_mesh(obj, mesh_cache, warnings)
        if local is None:
            continue
        obj_key = obj.original.as_pointer() if obj.is_evaluated else obj.as_pointer()
        if obj_key not in remap_cache:
            remap_cache[obj_key] = _remap_for(obj)
        lut_key = (obj.as_pointer(), tuple(s.material.name_full if s.material else "" for s in obj.material_slots))
        if lut_key not in lut_cache:
            lut_cache[lut_key] = materials.lut(obj)
        remap = remap_cache[obj_key]
        objects.append(native_scene.Object(obj.name, remap))
        items.append((local, np.array(inst.matrix_world, np.float64), lut_cache[lut_key], len(objects) - 1))
    for kind in sorted(skipped_types):
        warnings.append(f"objects of type {kind} are not supported and were skipped")

    # Place every instance into one set of preallocated scene arrays.
    total = sum(item[0].triangle_count for item in items)
    positions = np.empty((total, 3, 3), np.float32)  # (T, 3, 3) world space
    normals = np.empty((total, 3, 3), np.float32)  # (T, 3, 3) unit corner normals, world space
    material_id = np.empty(total, np.int32)  # (T,)
    object_id = np.empty(total, np.int32)  # (T,)
    start = 0
    for local, matrix, lut, oi in items:
        t = local.triangle_count
        if t == 0:
            continue
        sl = slice(start, start + t)
        place(local, matrix, positions[sl], normals[sl])
        material_id[sl] = lut[np.clip(local.mat_index, 0, len(lut) - 1)]  # Cycles clamps the index
        object_id[sl] = oi
        start += t

    if not materials.list:
        materials.id_of(None)
    nscene = native_scene.Scene(
        positions=positions, normals=normals, material_id=material_id, object_id=object_id,
        materials=materials.list, objects=objects, lights=lights, camera=camera,
        world=convert_world(scene.world, warnings), width=width, height=height, pixel_aspect=pixel_aspect)
    return nscene, warnings
