"""The wavefronts' rows as sched.run kernels (every row is one copy, so the threads share them with
no effect on the result): the camera wavefront (`start`, integrators/driver.camera_wavefront) and
the compaction between bounces (`gather`, integrators/driver.continuation), where the surviving
rays' continuations become the next bounce's rays, and the photons' (`compact_photons`,
native/photons.py)."""
from __future__ import annotations

import numpy as np
from numba import njit

from .sched import claim, done


@njit(cache=True, nogil=True, error_model="numpy")
def gather(ctr, chunk, nrows, keep, ray, out, nxt, start):
    """Rows start.. of the next wavefront nxt (state.Rays) = the continuations out (state.Bounce)
    of the surviving rays keep (K,) of `ray`; flags carry over."""
    row, pix, idx, flags = ray.row, ray.pix, ray.idx, ray.flags
    o, d, beta, p, cnt, pdf, term = out.o, out.d, out.beta, out.p, out.cnt, out.pdf, out.terminal
    row2, pix2, idx2, flags2, o2, d2, o32, d32 = nxt.row, nxt.pix, nxt.idx, nxt.flags, nxt.o, nxt.d, nxt.o32, nxt.d32
    beta2, p2, cnt2, pdf2, term2 = nxt.beta, nxt.prev_p, nxt.cnt, nxt.prev_pdf, nxt.terminal
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for j in range(a_, b_):
            i = keep[j]
            q = start + j
            row2[q] = row[i]
            pix2[q] = pix[i]
            idx2[q] = idx[i]
            flags2[q] = flags[i]
            for c in range(3):
                o2[q, c] = o[i, c]
                d2[q, c] = d[i, c]
                o32[q, c] = o[i, c]
                d32[q, c] = d[i, c]
                beta2[q, c] = beta[i, c]
                p2[q, c] = p[i, c]
            for c in range(cnt.shape[1]):
                cnt2[q, c] = cnt[i, c]
            pdf2[q] = pdf[i]
            term2[q] = term[i]
        done(ctr, b_ - a_)


@njit(cache=True, nogil=True, error_model="numpy")
def start(ctr, chunk, nrows, pix, idx, flags, ray):
    """The camera wavefront ray (state.Rays) of paths pix, idx (N,) int64 whose o, d (N, 3) the camera
    kernel wrote: float32 copies, throughput 1, no BSDF pdf, origin o, no bounces, row i, `flags`
    (driver.start_rays' defaults)."""
    o, d, o32, d32, beta, pdf, p, cnt = ray.o, ray.d, ray.o32, ray.d32, ray.beta, ray.prev_pdf, ray.prev_p, ray.cnt
    term, pix2, idx2, row, flags2 = ray.terminal, ray.pix, ray.idx, ray.row, ray.flags
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            for c in range(3):
                o32[i, c] = np.float32(o[i, c])
                d32[i, c] = np.float32(d[i, c])
                beta[i, c] = 1.0
                p[i, c] = o[i, c]
            for c in range(cnt.shape[1]):
                cnt[i, c] = 0
            pdf[i] = 0.0
            term[i] = False
            pix2[i] = pix[i]
            idx2[i] = idx[i]
            row[i] = i
            flags2[i] = flags
        done(ctr, b_ - a_)


@njit(cache=True, nogil=True)
def compact_photons(ctr, chunk, nrows, rows, ph, out):
    """Row j of out (a kernels/photons.Photons of nrows rows) = row rows[j] of ph, every field:
    the photons that go on to the next bounce (native/photons.bounce_photons)."""
    o, d, o32, d32, beta, pix, idx, pass_id, spot = ph
    o2, d2, o322, d322, beta2, pix2, idx2, pass_id2, spot2 = out
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for j in range(a_, b_):
            i = rows[j]
            for c in range(3):
                o2[j, c] = o[i, c]
                d2[j, c] = d[i, c]
                o322[j, c] = o32[i, c]
                d322[j, c] = d32[i, c]
                beta2[j, c] = beta[i, c]
            pix2[j] = pix[i]
            idx2[j] = idx[i]
            pass_id2[j] = pass_id[i]
            spot2[j] = spot[i]
        done(ctr, b_ - a_)
