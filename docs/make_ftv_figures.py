"""The paper's Figs. 10, 11, 12 and 13 with PT, cel shading, the image-processing method and FTV,
one row per scene: docs/ftv_comparison.png.

    .venv/bin/python docs/make_ftv_figures.py [--scale 0.5] [--budget 0.25]

FTV uses the paper's Table 1 parameters (rays per pixel, photons per pass, iterations, α = 0.6)
with the iteration count scaled by --budget (1 = Table 1); the image size is the scene's × --scale.
PT, CEL and IMAGE use --samples samples per pixel.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "bench"))
sys.path.insert(0, ROOT)
from common import load  # noqa: E402

from native import Settings, render  # noqa: E402
from native.image_io import encode_png  # noqa: E402

# Paper Table 1: image size, rays per pixel, photons per photon pass, iterations.
TABLE1 = {"fig10": (512, 512, 4, 20000, 100), "fig11": (512, 512, 16, 20000, 100),
          "fig12": (512, 512, 16, 1000, 200), "fig13": (512, 256, 16, 10000, 1000)}


def main():
    from tools.image_label import label
    p = argparse.ArgumentParser()
    p.add_argument("--scale", type=float, default=0.5)
    p.add_argument("--budget", type=float, default=0.25)
    p.add_argument("--samples", type=int, default=64)
    a = p.parse_args()
    rows = []
    for name, (w, h, rpp, photons, iters) in TABLE1.items():
        scene = load(name, int(w * a.scale), int(h * a.scale))
        tiles = []
        for m in ("PT", "CEL", "IMAGE", "FTV"):
            st = Settings(method=m, samples=a.samples, seed=1, ftv_rays_per_pixel=rpp, ftv_photons=photons,
                          ftv_iterations=max(1, int(iters * a.budget)), ftv_alpha=0.6)
            t0 = time.perf_counter()
            r = render(scene, st)
            print(f"{name} {m}: {time.perf_counter() - t0:.1f} s", flush=True)
            tiles.append(label(encode_png(r.rgb), f"{name} {m}"))
        rows.append(np.concatenate(tiles, axis=1))
    width = max(r.shape[1] for r in rows)
    rows = [np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0))) for r in rows]
    grid = np.ascontiguousarray(np.concatenate(rows, axis=0))
    import OpenImageIO as oiio
    out = os.path.join(ROOT, "docs", "ftv_comparison.png")
    buf = oiio.ImageBuf(oiio.ImageSpec(grid.shape[1], grid.shape[0], 3, oiio.UINT8))
    buf.set_pixels(oiio.ROI(), grid)
    buf.write(out)
    print(out)


if __name__ == "__main__":
    main()
