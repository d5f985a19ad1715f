"""The client side of a cluster render: connecting, checking the workers, submitting tasks,
gathering and merging their results (the caller's process; native.distributed.render drives it).
"""
from __future__ import annotations

import functools
import operator
import pickle
import time

from .. import film as films
from ..result import Result
from ..settings import SettingsError
from .tiles import POLL, ClusterError
from .worker import fingerprint, identity, library_versions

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
    from ..scene import SceneError
    if isinstance(e, (SceneError, SettingsError)):
        return e
    if isinstance(e, ImportError):
        return ClusterError(f"a Dask worker cannot import the GI Stylise core ({type(e).__name__}: {e}); start "
                            "each worker with the core on its path (PYTHONPATH=/path/to/gi-stylise)")
    if isinstance(e, KilledWorker):
        return ClusterError(f"a tile was lost with every worker that ran it ({e}): the workers may be "
                            "running out of memory; see the `dask worker` logs")
    return e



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
        self.film.transparent[p0:p1] += r["transparent"]
        self.nan_count += r["nan_count"]
        self.merge_seconds += time.perf_counter() - t0

    def timings(self) -> dict:
        return {"Worker setup": self.setup_seconds, "Worker tracing": self.worker_seconds,
                "Merging": self.merge_seconds}

    def result(self, pass_names, finish) -> Result:
        from ..integrators import progressive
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
