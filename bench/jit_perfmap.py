"""PT's radiance calls under `perf`, with the numba kernels' symbols named (a perf map of the cached objects).

    perf record -F 2000 -o /tmp/perf.data .venv/bin/python bench/jit_perfmap.py [SCENE] [CALLS]
    perf report -i /tmp/perf.data --no-children --sort sym

Renders pt_phases' workload (131 072 camera paths of the 128² export of SCENE, default fig12, one thread)
CALLS + 1 times, then writes /tmp/perf-<pid>.map, which perf reads for JIT code: every symbol (with its size,
`nm -S`) of the ELF object inside each loaded kernel's cache file (`__pycache__/*.nbc`), at the address the
process loaded it (`library.get_pointer_to_function`). Helpers that are IR-inlined (or that LLVM inlined)
are part of their caller's symbol; called ones (the sampler, the lights, NRT_incref / NRT_decref) have their
own. With `--call-graph dwarf,64` the caller of a leaf such as NRT_incref is the first 8 bytes of each
sample's user stack (`perf report -D`).
"""
from __future__ import annotations

import glob
import os
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402
from common import load  # noqa: E402


def write_perf_map() -> int:
    """/tmp/perf-<pid>.map for every symbol of the loaded native kernels' cached objects; returns the count."""
    from numba.core.registry import CPUDispatcher
    libs = {}
    for mn, mod in list(sys.modules.items()):
        if not mn.startswith("native") or mod is None or not getattr(mod, "__file__", None):
            continue
        for attr in dir(mod):
            f = getattr(mod, attr, None)
            if isinstance(f, CPUDispatcher):
                for cres in f.overloads.values():
                    libs[cres.library.name] = (mod.__file__, f.__name__, cres.library)
    entries = set()
    for path, name, lib in libs.values():
        stem = os.path.splitext(os.path.basename(path))[0]
        for fn in glob.glob(os.path.join(os.path.dirname(path), "__pycache__", f"{stem}.{name}-*.nbc")):
            with open(fn, "rb") as fh:
                blob = fh.read()
            at = blob.find(b"\x7fELF")
            if at < 0:
                continue
            obj = f"/tmp/jit_perfmap_{os.getpid()}.o"
            with open(obj, "wb") as fh:
                fh.write(blob[at:])
            out = subprocess.run(["nm", "-S", "--defined-only", obj], capture_output=True, text=True).stdout
            os.unlink(obj)
            for line in out.splitlines():
                parts = line.split()
                if len(parts) < 4 or int(parts[1], 16) == 0:
                    continue
                try:
                    ptr = lib.get_pointer_to_function(parts[3])
                except Exception:
                    ptr = 0
                if ptr:
                    entries.add((ptr, int(parts[1], 16), parts[3]))
    with open(f"/tmp/perf-{os.getpid()}.map", "w") as fh:
        for ptr, size, sym in sorted(entries):
            fh.write(f"{ptr:x} {size:x} {sym}\n")
    return len(entries)


def main():
    from native import Settings, kernels
    from native.integrators import path
    scene = sys.argv[1] if len(sys.argv) > 1 else "fig12"
    calls = int(sys.argv[2]) if len(sys.argv) > 2 else 10
    ctx = path.Context(load(scene, 128, 128), Settings(samples=64, filter_type="BOX", threads=1, seed=0,
                                                      max_bounces=8, diffuse_bounces=4, glossy_bounces=4,
                                                      transmission_bounces=8))
    j = np.arange(2 * 65536)
    pixel, index = j % (128 * 128), j // (128 * 128) + 7
    kernels.set_threads(1)
    path.radiance(ctx, pixel, index)
    t0 = time.thread_time()
    for _ in range(calls):
        path.radiance(ctx, pixel, index)
    print(f"{scene}: {(time.thread_time() - t0) / max(calls, 1):.3f} CPU s per radiance call; "
          f"perf map: {write_perf_map()} symbols")


if __name__ == "__main__":
    main()
