"""FTV at a semi-transparent remapping object: per-pixel variance over seeds, two checkouts compared.

    .venv/bin/python bench/ftv_alpha_variance.py render OUT.npz      # in each checkout
    .venv/bin/python bench/ftv_alpha_variance.py compare OLD.npz NEW.npz

Scene: tests/scenes.sphere_on_floor at 32², the sphere remapping (white ramp: it shows the
luminance of its radiance) with a Diffuse BSDF of Alpha 0.4 (a per-hit program). FTV, 4 rays per
pixel, 4 passes of 20 000 photons, seeds 0-7, box filter. `compare` prints, for the image and the
sphere's Remap pass, the mean over the pixels lit in both (green), the seeds' means against their
standard error, and the per-pixel variance NEW / OLD (mean over the pixels and median of the
per-pixel ratios).
"""
from __future__ import annotations

import os
import sys

import numpy as np

sys.path.insert(0, os.getcwd())
SEEDS = 8


def render_all(out_path):
    from gistyle_addon.export.shader_graph import SLOT_DEFAULTS
    from native import Settings, render
    from native.shading import builder, hit as H, program as P
    from tests.scenes import sphere_on_floor
    s = sphere_on_floor(remap=True, ramp=[[1, 1, 1], [1, 1, 1]], res=32)
    b = builder.Builder()
    prog = b.finish({P.O_BASE: b.const((0.8, 0.8, 0.8)), P.O_ALPHA: b.const(0.4)}, SLOT_DEFAULTS)
    s.shading = H.ShadingData([None, prog], [None, "DIFFUSE"])
    imgs, rem = [], []
    for seed in range(SEEDS):
        r = render(s, Settings(method="FTV", ftv_rays_per_pixel=4, ftv_photons=20000, ftv_iterations=4,
                               filter_type="BOX", seed=seed))
        imgs.append(r.image[..., :3])
        rem.append(r.passes["Remap Sphere"])
    np.savez(out_path, imgs=np.array(imgs, np.float64), rem=np.array(rem, np.float64))   # (SEEDS, H, W, 3)


def compare(old_path, new_path):
    a, b = np.load(old_path), np.load(new_path)
    for key, what in (("imgs", "image"), ("rem", "Remap Sphere")):
        A, B = a[key][..., 1], b[key][..., 1]
        m = (A.mean(0) > 0) & (B.mean(0) > 0)
        ma, mb = A[:, m].mean(1), B[:, m].mean(1)
        se = np.sqrt(ma.var(ddof=1) / len(ma) + mb.var(ddof=1) / len(mb))
        va, vb = A.var(0, ddof=1)[m], B.var(0, ddof=1)[m]
        print(f"{what}: {int(m.sum())} pixels, mean old {ma.mean():.5f} new {mb.mean():.5f} "
              f"(difference / s.e. {(mb.mean() - ma.mean()) / se:+.2f}); per-pixel variance new / old: "
              f"mean {vb.mean() / va.mean():.3f}, median ratio {np.median(vb / np.maximum(va, 1e-30)):.3f}")


if __name__ == "__main__":
    if sys.argv[1] == "render":
        render_all(sys.argv[2])
    else:
        compare(sys.argv[2], sys.argv[3])
