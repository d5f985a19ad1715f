"""Render a sample scene with every available method, through the headless command.

    .venv/bin/python examples/render_samples.py [--scene fig02] [--out renders] [--percentage 50]
                                                [--samples 32] [--methods PT,ACP,...]

Each method runs `python -m gistyle_addon.render` in its own process (exactly what a farm runs)
and writes OUT/<scene>_<method>.exr (linear) and .png (sRGB view), then a side-by-side grid
OUT/<scene>_grid.png, each image captioned with its method and the time its command took.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, ROOT)

GRID_TILE_WIDTH = 160     # px: small renders are enlarged in the grid so their captions fit


def main(argv=None) -> int:
    from native import methods

    available = list(methods.names())
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scene", default="fig02", help="sample scene name under sample_blends/ (default fig02)")
    p.add_argument("--out", default="renders", help="output folder (default renders/)")
    p.add_argument("--percentage", type=int, default=50, help="resolution percentage of the scene's size (default 50)")
    p.add_argument("--samples", type=int, default=32, help="samples per pixel for PT, ACP and A1–B")
    p.add_argument("--methods", default=",".join(available), help="comma-separated methods")
    args = p.parse_args(argv)

    blend = os.path.join(ROOT, "sample_blends", f"{args.scene}.blend")
    if not os.path.isfile(blend):
        print(f"render_samples: no sample scene {blend}", file=sys.stderr)
        return 2
    os.makedirs(args.out, exist_ok=True)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = [m for m in methods if m not in available]
    if unknown:
        print(f"render_samples: unknown methods {unknown}; methods: {available}", file=sys.stderr)
        return 2
    tiles = []                                   # (png path, caption)
    for m in methods:
        base = os.path.join(args.out, f"{args.scene}_{m}")
        t0 = time.perf_counter()
        cmd = [sys.executable, "-m", "gistyle_addon.render", blend, "-o", base + ".exr", "--also", base + ".png",
               "--method", m, "--samples", str(args.samples), "--percentage", str(args.percentage)]
        r = subprocess.run(cmd, cwd=ROOT)
        if r.returncode != 0:
            print(f"render_samples: {m} failed (exit {r.returncode})", file=sys.stderr)
            return 1
        seconds = time.perf_counter() - t0
        print(f"{m}: {base}.exr, {base}.png ({seconds:.1f} s)", flush=True)
        tiles.append((base + ".png", f"{m} {seconds:.1f} s"))
    _grid(tiles, os.path.join(args.out, f"{args.scene}_grid.png"))
    print(f"grid: {os.path.join(args.out, args.scene + '_grid.png')}")
    return 0


def _grid(tiles, out):
    """One row of the methods' PNGs, each enlarged to a readable width and captioned with its
    method and the wall time of its command (export, compile, render and write)."""
    import numpy as np
    import OpenImageIO as oiio
    from tools.image_label import enlarge, label
    ims = [oiio.ImageBuf(p).get_pixels(oiio.UINT8)[..., :3] for p, _ in tiles]     # (H, W, 3) uint8
    h = min(i.shape[0] for i in ims)
    row = np.concatenate([label(enlarge(i[:h], GRID_TILE_WIDTH), caption)
                          for i, (_, caption) in zip(ims, tiles)], axis=1)
    buf = oiio.ImageBuf(oiio.ImageSpec(row.shape[1], row.shape[0], 3, oiio.UINT8))
    buf.set_pixels(oiio.ROI(), row)
    if not buf.write(out):
        raise OSError(f"cannot write {out}: {buf.geterror()}")


if __name__ == "__main__":
    sys.exit(main())
