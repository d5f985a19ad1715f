"""embree's single-ray queries from numba kernels (rtcIntersect1, rtcOccluded1 through their
addresses), scheduled by sched.run like every other kernel: the threads claim chunks of rays, so
a batch is split over them however busy each is, and the hits are written straight into the
state.Hits record the path kernel reads.

The ray is Embree 4's RTCRayHit (rtcore_ray.h), 16-byte aligned, as float32 / uint32 words:
  0-2 org, 3 tnear, 4-6 dir, 7 time, 8 tfar, 9 mask, 10 id, 11 flags      RTCRay (48 bytes)
  12-14 Ng, 15 u, 16 v, 17 primID, 18 geomID, 19 instID[0], 20 instPrimID[0]      RTCHit
set as embreex's EmbreeScene.run sets them (tnear 0, tfar the ray's tmax or 1e37, every id
invalid, mask all ones), so the hits are the ones embreex returns. native/tracer.py builds the
scene and passes the functions' addresses (`fn`) and the scene's handle (`scene`) as integers.
"""
from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from .sched import claim, done

INVALID = 0xFFFFFFFF               # RTC_INVALID_GEOMETRY_ID
TFAR = np.float32(1e37)            # a ray's tmax when none is given (embreex's)
WORDS = 32                         # the ray's buffer (float32 words; RTCRayHit is 21 of them, padded)


@intrinsic
def _call(typingctx, fn, scene, ray):
    """fn(scene, ray, NULL) for a C function void fn(void *, void *, void *) at address fn."""
    sig = types.void(types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        f = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [ptr, ptr, ptr]).as_pointer())
        builder.call(f, [builder.inttoptr(args[1], ptr), builder.inttoptr(args[2], ptr), ir.Constant(ptr, None)])
        return context.get_dummy_value()
    return sig, codegen


@njit(cache=True, nogil=True, inline="always")
def _ray_buffer():
    """(WORDS,) float32 ray buffer starting on a 16-byte boundary, its uint32 view and its address."""
    raw = np.empty(WORDS + 4, np.float32)
    off = ((16 - raw.ctypes.data % 16) % 16) // 4
    f = raw[off:off + WORDS]
    return f, f.view(np.uint32), f.ctypes.data


@njit(cache=True, nogil=True, inline="always")
def _set_ray(f, u, o, d, tmax, i):
    """Ray i of o, d (N, 3) float32 with tmax (N,) float32 (empty: TFAR), its hit cleared."""
    f[0], f[1], f[2], f[3] = o[i, 0], o[i, 1], o[i, 2], 0.0
    f[4], f[5], f[6], f[7] = d[i, 0], d[i, 1], d[i, 2], 0.0
    f[8] = tmax[i] if len(tmax) else TFAR
    u[9], u[10], u[11] = INVALID, 0, 0
    u[17], u[18], u[19], u[20] = INVALID, INVALID, INVALID, INVALID


@njit(cache=True, nogil=True)
def intersect(ctr, chunk, n, fn, scene, o, d, tmax, hits):
    """Closest hits (state.Hits: hit, t (inf on a miss), prim (−1), b1, b2 (0)) of rays o, d (N, 3)
    float32 with tmax (N,) float32 (empty: none); fn the address of rtcIntersect1."""
    hit, t, prim, b1, b2 = hits.hit, hits.t, hits.prim, hits.b1, hits.b2
    f, u, addr = _ray_buffer()
    while True:
        a = claim(ctr, chunk, n)
        if a < 0:
            break
        b = min(n, a + chunk)
        for i in range(a, b):
            _set_ray(f, u, o, d, tmax, i)
            _call(fn, scene, addr)
            p = u[17]
            if p == INVALID:
                hit[i], t[i], prim[i], b1[i], b2[i] = False, np.inf, -1, 0.0, 0.0
            else:
                hit[i], t[i], prim[i], b1[i], b2[i] = True, f[8], p, f[15], f[16]
        done(ctr, b - a)


@njit(cache=True, nogil=True)
def occluded(ctr, chunk, n, fn, scene, o, d, tmax, out):
    """out (N,) bool: does anything lie on rays o, d (N, 3) float32 before tmax (N,) float32; fn the
    address of rtcOccluded1 (which sets tfar to −inf on a hit)."""
    f, u, addr = _ray_buffer()
    while True:
        a = claim(ctr, chunk, n)
        if a < 0:
            break
        b = min(n, a + chunk)
        for i in range(a, b):
            _set_ray(f, u, o, d, tmax, i)
            _call(fn, scene, addr)
            out[i] = f[8] < 0.0
        done(ctr, b - a)


@njit(cache=True, nogil=True)
def occluded_rows(ctr, chunk, n, fn, scene, rows, o, d, tmax, out):
    """`occluded` for the rays rows (K,) int64 of o, d (M, 3) float32 and tmax (M,) float32 (a
    bounce's shadow rays, state.Bounce): out (K,) bool, without gathering the rows first."""
    f, u, addr = _ray_buffer()
    while True:
        a = claim(ctr, chunk, n)
        if a < 0:
            break
        b = min(n, a + chunk)
        for j in range(a, b):
            i = rows[j]
            _set_ray(f, u, o, d, tmax, i)
            _call(fn, scene, addr)
            out[j] = f[8] < 0.0
        done(ctr, b - a)
