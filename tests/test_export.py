"""gistyle_addon.export: small bpy scenes in, exported arrays checked against what was built."""
from __future__ import annotations

import json
import math
import os
import subprocess
import time

import numpy as np
import pytest

import bpy  # noqa: E402

from gistyle_addon.export import ExportError, export_scene  # noqa: E402
from gistyle_addon.export.material import convert_material  # noqa: E402
from tests import blenders  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


# ---- scene building -----------------------------------------------------------------------------
def add_camera(scene, location=(0.0, -10.0, 0.0), rotation=(math.pi / 2, 0.0, 0.0)):
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.location, cam.rotation_euler = location, rotation
    scene.collection.objects.link(cam)
    scene.camera = cam
    return cam


def add_mesh(scene, name, verts, faces, location=(0, 0, 0), rotation=(0, 0, 0), scale=(1, 1, 1), smooth=False):
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], faces)
    me.update()
    me.shade_smooth() if smooth else me.shade_flat()
    obj = bpy.data.objects.new(name, me)
    obj.location, obj.rotation_euler, obj.scale = location, rotation, scale
    scene.collection.objects.link(obj)
    return obj


CUBE_V = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
CUBE_F = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]


def instance_collection(scene, coll, locations):
    """Empties 'Instancer0', 'Instancer1', ... instancing collection `coll` at `locations`."""
    out = []
    for i, loc in enumerate(locations):
        empty = bpy.data.objects.new(f"Instancer{i}", None)
        empty.instance_type, empty.instance_collection = "COLLECTION", coll
        empty.location = loc
        scene.collection.objects.link(empty)
        out.append(empty)
    return out


def add_cube(scene, name="Cube", **kw):
    return add_mesh(scene, name, CUBE_V, CUBE_F, **kw)


def add_uv_sphere(scene, name="Sphere", segments=16, rings=8, smooth=True, **kw):
    verts = [(0, 0, 1)]
    for i in range(1, rings):
        th = math.pi * i / rings
        for j in range(segments):
            ph = 2 * math.pi * j / segments
            verts.append((math.sin(th) * math.cos(ph), math.sin(th) * math.sin(ph), math.cos(th)))
    verts.append((0, 0, -1))
    faces = [(0, 1 + j, 1 + (j + 1) % segments) for j in range(segments)]
    for i in range(rings - 2):
        a, b = 1 + i * segments, 1 + (i + 1) * segments
        faces += [(a + j, b + j, b + (j + 1) % segments, a + (j + 1) % segments) for j in range(segments)]
    last = len(verts) - 1
    a = 1 + (rings - 2) * segments
    faces += [(a + j, last, a + (j + 1) % segments) for j in range(segments)]
    return add_mesh(scene, name, verts, faces, smooth=smooth, **kw)


def node_material(name, build):
    """A material whose Surface is what build(nodes, links) returns (an output socket)."""
    mat = bpy.data.materials.new(name)
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    for n in list(nodes):
        if n.type != "OUTPUT_MATERIAL":
            nodes.remove(n)
    out = next(n for n in nodes if n.type == "OUTPUT_MATERIAL")
    links.new(build(nodes, links), out.inputs["Surface"])
    return mat


def shader(nodes, idname, **inputs):
    n = nodes.new(idname)
    for k, v in inputs.items():
        n.inputs[k].default_value = v
    return n


def export(bpy_mod=None):
    return export_scene(bpy.context.evaluated_depsgraph_get())


@pytest.fixture
def scene(bpy_factory):
    sc = bpy.context.scene
    add_camera(sc)
    return sc


# ---- geometry -----------------------------------------------------------------------------------
def test_cube_triangles_and_transform(scene):
    rot = (0.3, -0.2, 1.1)
    obj = add_cube(scene, location=(1.0, 2.0, 3.0), rotation=rot, scale=(2.0, 1.0, 0.5))
    s, warnings = export()
    assert warnings == []
    assert s.triangle_count == 12 and s.positions.dtype == np.float32 and s.normals.shape == (12, 3, 3)
    assert [o.name for o in s.objects] == ["Cube"] and set(s.object_id) == {0}
    bpy.context.view_layer.update()
    m = np.array(obj.matrix_world)
    expect = np.array(CUBE_V, float) @ m[:3, :3].T + m[:3, 3]
    got = s.positions.reshape(-1, 3)
    # Every exported corner is one of the 8 transformed vertices, and every vertex is used.
    d = np.linalg.norm(got[:, None, :] - expect[None, :, :], axis=2)
    assert d.min(axis=1).max() < 1e-5 and set(d.argmin(axis=1)) == set(range(8))
    # Flat normals under non-uniform scale: unit, perpendicular to the triangle, outward.
    n = s.normals.astype(float)
    assert np.allclose(np.linalg.norm(n, axis=2), 1, atol=1e-5)
    p = s.positions.astype(float)
    ng = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    ng /= np.linalg.norm(ng, axis=1, keepdims=True)
    assert np.allclose(n, ng[:, None, :], atol=1e-5)
    centre = p.mean(axis=1) - m[:3, 3]
    assert (np.einsum("ij,ij->i", ng, centre) > 0).all()  # outward


def test_mirrored_instance_keeps_winding(scene):
    add_cube(scene, scale=(-1.0, 1.0, 1.0))
    s, _ = export()
    p = s.positions.astype(float)
    ng = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert (np.einsum("ij,ij->i", ng, s.normals[:, 0]) > 0).all()


def test_smooth_vs_flat_normals(scene):
    add_uv_sphere(scene, "Smooth", smooth=True, location=(-3, 0, 0))
    add_uv_sphere(scene, "Flat", smooth=False, location=(3, 0, 0))
    s, _ = export()
    names = [o.name for o in s.objects]
    for name, centre in (("Smooth", (-3, 0, 0)), ("Flat", (3, 0, 0))):
        sel = s.object_id == names.index(name)
        p, n = s.positions[sel].astype(float), s.normals[sel].astype(float)
        assert len(p) == 16 * 2 + 16 * 2 * 6  # two fans + 6 rings of quads, triangulated
        radial = p - np.asarray(centre, float)
        radial /= np.linalg.norm(radial, axis=2, keepdims=True)
        if name == "Smooth":  # vertex normals of a sphere are radial (up to the mesh's facets)
            assert np.einsum("tcj,tcj->tc", n, radial).min() > 0.99
        else:  # the three corners of a flat triangle share its face normal
            assert np.abs(n - n[:, :1]).max() < 1e-6
            assert np.einsum("tcj,tcj->tc", n, radial).min() < 0.98


def test_custom_normals(scene):
    obj = add_cube(scene, location=(0, 0, 0), rotation=(0, 0, math.pi / 2))
    obj.data.normals_split_custom_set_from_vertices([(0.0, 1.0, 0.0)] * 8)
    s, _ = export()
    # Custom normal +Y in object space, rotated 90° about Z: -X in world space.
    # (Blender stores custom normals in a compressed form: ~1e-4 error.)
    assert np.allclose(s.normals.reshape(-1, 3), (-1.0, 0.0, 0.0), atol=1e-3)


def test_array_modifier_instances(scene):
    obj = add_cube(scene)
    mod = obj.modifiers.new("Array", "ARRAY")
    mod.count, mod.relative_offset_displace = 3, (1.5, 0.0, 0.0)
    s, _ = export()
    assert s.triangle_count == 36 and len(s.objects) == 1  # one evaluated mesh
    x = s.positions[..., 0]
    assert math.isclose(x.min(), -1.0, abs_tol=1e-5) and math.isclose(x.max(), -1.0 + 2 * 3 + 2 * 0.5 * 2, abs_tol=1e-5)


def test_collection_instances(scene):
    coll = bpy.data.collections.new("Source")
    cube = bpy.data.objects.new("Thing", bpy.data.meshes.new("Thing"))
    cube.data.from_pydata(CUBE_V, [], CUBE_F)
    coll.objects.link(cube)
    instance_collection(scene, coll, [(-4.0, 0.0, 1.0), (4.0, 0.0, 1.0)])
    s, _ = export()
    assert s.triangle_count == 24 and [o.name for o in s.objects] == ["Thing", "Thing"]
    centres = sorted(float(s.positions[s.object_id == k].reshape(-1, 3).mean(axis=0)[0]) for k in (0, 1))
    assert np.allclose(centres, (-4.0, 4.0), atol=1e-5)
    assert np.allclose(s.positions[..., 2].mean(), 1.0, atol=1e-5)


def test_holdouts_and_transparent_glass(scene):
    """Object Visibility > Holdout, a collection held out in the view layer (its objects, and the
    instances of an instancer in it) and Film > Transparent Glass export as native.Object.holdout
    and Scene.film_transparent_glass (its threshold; None while off or without Film > Transparent)."""
    add_cube(scene, "Plain")
    add_cube(scene, "Held", location=(3.0, 0.0, 0.0)).is_holdout = True
    matte = bpy.data.collections.new("Matte")
    scene.collection.children.link(matte)
    src = bpy.data.collections.new("Source")
    thing = bpy.data.objects.new("Thing", bpy.data.meshes.new("Thing"))
    thing.data.from_pydata(CUBE_V, [], CUBE_F)
    src.objects.link(thing)
    for ob in (add_cube(scene, "InMatte", location=(-3.0, 0.0, 0.0)),
               instance_collection(scene, src, [(0.0, 0.0, 3.0)])[0]):
        scene.collection.objects.unlink(ob)
        matte.objects.link(ob)
    bpy.context.view_layer.layer_collection.children["Matte"].holdout = True
    scene.cycles.film_transparent_glass, scene.cycles.film_transparent_roughness = True, 0.25
    s, _ = export()
    assert sorted((o.name, o.holdout) for o in s.objects) == [("Held", True), ("InMatte", True), ("Plain", False),
                                                              ("Thing", True)]
    assert s.film_transparent_glass is None                       # Film > Transparent is off
    scene.render.film_transparent = True
    s, _ = export()
    assert s.film_transparent and s.film_transparent_glass == pytest.approx(0.25)


def test_empty_mesh_exports_with_zero_triangles(scene):
    add_mesh(scene, "Empty", [], [])
    s, warnings = export()
    assert s.triangle_count == 0 and s.positions.shape == (0, 3, 3)
    assert s.validate() == []


def test_no_camera_raises(bpy_factory):
    add_cube(bpy.context.scene)
    with pytest.raises(ExportError, match="no active camera"):
        export()


def test_panoramic_camera_raises(scene):
    scene.camera.data.type = "PANO"
    with pytest.raises(ExportError, match="panoramic|pano"):
        export()


def test_camera_and_resolution(scene):
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = 640, 480, 50
    r.pixel_aspect_x, r.pixel_aspect_y = 2.0, 1.0
    cam = scene.camera
    cam.scale = (3.0, 3.0, 3.0)
    cam.data.lens, cam.data.shift_x, cam.data.sensor_fit = 35.0, 0.1, "VERTICAL"
    s, _ = export()
    assert (s.width, s.height, s.pixel_aspect) == (320, 240, 2.0)
    c = s.camera
    assert c.lens == 35.0 and math.isclose(c.shift_x, 0.1, rel_tol=1e-6) and c.sensor_fit == "VERTICAL"
    assert np.allclose(np.linalg.norm(c.matrix[:3, :3], axis=0), 1.0)  # scale removed
    assert np.allclose(c.matrix[:3, 3], (0.0, -10.0, 0.0))
    assert np.allclose(c.matrix[:3, 2], (0.0, -1.0, 0.0), atol=1e-6)  # looks down local -Z = +Y


# ---- remap records ------------------------------------------------------------------------------
def test_remap_record_from_properties(scene, gistyle_props):
    obj = add_uv_sphere(scene)
    obj.gistyle.remap, obj.gistyle.y_min, obj.gistyle.y_max, obj.gistyle.w_min = True, 0.1, 2.0, 0.05
    gistyle_props.set_ramp(obj, [(0.0, (0, 0, 1)), (0.5, (1, 0, 0))], interpolation="CONSTANT")
    add_cube(scene, location=(5, 0, 0))
    s, _ = export()
    by_name = {o.name: o.remap for o in s.objects}
    r = by_name["Sphere"]
    assert r.enabled and r.lookup == "CONSTANT" and (r.y_min, r.y_max) == pytest.approx((0.1, 2.0))
    assert r.w_min == pytest.approx(0.05) and r.ramp.shape == (256, 3) and r.ramp.dtype == np.float32
    assert np.allclose(r.ramp[0], (0, 0, 1)) and np.allclose(r.ramp[-1], (1, 0, 0))
    assert not by_name["Cube"].enabled


def test_remap_disabled_without_properties(scene):
    add_cube(scene)
    s, _ = export()
    assert s.objects[0].remap.enabled is False


# ---- materials ----------------------------------------------------------------------------------
def _convert(mat):
    warnings = []
    return convert_material(mat, warnings), warnings


def test_principled_dielectric(bpy_factory):
    mat = node_material("Plastic", lambda n, l: shader(
        n, "ShaderNodeBsdfPrincipled", **{"Base Color": (0.2, 0.4, 0.6, 1), "Roughness": 0.3,
                                          "IOR": 1.5, "Emission Color": (1, 0.5, 0, 1),
                                          "Emission Strength": 2.0}).outputs[0])
    m, w = _convert(mat)
    assert w == []
    assert m.diffuse == pytest.approx((0.2, 0.4, 0.6)) and m.glossy == pytest.approx((1, 1, 1))
    assert m.glossy_fresnel == "DIELECTRIC" and m.glossy_alpha == pytest.approx(0.09) and m.ior == pytest.approx(1.5)
    assert m.glass == (0.0, 0.0, 0.0) and m.emission == pytest.approx((2.0, 1.0, 0.0))


def test_principled_specular_ior_level_adjusts_ior(bpy_factory):
    mat = node_material("Shiny", lambda n, l: shader(
        n, "ShaderNodeBsdfPrincipled", **{"IOR": 1.5, "Specular IOR Level": 1.0}).outputs[0])
    m, _ = _convert(mat)
    f0 = ((m.ior - 1) / (m.ior + 1)) ** 2
    assert f0 == pytest.approx(0.04 * 2.0, rel=1e-5)  # Cycles: F0 × 2·level


def test_principled_metallic_and_transmission(bpy_factory):
    metal = node_material("Gold", lambda n, l: shader(
        n, "ShaderNodeBsdfPrincipled", **{"Base Color": (1.0, 0.8, 0.3, 1), "Metallic": 1.0,
                                          "Roughness": 0.5}).outputs[0])
    m, w = _convert(metal)
    assert w == [] and m.glossy == pytest.approx((1.0, 0.8, 0.3)) and m.glossy_fresnel == "CONDUCTOR"
    assert m.diffuse == (0.0, 0.0, 0.0) and m.glossy_alpha == pytest.approx(0.25)
    glass = node_material("PGlass", lambda n, l: shader(
        n, "ShaderNodeBsdfPrincipled", **{"Base Color": (0.81, 1.0, 1.0, 1), "Transmission Weight": 1.0,
                                          "Roughness": 0.0, "IOR": 1.33}).outputs[0])
    m, _ = _convert(glass)
    assert m.glass == pytest.approx((0.9, 1.0, 1.0)) and m.ior == pytest.approx(1.33)
    assert m.glass_reflect == pytest.approx((1.0, 1.0, 1.0))      # Cycles' Principled reflects white
    assert m.diffuse == (0.0, 0.0, 0.0) and m.glossy == (0.0, 0.0, 0.0) and m.glass_alpha == 0.0
    half = node_material("HalfMetal", lambda n, l: shader(
        n, "ShaderNodeBsdfPrincipled", **{"Metallic": 0.3}).outputs[0])
    m, w = _convert(half)
    assert m.glossy_fresnel == "DIELECTRIC" and any("Metallic 0.3" in x and "HalfMetal" in x for x in w)


def test_distribution_f82_tint_and_diffuse_roughness(bpy_factory):
    """Blender's default distribution (Multiscatter GGX) reaches the core; plain GGX stays GGX;
    Beckmann is rendered as GGX with a warning; Specular Tint is the metal's F82 tint; the Diffuse
    BSDF's Roughness and the Principled Diffuse Roughness are the Oren–Nayar roughness."""
    def with_dist(idname, dist, **inputs):
        def build(n, l):
            node = shader(n, idname, **inputs)
            if dist:
                node.distribution = dist
            return node.outputs[0]
        return build
    m, w = _convert(node_material("Def", with_dist("ShaderNodeBsdfPrincipled", None, **{"Diffuse Roughness": 0.4})))
    assert w == [] and m.glossy_distribution == "MULTI_GGX" and m.diffuse_roughness == pytest.approx(0.4)
    m, w = _convert(node_material("Plain", with_dist("ShaderNodeBsdfGlossy", "GGX")))
    assert w == [] and m.glossy_distribution == "GGX"
    m, w = _convert(node_material("Beck", with_dist("ShaderNodeBsdfGlass", "BECKMANN")))
    assert m.glass_distribution == "GGX" and any("Beckmann" in x and "Beck" in x for x in w)
    m, w = _convert(node_material("Ms", with_dist("ShaderNodeBsdfGlass", None, Color=(0.5, 0.6, 0.7, 1))))
    assert m.glass_distribution == "MULTI_GGX" and m.glass_ms_color == pytest.approx((0.5, 0.6, 0.7))
    m, w = _convert(node_material("Tint", with_dist("ShaderNodeBsdfPrincipled", None, **{
        "Metallic": 1.0, "Base Color": (0.9, 0.5, 0.3, 1), "Specular Tint": (0.5, 0.7, 1.5, 1)})))
    assert w == [] and m.glossy_fresnel == "CONDUCTOR" and m.glossy_f82_tint == pytest.approx((0.5, 0.7, 1.0))
    m, w = _convert(node_material("Rough", with_dist("ShaderNodeBsdfDiffuse", None, Roughness=0.6)))
    assert w == [] and m.diffuse_roughness == pytest.approx(0.6)
    m, w = _convert(node_material("Coat", with_dist("ShaderNodeBsdfPrincipled", None, **{
        "Coat Weight": 0.5, "Coat Roughness": 0.2, "Coat IOR": 1.6, "Coat Tint": (0.9, 0.8, 0.7, 1)})))
    assert w == [] and m.coat == pytest.approx(0.5) and m.coat_alpha == pytest.approx(0.04)
    assert m.coat_ior == pytest.approx(1.6) and m.coat_tint == pytest.approx((0.9, 0.8, 0.7))
    # Sheen: the Principled's layer (Weight × Tint, Roughness) and the Sheen BSDF node's added lobe.
    m, w = _convert(node_material("Sheen", with_dist("ShaderNodeBsdfPrincipled", None, **{
        "Sheen Weight": 0.5, "Sheen Roughness": 0.3, "Sheen Tint": (1.0, 0.6, 0.2, 1)})))
    assert w == [] and m.sheen == pytest.approx((0.5, 0.3, 0.1)) and m.sheen_roughness == pytest.approx(0.3)
    assert m.sheen_layered
    m, w = _convert(node_material("SheenNode", with_dist("ShaderNodeBsdfSheen", None, Color=(0.7, 0.6, 0.5, 1),
                                                         Roughness=0.8)))
    assert w == [] and m.sheen == pytest.approx((0.7, 0.6, 0.5)) and m.sheen_roughness == pytest.approx(0.8)
    assert not m.sheen_layered and m.diffuse == (0, 0, 0) and m.sheen_distribution == "MICROFIBER"
    m, w = _convert(node_material("Velvet", with_dist("ShaderNodeBsdfSheen", "ASHIKHMIN", Roughness=0.4)))
    assert w == [] and m.sheen_distribution == "ASHIKHMIN" and m.sheen_roughness == pytest.approx(0.4)


def test_basic_bsdfs(bpy_factory):
    m, w = _convert(node_material("D", lambda n, l: shader(
        n, "ShaderNodeBsdfDiffuse", Color=(0.5, 0.25, 0.1, 1)).outputs[0]))
    assert w == [] and m.diffuse == pytest.approx((0.5, 0.25, 0.1)) and m.glossy == (0, 0, 0)
    m, _ = _convert(node_material("G", lambda n, l: shader(
        n, "ShaderNodeBsdfGlossy", Color=(0.9, 0.9, 0.9, 1), Roughness=0.4).outputs[0]))
    assert m.glossy == pytest.approx((0.9,) * 3) and m.glossy_alpha == pytest.approx(0.16)
    assert m.glossy_fresnel == "NONE" and m.diffuse == (0, 0, 0)
    m, _ = _convert(node_material("Gl", lambda n, l: shader(
        n, "ShaderNodeBsdfGlass", Color=(1, 1, 1, 1), Roughness=0.1, IOR=1.6).outputs[0]))
    assert m.glass == pytest.approx((1, 1, 1)) and m.glass_alpha == pytest.approx(0.01) and m.ior == pytest.approx(1.6)
    assert m.glass_reflect is None                                 # the Glass BSDF tints both alike
    m, _ = _convert(node_material("E", lambda n, l: shader(
        n, "ShaderNodeEmission", Color=(1, 0.5, 0.25, 1), Strength=4.0).outputs[0]))
    assert m.emission == pytest.approx((4, 2, 1)) and m.diffuse == (0, 0, 0)


def test_mix_and_add_shaders(bpy_factory):
    def build(nodes, links):
        mix = shader(nodes, "ShaderNodeMixShader", Fac=0.25)
        d = shader(nodes, "ShaderNodeBsdfDiffuse", Color=(1, 0, 0, 1))
        g = shader(nodes, "ShaderNodeBsdfGlossy", Color=(1, 1, 1, 1), Roughness=0.5)
        links.new(d.outputs[0], mix.inputs[1])
        links.new(g.outputs[0], mix.inputs[2])
        add = nodes.new("ShaderNodeAddShader")
        e = shader(nodes, "ShaderNodeEmission", Color=(0, 1, 0, 1), Strength=3.0)
        links.new(mix.outputs[0], add.inputs[0])
        links.new(e.outputs[0], add.inputs[1])
        return add.outputs[0]
    m, w = _convert(node_material("Mixed", build))
    assert w == []
    assert m.diffuse == pytest.approx((0.75, 0, 0)) and m.glossy == pytest.approx((0.25,) * 3)
    assert m.glossy_alpha == pytest.approx(0.25) and m.emission == pytest.approx((0, 3, 0))


def test_constant_input_nodes_are_followed(bpy_factory):
    def build(nodes, links):
        d = nodes.new("ShaderNodeBsdfDiffuse")
        rgb = nodes.new("ShaderNodeRGB")
        rgb.outputs[0].default_value = (0.1, 0.2, 0.3, 1)
        rr = nodes.new("NodeReroute")
        links.new(rgb.outputs[0], rr.inputs[0])
        links.new(rr.outputs[0], d.inputs["Color"])
        return d.outputs[0]
    m, w = _convert(node_material("Const", build))
    assert w == [] and m.diffuse == pytest.approx((0.1, 0.2, 0.3))


def test_linked_texture_input_warns_and_uses_default(bpy_factory):
    def build(nodes, links):
        d = shader(nodes, "ShaderNodeBsdfDiffuse", Color=(0.3, 0.3, 0.3, 1))
        tex = nodes.new("ShaderNodeTexChecker")
        tex.name = "My Checker"
        links.new(tex.outputs["Color"], d.inputs["Color"])
        return d.outputs[0]
    m, w = _convert(node_material("Textured", build))
    assert m.diffuse == pytest.approx((0.3, 0.3, 0.3))
    assert len(w) == 1 and "Textured" in w[0] and "My Checker" in w[0] and "Color" in w[0]


def test_unsupported_shader_warns_grey(scene):
    def build(nodes, links):
        t = nodes.new("ShaderNodeBsdfToon")
        t.name = "Toony"
        return t.outputs[0]
    obj = add_cube(scene)
    obj.data.materials.append(node_material("Cartoon", build))
    s, warnings = export()
    assert s.materials[0].diffuse == pytest.approx((0.8, 0.8, 0.8))
    assert any("Cartoon" in x and "Toony" in x for x in warnings)


def test_missing_material_and_slots(scene):
    obj = add_cube(scene)
    red = node_material("Red", lambda n, l: shader(n, "ShaderNodeBsdfDiffuse", Color=(1, 0, 0, 1)).outputs[0])
    obj.data.materials.append(None)
    obj.data.materials.append(red)
    mi = np.zeros(6, np.int32)
    mi[3:] = 1
    obj.data.polygons.foreach_set("material_index", mi)
    add_cube(scene, "Bare", location=(5, 0, 0))
    s, _ = export()
    names = [m.name for m in s.materials]
    cube = s.object_id == [o.name for o in s.objects].index("Cube")
    used = [names[i] for i in np.unique(s.material_id[cube])]
    assert sorted(used) == ["Default", "Red"]
    bare = s.object_id == [o.name for o in s.objects].index("Bare")
    assert {names[i] for i in s.material_id[bare]} == {"Default"}
    assert s.materials[names.index("Default")].diffuse == pytest.approx((0.8,) * 3)
    assert (s.material_id[cube] == names.index("Red")).sum() == 6  # 3 quads, 2 triangles each


# ---- lights -------------------------------------------------------------------------------------
def add_light(scene, kind, name, **props):
    data = bpy.data.lights.new(name, kind)
    for k, v in props.items():
        setattr(data, k, v)
    obj = bpy.data.objects.new(name, data)
    scene.collection.objects.link(obj)
    return obj


def test_each_light_type(scene):
    p = add_light(scene, "POINT", "P", energy=100.0, color=(1.0, 0.5, 0.25), shadow_soft_size=0.2,
                  use_soft_falloff=False)
    p.location = (1, 2, 3)
    sp = add_light(scene, "SPOT", "S", energy=50.0, spot_size=0.8, spot_blend=0.3, shadow_soft_size=0.0)
    sp.rotation_euler = (0.5, 0, 0)
    add_light(scene, "SUN", "Sun", energy=3.0, angle=0.1)
    a = add_light(scene, "AREA", "A", energy=20.0, shape="RECTANGLE", size=2.0, size_y=0.5, exposure=1.0)
    a.scale = (1.5, 2.0, 7.0)
    a.location = (0, 0, 4)
    s, warnings = export()
    assert warnings == []
    by = {lt.name: lt for lt in s.lights}
    assert by["P"].type == "POINT" and by["P"].color == pytest.approx((100, 50, 25))
    assert by["P"].radius == pytest.approx(0.2) and by["P"].soft_falloff is False
    assert np.allclose(by["P"].matrix[:3, 3], (1, 2, 3))
    assert by["S"].spot_size == pytest.approx(0.8) and by["S"].spot_blend == pytest.approx(0.3)
    assert by["S"].soft_falloff is True  # Blender's default for new lights
    assert np.allclose(by["S"].matrix[:3, 2], (0, -math.sin(0.5), math.cos(0.5)), atol=1e-6)
    assert by["Sun"].angle == pytest.approx(0.1) and by["Sun"].color == pytest.approx((3, 3, 3))
    ar = by["A"]
    assert ar.shape == "RECTANGLE" and ar.size_x == pytest.approx(3.0) and ar.size_y == pytest.approx(1.0)
    assert ar.color == pytest.approx((40, 40, 40))  # × 2^exposure
    assert np.allclose(np.linalg.norm(ar.matrix[:3, :3], axis=0), 1.0)  # scale removed
    assert s.validate() == []
    assert not any(lt.visible_camera for lt in s.lights)  # Blender's default for light objects
    a.visible_camera = True
    a.visible_glossy = False
    s, warnings = export()
    assert {lt.name: lt.visible_camera for lt in s.lights}["A"] is True
    assert len(warnings) == 1 and "'A'" in warnings[0] and "glossy" in warnings[0]


def test_area_light_square_and_unnormalized(scene):
    a = add_light(scene, "AREA", "Sq", energy=10.0, shape="DISK", size=2.0, size_y=9.0)
    a.scale = (2.0, 1.0, 1.0)
    a.data.normalize = False
    s, _ = export()
    lt = s.lights[0]
    assert (lt.size_x, lt.size_y) == pytest.approx((4.0, 2.0))  # DISK ignores size_y
    assert lt.color == pytest.approx((10.0 * 4.0 * 2.0 * math.pi / 4,) * 3)  # power × area


# ---- world --------------------------------------------------------------------------------------
def test_world(scene):
    s, _ = export()
    assert s.world == (0.0, 0.0, 0.0)  # factory empty scene: no world
    world = bpy.data.worlds.new("W")
    world.use_nodes = True
    bg = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    bg.inputs["Color"].default_value = (0.5, 0.25, 1.0, 1.0)
    bg.inputs["Strength"].default_value = 2.0
    scene.world = world
    s, w = export()
    assert s.world == pytest.approx((1.0, 0.5, 2.0)) and w == []
    sky = world.node_tree.nodes.new("ShaderNodeTexSky")
    world.node_tree.links.new(sky.outputs[0], bg.inputs["Color"])
    s, w = export()
    assert s.world == pytest.approx((1.0, 0.5, 2.0)) and len(w) == 1 and "Sky" in w[0]


# ---- speed --------------------------------------------------------------------------------------
def test_export_speed(scene):
    """~260k triangles (a 256×128 sphere, Array ×2) export well under a second; 1M took ~0.6 s."""
    obj = add_uv_sphere(scene, segments=256, rings=128)
    mod = obj.modifiers.new("Array", "ARRAY")
    mod.count = 2
    dg = bpy.context.evaluated_depsgraph_get()
    export_scene(dg)  # first call: Blender computes the triangulation and corner normals
    t0 = time.perf_counter()
    s, _ = export_scene(dg)
    dt = time.perf_counter() - t0
    assert s.triangle_count == 2 * 256 * 2 * 127
    assert dt < 1.5, f"exporting {s.triangle_count} triangles took {dt:.2f} s"


# ---- properties (scene.gistyle, obj.gistyle, the ramp API) ---------------------------------------
def test_scene_props_follow_the_settings_table(gistyle_props):
    from native import settings as ns
    props = bpy.context.scene.gistyle
    for spec in ns.SPECS:
        assert getattr(props, spec.name) == pytest.approx(spec.default), spec.name
        rna = props.bl_rna.properties[spec.name]
        assert rna.description == spec.description
        if spec.options():
            assert tuple(rna.enum_items.keys()) == spec.options()
        elif spec.min is not None:
            assert rna.hard_min == pytest.approx(spec.min) and rna.hard_max == pytest.approx(spec.max)
    assert [i.name for i in props.bl_rna.properties["method"].enum_items] == [m.label for m in ns.methods.all_methods()]
    assert gistyle_props.settings_from_scene(bpy.context.scene) == ns.Settings().validated()
    props.method, props.samples, props.ftv_alpha = "FTV", 0, 0.5  # samples clamps to its minimum 1
    got = gistyle_props.settings_from_scene(bpy.context.scene)
    assert (got.method, got.samples, got.ftv_alpha) == ("FTV", 1, 0.5)


def test_object_props_defaults(gistyle_props, scene):
    g = add_cube(scene).gistyle
    assert (g.remap, g.y_min, g.y_max, g.w_min, g.ramp) == (False, 0.0, 1.0, 0.0, None)
    rna = g.bl_rna.properties
    assert "Eq. 2" in rna["y_min"].description and "Eq. 2" in rna["y_max"].description
    assert "Eq. 1" in rna["w_min"].description


def test_ramp_api(gistyle_props, scene):
    obj = add_cube(scene)
    table, lookup = gistyle_props.ramp_table(obj, 5)  # no ramp yet: black -> white, nothing created
    assert obj.gistyle.ramp is None and lookup == "LINEAR"
    assert np.allclose(table, np.linspace(0, 1, 5)[:, None] * np.ones(3))
    ramp = gistyle_props.ensure_ramp(obj)
    assert [tuple(e.color)[:3] for e in ramp.elements] == [(0, 0, 0), (1, 1, 1)]
    gistyle_props.set_ramp(obj, [(1.0, (1, 0, 0)), (0.0, (0, 0, 1, 1)), (0.5, (0, 1, 0))])
    table, lookup = gistyle_props.ramp_table(obj, 5)  # u = 0, .25, .5, .75, 1
    assert lookup == "LINEAR" and table.dtype == np.float32 and table.shape == (5, 3)
    assert np.allclose(table, [[0, 0, 1], [0, .5, .5], [0, 1, 0], [.5, .5, 0], [1, 0, 0]], atol=1e-6)
    gistyle_props.set_ramp(obj, [(0.0, (0.2, 0.2, 0.2)), (0.5, (0.9, 0.8, 0.7))], interpolation="CONSTANT")
    table, lookup = gistyle_props.ramp_table(obj, 256)
    assert lookup == "CONSTANT" and len(obj.gistyle.ramp.color_ramp.elements) == 2
    assert np.allclose(table[:127], 0.2) and np.allclose(table[129:], (0.9, 0.8, 0.7))
    for bad in ([], [(1.5, (1, 1, 1))], [(0.5, (1, 1))]):
        with pytest.raises(ValueError):
            gistyle_props.set_ramp(obj, bad)
    with pytest.raises(ValueError):
        gistyle_props.set_ramp(obj, [(0, (1, 1, 1))], interpolation="SMOOTH")


def test_ramp_survives_duplicate_copy_and_reload(gistyle_props, scene, tmp_path):
    obj = add_cube(scene)
    obj.gistyle.remap = True
    gistyle_props.set_ramp(obj, [(0.0, (0, 0, 1)), (1.0, (1, 0, 0))])
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    bpy.ops.object.duplicate()
    dup = bpy.context.view_layer.objects.active
    assert dup is not obj and dup.gistyle.remap
    assert dup.gistyle.ramp is not None and dup.gistyle.ramp != obj.gistyle.ramp  # its own ramp
    assert np.allclose(gistyle_props.ramp_table(dup, 8)[0], gistyle_props.ramp_table(obj, 8)[0])
    gistyle_props.set_ramp(dup, [(0.0, (0, 1, 0))])
    assert np.allclose(gistyle_props.ramp_table(obj, 3)[0][0], (0, 0, 1))  # original unchanged
    copy = obj.copy()  # a script copy shares the texture until it is edited through the API
    scene.collection.objects.link(copy)
    gistyle_props.set_ramp(copy, [(0.0, (1, 1, 0))])
    assert copy.gistyle.ramp != obj.gistyle.ramp
    assert np.allclose(gistyle_props.ramp_table(obj, 3)[0][0], (0, 0, 1))
    path = str(tmp_path / "ramps.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=path)
    got = {o.name: gistyle_props.ramp_table(o, 3)[0][0] for o in bpy.data.objects if o.type == "MESH"}
    assert np.allclose(got["Cube"], (0, 0, 1)) and np.allclose(got["Cube.001"], (0, 1, 0))
    assert bpy.data.objects["Cube"].gistyle.remap


def test_unregister_removes_everything(gistyle_props):
    gistyle_props.unregister()
    assert not hasattr(bpy.types.Scene, "gistyle") and not hasattr(bpy.types.Object, "gistyle")
    assert not gistyle_props.GISTYLE_ObjectProps.is_registered
    assert gistyle_props._unshare_after_duplicate not in bpy.app.handlers.depsgraph_update_post
    gistyle_props.register()  # registering again works (the fixture unregisters at teardown)
    assert hasattr(bpy.types.Object, "gistyle")


@pytest.mark.parametrize("blender_name", blenders.NAMES)
def test_objects_without_material_get_cycles_default_surface(blender_name):
    """An object without a material renders as Cycles renders it in each Blender line: a grey 0.8
    diffuse in 4.5, a new Principled BSDF from 5.0 on (material.default_material; measured: a bare
    plane under a sun in Cycles 5.0.1, 5.1.2 and 5.2.3 gives the image of a new Principled BSDF, in
    4.5.17 that of a 0.8 Diffuse BSDF). The script exports both surfaces with that Blender; in 5.2
    also a Principled with Thin Wall on, which renders without it and says so."""
    b = blenders.get(blender_name)
    proc = subprocess.run([b.python, os.path.join(HERE, "bpy_scripts", "default_surface.py")], cwd=ROOT,
                          capture_output=True, text=True, timeout=600, env=blenders.clean_env())
    assert proc.returncode == 0, proc.stderr[-2000:]
    line = next(s for s in proc.stdout.splitlines() if s.startswith("DEFAULT_SURFACE "))
    got = json.loads(line[len("DEFAULT_SURFACE "):])
    mats = got["materials"]
    bare, principled = mats.pop("Default"), mats.pop("NewPrincipled")
    if tuple(got["version"]) >= (5, 2, 0):      # Principled's Thin Wall (5.2) is not rendered: said
        thin = mats.pop("ThinWall")
        assert got["warnings"] == ["material 'ThinWall', node 'Principled BSDF': thin wall (Blender 5.2) "
                                   "is not supported and ignored"]
        thin.pop("name"), principled.pop("name")
        assert thin == principled
        principled["name"] = "NewPrincipled"
    else:
        assert got["warnings"] == []
    assert not mats
    if tuple(got["version"]) < (5, 0, 0):
        assert bare["diffuse"] == pytest.approx([0.8, 0.8, 0.8]) and bare["glossy"] == [0.0, 0.0, 0.0]
        assert principled["glossy"] == pytest.approx([1.0, 1.0, 1.0])
    else:
        bare.pop("name"), principled.pop("name")
        assert bare == principled
