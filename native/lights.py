"""Lights with Cycles' radiometry, vectorised over shading points.

Every emitter of a scene is one entry of a `LightSet`: each Blender light, one entry for all
emissive triangles together, and the world (constant, or an equirectangular map sampled ∝ its
pixels, native/envmap.py). All share the same methods:

- `sample(p, u_sel, u2)`: next-event estimation toward one emitter chosen for p: by a light tree
  (native/light_tree.py) among the local emitters when there are several, otherwise and among
  the distant ones by `nee_weight` (the irradiance it can give, as Cycles' light tree weighs;
  `_two_bound_pmf`; a constant world not at all, as Cycles); returns direction, distance,
  radiance and the solid-angle pdf (including the selection probability, `pmf_at`).
- `pdf_*`: the pdf `sample` would have had for a direction found by BSDF sampling (for MIS).
- `intersect(o, d, tmax)`: rays against the analytic emitters (area lights, point/spot spheres),
  which are not in the triangle BVH.
- `sample_le(u_sel, u_pos, u_dir, u_side, u_tri)`: photon emission from one emitter chosen ∝
  its power (`emitted_power()`), for native/photons.py.

Radiance conventions (../shared/notes/cycles-conventions.md): point/spot of power P and radius r
emit L = P / (4π² r²) (r = 0: intensity P / 4π); spot × smoothstep cone factor; sun of strength S
and angle a: L = S / (π sin²(a/2)) in a cone (a = 0: irradiance S); area of power P and area A:
L = P / (π A), one-sided toward local −Z; emissive meshes: L = emission, two-sided; world: L
(a map: L(ω), Scene.world_map).

Camera visibility: every light keeps Blender's Visibility > Camera (`visible_camera`, off by
default); `intersect` and `escape` called with camera=True (camera rays) skip the lights that have
it off. Reflected and refracted rays (camera=False) always see every light; the world is always
seen.

Implementation: the formulas live once, as numba scalar functions: each light type's sample_li,
pdf_li and sample_le in native/kernels/light_types.py, the choice of light in kernels/lights.py;
the methods here are thin wrappers over loops of them (run over threads by kernels/sched.py), and
the path kernel calls the same scalar functions per ray with `packed()`.
"""
from __future__ import annotations

import numpy as np

from . import envmap, light_tree
from .image_io import luminance
from .kernels import lights as light_kernels
from .kernels.sched import run as _run

POINT, SPOT, SUN, AREA_RECT, AREA_DISK = 0, 1, 2, 3, 4


class LightSample:
    """NEE samples of N shading points.

    wi: (N, 3) unit direction toward the light; dist: (N,) distance (inf for sun and world);
    Li: (N, 3) radiance arriving along wi (for delta lights: the irradiance-equivalent I/d²);
    pdf: (N,) solid-angle pdf × selection probability (delta lights: the selection probability);
    delta: (N,) bool, the light cannot be hit by BSDF sampling (no MIS);
    light: (N,) int64, the emitter sampled (as in LightSet.power: analytic lights, the mesh group,
    the world; −1: none).
    """
    __slots__ = ("wi", "dist", "Li", "pdf", "delta", "light")

    def __init__(self, wi, dist, Li, pdf, delta, light):
        self.wi, self.dist, self.Li, self.pdf, self.delta, self.light = wi, dist, Li, pdf, delta, light


class LightSet:
    """All emitters of a scene, packed into arrays.

    scene: native.scene.Scene (validated). emission: (M, 3) per-material emitted radiance.
    """

    def __init__(self, scene, emission: np.ndarray):
        # Area lights of zero (or non-finite) size are skipped like zero-strength ones: they emit
        # nothing, and intersect() would divide 0/0 (q·ax / ax·ax) for them (tests/test_lights.py).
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
        self.visible_camera = np.zeros(n, bool)   # (n,) Blender's Visibility > Camera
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
            self.visible_camera[i] = bool(getattr(lt, "visible_camera", False))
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
        # A map (Scene.world_map, native/envmap.py) when the world is textured: Φ = π R² ∫ L dω.
        self.world = np.asarray(scene.world, np.float64)
        wmap = getattr(scene, "world_map", None)
        closest = getattr(scene, "world_filter", "LINEAR") == "CLOSEST"
        frame = getattr(scene, "world_map_frame", None)
        self.envmap = envmap.pack(wmap, closest, frame=frame) if wmap is not None else np.zeros(0)
        cam = getattr(scene, "world_map_camera", None)
        self.envmap_camera = envmap.pack(cam, closest, radiance_only=True, frame=frame) \
            if cam is not None and wmap is not None else np.zeros(0)
        if wmap is not None:                      # the map decides, whatever Scene.world says
            self.world = np.asarray(envmap.mean_radiance(wmap), np.float64) if len(self.envmap) else np.zeros(3)
        world_power = float(luminance(self.world)) * np.pi * 4 * np.pi * bounds_r ** 2 \
            if np.max(self.world) > 0 else 0.0
        if len(self.envmap):
            world_power = envmap.power_integral(wmap) * np.pi * bounds_r ** 2
        # -- selection ∝ power: entries [analytic..., mesh, world] -------------------------------
        self.count = n
        self.power = np.concatenate([power, [mesh_power, world_power]])
        total = self.power.sum()
        self.pmf = self.power / total if total > 0 else np.zeros_like(self.power)
        self.cdf = np.cumsum(self.pmf)
        # -- next-event estimation's choice: by nee_weight's two bounds (without a light tree) ----
        self.nee_weight = self.power * _nee_factor(self.kind)
        w = self.nee_weight.copy()
        # world_unsampled: a world that emits but that next-event estimation never picks (below).
        self.world_unsampled = bool(not len(self.envmap) and np.max(self.world) > 0)
        if not len(self.envmap):
            # Cycles samples the world by NEE only when its shader varies over directions (a map)
            # or there are portals (scene/light.cpp, test_enabled_lights: "Background MIS has been
            # disabled"): a constant world is reached by BSDF sampling alone (MIS weight 1), and
            # the light samples go to the other emitters.
            w[n + 1] = 0.0
        self.nee_pmf = _two_bound_pmf(w, n + 1)
        self.nee_cdf = np.cumsum(self.nee_pmf)
        if self.nee_pmf.any():                   # never past the last emitter NEE can pick
            self.nee_cdf[np.nonzero(self.nee_pmf)[0][-1]:] = 1.0
        self.p_mesh = float(self.nee_pmf[n])
        self.p_world = float(self.nee_pmf[n + 1])
        self.has_lights = total > 0
        self.hittable = np.isin(self.kind, (AREA_RECT, AREA_DISK)) | (self.radius > 0)
        if not len(self.emit_tri):
            self.tri_p = np.zeros((0, 3, 3))
            self.tri_area = np.zeros(0)
            self.tri_Le = np.zeros((0, 3))
        # Escape terms: the world (−1) when it emits, then every sun with an angle.
        world_seen = np.max(self.world) > 0 or (len(self.envmap_camera) and np.max(cam) > 0)
        esc = ([-1] if world_seen else []) + \
            [int(i) for i in np.nonzero((self.kind == SUN) & (self.cos_half < 1.0))[0]]
        self.escape_lights = np.array(esc, np.int64)

    # ------------------------------------------------------------------------------------------
    def packed(self) -> np.ndarray:
        """The fields the numba kernels read, as one flat float64 array (native/kernels/lights.py:
        a header of NF + 1 offsets, then KIND ... ESC; (n, 3) fields row-major; kinds, flags and
        indices as floats).

        Rebuilt on every call, so edits of the fields are always seen (tests edit lights in place)."""
        scal = [self.count, self.p_mesh, self.p_world, float(self.has_lights), float(np.max(self.world) > 0),
                *self.bounds_centre, self.bounds_radius]
        fields = [np.asarray(f, np.float64).reshape(-1) for f in (
            self.kind, self.pos, self.axis_x, self.axis_y, self.normal, self.radius, self.soft, self.area, self.L,
            self.cos_half, self.spot_smooth, self.pmf, self.cdf, self.visible_camera, self.hittable,
            self.tri_cdf, self.tri_p, self.tri_Le, self.tri_pmf_area, self.emit_tri, self.world, scal,
            self.escape_lights, self.nee_pmf, self.nee_cdf, self._tree())]
        fields += [self.envmap, self.envmap_camera]
        assert len(fields) == light_kernels.NF
        # The maps are large and never edited: the array is rebuilt only when another field changed.
        key = b"".join(f.tobytes() for f in fields[:-2])
        if getattr(self, "_packed_key", None) == key:
            return self._packed
        head = light_kernels.NF + 1
        offsets = head + np.concatenate([[0], np.cumsum([len(f) for f in fields])])
        self._packed_key, self._packed = key, np.concatenate([offsets.astype(np.float64)] + fields)
        return self._packed

    def _tree(self) -> np.ndarray:
        """The light tree's packed field (native/light_tree.py), rebuilt when a field it reads changed."""
        key = b"".join(np.ascontiguousarray(f, np.float64).tobytes() for f in (
            self.kind, self.pos, self.axis_x, self.axis_y, self.normal, self.radius, self.cos_half, self.power,
            self.nee_weight)) + repr((id(self.tri_p), self.tri_p.shape)).encode()
        if getattr(self, "_tree_key", None) != key:
            self._tree_key, self._tree_field = key, light_tree.build(self)
        return self._tree_field

    def pmf_at(self, p: np.ndarray, entry: np.ndarray) -> np.ndarray:
        """(N,) probability that next-event estimation at points p (N, 3) picks emitter entry (N,)
        (entries as in `power`: analytic lights, then the mesh group, then the world)."""
        p = _f64(p).reshape(-1, 3)
        entry = np.ascontiguousarray(np.broadcast_to(entry, (len(p),)), np.int64)
        out = np.empty(len(p))
        _run(light_kernels.pmf_at_n, len(p), self.packed(), p, entry, out)
        return out

    def select_at(self, p: np.ndarray, u: np.ndarray) -> np.ndarray:
        """(N,) emitter that next-event estimation at points p (N, 3) picks with u (N,) (−1: none)."""
        p = _f64(p).reshape(-1, 3)
        out = np.empty(len(p), np.int64)
        _run(light_kernels.select_at_n, len(p), self.packed(), p, _f64(u).reshape(-1), out)
        return out

    def sampled_triangle(self, p: np.ndarray, u_sel: np.ndarray) -> np.ndarray:
        """(N,) scene triangle that `sample` at points p (N, 3) with u_sel (N,) picks (−1: another
        emitter)."""
        p = _f64(p).reshape(-1, 3)
        out = np.empty(len(p), np.int64)
        _run(light_kernels.sampled_triangle_n, len(p), self.packed(), p, _f64(u_sel).reshape(-1), out)
        return out

    def emitted_power(self) -> np.ndarray:
        """(n + 2,) luminance power of each analytic light, the mesh group and the world."""
        return self.power

    def sample_le(self, u_sel, u_pos, u_dir, u_side, u_tri):
        """Emit N photons: an emitter ∝ power (by u_sel (N,)), then a point (u_pos (N, 2)) and a
        direction (u_dir (N, 2)) by its type's sample_le (native/kernels/light_types.py); u_side
        (N,) picks an emissive triangle's side, u_tri (N,) the triangle.

        Returns o, d (N, 3) float64, power (N, 3) float64 β = Le |cos| / (p_sel pdf_pos pdf_dir)
        (zero where not finite), spot (N,) int64: the spot light whose cone factor applies at
        the photon's first hit (−1: none)."""
        N = len(u_sel)
        o = np.zeros((N, 3))
        d = np.zeros((N, 3))
        d[:, 2] = 1.0
        power = np.zeros((N, 3))
        spot = np.full(N, -1, np.int64)
        if N and self.has_lights:
            u = np.column_stack([_f64(u_sel).reshape(N), _f64(u_pos).reshape(N, 2), _f64(u_dir).reshape(N, 2),
                                 _f64(u_side).reshape(N), _f64(u_tri).reshape(N)])           # (N, 7) float64
            _run(light_kernels.sample_le_n, N, self.packed(), np.ascontiguousarray(u), o, d, power, spot)
        return o, d, power, spot

    def select(self, u: np.ndarray) -> np.ndarray:
        """(N,) emitter index ∝ power from u (N,) (n = mesh group, n + 1 = world)."""
        u = _f64(u)
        out = np.empty(len(u), np.int64)
        _run(light_kernels.select_n, len(u), self.packed(), u, out)
        return out

    # -- next-event estimation ------------------------------------------------------------------
    def sample(self, p: np.ndarray, u_sel: np.ndarray, u2: np.ndarray) -> LightSample:
        """Sample one emitter (select_at, by u_sel (N,)) and a direction toward it (by u2 (N, 2)) for
        each point p (N, 3).

        Point/spot: delta (r = 0; Li = I/d²), a uniform cone toward the sphere (soft falloff off),
        or a uniform point on a disk of radius r facing p (soft falloff on); sun: delta or a uniform
        cone; area: a uniform point on the shape (one-sided); emissive triangles: one ∝ area ×
        luminance (u_sel's remaining digits), a uniform point on it; world: ∝ its map (uniform
        directions for a constant world)."""
        p = _f64(p).reshape(-1, 3)
        N = len(p)
        wi = np.empty((N, 3))
        dist = np.empty(N)
        Li = np.empty((N, 3))
        pdf = np.empty(N)
        delta = np.empty(N, bool)
        light = np.full(N, -1, np.int64)
        if N and self.has_lights:
            lt = self.packed()
            _run(light_kernels.sample_n, N, lt, p, _f64(u_sel).reshape(N), _f64(u2).reshape(N, 2), wi, dist, Li,
                 pdf, delta)
            _run(light_kernels.select_at_n, N, lt, p, _f64(u_sel).reshape(N), light)
        elif N:
            _run(light_kernels.sample_n, N, self.packed(), p, _f64(u_sel).reshape(N), _f64(u2).reshape(N, 2), wi, dist,
                 Li, pdf, delta)
        return LightSample(wi, dist, Li, pdf, delta, light)

    def _spot_factor(self, i, d_from_light):
        """(N,) Cycles' spot cone of lights i (N,) toward directions d (N, 3) from their centres:
        smoothstep((cos θ − cos(size/2)) / ((1 − cos(size/2))·blend))."""
        d = _f64(d_from_light).reshape(-1, 3)
        idx = np.ascontiguousarray(np.broadcast_to(i, (len(d),)), np.int64)
        out = np.empty(len(d))
        _run(light_kernels.spot_factor_n, len(d), self.packed(), idx, d, out)
        return out

    def _area_point(self, i, u2):
        """Uniform points (N, 3) on area lights i (N,) (rectangle or ellipse) from u2 (N, 2)."""
        u2 = _f64(u2).reshape(-1, 2)
        idx = np.ascontiguousarray(np.broadcast_to(i, (len(u2),)), np.int64)
        out = np.empty((len(u2), 3))
        _run(light_kernels.area_point_n, len(u2), self.packed(), idx, u2, out)
        return out

    # -- pdfs of directions found by BSDF sampling (for MIS) -------------------------------------
    def pdf_mesh(self, prim: np.ndarray, o: np.ndarray, x: np.ndarray, ng: np.ndarray) -> np.ndarray:
        """(N,) pdf that NEE from o would pick point x on emissive triangle prim (geometric normal ng)."""
        prim = np.ascontiguousarray(prim, np.int64).reshape(-1)
        out = np.empty(len(prim))
        if len(prim):
            _run(light_kernels.pdf_mesh_n, len(prim), self.packed(), prim, _f64(o).reshape(-1, 3), _f64(x).reshape(-1, 3),
                          _f64(ng).reshape(-1, 3), out)
        return out

    def escape(self, d: np.ndarray, camera: bool = False):
        """Radiance of rays d (N, 3) that leave the scene: world plus suns with an angle.

        Returns a list of (Le (N, 3), pdf (N,)) terms, one per emitter seen (the world first when it
        emits), for MIS weighting. camera=True: camera rays, which do not see suns hidden from the
        camera (their terms are 0)."""
        d = _f64(d).reshape(-1, 3)
        T = len(self.escape_lights)
        Le = np.zeros((T, len(d), 3))
        pdf = np.zeros((T, len(d)))
        if T and len(d):
            _run(light_kernels.escape_n, len(d), self.packed(), d, bool(camera), Le, pdf)
        return [(Le[j], pdf[j]) for j in range(T)]

    # -- rays against the analytic emitters ------------------------------------------------------
    def intersect(self, o: np.ndarray, d: np.ndarray, tmax: np.ndarray, camera: bool = False):
        """Closest analytic emitter hit by rays o + t d (d unit), t < tmax.

        Returns t (N,) (inf where none), Le (N, 3) radiance toward o, pdf (N,) NEE pdf of that
        direction from o (× selection probability). camera=True: camera rays, which do not see
        lights with visible_camera off."""
        o = _f64(o).reshape(-1, 3)
        N = len(o)
        tm = np.ascontiguousarray(np.broadcast_to(np.asarray(tmax, np.float64), (N,)))
        t = np.empty(N)
        Le = np.empty((N, 3))
        pdf = np.empty(N)
        if N:
            _run(light_kernels.intersect_n, N, self.packed(), o, _f64(d).reshape(N, 3), tm, bool(camera), t, Le, pdf)
        return t, Le, pdf


def _nee_factor(kind: np.ndarray) -> np.ndarray:
    """(n + 2,) nee_weight / power per entry [analytic lights (kind (n,)), mesh group, world].

    Next-event estimation weighs an emitter by the irradiance it can give a surface, as Cycles'
    light tree does (scene/light_tree.cpp: a local emitter's energy is its on-axis intensity I, a
    sun's its irradiance S, the world's πL̄, "integrated over the cosine-weighted hemisphere";
    kernel/light/tree.h: a local emitter then weighs I/d², a distant one its energy alone). In
    one unit with the distant emitters at the scene's bounding radius R, × πR²:
        point/spot  π I = π P/4π        = P/4   (P: the power, `power`)
        area        π I = π L A = π P/π = P     (one-sided, L = P/πA)
        mesh        π Σ L A             = power/2   (power = 2π Σ A L, two-sided)
        sun         πR² S               = power
        world       πR² πL̄              = power/4   (power = πR² ∫ L dω = πR² 4π L̄)
    The photons keep ∝ power (`pmf`): that is the flux each emitter puts into the scene."""
    f = np.where(np.isin(kind, (POINT, SPOT)), 0.25, 1.0)
    return np.concatenate([f, [0.5, 0.25]])


def _two_bound_pmf(w: np.ndarray, world: int) -> np.ndarray:
    """(E,) next-event estimation's selection probabilities from the emitters' nee_weight w (E,).

    Cycles' light tree chooses with the mean of two probabilities, one from an upper and one from
    a lower bound of each emitter's importance (kernel/light/tree.h, get_left_probability and
    light_tree_cluster_select_emitter: p_i = ½ (max_i / Σ max + min_i / Σ min)). The world's
    bounding cone is the whole sphere (cos θ_u < 0), so its lower bound is 0 and it gets half its
    upper-bound share; the other emitters' two bounds are both nee_weight here (one constant
    weight per emitter: no shading point's normal or distance). When every lower bound is 0 (the
    world alone), the lower one is uniform over the emitters with w > 0, as in Cycles.

    Beside the variance this halves where the world is a small part of what NEE adds (MIS gives
    most of a smooth world to BSDF sampling), it keeps the per-pixel count of each emitter's
    choices, stratified over a pixel's samples, close to one value: a sun against the world at
    ½ (S / (S + πL̄) + 1) instead of S / (S + πL̄)."""
    total = w.sum()
    if not total > 0:
        return np.zeros_like(w)
    lo = w.copy()
    lo[world] = 0.0
    if not lo.sum() > 0:
        lo = (w > 0).astype(np.float64)
    return 0.5 * (w / total + lo / lo.sum())


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, np.float64)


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
