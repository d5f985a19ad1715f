"""The worker side of a cluster render: what runs in a `dask worker` process.

Each function here is shipped to the workers inside a task (client._task) and runs there with the
scene the client scattered: a tile of per-sample paths (render_tile), a block of FTV eye paths
(ftv_eye_tile) or a block of FTV photon passes (ftv_photon_tile). A worker builds its tracer (BVH)
once per render and keeps it for the render's other tiles (`_worker_context`, the last two
renders); `release` frees it. `identity` is what a worker answers before a render: the core's
fingerprint and its library versions (client.check_workers compares them with the client's).
"""
from __future__ import annotations

import hashlib
import os
import threading
import time
from collections import OrderedDict

import numpy as np

from .. import film as films
from ..result import Reporter
from ..settings import Settings
from .tiles import Tile

# -- the core's identity, checked on every worker -------------------------------------------------

_FINGERPRINT = None


def fingerprint() -> str:
    """SHA-1 (12 hex digits) of the core's Python sources: workers must run the same core."""
    global _FINGERPRINT
    if _FINGERPRINT is None:
        root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))   # native/
        h = hashlib.sha1()
        for d, dirs, files in sorted(os.walk(root)):
            dirs.sort()
            for name in sorted(files):
                if name.endswith(".py"):
                    p = os.path.join(d, name)
                    h.update(os.path.relpath(p, root).encode())
                    with open(p, "rb") as f:
                        h.update(f.read())
        _FINGERPRINT = h.hexdigest()[:12]
    return _FINGERPRINT


def identity() -> dict:
    """What a worker answers before a render (client.run): its core and library versions."""
    return {"fingerprint": fingerprint(), "versions": library_versions()}


def library_versions() -> dict:
    """Versions of what the image depends on besides the core's own sources."""
    import sys
    import numba
    import embreex
    return {"python": sys.version.split()[0], "numpy": np.__version__, "numba": numba.__version__,
            "embreex": getattr(embreex, "__version__", "?")}


# -- worker side ----------------------------------------------------------------------------------

TILES_RENDERED = 0                             # by this process (worker_stats)
_CONTEXTS: OrderedDict = OrderedDict()        # render key -> (path.Context, lock); the last two renders
_CONTEXTS_LOCK = threading.Lock()


_ALLOCATOR_TUNED = False


def _tune_allocator() -> None:
    """Let this worker process keep freed memory for reuse (glibc mallopt: mmap threshold 32 MiB,
    trim threshold 128 MiB). Dask's nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536
    (distributed.nanny.pre-spawn-environ), which also turns off glibc's adaptive mmap threshold, so
    every numpy temporary above 128 KiB is a fresh mapping, and fresh pages are slow here: 3 of
    FTV's photon passes (fig10, 128×96) traced in 0.15–0.24 s in a worker, 0.07–0.11 s after this
    (docs/distributed.md). Elsewhere than glibc: nothing."""
    global _ALLOCATOR_TUNED
    if _ALLOCATOR_TUNED:
        return
    _ALLOCATOR_TUNED = True
    try:
        import ctypes
        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(-3, 32 << 20)                # M_MMAP_THRESHOLD
        libc.mallopt(-1, 128 << 20)               # M_TRIM_THRESHOLD
    except (OSError, AttributeError):
        pass


def _worker_context(key, scene, settings):
    """The tracer and tables of render `key` on this worker process, built on its first tile."""
    from ..integrators import path
    with _CONTEXTS_LOCK:
        entry = _CONTEXTS.get(key)
        built = 0.0
        if entry is None:
            _tune_allocator()
            t0 = time.perf_counter()
            entry = (path.Context(scene, settings), threading.Lock())
            built = time.perf_counter() - t0
            _CONTEXTS[key] = entry
            while len(_CONTEXTS) > 2:
                _, (old, old_lock) = _CONTEXTS.popitem(last=False)
                with old_lock:
                    old.close()
        return entry[0], entry[1], built


def worker_stats() -> dict:
    """{"tiles": tiles this worker process rendered, "pid": its process id} (client.run)."""
    return {"tiles": TILES_RENDERED, "pid": os.getpid()}


def release(key) -> None:
    """Free render `key`'s tracer on this worker (run on every worker when the render ends)."""
    with _CONTEXTS_LOCK:
        entry = _CONTEXTS.pop(key, None)
    if entry is not None:
        with entry[1]:
            entry[0].close()


def render_tile(settings: Settings, key: str, tile: Tile, scene) -> dict:
    """Render one tile on a worker: {"sums": {pass: (P, 3) float64}, "counts": (P,) int64,
    "transparent": (P,) float64 (Film.transparent),
    "nan_count", "seconds" (tracing), "setup" (tracer built for this tile, s)}; P = the tile's
    pixels (rows row0..row1, all columns)."""
    global TILES_RENDERED
    from ..integrators import progressive, registry
    method = registry.per_sample(settings.method)
    ctx, lock, setup = _worker_context(key, scene, settings)
    W = scene.width
    fctx = progressive.FilmContext.of(scene, settings)
    film = films.Film(W, tile.row1 - tile.row0, passes=("Combined",) + method.passes(fctx))
    t0 = time.perf_counter()
    with lock:
        nan_count, _ = progressive.accumulate(ctx, method.estimate, film, tile.a, tile.b, p0=tile.row0 * W)
        TILES_RENDERED += 1
    return {"sums": film.sums, "counts": film.counts, "transparent": film.transparent, "nan_count": nan_count,
            "seconds": time.perf_counter() - t0, "setup": setup}


def ftv_eye_tile(settings: Settings, key: str, tile: Tile, scene) -> dict:
    """FTV's eye paths of image rows [row0, row1) on a worker: {"ppm", "pt", "emit": the
    remapping vertices found (dicts of column arrays, native.integrators.ftv), "counts" (P,),
    "nontarget" (P, 3), "transparent" (P,) (None: opaque) of the block's pixels, "nan_count",
    "seconds", "setup"}."""
    from ..integrators import ftv
    ctx, lock, setup = _worker_context(key, scene, settings)
    p0, p1 = tile.row0 * scene.width, tile.row1 * scene.width
    t0 = time.perf_counter()
    with lock:
        f = ftv._FTV(ctx, Reporter(None))
        f.eye_phase(p0, p1)
    return {"ppm": f.ppm_v, "pt": f.pt_v, "emit": f.emit_v, "counts": f.counts[p0:p1],
            "nontarget": f.nontarget[p0:p1],
            "transparent": None if f.transparent is None else f.transparent[p0:p1], "nan_count": f.nan_count, "seconds": time.perf_counter() - t0,
            "setup": setup}


def ftv_photon_tile(settings: Settings, key: str, a: int, b: int, skip_direct: bool, scene, verts) -> dict:
    """FTV's photon passes [a, b) on a worker, gathered with the probabilistic schedule into the
    photon-mapping vertices `verts` ({"p", "ngs", "obj", "r0", "deposit"}): {"sum": Σ_i Φ_i / r_i²
    (V, 3), "emitted", "seconds", "setup"}."""
    from .. import ppm
    from ..integrators import ftv
    ctx, lock, setup = _worker_context(key, scene, settings)
    t0 = time.perf_counter()
    with lock:
        ppm.set_threads(settings.threads)
        hp = ppm.HitPoints(verts["p"], verts["ngs"], verts["obj"], verts["r0"], settings.ftv_alpha, "PROBABILISTIC")
        ftv.independent_photon_passes(ctx, hp, verts["deposit"], range(a, b), settings.ftv_photons, skip_direct)
    return {"sum": hp.independent_sum, "emitted": hp.emitted, "seconds": time.perf_counter() - t0,
            "setup": setup}

