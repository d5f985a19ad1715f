"""The paper's Fig. 2/3 comparison (PT, A1, A2, A3, B, ACP) and Fig. 5 (ACP with a two-colour
ramp) on sample_blends/fig02.blend, as one labelled image grid: docs/acp_comparison.png.

    .venv/bin/python docs/make_acp_figures.py [--size 256] [--samples 256]
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "bench"))
sys.path.insert(0, ROOT)
from common import load  # noqa: E402

from native import Remap, Settings, render  # noqa: E402
from native.image_io import encode_png  # noqa: E402
from tools.image_label import label  # noqa: E402

RED, BLUE = (1.0, 0.05, 0.05), (0.05, 0.05, 1.0)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--size", type=int, default=256)
    p.add_argument("--samples", type=int, default=256)
    a = p.parse_args()
    scene = load("fig02", a.size, a.size)
    tiles = []
    for m in ("PT", "A1", "A2", "A3", "B", "ACP"):
        r = render(scene, Settings(method=m, samples=a.samples, seed=1))
        tiles.append(label(encode_png(r.rgb), m))
        print(m, f"{sum(r.timings.values()):.1f} s", flush=True)
    # Fig. 5: a two-colour constant ramp.
    sphere = [i for i, o in enumerate(scene.objects) if o.remap.enabled][0]
    old = scene.objects[sphere].remap
    scene.objects[sphere].remap = Remap(enabled=True, ramp=np.array([BLUE] * 8 + [RED] * 8, np.float32),
                                        lookup="CONSTANT", y_min=old.y_min, y_max=old.y_max, w_min=old.w_min)
    r = render(scene, Settings(method="ACP", samples=a.samples, seed=1))
    tiles.append(label(encode_png(r.rgb), "ACP 2-colour (Fig. 5)"))
    r = render(scene, Settings(method="PT", samples=1, seed=1))
    grid_w = 4
    blank = np.zeros_like(tiles[0])
    while len(tiles) % grid_w:
        tiles.append(blank)
    rows = [np.concatenate(tiles[i:i + grid_w], axis=1) for i in range(0, len(tiles), grid_w)]
    grid = np.concatenate(rows, axis=0)
    import OpenImageIO as oiio
    out = os.path.join(ROOT, "docs", "acp_comparison.png")
    buf = oiio.ImageBuf(oiio.ImageSpec(grid.shape[1], grid.shape[0], 3, oiio.UINT8))
    buf.set_pixels(oiio.ROI(), np.ascontiguousarray(grid))
    buf.write(out)
    print(out)


if __name__ == "__main__":
    main()
