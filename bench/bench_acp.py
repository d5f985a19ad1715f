"""ACP benchmarks (issue: ACP must cost no more than PT; §4.3 blur of quantised ramps).

    .venv/bin/python bench/bench_acp.py [--quick] [--reps 5] [--cost-only] [--threads 0]

1. Cost: PT and ACP (white ramp, the paper's Fig. 4 test) on sample_blends/fig04.blend at
   960×540 (--quick: 480×270), interleaved runs in one process; prints the median times and
   their ratio ACP / PT in wall and process CPU seconds (target ≤ 1.02; the paper: 37.04 s / 38.67 s = 0.96).
2. Blur (§4.3, Fig. 5): ACP with a two-colour constant ramp on fig02's sphere at increasing spp;
   the boundary's 10–90 % width in pixels (area of the 10–90 % band / length of the boundary),
   against FTV's where available. Writes docs/acp_blur.png (matplotlib) and prints a table.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import ROOT, load, machine, median, timed  # noqa: E402

from native import Remap, Settings, render  # noqa: E402

RED, BLUE = (1.0, 0.05, 0.05), (0.05, 0.05, 1.0)


def cost(quick: bool, reps: int, threads: int = 0):
    w, h = (480, 270) if quick else (960, 540)
    scene = load("fig04", w, h)
    for o in scene.objects:
        if o.remap.enabled:
            o.remap = Remap(enabled=True, ramp=np.ones((2, 3), np.float32), y_min=0, y_max=1, w_min=0)
    st = Settings(samples=4 if quick else 16, seed=0, threads=threads)
    times = {"PT": [], "ACP": []}
    cpu = {"PT": [], "ACP": []}                                   # process CPU seconds (all threads)
    render(scene, dataclasses.replace(st, samples=1))             # warm-up (imports, JIT, BVH)
    for _ in range(reps):
        for m in ("PT", "ACP"):
            c0 = time.process_time()
            _, dt = timed(render, scene, dataclasses.replace(st, method=m))
            times[m].append(dt)
            cpu[m].append(time.process_time() - c0)
    pt, acp = median(times["PT"]), median(times["ACP"])
    ratios = [a / p for a, p in zip(times["ACP"], times["PT"])]
    cratios = [a / p for a, p in zip(cpu["ACP"], cpu["PT"])]
    print(f"\n## ACP cost (fig04, {w}×{h}, {st.samples} spp, white ramp, {reps} interleaved runs, "
          f"{threads or 'all'} thread(s); load {os.getloadavg()[0]:.1f} at the end)\n")
    print("| method | median wall s | wall runs | median CPU s | CPU runs |\n|---|---|---|---|---|")
    for m in ("PT", "ACP"):
        print(f"| {m} | {median(times[m]):.2f} | {', '.join(f'{t:.2f}' for t in times[m])} | {median(cpu[m]):.2f} | "
              f"{', '.join(f'{t:.2f}' for t in cpu[m])} |")
    print(f"\nACP / PT: median of per-pair ratios {median(ratios):.3f} wall, {median(cratios):.3f} CPU "
          f"(per pair, CPU: {', '.join(f'{r:.3f}' for r in cratios)}; ratio of wall medians {acp / pt:.3f}; "
          f"ratio of CPU minima {min(cpu['ACP']) / min(cpu['PT']):.3f}); target ≤ 1.02, paper 0.958.")
    return median(ratios)


def blur_width(img: np.ndarray, mask: np.ndarray) -> float:
    """10–90 % width in pixels of a red/blue boundary: band area / boundary length.

    f = r / (r + b) is the share of the second ramp colour, independent of the weight w."""
    r, b = img[..., 0].astype(np.float64), img[..., 2].astype(np.float64)
    f = np.where(r + b > 1e-6, r / np.maximum(r + b, 1e-12), np.nan)
    band = mask & (f > 0.1) & (f < 0.9)
    hi = np.where(mask, f > 0.5, False)
    # Boundary length: neighbour pairs (both on the object) that straddle f = 0.5.
    edges = ((hi[:, 1:] != hi[:, :-1]) & mask[:, 1:] & mask[:, :-1]).sum() + \
            ((hi[1:, :] != hi[:-1, :]) & mask[1:, :] & mask[:-1, :]).sum()
    return float(band.sum() / max(edges / np.sqrt(2), 1.0))


def blur(quick: bool):
    size = 128 if quick else 256
    scene = load("fig02", size, size)
    sphere = [i for i, o in enumerate(scene.objects) if o.remap.enabled][0]
    ramp = np.array([RED] * 64 + [BLUE] * 64, np.float32)
    scene.objects[sphere].remap = Remap(enabled=True, ramp=ramp, lookup="CONSTANT", y_min=0.0,
                                        y_max=2 * _median_y(scene, sphere), w_min=0.05)
    # Pixels fully on the sphere: its id buffer from a 1-spp box-filtered PT trace.
    from native.integrators import path
    ctx = path.Context(scene, Settings(filter_type="BOX").validated())
    n = scene.width * scene.height
    rec = path.trace(ctx, np.arange(n), np.zeros(n, np.uint32))
    ctx.close()
    mask = (rec.obj[0] == sphere).reshape(scene.height, scene.width)
    inner = mask.copy()
    inner[1:-1, 1:-1] = mask[1:-1, 1:-1] & mask[:-2, 1:-1] & mask[2:, 1:-1] & mask[1:-1, :-2] & mask[1:-1, 2:]
    spps = (4, 16, 64) if quick else (4, 16, 64, 256, 1024)
    rows = []
    for spp in spps:
        img = render(scene, Settings(method="ACP", samples=spp, seed=1)).rgb
        rows.append((spp, blur_width(img, inner)))
    print(f"\n## ACP boundary blur (fig02 sphere, {size}², two-colour constant ramp, step at the median y)\n")
    print("| spp | 10–90 % width (px) |\n|---|---|")
    for spp, wdt in rows:
        print(f"| {spp} | {wdt:.2f} |")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(5, 3.2))
        ax.semilogx([r[0] for r in rows], [r[1] for r in rows], "o-", label="ACP")
        ax.set_xlabel("samples per pixel")
        ax.set_ylabel("10–90 % boundary width (px)")
        ax.set_title("ACP: blur of a two-colour ramp (§4.3)")
        ax.grid(True, alpha=0.3)
        ax.legend()
        fig.tight_layout()
        os.makedirs(os.path.join(ROOT, "docs"), exist_ok=True)
        fig.savefig(os.path.join(ROOT, "docs", "acp_blur.png"), dpi=120)
        print("\nchart: docs/acp_blur.png")
    except ImportError:
        pass
    return rows


def _median_y(scene, sphere):
    """Median luminance of PT on the sphere (a step there splits it in two)."""
    from native.image_io import luminance
    from native.integrators import path
    ctx = path.Context(scene, Settings(filter_type="BOX").validated())
    n = scene.width * scene.height
    pix = np.tile(np.arange(n), 16)
    idx = np.repeat(np.arange(16, dtype=np.uint32), n)
    rec = path.trace(ctx, pix, idx)
    L = rec.sweep().reshape(16, n, 3).mean(axis=0)
    on = rec.obj[0][:n] == sphere
    ctx.close()
    return float(np.median(luminance(L[on])))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true")
    p.add_argument("--reps", type=int, default=5)
    p.add_argument("--cost-only", action="store_true")
    p.add_argument("--threads", type=int, default=0,
                   help="render threads (0: one per core); 1 makes the CPU time the work alone, without the "
                        "kernel pool's waiting for threads a loaded machine deschedules")
    a = p.parse_args()
    print(f"machine: {machine()}; load {os.getloadavg()[0]:.1f}")
    cost(a.quick, a.reps, a.threads)
    if not a.cost_only:
        blur(a.quick)


if __name__ == "__main__":
    main()
