"""Every method's converged image on every sample scene, side by side: docs/eval_images.png.

    .venv/bin/python bench/eval_images.py [--level full] [--cache .cache/eval] [--out docs/eval_images.png]

Renders nothing: reads the references bench/evaluate.py cached for the level (the mean of its two
halves, tag "<scene>/base", each method's reference budget at the level's width), tone-maps them
with the PNG view (native.image_io.encode_png) and lays them out one row per scene, one column per
method. Run after `bench/evaluate.py --<level>`; a missing reference is a grey tile.
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import sys

import numpy as np

_BENCH = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, _BENCH)
from common import ROOT  # noqa: E402

sys.path.insert(0, ROOT)
from eval_lib.levels import ALL_METHODS, LEVELS  # noqa: E402

from native.image_io import encode_png, read_image  # noqa: E402


def _matches(settings: dict, method: str, level) -> bool:
    """The reference budget of `method` at `level` (one half's settings)."""
    if method == "FTV":
        return all(settings.get(k) == v for k, v in level.ref_ftv.items())
    return settings.get("samples") == level.ref_spp // 2


def find_references(cache: str, level) -> dict:
    """{(scene, method): path of the reference .exr} for the level's base scenes."""
    out = {}
    for js in glob.glob(os.path.join(cache, "refs", "*.json")):
        with open(js) as f:
            info = json.load(f)
        tag = info.get("tag", "")
        if not tag.endswith("/base") or not info.get("settings"):
            continue
        scene, method = tag.split("/")[0], info.get("method")
        exr = js[:-5] + ".exr"
        if _matches(info["settings"][0], method, level) and info.get("width") == level.width \
                and os.path.isfile(exr):
            out[(scene, method)] = exr
    return out


def main(argv=None) -> int:
    from tools.image_label import label
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--level", default="full", choices=sorted(LEVELS))
    p.add_argument("--cache", default=os.path.join(ROOT, ".cache", "eval"))
    p.add_argument("--out", default=os.path.join(ROOT, "docs", "eval_images.png"))
    p.add_argument("--scale", type=int, default=2, help="pixel repetition of each tile (default 2)")
    a = p.parse_args(argv)
    level = LEVELS[a.level]
    refs = find_references(a.cache, level)
    if not refs:
        print(f"eval_images: no cached references of level {a.level} under {a.cache}; "
              f"run bench/evaluate.py --{a.level} first", file=sys.stderr)
        return 2
    rows = []
    for scene in level.scenes:
        imgs = {m: read_image(refs[(scene, m)])[..., :3] for m in ALL_METHODS if (scene, m) in refs}
        h = next(iter(imgs.values())).shape[0] if imgs else level.width
        tiles = []
        for method in ALL_METHODS:
            if method in imgs:
                tile = encode_png(imgs[method])[..., :3]
            else:
                tile = np.full((h, level.width, 3), 128, np.uint8)                    # (H, W, 3) uint8
            tile = np.repeat(np.repeat(tile, a.scale, axis=0), a.scale, axis=1)
            tiles.append(label(np.ascontiguousarray(tile), f"{scene} {method}"))
        rows.append(np.concatenate(tiles, axis=1))
    width = max(r.shape[1] for r in rows)
    rows = [np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0))) for r in rows]
    grid = np.ascontiguousarray(np.concatenate(rows, axis=0))
    import OpenImageIO as oiio
    buf = oiio.ImageBuf(oiio.ImageSpec(grid.shape[1], grid.shape[0], 3, oiio.UINT8))
    buf.set_pixels(oiio.ROI(), grid)
    buf.write(a.out)
    print(f"{a.out}: {len(refs)} references, {len(level.scenes)} scenes × {len(ALL_METHODS)} methods")
    return 0


if __name__ == "__main__":
    sys.exit(main())
