"""Frames of a headless render and the files they go to, as Blender names them (no bpy here).

    parse_frames("1-250:5")            -> FrameSpec(1, 250, 5) ranges; "1,3,10..12" a list
    frame_path("//render_####", 7)      -> "//render_0007"   (the last run of # is the frame)
    with_extension(path, "OPEN_EXR")    -> path + ".exr" unless it already names a known format
    claim(path) / release(path, claim)  -> Blender's Placeholders: an empty file marks a frame taken

Blender's conventions (`blender -b FILE -o //render_#### -s 1 -e 250 -j 5 -a`, `-f 1,3,5..10`):
a frame range is inclusive and its step is the frame jump; in an output path the last run of `#`
becomes the frame number zero-padded to as many digits as there are `#` (a negative frame keeps
its sign before the digits, as C's `%.*d` prints it); an animation whose path has no `#` gets
four digits. Blender appends them after the whole name, extension included (`out.exr0001.exr`);
here they go before a known extension (`out0001.exr`), the name a user expects. With
*Overwrite* off a frame whose file exists is skipped; with *Placeholders* on an empty file is
created before the frame renders, so another machine rendering the same range into the same
folder skips it. Blender creates the placeholder only if it does not exist (a race between two
machines); `claim` creates it with O_CREAT | O_EXCL, so of two machines exactly one gets a frame.
"""
from __future__ import annotations

import os
import re

# Blender's image formats the headless command writes -> the file extension Blender gives them.
EXTENSIONS = {"OPEN_EXR": ".exr", "OPEN_EXR_MULTILAYER": ".exr", "PNG": ".png", "TIFF": ".tif", "JPEG": ".jpg"}
# Output file extension -> Blender image format (what an extension in -o picks).
FORMATS = {".exr": "OPEN_EXR", ".png": "PNG", ".tif": "TIFF", ".tiff": "TIFF", ".jpg": "JPEG", ".jpeg": "JPEG"}
FRAME_LIMIT = 1048574          # Blender's MAXFRAME
MAX_FRAMES = 1 << 20           # frames one command may be given


class FrameError(ValueError):
    """A frame list or output pattern the user must correct; the message names it."""


_ITEM = re.compile(r"^(-?\d+)(?:(?:-|\.\.)(-?\d+))?(?::(\d+))?$")


def parse_frames(text: str) -> list:
    """Frames of a frame list: comma-separated items `N`, `A-B` or `A..B` (inclusive, Blender's
    `-f` writes `..`) with an optional `:STEP` (Blender's frame jump, `-j`). In the order given,
    each frame once."""
    out, seen = [], set()
    for item in str(text).replace(" ", "").split(","):
        m = _ITEM.match(item)
        if not m:
            raise FrameError(f"bad frame list {text!r}: {item!r} is not N, A-B, A..B or A-B:STEP")
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) is not None else a
        step = int(m.group(3)) if m.group(3) is not None else 1
        if step >= 1 and b >= a and (b - a) // step + 1 + len(out) > MAX_FRAMES:
            raise FrameError(f"bad frame list {text!r}: more than {MAX_FRAMES} frames")
        try:
            fs = frame_range(a, b, step)
        except FrameError as e:
            raise FrameError(f"bad frame list {text!r}: {e}") from None
        for f in fs:
            if f not in seen:
                seen.add(f)
                out.append(f)
    return out


def frame_range(start: int, end: int, step: int) -> list:
    """Blender's animation frames: start, start + step, ... up to end (inclusive)."""
    if step < 1:
        raise FrameError(f"the frame step must be at least 1, not {step}")
    if end < start:
        raise FrameError(f"the range {start}..{end} ends before it starts: no frame to render")
    for f in (start, end):
        if abs(f) > FRAME_LIMIT:
            raise FrameError(f"frame {f} is outside Blender's range [-{FRAME_LIMIT}, {FRAME_LIMIT}]")
    return list(range(start, end + 1, step))


_HASHES = re.compile(r"#+")


def has_frame_field(path: str) -> bool:
    return "#" in os.path.basename(path)


def frame_path(path: str, frame: int, animation: bool) -> str:
    """`path` for `frame`: its file name's last run of `#` replaced by the zero-padded frame; with
    no `#`, an animation gets four digits before a known extension (a single frame keeps the path)."""
    folder, name = os.path.split(path)
    runs = list(_HASHES.finditer(name))
    if runs:
        m = runs[-1]
        name = name[:m.start()] + _padded(frame, m.end() - m.start()) + name[m.end():]
    elif animation:
        stem, ext = os.path.splitext(name)
        if ext.lower() not in FORMATS:
            stem, ext = name, ""
        name = stem + _padded(frame, 4) + ext
    return os.path.join(folder, name) if folder else name


def _padded(frame: int, width: int) -> str:
    """C's `%.*d`: at least `width` digits, the sign before them."""
    return ("-" if frame < 0 else "") + str(abs(frame)).zfill(width)


def known_format(path: str):
    """The format the extension of `path` names, or None when it has none we know."""
    return FORMATS.get(os.path.splitext(path)[1].lower())


def with_extension(path: str, file_format: str) -> str:
    """`path` with the extension of `file_format` appended unless it already ends in one of ours."""
    if known_format(path) is not None:
        return path
    return path + EXTENSIONS[file_format]


# -- Placeholders ---------------------------------------------------------------------------------
def claim(path: str):
    """Create the empty placeholder `path` if no file is there: its (device, inode), or None when
    a file (another machine's frame, or its placeholder) already exists."""
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except FileExistsError:
        return None
    try:
        st = os.fstat(fd)
    finally:
        os.close(fd)
    return (st.st_dev, st.st_ino)


def release(path: str, ident) -> None:
    """Remove the placeholder `claim` made if it is still that empty file (a frame that failed
    or was interrupted is free again; a file written over it is never touched)."""
    if ident is None:
        return
    try:
        st = os.stat(path)
    except OSError:
        return
    if (st.st_dev, st.st_ino) == ident and st.st_size == 0:
        try:
            os.remove(path)
        except OSError:
            pass
