"""ShadingData to and from a saved scene's arrays (native/scene.py save, native/scene_file.py load)."""
from __future__ import annotations

import numpy as np

from . import program as P
from .hit import L_N, ShadingData
from .textures import ImageStore


def to_arrays(shading: ShadingData) -> tuple:
    """(arrays {name: ndarray}, header dict) for Scene.save."""
    arrays = {"sh_corner": shading.corner, "sh_layout": shading.layout,
              "sh_mixes": np.asarray(shading.mixes if shading.mixes is not None else np.zeros((0, 2)),
                                     np.int64).reshape(-1, 2)}
    meta, u8, u16, f32 = shading.images.arrays() if shading.images.names else (np.zeros((0, 4), np.int64),) + \
        (np.zeros(0, np.uint8), np.zeros(0, np.uint16), np.zeros(0, np.float32))
    arrays.update(sh_img_meta=meta, sh_img_u8=u8, sh_img_u16=u16, sh_img_f32=f32)
    has = []
    for m, prog in enumerate(shading.programs):
        has.append(prog is not None)
        if prog is not None:
            arrays[f"sh_code_{m}"] = prog.code
            arrays[f"sh_init_{m}"] = prog.init
            arrays[f"sh_outs_{m}"] = prog.outs
            arrays[f"sh_curves_{m}"] = np.asarray(prog.curves, np.float64).reshape(-1, 4)
    header = {"kinds": [k for k in shading.kinds], "programs": has, "transparent_max": int(shading.transparent_max),
              "varying": [bool(p.varying) if p is not None else False for p in shading.programs],
              "images": list(shading.images.names)}
    return arrays, header


def from_arrays(z, header: dict) -> ShadingData:
    """The inverse of to_arrays (z: the open .npz); raises ValueError / KeyError when damaged."""
    def arr(name, dtype, ndim):
        a = z[name]
        if a.dtype != dtype or a.ndim != ndim:
            raise ValueError(f"'{name}' must be a {ndim}-d {np.dtype(dtype).name} array")
        return a
    progs = []
    for m, has in enumerate(header["programs"]):
        if not has:
            progs.append(None)
            continue
        code = arr(f"sh_code_{m}", np.int32, 2)
        init = arr(f"sh_init_{m}", np.float64, 1)
        outs = arr(f"sh_outs_{m}", np.int32, 1)
        if len(outs) < P.O_N:              # saved before later outputs existed: they read P.ABSENT_OUTPUTS
            k = len(outs)
            outs = np.concatenate([outs, len(init) + np.arange(P.O_N - k, dtype=np.int32)])
            init = np.concatenate([init, P.ABSENT_OUTPUTS[k:]])
        curves = arr(f"sh_curves_{m}", np.float64, 2).reshape(-1, P.CURVE_N, 4)
        P.check(code, init, outs, len(curves), len(header["images"]))
        progs.append(P.Program(code, init, outs, bool(header["varying"][m]), list(curves)))
    store = ImageStore.from_arrays(header["images"], arr("sh_img_meta", np.int64, 2), arr("sh_img_u8", np.uint8, 1),
                                   arr("sh_img_u16", np.uint16, 1), arr("sh_img_f32", np.float32, 1))
    corner = arr("sh_corner", np.float32, 3)
    layout = arr("sh_layout", np.int64, 1)
    if len(layout) < L_N:                      # a scene saved before later attribute sets existed
        layout = np.concatenate([layout, np.full(L_N - len(layout), -1, np.int64)])
    if len(layout) != L_N or layout.max(initial=-1) >= max(corner.shape[2], 0) + 1:
        raise ValueError("'sh_layout' does not fit 'sh_corner'")
    tmax = int(header.get("transparent_max", 8))
    if not 0 <= tmax <= 1024:
        raise ValueError("'transparent_max' must be within 0..1024")
    kinds = list(header["kinds"])
    mixes = arr("sh_mixes", np.int64, 2) if "sh_mixes" in z.files else np.zeros((0, 2), np.int64)
    for m, (a, b) in enumerate(mixes.tolist()):
        is_mix = m < len(kinds) and kinds[m] == "MIX"
        if is_mix != (a >= 0) or is_mix and not (0 <= a < len(kinds) and 0 <= b < len(kinds) and a != m != b):
            raise ValueError(f"'sh_mixes' row {m} does not name the two sides of a Mix Shader material")
    if any(k == "MIX" for k in kinds[len(mixes):]):
        raise ValueError("a Mix Shader material has no 'sh_mixes' row")
    return ShadingData(progs, kinds, store, corner, layout, transparent_max=tmax, mixes=mixes)
