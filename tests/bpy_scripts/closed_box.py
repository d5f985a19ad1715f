"""Write the closed box of issue 14 as a .blend: six diffuse walls (albedo 0.7) around the camera, a
disk area light under the ceiling, a sphere point light with soft falloff off, a GGX glossy sphere
and a smooth glass sphere.

    python closed_box.py OUT.blend [SPEC_JSON]

SPEC_JSON (optional) overrides: {"glossy": bool, "glass": bool, "point": bool, "area": bool,
"albedo": x, "size": [w, h]}: the parts can be left out one at a time to find which one makes a
difference. Rendering settings are left to the caller (tests/cycles_ref.py, to_file).
"""
import json
import math
import os
import sys

import bpy


def diffuse(name, c):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    bsdf = m.node_tree.nodes["Principled BSDF"]
    m.node_tree.nodes.remove(bsdf)
    node = m.node_tree.nodes.new("ShaderNodeBsdfDiffuse")
    node.inputs["Color"].default_value = (c, c, c, 1.0)
    m.node_tree.links.new(node.outputs[0], m.node_tree.nodes["Material Output"].inputs["Surface"])
    return m


def node_material(name, kind, **inputs):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    nt = m.node_tree
    nt.nodes.remove(nt.nodes["Principled BSDF"])
    node = nt.nodes.new(kind)
    for k, v in inputs.items():
        if k == "distribution":
            node.distribution = v
        else:
            node.inputs[k].default_value = v
    nt.links.new(node.outputs[0], nt.nodes["Material Output"].inputs["Surface"])
    return m


def main(out, spec):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    w = bpy.data.worlds.new("World")
    sc.world = w
    w.use_nodes = True
    w.node_tree.nodes["Background"].inputs["Color"].default_value = (0, 0, 0, 1)
    # The box: a cube of side 4 (x, y in [-2, 2], z in [0, 4]) with its normals inward.
    bpy.ops.mesh.primitive_cube_add(size=4.0, location=(0.0, 0.0, 2.0))
    box = bpy.context.object
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.flip_normals()
    bpy.ops.object.mode_set(mode="OBJECT")
    box.data.materials.append(diffuse("Walls", spec.get("albedo", 0.7)))
    if spec.get("glossy", True):
        bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=0.7, location=(-0.8, 0.6, 0.7))
        bpy.ops.object.shade_smooth()
        bpy.context.object.data.materials.append(
            node_material("Glossy", "ShaderNodeBsdfGlossy", distribution="GGX", Roughness=0.3,
                          Color=(0.9, 0.9, 0.9, 1.0)))
    if spec.get("glass", True):
        bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=0.6, location=(0.9, -0.2, 0.6))
        bpy.ops.object.shade_smooth()
        bpy.context.object.data.materials.append(
            node_material("Glass", "ShaderNodeBsdfGlass", distribution="GGX", Roughness=0.0, IOR=1.5))
    if spec.get("area", True):
        data = bpy.data.lights.new("Disk", "AREA")
        data.shape, data.size, data.energy = "DISK", 1.2, 150.0
        ob = bpy.data.objects.new("Disk", data)
        ob.location = (0.0, 0.0, 3.95)           # emits along local −Z: down
        sc.collection.objects.link(ob)
    if spec.get("point", True):
        data = bpy.data.lights.new("Bulb", "POINT")
        data.energy, data.shadow_soft_size, data.use_soft_falloff = 60.0, 0.15, False
        ob = bpy.data.objects.new("Bulb", data)
        ob.location = (1.2, 1.2, 2.8)
        sc.collection.objects.link(ob)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    cam.data.lens = 18.0
    sc.collection.objects.link(cam)
    sc.camera = cam
    cam.location = (0.0, -1.9, 2.0)
    cam.rotation_euler = (math.radians(85.0), 0.0, 0.0)
    sc.render.resolution_x, sc.render.resolution_y = spec.get("size", [32, 32])
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(out))


main(sys.argv[1], json.loads(sys.argv[2]) if len(sys.argv) > 2 else {})
sys.stdout.flush()
os._exit(0)
