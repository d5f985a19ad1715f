"""Measure Cycles' Principled layering with bpy: prints one JSON line {mu: [spec_albedo, diffuse_loss]}.

A Principled plane (roughness R, IOR 1.5, plain GGX or, with --multiscatter, Multiscatter GGX) under a white world, seen by an
orthographic camera at cos θ = μ, max bounces 0: the pixel value is the BSDF's directional albedo.
Base colour 0 gives the specular lobe's albedo S(μ); base colour 1 gives S(μ) + 1 − A(μ), so the
diffuse layer's loss is A(μ) = 1 + S(μ) − value.
Usage: python principled_albedo.py [--multiscatter] R MU1 MU2 ...
"""
import json
import os
import sys

import bpy
import mathutils
import numpy as np


def measure(base, mu, rough, spp=4096, distribution="GGX"):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    w = bpy.data.worlds.new("W")
    sc.world = w
    w.use_nodes = True
    w.node_tree.nodes["Background"].inputs["Color"].default_value = (1, 1, 1, 1)
    bpy.ops.mesh.primitive_plane_add(size=2000)
    p = bpy.context.object
    m = bpy.data.materials.new("M")
    m.use_nodes = True
    b = m.node_tree.nodes["Principled BSDF"]
    b.distribution = distribution
    b.inputs["Base Color"].default_value = (base, base, base, 1)
    b.inputs["Roughness"].default_value = rough
    b.inputs["IOR"].default_value = 1.5
    p.data.materials.append(m)
    cam = bpy.data.objects.new("C", bpy.data.cameras.new("C"))
    sc.collection.objects.link(cam)
    sc.camera = cam
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 0.01
    th = np.arccos(mu)
    cam.location = (0, -np.sin(th) * 5, np.cos(th) * 5)
    cam.rotation_euler = (mathutils.Vector((0, 0, 0)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    sc.render.resolution_x = sc.render.resolution_y = 8
    c = sc.cycles
    sc.render.engine = "CYCLES"
    c.samples, c.seed = spp, 1
    c.use_denoising = c.use_adaptive_sampling = False
    c.max_bounces = 0
    c.sample_clamp_indirect = c.sample_clamp_direct = 0
    sc.render.threads_mode, sc.render.threads = "FIXED", 2
    sc.render.image_settings.file_format = "OPEN_EXR"
    out = f"/tmp/gistyle_albedo_{os.getpid()}.exr"
    sc.render.filepath = out
    bpy.ops.render.render(write_still=True)
    import OpenImageIO as oiio
    v = float(oiio.ImageBuf(out).get_pixels(oiio.FLOAT)[..., 0].mean())
    os.remove(out)
    return v


args = sys.argv[1:]
dist = "GGX"
if args and args[0] == "--multiscatter":
    dist, args = "MULTI_GGX", args[1:]
rough = float(args[0])
res = {}
for mu in map(float, args[1:]):
    s = measure(0.0, mu, rough, distribution=dist)
    res[mu] = [s, 1.0 + s - measure(1.0, mu, rough, distribution=dist)]
print("ALBEDO " + json.dumps(res), flush=True)
os._exit(0)
