"""numba Fresnel terms: exact unpolarised dielectric, Schlick's and the F82-tint conductor."""
from __future__ import annotations

import math

from numba import njit

_J = dict(cache=True, nogil=True, error_model="numpy")
_MAXF = 1.7976931348623157e308


@njit(**_J)
def fresnel_dielectric(cos_i, eta):
    """Unpolarised Fresnel reflectance, relative IOR eta = η_t / η_i; 1 under total reflection."""
    c = abs(cos_i)
    g2 = eta * eta - 1.0 + c * c
    if not g2 > 0:
        return 1.0
    g = math.sqrt(g2)
    den_a = g + c
    den_b = c * (g - c) + 1.0
    if den_a == 0.0 or den_b == 0.0:
        # numpy: x / 0 -> ±inf or NaN; f is then NaN (-> 1) or +inf (-> the largest float).
        a = (g - c) / den_a if den_a != 0.0 else (math.nan if g - c == 0.0 else math.copysign(math.inf, g - c))
        b = (c * (g + c) - 1.0) / den_b if den_b != 0.0 else \
            (math.nan if c * (g + c) - 1.0 == 0.0 else math.copysign(math.inf, c * (g + c) - 1.0))
    else:
        a = (g - c) / den_a
        b = (c * (g + c) - 1.0) / den_b
    f = 0.5 * a * a * (1.0 + b * b)
    if f != f:
        return 1.0
    if f == math.inf:
        return _MAXF
    return f


@njit(**_J)
def schlick(f0, cos):
    """Schlick's Fresnel (3-tuple) for conductors, F0 = base colour."""
    m = min(max(1.0 - abs(cos), 0.0), 1.0)
    m2 = m * m
    m5 = m2 * m2 * m                                    # (x ** k calls libm pow: ~40 ns)
    return (f0[0] + (1.0 - f0[0]) * m5, f0[1] + (1.0 - f0[1]) * m5, f0[2] + (1.0 - f0[2]) * m5)


@njit(**_J)
def f82(f0, b, cos):
    """F82-tint conductor Fresnel (3-tuple): Schlick(F0, μ) − b μ (1 − μ)⁶, clamped to [0, 1]
    (Kutz et al. 2021; b = 0 is Schlick's)."""
    m = min(max(1.0 - abs(cos), 0.0), 1.0)
    m2 = m * m
    m5 = m2 * m2 * m
    c = abs(cos) * m5 * m
    return (min(max(f0[0] + (1.0 - f0[0]) * m5 - b[0] * c, 0.0), 1.0),
            min(max(f0[1] + (1.0 - f0[1]) * m5 - b[1] * c, 0.0), 1.0),
            min(max(f0[2] + (1.0 - f0[2]) * m5 - b[2] * c, 0.0), 1.0))

