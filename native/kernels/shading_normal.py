"""numba shading-normal correction for specular lobes (bsdfs.valid_specular_normal)."""
from __future__ import annotations

import math

from numba import njit

_J = dict(cache=True, nogil=True, error_model="numpy")

from .geom import dot


@njit(**_J)
def valid_specular_normal(ng, wo, n):
    """bsdfs.valid_specular_normal for one point: n bent toward ng until reflect(wo, n')·ng ≥
    min(0.9 (wo·ng), 0.01), by 40 bisection steps on the angle from ng."""
    wz = dot(wo, ng)
    t = min(0.9 * wz, 0.01)
    r_n = 2.0 * dot(n, wo) * dot(n, ng) - wz
    if not r_n < t:
        return n
    dn = dot(n, ng)
    x = (n[0] - dn * ng[0], n[1] - dn * ng[1], n[2] - dn * ng[2])
    xl = math.sqrt(dot(x, x))
    if xl > 1e-12:
        x = (x[0] / max(xl, 1e-12), x[1] / max(xl, 1e-12), x[2] / max(xl, 1e-12))
    else:
        x = (0.0, 0.0, 0.0)
    phi_n = math.atan2(xl, dn)
    wx = dot(wo, x)
    lo = 0.0
    hi = phi_n
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        c = math.cos(mid)
        s = math.sin(mid)
        if 2.0 * (wx * s + wz * c) * c - wz >= t:
            lo = mid
        else:
            hi = mid
    s = math.sin(lo)
    c = math.cos(lo)
    return (s * x[0] + c * ng[0], s * x[1] + c * ng[1], s * x[2] + c * ng[2])



@njit(**_J)
def closure_normals(ng, wo, n, specular):
    """The frame normal of a closure and which of its lobes can reflect light, as Cycles sets its
    closures up (svm closure nodes, bsdf_util.h, bsdf.h). ng is flipped to wo's side; n is the
    shading normal (interpolated, or a Normal Map's / Bump's output) on the same side flip.

    - Specular lobes (glossy, glass, coat) take n bent by valid_specular_normal (Cycles'
      maybe_ensure_valid_specular_reflection: unchanged where n == ng or the reflection stays
      above the surface). A microfacet lobe reflects nothing when its normal faces away from the
      viewer (its cosine with wo ≤ 0): k_s = 0.
    - Diffuse-type lobes (diffuse, sheen) keep n. Where n points into the surface (n·ng ≤ 0),
      every light on the front is on the other side of n (bump_shadowing_term returns 0 and the
      lobe's own cosine is ≤ 0): k_d = 0. A Normal Map's world normal pointing into the surface
      renders black, as in Cycles.

    Returns (frame normal, k_d, k_s) with k_d, k_s in {0, 1}; the frame normal is the specular
    one where specular lobes are present and reflect, else n where it faces wo, else ng."""
    k_d = 1.0 if dot(n, ng) > 0.0 else 0.0
    if specular:
        ns = valid_specular_normal(ng, wo, n)
        if dot(ns, wo) > 0.0:
            return ns, k_d, 1.0
        return ng, k_d, 0.0
    if dot(n, wo) < 1e-4:
        return ng, k_d, 1.0
    return n, k_d, 1.0


@njit(**_J)
def bump_params(ns, n_raw, side, n, t, b):
    """(α², the smooth normal in the frame) of the bump shadowing term for a closure whose
    shading normal n_raw (a Normal Map's or Bump's output) is not the smooth normal ns (the
    interpolated one); side: ±1, the flip to the viewer's side; (t, b, n) the closure's frame.
    Cycles (closure/bsdf_util.h, bump_shadowing_term; Conty Estevez et al. 2019, "A
    Microfacet-Based Shadowing Function to Solve the Bump Terminator Problem"): α² =
    min(0.125 tan² θd, 1) with cos θd = |ns·n_raw|. (−1, ·): no term (n_raw is ns)."""
    if n_raw[0] == ns[0] and n_raw[1] == ns[1] and n_raw[2] == ns[2]:
        return -1.0, (0.0, 0.0, 1.0)
    cd = min(abs(dot(ns, n_raw)), 1.0)
    a2 = min(max(0.125 * (1.0 / max(cd * cd, 1e-12) - 1.0), 0.0), 1.0)
    s = (ns[0] * side, ns[1] * side, ns[2] * side)
    return a2, (dot(s, t), dot(s, b), dot(s, n))


@njit(**_J)
def bump_shadowing(a2, ns_l, wi_l, n_l):
    """Cycles' bump shadowing term of a diffuse-type lobe of normal n_l for local wi (bump_params:
    a2, ns_l the smooth normal Ns in the frame): 0 where wi and n_l lie on opposite sides of Ns,
    else the GGX G1 = 1 / (1 + Λ(|Ns·wi|)) of α² a2 (1 where |Ns·n_l| or |Ns·wi| is 1, 0 below
    |Ns·wi| = 10⁻⁶). a2 < 0: 1 (no bump)."""
    if a2 < 0.0:
        return 1.0
    c_si = dot(ns_l, wi_l)
    c_sn = dot(ns_l, n_l)
    if c_si * c_sn * dot(wi_l, n_l) < 0.0:
        return 0.0
    ci = abs(c_si)
    if abs(c_sn) >= 1.0 or ci >= 1.0:
        return 1.0
    if ci < 1e-6:
        return 0.0
    c2 = ci * ci
    return 2.0 / (1.0 + math.sqrt(1.0 + a2 * (1.0 - c2) / c2))
