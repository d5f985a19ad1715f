"""The bias of the per-hit roughness rows (native/shading/hit.py, ROUGH_VALUES): a roughness r
between two rows r_j < r < r_j+1 is rendered as row j+1 with probability t = (r − r_j)/(r_j+1 − r_j),
else row j: the closure (1 − t) f(r_j) + t f(r_j+1) instead of f(r). Measured on the directional
albedo (the mean sample weight of native.bsdfs.Closure.sample, the same random numbers for every
roughness) of a Multiscatter GGX conductor and a dielectric Principled at view cosines μ, for
targets r midway between rows (where linear interpolation errs most), with the rows' spacing as
it is (hit.ROUGH_VALUES) and with the rows given by --values.

    nice -n 19 .venv/bin/python bench/rough_rows_bias.py [--log2n 18] [--values 0,0.01,...]
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from native import Material                      # noqa: E402
from native.bsdfs import Closure, MaterialTable  # noqa: E402
from native.shading import hit                   # noqa: E402

GOLD = (1.0, 0.766, 0.336)


def _materials(kind: str, roughness):
    out = []
    for r in roughness:
        a = float(r) ** 2
        if kind == "conductor":
            out.append(Material("c", diffuse=(0.0, 0.0, 0.0), glossy=GOLD, glossy_alpha=a, glossy_fresnel="CONDUCTOR",
                                glossy_distribution="MULTI_GGX"))
        else:
            out.append(Material("d", diffuse=(0.8, 0.8, 0.8), glossy=(1.0, 1.0, 1.0), glossy_alpha=a,
                                glossy_fresnel="DIELECTRIC", glossy_distribution="MULTI_GGX", ior=1.5))
    return out


def albedo(kind: str, roughness, mu: float, n: int, seed: int) -> np.ndarray:
    """(len(roughness), 3) directional albedo at view cosine mu (common random numbers)."""
    rng = np.random.default_rng(seed)
    u_lobe, u2 = rng.random(n), rng.random((n, 2))
    mt = MaterialTable(_materials(kind, roughness))
    wo = np.tile([np.sqrt(1 - mu * mu), 0.0, mu], (n, 1))
    z = np.tile([0.0, 0.0, 1.0], (n, 1))
    out = []
    for m in range(len(roughness)):
        c = Closure(mt, np.full(n, m), z, z, wo)
        out.append(c.sample(u_lobe, u2).weight.mean(axis=0))
    return np.array(out)


def bias(values, kind: str, mu: float, n: int, seed: int) -> np.ndarray:
    """(J, 3): interpolated / exact − 1 at the midpoints of consecutive rows."""
    v = np.asarray(values, float)
    mids = 0.5 * (v[:-1] + v[1:])
    a = albedo(kind, np.concatenate([v, mids]), mu, n, seed)
    rows, exact = a[:len(v)], a[len(v):]
    return 0.5 * (rows[:-1] + rows[1:]) / np.maximum(exact, 1e-12) - 1.0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--log2n", type=int, default=18)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--values", default="", help="comma-separated rows to compare with hit.ROUGH_VALUES")
    args = ap.parse_args(argv)
    sets = {"ROUGH_VALUES": hit.ROUGH_VALUES}
    if args.values:
        sets["--values"] = np.array([float(x) for x in args.values.split(",")])
    n = 1 << args.log2n
    for name, v in sets.items():
        print(f"{name} ({len(v)} rows)")
        for kind in ("conductor", "dielectric"):
            for mu in (0.3, 0.6, 0.9):
                b = bias(v, kind, mu, n, args.seed)
                j = np.unravel_index(np.abs(b).argmax(), b.shape)[0]
                print(f"  {kind:10s} mu {mu}: largest |bias| {100 * b[j].round(4)} % between rows "
                      f"{v[j]:.3f} and {v[j + 1]:.3f}")


if __name__ == "__main__":
    main()
