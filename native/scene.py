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

    # -- construction helpers ------------------------------------------------------------------
    def add_mesh(self, positions, normals, material: int, obj: int) -> None:
        """Append triangles. positions, normals: (T, 3, 3); material/obj: indices."""
        positions = np.asarray(positions, np.float32).reshape(-1, 3, 3)
        normals = np.asarray(normals, np.float32).reshape(-1, 3, 3)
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
        """Check the scene and repair what can be repaired. Returns a list of warnings.

        Raises SceneError for what cannot be rendered at all. Never modifies the caller's
        arrays in place: repaired arrays are new arrays.
        """
        warnings = []
        if self.width < 1 or self.height < 1:
            raise SceneError(f"resolution {self.width}×{self.height} is empty")
        if self.positions.shape[1:] != (3, 3) or self.normals.shape != self.positions.shape:
            raise SceneError("positions and normals must both be (T, 3, 3)")
        if len(self.material_id) != len(self.positions) or len(self.object_id) != len(self.positions):
            raise SceneError("material_id and object_id must have one entry per triangle")
        if len(self.positions):
            if self.material_id.min() < 0 or self.material_id.max() >= max(len(self.materials), 1) \
                    or not self.materials:
                raise SceneError("a triangle refers to a material that does not exist")
            if self.object_id.min() < 0 or self.object_id.max() >= max(len(self.objects), 1) \
                    or not self.objects:
                raise SceneError("a triangle refers to an object that does not exist")
        # Drop triangles with non-finite corners or zero area.
        if len(self.positions):
            p = self.positions.astype(np.float64)
            finite = np.isfinite(p).all(axis=(1, 2))
            area2 = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
            keep = finite & (area2 > 1e-14)
            bad = int((~keep).sum())
            if bad:
                warnings.append(f"{bad} degenerate or non-finite triangles were skipped")
                self.positions = self.positions[keep]
                self.normals = self.normals[keep]
                self.material_id = self.material_id[keep]
                self.object_id = self.object_id[keep]
            # Replace missing or non-finite shading normals by the geometric normal.
            n = self.normals.astype(np.float64)
            ln = np.linalg.norm(n, axis=2)
            badn = ~np.isfinite(ln) | (ln < 1e-8)
            if badn.any():
                p = self.positions.astype(np.float64)
                ng = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
                ng /= np.linalg.norm(ng, axis=1, keepdims=True)
                n = np.where(badn[..., None], ng[:, None, :], n)
                ln = np.linalg.norm(n, axis=2)
                warnings.append(f"{int(badn.sum())} missing shading normals replaced")
            self.normals = (n / ln[..., None]).astype(np.float32)
        for obj in self.objects:
            r = obj.remap
            if r.enabled:
                ramp = np.asarray(r.ramp, np.float32).reshape(-1, 3)
                if len(ramp) == 0:
                    raise SceneError(f"object '{obj.name}': its colour ramp is empty")
                if not np.isfinite(ramp).all():
                    raise SceneError(f"object '{obj.name}': its colour ramp has non-finite colours")
                if len(ramp) == 1:
                    ramp = np.repeat(ramp, 2, axis=0)
                r.ramp = ramp
                if r.lookup not in RAMP_LOOKUPS:
                    raise SceneError(f"object '{obj.name}': unknown ramp lookup '{r.lookup}'")
                if not (np.isfinite(r.y_min) and np.isfinite(r.y_max) and np.isfinite(r.w_min)):
                    raise SceneError(f"object '{obj.name}': y_min, y_max and w_min must be finite")
                if r.y_max < r.y_min:
                    raise SceneError(f"object '{obj.name}': y_max ({r.y_max}) is below y_min ({r.y_min})")
                if r.y_max == r.y_min:
                    warnings.append(f"object '{obj.name}': y_min equals y_max, the ramp becomes a step at y_min")
        for light in self.lights:
            if light.type not in LIGHT_TYPES:
                raise SceneError(f"light '{light.name}': unknown type '{light.type}'")
            if light.type == "AREA" and light.shape not in AREA_SHAPES:
                raise SceneError(f"light '{light.name}': unknown area shape '{light.shape}'")
            if not np.isfinite(np.asarray(light.color, float)).all() or np.min(light.color) < 0:
                raise SceneError(f"light '{light.name}': its strength must be finite and non-negative")
        for m in self.materials:
            if m.glossy_fresnel not in GLOSSY_FRESNEL:
                raise SceneError(f"material '{m.name}': unknown glossy_fresnel '{m.glossy_fresnel}'")
            for d in (m.glossy_distribution, m.glass_distribution):
                if d not in DISTRIBUTIONS:
                    raise SceneError(f"material '{m.name}': unknown microfacet distribution '{d}'")
        return warnings

    # -- persistence -----------------------------------------------------------------------------
    def save(self, path) -> None:
        """Write the scene to one .npz file (arrays + a JSON header)."""
        arrays = {"positions": self.positions, "normals": self.normals,
                  "material_id": self.material_id, "object_id": self.object_id,
                  "camera_matrix": np.asarray(self.camera.matrix, np.float64)}
        header = {
            "version": 1, "world": list(map(float, self.world)), "width": self.width,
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
        arrays["header"] = np.frombuffer(json.dumps(header, default=_json_default).encode(), np.uint8)
        np.savez_compressed(path, **arrays)

    @classmethod
    def load(cls, path) -> "Scene":
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(bytes(z["header"]).decode())
            scene = cls(positions=z["positions"].astype(np.float32), normals=z["normals"].astype(np.float32),
                        material_id=z["material_id"].astype(np.int32), object_id=z["object_id"].astype(np.int32),
                        world=tuple(header["world"]), width=int(header["width"]),
                        height=int(header["height"]), pixel_aspect=float(header["pixel_aspect"]))
            scene.materials = [Material(**{k: tuple(v) if isinstance(v, list) else v for k, v in m.items()})
                               for m in header["materials"]]
            scene.objects = [Object(o["name"], Remap(ramp=z[f"ramp_{i}"], **o["remap"]))
                             for i, o in enumerate(header["objects"])]
            scene.lights = [Light(matrix=z[f"light_matrix_{i}"], **{k: tuple(v) if isinstance(v, list) else v
                                                                     for k, v in lt.items()})
                            for i, lt in enumerate(header["lights"])]
            scene.camera = Camera(matrix=z["camera_matrix"], **header["camera"])
        return scene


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
