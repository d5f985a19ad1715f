"""numba lights: the one implementation behind native/lights.py's LightSet and the path kernel.

Radiometry and sampling are native/lights.py's (Cycles' conventions); each light type's own
operations (sample_li, pdf_li, sample_le) are in light_types.py, the packed array `lt`
(LightSet.packed()) in light_layout.py. Here: which light, and the dispatch to its type.
Per shading point / ray / photon:

    select(lt, u)                         -> emitter index ∝ power (photon emission)
    select_at(lt, x, u)                   -> NEE's emitter for point x (light_tree.py), its
                                             probability, u's digits left
    pmf_at(lt, x, entry)                  -> that probability for a given emitter (MIS)
    sampled_triangle(lt, x, u_sel)        -> the scene triangle NEE picks there (−1: another emitter)
    sample(lt, p, u_sel, u0, u1)          -> wi, dist, Li, pdf (× selection probability), delta
    intersect(lt, o, d, tmax, camera)     -> t (inf: none), Le, pdf of the closest analytic emitter
    emission_along(lt, o, d, tmax, camera, bsdf_pdf) -> t of the closest, Σ MIS-weighted Le of all
                                             (Cycles' rays pass through lights)
    pdf_mesh(lt, prim, o, x, ng)          -> NEE pdf of a point on an emissive triangle
    escape_term(lt, j, d, camera)         -> Le, pdf of escape term j (world, then angular suns)
    sample_le(lt, u_sel, u_pos, u_dir, u_side, u_tri) -> photon origin, direction, power, spot

camera=True: the ray is a camera ray, which does not see lights with visible_camera off
(Blender's Object > Visibility > Camera); every other ray sees every light.
"""
from __future__ import annotations

import math

from numba import njit

from .geom import mis_power, normalize, row3, upper_bound_at
from . import envmap
from .light_layout import (AREA_DISK, AREA_RECT, CDF, COUNT, EMIT_TRI, ENVMAP_CAM, ESC, FIELD_COUNT, HAS_LIGHTS, HITTABLE, KIND, LRAD,
                           NEE_CDF, NEE_PMF, P_MESH, P_WORLD, PMF, POINT, POS, RADIUS, SCALARS, SPOT, SUN, TRI_CDF, VIS_CAM, length, offset, row, value)
from .light_types import (area_pdf_li, area_point, area_sample_le, area_sample_li, mesh_pdf_li, mesh_sample_le,
                          mesh_sample_li, point_pdf_li, point_sample_le, point_sample_li, spot_factor, sun_pdf_li,
                          sun_sample_le, sun_sample_li, world_pdf_li, world_sample_le, world_sample_li)
from . import light_tree
from .sched import claim, done

NF = FIELD_COUNT
# The packed-array readers under the names native/kernels/path.py uses.
_g, _n = value, length
INF = math.inf

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_JIT)
def select(lt, u):
    """Emitter index ∝ power (n = the mesh group, n + 1 = the world)."""
    m = length(lt, CDF)
    return min(upper_bound_at(lt, offset(lt, CDF), m, u), m - 1)


@njit(**_JIT)
def select_at(lt, x, u):
    """Next-event estimation's emitter for shading point x: (entry, its probability, u's digits
    left for choosing a triangle of the mesh group in [0, 1)). With a light tree (light_tree.py)
    a local emitter is chosen by importance at x and a distant one by NEE_PMF; without, every
    emitter by NEE_PMF (NEE_CDF; native/lights.py: from the irradiance it can give, as Cycles'
    light tree weighs, not the power the photons follow; 0 for a constant world). Entry −1
    (probability 0): nothing can light x."""
    if light_tree.node_count(lt) == 0:
        m = length(lt, NEE_CDF)
        idx = min(upper_bound_at(lt, offset(lt, NEE_CDF), m, u), m - 1)
        n = int(value(lt, SCALARS, COUNT))
        p_mesh = value(lt, SCALARS, P_MESH)
        lo = value(lt, NEE_CDF, n - 1) if n > 0 else 0.0
        return idx, value(lt, NEE_PMF, idx), min(max((u - lo) / max(p_mesh, 1e-30), 0.0), 1.0 - 1e-7)
    p_local = light_tree.p_local(lt)
    if u < p_local:
        entry, p, rest = light_tree.sample(lt, x, u / p_local)
        return entry, p_local * p, min(rest, 1.0 - 1e-7)
    entry = light_tree.sample_distant(lt, min((u - p_local) / (1.0 - p_local), 1.0 - 1e-16))
    if entry < 0:
        return -1, 0.0, 0.0
    return entry, value(lt, NEE_PMF, entry), 0.0


@njit(**_JIT)
def pmf_at(lt, x, entry):
    """The probability that select_at(lt, x, ·) returns entry (MIS of emitters hit by BSDF
    sampling from x)."""
    if light_tree.node_count(lt) == 0 or light_tree.leaf_of(lt, entry) < 0:
        return value(lt, NEE_PMF, entry)
    return light_tree.p_local(lt) * light_tree.pmf(lt, x, entry)


@njit(**_JIT)
def sampled_triangle(lt, p, u_sel):
    """The scene triangle `sample(lt, p, u_sel, ·, ·)` picks, −1 when it picks another emitter
    (next-event estimation skips remapping objects' emissive triangles by it)."""
    if value(lt, SCALARS, HAS_LIGHTS) == 0.0:
        return -1
    n_tri = length(lt, TRI_CDF)
    idx, _p, u_tri = select_at(lt, p, u_sel)
    if n_tri == 0 or idx != int(value(lt, SCALARS, COUNT)):
        return -1
    k = min(upper_bound_at(lt, offset(lt, TRI_CDF), n_tri, u_tri), n_tri - 1)
    return int(value(lt, EMIT_TRI, k))


@njit(**_JIT)
def sample(lt, p, u_sel, u0, u1):
    """Next-event sample toward one emitter chosen for p (select_at; LightSet.sample for one
    point).

    Returns wi (unit), dist (inf: sun, world), Li (delta point: I / d²), pdf (solid angle ×
    selection probability; 0 and Li 0 where invalid), delta."""
    if value(lt, SCALARS, HAS_LIGHTS) == 0.0:
        return (0.0, 0.0, 0.0), INF, (0.0, 0.0, 0.0), 0.0, False
    n = int(value(lt, SCALARS, COUNT))
    idx, p_select, u_tri = select_at(lt, p, u_sel)
    delta = False
    if idx < 0:
        return (0.0, 0.0, 1.0), INF, (0.0, 0.0, 0.0), 0.0, False
    if idx < n:
        kind = int(value(lt, KIND, idx))
        if kind == POINT or kind == SPOT:
            wi, dist, Li, pdf, delta = point_sample_li(lt, idx, p_select, p, u0, u1)
        elif kind == SUN:
            wi, dist, Li, pdf, delta = sun_sample_li(lt, idx, p_select, u0, u1)
        else:
            wi, dist, Li, pdf, delta = area_sample_li(lt, idx, p_select, p, u0, u1)
    elif idx == n:
        # The triangle reuses u_sel's digits left over by the choice of the mesh group.
        wi, dist, Li, pdf = mesh_sample_li(lt, p_select, p, u_tri, u0, u1)
    else:
        wi, dist, Li, pdf = world_sample_li(lt, p_select, u0, u1)
    if not (pdf > 0 and math.isfinite(pdf)):
        return wi, dist, (0.0, 0.0, 0.0), 0.0, delta
    return wi, dist, Li, pdf, delta


@njit(**_JIT)
def pdf_mesh(lt, prim, o, x, ng):
    """NEE pdf (× selection) that sampling from o picks point x on emissive triangle prim."""
    return mesh_pdf_li(lt, pmf_at(lt, o, int(value(lt, SCALARS, COUNT))), prim, o, x, ng)


@njit(**_JIT)
def hit_one(lt, i, o, d, tmax, camera):
    """Emitter i (area light, point/spot sphere or facing disk) on o + t d, 0 < t < tmax (d unit):
    (hit, t, Le toward o, its NEE pdf without the selection probability)."""
    zero = (0.0, 0.0, 0.0)
    if value(lt, HITTABLE, i) == 0.0 or (camera and value(lt, VIS_CAM, i) == 0.0):
        return False, INF, zero, 0.0
    kind = int(value(lt, KIND, i))
    if kind == AREA_RECT or kind == AREA_DISK:
        ok, t, pd = area_pdf_li(lt, i, 1.0, o, d, tmax)
    else:
        ok, t, pd = point_pdf_li(lt, i, 1.0, o, d, tmax)
    if not (ok and math.isfinite(t)):
        return False, INF, zero, 0.0
    L = row(lt, LRAD, i)
    if kind == SPOT:
        c = row(lt, POS, i)
        dl = normalize((o[0] - c[0], o[1] - c[1], o[2] - c[2]))   # −normalize(pos − o)
        f = spot_factor(lt, i, dl)
        L = (L[0] * f, L[1] * f, L[2] * f)
    return True, t, L, pd


@njit(**_JIT)
def intersect(lt, o, d, tmax, camera):
    """Closest analytic emitter on o + t d, 0 < t < tmax (d unit). Returns t (inf: none), Le
    toward o, pdf (NEE pdf × selection)."""
    t_best = tmax
    Le = (0.0, 0.0, 0.0)
    pdf = 0.0
    best = -1
    for i in range(int(value(lt, SCALARS, COUNT))):
        ok, t, L, pd = hit_one(lt, i, o, d, t_best, camera)
        if ok:
            t_best, Le, pdf, best = t, L, pd, i
    if best < 0:
        return INF, Le, pdf
    # The selection probability of the emitter hit, from the ray's origin (the shading point).
    return t_best, Le, pdf * pmf_at(lt, o, best)


@njit(**_JIT)
def any_hittable(lt):
    """Can a ray hit any analytic emitter (area lights, point/spot spheres, facing disks)? Decided
    once per bounce call: scenes without one skip emission_along for every ray."""
    for j in range(int(value(lt, SCALARS, COUNT))):
        if value(lt, HITTABLE, j) != 0.0:
            return True
    return False


@njit(**_JIT)
def emission_along(lt, o, d, tmax, camera, bsdf_pdf):
    """Every analytic emitter on o + t d, 0 < t < tmax: Cycles' rays pass through lights
    (integrator_shade_light adds the light and continues the ray, counting a transparent
    bounce), so each one in front of the surface adds its Le, MIS-weighted against NEE from o
    when the ray was BSDF-sampled (bsdf_pdf > 0; else weight 1). Returns (t of the closest, inf:
    none; Σ weighted Le)."""
    t_first = INF
    e0 = 0.0
    e1 = 0.0
    e2 = 0.0
    for i in range(int(value(lt, SCALARS, COUNT))):
        ok, t, L, pd = hit_one(lt, i, o, d, tmax, camera)
        if ok:
            t_first = min(t_first, t)
            w = mis_power(bsdf_pdf, pd * pmf_at(lt, o, i)) if bsdf_pdf > 0 else 1.0
            e0 += L[0] * w
            e1 += L[1] * w
            e2 += L[2] * w
    return t_first, (e0, e1, e2)


@njit(**_JIT)
def escape_term(lt, j, d, camera):
    """Escape term j for a ray leaving along d: (Le, pdf). value(lt, ESC, j) = −1 is the world
    (camera rays see its camera map when it has one), else a sun's index; camera rays do not see
    suns with visible_camera off (Le = 0, pdf = 0)."""
    i = int(value(lt, ESC, j))
    if i < 0:
        Le, pdf = world_pdf_li(lt, value(lt, SCALARS, P_WORLD), d)
        if camera and length(lt, ENVMAP_CAM) > 0:
            Le = envmap.radiance(lt, offset(lt, ENVMAP_CAM), d)
        return Le, pdf
    if camera and value(lt, VIS_CAM, i) == 0.0:
        return (0.0, 0.0, 0.0), 0.0
    return sun_pdf_li(lt, i, value(lt, NEE_PMF, i), d)


@njit(**_JIT)
def sample_le(lt, u_sel, up0, up1, ud0, ud1, u_side, u_tri):
    """One photon: an emitter chosen ∝ power (select), then its type's sample_le. Returns origin,
    direction, power (zero where not finite) and the spot light whose cone factor applies at
    the first hit (−1: none; spots of radius > 0, native/photons.py)."""
    o = (0.0, 0.0, 0.0)
    d = (0.0, 0.0, 1.0)
    power = (0.0, 0.0, 0.0)
    spot = -1
    if value(lt, SCALARS, HAS_LIGHTS) == 0.0:
        return o, d, power, spot
    n = int(value(lt, SCALARS, COUNT))
    idx = select(lt, u_sel)
    p_select = value(lt, PMF, idx)
    if idx < n:
        kind = int(value(lt, KIND, idx))
        if kind == POINT or kind == SPOT:
            o, d, power = point_sample_le(lt, idx, p_select, up0, up1, ud0, ud1)
            if kind == SPOT and value(lt, RADIUS, idx) > 0:
                spot = idx
        elif kind == SUN:
            o, d, power = sun_sample_le(lt, idx, p_select, up0, up1, ud0, ud1)
        else:
            o, d, power = area_sample_le(lt, idx, p_select, up0, up1, ud0, ud1)
    elif idx == n:
        o, d, power = mesh_sample_le(lt, p_select, u_tri, u_side, up0, up1, ud0, ud1)
    else:
        o, d, power = world_sample_le(lt, p_select, up0, up1, ud0, ud1)
    finite = math.isfinite(power[0]) and math.isfinite(power[1]) and math.isfinite(power[2]) and \
        math.isfinite(o[0]) and math.isfinite(o[1]) and math.isfinite(o[2])
    if not finite:
        power = (0.0, 0.0, 0.0)
    return o, d, power, spot


# -- loops behind LightSet (sched.run kernels; inputs (N, 3) arrays) ------------------------------

@njit(cache=True, nogil=True, error_model="numpy")
def sample_n(ctr, chunk, nrows, lt, p, u_sel, u2, wi, dist, Li, pdf, delta):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            w, ds, L, pd, dl = sample(lt, row3(p, i), u_sel[i], u2[i, 0], u2[i, 1])
            for c in range(3):
                wi[i, c] = w[c]
                Li[i, c] = L[c]
            dist[i] = ds
            pdf[i] = pd
            delta[i] = dl
        done(ctr, b_ - a_)


@njit(cache=True, nogil=True, error_model="numpy")
def intersect_n(ctr, chunk, nrows, lt, o, d, tmax, camera, t_out, Le, pdf):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            t, L, pd = intersect(lt, row3(o, i), row3(d, i), tmax[i], camera)
            t_out[i] = t
            Le[i, 0] = L[0]
            Le[i, 1] = L[1]
            Le[i, 2] = L[2]
            pdf[i] = pd
        done(ctr, b_ - a_)


@njit(cache=True, nogil=True, error_model="numpy")
def pdf_mesh_n(ctr, chunk, nrows, lt, prim, o, x, ng, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            out[i] = pdf_mesh(lt, prim[i], row3(o, i), row3(x, i), row3(ng, i))
        done(ctr, b_ - a_)


@njit(cache=True, nogil=True, error_model="numpy")
def escape_n(ctr, chunk, nrows, lt, d, camera, Le, pdf):
    """Le (T, N, 3), pdf (T, N) of every escape term for rays d (N, 3)."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            for j in range(_n(lt, ESC)):
                L, pd = escape_term(lt, j, row3(d, i), camera)
                Le[j, i, 0] = L[0]
                Le[j, i, 1] = L[1]
                Le[j, i, 2] = L[2]
                pdf[j, i] = pd
        done(ctr, b_ - a_)


@njit(cache=True, nogil=True, error_model="numpy")
def select_n(ctr, chunk, nrows, lt, u, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            out[i] = select(lt, u[i])
        done(ctr, b_ - a_)


@njit(cache=True, nogil=True, error_model="numpy")
def spot_factor_n(ctr, chunk, nrows, lt, idx, d, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            out[i] = spot_factor(lt, idx[i], row3(d, i))
        done(ctr, b_ - a_)


@njit(cache=True, nogil=True, error_model="numpy")
def area_point_n(ctr, chunk, nrows, lt, idx, u, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            q = area_point(lt, idx[i], u[i, 0], u[i, 1])
            out[i, 0] = q[0]
            out[i, 1] = q[1]
            out[i, 2] = q[2]
        done(ctr, b_ - a_)


@njit(cache=True, nogil=True, error_model="numpy")
def sample_le_n(ctr, chunk, nrows, lt, u, o_out, d_out, power_out, spot_out):
    """sample_le for photons (N,) of uniforms u (N, 7) float64: columns u_sel, u_pos (2), u_dir (2),
    u_side, u_tri."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            o, d, power, spot = sample_le(lt, u[i, 0], u[i, 1], u[i, 2], u[i, 3], u[i, 4], u[i, 5], u[i, 6])
            for c in range(3):
                o_out[i, c] = o[c]
                d_out[i, c] = d[c]
                power_out[i, c] = power[c]
            spot_out[i] = spot
        done(ctr, b_ - a_)


@njit(cache=True, nogil=True, error_model="numpy")
def pmf_at_n(ctr, chunk, nrows, lt, x, entry, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            out[i] = pmf_at(lt, row3(x, i), entry[i])
        done(ctr, b_ - a_)


@njit(cache=True, nogil=True, error_model="numpy")
def select_at_n(ctr, chunk, nrows, lt, x, u, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            out[i] = select_at(lt, row3(x, i), u[i])[0]
        done(ctr, b_ - a_)


@njit(cache=True, nogil=True, error_model="numpy")
def sampled_triangle_n(ctr, chunk, nrows, lt, x, u, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            out[i] = sampled_triangle(lt, row3(x, i), u[i])
        done(ctr, b_ - a_)
