"""What a shadow ray keeps crossing a surface of a per-hit material (native/kernels/shadow.py):
the transparent closures' weight of the material's program at the hit (shading/weights.py), as
Cycles' transparent shadows (shade_shadow.h: the shadow throughput times the shader's transparent
weight), a Mix Shader of two shaders summing its sides' (shading/hit.py: `mixes`)."""
from __future__ import annotations

import numpy as np
from numba import njit

from . import program as P
from .hit import _J, MAX_MIX_CHAIN, _run, hit_attributes
from .kinds import KIND_MIX
from .weights import transparent_weight


@njit(**_J)
def shadow_transmittance(sh, m, prim, b1, b2, p, n, ng, wo):
    """The fraction of light (3) a shadow ray keeps crossing material m (varying: sh[5][m]) at
    one hit: the transparent closures' weight (1 − Alpha for white ones), as Cycles' transparent
    shadows (shade_shadow.h: the shadow throughput times the transparent closures' weight), with
    the Light Path flags of a shadow ray."""
    camera = prim < 0           # False as a runtime bool (a literal would compile hit_attributes twice)
    attrs = hit_attributes(sh, prim, b1, b2, p, n, ng, wo, camera, sh[18][m])
    for k in range(len(attrs) // P.ATTR_BANK):
        attrs[k * P.ATTR_BANK + P.A_RAY + 1] = 1.0          # Is Shadow Ray
        attrs[k * P.ATTR_BANK + P.A_RAY + 5] = 0.0          # not a reflection ray
    out = np.empty(P.O_N)
    # A Mix Shader of two shaders: its own transparent weight (the Transparent BSDF Mixes above it)
    # plus, of its opacity α, (1 − Fac) × side 1's and Fac × side 2's: Cycles sums the weights of
    # every transparent closure of the shader. Depth first over at most MAX_MIX_CHAIN levels.
    ms = np.empty(2 * MAX_MIX_CHAIN + 2, np.int64)
    ws = np.empty(2 * MAX_MIX_CHAIN + 2)
    ms[0] = m
    ws[0] = 1.0
    top = 1
    t0 = t1 = t2 = 0.0
    while top > 0:
        top -= 1
        mm, w = ms[top], ws[top]
        _run(sh, mm, attrs, out)
        alpha = min(max(out[P.O_ALPHA], 0.0), 1.0)
        tw = transparent_weight(out, alpha)
        t0 += w * tw[0]
        t1 += w * tw[1]
        t2 += w * tw[2]
        if sh[7][mm] == KIND_MIX and alpha > 0.0 and top + 2 <= len(ms):
            f = min(max(out[P.O_MIX], 0.0), 1.0)
            ms[top], ws[top] = sh[17][mm, 0], w * alpha * (1.0 - f)
            ms[top + 1], ws[top + 1] = sh[17][mm, 1], w * alpha * f
            top += 2
    return (t0, t1, t2)
