"""FTV with uniform photon emission against emission guided toward the remapping objects
(`ftv_photon_guiding`, native/photons.py "Guided emission"): error on the remapping objects'
pixels and time, at the paper's Table 1 budgets.

    .venv/bin/python bench/bench_photon_guiding.py [--scenes fig10,fig11,fig12] [--size 64]
                                                   [--guiding 1,8] [--seeds 3] [--ref-scale 4]

Per scene (sample_blends at --size², fig13 at --size × --size/2): Table 1's rays per pixel,
photons per pass and passes (fig13: the paper's 16, 10 000, 1 000). The reference is FTV's own
converged image: the largest --guiding with --ref-scale times the passes, seed 1000. Each
setting renders --seeds seeds (0, 1, ...), interleaved over settings; per render the RMSE on the
pixels fully covered by a remapping object (bench/eval_lib/measures.py, the evaluation harness's
measure) and the time of native.render. Prints per setting the median RMSE, the median time, and
the RMSE scaled to the first setting's time (RMSE · √(t / t_first): at equal time, for error that
is mostly noise), with the load average.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from common import ROOT, load

sys.path.insert(0, ROOT)
from eval_lib import measures  # noqa: E402
from native import Settings, render  # noqa: E402

TABLE1 = {"fig10": (4, 20000, 100), "fig11": (16, 20000, 100), "fig12": (16, 1000, 200), "fig13": (16, 10000, 1000)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", default="fig10,fig11,fig12")
    ap.add_argument("--size", type=int, default=64)
    ap.add_argument("--guiding", default="1,8")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--ref-scale", type=int, default=4)
    a = ap.parse_args()
    ks = [int(k) for k in a.guiding.split(",")]
    for name in a.scenes.split(","):
        s = load(name, a.size, a.size // 2 if name == "fig13" else a.size)
        rpp, photons, passes = TABLE1[name]

        def settings(k, seed, scale=1):
            return Settings(method="FTV", ftv_rays_per_pixel=rpp, ftv_photons=photons, ftv_iterations=passes * scale,
                            ftv_photon_guiding=k, seed=seed)
        render(s, settings(ks[0], 0))                         # compile / load the kernels
        ref = np.asarray(render(s, settings(max(ks), 1000, a.ref_scale)).image)
        mask = measures.remap_mask(s, measures.object_ids(s))
        err = {k: [] for k in ks}
        sec = {k: [] for k in ks}
        for seed in range(a.seeds):
            for k in ks:
                t0 = time.perf_counter()
                img = render(s, settings(k, seed)).image
                sec[k].append(time.perf_counter() - t0)
                err[k].append(measures.errors(img, ref, mask)["rmse_mask"])
        t_first = np.median(sec[ks[0]])
        for k in ks:
            e, t = np.median(err[k]), np.median(sec[k])
            print(f"{name} k={k}: RMSE on remapping pixels {e:.5f} (seeds {', '.join(f'{x:.5f}' for x in err[k])}), "
                  f"{t:.1f} s, at the k={ks[0]} time {e * np.sqrt(t / t_first):.5f} "
                  f"(load {os.getloadavg()[0]:.1f})", flush=True)


if __name__ == "__main__":
    main()
