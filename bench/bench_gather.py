"""PPM gather alone (native/ppm.py HitPoints.add_pass): a real FTV render's hit points and photons
replayed, or a synthetic layout like Table 1's Fig. 12.

    .venv/bin/python bench/bench_gather.py --scene fig12 --passes 40     # fig12 at 512², Table 1 budget
    .venv/bin/python bench/bench_gather.py --scene fig12 --against ../other-checkout   # interleaved A/B
    .venv/bin/python bench/bench_gather.py --scene fig11 --passes 100 --strategies "hit points" --cache /tmp/gather
    .venv/bin/python bench/bench_gather.py --hit-points 1450000 --photons 1000 --passes 200 --reps 3

--scene renders the sample scene with FTV at 512² and Table 1's rays per pixel and photons per
pass (bench/bench_ftv.py TABLE1) for --passes passes, records the hit points (remapping vertices
with their initial radii) and every pass's photon deposits (.cache/gather/), then replays those
passes through HitPoints in fresh processes. Without --scene, V hit points cover a unit sphere (one object, outward normals, initial radius 0.05 of the bounding
box's diagonal, as `ftv_radius_relative`); each pass emits K photons onto the part of the sphere
above z = -0.5, so the hit points below are never reached and keep their initial radius, as the
shadowed remapping vertices of a real scene do. Prints the seconds of all passes' gathers per
strategy ("photons": per-photon, "hit points": per-hit-point), wall and CPU (the process's, all
threads); with --against, the same run of another checkout's native/ alternates with this one's in
fresh processes and the per-pair ratios (this / other) and their median are printed. Seeds fixed (numpy default_rng(1)).
"""
from __future__ import annotations

import argparse
import hashlib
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


def synthetic(V, K, passes):
    """Hit points (pos, ngs, obj, r0, alpha) and passes [(pos, ngs, power, obj, emitted)]."""
    rng = np.random.default_rng(1)
    vpos = sphere_points(rng, V)
    hit_points = (vpos, vpos, np.zeros(V, np.int32), np.full(V, 0.05 * 2 * np.sqrt(3.0)), 0.6)
    photons = [sphere_points(rng, K, z_min=-0.5) for _ in range(passes)]
    power = np.full((K, 3), 1.0 / K, np.float32)
    return hit_points, [(p, p, power, np.zeros(K, np.int32), K) for p in photons]


def record(scene_name, passes, cache=None) -> str:
    """Render scene_name with FTV (Table 1 budget, `passes` photon passes) and save what the
    gather saw (in `cache`, default .cache/gather); returns the .npz path (reused when present)."""
    path = os.path.join(cache or os.path.join(ROOT, ".cache", "gather"), f"{scene_name}_{passes}.npz")
    if os.path.exists(path):
        return path
    sys.path.insert(0, os.path.join(ROOT, "bench"))
    from bench_ftv import TABLE1
    from common import load
    from native import Settings, ppm, render
    t1 = TABLE1[scene_name]
    scene = load(scene_name, *t1["res"])
    seen = {"passes": []}
    real_init, real_steps = ppm.HitPoints.__init__, ppm.HitPoints.pass_steps

    def init(self, pos, ngs, obj, r0, alpha, schedule="PROGRESSIVE"):
        # The last hit points made are the render's (ppm.compile's come first): their passes alone.
        seen["hit_points"] = [np.array(pos), np.array(ngs), np.array(obj), np.array(r0)]
        seen["alpha"], seen["passes"] = alpha, []
        real_init(self, pos, ngs, obj, r0, alpha, schedule)

    def steps(self, ppos, pngs, ppow, pobj, n_emitted=0, *rest, **kw):
        seen["passes"].append([np.array(ppos), np.array(pngs), np.array(ppow), np.array(pobj), n_emitted])
        return (yield from real_steps(self, ppos, pngs, ppow, pobj, n_emitted, *rest, **kw))

    ppm.HitPoints.__init__, ppm.HitPoints.pass_steps = init, steps
    try:
        render(scene, Settings(method="FTV", ftv_rays_per_pixel=t1["rpp"], ftv_photons=t1["photons"],
                               ftv_iterations=passes, seed=1))
    finally:
        ppm.HitPoints.__init__, ppm.HitPoints.pass_steps = real_init, real_steps
    os.makedirs(os.path.dirname(path), exist_ok=True)
    arrays = {f"hp{k}": a for k, a in enumerate(seen["hit_points"])}
    arrays["alpha"] = np.array(seen["alpha"])
    for q, (pp, pn, pw, po, ne) in enumerate(seen["passes"]):
        arrays.update({f"p{q}_pos": pp, f"p{q}_ngs": pn, f"p{q}_pow": pw, f"p{q}_obj": po, f"p{q}_n": np.array(ne)})
    np.savez(path, **arrays)
    return path


def recorded(path):
    z = np.load(path)
    n = sum(1 for k in z.files if k.endswith("_pos"))
    hit_points = (z["hp0"], z["hp1"], z["hp2"], z["hp3"], float(z["alpha"]))
    return hit_points, [(z[f"p{q}_pos"], z[f"p{q}_ngs"], z[f"p{q}_pow"], z[f"p{q}_obj"], int(z[f"p{q}_n"]))
                        for q in range(n)]


def run(data, strategy) -> dict:
    from native import ppm
    (pos, ngs, obj, r0, alpha), passes = data
    hp = ppm.HitPoints(pos, ngs, obj, r0, alpha)
    hp.strategy = strategy
    ppm.compile()
    t0, c0 = time.perf_counter(), time.process_time()
    for pp, pn, pw, po, ne in passes:
        hp.add_pass(pp, pn, pw, po, ne)
    seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    E = hp.flux_density()
    return {"seconds": seconds, "cpu": cpu, "E_sum": float(E.sum()), "E_sha1": hashlib.sha1(E.tobytes()).hexdigest(),
            "found_last": int(hp.found.sum()),
            "load": os.getloadavg()[0]}


def child(args):
    sys.path.insert(0, args.repo)
    data = recorded(args.data) if args.data else synthetic(args.hit_points, args.photons, args.passes)
    out = {s: run(data, s) for s in args.strategies.split(",")}
    print("RESULT " + json.dumps(out))


def spawn(repo, args) -> dict:
    cmd = [sys.executable, os.path.abspath(__file__), "--child", "--repo", repo, "--hit-points", str(args.hit_points),
           "--photons", str(args.photons), "--passes", str(args.passes), "--strategies", args.strategies]
    if args.data:
        cmd += ["--data", args.data]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=repo, check=True)
    return json.loads([ln for ln in r.stdout.splitlines() if ln.startswith("RESULT ")][-1][7:])


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--hit-points", type=int, default=1_450_000)
    p.add_argument("--photons", type=int, default=1000)
    p.add_argument("--passes", type=int, default=200)
    p.add_argument("--strategies", default="photons,hit points")
    p.add_argument("--reps", type=int, default=3)
    p.add_argument("--scene", help="record a sample scene's FTV gather (Table 1 budget) and replay it")
    p.add_argument("--cache", help="directory of the --scene recordings (default .cache/gather)")
    p.add_argument("--data", help=argparse.SUPPRESS)
    p.add_argument("--against", help="another checkout whose native/ is compared with this one's")
    p.add_argument("--repo", default=ROOT, help=argparse.SUPPRESS)
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.child:
        return child(args)
    repos = [ROOT] + ([os.path.abspath(args.against)] if args.against else [])
    for repo in repos:                                                     # warm numba's caches
        spawn(repo, argparse.Namespace(**{**vars(args), "passes": 1, "hit_points": 1000, "data": None}))
    if args.scene:
        args.data = record(args.scene, args.passes, args.cache)
    rows = {repo: [] for repo in repos}
    for rep in range(args.reps):
        for repo in repos:
            rows[repo].append(spawn(repo, args))
            print(f"rep {rep} {repo}: " + ", ".join(f"{s} {v['seconds']:.2f} s ({v['cpu']:.2f} s CPU, load "
                                                    f"{v['load']:.1f})" for s, v in rows[repo][-1].items()), flush=True)
    what = (f"{args.scene} (recorded)" if args.scene else f"synthetic, {args.hit_points} hit points, "
            f"{args.photons} photons")
    print(f"\n{what}, {args.passes} passes, {args.reps} reps")
    for s in args.strategies.split(","):
        line = f"{s:10s} this: median {np.median([r[s]['seconds'] for r in rows[ROOT]]):.2f} s"
        if args.against:
            other = rows[repos[1]]
            ratios = [a[s]["seconds"] / b[s]["seconds"] for a, b in zip(rows[ROOT], other)]
            same = all(abs(a[s]["E_sum"] - b[s]["E_sum"]) <= 1e-9 * abs(b[s]["E_sum"]) for a, b in zip(rows[ROOT], other))
            cpu = [a[s]["cpu"] / b[s]["cpu"] for a, b in zip(rows[ROOT], other)]
            bits = all(a[s]["E_sha1"] == b[s]["E_sha1"] for a, b in zip(rows[ROOT], other))
            line += (f"; other: median {np.median([r[s]['seconds'] for r in other]):.2f} s; this/other per pair "
                     f"{', '.join(f'{x:.2f}' for x in ratios)} (median {np.median(ratios):.2f}); CPU this/other "
                     f"{', '.join(f'{x:.2f}' for x in cpu)} (median {np.median(cpu):.2f}); same estimate: {same}, "
                     f"bit for bit: {bits}")
        print(line)


if __name__ == "__main__":
    main()
