"""ACP / PT within one process, per repetition, in several checkouts: where ACP's extra CPU time goes.

    .venv/bin/python bench/acp_ratio.py DIR0,DIR1 [REPS] [WxH]

One pt_phases worker per checkout (its own `native`; 131 072 camera paths of fig04's export, 128²
by default, white ramps as bench_acp, one thread, CPU seconds per kernel): each repetition times
PT's path.radiance and ACP's path.radiance_acp back to back in the same worker (the order
alternating), the checkouts in rotated order. Prints per checkout the ratio of the minima, the
median and quartiles of the per-repetition ratios ACP / PT, and the medians of ACP − PT in
`path.shade`, ACP's `unwind` and "python" (the driver and the visibility kernels it calls). The
per-repetition ratio inside one worker is steadier on a shared machine than minima across workers.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pt_phases  # noqa: E402


def main():
    dirs = sys.argv[1].split(",")
    reps = int(sys.argv[2]) if len(sys.argv) > 2 else 21
    size = sys.argv[3] if len(sys.argv) > 3 else "128x128"
    ws = [subprocess.Popen([sys.executable, "-c", pt_phases.WORKER, size, "white"], cwd=os.path.abspath(d), text=True,
                           stdin=subprocess.PIPE, stdout=subprocess.PIPE) for d in dirs]
    res = [[] for _ in dirs]
    loads = []
    try:
        for rep in range(reps):
            order = list(range(len(dirs)))
            order = order[rep % len(order):] + order[:rep % len(order)]
            for s in order:
                r = {}
                for n in (("fig04", "fig04:acp") if rep % 2 == 0 else ("fig04:acp", "fig04")):
                    ws[s].stdin.write(n + "\n")
                    ws[s].stdin.flush()
                    r[n] = json.loads(ws[s].stdout.readline())
                res[s].append(r)
            loads.append(pt_phases.load_average())
    finally:
        for w in ws:
            w.stdin.close()
            w.wait()
    print(f"load {min(loads):.1f}-{max(loads):.1f}, {reps} repetitions, fig04 {size}, 131 072 paths, one thread")
    for s, d in enumerate(dirs):
        pt = np.array([r["fig04"]["total"] for r in res[s]])
        ac = np.array([r["fig04:acp"]["total"] for r in res[s]])
        sh = np.array([r["fig04:acp"]["k:shade"] - r["fig04"]["k:shade"] for r in res[s]])
        uw = np.array([r["fig04:acp"].get("k:unwind", 0.0) for r in res[s]])
        py = np.array([r["fig04:acp"]["python"] - r["fig04"]["python"] for r in res[s]])
        rat = ac / pt
        print(f"{d}: PT min {pt.min():.4f} s, ACP min {ac.min():.4f} s, ratio of minima {ac.min() / pt.min():.4f}; "
              f"ACP / PT per repetition: median {np.median(rat):.4f} (quartiles {np.percentile(rat, 25):.4f}, "
              f"{np.percentile(rat, 75):.4f}); ACP − PT medians: shade {1e3 * np.median(sh):.2f} ms, unwind "
              f"{1e3 * np.median(uw):.2f} ms, python {1e3 * np.median(py):.2f} ms")


if __name__ == "__main__":
    main()
