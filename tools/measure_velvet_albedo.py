"""Tabulate the directional albedo of Cycles' Ashikhmin velvet (native/kernels/sheen.py) and write
native/data/velvet_albedo.npz.

    .venv/bin/python tools/measure_velvet_albedo.py [--out native/data/velvet_albedo.npz] [--strata 256]

E(μo, σ) = ∫ f cos θi dωi at SHEEN_N × SHEEN_N nodes: roughness r = i/(N − 1) (σ = max(r, 0.01), as
Cycles clamps it) × μo = j/(N − 1), node 0 of μo at a tenth of a step (μo = 0 is edge-on, where
the lobe is cut off), by the lobe's own sampling (h from D cos θh, sheen.velvet_sample) on a
strata × strata stratified grid: E = mean of f cos θi / pdf over the samples (0 below the
horizon). The weight is at most 2, so the estimate's standard error is below 2 / strata (~0.008
at 256; the midpoints of the strata make it far smaller in practice). The table only weighs
the velvet's selection among a closure's lobes; any positive weight keeps the estimator unbiased.
"""
from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np
from numba import njit

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from native.albedo import SHEEN_N  # noqa: E402
from native.kernels.sheen import VELVET_SIGMA_MIN, velvet_eval, velvet_sample  # noqa: E402


@njit(cache=False)
def _albedo(inv_s2, mu, strata):
    wo = (math.sqrt(max(0.0, 1.0 - mu * mu)), 0.0, mu)
    acc = 0.0
    for a in range(strata):
        for b in range(strata):
            wi = velvet_sample(inv_s2, wo, (a + 0.5) / strata, (b + 0.5) / strata)
            fc, pdf = velvet_eval(inv_s2, wo, wi)
            if pdf > 0.0:
                acc += fc / pdf
    return acc / (strata * strata)


def table(strata: int) -> np.ndarray:
    """(SHEEN_N, SHEEN_N) float64: E at roughness node × μo node."""
    n = SHEEN_N
    out = np.zeros((n, n))
    for i in range(n):
        s = max(i / (n - 1), VELVET_SIGMA_MIN)
        for j in range(n):
            out[i, j] = _albedo(1.0 / (s * s), max(j, 0.1) / (n - 1), strata)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "native", "data", "velvet_albedo.npz"))
    ap.add_argument("--strata", type=int, default=256)
    args = ap.parse_args(argv)
    t = table(args.strata)
    np.savez_compressed(args.out, velvet_E=t)
    print(f"wrote {args.out}: E in [{t.min():.4g}, {t.max():.4g}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
