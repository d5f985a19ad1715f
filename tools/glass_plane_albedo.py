"""Cycles' directional albedo of a rough Glass BSDF: a plane (roughness R, IOR 1.5) under a white
world, max bounces 0, seen at cos θ = μ from above (outside) and from below (inside: IOR 1/1.5),
with GGX and Multiscatter GGX. Prints one line GLASSPLANE {"out|in μ": [GGX, Multiscatter,
GGX / Multiscatter = the E Cycles' compensation divides by]}.

    .venv/bin/python tools/glass_plane_albedo.py 0.75 0.3 0.6 0.9     (docs/materials.md)
"""
import json, os, sys
import bpy, mathutils, numpy as np

def measure(mu, rough, dist, inside, spp=2048):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    w = bpy.data.worlds.new("W"); sc.world = w; w.use_nodes = True
    w.node_tree.nodes["Background"].inputs["Color"].default_value = (1, 1, 1, 1)
    bpy.ops.mesh.primitive_plane_add(size=2000)
    p = bpy.context.object
    m = bpy.data.materials.new("M"); m.use_nodes = True
    nt = m.node_tree
    for n in list(nt.nodes):
        if n.type != "OUTPUT_MATERIAL": nt.nodes.remove(n)
    g = nt.nodes.new("ShaderNodeBsdfGlass"); g.distribution = dist
    g.inputs["Roughness"].default_value = rough; g.inputs["IOR"].default_value = 1.5
    nt.links.new(g.outputs[0], nt.nodes["Material Output"].inputs["Surface"])
    p.data.materials.append(m)
    cam = bpy.data.objects.new("C", bpy.data.cameras.new("C")); sc.collection.objects.link(cam); sc.camera = cam
    cam.data.type = "ORTHO"; cam.data.ortho_scale = 0.01
    th = np.arccos(mu); s = -1.0 if inside else 1.0
    cam.location = (0, -np.sin(th) * 5, s * np.cos(th) * 5)
    cam.rotation_euler = (mathutils.Vector((0, 0, 0)) - cam.location).to_track_quat("-Z", "Y").to_euler()
    sc.render.resolution_x = sc.render.resolution_y = 8
    c = sc.cycles; sc.render.engine = "CYCLES"; c.samples, c.seed = spp, 1
    c.use_denoising = c.use_adaptive_sampling = False
    c.max_bounces = 0; c.sample_clamp_indirect = c.sample_clamp_direct = 0; c.blur_glossy = 0.0
    sc.render.threads_mode, sc.render.threads = "FIXED", 2
    sc.render.image_settings.file_format = "OPEN_EXR"
    out = f"/tmp/gistyle_gp_{os.getpid()}.exr"; sc.render.filepath = out
    bpy.ops.render.render(write_still=True)
    import OpenImageIO as oiio
    v = float(oiio.ImageBuf(out).get_pixels(oiio.FLOAT)[..., 0].mean()); os.remove(out)
    return v

if __name__ == "__main__":
    rough = float(sys.argv[1])
    res = {}
    for inside in (False, True):
        for mu in map(float, sys.argv[2:]):
            a, b = measure(mu, rough, "GGX", inside), measure(mu, rough, "MULTI_GGX", inside)
            res[f"{'in' if inside else 'out'} {mu}"] = [a, b, a / b]
    print("GLASSPLANE " + json.dumps(res), flush=True)
    os._exit(0)
