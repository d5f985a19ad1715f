"""Compile (or load from numba's cache) the kernels a render needs, once per process and before its
first trace: `ensure(reporter, parts)`, which the integrators call with their method's parts.

A tiny scene with one material of each lobe kind, every light type and an emissive triangle goes
through the public entry points, part by part (PARTS; a method names the parts its render runs,
progressive.Method.warm):
  path      PT: path.trace's sweep and path.radiance, the film
  acp       ACP's stacks (path.radiance_acp, the sweep with conversion)
  records   the comparison methods' per-vertex records and per-path sinks, the conversion's rows
  ftv       FTV's eye paths and sub-paths, photon tracing, the per-pixel sum
  api       the vectorised APIs (Closure, LightSet, Sampler, SurfaceHit, BSDF helpers), which no
            render calls: ensure() without parts warms every part
numba compiles per argument-type signature, so the calls mirror the wrappers exactly
(C-contiguous float64/int64 arrays, tuples of arrays). tests/test_warmup.py renders each method
after its parts and finds nothing left to compile.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np

PARTS = ("path", "acp", "records", "ftv", "api")
SIZE = 10                               # the warm-up image's width and height (pixels)

compile_seconds = None                  # how long this process's last warm-up took (None before one ran)
_warm = set()                           # the parts warm in this process


def ensure(reporter=None, parts=PARTS) -> float:
    """Compile or load the kernels of `parts` (PARTS' names) not yet warm in this process (`run`).
    Reports ("Compiling") through reporter(fraction, phase, step, steps) before anything is
    compiled. Returns the seconds taken (0 when already warm)."""
    global compile_seconds
    need = tuple(p for p in PARTS if p in parts and p not in _warm)
    if not need:
        return 0.0
    if reporter is not None:
        reporter(0.0, "Compiling", 0, 1)
    t0 = time.perf_counter()
    run(need)
    compile_seconds = time.perf_counter() - t0
    _warm.update(need)
    if reporter is not None:
        reporter(0.0, "Compiling", 1, 1)
    return compile_seconds


def run(parts=PARTS) -> None:
    """The tiny scene through the entry points of `parts` (in PARTS' order)."""
    from . import path
    ctx = path.Context(*_scene())
    try:
        w = _Warm(ctx)
        for part in PARTS:
            if part in parts:
                _PART[part](w)
    finally:
        ctx.close()


def _scene():
    """(Scene, Settings) of the warm-up: SIZE² pixels that all see one of five strips side by side
    (one of each lobe kind), lit by every light type (so every path takes a next-event estimate)."""
    from .. import shapes
    from ..scene import Camera, Light, Material, Scene
    from ..settings import Settings

    s = Scene(world=(0.05, 0.05, 0.05), width=SIZE, height=SIZE)
    o = s.add_object("warmup")
    mats = [Material("d", diffuse=(0.5, 0.5, 0.5)),
            Material("g", diffuse=(0.2, 0.2, 0.2), glossy=(0.8, 0.8, 0.8), glossy_alpha=0.1,
                     glossy_fresnel="DIELECTRIC"),
            Material("m", diffuse=(0.0, 0.0, 0.0), glossy=(0.9, 0.6, 0.3), glossy_fresnel="CONDUCTOR"),
            Material("s", diffuse=(0.0, 0.0, 0.0), glass=(1.0, 1.0, 1.0), glass_alpha=0.2),
            Material("e", diffuse=(0.0, 0.0, 0.0), emission=(2.0, 2.0, 2.0))]
    ids = [s.add_material(m) for m in mats]
    for j, mid in enumerate(ids):
        pos, nrm = shapes.quad((0.72 * (j - 2), 0.0, 0.0), (0.36, 0.0, 0.0), (0.0, 3.0, 0.0))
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
    return s, Settings(samples=1, threads=0, rr_depth=0)


class _Warm:
    """The warm-up's context and its camera paths (one per pixel); `remapped()`: the context with its one object
    remapping (white ramp), as ACP, the comparisons and FTV see it."""

    def __init__(self, ctx):
        self.ctx = ctx
        self.n = n = SIZE * SIZE
        self.pixel = np.arange(n, dtype=np.int64)
        self.index = np.zeros(n, np.uint32)
        self._plain = ctx.remap

    def remapped(self):
        from ..remap import RemapTable
        from ..scene import Object, Remap
        if self.ctx.remap is self._plain:
            self.ctx.remap = RemapTable([Object("warmup", Remap(enabled=True))])
        return self.ctx


def _path(w):
    from . import path
    from .. import film as films
    ctx = w.ctx
    path.trace(ctx, w.pixel, w.index).sweep()
    path.radiance(ctx, w.pixel, w.index)
    fm = films.Film(SIZE, SIZE)
    fm.add(w.pixel, np.zeros((w.n, 3), np.float32))
    fm.add_count(w.pixel)


def _acp(w):
    from . import path
    ctx = w.remapped()
    path.trace(ctx, w.pixel, w.index).sweep(ctx.remap)
    path.radiance_acp(ctx, w.pixel, w.index)


def _records(w):
    """The comparison methods' per-vertex record, per-path sinks (driver.FirstVertexSink,
    PathSink) and the conversion's row-wise forms (kernels/remap.py)."""
    from . import driver, path
    ctx, n = w.remapped(), w.n
    rec = path.trace(ctx, w.pixel, w.index, want=("n", "wi", "light_wi", "light_vis", "direct", "kind"))
    rec.sweep(lambda k, L, obj: L)
    for sink in (driver.FirstVertexSink(n, ("n", "light_wi"), False),
                 driver.FirstVertexSink(n, (), True),
                 driver.PathSink(ctx, n, ("n", "wi"), np.ones((1, 3)), ()),
                 driver.PathSink(ctx, n, (), None, np.zeros(1, np.int64))):
        driver.drive(ctx, driver.camera_wavefront(ctx, w.pixel, w.index), sink)
    obj0 = np.zeros(n, np.int64)
    ctx.remap.convert(np.ones((n, 3)), obj0)
    ctx.remap.texture(ctx.remap.u_of_y(np.ones(n), obj0), obj0)

    def surfaces(k, rays, hits, out):                # CEL's records of a wavefront's hits (estimate_cel)
        path.SurfaceHit(ctx, hits, np.flatnonzero(hits.hit))

    driver.drive(ctx, driver.camera_wavefront(ctx, w.pixel, w.index), driver.SumSink(n), on_bounce=surfaces)


def _ftv(w):
    """FTV's kernels: the classification at remapping hits, the sub-paths' first bounce, photon
    tracing and the per-pixel sum."""
    from .. import photons, ppm
    from .ftv import glossy, render as ftv_render, vertices
    from .ftv.state import retexture
    ctx, n = w.remapped(), w.n
    pixel, index = w.pixel, w.index
    scene = ctx.arrays(skip_remap_emitters=True)
    _L, found = vertices.eye_paths(ctx, pixel, index, scene)
    vertices.warm_put_chains()
    f = ftv_render._FTV(ctx, lambda *a, **k: False)
    cols = [vertices.Columns(spec) for spec in (vertices.PHOTON_COLUMNS, vertices.GLOSSY_COLUMNS,
                                                 vertices.EMISSION_COLUMNS)]
    for col, parts in zip(cols, (found.photon, found.glossy, found.emission)):
        col.add(parts, 0)
    f.counts, f.nontarget = np.zeros(n, np.int64), np.zeros((n, 3))
    f._build_vertices(*cols)
    for j in (0, 1):
        glossy.subpath_round(ctx, f.pt_v, j, 2, scene, 1)
    photons.trace(ctx, np.zeros(8, np.int64), np.arange(8), np.ones(1, np.bool_), 1)
    retexture(np.zeros(n, np.int32), np.ones(n), np.ones((n, 3), np.float32), 0, ctx.remap, 1)
    ppm.compile()
    # The whole render at a tiny budget: its radiance estimates and the image's composition.
    from ..scene import Remap
    s, st = _scene()
    s.objects[0].remap = Remap(enabled=True)
    ftv_render.render_ftv(s, dataclasses.replace(st, method="FTV", ftv_photons=200, ftv_iterations=2,
                                                 ftv_rays_per_pixel=1, ftv_glossy_samples=1), lambda *a, **k: False)


def _api(w):
    """The vectorised APIs (Closure, LightSet, Sampler, SurfaceHit, BSDF helpers)."""
    from .. import bsdfs
    from . import path
    ctx, pixel, index = w.ctx, w.pixel, w.index
    N = 8
    rng = np.random.default_rng(0)
    mat = np.arange(N) % 5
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
    lights._spot_factor(np.ones(N, np.int64), wo)
    lights._area_point(np.full(N, 3), rng.random((N, 2)))
    ctx.sampler.get1(pixel, index, 3)
    ctx.sampler.get2(pixel, index, 3)
    o_, d_ = path.camera_rays(ctx, pixel, index)
    hits = ctx.tracer.intersect(o_.astype(np.float32), d_.astype(np.float32))
    path.SurfaceHit(ctx, hits, np.flatnonzero(hits.hit), o_, d_)


_PART = {"path": _path, "acp": _acp, "records": _records, "ftv": _ftv, "api": _api}
assert tuple(_PART) == PARTS
