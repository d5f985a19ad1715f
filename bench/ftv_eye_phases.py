"""FTV's eye phase (§5.3) and glossy vertices (§5.6) alone: CPU and wall seconds, optionally
interleaved with another checkout.

    .venv/bin/python bench/ftv_eye_phases.py --size 256                    # fig12, Table 1's 16 rays per pixel
    .venv/bin/python bench/ftv_eye_phases.py --size 256 --against ../base --pairs 5
    .venv/bin/python bench/ftv_eye_phases.py --size 256 --profile          # cProfile of each phase, threads=1

Each run is a fresh process in its checkout (kernels loaded from their cache, then warmed up by
integrators/warmup.ensure before timing): the Table 1 settings of the scene, the eye phase
(`_FTV.eye_phase`: eye paths, classification, vertex tables), then the glossy vertices
(`_FTV.pt_phase`). CPU time is the process's (all threads: time.process_time), which a loaded
machine disturbs less than wall time. With --against the checkouts alternate (this first in even
pairs, the other first in odd ones) and the per-pair ratios this / other are printed with their
median, beside the load average.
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


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", default="fig12")
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--rpp", type=int, default=16, help="eye rays per pixel (Table 1's fig12: 16)")
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--against", help="another checkout (with its own .venv link)")
    ap.add_argument("--pairs", type=int, default=5)
    ap.add_argument("--profile", action="store_true", help="cProfile each phase on one thread")
    args = ap.parse_args()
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
