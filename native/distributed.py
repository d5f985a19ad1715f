"""One frame over many machines: `render(scene, settings, scheduler_address, progress) -> Result`.

The cluster is a dask.distributed one that the user starts with the existing programs:
`dask scheduler` on one machine, `dask worker tcp://SCHEDULER:8786 --nthreads 1` on each machine
(one task at a time per machine: the core uses all of a machine's cores itself), every worker
with the core importable (the repository on PYTHONPATH and requirements.txt installed).

Per-sample methods (PT, ACP, A1–A3, B, CEL, IMAGE: native.integrators.registry.PER_SAMPLE) are
split into tiles, each a block of sample indices [a, b) over a block of image rows. Every sample
value is a pure function of (seed, pixel, sample index) (native/sampler.py), so a tile rendered
on any worker holds exactly the sample values a one-machine render computes for it; a worker
returns its film's float64 sums and counts (native/film.py) and the client adds them. The merged
image equals a one-machine render with the same samples and seed up to the order of the float64
additions: sums of n terms differ by at most about n·2^-53 of the sum of their magnitudes, far
under the float32 rounding of the image, so the two images differ by at most one float32 ulp
(tests/test_distributed.py measures it).

Determinism: the tiling depends on the image size, the samples and `tasks` only (never on how
many workers there are), and the client adds tiles in tile order whatever order they finish in,
so the same scene, settings, seed and `tasks` give the same image on any cluster.

What goes over the network: the scene once per worker (Client.scatter with broadcast: a worker
that joins later, e.g. to replace one that died, copies it from a peer), the settings and the
tile bounds per task, and per finished tile 24 bytes per pixel and pass (float64 RGB sums) plus
8 bytes per pixel (the count). A worker builds its tracer (BVH) once per render and keeps it for
the render's other tiles (`_worker_context`). A worker that dies mid-render is replaced by the
scheduler, which gives its tiles to other workers (a tile lost three times fails the render:
distributed.scheduler.allowed-failures); the image is unchanged since a tile's samples do not
depend on where it ran.
"""
from __future__ import annotations

import copy
import dataclasses
import functools
import hashlib
import math
import operator
import os
import pickle
import threading
import time
import uuid
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from . import film as films
from .result import Reporter, Result
from .settings import Settings, SettingsError

TILE_PATHS = 1 << 20            # camera paths per tile when `tasks` is 0 (about 1 s of PT here)
MAX_TASKS = 4096
CONNECT_TIMEOUT = 5.0           # s to reach the scheduler
WORKER_TIMEOUT = 30.0           # s to wait for a first worker
POLL = 0.2                      # s between two looks at the stop request while tiles render


class ClusterError(SettingsError):
    """The cluster named by the scheduler address cannot render; the message is meant for the user."""


@dataclass(frozen=True)
class Tile:
    """Sample indices [a, b) of image rows [row0, row1)."""
    a: int
    b: int
    row0: int
    row1: int


def plan(width: int, height: int, samples: int, tasks: int = 0) -> list:
    """Tiles covering samples 0..samples of every pixel, sample-major.

    tasks: how many tiles (0: about one per TILE_PATHS camera paths). Samples are split first
    (a tile over all rows ships the fewest bytes per path); when there are more tiles than
    samples, rows are split too.
    """
    if tasks <= 0:
        tasks = math.ceil(width * height * samples / TILE_PATHS)
    tasks = max(1, min(int(tasks), MAX_TASKS, samples * height))
    n_s = min(samples, tasks)
    n_r = min(height, math.ceil(tasks / n_s))
    s_edges = np.linspace(0, samples, n_s + 1).round().astype(int)
    r_edges = np.linspace(0, height, n_r + 1).round().astype(int)
    return [Tile(int(a), int(b), int(r0), int(r1)) for a, b in zip(s_edges[:-1], s_edges[1:])
            for r0, r1 in zip(r_edges[:-1], r_edges[1:])]


# -- the core's identity, checked on every worker -------------------------------------------------

_FINGERPRINT = None


def fingerprint() -> str:
    """SHA-1 (12 hex digits) of the core's Python sources: workers must run the same core."""
    global _FINGERPRINT
    if _FINGERPRINT is None:
        root = os.path.dirname(os.path.abspath(__file__))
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
    from .integrators import path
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
    "nan_count", "seconds" (tracing), "setup" (tracer built for this tile, s)}; P = the tile's
    pixels (rows row0..row1, all columns)."""
    global TILES_RENDERED
    from .integrators import progressive, registry
    method = registry.per_sample(settings.method)
    ctx, lock, setup = _worker_context(key, scene, settings)
    W = scene.width
    fctx = progressive.FilmContext.of(scene, settings)
    film = films.Film(W, tile.row1 - tile.row0, passes=("Combined",) + method.passes(fctx))
    t0 = time.perf_counter()
    with lock:
        nan_count, _ = progressive.accumulate(ctx, method.estimate, film, tile.a, tile.b, p0=tile.row0 * W)
        TILES_RENDERED += 1
    return {"sums": film.sums, "counts": film.counts, "nan_count": nan_count,
            "seconds": time.perf_counter() - t0, "setup": setup}


def ftv_eye_tile(settings: Settings, key: str, tile: Tile, scene) -> dict:
    """FTV's eye paths of image rows [row0, row1) on a worker: {"ppm", "pt", "emit": the
    remapping vertices found (dicts of column arrays, native.integrators.ftv), "counts" (P,),
    "nontarget" (P, 3) of the block's pixels, "nan_count", "seconds", "setup"}."""
    from .integrators import ftv
    ctx, lock, setup = _worker_context(key, scene, settings)
    p0, p1 = tile.row0 * scene.width, tile.row1 * scene.width
    t0 = time.perf_counter()
    with lock:
        f = ftv._FTV(ctx, Reporter(None))
        f.eye_phase(p0, p1)
    return {"ppm": f.ppm_v, "pt": f.pt_v, "emit": f.emit_v, "counts": f.counts[p0:p1],
            "nontarget": f.nontarget[p0:p1], "nan_count": f.nan_count, "seconds": time.perf_counter() - t0,
            "setup": setup}


def ftv_photon_tile(settings: Settings, key: str, a: int, b: int, skip_direct: bool, scene, verts) -> dict:
    """FTV's photon passes [a, b) on a worker, gathered with the probabilistic schedule into the
    photon-mapping vertices `verts` ({"p", "ngs", "obj", "r0", "deposit"}): {"sum": Σ_i Φ_i / r_i²
    (V, 3), "emitted", "seconds", "setup"}."""
    from . import ppm
    from .integrators import ftv
    ctx, lock, setup = _worker_context(key, scene, settings)
    t0 = time.perf_counter()
    with lock:
        ppm.set_threads(settings.threads)
        hp = ppm.HitPoints(verts["p"], verts["ngs"], verts["obj"], verts["r0"], settings.ftv_alpha, "PROBABILISTIC")
        ftv.independent_photon_passes(ctx, hp, verts["deposit"], range(a, b), settings.ftv_photons, skip_direct)
    return {"sum": hp.independent_sum, "emitted": hp.emitted, "seconds": time.perf_counter() - t0,
            "setup": setup}


# -- client side ----------------------------------------------------------------------------------

def _address(scheduler_address) -> str:
    a = str(scheduler_address or "").strip()
    if not a:
        raise ClusterError("no scheduler address given (expected e.g. tcp://render-01:8786)")
    if "://" not in a:
        a = "tcp://" + a
    proto, rest = a.split("://", 1)
    host, _, port = rest.rpartition(":")
    if proto not in ("tcp", "tls") or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ClusterError(f"scheduler address {scheduler_address!r} is not of the form tcp://HOST:PORT "
                           "(the address `dask scheduler` prints, e.g. tcp://render-01:8786)")
    return a


def _connect(address, connect_timeout, worker_timeout):
    try:
        from distributed import Client
    except ImportError as e:
        raise ClusterError(f"rendering over a cluster needs dask.distributed on this machine ({e}); "
                           "pip install -r requirements.txt") from None
    try:
        client = Client(address, timeout=connect_timeout, set_as_default=False)
    except (OSError, TimeoutError) as e:
        raise ClusterError(f"cannot reach the Dask scheduler at {address} within {connect_timeout:g} s "
                           f"({type(e).__name__}: {e}); is `dask scheduler` running there and the port "
                           "open?") from None
    try:
        client.wait_for_workers(1, timeout=worker_timeout)
    except (TimeoutError, OSError):
        client.close()
        raise ClusterError(f"the Dask scheduler at {address} has no worker after {worker_timeout:g} s: start "
                           f"`dask worker {address} --nthreads 1` on each machine") from None
    return client


def check_workers(client) -> list:
    """Ask every worker for its `identity`; raise ClusterError naming the ones that cannot import
    the core (their answer is the import error) or run another core. Returns warnings (library
    versions that differ from this machine's: images may then differ by more than rounding)."""
    answers = client.run(identity, on_error="return")
    mine, versions = fingerprint(), library_versions()
    missing, other, warnings = [], [], []
    for worker, a in sorted(answers.items()):
        if isinstance(a, BaseException):
            e = a.args[0] if len(a.args) == 1 else a          # run() returns the worker's error's repr
            missing.append(f"{worker} ({e if isinstance(e, str) else f'{type(e).__name__}: {e}'})")
        elif a["fingerprint"] != mine:
            other.append(f"{worker} (core {a['fingerprint']}, this machine {mine})")
        else:
            diff = {k: v for k, v in a["versions"].items() if versions.get(k) != v}
            if diff:
                warnings.append(f"worker {worker} runs {', '.join(f'{k} {v}' for k, v in diff.items())} "
                                f"(this machine: {', '.join(f'{k} {versions[k]}' for k in diff)}): the image may "
                                "differ from a one-machine render by more than rounding")
    if missing:
        raise ClusterError(f"{len(missing)} of {len(answers)} Dask workers cannot load this GI Stylise core: "
                           f"{'; '.join(missing)}. Start each worker with the core on its path, e.g. "
                           "`PYTHONPATH=/path/to/gi-stylise dask worker ADDRESS --nthreads 1`, in a Python "
                           "with requirements.txt installed")
    if other:
        raise ClusterError(f"{len(other)} Dask workers run another version of the GI Stylise core: "
                           f"{'; '.join(other)}. Install the same version on every machine")
    return warnings


def _task(fn, *args):
    """A task that runs fn(*args, *deps) on a worker but that the scheduler can unpickle without
    the core (it unpickles every task it is sent): only operator.call, pickle.loads and bytes,
    the core function being pickled inside the bytes, so a plain `dask scheduler` will do."""
    return operator.call, (pickle.loads, pickle.dumps(functools.partial(fn, *args), pickle.HIGHEST_PROTOCOL))


def _tile_error(e: BaseException) -> BaseException:
    """A tile's exception as the user should see it."""
    try:
        from distributed.scheduler import KilledWorker
    except ImportError:                       # only reached after a connection, so never here
        KilledWorker = ()
    from .scene import SceneError
    if isinstance(e, (SceneError, SettingsError)):
        return e
    if isinstance(e, ImportError):
        return ClusterError(f"a Dask worker cannot import the GI Stylise core ({type(e).__name__}: {e}); start "
                            "each worker with the core on its path (PYTHONPATH=/path/to/gi-stylise)")
    if isinstance(e, KilledWorker):
        return ClusterError(f"a tile was lost with every worker that ran it ({e}): the workers may be "
                            "running out of memory; see the `dask worker` logs")
    return e


def render(scene, settings: Settings | None, scheduler_address: str, progress=None, *, tasks: int = 0,
           connect_timeout: float = CONNECT_TIMEOUT, worker_timeout: float = WORKER_TIMEOUT) -> Result:
    """Render `scene` over the Dask cluster whose scheduler is at `scheduler_address`.

    The same contract as native.render.render (progress(Progress) -> True stops; the image so far
    is in Progress.result each time a tile is merged in order), plus: tasks = tiles to split the
    frame into (0: automatic, see `plan`). Result.timings has "Connecting", "Shipping scene"
    (scatter to every worker), "Worker setup" (tracers built, summed over workers), "Worker
    tracing" (summed over tiles), "Merging" (client) and the method's phase (wall time of the
    tiles). Raises SceneError / SettingsError for bad input and ClusterError (a SettingsError)
    when the cluster cannot render it.
    """
    from .integrators import progressive, registry

    settings = (settings or Settings()).validated()
    scene = dataclasses.replace(scene, objects=copy.deepcopy(scene.objects))
    warnings = scene.validate()
    method = registry.per_sample(settings.method)
    if settings.method == "FTV":
        if settings.ftv_radius_schedule != "PROBABILISTIC":
            raise SettingsError("FTV over a cluster needs ftv_radius_schedule = PROBABILISTIC: with the paper's "
                                "PROGRESSIVE schedule every photon pass depends on the passes before it")
    elif method is None:
        raise SettingsError(f"method '{settings.method}' cannot render over a cluster (can: "
                            f"{', '.join(sorted(registry.PER_SAMPLE))}, FTV)")
    address = _address(scheduler_address)
    reporter = Reporter(progress)
    timings = {}
    t0 = time.perf_counter()
    reporter(0.0, "Connecting")
    client = _connect(address, connect_timeout, worker_timeout)
    key = uuid.uuid4().hex
    futures = []
    try:
        warnings += check_workers(client)
        timings["Connecting"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        reporter(0.0, "Shipping scene")
        scene_f = client.scatter(scene, broadcast=True, hash=False)
        timings["Shipping scene"] = time.perf_counter() - t0
        if method is None:
            result = _render_ftv(client, scene, scene_f, settings, key, reporter, tasks, timings)
            result.warnings = warnings + result.warnings
            return result
        t0 = time.perf_counter()
        tiles = plan(scene.width, scene.height, settings.samples, tasks)
        futures = _submit(client, key, "tile", [(_task(render_tile, settings, key, t), scene_f) for t in tiles])
        fctx = progressive.FilmContext.of(scene, settings)
        pass_names = method.passes(fctx)
        finish = method.finisher(fctx)
        merged = _Merge(scene.width, scene.height, pass_names, tiles)
        stopped = _gather(futures, merged, reporter, method.phase, lambda: merged.result(pass_names, finish))
        timings[method.phase] = time.perf_counter() - t0
        timings.update(merged.timings())
        if stopped:
            merged.merge_all()
        result = merged.result(pass_names, finish)
        result.timings = timings
        result.stopped = stopped
        result.warnings = warnings + result.warnings
        return result
    finally:
        if futures:
            client.cancel(futures)              # FTV's tiles end with the client (close releases them)
        try:
            client.run(release, key, on_error="ignore")
        except Exception:
            pass
        client.close()


def _submit(client, key, kind, tasks) -> list:
    """Submit tasks [(task, *dependencies)] as gistyle-KEY-KIND-i, earlier ones first."""
    futures = []
    for i, (task, *deps) in enumerate(tasks):
        k = f"gistyle-{key}-{kind}-{i}"
        futures.append(client.get({k: task + tuple(deps)}, k, sync=False, priority=-i))
    return futures


def _span(reporter, lo, hi):
    """The reporter with fractions 0..1 mapped to lo..hi of the whole render."""
    return lambda f, *a, **k: reporter(lo + (hi - lo) * f, *a, **k)


class _Collect:
    """Tile results kept in tile order (FTV's blocks are concatenated, its pass sums added)."""

    def __init__(self, n):
        self.results = [None] * n
        self.worker_seconds = 0.0
        self.setup_seconds = 0.0

    def add(self, i, r) -> bool:
        self.results[i] = r
        self.worker_seconds += r["seconds"]
        self.setup_seconds += r["setup"]
        return False

    def done(self) -> list:
        return [r for r in self.results if r is not None]


def _render_ftv(client, scene, scene_f, settings, key, reporter, tasks, timings) -> Result:
    """FTV over the cluster: eye paths by blocks of rows, then the glossy (path-traced) and
    direct-light vertex phases here, then the photon passes in blocks of pass numbers with the
    probabilistic schedule (independent passes); the kept state re-textures as a one-machine
    render's does (ftv.reapply)."""
    from .integrators import ftv, path
    st = settings
    t0 = time.perf_counter()
    n_eye = tasks if tasks > 0 else math.ceil(scene.width * scene.height * st.ftv_rays_per_pixel / TILE_PATHS)
    rows = plan(scene.width, scene.height, 1, max(1, min(n_eye, scene.height)))
    eye = _Collect(len(rows))
    stopped = _gather(_submit(client, key, "eye", [(_task(ftv_eye_tile, st, key, t), scene_f) for t in rows]),
                      eye, _span(reporter, 0.0, ftv._FTV.F_EYE), "FTV ray tracing", lambda: None)
    timings["FTV ray tracing"] = time.perf_counter() - t0
    t_eye_workers, t_eye_setup = eye.worker_seconds, eye.setup_seconds
    t1 = time.perf_counter()
    blocks = eye.done()
    if not blocks:                                        # stopped before any block of eye paths
        img = np.zeros((scene.height, scene.width, 4), np.float32)
        img[..., 3] = 1.0
        return Result(image=img, stopped=True, timings=timings)
    ctx = path.Context(scene, st)
    try:
        f = ftv._FTV(ctx, reporter)
        f.counts = np.zeros(scene.width * scene.height, np.int64)
        f.nontarget = np.zeros((scene.width * scene.height, 3))
        for t, r in zip(rows, eye.results):
            if r is not None:
                p0, p1 = t.row0 * scene.width, t.row1 * scene.width
                f.counts[p0:p1] = r["counts"]
                f.nontarget[p0:p1] = r["nontarget"]
                f.nan_count += r["nan_count"]
        f.set_vertices(*({k: np.concatenate([b[part][k] for b in blocks]) for k in blocks[0][part]}
                         for part in ("ppm", "pt", "emit")))
        f.stopped = stopped
        timings["Merging"] = time.perf_counter() - t1
        f.pt_phase()
        f.direct_phase()
        Vp = f.ppm_v
        if len(Vp["pix"]) and not f.stopped:
            f.hp = f.hit_points()
            if ctx.lights.has_lights:
                t2 = time.perf_counter()
                verts = client.scatter({"p": Vp["p"], "ngs": Vp["ngs"], "obj": Vp["obj"], "r0": f.r0,
                                        "deposit": f.deposit()}, broadcast=True, hash=False)
                timings["Shipping vertices"] = time.perf_counter() - t2
                t2 = time.perf_counter()
                n_pass = st.ftv_iterations
                edges = np.linspace(0, n_pass, min(n_pass, tasks if tasks > 0 else 32) + 1).round().astype(int)
                skip = f.direct_n is not None
                ph = _Collect(len(edges) - 1)
                stopped = _gather(_submit(client, key, "photons",
                                          [(_task(ftv_photon_tile, st, key, int(a), int(b), skip), scene_f, verts)
                                           for a, b in zip(edges[:-1], edges[1:])]),
                                  ph, _span(reporter, 1.0 - ftv._FTV.F_PHOTON - 0.03, 0.97), "Photon pass",
                                  lambda: None)
                f.stopped |= stopped
                for r in ph.done():                               # in pass order
                    f.hp.independent_sum += r["sum"]
                    f.hp.emitted += r["emitted"]
                f.hp.passes = sum(b - a for (a, b), r in zip(zip(edges[:-1], edges[1:]), ph.results) if r is not None)
                f.state.info.update(photon_passes=f.hp.passes, photons_emitted=f.hp.emitted)
                timings["Photon passes"] = time.perf_counter() - t2
                t_eye_workers += ph.worker_seconds
                t_eye_setup += ph.setup_seconds
        t3 = time.perf_counter()
        result = f.result()
        timings["Merging"] += time.perf_counter() - t3
        timings.update({"Worker setup": t_eye_setup, "Worker tracing": t_eye_workers})
        result.timings = {**f.timings, **timings}
        result.stopped = f.stopped
        return result
    finally:
        ctx.close()


class _Merge:
    """The client's film: tiles added in tile order (deterministic float64 sums)."""

    def __init__(self, W, H, pass_names, tiles):
        self.film = films.Film(W, H, passes=("Combined",) + tuple(pass_names))
        self.tiles = tiles
        self.pending = {}                  # tile index -> its result, waiting for earlier tiles
        self.next = 0
        self.nan_count = 0
        self.merge_seconds = 0.0
        self.worker_seconds = 0.0
        self.setup_seconds = 0.0

    def add(self, i, r) -> bool:
        """Keep tile i's result and merge every tile now in order; True when the film changed."""
        self.worker_seconds += r["seconds"]
        self.setup_seconds += r["setup"]
        self.pending[i] = r
        before = self.next
        while self.next in self.pending:
            self._merge(self.next, self.pending.pop(self.next))
            self.next += 1
        return self.next > before

    def merge_all(self):
        """Merge what finished out of order too (a stopped render shows every finished sample)."""
        for i in sorted(self.pending):
            self._merge(i, self.pending.pop(i))

    def _merge(self, i, r):
        t0 = time.perf_counter()
        W = self.film.width
        p0, p1 = self.tiles[i].row0 * W, self.tiles[i].row1 * W
        for name, s in r["sums"].items():
            self.film.sums[name][p0:p1] += s
        self.film.counts[p0:p1] += r["counts"]
        self.nan_count += r["nan_count"]
        self.merge_seconds += time.perf_counter() - t0

    def timings(self) -> dict:
        return {"Worker setup": self.setup_seconds, "Worker tracing": self.worker_seconds,
                "Merging": self.merge_seconds}

    def result(self, pass_names, finish) -> Result:
        from .integrators import progressive
        t0 = time.perf_counter()
        rgba, passes = progressive.film_image(self.film, pass_names, finish)
        self.merge_seconds += time.perf_counter() - t0
        return Result(image=rgba, passes=passes, samples=int(self.film.counts.min()), nan_count=self.nan_count)


def _gather(futures, merged, reporter, phase, preview) -> bool:
    """Wait for the tiles, merging each as it lands; returns True when the user stopped."""
    todo = dict(enumerate(futures))
    n = len(futures)
    last = 0.0
    while todo:
        done = [i for i, f in todo.items() if f.done()]
        if not done:
            if time.perf_counter() - last >= POLL:          # the stop request is checked meanwhile
                last = time.perf_counter()
                if reporter((n - len(todo)) / n, phase, n - len(todo), n):
                    return True
            time.sleep(0.02)
            continue
        changed = False
        for i in sorted(done):
            f = todo[i]
            if f.status in ("lost", "pending"):             # its worker died: it is being redone
                continue
            del todo[i]
            if f.status != "finished":
                e = f.exception() if f.status == "error" else ClusterError(
                    f"a tile was {f.status} by the cluster (did the scheduler stop?)")
                raise _tile_error(e)
            changed |= merged.add(i, f.result())
        finished = n - len(todo)
        if reporter(finished / n, phase, finished, n, result=preview() if changed and todo else None):
            return True
    return False
