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
import time
import uuid

from ..result import Reporter, Result
from ..settings import Settings, SettingsError
from .client import _Merge, _connect, _gather, _submit, _task, _address, check_workers
from .ftv import render_ftv
from .tiles import CONNECT_TIMEOUT, MAX_TASKS, POLL, TILE_PATHS, WORKER_TIMEOUT, ClusterError, Tile, plan
from .worker import (fingerprint, ftv_eye_tile, ftv_photon_tile, identity, library_versions,
                     release, render_tile, worker_stats)

__all__ = ["CONNECT_TIMEOUT", "MAX_TASKS", "POLL", "TILE_PATHS", "WORKER_TIMEOUT", "ClusterError", "Tile",
           "check_workers", "fingerprint", "ftv_eye_tile", "ftv_photon_tile", "identity", "library_versions",
           "plan", "release", "render", "render_tile", "worker_stats"]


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
    from ..integrators import progressive, registry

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
            result = render_ftv(client, scene, scene_f, settings, key, reporter, tasks, timings)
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

