"""ACP (paper §4, Method 1): colour remapping that affects the colour on a path trace.

At every path vertex on a remapping object, the one-sample estimate of the rendering equation
there (Eq. 4: emission + f·Li·|cos|/p, Li being everything the rest of the path returns,
next-event estimation with its MIS weight included) is replaced by w · t(u) (Eq. 1, 2, 5). The
converted value is what the previous vertex receives, so converted colours bleed into the
surroundings, and a path crossing several remapping objects is converted at each (§6).
"""
from __future__ import annotations

from . import path, progressive


def estimate(ctx, pixel, index):
    """ACP estimates (N, 3): Eq. 5 at every remapping vertex of each path, with the converted value
    fed to the vertex before (path.radiance_acp's per-path stacks; beyond its bounce limit, the
    backward sweep of a full path.trace record, the same estimator). No remapping object: PT."""
    T = path.transparency(ctx, len(pixel))              # (N,) or None (pt.estimate)
    if not ctx.remap.any:
        return path.radiance(ctx, pixel, index, T), {}, T
    if ctx.settings.max_bounces <= path.STACK_MAX_BOUNCES:
        return path.radiance_acp(ctx, pixel, index, T), {}, T
    rec = path.trace(ctx, pixel, index, scratch=True, T=T)
    return rec.sweep(ctx.remap), {}, T


ACP = progressive.method("ACP", estimate, "ACP path tracing", warm=("path", "acp"))
