"""The records a Scene holds: camera, lights, materials, objects and their remap records, the
vocabularies of their string fields, and SceneError.

A leaf below native/scene.py (the container), native/validation.py (the checks) and
native/scene_file.py (the reader), which all read these records; native.scene re-exports every
name here.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


class SceneError(ValueError):
    """A scene that cannot be rendered; the message is meant for the user."""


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
    """One object: a name (for messages and per-object passes), its remap record, and holdout:
    Blender's Object Visibility > Holdout or a Holdout collection of the view layer (a camera path
    that reaches it ends there, its alpha taken off: kernels/holdout.py)."""
    name: str
    remap: Remap = field(default_factory=Remap)
    holdout: bool = False


@dataclass
class Material:
    """A material as a fixed set of weighted lobes (the Principled subset of the design card).

    Every node setup the exporter understands is reduced to these slots; the BSDF module
    evaluates them all vectorised (see native/bsdfs.py for the exact formulas).

    diffuse:        RGB weight of a Lambert lobe (f = diffuse / π).
    diffuse_roughness: Oren–Nayar roughness σ ∈ [0, 1] of the diffuse lobe (Cycles' energy-
                    preserving Oren–Nayar, native/kernels/diffuse.py; 0: Lambert).
    glossy:         RGB weight of a GGX reflection lobe.
    glossy_alpha:   GGX α = roughness² (below ALPHA_MIRROR it is a perfect mirror).
    glossy_fresnel: "NONE" (Glossy BSDF: weight as given), "DIELECTRIC" (Principled specular
                    layer: weighted by dielectric Fresnel at `ior`, and the diffuse lobe beneath
                    it by 1 - F), or "CONDUCTOR" (metallic: F82-tint Fresnel with F0 = `glossy`).
    glossy_aspect:  anisotropy of the glossy lobe: α along the tangent α / aspect, along the
                    bitangent α · aspect (1: isotropic; the product stays α², so the Multiscatter
                    tables of α hold, as Cycles reads them at √(αx αy)). The tangent comes with the
                    hit (bsdf.orient_lobes_at); without one the lobe is isotropic.
    glossy_rotation: rotation of that tangent about the normal, in turns (Blender's Rotation).
    glossy_f82_tint: RGB F82 tint of the "CONDUCTOR" Fresnel (Principled Specular Tint; white:
                    Schlick's Fresnel).
    glossy_distribution, glass_distribution: "GGX" (single scattering) or "MULTI_GGX" (Blender's
                    Multiscatter GGX: Cycles' energy compensation, native/albedo.py).
    glossy_ms_color, glass_ms_color: RGB colour whose inter-reflections Multiscatter GGX darkens
                    (Cycles' F_ss: the Glossy or Glass BSDF's Color, the Principled transmission
                    tint), without the lobe's mix weight; None: the lobe's weight (clamped to 1).
    glass:          RGB tint of a dielectric lobe (reflection + refraction by exact Fresnel).
    glass_reflect:  RGB tint of its reflection alone (None: glass, as Cycles' Glass BSDF; its
                    Principled transmission reflects white and tints only the refraction).
    glass_alpha:    its GGX α (below ALPHA_MIRROR: smooth glass).
    ior:            index of refraction for glass and the dielectric specular layer.
    emission:       emitted radiance, RGB (colour × strength); two-sided.
    coat:           weight of a clear coat over every other lobe (Principled Coat: a GGX
                    dielectric reflection of α coat_alpha and IOR coat_ior, Multiscatter-compensated;
                    the lobes beneath lose its albedo and are tinted by coat_tint along the
                    refracted path, as Cycles layers them).
    sheen:          RGB colour of a sheen over every other lobe, the coat included (Principled Sheen
                    Weight × Sheen Tint, Cycles' microfiber sheen, native/kernels/sheen.py); the
                    lobes beneath lose the largest channel of its albedo.
    sheen_roughness: its roughness ∈ [0, 1].
    sheen_layered:  True: the Principled's layer (what is beneath loses the sheen's albedo); False:
                    a Sheen BSDF node's lobe, added to the others.
    holdout:        weight ∈ [0, 1] of a Holdout closure (its Mix Shader factor): where a camera
                    path sees the surface the pixel's alpha falls by holdout × throughput
                    (kernels/holdout.py); no light leaves that part.
    sheen_distribution: "MICROFIBER" (Cycles' microfiber LTC) or "ASHIKHMIN" (the Sheen BSDF's
                    Ashikhmin velvet, σ = sheen_roughness; native/kernels/sheen.py).
    """
    name: str = "Material"
    diffuse: tuple = (0.8, 0.8, 0.8)
    diffuse_roughness: float = 0.0
    glossy: tuple = (0.0, 0.0, 0.0)
    glossy_alpha: float = 0.0
    glossy_fresnel: str = "NONE"
    glossy_aspect: float = 1.0
    glossy_rotation: float = 0.0
    glossy_f82_tint: tuple = (1.0, 1.0, 1.0)
    glossy_distribution: str = "GGX"
    glossy_ms_color: tuple = None
    glass: tuple = (0.0, 0.0, 0.0)
    glass_alpha: float = 0.0
    glass_distribution: str = "GGX"
    glass_ms_color: tuple = None
    glass_reflect: tuple = None
    ior: float = 1.45
    emission: tuple = (0.0, 0.0, 0.0)
    coat: float = 0.0
    coat_alpha: float = 0.0
    coat_ior: float = 1.5
    coat_tint: tuple = (1.0, 1.0, 1.0)
    sheen: tuple = (0.0, 0.0, 0.0)
    sheen_roughness: float = 0.5
    sheen_layered: bool = True
    holdout: float = 0.0
    sheen_distribution: str = "MICROFIBER"


GLOSSY_FRESNEL = ("NONE", "DIELECTRIC", "CONDUCTOR")
DISTRIBUTIONS = ("GGX", "MULTI_GGX")
SHEEN_DISTRIBUTIONS = ("MICROFIBER", "ASHIKHMIN")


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
