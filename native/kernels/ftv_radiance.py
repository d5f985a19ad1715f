"""The radiance of FTV's remapping vertices from the current estimates (paper §5, phase 2), in the
state's sorted order: one pass over the vertices, run over threads by sched.py.

    photon-mapping vertex   L = Le + ρ_d / π · E,  E = Φ / (π R² N_emitted) (PPM; Hachisuka 2008)
                            (+ the NEE direct irradiance Σ_j / M when taken)
    path-tracing vertex     L = (Σ_j c_j + rounds · Le) / Σ_j nt_j, or Le before any sub-path (§5.6)
    emission-only vertex    L = Le

The float64 operations are those of the numpy expressions they replace, in the same order, so
the radiance has the same bits.
"""
from __future__ import annotations

from collections import namedtuple

import math

from numba import njit

from .sched import claim, done

# PPM: num (n1, 3) float64 τ (PROGRESSIVE) or Σ_i Φ_i / r_i² (PROBABILISTIC); r2 (n1,) float64 R²
# (empty: 1, PROBABILISTIC); emitted photons; missed (n1,) int64 photons a hit point missed (empty:
# none); direct_sum (n1, 3) float64 and direct_n (n1,) int64 (empty: no NEE); rho_pi (n1, 3) ρ_d / π;
# Le (n1, 3). gathered: False before any photon (E = 0).
PhotonTerms = namedtuple("PhotonTerms", "num r2 emitted missed direct_sum direct_n rho_pi Le gathered")
# Path-tracing vertices: Le (n2, 3), num (n2, 3) Σ_j c_j, rounds (n2,) int64, den (n2,) float64.
GlossyTerms = namedtuple("GlossyTerms", "Le num rounds den")


@njit(cache=True, nogil=True)
def radiance_rows(ctr, chunk, V, order, ppm, pt, emit_Le, out, bad):
    """Row r of out (V, 3) float64: the radiance of the vertex order[r] (rows found in the order
    photon-mapping, path-tracing, emission-only); bad (V,) bool the rows that were not finite
    (set to 0)."""
    n1 = ppm.Le.shape[0]
    n2 = pt.Le.shape[0]
    has_r2 = ppm.r2.shape[0] > 0
    has_missed = ppm.missed.shape[0] > 0
    has_direct = ppm.direct_n.shape[0] > 0
    while True:
        a = claim(ctr, chunk, V)
        if a < 0:
            break
        b = min(V, a + chunk)
        for r in range(a, b):
            i = order[r]
            if i < n1:
                for c in range(3):
                    out[r, c] = 0.0
                if ppm.gathered:
                    e = ppm.emitted - (ppm.missed[i] if has_missed else 0)
                    if e > 0:
                        d = (math.pi * (ppm.r2[i] if has_r2 else 1.0)) * e
                        for c in range(3):
                            out[r, c] = ppm.num[i, c] / d
                if has_direct:
                    m = max(ppm.direct_n[i], 1)
                    for c in range(3):
                        out[r, c] += ppm.direct_sum[i, c] / m
                for c in range(3):
                    out[r, c] = out[r, c] * ppm.rho_pi[i, c] + ppm.Le[i, c]
            elif i < n1 + n2:
                g = i - n1
                for c in range(3):
                    if pt.den[g] > 0:
                        out[r, c] = (pt.rounds[g] * pt.Le[g, c] + pt.num[g, c]) / pt.den[g]
                    else:
                        out[r, c] = pt.Le[g, c]
            else:
                for c in range(3):
                    out[r, c] = emit_Le[i - n1 - n2, c]
            ok = math.isfinite(out[r, 0]) and math.isfinite(out[r, 1]) and math.isfinite(out[r, 2])
            bad[r] = not ok
            if not ok:
                for c in range(3):
                    out[r, c] = 0.0
        done(ctr, b - a)
