"""Headless rendering with the bpy module (no Blender binary needed).

    python -m gistyle_addon.render FILE.blend -o OUT.exr [--method M] [--samples N] [--frame N]
                                   [--seed S] [--width W --height H] [--multilayer] ...

Opens FILE.blend, registers the add-on, sets the render engine to GI Stylise and renders through
the engine exactly as F12 does (bpy.ops.render.render(write_still=True)), so the written file
equals a GUI render of the same file and settings (compositor and colour management included).
Every setting of the settings table (native.settings.SPECS) is a flag; flags not given keep
the value saved in the file. Exit status: 0 written, 1 render error, 2 bad arguments or file.

Once the extension is installed in Blender the same render is `blender -b FILE.blend -E GISTYLE -f 1`.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

from native.settings import METHODS, SPECS

# Output file extension -> Blender image format.
FORMATS = {".exr": "OPEN_EXR", ".png": "PNG", ".tif": "TIFF", ".tiff": "TIFF", ".jpg": "JPEG",
           ".jpeg": "JPEG"}


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m gistyle_addon.render",
        description="Render a .blend file with the GI Stylise engine, headless.")
    p.add_argument("file", help="the .blend file to render")
    p.add_argument("-o", "--output", required=True,
                   help="output image; the extension picks the format (" + ", ".join(FORMATS) + ")")
    p.add_argument("--scene", help="scene to render (default: the file's active scene)")
    p.add_argument("--frame", type=int, help="frame to render (default: the file's current frame)")
    p.add_argument("--width", type=int, help="output width in pixels (sets the percentage to 100)")
    p.add_argument("--height", type=int, help="output height in pixels (sets the percentage to 100)")
    p.add_argument("--percentage", type=int, help="resolution percentage")
    p.add_argument("--also", action="append", default=[], metavar="PATH",
                   help="also write the same render to PATH (repeatable; format from the extension, "
                        "e.g. a PNG preview beside the EXR)")
    p.add_argument("--multilayer", action="store_true",
                   help="EXR only: write every pass (Combined, NonTarget, Remap <object>) as a multilayer EXR")
    method_help = "; ".join(f"{m[0]}: {m[1]}" for m in METHODS)
    for spec in SPECS:
        kw = {"dest": "setting_" + spec.name, "default": None}
        help_text = f"{spec.description} (default {spec.default!r})"
        if spec.name == "method":
            help_text += f". {method_help}"
        if spec.choices:
            kw["choices"] = spec.choices
        if spec.type is bool:
            kw["type"] = lambda s: s.lower() in ("1", "true", "yes", "on")
        else:
            kw["type"] = spec.type
        p.add_argument(_flag(spec.name), help=help_text.replace("%", "%%"), **kw)
    return p


def _fail(message: str, code: int) -> int:
    print(f"gistyle: error: {message}", file=sys.stderr, flush=True)
    return code


def _runtime_message(e: BaseException) -> str:
    """bpy operator errors read 'Error: <report>\\n': keep the report, on one line."""
    lines = [ln.strip() for ln in str(e).strip().splitlines() if ln.strip()]
    lines = [ln[len("Error: "):] if ln.startswith("Error: ") else ln for ln in lines]
    return " ".join(lines) or type(e).__name__


def _check_args(args) -> str | None:
    if not os.path.isfile(args.file):
        return f"no such file: {args.file}"
    for path in [args.output] + args.also:
        ext = os.path.splitext(path)[1].lower()
        if ext not in FORMATS:
            return f"unknown output extension {ext!r} of {path} (use one of {', '.join(FORMATS)})"
    ext = os.path.splitext(args.output)[1].lower()
    if args.multilayer and ext != ".exr":
        return "--multilayer needs an .exr output"
    for name in ("width", "height", "percentage"):
        v = getattr(args, name)
        if v is not None and v < 1:
            return f"--{name} must be at least 1"
    for spec in SPECS:
        v = getattr(args, "setting_" + spec.name)
        if v is None or spec.type not in (int, float):
            continue
        if (spec.min is not None and v < spec.min) or (spec.max is not None and v > spec.max):
            return f"{_flag(spec.name)} = {v} is outside [{spec.min}, {spec.max}]"
    return None


def configure(scene, args, output: str) -> None:
    """Apply the command line to `scene`: engine, settings, resolution, frame, output file."""
    scene.render.engine = "GISTYLE"
    props = scene.gistyle
    for spec in SPECS:
        v = getattr(args, "setting_" + spec.name)
        if v is not None:
            setattr(props, spec.name, v)
    r = scene.render
    if args.width is not None or args.height is not None:
        r.resolution_percentage = 100
    if args.width is not None:
        r.resolution_x = args.width
    if args.height is not None:
        r.resolution_y = args.height
    if args.percentage is not None:
        r.resolution_percentage = args.percentage
    if args.frame is not None:
        scene.frame_set(args.frame)
    set_format(r.image_settings, output, args.multilayer)
    r.filepath = output
    r.use_file_extension = False  # write exactly the path given


def set_format(im, path: str, multilayer: bool = False) -> None:
    """Image settings for writing `path` (format from its extension)."""
    fmt = FORMATS[os.path.splitext(path)[1].lower()]
    if fmt == "OPEN_EXR":
        im.file_format = "OPEN_EXR_MULTILAYER" if multilayer else "OPEN_EXR"
        im.color_depth = "32"   # full float: the file holds exactly the engine's pixels
        im.exr_codec = "ZIP"    # lossless
        im.color_mode = "RGBA"
    else:
        im.file_format = fmt


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    problem = _check_args(args)
    if problem:
        return _fail(problem, 2)
    output = os.path.abspath(args.output)
    os.makedirs(os.path.dirname(output), exist_ok=True)

    import bpy
    try:
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.file))
    except RuntimeError as e:
        return _fail(f"cannot open {args.file}: {_runtime_message(e)}", 2)

    import gistyle_addon
    gistyle_addon.register()
    try:
        scene = bpy.data.scenes.get(args.scene) if args.scene else bpy.context.scene
        if scene is None:
            names = ", ".join(s.name for s in bpy.data.scenes)
            return _fail(f"no scene named {args.scene!r} (scenes: {names})", 2)
        try:
            configure(scene, args, output)
        except (TypeError, ValueError, AttributeError) as e:
            return _fail(f"bad setting: {e}", 2)
        for path in [output] + [os.path.abspath(a) for a in args.also]:
            if os.path.exists(path):
                os.remove(path)  # so a failed render cannot leave an old file looking new
        t0 = time.perf_counter()
        print(f"gistyle: rendering {args.file} scene {scene.name!r} frame {scene.frame_current} "
              f"with {scene.gistyle.method}", flush=True)
        try:
            bpy.ops.render.render(write_still=True, scene=scene.name)
        except RuntimeError as e:
            return _fail(_runtime_message(e), 1)
        if not os.path.isfile(output):
            return _fail(f"the render finished but {output} was not written", 1)
        for extra in args.also:
            path = os.path.abspath(extra)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            set_format(scene.render.image_settings, path)
            bpy.data.images["Render Result"].save_render(path, scene=scene)
            print(f"gistyle: wrote {path}", flush=True)
        pct = scene.render.resolution_percentage / 100
        w, h = int(scene.render.resolution_x * pct), int(scene.render.resolution_y * pct)
        print(f"gistyle: wrote {output} ({w}x{h}, {scene.gistyle.method}, "
              f"{time.perf_counter() - t0:.2f} s)", flush=True)
        return 0
    except KeyboardInterrupt:
        return _fail("interrupted", 130)
    finally:
        # A class left registered makes the bpy module hang at interpreter exit.
        gistyle_addon.unregister()


if __name__ == "__main__":
    sys.exit(main())
