"""Shader nodes evaluated per hit (gistyle_addon/export/shader_graph.py -> native/shading) against
Cycles, and bad input (the real files of ../shared/realworld: tests/test_realworld.py).

Rows of textured planes (tests/bpy_scripts/node_row.py: one node setup per plane, its docstring
names the nodes) are rendered by Cycles (tests/cycles_ref.py) and by PT after
gistyle_addon.export.to_file, REPS replicates each (seeds 0..REPS−1), box filter. Per plane the
mean over its inner 24 × 24 pixels must agree within 1 % per channel (the standard error of the
difference, from the replicates, below 0.3 % so the noise cannot decide); per pixel, Welch's t of
the two replicate sets must stay below T_CRIT at ≥ 99 % of the inner pixels (T_CRIT: two-sided
p = 0.001 at the smallest Welch df, REPS − 1 = 5; under equal means about 0.6 % of the pixels
exceed it). The alpha (a Holdout, Film > Transparent) is held to the same per-pixel test over the
whole square of each plane and its mean within 0.01 (absolute; standard error below 0.003). Both
renderers' samples are stratified, so a pixel's alpha (a count of per-sample decisions: the
Holdout side of a Mix, an edge covered) barely varies between seeds while it is off by up to about
one sample (1 / spp; ours 62/96 where Cycles' is 0.6484): the per-pixel variance has a floor of
(0.5 / spp)² for that.
"""
import concurrent.futures
import dataclasses
import hashlib
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from native import Scene, Settings, render
from tests.cycles_ref import render_cycles_batch
from tests.export_batch import export_files

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
REPS, SPP, PX = 6, 32, 32
T_CRIT = 6.869            # Student t, 5 df, two-sided p = 0.001
# The transparency row's planes are darker, half in shadow or half held out (a larger relative
# noise per sample): 3 × the samples keep the standard error of the difference below the 0.3 %
# the check needs (at 64 spp holdout_mix's was 0.32–0.34 %).
ROW_SPP = {"transparency": 96}
# Cycles renders with the Tabulated Sobol pattern, whose seeds are independent: its default blue
# noise offsets one sequence per pixel, so its replicates' spread understated its per-pixel error
# (emission_transparent at 32 spp: 96.9 % of pixels within t of its own 1024-spp image;
# docs/benchmarks.md).
PATTERN = "TABULATED_SOBOL"
# Rows rendered with Film > Transparent on (the world seen by the camera: alpha 0, no colour), and
# those with its Transparent Glass (the roughness threshold).
FILM_TRANSPARENT = {"film_transparent", "transparent_glass"}
TRANSPARENT_GLASS = {"transparent_glass": 0.2}
BOUNCES = dict(max_bounces=8, diffuse=4, glossy=4, transmission=8)
ROWS = {
    # a furnace-like row: uniform grey world and a sun; every plane a diffuse-over-specular Principled;
    # then shading normals: an Object-space Normal Map, a normal pointing into the surface (black in
    # Cycles), a Bump (its diffuse lobe × Cycles' bump shadowing term)
    "textures": ["image_linear_repeat", "image_closest_extend", "image_cubic_mirror", "checker_mix_math",
                 "colour_ops", "vertex_colour_group", "vector_math_clamp", "normal_map_object", "normal_inward",
                 "bump_procedural"],
    "shading": ["image_clip_alpha", "normal_map_metal_rough", "emission_transparent"],
    # the Sheen BSDF node (Microfiber) on its own, then per-hit sheens: a textured Sheen BSDF, a
    # textured Ashikhmin one added to a Principled, a Principled's textured Sheen Tint and Roughness
    # (a row of its own: a plane added to another row changes that row's image width, so Cycles'
    # per-pixel samples there)
    "sheen": ["sheen_bsdf", "sheen_textured", "velvet_added", "principled_sheen_textured"],
    # transparent shadows (occluders in front of their planes), an image sequence, a Mix Shader of
    # two shaders with a varying factor, Holdout (its alpha too)
    # Cycles' Transparent bounce limit (8: its kernel's 9, scene/integrator.cpp): a textured plane
    # with emission 0.25 behind 7, 8 and 9 white Transparent BSDF quads. The camera passes up to 9
    # (behind 9 the plane gives its emission only) and a shadow ray crosses at most 8 − n of them.
    "transparent_limit": ["transparent_stack_7", "transparent_stack_8", "transparent_stack_9"],
    "transparency": ["alpha_shadow", "transparent_bsdf_shadow", "image_sequence", "mix_shader_varying",
                     "holdout_mix"],
    # Object Visibility > Holdout and a Holdout collection (a quad with Alpha 0.5 over plane and world)
    "holdout": ["object_holdout"],
    # Film > Transparent: the world seen directly and through a Transparent BSDF (alpha 0, no colour;
    # at 96 spp image_clip_alpha's standard error, its half passed through, was 0.16–0.35 %)
    "film_transparent": ["emission_transparent"],
    # Film > Transparent Glass (threshold 0.2): glass of roughness 0.05 (the world behind it
    # transparent) and 0.4 (opaque)
    "transparent_glass": ["glass_two_roughness"],
}


def _selected(request, test, param):
    """The values of `param` of this module's selected `test` items (the fixtures below make only those)."""
    return sorted({it.callspec.params[param] for it in request.session.items
                   if getattr(it, "module", None) is request.module and getattr(it, "originalname", None) == test})


def settings(spp, seed=0):
    return Settings(method="PT", samples=spp, seed=seed, filter_type="BOX", max_bounces=BOUNCES["max_bounces"],
                    diffuse_bounces=BOUNCES["diffuse"], glossy_bounces=BOUNCES["glossy"],
                    transmission_bounces=BOUNCES["transmission"])


def _ours_and_cycles(jobs, alpha=False, film_transparent=()):
    """{name: (ours, Cycles)}: (R, H, W, 3) float64 replicates of each job {name: (blend, scene file,
    W, H, spp, our seeds, Cycles' seeds)} (alpha: (R, H, W, 4), RGBA); Cycles renders every job in
    one process (a thread) while PT renders, with Film > Transparent for the jobs film_transparent names."""
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        cycles = pool.submit(render_cycles_batch, [dict(blend_path=blend, width=W, height=H, samples=spp,
                                                        seeds=cseeds, film_transparent=name in film_transparent,
                                                        pattern=PATTERN, **BOUNCES)
                                                   for name, (blend, _, W, H, spp, _, cseeds) in jobs.items()])
        ours = {}
        for name, (_, npz, W, H, spp, seeds, _) in jobs.items():
            scene = Scene.load(npz)
            ours[name] = np.stack([render(scene, settings(spp, r)).image[..., :4 if alpha else 3].astype(np.float64)
                                   for r in seeds])
        cycles = cycles.result()
    return {name: (ours[name], np.stack([np.dstack([im, info["alpha"]]) if alpha else im for im, info in cyc])
                   .astype(np.float64)) for name, cyc in zip(jobs, cycles)}


NODE_ROW = os.path.join(HERE, "bpy_scripts", "node_row.py")


def _spec(row):
    spec = {"world": [0.4, 0.4, 0.4], "sun": 3.0, "planes": ROWS[row]}
    if row in FILM_TRANSPARENT:                       # only then: the other rows keep their cache keys
        spec["film_transparent"] = True
    if row in TRANSPARENT_GLASS:
        spec["transparent_glass"] = TRANSPARENT_GLASS[row]
    return spec


def _row_blend(row):
    """The row's .blend, kept in .cache/node_rows by the bytes of node_row.py, the row's spec and
    the bpy version (Blender writes other bytes at every save: a row written anew each run missed
    Cycles' cache every run)."""
    from importlib.metadata import version
    h = hashlib.sha256()
    with open(NODE_ROW, "rb") as fh:
        h.update(fh.read())
    h.update(json.dumps([_spec(row), version("bpy")]).encode())
    return os.path.join(REPO, ".cache", "node_rows", f"{row}_{h.hexdigest()[:16]}", f"{row}.blend")


@pytest.fixture(scope="module")
def node_rows(request, tmp_path_factory):
    """{row: (ours, Cycles, the exporter's messages)} for the selected rows of ROWS: one bpy process
    writes every row's .blend not yet in the cache (_row_blend; tests/bpy_scripts/node_row.py),
    one exports them all, one renders them with Cycles (REPS seeds each; cached)."""
    rows = _selected(request, "test_nodes_match_cycles", "row")
    tmp = tmp_path_factory.mktemp("rows")
    blends = {row: _row_blend(row) for row in rows}
    todo = [row for row in rows if not os.path.exists(blends[row])]
    made = {row: str(tmp / row / f"{row}.blend") for row in todo}
    for row in todo:
        os.makedirs(os.path.dirname(made[row]))
    if todo:
        subprocess.run([sys.executable, NODE_ROW] + [a for row in todo for a in (made[row], json.dumps(_spec(row)))],
                       check=True, capture_output=True, timeout=600)
    for row in todo:                      # the folder holds the row's image-sequence files too
        os.makedirs(os.path.dirname(os.path.dirname(blends[row])), exist_ok=True)
        os.replace(os.path.dirname(made[row]), os.path.dirname(blends[row]))
    npz = {row: str(tmp / f"{row}.npz") for row in rows}
    log = export_files([(blends[row], npz[row]) for row in rows])
    renders = _ours_and_cycles({row: (blends[row], npz[row], PX * len(ROWS[row]), PX,
                                      ROW_SPP.get(row, SPP), range(REPS), range(REPS)) for row in rows},
                               alpha=True, film_transparent=FILM_TRANSPARENT)
    return {row: renders[row] + (log,) for row in rows}


@pytest.mark.parametrize("row", sorted(ROWS))
def test_nodes_match_cycles(node_rows, row):
    planes = ROWS[row]
    ours, cyc, log = node_rows[row]                             # (REPS, H, W, 4) RGBA
    assert "warning" not in log, log     # every node of these rows is supported
    y, x = np.mgrid[0:PX, 0:PX] + 0.5
    inner = (abs(x - PX / 2) < 12) & (abs(y - PX / 2) < 12)
    fails = []
    for k, name in enumerate(planes):
        # Alpha over the plane's whole square (the world around it, Film > Transparent: 0)
        oa, ca = ours[:, :, k * PX:(k + 1) * PX, 3], cyc[:, :, k * PX:(k + 1) * PX, 3]   # (REPS, PX, PX)
        se_a = math.sqrt(oa.mean(axis=(1, 2)).var(ddof=1) / REPS + ca.mean(axis=(1, 2)).var(ddof=1) / REPS)
        t_a = np.abs(oa.mean(axis=0) - ca.mean(axis=0)) / np.sqrt(
            oa.var(axis=0, ddof=1) / REPS + ca.var(axis=0, ddof=1) / REPS + (0.5 / ROW_SPP.get(row, SPP)) ** 2)
        ok_a = float((t_a < T_CRIT).mean())
        line_a = f"{name}: alpha ours {oa.mean():.4f} Cycles {ca.mean():.4f} se {se_a:.4f} pixels within t: {ok_a:.3f}"
        print(line_a)
        if not (se_a < 0.003 and abs(oa.mean() - ca.mean()) < 0.01 and ok_a >= 0.99):
            fails.append(line_a)
        o = ours[:, :, k * PX:(k + 1) * PX, :3][:, inner]       # (REPS, n, 3)
        c = cyc[:, :, k * PX:(k + 1) * PX, :3][:, inner]
        mo, mc = o.mean(axis=(0, 1)), c.mean(axis=(0, 1))
        se = np.sqrt(o.mean(axis=1).var(axis=0, ddof=1) / REPS + c.mean(axis=1).var(axis=0, ddof=1) / REPS)
        rel = np.abs(mo - mc) / mc
        var = o.var(axis=0, ddof=1) / REPS + c.var(axis=0, ddof=1) / REPS + (1e-4 * mc) ** 2
        t = np.abs(o.mean(axis=0) - c.mean(axis=0)) / np.sqrt(var)
        ok_px = float((t < T_CRIT).all(axis=1).mean())
        line = (f"{name}: ours {np.round(mo, 5).tolist()} Cycles {np.round(mc, 5).tolist()} "
                f"se {np.round(se / mc, 4).tolist()} pixels within t: {ok_px:.3f}")
        print(line)
        if not (np.all(se < 0.003 * mc) and np.all(rel < 0.01) and ok_px >= 0.99):
            fails.append(line)
    assert not fails, "\n".join(fails)


# -- bad input -----------------------------------------------------------------------------------------

def _plane_with(bpy, build):
    """A scene with a camera and a UV'd plane whose Principled Base Color is build(nodes, links)."""
    sc = bpy.context.scene
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location, cam.rotation_euler = (0, -5, 0), (math.pi / 2, 0, 0)
    sc.collection.objects.link(cam)
    sc.camera = cam
    sc.render.resolution_x = sc.render.resolution_y = 8
    bpy.ops.mesh.primitive_plane_add(size=2, rotation=(math.pi / 2, 0, 0))
    ob = bpy.context.object
    mat = bpy.data.materials.new("Bad")
    mat.use_nodes = True
    nt = mat.node_tree
    bsdf = nt.nodes["Principled BSDF"]
    sock = build(nt.nodes, nt.links)
    if sock is not None:
        nt.links.new(sock, bsdf.inputs["Base Color"])
    ob.data.materials.append(mat)
    return sc


def _export_and_render(bpy):
    from gistyle_addon.export import export_scene
    scene, warnings = export_scene(bpy.context.evaluated_depsgraph_get())
    img = render(scene, settings(2)).rgb
    assert np.isfinite(img).all()
    return scene, warnings, img


def test_texture_nan_reads_zero(bpy_factory):
    bpy = bpy_factory

    def build(nodes, links):
        img = bpy.data.images.new("nan", 2, 2, float_buffer=True)
        img.pixels = [float("nan"), 0.5, 0.5, 1.0] * 4
        t = nodes.new("ShaderNodeTexImage")
        t.image = img
        return t.outputs["Color"]
    _plane_with(bpy, build)
    scene, warnings, img = _export_and_render(bpy)
    assert any("image 'nan' has 4 non-finite values: they read as 0" in w for w in warnings), warnings
    assert np.isfinite(scene.shading.images.f32).all() and np.isfinite(
        scene.shading.images.f16.view(np.float16)).all()


def test_missing_image_renders_magenta(bpy_factory):
    bpy = bpy_factory

    def build(nodes, links):
        img = bpy.data.images.new("wood.png", 4, 4)
        img.source, img.filepath = "FILE", "/nonexistent/wood.png"       # the file is gone
        t = nodes.new("ShaderNodeTexImage")
        t.image = img
        return t.outputs["Color"]
    _plane_with(bpy, build)
    scene, warnings, img = _export_and_render(bpy)
    msg = [w for w in warnings if "wood.png" in w]
    assert msg and "is missing or empty: it renders magenta" in msg[0], warnings
    assert scene.shading is None                          # magenta is a constant
    np.testing.assert_allclose(scene.materials[0].diffuse, (1.0, 0.0, 1.0))


def test_missing_sequence_frame_renders_magenta(bpy_factory, tmp_path):
    """An image sequence whose file for the scene's frame is gone: magenta, the frame and file named."""
    bpy = bpy_factory

    def build(nodes, links):
        img = bpy.data.images.new("seq_01.png", 2, 2)
        img.pixels = [0.5] * 16
        img.filepath_raw, img.file_format = str(tmp_path / "seq_01.png"), "PNG"
        img.save()
        img.source = "SEQUENCE"
        t = nodes.new("ShaderNodeTexImage")
        t.image = img
        t.image_user.frame_duration, t.image_user.frame_start = 5, 1
        bpy.context.scene.frame_current = 3                      # seq_03.png does not exist
        return t.outputs["Color"]
    _plane_with(bpy, build)
    scene, warnings, img = _export_and_render(bpy)
    msg = [w for w in warnings if "seq_01.png" in w]
    assert msg and "frame 3 of image sequence 'seq_01.png'" in msg[0] and "seq_03.png" in msg[0] \
        and msg[0].endswith("it renders magenta"), warnings
    np.testing.assert_allclose(scene.materials[0].diffuse, (1.0, 0.0, 1.0))


def test_missing_uv_map_reads_zero(bpy_factory):
    bpy = bpy_factory

    def build(nodes, links):
        uv = nodes.new("ShaderNodeUVMap")
        uv.uv_map = "nope"
        sep = nodes.new("ShaderNodeSeparateXYZ")
        links.new(uv.outputs["UV"], sep.inputs["Vector"])
        comb = nodes.new("ShaderNodeCombineColor")
        links.new(sep.outputs["X"], comb.inputs[0])
        return comb.outputs["Color"]
    _plane_with(bpy, build)
    scene, warnings, img = _export_and_render(bpy)
    assert any("has no UV map 'nope': these read as 0" in w for w in warnings), warnings
    assert np.all(scene.shading.corner == 0)


def test_node_cycle_and_group_without_output(bpy_factory):
    bpy = bpy_factory

    def build(nodes, links):
        a = nodes.new("ShaderNodeMath")
        b = nodes.new("ShaderNodeMath")
        links.new(a.outputs[0], b.inputs[0])
        links.new(b.outputs[0], a.inputs[0])       # Blender marks one of them invalid
        g = bpy.data.node_groups.new("NoOut", "ShaderNodeTree")
        g.interface.new_socket("Out", in_out="OUTPUT", socket_type="NodeSocketColor")
        gn = nodes.new("ShaderNodeGroup")
        gn.node_tree = g
        mix = nodes.new("ShaderNodeMix")
        mix.data_type = "RGBA"
        links.new(b.outputs[0], mix.inputs["Factor"])
        links.new(gn.outputs[0], mix.inputs["A"])
        return mix.outputs["Result"]
    _plane_with(bpy, build)
    scene, warnings, img = _export_and_render(bpy)
    msg = [w for w in warnings if w.startswith("material 'Bad'")]
    assert len(msg) == 1, warnings
    assert "its node group 'NoOut' has no Group Output: Base Color renders as the constant (0.8, 0.8, 0.8)" \
        in msg[0], msg


def test_unsupported_node_one_message_saying_what_renders(bpy_factory):
    bpy = bpy_factory

    def build(nodes, links):
        return nodes.new("ShaderNodeTexNoise").outputs["Color"]
    _plane_with(bpy, build)
    scene, warnings, img = _export_and_render(bpy)
    assert [w for w in warnings if "Bad" in w] == [
        "material 'Bad': its Noise Texture is not supported: Base Color renders as the constant (0.8, 0.8, 0.8)"]


def test_constant_material_compiles_to_constants(bpy_factory):
    """Value, RGB and Math nodes fold: no program runs, the scene has no per-hit shading."""
    bpy = bpy_factory

    def build(nodes, links):
        rgb = nodes.new("ShaderNodeRGB")
        rgb.outputs[0].default_value = (0.2, 0.4, 0.6, 1)
        mix = nodes.new("ShaderNodeMix")
        mix.data_type, mix.blend_type = "RGBA", "MULTIPLY"
        mix.inputs["Factor"].default_value = 1.0
        links.new(rgb.outputs[0], mix.inputs["A"])
        mix.inputs["B"].default_value = (0.5, 0.5, 0.5, 1)
        return mix.outputs["Result"]
    _plane_with(bpy, build)
    scene, warnings, img = _export_and_render(bpy)
    assert scene.shading is None and not warnings
    np.testing.assert_allclose(scene.materials[0].diffuse, (0.1, 0.2, 0.3), rtol=1e-6)


def test_images_read_once_between_exports(bpy_factory):
    bpy = bpy_factory
    from gistyle_addon.export import images

    def build(nodes, links):
        img = bpy.data.images.new("once", 4, 4)
        img.pixels = [0.5] * 64
        img.pack()
        t = nodes.new("ShaderNodeTexImage")
        t.image = img
        return t.outputs["Color"]
    _plane_with(bpy, build)
    images._PIXELS.clear()
    a, _, _ = _export_and_render(bpy)
    first = dict(images._PIXELS)
    b, _, _ = _export_and_render(bpy)
    assert len(first) == 1 and all(images._PIXELS[k] is v for k, v in first.items())
    assert a.shading.images.nbytes == 4 * 4 * 4          # 8-bit RGBA stays 8-bit


# -- remapping objects with textured materials (ACP, FTV) ----------------------------------------------

def _checker(b, P, greys, scale=3.0):
    args = b.const((greys[0],) * 3 + (greys[1],) * 3 + (scale,))
    return b.op(P.OP_CHECKER, 4, a=b.attr(P.A_P, 3), b=args)


def _checker_sphere_scene(greys=(0.2, 0.8), floor=None, res=24):
    """tests.scenes.sphere_on_floor, floor and sphere remapping objects with white ramps, the
    sphere's diffuse colour a Checker of world position (scale 3) between two greys: a per-hit
    program (no per-corner attributes needed);
    floor: the floor's diffuse colour a Checker between these two greys (its constant template
    keeps 0.8)."""
    from gistyle_addon.export.shader_graph import SLOT_DEFAULTS
    from native.shading import builder, hit as H, program as P
    from tests.scenes import sphere_on_floor
    s = sphere_on_floor(remap=True, ramp=[[1, 1, 1], [1, 1, 1]], res=res, floor_glossy=0.3)
    s.objects[0].remap = dataclasses.replace(s.objects[0].remap, enabled=True,
                                             ramp=np.ones((2, 3), np.float32))
    progs, kinds = [None, None], [None, "DIFFUSE"]
    for m, g in ((1, greys), (0, floor)):
        if g is not None:
            b = builder.Builder()
            ch = _checker(b, P, g)
            progs[m] = b.finish({P.O_BASE: b.part(ch, 0, 3), P.O_ROUGHNESS: b.const(0.5)}, SLOT_DEFAULTS)
            kinds[m] = "DIFFUSE"
    s.shading = H.ShadingData(progs, kinds)
    return s


def test_acp_on_a_textured_remapping_object():
    """ACP with white ramps and w_min 0 is the luminance of PT, textured sphere included (same
    seed 3: the same paths), and the checker shows."""
    s = _checker_sphere_scene()
    st = Settings(samples=4, seed=3, max_bounces=6)
    pt = render(s, dataclasses.replace(st, method="PT")).rgb
    acp = render(s, dataclasses.replace(st, method="ACP")).rgb
    from native.image_io import luminance
    y = luminance(pt)
    np.testing.assert_allclose(acp, np.repeat(y[..., None], 3, axis=2), rtol=1e-4, atol=1e-5)
    flat = render(_checker_sphere_scene((0.5, 0.5)), dataclasses.replace(st, method="PT")).rgb
    assert np.abs(pt - flat).max() > 0.05                  # the checker shows


def test_comparison_methods_on_a_textured_remapping_object():
    """Every comparison method renders the textured sphere finite; A2, whose u comes from the
    luminance of the vertex's direct light, shows the checker through a black → white ramp
    (seed 3). A3 still divides by the object's constant colour (docs/shader-nodes.md)."""
    ramp = np.array([[0, 0, 0], [1, 1, 1]], np.float32)
    imgs = {}
    for greys, methods in (((0.2, 0.8), ("A1", "A2", "A3", "B", "CEL", "IMAGE")), ((0.5, 0.5), ("A2",))):
        s = _checker_sphere_scene(greys, res=16)
        for ob in s.objects:                   # floor and sphere are remapping objects
            ob.remap = dataclasses.replace(ob.remap, ramp=ramp)
        for method in methods:
            r = render(s, Settings(method=method, samples=2, seed=3, max_bounces=4))
            assert np.isfinite(r.image).all(), method
            imgs[greys, method] = r.rgb
    assert np.abs(imgs[(0.2, 0.8), "A2"] - imgs[(0.5, 0.5), "A2"]).max() > 0.2


FTV_REPS = 8
T_7_999 = 5.408            # two-sided 99.9 % Student t, 7 df (8 replicates)


def test_ftv_on_a_textured_remapping_object():
    """FTV with a white ramp (w · t(u) = y) estimates PT's luminance, here with the remapping
    sphere's colour a checker (0.2 / 0.8: kernels/ftv.py's classification evaluates it per hit)
    and the floor's a checker of 0.05 whose constant template is 0.8 (photons scatter off the
    evaluated floor: the sphere's lower half, lit by the floor, is ~16× darker than with the
    template). Regions of sphere pixels (every eye ray on the sphere, from an independent PT
    probe): its darker and brighter halves (dark checker cells and the floor-lit part; lit
    bright cells). Per region the FTV mean of FTV_REPS seeds (10 + 7 r) matches PT's (seeds
    500 + 7 r, 128 spp) within t·√(SE_FTV² + SE_PT²) (99.9 %, 7 df), and the test is sharp:
    the tolerance is below a fifth of the darker region's mean, where the constant templates
    (0.8, as before per-hit evaluation) give 4.7× PT's mean (measured, seed 10)."""
    from tests.test_ftv import on_object
    s = _checker_sphere_scene(floor=(0.05, 0.05), res=32)
    st = Settings(method="FTV", ftv_rays_per_pixel=8, ftv_photons=8000, ftv_iterations=4, filter_type="BOX",
                  max_bounces=6)
    on = on_object(s, st, [1])
    probe = render(s, Settings(method="PT", samples=32, filter_type="BOX", seed=8, max_bounces=6)).rgb.mean(-1)
    med = np.median(probe[on & (probe > 0)])
    masks = {"darker": on & (probe > 0.05 * med) & (probe < med), "brighter": on & (probe >= med) & (probe < 3 * med)}
    assert all(m.sum() >= 20 for m in masks.values())

    def reps(settings, seed0):
        v = []
        for r in range(FTV_REPS):
            img = render(s, dataclasses.replace(settings, seed=seed0 + 7 * r)).rgb.astype(np.float64).mean(-1)
            assert np.isfinite(img).all()
            v.append([img[m].mean() for m in masks.values()])
        v = np.array(v)
        return v.mean(axis=0), v.std(axis=0, ddof=1) / np.sqrt(FTV_REPS)

    m_f, se_f = reps(st, 10)
    m_p, se_p = reps(Settings(method="PT", samples=128, filter_type="BOX", max_bounces=6), 500)
    tol = T_7_999 * np.hypot(se_f, se_p)
    line = f"FTV {np.round(m_f, 4)} ± {np.round(se_f, 4)}, PT {np.round(m_p, 4)} ± {np.round(se_p, 4)}, " \
        f"tolerance {np.round(tol, 4)}"
    assert np.all(np.abs(m_f - m_p) < tol), line
    assert tol[0] < 0.2 * m_p[0], line
