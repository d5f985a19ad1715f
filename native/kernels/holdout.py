"""What a camera path takes off its pixel's alpha, as Cycles does (kernel/integrator/shade_surface.h
integrate_surface_holdout, shade_background.h integrate_background; kernel/film: the combined
pass's fourth channel sums each sample's "transparency" t, and alpha = saturate(1 − mean t)).

A path keeps the film's transparent background (Cycles' PATH_RAY_TRANSPARENT_BACKGROUND) while it
has only passed through transparent surfaces (its bounce, k − the surfaces passed, is 0). Along
such a path, with β its throughput:
  - a surface with a Holdout closure of weight h (records.Material.holdout, a Mix Shader's factor)
    adds t = h · average(β); the Holdout part sends no light (an empty closure: the colour there
    is 0);
  - with Film > Transparent, the world it escapes to adds t = average(β), and the world's radiance
    is left out of the image (the suns and lights it meets stay: Cycles writes them as emission).
Terms.T (N,) float64 sums t per path (empty: not kept, the world stays); native/film.py takes it.
"""
from __future__ import annotations

from numba import njit

from .materials import M_HOLDOUT, _mg

_J = dict(cache=True, nogil=True, error_model="numpy")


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
