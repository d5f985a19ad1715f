"""The packed material table the kernels read (bsdfs.MaterialTable.packed()) and its accessors."""
from __future__ import annotations

from numba import njit

_J = dict(cache=True, nogil=True, error_model="numpy")

# The columns of the packed material array, in order: (name = the bsdfs.MaterialTable attribute,
# values per material, meaning). One flat float64 array holds a header of M_NF + 1 offsets, then
# each column (column f is mt[mt[f]:mt[f + 1]]); M_<KEY> is a column's index. The one list of what
# a material is to the kernels: anything that fills a material table (the exporter's reduction,
# a shader-node compiler) targets these names.
COLUMNS = (
    ("diffuse", "3", "diffuse colour (× what the layers above leave of it)"),
    ("glossy", "3", "glossy colour (conductor: F0)"),
    ("glossy_alpha", "1", "glossy GGX α = roughness²"),
    ("glossy_fresnel", "1", "FRESNEL_* code of the glossy lobe"),
    ("glossy_aspect", "1", "anisotropy: α / aspect along the tangent, α · aspect along the bitangent (1: none)"),
    ("glossy_rotation", "1", "the tangent's rotation about the normal, in turns"),
    ("glass", "3", "glass tint"),
    ("glass_alpha", "1", "glass GGX α"),
    ("ior", "1", "IOR of glass and the dielectric specular layer"),
    ("layer_albedo", "S", "the dielectric specular layer's albedo at μ nodes (native/albedo.py)"),
    ("f82_b", "3", "F82-tint b of a conductor"),
    ("glossy_E", "GGX_N", "Multiscatter E of the glossy lobe at μ nodes (1: single scattering)"),
    ("glossy_fms", "3", "Multiscatter F_ms of the glossy lobe"),
    ("glass_E", "2·GLASS_N", "Multiscatter E of the glass lobe entering, leaving"),
    ("glass_fms", "2·3", "Multiscatter F_ms of the glass lobe entering, leaving"),
    ("diffuse_roughness", "1", "Oren–Nayar σ"),
    ("on_ms", "3", "Oren–Nayar multiple-scattering colour E_ms"),
    ("coat", "1", "coat weight"),
    ("coat_alpha", "1", "coat GGX α"),
    ("coat_ior", "1", "coat IOR"),
    ("coat_tint", "3", "coat tint"),
    ("coat_layer", "S", "coat albedo A at μ nodes"),
    ("coat_E", "GGX_N", "coat Multiscatter E at μ nodes"),
    ("coat_fms", "1", "coat Multiscatter F_ms"),
    ("sheen", "3", "sheen colour: Sheen Weight × Sheen Tint"),
    ("sheen_layer", "1", "1: the sheen is a layer over the other lobes (Principled), 0: added"),
    ("sheen_ltc", "3·SHEEN_N", "the sheen's A, a, b at μ nodes, at its roughness (native/albedo.py); velvet: E, 1, 0"),
    ("sheen_sigma", "1", "σ of an Ashikhmin velvet sheen (sheen.py); 0: the microfiber"),
    ("holdout", "1", "Holdout closure weight (kernels/holdout.py)"),
    ("glass_reflect", "3", "the glass lobe's reflection tint (glass: its refraction's)"),
)
_INDEX = {name: i for i, (name, _, _) in enumerate(COLUMNS)}
M_NF = len(COLUMNS)
M_DIFFUSE, M_GLOSSY, M_GALPHA, M_GFRES = _INDEX["diffuse"], _INDEX["glossy"], _INDEX["glossy_alpha"], \
    _INDEX["glossy_fresnel"]
M_GLASS, M_SALPHA, M_IOR, M_LAYER = _INDEX["glass"], _INDEX["glass_alpha"], _INDEX["ior"], _INDEX["layer_albedo"]
M_GB, M_GE, M_GFMS = _INDEX["f82_b"], _INDEX["glossy_E"], _INDEX["glossy_fms"]
M_SE, M_SFMS = _INDEX["glass_E"], _INDEX["glass_fms"]
M_DROUGH, M_DMS = _INDEX["diffuse_roughness"], _INDEX["on_ms"]
M_CW, M_CA, M_CIOR, M_CTINT = _INDEX["coat"], _INDEX["coat_alpha"], _INDEX["coat_ior"], _INDEX["coat_tint"]
M_CLAYER, M_CE, M_CFMS = _INDEX["coat_layer"], _INDEX["coat_E"], _INDEX["coat_fms"]
M_SHEEN, M_SHLAYER, M_SHLTC, M_SHSIG = _INDEX["sheen"], _INDEX["sheen_layer"], _INDEX["sheen_ltc"], \
    _INDEX["sheen_sigma"]
M_GASP, M_GROT = _INDEX["glossy_aspect"], _INDEX["glossy_rotation"]
M_HOLDOUT, M_GLASSR = _INDEX["holdout"], _INDEX["glass_reflect"]

# setup reads the material arrays: inlined at numba-IR level (see kernels/lights.py, _I).
_I = dict(cache=True, nogil=True, error_model="numpy", inline="always")


@njit(**_J)
def _mg(mt, f, j):
    """Element j of field f of the packed material array."""
    return mt[int(mt[f]) + j]


@njit(**_J)
def _m3(mt, f, m):
    """Row m of the (M, 3) field f of the packed material array."""
    o = int(mt[f]) + 3 * m
    return (mt[o], mt[o + 1], mt[o + 2])


@njit(**_I)
def node_lookup(mt, f, m, rows, row, mu):
    """Linear interpolation at μ ∈ [0, 1] of row `row` (of `rows` per material) of material m's
    part of field f, its S entries at nodes μ = s/(S − 1) (the layer albedo, the Multiscatter E
    rows); NaN reads μ = 1."""
    M = int(mt[M_IOR + 1]) - int(mt[M_IOR])
    S = (int(mt[f + 1]) - int(mt[f])) // (M * rows)
    o = int(mt[f]) + (m * rows + row) * S
    if mu != mu:
        mu = 1.0
    x = min(max(mu, 0.0), 1.0) * (S - 1)
    i = min(int(x), S - 2)
    t = x - i
    return mt[o + i] * (1 - t) + mt[o + i + 1] * t

