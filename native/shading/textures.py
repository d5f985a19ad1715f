"""Image textures: a compact store of every image a scene's shader programs read, and its lookup.

    store = ImageStore()
    k = store.add(pixels, name, srgb=False)  # pixels (H, W, C) float32 or uint8, row 0 = BOTTOM
    rgba = lookup(store.meta, store.u8, store.f16, k, x, y, interp, extension)   # numba, 4-tuple

Storage (as Cycles keeps them, intern/cycles/scene/image.cpp): 8-bit images stay 8-bit (uint8),
float images become half (float16) unless that loses more than HALF_REL_TOL relative to the
float32 values (measured per image by `ImageStore.add`; then float32). An 8-bit image in the
sRGB colour space is filtered in its encoded values and decoded after filtering, as Cycles'
"compress as sRGB" byte textures are; any other 8-bit image is read as value / 255. Straight
alpha is associated in the stored values (8-bit: c·a // 255 in the 8-bit codes, as Cycles'
Blender image loader does), and unassociated after filtering, before the sRGB decode, where the Alpha output
is used (Cycles' svm_image_texture).
Channels are always stored as 4 (RGBA; a missing alpha is 1, a grey image is replicated).

`meta` (K, META_N) int64 per image: offset into its pixel array, width, height, kind
(KIND_U8, KIND_U8_SRGB, KIND_F16, KIND_F32). u8 (n,) uint8, f16 (n,) uint16 (the bits of
float16 values: numba has no half type; `_half` decodes them), f32 (n,) float32: the pixels of
all images, each image W·H·4 contiguous values, row-major from the bottom row.

Lookup (Cycles' kernel/device/cpu/image.h): texel coordinates px = x·W − 0.5 (Linear, Cubic) or
floor(x·W) (Closest); Linear is bilinear, Cubic the uniform cubic B-spline (Cycles' "Cubic"),
extension REPEAT (wrap), EXTEND (clamp to the edge texel), CLIP (texels outside the image are
transparent black, so Linear and Cubic fade out over the texels around the edge), MIRROR
(reflect at each edge).
Non-finite coordinates read transparent black.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

INTERP_LINEAR, INTERP_CLOSEST, INTERP_CUBIC = 0, 1, 2
EXT_REPEAT, EXT_EXTEND, EXT_CLIP, EXT_MIRROR = 0, 1, 2, 3
UNASSOCIATE = 16
INTERPOLATIONS = {"Linear": INTERP_LINEAR, "Closest": INTERP_CLOSEST, "Cubic": INTERP_CUBIC,
                  "Smart": INTERP_CUBIC}
EXTENSIONS = {"REPEAT": EXT_REPEAT, "EXTEND": EXT_EXTEND, "CLIP": EXT_CLIP, "MIRROR": EXT_MIRROR}
KIND_U8, KIND_U8_SRGB, KIND_F16, KIND_F32 = 0, 1, 2, 3
META_OFF, META_W, META_H, META_KIND = 0, 1, 2, 3
META_N = 4
# float16 keeps a float image when its largest relative error over the finite values at least
# 1e-3 in magnitude is below this (half has an 11-bit significand: 2^-11 ≈ 4.9e-4 at worst).
HALF_REL_TOL = 1e-3
HALF_MAX = 65504.0

_J = dict(cache=True, nogil=True, error_model="numpy")


def srgb_to_linear(v):
    """IEC 61966-2-1 decoding of encoded values in [0, 1] (numpy; the kernel's is `_srgb`)."""
    v = np.asarray(v, np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


class ImageStore:
    """Every image of one scene, packed for the kernels. `add` returns the image's index."""

    def __init__(self):
        self.names: list = []
        self._meta: list = []
        self._parts = {KIND_U8: [], KIND_F16: [], KIND_F32: []}
        self._size = {KIND_U8: 0, KIND_F16: 0, KIND_F32: 0}
        self._packed = None

    def add(self, pixels, name: str, srgb: bool = False, associate: bool = False) -> int:
        """Add an (H, W, C) image (C = 1..4), row 0 at the bottom (Blender's Image.pixels order).

        uint8 pixels are stored as they are (srgb: decoded after filtering); float pixels are
        linear values, stored as float16 when exact enough (HALF_REL_TOL), else float32. Non-finite
        values are kept (the program's consumer decides). associate: straight alpha is
        associated (colour × alpha, in the stored values, as Cycles does when it loads an image;
        `lookup`'s unassociate undoes it after filtering). Raises ValueError for an empty image."""
        a = np.asarray(pixels)
        if a.ndim == 2:
            a = a[:, :, None]
        if a.ndim != 3 or a.shape[0] == 0 or a.shape[1] == 0 or not 1 <= a.shape[2] <= 4:
            raise ValueError(f"image '{name}' has shape {a.shape}: zero-size or not an (H, W, 1-4) image")
        h, w, c = a.shape
        if a.dtype == np.uint8:
            rgba = np.empty((h, w, 4), np.uint8)
            one = 255
            store = KIND_U8
            kind = KIND_U8_SRGB if srgb else KIND_U8
        else:
            a = a.astype(np.float32)
            rgba = np.empty((h, w, 4), np.float32)
            one = 1.0
            store = kind = KIND_F16 if _half_is_exact(a) else KIND_F32
        if c in (1, 2):
            rgba[..., :3] = a[..., :1]
        else:
            rgba[..., :3] = a[..., :3]
        rgba[..., 3] = a[..., c - 1] if c in (2, 4) else one
        if associate and c in (2, 4):
            if rgba.dtype == np.uint8:
                rgba[..., :3] = (rgba[..., :3].astype(np.int32) * rgba[..., 3:] // 255).astype(np.uint8)
            else:
                rgba[..., :3] *= rgba[..., 3:]
        if store == KIND_F16:
            rgba = rgba.astype(np.float16).view(np.uint16)
        self._meta.append((self._size[store], w, h, kind))
        self._parts[store].append(rgba.reshape(-1))
        self._size[store] += rgba.size
        self.names.append(name)
        self._packed = None
        return len(self.names) - 1

    @classmethod
    def from_arrays(cls, names, meta, u8, u16, f32) -> "ImageStore":
        """A store of arrays written by `arrays()`; ValueError when they do not fit together."""
        st = cls()
        meta = np.asarray(meta, np.int64).reshape(-1, META_N)
        if len(names) != len(meta):
            raise ValueError("image names and image table differ in length")
        sizes = {KIND_U8: len(u8), KIND_U8_SRGB: len(u8), KIND_F16: len(u16), KIND_F32: len(f32)}
        for off, w, h, kind in meta.tolist():
            if kind not in sizes or w <= 0 or h <= 0 or off < 0 or off + w * h * 4 > sizes[kind]:
                raise ValueError("an image's pixels lie outside the stored arrays")
        st.names = list(names)
        st._meta = [tuple(r) for r in meta.tolist()]
        st._packed = (meta, np.asarray(u8, np.uint8) if len(u8) else np.zeros(4, np.uint8),
                      np.asarray(u16, np.uint16) if len(u16) else np.zeros(4, np.uint16),
                      np.asarray(f32, np.float32) if len(f32) else np.zeros(4, np.float32))
        st._size = {KIND_U8: len(u8), KIND_F16: len(u16), KIND_F32: len(f32)}
        return st

    def _pack(self):
        if self._packed is None:
            meta = np.array(self._meta, np.int64).reshape(-1, META_N)
            arrs = []
            for k, dt in ((KIND_U8, np.uint8), (KIND_F16, np.uint16), (KIND_F32, np.float32)):
                parts = self._parts[k]
                arrs.append(np.concatenate(parts) if parts else np.zeros(4, dt))
            self._packed = (meta,) + tuple(arrs)
        return self._packed

    @property
    def meta(self) -> np.ndarray:
        """(K, META_N) int64."""
        return self._pack()[0]

    @property
    def u8(self) -> np.ndarray:
        return self._pack()[1]

    @property
    def f16(self) -> np.ndarray:
        """(n,) uint16: float16 bits."""
        return self._pack()[2]

    @property
    def f32(self) -> np.ndarray:
        return self._pack()[3]

    @property
    def nbytes(self) -> int:
        """Bytes of pixel storage (what the kernels read)."""
        return int(sum(self._size[k] * s for k, s in ((KIND_U8, 1), (KIND_F16, 2), (KIND_F32, 4))))

    def arrays(self) -> tuple:
        """(meta, u8, f16, f32): the arguments `lookup` takes."""
        return self._pack()


def _half_is_exact(a: np.ndarray) -> bool:
    """float16 keeps `a` (float32) to HALF_REL_TOL relative where |a| ≥ 1e-3 and to 1e-6
    absolute below, and nothing finite overflows."""
    fin = a[np.isfinite(a)]
    if fin.size == 0:
        return True
    if np.abs(fin).max() > HALF_MAX:
        return False
    h = fin.astype(np.float16).astype(np.float32)
    big = np.abs(fin) >= 1e-3
    rel = np.abs(h[big] - fin[big]) / np.abs(fin[big]) if big.any() else np.zeros(1)
    return bool(rel.max() <= HALF_REL_TOL and np.abs(h[~big] - fin[~big]).max(initial=0.0) <= 1e-6)


@njit(**_J)
def _srgb(v):
    if v <= 0.04045:
        return v / 12.92
    return math.pow((v + 0.055) / 1.055, 2.4)


@njit(**_J)
def _half(h):
    """The float value of IEEE 754 binary16 bits h."""
    h = int(h)
    e = (h >> 10) & 0x1F
    f = h & 0x3FF
    s = -1.0 if h & 0x8000 else 1.0
    if e == 0:
        return s * f * 5.960464477539063e-08          # subnormal: f · 2^-24
    if e == 31:
        return s * math.inf if f == 0 else math.nan
    return s * (1.0 + f / 1024.0) * math.ldexp(1.0, e - 15)


@njit(**_J)
def _wrap(i, n, ext):
    """Texel index i of an axis of n texels under extension ext; −1: outside (CLIP)."""
    if ext == EXT_REPEAT:
        i = i % n
        return i + n if i < 0 else i
    if ext == EXT_EXTEND:
        return min(max(i, 0), n - 1)
    if ext == EXT_MIRROR:
        p = 2 * n
        i = i % p
        if i < 0:
            i += p
        return i if i < n else p - 1 - i
    return i if (i >= 0 and i < n) else -1


@njit(**_J)
def _texel(meta, u8, f16, f32, k, ix, iy, ext):
    """RGBA of texel (ix, iy) of image k (4-tuple of float64; encoded values for sRGB bytes)."""
    w = meta[k, META_W]
    h = meta[k, META_H]
    x = _wrap(ix, w, ext)
    y = _wrap(iy, h, ext)
    if x < 0 or y < 0:
        return 0.0, 0.0, 0.0, 0.0
    o = meta[k, META_OFF] + (y * w + x) * 4
    kind = meta[k, META_KIND]
    if kind == KIND_F16:
        return _half(f16[o]), _half(f16[o + 1]), _half(f16[o + 2]), _half(f16[o + 3])
    if kind == KIND_F32:
        return np.float64(f32[o]), np.float64(f32[o + 1]), np.float64(f32[o + 2]), np.float64(f32[o + 3])
    s = 1.0 / 255.0
    return u8[o] * s, u8[o + 1] * s, u8[o + 2] * s, u8[o + 3] * s


@njit(**_J)
def _bspline(t):
    """Uniform cubic B-spline weights of the four texels around a fraction t ∈ [0, 1)."""
    t2 = t * t
    t3 = t2 * t
    w0 = (1.0 - t) * (1.0 - t) * (1.0 - t) / 6.0
    w1 = (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0
    w2 = (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0
    w3 = t3 / 6.0
    return w0, w1, w2, w3


@njit(**_J)
def lookup(meta, u8, f16, f32, k, x, y, interp, ext):
    """Filtered RGBA (4-tuple, linear) of image k at texture coordinates (x, y) ∈ [0, 1]²
    (y = 0 the bottom row); see the module docstring. ext: EXT_* | UNASSOCIATE (the colour
    divided by alpha after filtering, where 0 < alpha < 1, before an sRGB decode: Cycles'
    svm_image_texture)."""
    unassoc = (ext & UNASSOCIATE) != 0
    ext = ext & 15
    if not (math.isfinite(x) and math.isfinite(y)):
        return 0.0, 0.0, 0.0, 0.0
    w = meta[k, META_W]
    h = meta[k, META_H]
    r = g = b = a = 0.0
    if interp == INTERP_CLOSEST:
        fx = x * w
        fy = y * h
        if abs(fx) > 1e15 or abs(fy) > 1e15:
            return 0.0, 0.0, 0.0, 0.0
        r, g, b, a = _texel(meta, u8, f16, f32, k, int(math.floor(fx)), int(math.floor(fy)), ext)
    else:
        px = x * w - 0.5
        py = y * h - 0.5
        if abs(px) > 1e15 or abs(py) > 1e15:
            return 0.0, 0.0, 0.0, 0.0
        fx = math.floor(px)
        fy = math.floor(py)
        tx = px - fx
        ty = py - fy
        ix = int(fx)
        iy = int(fy)
        if interp == INTERP_LINEAR:
            for j in range(2):
                wy = ty if j == 1 else 1.0 - ty
                for i in range(2):
                    wgt = wy * (tx if i == 1 else 1.0 - tx)
                    t0, t1, t2, t3 = _texel(meta, u8, f16, f32, k, ix + i, iy + j, ext)
                    r += wgt * t0
                    g += wgt * t1
                    b += wgt * t2
                    a += wgt * t3
        else:
            wx = _bspline(tx)
            wy = _bspline(ty)
            for j in range(4):
                for i in range(4):
                    wgt = wx[i] * wy[j]
                    t0, t1, t2, t3 = _texel(meta, u8, f16, f32, k, ix - 1 + i, iy - 1 + j, ext)
                    r += wgt * t0
                    g += wgt * t1
                    b += wgt * t2
                    a += wgt * t3
    if unassoc and a != 0.0 and a != 1.0:
        r /= a
        g /= a
        b /= a
    if meta[k, META_KIND] == KIND_U8_SRGB:
        r = _srgb(r)
        g = _srgb(g)
        b = _srgb(b)
    return r, g, b, a
