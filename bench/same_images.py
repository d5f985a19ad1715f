"""Bit-identity of the images: every method on small test scenes with fixed seeds, saved and compared.

    .venv/bin/python bench/same_images.py render OUT.npz      # in each checkout
    .venv/bin/python bench/same_images.py compare A.npz B.npz

Scenes: tests/test_ftv.py's fig12 and fig10 analogues at 24² and its mirror pair (a glossy-over-
diffuse remapping object and a mirror-like one) with a glass sphere, at 16². Methods: PT, ACP, A1,
A2, A3, B, CEL, IMAGE (4 spp, seed 3) and FTV with and without next-event direct light (seed 5),
every pass kept. `compare` prints the images that differ and how much.
"""
from __future__ import annotations

import os
import sys

import numpy as np

sys.path.insert(0, os.getcwd())


def render_all(out_path):
    from native import Material, Settings, render, shapes
    from tests.test_ftv import BANDS, BANDS_G, fig10_scene, fig12_scene, ftv_settings, mirror_pair_scene
    out = {}
    mirror = mirror_pair_scene(16, ramp_a=BANDS, ramp_b=BANDS_G, lookup="CONSTANT", w_min=1.0, alpha=0.05, pd=0.3)
    g = mirror.add_object("Glass")
    mg = mirror.add_material(Material("Glass", diffuse=(0, 0, 0), glass=(1, 1, 1), ior=1.5))
    mirror.add_mesh(*shapes.uv_sphere((0.0, -1.5, 0.6), 0.5, 24, 12), mg, g)
    for name, s in (("fig12", fig12_scene(24)), ("fig10", fig10_scene(24)), ("mirror", mirror)):
        runs = [(m, Settings(method=m, samples=4, seed=3)) for m in ("PT", "ACP", "A1", "A2", "A3", "B", "CEL", "IMAGE")]
        runs += [(f"FTV{ds}", ftv_settings(ftv_photons=2000, ftv_iterations=2, ftv_direct_samples=ds, seed=5))
                 for ds in (0, 4)]
        for label, st in runs:
            r = render(s, st)
            out[f"{name}_{label}"] = r.image
            for k, v in r.passes.items():
                out[f"{name}_{label}_{k}"] = v
    np.savez(out_path, **out)
    print("saved", len(out), "images")


def compare(a_path, b_path):
    a, b = np.load(a_path), np.load(b_path)
    same = 0
    for k in sorted(set(a.files) | set(b.files)):
        if k not in a.files or k not in b.files:
            print("only in one:", k)
        elif a[k].shape == b[k].shape and np.array_equal(a[k], b[k]):
            same += 1
        else:
            d = np.abs(a[k].astype(np.float64) - b[k]) if a[k].shape == b[k].shape else None
            print("differs:", k, "" if d is None else f"max {d.max():.3g}, share of values {(d > 0).mean():.3g}")
    print(f"identical: {same} of {len(set(a.files) | set(b.files))}")


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "render":
        render_all(sys.argv[2])
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        compare(sys.argv[2], sys.argv[3])
    else:
        raise SystemExit(__doc__)
