"""The comparison methods of paper §4.2: A1, A2, A3 (cel-shading extensions) and B (image blend).

Where the paper leaves a detail open the choice is written here and in the README:
- A1: at a camera-visible remapping vertex the pixel shows t(u), u = max(n·ωi, 0) with ωi the
  next-event direction toward a light (PT's choice of light), shadows ignored as in cel shading. The
  object keeps its physical material for every other path vertex (reflections show PT colours).
- A2: at a camera-visible remapping vertex the pixel shows t(u), u from Eq. 2 with y the
  luminance of that vertex's one-sample direct-illumination estimate (NEE + the MIS-weighted
  emission its BSDF ray finds), shadows included. Other vertices: physical material.
- A3: at every vertex on a remapping object the diffuse colour becomes t(u),
  u = max(n·ωi, 0) with ωi the direction the path tracer sampled there, and the vertex is lit by
  that incidence (next-event and continuation terms are scaled by t(u) / ρ per channel, which is
  exact for Lambert materials; other lobes are scaled alike).
- B: the PT image C is blended with its texture-converted copy: out = Σ_o f_o · T_o(C) +
  (1 − Σ_o f_o) · C, where T_o(C) = w · t_o(u(y(C))) per pixel (Eq. 1, 2, 5 on pixel values) and
  f_o, the weight image of object o, is the share of the pixel's luminance carried by paths
  through o (its direct diffuse and inter-reflection components): accumulated per path as the
  part of L_0 from its first vertex on o on (driver.PathSink).

Each method sums per path as PT does (integrators/driver.py: FirstVertexSink for A1, A2; PathSink
for A3, B), with no record of every vertex.
"""
from __future__ import annotations

import numpy as np

from ..image_io import luminance
from . import driver, path, progressive

WARM = ("path", "records")    # the warm-up parts the comparison methods' renders run (integrators/warmup.PARTS)


def _first_vertex(ctx, pixel, index, extras=(), direct=False):
    pixel, index = path._paths(pixel, index)
    sink = driver.FirstVertexSink(len(pixel), extras, direct, driver.transparency(ctx, len(pixel)))
    driver.drive(ctx, driver.camera_wavefront(ctx, pixel, index), sink)
    return sink


def estimate_a1(ctx, pixel, index):
    sink = _first_vertex(ctx, pixel, index, extras=("n", "light_wi"))
    L = sink.L
    m = ctx.remap.is_remap(sink.obj0)
    if m.any():
        u = np.maximum(np.einsum("ij,ij->i", sink.ex0["n"][m], sink.ex0["light_wi"][m]), 0.0)
        L[m] = ctx.remap.texture(u, sink.obj0[m])
    return L, {}, sink.T


def estimate_a2(ctx, pixel, index):
    sink = _first_vertex(ctx, pixel, index, direct=True)
    L = sink.L
    m = ctx.remap.is_remap(sink.obj0)
    if m.any():
        y = np.maximum(luminance(sink.direct[m]), 0.0)
        u = ctx.remap.u_of_y(y, sink.obj0[m])                         # Eq. 2 with y = I
        L[m] = ctx.remap.texture(u, sink.obj0[m])
    return L, {}, sink.T


def estimate_a3(ctx, pixel, index):
    # t(u) / ρ per channel at the vertices on remapping objects, u = max(n·ωi, 0) (PathSink's rho).
    sink = _per_path(ctx, pixel, index, extras=("n", "wi"), rho=_object_diffuse(ctx), T=driver.transparency(ctx, len(pixel)))
    return sink.L, {}, sink.T


def _per_path(ctx, pixel, index, extras=(), rho=None, ids=(), T=None):
    pixel, index = path._paths(pixel, index)
    sink = driver.PathSink(ctx, len(pixel), extras, rho, ids, T)
    driver.drive(ctx, driver.camera_wavefront(ctx, pixel, index), sink)
    return sink


def _object_diffuse(ctx):
    """(O, 3) diffuse colour of each object's first material (A3 replaces it by t(u))."""
    if getattr(ctx, "_object_diffuse", None) is None:
        O = len(ctx.scene.objects)
        out = np.ones((O, 3))
        for o in range(O):
            tris = np.nonzero(ctx.tri_obj == o)[0]
            if len(tris):
                out[o] = ctx.materials.diffuse[ctx.tri_mat[tris[0]]]
        ctx._object_diffuse = out
    return ctx._object_diffuse


def object_parts(ctx, pixel, index, T=None):
    """PT's L (N, 3) of N camera paths and, per remapping object o, the part of it carried by
    paths through o (the first vertex on o and everything after it) and that vertex's index.

    Returns L, ids (J,) the remapping objects, Lo (J, N, 3), depth (J, N) float64 (0 where no
    vertex is on o). T: (N,) the paths' transparency is added to (driver.transparency), or None."""
    ids = np.nonzero(ctx.remap.enabled)[0]
    sink = _per_path(ctx, pixel, index, ids=ids, T=T)
    return sink.L, ids, sink.Lo, sink.depth


def estimate_b(ctx, pixel, index):
    """PT plus, per remapping object o, the part of L_0 carried by paths through o."""
    T = driver.transparency(ctx, len(pixel))
    L, ids, Lo, _ = object_parts(ctx, pixel, index, T)
    return L, {_weight_pass(ctx, o): Lo[j] for j, o in enumerate(ids)}, T


def _weight_pass(ctx, o):
    return f"Weight {ctx.remap.names[o]}"


def finish_b(ctx):
    remap_ids = np.nonzero(ctx.remap.enabled)[0]

    def finish(film):
        C = film.image("Combined").astype(np.float64)
        H, W, _ = C.shape
        flat = C.reshape(-1, 3)
        yC = np.maximum(luminance(flat), 1e-12)
        out = flat.copy()
        total_f = np.zeros(len(flat))
        passes = {}
        for o in remap_ids:
            name = _weight_pass(ctx, o)
            fo = np.clip(luminance(film.image(name).reshape(-1, 3).astype(np.float64)) / yC, 0.0, 1.0)
            total_f += fo
            passes[name] = np.repeat(fo.reshape(H, W, 1), 3, axis=2).astype(np.float32)
        # Weights of several objects that overlap in a pixel are normalised to sum ≤ 1.
        scale = np.where(total_f > 1.0, 1.0 / np.maximum(total_f, 1e-12), 1.0)
        out = flat * (1.0 - np.minimum(total_f, 1.0))[:, None]
        for o in remap_ids:
            fo = passes[_weight_pass(ctx, o)][..., 0].reshape(-1) * scale
            To = ctx.remap.convert(flat, np.full(len(flat), o))        # Eq. 1, 2, 5 on pixels
            out += fo[:, None] * To
        passes["PT"] = C.astype(np.float32)
        return out.reshape(H, W, 3).astype(np.float32), passes
    return finish


def _weight_passes(ctx):
    return tuple(_weight_pass(ctx, o) for o in np.nonzero(ctx.remap.enabled)[0])


A1 = progressive.method("A1", estimate_a1, "A1 path tracing", warm=WARM)
A2 = progressive.method("A2", estimate_a2, "A2 path tracing", warm=WARM)
A3 = progressive.method("A3", estimate_a3, "A3 path tracing", warm=WARM)
B = progressive.method("B", estimate_b, "B path tracing", pass_names=_weight_passes,
                     finish=finish_b, warm=WARM)
