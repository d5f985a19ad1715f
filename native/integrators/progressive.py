"""Progressive sample passes over the image, shared by every per-sample estimator (PT, ACP, A1–A3).

A render is a list of passes; each pass takes the next block of sample indices for every pixel,
in chunks of about CHUNK paths. Between chunks the stop request is checked (a stopped render keeps
the samples already added: the film divides by each pixel's own count); after each pass the image
so far is reported.
"""
from __future__ import annotations

import time

import numpy as np

from .. import film as films
from ..render import Result

CHUNK = 1 << 16


def pass_schedule(spp: int, passes: int) -> list:
    """Sample-index ranges [(a, b), ...] covering 0..spp.

    passes = 0: automatic — 1, 1, 2, 4 samples (fast first feedback, Sobol-friendly powers of
    two), then blocks of 4. Otherwise `passes` near-equal blocks.
    """
    if passes <= 0:
        edges = [0]
        for step in (1, 1, 2):
            if edges[-1] < spp:
                edges.append(min(spp, edges[-1] + step))
        while edges[-1] < spp:
            edges.append(min(spp, edges[-1] + 4))
    else:
        edges = sorted(set(np.linspace(0, spp, min(passes, spp) + 1).round().astype(int).tolist()))
    return list(zip(edges[:-1], edges[1:]))


def run(ctx, estimate, reporter, phase="Path tracing", pass_names=(), finish=None) -> Result:
    """Render ctx.scene with `estimate(ctx, pixel, index) -> (L (N, 3), {pass: (N, 3)})`.

    pass_names: extra passes the estimator fills. finish(film) -> (image (H, W, 3), passes) may
    post-process the accumulated film (method B). Returns a Result.
    """
    s, st = ctx.scene, ctx.settings
    W, H = s.width, s.height
    film = films.Film(W, H, passes=("Combined",) + tuple(pass_names))
    schedule = pass_schedule(st.samples, st.passes)
    n_pix = W * H
    nan_count = 0
    done = 0
    stopped = False
    t0 = time.perf_counter()

    def result():
        if finish is not None:
            img, passes = finish(film)
        else:
            img = film.image("Combined")
            passes = {name: film.image(name) for name in pass_names}
        rgba = np.concatenate([img, np.ones(img.shape[:2] + (1,), np.float32)], axis=2).astype(np.float32)
        return Result(image=rgba, passes=passes, samples=done, stopped=stopped, nan_count=nan_count,
                      timings={phase: time.perf_counter() - t0})

    # An interactive caller (the viewport) checks for a stop four times as often: a chunk's paths
    # are then estimated in four parts, and the film still takes the chunk at once (the same sums).
    sub = CHUNK // 4 if getattr(reporter, "interactive", False) else CHUNK
    for p_i, (a, b) in enumerate(schedule):
        total = n_pix * (b - a)
        for c0 in range(0, total, CHUNK):
            c1 = min(total, c0 + CHUNK)
            parts = []
            for s0 in range(c0, c1, sub):
                s1 = min(c1, s0 + sub)
                j = np.arange(s0, s1, dtype=np.int64)
                pixel = j % n_pix                                     # (N,) flat pixel, row 0 top
                index = (a + j // n_pix).astype(np.uint32)            # (N,) sample index
                parts.append((pixel,) + tuple(estimate(ctx, pixel, index)))
                if s1 < c1 and reporter((p_i + (s1 / total)) / len(schedule), phase, p_i + 1, len(schedule)):
                    stopped = True
                    break
            if len(parts) == 1:
                pixel, L, extra = parts[0]
            else:
                pixel = np.concatenate([q[0] for q in parts])
                L = np.concatenate([q[1] for q in parts])
                extra = {name: np.concatenate([q[2][name] for q in parts]) for name in parts[0][2]}
            nan_count += film.add(pixel, L.astype(np.float32))
            film.add_count(pixel)
            for name, v in extra.items():
                film.add(pixel, v.astype(np.float32), name)
            if stopped:
                break
            frac = (p_i + (c1 / total)) / len(schedule)
            if reporter(frac, phase, p_i + 1, len(schedule)):
                stopped = True
                break
        if stopped:
            break
        done = b
        reporter((p_i + 1) / len(schedule), phase, p_i + 1, len(schedule), result=result())
    return result()
