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


def sequence_frame(user, frame: int) -> int:
    """The image number an Image Texture's image user shows at scene frame `frame` (Blender's
    BKE_image_user_frame_get: Frames, Start Frame, Offset, Cyclic)."""
    n = int(user.frame_duration)
    if n <= 0:
        return int(user.frame_offset)
    f = frame - int(user.frame_start) + 1
    if user.use_cyclic:
        f %= n
        if f == 0:
            f = n
    f = min(max(f, 0), n)
    return f + int(user.frame_offset)


def sequence_path(image, number: int) -> str:
    """The file of image number `number` of a sequence: the digits closing the file name's stem
    replaced by the number, as wide as they were (Blender's BLI_path_sequence_decode/encode)."""
    import os
    import re
    import bpy
    path = bpy.path.abspath(image.filepath, library=image.library)
    head, name = os.path.split(path)
    stem, ext = os.path.splitext(name)
    m = re.search(r"(\d+)$", stem)
    if m is None:
        return path
    digits = m.group(1)
    return os.path.join(head, stem[:m.start()] + f"{number:0{len(digits)}d}" + ext)


def read_sequence_frame(image, path: str):
    """read_pixels of the file `path` of the sequence `image` (its colour space and alpha mode),
    loaded as a temporary image that is removed again; None when it cannot be read."""
    import os
    import bpy
    key = ("sequence", path, os.path.getmtime(path) if os.path.exists(path) else None,
           image.colorspace_settings.name, image.alpha_mode)
    if key in _PIXELS:
        return _PIXELS[key]
    if key[2] is None:
        return None
    try:
        tmp = bpy.data.images.load(path, check_existing=False)
    except RuntimeError:
        return None
    try:
        tmp.colorspace_settings.name = image.colorspace_settings.name
        tmp.alpha_mode = image.alpha_mode
        px = read_pixels(tmp)
        _PIXELS.pop(_key(tmp), None)
    finally:
        bpy.data.images.remove(tmp)
    if px is not None:
        _PIXELS[key] = px
    return px


class ImageCache:
    """The images of one export, each added to `store` once: index_of(image, compiler, user).
    frame: the scene frame image sequences show (None: the context scene's)."""

    def __init__(self):
        self.store = ImageStore()
        self.index: dict = {}
        self.warned: set = set()
        self.frame = None

    def index_of(self, image, compiler=None, user=None):
        """(store index or None if the image has no pixels, note or None). user: the Image
        Texture's image user (an image sequence shows its frame's file)."""
        key = image.name_full
        if image.source == "SEQUENCE" and user is not None:
            if self.frame is None:
                import bpy
                self.frame = bpy.context.scene.frame_current
            path = sequence_path(image, sequence_frame(user, self.frame))
            key = (key, path)
        if key in self.index:
            return self.index[key], None
        px = read_sequence_frame(image, key[1]) if isinstance(key, tuple) else read_pixels(image)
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
