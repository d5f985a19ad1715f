"""Reading a scene file (what Scene.load runs): read_scene_file(Scene, path) -> Scene.

It accepts only what Scene.save writes: a zip of .npy arrays (pickles are never loaded), a UTF-8
JSON header with known fields of the right types, arrays of the right dtype kind and shape;
anything else raises SceneError naming the entry. The scene read is then checked as every Scene
is (native/validation.py).
"""
from __future__ import annotations

import dataclasses
import json
import struct
import tokenize
import zipfile
import zlib

import numpy as np

from .records import Camera, Light, Material, Object, Remap, SceneError


def _record(cls, data, what: str, skip=()) -> dict:
    """Keyword arguments for dataclass `cls` from a JSON object: known fields, checked types."""
    if not isinstance(data, dict):
        raise SceneError(f"{what} is not a JSON object")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.name not in skip}
    defaults = cls()
    out = {}
    for key, v in data.items():
        if key not in fields:
            raise SceneError(f"{what}: unknown field '{key}'")
        ref = getattr(defaults, key)
        if isinstance(ref, bool):
            ok = isinstance(v, bool)
        elif isinstance(ref, (int, float)):
            ok = isinstance(v, (int, float)) and not isinstance(v, bool)
            v = float(v) if ok and isinstance(ref, float) else v
        elif isinstance(ref, str):
            ok = isinstance(v, str)
        elif isinstance(ref, tuple):
            ok = isinstance(v, list) and len(v) == len(ref) and all(
                isinstance(c, (int, float)) and not isinstance(c, bool) for c in v)
            v = tuple(float(c) for c in v) if ok else v
        elif ref is None:  # an optional RGB (Material.glossy_ms_color, glass_ms_color)
            ok = v is None or (isinstance(v, list) and len(v) == 3 and all(
                isinstance(c, (int, float)) and not isinstance(c, bool) for c in v))
            v = tuple(float(c) for c in v) if ok and v is not None else v
        else:  # pragma: no cover - every header field is one of the above
            ok = False
        if not ok:
            raise SceneError(f"{what}: field '{key}' has the wrong type ({type(v).__name__})")
        out[key] = v
    return out


def _entry(z, name: str, kinds: str, shape_tail, kind_text: str) -> np.ndarray:
    if name not in z.files:
        raise SceneError(f"the array '{name}' is missing")
    a = z[name]
    if a.dtype.kind not in kinds:
        raise SceneError(f"the array '{name}' must hold {kind_text}, got dtype {a.dtype}")
    if shape_tail is not None and (a.ndim != len(shape_tail) or any(
            t is not None and t != d for t, d in zip(shape_tail, a.shape))):
        want = "(" + ", ".join("N" if t is None else str(t) for t in shape_tail) + ")"
        raise SceneError(f"the array '{name}' must have shape {want}, got {a.shape}")
    return a


def _ids(z, name: str, T: int) -> np.ndarray:
    a = _entry(z, name, "iu", (T,), "integers")
    if len(a) and (a.min() < 0 or a.max() > np.iinfo(np.int32).max):
        raise SceneError(f"the array '{name}' has values outside 0 .. 2^31 - 1 (from {a.min()} to {a.max()})")
    return a.astype(np.int32)


def _parse(cls, z):
    hdr = _entry(z, "header", "u", (None,), "bytes (uint8)")
    if hdr.dtype != np.uint8:
        raise SceneError(f"the header must be uint8 bytes, got dtype {hdr.dtype}")
    try:
        header = json.loads(hdr.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as e:
        raise SceneError(f"its header is not valid JSON ({e})") from None
    if not isinstance(header, dict):
        raise SceneError("its header is not a JSON object")
    version = header.get("version")
    if version != 1:
        raise SceneError(f"unknown scene file version {version!r} (this GI Stylise reads version 1)")
    for key in ("world", "width", "height", "pixel_aspect", "materials", "objects", "lights", "camera"):
        if key not in header:
            raise SceneError(f"its header has no '{key}'")
    for key in ("materials", "objects", "lights"):
        if not isinstance(header[key], list):
            raise SceneError(f"its header's '{key}' is not a list")
    positions = _entry(z, "positions", "fiu", (None, 3, 3), "real numbers")
    T = len(positions)
    normals = _entry(z, "normals", "fiu", (T, 3, 3), "real numbers")
    world = header["world"]
    if not (isinstance(world, list) and len(world) == 3 and all(isinstance(c, (int, float)) for c in world)):
        raise SceneError("its header's 'world' must be three numbers")
    for key in ("width", "height"):
        if not isinstance(header[key], int) or isinstance(header[key], bool):
            raise SceneError(f"its header's '{key}' must be an integer")
    if not isinstance(header["pixel_aspect"], (int, float)) or isinstance(header["pixel_aspect"], bool):
        raise SceneError("its header's 'pixel_aspect' must be a number")
    scene = cls(positions=positions.astype(np.float32), normals=normals.astype(np.float32),
                material_id=_ids(z, "material_id", T), object_id=_ids(z, "object_id", T),
                world=tuple(float(c) for c in world), width=header["width"], height=header["height"],
                pixel_aspect=float(header["pixel_aspect"]))
    scene.materials = [Material(**_record(Material, m, f"material {i}")) for i, m in enumerate(header["materials"])]
    for i, o in enumerate(header["objects"]):
        if not isinstance(o, dict) or not isinstance(o.get("name"), str) or not {"name", "remap"} <= set(o) \
                or not set(o) <= {"name", "remap", "holdout"} or not isinstance(o.get("holdout", False), bool):
            raise SceneError(f"object {i} must be a JSON object with a 'name' and a 'remap' (and a boolean "
                             "'holdout')")
        ramp = _entry(z, f"ramp_{i}", "fiu", (None, 3), "real numbers")
        rec = _record(Remap, o["remap"], f"object '{o['name']}': remap", skip=("ramp",))
        scene.objects.append(Object(o["name"], Remap(ramp=ramp.astype(np.float32), **rec), o.get("holdout", False)))
    for i, lt in enumerate(header["lights"]):
        m = _entry(z, f"light_matrix_{i}", "fiu", (4, 4), "real numbers")
        scene.lights.append(Light(matrix=m.astype(np.float64), **_record(Light, lt, f"light {i}", skip=("matrix",))))
    cm = _entry(z, "camera_matrix", "fiu", (4, 4), "real numbers")
    scene.camera = Camera(matrix=cm.astype(np.float64), **_record(Camera, header["camera"], "the camera",
                                                                  skip=("matrix",)))
    if "film_transparent" in header:
        if not isinstance(header["film_transparent"], bool):
            raise SceneError("its header's 'film_transparent' must be true or false")
        scene.film_transparent = header["film_transparent"]
    if "film_transparent_glass" in header:        # its value: validation's
        scene.film_transparent_glass = header["film_transparent_glass"]
    if "world_map" in z.files:
        scene.world_map = _entry(z, "world_map", "f", (None, None, 3), "real numbers").astype(np.float32)
        scene.world_filter = str(header.get("world_filter", "LINEAR"))
        if "world_map_frame" in z.files:
            scene.world_map_frame = _entry(z, "world_map_frame", "f", (3, 3), "real numbers").astype(np.float64)
        if "world_map_camera" in z.files:
            scene.world_map_camera = _entry(z, "world_map_camera", "f", (None, None, 3), "real numbers").astype(
                np.float32)
    if "shading" in header:
        from .shading.saved import from_arrays
        try:
            scene.shading = from_arrays(z, header["shading"])
        except (KeyError, ValueError, TypeError) as e:
            raise SceneError(f"its shader programs are damaged ({e})") from None
    return scene


# Everything numpy, zipfile and zlib raise for a damaged archive or entry (a damaged .npy header
# reaches numpy's literal parser: SyntaxError, tokenize.TokenError, RecursionError).
_FILE_ERRORS = (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, struct.error, EOFError, KeyError, ValueError,
                TypeError, IndexError, OverflowError, NotImplementedError, MemoryError, UnicodeDecodeError,
                AttributeError, SyntaxError, tokenize.TokenError, RecursionError)


def read_scene_file(cls, path):
    """Scene.load: see its docstring."""
    name = str(path)
    try:
        z = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise SceneError(f"scene file {name}: no such file") from None
    except IsADirectoryError:
        raise SceneError(f"scene file {name} is a directory") from None
    except OSError as e:
        raise SceneError(f"cannot read scene file {name}: {e.strerror or e}") from None
    except ValueError as e:
        if "pickle" in str(e):
            raise SceneError(f"scene file {name} holds pickled data, which is never loaded (it could run "
                             "code): not a GI Stylise scene file") from None
        raise SceneError(f"scene file {name} is not a GI Stylise scene file ({e})") from None
    except _FILE_ERRORS as e:
        raise SceneError(f"scene file {name} is damaged or not a GI Stylise scene file "
                         f"({type(e).__name__}: {e})") from None
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise SceneError(f"scene file {name} is a single array (.npy), not a GI Stylise scene file (.npz)")
    try:
        with z:
            return _parse(cls, z)
    except SceneError as e:
        raise SceneError(f"scene file {name}: {e}") from None
    except OSError as e:
        raise SceneError(f"cannot read scene file {name}: {e.strerror or e}") from None
    except _FILE_ERRORS as e:
        if isinstance(e, ValueError) and "pickle" in str(e):
            raise SceneError(f"scene file {name} holds pickled data, which is never loaded (it could run "
                             "code): not a GI Stylise scene file") from None
        raise SceneError(f"scene file {name} is damaged or truncated ({type(e).__name__}: {e})") from None
