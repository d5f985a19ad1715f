"""numba kernel of FTV's re-texturing (phase 3): Eq. 1, 2 and 5 fused over the vertices of one
object, run over threads by sched.py (native/ppm.py's `retexture` is its caller)."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .sched import claim, done


@njit(cache=True, nogil=True)
def retexture(ctr, one, blocks, pixel, y, atten, table, constant, lo, hi, wmin, out):
    """out[t, pixel] += atten · w · t(u(y)) for the vertices of one object (Eq. 1, 2, 5).

    The same arithmetic as native.remap (RemapTable.u_of_y, ramp_lookup, convert), fused;
    a sched.run_blocks kernel: block t of `blocks` = out.shape[0] takes the vertices
    [V t / blocks, V (t + 1) / blocks) into its own buffer out[t] (T, n, 3) float64, so the sum
    over blocks does not depend on which thread ran which block.
    """
    V = pixel.shape[0]
    K = table.shape[0]
    span = hi - lo
    while True:
        tb = claim(ctr, 1, blocks)
        if tb < 0:
            break
        a = V * tb // blocks
        b = V * (tb + 1) // blocks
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
        done(ctr, 1)
