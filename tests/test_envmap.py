"""The world as an importance-sampled equirectangular map (native/envmap.py, native/kernels/envmap.py,
the world entry of native/kernels/light_types.py) and its export (gistyle_addon/export/world.py).

- PT against Cycles on a scene lit only by a synthetic HDR sky with a small sun
  (tests/bpy_scripts/env_world.py: Texture Coordinate → Mapping → Environment Texture → Mix →
  Background), REPS replicates (seeds 0..REPS−1) each renderer: image means within 1 % per
  channel (the standard error of the difference, from the replicates, below 0.3 %), and per pixel
  Welch's t below T_CRIT (two-sided p = 0.001 at REPS − 1 = 5 df) at ≥ 99 % of the pixels, as
  tests/test_shader_nodes.py.
- χ² (tests/chi2.py, α = 0.01) of next-event directions against the pdf MIS gives the same
  direction (LightSet.escape), binned on the map's own pixels (the pdf's
  edges are the bins' edges); pointwise, sample's pdf and radiance equal escape's.
- Photon emission (sample_le): the mean power equals π R² ∫ L dω, within 5 standard errors; the
  photons traced onto a plane (photons.trace) give the irradiance of the map.
- Baking: a program reading an image at its own resolution bakes to the image itself; through a
  Mapping that turns it off the pixel grid, the map reads as the node tree does.
- A world reading Is Camera Ray: camera rays see its camera map, other rays the lighting map.
- Bad input: non-finite map values, a zero-size or black map, a missing image (magenta, named).
Seeds are fixed (numpy default_rng); every test is deterministic.
"""
from __future__ import annotations

import hashlib
import os
import subprocess
import sys

import numpy as np
import pytest

from native import Scene, Settings, envmap, render
from native.lights import LightSet
from native.records import SceneError
from native.shading import program as P
from native.shading.builder import Builder
from native.shading.textures import INTERP_CLOSEST, ImageStore
from tests.chi2 import chi2_directions, make_frame, sidak
from tests.cycles_ref import render_cycles_seeds

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
REPS, SPP, W, H = 6, 48, 40, 30
T_CRIT = 6.869
BOUNCES = dict(max_bounces=8, diffuse=4, glossy=4, transmission=8)


def sky(Hm=16, Wm=32):
    """(Hm, Wm, 3) float32: a gradient and a one-pixel sun (the hardest case for bilinear lookup)."""
    v = (np.arange(Hm) + 0.5) / Hm
    L = np.zeros((Hm, Wm, 3), np.float32)
    L[:] = (0.2 + 0.5 * v)[:, None, None] * np.array([0.5, 0.7, 1.0])
    L[Hm * 3 // 4, Wm // 6] = (200.0, 180.0, 150.0)
    return L


def map_lights(L):
    s = Scene(world=envmap.mean_radiance(L), world_map=L)
    s.validate()
    return LightSet(s, np.zeros((0, 3)))


def env_blend() -> str:
    """env_world.py's .blend, made once per version of the script (a .blend's bytes differ between
    two saves, and Cycles' renders are cached by them: tests/cycles_ref.py)."""
    script = os.path.join(HERE, "bpy_scripts", "env_world.py")
    with open(script, "rb") as f:
        key = hashlib.sha256(f.read() + f"{W}x{H}".encode()).hexdigest()[:16]
    folder = os.path.join(REPO, ".cache", "test_scenes")
    blend = os.path.join(folder, f"env_world_{key}.blend")
    if not os.path.exists(blend):
        os.makedirs(folder, exist_ok=True)
        tmp = blend + f".{os.getpid()}.blend"
        subprocess.run([sys.executable, script, tmp, str(W), str(H)], check=True, capture_output=True, timeout=600)
        os.replace(tmp, blend)
    return blend


def quadrature(ls, L, K):
    """A midpoint rule on K × K points per pixel of map L (H, W, 3): directions (N, 3), the
    LightSet's world radiance there (N, 3) and each point's solid angle (N,)."""
    Hm, Wm = L.shape[:2]
    v = (np.arange(Hm * K) + 0.5) / (Hm * K)
    u = (np.arange(Wm * K) + 0.5) / (Wm * K)
    uu, vv = np.meshgrid(u, v)
    phi, z = np.pi - 2 * np.pi * uu, -np.cos(np.pi * vv)
    r = np.sqrt(1 - z * z)
    dirs = np.stack([r * np.cos(phi), r * np.sin(phi), z], -1).reshape(-1, 3)
    (Lq, _), = ls.escape(dirs)
    return dirs, Lq, (2 * np.pi / (Wm * K)) * (np.pi / (Hm * K)) * np.sin(np.pi * vv).reshape(-1)


def test_world_map_matches_cycles(tmp_path):
    blend = env_blend()
    out = str(tmp_path / "env.npz")
    proc = subprocess.run([sys.executable, "-m", "gistyle_addon.export.to_file", blend, out], cwd=REPO,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "warning" not in proc.stderr, proc.stderr
    scene = Scene.load(out)
    assert scene.world_map is not None and scene.world_map.shape == (32, 64, 3)
    settings = lambda r: Settings(method="PT", samples=SPP, seed=r, filter_type="BOX",  # noqa: E731
                                  max_bounces=8, diffuse_bounces=4, glossy_bounces=4, transmission_bounces=8)
    ours = np.stack([render(scene, settings(r)).rgb.astype(np.float64) for r in range(REPS)])
    cyc = np.stack([img.astype(np.float64) for img, _ in render_cycles_seeds(blend, W, H, SPP, range(REPS), **BOUNCES)])
    mo, mc = ours.mean(axis=(0, 1, 2)), cyc.mean(axis=(0, 1, 2))
    se = np.sqrt(ours.mean(axis=(1, 2)).var(axis=0, ddof=1) / REPS + cyc.mean(axis=(1, 2)).var(axis=0, ddof=1) / REPS)
    var = ours.var(axis=0, ddof=1) / REPS + cyc.var(axis=0, ddof=1) / REPS + (1e-4 * cyc.mean(axis=0)) ** 2
    ok_px = float((np.abs(ours.mean(axis=0) - cyc.mean(axis=0)) / np.sqrt(var) < T_CRIT).all(axis=2).mean())
    report = f"ours {mo.round(4).tolist()} Cycles {mc.round(4).tolist()} se {(se / mc).round(4).tolist()} " \
             f"pixels within t: {ok_px:.3f}"
    assert np.all(se < 0.003 * mc), "too noisy to decide: " + report
    assert np.all(np.abs(mo - mc) < 0.01 * mc), report
    assert ok_px >= 0.99, report


def test_map_sampling_matches_its_pdf():
    L = sky()
    Hm, Wm = L.shape[:2]
    ls = map_lights(L)
    N = 1 << 18
    rng = np.random.default_rng(71)
    s = ls.sample(np.zeros((N, 3)), rng.random(N), rng.random((N, 2)))
    (Le, pe), = ls.escape(s.wi)
    ok = s.pdf > 0
    assert ok.all() and np.isfinite(s.Li).all() and not s.delta.any()
    np.testing.assert_allclose(s.pdf, pe, rtol=1e-9)
    np.testing.assert_allclose(s.Li, Le, rtol=1e-12)
    edges = -np.cos(np.pi * np.arange(Hm + 1) / Hm)          # the map's rows in cos θ about +Z
    edges[0], edges[-1] = -1.0, 1.0
    res = chi2_directions(s.wi, N, lambda d: ls.escape(d)[0][1], make_frame([0.0, 0.0, 1.0]), edges, Wm)
    assert res.quadrature_ok(), res.describe()
    assert res.pvalue >= sidak(1), res.describe()
    # ∫ pdf dω = 1 (the midpoint rule in cos θ of the pdf's 1 / sin θ leaves ~1e-4 at the poles).
    assert abs(res.integral - 1.0) < 1e-3, res.describe()


def test_photons_carry_the_map_power():
    L = sky()
    ls = map_lights(L)
    N = 1 << 18
    rng = np.random.default_rng(72)
    o, d, power, spot = ls.sample_le(rng.random(N), rng.random((N, 2)), rng.random((N, 2)), rng.random(N),
                                     rng.random(N))
    R = ls.bounds_radius
    assert (spot == -1).all() and np.isfinite(power).all() and (power >= 0).all()
    assert (np.linalg.norm(o - ls.bounds_centre, axis=1) > R).all()
    # Photons travel inward: the world radiance they carry arrives from −d.
    (Le, _), = ls.escape(-d)
    assert (Le.sum(axis=1) > 0).all()
    # ∫ L dω of the map's own (bilinear) radiance.
    dirs, Lq, dw = quadrature(ls, L, 16)
    expect = np.pi * R * R * (Lq * dw[:, None]).sum(axis=0)
    se = power.std(axis=0, ddof=1) / np.sqrt(N)
    assert np.all(np.abs(power.mean(axis=0) - expect) < 5 * se), (power.mean(axis=0), expect, se)


def test_photons_light_a_plane_as_the_map_does():
    """Photons of the map (photons.trace, as FTV's photon passes) on the large plane of
    tests/test_photons.py: the disk-average irradiance against E = ∫ L(ω) max(cos θ, 0) dω of
    the map's own radiance (the same check and tolerance as test_photons)."""
    from tests.test_photons import check, disk_irradiance, plane
    L = sky()
    s = plane(lambda sc: setattr(sc, "world_map", L))
    ls = LightSet(s, np.zeros((len(s.materials), 3)))
    dirs, Lq, dw = quadrature(ls, L, 8)
    E = (Lq * (dw * np.maximum(dirs[:, 2], 0.0))[:, None]).sum(axis=0)
    check(disk_irradiance(s, (0, 0), 6.0, per_pass=1 << 14), E)


def _env_program(store, k, interp=0, strength=2.0):
    b = Builder()
    rgba = b.op(P.OP_ENV, 4, a=b.attr(P.A_GEN, 3), b=interp, c=0, p=k, ints=("b", "c"))
    return b.finish({P.O_EMISSION: b.part(rgba, 0, 3), P.O_EMISSION_STRENGTH: b.const(strength)}, np.ones(P.O_N))


def test_bake_reads_the_image_at_its_own_resolution():
    rng = np.random.default_rng(73)
    img = rng.random((8, 16, 3)).astype(np.float16).astype(np.float32)       # half-exact: stored as is
    store = ImageStore()
    k = store.add(np.concatenate([img, np.ones((8, 16, 1), np.float32)], axis=2), "sky")
    prog = _env_program(store, k)
    assert prog.varying and envmap.resolution(prog, store) == (16, 8, 1)
    baked, bad = envmap.bake(prog, store)
    np.testing.assert_allclose(baked, 2.0 * img, rtol=1e-6)
    assert bad == 0
    negative, bad = envmap.bake(_env_program(store, k, strength=-1.0), store)     # counted, and black
    assert bad == 16 * 8 and not negative.any()
    assert not envmap.closest(prog) and envmap.closest(_env_program(store, k, INTERP_CLOSEST))


def test_camera_rays_see_the_camera_map():
    """A world that reads Light Path's Is Camera Ray has two maps: camera rays see
    world_map_camera, every other ray (and next-event estimation) world_map."""
    L = sky(4, 8)
    cam = np.zeros_like(L)
    cam[..., 1] = 0.25                                        # the camera sees plain green
    s = Scene(world_map=L, world_map_camera=cam, width=6, height=4)
    s.validate()
    img = render(s, Settings(method="PT", samples=2)).rgb
    np.testing.assert_allclose(img, np.broadcast_to([0.0, 0.25, 0.0], img.shape), atol=1e-6)
    ls = LightSet(s, np.zeros((0, 3)))
    d = np.array([[0.0, 0.6, 0.8]])
    (Le, _), = ls.escape(d)
    (Lc, _), = ls.escape(d, camera=True)
    assert Le[0, 2] > 0 and Lc[0].tolist() == [0.0, 0.25, 0.0]
    with pytest.raises(SceneError, match="camera map must have the world map's shape"):
        Scene(world_map=L, world_map_camera=cam[:2]).validate()


def test_a_turned_map_reads_as_the_node_tree():
    """Mapping (a rotation off the pixel grid) → Environment Texture: the map stays on the
    image's grid (envmap.frame_of), so its radiance along any direction is the program's own
    (eval.run, what Cycles evaluates per ray), to float precision."""
    from native.shading.eval import run
    rng = np.random.default_rng(74)
    img = rng.random((8, 16, 3)).astype(np.float16).astype(np.float32)
    store = ImageStore()
    k = store.add(np.concatenate([img, np.ones((8, 16, 1), np.float32)], axis=2), "sky")
    b = Builder()
    lrs = b.const((0.0, 0.0, 0.0, 0.3, -0.2, 0.645, 1.0, 1.0, 1.0))     # Location, Rotation, Scale
    vec = b.op(P.OP_MAPPING, 3, a=b.attr(P.A_GEN, 3), b=lrs, p=P.MAPPING_TYPES["POINT"])
    rgba = b.op(P.OP_ENV, 4, a=vec, b=0, c=0, p=k, ints=("b", "c"))
    prog = b.finish({P.O_EMISSION: b.part(rgba, 0, 3), P.O_EMISSION_STRENGTH: b.const(2.0)}, np.ones(P.O_N))
    R = envmap.frame_of(prog)
    assert not np.allclose(R, np.eye(3)) and np.allclose(R @ R.T, np.eye(3))
    L, bad = envmap.bake(prog, store, frame=R)
    np.testing.assert_allclose(L, 2.0 * img, rtol=1e-6)
    s = Scene(world_map=L, world_map_frame=R)
    s.validate()
    ls = LightSet(s, np.zeros((0, 3)))
    d = rng.normal(size=(500, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    (Le, pdf), = ls.escape(d)
    pk = P.pack([prog])
    meta, u8, f16, f32 = store.arrays()
    want = np.empty((len(d), 3))
    out = np.empty(P.O_N)
    for i, di in enumerate(d):
        attrs = np.zeros(P.ATTR_N)
        attrs[P.A_GEN:P.A_GEN + 3] = di
        run(pk.code, pk.init, pk.table, pk.outs, pk.curves, 0, attrs, meta, u8, f16, f32, out)
        want[i] = out[P.O_EMISSION:P.O_EMISSION + 3] * out[P.O_EMISSION_STRENGTH]
    np.testing.assert_allclose(Le, want, rtol=1e-5, atol=1e-6)
    smp = ls.sample(np.zeros((4000, 3)), rng.random(4000), rng.random((4000, 2)))
    (Ls, ps), = ls.escape(smp.wi)
    np.testing.assert_allclose(smp.pdf, ps, rtol=1e-9)
    np.testing.assert_allclose(smp.Li, Ls, rtol=1e-12)


def test_bad_world_maps(tmp_path):
    L = sky(4, 8)
    L[0, 0, 1] = np.nan
    L[1, 1, 0] = -3.0
    s = Scene(world_map=L)
    warnings = s.validate()
    assert any("world map has 2 non-finite or negative values" in w for w in warnings), warnings
    assert np.isfinite(s.world_map).all() and (s.world_map >= 0).all()
    assert np.isnan(L[0, 0, 1])                                  # the caller's array is not changed
    path = str(tmp_path / "s.npz")
    s.world_filter = "CLOSEST"
    s.save(path)
    back = Scene.load(path)
    np.testing.assert_array_equal(back.world_map, s.world_map)
    assert back.world_filter == "CLOSEST"
    with pytest.raises(SceneError, match="world map must have shape"):
        Scene(world_map=np.zeros((0, 8, 3), np.float32)).validate()
    black = Scene(world_map=np.zeros((4, 8, 3), np.float32), width=4, height=4)
    black.validate()
    ls = LightSet(black, np.zeros((0, 3)))
    assert not ls.has_lights and len(ls.escape_lights) == 0
    img = render(black, Settings(method="PT", samples=2)).rgb
    assert np.isfinite(img).all() and img.max() == 0.0


def test_missing_environment_image_renders_magenta(bpy_factory):
    bpy = bpy_factory
    from gistyle_addon.export.world import convert_world
    w = bpy.data.worlds.new("World")
    w.use_nodes = True
    env = w.node_tree.nodes.new("ShaderNodeTexEnvironment")
    img = bpy.data.images.new("sky.hdr", 4, 2, float_buffer=True)
    img.source, img.filepath = "FILE", "/nonexistent/sky.hdr"           # the file is gone
    env.image = img
    bg = w.node_tree.nodes["Background"]
    w.node_tree.links.new(env.outputs["Color"], bg.inputs["Color"])
    bg.inputs["Strength"].default_value = 0.5
    warnings = []
    rgb, wmap, _, _, _ = convert_world(w, warnings)
    assert wmap is None and rgb == pytest.approx((0.5, 0.0, 0.5))
    assert any("sky.hdr" in m and "/nonexistent/sky.hdr" in m and "renders magenta" in m for m in warnings), warnings


def test_light_path_in_the_world_bakes_a_camera_map(bpy_factory):
    bpy = bpy_factory
    from gistyle_addon.export.world import convert_world
    w = bpy.data.worlds.new("World")
    w.use_nodes = True
    nt = w.node_tree
    img = bpy.data.images.new("sky", 8, 4, float_buffer=True)
    img.pixels = [0.5, 0.5, 1.0, 1.0] * 32
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image = img
    lp = nt.nodes.new("ShaderNodeLightPath")
    mix = nt.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.inputs["B"].default_value = (0.0, 0.25, 0.0, 1.0)
    nt.links.new(lp.outputs["Is Camera Ray"], mix.inputs["Factor"])
    nt.links.new(env.outputs["Color"], mix.inputs["A"])
    nt.links.new(mix.outputs["Result"], nt.nodes["Background"].inputs["Color"])
    warnings = []
    rgb, wmap, filt, wcam, frame = convert_world(w, warnings)
    assert warnings == [] and filt == "LINEAR" and wmap.shape == wcam.shape == (4, 8, 3)
    np.testing.assert_array_equal(frame, np.eye(3))
    np.testing.assert_allclose(wmap, np.broadcast_to([0.5, 0.5, 1.0], wmap.shape), rtol=1e-3)
    np.testing.assert_allclose(wcam, np.broadcast_to([0.0, 0.25, 0.0], wcam.shape), atol=1e-7)
