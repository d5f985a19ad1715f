"""Copy a .blend, adding a camera and a sun where it has none (the real-world files that come as
published, without them), for PT against Cycles.

    python frame_scene.py IN.blend OUT.blend

The camera (perspective, 50 mm, 16:9) looks at the centre of the bounding box of the scene's
visible meshes from the direction (1, −1.4, 0.8), at 0.6 of the distance at which the bounding
sphere fits the shorter side of the view; the sun (strength 3, angle 0.5°) shines from the camera's upper left.
A file with both is saved unchanged.
"""
import math
import sys

import bpy
from mathutils import Vector

src, dst = sys.argv[1], sys.argv[2]
bpy.ops.wm.open_mainfile(filepath=src)
sc = bpy.context.scene
if sc.camera is None or not any(o.type == "LIGHT" for o in sc.objects):
    dg = bpy.context.evaluated_depsgraph_get()
    pts = [inst.matrix_world @ Vector(c) for inst in dg.object_instances
           if inst.object.type == "MESH" for c in inst.object.bound_box]
    lo = Vector((min(p.x for p in pts), min(p.y for p in pts), min(p.z for p in pts)))
    hi = Vector((max(p.x for p in pts), max(p.y for p in pts), max(p.z for p in pts)))
    centre, radius = (lo + hi) / 2, max((hi - lo).length / 2, 1e-3)
    view = Vector((1.0, -1.4, 0.8)).normalized()
    if sc.camera is None:
        cam = bpy.data.objects.new("RW_Camera", bpy.data.cameras.new("RW_Camera"))
        cam.data.lens = 50.0
        half = math.atan(18.0 / cam.data.lens * 9 / 16)        # the shorter side: 36 mm sensor, 16:9
        cam.location = centre + view * (radius / math.sin(half) * 0.6)   # objects rarely fill their sphere
        cam.rotation_euler = (-view).to_track_quat("-Z", "Y").to_euler()
        sc.collection.objects.link(cam)
        sc.camera = cam
    if not any(o.type == "LIGHT" for o in sc.objects):
        sun = bpy.data.objects.new("RW_Sun", bpy.data.lights.new("RW_Sun", "SUN"))
        sun.data.energy, sun.data.angle = 3.0, math.radians(0.5)
        sun.rotation_euler = (-(view + Vector((-0.6, 0.0, 0.8)))).normalized().to_track_quat("-Z", "Y").to_euler()
        sc.collection.objects.link(sun)
sc.render.resolution_x, sc.render.resolution_y = 160, 90
bpy.ops.wm.save_as_mainfile(filepath=dst, compress=False)
