"""Photon emission and tracing (native/photons.py) against closed forms.

Irradiance tests: photons of one emitter land on a large diffuse plane z = 0; the flux they
deposit in a disk of radius r around a point, divided by π r² and the number emitted, estimates
the disk average of the irradiance E, which is computed from the closed form
(../shared/notes/ppm-and-tests.md) by quadrature over the disk. Every test emits P_PASSES
photon passes of equal size (seed 11; each pass is an independently scrambled Sobol set), and
the spread of the per-pass estimates gives the standard error: |mean − exact| < t·SE
(99.9% two-sided Student t, 15 dof) + 0.2% for the quadrature.
"""
import numpy as np
import pytest

from native import Light, Material, Scene, Settings, shapes
from native.image_io import luminance
from native.integrators import path
from native import photons
from tests.scenes import T_15_9995, ortho_camera_at

P_PASSES = 16
PER_PASS = 1 << 13


def light_matrix(pos, rot=None):
    m = np.eye(4)
    if rot is not None:
        m[:3, :3] = rot
    m[:3, 3] = pos
    return m


def plane(extra=None, world=(0.0, 0.0, 0.0)):
    s = Scene(width=4, height=4, world=world)
    obj = s.add_object("Plane")
    mat = s.add_material(Material("White", diffuse=(1.0, 1.0, 1.0)))
    s.add_mesh(*shapes.quad((0, 0, 0), (50, 0, 0), (0, 50, 0)), mat, obj)
    if extra:
        extra(s)
    s.camera = ortho_camera_at((0, 0, 0))
    s.validate()
    return s


def disk_irradiance(scene, centre, r, per_pass=PER_PASS, passes=P_PASSES, bounces=0):
    """Per-pass estimates (passes, 3) of the disk-average irradiance around centre (z = 0)."""
    ctx = path.Context(scene, Settings(seed=11))
    try:
        pass_ids = np.repeat(np.arange(passes), per_pass)
        photon_ids = np.tile(np.arange(per_pass), passes)
        dep = photons.trace(ctx, pass_ids, photon_ids, np.array([True] + [False] * (len(scene.objects) - 1)), bounces)
    finally:
        ctx.close()
    c = np.asarray(centre, float)
    inside = (np.hypot(dep.pos[:, 0] - c[0], dep.pos[:, 1] - c[1]) < r) & (dep.ngs[:, 2] > 0)
    est = np.zeros((passes, 3))
    for q in range(passes):
        m = inside & (dep.pass_id == q)
        est[q] = dep.power[m].astype(np.float64).sum(axis=0) / (np.pi * r * r * per_pass)
    return est


def disk_average(E, centre, r, n=48):
    """Area average of E(points (K, 3)) over the disk of radius r at centre in the plane z = 0."""
    rr = r * np.sqrt((np.arange(n) + 0.5) / n)                    # equal-area rings
    ph = 2 * np.pi * (np.arange(2 * n) + 0.5) / (2 * n)
    R, PH = np.meshgrid(rr, ph, indexing="ij")
    pts = np.stack([centre[0] + R * np.cos(PH), centre[1] + R * np.sin(PH), np.zeros_like(R)], -1).reshape(-1, 3)
    return float(np.mean(E(pts)))


def polygon_E(verts, L):
    """Irradiance at points p (K, 3) on z = 0 (normal +z) from a polygon of radiance L fully
    above their horizon (Lambert's formula)."""
    verts = np.asarray(verts, float)

    def E(p):
        tot = np.zeros(len(p))
        for i in range(len(verts)):
            a = verts[i] - p
            b = verts[(i + 1) % len(verts)] - p
            a /= np.linalg.norm(a, axis=1, keepdims=True)
            b /= np.linalg.norm(b, axis=1, keepdims=True)
            th = np.arccos(np.clip(np.einsum("ij,ij->i", a, b), -1, 1))
            g = np.cross(a, b)
            g /= np.linalg.norm(g, axis=1, keepdims=True)
            tot += th * g[:, 2]
        return np.abs(tot) * L / 2
    return E


def parallel_disk_E(centre, R, h, L):
    """Irradiance at points p (K, 3) on z = 0 (normal +z) from a disk of radius R and radiance L
    at height h facing down, centred above `centre` (the point-to-parallel-disk view factor):
    E = π L / 2 · (1 − (h² + ρ² − R²) / √((h² + ρ² + R²)² − 4 R² ρ²)), ρ the horizontal offset."""
    def E(p):
        rho2 = (p[:, 0] - centre[0]) ** 2 + (p[:, 1] - centre[1]) ** 2
        return np.pi * L / 2 * (1 - (h * h + rho2 - R * R) / np.sqrt((h * h + rho2 + R * R) ** 2 - 4 * R * R * rho2))
    return E


def check(est, exact):
    mean = est.mean(axis=0)
    se = est.std(axis=0, ddof=1) / np.sqrt(len(est))
    tol = T_15_9995 * se + 2e-3 * abs(exact) + 1e-9
    assert np.all(np.abs(mean - exact) < tol), (mean, exact, tol)
    assert np.all(se < 0.05 * abs(exact)), ("too few photons in the disk for a meaningful test", se, exact)


def test_delta_point_light():
    P, h = 100.0, 1.0
    s = plane()
    s.lights = [Light(type="POINT", radius=0.0, color=(P,) * 3, matrix=light_matrix((0.3, 0, h)))]
    I = P / (4 * np.pi)
    for c, r in (((0, 0), 0.25), ((0.9, 0.4), 0.25)):
        exact = disk_average(lambda p: I * h / np.sum((p - [0.3, 0, h]) ** 2, axis=1) ** 1.5, c, r)
        check(disk_irradiance(s, c, r), exact)


def test_sphere_light():
    P, rad, h = 80.0, 0.2, 1.2
    s = plane()
    s.lights = [Light(type="POINT", radius=rad, soft_falloff=False, color=(P,) * 3, matrix=light_matrix((0, 0, h)))]
    L = P / (4 * np.pi ** 2 * rad * rad)

    def E(p):
        v = np.array([0, 0, h]) - p
        d = np.linalg.norm(v, axis=1)
        return np.pi * L * (rad / d) ** 2 * (v[:, 2] / d)          # sphere fully above the horizon
    for c in ((0, 0), (0.7, 0.0)):
        check(disk_irradiance(s, c, 0.25), disk_average(E, c, 0.25))


def test_spot_light_cone_and_blend():
    P, h = 100.0, 1.0
    size, blend = np.radians(70), 0.3
    s = plane()
    s.lights = [Light(type="SPOT", radius=0.0, color=(P,) * 3, spot_size=size, spot_blend=blend,
                      matrix=light_matrix((0, 0, h)))]
    I = P / (4 * np.pi)
    ch = np.cos(size / 2)

    def E(p):
        v = p - [0, 0, h]
        d = np.linalg.norm(v, axis=1)
        cos_t = -v[:, 2] / d
        x = np.clip((cos_t - ch) / ((1 - ch) * blend), 0, 1)
        return I * x * x * (3 - 2 * x) * cos_t / d ** 2
    # The centre (full intensity) and a point in the smoothstep band.
    for c in ((0, 0), (0.62, 0.0)):
        check(disk_irradiance(s, c, 0.12 if c[0] else 0.25), disk_average(E, c, 0.12 if c[0] else 0.25))


@pytest.mark.parametrize("angle", [0.0, np.radians(10)])
def test_sun(angle):
    S = 3.0
    tilt = np.radians(30)
    rot = np.array([[1, 0, 0], [0, np.cos(tilt), -np.sin(tilt)], [0, np.sin(tilt), np.cos(tilt)]])
    s = plane()
    s.lights = [Light(type="SUN", angle=angle, color=(S,) * 3, matrix=light_matrix((0, 0, 5), rot))]
    # The bounding disk is large (the plane is 100 m wide): a 4 m disk gets enough photons.
    check(disk_irradiance(s, (0, 0), 4.0, per_pass=1 << 14), S * np.cos(tilt))


@pytest.mark.parametrize("shape", ["RECTANGLE", "DISK"])
def test_area_light(shape):
    P, h, a, b = 50.0, 1.0, 1.0, 0.6
    s = plane()
    s.lights = [Light(type="AREA", shape=shape, size_x=a, size_y=b, color=(P,) * 3, matrix=light_matrix((0.2, 0, h)))]
    if shape == "RECTANGLE":
        L = P / (np.pi * a * b)
        E = polygon_E([(0.2 - a / 2, -b / 2, h), (0.2 + a / 2, -b / 2, h), (0.2 + a / 2, b / 2, h),
                       (0.2 - a / 2, b / 2, h)], L)
    else:
        L = P / (np.pi * a * a * np.pi / 4)                           # DISK: size_y ignored
        E = parallel_disk_E((0.2, 0.0), a / 2, h, L)
    for c in ((0.2, 0), (-0.5, 0.3)):
        check(disk_irradiance(s, c, 0.25), disk_average(E, c, 0.25))


def test_emissive_triangle_two_sided():
    Le, h = 4.0, 0.8
    tri = np.array([[[-0.5, -0.4, h], [0.6, -0.3, h], [0.0, 0.5, h]]], np.float32)
    nrm = np.repeat(np.array([[[0, 0, 1]]], np.float32), 3, axis=1)

    def add(s):
        o = s.add_object("Emitter")
        m = s.add_material(Material("Emit", diffuse=(0, 0, 0), emission=(Le,) * 3))
        s.add_mesh(tri, nrm, m, o)
    s = plane(add)
    # The triangle's normal faces up (away from the plane): two-sided emission still lights it.
    for c in ((0, 0), (0.6, 0.3)):
        check(disk_irradiance(s, c, 0.2), disk_average(polygon_E(tri[0], Le), c, 0.2))


def test_world():
    L = 0.7
    s = plane(world=(L, L, L))
    check(disk_irradiance(s, (0, 0), 6.0, per_pass=1 << 14), np.pi * L)


def test_emitted_power_of_a_mixed_set():
    """Σ β / N over all photons is the total power, per channel, of coloured lights of every kind."""
    def add(s):
        o = s.add_object("Emitter")
        m = s.add_material(Material("Emit", diffuse=(0, 0, 0), emission=(0.5, 1.0, 2.0)))
        s.add_mesh(*shapes.quad((0, 0, 3), (0.5, 0, 0), (0, 0.5, 0)), m, o)
    s = plane(add, world=(0.01, 0.02, 0.03))
    s.lights = [Light(type="POINT", radius=0.1, color=(30.0, 10.0, 5.0), matrix=light_matrix((1, 1, 2))),
                Light(type="AREA", shape="SQUARE", size_x=0.5, color=(5.0, 20.0, 5.0), matrix=light_matrix((0, 0, 2))),
                Light(type="SUN", color=(0.1, 0.1, 0.3), matrix=light_matrix((0, 0, 5)))]
    ctx = path.Context(s, Settings(seed=3))
    try:
        R = ctx.lights.bounds_radius
        exact = (np.array([30.0, 10.0, 5.0]) + np.array([5.0, 20.0, 5.0]) + np.array([0.1, 0.1, 0.3]) * np.pi * R * R
                 + 2 * np.pi * 1.0 * np.array([0.5, 1.0, 2.0]) + np.array([0.01, 0.02, 0.03]) * 4 * np.pi ** 2 * R * R)
        est = []
        for q in range(P_PASSES):
            b = photons.emit_pass(ctx, np.full(PER_PASS, q), np.arange(PER_PASS))
            assert np.isfinite(b.power).all() and (b.power >= 0).all()
            est.append(b.power.mean(axis=0))
        check(np.array(est), exact)
    finally:
        ctx.close()


@pytest.mark.parametrize("glass_alpha", [0.0, 0.09])
def test_photons_through_glass_match_the_path_tracer(glass_alpha):
    """The adjoint: photons refracted through a glass slab (smooth and rough) deposit the
    irradiance whose radiance ρE/π the path tracer computes under the same slab."""
    h = 1.5

    def add(s):
        o = s.add_object("Slab")
        m = s.add_material(Material("Glass", diffuse=(0, 0, 0), glass=(1, 1, 1), glass_alpha=glass_alpha, ior=1.5))
        s.add_mesh(*shapes.box((0, 0, 0.6), (3, 3, 0.2)), m, o)
    s = plane(add)
    s.lights = [Light(type="AREA", shape="SQUARE", size_x=1.0, color=(40.0,) * 3, matrix=light_matrix((0, 0, h)))]
    r = 0.15
    est = disk_irradiance(s, (0, 0), r, bounces=12)
    # PT: the radiance of the white plane (ρ = 1) seen straight down through the slab, π L = E.
    from tests.scenes import mean_and_tolerance
    pt = Settings(seed=5, filter_type="BOX", max_bounces=12, transmission_bounces=12, rr_depth=12)
    mean_pt, tol_pt = mean_and_tolerance(s, pt, [0], 256)
    E_pt = np.pi * mean_pt                      # the camera pixel is tiny: a point, not a disk
    m = est.mean(axis=0)
    se = est.std(axis=0, ddof=1) / np.sqrt(len(est))
    # The disk average differs from the point value by the irradiance's curvature: < 1% here
    # (the unobstructed E of this light varies by 1.3% over the disk; the slab blurs it less).
    tol = T_15_9995 * se + np.pi * tol_pt + 0.01 * E_pt
    assert np.all(np.abs(m - E_pt) < tol), (m, E_pt, tol)
    # The slab really changes the light: Fresnel losses, inter-reflections, and the light seen
    # closer through the slab (apparent depth), which here raises E by ~18%.
    E_free = polygon_E([(-0.5, -0.5, h), (0.5, -0.5, h), (0.5, 0.5, h), (-0.5, 0.5, h)], 40.0 / np.pi)(np.zeros((1, 3)))
    assert np.all(np.abs(m / E_free - 1) > 0.05), (m, E_free)


def test_kernels_trace_the_photons_of_the_numpy_oracle(monkeypatch):
    """native/photons.py's kernels against the numpy tracer tests/photons_reference.py (seed 2):
    the same deposits in the same order (last-bit differences of float64 arithmetic aside), for
    glossy, glass and diffuse surfaces, a spot with a radius (its cone factor at the first hit),
    an area light that absorbs photons and an emissive triangle, with and without the first hit;
    the same deposits, bit for bit, on one thread as on all (every kernel call split into chunks
    over the threads, however few rows) and traced in chunks of photons (photons.trace_steps)."""
    from native.kernels import sched
    from tests import photons_reference
    monkeypatch.setattr(sched, "SERIAL_BELOW", 1)

    def add(s):
        o = s.add_object("Things")
        g = s.add_material(Material("Glossy", diffuse=(0.3, 0.2, 0.1), glossy=(0.8, 0.8, 0.8), glossy_alpha=0.2,
                                    glossy_fresnel="DIELECTRIC"))
        s.add_mesh(*shapes.box((0.5, 0, 0.3), (0.4, 0.4, 0.6)), g, o)
        m = s.add_material(Material("Glass", diffuse=(0, 0, 0), glass=(1, 1, 1), glass_alpha=0.04, ior=1.5))
        s.add_mesh(*shapes.box((-0.5, 0, 0.3), (0.4, 0.4, 0.6)), m, o)
        e = s.add_material(Material("Emit", diffuse=(0, 0, 0), emission=(3.0, 2.0, 1.0)))
        s.add_mesh(*shapes.quad((0, 1, 1), (0.3, 0, 0), (0, 0.3, 0)), e, o)
    s = plane(add)
    s.lights = [Light(type="SPOT", radius=0.1, color=(50.0,) * 3, spot_size=np.radians(60), spot_blend=0.2,
                      matrix=light_matrix((0, 0, 2))),
                Light(type="AREA", shape="SQUARE", size_x=0.5, color=(20.0,) * 3, matrix=light_matrix((0.4, 0.4, 1.5)))]
    ctx = path.Context(s, Settings(seed=2))
    ids = np.arange(1 << 12)
    try:
        for skip in (False, True):
            args = (ctx, ids // 1024, ids % 1024, np.array([True, True]), 6, skip)
            a, b = photons.trace(*args), photons_reference.trace(*args)
            assert len(a) > (200 if skip else 2000) and set(np.unique(a.obj)) == {0, 1}
            assert len(a) == len(b)
            for f in ("pos", "ngs", "power"):
                np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=1e-5, atol=1e-6)
            np.testing.assert_array_equal(a.obj, b.obj)
            np.testing.assert_array_equal(a.pass_id, b.pass_id)
        before = sched.threads()
        sched.set_threads(1)
        try:
            c = photons.trace(*args)
        finally:
            sched.set_threads(before)
        for f in photons.Deposits.__slots__:
            np.testing.assert_array_equal(getattr(a, f), getattr(c, f))
        # Traced in chunks of 1000 photons (across the passes of 1024), a stop check after each
        # bounce of a chunk: the same deposits in the same order, bit for bit; a stop drops them.
        steps = photons.trace_steps(*args, chunk=1000)
        checks = 0
        try:
            next(steps)
            while True:
                checks += 1
                steps.send(False)
        except StopIteration as e:
            d = e.value
        assert checks > 5 * 2                               # 5 chunks, more than 2 bounces each
        for f in photons.Deposits.__slots__:
            np.testing.assert_array_equal(getattr(a, f), getattr(d, f))
        steps = photons.trace_steps(*args, chunk=1000)
        next(steps)
        with pytest.raises(StopIteration) as stopped:
            steps.send(True)
        assert stopped.value.value is None
    finally:
        ctx.close()


def test_guided_emission_keeps_the_estimate_and_lowers_its_spread():
    """Guided emission (native/photon_guide.py), seed 11: a guide learned from one uniform pass of
    an area light toward four hit points off its axis, then P_PASSES passes emitted uniformly and
    P_PASSES guided (other pass numbers: independent). At every hit point PPM's estimate with a
    fixed radius (ppm.HitPoints, α = 1) per pass: the guided mean is the closed form (check: t·SE),
    the two means agree within t·√(SE_u² + SE_g²), and the guided passes spread less (the point
    of guiding: its per-pass s.d. under 2/3 of the uniform one's, a margin, not a tolerance). The
    guided photons (two passes) are the same, bit for bit, on one thread as on all."""
    from native import ppm
    from native.kernels import sched
    from native.photon_guide import PhotonGuide
    h, r = 1.5, 0.25
    s = plane()
    s.lights = [Light(type="AREA", shape="SQUARE", size_x=1.0, color=(40.0,) * 3, matrix=light_matrix((0, 0, h)))]
    E = polygon_E([(-0.5, -0.5, h), (0.5, -0.5, h), (0.5, 0.5, h), (-0.5, 0.5, h)], 40.0 / np.pi)
    centres = np.array([(2.0, 0.0), (2.4, 0.0), (2.0, 0.4), (2.4, 0.4)])
    pos = np.c_[centres, np.zeros(4)].astype(np.float32)
    exact = np.array([disk_average(E, c, r) for c in centres])
    ctx = path.Context(s, Settings(seed=11))
    deposit = np.array([True])

    def run(passes, guide=None, cells=None):
        ids = np.tile(np.arange(PER_PASS), len(passes))
        return photons.trace(ctx, np.repeat(passes, PER_PASS), ids, deposit, 0, guide=guide, cells_out=cells)

    def estimates(dep, passes):
        out = []
        for q in passes:
            m = dep.pass_id == q
            hp = ppm.HitPoints(pos, np.tile(np.float32([0, 0, 1]), (4, 1)), np.zeros(4, np.int32), np.full(4, r), 1.0)
            hp.add_pass(dep.pos[m], dep.ngs[m], dep.power[m], dep.obj[m], n_emitted=PER_PASS)
            out.append(hp.flux_density()[:, 0])
        return np.array(out)                                     # (passes, 4)
    try:
        guide = PhotonGuide(1, pos, r)
        cells = np.zeros(PER_PASS, np.int32)
        pilot = run(np.array([0]), guide.table, cells)
        guide.learn(cells, pilot.photon, pilot.power, pilot.pos)
        guide.refresh()
        assert len(guide.table.cdf) == guide.C
        uni_passes, gui_passes = np.arange(1, 1 + P_PASSES), np.arange(1 + P_PASSES, 1 + 2 * P_PASSES)
        u = estimates(run(uni_passes), uni_passes)
        dep = run(gui_passes, guide.table)
        g = estimates(dep, gui_passes)
        before = sched.threads()
        sched.set_threads(1)
        try:
            one = run(gui_passes[:2], guide.table)
        finally:
            sched.set_threads(before)
    finally:
        ctx.close()
    first = dep.pass_id < gui_passes[2]
    for f in photons.Deposits.__slots__:
        np.testing.assert_array_equal(getattr(dep, f)[first], getattr(one, f))
    check(g, exact)
    se_u, se_g = u.std(axis=0, ddof=1) / np.sqrt(P_PASSES), g.std(axis=0, ddof=1) / np.sqrt(P_PASSES)
    assert np.all(np.abs(u.mean(axis=0) - g.mean(axis=0)) < T_15_9995 * np.hypot(se_u, se_g)), (u.mean(0), g.mean(0))
    assert np.all(se_g < 2 / 3 * se_u), (se_g, se_u)


def test_guided_ftv_render_is_deterministic_over_threads():
    """A GUIDED FTV render (seed 4; the guide renewed after passes 1, 2, 4 of 6): the same image on
    one thread as on all, and not the UNIFORM one (the guide is used)."""
    import dataclasses
    from native import render
    from tests.scenes import sphere_on_floor
    s = sphere_on_floor(remap=True, ramp=[[0, 0, 1], [1, 0, 0]], res=16)
    st = Settings(method="FTV", ftv_rays_per_pixel=2, ftv_photons=2000, ftv_iterations=6, seed=4,
                  ftv_photon_emission="GUIDED")
    a = render(s, st)
    b = render(s, dataclasses.replace(st, threads=1))
    assert a.state.info["photon_emission"] == "GUIDED" and a.state.info["photon_passes"] == 6
    np.testing.assert_array_equal(a.image, b.image)
    assert not np.array_equal(a.image, render(s, dataclasses.replace(st, ftv_photon_emission="UNIFORM")).image)
