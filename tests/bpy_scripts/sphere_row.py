"""Write a .blend of a row of smooth spheres, one material each, under a uniform world (no lights).

    python sphere_row.py OUT.blend SPEC_JSON [OUT2.blend SPEC2_JSON ...]   (one file per pair)

SPEC_JSON: {"world": [r, g, b], "sun": [strength, angle about x, angle about y, (angle)] (optional,
radians; the sun's Angle, its angular diameter, 0 when absent: a delta light), "spheres": [material, ...]}, a material being
{"node": "GLOSSY" | "GLASS" | "PRINCIPLED" | "DIFFUSE" | "SHEEN", "distribution": "MULTI_GGX" | "GGX", "color": [r, g, b],
"roughness": x, "ior": x, "metallic": x, "transmission": x, "specular_tint": [r, g, b], "diffuse_roughness": x,
"coat": [weight, roughness, IOR, [r, g, b] tint], "sheen": [weight, roughness, [r, g, b] tint],
"anisotropic": [amount, rotation] (Principled's Anisotropic, Anisotropic Rotation; Tangent unlinked),
"anisotropic_generated": [k0, k1] (Anisotropic = Generated z, Anisotropic Rotation = k0 + k1 ·
Generated x: a Texture Coordinate and a Separate XYZ drive them per hit),
"tangent_uv": true (a Tangent node, UV Map of the default UV map, into the Principled's Tangent),
"scale": [sx, sy, sz] (the sphere object's scale),
"coat_normal_map": [strength, [r, g, b]] (a tangent-space Normal Map of that constant colour, UV
map "", into Coat Normal)}
(absent keys: Blender's
defaults; for PRINCIPLED "color" is the Base Color). Sphere k (radius 1, 64 × 32 segments) sits at
x = 3 (k − (K − 1)/2); an orthographic camera looks down −y with ortho scale 3 K, so sphere k
covers the k-th square of a K : 1 image. Rendering settings are left to the caller
(tests/cycles_ref.py, gistyle_addon.export.to_file).
"""
import json
import os
import sys

import bpy


def material(spec, i):
    m = bpy.data.materials.new(f"M{i}")
    m.use_nodes = True
    nt = m.node_tree
    out = nt.nodes["Material Output"]
    for n in list(nt.nodes):
        if n != out:
            nt.nodes.remove(n)
    kind = spec["node"]
    node = nt.nodes.new({"GLOSSY": "ShaderNodeBsdfGlossy", "GLASS": "ShaderNodeBsdfGlass",
                         "PRINCIPLED": "ShaderNodeBsdfPrincipled", "DIFFUSE": "ShaderNodeBsdfDiffuse",
                         "SHEEN": "ShaderNodeBsdfSheen"}[kind])
    if "distribution" in spec:
        node.distribution = spec["distribution"]
    col = "Base Color" if kind == "PRINCIPLED" else "Color"
    if "color" in spec:
        node.inputs[col].default_value = (*spec["color"], 1.0)
    for key, name in (("roughness", "Roughness"), ("ior", "IOR"), ("metallic", "Metallic"),
                      ("diffuse_roughness", "Diffuse Roughness"), ("transmission", "Transmission Weight")):
        if key in spec:
            node.inputs[name].default_value = spec[key]
    if "coat" in spec:
        w, r, ior, tint = spec["coat"]
        node.inputs["Coat Weight"].default_value = w
        node.inputs["Coat Roughness"].default_value = r
        node.inputs["Coat IOR"].default_value = ior
        node.inputs["Coat Tint"].default_value = (*tint, 1.0)
    if "sheen" in spec:
        w, r, tint = spec["sheen"]
        node.inputs["Sheen Weight"].default_value = w
        node.inputs["Sheen Roughness"].default_value = r
        node.inputs["Sheen Tint"].default_value = (*tint, 1.0)
    if "anisotropic" in spec:
        node.inputs["Anisotropic"].default_value, node.inputs["Anisotropic Rotation"].default_value = spec["anisotropic"]
    if "anisotropic_generated" in spec:
        k0, k1 = spec["anisotropic_generated"]
        tc = nt.nodes.new("ShaderNodeTexCoord")
        sep = nt.nodes.new("ShaderNodeSeparateXYZ")
        nt.links.new(tc.outputs["Generated"], sep.inputs["Vector"])
        nt.links.new(sep.outputs["Z"], node.inputs["Anisotropic"])
        rot = nt.nodes.new("ShaderNodeMath")
        rot.operation = "MULTIPLY_ADD"
        nt.links.new(sep.outputs["X"], rot.inputs[0])
        rot.inputs[1].default_value, rot.inputs[2].default_value = k1, k0
        nt.links.new(rot.outputs["Value"], node.inputs["Anisotropic Rotation"])
    if spec.get("tangent_uv"):
        tn = nt.nodes.new("ShaderNodeTangent")
        tn.direction_type = "UV_MAP"
        tn.uv_map = "UVMap"
        nt.links.new(tn.outputs["Tangent"], node.inputs["Tangent"])
    if "coat_normal_map" in spec:
        strength, col = spec["coat_normal_map"]
        nm = nt.nodes.new("ShaderNodeNormalMap")
        nm.inputs["Strength"].default_value = strength
        nm.inputs["Color"].default_value = (*col, 1.0)
        nt.links.new(nm.outputs["Normal"], node.inputs["Coat Normal"])
    if "specular_tint" in spec:
        node.inputs["Specular Tint"].default_value = (*spec["specular_tint"], 1.0)
    nt.links.new(node.outputs[0], out.inputs["Surface"])
    return m


def main(out, spec):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    w = bpy.data.worlds.new("World")
    sc.world = w
    w.use_nodes = True
    w.node_tree.nodes["Background"].inputs["Color"].default_value = (*spec.get("world", (1, 1, 1)), 1.0)
    w.node_tree.nodes["Background"].inputs["Strength"].default_value = 1.0
    if "sun" in spec:
        strength, ax, ay, angle = (list(spec["sun"]) + [0.0])[:4]
        sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
        sun.data.energy = strength
        sun.data.angle = angle
        sun.rotation_euler = (ax, ay, 0.0)
        sc.collection.objects.link(sun)
    K = len(spec["spheres"])
    for i, s in enumerate(spec["spheres"]):
        bpy.ops.mesh.primitive_uv_sphere_add(segments=64, ring_count=32, radius=1.0,
                                             location=(3.0 * (i - (K - 1) / 2), 0.0, 0.0))
        ob = bpy.context.object
        if "scale" in s:
            ob.scale = s["scale"]
        bpy.ops.object.shade_smooth()
        ob.data.materials.append(material(s, i))
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    sc.collection.objects.link(cam)
    sc.camera = cam
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 3.0 * K
    cam.location = (0.0, -10.0, 0.0)
    cam.rotation_euler = (1.5707963267948966, 0.0, 0.0)
    sc.render.resolution_x, sc.render.resolution_y = 32 * K, 32
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(out))


for _out, _spec in zip(sys.argv[1::2], sys.argv[2::2]):
    main(_out, json.loads(_spec))
sys.stdout.flush()
os._exit(0)
