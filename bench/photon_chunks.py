"""Photon tracing of FTV's batches in chunks of different sizes (integrators/ftv/photon_phase.py
PHOTON_CHUNK): the same deposits (checked bit for bit), CPU and wall seconds.

    .venv/bin/python bench/photon_chunks.py --scene fig11 --chunks 8192,0 --batches 10
    .venv/bin/python bench/photon_chunks.py --threads 1

The scene at 512² with Table 1's photons per pass; batches of PHOTON_BATCH // photons passes
(fig11: 3 passes of 20 000), traced by photons.trace_steps with each chunk size in turn (0: the
whole batch at once), --reps rounds interleaved; prints the medians. The deposits are on the
scene's remapping objects, as FTV's photon phase makes them.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.join(REPO, "bench"))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", default="fig11")
    ap.add_argument("--chunks", default="8192,0")
    ap.add_argument("--batches", type=int, default=10)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--reps", type=int, default=3)
    a = ap.parse_args()
    from bench_ftv import TABLE1
    from common import load
    from native import Settings, photons
    from native.integrators import path, warmup
    from native.integrators.ftv.photon_phase import PHOTON_BATCH
    cfg = TABLE1[a.scene]
    scene = load(a.scene, *cfg["res"])
    st = Settings(method="FTV", ftv_rays_per_pixel=cfg["rpp"], ftv_photons=cfg["photons"],
                  ftv_iterations=cfg["iterations"], seed=0, threads=a.threads)
    warmup.ensure()
    ctx = path.Context(scene, st, reporter=lambda *_a, **_k: False)
    deposit = np.array([o.remap.enabled for o in scene.objects], np.bool_)
    n_ph = cfg["photons"]
    per = max(1, PHOTON_BATCH // n_ph)
    chunks = [int(c) for c in a.chunks.split(",")]
    times = {c: [] for c in chunks}
    ref = None
    for _ in range(a.reps):
        for c in chunks:
            t0, c0 = time.perf_counter(), time.process_time()
            got = []
            for b in range(a.batches):
                passes = np.arange(per * b, per * (b + 1))
                steps = photons.trace_steps(ctx, np.repeat(passes, n_ph), np.tile(np.arange(n_ph, dtype=np.int64), per),
                                            deposit, st.max_bounces, chunk=c or None)
                try:
                    while True:
                        next(steps)
                except StopIteration as e:
                    got.append(e.value)
            times[c].append((time.perf_counter() - t0, time.process_time() - c0))
            key = [np.concatenate([getattr(d, f) for d in got]) for f in ("pos", "ngs", "power", "obj", "pass_id")]
            if ref is None:
                ref = key
            assert all(np.array_equal(x, y) for x, y in zip(ref, key)), "deposits differ"
    print(f"{a.scene}: {a.batches} batches of {per} × {n_ph} photons, threads {a.threads or os.cpu_count()}, "
          f"{len(ref[0])} deposits, load {os.getloadavg()[0]:.1f}")
    for c in chunks:
        w, cpu = np.median([t[0] for t in times[c]]), np.median([t[1] for t in times[c]])
        print(f"chunk {c or 'whole batch'}: wall {w:.3f} s, CPU {cpu:.3f} s (medians of {a.reps})")
    ctx.close()


if __name__ == "__main__":
    main()
