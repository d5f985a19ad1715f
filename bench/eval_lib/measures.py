"""What the evaluation measures on one image: errors, texture fidelity, boundary sharpness.

    ids = object_ids(scene)                      # (H, W) int64: object seen in the whole pixel
    m   = remap_mask(scene, ids)                 # (H, W) bool: pixels fully on remapping objects
    errors(img, ref, m)                          # rmse / rel_mse, whole image and mask
    fidelity(img, w_ref, scene, ids)             # share of on-ramp pixels (definition below)
    boundary_width(img, scene, ids)              # 10–90 % width of two-colour ramp boundaries

Images are (H, W, 3) float arrays, row 0 = top (native.render.Result.rgb).

Texture fidelity (ours; the paper: FTV "provides the remapping result with only the colours of
the specified input texture", §6, while ACP mixes them, §4.3). The output of Eq. 5 is w · t(u):
a ramp colour times a non-negative luminance weight w (Eq. 1). For a remapping object o with
ramp table T_o (K, 3) and its lookup mode:
  * S_o, the colours t(u) can take: for LINEAR, the polyline T_0 → T_1 → … → T_{K−1}; for
    CONSTANT (quantised ramps), only the table's distinct entries (a mix of two stops is not a
    ramp colour); a one-entry ramp is a single point.
  * A pixel colour c_p (a pixel fully on o, `object_ids`) explained by the ramp colour s has the
    weight w_p(s) = Y(c_p) / Y(s) (Y = CIE Y, native.image_io.luminance), and its distance to s
    is ‖c_p / w_p(s) − s‖₂. Relative to ‖s‖ this is ‖ĉ − ŝ‖ / ‖ŝ‖ with x̂ = x / Y(x): the colours
    normalised to unit luminance. A segment of S_o normalises to a segment (central projection
    keeps lines), so S̃_o = {ŝ} is again a polyline / point set; ramp entries with Y < 1e−6
    (black) carry no hue: segments touching them reduce to their other end point.
  * d_p = min_{ŝ ∈ S̃_o} ‖ĉ_p − ŝ‖ / ‖ŝ*‖ (ŝ* the nearest point), and p is on the ramp when
    d_p ≤ TOL = 0.1 (within 10 %). Pixels with Y(c_p) < W_FLOOR carry no colour and are not
    counted. fidelity = share of counted pixels on the ramp.
So fidelity asks whether every pixel shows one ramp colour at some brightness; whether it is
the right colour for the pixel's luminance (u from Eq. 2) is what the error against the method's
reference measures. A ramp whose colours are all grey (fig04's white ramp) makes every grey
pixel faithful, PT's included. Reflections of other objects on glossy remapping objects add
colour that is not w · t(u) and lower every method's fidelity there (fig12).

Boundary sharpness (paper §4.3, Fig. 5) reuses bench/bench_acp.py `blur_width` (10–90 % band
area / boundary length, in pixels, on the share f = R / (R + B) of a red/blue ramp). For any
ramp with exactly two distinct colours c0, c1 the pixel is first decomposed by non-negative
least squares as c ≈ a·c0 + b·c1 and (b, ·, a) is handed to blur_width as (R, ·, B), so f =
b / (a + b) is the share of the second colour whatever the two colours are (for the red/blue
ramp this is blur_width's own f up to the 0.05 cross-talk).
"""
from __future__ import annotations

import os
import sys

import numpy as np

_BENCH = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if _BENCH not in sys.path:
    sys.path.insert(0, _BENCH)

from bench_acp import blur_width  # noqa: E402  (the §4.3 definition, reused)

from native import Settings  # noqa: E402
from native.image_io import luminance  # noqa: E402
from native.metrics import rel_mse, rmse  # noqa: E402

TOL = 0.10          # relative tolerance of "on the ramp"
W_FLOOR = 1e-3      # weights below this carry no colour information
ID_SAMPLES = 4      # box-filtered camera samples per pixel for the object-id buffer
MIXED, NONE = -2, -1


def object_ids(scene, samples: int = ID_SAMPLES) -> np.ndarray:
    """(H, W) int64: the object every one of `samples` box-filtered first hits in the pixel
    lands on; NONE (−1) when all miss, MIXED (−2) when they disagree (edge pixels).

    Uses native.integrators.path.trace (1 spp per call, box filter): rec.obj[0] is the object of
    vertex 0, the camera ray's first hit."""
    from native.integrators import path
    ctx = path.Context(scene, Settings(filter_type="BOX").validated())
    try:
        n = scene.width * scene.height
        first = None
        ids = None
        for k in range(samples):
            rec = path.trace(ctx, np.arange(n), np.full(n, k, np.uint32))
            o = np.asarray(rec.obj[0], np.int64) if rec.obj else np.full(n, NONE, np.int64)  # (n,)
            if first is None:
                first, ids = o, o.copy()
            else:
                ids[o != first] = MIXED
    finally:
        ctx.close()
    return ids.reshape(scene.height, scene.width)


def remap_ids(scene) -> list:
    return [i for i, o in enumerate(scene.objects) if o.remap.enabled]


def remap_mask(scene, ids: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels fully covered by (any) remapping object."""
    m = np.zeros(ids.shape, bool)
    for i in remap_ids(scene):
        m |= ids == i
    return m


def errors(img, ref, mask) -> dict:
    """RMSE and relative MSE (native.metrics) on the whole image and on `mask` alone."""
    img = np.asarray(img, np.float32)[..., :3]
    ref = np.asarray(ref, np.float32)[..., :3]
    out = {"rmse": rmse(img, ref), "rel_mse": rel_mse(img, ref)}
    if mask is not None and mask.any():
        out["rmse_mask"] = rmse(img, ref, mask)
        out["rel_mse_mask"] = rel_mse(img, ref, mask)
    else:
        out["rmse_mask"] = out["rel_mse_mask"] = float("nan")
    return out


# ---- texture fidelity ----------------------------------------------------------------------------

def ramp_colour_set(ramp, lookup: str):
    """The set S of colours t(u) can take: ("points", (P, 3)) or ("polyline", (P, 3))."""
    t = np.asarray(ramp, np.float64).reshape(-1, 3)
    if lookup == "CONSTANT" or len(t) == 1:
        return "points", np.unique(t, axis=0)
    keep = np.ones(len(t), bool)
    keep[1:] = np.any(t[1:] != t[:-1], axis=1)           # drop repeated consecutive entries
    t = t[keep]
    return ("points", t) if len(t) == 1 else ("polyline", t)


def distance_to_set(c: np.ndarray, kind: str, pts: np.ndarray):
    """For colours c (N, 3): distance (N,) to the set and the nearest point of it (N, 3)."""
    c = np.asarray(c, np.float64)
    N = len(c)
    best_d = np.full(N, np.inf)
    best_q = np.zeros((N, 3))
    step = max(1, (1 << 22) // max(len(pts), 1))         # bound the (n, P, 3) temporaries
    for a in range(0, N, step):
        x = c[a:a + step]                                # (n, 3)
        if kind == "points":
            q = np.broadcast_to(pts[None], (len(x),) + pts.shape)               # (n, P, 3)
        else:
            p0, p1 = pts[:-1], pts[1:]                                          # (S, 3) segments
            e = p1 - p0
            ee = np.maximum(np.einsum("sk,sk->s", e, e), 1e-30)
            tt = np.clip(np.einsum("nsk,sk->ns", x[:, None] - p0[None], e) / ee, 0.0, 1.0)   # (n, S)
            q = p0[None] + tt[..., None] * e[None]                              # (n, S, 3)
        d = np.linalg.norm(x[:, None] - q, axis=2)                              # (n, P|S)
        j = np.argmin(d, axis=1)
        best_d[a:a + step] = d[np.arange(len(x)), j]
        best_q[a:a + step] = q[np.arange(len(x)), j]
    return best_d, best_q


def normalised_colour_set(ramp, lookup: str):
    """S̃: the ramp's colour set with every colour divided by its luminance Y.

    Returns (points (P, 3), segments (S, 2, 3)); either may be empty."""
    kind, pts = ramp_colour_set(ramp, lookup)
    y = luminance(pts)
    lit = y >= 1e-6
    hat = np.where(lit[:, None], pts / np.where(lit, y, 1.0)[:, None], 0.0)
    if kind == "points":
        return hat[lit], np.zeros((0, 2, 3))
    seg = lit[:-1] & lit[1:]
    segments = np.stack([hat[:-1][seg], hat[1:][seg]], axis=1)
    in_seg = np.zeros(len(pts), bool)
    in_seg[:-1] |= seg
    in_seg[1:] |= seg
    return hat[lit & ~in_seg], segments


def _nearest(c, points, segments):
    d = np.full(len(c), np.inf)
    q = np.zeros((len(c), 3))
    if len(points):
        dp, qp = distance_to_set(c, "points", points)
        d, q = dp, qp
    for a, b in segments:
        ds, qs = distance_to_set(c, "polyline", np.stack([a, b]))
        better = ds < d
        d[better], q[better] = ds[better], qs[better]
    return d, q


def fidelity(img, scene, ids, tol: float = TOL) -> dict:
    """Texture fidelity (module docstring) of image (H, W, 3) on the remapping objects.

    Returns share (nan when no pixel counts), n (counted pixels), median_d (median d_p)."""
    img = np.asarray(img, np.float64)[..., :3]
    on, total, rel = 0, 0, []
    for o in remap_ids(scene):
        r = scene.objects[o].remap
        m = ids == o
        if not m.any():
            continue
        c = img[m]                                                              # (n, 3)
        y = luminance(c)
        ok = np.isfinite(y) & (y >= W_FLOOR)
        if not ok.any():
            continue
        points, segments = normalised_colour_set(r.ramp, r.lookup)
        if not len(points) and not len(segments):
            continue                                                            # an all-black ramp
        chat = c[ok] / y[ok, None]
        d, q = _nearest(chat, points, segments)
        d = d / np.maximum(np.linalg.norm(q, axis=1), 1e-12)
        on += int((d <= tol).sum())
        total += int(ok.sum())
        rel.append(d)
    if total == 0:
        return {"share": float("nan"), "n": 0, "median_d": float("nan")}
    return {"share": on / total, "n": total, "median_d": float(np.median(np.concatenate(rel)))}


# ---- boundary sharpness --------------------------------------------------------------------------

def two_colours(ramp):
    """The two distinct colours (2, 3) of a ramp, in ramp order, or None."""
    t = np.asarray(ramp, np.float64).reshape(-1, 3)
    _, first = np.unique(t, axis=0, return_index=True)
    if len(first) != 2:
        return None
    return t[np.sort(first)]


def two_colour_shares(img, c0, c1) -> np.ndarray:
    """(H, W, 3) image (b, 0, a) with c ≈ a·c0 + b·c1, a, b ≥ 0 (non-negative least squares
    over the three channels, solved in closed form for two unknowns)."""
    c = np.asarray(img, np.float64)[..., :3].reshape(-1, 3)                     # (N, 3)
    A = np.stack([c0, c1], axis=1)                                              # (3, 2)
    G = A.T @ A
    rhs = c @ A                                                                 # (N, 2)
    ab = rhs @ np.linalg.inv(G).T                                               # unconstrained
    # Where one coefficient is negative, the best non-negative fit uses the other colour alone.
    a_only = np.maximum(rhs[:, 0] / G[0, 0], 0.0)
    b_only = np.maximum(rhs[:, 1] / G[1, 1], 0.0)
    neg_a, neg_b = ab[:, 0] < 0, ab[:, 1] < 0
    ab[neg_a] = np.stack([np.zeros(neg_a.sum()), b_only[neg_a]], axis=1)
    ab[neg_b & ~neg_a] = np.stack([a_only[neg_b & ~neg_a], np.zeros((neg_b & ~neg_a).sum())], axis=1)
    out = np.zeros_like(c)
    out[:, 0], out[:, 2] = ab[:, 1], ab[:, 0]
    return out.reshape(np.asarray(img).shape[:2] + (3,))


def interior(m: np.ndarray) -> np.ndarray:
    """Pixels of m whose four neighbours are in m too (as bench_acp.blur uses)."""
    inner = np.zeros_like(m)
    inner[1:-1, 1:-1] = m[1:-1, 1:-1] & m[:-2, 1:-1] & m[2:, 1:-1] & m[1:-1, :-2] & m[1:-1, 2:]
    return inner


def boundary_width(img, scene, ids) -> float:
    """Mean 10–90 % boundary width (px) over the remapping objects whose ramp has exactly two
    colours, weighted by their interior pixel counts; nan when none has a boundary."""
    widths, weights = [], []
    for o in remap_ids(scene):
        cc = two_colours(scene.objects[o].remap.ramp)
        if cc is None:
            continue
        inner = interior(ids == o)
        if inner.sum() < 4:
            continue
        shares = two_colour_shares(img, cc[0], cc[1])
        f = shares[..., 0] / np.maximum(shares[..., 0] + shares[..., 2], 1e-12)
        fin = f[inner]
        if not ((fin > 0.5).any() and (fin < 0.5).any()):
            continue                                      # no boundary on this object
        widths.append(blur_width(shares, inner))
        weights.append(float(inner.sum()))
    if not widths:
        return float("nan")
    return float(np.average(widths, weights=weights))
