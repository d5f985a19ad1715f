"""Photon tracing: the numba kernels (native/photons.py) against the numpy tracer they replaced
(tests/photons_reference.py, the same arithmetic vectorised over photons), interleaved.

    .venv/bin/python bench/bench_photons.py [--scenes fig10,fig11,fig12] [--photons 65536] [--reps 5]

Per scene (sample_blends, exported at 64²: the image size does not matter to photons): FTV's
photon batch (PHOTON_BATCH photons of one pass, max_bounces 8, deposits on the remapping
objects, seed 0) traced by each tracer once untimed (compilation, caches), then --reps times in
turn, numpy then kernels, so both see the same drift of the shared machine. Prints each side's
median seconds, the median of the per-pair ratios kernels / numpy, and the load average. Both
give the same deposits (checked on the first run: count and total power; the share of deposits
that are bit-identical is printed).
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from common import ROOT, load

sys.path.insert(0, ROOT)
from native import Settings, photons  # noqa: E402
from native.integrators import path  # noqa: E402
from tests import photons_reference  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", default="fig10,fig11,fig12")
    ap.add_argument("--photons", type=int, default=1 << 16)
    ap.add_argument("--reps", type=int, default=5)
    a = ap.parse_args()
    for name in a.scenes.split(","):
        s = load(name, 64, 64)
        ctx = path.Context(s, Settings(method="FTV", seed=0, max_bounces=8))
        try:
            deposit = np.array([o.remap.enabled for o in s.objects], bool)
            ids = np.arange(a.photons, dtype=np.int64)
            args = (ctx, np.zeros(a.photons, np.int64), ids, deposit, 8)
            new, old = photons.trace(*args), photons_reference.trace(*args)
            assert len(new) == len(old), (len(new), len(old))
            np.testing.assert_allclose(new.power.sum(axis=0, dtype=np.float64), old.power.sum(axis=0, dtype=np.float64),
                                       rtol=1e-4)
            rows = np.all([np.all(getattr(new, f) == getattr(old, f), axis=-1) if getattr(new, f).ndim == 2 else
                           getattr(new, f) == getattr(old, f) for f in photons.Deposits.__slots__], axis=0)
            same = bool(rows.all())
            t_old, t_new = [], []
            for _ in range(a.reps):
                for fn, out in ((photons_reference.trace, t_old), (photons.trace, t_new)):
                    t0 = time.perf_counter()
                    fn(*args)
                    out.append(time.perf_counter() - t0)
            ratio = np.median(np.array(t_new) / np.array(t_old))
            ident = "all" if same else f"{rows.mean():.2%}"
            print(f"{name}: {len(new)} deposits ({ident} bit-identical); numpy {np.median(t_old):.3f} s, "
                  f"kernels {np.median(t_new):.3f} s, median ratio kernels/numpy {ratio:.3f} (load {os.getloadavg()[0]:.1f})", flush=True)
        finally:
            ctx.close()


if __name__ == "__main__":
    main()
