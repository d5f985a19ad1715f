"""Export a .blend file's scene once to a scene file (.npz) that renders without Blender.

    python -m gistyle_addon.export.to_file FILE.blend OUT.npz [--width W --height H] [--scene NAME]

The scene file holds exactly what the engine would hand to the core (native.Scene.save), so
`native.render(native.Scene.load(OUT.npz), settings)` gives the same image as rendering FILE.blend
through the engine with the same settings. Used by the benchmarks and the Cycles comparison.
"""
from __future__ import annotations

import argparse
import os
import sys


def export_file(blend: str, out: str, width: int | None = None, height: int | None = None,
                scene_name: str | None = None) -> list:
    """Open `blend` in this process's bpy, export its scene to `out`; returns the export warnings."""
    import bpy

    from gistyle_addon import properties
    from gistyle_addon.export import export_scene

    bpy.ops.wm.open_mainfile(filepath=os.path.abspath(blend), load_ui=False)
    registered = False
    try:
        if not hasattr(bpy.types.Object, "gistyle"):
            properties.register()
            registered = True
        scene = bpy.data.scenes[scene_name] if scene_name else bpy.context.scene
        if width:
            scene.render.resolution_x = width
            scene.render.resolution_percentage = 100
        if height:
            scene.render.resolution_y = height
            scene.render.resolution_percentage = 100
        depsgraph = bpy.context.evaluated_depsgraph_get() if scene == bpy.context.scene else scene.view_layers[0].depsgraph
        native_scene, warnings = export_scene(depsgraph)
        native_scene.save(out)
        return warnings
    finally:
        if registered:
            properties.unregister()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m gistyle_addon.export.to_file", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("file")
    p.add_argument("output")
    p.add_argument("--width", type=int)
    p.add_argument("--height", type=int)
    p.add_argument("--scene")
    a = p.parse_args(argv)
    if not os.path.isfile(a.file):
        print(f"gistyle: error: no such file: {a.file}", file=sys.stderr)
        return 2
    try:
        for w in export_file(a.file, a.output, a.width, a.height, a.scene):
            print(f"gistyle: warning: {w}")
    except Exception as e:  # one clear line, no traceback
        print(f"gistyle: error: {e}", file=sys.stderr)
        return 1
    print(a.output)
    return 0


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)  # skip bpy's exit handlers (nothing of ours stays registered)
