"""The shader a material's program feeds (ShadingData.kinds), as the kernels read it (pack's kinds)."""
from __future__ import annotations

KIND_NONE, KIND_PRINCIPLED, KIND_DIFFUSE, KIND_EMISSION, KIND_TRANSPARENT, KIND_MIX, KIND_GLOSSY, KIND_SHEEN, \
    KIND_HOLDOUT = 0, 1, 2, 3, 4, 5, 6, 7, 8
KINDS = {None: KIND_NONE, "PRINCIPLED": KIND_PRINCIPLED, "DIFFUSE": KIND_DIFFUSE, "EMISSION": KIND_EMISSION,
         "TRANSPARENT": KIND_TRANSPARENT, "MIX": KIND_MIX, "GLOSSY": KIND_GLOSSY, "SHEEN": KIND_SHEEN,
         "HOLDOUT": KIND_HOLDOUT}
