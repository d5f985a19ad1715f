"""Colour constants of the renderer, from colour-science (never hand-written).

    LUMINANCE_COEFFICIENTS   (3,) float64, read-only: CIE Y of linear Rec.709 RGB, the Y row of
                             the BT.709 RGB -> XYZ matrix (D65), ≈ (0.2126, 0.7152, 0.0722)

A leaf at the bottom of native/: the kernels compile it in as constants (geom.luminance) and
native/image_io.py's numpy `luminance` multiplies by it, so both read the same three numbers.
"""
from __future__ import annotations

import colour
import numpy as np

LUMINANCE_COEFFICIENTS = np.array(colour.RGB_COLOURSPACES["ITU-R BT.709"].matrix_RGB_to_XYZ[1], np.float64)
LUMINANCE_COEFFICIENTS.setflags(write=False)
