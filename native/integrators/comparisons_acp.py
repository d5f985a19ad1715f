"""The comparison methods of paper §4.2: A1, A2, A3 (cel-shading extensions) and B (image blend).

Where the paper leaves a detail open the choice is written here and in the README:
- A1: at a camera-visible remapping vertex the pixel shows t(u), u = max(n·ωi, 0) with ωi the
  next-event direction toward a light (chosen ∝ power), shadows ignored as in cel shading. The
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
  through o (its direct diffuse and inter-reflection components): accumulated per sample by the
  backward sweep as the part of L_0 that passed a vertex on o.
"""
from __future__ import annotations

import numpy as np

from ..image_io import luminance
from . import path, progressive


def _remap_first(ctx, rec):
    """(N,) bool: the camera ray's first hit is a remapping object; and its object ids."""
    obj0 = rec.obj[0]
    return ctx.remap.is_remap(obj0), obj0


def estimate_a1(ctx, pixel, index):
    rec = path.trace(ctx, pixel, index, want=("n", "light_wi"))
    L = rec.sweep()
    m, obj0 = _remap_first(ctx, rec)
    if m.any():
        n = rec.extras["n"][0][m]
        wl = rec.extras["light_wi"][0][m]
        u = np.maximum(np.einsum("ij,ij->i", n, wl), 0.0)
        L[m] = ctx.remap.texture(u, obj0[m])
    return L, {}


def estimate_a2(ctx, pixel, index):
    rec = path.trace(ctx, pixel, index)
    L = rec.sweep()
    m, obj0 = _remap_first(ctx, rec)
    if m.any():
        direct = rec.D[0][m] + (rec.W[0][m] * rec.E[1][m] if len(rec.E) > 1 else 0.0)
        y = np.maximum(luminance(direct), 0.0)
        u = ctx.remap.u_of_y(y, obj0[m])                              # Eq. 2 with y = I
        L[m] = ctx.remap.texture(u, obj0[m])
    return L, {}


def estimate_a3(ctx, pixel, index):
    rec = path.trace(ctx, pixel, index, want=("n", "wi"))
    tri_obj_mat = _object_diffuse(ctx)
    for k in range(len(rec.E)):
        obj = rec.obj[k]
        m = ctx.remap.is_remap(obj)
        if not m.any():
            continue
        n, wi = rec.extras["n"][k][m], rec.extras["wi"][k][m]
        u = np.maximum(np.einsum("ij,ij->i", n, wi), 0.0)
        t = ctx.remap.texture(u, obj[m])
        rho = tri_obj_mat[obj[m]]
        scale = np.divide(t, rho, out=np.zeros_like(t), where=rho > 1e-6)
        rec.D[k][m] *= scale
        rec.W[k][m] *= scale
    return rec.sweep(), {}


def _object_diffuse(ctx):
    """(O, 3) diffuse colour of each object's first material (A3 replaces it by t(u))."""
    O = len(ctx.scene.objects)
    out = np.ones((O, 3))
    for o in range(O):
        tris = np.nonzero(ctx.tri_obj == o)[0]
        if len(tris):
            out[o] = ctx.materials.diffuse[ctx.tri_mat[tris[0]]]
    return out


def object_sweep(rec, ids, N):
    """Backward sweep of a PathRecord that also splits off, per object o in `ids`, the part of L_0
    carried by paths through o (the first vertex on o wins), and that vertex's index; N paths.

    Returns L (N, 3) float64, {o: L_o (N, 3)}, {o: k_o (N,) float64; 0 where no vertex is on o}."""
    L = np.zeros((N, 3))
    Lr = {o: np.zeros((N, 3)) for o in ids}
    Kr = {o: np.zeros(N) for o in ids}
    for k in range(len(rec.E) - 1, -1, -1):
        L = rec.E[k] + rec.D[k] + rec.W[k] * L
        for o in ids:
            on = rec.obj[k] == o
            Lr[o] = np.where(on[:, None], L, rec.W[k] * Lr[o])
            Kr[o] = np.where(on, float(k), Kr[o])
    return L, Lr, Kr


def estimate_b(ctx, pixel, index):
    """PT plus, per remapping object o, the part of L_0 carried by paths through o."""
    rec = path.trace(ctx, pixel, index)
    remap_ids = np.nonzero(ctx.remap.enabled)[0]
    L, Lr, _ = object_sweep(rec, remap_ids, len(pixel))
    return L, {_weight_pass(ctx, o): Lr[o] for o in remap_ids}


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


A1 = progressive.method("A1", estimate_a1, "A1 path tracing")
A2 = progressive.method("A2", estimate_a2, "A2 path tracing")
A3 = progressive.method("A3", estimate_a3, "A3 path tracing")
B = progressive.method("B", estimate_b, "B path tracing", pass_names=_weight_passes,
                     finish=finish_b)
