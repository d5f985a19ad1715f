"""Statistical and exact tests of native/lights.py (next-event sampling vs the pdfs MIS uses).

For each emitter type, LightSet.sample's directions from a shading point are χ²-tested
(tests/chi2.py, ~1M samples, α = 0.01 Šidák-corrected over the suite's χ² cases) against the
density the path tracer uses for the same emitter when a BSDF ray finds it
(native/integrators/path.py): LightSet.intersect's pdf for area, sphere and soft (disk) lights,
pdf_mesh for emissive triangles, the escape() terms for the world and sun cones. If those two
differ, MIS is biased. Each sampled ray must also find its light again at the sampled distance with
the same radiance and pdf. Plus: selection ∝ power, delta lights, closed-form irradiance,
zero-strength and zero-size lights (no Inf/NaN anywhere).

Seeds: each case names its numpy default_rng seed; every test is deterministic.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from native.bsdfs import MaterialTable
from native.image_io import luminance
from native.lights import LightSet
from native.scene import Light, Material, Scene
from tests.chi2 import (chi2_directions, chi2_pvalue, cos_edges_theta, cos_edges_uniform, make_frame, sidak)

P = np.array([0.1, -0.2, 0.05])          # the shading point
N_CHI2 = 1 << 20                          # samples per χ² case (~1M)
N_THETA = 40                              # θ bins of the χ² (× 2 N_THETA φ bins)


def light_matrix(pos, emit_dir=(0, 0, -1), hint=None):
    """(4, 4) light-to-world matrix at pos whose local −Z points along emit_dir."""
    t, b, n = make_frame(-np.asarray(emit_dir, float), hint=hint)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = t, b, n, pos
    return m


def aimed(pos, target=P, hint=None):
    return light_matrix(pos, np.asarray(target, float) - np.asarray(pos, float), hint)


def world_kw(world):
    """Scene keywords of a world: an RGB triple (constant), or an (H, W, 3) map."""
    if np.ndim(world) == 3:
        return dict(world=tuple(np.asarray(world, np.float64).mean(axis=(0, 1))), world_map=world)
    return dict(world=world)


def world_map(rgb):
    """A world map of one colour: next-event estimation samples a world only with a map, as
    Cycles (native/lights.py)."""
    return np.full((8, 16, 3), rgb, np.float32)


def tri_mesh_scene(world=(0.0, 0.0, 0.0)):
    """Three emissive triangles of different radiance around P (two-sided) and one non-emissive."""
    s = Scene(**world_kw(world))
    o = s.add_object("Mesh")
    m_dark = s.add_material(Material("dark", diffuse=(0.5,) * 3))
    m_a = s.add_material(Material("a", diffuse=(0.0,) * 3, emission=(4.0, 3.0, 2.0)))
    m_b = s.add_material(Material("b", diffuse=(0.0,) * 3, emission=(1.0, 1.0, 6.0)))
    tri = lambda *v: np.array([v], np.float32)
    flat = lambda t: np.repeat(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])[:, None], 3, axis=1)
    for t, m in ((tri((-1, -1, 2), (1.5, -1, 2.5), (0, 1.2, 1.8)), m_a),      # above, facing down-ish
                 (tri((2, -1, 0), (2.5, 1, 0.5), (2, 0.5, 2)), m_b),          # to the side, seen from behind
                 (tri((-3, 2, -1), (-2, 3, 1), (-3.5, 3, 0.5)), m_a),         # far, small
                 (tri((0, -3, 0), (1, -3, 1), (-1, -3, 1)), m_dark)):         # not emissive
        s.add_mesh(t, flat(t), m, o)
    return s


def build(lights=(), scene=None, world=(0.0, 0.0, 0.0)):
    s = scene if scene is not None else Scene(**world_kw(world))
    s.lights = list(lights)
    s.validate()
    return LightSet(s, MaterialTable(s.materials).emission), s


def ray_triangles(o, d, tris):
    """Closest hit of rays o (3,) + t d (N, 3) with triangles (T, 3, 3) (Möller–Trumbore):
    t (N,) (inf: none), prim (N,) (−1), hit point (N, 3), geometric normal (N, 3)."""
    N = len(d)
    t_best = np.full(N, np.inf)
    prim = np.full(N, -1)
    dx, dy, dz = d[:, 0], d[:, 1], d[:, 2]
    for k, (a, b, c) in enumerate(np.asarray(tris, np.float64)):
        e1, e2, tv = b - a, c - a, o - a
        q = np.cross(tv, e1)                                           # (3,): o is the same for all rays
        # pv = d × e2 (N, 3), written out; det = pv · e1, u = pv · tv / det, v = d · q / det.
        pvx, pvy, pvz = dy * e2[2] - dz * e2[1], dz * e2[0] - dx * e2[2], dx * e2[1] - dy * e2[0]
        det = pvx * e1[0] + pvy * e1[1] + pvz * e1[2]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            u = (pvx * tv[0] + pvy * tv[1] + pvz * tv[2]) * inv
            v = (dx * q[0] + dy * q[1] + dz * q[2]) * inv
            t = (q @ e2) * inv
        ok = (np.abs(det) > 1e-14) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9) & (t < t_best)
        t_best = np.where(ok, t, t_best)
        prim = np.where(ok, k, prim)
    tr = np.asarray(tris, np.float64)
    ng = np.cross(tr[:, 1] - tr[:, 0], tr[:, 2] - tr[:, 0])
    ng /= np.linalg.norm(ng, axis=1, keepdims=True)
    x = o + np.where(np.isfinite(t_best), t_best, 0.0)[:, None] * d
    return t_best, prim, x, ng[np.maximum(prim, 0)]


def mis_pdf(ls: LightSet, scene: Scene):
    """The solid-angle density, as the path tracer's MIS sees it, of every emitter along
    directions d (K, 3) from P: intersect (analytic lights) + pdf_mesh + escape terms."""
    def pdf(d):
        K = len(d)
        o = np.broadcast_to(P, (K, 3)).copy()
        _, _, p_an = ls.intersect(o, d, np.full(K, np.inf))
        total = p_an.copy()
        if len(ls.emit_tri):
            t, prim, x, ng = ray_triangles(P, d, scene.positions)
            hit = prim >= 0
            if hit.any():
                total[hit] += ls.pdf_mesh(prim[hit], o[hit], x[hit], ng[hit])
        for _, p_e in ls.escape(d):
            total += p_e
        return total
    return pdf


def cone_edges(ls, scene, axis, idx, n_theta=60):
    """θ-uniform edges about axis out to 1.15 × the largest angle any point of the emitters idx
    subtends (area lights: their outline is not a circle about the axis)."""
    rng = np.random.default_rng(0)
    u = rng.random((20000, 2))
    pts = []
    for i in idx:
        k = ls.kind[i]
        if k in (3, 4):
            pts.append(ls._area_point(np.full(len(u), i), u))
        else:
            r = max(ls.radius[i], 1e-6)
            v = rng.normal(size=(len(u), 3))
            pts.append(ls.pos[i] + r * v / np.linalg.norm(v, axis=1, keepdims=True))
    pts = np.concatenate(pts) - P
    c = (pts / np.linalg.norm(pts, axis=1, keepdims=True)) @ axis
    th = min(np.pi, 1.15 * np.arccos(np.clip(c.min(), -1, 1)) + 1e-3)
    return cos_edges_theta(n_theta, th)


# -- χ² of NEE directions against the MIS densities ---------------------------------------------------
# (id, list of lights, world, with the triangle mesh, seed)
SQ = Light(type="AREA", shape="SQUARE", size_x=1.0, color=(40.0, 30.0, 20.0),
           matrix=light_matrix((0.6, 0.2, 1.5), emit_dir=(-0.3, 0.1, -1.0)), name="square")
CHI2_CASES = [
    ("point-sphere", [Light(type="POINT", radius=0.5, color=(100.0,) * 3, matrix=light_matrix((0.3, 0.4, 2.0)))],
     (0, 0, 0), False, 51),
    ("point-soft-disk", [Light(type="POINT", radius=0.5, soft_falloff=True, color=(100.0,) * 3,
                               matrix=light_matrix((0.3, 0.4, 2.0)))], (0, 0, 0), False, 52),
    ("spot-sphere", [Light(type="SPOT", radius=0.3, spot_size=1.0, spot_blend=0.3, color=(80.0,) * 3,
                           matrix=aimed((1.0, -0.5, 1.2)))], (0, 0, 0), False, 53),
    ("spot-soft-disk", [Light(type="SPOT", radius=0.3, soft_falloff=True, spot_size=1.0, spot_blend=0.3,
                              color=(80.0,) * 3, matrix=aimed((1.0, -0.5, 1.2)))], (0, 0, 0), False, 54),
    ("sun-10deg", [Light(type="SUN", angle=np.radians(10.0), color=(3.0, 2.5, 2.0),
                         matrix=light_matrix((0, 0, 5), emit_dir=(0.3, -0.2, -1.0)))], (0, 0, 0), False, 55),
    ("area-square-oblique", [SQ], (0, 0, 0), False, 56),
    ("area-rectangle-grazing", [Light(type="AREA", shape="RECTANGLE", size_x=2.0, size_y=0.5, color=(50.0,) * 3,
                                      matrix=light_matrix((1.8, 0.3, 0.6), emit_dir=(-0.2, 0.0, -1.0),
                                                          hint=(0.6, 0.8, 0)))], (0, 0, 0), False, 57),
    ("area-disk", [Light(type="AREA", shape="DISK", size_x=1.2, color=(30.0,) * 3,
                         matrix=light_matrix((-0.2, 0.1, 1.0)))], (0, 0, 0), False, 58),
    ("area-ellipse", [Light(type="AREA", shape="ELLIPSE", size_x=1.5, size_y=0.4, color=(30.0,) * 3,
                            matrix=light_matrix((0.4, -0.6, 0.9), emit_dir=(0.2, 0.3, -1.0)))], (0, 0, 0), False, 59),
    ("emissive-triangles", [], (0, 0, 0), True, 60),
    ("world", [], world_map((0.5, 0.6, 0.7)), False, 61),
    ("mixture", [SQ, Light(type="POINT", radius=0.3, color=(60.0,) * 3, matrix=light_matrix((-1.5, -1.0, 1.0))),
                 Light(type="SUN", angle=np.radians(20.0), color=(1.0,) * 3,
                       matrix=light_matrix((0, 0, 5), emit_dir=(-0.5, 0.5, -0.4)))],
     world_map((0.05, 0.05, 0.05)), True, 62),
]
ALPHA_CHI2 = sidak(len(CHI2_CASES))


@pytest.mark.parametrize("case", CHI2_CASES, ids=[c[0] for c in CHI2_CASES])
def test_nee_directions_match_mis_pdf(case):
    name, lights, world, mesh, seed = case
    ls, scene = build(lights, scene=tri_mesh_scene(world) if mesh else None, world=world)
    rng = np.random.default_rng(seed)
    u_sel, u2 = rng.random(N_CHI2), rng.random((N_CHI2, 2))
    s = ls.sample(np.broadcast_to(P, (N_CHI2, 3)).copy(), u_sel, u2)
    for a in (s.wi, s.dist, s.Li, s.pdf):
        assert not np.isnan(a).any()
    assert np.isfinite(s.pdf).all() and (s.pdf >= 0).all() and (s.Li >= 0).all()
    assert not s.delta.any()
    ok = s.pdf > 0
    assert np.allclose(np.linalg.norm(s.wi[ok], axis=1), 1.0, atol=1e-9)
    assert (s.Li[~ok] == 0).all()

    # Bins: about the light for a single compact emitter, the whole sphere otherwise.
    if len(lights) == 1 and not mesh:
        lt = lights[0]
        if lt.type == "SUN":
            axis = np.asarray(lt.matrix)[:3, 2]
            edges = cos_edges_theta(N_THETA, lt.angle / 2)           # the rim of the cone is an edge
        else:
            axis = ls.pos[0] - P
            dist = np.linalg.norm(axis)
            axis /= dist
            r = ls.radius[0]
            if lt.type in ("POINT", "SPOT"):
                # The support is a cone about the axis: a bin edge on its rim keeps the quadrature
                # error of the rim from adding up coherently around the ring of bins it crosses.
                edges = cos_edges_theta(N_THETA, np.arctan(r / dist) if lt.soft_falloff else np.arcsin(r / dist))
            else:
                edges = cone_edges(ls, scene, axis, [0], N_THETA)
        frame = make_frame(axis)
    else:
        frame, edges = make_frame([0.2, 0.1, 1.0]), cos_edges_uniform(N_THETA)
    pdf = mis_pdf(ls, scene)
    res = chi2_directions(s.wi[ok], N_CHI2, pdf, frame, edges, 2 * N_THETA)
    assert res.quadrature_ok(), res.describe()
    assert res.pvalue >= ALPHA_CHI2, f"{name}: {res.describe()}"
    # The shading point sees every emitter whole here: ∫ pdf dω = 1 and every sample has a density.
    assert abs(res.integral - 1.0) < 1e-3, res.describe()
    assert ok.mean() > 1 - 1e-6

    # The same density, pointwise, for a single emitter (a mixture's density is the sum over its
    # emitters, while sample.pdf is the chosen one's): sample.pdf = the MIS pdf along wi.
    if name != "mixture":
        k = 1 << 16
        assert np.allclose(s.pdf[:k][ok[:k]], pdf(s.wi[:k][ok[:k]]), rtol=1e-6), name


# -- the sampled ray finds its light again -------------------------------------------------------------
HIT_CASES = [c for c in CHI2_CASES if c[0] not in ("mixture",)]


@pytest.mark.parametrize("case", HIT_CASES, ids=[c[0] for c in HIT_CASES])
def test_sampled_rays_find_the_light_at_the_sampled_distance(case):
    name, lights, world, mesh, seed = case
    ls, scene = build(lights, scene=tri_mesh_scene(world) if mesh else None, world=world)
    K = 50_000
    rng = np.random.default_rng(seed + 1000)
    o = np.broadcast_to(P, (K, 3)).copy()
    s = ls.sample(o, rng.random(K), rng.random((K, 2)))
    ok = s.pdf > 0
    assert ok.all()
    if mesh:
        t, prim, x, ng = ray_triangles(P, s.wi, scene.positions)
        assert (prim >= 0).all()
        assert np.allclose(t, s.dist, rtol=1e-7)
        Le = MaterialTable(scene.materials).emission[scene.material_id[prim]]
        assert np.allclose(Le, s.Li, rtol=1e-12)
        assert np.allclose(ls.pdf_mesh(prim, o, x, ng), s.pdf, rtol=1e-6)
        return
    if not ls.hittable.any():                                       # world, sun: rays escape
        assert np.isinf(s.dist).all()
        t, _, _ = ls.intersect(o, s.wi, np.full(K, np.inf))
        assert np.isinf(t).all()
        terms = ls.escape(s.wi)
        Le = sum(L for L, _ in terms)
        pe = sum(p for _, p in terms)
        # (the world's map: its density ∝ 1 / sin θ, which a direction within 1e-4 of the pole
        # carries to ~1e-8 in double precision)
        assert np.allclose(Le, s.Li, rtol=1e-12) and np.allclose(pe, s.pdf, rtol=1e-7)
        return
    t, Le, pdf = ls.intersect(o, s.wi, np.full(K, np.inf))
    assert np.isfinite(t).all(), "a sampled ray missed its light"
    assert np.allclose(t, s.dist, rtol=1e-6, atol=1e-9)
    assert np.allclose(Le, s.Li, rtol=1e-9)
    assert np.allclose(pdf, s.pdf, rtol=1e-6)
    # A shadow-ray length just short of the light must not find it (tmax is exclusive).
    t2, _, _ = ls.intersect(o, s.wi, s.dist * (1 - 1e-6))
    assert np.isinf(t2).all()


# -- radiometry: irradiance from NEE against closed forms (../shared/notes/ppm-and-tests.md) -----------

def _irradiance(ls, n, K, seed):
    """NEE estimate of E at P with normal n: mean of Li cos⁺ / pdf over K samples, and its SE."""
    rng = np.random.default_rng(seed)
    s = ls.sample(np.broadcast_to(P, (K, 3)).copy(), rng.random(K), rng.random((K, 2)))
    cos = np.maximum(s.wi @ n, 0.0)
    e = np.where(s.pdf > 0, s.Li[:, 0] * cos / np.where(s.pdf > 0, s.pdf, 1), 0.0)
    return e.mean(), e.std() / np.sqrt(K)


def test_irradiance_from_sphere_disk_and_delta_lights():
    z = stats.norm.isf(sidak(6, 0.001) / 2)
    up = np.array([0.0, 0.0, 1.0])
    Pw, r, c = 100.0, 0.4, P + np.array([0.3, -0.2, 2.0])
    d = np.linalg.norm(c - P)
    cos_t = (c - P)[2] / d
    L = Pw / (4 * np.pi ** 2 * r * r)
    want = np.pi * L * (r / d) ** 2 * cos_t                              # sphere fully above the horizon
    # Soft falloff: a disk of radius r facing P; its irradiance vector lies along the axis with
    # magnitude π L r² / (r² + d²) (the on-axis disk formula), so E = that × cos θ.
    want_soft = np.pi * L * r * r / (r * r + d * d) * cos_t
    for soft, w in ((False, want), (True, want_soft)):
        ls, _ = build([Light(type="POINT", radius=r, soft_falloff=soft, color=(Pw,) * 3, matrix=light_matrix(c))])
        e, se = _irradiance(ls, up, 200_000, 71)
        assert abs(e - w) < z * se, (soft, e, w, se)
    # Disk on axis: E = π L R² / (R² + h²), L = P / (π A).
    R, h = 0.6, 1.3
    ls, _ = build([Light(type="AREA", shape="DISK", size_x=2 * R, color=(Pw,) * 3, matrix=light_matrix(P + [0, 0, h]))])
    L = Pw / (np.pi * np.pi * R * R)
    e, se = _irradiance(ls, up, 200_000, 72)
    want = np.pi * L * R * R / (R * R + h * h)
    assert abs(e - want) < z * se, (e, want, se)
    # Rectangle a × b with a corner right above P: the notes' corner formula.
    a, b, h = 1.0, 2.0, 1.5
    ls, _ = build([Light(type="AREA", shape="RECTANGLE", size_x=a, size_y=b, color=(Pw,) * 3,
                         matrix=light_matrix(P + [a / 2, b / 2, h]))])
    L = Pw / (np.pi * a * b)
    A, B = a / h, b / h
    want = (L / 2) * (A / np.sqrt(1 + A * A) * np.arctan(B / np.sqrt(1 + A * A))
                      + B / np.sqrt(1 + B * B) * np.arctan(A / np.sqrt(1 + B * B)))
    e, se = _irradiance(ls, up, 200_000, 73)
    assert abs(e - want) < z * se, (e, want, se)
    # Delta point: Li = I / d², I = P / 4π; delta sun: Li = S along its direction.
    ls, _ = build([Light(type="POINT", color=(Pw,) * 3, matrix=light_matrix(c))])
    s = ls.sample(P[None].copy(), np.array([0.3]), np.array([[0.2, 0.7]]))
    assert s.delta[0] and s.pdf[0] == 1.0 and np.isclose(s.dist[0], d)
    assert np.allclose(s.Li[0], Pw / (4 * np.pi * d * d)) and np.allclose(s.wi[0], (c - P) / d)
    sun_dir = np.array([0.3, -0.2, 1.0]) / np.linalg.norm([0.3, -0.2, 1.0])
    ls, _ = build([Light(type="SUN", color=(2.0,) * 3, matrix=light_matrix((0, 0, 0), emit_dir=-sun_dir))])
    s = ls.sample(P[None].copy(), np.array([0.3]), np.array([[0.2, 0.7]]))
    assert s.delta[0] and np.allclose(s.wi[0], sun_dir) and np.allclose(s.Li[0], 2.0) and np.isinf(s.dist[0])
    assert ls.escape(np.array([sun_dir])) == []                         # a delta sun is never hit
    # Sun with an angle: E = S at normal incidence.
    ls, _ = build([Light(type="SUN", angle=np.radians(30.0), color=(2.0,) * 3,
                         matrix=light_matrix((0, 0, 0), emit_dir=-sun_dir))])
    e, se = _irradiance(ls, sun_dir, 100_000, 74)
    assert abs(e - 2.0) < z * se + 1e-12, (e, se)


def test_spot_cone_factor_and_back_of_area_light():
    # Spot of radius 0 aimed past P: Li = I/d² × smoothstep((cos θ − cos(size/2)) / ((1 − cos(size/2))·blend)).
    size, blend, Pw = 1.0, 0.4, 50.0
    pos = P + np.array([0.0, 0.0, 2.0])
    for off in (0.0, 0.6, 0.85, 0.95, 1.2):                            # aim points increasingly off P
        m = aimed(pos, target=P + [off, 0, 0])
        ls, _ = build([Light(type="SPOT", spot_size=size, spot_blend=blend, color=(Pw,) * 3, matrix=m)])
        s = ls.sample(P[None].copy(), np.array([0.5]), np.array([[0.5, 0.5]]))
        emit = -m[:3, 2]
        cos_t = ((P - pos) / np.linalg.norm(P - pos)) @ emit
        x = np.clip((cos_t - np.cos(size / 2)) / ((1 - np.cos(size / 2)) * blend), 0, 1)
        want = Pw / (4 * np.pi) / 4.0 * x * x * (3 - 2 * x)
        assert np.allclose(s.Li[0], want, rtol=1e-9), (off, s.Li[0], want)
    # Behind a one-sided area light: no samples, and rays toward it find nothing.
    ls, _ = build([Light(type="AREA", size_x=1.0, color=(10.0,) * 3, matrix=light_matrix(P + [0, 0, 1.0], (0, 0, 1)))])
    K = 1000
    rng = np.random.default_rng(75)
    s = ls.sample(np.broadcast_to(P, (K, 3)).copy(), rng.random(K), rng.random((K, 2)))
    assert (s.pdf == 0).all() and (s.Li == 0).all()
    t, Le, pdf = ls.intersect(np.broadcast_to(P, (K, 3)).copy(), s.wi, np.full(K, np.inf))
    assert np.isinf(t).all() and (Le == 0).all() and (pdf == 0).all()


# -- selection ∝ power ------------------------------------------------------------------------------------

def test_selection_probability_is_proportional_to_power():
    lights = [Light(type="POINT", radius=0.2, color=(30.0, 20.0, 10.0), matrix=light_matrix((1, 0, 2))),
              Light(type="SPOT", color=(50.0,) * 3, matrix=aimed((0, 1, 2))),
              Light(type="SUN", angle=0.1, color=(0.5,) * 3, matrix=light_matrix((0, 0, 9))),
              Light(type="AREA", shape="RECTANGLE", size_x=0.5, size_y=2.0, color=(20.0,) * 3,
                    matrix=light_matrix((0, 0, 3))),
              Light(type="AREA", shape="DISK", size_x=0.7, color=(0.0, 40.0, 0.0), matrix=light_matrix((1, 1, 3)))]
    world = (0.02, 0.03, 0.04)
    ls, scene = build(lights, scene=tri_mesh_scene(world))
    R = ls.bounds_radius
    p = scene.positions.astype(np.float64)
    Le = MaterialTable(scene.materials).emission[scene.material_id]
    tri_area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    lum = lambda c: float(luminance(np.asarray(c, np.float64)))
    # Power (luminance): point/spot/area = their power; sun = S π R²; mesh = 2π Σ A L (two-sided);
    # world = L · π · 4π R² (R: the scene's bounding sphere).
    want = np.array([lum(lt.color) for lt in lights[:2]] + [lum(lights[2].color) * np.pi * R * R]
                    + [lum(lt.color) for lt in lights[3:]]
                    + [2 * np.pi * float((tri_area * luminance(Le)).sum()), lum(world) * 4 * np.pi ** 2 * R * R])
    assert np.allclose(ls.emitted_power(), want, rtol=1e-12)
    assert np.allclose(ls.pmf, want / want.sum(), rtol=1e-12)
    # Next-event estimation weighs by irradiance (native/lights.py _nee_factor): point/spot P/4,
    # sun and area their power, the mesh half, the world a quarter.
    assert np.allclose(ls.nee_weight, want * [0.25, 0.25, 1, 1, 1, 0.5, 0.25], rtol=1e-12)
    # select(u) frequencies: multinomial χ² (seed 76).
    K = 400_000
    idx = ls.select(np.random.default_rng(76).random(K))
    obs = np.bincount(idx, minlength=len(want))
    chsq, dof, pval = chi2_pvalue(obs, K * ls.pmf)
    assert pval >= 0.001, (obs, K * ls.pmf)
    # sample().pdf carries next-event estimation's selection probability at P (a light tree
    # here: several local emitters): the area light alone vs inside the set.
    single, _ = build([lights[3]])
    rng = np.random.default_rng(77)
    u_all = rng.random(20000)
    u_sel = u_all[ls.select_at(np.broadcast_to(P, (20000, 3)), u_all) == 3][:1000]   # u that select light 3
    n = len(u_sel)
    assert n > 100
    u2 = rng.random((n, 2))
    a = ls.sample(np.broadcast_to(P, (n, 3)).copy(), u_sel, u2)
    b = single.sample(np.broadcast_to(P, (n, 3)).copy(), np.full(n, 0.5), u2)
    p_sel = ls.pmf_at(P[None], np.array([3]))[0]
    assert np.allclose(a.pdf, b.pdf * p_sel, rtol=1e-9) and np.allclose(a.Li, b.Li)


def test_nee_selection_is_what_the_sampler_draws_and_what_mis_sees():
    """Without a light tree (one local emitter): next-event estimation picks by nee_weight, a sun
    S·πR² against a world map πL̄·πR² (Cycles' light-tree energies S and πL̄), with Cycles' mean of
    an upper-bound and a lower-bound probability (the world's lower bound 0); select_at's
    frequencies over 100 000 u (seed 96) pass a multinomial χ² (α = 0.001) against pmf_at; the
    pdf sample() returns and the pdf escape() gives MIS for the same direction agree (seed 97);
    photons keep ∝ power. A constant world (no map) is not sampled by NEE, as in Cycles: pmf 0,
    escape pdf 0 (MIS weight 1 for the rays that reach it)."""
    lights = [Light(type="SUN", angle=0.2, color=(3.0,) * 3, matrix=light_matrix((0, 0, 9), (0.3, 0.2, -1))),
              Light(type="POINT", radius=0.3, color=(40.0, 30.0, 20.0), matrix=light_matrix((1, 0, 2)))]
    world = (0.4, 0.4, 0.4)
    ls, _ = build(lights, world=world_map(world))
    assert len(ls._tree()) == 0
    R = ls.bounds_radius
    lum = lambda c: float(luminance(np.asarray(c, np.float64)))
    # the map's power: its own integral (test_envmap), ≈ L̄ · 4π · πR²
    w = np.array([lum(lights[0].color) * np.pi * R * R, lum(lights[1].color) / 4, 0.0, ls.power[3] / 4])
    assert abs(w[3] / (lum(world) * np.pi ** 2 * R * R) - 1) < 0.01
    K = 100_000
    x = np.broadcast_to(P, (K, 3)).copy()
    want = ls.pmf_at(x[:4], np.arange(4))
    lower = w * [1, 1, 1, 0]
    assert np.allclose(want, 0.5 * (w / w.sum() + lower / lower.sum()), rtol=1e-12)
    assert np.allclose(ls.pmf, ls.power / ls.power.sum()) and abs(ls.pmf[3] - want[3]) > 0.05
    rng = np.random.default_rng(96)
    u = rng.random(K)
    obs = np.bincount(ls.select_at(x, u), minlength=4)
    chsq, dof, pval = chi2_pvalue(obs[[0, 1, 3]], K * want[[0, 1, 3]])
    assert pval >= 0.001, (obs, K * want)
    s = ls.sample(x, u, np.random.default_rng(97).random((K, 2)))
    assert np.array_equal(s.light, ls.select_at(x, u))
    (Le_w, pdf_w), (Le_s, pdf_s) = ls.escape(s.wi)
    for entry, pdf in ((3, pdf_w), (0, pdf_s)):
        m = s.light == entry
        assert m.sum() > 1000 and np.allclose(s.pdf[m], pdf[m], rtol=1e-5)
    # The constant world: no light samples, no NEE pdf; the sun and the point light share them.
    flat, _ = build(lights, world=world)
    assert flat.pmf[3] > 0.05 and flat.nee_pmf[3] == 0.0
    assert np.allclose(flat.nee_pmf[:2], w[:2] / w[:2].sum(), rtol=1e-12)
    assert not np.any(flat.select_at(x[:1000], u[:1000]) == 3)
    assert np.all(flat.escape(s.wi[:1000])[0][1] == 0.0)


# -- light tree (native/light_tree.py) ------------------------------------------------------------------

def many_lights():
    """64 local emitters of every kind (points, spheres, spots, rectangles, disks facing several
    ways), a sun, the emissive triangles and a world: rng seed 90."""
    rng = np.random.default_rng(90)
    lights = []
    for k in range(64):
        pos = rng.uniform(-6, 6, 3) * (1, 1, 0.4) + (0, 0, 2)
        colour = tuple(rng.uniform(1, 30, 3))
        kind = k % 5
        if kind == 0:
            lights.append(Light(type="POINT", color=colour, matrix=light_matrix(pos)))
        elif kind == 1:
            lights.append(Light(type="POINT", radius=0.1, color=colour, matrix=light_matrix(pos)))
        elif kind == 2:
            lights.append(Light(type="SPOT", radius=0.05 * (k % 2), spot_size=0.6, spot_blend=0.2, color=colour,
                                matrix=light_matrix(pos, rng.normal(size=3))))
        else:
            lights.append(Light(type="AREA", shape="RECTANGLE" if kind == 3 else "DISK", size_x=0.4, size_y=0.2,
                                color=colour, matrix=light_matrix(pos, rng.normal(size=3))))
    lights.append(Light(type="SUN", angle=0.05, color=(0.3,) * 3, matrix=light_matrix((0, 0, 9), (0.2, 0.1, -1))))
    return build(lights, scene=tri_mesh_scene((0.01, 0.01, 0.02)))


def test_light_tree_selection_sums_to_one_and_matches_its_frequencies():
    """At shading points around the lights (seed 92): Σ over emitters of pmf_at = 1; select_at's
    frequencies over 400 000 u (seed 93) pass a multinomial χ² against pmf_at (α = 0.001 per
    point, Šidák over 4 points); and the pdf of sample() is pmf_at × the light's own pdf."""
    ls, _ = many_lights()
    E = ls.count + 2
    assert len(ls._tree()) > 0                                     # the tree is in use
    rng = np.random.default_rng(92)
    x = rng.uniform(-7, 7, (24, 3)) * (1, 1, 0.4) + (0, 0, 1.5)
    total = sum(ls.pmf_at(x, np.full(len(x), e)) for e in range(E))
    assert np.allclose(total, 1.0, rtol=1e-12, atol=0)
    K = 400_000
    u = np.random.default_rng(93).random(K)
    for xi in x[:4]:
        sel = ls.select_at(np.broadcast_to(xi, (K, 3)), u)
        assert (sel >= 0).all()
        want = ls.pmf_at(np.broadcast_to(xi, (E, 3)), np.arange(E))
        obs = np.bincount(sel, minlength=E)
        assert not obs[want == 0].any()
        chsq, dof, pval = chi2_pvalue(obs, K * want)
        assert pval >= sidak(4, 0.001), (obs, K * want)
        # The tree prefers what is near and bright: it differs from selection ∝ power.
        assert np.abs(want - ls.pmf).max() > 0.01


def test_light_tree_never_drops_a_light_that_reaches_the_point():
    """Unbiasedness: an emitter the tree gives probability 0 at x contributes nothing at x (its
    own next-event samples from x carry no radiance): spots seen from outside their cone, area
    lights from behind. 24 points (seed 94), 64 samples per light (seed 95)."""
    ls, scene = many_lights()
    rng = np.random.default_rng(94)
    x = rng.uniform(-7, 7, (24, 3)) * (1, 1, 0.4) + (0, 0, 1.5)
    u2 = np.random.default_rng(95).random((64, 2))
    zero = 0
    for i, light in enumerate(scene.lights[:ls.count]):
        if light.type == "SUN":
            continue
        single, _ = build([light])
        p = ls.pmf_at(x, np.full(len(x), i))
        for xi in x[p == 0]:
            zero += 1
            s = single.sample(np.broadcast_to(xi, (64, 3)).copy(), np.full(64, 0.5), u2)
            assert not (luminance(s.Li) * (s.pdf > 0)).any(), (i, light.type, xi)
    assert zero > 20                                               # the cone test does cut


# -- degenerate lights ------------------------------------------------------------------------------------

def _finite_everywhere(ls, K=2000, seed=78):
    rng = np.random.default_rng(seed)
    o = np.broadcast_to(P, (K, 3)).copy()
    with np.errstate(all="raise"):                                     # no 0/0, no overflow anywhere
        s = ls.sample(o, rng.random(K), rng.random((K, 2)))
        d = rng.normal(size=(K, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        t, Le, pdf = ls.intersect(o, d, np.full(K, np.inf))
        terms = ls.escape(d)
    for a in (s.wi, s.Li, s.pdf, Le, pdf, ls.pmf, ls.power):
        assert np.isfinite(a).all()
    assert not np.isnan(t).any()
    for L, p in terms:
        assert np.isfinite(L).all() and np.isfinite(p).all()
    return s, t


@pytest.mark.parametrize("shape", ["SQUARE", "RECTANGLE", "DISK", "ELLIPSE"])
def test_zero_size_area_light_is_skipped(shape):
    zero = [Light(type="AREA", shape=shape, size_x=0.0, size_y=0.0, color=(100.0,) * 3, matrix=light_matrix((0, 0, 1))),
            Light(type="AREA", shape=shape, size_x=1.0, size_y=0.0, color=(100.0,) * 3, matrix=light_matrix((0, 0, 1)))]
    ok = Light(type="POINT", radius=0.2, color=(10.0,) * 3, matrix=light_matrix((1, 1, 2)))
    # Alone: no light at all (nothing to sample, nothing to hit).
    for z in zero[: 1 if shape in ("SQUARE", "DISK") else 2]:
        ls, _ = build([z])
        assert not ls.has_lights and ls.count == 0
        s, t = _finite_everywhere(ls)
        assert (s.pdf == 0).all() and np.isinf(t).all()
        # Next to a real light: only that one is there.
        ls, _ = build([z, ok])
        assert ls.count == 1 and ls.has_lights
        s, t = _finite_everywhere(ls)
        assert (s.pdf > 0).all()


def test_zero_strength_lights_give_nothing_and_no_nan():
    lights = [Light(type=tp, color=(0.0,) * 3, radius=0.3, angle=0.2, matrix=light_matrix((0, 0, 1)))
              for tp in ("POINT", "SPOT", "SUN", "AREA")]
    ls, _ = build(lights)
    assert not ls.has_lights
    s, t = _finite_everywhere(ls)
    assert (s.pdf == 0).all() and (s.Li == 0).all() and np.isinf(t).all()
    # Zero-strength world and emission: nothing either.
    ls, _ = build([], scene=tri_mesh_scene((0.0, 0.0, 0.0)))
    assert ls.has_lights                                               # the mesh emits
    ls0, sc = build([], world=(0.0, 0.0, 0.0))
    assert not ls0.has_lights and ls0.escape(np.array([[0.0, 0.0, 1.0]])) == []
    # One zero-strength light next to a real one: the real one gets all the probability.
    ls, _ = build(lights + [Light(type="POINT", radius=0.2, color=(5.0,) * 3, matrix=light_matrix((1, 0, 2)))])
    s, _ = _finite_everywhere(ls)
    assert ls.count == 1 and (s.pdf > 0).all()
    # Zero-radius sphere / disk and a zero-angle sun are delta lights, not 0/0.
    for lt in (Light(type="POINT", radius=0.0, soft_falloff=True, color=(5.0,) * 3, matrix=light_matrix((1, 0, 2))),
               Light(type="SPOT", radius=0.0, color=(5.0,) * 3, matrix=aimed((1, 0, 2))),
               Light(type="SUN", angle=0.0, color=(5.0,) * 3, matrix=light_matrix((1, 0, 2)))):
        ls, _ = build([lt])
        s, _ = _finite_everywhere(ls)
        assert s.delta.all() and (s.pdf == 1.0).all()
