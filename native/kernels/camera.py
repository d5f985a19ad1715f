"""Camera rays in numba (integrators/driver.camera_rays): Cycles' pixel filter and camera.generate_rays."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import sampler as S
from .sched import claim, done
from .state import FILTER

_J = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_J)
def _filter_offset(table, u):
    """film.filter_offsets for one coordinate: Cycles' lookup_table_read of the inverse-CDF table
    at clamp(u, 0, 1)·(size − 1), minus the pixel centre."""
    size = len(table)
    s = min(max(u, 0.0), 1.0) * (size - 1)
    j0 = min(int(s), size - 1)
    j1 = min(j0 + 1, size - 1)
    t = s - j0
    return (1.0 - t) * table[j0] + t * table[j1] - 0.5


@njit(cache=True, nogil=True, error_model="numpy")
def camera_rays(ctr, chunk, nrows, seed, pixel, index, size, table, view, o_out, d_out):
    """path.camera_rays. pixel (N,) int64 flat ids (row 0 = top), index (N,) int64; size (2,)
    int64 width, height; view (8, 3) float64 (path.Context.camera_setup): rows 0-2 the top-left
    corner, right and down edges of the view frame in camera space, rows 3-5 the camera-to-world
    rotation, row 6 its position, row 7 (perspective, clip start, 0).

    Position in the pixel: film.filter_offsets (Cycles' inverse-CDF table `table` at the sampler's
    dimensions 0-1); ray: camera.generate_rays. Outputs (N, 3) float64 holding float32-rounded
    values, as camera.generate_rays returns float32."""
    width, height = size[0], size[1]
    pos = (view[6, 0], view[6, 1], view[6, 2])
    persp = view[7, 0] != 0.0
    clip_start = view[7, 1]
    key = S.dim_key(seed, FILTER)
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            ux, uy = S.get2k(key, pixel[i], index[i])
            px = (pixel[i] % width) + 0.5 + _filter_offset(table, np.float64(ux))
            py = (pixel[i] // width) + 0.5 + _filter_offset(table, np.float64(uy))
            u = px / width
            v = py / height
            p = (view[0, 0] + u * view[1, 0] + v * view[2, 0],
                 view[0, 1] + u * view[1, 1] + v * view[2, 1],
                 view[0, 2] + u * view[1, 2] + v * view[2, 2])
            if persp:
                ln = math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
                dc = (p[0] / ln, p[1] / ln, p[2] / ln)
                kk = clip_start / -dc[2]
                oc = (dc[0] * kk, dc[1] * kk, dc[2] * kk)
            else:
                oc = (p[0], p[1], -clip_start)
                dc = (0.0, 0.0, -1.0)
            for c in range(3):
                w = oc[0] * view[3 + c, 0] + oc[1] * view[3 + c, 1] + oc[2] * view[3 + c, 2] + pos[c]
                o_out[i, c] = np.float64(np.float32(w))
            dw = (dc[0] * view[3, 0] + dc[1] * view[3, 1] + dc[2] * view[3, 2],
                  dc[0] * view[4, 0] + dc[1] * view[4, 1] + dc[2] * view[4, 2],
                  dc[0] * view[5, 0] + dc[1] * view[5, 1] + dc[2] * view[5, 2])
            ln = math.sqrt(dw[0] * dw[0] + dw[1] * dw[1] + dw[2] * dw[2])
            for c in range(3):
                d_out[i, c] = np.float64(np.float32(dw[c] / ln))
        done(ctr, b_ - a_)
