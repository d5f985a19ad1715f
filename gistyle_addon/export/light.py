"""Blender lights -> native.scene.Light with Cycles' radiometry.

    color        light colour × energy × 2^exposure (× the blackbody colour when "Temperature"
                 is on), as Blender's BKE_light_color / BKE_light_power define the strength.
                 Area lights with "Normalize" off emit power × area (Cycles then does not divide
                 by the area), so we multiply by the area and keep native's normalised formula.
    matrix       object-to-world with the scale removed (the light looks down its local -Z).
    radius       point/spot "Radius" (shadow_soft_size); object scale ignored, as in Cycles.
    soft_falloff point/spot use_soft_falloff.
    spot_size, spot_blend, angle (sun), shape, size_x = size × scale.x, size_y = (size_y for
    RECTANGLE/ELLIPSE, else size) × scale.y.
    visible_camera  the object's Visibility > Camera (off by default for lights). Other ray
                 visibility switches are not supported (warning when one is off).

Mesh lights need nothing here: they are triangles with an emissive material.
"""
from __future__ import annotations

import math

import numpy as np

from native import scene as native_scene


def _normalized(matrix) -> np.ndarray:
    """(4, 4) float64 with unit-length axes: the scale removed, rotation and position kept."""
    m = np.array(matrix, np.float64)
    for k in range(3):
        n = np.linalg.norm(m[:3, k])
        if n > 0:
            m[:3, k] /= n
    return m


def _scale(matrix) -> np.ndarray:
    m = np.array(matrix, np.float64)
    return np.linalg.norm(m[:3, :3], axis=0)  # (3,) lengths of the x, y, z axes


def light_area(light, matrix) -> float:
    """Blender's BKE_light_area (the normalisation area of a light)."""
    if light.type == "AREA":
        s = _scale(matrix)
        sx = light.size * s[0]
        sy = (light.size_y if light.shape in ("RECTANGLE", "ELLIPSE") else light.size) * s[1]
        area = sx * sy
        return area * math.pi / 4 if light.shape in ("DISK", "ELLIPSE") else area
    if light.type in ("POINT", "SPOT"):
        r = light.shadow_soft_size
        return 4 * math.pi * r * r if r > 0 else 4.0
    if light.type == "SUN":
        a = light.angle / 2
        return math.pi * math.sin(a) ** 2 if a > 0 else 1.0
    return 1.0


def convert_light(obj, matrix, warnings: list):
    """One light instance (evaluated object + its world matrix) as a native Light, or None."""
    light = obj.data
    if light.type not in native_scene.LIGHT_TYPES:
        warnings.append(f"light '{obj.name}': type {light.type} is not supported and skipped")
        return None
    color = np.array(light.color[:3], np.float64)
    if getattr(light, "use_temperature", False):
        color = color * np.array(light.temperature_color[:3], np.float64)
    power = float(light.energy) * 2.0 ** float(getattr(light, "exposure", 0.0))
    strength = color * power
    if light.type == "AREA" and not getattr(light, "normalize", True):
        strength = strength * light_area(light, matrix)
    if getattr(light, "use_nodes", False) and light.node_tree is not None:
        warnings.append(f"light '{obj.name}': its node tree is ignored (only colour × strength is used)")
    if light.type == "AREA" and getattr(light, "spread", math.pi) < math.pi - 1e-6:
        warnings.append(f"light '{obj.name}': area light spread is not supported: rendered with 180°")
    cyc = getattr(light, "cycles", None)
    if cyc is not None and getattr(cyc, "is_portal", False):
        warnings.append(f"light '{obj.name}': portals are not supported and skipped")
        return None
    out = native_scene.Light(type=light.type, color=tuple(float(c) for c in strength),
                             matrix=_normalized(matrix), name=obj.name)
    if hasattr(out, "visible_camera"):
        out.visible_camera = bool(getattr(obj, "visible_camera", False))
    hidden = [kind for kind in ("diffuse", "glossy", "transmission", "shadow")
              if not getattr(obj, f"visible_{kind}", True)]
    if hidden:
        warnings.append(f"light '{obj.name}': ray visibility ({', '.join(hidden)} off) is not supported: "
                        "the light is seen by every ray and casts shadows")
    if light.type in ("POINT", "SPOT"):
        out.radius = float(light.shadow_soft_size)
        out.soft_falloff = bool(getattr(light, "use_soft_falloff", True))
        if light.type == "SPOT":
            out.spot_size = float(light.spot_size)
            out.spot_blend = float(light.spot_blend)
            s = _scale(matrix)
            if s.max() - s.min() > 1e-6 * s.max():
                warnings.append(f"light '{obj.name}': non-uniform scale of a spot light (elliptic cone) "
                                "is not supported: rendered round")
    elif light.type == "SUN":
        out.angle = float(light.angle)
    elif light.type == "AREA":
        s = _scale(matrix)
        out.shape = light.shape
        out.size_x = float(light.size * s[0])
        out.size_y = float((light.size_y if light.shape in ("RECTANGLE", "ELLIPSE") else light.size) * s[1])
    return out
