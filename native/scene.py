"""The scene model: plain numpy arrays and dataclasses, no bpy.

Data flows one way: an exporter (the Blender add-on, or a test building a scene by hand) fills a
`Scene`; integrators read it; nothing writes back. Everything here is in world space, metres,
Blender's conventions (right-handed, +Z up, camera looking down its local -Z).

A `Scene` saves to and loads from one `.npz` file (`save` / `load`) so an exported scene can be
rendered and benchmarked without Blender.
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field

import numpy as np

from .records import (AREA_SHAPES, DISTRIBUTIONS, GLOSSY_FRESNEL, LIGHT_TYPES, RAMP_LOOKUPS, SHEEN_DISTRIBUTIONS,  # noqa: F401
                      Camera, Light, Material, Object, Remap, SceneError)
from .scene_file import read_scene_file
from .validation import validate_scene


@dataclass
class Scene:
    """Everything an integrator needs, as plain data.

    positions:   (T, 3, 3) float32, triangle corner positions, world space.
    normals:     (T, 3, 3) float32, corner shading normals (unit), world space.
    material_id: (T,) int32, index into `materials`.
    object_id:   (T,) int32, index into `objects`.
    width, height: output resolution in pixels (after the render percentage).
    pixel_aspect: pixel aspect x / y.
    world:       RGB radiance of a constant world background (with a world_map: the map's mean).
    world_map:   (H, W, 3) float32 equirectangular radiance of a textured world, row 0 at the
                 bottom (native/envmap.py), or None; world_filter: "LINEAR" or "CLOSEST" between
                 its pixels; world_map_camera: the same shape, what camera rays see when that
                 differs (the world's Light Path), or None; world_map_frame: (3, 3) float64
                 rotation R, the maps' pixels hold the radiance along Rᵀ e for their direction e
                 (None: the identity).
    shading:     native.shading.hit.ShadingData: per-hit shader programs, images and per-corner
                 attributes (None: every material is constant).
    film_transparent: Blender's Film > Transparent: the world seen by camera paths (directly or
                 through transparent surfaces) is left out of the image and its alpha 0.
    film_transparent_glass: with film_transparent, Cycles' Film > Transparent Glass: its
                 Roughness Threshold r ∈ [0, 1] (glass transmission no rougher than r keeps the
                 camera path's transparent background), or None: off.
    """
    positions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3), np.float32))
    normals: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3), np.float32))
    material_id: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    object_id: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    materials: list = field(default_factory=list)
    objects: list = field(default_factory=list)
    lights: list = field(default_factory=list)
    camera: Camera = field(default_factory=Camera)
    world: tuple = (0.0, 0.0, 0.0)
    world_map: np.ndarray = None
    world_filter: str = "LINEAR"
    world_map_camera: np.ndarray = None
    world_map_frame: np.ndarray = None
    width: int = 64
    height: int = 64
    pixel_aspect: float = 1.0
    shading: object = None
    film_transparent: bool = False
    film_transparent_glass: float = None

    # -- construction helpers ------------------------------------------------------------------
    def add_mesh(self, positions, normals, material: int, obj: int) -> None:
        """Append triangles. positions, normals: (T, 3, 3); material/obj: indices."""
        positions = np.asarray(positions, np.float32).reshape(-1, 3, 3)
        normals = np.asarray(normals, np.float32).reshape(-1, 3, 3)
        for what, index in (("material", material), ("object", obj)):
            if not 0 <= int(index) <= np.iinfo(np.int32).max:   # np.full would wrap it silently
                raise SceneError(f"add_mesh: {what} index {index} is out of range")
        t = len(positions)
        self.positions = np.concatenate([self.positions, positions])
        self.normals = np.concatenate([self.normals, normals])
        self.material_id = np.concatenate([self.material_id, np.full(t, material, np.int32)])
        self.object_id = np.concatenate([self.object_id, np.full(t, obj, np.int32)])

    def add_object(self, name: str, remap: Remap | None = None) -> int:
        self.objects.append(Object(name, remap or Remap()))
        return len(self.objects) - 1

    def add_material(self, material: Material) -> int:
        self.materials.append(material)
        return len(self.materials) - 1

    @property
    def triangle_count(self) -> int:
        return int(len(self.positions))

    # -- validation ----------------------------------------------------------------------------
    def validate(self) -> list:
        """Check every input and repair what can be repaired. Returns a list of warnings.

        Raises SceneError, naming the offending object, material, light or field, for what cannot
        be rendered (native/validation.py lists every check). Never modifies the caller's data in
        place: repaired arrays, lists and records are new objects assigned to this Scene.
        """
        return validate_scene(self)

    # -- persistence -----------------------------------------------------------------------------
    def save(self, path) -> None:
        """Write the scene to one .npz file (arrays + a JSON header)."""
        arrays = {"positions": self.positions, "normals": self.normals,
                  "material_id": self.material_id, "object_id": self.object_id,
                  "camera_matrix": np.asarray(self.camera.matrix, np.float64)}
        header = {
            "version": FILE_VERSION, "world": list(map(float, self.world)), "width": self.width,
            "height": self.height, "pixel_aspect": self.pixel_aspect,
            "materials": [dataclasses.asdict(m) for m in self.materials],
            "objects": [], "lights": [],
            "camera": {k: v for k, v in dataclasses.asdict(self.camera).items() if k != "matrix"},
        }
        for i, o in enumerate(self.objects):
            arrays[f"ramp_{i}"] = np.asarray(o.remap.ramp, np.float32)
            rec = {k: v for k, v in dataclasses.asdict(o.remap).items() if k != "ramp"}
            header["objects"].append({"name": o.name, "remap": rec, **({"holdout": True} if o.holdout else {})})
        for i, light in enumerate(self.lights):
            arrays[f"light_matrix_{i}"] = np.asarray(light.matrix, np.float64)
            header["lights"].append({k: v for k, v in dataclasses.asdict(light).items() if k != "matrix"})
        if self.film_transparent:
            header["film_transparent"] = True
        if self.film_transparent_glass is not None:
            header["film_transparent_glass"] = float(self.film_transparent_glass)
        if self.world_map is not None:
            arrays["world_map"] = np.asarray(self.world_map, np.float32)
            header["world_filter"] = self.world_filter
            if self.world_map_frame is not None:
                arrays["world_map_frame"] = np.asarray(self.world_map_frame, np.float64)
            if self.world_map_camera is not None:
                arrays["world_map_camera"] = np.asarray(self.world_map_camera, np.float32)
        if self.shading is not None:
            from .shading.saved import to_arrays
            sh_arrays, header["shading"] = to_arrays(self.shading)
            arrays.update(sh_arrays)
        arrays["header"] = np.frombuffer(json.dumps(header, default=_json_default).encode(), np.uint8)
        np.savez_compressed(path, **arrays)

    @classmethod
    def load(cls, path) -> "Scene":
        """Read a scene file written by `save`.

        Raises SceneError (naming the file and what is wrong) for anything else: a missing or
        unreadable file, a truncated or corrupt archive, pickled data (never unpickled), missing
        entries, arrays of the wrong dtype or shape, a bad JSON header. The values themselves are
        checked by `validate` (render() calls it).
        """
        return read_scene_file(cls, path)


FILE_VERSION = 1


def _json_default(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.bool_):
        return bool(v)
    raise TypeError(type(v))
