"""Scene checks: every input of a Scene (native/scene.py); reading a scene file is
native/scene_file.py.

Reads only the records (native/records.py): Scene itself reaches here as an argument.

    validate_scene(scene) -> warnings      what Scene.validate runs (render() calls it on a copy)

One error family: whatever cannot be rendered raises SceneError with a message that names the
object, material, light or field and says what is wrong; what can be repaired is repaired on
new arrays / records (never in place) and reported as a warning. Nothing non-finite gets
through silently:

    resolution      width, height integers in [1, MAX_RESOLUTION]; pixel_aspect finite > 0
    camera          type, sensor fit; matrix (4, 4) finite with no zero-length axis (a zero
                    scale has no view direction); lens, sensor sizes, ortho scale finite > 0;
                    shift finite; clip start finite >= 0; clip end not NaN
    world           RGB finite >= 0; a world map (H, W, 3) real numbers, H, W >= 1, filter LINEAR
                    or CLOSEST. Repaired: its non-finite or negative values become 0 (warning)
    triangles       positions, normals (T, 3, 3) real numbers; material_id, object_id (T,)
                    integers indexing existing materials / objects (checked before any cast, so
                    an int64 id cannot wrap to a valid int32 one). Repaired: triangles with a
                    non-finite corner or zero area are dropped, missing or non-finite shading
                    normals become the geometric normal (warnings name the objects)
    materials       RGB weights (diffuse, glossy, glass, emission) finite >= 0; glossy and glass
                    alpha finite >= 0; ior finite > 0; glossy_fresnel one of GLOSSY_FRESNEL
    remap records   enabled: ramp (K, 3) finite, K >= 1 (one stop is repeated), lookup one of
                    RAMP_LOOKUPS, y_min <= y_max and w_min finite. Disabled: never read, so a
                    broken one is replaced by the default record (warning)
    lights          type, area shape; strength RGB finite >= 0; matrix (4, 4) finite; radius,
                    angle, size finite >= 0; spot size, blend finite. Repaired: a spot, sun or
                    area light whose matrix has a zero-length axis (no direction) is skipped
"""
from __future__ import annotations

import dataclasses
import math
import numbers

import numpy as np

from .records import (AREA_SHAPES, DISTRIBUTIONS, GLOSSY_FRESNEL, LIGHT_TYPES, RAMP_LOOKUPS, SHEEN_DISTRIBUTIONS,
                      Camera, Light, Material, Object, Remap, SceneError)

MAX_RESOLUTION = 65536          # Blender's largest resolution_x / resolution_y
CAMERA_TYPES = ("PERSP", "ORTHO")
SENSOR_FITS = ("AUTO", "HORIZONTAL", "VERTICAL")
_AXIS_MIN = 1e-12               # shorter matrix axes count as a zero scale


# -- scalar and array checks ---------------------------------------------------------------------

def _number(value, what: str, lo=None, lo_open=False, hi=None) -> float:
    """value as a float, finite and within [lo, hi] (lo excluded if lo_open); else SceneError."""
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        raise SceneError(f"{what} must be a number, got {value!r}") from None
    bad = not math.isfinite(v) or (lo is not None and (v <= lo if lo_open else v < lo)) \
        or (hi is not None and v > hi)
    if bad:
        rng = ""
        if lo is not None:
            rng = f" above {lo}" if lo_open else f" of at least {lo}"
        if hi is not None:
            rng += f" and at most {hi}" if rng else f" of at most {hi}"
        raise SceneError(f"{what} must be a finite number{rng}, got {value!r}")
    return v


def _rgb(value, what: str) -> tuple:
    """Three finite non-negative numbers; else SceneError naming `what`."""
    try:
        a = np.asarray(value, np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise SceneError(f"{what} must be three numbers, got {value!r}") from None
    if a.shape != (3,):
        raise SceneError(f"{what} must be three numbers (RGB), got {value!r}")
    if not np.isfinite(a).all() or (a < 0).any():
        raise SceneError(f"{what} must be finite and non-negative, got {tuple(a.tolist())}")
    return tuple(a.tolist())


def _check_world_map(s, warnings: list) -> None:
    if getattr(s, "world_map", None) is None:
        if getattr(s, "world_map_camera", None) is not None:
            raise SceneError("the world has a camera map but no world map")
        return
    if s.world_filter not in ("LINEAR", "CLOSEST"):
        raise SceneError(f"the world map's filter must be LINEAR or CLOSEST, got {s.world_filter!r}")
    for attr, what in (("world_map", "the world map"), ("world_map_camera", "the world's camera map")):
        wm = getattr(s, attr, None)
        if wm is None:
            continue
        try:
            a = np.asarray(wm, np.float32)
        except (TypeError, ValueError):
            raise SceneError(f"{what} must be an (H, W, 3) array of numbers") from None
        if a.ndim != 3 or a.shape[2] != 3 or a.shape[0] < 1 or a.shape[1] < 1:
            raise SceneError(f"{what} must have shape (H, W, 3) with H, W >= 1, got {a.shape}")
        if attr == "world_map_camera" and a.shape != s.world_map.shape:
            raise SceneError(f"{what} must have the world map's shape {s.world_map.shape}, got {a.shape}")
        bad = ~np.isfinite(a) | (a < 0)
        if bad.any():
            warnings.append(f"{what} has {int(bad.sum())} non-finite or negative values: they read as 0")
            a = np.where(bad, np.float32(0), a)
        setattr(s, attr, np.ascontiguousarray(a))
    fr = getattr(s, "world_map_frame", None)
    if fr is not None:
        try:
            R = np.asarray(fr, np.float64)
        except (TypeError, ValueError):
            raise SceneError("the world map's frame must be a (3, 3) rotation") from None
        if R.shape != (3, 3) or not np.isfinite(R).all() or not np.allclose(R @ R.T, np.eye(3), atol=1e-6) \
                or np.linalg.det(R) <= 0:
            raise SceneError("the world map's frame must be a (3, 3) rotation")
        s.world_map_frame = np.ascontiguousarray(R)


def _matrix(value, what: str) -> np.ndarray:
    """(4, 4) float64 with finite entries; else SceneError."""
    try:
        m = np.asarray(value, np.float64)
    except (TypeError, ValueError):
        raise SceneError(f"{what} must be a 4×4 matrix of numbers") from None
    if m.shape != (4, 4):
        raise SceneError(f"{what} must be a 4×4 matrix, got shape {m.shape}")
    if not np.isfinite(m).all():
        raise SceneError(f"{what} has non-finite entries")
    return m


def _zero_axis(m: np.ndarray) -> bool:
    return bool((np.linalg.norm(m[:3, :3], axis=0) < _AXIS_MIN).any())


def _array(value, what: str, kinds: str, tail: tuple, kind_text: str) -> np.ndarray:
    """An array of dtype kind in `kinds` and shape (N,) + tail; else SceneError."""
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):
        raise SceneError(f"{what} is not an array") from None
    if a.dtype.kind not in kinds:
        raise SceneError(f"{what} must hold {kind_text}, got dtype {a.dtype}")
    if a.ndim != 1 + len(tail) or a.shape[1:] != tail:
        want = "(N" + "".join(f", {t}" for t in tail) + ")"
        raise SceneError(f"{what} must have shape {want}, got {a.shape}")
    return a


def _int(value, what: str, lo: int, hi: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral, np.integer)):
        raise SceneError(f"{what} must be an integer, got {value!r}")
    v = int(value)
    if not lo <= v <= hi:
        raise SceneError(f"{what} must be between {lo} and {hi}, got {v}")
    return v


def _names(objects, ids) -> str:
    """'A', 'B' for the object ids in `ids` (at most 5 named)."""
    names = sorted({objects[int(i)].name for i in np.unique(ids)})
    more = f" and {len(names) - 5} more" if len(names) > 5 else ""
    return ", ".join(f"'{n}'" for n in names[:5]) + more


# -- the scene -------------------------------------------------------------------------------------

def validate_scene(s) -> list:
    """Check and repair Scene `s` (see the module docstring). Returns warnings; raises SceneError."""
    warnings = []
    s.width = _int(s.width, "the resolution width", 1, MAX_RESOLUTION)
    s.height = _int(s.height, "the resolution height", 1, MAX_RESOLUTION)
    s.pixel_aspect = _number(s.pixel_aspect, "the pixel aspect", lo=0.0, lo_open=True)
    if getattr(s, "film_transparent_glass", None) is not None:
        s.film_transparent_glass = _number(s.film_transparent_glass, "Film > Transparent Glass's roughness threshold",
                                           lo=0.0, hi=1.0)
    _check_camera(s.camera)
    s.world = _rgb(s.world, "the world colour")
    _check_world_map(s, warnings)
    _check_materials(s.materials)
    s.objects = _checked_objects(s.objects, warnings)
    _check_triangles(s, warnings)
    s.lights = _checked_lights(s.lights, warnings)
    return warnings


def _check_camera(cam) -> None:
    if not isinstance(cam, Camera):
        raise SceneError(f"the camera must be a native.Camera, got {type(cam).__name__}")
    m = _matrix(cam.matrix, "the camera matrix")
    if _zero_axis(m):
        raise SceneError("the camera has a zero scale (an axis of its matrix has length 0), so it has no "
                         "view direction: give the camera object a non-zero scale")
    if cam.type not in CAMERA_TYPES:
        raise SceneError(f"camera type '{cam.type}' is not supported (use one of {', '.join(CAMERA_TYPES)})")
    if cam.sensor_fit not in SENSOR_FITS:
        raise SceneError(f"camera sensor fit '{cam.sensor_fit}' is unknown (use one of {', '.join(SENSOR_FITS)})")
    _number(cam.lens, "the camera focal length (mm)", lo=0.0, lo_open=True)
    _number(cam.sensor_width, "the camera sensor width (mm)", lo=0.0, lo_open=True)
    _number(cam.sensor_height, "the camera sensor height (mm)", lo=0.0, lo_open=True)
    _number(cam.ortho_scale, "the camera orthographic scale", lo=0.0, lo_open=True)
    _number(cam.shift_x, "the camera shift x")
    _number(cam.shift_y, "the camera shift y")
    _number(cam.clip_start, "the camera clip start", lo=0.0)
    try:
        if math.isnan(float(cam.clip_end)):
            raise SceneError("the camera clip end is NaN")
    except (TypeError, ValueError):
        raise SceneError(f"the camera clip end must be a number, got {cam.clip_end!r}") from None


def _check_materials(materials) -> None:
    for i, m in enumerate(materials):
        if not isinstance(m, Material):
            raise SceneError(f"material {i} must be a native.Material, got {type(m).__name__}")
        what = f"material '{m.name}'"
        for name in ("diffuse", "glossy", "glass", "emission"):
            _rgb(getattr(m, name), f"{what}: {name}")
        _number(m.glossy_alpha, f"{what}: glossy roughness α", lo=0.0)
        _number(m.glass_alpha, f"{what}: glass roughness α", lo=0.0)
        _number(m.ior, f"{what}: IOR", lo=0.0, lo_open=True)
        if m.glossy_fresnel not in GLOSSY_FRESNEL:
            raise SceneError(f"{what}: unknown glossy_fresnel '{m.glossy_fresnel}'")
        for d in (m.glossy_distribution, m.glass_distribution):
            if d not in DISTRIBUTIONS:
                raise SceneError(f"{what}: unknown microfacet distribution '{d}'")
        if m.sheen_distribution not in SHEEN_DISTRIBUTIONS:
            raise SceneError(f"{what}: unknown sheen distribution '{m.sheen_distribution}'")
        _number(m.diffuse_roughness, f"{what}: diffuse roughness", lo=0.0)
        _number(m.coat, f"{what}: coat weight", lo=0.0)
        _number(m.coat_alpha, f"{what}: coat roughness α", lo=0.0)
        _number(m.coat_ior, f"{what}: coat IOR", lo=0.0, lo_open=True)
        _number(m.sheen_roughness, f"{what}: sheen roughness", lo=0.0)
        _number(m.holdout, f"{what}: holdout weight", lo=0.0)
        for name in ("glossy_f82_tint", "coat_tint", "sheen") + tuple(
                n for n in ("glossy_ms_color", "glass_ms_color", "glass_reflect") if getattr(m, n) is not None):
            _rgb(getattr(m, name), f"{what}: {name}")


def _checked_remap(obj) -> Remap:
    """obj's remap record checked (raises SceneError), one-stop ramps doubled: a new Remap if changed."""
    r = obj.remap
    what = f"object '{obj.name}'"
    try:
        ramp = np.asarray(r.ramp, np.float32)
    except (TypeError, ValueError):
        raise SceneError(f"{what}: its colour ramp is not an array of numbers") from None
    if ramp.size == 0:
        raise SceneError(f"{what}: its colour ramp is empty")
    if ramp.ndim != 2 or ramp.shape[1] != 3:
        if ramp.size % 3:
            raise SceneError(f"{what}: its colour ramp must be (K, 3) RGB, got shape {ramp.shape}")
        ramp = ramp.reshape(-1, 3)
    if not np.isfinite(ramp).all():
        raise SceneError(f"{what}: its colour ramp has non-finite colours")
    if len(ramp) == 1:
        ramp = np.repeat(ramp, 2, axis=0)
    if r.lookup not in RAMP_LOOKUPS:
        raise SceneError(f"{what}: unknown ramp lookup '{r.lookup}'")
    y_min = _number(r.y_min, f"{what}: y_min")
    y_max = _number(r.y_max, f"{what}: y_max")
    w_min = _number(r.w_min, f"{what}: w_min")
    if y_max < y_min:
        raise SceneError(f"{what}: y_max ({y_max}) is below y_min ({y_min})")
    return dataclasses.replace(r, enabled=bool(r.enabled), ramp=ramp, y_min=y_min, y_max=y_max, w_min=w_min)


def _checked_objects(objects, warnings) -> list:
    out = []
    for i, obj in enumerate(objects):
        if not isinstance(obj, Object) or not isinstance(obj.remap, Remap):
            raise SceneError(f"object {i} must be a native.Object with a native.Remap record")
        if obj.remap.enabled:
            remap = _checked_remap(obj)
            if remap.y_max == remap.y_min:
                warnings.append(f"object '{obj.name}': y_min equals y_max, the ramp becomes a step at y_min")
        else:
            try:
                remap = _checked_remap(obj)
            except SceneError as e:  # never read: the default record, and say so
                warnings.append(f"{e} (remapping is off for it: its record was reset)")
                remap = Remap(enabled=False)
        out.append(dataclasses.replace(obj, remap=remap, holdout=bool(obj.holdout)))
    return out


def _check_triangles(s, warnings) -> None:
    positions = _array(s.positions, "positions", "fiu", (3, 3), "real numbers")
    normals = _array(s.normals, "normals", "fiu", (3, 3), "real numbers")
    material_id = _array(s.material_id, "material_id", "iu", (), "integers")
    object_id = _array(s.object_id, "object_id", "iu", (), "integers")
    T = len(positions)
    if len(normals) != T or len(material_id) != T or len(object_id) != T:
        raise SceneError(f"positions ({T}), normals ({len(normals)}), material_id ({len(material_id)}) and "
                         f"object_id ({len(object_id)}) must have one entry per triangle")
    if T:
        # Range checks on the values as given: a cast to int32 first could wrap 2^32 to 0.
        if not s.materials or material_id.min() < 0 or material_id.max() >= len(s.materials):
            raise SceneError(f"a triangle refers to a material that does not exist (material_id from "
                             f"{material_id.min()} to {material_id.max()}, {len(s.materials)} materials)")
        if not s.objects or object_id.min() < 0 or object_id.max() >= len(s.objects):
            raise SceneError(f"a triangle refers to an object that does not exist (object_id from "
                             f"{object_id.min()} to {object_id.max()}, {len(s.objects)} objects)")
    material_id = material_id.astype(np.int32)
    object_id = object_id.astype(np.int32)
    sh = getattr(s, "shading", None)
    if sh is not None and sh.corner.size and sh.corner.shape[0] != T:
        raise SceneError(f"the shading attributes have {sh.corner.shape[0]} triangles, the scene {T}")
    p = positions.astype(np.float64)                                   # (T, 3, 3)
    with np.errstate(invalid="ignore", over="ignore"):
        finite = np.isfinite(p).all(axis=(1, 2))
        area2 = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
        keep = finite & (area2 > 1e-14) & np.isfinite(area2)
    bad = int(T - keep.sum())
    if bad:
        who = _names(s.objects, object_id[~keep])
        if bad == T:
            warnings.append(f"all {T} triangles are degenerate or non-finite and were skipped (objects {who}): "
                            "only the background is rendered")
        else:
            warnings.append(f"{bad} degenerate or non-finite triangles were skipped (objects {who})")
        p, normals = p[keep], normals[keep]
        material_id, object_id = material_id[keep], object_id[keep]
        if getattr(s, "shading", None) is not None:
            from .shading.hit import masked
            s.shading = masked(s.shading, keep)
    # Missing or non-finite shading normals become the geometric normal.
    n = normals.astype(np.float64)                                     # (T', 3, 3)
    with np.errstate(invalid="ignore", over="ignore"):
        ln = np.linalg.norm(n, axis=2)
        badn = ~np.isfinite(ln) | (ln < 1e-8)
    if badn.any():
        ng = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        ng /= np.linalg.norm(ng, axis=1, keepdims=True)
        n = np.where(badn[..., None], ng[:, None, :], n)
        ln = np.linalg.norm(n, axis=2)
        who = _names(s.objects, object_id[badn.any(axis=1)])
        warnings.append(f"{int(badn.sum())} missing shading normals replaced (objects {who})")
    s.positions = p.astype(np.float32) if bad or positions.dtype != np.float32 else positions
    s.normals = (n / ln[..., None]).astype(np.float32)
    s.material_id, s.object_id = material_id, object_id


def _checked_lights(lights, warnings) -> list:
    out = []
    for i, lt in enumerate(lights):
        if not isinstance(lt, Light):
            raise SceneError(f"light {i} must be a native.Light, got {type(lt).__name__}")
        what = f"light '{lt.name}'"
        if lt.type not in LIGHT_TYPES:
            raise SceneError(f"{what}: unknown type '{lt.type}'")
        if lt.type == "AREA" and lt.shape not in AREA_SHAPES:
            raise SceneError(f"{what}: unknown area shape '{lt.shape}'")
        try:
            _rgb(lt.color, f"{what}: its strength")
        except SceneError as e:
            raise SceneError(f"{e} (colour × power must be finite and non-negative)") from None
        m = _matrix(lt.matrix, f"{what}: its matrix")
        _number(lt.radius, f"{what}: its radius", lo=0.0)
        _number(lt.spot_size, f"{what}: its spot size", lo=0.0)
        _number(lt.spot_blend, f"{what}: its spot blend", lo=0.0)
        _number(lt.angle, f"{what}: its angle", lo=0.0)
        _number(lt.size_x, f"{what}: its size x", lo=0.0)
        _number(lt.size_y, f"{what}: its size y", lo=0.0)
        if lt.type != "POINT" and _zero_axis(m):
            warnings.append(f"{what} has a zero scale (an axis of its matrix has length 0), so it has no "
                            "direction: skipped")
            continue
        out.append(lt)
    return out
