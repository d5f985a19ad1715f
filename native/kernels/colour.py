"""Colour constants of the renderer, from colour-science (never hand-written): taken from it by
tools/colour_constants.py into native/data/colour.json (importing colour-science imports its
plotting package, about a second of every process's start), which tests/test_image_io.py checks
against colour-science to the last bit.

    LUMINANCE_COEFFICIENTS   (3,) float64, read-only: CIE Y of linear Rec.709 RGB, the Y row of
                             the BT.709 RGB -> XYZ matrix (D65), ≈ (0.2126, 0.7152, 0.0722)

A leaf at the bottom of native/: the kernels compile it in as constants (geom.luminance) and
native/image_io.py's numpy `luminance` multiplies by it, so both read the same three numbers.
"""
from __future__ import annotations

import json
import os

import numpy as np

CONSTANTS_PATH = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", "colour.json")
with open(CONSTANTS_PATH, encoding="utf-8") as _f:
    _CONSTANTS = json.load(_f)
LUMINANCE_COEFFICIENTS = np.array(_CONSTANTS["luminance_coefficients"]["value"], np.float64)   # (3,)
LUMINANCE_COEFFICIENTS.setflags(write=False)
