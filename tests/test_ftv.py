"""FTV (paper §5) and its §5.4 comparisons, on hand-built scenes (no Blender).

Scene builders fig10_scene / fig11_scene / fig12_scene are small analogues of the paper's
Fig. 10 (a glass sphere focusing a sphere light onto a diffuse remapping sphere), Fig. 11 (a
remapping sphere seen through glass) and Fig. 12 (two glossy remapping spheres in a box); the
benchmark (bench/bench_ftv.py) uses them at the paper's Table 1 settings.

Statistical tests state their seeds; tolerances come from replicate spreads (Student t, 99.9%).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from native import Camera, Light, Material, Object, Remap, Scene, Settings, render, shapes
from native.image_io import luminance
from native.integrators import ftv
from tests.scenes import per_sample, veiled_quad

# -- scenes ---------------------------------------------------------------------------------------

WHITE = [[1.0, 1.0, 1.0], [1.0, 1.0, 1.0]]
# Quantised 3-band ramps for CONSTANT look-up: u < 1/3, [1/3, 2/3), ≥ 2/3 (entry 3 repeats 2).
BANDS = [[0.1, 0.15, 0.5], [0.9, 0.3, 0.2], [1.0, 0.9, 0.4], [1.0, 0.9, 0.4]]
BANDS_G = [[0.05, 0.3, 0.1], [0.3, 0.8, 0.3], [0.8, 1.0, 0.7], [0.8, 1.0, 0.7]]


def _m(pos):
    m = np.eye(4)
    m[:3, 3] = pos
    return m


def _remap(ramp, lookup="CONSTANT", y_min=0.0, y_max=1.0, w_min=1.0):
    return Remap(enabled=True, ramp=np.asarray(ramp, np.float32), lookup=lookup, y_min=y_min, y_max=y_max,
                 w_min=w_min)


def fig10_scene(res=32, ramp=BANDS, lookup="CONSTANT", y_min=0.0, y_max=0.4, w_min=1.0, grey=False,
                segments=64):
    """Fig. 10: a glass sphere between a sphere light and a diffuse remapping sphere (caustic)."""
    s = Scene(width=res, height=res)
    floor = s.add_object("Floor")
    target = s.add_object("Target", _remap(ramp, lookup, y_min, y_max, w_min))
    glass = s.add_object("Glass")
    m_floor = s.add_material(Material("Floor", diffuse=(0.5, 0.5, 0.5) if grey else (0.6, 0.55, 0.5)))
    m_t = s.add_material(Material("Target", diffuse=(0.7, 0.7, 0.7)))
    m_g = s.add_material(Material("Glass", diffuse=(0, 0, 0), glass=(1, 1, 1), ior=1.5))
    s.add_mesh(*shapes.quad((0, 0, 0), (6, 0, 0), (0, 6, 0)), m_floor, floor)
    s.add_mesh(*shapes.uv_sphere((0, 0, 1), 1.0, segments, segments // 2), m_t, target)
    # The glass sphere sits on the line from the light to a point on the target's upper front.
    s.add_mesh(*shapes.uv_sphere((1.455, -1.4, 3.355), 0.5, segments, segments // 2), m_g, glass)
    s.lights.append(Light(type="POINT", radius=0.25, soft_falloff=False, color=(600.0,) * 3,
                          matrix=_m((2.5, -2.5, 5.5)), name="Sphere light"))
    s.camera = Camera(matrix=shapes.look_at((0, -7, 3.0), (0.2, 0, 1.4)), lens=55.0)
    return s


def fig11_scene(res=32, ramp=BANDS, lookup="CONSTANT", y_min=0.0, y_max=0.6, w_min=1.0):
    """Fig. 11: the camera sees a diffuse remapping sphere through a glass sphere."""
    s = Scene(width=res, height=res)
    floor = s.add_object("Floor")
    target = s.add_object("Target", _remap(ramp, lookup, y_min, y_max, w_min))
    glass = s.add_object("Glass")
    m_floor = s.add_material(Material("Floor", diffuse=(0.6, 0.55, 0.5)))
    m_t = s.add_material(Material("Target", diffuse=(0.7, 0.7, 0.7)))
    m_g = s.add_material(Material("Glass", diffuse=(0, 0, 0), glass=(1, 1, 1), ior=1.45))
    s.add_mesh(*shapes.quad((0, 0, 0), (6, 0, 0), (0, 6, 0)), m_floor, floor)
    s.add_mesh(*shapes.uv_sphere((0, 0.5, 1), 1.0, 64, 32), m_t, target)
    s.add_mesh(*shapes.uv_sphere((-0.6, -1.8, 0.8), 0.8, 64, 32), m_g, glass)
    s.lights.append(Light(type="AREA", shape="SQUARE", size_x=2.0, color=(250.0,) * 3,
                          matrix=_m((1.5, -1.0, 4.5)), name="Area"))
    s.camera = Camera(matrix=shapes.look_at((-1, -7, 1.6), (0, 0, 1)), lens=45.0)
    return s


def fig12_scene(res=32, ramps=(BANDS, BANDS_G), lookup="CONSTANT", y_min=0.0, y_max=0.5, w_min=1.0,
                glossy=0.25, alpha=0.02, grey=False):
    """Fig. 12: two glossy remapping spheres (diffuse + GGX coat) in a box open to the camera."""
    s = Scene(width=res, height=res)
    box = s.add_object("Box")
    left = s.add_object("Left", _remap(ramps[0], lookup, y_min, y_max, w_min))
    right = s.add_object("Right", _remap(ramps[1], lookup, y_min, y_max, w_min))
    if grey:
        walls = s.add_material(Material("Walls", diffuse=(0.5, 0.5, 0.5)))
        m_l = s.add_material(Material("L", diffuse=(0.5,) * 3, glossy=(glossy,) * 3, glossy_alpha=alpha))
        m_r = m_l
    else:
        walls = s.add_material(Material("Walls", diffuse=(0.7, 0.7, 0.65)))
        m_l = s.add_material(Material("L", diffuse=(0.6, 0.25, 0.2), glossy=(glossy,) * 3, glossy_alpha=alpha))
        m_r = s.add_material(Material("R", diffuse=(0.25, 0.6, 0.25), glossy=(glossy,) * 3, glossy_alpha=alpha))
    for c, u, v in (((0, 0, 0), (2.5, 0, 0), (0, 2.5, 0)), ((0, 0, 4), (0, 2.5, 0), (2.5, 0, 0)),
                    ((0, 2.5, 2), (0, 0, 2), (2.5, 0, 0)), ((-2.5, 0, 2), (0, 2.5, 0), (0, 0, 2)),
                    ((2.5, 0, 2), (0, 0, 2), (0, 2.5, 0))):
        s.add_mesh(*shapes.quad(c, u, v), walls, box)
    s.add_mesh(*shapes.uv_sphere((-1.0, 0.3, 0.8), 0.8, 64, 32), m_l, left)
    s.add_mesh(*shapes.uv_sphere((1.0, -0.2, 0.8), 0.8, 64, 32), m_r, right)
    s.lights.append(Light(type="AREA", shape="SQUARE", size_x=1.2, color=(120.0,) * 3, matrix=_m((0, 0, 3.95)),
                          name="Ceiling"))
    s.camera = Camera(matrix=shapes.look_at((0, -6.0, 2.0), (0, 0, 1.2)), lens=32.0)
    return s


def mirror_pair_scene(res=24, ramp_a=WHITE, ramp_b=WHITE, lookup="LINEAR", w_min=0.0, alpha=0.0, pd=0.0):
    """A diffuse remapping sphere A beside a mirror (or glossy) remapping sphere B that reflects
    it: paths that cross both (cases 3a/3b/3c)."""
    s = Scene(width=res, height=res)
    f = s.add_object("Floor")
    a = s.add_object("A", _remap(ramp_a, lookup, 0.0, 1.0, w_min))
    b = s.add_object("B", _remap(ramp_b, lookup, 0.0, 1.0, w_min))
    mf = s.add_material(Material("F", diffuse=(0.5,) * 3))
    ma = s.add_material(Material("A", diffuse=(0.6,) * 3))
    mb = s.add_material(Material("B", diffuse=(pd,) * 3, glossy=(0.8,) * 3, glossy_alpha=alpha))
    s.add_mesh(*shapes.quad((0, 0, 0), (5, 0, 0), (0, 5, 0)), mf, f)
    s.add_mesh(*shapes.uv_sphere((-1.1, 0.3, 1), 1.0, 48, 24), ma, a)
    s.add_mesh(*shapes.uv_sphere((1.1, 0, 1), 1.0, 48, 24), mb, b)
    s.lights.append(Light(type="AREA", color=(300.0,) * 3, matrix=_m((0.5, -1.5, 4)), size_x=1.5))
    s.camera = Camera(matrix=shapes.look_at((0.5, -6, 2.5), (0, 0, 0.9)), lens=35.0)
    return s


def caustic_scene(res=16):
    """Consistency scene (all grey): a glass sphere between an area light and a diffuse
    remapping sphere, compact so that many photons reach the sphere and PT finds the caustic."""
    s = Scene(width=res, height=res)
    floor = s.add_object("Floor")
    target = s.add_object("Target", _remap(WHITE, "LINEAR", 0.0, 1.0, 0.0))
    glass = s.add_object("Glass")
    m_floor = s.add_material(Material("Floor", diffuse=(0.5,) * 3))
    m_t = s.add_material(Material("Target", diffuse=(0.7,) * 3))
    m_g = s.add_material(Material("Glass", diffuse=(0, 0, 0), glass=(1, 1, 1), ior=1.5))
    s.add_mesh(*shapes.quad((0, 0, 0), (3, 0, 0), (0, 3, 0)), m_floor, floor)
    s.add_mesh(*shapes.uv_sphere((0, 0, 1), 1.0, 48, 24), m_t, target)
    s.add_mesh(*shapes.uv_sphere((0.7, -0.7, 2.5), 0.5, 48, 24), m_g, glass)
    s.lights.append(Light(type="AREA", size_x=2.0, color=(150.0,) * 3, matrix=_m((1.0, -1.0, 4.0)), name="Area"))
    s.camera = Camera(matrix=shapes.look_at((0, -5, 2.2), (0, 0, 1.0)), lens=40.0)
    return s


def ftv_settings(**kw):
    base = dict(method="FTV", ftv_rays_per_pixel=4, ftv_photons=5000, ftv_iterations=8, filter_type="BOX", seed=1)
    base.update(kw)
    return Settings(**base)


# -- helpers --------------------------------------------------------------------------------------

T_7_9995 = 5.408          # two-sided 99.9% Student t, 7 dof (8 replicates)


def ramp_analysis(image, ramp_list, mask, rel=1e-5):
    """Per masked pixel: (exact, adjacent) — its colour equals a ramp colour; or it is a
    non-negative mixture a·c_k + b·c_{k+1} of two adjacent colours of one ramp."""
    px = image[..., :3].reshape(-1, 3)[mask.ravel()].astype(np.float64)
    exact = np.zeros(len(px), bool)
    adjacent = np.zeros(len(px), bool)
    for ramp in ramp_list:
        ramp = np.asarray(ramp, np.float64)
        for k in range(len(ramp)):
            exact |= np.abs(px - ramp[k]).max(axis=1) < 1e-5
        for k in range(len(ramp) - 1):
            A = np.stack([ramp[k], ramp[k + 1]], axis=1)            # (3, 2)
            coef, *_ = np.linalg.lstsq(A, px.T, rcond=None)          # (2, P)
            fit = (A @ coef).T
            ok = (coef >= -1e-6).all(axis=0) & (np.abs(fit - px).max(axis=1) <= rel + 1e-4 * np.abs(px).max(axis=1))
            adjacent |= ok
    return exact, adjacent


def first_hits(scene, settings):
    """(H·W, rpp) object id of the first surface each FTV eye ray hits (−1: none)."""
    from native.integrators import path as P
    n = scene.width * scene.height
    rpp = settings.ftv_rays_per_pixel
    ctx = P.Context(scene, settings.validated())
    try:
        pix = np.tile(np.arange(n), rpp)
        idx = np.repeat(np.arange(rpp), n).astype(np.uint32)
        o, d = P.camera_rays(ctx, pix, idx)
        h = ctx.tracer.intersect(o.astype(np.float32), d.astype(np.float32))
        first = np.where(h.hit, ctx.tri_obj[np.maximum(h.prim, 0)], -1)
    finally:
        ctx.close()
    return first.reshape(rpp, n).T


def on_object(scene, settings, objs):
    """(H, W) bool: every eye ray of the pixel first hits one of the objects `objs`."""
    first = first_hits(scene, settings)
    return np.isin(first, objs).all(axis=1).reshape(scene.height, scene.width)


def band_index(y, y_min, y_max, K):
    u = np.clip((y - y_min) / (y_max - y_min), 0, 1)
    return np.minimum(np.floor(u * (K - 1) + 1e-9).astype(int), K - 1)


def region_mean(img, mask):
    return img[..., :3][mask].mean()


# -- fidelity -------------------------------------------------------------------------------------

def test_fidelity_fig10_constant_ramp_gives_exact_ramp_colours():
    """Fig. 10 analogue, CONSTANT 3-band ramp, w_min = 1: every directly visible remapping pixel
    whose vertices are all direct diffuse hits (attenuation 1), with w = 1 (y ≤ 1), in one band,
    shows exactly that band's colour; the others are mixtures of two adjacent bands."""
    s = fig10_scene(40)
    st = ftv_settings(ftv_rays_per_pixel=4, ftv_photons=20000, ftv_iterations=10, ftv_radius_relative=0.05)
    res = render(s, st)
    img = res.image
    assert np.isfinite(img).all()
    S = res.state
    o = 1
    a, b = S.obj_start[o], S.obj_start[o + 1]
    pix, y, at, kind = S.pixel[a:b], S.y[a:b], S.atten[a:b], S.kind[a:b]
    n = s.width * s.height
    rpp = st.ftv_rays_per_pixel
    cnt = np.bincount(pix, minlength=n)
    band = band_index(y, 0.0, 0.4, len(BANDS))
    direct = (kind == ftv.PHOTON_VERTEX) & np.all(at == 1.0, axis=1) & (y <= 1.0)
    all_direct = np.bincount(pix, weights=direct, minlength=n) == rpp
    bmin = np.full(n, 99)
    bmax = np.full(n, -1)
    np.minimum.at(bmin, pix, band)
    np.maximum.at(bmax, pix, band)
    one_side = all_direct & (cnt == rpp) & (bmin == bmax)
    assert one_side.sum() > 80, "the test needs many directly visible single-band pixels"
    flat = img[..., :3].reshape(-1, 3)
    want = np.asarray(BANDS, np.float32)[bmin[one_side]]
    np.testing.assert_allclose(flat[one_side], want, rtol=0, atol=2e-6)
    # Report: fraction of directly visible remapping pixels that are ramp colours or mixtures of
    # two adjacent ones (the band boundaries).
    visible = all_direct & (cnt == rpp)
    exact, adjacent = ramp_analysis(img, [BANDS], visible.reshape(s.height, s.width))
    frac = (exact | adjacent).mean()
    print(f"\nFig. 10 analogue: {visible.sum()} directly visible remapping pixels; exact ramp colour "
          f"{exact.mean():.3f}, ramp colour or two adjacent mixed {frac:.3f}")
    assert frac > 0.97


def test_fidelity_fig12_glossy_spheres_report():
    """Fig. 12 analogue (glossy remapping spheres): the remapping pixels are (multiples of) ramp
    colours, mixtures of two adjacent ones, or, where a sphere reflects the other, mixtures
    across the two ramps. Reports the fractions; asserts that single-ramp colours dominate."""
    s = fig12_scene(32)
    st = ftv_settings(ftv_rays_per_pixel=4, ftv_photons=4000, ftv_iterations=8)
    res = render(s, st)
    img = res.image
    assert np.isfinite(img).all()
    on = on_object(s, st, [1, 2]) & (img[..., :3].max(-1) > 0)
    assert np.all(res.passes["NonTarget"][on] == 0)
    # Scale out w · attenuation: a multiple of a ramp colour counts as that colour.
    px = img[..., :3][on].astype(np.float64)
    scale = px.max(axis=1, keepdims=True)
    exact = np.zeros(len(px), bool)
    adjacent = np.zeros(len(px), bool)
    for ramp in (BANDS, BANDS_G):
        r = np.asarray(ramp, np.float64)
        for k in range(len(r) - 1):
            A = np.stack([r[k], r[k + 1]], axis=1)
            coef, *_ = np.linalg.lstsq(A, px.T, rcond=None)
            ok = (coef >= -1e-6).all(axis=0) & (np.abs((A @ coef).T - px).max(axis=1) <= 1e-4 * scale[:, 0])
            adjacent |= ok
            for kk in (k, k + 1):
                c = r[kk] / r[kk].max()
                exact |= np.abs(px / scale - c).max(axis=1) < 1e-5
    both = np.zeros(len(px), bool)
    allc = np.concatenate([np.asarray(BANDS), np.asarray(BANDS_G)])
    from scipy.optimize import nnls
    for i in np.nonzero(~adjacent)[0]:
        _, rn = nnls(allc.T, px[i])
        both[i] = rn <= 1e-4 * scale[i, 0]
    print(f"\nFig. 12 analogue: {on.sum()} remapping pixels; one ramp colour {exact.mean():.3f}, one ramp "
          f"(two adjacent) {adjacent.mean():.3f}, mixture across both ramps {both.mean():.3f}, "
          f"other {(~adjacent & ~both).mean():.3f}")
    assert adjacent.mean() > 0.5
    assert (adjacent | both).mean() > 0.999


# -- consistency ----------------------------------------------------------------------------------

def _replicates(scene, settings, mask, reps=8, seed0=100):
    vals = []
    for r in range(reps):
        img = render(scene, dataclasses.replace(settings, seed=seed0 + 17 * r)).image
        assert np.isfinite(img).all()
        vals.append(region_mean(img, mask))
    vals = np.array(vals)
    return vals.mean(), vals.std(ddof=1) / np.sqrt(reps)


@pytest.mark.parametrize("case", ["caustic", "mirror_pair", "caustic_nee"])
def test_white_ramp_converges_to_pt(case):
    """Grey scene, white ramp t ≡ 1, w_min = 0: w · t(u) = y = L, so FTV estimates PT's image.

    (A linear black→white ramp would give w · t = y² and is not PT; the white ramp is the
    identity-like map.) Region: pixels whose every eye ray first hits the remapping object,
    neither dark (its terminator, where photon blur adds a bias that shrinks with the radius) nor
    a highlight (reflections of the light, where 16 pixel samples are too few). Its mean from 8
    FTV replicates (seeds 100 + 17 r) matches 8 PT replicates (seeds 500 + 17 r, 128 spp)
    within t·√(SE_FTV² + SE_PT²) (99.9%, 7 dof). caustic_nee: the direct light by next-event
    estimation (ftv_direct_samples), photons for the rest (the caustic through the glass)."""
    if case.startswith("caustic"):
        s = caustic_scene(16)                  # photons through glass (case 1)
        target = "Target"
        st = ftv_settings(ftv_rays_per_pixel=8, ftv_photons=8000, ftv_iterations=8,
                          ftv_direct_samples=8 if case == "caustic_nee" else 0)
    else:
        s = mirror_pair_scene(32)              # a mirror reflecting a remapping sphere and the floor (3a, 3c)
        target = "B"
        st = ftv_settings(ftv_rays_per_pixel=16, ftv_photons=4000, ftv_iterations=4)
    tid = [o.name for o in s.objects].index(target)
    on = on_object(s, st, [tid])
    probe = render(s, Settings(method="PT", samples=64, filter_type="BOX", seed=8)).image[..., :3].mean(-1)
    med = np.median(probe[on & (probe > 0)])
    mask = on & (probe > 0.2 * med) & (probe < 3 * med)
    assert mask.sum() >= 10
    m_f, se_f = _replicates(s, st, mask)
    m_p, se_p = _replicates(s, Settings(method="PT", samples=128, filter_type="BOX"), mask, seed0=500)
    tol = T_7_9995 * np.hypot(se_f, se_p)
    print(f"\n{case}: {mask.sum()} pixels, FTV {m_f:.4f} ± {se_f:.4f}, PT {m_p:.4f} ± {se_p:.4f}, "
          f"tolerance {tol:.4f} ({tol / m_p:.1%})")
    assert abs(m_f - m_p) < tol
    assert tol < 0.2 * m_p                     # the test is sharp enough to mean something


def test_direct_light_by_nee_is_exact_under_a_sun():
    """ftv_direct_samples: a remapping quad alone under a tilted delta sun and a constant world L:
    its radiance is ρ/π · S cos θ + ρ L everywhere and has no indirect part. With next-event
    estimation the photons skip their first hit (none is recorded: there is nothing else to
    bounce off) and one light sample per vertex is exact (the sun; the world, which NEE does not
    pick, by one cosine-weighted direction: L π), so every pixel on the quad equals PT's (also
    exact here: NEE of a delta sun, cosine-sampled BSDF rays escape to the world with MIS weight
    1) to float32 rounding; photons alone only approach it."""
    s = Scene(width=8, height=8, world=(0.5, 0.5, 0.5))
    q = s.add_object("Quad", _remap(WHITE, "LINEAR", 0.0, 1.0, 0.0))
    m = s.add_material(Material("Grey", diffuse=(0.6,) * 3))
    s.add_mesh(*shapes.quad((0, 0, 0), (4, 0, 0), (0, 4, 0)), m, q)
    sun = np.eye(4)
    th = np.radians(30.0)
    sun[:3, :3] = [[1, 0, 0], [0, np.cos(th), -np.sin(th)], [0, np.sin(th), np.cos(th)]]
    s.lights.append(Light(type="SUN", color=(2.0, 2.0, 2.0), matrix=sun, name="Sun"))
    s.camera = Camera(matrix=shapes.look_at((0, 0, 3), (0, 0, 0), up=(0, 1, 0)), lens=50.0)
    pt = render(s, Settings(method="PT", samples=4, filter_type="BOX")).image[..., :3]
    expect = 0.6 / np.pi * 2.0 * np.cos(th) + 0.6 * 0.5
    np.testing.assert_allclose(pt, expect, rtol=1e-5)
    nee = render(s, ftv_settings(ftv_direct_samples=1, ftv_photons=2000, ftv_iterations=2))
    np.testing.assert_allclose(nee.image[..., :3], expect, rtol=1e-5)
    assert nee.state.info["direct_samples_per_vertex"] == 1
    ph = render(s, ftv_settings(ftv_photons=2000, ftv_iterations=2, ftv_direct_samples=0)).image[..., :3]
    assert np.isfinite(ph).all() and np.abs(ph - expect).max() > 1e-3      # photons: noisy / blurred


def test_transparent_tint_in_camera_and_shadow_rays():
    """test_direct_light_by_nee_is_exact_under_a_sun's quad seen and lit through a pure Transparent
    BSDF of colour C (a quad above it, Alpha 0: every ray passes, deterministically): camera and
    shadow rays each take C (Cycles' transparent closure weight), so every pixel is C² ρ/π S cos θ,
    exactly, in PT; in FTV (white ramp: the quad shows the luminance y of its radiance) C y,
    exactly, with next-event estimation: its own shadow rays pass transparent surfaces as PT's
    do, and photons that crossed the veil still carry direct light (not recorded)."""
    C = np.array([0.9, 0.5, 0.2])
    s, expect = veiled_quad(C)
    pt = render(s, Settings(method="PT", samples=4, filter_type="BOX")).image[..., :3]
    np.testing.assert_allclose(pt, expect, rtol=1e-5)
    nee = render(s, ftv_settings(ftv_direct_samples=1, ftv_photons=2000, ftv_iterations=2)).image[..., :3]
    np.testing.assert_allclose(nee, C * luminance(expect / C)[..., None], rtol=1e-5)


def _alpha_diffuse(b, colour, alpha):
    """A Diffuse BSDF of `colour` with a constant Alpha below 1 (it runs per hit)."""
    from gistyle_addon.export.shader_graph import SLOT_DEFAULTS
    from native.shading import program as P
    return b.finish({P.O_BASE: b.const(colour), P.O_ALPHA: b.const(alpha)}, SLOT_DEFAULTS)


def test_semi_transparent_surfaces_are_lit_as_pts():
    """At a surface of Alpha α < 1 PT lights every sample with α × an opaque closure (Cycles
    lights a hit before it picks the transparent closure), and so do FTV's eye paths: a grey
    remapping quad (ρ 0.6, α 0.3, white linear ramp: it shows its radiance) under a sun at 30°,
    its right half seen and lit through a non-remapping veil (ρ 0.5, α 0.6), world black, no
    bounce (max_bounces 0: the photons record nothing, one light sample per vertex is exact).
    The veil is FTV's non-remapping part: α ρ/π S cos θ on every sample, PT's; the quad, whose
    eye vertex is now made on every sample with attenuation α (it was made with probability α,
    the pixel then a multiple of 1/4 of the radiance): α ρ/π S cos θ on the left, every sample,
    and under the veil, whose pass-through the two draw from the same samples, FTV's image is
    PT's to float32 rounding."""
    from native.shading import builder, hit as H
    s = Scene(width=8, height=8)
    q = s.add_object("Quad", _remap(WHITE, "LINEAR", 0.0, 1.0, 0.0))
    mq = s.add_material(Material("Quad", diffuse=(0.6,) * 3))
    s.add_mesh(*shapes.quad((0, 0, 0), (4, 0, 0), (0, 4, 0)), mq, q)
    v = s.add_object("Veil")
    mv = s.add_material(Material("Veil", diffuse=(0.5,) * 3))
    s.add_mesh(*shapes.quad((3, 0, 1), (3, 0, 0), (0, 6, 0)), mv, v)    # x ≥ 0: the right half
    b = builder.Builder()
    s.shading = H.ShadingData([_alpha_diffuse(b, (0.6,) * 3, 0.3), _alpha_diffuse(b, (0.5,) * 3, 0.6)],
                              ["DIFFUSE", "DIFFUSE"])
    sun = np.eye(4)
    th = np.radians(30.0)
    sun[:3, :3] = [[1, 0, 0], [0, np.cos(th), -np.sin(th)], [0, np.sin(th), np.cos(th)]]
    s.lights.append(Light(type="SUN", color=(2.0, 2.0, 2.0), matrix=sun, name="Sun"))
    s.camera = Camera(matrix=shapes.look_at((0, 0, 3), (0, 0, 0), up=(0, 1, 0)), lens=50.0)
    direct = 2.0 * np.cos(th) / np.pi
    pt = render(s, Settings(method="PT", samples=4, seed=1, filter_type="BOX", max_bounces=0)).image[..., :3]
    np.testing.assert_allclose(pt[:, :4], 0.3 * 0.6 * direct, rtol=1e-5)
    res = render(s, ftv_settings(ftv_direct_samples=1, ftv_photons=500, ftv_iterations=1, max_bounces=0))
    assert not res.warnings, res.warnings
    np.testing.assert_allclose(res.passes["NonTarget"][:, :4], 0.0, atol=0)
    np.testing.assert_allclose(res.passes["NonTarget"][:, 4:], 0.6 * 0.5 * direct, rtol=1e-5)
    np.testing.assert_allclose(res.image[..., :3], pt, rtol=1e-5)
    under = pt[:, 4:] - 0.6 * 0.5 * direct                 # the quad through the veil: a pass count
    assert np.ptp(under) > 0.01 * direct, "the veil's pass-through should vary between pixels here"


def test_alpha_is_pts():
    """FTV's eye paths carry the camera paths' transparency (kernels/holdout.py; at remapping
    objects ftv/vertices.holdouts): the furnace sphere (remapping, a Holdout of weight 0.4) and a
    held-out remapping quad in front of its left part, Film > Transparent on. The alpha depends on
    the camera rays' first vertices alone, the same samples in PT at as many samples as FTV's rays
    per pixel: FTV's equals PT's; the sphere's centre 0.6, the quad 0, the world 0."""
    from tests.scenes import furnace_scene
    s = furnace_scene(albedo=0.5, res=12)
    s.film_transparent = True
    s.materials[0] = dataclasses.replace(s.materials[0], diffuse=(0.3, 0.3, 0.3), holdout=0.4)
    s.objects[0] = dataclasses.replace(s.objects[0], remap=_remap(WHITE, "LINEAR", w_min=0.0))
    q = s.add_object("Held", _remap(WHITE, "LINEAR", w_min=0.0))
    s.objects[q] = dataclasses.replace(s.objects[q], holdout=True)
    s.add_mesh(*shapes.quad((-0.65, -1.5, 0.0), (0.35, 0.0, 0.0), (0.0, 0.0, 0.3)), 0, q)
    pt = render(s, Settings(method="PT", samples=4, seed=1, filter_type="BOX")).image
    res = render(s, ftv_settings(ftv_photons=500, ftv_iterations=1))
    assert not res.warnings, res.warnings
    np.testing.assert_allclose(res.image[..., 3], pt[..., 3], rtol=0, atol=1e-6)
    np.testing.assert_allclose(res.image[5:7, 5:7, 3], 0.6, rtol=0, atol=1e-6)
    assert res.image[6, 1, 3] == 0.0 and res.image[0, 0, 3] == 0.0


def test_error_falls_as_photons_grow():
    """RMSE of the remapping sphere's pixels against a 1024-spp PT reference (seed 9) falls as
    the photon budget grows (seed 3; 1, 4, 16 passes of 4000 photons; white ramp)."""
    s = caustic_scene(16)
    ref = render(s, Settings(method="PT", samples=1024, filter_type="BOX", seed=9)).image[..., :3]
    errs = []
    for it in (1, 4, 16):
        r = render(s, ftv_settings(ftv_rays_per_pixel=16, ftv_photons=4000, ftv_iterations=it, seed=3))
        m = (r.passes["Remap Target"].sum(-1) > 0) & (r.passes["NonTarget"].sum(-1) == 0)
        errs.append(float(np.sqrt(np.mean((r.image[..., :3][m] - ref[m]) ** 2))))
    print("\nRMSE by photon passes 1, 4, 16:", errs)
    assert errs[0] > 1.3 * errs[1] > 1.3 * 1.0 * errs[2]


# -- stability (§5.6) -------------------------------------------------------------------------------

def test_inverting_ramp_on_dark_regions_completes():
    """A ramp that inverts (white → black) turns the dark, shadowed part bright: finite image,
    vertices with y = 0 show exactly w_min · t(0)."""
    inv = [[1.0, 1.0, 1.0], [0.0, 0.0, 0.0]]
    s = fig10_scene(24, ramp=inv, lookup="LINEAR", y_min=0.0, y_max=0.3, w_min=0.4)
    res = render(s, ftv_settings(ftv_photons=2000, ftv_iterations=3))
    assert np.isfinite(res.image).all()
    S = res.state
    a, b = S.obj_start[1], S.obj_start[2]
    dark = S.y[a:b] == 0
    assert dark.any() and (~dark).any()
    n = s.width * s.height
    rpp = 4
    dark_px = np.bincount(S.pixel[a:b], weights=dark & np.all(S.atten[a:b] == 1, axis=1), minlength=n) == rpp
    dark_px &= res.passes["NonTarget"].reshape(-1, 3).sum(-1) == 0
    if dark_px.any():
        np.testing.assert_allclose(res.image[..., :3].reshape(-1, 3)[dark_px], 0.4, atol=1e-6)


@pytest.mark.parametrize("alpha, pd", [(0.0, 0.0), (0.1, 0.0), (0.05, 0.4)])
def test_glossy_and_mirror_remapping_objects(alpha, pd):
    """Mirror, rough glossy and glossy-over-diffuse remapping objects: the render completes,
    finite, with path-tracing vertices (3c) for the specular part."""
    s = mirror_pair_scene(16, ramp_a=BANDS, ramp_b=BANDS_G, lookup="CONSTANT", w_min=1.0, alpha=alpha, pd=pd)
    res = render(s, ftv_settings(ftv_photons=2000, ftv_iterations=3))
    assert np.isfinite(res.image).all()
    assert res.state.info["pt_vertices"] > 0
    assert res.state.info["pt_samples_per_vertex"] == 8            # ftv_glossy_samples
    if pd > 0:
        assert res.state.info["ppm_vertices"] > 0


def test_path_crossing_two_remapping_objects():
    """A mirror remapping sphere B reflects the diffuse remapping sphere A: B's pixels show A's
    ramp colours (case 3a) and B's own ramp where it reflects the floor (3c), each path
    classified to exactly one of them."""
    s = mirror_pair_scene(32, ramp_a=BANDS, ramp_b=BANDS_G, lookup="CONSTANT", w_min=1.0)
    st = ftv_settings(ftv_photons=2000, ftv_iterations=3)
    res = render(s, st)
    assert np.isfinite(res.image).all()
    S = res.state
    n = s.width * s.height
    on_b = on_object(s, st, [2]).ravel()
    a_in_b = res.passes["Remap A"].reshape(-1, 3)[on_b].sum(-1) > 0
    b_in_b = res.passes["Remap B"].reshape(-1, 3)[on_b].sum(-1) > 0
    assert a_in_b.sum() >= 3 and b_in_b.sum() >= 20
    # Every eye path contributes to at most one remapping vertex.
    per_path = np.bincount(S.pixel, minlength=n)
    assert per_path.max() <= 4
    # Vertices found through B's pixels: on A they are photon-mapping vertices reached through
    # the mirror (3a, attenuation = the mirror's weight 0.8); on B path-tracing vertices (3c,
    # attenuation 1). Nothing else.
    in_b = on_b[S.pixel]
    rows_a = in_b & (S.obj == 1)
    rows_b = in_b & (S.obj == 2)
    assert rows_a.sum() + rows_b.sum() == in_b.sum()
    assert np.all(S.kind[rows_a] == ftv.PHOTON_VERTEX) and np.all(S.kind[rows_b] == ftv.GLOSSY_VERTEX)
    np.testing.assert_allclose(S.atten[rows_a], 0.8, rtol=1e-6)
    np.testing.assert_allclose(S.atten[rows_b], 1.0, rtol=1e-6)


def test_remapping_object_no_photon_reaches():
    """Lights that cannot reach the remapping object (an area light facing away): its vertices
    keep radiance 0 and show exactly w_min · t(0); no lights at all: a warning, same image."""
    for lights in ("away", "none"):
        s = fig10_scene(16, ramp=BANDS, lookup="CONSTANT", w_min=0.5)
        if lights == "away":
            m = _m((0, 0, 5))
            m[:3, :3] = np.diag([1.0, -1.0, -1.0])                 # local −Z points up: away
            s.lights = [Light(type="AREA", size_x=1.0, color=(100.0,) * 3, matrix=m)]
        else:
            s.lights = []
        st = ftv_settings(ftv_photons=2000, ftv_iterations=2)
        res = render(s, st)
        assert np.isfinite(res.image).all()
        S = res.state
        a, b = S.obj_start[1], S.obj_start[2]
        assert b > a and np.all(S.radiance[a:b] == 0)
        on = on_object(s, st, [1])
        assert on.sum() > 10
        err = np.abs(res.image[..., :3][on] - 0.5 * np.asarray(BANDS[0], np.float32)).max()
        assert err < 1e-6, err
        if lights == "none":
            assert any("no lights" in w for w in res.warnings)


# -- re-texturing, progress, stop, determinism ---------------------------------------------------------

def test_reapply_equals_a_render_with_the_new_ramp():
    s = fig10_scene(16)
    st = ftv_settings(ftv_photons=2000, ftv_iterations=3)
    res = render(s, st)
    objs = [dataclasses.replace(o, remap=dataclasses.replace(o.remap)) for o in s.objects]
    objs[1].remap.ramp = np.asarray(BANDS_G, np.float32)
    objs[1].remap.y_max = 0.3
    objs[1].remap.w_min = 0.7
    again = ftv.reapply(res.state, objs)
    s2 = dataclasses.replace(s, objects=objs)
    ref = render(s2, st)
    np.testing.assert_array_equal(again.image, ref.image)
    assert set(again.passes) == {"NonTarget", "Remap Target"}
    assert "Re-texturing" in again.timings
    # The same objects give the same image back.
    np.testing.assert_array_equal(ftv.reapply(res.state, s.objects).image, res.image)


def test_progress_phases_stop_and_determinism():
    s = fig10_scene(16)
    st = ftv_settings(ftv_photons=2000, ftv_iterations=6)
    phases = []

    def cb(p):
        phases.append((p.phase, p.step, p.steps))
        return p.phase == "Photon pass" and p.step == 2
    res = render(s, st, progress=cb)
    names = [ph for ph, _, _ in phases]
    # "Compiling" (the PPM kernels; the path kernels too on a process's first render) comes
    # before the first photon pass, after the eye paths.
    assert "FTV ray tracing" in names
    assert names.index("FTV ray tracing") < len(names) - 1 - names[::-1].index("Compiling") < names.index("Photon pass")
    assert res.stopped and res.state.info["photon_passes"] == 2
    assert np.isfinite(res.image).all()
    full = render(s, st)
    again = render(s, st)
    np.testing.assert_array_equal(full.image, again.image)
    assert not np.array_equal(full.image, render(s, dataclasses.replace(st, seed=2)).image)
    assert full.state.info["photon_passes"] == 6 and "Accumulation" in full.timings
    # Passes add up to the image.
    tot = sum(v for v in full.passes.values())
    np.testing.assert_allclose(tot, full.image[..., :3], rtol=1e-5, atol=1e-6)


def _reference_scene(emitting=False):
    """A glossy-over-diffuse remapping object, a mirror-like chain and glass; emitting: the
    mirror-like remapping sphere also emits (NEE then skips its triangles)."""
    s = mirror_pair_scene(16, ramp_a=BANDS, ramp_b=BANDS_G, lookup="CONSTANT", w_min=1.0, alpha=0.05, pd=0.3)
    g = s.add_object("Glass")
    mg = s.add_material(Material("Glass", diffuse=(0, 0, 0), glass=(1, 1, 1), ior=1.5))
    s.add_mesh(*shapes.uv_sphere((0.0, -1.5, 0.6), 0.5, 24, 12), mg, g)
    if emitting:
        s.materials = [dataclasses.replace(m, emission=(0.5, 0.5, 0.5)) if m.name == "B" else m for m in s.materials]
    return s


@pytest.mark.parametrize("emitting", [False, True])
def test_kernel_drivers_equal_the_reference_loops(monkeypatch, emitting):
    """The eye phase, the 3c sub-paths and CEL on path.drive and the FTV kernels give the same
    images as the numpy reference loops of tests/ftv_reference.py (same estimator, same sampler
    dimensions), with and without an emissive remapping object."""
    from native.integrators import comparisons_ftv, path
    from native.integrators.ftv import glossy, vertices
    from tests import ftv_reference as ref
    s = _reference_scene(emitting)
    assert emitting == vertices.remap_emitters(path.Context(s, Settings()))
    st = ftv_settings(ftv_photons=1000, ftv_iterations=1)
    a = render(s, st)
    with monkeypatch.context() as mp:
        mp.setattr(vertices, "eye_paths", ref.eye_paths)
        mp.setattr(glossy, "subpath_round", ref.glossy_round)
        b = render(s, st)
    assert a.state.info["pt_vertices"] > 0 and a.state.info["ppm_vertices"] > 0
    assert a.state.info == b.state.info
    np.testing.assert_allclose(a.image, b.image, rtol=1e-9, atol=1e-9)
    ctx = path.Context(s, Settings(samples=2, seed=3))
    pixel = np.repeat(np.arange(16 * 16), 2)
    index = np.tile(np.arange(2), 16 * 16).astype(np.uint32)
    ca = comparisons_ftv.estimate_cel(ctx, pixel, index)[0]
    cb, _ = ref.estimate_cel(ctx, pixel, index)
    np.testing.assert_allclose(ca, cb, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("lookup", ["LINEAR", "CONSTANT"])
def test_accumulation_equals_the_plain_python_conversion(lookup):
    """FTV's per-pixel sum Σ atten · w · t(u(y)) (ftv.state.retexture on kernels/remap.py) equals
    the plain-Python oracle tests/remap_reference.py, in one block and in several."""
    from native.integrators.ftv import state as ftv_state
    from native.remap import RemapTable
    from tests import remap_reference as ref
    rng = np.random.default_rng(4)
    ramp = rng.random((5, 3)).astype(np.float32)
    for V, (y_min, y_max, w_min) in ((5000, (0.1, 0.9, 0.0)), (5000, (0.4, 0.4, 0.1)),
                                     (3 * ftv_state.RETEXTURE_BLOCK + 7, (0.2, 0.6, 0.5))):
        r = Remap(enabled=True, ramp=ramp, lookup=lookup, y_min=y_min, y_max=y_max, w_min=w_min)
        n = 97
        y = rng.random(V) * 1.2
        y[:50] = y_min + (y_max - y_min) * np.arange(50) / 49.0                            # on/near steps
        pix = rng.integers(0, n, V).astype(np.int32)
        atten = rng.random((V, 3)).astype(np.float32)
        got = ftv_state.retexture(pix, y, atten, 0, RemapTable([Object("A", r)]), n)
        conv = np.array([ref.convert_y(v, r) for v in y[:2000]])
        part = atten[:2000].astype(np.float64) * conv
        want = np.stack([np.bincount(pix[:2000], weights=part[:, c], minlength=n) for c in range(3)], 1)
        sub = ftv_state.retexture(pix[:2000], y[:2000], atten[:2000], 0, RemapTable([Object("A", r)]), n)
        np.testing.assert_allclose(sub, want, rtol=1e-10, atol=1e-12)
        full = atten.astype(np.float64) * np.array([ref.convert_y(v, r) for v in y])
        np.testing.assert_allclose(got, np.stack([np.bincount(pix, weights=full[:, c], minlength=n)
                                                  for c in range(3)], 1), rtol=1e-10, atol=1e-12)


# -- comparison methods ---------------------------------------------------------------------------

def test_cel_is_pt_without_remapping_objects_and_t_of_n_dot_l_on_them():
    s = fig10_scene(12, ramp=[[0, 0, 0], [1, 1, 1]], lookup="LINEAR")
    st = Settings(method="CEL", samples=4, filter_type="BOX", seed=4)
    pixels = np.arange(12 * 12)
    from native.integrators import comparisons_ftv as cf
    plain = dataclasses.replace(s, objects=[Object(o.name) for o in s.objects])
    a = per_sample(plain, st, pixels, 4, estimate=cf.estimate_cel)
    b = per_sample(plain, st, pixels, 4)
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)        # the rest of the scene: PT
    # An orthographic camera straight above the remapping sphere's top: n = +z, u = n · l with l
    # toward the sphere light's centre.
    top = dataclasses.replace(s, camera=Camera(matrix=_m((0, 0, 2.5)), type="ORTHO", ortho_scale=1e-3))
    top.width = top.height = 1
    L = per_sample(top, st, [0], 4, estimate=cf.estimate_cel)
    v = s.lights[0].matrix[:3, 3] - np.array([0.0, 0.0, 2.0])
    np.testing.assert_allclose(L, v[2] / np.linalg.norm(v), rtol=2e-3)


def test_image_method_weights_and_selection():
    from tests import remap_reference
    s = fig12_scene(16, lookup="LINEAR")
    res = render(s, Settings(method="IMAGE", samples=8, filter_type="BOX", seed=2))
    assert np.isfinite(res.image).all()
    C = res.passes["PT"].reshape(-1, 3).astype(np.float64)
    sel = res.passes["Select"][..., 0].ravel()
    out = res.image[..., :3].reshape(-1, 3)
    # No remapping contribution: the PT pixel.
    none = sel == 0
    assert none.any()
    np.testing.assert_allclose(out[none], C[none], atol=1e-6)
    # A pixel showing object o with weight 1 is its converted PT value w · t_o(u(y(C))).
    for o, name in ((1, "Left"), (2, "Right")):
        f = res.passes[f"Weight {name}"][..., 0].ravel().astype(np.float64)
        m = sel == o
        assert m.sum() > 5 and (f[m] > 0.9).sum() > 3
        want = f[m, None] * remap_reference.convert_rows(C[m], np.full(m.sum(), o), s.objects) \
            + (1 - f[m, None]) * C[m]                                                                   # Fig. 9
        np.testing.assert_allclose(out[m], want, rtol=1e-4, atol=1e-5)
