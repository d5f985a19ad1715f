"""Export, with this Python's Blender, a plane without a material and a plane with a new Principled
BSDF node (every input as Blender makes it), and where the node has Thin Wall (5.2) a third with it
on; print the exported materials and the warnings as one JSON line.

    python default_surface.py        (from the repository root)
"""
import dataclasses
import json
import os
import sys

import bpy

sys.path.insert(0, os.getcwd())
from gistyle_addon.export import export_scene  # noqa: E402

bpy.ops.wm.read_homefile(use_empty=True)
sc = bpy.context.scene
cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
sc.collection.objects.link(cam)
sc.camera = cam
cam.location = (0.0, 0.0, 5.0)
probe = bpy.data.materials.new("probe")
probe.use_nodes = True
thin_wall = "Thin Wall" in probe.node_tree.nodes.new("ShaderNodeBsdfPrincipled").inputs
bpy.data.materials.remove(probe)
for name, with_material in (("Bare", False), ("Principled", True)) + ((("Thin", True),) if thin_wall else ()):
    me = bpy.data.meshes.new(name)
    me.from_pydata([(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [], [(0, 1, 2, 3)])
    if with_material:
        mat = bpy.data.materials.new("ThinWall" if name == "Thin" else "NewPrincipled")
        mat.use_nodes = True
        nodes = mat.node_tree.nodes
        for n in list(nodes):
            if n.type != "OUTPUT_MATERIAL":
                nodes.remove(n)
        out = next(n for n in nodes if n.type == "OUTPUT_MATERIAL")
        bsdf = nodes.new("ShaderNodeBsdfPrincipled")
        if name == "Thin":
            bsdf.inputs["Thin Wall"].default_value = True
        mat.node_tree.links.new(bsdf.outputs[0], out.inputs["Surface"])
        me.materials.append(mat)
    sc.collection.objects.link(bpy.data.objects.new(name, me))
scene, warnings = export_scene(bpy.context.evaluated_depsgraph_get())
print("DEFAULT_SURFACE " + json.dumps({"version": list(bpy.app.version), "warnings": warnings,
                                       "materials": {m.name: dataclasses.asdict(m) for m in scene.materials}}))
