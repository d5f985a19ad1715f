"""PPM gather alone (native/ppm.py HitPoints.add_pass), on hit points laid out like Table 1's Fig. 12.

    .venv/bin/python bench/bench_gather.py                               # this checkout, both gathers
    .venv/bin/python bench/bench_gather.py --against ../other-checkout   # interleaved A/B pairs
    .venv/bin/python bench/bench_gather.py --hit-points 1450000 --photons 1000 --passes 200 --reps 3

V hit points cover a unit sphere (one object, outward normals, initial radius 0.05 of the bounding
box's diagonal, as `ftv_radius_relative`); each pass emits K photons onto the part of the sphere
above z = -0.5, so the hit points below are never reached and keep their initial radius, as the
shadowed remapping vertices of a real scene do. Prints the seconds of all passes' gathers per
strategy ("photons": per-photon, "hit points": per-hit-point); with --against, the same run of
another checkout's native/ alternates with this one's in fresh processes and the per-pair ratios
(this / other) and their median are printed. Seeds fixed (numpy default_rng(1)).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def sphere_points(rng, n, z_min=-1.0):
    z = rng.uniform(z_min, 1.0, n)
    phi = rng.uniform(0.0, 2 * np.pi, n)
    s = np.sqrt(1 - z * z)
    p = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)
    return p.astype(np.float32)                                            # (n, 3) float32, also the normals


def run(V, K, passes, strategy) -> dict:
    from native import ppm
    rng = np.random.default_rng(1)
    vpos = sphere_points(rng, V)
    r0 = np.full(V, 0.05 * 2 * np.sqrt(3.0))
    hp = ppm.HitPoints(vpos, vpos, np.zeros(V, np.int32), r0, 0.6)
    hp.strategy = strategy
    ppm.compile()
    photons = [sphere_points(rng, K, z_min=-0.5) for _ in range(passes)]
    power = np.full((K, 3), 1.0 / K, np.float32)
    obj = np.zeros(K, np.int32)
    t0 = time.perf_counter()
    for p in photons:
        hp.add_pass(p, p, power, obj, K)
    seconds = time.perf_counter() - t0
    E = hp.flux_density()
    return {"seconds": seconds, "E_sum": float(E.sum()), "found_last": int(hp.found.sum())}


def child(args):
    sys.path.insert(0, args.repo)
    out = {s: run(args.hit_points, args.photons, args.passes, s) for s in args.strategies.split(",")}
    print("RESULT " + json.dumps(out))


def spawn(repo, args) -> dict:
    cmd = [sys.executable, os.path.abspath(__file__), "--child", "--repo", repo, "--hit-points", str(args.hit_points),
           "--photons", str(args.photons), "--passes", str(args.passes), "--strategies", args.strategies]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=repo, check=True)
    return json.loads([ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")][-1][7:])


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--hit-points", type=int, default=1_450_000)
    p.add_argument("--photons", type=int, default=1000)
    p.add_argument("--passes", type=int, default=200)
    p.add_argument("--strategies", default="photons,hit points")
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--against", help="another checkout whose native/ is compared with this one's")
    p.add_argument("--repo", default=ROOT, help=argparse.SUPPRESS)
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        return child(args)
    repos = [ROOT] + ([os.path.abspath(args.against)] if args.against else [])
    for repo in repos:                                                     # warm numba's caches
        spawn(repo, argparse.Namespace(**{**vars(args), "passes": 1, "hit_points": 1000}))
    rows = {repo: [] for repo in repos}
    for rep in range(args.reps):
        for repo in repos:
            rows[repo].append(spawn(repo, args))
            print(f"rep {rep} {repo}: " + ", ".join(f"{s} {v['seconds']:.2f} s" for s, v in rows[repo][-1].items()),
                  flush=True)
    print(f"\n{args.hit_points} hit points, {args.photons} photons x {args.passes} passes, {args.reps} reps")
    for s in args.strategies.split(","):
        line = f"{s:10s} this: median {np.median([r[s]['seconds'] for r in rows[ROOT]]):.2f} s"
        if args.against:
            other = rows[repos[1]]
            ratios = [a[s]["seconds"] / b[s]["seconds"] for a, b in zip(rows[ROOT], other)]
            same = all(abs(a[s]["E_sum"] - b[s]["E_sum"]) <= 1e-9 * abs(b[s]["E_sum"]) for a, b in zip(rows[ROOT], other))
            line += (f"; other: median {np.median([r[s]['seconds'] for r in other]):.2f} s; this/other per pair "
                     f"{', '.join(f'{x:.2f}' for x in ratios)} (median {np.median(ratios):.2f}); same estimate: {same}")
        print(line)


if __name__ == "__main__":
    main()
