"""Named state of the path kernels: the records a bounce reads and writes, and the sampler's dimensions.

A record is a namedtuple of arrays (numba types it as one struct; a field read is an extract, so
the kernels read each field once, before their loops: reading an array out of a tuple inside the
per-ray loop costs an atomic reference-count increment per ray). Every array of a record is
C-contiguous with the dtype stated here, so each kernel compiles once. native/integrators/path.py
allocates them (`rays`, `bounce_outputs`, `scene_arrays`).

    Rays     the wavefront: A rays leaving vertex k − 1 (or the camera)
    Hits     embree's closest hits of those rays
    Bounce   what one bounce writes per ray: shadow ray, continuation, what happened
    Terms    where the terms E_k, D_k, W_k go (a PathRecord vertex, PT's sum or ACP's stacks)
    Scene    triangles, materials, lights, remapping objects and bounce limits of a render

Sampler dimensions (one table; every estimator and test reads these names):
    0-1                          the pixel filter of the camera ray
    bounce_dim(k) + LIGHT_SELECT  light selection at vertex k, + LIGHT_POSITION (2) the point on it,
                  + LOBE          the BSDF lobe, + DIRECTION (2) the sampled direction,
                  + ROULETTE      Russian roulette,
                  + SHADER        a per-hit material's stochastic choices (alpha, variant rows:
                                  native/shading/hit.py)  (PER_BOUNCE dimensions per vertex)
FTV's next-event samples at photon-mapping vertices use dimensions LIGHT_SELECT, LIGHT_POSITION of
their own sampler pixel (integrators/ftv/direct.py, DIRECT_PIXEL_BASE).
"""
from __future__ import annotations

from collections import namedtuple

from numba import njit

FILTER = 0
FIRST_BOUNCE = 2
PER_BOUNCE = 8
LIGHT_SELECT, LIGHT_POSITION, LOBE, DIRECTION, ROULETTE, SHADER = 0, 1, 3, 4, 6, 7


@njit(cache=True, nogil=True)
def bounce_dim(k):
    """First sampler dimension of vertex k."""
    return FIRST_BOUNCE + PER_BOUNCE * k


# Ray flags (Rays.flags, int8): a ray with STOP_AT_REMAP ends at a remapping surface it reaches
# (event REMAPPING, nothing added: the caller classifies it); one with ONLY_REMAP ends anywhere else
# (event LEFT: a specular chain of FTV leaving toward a non-target).
STOP_AT_REMAP, ONLY_REMAP = 1, 2
# Bounce.event (int8).
TRACED, REMAPPING, LEFT = 0, 1, 2

# o, d (A, 3) float64; o32, d32 (A, 3) float32 (embree's copy); beta (A, 3) throughput up to this
# vertex; prev_pdf (A,) BSDF pdf of the ray (0: camera or delta); prev_p (A, 3) its origin;
# cnt (A, 5) int32 diffuse / glossy / transmission bounces and transparent surfaces passed so far
# (a pass-through is a vertex of the wavefront but not a bounce: the path's bounce is k − cnt[3]),
# and transparent-glass transmissions while the path kept the film's transparent background
# (kernels/holdout.py; (A, 4) arrays have no such count);
# terminal (A,) bool: the ray only
# collects emission; pix, idx (A,) int64 sampler pixel and index; row (A,) int64 the path's row in
# the Terms; flags (A,) int8.
Rays = namedtuple("Rays", ["o", "d", "o32", "d32", "beta", "prev_pdf", "prev_p", "cnt", "terminal", "pix", "idx",
                           "row", "flags"])

# hit (A,) bool; t (A,) float32; prim (A,) int64; b1, b2 (A,) float32 barycentrics of corners 1, 2.
Hits = namedtuple("Hits", ["hit", "t", "prim", "b1", "b2"])

# Per ray (A): sh_on bool, sh_o, sh_d (A, 3) float32, sh_t float32: the shadow ray of the light
# sample and sh_c (A, 3) float64 its unoccluded contribution; alive bool: a continuation exists,
# o, d, beta, p (A, 3) float64, pdf (A,), cnt (A, 4) int32, terminal (A,) bool: the continuation
# ray; live bool: the ray reached a surface and may scatter; event int8 (TRACED, REMAPPING, LEFT).
Bounce = namedtuple("Bounce", ["sh_on", "sh_o", "sh_d", "sh_t", "sh_c", "alive", "o", "d", "beta", "pdf", "p", "cnt",
                               "terminal", "live", "event"])

# Rows are paths (Rays.row). E, W (R, 3) float64, obj (R,) int64: a PathRecord vertex's terms, or
# PT's radiance E (W, obj unused), or ACP's stacks (kernels/acp_stack.py: E (N, 3) the eye's
# level's partial sum, W (rows, 8) the pool of remapping levels, partial sum P, throughput T,
# object and link per row; obj unused; top (N,) int64 1 + the row of each path's innermost level,
# free (1,) int64 the pool's next free row);
# n, wi, light_wi (R, 3) and kind (R,) int8: the extras a PathRecord asked for (else empty);
# want (6,) bool: n, wi, light_wi, kind wanted, accumulate (PT's sum), stack (ACP's form);
# T (N,) float64 per path: the camera path's transparency, Σ holdout weight × average throughput
# (+ the world's under Film > Transparent; kernels/holdout.py), empty when not kept.
Terms = namedtuple("Terms", ["E", "W", "obj", "top", "free", "n", "wi", "light_wi", "kind", "want", "T"])

# tri_p (T, 3, 3), tri_n (T, 3, 3), tri_ng (T, 3) float64; tri_mat, tri_obj (T,) int64;
# emissive (M,) bool, emission (M, 3) float64; materials: MaterialTable.packed(), lights:
# LightSet.packed() (flat float64); remap (O,) bool: the remapping objects; skip_remap_emitters:
# next-event estimation ignores emissive triangles of remapping objects (FTV: their light is part
# of the object's own radiance); limits (8,) int64 max_bounces, diffuse, glossy, transmission,
# rr_depth, transparent (Cycles' Transparent bounce limit), film transparent (1: Film > Transparent),
# transparent glass (its roughness threshold in kernels/holdout.GLASS_UNIT, −1: off); shaders: the per-hit shader programs (native/shading/hit.pack: a tuple of arrays;
# materials without a varying program read `materials` as they are); holdout (O,) bool: the
# objects held out (records.Object.holdout: a camera path ends there, kernels/holdout.py).
Scene = namedtuple("Scene", ["tri_p", "tri_n", "tri_ng", "tri_mat", "tri_obj", "emissive", "emission", "materials",
                             "lights", "remap", "skip_remap_emitters", "limits", "shaders", "holdout"])

# Per object o (O,): enabled bool, y_min, y_max, w_min float64, its ramp table
# table[offset[o]:offset[o] + length[o]] ((Σ K_o, 3) float64, offsets and lengths int64) and
# constant bool (CONSTANT lookup, else LINEAR): remap.RemapTable.record.
Ramps = namedtuple("Ramps", ["enabled", "y_min", "y_max", "w_min", "table", "offset", "length", "constant"])
