"""Progressive photon mapping (Hachisuka, Ogaki, Jensen 2008) at fixed hit points.

Each hit point i keeps a radius R_i, an accumulated photon count N_i and an accumulated flux τ_i
(RGB). After a photon pass in which M photons land within R_i with summed flux Φ (notes file):

    N' = N + α M,   R'² = R² (N + α M) / (N + M),   τ' = (τ + Φ) R'² / R²

and the flux density (irradiance) is E = τ / (π R² N_emitted); a Lambert hit point of albedo ρ
then has radiance ρ E / π.

schedule="PROBABILISTIC" (Knaus & Zwicker 2011, "Progressive photon mapping: a probabilistic
approach", Eq. 15): pass i (0-based) gathers within a radius that depends on i alone,

    r_i² = r_0² Π_{k=1..i} (k + α) / (k + 1),

and gives its own estimate E_i = Φ_i / (π r_i² n_i) (Φ_i: the flux found within r_i, n_i photons
emitted); E is the mean of the E_i. Passes are independent, so any set of them can be gathered
apart (another process, another machine: `add_pass(..., pass_index=i)`) and the sums
Σ Φ_i / r_i² added (`independent_sum`). Its variance and bias vanish at the rates of PPM's. Photons count for a hit point only if they lie on the same object,
within R, with oriented geometric normals that agree (dot > COS_MIN, which rejects photons on the
other side of a thin surface or on a face meeting at an edge).

Gather, two strategies with identical results (up to summation order), chosen per pass by the
number of grid entries each would visit:
  per hit point: a hash grid of the pass's photons (cell size h = the largest current radius, so
    a hit point visits at most 2×2×2 cells; photons sorted by cell hash, each photon's own cell
    checked so hash collisions never double-count), then one kernel over hit points that sums
    each one's photons and applies the update in place (threads claim chunks of hit points).
    PROGRESSIVE, until a per-photon pass runs: over copies of the hit points in Morton order of
    their positions (native/spatial_order.py: neighbours look up the same photon cells one after
    the other), copied back to the input order only when R2, N, tau or found are read; a hit
    point's update reads its own state alone, so the order changes no bit;
  per photon (few photons over many hit points, e.g. Table 1's Fig. 12 with 1000 per pass): a
    hash grid of the hit points in radius classes (class k holds the hit points with
    R ≤ h_k = h_max / 2^k and has cells of size h_k, so a photon visits the 27 cells around it in
    each class and never more than 27 h_k³ of space for a hit point of that class), a kernel
    over photons per block of grid slots (one block per thread), then the update of the hit
    points it touched (over the blocks). Radii only shrink, so a grid stays valid; it is rebuilt
    so that its classes follow the shrinking radii, at the earliest after passes 2, 4, 8, … and
    only once the candidates it would save pay for it (REBUILD_GAIN; a hit point no photon
    reaches keeps its initial radius and only its own class stays coarse).
    Per hit point, photons are summed in photon order whatever the grid: rebuilds change no result,
    and neither do slices (a long pass runs over consecutive slices of its photons between stop
    checks, pass_steps; a stop drops the pass).
The kernels (native/kernels/photon_map.py) run over threads by native/kernels/
sched.py, the one threading policy of the renderer; they are compiled with cache=True, and
`compile()` triggers compilation (callers report it as the progress phase "Compiling").
"""
from __future__ import annotations

import math
import time

import numpy as np

from .kernels import photon_map
from .kernels import sched
from .spatial_order import spatial_order

COS_MIN = 0.5
GRID_CLASSES = 8            # radius classes of the per-photon gather's hit-point grid (h_max / 2^7 the finest)
# The per-photon gather's grid is rebuilt (after passes 2, 4, 8, … at the earliest) once the hit
# points the photons reach have shrunk below their classes enough that a new grid would visit this
# many times fewer candidates (HitPoints._rebuild_pays).
REBUILD_GAIN = 1.3
SCHEDULES = ("PROGRESSIVE", "PROBABILISTIC")
# Sliced gathers (pass_steps, add_pass with should_stop): target seconds per slice, first and smallest slice.
GATHER_SLICE_SECONDS = 0.05
GATHER_FIRST_SLICE = 1 << 16
GATHER_MIN_SLICE = 1 << 14
# The per-photon gather's slices (photons): first and smallest. Every slice is a rendezvous of the
# threads (a descheduled helper costs the caller its wait), so passes of a few thousand photons,
# as Table 1's fig12, stay whole.
GATHER_FIRST_PHOTONS = 1 << 13
GATHER_MIN_PHOTONS = 1 << 12
# Touched hit points below which the per-photon gather's update runs on the calling thread alone
# (a rendezvous with a helper costs more than ~2 ms of updates when the machine is loaded).
UPDATE_MIN_PARALLEL = 1 << 15


def _state_property(name: str, doc: str) -> property:
    """A HitPoints state array in the input order of the hit points: the per-hit-point gather's
    spatial copies are copied back first when they are newer (HitPoints._publish)."""
    key = "_" + name

    def get(self):
        self._publish()
        return getattr(self, key)

    def put(self, value):
        self._publish()
        setattr(self, key, value)
    return property(get, put, doc=doc)


def radius_scale(i: int, alpha: float) -> float:
    """r_i² / r_0² of the probabilistic schedule: Π_{k=1..i} (k + α) / (k + 1)
    = Γ(i + 1 + α) / (Γ(1 + α) Γ(i + 2)) (Knaus & Zwicker 2011, Eq. 15)."""
    return math.exp(math.lgamma(i + 1 + alpha) - math.lgamma(1 + alpha) - math.lgamma(i + 2))


def _slice_end(a: int, total: int, rate, first: int, least: int, slice_seconds) -> int:
    """End of the gather slice starting at item a of total: about slice_seconds (default
    GATHER_SLICE_SECONDS) of work at the measured rate (items per second; `first` items while
    none is known), at least `least` items, and the rest when fewer than least / 2 would be left."""
    target = GATHER_SLICE_SECONDS if slice_seconds is None else slice_seconds
    n = first if rate is None else int(rate * target)
    b = min(total, a + max(n, least))
    return total if total - b < least // 2 else b


def _gather_update(hits: photon_map.HitPointArrays, photons: photon_map.Photons, grid: photon_map.PhotonGrid, alpha: float) -> None:
    """One unit of the per-hit-point gather: hits updated in place from photons in grid."""
    sched.run(photon_map.gather_update, len(hits.obj), hits, photons, grid, alpha, COS_MIN)


def _gather_photons(grid: photon_map.HitPointGrid, photons: photon_map.Photons, touched: photon_map.Touched) -> None:
    """One unit of the per-photon gather: photons summed into touched, one block per thread."""
    sched.run_blocks(photon_map.gather_photons, len(grid.n_touched), grid, photons, COS_MIN, touched)


def compile() -> None:
    """JIT-compile (or load from numba's cache) the kernels with tiny inputs."""
    hp = HitPoints(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32), np.zeros(1, np.int32),
                   np.ones(1), 0.6)
    for strategy in ("hit points", "photons"):
        hp.strategy = strategy
        hp.add_pass(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32), np.ones((1, 3), np.float32),
                    np.zeros(1, np.int32))


def set_threads(threads: int) -> None:
    """Run the gathers and the re-texturing on `threads` threads (0: one per core): the one
    threading policy of every kernel (native/kernels/sched.py)."""
    sched.set_threads(threads)


class HitPoints:
    """PPM state of V hit points.

    pos: (V, 3) float32; ngs: (V, 3) float32 geometric normals turned toward the viewer;
    obj: (V,) int32; r0: (V,) float64 initial radii; alpha: the fraction of new photons kept.
    R2 (V,) float64, N (V,) float64 and tau (V, 3) float64 are updated by `add_pass`.
    """
    R2 = _state_property("R2", "(V,) float64 current radii²")
    N = _state_property("N", "(V,) float64 accumulated photon counts")
    tau = _state_property("tau", "(V, 3) float64 accumulated flux")
    found = _state_property("found", "(V,) int64 photons found in the last pass")

    def __init__(self, pos, ngs, obj, r0, alpha, schedule="PROGRESSIVE"):
        if schedule not in SCHEDULES:
            raise ValueError(f"unknown radius schedule {schedule!r} (expected one of {SCHEDULES})")
        self.schedule = schedule
        self.pos = np.ascontiguousarray(pos, np.float32)
        self.ngs = np.ascontiguousarray(ngs, np.float32)
        self.obj = np.ascontiguousarray(obj, np.int32)
        # The per-hit-point gather's copies in spatial order (_spatial_hits): order (V,) int64 and
        # a HitPointArrays; current: they, not the input-order arrays, hold R2, N, tau, found.
        # Off once a per-photon pass ran ("auto" may alternate the gathers: each switch would copy
        # the state both ways).
        self._sp, self._sp_current, self._sp_off = None, False, False
        self._R2 = np.ascontiguousarray(np.asarray(r0, np.float64) ** 2)
        self._N = np.zeros(len(self.obj))
        self._tau = np.zeros((len(self.obj), 3))
        self.alpha = float(alpha)
        self._found = np.zeros(len(self.obj), np.int64)
        self.emitted = 0
        self.strategy = "auto"               # "hit points", "photons", or "auto" (_photon_centric)
        self._vgrid = None                   # per-photon gather's hit-point grid (_build_vgrid)
        self._occupied = None                # buckets of the first such grid (strategy choice)
        self._passes = 0
        self._radius_scale = 1.0             # PROBABILISTIC: the current pass's r_i² / r_0²
        self.missed = None                   # (V,) int64 photons of stopped passes a hit point missed
        self._rate = None                    # hit points gathered per second (sliced gathers)
        self._photon_rate = None             # photons gathered per second (sliced per-photon gathers)
        # PROBABILISTIC: first radii² (V,) (None for PROGRESSIVE, which updates R2 in place and
        # never reads them), Σ_i Φ_i / r_i² (V, 3), passes gathered.
        self.R2_first = self.R2.copy() if schedule == "PROBABILISTIC" else None
        self.independent_sum = np.zeros((len(self.obj), 3))
        self.passes = 0

    def __len__(self):
        return len(self.obj)

    def add_pass(self, ppos, pngs, ppow, pobj, n_emitted: int = 0, should_stop=None, pass_index=None,
                 slice_seconds: float | None = None) -> bool:
        """One photon pass (see pass_steps for the arguments). should_stop: optional callable()
        -> bool, polled between slices of a long per-hit-point gather (pass_steps' stop checks).
        Returns True for a whole pass."""
        steps = self.pass_steps(ppos, pngs, ppow, pobj, n_emitted, pass_index, sliced=should_stop is not None,
                                slice_seconds=slice_seconds)
        poll = should_stop or (lambda: False)
        try:
            next(steps)
            while True:
                steps.send(bool(poll()))
        except StopIteration as e:
            return e.value

    def pass_steps(self, ppos, pngs, ppow, pobj, n_emitted: int = 0, pass_index=None, sliced: bool = True,
                   slice_seconds: float | None = None):
        """One photon pass as a generator of the FTV phases' step/stop protocol
        (integrators/ftv/steps.py): yields None between slices of a long gather and ends the pass
        when sent True; returns True for a whole pass (see _progressive_steps). PROBABILISTIC: the
        pass is pass number pass_index (default: the count of passes added so far), gathered within
        its own radius and added to independent_sum."""
        if self.schedule == "PROGRESSIVE":
            return (yield from self._progressive_steps(ppos, pngs, ppow, pobj, n_emitted, sliced, slice_seconds))
        i = self.passes if pass_index is None else int(pass_index)
        R2 = self.R2_first * radius_scale(i, self.alpha)
        # A PPM pass with α = 1 from N = τ = 0 keeps R² (ratio (N + M)/(N + M) = 1, exactly) and
        # leaves τ = Φ: the same kernels gather within the fixed radius r_i.
        self.R2, self.N, self.tau, alpha = R2, np.zeros(len(self)), np.zeros((len(self), 3)), self.alpha
        self._radii_replaced(radius_scale(i, self.alpha))
        self.alpha = 1.0
        try:
            whole = yield from self._progressive_steps(ppos, pngs, ppow, pobj, n_emitted, sliced, slice_seconds)
        finally:
            self.alpha = alpha
        self.independent_sum += self.tau / R2[:, None]
        self.passes += 1
        return whole

    def _progressive_steps(self, ppos, pngs, ppow, pobj, n_emitted: int = 0, sliced: bool = True,
                           slice_seconds: float | None = None):
        """Gather one pass's photons (K of them: pos, ngs, power (K, 3) float32, obj (K,) int32)
        and update R, N, τ; n_emitted photons were emitted in that pass.

        sliced: a long per-hit-point gather runs over slices of the hit points of about
        GATHER_SLICE_SECONDS each (slice_seconds if given), with a stop check (a yield) between
        two (the same results: every hit point's update is independent and the photon grid is
        built once per pass). Sent True, the pass ends early and returns False: the hit points it
        reached keep the pass, the others do not count its photons as emitted (flux_density stays
        an estimate for every hit point). Returns True for a whole pass.
        """
        K = len(pobj)
        if K == 0 or len(self) == 0:
            self.emitted += int(n_emitted)
            self.found[:] = 0
            return True
        h = float(np.sqrt((self._sp[1].R2 if self._sp_current else self._R2).max()))
        if not (h > 0 and np.isfinite(h)):
            self.emitted += int(n_emitted)
            self.found[:] = 0
            return True
        ppos = np.ascontiguousarray(ppos, np.float32)
        if self._vgrid is None and self.strategy != "hit points":
            # The per-photon gather's first hit-point grid, with stop checks between its parts
            # and after it: a stop drops the pass.
            # The hit points' data is copied into grid order only when the per-photon gather runs.
            V = len(self)
            self._M, self._Phi, self._touched = np.zeros(V, np.int64), np.zeros((V, 3)), np.zeros(V, np.int64)
            if not (yield from self._vgrid_steps(copies=False)):
                return False
            self._occupied = int((self._vgrid["count"] > 0).sum())
        centric = self._photon_centric(K)
        if centric:
            return (yield from self._photon_centric_steps(ppos, pngs, ppow, pobj, n_emitted, sliced, slice_seconds))
        self._passes += 1
        size = 1 << max(4, int(np.ceil(np.log2(2 * K))))
        mask = size - 1
        cells, order, start, count = photon_map.build(ppos, 1.0 / h, mask)
        photons = photon_map.Photons(np.ascontiguousarray(ppos[order]), np.ascontiguousarray(np.asarray(pngs, np.float32)[order]),
                              np.ascontiguousarray(np.asarray(ppow, np.float32)[order]),
                              np.ascontiguousarray(np.asarray(pobj, np.int32)[order]))
        grid = photon_map.PhotonGrid(np.ascontiguousarray(cells[order]), start, count, mask, 1.0 / h)
        V = len(self)
        # PROGRESSIVE: over the spatial copies (the order changes no bit); PROBABILISTIC replaces
        # the radii every pass, so its passes gather the input-order arrays.
        spatial = self.schedule == "PROGRESSIVE" and not self._sp_off
        hits = self._spatial_hits() if spatial else self._hits(0, V)
        if not sliced:
            _gather_update(hits, photons, grid, self.alpha)
            self.emitted += int(n_emitted)
            return True
        # Slices sized from the measured rate (hit points per second) so that each takes about
        # GATHER_SLICE_SECONDS; a first slice of GATHER_FIRST_SLICE when no rate is known yet.
        a = 0
        while a < V:
            b = _slice_end(a, V, self._rate, GATHER_FIRST_SLICE, GATHER_MIN_SLICE, slice_seconds)
            t0 = time.perf_counter()
            _gather_update(photon_map.HitPointArrays(*(f[a:b] for f in hits)), photons, grid, self.alpha)
            dt = time.perf_counter() - t0
            if dt > 0:
                self._rate = (b - a) / dt
            a = b
            if a < V and (yield None):
                # The hit points after a in gather order did not see this pass: their own
                # emitted count leaves it out.
                if self.missed is None:
                    self.missed = np.zeros(V, np.int64)
                self.missed[self.gather_order()[a:]] += int(n_emitted)
                hits.found[a:] = 0
                self.emitted += int(n_emitted)
                return False
        self.emitted += int(n_emitted)
        return True

    def _photon_centric_steps(self, ppos, pngs, ppow, pobj, n_emitted, sliced, slice_seconds):
        """The per-photon gather of one pass (see _progressive_steps). sliced: over consecutive
        slices of the photons of about GATHER_SLICE_SECONDS each, with a stop check between two:
        every hit point still sums its photons in photon order (the same bits as one call). Sent
        True, the pass is dropped (no hit point counts it) and False returned."""
        self._passes += 1
        if not self._sp_off:
            self._publish()
            self._sp, self._sp_off = None, True
        if self._passes >= 2 * self._vgrid["built_after"] and self._rebuild_pays():
            if not (yield from self._vgrid_steps()):    # stopped during or after the rebuild: the pass is dropped
                return False
        elif self._vgrid["pos"] is None:
            if not (yield from self._vgrid_copy_steps()):
                return False
        g = self._vgrid
        self.found[:] = 0
        grid = photon_map.HitPointGrid(**{name: g[name] for name in photon_map.HitPointGrid._fields})
        photons = photon_map.Photons(ppos, np.ascontiguousarray(pngs, np.float32), np.ascontiguousarray(ppow, np.float32),
                                     np.ascontiguousarray(pobj, np.int32))
        touched = photon_map.Touched(self._M, self._Phi, self._touched)
        K = len(photons.obj)
        a = 0
        while a < K:
            b = K if not sliced else _slice_end(a, K, self._photon_rate, GATHER_FIRST_PHOTONS, GATHER_MIN_PHOTONS,
                                                slice_seconds)
            t0 = time.perf_counter()
            _gather_photons(grid, photon_map.Photons(*(f[a:b] for f in photons)), touched)
            dt = time.perf_counter() - t0
            if sliced and dt > 0:
                self._photon_rate = (b - a) / dt
            a = b
            if a < K and (yield None):
                photon_map.clear_touched(grid, touched)
                return False
        # The rebuild's estimate only for the update before a pass that may rebuild (_rebuild_pays).
        want_gain = self._passes + 1 >= 2 * g["built_after"]
        one = int(grid.n_touched.sum()) < UPDATE_MIN_PARALLEL
        sched.run_blocks(photon_map.update_touched, len(grid.n_touched), grid, touched, self._hits(0, len(self)),
                         self.alpha, want_gain, threads=1 if one else None)
        self.emitted += int(n_emitted)
        return True

    def _rebuild_pays(self) -> bool:
        """Whether a rebuilt grid would visit REBUILD_GAIN times fewer candidates than this one,
        estimated from the last pass's update (photon_map.update_touched's gain: the touched hit
        points weighted by the photons they found). A grid stays valid whatever its age, so the
        answer changes the time of a pass, never its result."""
        cur, fit = self._vgrid["gain"].sum(axis=0)
        return cur > REBUILD_GAIN * fit

    def _hits(self, a: int, b: int) -> photon_map.HitPointArrays:
        """Hit points [a, b) as the gather kernels' record (views: updated in place)."""
        return photon_map.HitPointArrays(self.pos[a:b], self.ngs[a:b], self.obj[a:b], self.R2[a:b], self.N[a:b],
                                  self.tau[a:b], self.found[a:b])

    def gather_order(self) -> np.ndarray:
        """(V,) int64: the hit points in the order the per-hit-point gather visits them (its
        slices: a pass stopped after k hit points reached gather_order()[:k])."""
        if self.schedule == "PROGRESSIVE" and not self._sp_off:
            self._spatial_order()
            return self._sp[0]
        return np.arange(len(self), dtype=np.int64)

    def _spatial_order(self) -> None:
        """Make the spatial copies of the positions, normals and objects (once)."""
        if self._sp is None:
            order = spatial_order(self.pos, float(np.sqrt(self._R2.max())) if len(self) else 0.0)
            V = len(self)
            self._sp = (order, photon_map.HitPointArrays(
                photon_map.take(self.pos, order), photon_map.take(self.ngs, order), photon_map.take(self.obj, order),
                np.empty(V), np.empty(V), np.empty((V, 3)), np.empty(V, np.int64)))

    def _spatial_hits(self) -> photon_map.HitPointArrays:
        """All hit points in spatial order with their current state (updated in place; the
        input-order arrays are stale until _publish)."""
        self._spatial_order()
        order, sp = self._sp
        if not self._sp_current:
            for src, dst in ((self._R2, sp.R2), (self._N, sp.N), (self._tau, sp.tau), (self._found, sp.found)):
                np.take(src, order, axis=0, out=dst)
            self._sp_current = True
        return sp

    def _publish(self) -> None:
        """Copy the spatial copies' state back to the input-order arrays when they are newer."""
        if self._sp_current:
            order, sp = self._sp
            self._R2[order], self._N[order], self._tau[order], self._found[order] = sp.R2, sp.N, sp.tau, sp.found
            self._sp_current = False

    def _photon_centric(self, K) -> bool:
        """Choose the gather: per hit point (visits ~8 cells per hit point) or per photon
        (visits 27 cells of hit points per photon and radius class), whichever
        touches fewer entries — few photons per pass over many hit points favour the second
        (Table 1's Fig. 12). The choice is made against the first grid's occupancy, so it does
        not change from pass to pass."""
        if self.strategy == "hit points":
            return False
        if self._vgrid is None:
            V = len(self)
            self._M, self._Phi, self._touched = np.zeros(V, np.int64), np.zeros((V, 3)), np.zeros(V, np.int64)
            self._build_vgrid()
            self._occupied = int((self._vgrid["count"] > 0).sum())
        if self.strategy == "photons":
            return True
        return 27 * K < 8 * self._occupied

    def _radii_replaced(self, scale: float) -> None:
        """PROBABILISTIC: self.R2 is now R2_first · scale. The per-photon grid stays valid while
        no radius exceeds the one it was built with (scale at most its own), else it is rebuilt."""
        self._radius_scale = scale
        g = self._vgrid
        if g is None:
            return
        if scale > g["scale"]:
            self._build_vgrid()
        else:
            g["R2"][:] = self.R2[g["order"]]

    def _build_vgrid(self) -> None:
        """The hit-point grid by radius class at the current radii (h0 = the largest radius), with
        the hit points' data copied into grid order (_vgrid_steps in one piece)."""
        steps = self._vgrid_steps()
        try:
            while True:
                steps.send(None)
        except StopIteration:
            pass

    def _vgrid_steps(self, copies: bool = True):
        """_build_vgrid as a generator of the step/stop protocol: a stop check (yield None) after
        each of the grid's two parts (photon_map.classify, bucket_classes) and after the grid is
        in place (and between its copies, _vgrid_copy_steps). Sent True before that, the grid is not replaced (the old one stays valid: radii only
        shrink) and False is returned; else True. copies False: the hit points' positions,
        normals and objects are left to _vgrid_copy_steps (pos None until then)."""
        V = len(self)
        h0 = float(np.sqrt(self.R2.max()))
        mask = (1 << max(4, int(np.ceil(np.log2(max(V // 4, 1)))))) - 1    # many hit points per cell
        parts = photon_map.classify(self.pos, self.R2, 1.0 / h0, GRID_CLASSES, mask)     # over threads
        if (yield None):
            return False
        cells, klass, order, start, count, per_class = photon_map.bucket_classes(*parts, GRID_CLASSES, mask)
        R2 = photon_map.take(self.R2, order)
        if (yield None):
            return False
        T = sched.threads()
        bounds = (np.arange(T + 1, dtype=np.int64) * V) // T                  # (T + 1,) slots per thread block
        grid = dict(order=order, cells=cells, klass=klass, start=start, count=count, mask=mask,
                    inv_h0=1.0 / h0, per_class=per_class, built_after=max(self._passes, 1),
                    pos=None, ngs=None, obj=None, R2=R2,
                    bounds=bounds, n_touched=np.zeros(len(bounds) - 1, np.int64), gain=np.zeros((len(bounds) - 1, 2)),
                    scale=self._radius_scale)
        if copies:
            old, self._vgrid = self._vgrid, grid
            if old is not None:
                # The old grid's copies go before the new ones are made (~40 MB at 1.45 M hit
                # points); restored after a stop, it has them remade (_vgrid_copy_steps).
                old["pos"] = old["ngs"] = old["obj"] = None
            if not (yield from self._vgrid_copy_steps(final_check=False)):
                self._vgrid = old
                return False
        self._vgrid = grid
        return not (yield None)

    def _vgrid_copy_steps(self, final_check: bool = True):
        """The hit points' positions, normals and objects copied into the grid's order, a stop
        check (yield None) between; stopped, the grid keeps pos None and False is returned."""
        g = self._vgrid
        pos = photon_map.take(self.pos, g["order"])
        if (yield None):
            return False
        ngs, obj = photon_map.take(self.ngs, g["order"]), photon_map.take(self.obj, g["order"])
        g["pos"], g["ngs"], g["obj"] = pos, ngs, obj
        return not final_check or not (yield None)

    def flux_density(self, out=None) -> np.ndarray:
        """(V, 3) float64 irradiance estimate E = τ / (π R² N_emitted) (0 before any pass).

        N_emitted is per hit point when a stopped pass reached only some (see add_pass).
        out: optional (V, 3) float64 array to write into."""
        if out is None:
            out = np.empty_like(self.tau)
        if self.emitted == 0:
            out[:] = 0.0
            return out
        # PROGRESSIVE: τ / (π R² N_emitted); PROBABILISTIC: mean_i Φ_i / (π r_i² n) = Σ_i Φ_i / r_i² / (π N_emitted).
        num, r2 = (self.tau, self.R2) if self.schedule == "PROGRESSIVE" else (self.independent_sum, 1.0)
        if self.missed is None:
            return np.divide(num, (np.pi * r2 * self.emitted)[:, None] if self.schedule == "PROGRESSIVE"
                             else np.pi * self.emitted, out=out)
        emitted = self.emitted - self.missed
        out[:] = 0.0
        return np.divide(num, (np.pi * r2 * emitted)[:, None], out=out, where=(emitted > 0)[:, None])
