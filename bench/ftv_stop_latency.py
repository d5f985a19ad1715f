"""How long a stop request (Esc in Blender) takes to end an FTV render, phase by phase.

    .venv/bin/python bench/ftv_stop_latency.py                      # fig12 at 512², default settings
    .venv/bin/python bench/ftv_stop_latency.py --scene fig10 --size 256 --delay 0.3
    .venv/bin/python bench/ftv_stop_latency.py --no-full --late 0 --phases "Photon pass"   # one phase

The progress callback is the only place a stop request is seen (the add-on's test_break() runs
inside it), so the latency of a request made at time t is (next callback after t) - t plus what
the render does after that callback returned True. For each phase this asks to stop `--delay`
seconds after the phase's first callback and prints the time from the request to render()'s
return, with the largest gap between callbacks seen in that phase. A full render first (gaps
only, unless --no-full) shows every phase's callback spacing.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.join(REPO, "bench"))

PHASES = ("FTV ray tracing", "FTV glossy vertices", "Photon pass")


def run(scene, settings, stop_phase=None, delay=0.3):
    import native
    calls = []
    state = {"request": None}

    def cb(p):
        now = time.perf_counter()
        calls.append((now, p.phase, p.step, p.steps))
        if stop_phase is None:
            return False
        if state["request"] is None and p.phase == stop_phase:
            state["request"] = now + delay
        return state["request"] is not None and now >= state["request"]
    t0 = time.perf_counter()
    res = native.render(scene, settings, progress=cb)
    t1 = time.perf_counter()
    gaps = {}
    for (ta, _pa, _, _), (tb, pb, _, _) in zip(calls, calls[1:]):
        gaps[pb] = max(gaps.get(pb, 0.0), tb - ta)
    return res, t1 - t0, calls, gaps, (None if state["request"] is None else t1 - state["request"])


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="fig12")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--delay", type=float, default=0.3)
    ap.add_argument("--late", type=float, default=10.0, help="also stop this late in the eye phase")
    ap.add_argument("--no-full", action="store_true")
    ap.add_argument("--photons", type=int, default=None)
    ap.add_argument("--iterations", type=int, default=None)
    ap.add_argument("--phases", default=",".join(PHASES), help="the phases to stop in (comma-separated)")
    args = ap.parse_args(argv)
    from common import load
    import native
    scene = load(args.scene, args.size, args.size)
    kw = {}
    if args.photons:
        kw["ftv_photons"] = args.photons
    if args.iterations:
        kw["ftv_iterations"] = args.iterations
    st = native.Settings(method="FTV", **kw)
    # Warm up the kernels (a process's first render compiles them).
    small = load(args.scene, 32, 32)
    native.render(small, native.Settings(method="FTV", ftv_photons=1000, ftv_iterations=2))
    print(f"{args.scene} {args.size}², {st.ftv_rays_per_pixel} rpp, {st.ftv_photons} photons x "
          f"{st.ftv_iterations}; load {os.getloadavg()[0]:.1f}", flush=True)
    if not args.no_full:
        res, total, calls, gaps, _ = run(scene, st)
        print(f"full render {total:.1f} s; timings " +
              ", ".join(f"{k} {v:.2f}" for k, v in res.timings.items()), flush=True)
        print("  largest gap between callbacks, by phase: " +
              ", ".join(f"{k} {v:.2f} s" for k, v in gaps.items()), flush=True)
        print(f"  vertices {res.state.info}", flush=True)
        big = sorted(((tb - ta, pb, sb) for (ta, *_), (tb, pb, sb, _) in zip(calls, calls[1:])), reverse=True)
        print("  largest gaps (s, phase, step): " + ", ".join(f"{g:.2f} {p} {k}" for g, p, k in big[:8]),
              flush=True)
    stops = [(p, args.delay) for p in args.phases.split(",") if p] + ([("FTV ray tracing", args.late)] if args.late > 0 else [])
    for phase, delay in stops:
        res, total, calls, gaps, lat = run(scene, st, phase, delay)
        if lat is None:
            print(f"stop in {phase!r}: phase not reached", flush=True)
            continue
        last = calls[-1][1]
        print(f"stop in {phase!r} after {delay} s: returned {lat:.2f} s after the request "
              f"(render {total:.1f} s, stopped={res.stopped}, gap in phase {gaps.get(phase, 0):.2f} s, "
              f"last callback {last!r})", flush=True)


if __name__ == "__main__":
    main()
