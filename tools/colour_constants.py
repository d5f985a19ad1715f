"""Write native/data/colour.json: the colour constants the renderer compiles in, from colour-science.

    .venv/bin/python tools/colour_constants.py

Importing colour-science imports its plotting package (matplotlib, scipy): about a second of
every process's start. So the numbers are taken from it here, once, and kept beside the core
(tests/test_image_io.py checks they are still colour-science's, to the last bit).
"""
import json
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PATH = os.path.join(ROOT, "native", "data", "colour.json")


def constants() -> dict:
    import colour
    import numpy as np
    y = np.array(colour.RGB_COLOURSPACES["ITU-R BT.709"].matrix_RGB_to_XYZ[1], np.float64)
    return {"luminance_coefficients": {
        "source": 'colour.RGB_COLOURSPACES["ITU-R BT.709"].matrix_RGB_to_XYZ[1] (CIE Y of linear Rec.709, D65)',
        "colour_science": colour.__version__, "value": y.tolist()}}


def main() -> int:
    with open(PATH, "w", encoding="utf-8") as f:
        json.dump(constants(), f, indent=2)
        f.write("\n")
    print(f"wrote {PATH}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
