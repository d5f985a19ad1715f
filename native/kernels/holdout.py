"""What a camera path takes off its pixel's alpha, as Cycles does (kernel/integrator/shade_surface.h
integrate_surface_holdout, shade_background.h integrate_background; kernel/film: the combined
pass's fourth channel sums each sample's "transparency" t, and alpha = saturate(1 − mean t)).

A path keeps the film's transparent background (Cycles' PATH_RAY_TRANSPARENT_BACKGROUND) while it
has only passed through transparent surfaces (its bounce, k − the surfaces passed, is 0). Along
such a path, with β its throughput:
  - a surface with a Holdout closure of weight h (records.Material.holdout, a Mix Shader's factor,
    per hit a Mix Shader's Holdout side weighed: shading/hit.closure_inputs) adds t = h · average(β);
    the Holdout part sends no light (an empty closure: the colour there is 0);
  - with Film > Transparent, the world it escapes to adds t = average(β), and the world's radiance
    is left out of the image (the suns and lights it meets stay: Cycles writes them as emission).
  - an object held out (Object Visibility > Holdout, a Holdout collection: state.Scene.holdout)
    adds t = average(β) where the path does not pass through it, and the path ends there: no
    emission, no light, no bounce (secondary rays see the object as it is).
Terms.T (N,) float64 sums t per path (empty: not kept, the world stays); native/film.py takes it.

Film > Transparent Glass (Cycles' LABEL_TRANSMIT_TRANSPARENT, kernel/closure/bsdf.h bsdf_sample,
integrator/path_state.h path_state_next): a transmission through glass whose α_x α_y is at most
r⁴ (r its Roughness Threshold, state.Scene.limits[7] in GLASS_UNIT, −1: off) keeps the path's
transparent background. Rays.cnt[:, 4] counts such bounces while it is kept, so the path has it
while every bounce so far was one (its bounce kb equals that count; kb = 0: the camera path).
"""
from __future__ import annotations

from numba import njit

from .bsdf import KIND_TRANSMISSION
from .materials import M_HOLDOUT, _mg

_J = dict(cache=True, nogil=True, error_model="numpy")
GLASS_UNIT = 1e-6          # limits[7]: the Roughness Threshold in these units


def glass_limit(film_transparent: bool, threshold) -> int:
    """limits[7] of a scene: Film > Transparent Glass's threshold (native.Scene
    .film_transparent_glass, None: off) in GLASS_UNIT, −1 when off or without Film > Transparent."""
    if not film_transparent or threshold is None:
        return -1
    return int(round(min(max(float(threshold), 0.0), 1.0) / GLASS_UNIT))


@njit(**_J)
def background_kept(cnt, i, kb):
    """Does ray i (its bounce kb) still have the film's transparent background (kb = 0, or every
    bounce a transparent-glass transmission: cnt[i, 4] = kb)?"""
    return kb == 0 or (cnt.shape[1] > 4 and kb == cnt[i, 4])


@njit(**_J)
def carry(nx_cnt, cnt, i, kept, lim, kind, s_a2):
    """The continuation's cnt[:, 4]: one more where the path had its transparent background
    (kept) and this bounce is a transmission through glass no rougher than the threshold
    (s_a2: the glass lobe's α²); kind −1: a pass-through (the count stays)."""
    if nx_cnt.shape[1] > 4:
        r = lim[7] * GLASS_UNIT
        step = kept and lim[7] >= 0 and kind == KIND_TRANSMISSION and s_a2 <= (r * r) * (r * r)
        nx_cnt[i, 4] = cnt[i, 4] + (1 if step else 0)


@njit(**_J)
def add(T, R, beta, i, h):
    """T[R] += h · average(β_i) (Cycles: average(holdout_weight · throughput))."""
    T[R] += h * (beta[i, 0] + beta[i, 1] + beta[i, 2]) * (1.0 / 3.0)


@njit(**_J)
def add_holdout(T, R, beta, i, mt, row, row2, w2):
    """The Holdout of the closure at a hit of path R (ray i): material-table row `row`, or
    (1 − w2) row + w2 row2 when row2 ≥ 0 (a Mix Shader evaluated on both sides)."""
    h = _mg(mt, M_HOLDOUT, row)
    if row2 >= 0:
        h = (1.0 - w2) * h + w2 * _mg(mt, M_HOLDOUT, row2)
    if h > 0.0:
        add(T, R, beta, i, h)


@njit(**_J)
def held_out(holdout, ob):
    """Is object ob held out (state.Scene.holdout)?"""
    return ob >= 0 and ob < len(holdout) and holdout[ob]


@njit(**_J)
def at_hit(T, R, beta, i, mt, through, row, row2, w2, held):
    """add_holdout of a per-hit material's closure (shading/hit.closure_inputs' through, row, row2,
    w2); where the ray passes through, only the weight w2 of a Holdout side met above (row2 ≥ 0);
    on a held-out object (held) nothing where it does not (at_surface adds all)."""
    if not through:
        if not held:
            add_holdout(T, R, beta, i, mt, row, row2, w2)
    elif row2 >= 0 and w2 > 0.0:
        add(T, R, beta, i, w2)


@njit(**_J)
def at_surface(T, R, beta, i, mt, row, per_hit, held):
    """A camera path at a surface it does not pass through: a held-out object takes all of
    average(β) (Cycles replaces its closures by a Holdout of weight 1 − its transparency, which
    the pass-through decision has taken), else a constant material its Holdout weight (a per-hit
    one's is at_hit's)."""
    if held:
        add(T, R, beta, i, 1.0)
    elif not per_hit:
        add_holdout(T, R, beta, i, mt, row, -1, 0.0)
