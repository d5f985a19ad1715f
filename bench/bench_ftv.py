"""FTV benchmark: the paper's Table 1 settings on the sample scenes of Figs. 10-13.

    .venv/bin/python bench/bench_ftv.py                 # sample_blends/fig1{0,1,2,3}.blend, Table 1 (fig13 512×256)
    .venv/bin/python bench/bench_ftv.py --scale 0.25    # 128², same rays per pixel / photons
    .venv/bin/python bench/bench_ftv.py --analogue      # the hand-built scenes of tests/test_ftv.py instead
    .venv/bin/python bench/bench_ftv.py --scenes fig10 --npz fig10=path/to/scene.npz
    .venv/bin/python bench/bench_ftv.py --scenes fig12 --radius-relative 0.02   # another initial radius
    .venv/bin/python bench/bench_ftv.py --direct-samples 0    # the paper's method: all light from photons
    .venv/bin/python bench/bench_ftv.py --against ../base --reps 2   # interleaved with another checkout

Each scene runs in its own process (so peak memory is that render's); prints a markdown table
with our phase times beside the paper's (Table 1, Intel Core i7-8700, 6 cores; this machine has 2),
the re-texturing time of `reapply` (median of 5, a new ramp), peak resident memory, the size of
the kept state and the vertex counts. A scene .npz exported from Blender (native.scene.Scene.save)
replaces the sample scene with --npz name=path. The .blend scenes are exported once through the
add-on's exporter (bench/common.py, cached in .cache/scenes).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import resource
import subprocess
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)

# Table 1 of the paper: settings and measured seconds (ray tracing, photon tracing, accumulation).
TABLE1 = {
    "fig10": dict(res=(512, 512), rpp=4, photons=20000, iterations=100, paper=(0.10, 15.64, 1.35)),
    "fig11": dict(res=(512, 512), rpp=16, photons=20000, iterations=100, paper=(1.12, 11.46, 1.12)),
    "fig12": dict(res=(512, 512), rpp=16, photons=1000, iterations=200, paper=(1.79, 103.82, 4.19)),
    "fig13": dict(res=(512, 256), rpp=16, photons=10000, iterations=1000, paper=(16.64, 3477.12, 27.47)),
}


def build(name, res, npz=None, analogue=False):
    from native import Scene
    from tests import test_ftv as T
    if npz:
        s = Scene.load(npz)
    elif not analogue:
        sys.path.insert(0, os.path.join(REPO, "bench"))
        from common import load
        return load(name, res[0], res[1])
    else:
        s = {"fig10": T.fig10_scene, "fig11": T.fig11_scene, "fig12": T.fig12_scene}[name](res[0])
    s.width, s.height = res
    return s


def _peak_rss_mb() -> float:
    """This process's peak resident set (VmHWM; ru_maxrss would keep the forking parent's)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def run_one(name, scale, npz, seed, analogue=False, radius_relative=None, direct_samples=None):
    import numpy as np
    from native import Settings, render
    from native.integrators import ftv
    cfg = TABLE1[name]
    res = (max(8, int(cfg["res"][0] * scale)), max(8, int(cfg["res"][1] * scale)))
    scene = build(name, res, npz, analogue)
    st = Settings(method="FTV", ftv_rays_per_pixel=cfg["rpp"], ftv_photons=cfg["photons"],
                  ftv_iterations=cfg["iterations"], ftv_alpha=0.6, seed=seed)
    if radius_relative is not None:
        st = dataclasses.replace(st, ftv_radius_relative=radius_relative)
    if direct_samples is not None:
        st = dataclasses.replace(st, ftv_direct_samples=direct_samples)
    t0, c0 = time.perf_counter(), time.process_time()
    result = render(scene, st)
    total, cpu = time.perf_counter() - t0, time.process_time() - c0
    assert np.isfinite(result.image).all()
    # Re-texturing: every remapping object gets a reversed ramp.
    objs = [dataclasses.replace(o, remap=dataclasses.replace(o.remap)) for o in scene.objects]
    for o in objs:
        if o.remap.enabled:
            o.remap.ramp = np.ascontiguousarray(np.asarray(o.remap.ramp)[::-1])
    times = []
    for _ in range(5):
        t = time.perf_counter()
        ftv.reapply(result.state, objs)
        times.append(time.perf_counter() - t)
    out = dict(name=name, res=res, timings=result.timings, total=total, cpu=cpu, retexture=float(np.median(times)),
               direct_samples=st.ftv_direct_samples,
               peak_mb=_peak_rss_mb(),
               state_mb=result.state.nbytes / 2 ** 20, info=result.state.info, cfg=cfg)
    if os.environ.get("BENCH_FTV_SAVE"):
        from native.image_io import write_image
        write_image(os.path.join(os.environ["BENCH_FTV_SAVE"], f"{name}_ftv.png"), result.image)
    return out


def reapply_worst_case(W=512, H=512, rpp=16, objects=2, ramp_size=256):
    """Seconds (median of 5) to re-texture a synthetic state in which every one of the W·H·rpp
    eye paths left a remapping vertex (the worst case of Table 1's Fig. 11/12 settings)."""
    import numpy as np
    from native import Object, Remap
    from native.integrators import ftv
    rng = np.random.default_rng(0)
    V = W * H * rpp
    names = ["Floor"] + [f"R{i}" for i in range(objects)]
    objs = [Object("Floor")] + [Object(n, Remap(enabled=True, ramp=rng.random((ramp_size, 3)).astype(np.float32),
                                                 lookup="CONSTANT" if i % 2 else "LINEAR"))
                                for i, n in enumerate(names[1:])]
    pix = np.tile(np.arange(W * H, dtype=np.int32), rpp)                     # sample-major, as FTV finds them
    st = ftv.FTVState(W, H, np.full(W * H, rpp), np.zeros((W * H, 3)), pixel=pix,
                      obj=rng.integers(1, objects + 1, V).astype(np.int32), kind=np.zeros(V, np.int8),
                      atten=rng.random((V, 3)).astype(np.float32), radiance=rng.random((V, 3)).astype(np.float32),
                      y=rng.random(V), names=names)
    st.sort()
    ftv.reapply(st, objs)                                                     # compile / load kernels
    times = []
    for _ in range(5):
        t = time.perf_counter()
        ftv.reapply(st, objs)
        times.append(time.perf_counter() - t)
    return float(np.median(times)), V


def table(rows):
    def g(r, k):
        return r["timings"].get(k, 0.0)
    lines = ["| scene | size | rays/px | photons × passes | phase | ours (s) | paper (s) |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        c = r["cfg"]
        p = c["paper"]
        head = f"| {r['name']} | {r['res'][0]}×{r['res'][1]} | {c['rpp']} | {c['photons']} × {c['iterations']} "
        ours = [("Ray tracing (eye paths, non-target PT)", g(r, "Ray tracing"), f"{p[0]:.2f}"),
                ("Glossy vertices (PT, §5.6)", g(r, "Glossy vertices (PT)"), "—"),
                (f"Direct light (NEE, {r.get('direct_samples', 0)} samples / vertex)", g(r, "Direct light (NEE)"), "—"),
                ("Compiling (numba; cached after the first run)", g(r, "Compiling"), "—"),
                ("Photon tracing", g(r, "Photon tracing"), f"{p[1]:.2f} (tracing + gather)"),
                ("Photon gather (PPM)", g(r, "Photon gather"), ""),
                ("Progress previews (every 2 s)", g(r, "Previews"), "—"),
                ("Accumulation", g(r, "Accumulation"), f"{p[2]:.2f}"),
                ("**Total**", r["total"], f"{sum(p):.2f}"),
                ("Total CPU (all threads; compiling included)", r.get("cpu", 0.0), "—"),
                ("Re-texturing (`reapply`)", r["retexture"], "—")]
        for i, (ph, v, pp) in enumerate(ours):
            lines.append((head if i == 0 else "| | | | ") + f"| {ph} | {v:.2f} | {pp} |")
    lines.append("")
    lines.append("| scene | PPM vertices | PT vertices (3c) | PT samples/vertex | photons emitted | state (MB) | peak RSS (MB) |")
    lines.append("|---|---|---|---|---|---|---|")
    for r in rows:
        i = r["info"]
        lines.append(f"| {r['name']} | {i.get('ppm_vertices', 0)} | {i.get('pt_vertices', 0)} | "
                     f"{i.get('pt_samples_per_vertex', 0)} | {i.get('photons_emitted', 0)} | {r['state_mb']:.0f} | "
                     f"{r['peak_mb']:.0f} |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default="fig10,fig11,fig12,fig13")
    ap.add_argument("--scale", type=float, default=1.0, help="resolution scale (Table 1 is 512²)")
    ap.add_argument("--npz", action="append", default=[], help="name=path of a scene .npz to use instead")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--analogue", action="store_true", help="hand-built scenes of tests/test_ftv.py")
    ap.add_argument("--radius-relative", type=float, help="ftv_radius_relative (default: the setting's default)")
    ap.add_argument("--direct-samples", type=int,
                    help="ftv_direct_samples (default: the setting's default; 0: the paper's photons-only)")
    ap.add_argument("--against", help="another checkout: each scene's render alternates between the two, in fresh "
                                      "processes, and the per-pair ratios are printed")
    ap.add_argument("--reps", type=int, default=1, help="pairs per scene with --against")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    a = ap.parse_args()
    npz = dict(x.split("=", 1) for x in a.npz)
    if a.one:
        print("JSON " + json.dumps(run_one(a.one, a.scale, npz.get(a.one), a.seed, a.analogue, a.radius_relative,
                                              a.direct_samples)))
        return
    def one(name, repo):
        """run_one in a fresh process on `repo`'s native/ (this script is copied beside it)."""
        script = os.path.abspath(__file__)
        if repo != REPO:
            script = os.path.join(repo, "bench", "_bench_ftv_against.py")
            with open(os.path.abspath(__file__)) as f, open(script, "w") as g:
                g.write(f.read())
        cmd = [sys.executable, script, "--one", name, "--scale", str(a.scale), "--seed", str(a.seed)]
        cmd += ["--analogue"] if a.analogue else []
        cmd += ["--radius-relative", str(a.radius_relative)] if a.radius_relative is not None else []
        cmd += ["--direct-samples", str(a.direct_samples)] if a.direct_samples is not None else []
        cmd += [f"--npz={k}={v}" for k, v in npz.items()]
        out = subprocess.run(cmd, capture_output=True, text=True, cwd=repo)
        js = [ln for ln in out.stdout.splitlines() if ln.startswith("JSON ")]
        if out.returncode or not js:
            print(out.stdout, out.stderr, file=sys.stderr)
            raise SystemExit(f"{name} failed in {repo}")
        r = json.loads(js[-1][5:])
        r["load"] = os.getloadavg()[0]
        print(f"{name} ({repo}): {r['total']:.1f} s, load {r['load']:.1f}", file=sys.stderr)
        return r

    rows = []
    if a.against:
        other = os.path.abspath(a.against)
        print("| scene | rep | this: total − compiling (s) | other (s) | this / other | CPU this / other | "
              "eye, photon tracing, gather (this / other) | load |")
        print("|---|---|---|---|---|---|---|---|")
        for name in a.scenes.split(","):
            for rep in range(a.reps):
                pair = [one(name, REPO), one(name, other)] if rep % 2 == 0 else [None, one(name, other)]
                if pair[0] is None:
                    pair[0] = one(name, REPO)
                t = [r["total"] - r["timings"].get("Compiling", 0.0) for r in pair]
                ph = ", ".join(f"{pair[0]['timings'].get(k, 0.0) / max(pair[1]['timings'].get(k, 0.0), 1e-9):.2f}"
                               for k in ("Ray tracing", "Photon tracing", "Photon gather"))
                cpu = pair[0].get("cpu", 0.0) / max(pair[1].get("cpu", 0.0), 1e-9)
                print(f"| {name} | {rep + 1} | {t[0]:.2f} | {t[1]:.2f} | {t[0] / t[1]:.3f} | {cpu:.3f} | {ph} | "
                      f"{pair[0]['load']:.1f}, {pair[1]['load']:.1f} |", flush=True)
                rows.append(pair[0])
        print()
    else:
        rows = [one(name, REPO) for name in a.scenes.split(",")]
    worst, V = reapply_worst_case()
    print(f"FTV on this machine ({os.cpu_count()} cores); paper: Intel Core i7-8700 (6 cores), Table 1.\n")
    print(table(rows))
    print(f"\nRe-texturing worst case (512² × 16 rays per pixel, every path a remapping vertex: {V} vertices, "
          f"2 objects, 256-entry ramps): {worst:.3f} s (target ≤ 0.25 s).")


if __name__ == "__main__":
    main()
