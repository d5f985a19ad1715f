"""Compaction of the wavefront between bounces (integrators/driver.continuation): the surviving
rays' continuations become the next bounce's rays, as a sched.run kernel (every row is one
copy, so the threads share it with no effect on the result)."""
from __future__ import annotations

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
