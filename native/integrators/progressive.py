"""Progressive sample passes over the image, shared by every per-sample estimator (PT, ACP, A1–A3).

A render is a list of passes; each pass takes the next block of sample indices for every pixel,
in chunks of about CHUNK paths. Between chunks the stop request is checked (a stopped render keeps
the samples already added: the film divides by each pixel's own count); after each pass the image
so far is reported.

Every sample value is a pure function of (seed, pixel, sample index) (native/sampler.py), so any
block of sample indices over any block of pixels can be rendered apart (`accumulate`) and the
films' sums added: native/distributed.py renders one frame over a cluster that way. A method is
described once (`Method`: its estimator, its extra passes and its finishing step), and both the
one-process render (Method.render) and the cluster render are built from that.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .. import film as films
from ..remap import RemapTable
from ..result import Result
from . import path, warmup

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


@dataclass(frozen=True)
class FilmContext:
    """What a method's pass_names and finish see: no tracer, so a cluster's client can finish a
    film without building one (path.Context has the same attributes)."""
    scene: object
    settings: object
    remap: RemapTable

    @classmethod
    def of(cls, scene, settings) -> "FilmContext":
        return cls(scene, settings, RemapTable(scene.objects))


@dataclass(frozen=True)
class Method:
    """A per-sample method: estimate(ctx, pixel, index) -> (L (N, 3), {pass: (N, 3)}[, T]), T (N,)
    the samples' transparency (kernels/holdout.py) or None: opaque;
    pass_names(FilmContext) -> names of its extra passes; finish(FilmContext) -> finish(film) ->
    (image (H, W, 3), passes) post-processing the accumulated film (None: the plain mean);
    warm: the warm-up parts its render runs (integrators/warmup.PARTS)."""
    name: str
    estimate: object
    phase: str
    pass_names: object = None
    finish: object = None
    warm: tuple = ("path",)

    def passes(self, fctx) -> tuple:
        return tuple(self.pass_names(fctx)) if self.pass_names else ()

    def finisher(self, fctx):
        return self.finish(fctx) if self.finish else None

    def render(self, scene, settings, reporter) -> Result:
        """The integrator: every sample of every pixel, pass by pass (`run`)."""
        warmup.ensure(reporter, self.warm)
        ctx = path.Context(scene, settings, reporter=reporter)
        ctx.wavefronts = []               # driver.drive's records, reused from chunk to chunk
        try:
            fctx = FilmContext.of(scene, settings)
            return run(ctx, self.estimate, reporter, phase=self.phase, pass_names=self.passes(fctx),
                       finish=self.finisher(fctx))
        finally:
            ctx.close()


def method(name, estimate, phase, pass_names=None, finish=None, warm=Method.warm) -> Method:
    """A per-sample method (its integrator is Method.render; native/integrators/registry.py lists it)."""
    return Method(name, estimate, phase, pass_names, finish, warm)


def accumulate(ctx, estimate, film, a, b, p0=0, on_chunk=None, parts=1) -> tuple:
    """Add sample indices [a, b) of pixels [p0, p0 + film.n) (flat, row 0 at the top) to `film`,
    whose pixel 0 is image pixel p0, in chunks of about CHUNK paths (sample-major).

    on_chunk(fraction of [a, b) done) -> True stops after that chunk. parts > 1 estimates each
    chunk in that many parts with a stop check between them (the film still takes the chunk at
    once: the same sums). Returns (nan_count, stopped).
    """
    n_pix = film.n
    total = n_pix * (b - a)
    sub = max(1, CHUNK // parts)
    nan_count = 0
    for c0 in range(0, total, CHUNK):
        c1 = min(total, c0 + CHUNK)
        pieces, stopped = [], False
        for s0 in range(c0, c1, sub):
            s1 = min(c1, s0 + sub)
            j = np.arange(s0, s1, dtype=np.int64)
            local = j % n_pix                                         # (N,) film pixel
            index = (a + j // n_pix).astype(np.uint32)                # (N,) sample index
            est = tuple(estimate(ctx, local + p0, index))
            pieces.append((local,) + est[:2] + (est[2] if len(est) > 2 else None,))
            if s1 < c1 and on_chunk is not None and on_chunk(s1 / total):
                stopped = True
                break
        if len(pieces) == 1:
            local, L, extra, T = pieces[0]
        else:
            local = np.concatenate([q[0] for q in pieces])
            L = np.concatenate([q[1] for q in pieces])
            extra = {name: np.concatenate([q[2][name] for q in pieces]) for name in pieces[0][2]}
            T = None if pieces[0][3] is None else np.concatenate([q[3] for q in pieces])
        nan_count += film.add(local, L.astype(np.float32))
        film.add_count(local)
        if T is not None:
            film.add_transparent(local, T)
        for name, v in extra.items():
            film.add(local, v.astype(np.float32), name)
        if stopped or (on_chunk is not None and on_chunk(c1 / total)):
            return nan_count, True
    return nan_count, False


def film_image(film, pass_names=(), finish=None) -> tuple:
    """(rgba (H, W, 4) float32, passes) of an accumulated film (alpha: Film.alpha)."""
    if finish is not None:
        img, passes = finish(film)
    else:
        img = film.image("Combined")
        passes = {name: film.image(name) for name in pass_names}
    return film.rgba(img), passes


def run(ctx, estimate, reporter, phase="Path tracing", pass_names=(), finish=None) -> Result:
    """Render ctx.scene with `estimate(ctx, pixel, index) -> (L (N, 3), {pass: (N, 3)})`.

    pass_names: extra passes the estimator fills. finish(film) -> (image (H, W, 3), passes) may
    post-process the accumulated film (method B). Returns a Result.
    """
    s, st = ctx.scene, ctx.settings
    W, H = s.width, s.height
    film = films.Film(W, H, passes=("Combined",) + tuple(pass_names))
    schedule = pass_schedule(st.samples, st.passes)
    nan_count = 0
    done = 0
    stopped = False
    t0 = time.perf_counter()

    def result():
        rgba, passes = film_image(film, pass_names, finish)
        return Result(image=rgba, passes=passes, samples=done, stopped=stopped, nan_count=nan_count,
                      timings={phase: time.perf_counter() - t0})

    # An interactive caller (the viewport) checks for a stop four times as often: a chunk's paths
    # are then estimated in four parts, and the film still takes the chunk at once (the same sums).
    parts = 4 if getattr(reporter, "interactive", False) else 1
    for p_i, (a, b) in enumerate(schedule):
        def on_chunk(f, p_i=p_i):
            return reporter((p_i + f) / len(schedule), phase, p_i + 1, len(schedule))
        bad, stopped = accumulate(ctx, estimate, film, a, b, on_chunk=on_chunk, parts=parts)
        nan_count += bad
        if stopped:
            if not getattr(reporter, "keep_stopped", True):   # the caller discards it: no image
                return Result(image=np.zeros((H, W, 4), np.float32), samples=done, stopped=True,
                              nan_count=nan_count, timings={phase: time.perf_counter() - t0})
            break
        done = b
        # The pass's image, for a caller that shows it (IMAGE's and B's finish costs ~4 % a pass).
        reporter((p_i + 1) / len(schedule), phase, p_i + 1, len(schedule),
                 result=result() if getattr(reporter, "previews", True) else None)
    return result()
