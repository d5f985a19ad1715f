"""Dynamic scheduling of the kernels over threads: chunks claimed with an atomic counter.

Why not numba's `parallel=True`: a parallel region pays a start-up cost on every call (with the
OpenMP layer's default wait policy, more than a thousand times a small loop's serial time on a
machine whose cores are shared), and a statically split region waits for a descheduled thread to
finish its share. So the kernels are serial `nogil` numba loops over chunks of rows, and `run`
starts them on the calling thread and on threads-1 pool threads; every participant claims the
next chunk from an atomic counter until none is left. A thread that is not scheduled simply
claims nothing, and the caller waits only for chunks that are in progress. `run_blocks` does the
same over blocks the caller sized (one block per claim), for kernels that keep a private output
per block.

Every row is written by exactly one chunk, so results do not depend on the thread count or on who
ran which chunk (deterministic).

Kernel convention: `kernel(ctr, chunk, n, *args)`; ctr (2,) int64 = [next row, rows done]:

    while True:
        a = claim(ctr, chunk, n)
        if a < 0:
            break
        b = min(n, a + chunk)
        for i in range(a, b): ...
        done(ctr, b - a)
"""
from __future__ import annotations

import os
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def _fetch_add(typingctx, arr, idx, val):
    """Atomic arr[idx] += val on an int64 array; returns the old value (sequentially consistent)."""
    if not (isinstance(arr, types.Array) and arr.dtype == types.int64):
        return None
    sig = types.int64(arr, types.intp, types.int64)

    def codegen(context, builder, signature, args):
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [args[1]])
        return builder.atomic_rmw("add", ptr, args[2], "seq_cst")
    return sig, codegen


@njit(cache=True, nogil=True)
def claim(ctr, chunk, n):
    """First row of the next unclaimed chunk of rows [0, n), or −1 when all are claimed."""
    a = _fetch_add(ctr, 0, chunk)
    return a if a < n else -1


@njit(cache=True, nogil=True)
def done(ctr, count):
    """Count `count` rows as finished."""
    _fetch_add(ctr, 1, count)


_pool = None
_pool_size = 0
_lock = threading.Lock()
_threads = os.cpu_count() or 1
# Rows below which a call runs on the calling thread only (starting a helper costs ~0.1 ms).
SERIAL_BELOW = 4096
SPIN = 2e-4


def set_threads(threads: int) -> None:
    """Threads that run kernels (0: one per core)."""
    global _threads
    _threads = max(1, int(threads) if threads and threads > 0 else (os.cpu_count() or 1))


def threads() -> int:
    return _threads


def _get_pool(k):
    global _pool, _pool_size
    with _lock:
        if _pool is None or _pool_size < k:
            if _pool is not None:
                _pool.shutdown(wait=False)
            _pool = ThreadPoolExecutor(k, thread_name_prefix="gistyle-kernel")
            _pool_size = k
        return _pool


def run(kernel, n: int, *args, chunk: int | None = None, threads: int | None = None, serial_below: int = SERIAL_BELOW):
    """kernel(ctr, chunk, n, *args) over rows [0, n) on up to `threads` threads (default: set_threads).

    chunk: rows per claim (default: ~32 chunks per thread, at least 128). serial_below: rows below
    which the calling thread runs them alone (lower for a kernel whose rows cost more). Returns the
    caller's kernel return value (kernels that return something run on the calling thread only)."""
    k = _threads if threads is None else max(1, threads)
    if n <= 0:
        return None
    if k == 1 or n < serial_below:
        return kernel(np.zeros(2, np.int64), max(n, 1), n, *args)
    if chunk is None:
        chunk = max(128, -(-n // (32 * k)))
    return _spread(kernel, n, chunk, k, args)


def run_blocks(kernel, blocks: int, *args, threads: int | None = None):
    """kernel(ctr, 1, blocks, *args) over blocks [0, blocks), one block per claim, on up to
    `threads` threads however few blocks there are: for kernels whose caller sized each block
    (a block's rows, or a private output buffer per block so that the sum is the same whichever
    thread ran it)."""
    k = _threads if threads is None else max(1, threads)
    if blocks <= 0:
        return None
    if k == 1 or blocks == 1:
        return kernel(np.zeros(2, np.int64), 1, blocks, *args)
    return _spread(kernel, blocks, 1, min(k, blocks), args)


def _spread(kernel, n: int, chunk: int, k: int, args):
    """The calling thread and k - 1 pool threads claim chunks until none is left."""
    ctr = np.zeros(2, np.int64)
    pool = _get_pool(k - 1)
    futs = [pool.submit(kernel, ctr, chunk, n, *args) for _ in range(k - 1)]
    out = kernel(ctr, chunk, n, *args)
    # Wait only for chunks still in progress on helpers (a helper that never started claims none):
    # polled without sleeping for SPIN seconds (a sleep lasts ~60 µs or more, a chunk's tail less).
    spin = time.perf_counter() + SPIN
    while ctr[1] < n:
        if time.perf_counter() < spin:
            continue
        if all(f.done() for f in futs):
            for f in futs:
                f.result()                                  # re-raise a helper's exception
            if ctr[1] < n:
                raise RuntimeError("kernel chunks were lost")
            break
        time.sleep(2e-5)
    return out
