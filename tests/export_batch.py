"""Export several .blend files to scene files (.npz) in one bpy process.

    export_files([(blend, out), ...], "--width", "48", "--height", "48")

Each pair is what `python -m gistyle_addon.export.to_file BLEND OUT [flags]` makes (its `main`
per pair, the flags shared), in one subprocess: one start of bpy instead of one per file.
Returns the exporter's messages (its stderr: warnings name their material); raises RuntimeError
with them when any export fails.
"""
from __future__ import annotations

import os
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
# argv: the number of shared flags, the flags, then BLEND OUT pairs.
_CODE = ("import sys\nfrom gistyle_addon.command import run\nfrom gistyle_addon.export.to_file import main\n"
         "def body(a):\n    k = int(a[0]); flags, rest = a[1:1 + k], a[1 + k:]\n"
         "    return max(main([b, o] + flags) for b, o in zip(rest[::2], rest[1::2]))\n"
         "run(body, sys.argv[1:])\n")


def export_files(pairs, *flags, timeout=600) -> str:
    """Export every (blend, out) of `pairs` with to_file's `flags`, in one process; returns its
    output (the exporter's "gistyle: warning: ..." lines)."""
    pairs = [(os.fspath(b), os.fspath(o)) for b, o in pairs]
    if not pairs:
        return ""
    proc = subprocess.run([sys.executable, "-c", _CODE, str(len(flags)), *map(str, flags)]
                          + [a for pair in pairs for a in pair], cwd=REPO, capture_output=True, text=True,
                          timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"export of {[b for b, _ in pairs]} failed (exit {proc.returncode}):\n"
                           f"{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")
    return proc.stdout + proc.stderr
