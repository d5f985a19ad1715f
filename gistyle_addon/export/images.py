"""Blender images -> native.shading.textures.ImageStore, read once through Blender.

Pixels come from `Image.pixels` (so every format Blender reads works, packed or external, and
the colour space is Blender's): 8-bit images as uint8 codes (sRGB ones decoded by the kernel
after filtering, as Cycles does), float images as linear float (half where exact enough).
What was read is kept in `_PIXELS` between renders of the same file (keyed by the file, the
image and what changes its pixels) and dropped when the image is edited (`is_dirty`).
"""
from __future__ import annotations

import numpy as np

from native.shading.textures import ImageStore

_PIXELS: dict = {}     # key -> (H, W, C) uint8 or float32
_MAX_CACHED = 64


def _key(image):
    import bpy
    return (bpy.data.filepath, image.name_full, image.filepath_raw, tuple(image.size), image.is_float,
            image.colorspace_settings.name, image.source, image.packed_file is not None,
            getattr(image, "generated_type", ""))


def read_pixels(image):
    """(H, W, C) uint8 or float32 pixels of a bpy Image, row 0 at the bottom, or None when the
    image has no pixels (a missing file, a zero size)."""
    key = _key(image)
    hit = _PIXELS.get(key)
    if hit is not None and not image.is_dirty:
        return hit
    try:
        w, h = image.size
        c = image.channels
    except (ReferenceError, RuntimeError):
        return None
    if w <= 0 or h <= 0 or c <= 0:
        return None
    n = len(image.pixels)
    if n != w * h * c:
        return None
    buf = np.empty(n, np.float32)
    image.pixels.foreach_get(buf)
    buf = buf.reshape(h, w, c)
    if not image.is_float:
        buf = np.rint(np.clip(buf, 0.0, 1.0) * 255.0).astype(np.uint8)
    if len(_PIXELS) >= _MAX_CACHED:
        _PIXELS.pop(next(iter(_PIXELS)))
    if not image.is_dirty:
        _PIXELS[key] = buf
    return buf


class ImageCache:
    """The images of one export, each added to `store` once: index_of(image, compiler)."""

    def __init__(self):
        self.store = ImageStore()
        self.index: dict = {}
        self.warned: set = set()

    def index_of(self, image, compiler=None):
        """(store index or None if the image has no pixels, note or None)."""
        key = image.name_full
        if key in self.index:
            return self.index[key], None
        px = read_pixels(image)
        k = None
        if px is not None:
            if px.dtype != np.uint8 and not np.isfinite(px).all():
                bad = int((~np.isfinite(px)).sum())
                px = np.where(np.isfinite(px), px, 0.0).astype(np.float32)
                if compiler is not None:
                    compiler.notes.append(f"image '{image.name}' has {bad} non-finite values: they read as 0")
            srgb = image.colorspace_settings.name == "sRGB"
            if px.dtype == np.uint8 and image.colorspace_settings.name not in (
                    "sRGB", "Non-Color", "Linear", "Linear Rec.709", "Raw", "Generic Data") and compiler is not None:
                compiler.notes.append(f"image '{image.name}' is in colour space "
                                      f"'{image.colorspace_settings.name}': read as sRGB")
                srgb = True
            assoc = image.alpha_mode == "STRAIGHT" and not image.colorspace_settings.is_data
            try:
                k = self.store.add(px, image.name, srgb=srgb, associate=assoc)
            except ValueError:
                k = None
        self.index[key] = k
        return k, None
