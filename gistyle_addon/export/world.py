"""The world -> its background radiance: a constant RGB, or an equirectangular map.

    rgb, world_map, world_filter, world_map_camera, world_map_frame = convert_world(world, warnings)

No world: black. A world without nodes: world.color (what Cycles uses then). A Surface fed by
anything but a Background node: a warning and black. A Background node: its Color and Strength
compiled by shader_graph.compile_world (Environment Texture, Mapping, Texture Coordinate, Mix,
Math, ... as in materials; images read once through images.py); when they depend on the
direction the program is baked into an equirectangular map (native/envmap.py, at the resolution
Cycles' automatic World MIS would take), which the render samples as a light (a tree that reads
Light Path's Is Camera Ray gets a second map, what camera rays see); otherwise the folded
constant. An unsupported node: a warning and the Background's own Color × Strength.
A missing image renders magenta (as Cycles), and the message names it.
"""
from __future__ import annotations

import hashlib

import numpy as np

from native import envmap
from native.shading import program as P

from .images import ImageCache
from .shader_graph import compile_world


def convert_world(world, warnings: list) -> tuple:
    """(rgb (3-tuple; a map's mean radiance), world_map (H, W, 3) float32 or None, filter,
    world_map_camera: what camera rays see, when the tree reads Is Camera Ray, or None,
    world_map_frame: the maps' rotation (3, 3), envmap.frame_of, or None)."""
    if world is None:
        return (0.0, 0.0, 0.0), None, "LINEAR", None, None
    tree = world.node_tree if world.use_nodes else None
    if tree is None:
        return tuple(float(c) for c in world.color[:3]), None, "LINEAR", None, None
    out = tree.get_output_node("CYCLES")
    surface = out.inputs.get("Surface") if out is not None else None
    link = next((lk for lk in surface.links if not lk.is_muted), None) if surface is not None else None
    if link is None:
        return (0.0, 0.0, 0.0), None, "LINEAR", None, None
    node = link.from_node
    while node.type == "REROUTE" and node.inputs and node.inputs[0].is_linked:
        node = node.inputs[0].links[0].from_node
    if node.type != "BACKGROUND" or node.mute:
        warnings.append(f"world '{world.name}': node '{node.name}' ({node.bl_idname}) is not a Background "
                        "node: the world is rendered black")
        return (0.0, 0.0, 0.0), None, "LINEAR", None, None
    images = ImageCache()
    prog = compile_world(world, images, warnings)
    if prog is None:
        rgb = np.asarray(node.inputs["Color"].default_value[:3], np.float64) * \
            max(float(node.inputs["Strength"].default_value), 0.0)
        return tuple(float(c) for c in np.maximum(rgb, 0.0)), None, "LINEAR", None, None
    if not prog.varying:
        c = prog.constant_outputs()
        rgb = np.maximum(np.asarray(c[P.O_EMISSION:P.O_EMISSION + 3]) * c[P.O_EMISSION_STRENGTH], 0.0)
        return tuple(float(v) for v in rgb), None, "LINEAR", None, None      # non-finite: validation names it
    flags = _ray_flags(prog)
    other = [P.RAY_FLAGS[f] for f in sorted(flags - {0, 5})]
    if other:
        warnings.append(f"world '{world.name}': its Light Path {', '.join(other)} output"
                        f"{'s are' if len(other) > 1 else ' is'} not supported in the world: every ray but "
                        "camera rays sees the world as a reflected ray does")
    frame = envmap.frame_of(prog)
    wmap, bad = _baked(prog, images.store, False, frame)
    wcam, bad_c = _baked(prog, images.store, True, frame) if flags & {0, 5} else (None, 0)
    if bad or bad_c:
        warnings.append(f"world '{world.name}': its node tree gives a non-finite or negative colour in "
                        f"{max(bad, bad_c)} of the {wmap.shape[0] * wmap.shape[1]} directions of its map: "
                        "they render black")
    return envmap.mean_radiance(wmap), wmap, "CLOSEST" if envmap.closest(prog) else "LINEAR", wcam, frame


_BAKED: dict = {}     # program and pixels digest -> map: a re-export (viewport edits) does not bake again
_MAX_BAKED = 4


def _baked(prog, store, camera: bool, frame) -> tuple:
    h = hashlib.sha1((b"camera" if camera else b"") + np.ascontiguousarray(frame, np.float64).tobytes())
    for a in (prog.code, prog.init, prog.outs, *prog.curves, *store.arrays()):
        h.update(np.ascontiguousarray(a).tobytes())
    key = h.hexdigest()
    if key not in _BAKED:
        if len(_BAKED) >= _MAX_BAKED:
            _BAKED.pop(next(iter(_BAKED)))
        wmap, bad = envmap.bake(prog, store, camera=camera, frame=frame)
        wmap.setflags(write=False)
        _BAKED[key] = wmap, bad
    return _BAKED[key]


def _ray_flags(prog) -> set:
    """The Light Path flags (indices into program.RAY_FLAGS) the program reads: camera rays get
    a map of their own (Is Camera Ray 1, Is Reflection Ray 0), every other ray the reflection map."""
    out = set()
    for r in prog.code:
        if int(r[0]) == P.OP_ATTR:
            a, n = int(r[2]), int(r[3])
            out |= {f for f in range(len(P.RAY_FLAGS)) if a <= P.A_RAY + f < a + n}
    return out
