"""FTV over a cluster (paper §5 with the probabilistic radius schedule, Knaus & Zwicker 2011):
eye paths by blocks of image rows on the workers, the glossy and direct-light vertex phases on the
client, then the photon passes in blocks of pass numbers on the workers (independent passes)."""
from __future__ import annotations

import math
import time

import numpy as np

from ..result import Result
from .client import _Collect, _gather, _span, _submit, _task
from .tiles import TILE_PATHS, plan
from .worker import ftv_eye_tile, ftv_photon_tile

def render_ftv(client, scene, scene_f, settings, key, reporter, tasks, timings) -> Result:
    """FTV over the cluster: eye paths by blocks of rows, then the glossy (path-traced) and
    direct-light vertex phases here, then the photon passes in blocks of pass numbers with the
    probabilistic schedule (independent passes); the kept state re-textures as a one-machine
    render's does (ftv.reapply)."""
    from ..integrators import ftv, path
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
        f.transparent = np.zeros(scene.width * scene.height) if ctx.alpha else None
        for t, r in zip(rows, eye.results):
            if r is not None:
                p0, p1 = t.row0 * scene.width, t.row1 * scene.width
                f.counts[p0:p1] = r["counts"]
                f.nontarget[p0:p1] = r["nontarget"]
                if f.transparent is not None:
                    f.transparent[p0:p1] = r["transparent"]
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

