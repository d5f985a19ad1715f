"""Small scenes built by hand (no Blender) for the core's tests, and per-sample estimates."""
from __future__ import annotations

import numpy as np

from native import Camera, Light, Material, Remap, Scene, Settings, shapes
from native.integrators import path


def ortho_camera_at(point, height=0.05, scale=1e-3):
    """An orthographic camera just above `point` looking straight down (−Z), tiny footprint."""
    m = np.eye(4)
    m[:3, 3] = np.asarray(point, float) + [0, 0, height]
    return Camera(matrix=m, type="ORTHO", ortho_scale=scale, clip_start=1e-4)


def plane_scene(albedo=1.0, half=50.0, res=4):
    """A large diffuse plane z = 0 of the given albedo, seen from just above the origin."""
    s = Scene(width=res, height=res)
    obj = s.add_object("Plane")
    mat = s.add_material(Material("Grey", diffuse=(albedo,) * 3))
    p, n = shapes.quad((0, 0, 0), (half, 0, 0), (0, half, 0))
    s.add_mesh(p, n, mat, obj)
    s.camera = ortho_camera_at((0, 0, 0))
    return s


def furnace_scene(albedo=0.5, res=24):
    """A diffuse sphere of `albedo` under a uniform white world, filling most of the frame."""
    s = Scene(width=res, height=res, world=(1.0, 1.0, 1.0))
    obj = s.add_object("Sphere")
    mat = s.add_material(Material("Grey", diffuse=(albedo,) * 3))
    p, n = shapes.uv_sphere((0, 0, 0), 1.0, 96, 48)
    s.add_mesh(p, n, mat, obj)
    s.camera = Camera(matrix=shapes.look_at((0, -4, 0), (0, 0, 0)), lens=50.0)
    return s


def sphere_on_floor(remap=False, ramp=None, albedo=0.8, res=32, floor_glossy=0.0):
    """A diffuse sphere on a diffuse (optionally glossy) floor under an area light: Fig. 2 in small."""
    s = Scene(width=res, height=res)
    floor = s.add_object("Floor")
    rm = Remap(enabled=remap, ramp=np.asarray(ramp if ramp is not None else [[0, 0, 0], [1, 1, 1]], np.float32),
               y_min=0.0, y_max=1.0, w_min=0.0)
    sph = s.add_object("Sphere", rm)
    m_floor = s.add_material(Material("Floor", diffuse=(albedo,) * 3, glossy=(floor_glossy,) * 3,
                                      glossy_alpha=0.09, glossy_fresnel="NONE"))
    m_sph = s.add_material(Material("Sphere", diffuse=(albedo,) * 3))
    p, n = shapes.quad((0, 0, 0), (5, 0, 0), (0, 5, 0))
    s.add_mesh(p, n, m_floor, floor)
    p, n = shapes.uv_sphere((0, 0, 1), 1.0, 48, 24)
    s.add_mesh(p, n, m_sph, sph)
    m = np.eye(4)
    m[:3, 3] = [1.5, -1.5, 4.0]
    s.lights.append(Light(type="AREA", color=(300.0,) * 3, matrix=m, shape="SQUARE", size_x=1.5, name="Area"))
    s.camera = Camera(matrix=shapes.look_at((0, -6, 2.5), (0, 0, 0.8)), lens=40.0)
    return s


def veiled_quad(C):
    """A grey quad (ρ = 0.6, remapping, white linear ramp on [0, 1]) under a sun at 30°, seen and
    lit through a pure Transparent BSDF of colour C (a quad above it, Alpha 0: every ray passes,
    deterministically). Returns the scene and PT's exact image C² ρ/π S cos θ (camera and shadow
    rays each take C, Cycles' transparent closure weight) (8, 8, 3)."""
    from gistyle_addon.export.shader_graph import SLOT_DEFAULTS
    from native.shading import builder, hit as H, program as P
    s = Scene(width=8, height=8)
    q = s.add_object("Quad", Remap(enabled=True, ramp=np.ones((2, 3), np.float32), lookup="LINEAR", y_min=0.0,
                                   y_max=1.0, w_min=0.0))
    m = s.add_material(Material("Grey", diffuse=(0.6,) * 3))
    s.add_mesh(*shapes.quad((0, 0, 0), (4, 0, 0), (0, 4, 0)), m, q)
    veil = s.add_object("Veil")
    mv = s.add_material(Material("Veil", diffuse=(0.0,) * 3))
    s.add_mesh(*shapes.quad((0, 0, 1), (6, 0, 0), (0, 6, 0)), mv, veil)
    b = builder.Builder()
    prog = b.finish({P.O_ALPHA: b.const(0.0), P.O_TRANSP: b.const(tuple(C))}, SLOT_DEFAULTS)
    s.shading = H.ShadingData([None, prog], [None, "TRANSPARENT"])
    sun = np.eye(4)
    th = np.radians(30.0)
    sun[:3, :3] = [[1, 0, 0], [0, np.cos(th), -np.sin(th)], [0, np.sin(th), np.cos(th)]]
    s.lights.append(Light(type="SUN", color=(2.0, 2.0, 2.0), matrix=sun, name="Sun"))
    s.camera = Camera(matrix=shapes.look_at((0, 0, 3), (0, 0, 0), up=(0, 1, 0)), lens=50.0)
    return s, np.broadcast_to(np.asarray(C) ** 2 * 0.6 / np.pi * 2.0 * np.cos(th), (8, 8, 3))


def per_sample(scene, settings: Settings, pixels, spp, estimate=None):
    """One-sample estimates (spp, P, 3) for the given flat pixel ids, straight from the kernel."""
    scene = _validated(scene)
    settings = settings.validated()
    ctx = path.Context(scene, settings)
    try:
        pixels = np.asarray(pixels, np.int64)
        pix = np.tile(pixels, spp)
        idx = np.repeat(np.arange(spp, dtype=np.uint32), len(pixels))
        if estimate is None:
            L = path.trace(ctx, pix, idx).sweep()
        else:
            L = estimate(ctx, pix, idx)[0]
    finally:
        ctx.close()
    return L.reshape(spp, len(pixels), 3)


def _validated(scene):
    import copy
    import dataclasses
    s = dataclasses.replace(scene, objects=copy.deepcopy(scene.objects))
    s.validate()
    return s


# Two-sided 99.9% Student-t quantile with 15 degrees of freedom (16 replicates).
T_15_9995 = 4.073


def mean_and_tolerance(scene, settings: Settings, pixels, spp, reps=16, estimate=None):
    """Mean (C,) over `reps` independent replicates and its tolerance t·SE.

    Each replicate renders spp samples with its own seed (settings.seed + r): Owen scrambling
    makes replicates independent and identically distributed, so the spread of the replicate
    means is an honest standard error of the low-discrepancy estimator itself.
    """
    import dataclasses
    means = []
    for r in range(reps):
        st = dataclasses.replace(settings, seed=settings.seed + 1000 * r)
        means.append(per_sample(scene, st, pixels, spp, estimate).reshape(-1, 3).mean(axis=0))
    means = np.array(means)
    m = means.mean(axis=0)
    se = means.std(axis=0, ddof=1) / np.sqrt(reps)
    return m, T_15_9995 * se + 1e-7 * np.abs(m) + 1e-9
