"""numba kernels of the renderer: the one implementation of the sampler, BSDFs, lights and the
fused path-tracing bounce (sampler.py, geom.py, the BSDF files (bsdf.py and the lobes it layers), lights.py,
path.py), run over threads by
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
import os

from ..numba_cache import check_cache

_DIR = os.path.dirname(os.path.abspath(__file__))
# Every kernel source, so that a new kernel file is part of the cache's stamp without being listed.
_SOURCES = tuple(sorted(os.path.basename(p) for p in glob.glob(os.path.join(_DIR, "*.py"))))
# Sources the kernels call into from outside this package (their code is compiled into the
# callers' cache entries): a change drops the cache too.
_CALLED = ("../shading/program.py", "../shading/eval.py", "../shading/nodes_math.py", "../shading/textures.py",
           "../shading/hit.py")


def _check_cache() -> None:
    check_cache(_DIR, [m[:-3] for m in _SOURCES], _SOURCES + _CALLED, "kernels")


_check_cache()

def set_threads(threads: int) -> None:
    """Run the kernels on `threads` threads (0: one per core); see sched.py."""
    from . import sched
    sched.set_threads(threads)
