"""The world -> a constant background radiance (RGB): Background Color × Strength.

No world: black. A world without nodes: world.color (what Cycles uses then). A Background whose
Color or Strength is linked (a sky or environment texture, ...): a warning and the socket's own
value. A Surface fed by anything but a Background node: a warning and black.
"""
from __future__ import annotations

import numpy as np


def convert_world(world, warnings: list) -> tuple:
    if world is None:
        return (0.0, 0.0, 0.0)
    tree = world.node_tree if world.use_nodes else None
    if tree is None:
        return tuple(float(c) for c in world.color[:3])
    out = tree.get_output_node("CYCLES")
    surface = out.inputs.get("Surface") if out is not None else None
    link = next((lk for lk in surface.links if not lk.is_muted), None) if surface is not None else None
    if link is None:
        return (0.0, 0.0, 0.0)
    node = link.from_node
    while node.type == "REROUTE" and node.inputs and node.inputs[0].is_linked:
        node = node.inputs[0].links[0].from_node
    if node.type != "BACKGROUND" or node.mute:
        warnings.append(f"world '{world.name}': node '{node.name}' ({node.bl_idname}) is not a Background "
                        "node: the world is rendered black")
        return (0.0, 0.0, 0.0)
    color_sock, strength_sock = node.inputs["Color"], node.inputs["Strength"]
    for sock in (color_sock, strength_sock):
        if sock.is_linked:
            src = sock.links[0].from_node
            warnings.append(f"world '{world.name}', node '{node.name}': input '{sock.name}' is linked to "
                            f"'{src.name}' ({src.bl_idname}), which is not supported: using the socket's "
                            "own value (a constant background)")
    rgb = np.asarray(color_sock.default_value[:3], np.float64) * max(float(strength_sock.default_value), 0.0)
    return tuple(float(c) for c in np.maximum(rgb, 0.0))
