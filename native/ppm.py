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
    checked so hash collisions never double-count), then one numba `parallel=True` kernel over
    hit points that sums its photons and applies the update in place (one thread per hit point);
  per photon (few photons over many hit points, e.g. Table 1's Fig. 12 with 1000 per pass): a
    hash grid of the hit points in radius classes (class k holds the hit points with
    R ≤ h_k = h_max / 2^k and has cells of size h_k, so a photon visits the 27 cells around it in
    each class and never more than 27 h_k³ of space for a hit point of that class), a serial kernel
    over photons, then the update of the hit points it touched. Radii only shrink, so a grid stays
    valid; it is rebuilt after passes 1, 2, 4, 8, … so that its classes follow the shrinking radii
    (a hit point no photon reaches keeps its initial radius and only its own class stays coarse).
    Per hit point, photons are summed in photon order whatever the grid: rebuilds change no result.
Kernels are compiled with cache=True; `compile()` triggers compilation (callers report it as the
progress phase "Compiling").
"""
from __future__ import annotations

import math
import time

import numpy as np

try:
    import numba
    from numba import njit, prange
    HAVE_NUMBA = True
except ImportError:                                  # pragma: no cover - numba is a requirement
    HAVE_NUMBA = False

COS_MIN = 0.5
GRID_CLASSES = 8            # radius classes of the per-photon gather's hit-point grid (h_max / 2^7 the finest)
SCHEDULES = ("PROGRESSIVE", "PROBABILISTIC")
# Sliced gathers (add_pass with should_stop): target seconds per slice, first and smallest slice.
GATHER_SLICE_SECONDS = 0.15
GATHER_FIRST_SLICE = 1 << 16
GATHER_MIN_SLICE = 1 << 14
_H1, _H2, _H3, _H4 = 73856093, 19349663, 83492791, 50331653

if HAVE_NUMBA:
    @njit(cache=True, nogil=True)
    def _hash(cx, cy, cz, mask):
        return ((cx * _H1) ^ (cy * _H2) ^ (cz * _H3)) & mask

    @njit(cache=True, nogil=True)
    def _bucket_order(hs, count):
        """Counting sort by bucket: order (N,) int64 of the items by hs (N,) (stable), and
        start (B,) int64, each bucket's first slot, from count (B,) items per bucket."""
        start = np.zeros(count.shape[0], np.int64)
        acc = 0
        for h in range(count.shape[0]):
            start[h] = acc
            acc += count[h]
        fill = start.copy()
        order = np.empty(hs.shape[0], np.int64)
        for i in range(hs.shape[0]):
            h = hs[i]
            order[fill[h]] = i
            fill[h] += 1
        return order, start

    @njit(cache=True, nogil=True)
    def _hash_class(cx, cy, cz, k, mask):
        return ((cx * _H1) ^ (cy * _H2) ^ (cz * _H3) ^ (k * _H4)) & mask

    @njit(cache=True, nogil=True)
    def _build_classes(vpos, R2, inv_h0, n_classes, mask):
        """Hit-point grid by radius class: class k = floor(log2(h0 / R)) clipped to
        [0, n_classes), cells of size h0 / 2^k. Returns cells (V, 3) int64 and klass (V,) int64 in
        bucket order, order (V,) hit points in bucket order, start/count (mask + 1,) per bucket,
        and per_class (n_classes,) hit points in each class."""
        V = vpos.shape[0]
        cells = np.empty((V, 3), np.int64)
        klass = np.empty(V, np.int64)
        hs = np.empty(V, np.int64)
        count = np.zeros(mask + 1, np.int64)
        per_class = np.zeros(n_classes, np.int64)
        for i in range(V):
            r = math.sqrt(R2[i])
            k = n_classes - 1
            if r * inv_h0 > 0.0:
                k = np.int64(math.floor(-math.log2(r * inv_h0)))
                k = min(max(k, 0), n_classes - 1)
            inv_h = inv_h0 * (1 << k)
            cx = np.int64(math.floor(vpos[i, 0] * inv_h))
            cy = np.int64(math.floor(vpos[i, 1] * inv_h))
            cz = np.int64(math.floor(vpos[i, 2] * inv_h))
            h = _hash_class(cx, cy, cz, k, mask)
            cells[i, 0] = cx
            cells[i, 1] = cy
            cells[i, 2] = cz
            klass[i] = k
            hs[i] = h
            count[h] += 1
            per_class[k] += 1
        order, start = _bucket_order(hs, count)
        return cells[order], klass[order], order, start, count, per_class

    @njit(cache=True, nogil=True)
    def _build(ppos, inv_h, mask):
        """Photon cells (K, 3) int64, order (K,) by hash, start/count (mask + 1,) per bucket."""
        K = ppos.shape[0]
        cells = np.empty((K, 3), np.int64)
        hs = np.empty(K, np.int64)
        count = np.zeros(mask + 1, np.int64)
        for j in range(K):
            cx = np.int64(math.floor(ppos[j, 0] * inv_h))
            cy = np.int64(math.floor(ppos[j, 1] * inv_h))
            cz = np.int64(math.floor(ppos[j, 2] * inv_h))
            cells[j, 0] = cx
            cells[j, 1] = cy
            cells[j, 2] = cz
            h = _hash(cx, cy, cz, mask)
            hs[j] = h
            count[h] += 1
        order, start = _bucket_order(hs, count)
        return cells, order, start, count

    @njit(parallel=True, cache=True, nogil=True)
    def _gather_update(vpos, vngs, vobj, R2, N, tau, ppos, pngs, ppow, pobj, cells, start, count,
                       mask, inv_h, alpha, cos_min, found):
        """One PPM pass over all hit points (in place). found: (V,) int64 out, photons found."""
        V = vpos.shape[0]
        for i in prange(V):
            r2 = R2[i]
            r = math.sqrt(r2)
            x = vpos[i, 0]
            y = vpos[i, 1]
            z = vpos[i, 2]
            ix0 = np.int64(math.floor((x - r) * inv_h))
            ix1 = np.int64(math.floor((x + r) * inv_h))
            iy0 = np.int64(math.floor((y - r) * inv_h))
            iy1 = np.int64(math.floor((y + r) * inv_h))
            iz0 = np.int64(math.floor((z - r) * inv_h))
            iz1 = np.int64(math.floor((z + r) * inv_h))
            M = 0
            f0 = 0.0
            f1 = 0.0
            f2 = 0.0
            o = vobj[i]
            nx = vngs[i, 0]
            ny = vngs[i, 1]
            nz = vngs[i, 2]
            for cx in range(ix0, ix1 + 1):
                for cy in range(iy0, iy1 + 1):
                    for cz in range(iz0, iz1 + 1):
                        h = _hash(cx, cy, cz, mask)
                        s = start[h]
                        for jj in range(s, s + count[h]):
                            if cells[jj, 0] != cx or cells[jj, 1] != cy or cells[jj, 2] != cz:
                                continue
                            if pobj[jj] != o:
                                continue
                            dx = ppos[jj, 0] - x
                            dy = ppos[jj, 1] - y
                            dz = ppos[jj, 2] - z
                            if dx * dx + dy * dy + dz * dz > r2:
                                continue
                            if pngs[jj, 0] * nx + pngs[jj, 1] * ny + pngs[jj, 2] * nz < cos_min:
                                continue
                            M += 1
                            f0 += ppow[jj, 0]
                            f1 += ppow[jj, 1]
                            f2 += ppow[jj, 2]
            found[i] = M
            if M > 0:
                n_new = N[i] + alpha * M
                ratio = n_new / (N[i] + M)
                R2[i] = r2 * ratio
                tau[i, 0] = (tau[i, 0] + f0) * ratio
                tau[i, 1] = (tau[i, 1] + f1) * ratio
                tau[i, 2] = (tau[i, 2] + f2) * ratio
                N[i] = n_new


if HAVE_NUMBA:
    @njit(parallel=True, cache=True, nogil=True)
    def _gather_photons(gpos, gngs, gobj, gR2, gcells, gclass, vstart, vcount, vmask, inv_h0, per_class,
                        ppos, pngs, ppow, pobj, cos_min, bounds, M, Phi, touched, n_touched):
        """Photon-centric gather over the hit points in grid order (g*: position, normal, object,
        R², cell and class of each, sorted by bucket, so a cell's hit points are adjacent in
        memory): for each photon, in each radius class k, the hit points of the 27 cells around it
        (every hit point of class k has R ≤ h0 / 2^k, its cell size).

        Thread block t owns the grid slots bounds[t]:bounds[t + 1] and visits every photon but
        only its own slots, so each hit point sums its photons in photon order whatever the number
        of blocks. Adds to M (V,) and Phi (V, 3) in grid order (zero on entry); the slots block t
        found go to touched[bounds[t]:], in order of first hit, and their count to n_touched[t]."""
        for t in prange(bounds.shape[0] - 1):
            a = bounds[t]
            b = bounds[t + 1]
            n_t = 0
            for j in range(ppos.shape[0]):
                x = ppos[j, 0]
                y = ppos[j, 1]
                z = ppos[j, 2]
                o = pobj[j]
                for k in range(per_class.shape[0]):
                    if per_class[k] == 0:
                        continue
                    inv_h = inv_h0 * (1 << k)
                    cx0 = np.int64(math.floor(x * inv_h))
                    cy0 = np.int64(math.floor(y * inv_h))
                    cz0 = np.int64(math.floor(z * inv_h))
                    for cx in range(cx0 - 1, cx0 + 2):
                        for cy in range(cy0 - 1, cy0 + 2):
                            for cz in range(cz0 - 1, cz0 + 2):
                                hh = _hash_class(cx, cy, cz, k, vmask)
                                s0 = max(vstart[hh], a)
                                s1 = min(vstart[hh] + vcount[hh], b)
                                for si in range(s0, s1):
                                    if gcells[si, 0] != cx or gcells[si, 1] != cy or gcells[si, 2] != cz \
                                            or gclass[si] != k or gobj[si] != o:
                                        continue
                                    dx = x - gpos[si, 0]
                                    dy = y - gpos[si, 1]
                                    dz = z - gpos[si, 2]
                                    if dx * dx + dy * dy + dz * dz > gR2[si]:
                                        continue
                                    if pngs[j, 0] * gngs[si, 0] + pngs[j, 1] * gngs[si, 1] \
                                            + pngs[j, 2] * gngs[si, 2] < cos_min:
                                        continue
                                    if M[si] == 0:
                                        touched[a + n_t] = si
                                        n_t += 1
                                    M[si] += 1
                                    Phi[si, 0] += ppow[j, 0]
                                    Phi[si, 1] += ppow[j, 1]
                                    Phi[si, 2] += ppow[j, 2]
            n_touched[t] = n_t

    @njit(cache=True, nogil=True)
    def _update_touched(touched, bounds, n_touched, order, M, Phi, gR2, R2, N, tau, alpha, found):
        """The PPM update of the grid slots each block touched (hit point order[slot]); keeps the
        grid's copy gR2 equal to R2; resets their M, Phi; fills found."""
        for t in range(bounds.shape[0] - 1):
            for q in range(bounds[t], bounds[t] + n_touched[t]):
                si = touched[q]
                i = order[si]
                m = M[si]
                found[i] = m
                n_new = N[i] + alpha * m
                ratio = n_new / (N[i] + m)
                R2[i] = R2[i] * ratio
                gR2[si] = R2[i]
                tau[i, 0] = (tau[i, 0] + Phi[si, 0]) * ratio
                tau[i, 1] = (tau[i, 1] + Phi[si, 1]) * ratio
                tau[i, 2] = (tau[i, 2] + Phi[si, 2]) * ratio
                N[i] = n_new
                M[si] = 0
                Phi[si, 0] = 0.0
                Phi[si, 1] = 0.0
                Phi[si, 2] = 0.0


def radius_scale(i: int, alpha: float) -> float:
    """r_i² / r_0² of the probabilistic schedule: Π_{k=1..i} (k + α) / (k + 1)
    = Γ(i + 1 + α) / (Γ(1 + α) Γ(i + 2)) (Knaus & Zwicker 2011, Eq. 15)."""
    return math.exp(math.lgamma(i + 1 + alpha) - math.lgamma(1 + alpha) - math.lgamma(i + 2))


def compile() -> None:
    """JIT-compile (or load from numba's cache) the kernels with tiny inputs."""
    hp = HitPoints(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32), np.zeros(1, np.int32),
                   np.ones(1), 0.6)
    for strategy in ("hit points", "photons"):
        hp.strategy = strategy
        hp.add_pass(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32), np.ones((1, 3), np.float32),
                    np.zeros(1, np.int32))


def set_threads(threads: int) -> None:
    """Use `threads` numba threads (0: all)."""
    if HAVE_NUMBA:
        n = numba.config.NUMBA_NUM_THREADS
        numba.set_num_threads(n if threads <= 0 else max(1, min(threads, n)))


class HitPoints:
    """PPM state of V hit points.

    pos: (V, 3) float32; ngs: (V, 3) float32 geometric normals turned toward the viewer;
    obj: (V,) int32; r0: (V,) float64 initial radii; alpha: the fraction of new photons kept.
    R2 (V,) float64, N (V,) float64 and tau (V, 3) float64 are updated by `add_pass`.
    """

    def __init__(self, pos, ngs, obj, r0, alpha, schedule="PROGRESSIVE"):
        if schedule not in SCHEDULES:
            raise ValueError(f"unknown radius schedule {schedule!r} (expected one of {SCHEDULES})")
        self.schedule = schedule
        self.pos = np.ascontiguousarray(pos, np.float32)
        self.ngs = np.ascontiguousarray(ngs, np.float32)
        self.obj = np.ascontiguousarray(obj, np.int32)
        self.R2 = np.ascontiguousarray(np.asarray(r0, np.float64) ** 2)
        self.N = np.zeros(len(self.obj))
        self.tau = np.zeros((len(self.obj), 3))
        self.alpha = float(alpha)
        self.found = np.zeros(len(self.obj), np.int64)
        self.emitted = 0
        self.strategy = "auto"               # "hit points" (parallel), "photons" (serial), or auto
        self._vgrid = None                   # per-photon gather's hit-point grid (_build_vgrid)
        self._occupied = None                # buckets of the first such grid (strategy choice)
        self._passes = 0
        self._radius_scale = 1.0             # PROBABILISTIC: the current pass's r_i² / r_0²
        self.missed = None                   # (V,) int64 photons of stopped passes a hit point missed
        self._rate = None                    # hit points gathered per second (sliced gathers)
        # PROBABILISTIC: first radii² (V,), Σ_i Φ_i / r_i² (V, 3), passes gathered.
        self.R2_first = self.R2.copy()
        self.independent_sum = np.zeros((len(self.obj), 3))
        self.passes = 0

    def __len__(self):
        return len(self.obj)

    def add_pass(self, ppos, pngs, ppow, pobj, n_emitted: int = 0, should_stop=None, pass_index=None,
                 slice_seconds: float | None = None) -> bool:
        """One photon pass (see _progressive_pass for the arguments). PROBABILISTIC: the pass is
        pass number pass_index (default: the count of passes added so far), gathered within its
        own radius and added to independent_sum."""
        if self.schedule == "PROGRESSIVE":
            return self._progressive_pass(ppos, pngs, ppow, pobj, n_emitted, should_stop, slice_seconds)
        i = self.passes if pass_index is None else int(pass_index)
        R2 = self.R2_first * radius_scale(i, self.alpha)
        # A PPM pass with α = 1 from N = τ = 0 keeps R² (ratio (N + M)/(N + M) = 1, exactly) and
        # leaves τ = Φ: the same kernels gather within the fixed radius r_i.
        self.R2, self.N, self.tau, alpha = R2, np.zeros(len(self)), np.zeros((len(self), 3)), self.alpha
        self._radii_replaced(radius_scale(i, self.alpha))
        self.alpha = 1.0
        try:
            whole = self._progressive_pass(ppos, pngs, ppow, pobj, n_emitted, should_stop, slice_seconds)
        finally:
            self.alpha = alpha
        self.independent_sum += self.tau / R2[:, None]
        self.passes += 1
        return whole

    def _progressive_pass(self, ppos, pngs, ppow, pobj, n_emitted: int = 0, should_stop=None,
                          slice_seconds: float | None = None) -> bool:
        """Gather one pass's photons (K of them: pos, ngs, power (K, 3) float32, obj (K,) int32)
        and update R, N, τ; n_emitted photons were emitted in that pass.

        should_stop: optional callable() -> bool, polled about every GATHER_SLICE_SECONDS while
        a long per-hit-point gather runs (it then runs over slices of the hit points: the same
        results, as every hit point's update is independent and the photon grid is built once
        per pass). When it returns True the pass ends early and add_pass returns False: the hit
        points it reached keep the pass, the others do not count its photons as emitted
        (flux_density stays an estimate for every hit point). Returns True for a whole pass.
        slice_seconds: the slices' target time (default GATHER_SLICE_SECONDS).
        """
        K = len(pobj)
        if K == 0 or len(self) == 0:
            self.emitted += int(n_emitted)
            self.found[:] = 0
            return True
        h = float(np.sqrt(self.R2.max()))
        if not (h > 0 and np.isfinite(h)):
            self.emitted += int(n_emitted)
            self.found[:] = 0
            return True
        ppos = np.ascontiguousarray(ppos, np.float32)
        if self._photon_centric(K):
            self.emitted += int(n_emitted)
            self._passes += 1
            if self._passes >= 2 * self._vgrid["built_after"]:
                self._build_vgrid()
            g = self._vgrid
            self.found[:] = 0
            _gather_photons(g["pos"], g["ngs"], g["obj"], g["R2"], g["cells"], g["klass"], g["start"], g["count"],
                                  g["mask"], g["inv_h0"], g["per_class"], ppos, np.ascontiguousarray(pngs, np.float32),
                                  np.ascontiguousarray(ppow, np.float32), np.ascontiguousarray(pobj, np.int32),
                                  COS_MIN, g["bounds"], self._M, self._Phi, self._touched, g["n_touched"])
            _update_touched(self._touched, g["bounds"], g["n_touched"], g["order"], self._M, self._Phi, g["R2"], self.R2,
                            self.N, self.tau, self.alpha, self.found)
            return True
        self._passes += 1
        size = 1 << max(4, int(np.ceil(np.log2(2 * K))))
        mask = size - 1
        cells, order, start, count = _build(ppos, 1.0 / h, mask)
        args = (np.ascontiguousarray(ppos[order]), np.ascontiguousarray(np.asarray(pngs, np.float32)[order]),
                np.ascontiguousarray(np.asarray(ppow, np.float32)[order]),
                np.ascontiguousarray(np.asarray(pobj, np.int32)[order]), np.ascontiguousarray(cells[order]),
                start, count, mask, 1.0 / h, self.alpha, COS_MIN)
        V = len(self)
        if should_stop is None:
            _gather_update(self.pos, self.ngs, self.obj, self.R2, self.N, self.tau, *args, self.found)
            self.emitted += int(n_emitted)
            return True
        # Slices sized from the measured rate (hit points per second) so that each takes about
        # GATHER_SLICE_SECONDS; a first slice of GATHER_FIRST_SLICE when no rate is known yet.
        a = 0
        while a < V:
            target = GATHER_SLICE_SECONDS if slice_seconds is None else slice_seconds
            n = GATHER_FIRST_SLICE if self._rate is None else int(self._rate * target)
            b = min(V, a + max(n, GATHER_MIN_SLICE))
            if V - b < GATHER_MIN_SLICE // 2:
                b = V
            t0 = time.perf_counter()
            _gather_update(self.pos[a:b], self.ngs[a:b], self.obj[a:b], self.R2[a:b], self.N[a:b], self.tau[a:b],
                           *args, self.found[a:b])
            dt = time.perf_counter() - t0
            if dt > 0:
                self._rate = (b - a) / dt
            a = b
            if a < V and should_stop():
                # Hit points a: did not see this pass: their own emitted count leaves it out.
                if self.missed is None:
                    self.missed = np.zeros(V, np.int64)
                self.missed[a:] += int(n_emitted)
                self.found[a:] = 0
                self.emitted += int(n_emitted)
                return False
        self.emitted += int(n_emitted)
        return True

    def _photon_centric(self, K) -> bool:
        """Choose the gather: per hit point (parallel; visits ~8 cells per hit point) or per
        photon (serial; visits 27 cells of hit points per photon and radius class), whichever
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
        the hit points' data copied into grid order."""
        V = len(self)
        h0 = float(np.sqrt(self.R2.max()))
        mask = (1 << max(4, int(np.ceil(np.log2(max(V // 4, 1)))))) - 1    # many hit points per cell
        cells, klass, order, start, count, per_class = _build_classes(self.pos, self.R2, 1.0 / h0, GRID_CLASSES, mask)
        T = numba.get_num_threads() if HAVE_NUMBA else 1
        bounds = (np.arange(T + 1, dtype=np.int64) * V) // T                  # (T + 1,) slots per thread block
        self._vgrid = dict(order=order, cells=cells, klass=klass, start=start, count=count, mask=mask,
                           inv_h0=1.0 / h0, per_class=per_class, built_after=max(self._passes, 1),
                           pos=np.ascontiguousarray(self.pos[order]), ngs=np.ascontiguousarray(self.ngs[order]),
                           obj=np.ascontiguousarray(self.obj[order]), R2=np.ascontiguousarray(self.R2[order]),
                           bounds=bounds, n_touched=np.zeros(len(bounds) - 1, np.int64),
                           scale=self._radius_scale)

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
