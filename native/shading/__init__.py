"""Shader programs: node trees compiled (by the add-on's export/shader_graph.py) into small
programs over a hit's attributes, and their interpreter (after Cycles' SVM).

    program.py   the format: opcodes, attribute layout, output slots, packing
    builder.py   building a program with constant folding
    eval.py      the numba interpreter (one material, one hit)
    nodes_math.py  its scalar Math and colour blends
    textures.py  the image store (8-bit as uint8, float as half where exact) and filtered lookup

No bpy here: the add-on turns Blender's node trees and images into these arrays.
"""

import os as _os

from ..numba_cache import check_cache as _check_cache

_SOURCES = ("program.py", "eval.py", "nodes_math.py", "textures.py", "hit.py", "builder.py")
# numba compiles callees into their callers' cache entries: a change of any of these drops the
# package's cache.
_check_cache(_os.path.dirname(_os.path.abspath(__file__)), [s[:-3] for s in _SOURCES], _SOURCES, "shading")
