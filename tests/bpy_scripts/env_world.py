"""Write a .blend lit only by an HDR environment, for PT against Cycles (tests/test_envmap.py).

    python env_world.py OUT.blend WIDTH HEIGHT

The environment is a synthetic W_ENV × H_ENV equirectangular float image written with
OpenImageIO (a sky gradient, a dim ground and a small bright sun, values rounded to half floats
so that both renderers read exactly the same numbers), loaded and packed into the file. The
world: Texture Coordinate Generated → Mapping (rotation 37° about Z, off the image's pixel
grid) → Environment Texture (Linear) → Mix (0.25 toward a warm grey) → Background (Strength 1.5). The scene: a grey diffuse floor, a diffuse sphere and a rough
metallic sphere, a perspective camera that sees the sky above the horizon.
"""
import math
import os
import sys
import tempfile

import bpy
import numpy as np
import OpenImageIO as oiio

W_ENV, H_ENV = 64, 32


def sky_pixels():
    """(H_ENV, W_ENV, 3) float32, row 0 the TOP of the image (OpenImageIO's order)."""
    v = 1.0 - (np.arange(H_ENV) + 0.5) / H_ENV                # Blender's v: 1 at the top row
    u = (np.arange(W_ENV) + 0.5) / W_ENV
    uu, vv = np.meshgrid(u, v)
    elev = (vv - 0.5) * np.pi
    sky = np.where(elev[..., None] > 0, np.array([0.25, 0.45, 0.9]) * (0.4 + 0.6 * np.cos(elev)[..., None]),
                   np.array([0.12, 0.1, 0.08]))
    d2 = ((uu - 0.3) * W_ENV) ** 2 + ((vv - 0.78) * H_ENV) ** 2
    sun = 400.0 * np.exp(-d2 / 2.0)[..., None] * np.array([1.0, 0.9, 0.75])
    return (sky + sun).astype(np.float16).astype(np.float32)


def main(out, width, height):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    path = os.path.join(tempfile.mkdtemp(), "sky.exr")
    px = sky_pixels()
    o = oiio.ImageOutput.create(path)
    o.open(path, oiio.ImageSpec(W_ENV, H_ENV, 3, "float"))
    o.write_image(px)
    o.close()
    img = bpy.data.images.load(path)
    img.pack()
    img.filepath = "//sky.exr"       # packed: the temporary path would change the file's bytes (Cycles' cache key)
    w = bpy.data.worlds.new("World")
    sc.world = w
    w.use_nodes = True
    nt = w.node_tree
    bg = nt.nodes["Background"]
    tc = nt.nodes.new("ShaderNodeTexCoord")
    mp = nt.nodes.new("ShaderNodeMapping")
    mp.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(37.0))
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image, env.interpolation = img, "Linear"
    mix = nt.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.inputs["Factor"].default_value = 0.25
    mix.inputs["B"].default_value = (0.5, 0.4, 0.3, 1.0)
    nt.links.new(tc.outputs["Generated"], mp.inputs["Vector"])
    nt.links.new(mp.outputs["Vector"], env.inputs["Vector"])
    nt.links.new(env.outputs["Color"], mix.inputs["A"])
    nt.links.new(mix.outputs["Result"], bg.inputs["Color"])
    bg.inputs["Strength"].default_value = 1.5

    bpy.ops.mesh.primitive_plane_add(size=8.0)
    floor = bpy.data.materials.new("floor")
    floor.use_nodes = True
    floor.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.5, 0.5, 0.5, 1)
    floor.node_tree.nodes["Principled BSDF"].inputs["Roughness"].default_value = 1.0
    bpy.context.object.data.materials.append(floor)
    for x, metal in ((-0.8, 0.0), (0.8, 1.0)):
        bpy.ops.mesh.primitive_uv_sphere_add(radius=0.7, location=(x, 0.0, 0.7), segments=32, ring_count=16)
        bpy.ops.object.shade_smooth()
        m = bpy.data.materials.new(f"sphere{int(metal)}")
        m.use_nodes = True
        b = m.node_tree.nodes["Principled BSDF"]
        b.inputs["Base Color"].default_value = (0.8, 0.6, 0.4, 1)
        b.inputs["Metallic"].default_value = metal
        b.inputs["Roughness"].default_value = 0.35
        bpy.context.object.data.materials.append(m)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    sc.collection.objects.link(cam)
    sc.camera = cam
    cam.location = (0.0, -5.0, 1.6)
    cam.rotation_euler = (math.radians(82), 0.0, 0.0)
    cam.data.lens = 30
    sc.render.resolution_x, sc.render.resolution_y = width, height
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(out))


main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))
sys.stdout.flush()
os._exit(0)
