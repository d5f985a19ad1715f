"""Progressive photon mapping (Hachisuka, Ogaki, Jensen 2008) at fixed hit points.

Each hit point i keeps a radius R_i, an accumulated photon count N_i and an accumulated flux τ_i
(RGB). After a photon pass in which M photons land within R_i with summed flux Φ (notes file):

    N' = N + α M,   R'² = R² (N + α M) / (N + M),   τ' = (τ + Φ) R'² / R²

and the flux density (irradiance) is E = τ / (π R² N_emitted); a Lambert hit point of albedo ρ
then has radiance ρ E / π. Photons count for a hit point only if they lie on the same object,
within R, with oriented geometric normals that agree (dot > COS_MIN, which rejects photons on the
other side of a thin surface or on a face meeting at an edge).

Gather, two strategies with identical results (up to summation order), chosen per pass by the
number of grid entries each would visit:
  per hit point: a hash grid of the pass's photons (cell size h = the largest current radius, so
    a hit point visits at most 2×2×2 cells; photons sorted by cell hash, each photon's own cell
    checked so hash collisions never double-count), then one numba `parallel=True` kernel over
    hit points that sums its photons and applies the update in place (one thread per hit point);
  per photon (few photons over many hit points, e.g. Table 1's Fig. 12 with 1000 per pass): a
    hash grid of the hit points built once (cell = the largest initial radius, radii only
    shrink), a serial kernel that visits the 27 cells around each photon, then the update of the
    hit points it touched.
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
# Sliced gathers (add_pass with should_stop): target seconds per slice, first and smallest slice.
GATHER_SLICE_SECONDS = 0.15
GATHER_FIRST_SLICE = 1 << 16
GATHER_MIN_SLICE = 1 << 14
_H1, _H2, _H3 = 73856093, 19349663, 83492791

if HAVE_NUMBA:
    @njit(cache=True, nogil=True)
    def _hash(cx, cy, cz, mask):
        return ((cx * _H1) ^ (cy * _H2) ^ (cz * _H3)) & mask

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
        start = np.zeros(mask + 1, np.int64)
        acc = 0
        for h in range(mask + 1):
            start[h] = acc
            acc += count[h]
        fill = start.copy()
        order = np.empty(K, np.int64)
        for j in range(K):
            h = hs[j]
            order[fill[h]] = j
            fill[h] += 1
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
    @njit(cache=True, nogil=True)
    def _gather_photons(vpos, vngs, vobj, R2, vorder, vcells, vstart, vcount, vmask, inv_h, ppos, pngs, ppow,
                        pobj, cos_min, M, Phi, touched):
        """Photon-centric gather (serial): for each photon, the hit points of the 27 cells around it
        (hit-point grid of cell size h ≥ every radius: vorder (V,) hit points by cell hash, vcells
        (V, 3) their cells in that order, vstart/vcount per bucket). Adds to M (V,) and Phi (V, 3)
        (zero on entry); touched (V,) receives the hit points found, in order of first hit.
        Returns how many."""
        n_t = 0
        for j in range(ppos.shape[0]):
            x = ppos[j, 0]
            y = ppos[j, 1]
            z = ppos[j, 2]
            cx0 = np.int64(math.floor(x * inv_h))
            cy0 = np.int64(math.floor(y * inv_h))
            cz0 = np.int64(math.floor(z * inv_h))
            o = pobj[j]
            for cx in range(cx0 - 1, cx0 + 2):
                for cy in range(cy0 - 1, cy0 + 2):
                    for cz in range(cz0 - 1, cz0 + 2):
                        hh = _hash(cx, cy, cz, vmask)
                        s = vstart[hh]
                        for si in range(s, s + vcount[hh]):
                            if vcells[si, 0] != cx or vcells[si, 1] != cy or vcells[si, 2] != cz:
                                continue
                            i = vorder[si]
                            if vobj[i] != o:
                                continue
                            dx = x - vpos[i, 0]
                            dy = y - vpos[i, 1]
                            dz = z - vpos[i, 2]
                            if dx * dx + dy * dy + dz * dz > R2[i]:
                                continue
                            if pngs[j, 0] * vngs[i, 0] + pngs[j, 1] * vngs[i, 1] + pngs[j, 2] * vngs[i, 2] < cos_min:
                                continue
                            if M[i] == 0:
                                touched[n_t] = i
                                n_t += 1
                            M[i] += 1
                            Phi[i, 0] += ppow[j, 0]
                            Phi[i, 1] += ppow[j, 1]
                            Phi[i, 2] += ppow[j, 2]
        return n_t

    @njit(cache=True, nogil=True)
    def _update_touched(touched, n_t, M, Phi, R2, N, tau, alpha, found):
        """The PPM update of the hit points touched[:n_t]; resets their M, Phi; fills found."""
        for q in range(n_t):
            i = touched[q]
            m = M[i]
            found[i] = m
            n_new = N[i] + alpha * m
            ratio = n_new / (N[i] + m)
            R2[i] = R2[i] * ratio
            tau[i, 0] = (tau[i, 0] + Phi[i, 0]) * ratio
            tau[i, 1] = (tau[i, 1] + Phi[i, 1]) * ratio
            tau[i, 2] = (tau[i, 2] + Phi[i, 2]) * ratio
            N[i] = n_new
            M[i] = 0
            Phi[i, 0] = 0.0
            Phi[i, 1] = 0.0
            Phi[i, 2] = 0.0


def compile() -> None:
    """JIT-compile (or load from numba's cache) the kernels with tiny inputs."""
    hp = HitPoints(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32), np.zeros(1, np.int32),
                   np.ones(1), 0.6)
    for strategy in ("hit points", "photons"):
        hp.strategy = strategy
        hp.add_pass(np.zeros((1, 3), np.float32), np.array([[0, 0, 1]], np.float32), np.ones((1, 3), np.float32),
                    np.zeros(1, np.int32))
    for lookup in ("LINEAR", "CONSTANT"):
        retexture(np.zeros(1, np.int32), np.zeros(1), np.ones((1, 3), np.float32), np.eye(3), lookup, 0.0, 1.0, 0.0, 1)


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

    def __init__(self, pos, ngs, obj, r0, alpha):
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
        self._vgrid = None
        self.missed = None                   # (V,) int64 photons of stopped passes a hit point missed
        self._rate = None                    # hit points gathered per second (sliced gathers)

    def __len__(self):
        return len(self.obj)

    def add_pass(self, ppos, pngs, ppow, pobj, n_emitted: int = 0, should_stop=None,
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
            g = self._vgrid
            self.found[:] = 0
            n_t = _gather_photons(self.pos, self.ngs, self.obj, self.R2, g["order"], g["cells"], g["start"], g["count"],
                                  g["mask"], g["inv_h"], ppos, np.ascontiguousarray(pngs, np.float32),
                                  np.ascontiguousarray(ppow, np.float32), np.ascontiguousarray(pobj, np.int32),
                                  COS_MIN, g["M"], g["Phi"], g["touched"])
            _update_touched(g["touched"], n_t, g["M"], g["Phi"], self.R2, self.N, self.tau, self.alpha, self.found)
            return True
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
        photon (serial; visits 27 cells of hit points per photon), whichever touches fewer
        entries — few photons per pass over many hit points favour the second (Table 1's Fig. 12).
        The hit-point grid (cell = the largest radius, which never grows) is built on first use,
        so hit-point order inside the grid is fixed and results are deterministic."""
        if self.strategy == "hit points":
            return False
        if self._vgrid is None:
            h0 = float(np.sqrt(self.R2.max()))
            V = len(self)
            mask = (1 << max(4, int(np.ceil(np.log2(max(V // 4, 1)))))) - 1    # many hit points per cell
            cells, order, start, count = _build(self.pos, 1.0 / h0, mask)
            self._vgrid = dict(order=order, cells=np.ascontiguousarray(cells[order]), start=start, count=count, mask=mask,
                               inv_h=1.0 / h0, occupied=int((count > 0).sum()), M=np.zeros(V, np.int64),
                               Phi=np.zeros((V, 3)), touched=np.zeros(V, np.int64))
        if self.strategy == "photons":
            return True
        return 27 * K < 8 * self._vgrid["occupied"]

    def flux_density(self, out=None) -> np.ndarray:
        """(V, 3) float64 irradiance estimate E = τ / (π R² N_emitted) (0 before any pass).

        N_emitted is per hit point when a stopped pass reached only some (see add_pass).
        out: optional (V, 3) float64 array to write into."""
        if out is None:
            out = np.empty_like(self.tau)
        if self.emitted == 0:
            out[:] = 0.0
            return out
        if self.missed is None:
            return np.divide(self.tau, (np.pi * self.R2 * self.emitted)[:, None], out=out)
        emitted = self.emitted - self.missed
        out[:] = 0.0
        return np.divide(self.tau, (np.pi * self.R2 * emitted)[:, None], out=out, where=(emitted > 0)[:, None])


# -- FTV re-texturing (phase 3), here so that every numba kernel compiles in one "Compiling" phase --

if HAVE_NUMBA:
    @njit(parallel=True, cache=True, nogil=True)
    def _retexture(pixel, y, atten, table, constant, lo, hi, wmin, out):
        """out[t, pixel] += atten · w · t(u(y)) for the vertices of one object (Eq. 1, 2, 5).

        The same arithmetic as native.remap (RemapTable.u_of_y, ramp_lookup, convert), fused;
        out: (T, n, 3) float64, one private buffer per thread block (no write conflicts).
        """
        V = pixel.shape[0]
        T = out.shape[0]
        K = table.shape[0]
        span = hi - lo
        for tb in prange(T):
            a = V * tb // T
            b = V * (tb + 1) // T
            for i in range(a, b):
                yi = y[i]
                w = yi if yi > wmin else wmin                                  # Eq. 1
                if span > 0:
                    u = (yi - lo) / span                                       # Eq. 2
                else:
                    u = 1.0 if yi >= lo else 0.0
                if u < 0.0:
                    u = 0.0
                elif u > 1.0:
                    u = 1.0
                x = u * (K - 1)
                if constant:
                    k = np.int64(math.floor(x + 1e-9))
                    if k > K - 1:
                        k = K - 1
                    c0 = table[k, 0]
                    c1 = table[k, 1]
                    c2 = table[k, 2]
                else:
                    i0 = np.int64(math.floor(x))
                    if i0 > K - 2:
                        i0 = K - 2
                    f = x - i0
                    c0 = table[i0, 0] * (1.0 - f) + table[i0 + 1, 0] * f
                    c1 = table[i0, 1] * (1.0 - f) + table[i0 + 1, 1] * f
                    c2 = table[i0, 2] * (1.0 - f) + table[i0 + 1, 2] * f
                p = pixel[i]
                out[tb, p, 0] += atten[i, 0] * (w * c0)                       # Eq. 5
                out[tb, p, 1] += atten[i, 1] * (w * c1)
                out[tb, p, 2] += atten[i, 2] * (w * c2)


def retexture(pixel, y, atten, table, lookup, y_min, y_max, w_min, n_pixels, threads=None) -> np.ndarray:
    """(n_pixels, 3) float64: Σ atten · w · t(u(y)) per pixel over V vertices of one object.

    pixel (V,) int32, y (V,) float64 luminance, atten (V, 3) float32, table (K ≥ 2, 3) float64,
    lookup "LINEAR" / "CONSTANT", y_min, y_max, w_min floats.
    """
    T = threads or (numba.get_num_threads() if HAVE_NUMBA else 1)
    T = max(1, min(T, max(1, len(pixel) // 65536)))
    out = np.zeros((T, n_pixels, 3))
    table = np.ascontiguousarray(table, np.float64)
    if len(table) == 1:
        table = np.repeat(table, 2, axis=0)
    _retexture(pixel, y, atten, table, lookup == "CONSTANT", float(y_min), float(y_max), float(w_min), out)
    return out.sum(axis=0) if T > 1 else out[0]
