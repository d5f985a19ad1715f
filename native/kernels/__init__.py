"""numba kernels of the renderer: the one implementation of the sampler, BSDFs, lights and the
fused path-tracing bounce (sampler.py, geom.py, bsdf.py, lights.py, path.py), run over threads by
sched.py (serial nogil loops over chunks claimed from an atomic counter).

Every kernel is compiled with cache=True (numba's on-disk cache, __pycache__ next to these files or
numba's user-wide cache). numba only checks the file that holds a cached function, not the files of
the functions it inlines, so a hash of all the kernel sources is kept next to the cache and a
change of any kernel file drops the whole cache (`_check_cache`).

    set_threads(n)        threads that run the kernels (0: one per core; sched.py)

The warm-up that compiles them all once per process is native/integrators/warmup.py (it runs the
integrators' own entry points, which live above these kernels).
"""
from __future__ import annotations

import glob
import hashlib
import os
import sys

import numba

_DIR = os.path.dirname(os.path.abspath(__file__))
_SOURCES = ("sched.py", "geom.py", "sampler.py", "bsdf.py", "lights.py", "path.py", "albedo.py")
# Sources the kernels call into from outside this package (their code is compiled into the
# callers' cache entries): a change drops the cache too.
_CALLED = ("../shading/program.py", "../shading/eval.py", "../shading/textures.py", "../shading/hit.py")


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


def _check_cache() -> None:
    check_cache(_DIR, [m[:-3] for m in _SOURCES], _SOURCES + _CALLED, "kernels")


_check_cache()

def set_threads(threads: int) -> None:
    """Run the kernels on `threads` threads (0: one per core); see sched.py."""
    from . import sched
    sched.set_threads(threads)
