"""The world as an equirectangular radiance map, and the map's sampling distribution (Cycles:
scene/light.cpp, LightManager::device_update_background; kernel/light/background.h).

    L, n_bad = bake(program, images)     # (H, W, 3) float32 radiance, row 0 at the bottom
    R = frame_of(program)                # the map's rotation (a Mapping in front of the texture)
    field = pack(L, closest, frame=R)    # the ENVMAP field of LightSet.packed()
    power_integral(L)                    # ∫ luminance(L) dω over the sphere

A world whose Background is driven by nodes (an Environment Texture, Mix / Math over it, ...)
is compiled by the exporter into a shader program (native/shading/program.py) whose
O_EMISSION × O_EMISSION_STRENGTH is the background radiance. `bake` evaluates it once per map
pixel, at the resolution Cycles' automatic World MIS resolution takes (the largest Environment
Texture's image size; 1024 × 512 without one), capped at MAX_WIDTH × MAX_WIDTH/2: a larger image
is baked at that size with s × s points per pixel, so that a small bright sun is averaged, not
missed. Rays that escape read the map (native/kernels/envmap.py: bilinear between pixel centres,
which reproduces a Linear image at its own resolution exactly through linear nodes; nearest for
a Closest image), next-event estimation samples it ∝ mean(L) sin θ per pixel as Cycles does, and
photons leave from it (light_types.world_sample_le).
"""
from __future__ import annotations

import numpy as np

from .image_io import luminance
from .kernels import envmap as K
from .kernels.sched import run as _run
from .shading import program as P
from .shading.eval import _mapping
from .shading.textures import INTERP_CLOSEST, META_H, META_W

DEFAULT_RESOLUTION = (1024, 512)          # Cycles' World MIS resolution without an image
MAX_WIDTH = 2048


def resolution(program, images) -> tuple:
    """(W, H, s): Cycles' automatic map resolution for `program` (the largest Environment
    Texture image it reads, W × H), capped at MAX_WIDTH wide with s × s evaluation points per
    map pixel."""
    meta = images.meta if images.names else np.zeros((0, 4), np.int64)
    W, H = 0, 0
    for row in program.code:
        if int(row[0]) == P.OP_ENV and 0 <= int(row[5]) < len(meta):
            w, h = int(meta[row[5], META_W]), int(meta[row[5], META_H])
            if w * h > W * H:
                W, H = w, h
    if W <= 0 or H <= 0:
        W, H = DEFAULT_RESOLUTION
    s = 1
    while W > MAX_WIDTH:
        W, H, s = (W + 1) // 2, max((H + 1) // 2, 1), s * 2
    return W, max(H, 1), s


def closest(program) -> bool:
    """Every Environment Texture of the program uses Closest interpolation."""
    env = [row for row in program.code if int(row[0]) == P.OP_ENV]
    return bool(env) and all(int(row[3]) == INTERP_CLOSEST for row in env)


def frame_of(program) -> np.ndarray:
    """(3, 3) rotation R such that every Environment Texture of the program reads the image at
    R·d: each one's Vector is the direction itself (Position, Generated, Object) or a Mapping of
    it with constant Location, Rotation and Scale that is a rotation (the usual way to turn an
    HDRI). The identity when they differ or anything else comes between."""
    code = [tuple(int(x) for x in r) for r in program.code]
    writer = {}
    for k, r in enumerate(code):
        w = P._WRITES[r[0]]
        w = r[3] if w == "n" else w
        for reg in range(r[1], r[1] + w):
            writer[reg] = k
    direction = {P.A_P, P.A_GEN, P.A_OBJ}

    def is_direction(reg):
        k = writer.get(reg)
        return k is not None and code[k][0] == P.OP_ATTR and code[k][1] == reg and code[k][2] in direction \
            and code[k][3] == 3

    frames = []
    for r in code:
        if r[0] != P.OP_ENV:
            continue
        if is_direction(r[2]):
            frames.append(np.eye(3))
            continue
        k = writer.get(r[2])
        m = code[k] if k is not None else None
        if m is None or m[0] != P.OP_MAPPING or m[1] != r[2] or not is_direction(m[2]) or \
                any(reg in writer for reg in range(m[3], m[3] + 9)):
            return np.eye(3)
        prm = program.init[m[3]:m[3] + 9]
        loc, rot, sc = (tuple(float(x) for x in prm[i:i + 3]) for i in (0, 3, 6))
        o = np.array(_mapping(m[5], (0.0, 0.0, 0.0), loc, rot, sc))
        R = np.array([_mapping(m[5], tuple(e), loc, rot, sc) for e in np.eye(3)]).T - o[:, None]
        if not (np.allclose(o, 0.0, atol=1e-12) and np.allclose(R @ R.T, np.eye(3), atol=1e-9)
                and np.linalg.det(R) > 0):
            return np.eye(3)
        frames.append(R)
    if not frames or any(not np.allclose(f, frames[0], atol=1e-12) for f in frames):
        return np.eye(3)
    return frames[0]


def bake(program, images, threads: int | None = None, camera: bool = False, frame=None) -> tuple:
    """((H, W, 3) float32 radiance of the world program (see the module docstring), the number of
    its pixels that were not finite or negative: they read as 0). camera: as camera rays see it
    (Light Path's Is Camera Ray 1), else as every other ray. frame: the map's rotation R (3, 3)
    (frame_of; default identity): pixel direction e holds the world's radiance along Rᵀ e."""
    R = np.ascontiguousarray(np.eye(3) if frame is None else frame, np.float64)
    W, H, s = resolution(program, images)
    pk = P.pack([program])
    meta, u8, u16, f32 = images.arrays() if images.names else (
        np.zeros((1, 4), np.int64), np.zeros(4, np.uint8), np.zeros(1, np.uint16), np.zeros(1, np.float32))
    out = np.zeros((H, W, 3), np.float64)
    _run(K.bake_rows, H, (pk.code, pk.init, pk.table, pk.outs, pk.curves), (meta, u8, u16, f32), W, H, s, camera,
         R, out, threads=threads, chunk=1)
    bad = int((~np.isfinite(out) | (out < 0)).any(axis=2).sum())
    out = np.where(np.isfinite(out), np.maximum(out, 0.0), 0.0)
    return out.astype(np.float32), bad


def solid_angles(H: int, W: int) -> np.ndarray:
    """(H,) solid angle of one pixel of each row: (2π / W)(cos θ_top − cos θ_bottom)."""
    z = -np.cos(np.pi * np.arange(H + 1) / H)
    return 2 * np.pi / W * np.diff(z)


def power_integral(L: np.ndarray) -> float:
    """∫ luminance(L) dω over the sphere (L (H, W, 3))."""
    H, W = L.shape[:2]
    return float((luminance(L.astype(np.float64)).sum(axis=1) * solid_angles(H, W)).sum())


def mean_radiance(L: np.ndarray) -> tuple:
    """The map's RGB radiance averaged over the sphere (its constant equivalent)."""
    H, W = L.shape[:2]
    sums = (L.astype(np.float64).sum(axis=1) * solid_angles(H, W)[:, None]).sum(axis=0) / (4 * np.pi)
    return tuple(float(c) for c in sums)


def _neighbourhood_max(a: np.ndarray) -> np.ndarray:
    """(H, W): the largest of each pixel and its 8 neighbours (wrapping as the lookup does)."""
    if a.shape[0] < 2 and a.shape[1] < 2:
        return a
    out = a.copy()
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            out = np.maximum(out, np.roll(np.roll(a, di, axis=0), dj, axis=1))
    return out


def pack(L: np.ndarray, closest_filter: bool = False, uniform: bool = False, radiance_only: bool = False,
         frame=None) -> np.ndarray:
    """The ENVMAP field (native/kernels/envmap.py's layout) of radiance L (H, W, 3): marginal and
    conditional CDFs over f_ij = mean(L) sin θ_i (Cycles averages the channels), each row's
    conditional uniform where the row is black. Empty (0,) when L is black everywhere.

    Bilinear lookup (closest_filter False) spreads a pixel over its neighbours, so mean(L) is the
    largest of the pixel's 3 × 3 neighbourhood: L / pdf then stays bounded next to a bright
    pixel (Cycles uses the pixel alone; on a one-pixel sun that left NEE's standard error 4×
    larger, docs/world.md).

    uniform: sample directions uniformly on the sphere instead (for bench/bench_envmap.py's
    comparison). radiance_only: the same layout with zero CDFs, even for a black map (the map
    camera rays see, ENVMAP_CAM: never sampled)."""
    L = np.ascontiguousarray(L, np.float64)
    H, W = L.shape[:2]
    head = np.concatenate([[W, H, 1.0 if closest_filter else 0.0, 0.0],
                           np.asarray(np.eye(3) if frame is None else frame, np.float64).reshape(9)])
    if radiance_only:
        return np.concatenate([head, np.zeros(H + 1 + H * (W + 1)), L.ravel()])
    sin_t = np.sin(np.pi * (np.arange(H) + 0.5) / H)
    mean = L.mean(axis=2)
    f = (mean if closest_filter else _neighbourhood_max(mean)) * sin_t[:, None]     # (H, W)
    if uniform:                       # uniform directions on the sphere (bench/bench_envmap.py)
        f = np.where(mean.sum() > 0, np.broadcast_to(sin_t[:, None], f.shape), 0.0)
    rows = f.sum(axis=1)                                                  # (H,)
    total = rows.sum()
    if not (total > 0 and np.isfinite(total)):
        return np.zeros(0)
    cond = np.zeros((H, W + 1))
    cond[:, 1:] = np.cumsum(f, axis=1)
    nz = rows > 0
    cond[nz] /= rows[nz, None]
    cond[~nz] = np.linspace(0.0, 1.0, W + 1)
    cond[:, -1] = 1.0
    marg = np.zeros(H + 1)
    marg[1:] = np.cumsum(rows) / total
    marg[-1] = 1.0
    return np.concatenate([head, marg, cond.ravel(), L.ravel()])
