"""Compile (or load from numba's cache) every kernel once per process, with the argument types
the renderer uses: `ensure(reporter)`, which the integrators call before their first trace.

A tiny scene with one material of each lobe kind, every light type and an emissive triangle goes
through the public entry points: path.trace (with and without the extras), ACP's stacks, FTV's
eye paths and sub-paths, photon tracing, Closure, LightSet, Sampler, SurfaceHit and the
vectorised BSDF helpers. numba compiles per argument-type signature, so the calls mirror the
wrappers exactly (C-contiguous float64/int64 arrays, tuples of arrays).
"""
from __future__ import annotations

import time

import numpy as np

compile_seconds = None                  # how long this process's warm-up took (None before it ran)
_warm = False


def ensure(reporter=None) -> float:
    """Compile or load every kernel once per process (`run`: a tiny scene through every public
    entry point). Reports ("Compiling") through reporter(fraction, phase, step, steps) before
    anything is compiled. Returns the seconds taken (0 when already warm)."""
    global _warm, compile_seconds
    if _warm:
        return 0.0
    if reporter is not None:
        reporter(0.0, "Compiling", 0, 1)
    t0 = time.perf_counter()
    run()
    compile_seconds = time.perf_counter() - t0
    _warm = True
    if reporter is not None:
        reporter(0.0, "Compiling", 1, 1)
    return compile_seconds


def run() -> None:
    from .. import bsdfs, shapes
    from . import path
    from ..scene import Camera, Light, Material, Scene
    from ..settings import Settings

    s = Scene(world=(0.05, 0.05, 0.05), width=4, height=4)
    o = s.add_object("warmup")
    mats = [Material("d", diffuse=(0.5, 0.5, 0.5)),
            Material("g", diffuse=(0.2, 0.2, 0.2), glossy=(0.8, 0.8, 0.8), glossy_alpha=0.1,
                     glossy_fresnel="DIELECTRIC"),
            Material("m", diffuse=(0.0, 0.0, 0.0), glossy=(0.9, 0.6, 0.3), glossy_fresnel="CONDUCTOR"),
            Material("s", diffuse=(0.0, 0.0, 0.0), glass=(1.0, 1.0, 1.0), glass_alpha=0.2),
            Material("e", diffuse=(0.0, 0.0, 0.0), emission=(2.0, 2.0, 2.0))]
    ids = [s.add_material(m) for m in mats]
    for j, mid in enumerate(ids):
        pos, nrm = shapes.quad((0.0, 0.0, -0.2 * j), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
        s.add_mesh(pos, nrm, mid, o)
    m = np.eye(4)
    m[:3, 3] = (0.0, 0.0, 2.0)
    s.lights = [Light("POINT", (1.0, 1.0, 1.0), m.copy(), radius=0.1, visible_camera=True),
                Light("SPOT", (1.0, 1.0, 1.0), m.copy(), radius=0.1, soft_falloff=True),
                Light("SUN", (1.0, 1.0, 1.0), m.copy(), angle=0.1),
                Light("AREA", (1.0, 1.0, 1.0), m.copy(), shape="DISK", size_x=0.5)]
    cm = np.eye(4)
    cm[:3, 3] = (0.0, 0.0, 5.0)
    s.camera = Camera(matrix=cm)
    s.validate()
    st = Settings(samples=1, threads=0, rr_depth=0)
    ctx = path.Context(s, st)
    try:
        pixel = np.arange(16, dtype=np.int64)
        index = np.zeros(16, np.uint32)
        path.trace(ctx, pixel, index).sweep()
        path.radiance(ctx, pixel, index)
        rec = path.trace(ctx, pixel, index, want=("n", "wi", "light_wi", "light_vis", "direct", "kind"))
        rec.sweep(lambda k, L, obj: L)
        from ..remap import RemapTable
        from ..scene import Object, Remap
        ctx.remap = RemapTable([Object("warmup", Remap(enabled=True))])
        path.trace(ctx, pixel, index).sweep(ctx.remap)
        path.radiance_acp(ctx, pixel, index)
        # The comparison methods' per-path sinks (driver.FirstVertexSink, PathSink) and the film.
        from . import driver
        for sink in (driver.FirstVertexSink(16, ("n", "light_wi"), False),
                     driver.FirstVertexSink(16, (), True),
                     driver.PathSink(ctx, 16, ("n", "wi"), np.ones((1, 3)), ()),
                     driver.PathSink(ctx, 16, (), None, np.zeros(1, np.int64))):
            driver.drive(ctx, driver.camera_wavefront(ctx, pixel, index), sink)
        from .. import film as films
        fm = films.Film(4, 4)
        fm.add(pixel, np.zeros((16, 3), np.float32))
        fm.add_count(pixel)
        # FTV's kernels: the classification at remapping hits and the sub-paths' first bounce.
        from .ftv import glossy, render as ftv_render, vertices
        scene = ctx.arrays(skip_remap_emitters=True)
        _L, found = vertices.eye_paths(ctx, pixel, index, scene)
        vertices.warm_put_chains()
        f = ftv_render._FTV(ctx, lambda *a, **k: False)
        cols = [vertices.Columns(spec) for spec in (vertices.PHOTON_COLUMNS, vertices.GLOSSY_COLUMNS,
                                                     vertices.EMISSION_COLUMNS)]
        for col, parts in zip(cols, (found.photon, found.glossy, found.emission)):
            col.add(parts, 0)
        f.counts, f.nontarget = np.zeros(16, np.int64), np.zeros((16, 3))
        f._build_vertices(*cols)
        for j in (0, 1):
            glossy.subpath_round(ctx, f.pt_v, j, 2, scene, 1)
        # The conversion's row-wise forms and FTV's per-pixel sum (kernels/remap.py).
        from .ftv.state import retexture
        obj0 = np.zeros(16, np.int64)
        ctx.remap.convert(np.ones((16, 3)), obj0)
        ctx.remap.texture(ctx.remap.u_of_y(np.ones(16), obj0), obj0)
        retexture(np.zeros(16, np.int32), np.ones(16), np.ones((16, 3), np.float32), 0, ctx.remap, 1)
        # The vectorised APIs (Closure, LightSet, Sampler, SurfaceHit, BSDF helpers).
        N = 8
        rng = np.random.default_rng(0)
        mat = np.arange(N) % len(ids)
        nrm = np.tile([0.0, 0.0, 1.0], (N, 1))
        wo = np.tile([0.0, 0.6, 0.8], (N, 1))
        cl = bsdfs.Closure(ctx.materials, mat, nrm, nrm, wo)
        cl.eval(wo)
        cl.eval_local(wo)
        cl.sample(rng.random(N), rng.random((N, 2)))
        a = rng.random(N)
        bsdfs.fresnel_dielectric(a, a + 1)
        bsdfs.ggx_D(a, a)
        bsdfs.ggx_lambda(a, a)
        bsdfs.sample_vndf(wo, a, rng.random((N, 2)))
        bsdfs.reflect(wo, nrm)
        bsdfs.refract(wo, nrm, a + 1)
        bsdfs.valid_specular_normal(nrm, wo, nrm)
        lights = ctx.lights
        p = rng.random((N, 3))
        ls = lights.sample(p, rng.random(N), rng.random((N, 2)))
        lights.intersect(p, ls.wi, np.full(N, np.inf))
        lights.intersect(p, ls.wi, np.full(N, np.inf), camera=True)
        lights.escape(ls.wi)
        lights.pdf_mesh(np.zeros(N, np.int64), p, p, nrm)
        lights.select(a)
        lights.pmf_at(p, np.zeros(N, np.int64))
        lights.sample_le(a, rng.random((N, 2)), rng.random((N, 2)), a, a)
        from .. import photons
        photons.trace(ctx, np.zeros(N, np.int64), np.arange(N), np.ones(1, np.bool_), 1)
        lights._spot_factor(np.ones(N, np.int64), wo)
        lights._area_point(np.full(N, 3), rng.random((N, 2)))
        ctx.sampler.get1(pixel, index, 3)
        ctx.sampler.get2(pixel, index, 3)
        o_, d_ = path.camera_rays(ctx, pixel, index)
        hits = ctx.tracer.intersect(o_.astype(np.float32), d_.astype(np.float32))
        path.SurfaceHit(ctx, hits, np.flatnonzero(hits.hit), o_, d_)
    finally:
        ctx.close()
