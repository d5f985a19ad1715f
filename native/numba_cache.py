"""numba's on-disk cache kept consistent with the sources it was compiled from.

    check_cache(folder, stems, sources, name)

numba only checks the file that holds a cached function, not the files of the functions it
calls (their code is compiled into the caller's cache entry), so a package keeps a hash of every
source its kernels compile and drops its cache files when the hash changes.
"""
from __future__ import annotations

import glob
import hashlib
import os
import sys

import numba


def check_cache(folder: str, stems, sources, name: str) -> None:
    """Drop this Python's in-tree numba cache of the modules `stems` of `folder` when any file of
    `sources` (paths relative to folder) or numba changed. numba names its cache files per Python
    (`name-line.py311.nbi`, `.py313.1.nbc`): each Python keeps its own stamp and its own files, so
    two interpreters sharing the checkout (the bpy 4.5 and 5.2 venvs) do not drop each other's
    cache."""
    try:
        tag = f"py{sys.version_info[0]}{sys.version_info[1]}"
        h = hashlib.sha256(numba.__version__.encode())
        for src in sources:
            with open(os.path.join(folder, src), "rb") as f:
                h.update(f.read())
        digest = h.hexdigest()
        cache = os.path.join(folder, "__pycache__")
        stamp = os.path.join(cache, f"{name}.{tag}.sha256")
        old = None
        if os.path.exists(stamp):
            with open(stamp) as f:
                old = f.read().strip()
        if old != digest:
            for stem in stems:
                for p in glob.glob(os.path.join(cache, f"{stem}.*.{tag}.nbi")) + \
                        glob.glob(os.path.join(cache, f"{stem}.*.{tag}.*.nbc")):
                    try:
                        os.remove(p)
                    except OSError:
                        pass
            os.makedirs(cache, exist_ok=True)
            with open(stamp, "w") as f:
                f.write(digest + "\n")
    except OSError:                                   # read-only install: numba's own checks only
        pass
