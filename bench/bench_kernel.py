"""PT speed: our path tracer vs Cycles, and vs the ray tracer's own limit.

    .venv/bin/python bench/bench_kernel.py [--spp 64] [--size 128] [--reps 3] [--scenes fig02 fig10 fig12]

(a) our PT (native.render, 2 threads) and (b) Cycles CPU (tests/cycles_ref.render_cycles, 2 threads,
the same bounce limits, box filter, equal samples per pixel) on the sample scenes exported at
size × size, in interleaved runs (rep-major, so both renderers see the same drift of the machine,
which varies 25-35 % between minutes here). Our time is the render() call (context, BVH, all
passes; kernels already compiled); Cycles' is bpy.ops.render.render inside its process (scene
sync, BVH and render; without process start-up and file loading), each run with a fresh cache
directory so nothing is reused. Medians are quoted.
(c) rays: every ray our renderer hands to embree (camera + bounce rays, shadow rays) is counted and
timed; the camera and bounce rays of the first pass are replayed through embreex directly (two
threads, as tracer.py splits them) for the tracer's raw throughput, against our end-to-end rays/s.
Also printed: the kernels' cold compile time (fresh numba cache in a subprocess) and warm load.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import ROOT, load, machine, median  # noqa: E402

sys.path.insert(0, ROOT)
from native import Settings, render  # noqa: E402

BOUNCES = dict(max_bounces=8, diffuse_bounces=4, glossy_bounces=4, transmission_bounces=8)
THREADS = 2


def settings(spp, seed):
    return Settings(method="PT", samples=spp, seed=seed, filter_type="BOX", threads=THREADS, **BOUNCES)


def ours(scene, spp, seed):
    t0 = time.perf_counter()
    res = render(scene, settings(spp, seed))
    return time.perf_counter() - t0, res.rgb


def cycles(name, size, spp, seed):
    from tests.cycles_ref import render_cycles
    blend = os.path.join(ROOT, "sample_blends", f"{name}.blend")
    with tempfile.TemporaryDirectory() as d:
        img, info = render_cycles(blend, size, size, spp, seed=seed, max_bounces=8, diffuse=4, glossy=4,
                                  transmission=8, cache_dir=d, return_info=True)
    return info["render_seconds"], img


class CountingTracer:
    """Wraps a native.tracer.Tracer: counts and times every query, keeps the first `keep` closest-hit
    batches (origins, directions) for the replay."""

    def __init__(self, tracer, keep):
        self.t = tracer
        self.keep = keep
        self.n_hit = self.n_shadow = 0
        self.s_hit = self.s_shadow = 0.0
        self.saved = []

    def __getattr__(self, name):
        return getattr(self.t, name)

    def intersect(self, o, d, tmax=None):
        t0 = time.perf_counter()
        h = self.t.intersect(o, d, tmax)
        self.s_hit += time.perf_counter() - t0
        self.n_hit += len(o)
        if len(self.saved) < self.keep:
            self.saved.append((np.array(o, np.float32), np.array(d, np.float32)))
        return h

    def occluded(self, o, d, tmax):
        t0 = time.perf_counter()
        v = self.t.occluded(o, d, tmax)
        self.s_shadow += time.perf_counter() - t0
        self.n_shadow += len(o)
        return v

    def occluded_rows(self, rows, o, d, tmax):
        t0 = time.perf_counter()
        v = self.t.occluded_rows(rows, o, d, tmax)
        self.s_shadow += time.perf_counter() - t0
        self.n_shadow += len(rows)
        return v


def ray_stats(scene, spp):
    """Our render with a counting tracer; then the saved rays replayed through embreex directly."""
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    from native.integrators import path, progressive, pt
    from native.result import Reporter
    st = settings(spp, 0).validated()
    s = scene
    s.validate()
    ctx = path.Context(s, st)
    ctx.tracer = CountingTracer(ctx.tracer, keep=64)
    t0 = time.perf_counter()
    try:
        progressive.run(ctx, pt.estimate, Reporter(None))
    finally:
        ctx.close()
    total = time.perf_counter() - t0
    tr = ctx.tracer
    # Raw embreex on the same camera + bounce rays, split in THREADS parts as tracer.py does.
    es = rtcore_scene.EmbreeScene()
    TriangleMesh(es, np.ascontiguousarray(s.positions, np.float32))
    o = np.concatenate([a for a, _ in tr.saved])
    d = np.concatenate([b for _, b in tr.saved])
    pool = ThreadPoolExecutor(THREADS)
    edges = np.linspace(0, len(o), THREADS + 1).astype(int)
    best = np.inf
    for _ in range(3):
        t1 = time.perf_counter()
        list(pool.map(lambda i: es.run(o[edges[i]:edges[i + 1]], d[edges[i]:edges[i + 1]], output=1), range(THREADS)))
        best = min(best, time.perf_counter() - t1)
    pool.shutdown()
    return {"rays": tr.n_hit + tr.n_shadow, "hit_rays": tr.n_hit, "shadow_rays": tr.n_shadow,
            "total_s": total, "tracer_s": tr.s_hit + tr.s_shadow, "raw_rays_per_s": len(o) / best,
            "ours_hit_rays_per_s_in_tracer": tr.n_hit / max(tr.s_hit, 1e-9)}


def compile_times():
    """Cold (empty numba cache) and warm (cache filled) kernel warm-up, each in a fresh process."""
    code = ("import time; t = time.perf_counter(); from native.integrators import warmup as k; k.ensure(); "
            "print('T', time.perf_counter() - t, k.compile_seconds)")
    out = {}
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        for label in ("cold", "warm"):
            r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True)
            line = [ln for ln in r.stdout.splitlines() if ln.startswith("T ")]
            out[label] = float(line[0].split()[2]) if line else float("nan")
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--size", type=int, default=128)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--scenes", nargs="+", default=["fig02", "fig10", "fig12"])
    ap.add_argument("--no-compile", action="store_true", help="skip the cold/warm compile measurement")
    a = ap.parse_args()
    print(f"# PT kernel benchmark\n\n{machine()}; {a.size}×{a.size}, {a.spp} spp, {THREADS} threads each, "
          f"bounces {BOUNCES}, box filter; {a.reps} interleaved runs, medians.\n")
    if not a.no_compile:
        ct = compile_times()
        print(f"Kernel warm-up in a fresh process: cold (empty numba cache) {ct['cold']:.1f} s, "
              f"warm (cached) {ct['warm']:.1f} s.\n")
    scenes = {n: load(n, a.size, a.size) for n in a.scenes}
    render(scenes[a.scenes[0]], settings(1, 0))                       # compile / load the kernels
    times = {n: {"ours": [], "cycles": []} for n in a.scenes}
    means = {n: {} for n in a.scenes}
    for rep in range(a.reps):
        for n in a.scenes:
            t, img = ours(scenes[n], a.spp, rep)
            times[n]["ours"].append(t)
            means[n]["ours"] = img.reshape(-1, 3).mean(axis=0)
            t, img = cycles(n, a.size, a.spp, rep)
            times[n]["cycles"].append(t)
            means[n]["cycles"] = img.reshape(-1, 3).mean(axis=0)
            print(f"  rep {rep} {n}: ours {times[n]['ours'][-1]:.2f} s, Cycles {times[n]['cycles'][-1]:.2f} s",
                  file=sys.stderr, flush=True)
    print("| scene | ours PT (s) | Cycles (s) | ours / Cycles | runs ours | runs Cycles | image mean ours / Cycles |")
    print("|---|---|---|---|---|---|---|")
    for n in a.scenes:
        o, c = times[n]["ours"], times[n]["cycles"]
        ratio = median(np.array(o) / np.array(c))
        mo, mc = means[n]["ours"], means[n]["cycles"]
        print(f"| {n} | {median(o):.2f} | {median(c):.2f} | {ratio:.2f} | {', '.join(f'{x:.2f}' for x in o)} | "
              f"{', '.join(f'{x:.2f}' for x in c)} | {float(mo.mean() / max(mc.mean(), 1e-12)):.3f} |")
    print("\n(ours / Cycles: median of the per-run ratios; < 1 means we are faster.)\n")
    print("| scene | rays (camera+bounce / shadow) | ours end-to-end Mrays/s | share of time in embree | "
          "embree in our calls, Mrays/s | raw embreex replay, Mrays/s | ours end-to-end / raw |")
    print("|---|---|---|---|---|---|---|")
    stats = {}
    for n in a.scenes:
        r = ray_stats(scenes[n], a.spp)
        stats[n] = r
        e2e = r["rays"] / r["total_s"]
        print(f"| {n} | {r['hit_rays'] / 1e6:.2f} M / {r['shadow_rays'] / 1e6:.2f} M | {e2e / 1e6:.2f} | "
              f"{100 * r['tracer_s'] / r['total_s']:.0f} % | {r['ours_hit_rays_per_s_in_tracer'] / 1e6:.2f} | "
              f"{r['raw_rays_per_s'] / 1e6:.2f} | {e2e / r['raw_rays_per_s']:.2f} |")
    print("\n(raw replay: the camera and bounce rays of the first passes through EmbreeScene.run, closest hit;"
          " shadow rays are cheaper, so 'ours end-to-end / raw' slightly flatters the tracer's limit.)")
    print("\n```json\n" + json.dumps({"times": times, "rays": stats}, default=float) + "\n```")


if __name__ == "__main__":
    main()
