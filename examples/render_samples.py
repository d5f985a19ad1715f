"""Render a sample scene with every available method, through the headless command.

    .venv/bin/python examples/render_samples.py [--scene fig02] [--out renders] [--percentage 50]
                                                [--samples 32] [--methods PT,ACP,...]

Each method runs `python -m gistyle_addon.render` in its own process (exactly what a farm runs)
and writes OUT/<scene>_<method>.exr (linear) and .png (sRGB view), then a side-by-side grid
OUT/<scene>_grid.png.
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


def main(argv=None) -> int:
    from native.integrators.registry import INTEGRATORS
    from native.settings import METHODS

    available = [m[0] for m in METHODS if m[0] in INTEGRATORS]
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
        print(f"render_samples: unknown or unavailable methods {unknown}; available: {available}", file=sys.stderr)
        return 2
    pngs = []
    for m in methods:
        base = os.path.join(args.out, f"{args.scene}_{m}")
        t0 = time.perf_counter()
        cmd = [sys.executable, "-m", "gistyle_addon.render", blend, "-o", base + ".exr", "--also", base + ".png",
               "--method", m, "--samples", str(args.samples), "--percentage", str(args.percentage)]
        r = subprocess.run(cmd, cwd=ROOT)
        if r.returncode != 0:
            print(f"render_samples: {m} failed (exit {r.returncode})", file=sys.stderr)
            return 1
        print(f"{m}: {base}.exr, {base}.png ({time.perf_counter() - t0:.1f} s)", flush=True)
        pngs.append(base + ".png")
    _grid(pngs, os.path.join(args.out, f"{args.scene}_grid.png"))
    print(f"grid: {os.path.join(args.out, args.scene + '_grid.png')}")
    return 0


def _grid(pngs, out):
    import numpy as np
    import OpenImageIO as oiio
    ims = [oiio.ImageBuf(p).get_pixels(oiio.UINT8) for p in pngs]
    h = min(i.shape[0] for i in ims)
    row = np.concatenate([i[:h, :, :3] for i in ims], axis=1)
    buf = oiio.ImageBuf(oiio.ImageSpec(row.shape[1], row.shape[0], 3, oiio.UINT8))
    buf.set_pixels(oiio.ROI(), row)
    buf.write(out)


if __name__ == "__main__":
    sys.exit(main())
