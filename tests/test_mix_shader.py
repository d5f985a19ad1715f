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

from native import Camera, Light, Material, Scene, Settings, render, shapes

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
