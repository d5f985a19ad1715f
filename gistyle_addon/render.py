"""Headless rendering with the bpy module (no Blender binary needed).

    python -m gistyle_addon.render FILE.blend -o OUT.exr [--method M] [--samples N] [--frame N]
                                   [--seed S] [--width W --height H] [--multilayer] ...

Opens FILE.blend, registers the add-on, sets the render engine to GI Stylise and renders through
the engine exactly as F12 does (bpy.ops.render.render(write_still=True)), so the written file
equals a GUI render of the same file and settings (compositor and colour management included).
Every setting of the settings table (native.settings.SPECS) is a flag; flags not given keep
the value saved in the file. A value Blender would clamp (resolution 4..65536, percentage
1..32767, frame ±1048574) is refused, not changed; the final resolution is printed.

Files (gistyle_addon.outputs): `-o` and `--also` paths starting with `//` are relative to the
.blend's folder, as in Blender; missing folders are made. Every output is rendered into a hidden
temporary file beside it, re-read with OpenImageIO (header, size, every pixel), and only then
renamed over the target, all outputs together: a failed, full-disk or interrupted render leaves
the old files as they were and no partial file. The input (compared by device and inode, so
hard links and other spellings count) and its .blend1 backups are never an output.

Errors, exit status and the exit itself: gistyle_addon.command (0 written, 1 render or write
error, 2 bad arguments or file, 130 Ctrl-C, 143 SIGTERM; the process always ends).

Once the extension is installed in Blender the same render is `blender -b FILE.blend -E GISTYLE -f 1`.
"""
from __future__ import annotations

import os
import time

from native import methods
from native.settings import SPECS

from . import command
from .command import FAILED, CommandError, Parser, block_signals, boolean, check_interrupted, \
    bpy_message, check_range, finite_float, interruptible, run, set_checked
from .outputs import Outputs, blend_relative

# Output file extension -> Blender image format.
FORMATS = {".exr": "OPEN_EXR", ".png": "PNG", ".tif": "TIFF", ".tiff": "TIFF", ".jpg": "JPEG",
           ".jpeg": "JPEG"}


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


# Command-line flag -> the RenderSettings property it sets (Blender's range is checked, not clamped).
RESOLUTION = (("width", "resolution_x"), ("height", "resolution_y"),
              ("percentage", "resolution_percentage"))


def build_parser() -> Parser:
    p = Parser(
        prog="python -m gistyle_addon.render",
        description="Render a .blend file with the GI Stylise engine, headless.")
    p.add_argument("file", help="the .blend file to render")
    p.add_argument("-o", "--output", required=True,
                   help="output image; the extension picks the format (" + ", ".join(FORMATS) + "); "
                        "a leading // is the .blend's folder")
    p.add_argument("--scene", help="scene to render (default: the file's active scene)")
    p.add_argument("--frame", type=int, help="frame to render (default: the file's current frame)")
    p.add_argument("--width", type=int, help="output width in pixels (sets the percentage to 100)")
    p.add_argument("--height", type=int, help="output height in pixels (sets the percentage to 100)")
    p.add_argument("--percentage", type=int, help="resolution percentage")
    p.add_argument("--also", action="append", default=[], metavar="PATH",
                   help="also write the same render to PATH (repeatable; format from the extension, "
                        "e.g. a PNG preview beside the EXR)")
    p.add_argument("--cluster", metavar="ADDRESS",
                   help="render the frame over the Dask cluster whose scheduler is at ADDRESS "
                        "(tcp://HOST:8786; workers started with `dask worker ADDRESS`)")
    p.add_argument("--multilayer", action="store_true",
                   help="EXR only: write every pass (Combined, NonTarget, Remap <object>) as a multilayer EXR")
    method_help = "; ".join(f"{m.name}: {m.label}" for m in methods.all_methods())
    for spec in SPECS:
        kw = {"dest": "setting_" + spec.name, "default": None}
        help_text = f"{spec.description} (default {spec.default!r})"
        if spec.name == "method":
            help_text += f". {method_help}"
        if spec.options():
            kw["choices"] = spec.options()
        kw["type"] = {bool: boolean, float: finite_float}.get(spec.type, spec.type)
        p.add_argument(_flag(spec.name), help=help_text.replace("%", "%%"), **kw)
    return p


def _check_args(args) -> None:
    for path in [args.output] + args.also:
        ext = os.path.splitext(path)[1].lower()
        if ext not in FORMATS:
            raise CommandError(f"unknown output extension {ext!r} of {path} (use one of {', '.join(FORMATS)})")
    ext = os.path.splitext(args.output)[1].lower()
    if args.multilayer and ext != ".exr":
        raise CommandError("--multilayer needs an .exr output")
    for spec in SPECS:
        v = getattr(args, "setting_" + spec.name)
        if v is None or spec.type not in (int, float):
            continue
        if (spec.min is not None and v < spec.min) or (spec.max is not None and v > spec.max):
            raise CommandError(f"{_flag(spec.name)} = {v} is outside [{spec.min}, {spec.max}]")


def _check_input(path: str) -> None:
    if not os.path.exists(path):
        raise CommandError(f"no such file: {path}")
    if os.path.isdir(path):
        raise CommandError(f"{path} is a folder, not a .blend file")
    try:
        with open(path, "rb") as f:
            f.read(1)
    except OSError as e:
        raise CommandError(f"cannot read {path}: {e.strerror}") from None


def _check_ranges(args, bpy) -> None:
    """Blender clamps resolution and frame silently: refuse what it would change."""
    for name, prop in RESOLUTION:
        check_range(bpy.types.RenderSettings, prop, getattr(args, name), "--" + name)
    check_range(bpy.types.Scene, "frame_current", args.frame, "--frame")


def configure(scene, args, output: str) -> None:
    """Apply the command line to `scene`: engine, settings, resolution, frame, output file.
    A value Blender does not hold as given is a CommandError (nothing is clamped unseen)."""
    scene.render.engine = "GISTYLE"
    props = scene.gistyle
    for spec in SPECS:
        v = getattr(args, "setting_" + spec.name)
        if v is not None:
            set_checked(props, spec.name, v, _flag(spec.name))
    if args.cluster is not None:
        props.cluster = args.cluster
    r = scene.render
    if args.width is not None or args.height is not None:
        r.resolution_percentage = 100
    for name, prop in RESOLUTION:
        if getattr(args, name) is not None:
            set_checked(r, prop, getattr(args, name), "--" + name)
    if args.frame is not None:
        scene.frame_set(args.frame)
        if scene.frame_current != args.frame:
            raise CommandError(f"--frame {args.frame} was not accepted (Blender holds {scene.frame_current})")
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


def final_size(scene):
    """(width, height) Blender renders, or None where it is not simply resolution × percentage
    (a border cropped to, stereo views side by side)."""
    r = scene.render
    if (r.use_border and r.use_crop_to_border) or r.use_multiview:
        return None
    return (r.resolution_x * r.resolution_percentage // 100, r.resolution_y * r.resolution_percentage // 100)


def _check_written(temp: str, shown: str, expect) -> tuple:
    """(width, height) of the file Blender wrote at `temp`, re-read whole, or CommandError."""
    from native.image_io import check_image

    try:
        w, h, _c = check_image(temp)
    except OSError as e:
        reason = str(e).split(f"'{temp}': ", 1)[-1]
        raise CommandError(f"writing {shown} failed, the file came out incomplete or unreadable "
                           f"(disk full?): {reason}; {shown} was not changed", FAILED) from None
    if expect is not None and (w, h) != tuple(expect):
        raise CommandError(f"writing {shown} failed, the file holds {w}x{h}, the render "
                           f"{expect[0]}x{expect[1]}; {shown} was not changed", FAILED)
    return w, h


def main(argv=None) -> int:
    """The command; returns the exit status or raises CommandError (see gistyle_addon.command)."""
    args = build_parser().parse_args(argv)
    _check_args(args)
    _check_input(args.file)
    outputs = Outputs(protect=[os.path.abspath(args.file)])
    try:
        paths = [(p, blend_relative(p, args.file)) for p in [args.output] + args.also]
        temps = [outputs.add(path, shown) for shown, path in paths]
        import bpy
        check_interrupted()
        _check_ranges(args, bpy)
        try:
            bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.file))
        except RuntimeError as e:
            check_interrupted()
            raise CommandError(f"cannot open {args.file}: {bpy_message(e)}") from None
        check_interrupted()
        import gistyle_addon
        gistyle_addon.register()
        try:
            return _render(bpy, args, outputs, paths, temps)
        finally:
            # A class left registered makes the bpy module hang at interpreter exit.
            gistyle_addon.unregister()
    finally:
        outputs.discard()


def _render(bpy, args, outputs, paths, temps) -> int:
    scene = bpy.data.scenes.get(args.scene) if args.scene else bpy.context.scene
    if scene is None:
        names = ", ".join(s.name for s in bpy.data.scenes)
        raise CommandError(f"no scene named {args.scene!r} (scenes: {names})")
    try:
        configure(scene, args, temps[0])
    except (TypeError, ValueError, AttributeError) as e:
        raise CommandError(f"bad setting: {e}") from None
    expect = final_size(scene)
    size = f" at {expect[0]}x{expect[1]}" if expect else ""
    t0 = time.perf_counter()
    print(f"gistyle: rendering {args.file} scene {scene.name!r} frame {scene.frame_current}{size} "
          f"with {scene.gistyle.method}", flush=True)
    from . import engine
    test_break = engine._test_break
    # A signal that lands in C code or in Blender's own Python is seen at the engine's next
    # stop check, like Esc.
    engine._test_break = lambda e: bool(command.received) or test_break(e)
    try:
        with interruptible():
            bpy.ops.render.render(write_still=True, scene=scene.name)
    except RuntimeError as e:
        check_interrupted()
        raise CommandError(bpy_message(e), FAILED) from None
    finally:
        engine._test_break = test_break
    check_interrupted()
    t_render = time.perf_counter() - t0
    w, h = expect = _check_written(temps[0], paths[0][0], expect)
    for (shown, _path), temp in zip(paths[1:], temps[1:]):
        set_format(scene.render.image_settings, temp)
        try:
            bpy.data.images["Render Result"].save_render(temp, scene=scene)
        except RuntimeError as e:
            raise CommandError(f"writing {shown} failed: {bpy_message(e)}", FAILED) from None
        check_interrupted()
        _check_written(temp, shown, expect)
    block_signals()
    outputs.commit()
    for shown, path in paths[1:]:
        print(f"gistyle: wrote {path}", flush=True)
    print(f"gistyle: wrote {paths[0][1]} ({w}x{h}, {scene.gistyle.method}, {t_render:.2f} s)", flush=True)
    return 0


if __name__ == "__main__":
    run(main)
