"""Closure weights a per-hit material's program outputs imply (native/shading/hit.closure_inputs and
shadow_transmittance): the transparent closures' weight, the pass-through tint of a ray that
crosses the surface, and the glossy lobe's anisotropic aspect."""
from __future__ import annotations

import math

from numba import njit

from . import program as P
from .kinds import KIND_GLOSSY

_J = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_J)
def aniso_aspect(kind, a):
    """The glossy lobe's aspect (records.Material.glossy_aspect) of Blender's anisotropy a, as
    the exporter maps a constant one (gistyle_addon/export/material.py): Principled Anisotropic
    √(1 − 0.9 a), a in [0, 1]; Glossy Anisotropy (clamped to ±0.99, |a| ≤ 1e-4 isotropic as
    Cycles' svm closure) 1 / (1 − a) for a > 0, 1 + a below."""
    if kind == KIND_GLOSSY:
        a = min(max(a, -0.99), 0.99)
        if abs(a) <= 1e-4:
            return 1.0
        return 1.0 / (1.0 - a) if a > 0.0 else 1.0 + a
    return math.sqrt(1.0 - 0.9 * min(max(a, 0.0), 1.0))


@njit(**_J)
def transparent_weight(out, alpha):
    """The transparent closures' weight (3) of program outputs out at opacity alpha: O_TRANSP,
    or 1 − alpha (white) where the program leaves it unset (< 0)."""
    if out[P.O_TRANSP] < 0.0:
        return (1.0 - alpha, 1.0 - alpha, 1.0 - alpha)
    return (max(out[P.O_TRANSP], 0.0), max(out[P.O_TRANSP + 1], 0.0), max(out[P.O_TRANSP + 2], 0.0))


@njit(**_J)
def through_tint(out, alpha):
    """What a ray that passes through (probability 1 − alpha) is multiplied by: the transparent
    closures' weight / (1 − alpha) (white for a white Transparent BSDF or Alpha)."""
    if out[P.O_TRANSP] < 0.0 or not alpha < 1.0:
        return (1.0, 1.0, 1.0)
    w = transparent_weight(out, alpha)
    k = 1.0 / (1.0 - alpha)
    return (w[0] * k, w[1] * k, w[2] * k)
