"""Headless rendering with the bpy module (no Blender binary needed).

    python -m gistyle_addon.render FILE.blend -o OUT [--frames 1-250:5 | -f 1,3,5..10 | -a [-s S -e E -j J]]
                                   [-F FORMAT] [--method M] [--samples N] [--seed S] [--animated-seed on]
                                   [--overwrite off --placeholders on] [--width W --height H] ...

Opens FILE.blend, registers the add-on, sets the render engine to GI Stylise and renders each
frame through the engine as F12 does (bpy.ops.render.render, compositor and colour management
included; the Render Result is then saved by Blender's own image writer), so a written file
equals a GUI render of the same file and settings. Every setting of the settings table
(native.settings.SPECS) is a flag; flags not given keep the value saved in the file. A value
Blender would clamp (resolution 4..65536, percentage 1..32767, frame ±1048574) is refused, not
changed; the final resolution is printed.

Frames and names (gistyle_addon.frames): `--frames`/`-f` take Blender's frame lists, `-a` renders
the file's frame range with `-s`/`-e`/`-j` overriding its start, end and step, as Blender's
own flags do; `#` in an output name is the frame number, an output without an extension gets the
format's (`-F`, else the file's Output format). *Overwrite* off skips frames whose file exists
and *Placeholders* on claims a frame with an empty file first (the file's settings, or
`--overwrite` / `--placeholders`): several machines then share one output folder, every frame
rendered once.

Files (gistyle_addon.outputs): `-o` and `--also` paths starting with `//` are relative to the
.blend's folder, as in Blender; missing folders are made. Every output of a frame is written into
a hidden temporary file beside it, re-read with OpenImageIO (header, size, every pixel), and only
then renamed over the target, all of the frame's outputs together: a failed, full-disk or
interrupted render leaves the old files as they were and no partial file (the frames already
done stay). The input (compared by device and inode, so hard links and other spellings count)
and its .blend1 backups are never an output.

Lines for render managers, as Blender prints them: the engine's stats (`Fra:N Mem:… | Sample
12/64`, gistyle_addon.stats), then per frame `Saved: 'PATH'` for each file once it is in place,
`Time: MM:SS.cc (Saving: MM:SS.cc)`, or `skipping existing frame "PATH"`.

Errors, exit status and the exit itself: gistyle_addon.command (0 written, 1 render or write
error, 2 bad arguments or file, 130 Ctrl-C, 143 SIGTERM; the process always ends).

Once the extension is installed in Blender the same render is `blender -b FILE.blend -E GISTYLE -f 1`.
"""
from __future__ import annotations

import os
import time

from native import methods
from native.settings import SPECS

from . import command, frames
from .command import FAILED, CommandError, Parser, boolean, check_interrupted, bpy_message, check_range, \
    finite_float, interruptible, run, set_checked, signals_held
from .frames import EXTENSIONS, FORMATS, FrameError
from .outputs import Outputs, blend_relative
from .stats import timecode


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
    p.add_argument("-o", "--output", "--render-output", dest="output", required=True,
                   help="output image; the extension picks the format (" + ", ".join(FORMATS) + "), a name "
                        "without one gets the format's (-F, else the file's); the last run of # is the frame "
                        "number (//render_####); a leading // is the .blend's folder")
    p.add_argument("-F", "--render-format", choices=tuple(EXTENSIONS), metavar="FORMAT",
                   help="image format of an output named without an extension (Blender's names: "
                        + ", ".join(EXTENSIONS) + "; default: the file's Output format)")
    p.add_argument("-b", "--background", action="store_true",
                   help="Blender's flag, accepted so that Blender's command lines run: the command always "
                        "renders in the background")
    p.add_argument("-y", "--enable-autoexec", action="store_true",
                   help="let the file's Python scripts and drivers run (Blender's -y)")
    p.add_argument("-E", "--engine", choices=("GISTYLE",),
                   help="render engine (Blender's -E): the command renders with GI Stylise, GISTYLE")
    p.add_argument("-x", "--use-extension", type=boolean, default=True, metavar="1|0",
                   help="Blender's -x: 1 (default) adds the format's extension to an output named without "
                        "one, 0 writes the name as given")
    p.add_argument("--scene", help="scene to render (default: the file's active scene)")
    p.add_argument("--frame", type=int, help="frame to render (default: the file's current frame)")
    p.add_argument("--frames", "-f", "--render-frame", dest="frames", metavar="LIST",
                   help="frames to render: N, A-B or A..B (inclusive), A-B:STEP, comma-separated "
                        "(1-250, 1-250:5, 1,3,10..12)")
    p.add_argument("-a", "--render-anim", action="store_true",
                   help="render the file's frame range (Start..End by Step), with -s/-e/-j overriding them")
    p.add_argument("-s", "--frame-start", type=int, metavar="N", help="first frame of the animation (implies -a)")
    p.add_argument("-e", "--frame-end", type=int, metavar="N", help="last frame of the animation (implies -a)")
    p.add_argument("-j", "--frame-jump", type=int, metavar="N", help="frame step of the animation (implies -a)")
    p.add_argument("--overwrite", type=boolean, metavar="on|off",
                   help="off: skip a frame whose output file exists (default: the file's Output > Overwrite)")
    p.add_argument("--placeholders", type=boolean, metavar="on|off",
                   help="on: claim each frame with an empty output file before rendering it, so several "
                        "machines can share one output folder (default: the file's Output > Placeholders)")
    p.add_argument("--persistent-data", type=boolean, metavar="on|off",
                   help="keep the exported scene between frames and read again only what changed (Blender's "
                        "Performance > Persistent Data; default: on for several frames, else the file's)")
    p.add_argument("--animated-seed", type=boolean, metavar="on|off",
                   help="on: the seed follows the frame (Cycles' animated seed); off: every frame uses --seed "
                        "(default: the file's setting)")
    p.add_argument("--width", type=int, help="output width in pixels (sets the percentage to 100)")
    p.add_argument("--height", type=int, help="output height in pixels (sets the percentage to 100)")
    p.add_argument("--percentage", type=int, help="resolution percentage")
    p.add_argument("--also", action="append", default=[], metavar="PATH",
                   help="also write the same render to PATH (repeatable; format from the extension, "
                        "e.g. a PNG preview beside the EXR; # is the frame number as in -o)")
    p.add_argument("--cluster", metavar="ADDRESS",
                   help="render each frame over the Dask cluster whose scheduler is at ADDRESS "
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
        names = [_flag(spec.name)] + (["-t"] if spec.name == "threads" else [])   # Blender's -t
        p.add_argument(*names, help=help_text.replace("%", "%%"), **kw)
    return p


def _animation_flags(args) -> bool:
    return args.render_anim or any(v is not None for v in (args.frame_start, args.frame_end, args.frame_jump))


def _check_args(args) -> None:
    for path in args.also:
        if frames.known_format(path) is None:
            ext = os.path.splitext(path)[1].lower()
            raise CommandError(f"unknown output extension {ext!r} of {path} (use one of {', '.join(FORMATS)})")
    ext = os.path.splitext(args.output)[1].lower()
    if ext and frames.known_format(args.output) is None and not frames.has_frame_field(ext):
        raise CommandError(f"unknown output extension {ext!r} of {args.output} (use one of {', '.join(FORMATS)}, "
                           "or no extension and -F FORMAT)")
    named = frames.known_format(args.output)
    if named is not None and args.render_format is not None and \
            EXTENSIONS[args.render_format] != EXTENSIONS[named]:
        raise CommandError(f"-F {args.render_format} contradicts the extension of {args.output}")
    fmt = args.render_format or named
    if args.multilayer and fmt is not None and not fmt.startswith("OPEN_EXR"):
        raise CommandError("--multilayer needs an .exr output")
    given = [f for f, v in (("--frame", args.frame is not None), ("--frames", args.frames is not None),
                            ("-a/-s/-e/-j", _animation_flags(args))) if v]
    if len(given) > 1:
        raise CommandError(f"{' and '.join(given)} both say which frames to render: give one of them")
    if args.frames is not None:
        try:
            args.frame_list = frames.parse_frames(args.frames)
        except FrameError as e:
            raise CommandError(f"--frames: {e}") from None
    else:
        args.frame_list = None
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
    for flag, v in (("-s", args.frame_start), ("-e", args.frame_end)):
        check_range(bpy.types.Scene, "frame_current", v, flag)


def configure(scene, args) -> None:
    """Apply the command line to `scene`: engine, settings, resolution, seed rule, output rules.
    A value Blender does not hold as given is a CommandError (nothing is clamped unseen)."""
    scene.render.engine = "GISTYLE"
    props = scene.gistyle
    for spec in SPECS:
        v = getattr(args, "setting_" + spec.name)
        if v is not None:
            set_checked(props, spec.name, v, _flag(spec.name))
    if args.cluster is not None:
        props.cluster = args.cluster
    if args.animated_seed is not None:
        props.use_animated_seed = args.animated_seed
    r = scene.render
    if args.width is not None or args.height is not None:
        r.resolution_percentage = 100
    for name, prop in RESOLUTION:
        if getattr(args, name) is not None:
            set_checked(r, prop, getattr(args, name), "--" + name)
    if args.overwrite is not None:
        r.use_overwrite = args.overwrite
    if args.placeholders is not None:
        r.use_placeholder = args.placeholders


def frames_to_render(scene, args) -> tuple:
    """(frames in order, animation: several frames were asked for) from the command line and the
    file's frame range (Blender's -a, -s, -e, -j and -f)."""
    if args.frame_list is not None:
        return args.frame_list, len(args.frame_list) > 1
    if _animation_flags(args):
        start = scene.frame_start if args.frame_start is None else args.frame_start
        end = scene.frame_end if args.frame_end is None else args.frame_end
        jump = scene.frame_step if args.frame_jump is None else args.frame_jump
        try:
            return frames.frame_range(start, end, jump), True
        except FrameError as e:
            raise CommandError(f"the animation's frames (-a, -s {start}, -e {end}, -j {jump}): {e}") from None
    return [scene.frame_current if args.frame is None else args.frame], False


def output_format(scene, args) -> str:
    """Blender image format of the main output: its extension, -F, or the file's Output format."""
    fmt = frames.known_format(args.output) or args.render_format
    if fmt is None:
        fmt = scene.render.image_settings.file_format
        if fmt not in EXTENSIONS:
            raise CommandError(f"{args.output} has no extension and the file's output format is {fmt}, which "
                               f"the command does not write: add an extension or -F ({', '.join(EXTENSIONS)})")
    if fmt == "OPEN_EXR" and args.multilayer:
        fmt = "OPEN_EXR_MULTILAYER"
    if args.multilayer and not fmt.startswith("OPEN_EXR"):
        raise CommandError("--multilayer needs an .exr output")
    return fmt


def frame_outputs(args, fmt: str, frame: int, animation: bool) -> list:
    """[(shown, absolute path)] of one frame's files: the main output first, then --also."""
    out = []
    for i, pattern in enumerate([args.output] + args.also):
        shown = frames.frame_path(pattern, frame, animation)
        if i == 0 and args.use_extension:
            shown = frames.with_extension(shown, fmt)
        out.append((shown, blend_relative(shown, args.file)))
    return out


def set_format(im, file_format: str) -> None:
    """Image settings for writing `file_format` (a Blender image format name)."""
    if file_format.startswith("OPEN_EXR"):
        im.file_format = file_format
        im.color_depth = "32"   # full float: the file holds exactly the engine's pixels
        im.exr_codec = "ZIP"    # lossless
        im.color_mode = "RGBA"
    else:
        im.file_format = file_format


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


def _early_check(args, protect) -> None:
    """Refuse an output that cannot be written before Blender loads the file, when its name does
    not depend on the file (a known extension or -F, a frame given or no # in the name)."""
    fmt = frames.known_format(args.output) or args.render_format
    if fmt is None:
        return
    if args.frame_list is not None:
        frame, animation = args.frame_list[0], len(args.frame_list) > 1
    elif args.frame is not None:
        frame, animation = args.frame, False
    elif _animation_flags(args) or any(frames.has_frame_field(p) for p in [args.output] + args.also):
        return
    else:
        frame, animation = 0, False
    probe = Outputs(protect=protect)
    try:
        for shown, path in frame_outputs(args, fmt, frame, animation):
            probe.add(path, shown)
    finally:
        probe.discard()


def main(argv=None) -> int:
    """The command; returns the exit status or raises CommandError (see gistyle_addon.command)."""
    args = build_parser().parse_args(argv)
    _check_args(args)
    _check_input(args.file)
    protect = [os.path.abspath(args.file)]
    _early_check(args, protect)
    import bpy
    check_interrupted()
    _check_ranges(args, bpy)
    if args.enable_autoexec:
        bpy.context.preferences.filepaths.use_scripts_auto_execute = True
    try:
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.file))
    except RuntimeError as e:
        check_interrupted()
        raise CommandError(f"cannot open {args.file}: {bpy_message(e)}") from None
    check_interrupted()
    import gistyle_addon
    gistyle_addon.register()
    try:
        return _render(bpy, args, protect)
    finally:
        # A class left registered makes the bpy module hang at interpreter exit.
        gistyle_addon.unregister()


def _render(bpy, args, protect) -> int:
    scene = bpy.data.scenes.get(args.scene) if args.scene else bpy.context.scene
    if scene is None:
        names = ", ".join(s.name for s in bpy.data.scenes)
        raise CommandError(f"no scene named {args.scene!r} (scenes: {names})")
    try:
        configure(scene, args)
    except (TypeError, ValueError, AttributeError) as e:
        raise CommandError(f"bad setting: {e}") from None
    todo, animation = frames_to_render(scene, args)
    if args.persistent_data is not None or animation:
        scene.render.use_persistent_data = animation if args.persistent_data is None else args.persistent_data
    fmt = output_format(scene, args)
    expect = final_size(scene)
    size = f" at {expect[0]}x{expect[1]}" if expect else ""
    which = f"frame {todo[0]}" if len(todo) == 1 else f"{len(todo)} frames ({todo[0]}..{todo[-1]})"
    print(f"gistyle: rendering {args.file} scene {scene.name!r} {which}{size} with {scene.gistyle.method}",
          flush=True)
    from . import engine
    test_break = engine._test_break
    # A signal that lands in C code or in Blender's own Python is seen at the engine's next
    # stop check, like Esc.
    engine._test_break = lambda e: bool(command.received) or test_break(e)
    written, skipped = [], []
    try:
        for frame in todo:
            try:
                done = _render_frame(bpy, scene, args, protect, fmt, frame, animation, expect)
            except KeyboardInterrupt:
                if not written:
                    raise
                raise CommandError(f"interrupted at frame {frame}: {_listed(written)} written, frame {frame} "
                                   "not", command.interrupted_code()) from None
            except CommandError as e:
                if written:
                    e.args = (f"frame {frame}: {e.args[0]} ({_listed(written)} written before it)",)
                elif animation:
                    e.args = (f"frame {frame}: {e.args[0]}",)
                raise
            (written if done else skipped).append(frame)
    finally:
        engine._test_break = test_break
    if animation:
        print(f"gistyle: {len(written)} frames written, {len(skipped)} skipped (files existing or claimed)",
              flush=True)
    return 0


def _listed(fs) -> str:
    return f"frame {fs[0]}" if len(fs) == 1 else f"{len(fs)} frames ({fs[0]}..{fs[-1]})"


def _skip_message(path: str) -> None:
    print(f'skipping existing frame "{path}"', flush=True)      # Blender's words (farm managers read them)


def _render_frame(bpy, scene, args, protect, fmt, frame, animation, expect) -> bool:
    """Render and write one frame; False when it was skipped (Overwrite off, or claimed elsewhere)."""
    check_interrupted()
    paths = frame_outputs(args, fmt, frame, animation)
    main = paths[0][1]
    r = scene.render
    if not r.use_overwrite and os.path.lexists(main):
        _skip_message(main)
        return False
    outputs = Outputs(protect=protect)
    claimed = None
    try:
        temps = [outputs.add(path, shown, suffix=EXTENSIONS[fmt] if i == 0 else None)
                 for i, (shown, path) in enumerate(paths)]
        if r.use_placeholder:
            claimed = frames.claim(main)
            if claimed is None and not r.use_overwrite:      # another machine took it meanwhile
                _skip_message(main)
                return False
        scene.frame_set(frame)
        if scene.frame_current != frame:
            raise CommandError(f"frame {frame} was not accepted (Blender holds {scene.frame_current})")
        t0 = time.perf_counter()
        try:
            with interruptible():
                bpy.ops.render.render(write_still=False, scene=scene.name)
        except RuntimeError as e:
            check_interrupted()
            raise CommandError(bpy_message(e), FAILED) from None
        check_interrupted()
        t_render = time.perf_counter() - t0
        t1 = time.perf_counter()
        image = bpy.data.images["Render Result"]
        size = expect
        for i, ((shown, _path), temp) in enumerate(zip(paths, temps)):
            set_format(scene.render.image_settings, fmt if i == 0 else FORMATS[os.path.splitext(temp)[1].lower()])
            try:
                image.save_render(temp, scene=scene)
            except RuntimeError as e:
                raise CommandError(f"writing {shown} failed: {bpy_message(e)}", FAILED) from None
            check_interrupted()
            size = _check_written(temp, shown, size if i else expect)
        set_format(scene.render.image_settings, fmt)
        with signals_held():
            outputs.commit()
            claimed = None                       # the placeholder is now the frame's file
            for _shown, path in paths:
                print(f"Saved: '{path}'", flush=True)
            print(f"Time: {timecode(t_render)} (Saving: {timecode(time.perf_counter() - t1)})", flush=True)
        w, h = size
        print(f"gistyle: wrote {main} ({w}x{h}, {scene.gistyle.method}, {t_render:.2f} s)", flush=True)
        return True
    finally:
        outputs.discard()
        frames.release(main, claimed)


if __name__ == "__main__":
    run(main)
