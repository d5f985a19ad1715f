"""PT: the photorealistic path tracer (NEE + BSDF sampling with MIS, Russian roulette).

Converges to the image Cycles renders of the same scene (tests/test_cycles_match.py).
"""
from __future__ import annotations

from . import path, progressive


def estimate(ctx, pixel, index):
    """One-sample radiance estimates (N, 3) of camera paths (path.trace(...).sweep(), accumulated
    in the kernel without the per-vertex record: path.radiance) and their transparency (N,) (None:
    the image is opaque; kernels/holdout.py)."""
    T = path.transparency(ctx, len(pixel))
    return path.radiance(ctx, pixel, index, T), {}, T


PT = progressive.method("PT", estimate, "Path tracing")
