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
               shader_graph.py  and compiled into a shader program (native/shading) evaluated
                            per hit; images.py reads its images once, attributes.py the UV maps,
                            colour attributes and tangents its programs read
    lights     light.py     POINT / SPOT / SUN / AREA with Cycles' radiometry
    world      world.py     the background: a constant, or its node tree baked into an
                            equirectangular map (native/envmap.py) that is sampled as a light
    camera     camera.py    scene.camera (none: ExportError); resolution × percentage / 100

A mesh whose topology is damaged (indices past the end of its arrays, mesh.check_topology) is
skipped with a warning naming it, before Blender's triangulation could read out of bounds.

`SceneSync` is the same export with a per-object cache for the viewport: `sync.export(depsgraph,
depsgraph.updates)` re-reads only the objects whose geometry changed (instances share their source
object's read) and re-places only what moved; `export_scene` is one export with an empty cache.

Problems that still leave a renderable scene become messages in `warnings` (for the user);
those that do not (no camera, a panoramic camera) raise ExportError.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from native import scene as native_scene

from .camera import convert_camera, render_resolution
from .light import convert_light
from native.shading.hit import ShadingData, needs_hit

from .attributes import assemble, place_corners, read_corners
from .images import ImageCache
from .material import convert_material, default_material
from .shader_graph import Attributes, compile_material, constant_material
from .mesh import GEOMETRY_TYPES, BadMesh, place, read_mesh
from .world import convert_world

__all__ = ["ExportError", "SceneSync", "export_scene"]

UNSUPPORTED_GEOMETRY = ("CURVES", "POINTCLOUD", "VOLUME", "GREASEPENCIL", "GPENCIL")
GEOMETRY_DATA = ("Mesh", "Curve", "SurfaceCurve", "TextCurve", "MetaBall")  # datablocks of GEOMETRY_TYPES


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


def _held_out(inst, view_layer) -> bool:
    """Does the camera see this instance as a holdout (alpha 0, as Cycles): Object Visibility >
    Holdout, or a Holdout collection (the view layer's Holdout toggle) holding it, of its object
    or, for an instance, of the object instancing it?"""
    for ob in (inst.object, inst.parent if inst.is_instance else None):
        if ob is None:
            continue
        orig = ob.original if ob.is_evaluated else ob
        if orig.is_holdout:
            return True
        try:
            if orig.holdout_get(view_layer=view_layer):
                return True
        except (RuntimeError, ReferenceError):      # not a base of this view layer (made by an instancer)
            pass
    return False


def _transparent_max(scene) -> int:
    """Cycles' Transparent bounce limit of the scene (Light Paths > Max Bounces > Transparent;
    Cycles' default 8 when the Cycles add-on's properties are not there)."""
    cyc = getattr(scene, "cycles", None)
    return int(getattr(cyc, "transparent_max_bounces", 8)) if cyc is not None else 8


def _transparent_glass(scene):
    """Film > Transparent Glass's Roughness Threshold (Cycles' scene.cycles film_transparent_glass,
    film_transparent_roughness), None when off or without the Cycles add-on's properties."""
    cyc = getattr(scene, "cycles", None)
    if cyc is None or not getattr(cyc, "film_transparent_glass", False):
        return None
    return float(getattr(cyc, "film_transparent_roughness", 0.1))


class _Materials:
    """Materials converted once each; index 0.. in the order first used."""

    def __init__(self, warnings):
        self.warnings = warnings
        self.list = []
        self.index = {}
        self.images = ImageCache()
        self.attrs = Attributes()
        self.programs = []
        self.kinds = []
        self.uses = []
        self.mixes = []            # per material: its two sides' indices (a "MIX" program), or (−1, −1)

    def id_of(self, material) -> int:
        key = None if material is None else (material.original.name_full if material.is_evaluated
                                             else material.name_full)
        if key not in self.index:
            prog, kind, uses, subs = None, None, (frozenset(), frozenset()), ()
            if material is None:
                nm = default_material()
            else:
                nm, prog, kind, uses, subs = self._convert(material)
            self.index[key] = self._append(nm, prog, kind, uses, subs)
        return self.index[key]

    def _append(self, nm, prog, kind, uses, subs) -> int:
        """Add a material (and, for a Mix Shader of two shaders, its sides after it); its index."""
        i = len(self.list)
        self.list.append(nm)
        self.programs.append(prog)
        self.kinds.append(kind)
        self.uses.append(uses)
        self.mixes.append((-1, -1))
        if subs:
            self.mixes[i] = tuple(self._append(*sub) for sub in subs)
        return i

    def _convert(self, material):
        """(native Material, Program or None, shader kind): the shader program when the
        compiler understands the surface (shader_graph.py), its constant reduction as the
        native Material; otherwise material.py's conversion alone."""
        own: list = []
        try:
            compiled = compile_material(material, self.images, self.attrs, own)
        except Exception as e:                       # a node tree this compiler trips over
            self.warnings.append(f"material '{material.name}': its node tree could not be compiled "
                                 f"({type(e).__name__}: {e}): its inputs render as constants")
            return convert_material(material, self.warnings), None, None, (frozenset(), frozenset()), ()
        if compiled.kind is None:
            nm = convert_material(material, self.warnings)
            self.warnings.extend(own)
            return nm, None, None, (frozenset(), frozenset()), ()
        mat_warnings: list = []
        nm, subs = self._reduce(compiled, material, mat_warnings)
        self.warnings.extend(own + mat_warnings)
        return nm, compiled.program, compiled.kind, compiled.uses, subs

    def _reduce(self, compiled, material, warnings: list):
        """(native Material, sides): the constant reduction of a compiled material; for a Mix
        Shader of two shaders (kind "MIX") material.py's mixture (what the integrators without
        per-hit shading render), and its sides as (Material, Program, kind, uses, sides)."""
        if compiled.kind != "MIX":
            return constant_material(compiled, material, warnings), ()
        nm = convert_material(material, [])      # the factor at its socket value: messages are for the sides
        subs = []
        for j, sub in enumerate(compiled.subs):
            snm, ssubs = self._reduce(sub, material, warnings)
            snm = dataclasses.replace(snm, name=f"{snm.name} (Mix Shader side {j + 1})")
            subs.append((snm, sub.program, sub.kind, sub.uses, ssubs))
        return nm, tuple(subs)

    def uses_of(self, ids) -> tuple:
        """(UV map names, colour attribute names) the materials `ids` read."""
        return (frozenset().union(*(self.uses[i][0] for i in ids)),
                frozenset().union(*(self.uses[i][1] for i in ids)))

    def varying(self, ids) -> bool:
        return any(needs_hit(self.programs[i]) for i in ids)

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


def _read_local(obj, warnings: list):
    """The object-space triangles of an evaluated geometry object (None: it has no mesh, or a
    damaged one, reported in warnings)."""
    if obj.type == "MESH":
        return _checked_read(obj, obj.data, warnings)
    mesh = obj.to_mesh()
    try:
        return _checked_read(obj, mesh, warnings) if mesh is not None else None
    finally:
        obj.to_mesh_clear()


def _read_corners(obj, attrs, warnings: list, uses) -> dict:
    """attributes.read_corners of an evaluated geometry object ({} without a mesh)."""
    if obj.type == "MESH":
        return read_corners(obj, obj.data, attrs, warnings, uses)
    mesh = obj.to_mesh()
    try:
        return read_corners(obj, mesh, attrs, warnings, uses) if mesh is not None else {}
    finally:
        obj.to_mesh_clear()


def _data_name(obj) -> str:
    data = obj.original.data if obj.is_evaluated else obj.data
    return data.name_full if data is not None else ""


class SceneSync:
    """The export with a per-object cache, for the viewport (Cycles' and BlendLuxCore's sync
    layers keep one too): `export(depsgraph, updates)` re-reads only what `updates` say changed.

    Cached, for every object and instance the depsgraph lists:
      meshes     a real object's object-space triangles (LocalMesh), by object name: the object
                 itself and every instance of it (collection instances, geometry-node Object /
                 Collection Info instances, particle instances) share one read;
      generated  geometry a geometry-node tree makes and instances (e.g. Instance on Points of a
                 Mesh primitive), by the instancer's name and the evaluated data's address (the
                 depsgraph keeps an unchanged instancer's evaluated data; its geometry update
                 drops them all);
      placed     the triangles placed in world space with the matrix they were placed with, by
                 object name, or for an instance by (instancer name, persistent_id, object name).
    A geometry update (`DepsgraphUpdate.is_updated_geometry` of the object, or an update of its
    mesh / curve datablock) drops the object's triangles; a transform update only re-places what
    moved (the matrix is compared, the mesh is not read); what is no longer in the depsgraph is
    dropped. Materials, lights, world, camera and remap records are small and converted on every
    export.

    reads / placements: Counter of object name -> times its mesh was read / placed (tests and
    the bench count re-exports with them).
    """

    def __init__(self):
        from collections import Counter
        self.meshes: dict = {}     # object name -> (data name, LocalMesh or None)
        self.generated: dict = {}  # instancer name -> {data address: (vertices, polygons, LocalMesh or None)}
        self.placed: dict = {}     # object name or instance key -> (matrix bytes, LocalMesh, positions, normals)
        self.reads = Counter()
        self.placements = Counter()

    def clear(self) -> None:
        self.meshes.clear()
        self.generated.clear()
        self.placed.clear()

    def tag(self, updates, keep=()) -> None:
        """Drop the cached triangles of the objects whose geometry `updates` report changed.

        keep: names of objects whose geometry flags (their own and their mesh datablock's) are
        to be ignored: the depsgraph flags an object and its mesh as changed when only its
        remap settings or its ramp texture did (the viewport knows those edits)."""
        by_data = {}
        for name, (data_name, _local) in self.meshes.items():
            by_data.setdefault(data_name, []).append(name)
        for u in updates:
            if not u.is_updated_geometry:
                continue
            idb = u.id
            orig = getattr(idb, "original", None) or idb
            kind = orig.bl_rna.identifier
            if kind == "Object":
                names = (orig.name,)
            elif kind in GEOMETRY_DATA:  # a mesh / curve datablock: every object using it
                names = by_data.get(orig.name_full, ())
            else:  # a scene, collection, node tree...: its objects report their own updates
                continue
            for name in names:
                if name in keep:
                    continue
                self.meshes.pop(name, None)
                self.generated.pop(name, None)
                # Placed triangles stay: they are re-placed when their LocalMesh is new.

    def _local(self, obj, owner, frame_cache: dict, warnings: list):
        """obj's LocalMesh (None: no mesh, or a damaged one). owner: the instancer's name when the
        instancer's node tree made obj's geometry, else None (a real object)."""
        name = obj.name
        data_ptr = obj.data.as_pointer() if obj.data is not None else 0
        if owner is None:
            hit = self.meshes.get(name)
            if hit is not None and hit[0] == _data_name(obj):
                return hit[1]
        else:
            data = obj.data
            shape = (len(data.vertices), len(data.polygons)) if obj.type == "MESH" else (-1, -1)
            hit = self.generated.get(owner, {}).get(data_ptr)
            if hit is not None and hit[:2] == shape:
                return hit[2]
        # Within one export, by address: objects and instances sharing a mesh read it once.
        key = ("MESH", data_ptr) if obj.type == "MESH" else (obj.type, obj.as_pointer(), data_ptr)
        if key not in frame_cache:
            frame_cache[key] = _read_local(obj, warnings)
            self.reads[name] += 1
        if owner is None:
            self.meshes[name] = (_data_name(obj), frame_cache[key])
        else:
            self.generated.setdefault(owner, {})[data_ptr] = shape + (frame_cache[key],)
        return frame_cache[key]

    def _place(self, key, name, local, matrix):
        """(positions, normals) (T, 3, 3) float32 of `local` placed with `matrix`; key: the
        placement's cache key (object name, or an instance's key)."""
        mkey = matrix.tobytes()
        t = local.triangle_count
        hit = self.placed.get(key)
        if hit is not None and hit[1] is local:
            if hit[0] == mkey:
                return hit[2], hit[3]
            # Moved: re-place into the same buffers (only this cache holds them; the scene
            # arrays are copies), fresh pages are slow.
            pos, nrm = hit[2], hit[3]
        else:
            pos = np.empty((t, 3, 3), np.float32)  # (T, 3, 3) world space
            nrm = np.empty((t, 3, 3), np.float32)  # (T, 3, 3) unit corner normals, world space
        place(local, matrix, pos, nrm)
        self.placements[name] += 1
        self.placed[key] = (mkey, local, pos, nrm)
        return pos, nrm

    def _forget_unseen(self, names: set, owners: set, placed: set) -> None:
        for gone in set(self.meshes) - names:
            del self.meshes[gone]
        for gone in set(self.generated) - owners:
            del self.generated[gone]
        for gone in set(self.placed) - placed:
            del self.placed[gone]

    def export(self, depsgraph, updates=None, need_camera: bool = True, keep=()):
        """Export an evaluated depsgraph; see export_scene. updates: the depsgraph's updates
        since the last export (`depsgraph.updates`), or None to read everything again.
        need_camera=False (the viewport brings its own camera): a scene without a camera
        exports with a default one instead of raising ExportError. keep: see tag."""
        if updates is None:
            self.clear()
        else:
            self.tag(updates, keep)
        return _export(depsgraph, self, need_camera)


def export_scene(depsgraph):
    """Export an evaluated depsgraph. Returns (native.scene.Scene, warnings: list[str]).

    Raises ExportError if the scene has no camera or a camera type we cannot render.
    """
    return SceneSync().export(depsgraph)


def _export(depsgraph, sync: SceneSync, need_camera: bool = True):
    warnings: list = []
    scene = depsgraph.scene_eval
    cam_obj = scene.camera
    if cam_obj is None and need_camera:
        raise ExportError(f"scene '{scene.name}' has no active camera: add a camera and make it the "
                          "scene camera (Scene Properties > Camera)")
    if need_camera:
        camera = convert_camera(cam_obj, warnings, ExportError)
    else:  # replaced by the viewport's camera
        camera = native_scene.Camera()
    width, height = render_resolution(scene.render)
    pixel_aspect = float(scene.render.pixel_aspect_x) / float(scene.render.pixel_aspect_y)

    materials = _Materials(warnings)
    materials.images.frame = scene.frame_current         # image sequences' current frame
    frame_cache: dict = {}
    remap_cache: dict = {}
    held_cache: dict = {}     # (object, instancer) -> _held_out
    lut_cache: dict = {}
    items = []  # (positions (T, 3, 3), normals (T, 3, 3), (T,) slot index, (S,) int32 slot -> material, object)
    objects = []
    lights = []
    seen, owners, placed = set(), set(), set()  # what this export used of the cache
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
        owner, place_key = None, obj.name
        if inst.is_instance:
            parent = inst.parent
            pname = parent.original.name if parent is not None else ""
            if parent is not None and obj.original == parent.original:
                owner = pname  # geometry the instancer's node tree made
                owners.add(pname)
            place_key = (pname, tuple(inst.persistent_id), obj.name)
        if owner is None:
            seen.add(obj.name)
        local = sync._local(obj, owner, frame_cache, warnings)
        if local is None:
            continue
        obj_key = obj.original.as_pointer() if obj.is_evaluated else obj.as_pointer()
        if obj_key not in remap_cache:
            remap_cache[obj_key] = _remap_for(obj)
        lut_key = (obj.as_pointer(), tuple(s.material.name_full if s.material else "" for s in obj.material_slots))
        if lut_key not in lut_cache:
            lut_cache[lut_key] = materials.lut(obj)
        held_key = (obj_key, inst.parent.original.as_pointer() if inst.is_instance and inst.parent else 0)
        if held_key not in held_cache:
            held_cache[held_key] = _held_out(inst, depsgraph.view_layer)
        objects.append(native_scene.Object(obj.name, remap_cache[obj_key], held_cache[held_key]))
        if local.triangle_count == 0:
            continue
        placed.add(place_key)
        matrix = np.array(inst.matrix_world, np.float64)
        pos, nrm = sync._place(place_key, obj.name, local, matrix)
        cols = {}
        if materials.varying(lut_cache[lut_key]):
            # The attributes its shader programs read (attributes.py), per mesh once per export.
            at = materials.attrs
            uses = materials.uses_of(lut_cache[lut_key])
            ckey = ("corners", obj.data.as_pointer() if obj.type == "MESH" else obj.as_pointer(), uses,
                    tuple(sorted(at.tangents)), at.needs_generated, at.needs_object, at.needs_object_normal,
                    at.needs_position)
            if ckey not in frame_cache:
                frame_cache[ckey] = _read_corners(obj, materials.attrs, warnings, uses)
            cols = place_corners(frame_cache[ckey], matrix)
        items.append((pos, nrm, local.mat_index, lut_cache[lut_key], len(objects) - 1, cols))
    sync._forget_unseen(seen, owners, placed)
    for kind in sorted(skipped_types):
        warnings.append(f"objects of type {kind} are not supported and were skipped")

    # Gather every instance into one set of scene arrays.
    total = sum(len(item[0]) for item in items)
    positions = np.empty((total, 3, 3), np.float32)  # (T, 3, 3) world space
    normals = np.empty((total, 3, 3), np.float32)  # (T, 3, 3) unit corner normals, world space
    material_id = np.empty(total, np.int32)  # (T,)
    object_id = np.empty(total, np.int32)  # (T,)
    start = 0
    for pos, nrm, mat_index, lut, oi, _cols in items:
        sl = slice(start, start + len(pos))
        positions[sl] = pos
        normals[sl] = nrm
        material_id[sl] = lut[np.clip(mat_index, 0, len(lut) - 1)]  # Cycles clamps the index
        object_id[sl] = oi
        start += len(pos)

    if not materials.list:
        materials.id_of(None)
    shading = None
    if any(needs_hit(p) for p in materials.programs):
        corner, layout = assemble([(it[5], len(it[0])) for it in items], materials.attrs, total)
        shading = ShadingData(materials.programs, materials.kinds, materials.images.store, corner, layout,
                              transparent_max=_transparent_max(scene),
                              mixes=np.array(materials.mixes, np.int64).reshape(-1, 2))
    world, world_map, world_filter, world_map_camera, world_map_frame = convert_world(scene.world, warnings)
    nscene = native_scene.Scene(shading=shading,
        positions=positions, normals=normals, material_id=material_id, object_id=object_id,
        materials=materials.list, objects=objects, lights=lights, camera=camera,
        world=world, world_map=world_map, world_filter=world_filter, world_map_camera=world_map_camera,
        world_map_frame=world_map_frame, width=width, height=height,
        pixel_aspect=pixel_aspect, film_transparent=bool(scene.render.film_transparent),
        film_transparent_glass=_transparent_glass(scene) if scene.render.film_transparent else None)
    return nscene, warnings
