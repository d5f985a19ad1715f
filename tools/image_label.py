"""Captions drawn on 8-bit images (figure tiles, the demo grid), with matplotlib's Agg canvas.

    from tools.image_label import label, enlarge
"""
from __future__ import annotations

import numpy as np


def enlarge(img: np.ndarray, min_width: int) -> np.ndarray:
    """Repeat pixels (nearest neighbour) by the smallest integer factor that reaches `min_width`."""
    k = max(1, -(-min_width // img.shape[1]))
    return np.ascontiguousarray(np.repeat(np.repeat(img, k, axis=0), k, axis=1))


def label(img: np.ndarray, text: str, fontsize: float = 11) -> np.ndarray:
    """(H, W, 3) uint8 -> (H, W, 3) uint8 with `text` in a dark box at the top left (no window)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    h, w = img.shape[:2]
    fig = plt.figure(figsize=(w / 100, h / 100), dpi=100)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.imshow(img, interpolation="nearest")
    ax.axis("off")
    ax.text(6, 7 + fontsize, text, color="white", fontsize=fontsize, weight="bold",
            bbox=dict(facecolor="black", alpha=0.6, pad=2, edgecolor="none"))
    fig.canvas.draw()
    out = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    assert out.shape[:2] == (h, w), (out.shape, img.shape)
    return out
