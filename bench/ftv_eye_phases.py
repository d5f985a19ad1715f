"""FTV's eye phase (§5.3) and glossy vertices (§5.6) alone: CPU and wall seconds, optionally
interleaved with another checkout.

    .venv/bin/python bench/ftv_eye_phases.py --size 256                    # fig12, Table 1's 16 rays per pixel
    .venv/bin/python bench/ftv_eye_phases.py --size 256 --against ../base --pairs 5
    .venv/bin/python bench/ftv_eye_phases.py --size 256 --profile          # cProfile of each phase, threads=1
    .venv/bin/python bench/ftv_eye_phases.py --parts --reps 21             # the kernels against their numpy forms
    .venv/bin/python bench/ftv_eye_phases.py --size 128 --breakdown        # CPU seconds per kernel / embree / the rest

Each run is a fresh process in its checkout (kernels loaded from their cache, then warmed up by
integrators/warmup.ensure before timing): the Table 1 settings of the scene, the eye phase
(`_FTV.eye_phase`: eye paths, classification, vertex tables), then the glossy vertices
(`_FTV.pt_phase`). CPU time is the process's (all threads: time.process_time), which a loaded
machine disturbs less than wall time. With --against the checkouts alternate (this first in even
pairs, the other first in odd ones) and the per-pair ratios this / other are printed with their
median, beside the load average.

--breakdown: the eye phase's and the glossy phase's CPU seconds (all threads) inside each
sched.run kernel, inside embree's queries (shadow rays included), inside the classification's
Python (which holds the classify and put_chains kernels) and in the glossy vertices' kernel
records (glossy.kernel_rows); the rest is numpy and Python between the kernels (the driver's
compaction, the vertex tables, the per-pixel sums).

--parts times, interleaved in one process on arrays of an eye chunk's shape (32 768 paths, a
bounce's wavefront in random order, 70 % traced; seed 0), the eye phase's per-bounce pieces that
moved from numpy into kernels against the numpy they replaced (the same results, checked), in
CPU seconds of the process (all threads; a descheduled thread's wait does not count):
the ForwardSink's sum (kernels/per_path.fold_forward), the chains' vertex rows
(kernels/ftv.put_chains) and the continuation's ray selection; GISTYLE_BENCH_THREADS=1 runs the
kernels on one thread (default: one per core).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

WORKER = r'''
import cProfile, json, os, pstats, sys, time
sys.path.insert(0, os.getcwd()); sys.path.insert(0, os.path.join(os.getcwd(), "bench"))
from common import load
from native import Settings
from native.integrators import path, warmup
from native.integrators.ftv import render as R
scene_name, size, rpp, threads, profile = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5] == "1"
scene = load(scene_name, size, size)
st = Settings(method="FTV", ftv_rays_per_pixel=rpp, ftv_photons=1000, ftv_iterations=1, seed=0, threads=threads)
warmup.ensure()
rep = lambda *a, **k: False
ctx = path.Context(scene, st, reporter=rep)
f = R._FTV(ctx, rep)
out = {}
for name, phase in (("eye", f.eye_phase), ("glossy", f.pt_phase)):
    pr = cProfile.Profile() if profile else None
    c0, w0 = time.process_time(), time.perf_counter()
    if pr: pr.enable()
    phase()
    if pr:
        pr.disable()
        print("==", name, file=sys.stderr)
        pstats.Stats(pr, stream=sys.stderr).sort_stats("tottime").print_stats(25)
    out[name] = (time.process_time() - c0, time.perf_counter() - w0)
out["vertices"] = len(f.state.kind)
out["load"] = os.getloadavg()[0]
ctx.close()
print(json.dumps(out))
'''


def one(repo, args, profile=False):
    cmd = [os.path.join(repo, ".venv", "bin", "python"), "-c", WORKER, args.scene, str(args.size), str(args.rpp),
           str(1 if profile else args.threads), "1" if profile else "0"]
    p = subprocess.run(cmd, cwd=repo, capture_output=True, text=True)
    if p.returncode:
        sys.exit(p.stderr[-3000:])
    if profile:
        print(p.stderr)
    return json.loads(p.stdout.strip().splitlines()[-1])


BREAKDOWN = r'''
import collections, os, sys, time
sys.path.insert(0, os.getcwd()); sys.path.insert(0, os.path.join(os.getcwd(), "bench"))
from common import load
from native import Settings
from native.integrators import driver, path, warmup
from native.integrators.ftv import glossy, render as R, vertices
from native.kernels import sched
scene = load(sys.argv[1], int(sys.argv[2]), int(sys.argv[2]))
st = Settings(method="FTV", ftv_rays_per_pixel=int(sys.argv[3]), ftv_photons=1000, ftv_iterations=1, seed=0,
              threads=int(sys.argv[4]))
warmup.ensure()
acc = collections.defaultdict(float)


def timed(label, f):
    def w(*a, **k):
        c0 = time.process_time()
        try:
            return f(*a, **k)
        finally:
            acc[label(*a) if callable(label) else label] += time.process_time() - c0
    return w


run = timed(lambda kernel, *a: "kernel " + kernel.__name__, sched.run)
for mod in (driver, vertices, R):
    mod._run = run
vertices.classify = timed("classification (Python + its kernels)", vertices.classify)
rep = lambda *a, **k: False
ctx = path.Context(scene, st, reporter=rep)
ctx.tracer.intersect = timed("embree intersect", ctx.tracer.intersect)
ctx.tracer.occluded = timed("embree occluded", ctx.tracer.occluded)
if hasattr(glossy, "kernel_rows"):
    glossy.kernel_rows = timed("glossy: the vertices' kernel records", glossy.kernel_rows)
glossy._run = run
f = R._FTV(ctx, rep)
for name, phase in (("eye phase", f.eye_phase), ("glossy vertices", f.pt_phase)):
    acc.clear()
    c0 = time.process_time()
    phase()
    tot = time.process_time() - c0
    print(f"{name} CPU {tot:.3f} s (load {os.getloadavg()[0]:.1f})")
    for k, v in sorted(acc.items(), key=lambda x: -x[1]):
        print(f"  {k:42s} {v:7.3f}  {v / tot:5.1%}")
ctx.close()
'''


def parts(reps: int) -> None:
    """--parts: each piece's numpy form and its kernel, interleaved, median of reps."""
    import time
    sys.path.insert(0, REPO)
    from native.integrators import driver
    from native.integrators.ftv import vertices
    from native.kernels import ftv as ftv_kernels
    from native.kernels import per_path, state
    from native.kernels.sched import run, set_threads
    set_threads(int(os.environ.get("GISTYLE_BENCH_THREADS", "0")))
    rng = np.random.default_rng(0)
    N = 1 << 15
    act = rng.permutation(N).astype(np.int64)
    event = np.where(rng.random(N) < 0.7, state.TRACED, state.REMAPPING).astype(np.int8)
    beta, E0, D0 = rng.random((N, 3)), rng.random((N, 3)), rng.random((N, 3))

    def sum_numpy():
        E, D, L = E0.copy(), D0.copy(), np.zeros((N, 3))
        t0 = time.process_time()
        m = np.flatnonzero(event == state.TRACED)
        rows = act[m]
        L[rows] += beta[m] * (E[rows] + D[rows])
        E[:] = 0.0
        D[:] = 0.0
        return time.process_time() - t0, L

    def sum_kernel():
        E, D, L = E0.copy(), D0.copy(), np.zeros((N, 3))
        t0 = time.process_time()
        run(per_path.fold_forward, N, act, event, beta, E, D, L)
        return time.process_time() - t0, L

    # A classification of K hits, a third of them chains, written into the paths' chain rows.
    K = N // 2
    res = vertices._classified(K)
    for f in res:
        f[...] = rng.random(f.shape) * 4 if f.dtype.kind == "f" else rng.integers(0, 4, f.shape).astype(f.dtype)
    sel = np.sort(rng.choice(N, K, replace=False)).astype(np.int64)
    c3 = np.flatnonzero(rng.random(K) < 1 / 3)
    obj = rng.integers(0, 5, K).astype(np.int64)
    rays = driver.start_rays(rng.random((N, 3)), rng.random((N, 3)), np.arange(N), np.zeros(N, np.int64))
    rays.row[:] = act
    F, C = vertices.CHAIN_FLOATS, vertices.CHAIN_INTS

    def chains_numpy():
        cf, ci = np.zeros((N, vertices.N_CHAIN_FLOATS)), np.zeros((N, vertices.N_CHAIN_INTS), np.int64)
        t0 = time.process_time()
        rows = rays.row[sel[c3]]
        for name in ("p", "n", "ng", "wo", "atten", "wi0", "w0", "Le", "tint"):
            cf[rows, F[name]] = getattr(res, name)[c3]
        cf[rows, F["pdf0"]] = res.pdf0[c3]
        cf[rows, F["delta0"]] = res.delta0[c3]
        ci[rows, C["mat"]] = res.row[c3]
        ci[rows, C["obj"]] = obj[c3]
        ci[rows, C["k"]] = 2
        ci[rows, C["kind0"]] = res.kind0[c3]
        cnt = rays.cnt[sel[c3]]
        ci[rows, C["nd"]], ci[rows, C["ngl"]], ci[rows, C["ntr"]] = cnt[:, 0], cnt[:, 1], cnt[:, 2]
        sub = driver.select_rays(rays, sel)
        return time.process_time() - t0, (cf, ci, sub.row, sub.pix, sub.idx, sub.flags)

    def chains_kernel():
        cf, ci = np.zeros((N, vertices.N_CHAIN_FLOATS)), np.zeros((N, vertices.N_CHAIN_INTS), np.int64)
        t0 = time.process_time()
        sc = sel[c3]
        vertices.put_chains(c3, rays.row[sc], 2, res, obj, rays.cnt[sc], cf, ci)
        sub = (rays.row[sel], rays.pix[sel], rays.idx[sel], rays.flags[sel])
        return time.process_time() - t0, (cf, ci) + sub

    for name, old, new in (("ForwardSink sum", sum_numpy, sum_kernel), ("chain rows + ray selection",
                                                                         chains_numpy, chains_kernel)):
        a, b = old()[1], new()[1]                      # warm, and the same results
        same = all(np.array_equal(x, y) for x, y in zip(a if isinstance(a, tuple) else (a,),
                                                        b if isinstance(b, tuple) else (b,)))
        t_old, t_new = [], []
        for _ in range(reps):
            t_old.append(old()[0])
            t_new.append(new()[0])
        r = np.array(t_new) / np.array(t_old)
        print(f"{name}: numpy {np.median(t_old) * 1e3:.2f} ms, kernel {np.median(t_new) * 1e3:.2f} ms CPU, "
              f"median ratio {np.median(r):.3f} ({reps} pairs, same result: {same}, load {os.getloadavg()[0]:.1f})")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", default="fig12")
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--rpp", type=int, default=16, help="eye rays per pixel (Table 1's fig12: 16)")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--against", help="another checkout (with its own .venv link)")
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("--profile", action="store_true", help="cProfile each phase on one thread")
    ap.add_argument("--parts", action="store_true", help="the per-bounce kernels against their numpy forms")
    ap.add_argument("--reps", type=int, default=21)
    ap.add_argument("--breakdown", action="store_true", help="the eye phase's CPU per kernel (in --against if given)")
    args = ap.parse_args()
    if args.parts:
        parts(args.reps)
        return
    if args.breakdown:
        subprocess.run([sys.executable, "-c", BREAKDOWN, args.scene, str(args.size), str(args.rpp), str(args.threads)],
                       cwd=os.path.abspath(args.against or REPO), check=True)
        return
    if args.profile:
        print(one(REPO, args, profile=True))
        return
    if not args.against:
        r = one(REPO, args)
        print(json.dumps(r))
        return
    other = os.path.abspath(args.against)
    rows = []
    print("| pair | eye CPU this / other (s) | glossy CPU this / other (s) | eye ratio | glossy ratio | load |")
    print("|---|---|---|---|---|---|")
    for i in range(args.pairs):
        order = (REPO, other) if i % 2 == 0 else (other, REPO)
        got = {repo: one(repo, args) for repo in order}
        a, b = got[REPO], got[other]
        re, rg = a["eye"][0] / b["eye"][0], a["glossy"][0] / b["glossy"][0]
        rows.append((re, rg))
        print(f"| {i + 1} | {a['eye'][0]:.2f} / {b['eye'][0]:.2f} | {a['glossy'][0]:.2f} / {b['glossy'][0]:.2f} | "
              f"{re:.3f} | {rg:.3f} | {a['load']:.1f}, {b['load']:.1f} |", flush=True)
        if a["vertices"] != b["vertices"]:
            print(f"  vertex counts differ: {a['vertices']} / {b['vertices']}")
    r = np.array(rows)
    print(f"median CPU ratio this / other: eye {np.median(r[:, 0]):.3f}, glossy {np.median(r[:, 1]):.3f} "
          f"({args.pairs} pairs)")


if __name__ == "__main__":
    main()
