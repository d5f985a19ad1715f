"""Output files written atomically, without ever touching the input.

    outs = Outputs(protect=[blend])         # the input: by device and inode, not by name
    tmp = outs.add(path)                    # checks path, makes its folder, reserves a temporary file
    ... write tmp (Blender), check it ...
    outs.commit()                           # rename every temporary over its target
    outs.discard()                          # (always, in a finally) removes what was not committed

A path starting with `//` is relative to the .blend's folder, as in Blender (`blend_relative`).
Symbolic links are followed: the file they name is replaced, the link stays. Each temporary is a
hidden file beside its target (same filesystem, so the rename is atomic) with the target's
extension; until `commit` the target is untouched, so a failed or interrupted write leaves the
old file (or no file) and no partial one. Folders `add` created are removed again by `discard`
if they are still empty.
"""
from __future__ import annotations

import os
import stat
import tempfile

from .command import CommandError


def blend_relative(path: str, blend: str) -> str:
    """Absolute path of `path`; a leading `//` means the folder of `blend` (Blender's convention)."""
    if path.startswith("//"):
        return os.path.join(os.path.dirname(os.path.abspath(blend)), path[2:])
    return os.path.abspath(path)


def identity(path: str):
    """(device, inode) of the file `path` names (links followed), or None if there is none."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino)


def _umask_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


class _Staged:
    def __init__(self, path: str, target: str, temp: str, mode: int):
        self.path, self.target, self.temp, self.mode = path, target, temp, mode


class Outputs:
    """The outputs of one command run; see the module docstring."""

    def __init__(self, protect=()):
        # The input and Blender's backups of it (FILE.blend1, ...): never an output.
        self._protected = {}
        for p in protect:
            for q in [p] + [p + str(i) for i in range(1, 33)]:
                ident = identity(q)
                if ident is not None:
                    what = f"the input file {p}" if q == p else f"{q}, a backup of the input"
                    self._protected.setdefault(ident, what)
        self._staged: list[_Staged] = []
        self._made_dirs: list[str] = []

    # -- before writing --------------------------------------------------------------------------
    def add(self, path: str, shown: str | None = None, suffix: str | None = None) -> str:
        """Check `path` (absolute, `//` already resolved) and reserve its temporary file, which
        ends in `suffix` (default: the target's extension; writers pick formats by it)."""
        shown = shown or path
        target = os.path.realpath(path)
        for s in self._staged:
            if s.target == target:
                raise CommandError(f"{shown} is named twice as an output")
        folder = os.path.dirname(target)
        self._make_folder(folder, shown)
        mode = _umask_mode()
        try:
            st = os.stat(target)
        except FileNotFoundError:
            st = None
        except OSError as e:
            raise CommandError(f"cannot write {shown}: {e.strerror}") from None
        if st is not None:
            if stat.S_ISDIR(st.st_mode):
                raise CommandError(f"cannot write {shown}: it is a folder")
            if not stat.S_ISREG(st.st_mode):
                raise CommandError(f"cannot write {shown}: it is not a regular file")
            what = self._protected.get((st.st_dev, st.st_ino))
            if what is not None:
                raise CommandError(f"refusing to write {shown}: it is {what} (the same file on disk)")
            mode = stat.S_IMODE(st.st_mode)
        name, ext = os.path.splitext(os.path.basename(target))
        try:  # the name shortened: a target name near the 255-byte limit still gets a temporary
            fd, temp = tempfile.mkstemp(prefix=f".{name[:64]}{ext}.", suffix=f".part{suffix or ext}",
                                        dir=folder)
            os.close(fd)
        except OSError as e:
            raise CommandError(f"cannot write {shown}: {e.strerror} ({folder})") from None
        self._staged.append(_Staged(path, target, temp, mode))
        return temp

    def _make_folder(self, folder: str, shown: str) -> None:
        missing = []
        d = folder
        while not os.path.isdir(d):
            if os.path.lexists(d):
                raise CommandError(f"cannot write {shown}: {d} is a file, not a folder")
            missing.append(d)
            parent = os.path.dirname(d)
            if parent == d:
                break
            d = parent
        for d in reversed(missing):
            try:
                os.mkdir(d)
            except FileExistsError:
                if os.path.isdir(d):
                    continue                    # another process sharing the folder made it first
                raise CommandError(f"cannot write {shown}: {d} is a file, not a folder") from None
            except OSError as e:
                raise CommandError(f"cannot write {shown}: cannot create the folder {d}: "
                                   f"{e.strerror}") from None
            self._made_dirs.append(d)

    # -- after writing ---------------------------------------------------------------------------
    def commit(self) -> list[str]:
        """Rename every temporary over its target; returns the targets as the user named them."""
        done = []
        for s in self._staged:
            try:
                with open(s.temp, "rb+") as f:
                    os.fsync(f.fileno())
                os.chmod(s.temp, s.mode)
                os.replace(s.temp, s.target)
            except OSError as e:
                raise CommandError(f"cannot write {s.path}: {e.strerror}", 1) from None
            s.temp = None
            done.append(s.path)
        for folder in {os.path.dirname(s.target) for s in self._staged}:
            try:
                fd = os.open(folder, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
            except OSError:  # some filesystems cannot fsync a folder; the rename is done
                pass
        self._made_dirs = []
        return done

    def discard(self) -> None:
        """Remove the temporaries not committed and the folders made for them (if empty)."""
        for s in self._staged:
            if s.temp is not None:
                try:
                    os.remove(s.temp)
                except FileNotFoundError:
                    pass
                s.temp = None
        for d in reversed(self._made_dirs):
            try:
                os.rmdir(d)
            except OSError:
                break
        self._made_dirs = []
