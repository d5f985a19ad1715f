"""numba diffuse reflection: Cycles' energy-preserving Oren–Nayar (Lambert below ON_MIN_ROUGHNESS)."""
from __future__ import annotations

import math

from numba import njit

_J = dict(cache=True, nogil=True, error_model="numpy")

from .geom import PI

ON_MIN_ROUGHNESS = 1e-5           # below: Lambert (as Cycles)


@njit(**_J)
def oren_nayar_G(c):
    """G(μ) of the Oren–Nayar directional albedo E(μ) = A π + B G(μ) (Fujii's improved model):
    sinθ (θ − 2/3 − sinθ cosθ) + (2/3) tanθ (1 − sin³θ); its expansion below μ = 1e-6."""
    if c < 1e-6:
        return (0.5 * PI - 2.0 / 3.0) - c
    s = math.sqrt(max(0.0, 1.0 - c * c))
    th = math.acos(min(c, 1.0))
    return s * (th - 2.0 / 3.0 - s * c) + 2.0 / 3.0 * (s / c) * (1.0 - s * s * s)


@njit(**_J)
def oren_nayar(sigma):
    """(A, B) of Fujii's improved Oren–Nayar f_ss = ρ (A + B s), s = ωi·ωo − μi μo, divided by
    max(μi, μo) where positive: A = 1 / (π + σ (π/2 − 2/3)), B = σ A. Cycles (4.3+) adds OpenPBR's
    multiple scattering, ρ E_ms (1 − E(μi)) (1 − E(μo)) with E(μ) = A π + B G(μ) and
    E_ms = ρ² Ē/(1 − Ē) / (π (1 − ρ (1 − Ē))), Ē = A π + (2π − 5.6)/3 B (bsdfs.MaterialTable): the
    white lobe's albedo is then 1 at every angle. σ < ON_MIN_ROUGHNESS: Lambert (1/π, 0)."""
    if sigma < ON_MIN_ROUGHNESS:
        return 1.0 / PI, 0.0
    a = 1.0 / (PI + sigma * (0.5 * PI - 2.0 / 3.0))
    return a, sigma * a



@njit(**_J)
def diffuse_f(rho, d_a, d_b, d_ms, ci, co, cos_io):
    """f (3, no cosine) of the diffuse lobe of colour rho for cosines ci > 0, co to its normal and
    cos_io = ωi·ωo: Lambert ρ/π (d_b = 0), else Oren–Nayar ρ (A + B s) + ρ d_ms (1 − E(μi)) with
    d_ms = E_ms (1 − E(μo)) (oren_nayar; Cycles' bsdf_oren_nayar_get_intensity)."""
    if d_b > 0:
        co = max(co, 0.0)
        s = cos_io - ci * co
        if s > 0:
            s /= max(ci, co)
        k = d_a + d_b * s
        km = 1.0 - (d_a * PI + d_b * oren_nayar_G(ci))
        return (rho[0] * (k + d_ms[0] * km), rho[1] * (k + d_ms[1] * km), rho[2] * (k + d_ms[2] * km))
    return (rho[0] / PI, rho[1] / PI, rho[2] / PI)
