"""numba kernels of progressive photon mapping's gather (native/ppm.py holds the state and the
choice between the two gathers): hash grids built by counting sort, the per-hit-point gather and
the per-photon gather over hit points in radius classes, run over threads by sched.py.

The arrays travel in named records (numba accepts namedtuples of arrays and scalars):

    HitPointArrays   pos (V, 3) float32, ngs (V, 3) float32, obj (V,) int32, R2 (V,) float64,
                     N (V,) float64, tau (V, 3) float64, found (V,) int64: the PPM state, in place
    Photons          pos (K, 3) float32, ngs (K, 3) float32, power (K, 3) float32, obj (K,) int32
    PhotonGrid       cells (K, 3) int64 of the photons (sorted by bucket like Photons), start and
                     count (mask + 1,) int64 per bucket, mask, inv_h = 1 / cell size
    HitPointGrid     the hit points' pos, ngs, obj, R2, cells, klass in bucket order; start, count
                     (mask + 1,) per bucket; mask; inv_h0; per_class (n_classes,); order (V,) the
                     hit point of each slot; bounds (B + 1,) int64 the slots of each thread block;
                     n_touched (B,) int64; gain (B, 2) float64 the last update's candidate estimates
    Touched          M (V,) int64, Phi (V, 3) float64 per slot (zero between passes), slots (V,)
                     int64 touched per block (from bounds[t])

Hash: Teschner et al. 2003's three primes (a fourth for the radius class), masked to a power of two.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from .sched import claim, done, run as _run

HitPointArrays = namedtuple("HitPointArrays", "pos ngs obj R2 N tau found")
Photons = namedtuple("Photons", "pos ngs power obj")
PhotonGrid = namedtuple("PhotonGrid", "cells start count mask inv_h")
HitPointGrid = namedtuple("HitPointGrid", "pos ngs obj R2 cells klass start count mask inv_h0 per_class order "
                                          "bounds n_touched gain")
Touched = namedtuple("Touched", "M Phi slots")

_H1, _H2, _H3, _H4 = 73856093, 19349663, 83492791, 50331653


@njit(cache=True, nogil=True)
def _hash(cx, cy, cz, mask):
    return ((cx * _H1) ^ (cy * _H2) ^ (cz * _H3)) & mask


@njit(cache=True, nogil=True)
def _hash_class(cx, cy, cz, k, mask):
    return ((cx * _H1) ^ (cy * _H2) ^ (cz * _H3) ^ (k * _H4)) & mask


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


@njit(cache=True, nogil=True, inline="always")
def put_cell(cells, i, pos, inv_h):
    """cells[i] = the grid cell (3,) int64 of size 1 / inv_h holding pos[i]; returns it."""
    cx = np.int64(math.floor(pos[i, 0] * inv_h))
    cy = np.int64(math.floor(pos[i, 1] * inv_h))
    cz = np.int64(math.floor(pos[i, 2] * inv_h))
    cells[i, 0] = cx
    cells[i, 1] = cy
    cells[i, 2] = cz
    return cx, cy, cz


@njit(cache=True, nogil=True)
def classify_rows(ctr, chunk, V, vpos, R2, inv_h0, n_classes, mask, cells, klass, hs):
    """A sched.run kernel over hit points: class k = floor(log2(h0 / R)) clipped to
    [0, n_classes), cell (3,) of size h0 / 2^k and bucket hash of each (rows written by one chunk
    each, so the result does not depend on the split)."""
    while True:
        a = claim(ctr, chunk, V)
        if a < 0:
            break
        b = min(V, a + chunk)
        for i in range(a, b):
            r = math.sqrt(R2[i])
            k = n_classes - 1
            if r * inv_h0 > 0.0:
                k = np.int64(math.floor(-math.log2(r * inv_h0)))
                k = min(max(k, 0), n_classes - 1)
            cx, cy, cz = put_cell(cells, i, vpos, inv_h0 * (1 << k))
            klass[i] = k
            hs[i] = _hash_class(cx, cy, cz, k, mask)
        done(ctr, b - a)


def classify(vpos, R2, inv_h0, n_classes, mask):
    """The first part of the hit-point grid by radius class, over threads (classify_rows):
    cells (V, 3) int64, klass (V,) int64 and hs (V,) int64 bucket of each hit point, in input order."""
    V = vpos.shape[0]
    cells = np.empty((V, 3), np.int64)
    klass = np.empty(V, np.int64)
    hs = np.empty(V, np.int64)
    _run(classify_rows, V, vpos, R2, float(inv_h0), int(n_classes), int(mask), cells, klass, hs)
    return cells, klass, hs


def bucket_classes(cells, klass, hs, n_classes, mask):
    """The second part: the hit points in bucket order (counting sort, _bucket_order). Returns
    cells (V, 3) int64 and klass (V,) int64 in bucket order, order (V,) hit points in bucket
    order, start/count (mask + 1,) per bucket, and per_class (n_classes,) hit points per class."""
    count = np.bincount(hs, minlength=mask + 1).astype(np.int64)
    per_class = np.bincount(klass, minlength=n_classes).astype(np.int64)
    order, start = _bucket_order(hs, count)
    return take(cells, order), take(klass, order), order, start, count, per_class


@njit(cache=True, nogil=True)
def take_rows(ctr, chunk, V, order, src, dst):
    """A sched.run kernel: dst[i] = src[order[i]] for (V, C) arrays (numpy's fancy indexing is
    single-threaded and slower; a (V,) array goes in as a (V, 1) view)."""
    C = src.shape[1]
    while True:
        a = claim(ctr, chunk, V)
        if a < 0:
            break
        b = min(V, a + chunk)
        for i in range(a, b):
            j = order[i]
            for c in range(C):
                dst[i, c] = src[j, c]
        done(ctr, b - a)


def take(src, order):
    """src[order] (a new C-contiguous array of src's dtype; src (V,) or (V, C)) by take_rows."""
    src = np.ascontiguousarray(src)
    out = np.empty((len(order),) + src.shape[1:], src.dtype)
    if len(order):
        _run(take_rows, len(order), np.ascontiguousarray(order, np.int64), src.reshape(len(src), -1),
             out.reshape(len(order), -1))
    return out


def build_classes(vpos, R2, inv_h0, n_classes, mask):
    """Hit-point grid by radius class: class k = floor(log2(h0 / R)) clipped to
    [0, n_classes), cells of size h0 / 2^k (classify, then bucket_classes)."""
    return bucket_classes(*classify(vpos, R2, inv_h0, n_classes, mask), n_classes, mask)


@njit(cache=True, nogil=True)
def build(ppos, inv_h, mask):
    """Photon cells (K, 3) int64, order (K,) by hash, start/count (mask + 1,) per bucket."""
    K = ppos.shape[0]
    cells = np.empty((K, 3), np.int64)
    hs = np.empty(K, np.int64)
    count = np.zeros(mask + 1, np.int64)
    for j in range(K):
        cx, cy, cz = put_cell(cells, j, ppos, inv_h)
        h = _hash(cx, cy, cz, mask)
        hs[j] = h
        count[h] += 1
    order, start = _bucket_order(hs, count)
    return cells, order, start, count


@njit(cache=True, nogil=True)
def gather_update(ctr, chunk, V, hits, photons, grid, alpha, cos_min):
    """One PPM pass over hit points [0, V) of hits (a HitPointArrays, updated in place) from
    photons (a Photons in grid order) in grid (a PhotonGrid): a sched.run kernel over hit points,
    each updated from its own photons alone, so any split over threads gives the same result.

    Hit point i: the photons of its object within R_i whose normals agree (dot ≥ cos_min), then
    N' = N + α M, R'² = R² (N + α M) / (N + M), τ' = (τ + Φ) R'² / R². The records are unpacked
    once here: a call taking them would copy their arrays' descriptors at every hit point."""
    vpos, vngs, vobj, R2, N, tau, found = hits.pos, hits.ngs, hits.obj, hits.R2, hits.N, hits.tau, hits.found
    ppos, pngs, ppow, pobj = photons.pos, photons.ngs, photons.power, photons.obj
    cells, start, count, mask, inv_h = grid.cells, grid.start, grid.count, grid.mask, grid.inv_h
    while True:
        a = claim(ctr, chunk, V)
        if a < 0:
            break
        b = min(V, a + chunk)
        for i in range(a, b):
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
        done(ctr, b - a)


@njit(cache=True, nogil=True)
def gather_photons(ctr, one, blocks, grid, photons, cos_min, touched):
    """Photon-centric gather over the hit points in grid order (grid: a HitPointGrid, sorted by
    bucket, so a cell's hit points are adjacent in memory): for each photon, in each radius
    class k, the hit points of the 27 cells around it (every hit point of class k has
    R ≤ h0 / 2^k, its cell size). A sched.run_blocks kernel over the blocks of grid.bounds.

    Block t owns the grid slots bounds[t]:bounds[t + 1] and visits every photon but only its own
    slots, so each hit point sums its photons in photon order whatever the number of blocks or
    the thread that ran it. Adds to touched.M (V,) and touched.Phi (V, 3) in grid order (zero
    before a pass's first photons); the slots block t found go to touched.slots[bounds[t]:], in
    order of first hit, after the grid.n_touched[t] found before (zero before a pass's first
    photons), and their count to grid.n_touched[t]: a pass's photons can be gathered in
    consecutive slices, with the same sums in the same order as in one call."""
    ppos, pngs, ppow, pobj = photons.pos, photons.ngs, photons.power, photons.obj
    M, Phi, slots = touched.M, touched.Phi, touched.slots
    per_class, bounds, n_touched, inv_h0, vmask = grid.per_class, grid.bounds, grid.n_touched, grid.inv_h0, grid.mask
    gpos, gngs, gobj, gR2, gcells, gclass = grid.pos, grid.ngs, grid.obj, grid.R2, grid.cells, grid.klass
    vstart, vcount = grid.start, grid.count
    while True:
        t = claim(ctr, 1, blocks)
        if t < 0:
            break
        a = bounds[t]
        b = bounds[t + 1]
        n_t = n_touched[t]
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
                                    slots[a + n_t] = si
                                    n_t += 1
                                M[si] += 1
                                Phi[si, 0] += ppow[j, 0]
                                Phi[si, 1] += ppow[j, 1]
                                Phi[si, 2] += ppow[j, 2]
        n_touched[t] = n_t
        done(ctr, 1)


@njit(cache=True, nogil=True)
def clear_touched(grid, touched):
    """Forget a pass gathered part-way: zero the M, Phi of the slots each block touched and the
    blocks' counts."""
    M, Phi = touched.M, touched.Phi
    bounds = grid.bounds
    for t in range(bounds.shape[0] - 1):
        for q in range(bounds[t], bounds[t] + grid.n_touched[t]):
            si = touched.slots[q]
            M[si] = 0
            Phi[si, 0] = 0.0
            Phi[si, 1] = 0.0
            Phi[si, 2] = 0.0
        grid.n_touched[t] = 0


@njit(cache=True, nogil=True)
def update_touched(ctr, one, blocks, grid, touched, hits, alpha, want_gain):
    """The PPM update of the grid slots each block touched (hit point grid.order[slot]): a
    sched.run_blocks kernel over the blocks of grid.bounds (a hit point has one slot, so the blocks
    write disjoint rows). Keeps the grid's copy grid.R2 equal to hits.R2; resets their M, Phi and
    the blocks' counts; fills hits.found.

    want_gain: grid.gain[t] = (Σ m / y, Σ m / y') over block t's touched slots (m photons found,
    y = R'² / h_k² with h_k = h0 / 2^k the cell size of its grid class k, y' the same in the class
    its new radius R' falls in): a hit point of class k is a candidate for the photons within
    ~3 h_k of it and finds those within R', so the first sum estimates this grid's candidates per
    pass, the second a rebuilt grid's (ppm.py)."""
    M, Phi, N, tau, R2 = touched.M, touched.Phi, hits.N, hits.tau, hits.R2
    bounds, klass, inv_h0 = grid.bounds, grid.klass, grid.inv_h0
    last = grid.per_class.shape[0] - 1
    while True:
        t = claim(ctr, 1, blocks)
        if t < 0:
            break
        cur = 0.0
        fit = 0.0
        for q in range(bounds[t], bounds[t] + grid.n_touched[t]):
            si = touched.slots[q]
            i = grid.order[si]
            m = M[si]
            hits.found[i] = m
            n_new = N[i] + alpha * m
            ratio = n_new / (N[i] + m)
            r2 = R2[i] * ratio
            R2[i] = r2
            grid.R2[si] = r2
            tau[i, 0] = (tau[i, 0] + Phi[si, 0]) * ratio
            tau[i, 1] = (tau[i, 1] + Phi[si, 1]) * ratio
            tau[i, 2] = (tau[i, 2] + Phi[si, 2]) * ratio
            N[i] = n_new
            M[si] = 0
            Phi[si, 0] = 0.0
            Phi[si, 1] = 0.0
            Phi[si, 2] = 0.0
            if want_gain and r2 > 0.0:
                k = klass[si]
                h = inv_h0 * (1 << k)
                y = r2 * h * h
                yn = y
                while k < last and 4.0 * yn <= 1.0:         # R' ≤ h_k / 2: a finer class
                    yn *= 4.0
                    k += 1
                cur += m / y
                fit += m / yn
        if want_gain:
            grid.gain[t, 0] = cur
            grid.gain[t, 1] = fit
        grid.n_touched[t] = 0
        done(ctr, 1)
