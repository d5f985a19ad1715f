"""The shared shape of GI Stylise's commands (`render`, `export.to_file`): errors, signals, exit.

Every refusal is one line on stderr, `gistyle: error: <message>`, and an exit status:

    0    done                            2    bad arguments, unreadable input, unwritable output
    1    the render (or export) failed   128 + N  interrupted by signal N: 130 SIGINT (Ctrl-C),
                                              143 SIGTERM, 129 SIGHUP

`run(body, argv)` calls `body(argv) -> status`, turns a `CommandError` (or anything else that
escapes) into that one line, flushes stdout and stderr and leaves through `os._exit`: the bpy
module's exit handlers can deadlock (a .blend with a Python driver does it), and a farm job must
end. SIGINT, SIGTERM and SIGHUP are recorded (`received`); inside `interruptible()` (the render,
whose engine stops on KeyboardInterrupt) the first one also raises KeyboardInterrupt. Elsewhere
it does not: a KeyboardInterrupt inside Blender's own Python (loading a file, registering its
add-ons) leaves Blender half set up, which can crash it, so the command looks at `received` at
its next step instead (`check_interrupted`). `signals_held()` holds them off while a frame's
outputs are renamed into place and reported.
"""
from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import struct
import sys

USAGE, FAILED = 2, 1


class CommandError(Exception):
    """A refusal or failure the user is told about in one line; `code` is the exit status."""

    def __init__(self, message: str, code: int = USAGE):
        super().__init__(message)
        self.code = code


class Parser(argparse.ArgumentParser):
    """argparse whose errors are CommandErrors (one `gistyle: error:` line, status 2)."""

    def error(self, message):
        raise CommandError(f"{message} (see --help)", USAGE)


def finite_float(text: str) -> float:
    """argparse type: a float that is neither NaN nor infinite."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid number: {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return v


_TRUE, _FALSE = ("1", "true", "yes", "on"), ("0", "false", "no", "off")


def boolean(text: str) -> bool:
    """argparse type: on/off words; anything else is refused rather than read as False."""
    t = text.strip().lower()
    if t in _TRUE:
        return True
    if t in _FALSE:
        return False
    raise argparse.ArgumentTypeError(f"invalid boolean {text!r} (use one of {', '.join(_TRUE + _FALSE)})")


def bpy_message(e: BaseException) -> str:
    """bpy operator errors read 'Error: <report>\\n': keep the report, on one line."""
    lines = [ln.strip() for ln in str(e).strip().splitlines() if ln.strip()]
    lines = [ln[len("Error: "):] if ln.startswith("Error: ") else ln for ln in lines]
    return " ".join(lines) or type(e).__name__


# -- Blender properties: refuse what Blender would clamp -------------------------------------------
def check_range(rna_type, prop: str, value, flag: str) -> None:
    """CommandError if `value` is outside the hard range of property `prop` of `rna_type`
    (a bpy.types class); Blender would clamp it without a word."""
    rna = rna_type.bl_rna.properties[prop]
    if value is not None and not rna.hard_min <= value <= rna.hard_max:
        raise CommandError(f"{flag} {value} is outside Blender's range [{rna.hard_min}, {rna.hard_max}]")


def set_checked(owner, prop: str, value, flag: str) -> None:
    """owner.prop = value, then CommandError if Blender holds something else (float properties
    are float32: compared at that precision)."""
    setattr(owner, prop, value)
    got = getattr(owner, prop)
    if isinstance(value, float) or isinstance(got, float):
        same = struct.pack("<f", float(got)) == struct.pack("<f", float(value))
    else:
        same = got == value
    if not same:
        raise CommandError(f"{flag} {value} was not accepted (Blender holds {got})")


# -- signals -------------------------------------------------------------------------------------
_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
received: list = []  # signal numbers seen, in order
_raising = [False]


def _on_signal(signum, _frame):
    received.append(signum)
    if _raising[0] and len(received) == 1:
        raise KeyboardInterrupt


@contextlib.contextmanager
def interruptible():
    """The first SIGINT/SIGTERM/SIGHUP raises KeyboardInterrupt within this block."""
    check_interrupted()
    _raising[0] = True
    try:
        yield
    finally:
        _raising[0] = False


def interrupted_code() -> int:
    return 128 + int(received[0]) if received else 128 + int(signal.SIGINT)


def check_interrupted() -> None:
    """Raise KeyboardInterrupt if a signal arrived while C code (Blender) swallowed it."""
    if received:
        raise KeyboardInterrupt


@contextlib.contextmanager
def signals_held():
    """SIGINT/SIGTERM/SIGHUP stay pending inside this block (a frame's files are renamed into
    place and reported whole); one that arrived meanwhile is handled on leaving it, and one that
    arrived before the block still counts."""
    check_interrupted()
    signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)


def error(message: str) -> None:
    print(f"gistyle: error: {' '.join(str(message).split())}", file=sys.stderr, flush=True)


def _status(body, argv) -> int:
    try:
        for s in _SIGNALS:
            signal.signal(s, _on_signal)
        return int(body(argv))
    except CommandError as e:
        error(str(e))
        return e.code
    except KeyboardInterrupt:
        error("interrupted (nothing was written)")
        return interrupted_code()
    except SystemExit as e:  # --help
        return e.code if isinstance(e.code, int) else USAGE
    except Exception as e:  # a bug: still one line, still an exit
        error(f"unexpected {type(e).__name__}: {e}")
        return FAILED


def run(body, argv=None) -> None:
    """Run `body(argv)` as a command and leave the process with its status (never returns)."""
    code = FAILED
    try:
        code = _status(body, argv)
    except BaseException:  # a second signal during the message: keep the status, still exit
        code = interrupted_code() if received else FAILED
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:  # a closed pipe cannot stop the exit
                pass
        os._exit(code)
