"""The README's first command: examples/render_samples.py renders a sample scene with every method.

Run as the README runs it (its own process, the headless command per method), at a tiny size and
1 spp: every method's EXR must be finite and not black, its PNG readable, the grid written.
"""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def test_render_samples_every_method(tmp_path):
    from native.image_io import read_image
    from native import methods as core_methods
    from tools.image_label import enlarge
    out = tmp_path / "renders"
    r = subprocess.run([sys.executable, os.path.join(ROOT, "examples", "render_samples.py"), "--out", str(out),
                        "--percentage", "5", "--samples", "1"], cwd=ROOT, capture_output=True, text=True,
                       timeout=900)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    methods = list(core_methods.names())
    assert len(methods) == 9, methods
    for m in methods:
        img = read_image(str(out / f"fig02_{m}.exr"))
        assert img.shape[:2] == (25, 25), (m, img.shape)       # 5 % of the file's 512²
        assert np.isfinite(img).all(), m
        assert img[..., :3].mean() > 1e-3, m
        png = read_image(str(out / f"fig02_{m}.png"))
        assert png.shape[:2] == (25, 25), m
    grid = read_image(str(out / "fig02_grid.png"))
    tile_w = 175                                         # 25 px enlarged 7× to reach 160 px
    assert grid.shape[:2] == (tile_w, tile_w * len(methods)), grid.shape
    for i, m in enumerate(methods):
        # Each tile is its method's PNG enlarged, with a caption box at the top left only.
        tile = grid[:, i * tile_w:(i + 1) * tile_w, :3]
        png = enlarge(read_image(str(out / f"fig02_{m}.png"))[..., :3], 160)
        assert np.abs(tile[:30, :60] - png[:30, :60]).max() > 0.2, f"{m}: no caption"
        np.testing.assert_allclose(tile[60:, 60:], png[60:, 60:], atol=1.5 / 255, err_msg=m)
