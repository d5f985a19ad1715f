"""Lights with Cycles' radiometry, vectorised over shading points.

Every emitter of a scene is one entry of a `LightSet`: each Blender light, one entry for all
emissive triangles together, and the constant world. All share the same methods:

- `sample(p, u_sel, u2)`: next-event estimation toward one emitter chosen ∝ its power; returns
  direction, distance, radiance and the solid-angle pdf (including the selection probability).
- `pdf_*`: the pdf `sample` would have had for a direction found by BSDF sampling (for MIS).
- `intersect(o, d, tmax)`: rays against the analytic emitters (area lights, point/spot spheres),
  which are not in the triangle BVH.
- `emitted_power()`: power per emitter (photon emission, native/photons.py).

Radiance conventions (../shared/notes/cycles-conventions.md): point/spot of power P and radius r
emit L = P / (4π² r²) (r = 0: intensity P / 4π); spot × smoothstep cone factor; sun of strength S
and angle a: L = S / (π sin²(a/2)) in a cone (a = 0: irradiance S); area of power P and area A:
L = P / (π A), one-sided toward local −Z; emissive meshes: L = emission, two-sided; world: L.
"""
from __future__ import annotations

import numpy as np

from .geometry import concentric_disk, dot, frame, normalize, uniform_cone, uniform_sphere, uniform_triangle
from .image_io import luminance

POINT, SPOT, SUN, AREA_RECT, AREA_DISK = 0, 1, 2, 3, 4


class LightSample:
    """NEE samples of N shading points.

    wi: (N, 3) unit direction toward the light; dist: (N,) distance (inf for sun and world);
    Li: (N, 3) radiance arriving along wi (for delta lights: the irradiance-equivalent I/d²);
    pdf: (N,) solid-angle pdf × selection probability (delta lights: the selection probability);
    delta: (N,) bool, the light cannot be hit by BSDF sampling (no MIS).
    """
    __slots__ = ("wi", "dist", "Li", "pdf", "delta")

    def __init__(self, wi, dist, Li, pdf, delta):
        self.wi, self.dist, self.Li, self.pdf, self.delta = wi, dist, Li, pdf, delta


class LightSet:
    """All emitters of a scene, packed into arrays.

    scene: native.scene.Scene (validated). emission: (M, 3) per-material emitted radiance.
    """

    def __init__(self, scene, emission: np.ndarray):
        # Fix (tests/test_lights.py): area lights of zero (or non-finite) size are skipped like
        # zero-strength ones. They used to stay in the set as unselectable rows whose intersect()
        # divided 0/0 (q·ax / ax·ax), so nothing in LightSet ever sees a zero-size area light now.
        lights = [lt for lt in scene.lights if np.max(lt.color) > 0 and _has_area(lt)]
        n = len(lights)
        # -- analytic lights: one row each -----------------------------------------------------
        self.kind = np.zeros(n, np.int32)
        self.pos = np.zeros((n, 3))          # (n, 3) centre
        self.axis_x = np.zeros((n, 3))       # (n, 3) half-size vector along local x (area)
        self.axis_y = np.zeros((n, 3))       # (n, 3) half-size vector along local y (area)
        self.normal = np.zeros((n, 3))       # (n, 3) emission direction: local −Z
        self.radius = np.zeros(n)
        self.soft = np.zeros(n, bool)
        self.area = np.zeros(n)
        self.L = np.zeros((n, 3))            # (n, 3) radiance (intensity for r = 0, irradiance for a delta sun)
        self.cos_half = np.ones(n)           # sun: cos(angle/2); spot: cos(size/2)
        self.spot_smooth = np.zeros(n)       # spot: (1 − cos(size/2)) · blend
        self.names = []
        power = np.zeros(n)
        bounds_c, bounds_r = _scene_bounds(scene)
        self.bounds_centre, self.bounds_radius = bounds_c, bounds_r
        for i, lt in enumerate(lights):
            m = np.asarray(lt.matrix, np.float64)
            axes = m[:3, :3]
            axes = axes / np.maximum(np.linalg.norm(axes, axis=0, keepdims=True), 1e-30)
            c = m[:3, 3]
            col = np.asarray(lt.color, np.float64)
            self.pos[i] = c
            self.normal[i] = -axes[:, 2]
            self.names.append(lt.name)
            if lt.type in ("POINT", "SPOT"):
                self.kind[i] = POINT if lt.type == "POINT" else SPOT
                r = max(float(lt.radius), 0.0)
                self.radius[i] = r
                self.soft[i] = bool(lt.soft_falloff)
                self.L[i] = col / (4 * np.pi ** 2 * r * r) if r > 0 else col / (4 * np.pi)
                if lt.type == "SPOT":
                    half = 0.5 * float(lt.spot_size)
                    self.cos_half[i] = np.cos(half)
                    self.spot_smooth[i] = (1 - np.cos(half)) * float(lt.spot_blend)
                power[i] = luminance(col)
            elif lt.type == "SUN":
                self.kind[i] = SUN
                half = 0.5 * float(lt.angle)
                self.L[i] = col / (np.pi * np.sin(half) ** 2) if half > 1e-6 else col
                self.cos_half[i] = np.cos(half) if half > 1e-6 else 1.0
                power[i] = luminance(col) * np.pi * bounds_r ** 2
            else:  # AREA
                disk = lt.shape in ("DISK", "ELLIPSE")
                sx = float(lt.size_x)
                sy = sx if lt.shape in ("SQUARE", "DISK") else float(lt.size_y)
                self.kind[i] = AREA_DISK if disk else AREA_RECT
                self.axis_x[i] = axes[:, 0] * sx / 2
                self.axis_y[i] = axes[:, 1] * sy / 2
                a = sx * sy * (np.pi / 4 if disk else 1.0)
                self.area[i] = a
                self.L[i] = col / (np.pi * a) if a > 0 else 0.0
                power[i] = luminance(col) if a > 0 else 0.0
        # -- emissive triangles: one group ---------------------------------------------------
        emit_tri = np.zeros(0, np.int64)
        self.tri_cdf = np.zeros(0)
        self.tri_pmf_area = np.zeros(len(scene.positions))  # per triangle: p(tri) / area
        mesh_power = 0.0
        if len(scene.positions) and len(emission):
            Le_tri = emission[scene.material_id]                      # (T, 3)
            lum = luminance(Le_tri)
            emit_tri = np.nonzero(lum > 0)[0]
            if len(emit_tri):
                p = scene.positions[emit_tri].astype(np.float64)
                tri_area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
                w = tri_area * lum[emit_tri]
                mesh_power = float(2 * np.pi * w.sum())               # two-sided: Φ = 2π A L
                self.tri_cdf = np.cumsum(w) / w.sum()
                self.tri_pmf_area[emit_tri] = (w / w.sum()) / np.maximum(tri_area, 1e-30)
                self.tri_p = p
                self.tri_area = tri_area
                self.tri_Le = Le_tri[emit_tri].astype(np.float64)
        self.emit_tri = emit_tri
        # -- the world ---------------------------------------------------------------------------
        self.world = np.asarray(scene.world, np.float64)
        world_power = float(luminance(self.world)) * np.pi * 4 * np.pi * bounds_r ** 2 \
            if np.max(self.world) > 0 else 0.0
        # -- selection ∝ power: entries [analytic..., mesh, world] -------------------------------
        self.count = n
        self.power = np.concatenate([power, [mesh_power, world_power]])
        total = self.power.sum()
        self.pmf = self.power / total if total > 0 else np.zeros_like(self.power)
        self.cdf = np.cumsum(self.pmf)
        self.p_mesh = float(self.pmf[n])
        self.p_world = float(self.pmf[n + 1])
        self.has_lights = total > 0
        self.hittable = np.isin(self.kind, (AREA_RECT, AREA_DISK)) | (self.radius > 0)

    # ------------------------------------------------------------------------------------------
    def emitted_power(self) -> np.ndarray:
        """(n + 2,) luminance power of each analytic light, the mesh group and the world."""
        return self.power

    def select(self, u: np.ndarray) -> np.ndarray:
        """(N,) emitter index ∝ power from u (N,) (n = mesh group, n + 1 = world)."""
        return np.minimum(np.searchsorted(self.cdf, u, side="right"), len(self.cdf) - 1)

    # -- next-event estimation ------------------------------------------------------------------
    def sample(self, p: np.ndarray, u_sel: np.ndarray, u2: np.ndarray) -> LightSample:
        """Sample one emitter and a direction toward it for each point p (N, 3)."""
        N = len(p)
        wi = np.zeros((N, 3))
        dist = np.full(N, np.inf)
        Li = np.zeros((N, 3))
        pdf = np.zeros(N)
        delta = np.zeros(N, bool)
        if not self.has_lights or N == 0:
            return LightSample(wi, dist, Li, pdf, delta)
        idx = self.select(u_sel)
        psel = self.pmf[idx]
        n = self.count

        # Analytic lights, one type at a time.
        for kind, fn in ((POINT, self._sample_point), (SPOT, self._sample_point), (SUN, self._sample_sun),
                         (AREA_RECT, self._sample_area), (AREA_DISK, self._sample_area)):
            m = np.nonzero((idx < n) & (self.kind[np.minimum(idx, max(n - 1, 0))] == kind))[0] if n else []
            if len(m):
                w, d, L, pd, dl = fn(idx[m], p[m], u2[m])
                wi[m], dist[m], Li[m], pdf[m], delta[m] = w, d, L, pd, dl

        # Emissive triangles: a triangle ∝ area × luminance, then a uniform point on it.
        m = np.nonzero(idx == n)[0]
        if len(m):
            w, d, L, pd = self._sample_mesh(p[m], u2[m], u_sel[m])
            wi[m], dist[m], Li[m], pdf[m] = w, d, L, pd

        # The world: uniform directions on the sphere.
        m = np.nonzero(idx == n + 1)[0]
        if len(m):
            wi[m] = uniform_sphere(u2[m])
            Li[m] = self.world
            pdf[m] = 1.0 / (4 * np.pi)

        pdf *= psel
        ok = (pdf > 0) & np.isfinite(pdf)
        Li[~ok] = 0
        pdf[~ok] = 0
        return LightSample(wi, dist, Li, pdf, delta)

    def _spot_factor(self, i, d_from_light):
        """Cycles' spot cone: smoothstep((cos θ − cos(size/2)) / ((1 − cos(size/2))·blend))."""
        cos_t = dot(d_from_light, self.normal[i])
        x = (cos_t - self.cos_half[i]) / np.maximum(self.spot_smooth[i], 1e-12)
        x = np.clip(x, 0.0, 1.0)
        f = x * x * (3 - 2 * x)
        # Blend 0: a hard edge.
        return np.where(self.spot_smooth[i] > 0, f, (cos_t > self.cos_half[i]).astype(float))

    def _sample_point(self, i, p, u2):
        """Point and spot lights: delta (r = 0), a sphere (soft falloff off: uniform cone of the
        sphere seen from p), or a disk facing p (soft falloff on)."""
        c = self.pos[i]
        r = self.radius[i]
        to_c = c - p
        d2 = dot(to_c, to_c)
        d = np.sqrt(d2)
        axis = to_c / np.maximum(d, 1e-30)[:, None]
        wi = axis.copy()
        dist = d.copy()
        L = self.L[i].copy()
        pdf = np.ones(len(p))
        delta = r <= 0
        # Delta point: irradiance-equivalent I / d².
        L[delta] = L[delta] / np.maximum(d2[delta], 1e-30)[:, None]
        # Sphere: uniform cone; the sampled ray hits the sphere at the near root.
        sph = (~delta) & (~self.soft[i])
        if sph.any():
            inside = d[sph] <= r[sph]
            sin2 = np.minimum((r[sph] / np.maximum(d[sph], 1e-30)) ** 2, 1.0)
            cos_max = np.sqrt(np.maximum(0.0, 1.0 - sin2))
            t, b = frame(axis[sph])
            loc = uniform_cone(u2[sph], cos_max)
            w = loc[:, :1] * t + loc[:, 1:2] * b + loc[:, 2:3] * axis[sph]
            # Distance to the sphere along w.
            bq = dot(w, to_c[sph])
            disc = np.maximum(bq * bq - (d2[sph] - r[sph] ** 2), 0.0)
            wi[sph] = w
            dist[sph] = np.maximum(bq - np.sqrt(disc), 0.0)
            pdf[sph] = np.where(inside, 0.0, 1.0 / (2 * np.pi * np.maximum(1.0 - cos_max, 1e-12)))
        # Soft falloff: a disk of radius r at c facing p, uniform in area.
        soft = (~delta) & self.soft[i]
        if soft.any():
            ax = -axis[soft]                                         # disk normal, toward p
            t, b = frame(ax)
            q = concentric_disk(u2[soft]) * r[soft][:, None]
            pl = c[soft] + q[:, :1] * t + q[:, 1:2] * b
            v = pl - p[soft]
            dd2 = dot(v, v)
            dd = np.sqrt(dd2)
            w = v / np.maximum(dd, 1e-30)[:, None]
            cos_l = np.abs(dot(w, ax))
            wi[soft] = w
            dist[soft] = dd
            pdf[soft] = dd2 / np.maximum(np.pi * r[soft] ** 2 * cos_l, 1e-30)
        # Spot cone factor, evaluated from the light centre toward p.
        spot = self.kind[i] == SPOT
        if spot.any():
            L[spot] *= self._spot_factor(i[spot], -axis[spot])[:, None]
        return wi, dist, L, pdf, delta

    def _sample_sun(self, i, p, u2):
        """Sun: a delta direction (angle 0) or a uniform cone of half-angle angle/2."""
        toward = -self.normal[i]
        cos_max = self.cos_half[i]
        delta = cos_max >= 1.0
        t, b = frame(toward)
        loc = uniform_cone(u2, cos_max)
        w = loc[:, :1] * t + loc[:, 1:2] * b + loc[:, 2:3] * toward
        w[delta] = toward[delta]
        pdf = np.where(delta, 1.0, 1.0 / (2 * np.pi * np.maximum(1.0 - cos_max, 1e-12)))
        return w, np.full(len(p), np.inf), self.L[i].copy(), pdf, delta

    def _area_point(self, i, u2):
        """Uniform points (N, 3) on area light i (rectangle or ellipse)."""
        disk = self.kind[i] == AREA_DISK
        s = np.where(disk[:, None], concentric_disk(u2), 2.0 * u2 - 1.0)
        return self.pos[i] + s[:, :1] * self.axis_x[i] + s[:, 1:2] * self.axis_y[i]

    def _sample_area(self, i, p, u2):
        """Area lights: a uniform point on the shape; one-sided toward local −Z."""
        pl = self._area_point(i, u2)
        v = pl - p
        d2 = dot(v, v)
        d = np.sqrt(d2)
        w = v / np.maximum(d, 1e-30)[:, None]
        cos_l = -dot(w, self.normal[i])                              # > 0: p is in front
        front = cos_l > 0
        pdf = np.where(front, d2 / np.maximum(self.area[i] * cos_l, 1e-30), 0.0)
        L = self.L[i] * front[:, None]
        return w, d, L, pdf, np.zeros(len(p), bool)

    def _sample_mesh(self, p, u2, u_sel):
        """Emissive triangles: pick one ∝ area × luminance (reusing u_sel's remaining digits)."""
        lo = self.cdf[self.count - 1] if self.count else 0.0
        u_tri = np.clip((u_sel - lo) / max(self.p_mesh, 1e-30), 0.0, 1.0 - 1e-7)
        k = np.minimum(np.searchsorted(self.tri_cdf, u_tri, side="right"), len(self.tri_cdf) - 1)
        b0, b1, b2 = uniform_triangle(u2)
        tp = self.tri_p[k]
        pl = b0[:, None] * tp[:, 0] + b1[:, None] * tp[:, 1] + b2[:, None] * tp[:, 2]
        ng = normalize(np.cross(tp[:, 1] - tp[:, 0], tp[:, 2] - tp[:, 0]))
        v = pl - p
        d2 = dot(v, v)
        d = np.sqrt(d2)
        w = v / np.maximum(d, 1e-30)[:, None]
        cos_l = np.abs(dot(w, ng))
        pdf_area = self.tri_pmf_area[self.emit_tri[k]]
        pdf = pdf_area * d2 / np.maximum(cos_l, 1e-30)
        return w, d, self.tri_Le[k], pdf

    # -- pdfs of directions found by BSDF sampling (for MIS) -------------------------------------
    def pdf_mesh(self, prim: np.ndarray, o: np.ndarray, x: np.ndarray, ng: np.ndarray) -> np.ndarray:
        """(N,) pdf that NEE from o would pick point x on emissive triangle prim (geometric normal ng)."""
        v = x - o
        d2 = dot(v, v)
        cos_l = np.abs(dot(v, ng)) / np.maximum(np.sqrt(d2), 1e-30)
        return self.p_mesh * self.tri_pmf_area[prim] * d2 / np.maximum(cos_l, 1e-30)

    def pdf_world(self) -> float:
        return self.p_world / (4 * np.pi)

    def escape(self, d: np.ndarray):
        """Radiance of rays d (N, 3) that leave the scene: world plus suns with an angle.

        Returns a list of (Le (N, 3), pdf (N,)) terms, one per emitter seen, for MIS weighting.
        """
        terms = []
        if np.max(self.world) > 0:
            terms.append((np.broadcast_to(self.world, d.shape), np.full(len(d), self.pdf_world())))
        for i in np.nonzero((self.kind == SUN) & (self.cos_half < 1.0))[0]:
            inside = dot(d, np.broadcast_to(-self.normal[i], d.shape)) >= self.cos_half[i]
            pd = self.pmf[i] / (2 * np.pi * (1.0 - self.cos_half[i]))
            terms.append((self.L[i] * inside[:, None], np.where(inside, pd, 0.0)))
        return terms

    # -- rays against the analytic emitters ------------------------------------------------------
    def intersect(self, o: np.ndarray, d: np.ndarray, tmax: np.ndarray):
        """Closest analytic emitter hit by rays o + t d (d unit), t < tmax.

        Returns t (N,) (inf where none), Le (N, 3) radiance toward o, pdf (N,) NEE pdf of that
        direction from o (× selection probability).
        """
        N = len(o)
        t_best = np.asarray(tmax, np.float64).copy()
        Le = np.zeros((N, 3))
        pdf = np.zeros(N)
        hit_any = np.zeros(N, bool)
        for i in np.nonzero(self.hittable)[0]:
            k = self.kind[i]
            if k in (AREA_RECT, AREA_DISK):
                nrm = self.normal[i]
                denom = d @ nrm
                with np.errstate(divide="ignore", invalid="ignore"):
                    t = ((self.pos[i] - o) @ nrm) / denom
                q = o + t[:, None] * d - self.pos[i]
                ax, ay = self.axis_x[i], self.axis_y[i]
                s = q @ ax / (ax @ ax)
                r = q @ ay / (ay @ ay)
                inside = (s * s + r * r <= 1) if k == AREA_DISK else ((np.abs(s) <= 1) & (np.abs(r) <= 1))
                ok = (denom < 0) & (t > 0) & (t < t_best) & inside     # front face only
                cos_l = -denom
                pd = t * t / np.maximum(self.area[i] * cos_l, 1e-30)
                L = self.L[i]
            elif self.soft[i]:
                # A disk facing the ray origin.
                to_c = self.pos[i] - o
                dc = np.sqrt(dot(to_c, to_c))
                nrm = -to_c / np.maximum(dc, 1e-30)[:, None]
                denom = dot(d, nrm)
                with np.errstate(divide="ignore", invalid="ignore"):
                    t = dc / -denom
                q = o + t[:, None] * d - self.pos[i]
                inside = dot(q, q) <= self.radius[i] ** 2
                ok = (denom < 0) & (t > 0) & (t < t_best) & inside
                pd = t * t / np.maximum(np.pi * self.radius[i] ** 2 * (-denom), 1e-30)
                L = self.L[i]
            else:
                # A sphere.
                oc = o - self.pos[i]
                bq = dot(oc, d)
                cq = dot(oc, oc) - self.radius[i] ** 2
                disc = bq * bq - cq
                with np.errstate(invalid="ignore"):
                    t = -bq - np.sqrt(disc)
                ok = (disc > 0) & (cq > 0) & (t > 0) & (t < t_best)
                sin2 = np.minimum(self.radius[i] ** 2 / np.maximum(dot(oc, oc), 1e-30), 1.0)
                cos_max = np.sqrt(1 - sin2)
                pd = 1.0 / (2 * np.pi * np.maximum(1 - cos_max, 1e-12))
                L = self.L[i]
            if k == SPOT:
                f = self._spot_factor(np.full(N, i), -normalize(self.pos[i] - o))
                Lrow = L[None, :] * f[:, None]
            else:
                Lrow = np.broadcast_to(L, (N, 3))
            ok &= np.isfinite(t)
            t_best = np.where(ok, t, t_best)
            Le = np.where(ok[:, None], Lrow, Le)
            pdf = np.where(ok, pd * self.pmf[i], pdf)
            hit_any |= ok
        t_out = np.where(hit_any, t_best, np.inf)
        return t_out, Le, pdf


def _has_area(lt) -> bool:
    """False for an area light whose shape has zero or non-finite area (other types: True)."""
    if lt.type != "AREA":
        return True
    sx = float(lt.size_x)
    sy = sx if lt.shape in ("SQUARE", "DISK") else float(lt.size_y)
    a = sx * sy
    return bool(np.isfinite(a) and a > 0)


def _scene_bounds(scene):
    """Centre (3,) and radius of a sphere bounding the triangles (unit sphere if none)."""
    if len(scene.positions) == 0:
        return np.zeros(3), 1.0
    p = scene.positions.reshape(-1, 3).astype(np.float64)
    lo, hi = p.min(axis=0), p.max(axis=0)
    c = 0.5 * (lo + hi)
    return c, max(float(np.linalg.norm(hi - c)), 1e-3)
