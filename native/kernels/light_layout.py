"""The packed layout of a LightSet for the numba kernels (LightSet.packed(), native/lights.py).

A LightSet reaches the kernels as ONE flat float64 array `lt`: a header of FIELD_COUNT + 1
offsets, then the fields KIND ... ESC (indices below) one after the other, (n, 3) fields
row-major, kinds, flags and indices as floats; field f occupies lt[lt[f]:lt[f + 1]]. One array,
because numba passes a tuple of arrays by value: a call that LLVM does not inline would copy a
23-array tuple (a dozen arrays or more made every such call cost hundreds of nanoseconds; one
array costs nothing).
"""
from __future__ import annotations

from numba import njit

POINT, SPOT, SUN, AREA_RECT, AREA_DISK = 0, 1, 2, 3, 4
# Field indices into the packed array.
KIND, POS, AXIS_X, AXIS_Y, NORMAL, RADIUS, SOFT, AREA, LRAD, COS_HALF, SPOT_SMOOTH, PMF, CDF, VIS_CAM, \
    HITTABLE, TRI_CDF, TRI_P, TRI_LE, TRI_PMF_AREA, EMIT_TRI, WORLD, SCALARS, ESC, \
    NEE_PMF, NEE_CDF, TREE, ENVMAP, ENVMAP_CAM = range(28)
FIELD_COUNT = 28                              # fields; the header is FIELD_COUNT + 1 offsets
# PMF, CDF: every emitter ∝ power (photon emission). NEE_PMF, NEE_CDF: next-event estimation's
# choice without a light tree, ∝ the importance measure of LightSet.nee_weight (and the distant
# emitters' share beside a tree, native/light_tree.py).
# ENVMAP: the world's equirectangular map (native/envmap.py, kernels/envmap.py); empty: the
# world is the constant WORLD. ENVMAP_CAM: the map camera rays see, when it differs (the world's
# Light Path Is Camera Ray), in ENVMAP's layout (its CDFs unused); empty: camera rays see ENVMAP.
# SCALARS: [count (analytic lights), p_mesh, p_world, has_lights, world_on, bounds centre (3), bounds radius]
COUNT, P_MESH, P_WORLD, HAS_LIGHTS, WORLD_ON, BOUNDS_CENTRE, BOUNDS_RADIUS = 0, 1, 2, 3, 4, 5, 8

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_JIT)
def offset(lt, f):
    """Offset of field f in the packed array."""
    return int(lt[f])


@njit(**_JIT)
def length(lt, f):
    """Length of field f."""
    return int(lt[f + 1]) - int(lt[f])


@njit(**_JIT)
def value(lt, f, j):
    """Element j of field f."""
    return lt[int(lt[f]) + j]


@njit(**_JIT)
def row(lt, f, i):
    """Row i of the (n, 3) field f."""
    o = int(lt[f]) + 3 * i
    return (lt[o], lt[o + 1], lt[o + 2])
