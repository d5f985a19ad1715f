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

# Light types (the `Light.type` field).
LIGHT_TYPES = ("POINT", "SPOT", "SUN", "AREA")
# Area light shapes, as Blender names them.
AREA_SHAPES = ("SQUARE", "RECTANGLE", "DISK", "ELLIPSE")
# Ramp table look-up modes: LINEAR interpolates between table entries, CONSTANT returns the
# nearest entry (a table sampled from a constant-interpolation ColorRamp keeps exact colours).
RAMP_LOOKUPS = ("LINEAR", "CONSTANT")


@dataclass
class Remap:
    """The remap record of one object (paper §3, §4.1).

    enabled:  the object is a remapping object.
    ramp:     (K, 3) float32, the 1D texture t sampled at u = k / (K - 1), linear RGB.
    lookup:   "LINEAR" or "CONSTANT" (see RAMP_LOOKUPS).
    y_min, y_max: the interval of Eq. 2.
    w_min:    the minimum weight of Eq. 1.
    """
    enabled: bool = False
    ramp: np.ndarray = field(default_factory=lambda: np.array([[0, 0, 0], [1, 1, 1]], np.float32))
    lookup: str = "LINEAR"
    y_min: float = 0.0
    y_max: float = 1.0
    w_min: float = 0.0


@dataclass
class Object:
    """One object: a name (for messages and per-object passes) and its remap record."""
    name: str
    remap: Remap = field(default_factory=Remap)


@dataclass
class Material:
    """A material as a fixed set of weighted lobes (the Principled subset of the design card).

    Every node setup the exporter understands is reduced to these slots; the BSDF module
    evaluates them all vectorised (see native/bsdfs.py for the exact formulas).

    diffuse:        RGB weight of a Lambert lobe (f = diffuse / π).
    diffuse_roughness: Oren–Nayar roughness σ ∈ [0, 1] of the diffuse lobe (Cycles' energy-
                    preserving Oren–Nayar, native/kernels/bsdf.py; 0: Lambert).
    glossy:         RGB weight of a GGX reflection lobe.
    glossy_alpha:   GGX α = roughness² (below ALPHA_MIRROR it is a perfect mirror).
    glossy_fresnel: "NONE" (Glossy BSDF: weight as given), "DIELECTRIC" (Principled specular
                    layer: weighted by dielectric Fresnel at `ior`, and the diffuse lobe beneath
                    it by 1 - F), or "CONDUCTOR" (metallic: F82-tint Fresnel with F0 = `glossy`).
    glossy_f82_tint: RGB F82 tint of the "CONDUCTOR" Fresnel (Principled Specular Tint; white:
                    Schlick's Fresnel).
    glossy_distribution, glass_distribution: "GGX" (single scattering) or "MULTI_GGX" (Blender's
                    Multiscatter GGX: Cycles' energy compensation, native/albedo.py).
    glossy_ms_color, glass_ms_color: RGB colour whose inter-reflections Multiscatter GGX darkens
                    (Cycles' F_ss: the Glossy or Glass BSDF's Color, the Principled transmission
                    tint), without the lobe's mix weight; None: the lobe's weight (clamped to 1).
    glass:          RGB tint of a dielectric lobe (reflection + refraction by exact Fresnel).
    glass_alpha:    its GGX α (below ALPHA_MIRROR: smooth glass).
    ior:            index of refraction for glass and the dielectric specular layer.
    emission:       emitted radiance, RGB (colour × strength); two-sided.
    coat:           weight of a clear coat over every other lobe (Principled Coat: a GGX
                    dielectric reflection of α coat_alpha and IOR coat_ior, Multiscatter-compensated;
                    the lobes beneath lose its albedo and are tinted by coat_tint along the
                    refracted path, as Cycles layers them).
    """
    name: str = "Material"
    diffuse: tuple = (0.8, 0.8, 0.8)
    diffuse_roughness: float = 0.0
    glossy: tuple = (0.0, 0.0, 0.0)
    glossy_alpha: float = 0.0
    glossy_fresnel: str = "NONE"
    glossy_f82_tint: tuple = (1.0, 1.0, 1.0)
    glossy_distribution: str = "GGX"
    glossy_ms_color: tuple = None
    glass: tuple = (0.0, 0.0, 0.0)
    glass_alpha: float = 0.0
    glass_distribution: str = "GGX"
    glass_ms_color: tuple = None
    ior: float = 1.45
    emission: tuple = (0.0, 0.0, 0.0)
    coat: float = 0.0
    coat_alpha: float = 0.0
    coat_ior: float = 1.5
    coat_tint: tuple = (1.0, 1.0, 1.0)


GLOSSY_FRESNEL = ("NONE", "DIELECTRIC", "CONDUCTOR")
DISTRIBUTIONS = ("GGX", "MULTI_GGX")


@dataclass
class Light:
    """A Blender light with Cycles' radiometry (../shared/notes/cycles-conventions.md).

    type:      "POINT", "SPOT", "SUN" or "AREA".
    color:     RGB, light colour × energy (W for point/spot/area, W/m² for sun).
    matrix:    (4, 4) float64 object-to-world matrix with scale removed for area lights
               (their size carries the scale); the light looks down its local -Z.
    radius:    point/spot radius (m); 0 makes a delta light.
    soft_falloff: point/spot: Cycles' soft falloff (a disk facing the shading point).
    spot_size, spot_blend: spot cone angle (radians) and blend.
    angle:     sun angular diameter (radians); 0 makes a delta light.
    shape, size_x, size_y: area light shape and size (object scale included).
    visible_camera: the light's shape is seen by camera rays (Blender's Object > Visibility >
               Camera, off by default for lights); reflections and refractions always see it.
    """
    type: str = "POINT"
    color: tuple = (10.0, 10.0, 10.0)
    matrix: np.ndarray = field(default_factory=lambda: np.eye(4))
    radius: float = 0.0
    soft_falloff: bool = False
    spot_size: float = np.pi / 4
    spot_blend: float = 0.15
    angle: float = 0.0
    shape: str = "SQUARE"
    size_x: float = 1.0
    size_y: float = 1.0
    name: str = "Light"
    visible_camera: bool = False


@dataclass
class Camera:
    """A Blender camera. matrix: (4, 4) float64 camera-to-world (unit scale).

    type: "PERSP" or "ORTHO"; lens and sensor sizes in mm; sensor_fit "AUTO", "HORIZONTAL",
    "VERTICAL"; shift_x/shift_y in units of the fitted sensor size; ortho_scale in metres.
    """
    matrix: np.ndarray = field(default_factory=lambda: np.eye(4))
    type: str = "PERSP"
    lens: float = 50.0
    sensor_width: float = 36.0
    sensor_height: float = 24.0
    sensor_fit: str = "AUTO"
    shift_x: float = 0.0
    shift_y: float = 0.0
    ortho_scale: float = 7.0
    clip_start: float = 0.1
    clip_end: float = 1000.0


@dataclass
class Scene:
    """Everything an integrator needs, as plain data.

    positions:   (T, 3, 3) float32, triangle corner positions, world space.
    normals:     (T, 3, 3) float32, corner shading normals (unit), world space.
    material_id: (T,) int32, index into `materials`.
    object_id:   (T,) int32, index into `objects`.
    width, height: output resolution in pixels (after the render percentage).
    pixel_aspect: pixel aspect x / y.
    world:       RGB radiance of a constant world background.
    shading:     native.shading.hit.ShadingData: per-hit shader programs, images and per-corner
                 attributes (None: every material is constant).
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
    width: int = 64
    height: int = 64
    pixel_aspect: float = 1.0
    shading: object = None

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
        from .validation import validate_scene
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
            header["objects"].append({"name": o.name, "remap": rec})
        for i, light in enumerate(self.lights):
            arrays[f"light_matrix_{i}"] = np.asarray(light.matrix, np.float64)
            header["lights"].append({k: v for k, v in dataclasses.asdict(light).items() if k != "matrix"})
        if self.shading is not None:
            from .shading.hit import to_arrays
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
        from .validation import read_scene_file
        return read_scene_file(cls, path)


FILE_VERSION = 1


class SceneError(ValueError):
    """A scene that cannot be rendered; the message is meant for the user."""


def _json_default(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.bool_):
        return bool(v)
    raise TypeError(type(v))
