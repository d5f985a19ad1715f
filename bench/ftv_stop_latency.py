"""How long a stop request (Esc in Blender) takes to end an FTV render, phase by phase.

    .venv/bin/python bench/ftv_stop_latency.py                          # fig12 at 512², default settings
    .venv/bin/python bench/ftv_stop_latency.py --samples 7 --seed 3
    .venv/bin/python bench/ftv_stop_latency.py --scene fig10 --size 256 --phases "Photon pass"

The progress callback is the only place a stop request is seen (the add-on's test_break() runs
inside it), so the latency of a request made at time t is (next callback after t) - t plus what
the render does after that callback returned True (the wrap-up: the image of what was done).

First a full render records every callback: the phases' time windows (a phase's window runs from
the callback before its first one to its last one, so the work between two phases belongs to the
next) and, for `--draws` request times drawn uniformly in each window, the wait for the next
callback (median, max). Then, per phase, `--samples` renders are stopped at a time drawn
uniformly in that phase's window (offsets from the render's start, `--seed`): the seconds from
the request to render()'s return (median, max), split into the wait for the callback that saw
it and the wrap-up after it. A request is counted in the phase of the callback that saw it.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
sys.path.insert(0, os.path.join(REPO, "bench"))

PHASES = ("FTV ray tracing", "FTV glossy vertices", "Photon pass")
# The photon phase reports "Compiling" first (its gather kernels); a render's own start may too.
PHOTON_COMPILING = "Compiling"


def run(scene, settings, at=None):
    """One render; at: stop at the first callback at or after render start + at seconds.
    Returns (result, t_start, calls [(time, phase, step)], request time, time of the callback
    that returned True, time render() returned)."""
    import native
    calls = []
    state = {"seen": None}
    t0 = time.perf_counter()

    def cb(p):
        now = time.perf_counter()
        phase = p.phase
        state["eye"] = state.get("eye") or phase == PHASES[0]
        if phase == PHOTON_COMPILING and state["eye"]:           # past the eye phase: the photon phase's
            phase = PHASES[2]
        calls.append((now, phase, p.step))
        if at is None or state["seen"] is not None:
            return state["seen"] is not None
        if now - t0 >= at:
            state["seen"] = now
            return True
        return False
    res = native.render(scene, settings, progress=cb)
    t1 = time.perf_counter()
    return res, t0, calls, (None if at is None else t0 + at), state["seen"], t1


def windows(calls, t0):
    """{phase: (start, end)} offsets from t0: from the callback before the phase's first to its last."""
    out = {}
    prev = t0
    for t, ph, _ in calls:
        if ph not in out:
            out[ph] = [prev - t0, t - t0]
        out[ph][1] = t - t0
        prev = t
    return out


def next_callback_waits(calls, t0, win, draws, rng):
    """Wait from a request at a uniform time in the window to the next callback (draws of them)."""
    times = np.array([t - t0 for t, _, _ in calls])
    at = rng.uniform(win[0], win[1], draws)
    nxt = times[np.searchsorted(times, at, side="left").clip(max=len(times) - 1)]
    return nxt - at


def stats(xs):
    xs = np.asarray(xs, float)
    return f"median {np.median(xs):.3f} s, max {xs.max():.3f} s (n={len(xs)})"


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="fig12")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--samples", type=int, default=3, help="stopped renders per phase")
    ap.add_argument("--draws", type=int, default=2000, help="request times drawn per phase in the full render")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--photons", type=int, default=None)
    ap.add_argument("--iterations", type=int, default=None)
    ap.add_argument("--phases", default=",".join(PHASES), help="the phases to stop in (comma-separated)")
    args = ap.parse_args(argv)
    from common import load
    import native
    rng = np.random.default_rng(args.seed)
    scene = load(args.scene, args.size, args.size)
    kw = {}
    if args.photons:
        kw["ftv_photons"] = args.photons
    if args.iterations:
        kw["ftv_iterations"] = args.iterations
    st = native.Settings(method="FTV", **kw)
    # Warm up the kernels (a process's first render compiles them).
    native.render(load(args.scene, 32, 32), native.Settings(method="FTV", ftv_photons=1000, ftv_iterations=2))
    print(f"{args.scene} {args.size}², {st.ftv_rays_per_pixel} rpp, {st.ftv_photons} photons x "
          f"{st.ftv_iterations}; load {os.getloadavg()[0]:.1f}", flush=True)
    res, t0, calls, _, _, t1 = run(scene, st)
    win = windows(calls, t0)
    print(f"full render {t1 - t0:.1f} s; timings " + ", ".join(f"{k} {v:.2f}" for k, v in res.timings.items()),
          flush=True)
    big = sorted(((tb - ta, pb, sb) for (ta, *_), (tb, pb, sb) in zip(calls, calls[1:])), reverse=True)
    print("  largest gaps (s, phase, step): " + ", ".join(f"{g:.2f} {p} {k}" for g, p, k in big[:8]), flush=True)
    phases = [p for p in args.phases.split(",") if p]
    for ph in phases:
        if ph in win:
            w = win[ph]
            print(f"  {ph!r} window {w[0]:.2f}-{w[1]:.2f} s; wait for the next callback: "
                  f"{stats(next_callback_waits(calls, t0, w, args.draws, rng))}", flush=True)
    lat, wait, wrap = {}, {}, {}
    for ph in phases:
        if ph not in win:
            print(f"stop in {ph!r}: phase not reached", flush=True)
            continue
        for at in rng.uniform(win[ph][0], win[ph][1], args.samples):
            res, t0, calls, req, seen, t1 = run(scene, st, at)
            if seen is None:
                print(f"  request at {at:.2f} s: the render ended first", flush=True)
                continue
            got = next(p for t, p, _ in calls if t >= seen)
            lat.setdefault(got, []).append(t1 - req)
            wait.setdefault(got, []).append(seen - req)
            wrap.setdefault(got, []).append(t1 - seen)
            print(f"  request at {at:.2f} s seen in {got!r}: {t1 - req:.3f} s to return "
                  f"(wait {seen - req:.3f}, wrap-up {t1 - seen:.3f}; stopped={res.stopped})", flush=True)
    print(f"load {os.getloadavg()[0]:.1f}", flush=True)
    for ph in lat:
        print(f"stop in {ph!r}: request to return {stats(lat[ph])}; wait {stats(wait[ph])}; "
              f"wrap-up {stats(wrap[ph])}", flush=True)


if __name__ == "__main__":
    main()
