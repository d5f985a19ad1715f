"""The path tracer against closed forms (../shared/notes/ppm-and-tests.md).

Each test renders 16 independent replicates (fixed seeds 7 + 1000 r, or 1 + 1000 r) of a few
pixels straight from the kernel and checks their mean against the exact value within t·SE, the
standard error taken from the spread of the replicates (99.9% two-sided Student t, 15 dof).
"""
import numpy as np
import pytest

from native import Light, Settings
from tests.scenes import furnace_scene, mean_and_tolerance, per_sample, plane_scene

DIRECT = Settings(max_bounces=0, seed=7, filter_type="BOX")


def centre_pixel(scene):
    return [(scene.height // 2) * scene.width + scene.width // 2]


def light_matrix(pos):
    m = np.eye(4)
    m[:3, 3] = pos
    return m


def test_furnace_diffuse_sphere_renders_as_its_albedo():
    rho = 0.5
    s = furnace_scene(albedo=rho, res=24)
    # Pixels whose centre ray certainly hits the sphere (inner disk of the image).
    yy, xx = np.mgrid[0:24, 0:24]
    r = np.hypot(xx + 0.5 - 12, yy + 0.5 - 12)
    inner = np.nonzero((r < 5).ravel())[0]
    outer = np.nonzero((r > 11.5).ravel())[0]
    mean, tol = mean_and_tolerance(s, Settings(max_bounces=8, seed=1, filter_type="BOX"), inner, 4)
    assert np.all(np.abs(mean - rho) < tol), (mean, tol)
    bg = per_sample(s, Settings(max_bounces=8, seed=1, filter_type="BOX"), outer, 4)
    assert np.allclose(bg, 1.0)


def test_disk_light_on_axis():
    L_target, R, h, rho = None, 0.5, 2.0, 1.0
    s = plane_scene(albedo=rho)
    P = 100.0
    s.lights = [Light(type="AREA", shape="DISK", size_x=2 * R, color=(P,) * 3, matrix=light_matrix((0, 0, h)))]
    L = P / (np.pi * np.pi * R * R)                                 # L = P / (π A), A = π R²
    E = np.pi * L * R * R / (R * R + h * h)
    mean, tol = mean_and_tolerance(s, DIRECT, centre_pixel(s), 256)
    assert np.all(np.abs(mean - rho * E / np.pi) < tol), (mean, rho * E / np.pi, tol)


def test_rectangle_light_under_corner():
    a, b, h, rho, P = 1.0, 2.0, 1.5, 1.0, 50.0
    s = plane_scene(albedo=rho)
    s.lights = [Light(type="AREA", shape="RECTANGLE", size_x=a, size_y=b, color=(P,) * 3,
                      matrix=light_matrix((a / 2, b / 2, h)))]
    L = P / (np.pi * a * b)
    A, B = a / h, b / h
    E = (L / 2) * (A / np.sqrt(1 + A * A) * np.arctan(B / np.sqrt(1 + A * A))
                   + B / np.sqrt(1 + B * B) * np.arctan(A / np.sqrt(1 + B * B)))
    # The camera looks at the origin, under the rectangle's corner.
    mean, tol = mean_and_tolerance(s, DIRECT, centre_pixel(s), 256)
    assert np.all(np.abs(mean - rho * E / np.pi) < tol), (mean, rho * E / np.pi, tol)


@pytest.mark.parametrize("soft", [False, True])
def test_sphere_light_off_axis(soft):
    r, d, theta, rho, P = 0.3, 2.0, np.radians(30), 1.0, 80.0
    s = plane_scene(albedo=rho)
    c = d * np.array([np.sin(theta), 0, np.cos(theta)])
    s.lights = [Light(type="POINT", radius=r, soft_falloff=soft, color=(P,) * 3, matrix=light_matrix(c))]
    L = P / (4 * np.pi ** 2 * r * r)
    # Sphere: a cone of half-angle asin(r/d); soft falloff: a disk facing the point, a cone of
    # half-angle atan(r/d). Either way E = π L sin²(half-angle) cos θ (cone above the horizon).
    sin2 = (r / d) ** 2 if not soft else r * r / (r * r + d * d)
    E = np.pi * L * sin2 * np.cos(theta)
    mean, tol = mean_and_tolerance(s, DIRECT, centre_pixel(s), 256)
    assert np.all(np.abs(mean - rho * E / np.pi) < tol), (mean, rho * E / np.pi, tol)


def test_delta_point_spot_and_sun():
    rho, P, d = 1.0, 40.0, 1.5
    expect = rho * P / (4 * np.pi * d * d) / np.pi
    for lt in (Light(type="POINT", radius=0.0, color=(P,) * 3, matrix=light_matrix((0, 0, d))),
               Light(type="SPOT", radius=0.0, color=(P,) * 3, matrix=light_matrix((0, 0, d)),
                     spot_size=np.radians(60), spot_blend=0.0)):
        s = plane_scene(albedo=rho)
        s.lights = [lt]
        x = per_sample(s, DIRECT, centre_pixel(s), 16)
        assert np.allclose(x, expect, rtol=1e-5), (lt.type, x.mean(), expect)
    # A sun tilted by 60°: E = S cos 60°.
    S = 3.0
    m = np.eye(4)
    ang = np.radians(60)
    m[:3, :3] = [[np.cos(ang), 0, np.sin(ang)], [0, 1, 0], [-np.sin(ang), 0, np.cos(ang)]]
    s = plane_scene(albedo=rho)
    s.lights = [Light(type="SUN", color=(S,) * 3, matrix=m, angle=0.0)]
    x = per_sample(s, DIRECT, centre_pixel(s), 16)
    assert np.allclose(x, rho * S * np.cos(ang) / np.pi, rtol=1e-5)


def test_sun_with_angle_gives_its_strength():
    rho, S = 1.0, 2.0
    s = plane_scene(albedo=rho)
    s.lights = [Light(type="SUN", color=(S,) * 3, matrix=np.eye(4), angle=np.radians(10))]
    mean, tol = mean_and_tolerance(s, DIRECT, centre_pixel(s), 64)
    # A cone of half-angle 5° about the normal: E = π L sin²(a/2) = S exactly.
    assert np.all(np.abs(mean - rho * S / np.pi) < tol + 1e-4)


def test_spot_cone_blocks_outside():
    s = plane_scene()
    m = light_matrix((3.0, 0, 1.0))                                  # far off to the side, pointing down
    s.lights = [Light(type="SPOT", radius=0.0, color=(100.0,) * 3, matrix=m, spot_size=np.radians(20),
                      spot_blend=0.1)]
    x = per_sample(s, DIRECT, centre_pixel(s), 4)
    assert np.all(x == 0)


def polygon_irradiance(verts, L, n=(0, 0, 1)):
    """E at the origin from a polygon of radiance L: (L/2) Σ arccos(v̂_i·v̂_i+1) (n·normalize(v_i × v_i+1))."""
    v = np.asarray(verts, float)
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    w = np.roll(v, -1, axis=0)
    c = np.cross(v, w)
    return abs(L / 2 * np.sum(np.arccos(np.clip((v * w).sum(1), -1, 1)) * (c @ np.asarray(n, float))
                              / np.linalg.norm(c, axis=1)))


def test_emissive_mesh_is_two_sided():
    """An emissive quad above the plane lights it the same with either face down."""
    from native import Material, shapes
    a, h, Le = 0.4, 1.0, 5.0
    E = polygon_irradiance([(-a, -a + 0.3, h), (a, -a + 0.3, h), (a, a + 0.3, h), (-a, a + 0.3, h)], Le)
    for flip in (False, True):
        s = plane_scene()
        m = s.add_material(Material("Lamp", diffuse=(0, 0, 0), emission=(Le,) * 3))
        o = s.add_object("Lamp")
        u, v = (a, 0, 0), (0, a, 0)
        if flip:
            u, v = v, u
        p, n = shapes.quad((0, 0.3, h), u, v)
        s.add_mesh(p, n, m, o)
        mean, tol = mean_and_tolerance(s, DIRECT, centre_pixel(s), 256)
        assert np.all(np.abs(mean - E / np.pi) < tol), (flip, mean, E / np.pi, tol)


def test_world_lights_a_plane():
    """An open plane under a uniform world of radiance 1: E = π, so L_out = ρ."""
    s = plane_scene(albedo=0.7)
    s.world = (1.0, 1.0, 1.0)
    mean, tol = mean_and_tolerance(s, DIRECT, centre_pixel(s), 256)
    assert np.all(np.abs(mean - 0.7) < tol), (mean, tol)
