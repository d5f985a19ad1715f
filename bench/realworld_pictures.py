"""The real files of ../shared/realworld as an artist sees them, in both Blender lines: F12 with Cycles
and F12 with GI Stylise (the headless command, PT), side by side as one picture.

    .venv/bin/python bench/realworld_pictures.py [--width 320 --height 180] [--samples 64]
                                                 [--files damaged_helmet,node_groups,...]
                                                 [--out docs/realworld_side_by_side.png]

For each Blender line (bpy 4.5 in .venv, bpy 5.2 in .cache/bpy-venvs/bpy-5.2.3, made by the tests or
by requirements-blender52.txt's command) each file is rendered at the same size, samples and bounce
limits (8 / 4 / 4 / 8, box filter) by Cycles (tests/cycles_ref.py, cached in .cache/cycles) and by
`python -m gistyle_addon.render FILE -o OUT.exr` with that line's Python. The unframed files get the
tests' camera and sun (tests/test_realworld.py's _realworld_blend). Prints per file and line the
image mean per channel, ours / Cycles, and the relative RMSE of 4 × 4-pixel block means (one seed
each: noise included); writes the grid (rows: files; columns: Cycles 4.5, ours 4.5, Cycles 5.2,
ours 5.2), the linear images encoded as sRGB (Standard view, clipped).
"""
from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from native.image_io import encode_png, read_image  # noqa: E402
from tests.cycles_ref import render_cycles  # noqa: E402
from tests.test_realworld import RW_FILES, _blocks, _realworld_blend  # noqa: E402
from tools.image_label import label  # noqa: E402

LINES = {"4.5": os.path.join(ROOT, ".venv", "bin", "python"),
         "5.2": os.path.join(ROOT, ".cache", "bpy-venvs", "bpy-5.2.3", "bin", "python")}
BOUNCES = ("--max-bounces", "8", "--diffuse-bounces", "4", "--glossy-bounces", "4",
           "--transmission-bounces", "8", "--filter-type", "BOX")


def ours(python, blend, out, W, H, spp):
    """(H, W, 3) float64: the headless command's PT render of blend with `python`'s bpy; seconds."""
    t0 = time.perf_counter()
    r = subprocess.run([python, "-m", "gistyle_addon.render", blend, "-o", out, "--width", str(W), "--height",
                        str(H), "--samples", str(spp), "--seed", "0", "--method", "PT", *BOUNCES],
                       cwd=ROOT, capture_output=True, text=True, timeout=3600)
    if r.returncode != 0:
        raise SystemExit(f"{blend} ({python}): the headless command failed:\n{r.stderr[-2000:]}")
    return read_image(out)[..., :3].astype(np.float64), time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=180)
    ap.add_argument("--samples", type=int, default=64)
    ap.add_argument("--files", default=",".join(sorted(RW_FILES)))
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "realworld_side_by_side.png"))
    a = ap.parse_args()
    for line, py in LINES.items():
        if not os.path.exists(py):
            raise SystemExit(f"no Python for Blender {line}: {py} (see requirements-blender52.txt)")
    W, H, spp = a.width, a.height, a.samples
    rows = []
    print(f"{W}x{H}, {spp} spp, load {os.getloadavg()[0]:.1f}")
    print("file | line | mean ours / Cycles (R, G, B) | block RMSE / mean | s ours | s Cycles")
    with tempfile.TemporaryDirectory() as tmp:
        for name in a.files.split(","):
            blend = _realworld_blend(name, pathlib.Path(tmp))
            tiles = []
            for line, py in LINES.items():
                img, t_ours = ours(py, blend, os.path.join(tmp, f"{name}_{line}.exr"), W, H, spp)
                cyc, info = render_cycles(blend, W, H, spp, return_info=True, python=py)
                cyc = cyc.astype(np.float64)
                ratio = img.reshape(-1, 3).mean(axis=0) / np.maximum(cyc.reshape(-1, 3).mean(axis=0), 1e-12)
                bo, bc = _blocks(img), _blocks(cyc)
                err = float(np.sqrt(((bo - bc) ** 2).mean()) / max(bc.mean(), 1e-12))
                print(f"{name} | {line} | {ratio[0]:.3f} {ratio[1]:.3f} {ratio[2]:.3f} | {err:.3f} | "
                      f"{t_ours:.1f} | {info['render_seconds']:.1f}", flush=True)
                tiles += [label(encode_png(cyc), f"{name}: Cycles {line}"),
                          label(encode_png(img), f"GI Stylise PT {line}  ({ratio.mean():.3f}x)")]
            rows.append(np.concatenate(tiles, axis=1))
    grid = np.ascontiguousarray(np.concatenate(rows, axis=0))          # (H, W, 3) uint8, sRGB
    import OpenImageIO as oiio
    buf = oiio.ImageBuf(oiio.ImageSpec(grid.shape[1], grid.shape[0], 3, oiio.UINT8))
    buf.set_pixels(oiio.ROI(), grid)
    if not buf.write(a.out):
        raise OSError(f"cannot write {a.out}: {buf.geterror()}")
    print("wrote", a.out)


if __name__ == "__main__":
    main()
