"""Image files and colour: all I/O through OpenImageIO, all colour science through colour-science.

    write_image(path, image: (H, W, 3|4) float32 linear Rec.709, view="Standard") -> None
    read_image(path) -> (H, W, C) float32
    check_image(path) -> (W, H, C)  every subimage's header and pixels read, or OSError
    luminance(rgb: (..., 3)) -> (...) CIE Y

Row 0 of every array is the TOP of the image (OpenImageIO's and the renderer's convention).

By extension:
  .exr  float32, channels R G B (A), linear, written exactly (no transform, no clipping; NaN and
        Inf are stored as they are). Read back bit-exactly.
  .png  8-bit. Colour channels are clipped to [0, 1] (NaN → 0, +Inf → 1) and encoded with the sRGB
        transfer function (colour.cctf_encoding(·, function="sRGB"), IEC 61966-2-1): this is
        Blender's "Standard" view transform. Alpha is stored linear, and the colour channels
        are stored as given (no division by alpha). round(255 · value).
        `read_image` returns the stored code values / 255 (still encoded, not linearised, not
        multiplied by alpha).
Only the "Standard" view is implemented; any other name is an error (no silent fallback).

`luminance` is Y of CIE XYZ for linear Rec.709 RGB: the middle row of colour-science's
RGB_COLOURSPACES["ITU-R BT.709"].matrix_RGB_to_XYZ (≈ 0.2126, 0.7152, 0.0722), taken from it by
tools/colour_constants.py (native/kernels/colour.py: the one definition, which the kernels
compile in too). NaN in
gives NaN out, without an exception.
"""
from __future__ import annotations

import os

import numpy as np

from .kernels.colour import LUMINANCE_COEFFICIENTS  # noqa: F401  (re-exported)


def _oiio():
    """OpenImageIO, imported on first use: only files need it. The add-on hands images to Blender
    and never loads it (the bpy 4.2 module has none; Blender 4.5+ bundle their own)."""
    try:
        import OpenImageIO as oiio
    except ImportError:
        raise ImportError("reading and writing image files needs the OpenImageIO module "
                          "(pip install OpenImageIO; Blender 4.5+ bundles it)") from None
    return oiio


VIEWS = ("Standard",)
EXTENSIONS = (".exr", ".png")



def luminance(rgb) -> np.ndarray:
    """(..., 3) linear Rec.709 RGB -> (...) CIE Y. float64 input gives float64, else float32."""
    rgb = np.asarray(rgb)
    if rgb.shape[-1:] != (3,):
        raise ValueError(f"luminance needs (..., 3) RGB, got shape {rgb.shape}")
    out_dtype = np.float64 if rgb.dtype == np.float64 else np.float32
    with np.errstate(invalid="ignore", over="ignore"):
        y = rgb.astype(np.float64, copy=False) @ LUMINANCE_COEFFICIENTS
    return np.asarray(y, out_dtype)


def _extension(path) -> str:
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in EXTENSIONS:
        raise ValueError(f"cannot write '{path}': unknown image extension '{ext}' "
                         f"(supported: {', '.join(EXTENSIONS)})")
    return ext


def encode_png(image: np.ndarray) -> np.ndarray:
    """(H, W, C) float linear -> (H, W, C) uint8 with the sRGB encoding on the colour channels."""
    img = np.nan_to_num(np.asarray(image, np.float64), nan=0.0, posinf=1.0, neginf=0.0)
    img = np.clip(img, 0.0, 1.0)
    out = np.empty(img.shape, np.uint8)
    import colour      # here, not at the top: importing colour-science costs about a second
    enc = colour.cctf_encoding(img[..., :3], function="sRGB")
    out[..., :3] = np.round(np.clip(enc, 0.0, 1.0) * 255.0).astype(np.uint8)
    if img.shape[-1] == 4:
        out[..., 3] = np.round(img[..., 3] * 255.0).astype(np.uint8)
    return out


def write_image(path, image, view: str = "Standard") -> None:
    """Write (H, W, 3|4) float32 linear Rec.709 `image` to `path` (format by extension)."""
    ext = _extension(path)
    if view not in VIEWS:
        raise ValueError(f"unknown view transform '{view}' (only {', '.join(VIEWS)} is implemented)")
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] not in (3, 4) or image.shape[0] < 1 or image.shape[1] < 1:
        raise ValueError(f"image must be (H, W, 3) or (H, W, 4), got {image.shape}")
    h, w, c = image.shape
    oiio = _oiio()
    if ext == ".exr":
        pixels = np.ascontiguousarray(image, np.float32)
        spec = oiio.ImageSpec(w, h, c, oiio.FLOAT)
    else:
        pixels = np.ascontiguousarray(encode_png(image))
        spec = oiio.ImageSpec(w, h, c, oiio.UINT8)
        spec.attribute("oiio:ColorSpace", "sRGB")
        # Our colour channels are stored as given: without this OpenImageIO treats RGBA input as
        # premultiplied and divides the colour by alpha before writing the (straight-alpha) PNG.
        spec.attribute("oiio:UnassociatedAlpha", 1)
    spec.channelnames = ("R", "G", "B", "A")[:c]
    if c == 4:
        spec.alpha_channel = 3
    out = oiio.ImageOutput.create(os.fspath(path))
    if out is None:
        raise OSError(f"cannot write '{path}': {oiio.geterror()}")
    try:
        if not out.open(os.fspath(path), spec):
            raise OSError(f"cannot write '{path}': {out.geterror()}")
        if not out.write_image(pixels):
            raise OSError(f"cannot write '{path}': {out.geterror()}")
    finally:
        out.close()


def read_image(path) -> np.ndarray:
    """(H, W, C) float32 pixels of the image at `path` (integer formats scaled to [0, 1])."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise FileNotFoundError(path)
    # Return the stored values: no premultiplication of PNG colour by alpha on reading.
    oiio = _oiio()
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    inp = oiio.ImageInput.open(path, config)
    if inp is None:
        raise OSError(f"cannot read '{path}': {oiio.geterror()}")
    try:
        spec = inp.spec()
        pixels = inp.read_image(0, 0, 0, spec.nchannels, oiio.FLOAT)
        if pixels is None:
            raise OSError(f"cannot read '{path}': {inp.geterror()}")
    finally:
        inp.close()
    return np.asarray(pixels, np.float32).reshape(spec.height, spec.width, spec.nchannels)


# Bytes a complete file of the format ends with: the PNG IEND chunk (PNG spec 11.2.5), the JPEG
# EOI marker. The decoders accept a file cut inside them, its pixels being complete.
_TRAILERS = {"png": b"\x00\x00\x00\x00IEND\xaeB`\x82", "jpeg": b"\xff\xd9"}


def check_image(path) -> tuple:
    """(width, height, channels) of the first subimage of the image file at `path`, after reading
    the header and every pixel of every subimage (EXR parts, multilayer channels) and, for PNG
    and JPEG, finding the end marker. A truncated or otherwise unreadable file raises OSError:
    this is how a written file is known to be complete."""
    path = os.fspath(path)
    oiio = _oiio()
    oiio.geterror()  # clear an earlier, unrelated message
    inp = oiio.ImageInput.open(path)
    if inp is None:
        raise OSError(f"cannot read '{path}': {' '.join(oiio.geterror().split())}")
    try:
        first = None
        sub = 0
        while inp.seek_subimage(sub, 0):
            spec = inp.spec()
            if spec.width < 1 or spec.height < 1 or spec.nchannels < 1:
                raise OSError(f"cannot read '{path}': an empty image ({spec.width}x{spec.height})")
            if inp.read_image(sub, 0, 0, spec.nchannels, oiio.FLOAT) is None:
                raise OSError(f"cannot read '{path}': {' '.join(inp.geterror().split())}")
            first = first or (spec.width, spec.height, spec.nchannels)
            sub += 1
        trailer = _TRAILERS.get(inp.format_name(), b"")
    finally:
        inp.close()
    if trailer:
        with open(path, "rb") as f:
            f.seek(max(0, os.path.getsize(path) - len(trailer)))
            if f.read() != trailer:
                raise OSError(f"cannot read '{path}': the file ends early (no end marker)")
    if first is None:
        raise OSError(f"cannot read '{path}': no image in the file")
    return first
