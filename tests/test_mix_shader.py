"""A Mix Shader whose factor varies per hit is evaluated on both sides, as Cycles evaluates every
closure of a shader (native/kernels/closure_mix.py, shading/hit.closure_inputs' pair): the
closure at a hit is (1 − Fac) × side 1 + Fac × side 2, not one side chosen by Fac.

The scene is direct light only: three quads side by side in the plane z = 0 (the Mix, side 1
alone, side 2 alone) under a delta sun and a black world, seen from above by an orthographic
camera, so every pixel inside a quad sees the same closure from the same direction: the Mix's
pixels must equal (1 − Fac) × side 1's + Fac × side 2's to rounding. One side per hit instead
gives each sample side 1 or side 2 (at 2 spp, pixels 0, 1/2 or all of the way between).
"""
import numpy as np

from native import Camera, Light, Material, Remap, Scene, Settings, render, shapes

FAC = 0.3
DIFFUSE = Material("side 1", diffuse=(0.8, 0.3, 0.2))
GOLD = Material("side 2", diffuse=(0.0, 0.0, 0.0), glossy=(0.9, 0.7, 0.3), glossy_alpha=0.35 ** 2,
                glossy_fresnel="CONDUCTOR")


def _mix_scene():
    """Quads 0, 1, 2 (x in [k, k + 1], y in [0, 1]) of materials 0: a Mix Shader of materials 1
    (Diffuse) and 2 (metallic Principled) whose Fac is a Checker of the hit's position between
    FAC and FAC (a program that runs per hit), 1 and 2; 4 × 4 pixels each."""
    from gistyle_addon.export.shader_graph import SLOT_DEFAULTS
    from native.shading import builder, hit as H, program as P
    s = Scene(width=12, height=4)
    obj = s.add_object("Quads")
    for k, m in enumerate((Material("mix", diffuse=(0.5, 0.5, 0.5)), DIFFUSE, GOLD)):
        s.add_mesh(*shapes.quad((k + 0.5, 0.5, 0), (0.5, 0, 0), (0, 0.5, 0)), s.add_material(m), obj)
    m = np.eye(4)
    m[:3, 3] = (1.5, 0.5, 0.05)
    s.camera = Camera(matrix=m, type="ORTHO", ortho_scale=3.0, clip_start=1e-4)
    # a sun 40° from the zenith: the gold lobe's highlight away from the view direction
    sun = np.eye(4)
    a = np.radians(40.0)
    sun[:3, :3] = [[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]]
    s.lights.append(Light(type="SUN", color=(3.0, 3.0, 3.0), matrix=sun, name="Sun"))
    b = builder.Builder()
    ch = b.op(P.OP_CHECKER, 4, a=b.attr(P.A_P, 3), b=b.const((FAC,) * 3 + (FAC,) * 3 + (3.0,)))
    mix = b.finish({P.O_MIX: b.part(ch, 0)}, SLOT_DEFAULTS)
    assert mix.varying
    sides = [builder.Builder().finish({}, SLOT_DEFAULTS) for _ in range(2)]
    s.shading = H.ShadingData([mix] + sides, ["MIX", "DIFFUSE", "PRINCIPLED"],
                              mixes=np.array([[1, 2], [-1, -1], [-1, -1]], np.int64))
    return s


def test_varying_mix_shader_is_the_weighted_sum_of_its_sides():
    img = render(_mix_scene(), Settings(method="PT", samples=2, seed=5, max_bounces=1, filter_type="BOX")).rgb
    # the inner 2 × 2 pixels of each quad (the 1.5-pixel box filter stays inside it)
    mix, one, two = (img[1:3, 4 * k + 1:4 * k + 3].astype(np.float64) for k in range(3))
    assert one.min() > 0.05 and np.abs(two - one).min() > 0.02       # the sides differ everywhere
    np.testing.assert_allclose(mix, (1 - FAC) * one + FAC * two, rtol=1e-5, atol=1e-7)


SIDE_1 = Material("side 1", diffuse=(0.6, 0.3, 0.3))
SIDE_2 = Material("side 2", diffuse=(0.2, 0.2, 0.6))


def _remapping_mix_scene(receiver):
    """A remapping quad (white ramp) whose material is a Mix Shader of two Diffuse BSDFs (SIDE_1,
    SIDE_2) with a per-hit factor FAC, under a delta sun 30° from the zenith and a black world;
    with receiver, a white quad standing at its edge, lit from behind (the side away from the
    quad). The Mix's own row (the constant reduction a render without programs uses) is black:
    every diffuse lobe there comes from its sides."""
    from gistyle_addon.export.shader_graph import SLOT_DEFAULTS
    from native.shading import builder, hit as H, program as P
    s = Scene(width=6, height=6)
    q = s.add_object("Quad", Remap(enabled=True, ramp=np.ones((2, 3), np.float32), lookup="LINEAR", y_min=0.0,
                                   y_max=1.0, w_min=0.0))
    mix = s.add_material(Material("mix", diffuse=(0.0, 0.0, 0.0)))
    s.add_material(SIDE_1)
    s.add_material(SIDE_2)
    s.add_mesh(*shapes.quad((0, 0, 0), (2, 0, 0), (0, 2, 0)), mix, q)
    white = s.add_material(Material("white"))
    if receiver:
        s.add_mesh(*shapes.quad((0, -2.5, 0.5), (2, 0, 0), (0, 0, 0.5)), white, s.add_object("Receiver"))
    sun = np.eye(4)
    th = np.radians(30.0)
    sun[:3, :3] = [[1, 0, 0], [0, np.cos(th), -np.sin(th)], [0, np.sin(th), np.cos(th)]]
    s.lights.append(Light(type="SUN", color=(2.0, 2.0, 2.0), matrix=sun, name="Sun"))
    s.camera = Camera(matrix=shapes.look_at((0, 0, 3), (0, 0, 0), up=(0, 1, 0)), lens=120.0)
    b = builder.Builder()
    ch = b.op(P.OP_CHECKER, 4, a=b.attr(P.A_P, 3), b=b.const((FAC,) * 3 + (FAC,) * 3 + (3.0,)))
    prog = b.finish({P.O_MIX: b.part(ch, 0)}, SLOT_DEFAULTS)
    sides = [builder.Builder().finish({}, SLOT_DEFAULTS) for _ in range(2)]
    s.shading = H.ShadingData([prog] + sides + [None], ["MIX", "DIFFUSE", "DIFFUSE", None],
                              mixes=np.array([[1, 2], [-1, -1], [-1, -1], [-1, -1]], np.int64))
    return s, np.radians(30.0)


def test_ftv_and_photons_take_the_mix_on_both_sides():
    """FTV's classification and photon scattering set up the path tracer's closure at a Mix
    Shader of two shaders: (1 − Fac) side 1 + Fac side 2 (kernels/shaded.material_at,
    closure_at), not one side per hit. FTV with next-event estimation at its photon-mapping
    vertices (test_ftv's exact sun case) then gives every pixel on the quad the mixture's radiance
    to rounding, as PT does; one side per hit gives each of its 4 rays per pixel side 1 or 2.
    Photons: every photon scattered once off the quad (both sides diffuse: the merged lobe's
    weight is its albedo, after Russian roulette its colour over its largest channel) reaches the
    receiver with that one colour; one side per hit gives two. And photons are recorded on the
    Mix although its own row is black (photons.deposit_materials ORs in its sides)."""
    from native import photons
    from native.image_io import luminance
    from native.integrators import path
    s, th = _remapping_mix_scene(False)
    rho = (1 - FAC) * np.array(SIDE_1.diffuse) + FAC * np.array(SIDE_2.diffuse)
    pt = render(s, Settings(method="PT", samples=2, seed=3, max_bounces=1, filter_type="BOX")).rgb
    on = pt.max(axis=2) > 0
    assert on.sum() >= 12
    np.testing.assert_allclose(pt[on], np.broadcast_to(rho / np.pi * 2.0 * np.cos(th), pt[on].shape), rtol=1e-5)
    st = Settings(method="FTV", ftv_rays_per_pixel=4, ftv_photons=2000, ftv_iterations=1, ftv_direct_samples=1,
                  filter_type="BOX", seed=1, max_bounces=1)
    ftv_img = render(s, st).image[..., :3]
    np.testing.assert_allclose(ftv_img[on], luminance(rho) / np.pi * 2.0 * np.cos(th), rtol=1e-5)

    s, _ = _remapping_mix_scene(True)
    ctx = path.Context(s, Settings(seed=11))
    try:
        n = 1 << 12
        direct = photons.trace(ctx, np.zeros(n, np.int64), np.arange(n), np.array([True, False]), 0)
        dep = photons.trace(ctx, np.zeros(n, np.int64), np.arange(n), np.array([False, True]), 1, skip_direct=True)
    finally:
        ctx.close()
    assert len(direct.obj) > n // 8                   # recorded on the Mix (its sides are diffuse)
    onto = dep.power.astype(np.float64)
    assert len(onto) > 20
    np.testing.assert_allclose(onto / onto.max(axis=1, keepdims=True), np.broadcast_to(rho / rho.max(), onto.shape),
                               rtol=1e-5)
