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
