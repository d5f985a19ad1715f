"""Export a .blend file's scene once to a scene file (.npz) that renders without Blender.

    python -m gistyle_addon.export.to_file FILE.blend OUT.npz [--width W --height H] [--scene NAME]

The scene file holds exactly what the engine would hand to the core (native.Scene.save), so
`native.render(native.Scene.load(OUT.npz), settings)` gives the same image as rendering FILE.blend
through the engine with the same settings. Used by the benchmarks and the Cycles comparison.

Files and errors as for the headless render (gistyle_addon.outputs, gistyle_addon.command): OUT
is written exactly as named (`//` is the .blend's folder), through a temporary file that is
re-read whole before it is renamed into place; the input is never an output; refusals are one
`gistyle: error:` line, exit status 2 (arguments, files) or 1 (export), and the process always
ends.
"""
from __future__ import annotations

import os

from ..command import (FAILED, CommandError, Parser, bpy_message, check_interrupted, check_range, run,
                       set_checked)
from ..outputs import Outputs, blend_relative


def export_file(blend: str, out: str, width: int | None = None, height: int | None = None,
                scene_name: str | None = None) -> list:
    """Open `blend` in this process's bpy, export its scene to `out`; returns the export warnings.
    `out` is replaced only by a complete file (CommandError otherwise, `out` unchanged)."""
    outputs = Outputs(protect=[os.path.abspath(blend)])
    try:
        # The temporary ends in .npz, or np.savez would write beside it.
        temp = outputs.add(blend_relative(out, blend), out, suffix=".npz")
        warnings = _export(blend, temp, width, height, scene_name)
        _check_written(temp, out)
        check_interrupted()
        outputs.commit()
        return warnings
    finally:
        outputs.discard()


def _export(blend, temp, width, height, scene_name) -> list:
    import bpy

    from gistyle_addon import properties
    from gistyle_addon.export import export_scene

    for flag, prop, v in (("--width", "resolution_x", width), ("--height", "resolution_y", height)):
        check_range(bpy.types.RenderSettings, prop, v, flag)
    try:
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(blend), load_ui=False)
    except RuntimeError as e:
        raise CommandError(f"cannot open {blend}: {bpy_message(e)}") from None
    check_interrupted()
    registered = False
    try:
        if not hasattr(bpy.types.Object, "gistyle"):
            properties.register()
            registered = True
        scene = bpy.data.scenes.get(scene_name) if scene_name else bpy.context.scene
        if scene is None:
            names = ", ".join(s.name for s in bpy.data.scenes)
            raise CommandError(f"no scene named {scene_name!r} (scenes: {names})")
        for flag, prop, v in (("--width", "resolution_x", width), ("--height", "resolution_y", height)):
            if v is not None:
                scene.render.resolution_percentage = 100
                set_checked(scene.render, prop, v, flag)
        depsgraph = bpy.context.evaluated_depsgraph_get() if scene == bpy.context.scene else scene.view_layers[0].depsgraph
        native_scene, warnings = export_scene(depsgraph)
        native_scene.save(temp)
        return warnings
    finally:
        if registered:
            properties.unregister()


def _check_written(temp: str, shown: str) -> None:
    """Read every array of the written .npz back (zip CRCs checked), or CommandError."""
    import zipfile

    import numpy as np

    try:
        with np.load(temp, allow_pickle=False) as z:
            for name in z.files:
                z[name]
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise CommandError(f"writing {shown} failed, the file came out incomplete or unreadable "
                           f"(disk full?): {e}; {shown} was not changed", FAILED) from None


def main(argv=None) -> int:
    p = Parser(prog="python -m gistyle_addon.export.to_file",
               description=__doc__.split("\n\n")[0])
    p.add_argument("file")
    p.add_argument("output")
    p.add_argument("--width", type=int)
    p.add_argument("--height", type=int)
    p.add_argument("--scene")
    a = p.parse_args(argv)
    if not os.path.isfile(a.file):
        raise CommandError(f"no such file: {a.file}")
    try:
        warnings = export_file(a.file, a.output, a.width, a.height, a.scene)
    except CommandError:
        raise
    except Exception as e:  # an export error: one clear line, no traceback
        raise CommandError(f"{e}", FAILED) from None
    for w in warnings:
        print(f"gistyle: warning: {w}")
    print(a.output)
    return 0


if __name__ == "__main__":
    run(main)  # leaves through os._exit: bpy's exit handlers can hang
