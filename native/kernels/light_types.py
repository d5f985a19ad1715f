"""numba scalar operations of each light type (pbrt-v4's lights.h: every light owns SampleLi,
PDF_Li and SampleLe), with the same names on every type:

    <type>_sample_li(lt, i, p_select, p, u...) -> wi, dist, Li, pdf (, delta): next-event estimation
    <type>_pdf_li(lt, i, p_select, o, d, ...)  -> the pdf sample_li would have had for direction d
                                                  from o (with the hit distance, for the hittable)
    <type>_sample_le(lt, i, p_select, u...) -> origin, direction and photon power
                                               β = Le |cos| / (p_select pdf_pos pdf_dir)

p_select is the probability with which the light was chosen (native/kernels/lights.py); every
pdf returned includes it (solid angle × selection; delta lights: the selection probability alone)
for the types point (point and spot lights), sun, area, mesh (the emissive triangles, one group)
and world (constant, or an equirectangular map sampled ∝ its pixels: kernels/envmap.py).
Radiometry is Cycles' (native/lights.py's docstring); the photon weights are
native/photons.py's. `lt` is the packed LightSet (light_layout.py); native/kernels/lights.py
chooses the light and dispatches here.
"""
from __future__ import annotations

import math

from numba import njit

from .geom import (PI, concentric_disk, cosine_hemisphere, cross, dot, frame, normalize, offset_origin, to_world,
                   uniform_cone, uniform_sphere, uniform_triangle, upper_bound_at)
from . import envmap
from .light_layout import (AREA, AREA_DISK, AXIS_X, AXIS_Y, BOUNDS_CENTRE, BOUNDS_RADIUS, COS_HALF, EMIT_TRI, ENVMAP, KIND,
                           LRAD, NORMAL, POS, RADIUS, SCALARS, SOFT, SPOT, SPOT_SMOOTH, TRI_CDF, TRI_LE, TRI_P,
                           TRI_PMF_AREA, WORLD, length, offset, row, value)

INF = math.inf
_JIT = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_JIT)
def spot_factor(lt, i, d):
    """Cycles' spot cone for direction d from light i's centre:
    smoothstep((cos θ − cos(size/2)) / ((1 − cos(size/2))·blend)); blend 0: a hard edge."""
    cos_t = dot(d, row(lt, NORMAL, i))
    cos_half = value(lt, COS_HALF, i)
    smooth = value(lt, SPOT_SMOOTH, i)
    if smooth > 0:
        x = (cos_t - cos_half) / max(smooth, 1e-12)
        x = min(max(x, 0.0), 1.0)
        return x * x * (3 - 2 * x)
    return 1.0 if cos_t > cos_half else 0.0


@njit(**_JIT)
def area_point(lt, i, u0, u1):
    """A uniform point on area light i (rectangle or ellipse)."""
    if int(value(lt, KIND, i)) == AREA_DISK:
        s0, s1 = concentric_disk(u0, u1)
    else:
        s0 = 2.0 * u0 - 1.0
        s1 = 2.0 * u1 - 1.0
    c = row(lt, POS, i)
    ax = row(lt, AXIS_X, i)
    ay = row(lt, AXIS_Y, i)
    return (c[0] + s0 * ax[0] + s1 * ay[0], c[1] + s0 * ax[1] + s1 * ay[1], c[2] + s0 * ax[2] + s1 * ay[2])


@njit(**_JIT)
def _cosine_about(normal, u0, u1):
    """A cosine-weighted direction about the unit normal."""
    t, b = frame(normal)
    return normalize(to_world(cosine_hemisphere(u0, u1), t, b, normal))


@njit(**_JIT)
def _scaled(c, s):
    return (c[0] * s, c[1] * s, c[2] * s)


# -- point and spot lights ------------------------------------------------------------------------

@njit(**_JIT)
def point_sample_li(lt, i, p_select, p, u0, u1):
    """Delta (r = 0: Li = I / d²), a sphere (soft falloff off: a uniform cone of the sphere seen
    from p), or a disk of radius r facing p (soft falloff on); spots × their cone factor."""
    c = row(lt, POS, i)
    r = value(lt, RADIUS, i)
    to_c = (c[0] - p[0], c[1] - p[1], c[2] - p[2])
    d2 = dot(to_c, to_c)
    d = math.sqrt(d2)
    inv = 1.0 / max(d, 1e-30)
    axis = (to_c[0] * inv, to_c[1] * inv, to_c[2] * inv)
    wi = axis
    dist = d
    L = row(lt, LRAD, i)
    pdf = 1.0
    delta = r <= 0
    if delta:
        k = 1.0 / max(d2, 1e-30)
        L = (L[0] * k, L[1] * k, L[2] * k)
    elif value(lt, SOFT, i) == 0.0:
        # The sampled ray hits the sphere at the near root.
        inside = d <= r
        rd = r / max(d, 1e-30)
        sin2 = min(rd * rd, 1.0)
        cos_max = math.sqrt(max(0.0, 1.0 - sin2))
        t, b = frame(axis)
        loc = uniform_cone(u0, u1, cos_max)
        w = (loc[0] * t[0] + loc[1] * b[0] + loc[2] * axis[0], loc[0] * t[1] + loc[1] * b[1] + loc[2] * axis[1],
             loc[0] * t[2] + loc[1] * b[2] + loc[2] * axis[2])
        bq = dot(w, to_c)
        disc = max(bq * bq - (d2 - r * r), 0.0)
        wi = w
        dist = max(bq - math.sqrt(disc), 0.0)
        pdf = 0.0 if inside else 1.0 / (2 * PI * max(1.0 - cos_max, 1e-12))
    else:
        # Soft falloff: a disk of radius r at c facing p, uniform in area.
        ax = (-axis[0], -axis[1], -axis[2])
        t, b = frame(ax)
        q0, q1 = concentric_disk(u0, u1)
        q0 *= r
        q1 *= r
        pl = (c[0] + q0 * t[0] + q1 * b[0], c[1] + q0 * t[1] + q1 * b[1], c[2] + q0 * t[2] + q1 * b[2])
        v = (pl[0] - p[0], pl[1] - p[1], pl[2] - p[2])
        dd2 = dot(v, v)
        dd = math.sqrt(dd2)
        k = 1.0 / max(dd, 1e-30)
        w = (v[0] * k, v[1] * k, v[2] * k)
        cos_l = abs(dot(w, ax))
        wi = w
        dist = dd
        pdf = dd2 / max(PI * r * r * cos_l, 1e-30)
    if int(value(lt, KIND, i)) == SPOT:
        f = spot_factor(lt, i, (-axis[0], -axis[1], -axis[2]))
        L = (L[0] * f, L[1] * f, L[2] * f)
    return wi, dist, L, pdf * p_select, delta


@njit(**_JIT)
def point_pdf_li(lt, i, p_select, o, d, t_best):
    """Ray o + t d (d unit) against the sphere (or, soft falloff, the disk facing o) of point or
    spot light i: (hit before t_best, t, the solid-angle pdf of point_sample_li from o)."""
    c = row(lt, POS, i)
    rr = value(lt, RADIUS, i)
    if value(lt, SOFT, i) != 0.0:
        to_c = (c[0] - o[0], c[1] - o[1], c[2] - o[2])
        dc = math.sqrt(dot(to_c, to_c))
        kk = -1.0 / max(dc, 1e-30)
        nrm = (to_c[0] * kk, to_c[1] * kk, to_c[2] * kk)
        denom = dot(d, nrm)
        t = dc / -denom
        q = (o[0] + t * d[0] - c[0], o[1] + t * d[1] - c[1], o[2] + t * d[2] - c[2])
        inside = dot(q, q) <= rr * rr
        ok = denom < 0 and t > 0 and t < t_best and inside
        return ok, t, t * t / max(PI * rr * rr * -denom, 1e-30) * p_select
    oc = (o[0] - c[0], o[1] - c[1], o[2] - c[2])
    bq = dot(oc, d)
    cq = dot(oc, oc) - rr * rr
    disc = bq * bq - cq
    t = -bq - math.sqrt(disc) if disc >= 0 else math.nan
    ok = disc > 0 and cq > 0 and t > 0 and t < t_best
    sin2 = min(rr * rr / max(dot(oc, oc), 1e-30), 1.0)
    cos_max = math.sqrt(1 - sin2)
    return ok, t, 1.0 / (2 * PI * max(1 - cos_max, 1e-12)) * p_select


@njit(**_JIT)
def point_sample_le(lt, i, p_select, up0, up1, ud0, ud1):
    """r = 0: from the centre, uniform on the sphere (spot: uniform in its cone, times the cone
    factor): β = I / pdf_dir. r > 0: a uniform point on the sphere, a cosine direction about
    its normal: β = L · 4π r² · π (a spot's cone factor applies at the first hit, photons.py).
    Returns o, d, β."""
    L = row(lt, LRAD, i)
    r = value(lt, RADIUS, i)
    c = row(lt, POS, i)
    if r <= 0:
        cos_half = value(lt, COS_HALF, i)
        if int(value(lt, KIND, i)) == SPOT and cos_half > -1.0:
            axis = row(lt, NORMAL, i)
            t, b = frame(axis)
            d = normalize(to_world(uniform_cone(ud0, ud1, cos_half), t, b, axis))
            pdf_dir = 1.0 / (2 * PI * (1.0 - cos_half))
            return c, d, _scaled(L, spot_factor(lt, i, d) / (pdf_dir * p_select))
        return c, uniform_sphere(ud0, ud1), _scaled(L, 4 * PI / p_select)
    normal = uniform_sphere(up0, up1)
    d = _cosine_about(normal, ud0, ud1)
    k = r * (1 + 1e-6)
    o = (c[0] + normal[0] * k, c[1] + normal[1] * k, c[2] + normal[2] * k)
    return o, d, _scaled(L, 4 * PI * r * r * PI / p_select)


# -- sun ------------------------------------------------------------------------------------------

@njit(**_JIT)
def sun_sample_li(lt, i, p_select, u0, u1):
    """A delta direction (angle 0) or a uniform cone of half-angle angle/2."""
    nr = row(lt, NORMAL, i)
    toward = (-nr[0], -nr[1], -nr[2])
    cos_max = value(lt, COS_HALF, i)
    if cos_max >= 1.0:
        return toward, INF, row(lt, LRAD, i), 1.0 * p_select, True
    t, b = frame(toward)
    loc = uniform_cone(u0, u1, cos_max)
    w = (loc[0] * t[0] + loc[1] * b[0] + loc[2] * toward[0], loc[0] * t[1] + loc[1] * b[1] + loc[2] * toward[1],
         loc[0] * t[2] + loc[1] * b[2] + loc[2] * toward[2])
    return w, INF, row(lt, LRAD, i), 1.0 / (2 * PI * max(1.0 - cos_max, 1e-12)) * p_select, False


@njit(**_JIT)
def sun_pdf_li(lt, i, p_select, d):
    """(Le, solid-angle pdf) of an angular sun for a ray leaving along d (0 outside its cone)."""
    nr = row(lt, NORMAL, i)
    cos_half = value(lt, COS_HALF, i)
    if -(d[0] * nr[0] + d[1] * nr[1] + d[2] * nr[2]) >= cos_half:
        return row(lt, LRAD, i), p_select / (2 * PI * (1.0 - cos_half))
    return (0.0, 0.0, 0.0), 0.0


@njit(**_JIT)
def sun_sample_le(lt, i, p_select, up0, up1, ud0, ud1):
    """A uniform point on a disk perpendicular to the travel direction, of the scene's bounding
    radius R (widened for an angular sun so that tilted rays still cover the scene), just outside
    the bounding sphere. Delta: β = S π R²; angle > 0: a uniform direction in the cone,
    β = L cos · π R_d² / pdf_dir."""
    axis = row(lt, NORMAL, i)                                        # the travel direction
    t, b = frame(axis)
    cos_max = value(lt, COS_HALF, i)
    R = value(lt, SCALARS, BOUNDS_RADIUS)
    c = (value(lt, SCALARS, BOUNDS_CENTRE), value(lt, SCALARS, BOUNDS_CENTRE + 1), value(lt, SCALARS, BOUNDS_CENTRE + 2))
    if cos_max >= 1.0:
        Rd = R
        d = axis
        cos_w = 1.0
        pdf_dir = 1.0
    else:
        half = math.acos(cos_max)
        Rd = R * (1.0 + 2.02 * math.tan(min(half, 1.2)))
        loc = uniform_cone(ud0, ud1, cos_max)
        d = normalize(to_world(loc, t, b, axis))
        cos_w = loc[2]
        pdf_dir = 1.0 / (2 * PI * (1.0 - cos_max))
    q0, q1 = concentric_disk(up0, up1)
    q0 *= Rd
    q1 *= Rd
    k = 1.01 * R
    o = (c[0] - axis[0] * k + q0 * t[0] + q1 * b[0], c[1] - axis[1] * k + q0 * t[1] + q1 * b[1],
         c[2] - axis[2] * k + q0 * t[2] + q1 * b[2])
    return o, d, _scaled(row(lt, LRAD, i), cos_w * PI * Rd * Rd / (pdf_dir * p_select))


# -- area lights ----------------------------------------------------------------------------------

@njit(**_JIT)
def area_sample_li(lt, i, p_select, p, u0, u1):
    """A uniform point on the shape; one-sided toward local −Z."""
    pl = area_point(lt, i, u0, u1)
    v = (pl[0] - p[0], pl[1] - p[1], pl[2] - p[2])
    d2 = dot(v, v)
    d = math.sqrt(d2)
    k = 1.0 / max(d, 1e-30)
    w = (v[0] * k, v[1] * k, v[2] * k)
    cos_l = -dot(w, row(lt, NORMAL, i))                  # > 0: p is in front
    L = row(lt, LRAD, i)
    if cos_l > 0:
        return w, d, L, d2 / max(value(lt, AREA, i) * cos_l, 1e-30) * p_select, False
    return w, d, (L[0] * 0.0, L[1] * 0.0, L[2] * 0.0), 0.0, False


@njit(**_JIT)
def area_pdf_li(lt, i, p_select, o, d, t_best):
    """Ray o + t d (d unit) against the front face of area light i: (hit before t_best, t, the
    solid-angle pdf of area_sample_li from o)."""
    c = row(lt, POS, i)
    nrm = row(lt, NORMAL, i)
    denom = dot(d, nrm)
    t = ((c[0] - o[0]) * nrm[0] + (c[1] - o[1]) * nrm[1] + (c[2] - o[2]) * nrm[2]) / denom
    q = (o[0] + t * d[0] - c[0], o[1] + t * d[1] - c[1], o[2] + t * d[2] - c[2])
    ax = row(lt, AXIS_X, i)
    ay = row(lt, AXIS_Y, i)
    s = dot(q, ax) / dot(ax, ax)
    r = dot(q, ay) / dot(ay, ay)
    if int(value(lt, KIND, i)) == AREA_DISK:
        inside = s * s + r * r <= 1
    else:
        inside = abs(s) <= 1 and abs(r) <= 1
    ok = denom < 0 and t > 0 and t < t_best and inside
    return ok, t, t * t / max(value(lt, AREA, i) * -denom, 1e-30) * p_select


@njit(**_JIT)
def area_sample_le(lt, i, p_select, up0, up1, ud0, ud1):
    """A uniform point on the shape, a cosine direction about local −Z: β = L π A."""
    pl = area_point(lt, i, up0, up1)
    normal = row(lt, NORMAL, i)
    d = _cosine_about(normal, ud0, ud1)
    o = (pl[0] + normal[0] * 1e-7, pl[1] + normal[1] * 1e-7, pl[2] + normal[2] * 1e-7)
    return o, d, _scaled(row(lt, LRAD, i), PI * value(lt, AREA, i) / p_select)


# -- emissive triangles (one group) ---------------------------------------------------------------

@njit(**_JIT)
def _triangle(lt, k):
    t0 = offset(lt, TRI_P) + 9 * k
    return ((lt[t0], lt[t0 + 1], lt[t0 + 2]), (lt[t0 + 3], lt[t0 + 4], lt[t0 + 5]),
            (lt[t0 + 6], lt[t0 + 7], lt[t0 + 8]))


@njit(**_JIT)
def _triangle_point(a, bb, cc, u0, u1):
    b0, b1, b2 = uniform_triangle(u0, u1)
    return (b0 * a[0] + b1 * bb[0] + b2 * cc[0], b0 * a[1] + b1 * bb[1] + b2 * cc[1],
            b0 * a[2] + b1 * bb[2] + b2 * cc[2])


@njit(**_JIT)
def mesh_sample_li(lt, p_select, p, u_tri, u0, u1):
    """One triangle ∝ area × luminance (by u_tri), a uniform point on it; two-sided."""
    n_tri = length(lt, TRI_CDF)
    if n_tri == 0:
        return (0.0, 0.0, 0.0), INF, (0.0, 0.0, 0.0), 0.0
    k = min(upper_bound_at(lt, offset(lt, TRI_CDF), n_tri, u_tri), n_tri - 1)
    a, bb, cc = _triangle(lt, k)
    pl = _triangle_point(a, bb, cc, u0, u1)
    ng = normalize(cross((bb[0] - a[0], bb[1] - a[1], bb[2] - a[2]), (cc[0] - a[0], cc[1] - a[1], cc[2] - a[2])))
    v = (pl[0] - p[0], pl[1] - p[1], pl[2] - p[2])
    d2 = dot(v, v)
    d = math.sqrt(d2)
    kk = 1.0 / max(d, 1e-30)
    w = (v[0] * kk, v[1] * kk, v[2] * kk)
    cos_l = abs(dot(w, ng))
    pdf_area = value(lt, TRI_PMF_AREA, int(value(lt, EMIT_TRI, k)))
    return w, d, row(lt, TRI_LE, k), pdf_area * d2 / max(cos_l, 1e-30) * p_select


@njit(**_JIT)
def mesh_pdf_li(lt, p_select, prim, o, x, ng):
    """The pdf that mesh_sample_li from o picks point x on emissive
    triangle prim of geometric normal ng."""
    v = (x[0] - o[0], x[1] - o[1], x[2] - o[2])
    d2 = dot(v, v)
    cos_l = abs(dot(v, ng)) / max(math.sqrt(d2), 1e-30)
    return p_select * value(lt, TRI_PMF_AREA, prim) * d2 / max(cos_l, 1e-30)


@njit(**_JIT)
def mesh_sample_le(lt, p_select, u_tri, u_side, up0, up1, ud0, ud1):
    """A triangle ∝ area × luminance, a uniform point, a side with probability ½, a cosine
    direction: β = Le · 2π / (p_tri / A_tri). Zero β when there is no emissive triangle."""
    n_tri = length(lt, TRI_CDF)
    if n_tri == 0:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)
    k = min(upper_bound_at(lt, offset(lt, TRI_CDF), n_tri, u_tri), n_tri - 1)
    a, bb, cc = _triangle(lt, k)
    pl = _triangle_point(a, bb, cc, up0, up1)
    ng = normalize(cross((bb[0] - a[0], bb[1] - a[1], bb[2] - a[2]), (cc[0] - a[0], cc[1] - a[1], cc[2] - a[2])))
    side = 1.0 if u_side < 0.5 else -1.0
    normal = (ng[0] * side, ng[1] * side, ng[2] * side)
    d = _cosine_about(normal, ud0, ud1)
    o = offset_origin(pl, normal, d)
    pdf_area = value(lt, TRI_PMF_AREA, int(value(lt, EMIT_TRI, k)))
    return o, d, _scaled(row(lt, TRI_LE, k), 2 * PI / (p_select * max(pdf_area, 1e-30)))


# -- the world ------------------------------------------------------------------------------------
# A constant world (WORLD), or an equirectangular map (ENVMAP, kernels/envmap.py) sampled ∝ its
# pixels as Cycles samples a world map.

@njit(**_JIT)
def world_radiance(lt, d):
    """The world's radiance along unit direction d (toward the world)."""
    if length(lt, ENVMAP) > 0:
        return envmap.radiance(lt, offset(lt, ENVMAP), d)
    return (value(lt, WORLD, 0), value(lt, WORLD, 1), value(lt, WORLD, 2))


@njit(**_JIT)
def _world_direction(lt, u0, u1):
    """A direction toward the world and its solid-angle pdf: ∝ the map, else uniform."""
    if length(lt, ENVMAP) > 0:
        return envmap.sample(lt, offset(lt, ENVMAP), u0, u1)
    return uniform_sphere(u0, u1), 1.0 / (4 * PI)


@njit(**_JIT)
def world_sample_li(lt, p_select, u0, u1):
    """A direction ∝ the map (uniform for a constant world): (wi, dist = inf, Li, pdf × p_select)."""
    w, pdf = _world_direction(lt, u0, u1)
    if not pdf > 0:
        return w, INF, (0.0, 0.0, 0.0), 0.0
    return w, INF, world_radiance(lt, w), pdf * p_select


@njit(**_JIT)
def world_pdf_li(lt, p_select, d):
    """(Le, solid-angle pdf × p_select) of the world for a ray leaving along unit d."""
    if length(lt, ENVMAP) > 0:
        o = offset(lt, ENVMAP)
        return envmap.radiance(lt, o, d), envmap.pdf(lt, o, d) * p_select
    return (value(lt, WORLD, 0), value(lt, WORLD, 1), value(lt, WORLD, 2)), p_select / (4 * PI)


@njit(**_JIT)
def world_sample_le(lt, p_select, up0, up1, ud0, ud1):
    """A photon direction w (the map: −ω for ω ∝ the map, toward the world; a constant world:
    uniform), an origin on the disk of the bounding radius R facing w outside the bounding
    sphere: β = L(ω) π R² / (p_select pdf(ω)) (constant world: L · 4π · π R² / p_select)."""
    R = value(lt, SCALARS, BOUNDS_RADIUS)
    c = (value(lt, SCALARS, BOUNDS_CENTRE), value(lt, SCALARS, BOUNDS_CENTRE + 1), value(lt, SCALARS, BOUNDS_CENTRE + 2))
    if length(lt, ENVMAP) > 0:
        om, pdf = envmap.sample(lt, offset(lt, ENVMAP), ud0, ud1)
        w = (-om[0], -om[1], -om[2])
        scale = PI * R * R / (pdf * p_select) if pdf > 0 else 0.0
        L = envmap.radiance(lt, offset(lt, ENVMAP), om)
    else:
        w = uniform_sphere(ud0, ud1)
        scale = 4 * PI * PI * R * R / p_select
        L = (value(lt, WORLD, 0), value(lt, WORLD, 1), value(lt, WORLD, 2))
    t, b = frame(w)
    q0, q1 = concentric_disk(up0, up1)
    q0 *= R
    q1 *= R
    k = 1.01 * R
    o = (c[0] - w[0] * k + q0 * t[0] + q1 * b[0], c[1] - w[1] * k + q0 * t[1] + q1 * b[1],
         c[2] - w[2] * k + q0 * t[2] + q1 * b[2])
    return o, w, _scaled(L, scale)
