"""FTV's renderer (paper §5, Method 2): the phases in order, pbrt-v4's SPPMIntegrator::Render style.

    eye_phase      §5.3: eye paths, classification, the vertex tables (vertices.py)
    pt_phase       §5.6: sub-paths from the path-tracing vertices (glossy.py)
    direct_phase   optional next-event estimation at the photon-mapping vertices (direct.py)
    photon_phase   progressive photon mapping at the photon-mapping vertices (photon_phase.py)
    finish         the radiance of every vertex, then the accumulation (state.py)

Each phase is a generator of the step/stop protocol (steps.py): it yields after every bounded
unit of work, and `_FTV.run_phase` reports the progress and sends back the stop request.
"""
from __future__ import annotations

import time

import numpy as np

from ...kernels import ftv_radiance as radiance_kernels
from ...kernels.sched import run as _run
from ...result import Result
from .. import path
from . import direct, glossy, vertices
from .photon_phase import PhotonPhase
from .state import EMISSION_VERTEX, GLOSSY_VERTEX, PHOTON_VERTEX, FTVState, accumulate, accumulate_steps
from .steps import Runner, Step, to_end

CHUNK = 1 << 15                       # glossy-vertex sub-paths (and direct-light samples) per step
# Eye paths per stop check: ~0.13 s at 512² on the shared machine (the image does not depend on it).
EYE_CHUNK = 1 << 15


class _FTV(PhotonPhase):
    # Share of the progress bar per phase.
    F_EYE, F_PT, F_DIRECT, F_PHOTON = 0.15, 0.10, 0.05, 0.67

    def __init__(self, ctx, reporter, compile_seconds=0.0):
        self.ctx = ctx
        self.reporter = reporter
        self.st = ctx.settings
        # The path kernels' first compilation in this process (warmup.ensure, before the Context).
        self.timings = {"Compiling": float(compile_seconds)}
        self.stopped = False
        self.nan_count = 0
        self.warnings = []
        self.transparent = None                 # (H·W,) the eye paths' transparency sums (eye_steps), None: opaque
        self.direct_n = None                    # samples per vertex of the NEE direct light, or None
        self.hp = None                          # the photon phase's ppm.HitPoints
        self.runner = Runner(self.report, lambda: self.stopped)
        self.keep_stopped = getattr(reporter, "keep_stopped", True)   # False: a stopped render makes no image

    def report(self, frac, phase, step=0, steps=0, result=None) -> bool:
        if self.reporter(frac, phase, step, steps, result=result):
            self.stopped = True
        return self.stopped

    def run_phase(self, label, start, share, steps):
        """Run a phase (a generator of steps.py's protocol) over the progress span [start, start +
        share]; a phase after a stop request does not start. Returns the phase's return value."""
        if self.stopped:
            steps.close()
            return None
        return self.runner.run(label, start, share, steps)

    def run(self) -> Result:
        """The phases in order, then the image (pbrt-v4's SPPMIntegrator::Render)."""
        self.eye_phase()
        self.pt_phase()
        self.direct_phase()
        self.photon_phase()
        return self.finish()

    def eye_phase(self, p0=0, p1=None):
        """§5.3: the eye paths of pixels [p0, p1) (flat; default all) and the vertex tables."""
        self.run_phase("FTV ray tracing", 0.0, self.F_EYE, self.eye_steps(p0, p1))

    def pt_phase(self):
        """§5.6: sub-paths from the path-tracing vertices."""
        self.run_phase("FTV glossy vertices", self.F_EYE, self.F_PT, self.pt_steps())
        # Later phases read the path-tracing vertices' count and emission alone: the chains'
        # columns (~360 bytes a vertex) are freed before the photon phase.
        v = getattr(self, "pt_v", None)           # None: a discarded stopped render made no tables
        if v is not None:
            self.pt_v = {"pix": v["pix"], "Le": np.ascontiguousarray(v["Le"], np.float64)}

    def direct_phase(self):
        """Optional next-event estimation of the direct light at the photon-mapping vertices."""
        self.run_phase("FTV direct light", self.F_EYE + self.F_PT, self.F_DIRECT, self.direct_steps())
        # The photon phase and the radiance read the photon-mapping vertices' count, objects,
        # positions, normals ngs, ρ/π and emission: the shading normals and eye indices (the light
        # samples' keys) and the attenuations (copied into the state's table) are freed.
        v = getattr(self, "ppm_v", None)
        if v is not None:
            self.ppm_v = {k: v[k] for k in ("pix", "obj", "p", "ngs", "rho_pi", "Le")}

    def photon_phase(self):
        """Progressive photon mapping at the photon-mapping vertices."""
        self.run_phase("Photon pass", self.F_EYE + self.F_PT + self.F_DIRECT, self.F_PHOTON, self.photon_steps())

    def finish(self) -> Result:
        """The radiance of every vertex and the accumulation, after the phases (or a stop)."""
        if self.stopped and not self.keep_stopped:
            # The caller discards a stopped render (Reporter.keep_stopped): no final image.
            s = self.ctx.scene
            return Result(image=np.zeros((s.height, s.width, 4), np.float32), stopped=True,
                          nan_count=self.nan_count, timings=dict(self.timings), warnings=list(self.warnings))
        t0 = time.perf_counter()
        self.report(0.98, "Accumulation")
        res = self.result()
        res.timings["Accumulation"] = time.perf_counter() - t0
        self.report(1.0, "Accumulation", 1, 1, result=res)
        res.stopped = self.stopped
        return res

    # -- phase 1 ---------------------------------------------------------------------------------
    def eye_steps(self, p0=0, p1=None):
        """The eye paths of pixels [p0, p1) (flat; default all), one chunk per step: a cluster
        traces blocks apart, every path depending only on its pixel and number."""
        ctx, st = self.ctx, self.st
        s = ctx.scene
        n_img = s.width * s.height
        p1 = n_img if p1 is None else p1
        n_pix = p1 - p0
        rpp = st.ftv_rays_per_pixel
        total = n_pix * rpp
        self.counts = np.zeros(n_img, np.int64)
        self.nontarget = np.zeros((n_img, 3))
        # Σ of the paths' transparency per pixel (kernels/holdout.py), None: opaque
        self.transparent = np.zeros(n_img) if ctx.alpha else None
        scene = self.scene_arrays()
        cols = (vertices.Columns(vertices.PHOTON_COLUMNS), vertices.Columns(vertices.GLOSSY_COLUMNS),
                vertices.Columns(vertices.EMISSION_COLUMNS))
        t0 = time.perf_counter()
        n_chunks = (total + EYE_CHUNK - 1) // EYE_CHUNK
        for c_i, c0 in enumerate(range(0, total, EYE_CHUNK)):
            c1 = min(total, c0 + EYE_CHUNK)
            j = np.arange(c0, c1, dtype=np.int64)
            pixel = p0 + j % n_pix                                # (N,) flat pixel, row 0 top
            index = (j // n_pix).astype(np.uint32)                # (N,) ray number in the pixel
            found = vertices.eye_paths(ctx, pixel, index, scene, should_stop=self.runner.poll)
            if found is None:                                     # stopped part-way: the chunk is dropped
                break
            L, out = found
            fin = np.isfinite(L).all(axis=1)
            if not fin.all():
                self.nan_count += int((~fin).sum())
                L[~fin] = 0.0
            # Per pixel sums over the chunk's span of pixels only (a chunk covers consecutive pixels).
            lo, hi = int(pixel.min()), int(pixel.max()) + 1
            local = pixel - lo
            for ch in range(3):
                self.nontarget[lo:hi, ch] += np.bincount(local, weights=L[:, ch], minlength=hi - lo)
            self.counts[lo:hi] += np.bincount(local, minlength=hi - lo)
            if self.transparent is not None:
                t = out.transparent
                self.transparent[lo:hi] += np.bincount(local, weights=np.where(np.isfinite(t), t, 0.0),
                                                       minlength=hi - lo)
            # Rows so far scaled to the whole render (+ a chunk), to size the buffers once.
            for col, parts in zip(cols, (out.photon, out.glossy, out.emission)):
                col.add(parts, expect=(col.n + sum(len(q[0]) for q in parts)) * total // c1 + EYE_CHUNK)
            if (yield Step((c_i + 1) / n_chunks, c_i + 1, n_chunks)):
                break
        ctx._ftv_chains = None                          # the chunks' chain rows (vertices.eye_paths)
        if self.stopped and not self.keep_stopped:
            return
        yield from self.build_vertex_steps(*cols)       # stop checks between its parts
        self.timings["Ray tracing"] = time.perf_counter() - t0

    def scene_arrays(self):
        """The kernels' Scene record of the eye paths and the sub-paths' first bounce: next-event
        estimation skips emissive triangles of remapping objects."""
        return self.ctx.arrays(skip_remap_emitters=vertices.remap_emitters(self.ctx))

    def _build_vertices(self, photon_cols, glossy_cols, emission_cols):
        """The vertex tables from the eye phase's columns (build_vertex_steps in one piece)."""
        to_end(self.build_vertex_steps(photon_cols, glossy_cols, emission_cols))

    def build_vertex_steps(self, photon_cols, glossy_cols, emission_cols):
        """The columns as dicts, then the state's vertex table (vertex_table_steps)."""
        self.ppm_v = {name: photon_cols.column(i) for i, (name, _tail, _dt) in enumerate(vertices.PHOTON_COLUMNS)}
        cf, ci = glossy_cols.column(2), glossy_cols.column(3)
        verts = {"pix": glossy_cols.column(0), "idx": glossy_cols.column(1)}
        for key, sl in vertices.CHAIN_FLOATS.items():
            verts[key] = cf[:, sl]
        for key, c in vertices.CHAIN_INTS.items():
            verts[key] = ci[:, c]
        self.pt_v = verts
        self.emit_v = {name: emission_cols.column(i) for i, (name, _tail, _dt) in enumerate(vertices.EMISSION_COLUMNS)}
        return (yield from self.vertex_table_steps(self.ppm_v, self.pt_v, self.emit_v))

    def set_vertices(self, ppm_v, pt_v, emit_v):
        """Take the remapping vertices (dicts of column arrays: photon-mapping, path-tracing,
        emission-only) and make the state's vertex table (a cluster client passes the blocks'
        vertices concatenated)."""
        to_end(self.vertex_table_steps(ppm_v, pt_v, emit_v))

    def vertex_table_steps(self, ppm_v, pt_v, emit_v):
        """set_vertices with a stop check (yield None) between its parts (~1.6 M rows at 512²).
        After a stop the table is still finished (the stopped render's image needs it), unless
        the caller discards a stopped render (keep_stopped False): then it returns False."""
        self.ppm_v, self.pt_v, self.emit_v = ppm_v, pt_v, emit_v
        n1, n2, n3 = len(self.ppm_v["pix"]), len(self.pt_v["pix"]), len(self.emit_v["pix"])
        self.pt_num = np.zeros((n2, 3))
        self.pt_den = np.zeros(n2)
        self.pt_rounds = 0                      # rounds every PT vertex has had
        self.pt_rounds_v = np.zeros(n2, np.int64)  # per vertex (a stop can end a round part-way)
        self._rad = None                        # radiance buffer, reused by previews
        self._bad = None                        # (V,) bool: rows of the radiance that were not finite
        # The state's vertex table: PPM rows, then PT rows, then emission-only rows.
        atten = np.concatenate([self.ppm_v["atten"], self.pt_v["atten"], self.emit_v["atten"]], dtype=np.float32,
                               casting="unsafe")
        bad = ~np.isfinite(atten).all(axis=1)
        if bad.any():
            self.nan_count += int(bad.sum())
            atten[bad] = 0.0
        if (yield None) and not self.keep_stopped:
            return False
        V_all = n1 + n2 + n3
        self.state = FTVState(
            width=self.ctx.scene.width, height=self.ctx.scene.height, counts=self.counts,
            nontarget=self.nontarget, transparent=self.transparent,
            pixel=np.concatenate([self.ppm_v["pix"], self.pt_v["pix"], self.emit_v["pix"]], dtype=np.int32,
                                 casting="unsafe"),
            obj=np.concatenate([self.ppm_v["obj"], self.pt_v["obj"], self.emit_v["obj"]], dtype=np.int32,
                               casting="unsafe"),
            kind=np.concatenate([np.full(n1, PHOTON_VERTEX, np.int8), np.full(n2, GLOSSY_VERTEX, np.int8),
                                 np.full(n3, EMISSION_VERTEX, np.int8)]),
            atten=atten, radiance=None, y=None, names=list(self.ctx.remap.names))
        if (yield None) and not self.keep_stopped:
            return False
        self.state.sort()
        self.state.radiance = np.zeros((V_all, 3), np.float32)
        self.state.y = np.zeros(V_all)
        self.state.info.update(ppm_vertices=n1, pt_vertices=n2, emission_vertices=n3)
        return True

    # -- phase 2b: path-tracing vertices -----------------------------------------------------------
    def pt_steps(self):
        glossy_v = self.pt_v
        if len(glossy_v["pix"]) == 0:
            return
        rpp = self.st.ftv_rays_per_pixel
        M = max(1, int(self.st.ftv_glossy_samples))
        # A stop check after building the vertex tables (up to ~1 s at 512²).
        if (yield Step(0.0, 0, M)):
            return
        self.pt_M = M
        scene = self.scene_arrays()
        t0 = time.perf_counter()
        K = len(glossy_v["pix"])
        # One dict of views per chunk, kept over the rounds (glossy.kernel_rows keeps the kernels'
        # records of its vertices in it); dropped with the phase.
        subs = [{key: v[a:min(K, a + CHUNK)] for key, v in glossy_v.items()} for a in range(0, K, CHUNK)]
        stop = False
        for j in range(M):
            for a in range(0, K, CHUNK):
                b = min(K, a + CHUNK)
                sub = subs[a // CHUNK]
                found = glossy.subpath_round(self.ctx, sub, j, M, scene, rpp, should_stop=self.runner.poll)
                if found is None:                                 # stopped part-way: the chunk is dropped
                    stop = True
                    break
                c, nt = found
                fin = np.isfinite(c).all(axis=1)
                if not fin.all():
                    self.nan_count += int((~fin).sum())
                    c[~fin] = 0.0
                self.pt_num[a:b] += c
                self.pt_den[a:b] += nt
                self.pt_rounds_v[a:b] += 1
                # A stop check per chunk (a round over every vertex can take seconds); a round
                # stopped part-way counts for the vertices it reached (pt_rounds_v).
                if b < K and (yield Step((j + b / K) / M, j, M)):
                    stop = True
                    break
            if stop:
                break
            self.pt_rounds = j + 1
            if (yield Step((j + 1) / M, j + 1, M)):
                break
        self.timings["Glossy vertices (PT)"] = time.perf_counter() - t0
        self.state.info["pt_samples_per_vertex"] = self.pt_rounds

    # -- phase 2a': direct light by next-event estimation (optional) ----------------------------
    def direct_steps(self):
        """ftv_direct_samples > 0: the direct part of each photon-mapping vertex's irradiance by
        light sampling, E_d = mean_j Li max(ωj·ns, 0) V / pdf over ωj on the side of the vertex's
        oriented geometric normal (the quantity the photon deposits estimate, photons.py); the
        photons then skip their first hit (photons.trace skip_direct), so E = E_d + E_photons.
        Samples: the sampler's 'pixel' DIRECT_PIXEL_BASE + (pixel · rays per pixel + eye index) of
        the vertex's eye path, index = sample number: a stratified set per vertex that does not
        depend on the order the vertices were found in."""
        M = self.st.ftv_direct_samples
        photon_v = self.ppm_v
        n1 = len(photon_v["pix"])
        if M <= 0 or n1 == 0:
            return
        ctx = self.ctx
        self.direct_sum = np.zeros((n1, 3))                      # (V, 3) float64 Σ_j Li cos V / pdf
        self.direct_n = np.zeros(n1, np.int64)                   # (V,) samples taken per vertex
        t0 = time.perf_counter()
        if not ctx.lights.has_lights:
            self.direct_n[:] = M
            return
        steps = M * ((n1 + CHUNK - 1) // CHUNK)
        step = 0
        stop = False
        for j in range(M):
            for a in range(0, n1, CHUNK):
                b = min(n1, a + CHUNK)
                key = photon_v["pix"][a:b].astype(np.int64) * self.st.ftv_rays_per_pixel + photon_v["idx"][a:b]
                self.direct_sum[a:b] += direct.direct_light(ctx, photon_v["p"][a:b], photon_v["ngs"][a:b], photon_v["ns"][a:b],
                                                            key + direct.DIRECT_PIXEL_BASE, j)
                self.direct_n[a:b] += 1
                step += 1
                if (yield Step(step / steps, j + 1, M)):
                    stop = True
                    break
            if stop:
                break
        self.timings["Direct light (NEE)"] = time.perf_counter() - t0
        self.state.info["direct_samples_per_vertex"] = int(self.direct_n.min())

    # -- phase 3 -----------------------------------------------------------------------------------
    def radiance(self):
        """Fill state.radiance / state.y from the current estimates (kernels/ftv_radiance.py, in
        the state's sorted order; a buffer kept between calls, as previews repeat this)."""
        s = self.state
        V = len(s.kind)
        if self._rad is None or len(self._rad) != V:
            self._rad = np.empty((V, 3))                          # (V, 3) float64, sorted rows
            self._bad = np.empty(V, np.bool_)
        hp, f64, none3, none_i = self.hp, np.float64, np.zeros((0, 3)), np.zeros(0, np.int64)
        num, r2 = none3, np.zeros(0)
        if hp is not None:
            num, r2 = (hp.tau, hp.R2) if hp.schedule == "PROGRESSIVE" else (hp.independent_sum, r2)
        direct = self.direct_n is not None
        photon = radiance_kernels.PhotonTerms(
            num, r2, int(hp.emitted if hp is not None else 0),
            hp.missed if hp is not None and hp.missed is not None else none_i,
            self.direct_sum if direct else none3, self.direct_n if direct else none_i, self.ppm_v["rho_pi"],
            np.ascontiguousarray(self.ppm_v["Le"], f64), hp is not None and hp.emitted > 0)
        glossy = radiance_kernels.GlossyTerms(np.ascontiguousarray(self.pt_v["Le"], f64), self.pt_num,
                                              self.pt_rounds_v, self.pt_den)
        _run(radiance_kernels.radiance_rows, V, np.ascontiguousarray(s.order, np.int64), photon, glossy,
             np.ascontiguousarray(self.emit_v["Le"], f64), self._rad, self._bad)
        self.nan_count += int(self._bad.sum())
        s.set_sorted_radiance(self._rad)

    def result(self) -> Result:
        """The image of the current estimates."""
        self.radiance()
        return accumulate(self.state, self.ctx.remap, self.timings, self.stopped, self.warnings, self.nan_count)

    def preview_steps(self):
        """A preview image of the current estimates, with stop checks after the radiance and
        before each object's accumulation; None when stopped."""
        self.radiance()
        if (yield None):
            return None
        return (yield from accumulate_steps(self.state, self.ctx.remap, self.timings, self.stopped, self.warnings,
                                            self.nan_count))


def render_ftv(scene, settings, reporter, compile_seconds=0.0):
    """FTV's render; compile_seconds: the kernels' warm-up before it (integrators/registry.py
    runs warmup.ensure, which itself runs FTV's kernels, so this module cannot import it)."""
    ctx = path.Context(scene, settings, reporter=reporter)
    try:
        return _FTV(ctx, reporter, compile_seconds).run()
    finally:
        ctx.close()
