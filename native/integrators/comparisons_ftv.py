"""The comparison methods of paper §5.4: cel shading [LMHB00] ("CEL") and image processing ("IMAGE").

CEL — cel shading [LMHB00]. The remapping object shows t(u) with u = max(n · l, 0), n its
shading normal (turned toward the viewer) and l the unit direction from the shading point to
"the light": the analytic light of largest power, a sphere (point/spot) or area light taken as
a point at its centre, a sun as its direction (§5.4: "we treat it as a point light at its
centre"); a scene lit only by emissive meshes uses their power-weighted centroid, one lit only
by the world uses u = 1. No shadows, no w (cel shading outputs the texture colour). Where the
cel colour shows: wherever the camera sees the remapping object directly or through delta
(mirror / smooth glass) bounces only — what a rasteriser with ray-traced reflections of a toon
material shows. A Holdout there (its weight h) and Object > Holdout take off the pixel's alpha as
in PT (h of the cel colour and of average(β); all of it on a held-out object); a per-hit Mix
Shader's Holdout side takes its material's constant weight (the Mix at its Fac's own value). Everything else is lit and rendered by PT (settings.samples), with the
remapping object's physical material (so diffuse inter-reflections and shadows of it are
photorealistic).

IMAGE — the image-processing method of §5.4 / Fig. 9, generalised to N remapping objects.
From one PT render (settings.samples) with per-object weight passes accumulated in the backward
sum (method B's approach, native/integrators/comparisons_acp.py: the part of L_0 carried by
paths through object o, from the path's first vertex on o on):
  f_o   weight image (Fig. 9 fr, fl): lum(part of C through o) / lum(C), clamped to [0, 1] —
        the sum of o's direct reflection and inter-reflection components in the pixel;
  c_o   converted image (Fig. 9 cr, cl): f_o · T_o(C) + (1 − f_o) · C, with T_o(C) = w · t_o(u(y(C)))
        applied to the pixel value (Eq. 1, 2, 5);
  fd    mixing weights (Fig. 9 fd): the paper picks, where remapping objects reflect each
        other, the pixels "that have the higher reflection count", so that each sphere shows
        the other's conversion in its reflection. We record per object the luminance-weighted
        mean bounce index d_o of the first vertex on o; each pixel shows c_{o*} with
        o* = argmax_o d_o among objects with f_o > F_MIN (ties: the larger f_o); pixels where
        no remapping object carries that share show C. F_MIN = 0.25: an object is a candidate
        where it carries at least a quarter of the pixel's light (its reflection is visible).
        A threshold near 0 lets faint indirect light through the other sphere win nearly every
        pixel — floor and walls included — so the spheres show the other's barely converted
        image: on fig12 (bench/evaluate.py --full, docs/results.md) a threshold of 1e-3 leaves
        0.09 of the remapping pixels in ramp colours, 0.25 leaves 0.92. With two objects this is the paper's
        output = cl · fd + cr · (1 − fd) with a binary fd = [o* = second object].
Passes: "PT", "Weight <o>" (f_o, grey), "Converted <o>" (c_o), "Select" (index of o* + 1 as
grey, 0 where none; for two objects its value 2 is the paper's fd = 1).
"""
from __future__ import annotations

import numpy as np

from ..image_io import luminance
from ..kernels import state
from ..lights import SUN
from . import driver, path, progressive
from .comparisons_acp import WARM, object_parts

F_MIN = 0.25        # share of the pixel's light an object needs to be chosen by fd (see above)


# -- CEL ------------------------------------------------------------------------------------------

class _CelLight:
    """Where cel shading's single light is: a point (pos) or a direction (toward)."""

    def __init__(self, ctx):
        lights = ctx.lights
        self.pos = None
        self.toward = None
        n = lights.count
        if n:
            i = int(np.argmax(lights.power[:n]))
            if lights.kind[i] == SUN:
                self.toward = -lights.normal[i]
            else:
                self.pos = lights.pos[i].copy()
        elif len(lights.emit_tri):
            w = lights.tri_area * luminance(lights.tri_Le)
            self.pos = (lights.tri_p.mean(axis=1) * w[:, None]).sum(axis=0) / max(w.sum(), 1e-30)

    def u(self, p, n):
        if self.toward is not None:
            return np.maximum(n @ self.toward, 0.0)
        if self.pos is None:
            return np.ones(len(p))
        v = self.pos - p
        lv = np.maximum(np.linalg.norm(v, axis=1), 1e-30)
        return np.maximum(np.einsum("ij,ij->i", n, v) / lv, 0.0)


def _cel_hook(ctx):
    light = _CelLight(ctx)

    def hook(p, n, ng, wo, obj):
        # Turn the shading normal to the viewer's side (as a closure does).
        side = np.where(np.einsum("ij,ij->i", ng, wo) >= 0, 1.0, -1.0)[:, None]
        u = light.u(p, n * side)
        return ctx.remap.texture(u, obj)
    return hook


def _cel_holdouts(ctx, k, rays, c, sh, T):
    """(K,) the share of the cel colour left at the remapping hits of rays c (bounce k), after
    what they take off the alpha, as the path kernel does (kernels/holdout.py) where the path
    still has its transparent background: a held-out object all of average(β) (no colour), a
    Holdout of weight h (records.Material.holdout of the hit's material) h · average(β) and
    1 − h of the colour. T: the sink's transparency (None: not kept, nothing held out)."""
    keep = np.ones(len(c))
    if T is None:
        return keep
    kb = k - rays.cnt[c, 3]
    bg = (kb == 0) | ((kb == rays.cnt[c, 4]) if rays.cnt.shape[1] > 4 else False)
    h = np.minimum(ctx.materials.holdout[sh.mat], 1.0)
    if len(ctx.held):
        h = np.where(ctx.held[sh.obj], 1.0, h)
    h = np.where(bg, h, 0.0)
    np.add.at(T, rays.row[c], h * rays.beta[c].mean(axis=1))
    return 1.0 - h


def estimate_cel(ctx, pixel, index):
    """PT whose paths end, while every bounce so far is delta (the camera ray included), at the
    first remapping surface they reach, with β · t(u) there (driver.drive with STOP_AT_REMAP kept
    on delta continuations only)."""
    if not hasattr(ctx, "_cel_hook"):
        ctx._cel_hook = _cel_hook(ctx)
    sink = driver.SumSink(len(pixel), driver.transparency(ctx, len(pixel)))

    def on_bounce(k, rays, hits, out):
        c = np.flatnonzero(out.event == state.REMAPPING)
        if len(c):
            sh = path.SurfaceHit(ctx, hits, c)
            keep = _cel_holdouts(ctx, k, rays, c, sh, sink.T)
            sink.L[rays.row[c]] += (rays.beta[c] * keep[:, None]) * ctx._cel_hook(sh.p, sh.n, sh.ng, -rays.d[c], sh.obj)

    def on_next(k, rays):
        rays.flags[rays.prev_pdf != 0] = 0

    driver.drive(ctx, driver.camera_wavefront(ctx, pixel, index, flags=state.STOP_AT_REMAP), sink, on_bounce=on_bounce,
                 on_next=on_next)
    return sink.L, {}, sink.T


CEL = progressive.method("CEL", estimate_cel, "CEL path tracing", warm=WARM)


# -- IMAGE ----------------------------------------------------------------------------------------

def _weight_pass(ctx, o):
    return f"Weight {ctx.remap.names[o]}"


def _depth_pass(ctx, o):
    return f"Depth {ctx.remap.names[o]}"


def estimate_image(ctx, pixel, index):
    """PT plus, per remapping object o, the part of L_0 through o and its first-vertex depth."""
    T = driver.transparency(ctx, len(pixel))
    L, ids, Lo, depth = object_parts(ctx, pixel, index, T)   # method B's parts, first vertex wins
    extra = {}
    for j, o in enumerate(ids):
        extra[_weight_pass(ctx, o)] = Lo[j]
        dep = np.zeros((len(L), 3))
        dep[:, 0] = np.maximum(luminance(Lo[j]), 0.0) * depth[j]
        extra[_depth_pass(ctx, o)] = dep
    return L, extra, T


def finish_image(ctx):
    ids = np.nonzero(ctx.remap.enabled)[0]

    def finish(film):
        C = film.image("Combined").astype(np.float64)
        H, W, _ = C.shape
        flat = C.reshape(-1, 3)
        yC = np.maximum(luminance(flat), 1e-12)
        passes = {"PT": C.astype(np.float32)}
        f = np.zeros((len(ids), len(flat)))
        depth = np.full((len(ids), len(flat)), -1.0)
        conv = []
        for j, o in enumerate(ids):
            Lo = film.image(_weight_pass(ctx, o)).reshape(-1, 3).astype(np.float64)
            yo = np.maximum(luminance(Lo), 0.0)
            f[j] = np.clip(yo / yC, 0.0, 1.0)                                   # Fig. 9 fr, fl
            d = film.image(_depth_pass(ctx, o)).reshape(-1, 3)[:, 0].astype(np.float64)
            depth[j] = np.where(yo > 0, d / np.maximum(yo, 1e-30), -1.0)
            To = ctx.remap.convert(flat, np.full(len(flat), o))                  # Eq. 1, 2, 5 on pixels
            co = f[j][:, None] * To + (1.0 - f[j])[:, None] * flat               # Fig. 9 cr, cl
            conv.append(co)
            name = ctx.remap.names[o]
            passes[f"Weight {name}"] = np.repeat(f[j].reshape(H, W, 1), 3, axis=2).astype(np.float32)
            passes[f"Converted {name}"] = co.reshape(H, W, 3).astype(np.float32)
        out = flat.copy()
        sel = np.full(len(flat), -1)
        if len(ids):
            score = np.where(f > F_MIN, depth, -np.inf)
            best = score.max(axis=0)
            # Among objects at the best depth, the larger weight wins.
            tie = np.where(score == best[None, :], f, -1.0)
            pick = np.argmax(tie, axis=0)
            has = np.isfinite(best)
            sel = np.where(has, pick, -1)
            stack = np.stack(conv)                                               # (n, P, 3)
            rows = np.nonzero(has)[0]
            out[rows] = stack[pick[rows], rows]                                  # Fig. 9 output
        passes["Select"] = np.repeat((sel + 1).reshape(H, W, 1), 3, axis=2).astype(np.float32)
        out = np.where(np.isfinite(out), out, 0.0)
        return out.reshape(H, W, 3).astype(np.float32), passes
    return finish


def _image_passes(ctx):
    return tuple(n for o in np.nonzero(ctx.remap.enabled)[0] for n in (_weight_pass(ctx, o), _depth_pass(ctx, o)))


IMAGE = progressive.method("IMAGE", estimate_image, "IMAGE path tracing", pass_names=_image_passes,
                                    finish=finish_image, warm=WARM)
