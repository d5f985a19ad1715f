"""A Mix Shader whose factor varies per hit is evaluated on both sides, as Cycles evaluates every
closure of a shader (native/kernels/closure_mix.py, shading/hit.closure_inputs' pair): the
closure at a hit is (1 − Fac) × side 1 + Fac × side 2, not one side chosen by Fac.

The scene is direct light only: a plane under a delta sun and a black world, seen from above by
an orthographic camera, so with one seed every pixel's value is a fixed function of its camera
samples and the closure there: a render of the Mix must equal (1 − Fac) × the render of side 1
alone + Fac × that of side 2 (same seed, same camera samples) to rounding. One side per hit
instead gives each sample side 1 or side 2 (at 2 spp, pixels 0, 1/2 or all of the way between).
"""
import numpy as np

from native import Camera, Light, Material, Scene, Settings, render, shapes

FAC = 0.3
DIFFUSE = Material("side 1", diffuse=(0.8, 0.3, 0.2))
GOLD = Material("side 2", diffuse=(0.0, 0.0, 0.0), glossy=(0.9, 0.7, 0.3), glossy_alpha=0.35 ** 2,
                glossy_fresnel="CONDUCTOR")


def _plane(materials, shading=None, res=8):
    s = Scene(width=res, height=res)
    obj = s.add_object("Plane")
    for m in materials:
        s.add_material(m)
    p, n = shapes.quad((0, 0, 0), (50, 0, 0), (0, 50, 0))
    s.add_mesh(p, n, 0, obj)
    m = np.eye(4)
    m[:3, 3] = (0.0, 0.0, 0.05)
    s.camera = Camera(matrix=m, type="ORTHO", ortho_scale=1.0, clip_start=1e-4)
    # a sun 40° from the zenith: the gold lobe's highlight away from the view direction
    sun = np.eye(4)
    a = np.radians(40.0)
    sun[:3, :3] = [[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]]
    s.lights.append(Light(type="SUN", color=(3.0, 3.0, 3.0), matrix=sun, name="Sun"))
    s.shading = shading
    return s


def _mix_scene():
    """Material 0: a Mix Shader of materials 1 (Diffuse) and 2 (metallic Principled) whose Fac is
    a Checker of the hit's position between FAC and FAC: a program that runs per hit."""
    from gistyle_addon.export.shader_graph import SLOT_DEFAULTS
    from native.shading import builder, hit as H, program as P
    b = builder.Builder()
    ch = b.op(P.OP_CHECKER, 4, a=b.attr(P.A_P, 3), b=b.const((FAC,) * 3 + (FAC,) * 3 + (3.0,)))
    mix = b.finish({P.O_MIX: b.part(ch, 0)}, SLOT_DEFAULTS)
    assert mix.varying
    sides = [builder.Builder().finish({}, SLOT_DEFAULTS) for _ in range(2)]
    shading = H.ShadingData([mix] + sides, ["MIX", "DIFFUSE", "PRINCIPLED"],
                            mixes=np.array([[1, 2], [-1, -1], [-1, -1]], np.int64))
    return _plane([Material("mix", diffuse=(0.5, 0.5, 0.5)), DIFFUSE, GOLD], shading)


def test_varying_mix_shader_is_the_weighted_sum_of_its_sides():
    st = Settings(method="PT", samples=2, seed=5, max_bounces=1, filter_type="BOX")
    mix = render(_mix_scene(), st).rgb.astype(np.float64)
    one = render(_plane([DIFFUSE]), st).rgb.astype(np.float64)
    two = render(_plane([GOLD]), st).rgb.astype(np.float64)
    assert one.min() > 0.05 and np.abs(two - one).min() > 0.02       # the sides differ everywhere
    np.testing.assert_allclose(mix, (1 - FAC) * one + FAC * two, rtol=1e-5, atol=1e-7)
