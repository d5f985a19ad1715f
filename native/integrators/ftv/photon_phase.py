"""FTV's photon phase (paper §5.3, case 1): progressive photon mapping at the photon-mapping
vertices (native/ppm.py), photons emitted uniformly as the paper or guided toward the vertices
(native/photon_guide.py), gathered pass by pass with stop checks and previews; and the
independent passes a cluster worker runs. `PhotonPhase` is the part of integrators/ftv/render._FTV
that runs it.
"""
from __future__ import annotations

import time

import numpy as np

from ... import photon_guide
from ... import photons as photon_mod
from ... import ppm
from ...settings import SPEC_BY_NAME
from .steps import Step

INTERACTIVE_SLICE_SECONDS = 0.025     # gather slices between stop checks for an interactive caller
PHOTON_BATCH = 1 << 16                # photons traced together (several passes when passes are small)
# Photons per stop check of a batch's trace (one bounce of this many between two checks; the
# deposits do not depend on it, photons.trace_steps): a whole batch, whose first bounce is the
# longest unit (~15 ms on fig13 at 512² on a quiet machine); smaller chunks cost each bounce's
# fixed cost again (docs/benchmarks.md, "fig11's gather and photon tracing").
PHOTON_CHUNK = PHOTON_BATCH


def _object_diagonals(ctx) -> np.ndarray:
    """(O,) bounding-box diagonal of each object's triangles."""
    O = len(ctx.scene.objects)
    out = np.zeros(O)
    p = ctx.tri_p
    for o in range(O):
        m = ctx.tri_obj == o
        if m.any():
            q = p[m].reshape(-1, 3)
            out[o] = float(np.linalg.norm(q.max(axis=0) - q.min(axis=0)))
    return out


class PhotonPhase:
    """The photon phase of _FTV (ctx, st, ppm_v, state, warnings, timings, reporter, direct_n and
    preview_steps are _FTV's)."""

    # -- phase 2a: photons -------------------------------------------------------------------------
    def photon_steps(self):
        """Batches of photon passes: trace a batch in chunks (a stop then drops it, never gathered), gather
        each of its passes (stop checks between the slices of a long gather), and a preview image
        every preview_seconds (stop checks before it and between its objects)."""
        ctx, st = self.ctx, self.st
        photon_v = self.ppm_v
        self.hp = None
        if len(photon_v["pix"]) == 0:
            return
        t0 = time.perf_counter()
        if (yield Step(0.0, label="Compiling")):
            return
        ppm.set_threads(st.threads)
        ppm.compile()
        self.timings["Compiling"] = self.timings.get("Compiling", 0.0) + time.perf_counter() - t0
        self.hp = self.hit_points()
        if not ctx.lights.has_lights:
            return
        if (yield None):                        # a stop check after making the hit points (~1.5 M at 512²)
            return
        deposit = self.deposit()
        n_ph, n_pass = st.ftv_photons, st.ftv_iterations
        guide = self.guide()
        # Small passes are traced several at a time (throughput); an interactive caller gets one
        # pass between stop checks (Reporter.interactive).
        interactive = getattr(self.reporter, "interactive", False)
        per_batch = 1 if interactive else max(1, PHOTON_BATCH // n_ph)
        slice_seconds = INTERACTIVE_SLICE_SECONDS if interactive else None
        preview_seconds = getattr(self.reporter, "preview_seconds", 2.0)
        # Without a callback nobody sees a preview (native.result.Reporter.previews): none is made.
        previews = getattr(self.reporter, "previews", True)
        t_trace = t_gather = t_preview = 0.0
        last_preview = time.perf_counter()
        done = n_dep = 0
        stop = False
        try:
            while done < n_pass and not stop:
                end = min(n_pass, done + per_batch)
                if guide is not None:
                    # The guide changes after passes 1, 2, 4, …: a batch ends there, and the
                    # next starts from the renewed distribution.
                    if guide.refresh_due(done):
                        guide.refresh()
                    end = min(end, 1 << int(done).bit_length())
                passes = np.arange(done, end)
                ta = time.perf_counter()
                pass_ids = np.repeat(passes, n_ph)
                photon_ids = np.tile(np.arange(n_ph, dtype=np.int64), len(passes))
                cells = np.zeros(len(pass_ids), np.int32) if guide is not None else None
                dep = yield from photon_mod.trace_steps(ctx, pass_ids, photon_ids, deposit, st.max_bounces,
                                                        skip_direct=self.direct_n is not None, chunk=PHOTON_CHUNK,
                                                        guide=None if guide is None else guide.table,
                                                        cells_out=cells)
                t_trace += time.perf_counter() - ta
                if dep is None:                                   # stopped part-way: the batch is dropped
                    break
                n_dep += len(dep)
                if guide is not None:
                    guide.learn(cells, (dep.pass_id - passes[0]).astype(np.int64) * n_ph + dep.photon, dep.power,
                                dep.pos)
                if (yield Step(done / n_pass, done, n_pass)):
                    break
                order = np.argsort(dep.pass_id, kind="stable")
                dep = dep.select(order)
                edges = np.searchsorted(dep.pass_id, np.append(passes, passes[-1] + 1))
                for q, pid in enumerate(passes):
                    a, b = edges[q], edges[q + 1]
                    tg = time.perf_counter()
                    whole = yield from self.hp.pass_steps(dep.pos[a:b], dep.ngs[a:b], dep.power[a:b], dep.obj[a:b],
                                                          n_ph, slice_seconds=slice_seconds)
                    t_gather += time.perf_counter() - tg
                    if not whole:
                        self.state.info["photon_pass_partial"] = True
                        stop = True
                        break
                    done = int(pid) + 1
                    preview = None
                    if previews and time.perf_counter() - last_preview >= preview_seconds and done < n_pass:
                        if (yield Step(done / n_pass, done, n_pass)):
                            stop = True
                            break
                        tp = time.perf_counter()
                        preview = yield from self.preview_steps()
                        last_preview = time.perf_counter()
                        t_preview += last_preview - tp
                        if preview is None:  # stopped between the radiance and the accumulation
                            stop = True
                            break
                    if (yield Step(done / n_pass, done, n_pass, result=preview)):
                        stop = True
                        break
        finally:
            self.timings["Photon tracing"] = t_trace
            self.timings["Photon gather"] = t_gather
            self.timings["Previews"] = t_preview
            self.state.info.update(photon_passes=done, photons_emitted=self.hp.emitted, photon_deposits=n_dep)

    def hit_points(self) -> ppm.HitPoints:
        """The photon-mapping vertices as PPM hit points with their initial radii."""
        ctx, st, photon_v = self.ctx, self.st, self.ppm_v
        diag = _object_diagonals(ctx)
        rel = st.ftv_radius_relative if st.ftv_radius_relative > 0 else SPEC_BY_NAME["ftv_radius_relative"].default
        r0 = np.full(len(photon_v["obj"]), st.ftv_radius) if st.ftv_radius > 0 else rel * diag[photon_v["obj"]]
        r0 = np.maximum(r0, 1e-9)
        self.r0 = r0                                              # (V,) float64, for a cluster's workers
        self.state.info["initial_radius"] = float(np.median(r0))
        if not ctx.lights.has_lights:
            self.warnings.append("FTV: the scene has no lights, remapping objects receive no photons")
        return ppm.HitPoints(photon_v["p"], photon_v["ngs"], photon_v["obj"], r0, st.ftv_alpha, st.ftv_radius_schedule)

    def guide(self):
        """The emission guide (photon_guide.py) for ftv_photon_emission GUIDED with the PROGRESSIVE
        schedule, else None: the paper's uniform emission."""
        st = self.st
        if st.ftv_photon_emission != "GUIDED" or st.ftv_radius_schedule != "PROGRESSIVE":
            return None
        self.state.info["photon_emission"] = "GUIDED"
        return photon_guide.PhotonGuide(int((self.ctx.lights.pmf > 0).sum()), self.ppm_v["p"], float(self.r0.max()))

    def deposit(self) -> np.ndarray:
        """(O,) bool: the objects photons are deposited on (those with photon-mapping vertices)."""
        O = len(self.ctx.scene.objects)
        return np.bincount(self.ppm_v["obj"], minlength=O)[:O] > 0      # (O,) bool, one pass over the vertices


def independent_photon_passes(ctx, hp: ppm.HitPoints, deposit, passes, n_photons: int, skip_direct: bool) -> None:
    """Photon passes `passes` (ascending pass numbers) gathered into PROBABILISTIC hit points as
    pass_index (independent passes: what a cluster worker runs for a block of passes; the same
    photons and gather as _FTV.photon_phase, without its stop checks and previews)."""
    passes = np.asarray(passes, np.int64)
    per_batch = max(1, PHOTON_BATCH // n_photons)
    for c in range(0, len(passes), per_batch):
        batch = passes[c:c + per_batch]
        dep = photon_mod.trace(ctx, np.repeat(batch, n_photons), np.tile(np.arange(n_photons, dtype=np.int64),
                               len(batch)), deposit, ctx.settings.max_bounces, skip_direct=skip_direct)
        dep = dep.select(np.argsort(dep.pass_id, kind="stable"))
        edges = np.searchsorted(dep.pass_id, np.append(batch, batch[-1] + 1))
        for q, pid in enumerate(batch):
            a, b = edges[q], edges[q + 1]
            hp.add_pass(dep.pos[a:b], dep.ngs[a:b], dep.power[a:b], dep.obj[a:b], n_photons, pass_index=int(pid))
