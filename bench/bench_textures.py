"""Textured scenes: export time and texture memory against the images' own size.

    .venv/bin/python bench/bench_textures.py [--blends ../shared/realworld/damaged_helmet.blend,...]

Per .blend (default: every file in ../shared/realworld, or $GISTYLE_REALWORLD): the time of
gistyle_addon.export.export_scene on the evaluated depsgraph, first (images read through
Blender) and second (images reused from gistyle_addon/export/images.py's cache), median of 3
second exports; the bytes the kernels read (ImageStore.nbytes) against, per image, its size
decoded at its own depth (w · h · channels · 1 byte for 8-bit, 4 bytes for float: what
Image.pixels holds at that depth) and the packed file's bytes. Run in this venv's bpy.
"""
from __future__ import annotations

import argparse
import glob
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import ROOT, machine  # noqa: E402

REALWORLD = os.environ.get("GISTYLE_REALWORLD") or os.path.join(os.path.dirname(ROOT), "shared", "realworld")


def bench_blend(path):
    import bpy
    from gistyle_addon.export import SceneSync, images

    def export_scene(dg):      # files without a camera export with a default one (as the viewport does)
        return SceneSync().export(dg, need_camera=False)
    bpy.ops.wm.open_mainfile(filepath=path)
    images._PIXELS.clear()
    dg = bpy.context.evaluated_depsgraph_get()
    t0 = time.perf_counter()
    scene, _warnings = export_scene(dg)
    first = time.perf_counter() - t0
    again = []
    for _ in range(3):
        t0 = time.perf_counter()
        export_scene(bpy.context.evaluated_depsgraph_get())
        again.append(time.perf_counter() - t0)
    own = packed = 0
    n_img = 0
    for im in bpy.data.images:
        if im.users == 0 or im.size[0] == 0:
            continue
        n_img += 1
        own += im.size[0] * im.size[1] * im.channels * (4 if im.is_float else 1)
        packed += im.packed_file.size if im.packed_file else 0
    store = scene.shading.images.nbytes if scene.shading is not None else 0
    return {"file": os.path.basename(path), "triangles": len(scene.positions), "images": n_img, "first": first,
            "again": float(np.median(again)), "store": store, "own": own, "packed": packed}


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--blends", default=None, help="comma-separated .blend files (default: the real-world folder)")
    a = p.parse_args()
    blends = a.blends.split(",") if a.blends else sorted(glob.glob(os.path.join(REALWORLD, "*.blend")))
    print(f"machine: {machine()}, load {os.getloadavg()[0]:.1f}")
    rows = [bench_blend(b) for b in blends]
    print("\n| file | triangles | images | export, first (s) | export, again (s) | texture store (MB) | "
          "images at own depth (MB) | packed files (MB) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['file']} | {r['triangles']} | {r['images']} | {r['first']:.2f} | {r['again']:.2f} | "
              f"{r['store'] / 1e6:.1f} | {r['own'] / 1e6:.1f} | {r['packed'] / 1e6:.1f} |")


if __name__ == "__main__":
    main()
