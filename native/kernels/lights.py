"""numba scalar lights: the one implementation behind native/lights.py's LightSet and the path kernel.

Radiometry and sampling are native/lights.py's (Cycles' conventions). A LightSet is handed to the
kernels as ONE flat float64 array `lt` (LightSet.packed()): a header of NF + 1 offsets, then the
fields KIND ... ESC (indices below) one after the other, (n, 3) fields row-major, kinds, flags and
indices as floats; field f occupies lt[lt[f]:lt[f + 1]]. One array, because numba passes a tuple
of arrays by value: a call that LLVM does not inline copied the 23-array tuple (measured: a
12-or-more-array tuple made every such call cost 200-500 ns; one array costs nothing).
Per shading point / ray:

    sample(lt, p, u_sel, u0, u1)         -> wi, dist, Li, pdf (× selection probability), delta
    intersect(lt, o, d, tmax, camera)     -> t (inf: none), Le, pdf of the closest analytic emitter
    pdf_mesh(lt, prim, o, x, ng)          -> NEE pdf of a point on an emissive triangle
    escape_term(lt, j, d)                 -> Le, pdf of escape term j (world, then angular suns)

camera=True: the ray is a camera ray, which does not see lights with visible_camera off
(Blender's Object > Visibility > Camera); every other ray sees every light.
"""
from __future__ import annotations

import math

from numba import njit

from .geom import (PI, concentric_disk, cross, dot, frame, normalize, uniform_cone, uniform_sphere,
                   uniform_triangle, upper_bound_at)
from .sched import claim, done

POINT, SPOT, SUN, AREA_RECT, AREA_DISK = 0, 1, 2, 3, 4
# Indices into the packed tuple (LightSet.packed()).
KIND, POS, AXIS_X, AXIS_Y, NORMAL, RADIUS, SOFT, AREA, LRAD, COS_HALF, SPOT_SMOOTH, PMF, CDF, VIS_CAM, \
    HITTABLE, TRI_CDF, TRI_P, TRI_LE, TRI_PMF_AREA, EMIT_TRI, WORLD, SCALARS, ESC = range(23)
NF = 23                                      # fields; the header is NF + 1 offsets
# SCALARS: [count (analytic lights), p_mesh, p_world, has_lights, world_on]
INF = math.inf

_J = dict(cache=True, nogil=True, error_model="numpy")
_F = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_J)
def _o(lt, f):
    """Offset of field f in the packed array."""
    return int(lt[f])


@njit(**_J)
def _n(lt, f):
    """Length of field f."""
    return int(lt[f + 1]) - int(lt[f])


@njit(**_J)
def _g(lt, f, j):
    """Element j of field f."""
    return lt[int(lt[f]) + j]


@njit(**_J)
def _r3(lt, f, i):
    """Row i of the (n, 3) field f."""
    o = int(lt[f]) + 3 * i
    return (lt[o], lt[o + 1], lt[o + 2])


@njit(**_J)
def spot_factor(lt, i, d):
    """Cycles' spot cone for direction d from light i's centre:
    smoothstep((cos θ − cos(size/2)) / ((1 − cos(size/2))·blend)); blend 0: a hard edge."""
    cos_t = dot(d, _r3(lt, NORMAL, i))
    ch = _g(lt, COS_HALF, i)
    sm = _g(lt, SPOT_SMOOTH, i)
    if sm > 0:
        x = (cos_t - ch) / max(sm, 1e-12)
        x = min(max(x, 0.0), 1.0)
        return x * x * (3 - 2 * x)
    return 1.0 if cos_t > ch else 0.0


@njit(**_J)
def area_point(lt, i, u0, u1):
    """A uniform point on area light i (rectangle or ellipse)."""
    if int(_g(lt, KIND, i)) == AREA_DISK:
        s0, s1 = concentric_disk(u0, u1)
    else:
        s0 = 2.0 * u0 - 1.0
        s1 = 2.0 * u1 - 1.0
    c = _r3(lt, POS, i)
    ax = _r3(lt, AXIS_X, i)
    ay = _r3(lt, AXIS_Y, i)
    return (c[0] + s0 * ax[0] + s1 * ay[0], c[1] + s0 * ax[1] + s1 * ay[1], c[2] + s0 * ax[2] + s1 * ay[2])


@njit(**_F)
def _sample_point(lt, i, p, u0, u1):
    """Point and spot lights: delta (r = 0), a sphere (soft falloff off: uniform cone of the sphere
    seen from p), or a disk of radius r facing p (soft falloff on)."""
    c = _r3(lt, POS, i)
    r = _g(lt, RADIUS, i)
    to_c = (c[0] - p[0], c[1] - p[1], c[2] - p[2])
    d2 = dot(to_c, to_c)
    d = math.sqrt(d2)
    inv = 1.0 / max(d, 1e-30)
    axis = (to_c[0] * inv, to_c[1] * inv, to_c[2] * inv)
    wi = axis
    dist = d
    L = _r3(lt, LRAD, i)
    pdf = 1.0
    delta = r <= 0
    if delta:
        # Delta point: irradiance-equivalent I / d².
        k = 1.0 / max(d2, 1e-30)
        L = (L[0] * k, L[1] * k, L[2] * k)
    elif _g(lt, SOFT, i) == 0.0:
        # Sphere: uniform cone; the sampled ray hits the sphere at the near root.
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
    if int(_g(lt, KIND, i)) == SPOT:
        f = spot_factor(lt, i, (-axis[0], -axis[1], -axis[2]))
        L = (L[0] * f, L[1] * f, L[2] * f)
    return wi, dist, L, pdf, delta


@njit(**_F)
def _sample_sun(lt, i, u0, u1):
    """Sun: a delta direction (angle 0) or a uniform cone of half-angle angle/2."""
    nr = _r3(lt, NORMAL, i)
    toward = (-nr[0], -nr[1], -nr[2])
    cos_max = _g(lt, COS_HALF, i)
    if cos_max >= 1.0:
        return toward, INF, _r3(lt, LRAD, i), 1.0, True
    t, b = frame(toward)
    loc = uniform_cone(u0, u1, cos_max)
    w = (loc[0] * t[0] + loc[1] * b[0] + loc[2] * toward[0], loc[0] * t[1] + loc[1] * b[1] + loc[2] * toward[1],
         loc[0] * t[2] + loc[1] * b[2] + loc[2] * toward[2])
    return w, INF, _r3(lt, LRAD, i), 1.0 / (2 * PI * max(1.0 - cos_max, 1e-12)), False


@njit(**_F)
def _sample_area(lt, i, p, u0, u1):
    """Area lights: a uniform point on the shape; one-sided toward local −Z."""
    pl = area_point(lt, i, u0, u1)
    v = (pl[0] - p[0], pl[1] - p[1], pl[2] - p[2])
    d2 = dot(v, v)
    d = math.sqrt(d2)
    k = 1.0 / max(d, 1e-30)
    w = (v[0] * k, v[1] * k, v[2] * k)
    cos_l = -dot(w, _r3(lt, NORMAL, i))                  # > 0: p is in front
    L = _r3(lt, LRAD, i)
    if cos_l > 0:
        return w, d, L, d2 / max(_g(lt, AREA, i) * cos_l, 1e-30), False
    return w, d, (L[0] * 0.0, L[1] * 0.0, L[2] * 0.0), 0.0, False


@njit(**_F)
def _mesh_row(lt, u_sel, n_tri):
    """Row of the emissive triangle u_sel picks in the mesh group, ∝ area × luminance (reusing
    u_sel's remaining digits)."""
    n = int(_g(lt, SCALARS, 0))
    lo = _g(lt, CDF, n - 1) if n > 0 else 0.0
    u_tri = min(max((u_sel - lo) / max(_g(lt, SCALARS, 1), 1e-30), 0.0), 1.0 - 1e-7)
    return min(upper_bound_at(lt, _o(lt, TRI_CDF), n_tri, u_tri), n_tri - 1)


@njit(**_J)
def sampled_triangle(lt, u_sel):
    """The scene triangle `sample` picks for u_sel, −1 when it picks another emitter."""
    n_tri = _n(lt, TRI_CDF)
    if _g(lt, SCALARS, 3) == 0.0 or n_tri == 0 or select(lt, u_sel) != int(_g(lt, SCALARS, 0)):
        return -1
    return int(_g(lt, EMIT_TRI, _mesh_row(lt, u_sel, n_tri)))


@njit(**_J)
def _sample_mesh(lt, p, u_sel, u0, u1):
    """Emissive triangles: one ∝ area × luminance (_mesh_row), a uniform point on it."""
    n_tri = _n(lt, TRI_CDF)
    if n_tri == 0:
        return (0.0, 0.0, 0.0), INF, (0.0, 0.0, 0.0), 0.0
    k = _mesh_row(lt, u_sel, n_tri)
    b0, b1, b2 = uniform_triangle(u0, u1)
    t0 = _o(lt, TRI_P) + 9 * k
    a = (lt[t0], lt[t0 + 1], lt[t0 + 2])
    bb = (lt[t0 + 3], lt[t0 + 4], lt[t0 + 5])
    cc = (lt[t0 + 6], lt[t0 + 7], lt[t0 + 8])
    pl = (b0 * a[0] + b1 * bb[0] + b2 * cc[0], b0 * a[1] + b1 * bb[1] + b2 * cc[1], b0 * a[2] + b1 * bb[2] + b2 * cc[2])
    ng = normalize(cross((bb[0] - a[0], bb[1] - a[1], bb[2] - a[2]), (cc[0] - a[0], cc[1] - a[1], cc[2] - a[2])))
    v = (pl[0] - p[0], pl[1] - p[1], pl[2] - p[2])
    d2 = dot(v, v)
    d = math.sqrt(d2)
    kk = 1.0 / max(d, 1e-30)
    w = (v[0] * kk, v[1] * kk, v[2] * kk)
    cos_l = abs(dot(w, ng))
    pdf_area = _g(lt, TRI_PMF_AREA, int(_g(lt, EMIT_TRI, k)))
    return w, d, _r3(lt, TRI_LE, k), pdf_area * d2 / max(cos_l, 1e-30)


@njit(**_F)
def select(lt, u):
    """Emitter index ∝ power (n = the mesh group, n + 1 = the world)."""
    m = _n(lt, CDF)
    return min(upper_bound_at(lt, _o(lt, CDF), m, u), m - 1)


@njit(**_F)
def sample(lt, p, u_sel, u0, u1):
    """Next-event sample toward one emitter chosen ∝ power (LightSet.sample for one point).

    Returns wi (unit), dist (inf: sun, world), Li (delta point: I / d²), pdf (solid angle ×
    selection probability; 0 and Li 0 where invalid), delta."""
    if _g(lt, SCALARS, 3) == 0.0:
        return (0.0, 0.0, 0.0), INF, (0.0, 0.0, 0.0), 0.0, False
    n = int(_g(lt, SCALARS, 0))
    idx = select(lt, u_sel)
    psel = _g(lt, PMF, idx)
    delta = False
    if idx < n:
        k = int(_g(lt, KIND, idx))
        if k == POINT or k == SPOT:
            wi, dist, Li, pdf, delta = _sample_point(lt, idx, p, u0, u1)
        elif k == SUN:
            wi, dist, Li, pdf, delta = _sample_sun(lt, idx, u0, u1)
        else:
            wi, dist, Li, pdf, delta = _sample_area(lt, idx, p, u0, u1)
    elif idx == n:
        wi, dist, Li, pdf = _sample_mesh(lt, p, u_sel, u0, u1)
    else:
        wi = uniform_sphere(u0, u1)
        dist = INF
        Li = (_g(lt, WORLD, 0), _g(lt, WORLD, 1), _g(lt, WORLD, 2))
        pdf = 1.0 / (4 * PI)
    pdf *= psel
    if not (pdf > 0 and math.isfinite(pdf)):
        return wi, dist, (0.0, 0.0, 0.0), 0.0, delta
    return wi, dist, Li, pdf, delta


@njit(**_F)
def pdf_mesh(lt, prim, o, x, ng):
    """NEE pdf (× selection) that sampling from o picks point x on emissive triangle prim."""
    v = (x[0] - o[0], x[1] - o[1], x[2] - o[2])
    d2 = dot(v, v)
    cos_l = abs(dot(v, ng)) / max(math.sqrt(d2), 1e-30)
    return _g(lt, SCALARS, 1) * _g(lt, TRI_PMF_AREA, prim) * d2 / max(cos_l, 1e-30)


@njit(**_F)
def intersect(lt, o, d, tmax, camera):
    """Closest analytic emitter (area lights, point/spot spheres or facing disks) on o + t d,
    0 < t < tmax (d unit). Returns t (inf: none), Le toward o, pdf (NEE pdf × selection)."""
    t_best = tmax
    Le = (0.0, 0.0, 0.0)
    pdf = 0.0
    hit_any = False
    n = int(_g(lt, SCALARS, 0))
    for i in range(n):
        if _g(lt, HITTABLE, i) == 0.0:
            continue
        if camera and _g(lt, VIS_CAM, i) == 0.0:
            continue
        k = int(_g(lt, KIND, i))
        c = _r3(lt, POS, i)
        if k == AREA_RECT or k == AREA_DISK:
            nrm = _r3(lt, NORMAL, i)
            denom = dot(d, nrm)
            t = ((c[0] - o[0]) * nrm[0] + (c[1] - o[1]) * nrm[1] + (c[2] - o[2]) * nrm[2]) / denom
            q = (o[0] + t * d[0] - c[0], o[1] + t * d[1] - c[1], o[2] + t * d[2] - c[2])
            ax = _r3(lt, AXIS_X, i)
            ay = _r3(lt, AXIS_Y, i)
            s = dot(q, ax) / dot(ax, ax)
            r = dot(q, ay) / dot(ay, ay)
            if k == AREA_DISK:
                inside = s * s + r * r <= 1
            else:
                inside = abs(s) <= 1 and abs(r) <= 1
            ok = denom < 0 and t > 0 and t < t_best and inside      # front face only
            pd = t * t / max(_g(lt, AREA, i) * -denom, 1e-30)
        elif _g(lt, SOFT, i) != 0.0:
            # A disk facing the ray origin.
            to_c = (c[0] - o[0], c[1] - o[1], c[2] - o[2])
            dc = math.sqrt(dot(to_c, to_c))
            kk = -1.0 / max(dc, 1e-30)
            nrm = (to_c[0] * kk, to_c[1] * kk, to_c[2] * kk)
            denom = dot(d, nrm)
            t = dc / -denom
            q = (o[0] + t * d[0] - c[0], o[1] + t * d[1] - c[1], o[2] + t * d[2] - c[2])
            rr = _g(lt, RADIUS, i)
            inside = dot(q, q) <= rr * rr
            ok = denom < 0 and t > 0 and t < t_best and inside
            pd = t * t / max(PI * rr * rr * -denom, 1e-30)
        else:
            # A sphere.
            oc = (o[0] - c[0], o[1] - c[1], o[2] - c[2])
            bq = dot(oc, d)
            rr = _g(lt, RADIUS, i)
            cq = dot(oc, oc) - rr * rr
            disc = bq * bq - cq
            t = -bq - math.sqrt(disc) if disc >= 0 else math.nan
            ok = disc > 0 and cq > 0 and t > 0 and t < t_best
            sin2 = min(rr * rr / max(dot(oc, oc), 1e-30), 1.0)
            cos_max = math.sqrt(1 - sin2)
            pd = 1.0 / (2 * PI * max(1 - cos_max, 1e-12))
        ok = ok and math.isfinite(t)
        if ok:
            L = _r3(lt, LRAD, i)
            if k == SPOT:
                dl = normalize((o[0] - c[0], o[1] - c[1], o[2] - c[2]))   # −normalize(pos − o)
                f = spot_factor(lt, i, dl)
                L = (L[0] * f, L[1] * f, L[2] * f)
            t_best = t
            Le = L
            pdf = pd * _g(lt, PMF, i)
            hit_any = True
    return (t_best if hit_any else INF), Le, pdf


@njit(**_F)
def escape_count(lt):
    """Number of escape terms: the world (if it emits), then each sun with an angle."""
    return _n(lt, ESC)


@njit(**_F)
def escape_term(lt, j, d, camera):
    """Escape term j for a ray leaving along d: (Le, pdf). _g(lt, ESC, j) = −1 is the world, else a
    sun's index; camera rays do not see suns with visible_camera off (Le = 0, pdf = 0)."""
    i = int(_g(lt, ESC, j))
    if i < 0:
        return (_g(lt, WORLD, 0), _g(lt, WORLD, 1), _g(lt, WORLD, 2)), _g(lt, SCALARS, 2) / (4 * PI)
    if camera and _g(lt, VIS_CAM, i) == 0.0:
        return (0.0, 0.0, 0.0), 0.0
    nr = _r3(lt, NORMAL, i)
    ch = _g(lt, COS_HALF, i)
    inside = -(d[0] * nr[0] + d[1] * nr[1] + d[2] * nr[2]) >= ch
    if inside:
        return _r3(lt, LRAD, i), _g(lt, PMF, i) / (2 * PI * (1.0 - ch))
    return (0.0, 0.0, 0.0), 0.0


# -- loops behind LightSet (sched.run kernels; inputs (N, 3) arrays) ------------------------------

@njit(**_J)
def _row(a, i):
    return (a[i, 0], a[i, 1], a[i, 2])



@njit(cache=True, nogil=True, error_model="numpy")
def sample_n(ctr, chunk, nrows, lt, p, u_sel, u2, wi, dist, Li, pdf, delta):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            w, ds, L, pd, dl = sample(lt, _row(p, i), u_sel[i], u2[i, 0], u2[i, 1])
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
            t, L, pd = intersect(lt, _row(o, i), _row(d, i), tmax[i], camera)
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
            out[i] = pdf_mesh(lt, prim[i], _row(o, i), _row(x, i), _row(ng, i))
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
                L, pd = escape_term(lt, j, _row(d, i), camera)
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
            out[i] = spot_factor(lt, idx[i], _row(d, i))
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
