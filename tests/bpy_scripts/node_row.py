"""Write a .blend of a row of textured planes, one node setup each, for PT against Cycles.

    python node_row.py OUT.blend SPEC_JSON [OUT2.blend SPEC2_JSON ...]

(several rows in one process: one start of bpy.) SPEC_JSON: {"world": [r, g, b], "sun": strength (optional; a sun from the camera's upper left),
"planes": [recipe name, ...], "film_transparent": Film > Transparent (optional), "transparent_glass": its
Transparent Glass threshold (optional)}. Plane k (2 × 2, UVs 0..1, facing the camera) sits at
x = 2.2 (k − (K − 1)/2); an orthographic camera looks down +y with ortho scale 2.2 K, so plane k
covers the middle 2/2.2 of the k-th square of a K : 1 image. Images are made here from a fixed
seed and packed into the file (both renderers read the same pixels). The recipes (RECIPES) each
build one material from the nodes named in their docstring (and some, objects in front of the
plane: occluders of transparent shadows).
"""
import json
import math
import os
import random
import sys

import bpy


def _image(name, w, h, seed, alpha=False, noncolor=False, normal=False, float_buffer=False, save_to=None):
    rnd = random.Random(seed)
    img = bpy.data.images.new(name, w, h, alpha=alpha, float_buffer=float_buffer)
    if noncolor or normal:      # before the pixels: a colour-space change reloads a generated image
        img.colorspace_settings.name = "Non-Color"
    px = []
    for _ in range(w * h):
        if normal:
            x, y = rnd.uniform(-0.5, 0.5), rnd.uniform(-0.5, 0.5)
            z = math.sqrt(max(0.0, 1 - x * x - y * y))
            px += [0.5 + 0.5 * x, 0.5 + 0.5 * y, 0.5 + 0.5 * z, 1.0]
        else:
            px += [rnd.random(), rnd.random(), rnd.random(), rnd.uniform(0.2, 1.0) if alpha else 1.0]
    img.pixels = px
    img.file_format = "OPEN_EXR" if float_buffer else "PNG"
    if save_to:                 # an external file instead of packed pixels
        img.filepath_raw = save_to
        img.save()
    else:
        img.pack()
    return img


def _new(name):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    nt = m.node_tree
    bsdf = nt.nodes["Principled BSDF"]
    return m, nt, bsdf


def _tex(nt, img, interp="Linear", ext="REPEAT", vector=None):
    t = nt.nodes.new("ShaderNodeTexImage")
    t.image, t.interpolation, t.extension = img, interp, ext
    if vector is not None:
        nt.links.new(vector, t.inputs["Vector"])
    return t


def _mapping(nt, scale=(1, 1, 1), loc=(0, 0, 0), rot=(0, 0, 0)):
    tc = nt.nodes.new("ShaderNodeTexCoord")
    mp = nt.nodes.new("ShaderNodeMapping")
    mp.inputs["Scale"].default_value = scale
    mp.inputs["Location"].default_value = loc
    mp.inputs["Rotation"].default_value = rot
    nt.links.new(tc.outputs["UV"], mp.inputs["Vector"])
    return mp.outputs["Vector"]


def image_linear_repeat():
    """Image Texture (Linear, Repeat), Texture Coordinate UV, Mapping (scale 2, rotation)."""
    m, nt, b = _new("image_linear_repeat")
    t = _tex(nt, _image("lin", 6, 5, 1), "Linear", "REPEAT", _mapping(nt, (2, 1.5, 1), (0.1, 0.2, 0), (0, 0, 0.3)))
    nt.links.new(t.outputs["Color"], b.inputs["Base Color"])
    return m


def image_closest_extend():
    """Image Texture (Closest, Extend) through a Mapping that overshoots the image; UV Map node."""
    m, nt, b = _new("image_closest_extend")
    uv = nt.nodes.new("ShaderNodeUVMap")
    mp = nt.nodes.new("ShaderNodeMapping")
    mp.inputs["Scale"].default_value = (1.6, 1.6, 1)
    mp.inputs["Location"].default_value = (-0.3, -0.3, 0)
    nt.links.new(uv.outputs["UV"], mp.inputs["Vector"])
    t = _tex(nt, _image("clo", 5, 4, 2), "Closest", "EXTEND", mp.outputs["Vector"])
    nt.links.new(t.outputs["Color"], b.inputs["Base Color"])
    return m


def image_cubic_mirror():
    """Image Texture (Cubic, Mirror), float image (half storage)."""
    m, nt, b = _new("image_cubic_mirror")
    t = _tex(nt, _image("cub", 5, 5, 3, float_buffer=True), "Cubic", "MIRROR", _mapping(nt, (2.5, 2.5, 1)))
    nt.links.new(t.outputs["Color"], b.inputs["Base Color"])
    return m


def image_clip_alpha():
    """Image Texture (Linear, Clip) with its Alpha into Principled Alpha (stochastic transparency)."""
    m, nt, b = _new("image_clip_alpha")
    t = _tex(nt, _image("alp", 4, 4, 4, alpha=True), "Linear", "CLIP", _mapping(nt, (1.3, 1.3, 1), (-0.15, -0.15, 0)))
    nt.links.new(t.outputs["Color"], b.inputs["Base Color"])
    nt.links.new(t.outputs["Alpha"], b.inputs["Alpha"])
    return m


def checker_mix_math():
    """Checker (Generated), Mix (colour, Multiply), Math (Multiply Add), Separate Color, Value."""
    m, nt, b = _new("checker_mix_math")
    ch = nt.nodes.new("ShaderNodeTexChecker")
    ch.inputs["Scale"].default_value = 3.0
    ch.inputs["Color1"].default_value = (0.9, 0.3, 0.1, 1)
    ch.inputs["Color2"].default_value = (0.1, 0.4, 0.8, 1)
    t = _tex(nt, _image("mm", 4, 4, 5), "Linear", "REPEAT")
    sep = nt.nodes.new("ShaderNodeSeparateColor")
    nt.links.new(t.outputs["Color"], sep.inputs["Color"])
    ma = nt.nodes.new("ShaderNodeMath")
    ma.operation = "MULTIPLY_ADD"
    ma.use_clamp = True
    nt.links.new(sep.outputs[0], ma.inputs[0])
    ma.inputs[1].default_value = 1.5
    ma.inputs[2].default_value = -0.2
    mix = nt.nodes.new("ShaderNodeMix")
    mix.data_type, mix.blend_type = "RGBA", "MULTIPLY"
    nt.links.new(ma.outputs[0], mix.inputs["Factor"])
    nt.links.new(ch.outputs["Color"], mix.inputs["A"])
    nt.links.new(t.outputs["Color"], mix.inputs["B"])
    nt.links.new(mix.outputs["Result"], b.inputs["Base Color"])
    return m


def colour_ops():
    """Hue/Saturation/Value, Bright/Contrast, Invert, Gamma, Color Ramp, RGB Curves, Combine Color (HSV)."""
    m, nt, b = _new("colour_ops")
    t = _tex(nt, _image("co", 4, 4, 6), "Linear", "REPEAT")
    hsv = nt.nodes.new("ShaderNodeHueSaturation")
    hsv.inputs["Hue"].default_value, hsv.inputs["Saturation"].default_value = 0.6, 1.3
    nt.links.new(t.outputs["Color"], hsv.inputs["Color"])
    bc = nt.nodes.new("ShaderNodeBrightContrast")
    bc.inputs["Bright"].default_value, bc.inputs["Contrast"].default_value = 0.05, 0.3
    nt.links.new(hsv.outputs["Color"], bc.inputs["Color"])
    inv = nt.nodes.new("ShaderNodeInvert")
    inv.inputs["Fac"].default_value = 0.3
    nt.links.new(bc.outputs["Color"], inv.inputs["Color"])
    gam = nt.nodes.new("ShaderNodeGamma")
    gam.inputs["Gamma"].default_value = 1.7
    nt.links.new(inv.outputs["Color"], gam.inputs["Color"])
    cur = nt.nodes.new("ShaderNodeRGBCurve")
    pt = cur.mapping.curves[3].points
    pt[0].location, pt[1].location = (0.0, 0.1), (1.0, 0.9)
    cur.mapping.curves[3].points.new(0.5, 0.7)
    cur.mapping.update()
    nt.links.new(gam.outputs["Color"], cur.inputs["Color"])
    ramp = nt.nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.elements[0].color = (0.2, 0.0, 0.4, 1)
    ramp.color_ramp.elements[1].color = (1.0, 0.9, 0.3, 1)
    bw = nt.nodes.new("ShaderNodeRGBToBW")
    nt.links.new(t.outputs["Color"], bw.inputs["Color"])
    nt.links.new(bw.outputs["Val"], ramp.inputs["Fac"])
    mix = nt.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.inputs["Factor"].default_value = 0.5
    nt.links.new(cur.outputs["Color"], mix.inputs["A"])
    nt.links.new(ramp.outputs["Color"], mix.inputs["B"])
    nt.links.new(mix.outputs["Result"], b.inputs["Base Color"])
    return m


def vertex_colour_group():
    """Color Attribute (corner domain) through a node group (nested, with a default) and Reroute."""
    m, nt, b = _new("vertex_colour_group")
    inner = bpy.data.node_groups.new("Inner", "ShaderNodeTree")
    inner.interface.new_socket("Col", in_out="INPUT", socket_type="NodeSocketColor")
    s = inner.interface.new_socket("Gain", in_out="INPUT", socket_type="NodeSocketFloat")
    s.default_value = 0.7
    inner.interface.new_socket("Out", in_out="OUTPUT", socket_type="NodeSocketColor")
    gi, go = inner.nodes.new("NodeGroupInput"), inner.nodes.new("NodeGroupOutput")
    mx = inner.nodes.new("ShaderNodeMix")
    mx.data_type, mx.blend_type = "RGBA", "SCREEN"
    inner.links.new(gi.outputs["Gain"], mx.inputs["Factor"])
    inner.links.new(gi.outputs["Col"], mx.inputs["A"])
    mx.inputs["B"].default_value = (0.2, 0.3, 0.1, 1)
    inner.links.new(mx.outputs["Result"], go.inputs["Out"])
    outer = bpy.data.node_groups.new("Outer", "ShaderNodeTree")
    outer.interface.new_socket("Col", in_out="INPUT", socket_type="NodeSocketColor")
    outer.interface.new_socket("Out", in_out="OUTPUT", socket_type="NodeSocketColor")
    gi2, go2 = outer.nodes.new("NodeGroupInput"), outer.nodes.new("NodeGroupOutput")
    g = outer.nodes.new("ShaderNodeGroup")
    g.node_tree = inner
    outer.links.new(gi2.outputs["Col"], g.inputs["Col"])
    outer.links.new(g.outputs["Out"], go2.inputs["Out"])
    ca = nt.nodes.new("ShaderNodeVertexColor")
    ca.layer_name = "Col"
    rr = nt.nodes.new("NodeReroute")
    nt.links.new(ca.outputs["Color"], rr.inputs[0])
    go_ = nt.nodes.new("ShaderNodeGroup")
    go_.node_tree = outer
    nt.links.new(rr.outputs[0], go_.inputs["Col"])
    nt.links.new(go_.outputs["Out"], b.inputs["Base Color"])
    return m


def normal_map_metal_rough():
    """Normal Map (tangent space, MikkTSpace) and glTF metallic/roughness (Separate Color of an
    image into Metallic and Roughness), on a plane scaled non-uniformly and mirrored (object scale
    (−1, 1.6, 0.5): Cycles combines the map in object space, then turns it by the normal matrix)."""
    m, nt, b = _new("normal_map_metal_rough")
    nm_img = _image("nrm", 4, 4, 7, normal=True)
    t = _tex(nt, nm_img, "Linear", "REPEAT")
    nm = nt.nodes.new("ShaderNodeNormalMap")
    nm.inputs["Strength"].default_value = 0.8
    nt.links.new(t.outputs["Color"], nm.inputs["Color"])
    nt.links.new(nm.outputs["Normal"], b.inputs["Normal"])
    mr = _tex(nt, _image("mr", 3, 3, 8, noncolor=True), "Closest", "REPEAT")
    sep = nt.nodes.new("ShaderNodeSeparateColor")
    nt.links.new(mr.outputs["Color"], sep.inputs["Color"])
    nt.links.new(sep.outputs["Blue"], b.inputs["Metallic"])
    nt.links.new(sep.outputs["Green"], b.inputs["Roughness"])
    b.inputs["Base Color"].default_value = (0.8, 0.5, 0.3, 1)
    return m, lambda ob: setattr(ob, "scale", (-1.0, 1.6, 0.5))


def normal_map_object():
    """Normal Map in Object space (the plane's object frame is rotated from the world's), strength 0.8."""
    m, nt, b = _new("normal_map_object")
    t = _tex(nt, _image("nrm_obj", 4, 4, 13, normal=True), "Linear", "REPEAT")
    no = nt.nodes.new("ShaderNodeNormalMap")
    no.space = "OBJECT"
    no.inputs["Strength"].default_value = 0.8
    nt.links.new(t.outputs["Color"], no.inputs["Color"])
    nt.links.new(no.outputs["Normal"], b.inputs["Normal"])
    b.inputs["Base Color"].default_value = (0.7, 0.6, 0.4, 1)
    b.inputs["Roughness"].default_value = 0.3
    return m


def normal_inward():
    """A Principled BSDF's Normal, world space: on the left half (UV x < 0.5) (0.2, 0.8, 0),
    pointing into the plane (which faces −y, the camera), on the right half the plane's own
    (0, −1, 0) (Texture Coordinate, Separate XYZ, Math Greater Than, Mix in vector mode)."""
    m, nt, b = _new("normal_inward")
    b.inputs["Base Color"].default_value = (0.7, 0.6, 0.4, 1)
    tc = nt.nodes.new("ShaderNodeTexCoord")
    sx = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(tc.outputs["UV"], sx.inputs["Vector"])
    gt = nt.nodes.new("ShaderNodeMath")
    gt.operation = "GREATER_THAN"
    nt.links.new(sx.outputs["X"], gt.inputs[0])
    gt.inputs[1].default_value = 0.5
    mx = nt.nodes.new("ShaderNodeMix")
    mx.data_type = "VECTOR"
    nt.links.new(gt.outputs[0], mx.inputs["Factor"])
    mx.inputs[4].default_value = (0.2, 0.8, 0.0)
    mx.inputs[5].default_value = (0.0, -1.0, 0.0)
    nt.links.new(mx.outputs[1], b.inputs["Normal"])
    return m


def image_sequence():
    """Image Texture of an image sequence (files seq_001..004.png beside the .blend; Frames 3,
    Start Frame 1, Offset 1, Cyclic) at scene frame 6: it shows file 4 ((6 − 1 + 1) mod 3 = 0,
    which is frame 3, + Offset 1); the other files differ, so a wrong choice shows."""
    m, nt, b = _new("image_sequence")
    folder = os.path.dirname(OUT)
    for j in range(1, 5):
        _image(f"seq_{j:03d}", 3, 3, 20 + j, save_to=os.path.join(folder, f"seq_{j:03d}.png"))
    seq = bpy.data.images.load(os.path.join(folder, "seq_001.png"))
    seq.source = "SEQUENCE"
    t = _tex(nt, seq, "Closest", "REPEAT")
    u = t.image_user
    u.frame_duration, u.frame_start, u.frame_offset, u.use_cyclic = 3, 1, 1, True
    bpy.context.scene.frame_current = 6
    nt.links.new(t.outputs["Color"], b.inputs["Base Color"])
    return m


def mix_shader_varying():
    """Mix Shader whose factor varies (a Checker's Fac through a Math Multiply Add: 0.2 / 0.9)
    between a Diffuse BSDF with an image colour and a metallic Principled BSDF (a per-hit choice
    of shader)."""
    m = bpy.data.materials.new("mix_shader_varying")
    m.use_nodes = True
    nt = m.node_tree
    b = nt.nodes["Principled BSDF"]
    b.inputs["Base Color"].default_value = (0.9, 0.7, 0.3, 1)
    b.inputs["Metallic"].default_value = 1.0
    b.inputs["Roughness"].default_value = 0.35
    df = nt.nodes.new("ShaderNodeBsdfDiffuse")
    t = _tex(nt, _image("mixd", 4, 4, 14), "Linear", "REPEAT")
    nt.links.new(t.outputs["Color"], df.inputs["Color"])
    ch = nt.nodes.new("ShaderNodeTexChecker")
    ch.inputs["Scale"].default_value = 2.5
    ma = nt.nodes.new("ShaderNodeMath")
    ma.operation = "MULTIPLY_ADD"
    ma.inputs[1].default_value, ma.inputs[2].default_value = 0.7, 0.2
    nt.links.new(ch.outputs["Fac"], ma.inputs[0])
    mix = nt.nodes.new("ShaderNodeMixShader")
    nt.links.new(ma.outputs[0], mix.inputs["Fac"])
    nt.links.new(df.outputs[0], mix.inputs[1])
    nt.links.new(b.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], nt.nodes["Material Output"].inputs["Surface"])
    return m


def holdout_mix():
    """Holdout: a Mix Shader of a Holdout and a textured Principled BSDF whose factor is the UV's
    x mapped to 0.4..1 (Separate XYZ, Map Range), and a small quad of pure Holdout in front of
    the plane's lower part."""
    m, nt, b = _new("holdout_mix")
    t = _tex(nt, _image("hold", 4, 4, 15), "Linear", "REPEAT")
    nt.links.new(t.outputs["Color"], b.inputs["Base Color"])
    ho = nt.nodes.new("ShaderNodeHoldout")
    tc = nt.nodes.new("ShaderNodeTexCoord")
    sx = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(tc.outputs["UV"], sx.inputs["Vector"])
    mr = nt.nodes.new("ShaderNodeMapRange")
    mr.inputs["To Min"].default_value = 0.4
    nt.links.new(sx.outputs["X"], mr.inputs["Value"])
    mix = nt.nodes.new("ShaderNodeMixShader")
    nt.links.new(mr.outputs["Result"], mix.inputs["Fac"])
    nt.links.new(ho.outputs[0], mix.inputs[1])
    nt.links.new(b.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], nt.nodes["Material Output"].inputs["Surface"])
    hq = bpy.data.materials.new("holdout")
    hq.use_nodes = True
    hnt = hq.node_tree
    hnt.nodes.remove(hnt.nodes["Principled BSDF"])
    hnt.links.new(hnt.nodes.new("ShaderNodeHoldout").outputs[0], hnt.nodes["Material Output"].inputs["Surface"])
    return m, lambda ob: _quad("holdout_quad", ob, hq, -0.3, -0.4, 0.4, -0.85, -0.55)


def _checker_range(nt, scale, lo, hi, socket):
    """A Checker's Fac (Scale `scale`) mapped to lo / hi (Map Range) into `socket`."""
    ch = nt.nodes.new("ShaderNodeTexChecker")
    ch.inputs["Scale"].default_value = scale
    mr = nt.nodes.new("ShaderNodeMapRange")
    mr.inputs["To Min"].default_value, mr.inputs["To Max"].default_value = lo, hi
    nt.links.new(ch.outputs["Fac"], mr.inputs["Value"])
    nt.links.new(mr.outputs["Result"], socket)


def object_holdout():
    """Object Visibility > Holdout and a Holdout collection: a textured plane, an opaque quad in
    front of its lower part whose object is a holdout, and a quad whose Principled Alpha is a
    Checker's Fac mapped to 0.3 / 0.7 (Map Range) in a collection the view layer holds out, across
    the plane's upper edge (part over the world)."""
    m = _textured("object_holdout", 16)
    q = _textured("held_quad", 17)
    half, nt, b = _new("half_alpha")
    b.inputs["Base Color"].default_value = (0.2, 0.7, 0.4, 1)
    _checker_range(nt, 3.0, 0.3, 0.7, b.inputs["Alpha"])

    def extra(ob):
        _quad("held_object", ob, q, -0.3, -0.6, 0.2, -0.85, -0.45).is_holdout = True
        col = bpy.data.collections.new("held")
        bpy.context.scene.collection.children.link(col)
        hq = _quad("held_collection", ob, half, -0.4, -0.3, 0.6, 0.6, 1.4)
        for c in hq.users_collection:
            c.objects.unlink(hq)
        col.objects.link(hq)
        bpy.context.view_layer.layer_collection.children["held"].holdout = True
    return m, extra


def glass_two_roughness():
    """Film > Transparent Glass: a white Principled glass (Transmission 1, IOR 1.45) whose Roughness
    is a Checker's Fac mapped to 0.05 / 0.4 (Map Range), on either side of the threshold 0.2."""
    m, nt, b = _new("glass_two_roughness")
    b.inputs["Base Color"].default_value = (1.0, 1.0, 1.0, 1)
    b.inputs["Transmission Weight"].default_value = 1.0
    b.inputs["IOR"].default_value = 1.45
    _checker_range(nt, 2.0, 0.05, 0.4, b.inputs["Roughness"])
    return m


def bump_procedural():
    """Bump (Strength 0.9, Distance 0.6) of a smooth height: Math Sine of 4 × the Generated x
    plus 0.5 × Cosine of 3 × its y (Separate XYZ, Math), on a glossy Principled BSDF."""
    m, nt, b = _new("bump_procedural")
    b.inputs["Base Color"].default_value = (0.6, 0.5, 0.3, 1)
    b.inputs["Roughness"].default_value = 0.35
    tc = nt.nodes.new("ShaderNodeTexCoord")
    sx = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(tc.outputs["Generated"], sx.inputs["Vector"])

    def math(op, a, k):
        n = nt.nodes.new("ShaderNodeMath")
        n.operation = op
        nt.links.new(a, n.inputs[0])
        n.inputs[1].default_value = k
        return n.outputs[0]
    hx = math("SINE", math("MULTIPLY", sx.outputs["X"], 4.0), 0.0)
    hy = math("MULTIPLY", math("COSINE", math("MULTIPLY", sx.outputs["Y"], 3.0), 0.0), 0.5)
    add = nt.nodes.new("ShaderNodeMath")
    nt.links.new(hx, add.inputs[0])
    nt.links.new(hy, add.inputs[1])
    bump = nt.nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value, bump.inputs["Distance"].default_value = 0.9, 0.6
    nt.links.new(add.outputs[0], bump.inputs["Height"])
    nt.links.new(bump.outputs["Normal"], b.inputs["Normal"])
    return m


def emission_transparent():
    """Emission Color from an image (Principled, strength 2), inside a Mix Shader with a
    Transparent BSDF whose factor is a Map Range of a Layer Weight... of the UV's x (Separate XYZ)."""
    m, nt, b = _new("emission_transparent")
    t = _tex(nt, _image("em", 4, 4, 9), "Linear", "REPEAT")
    nt.links.new(t.outputs["Color"], b.inputs["Emission Color"])
    b.inputs["Emission Strength"].default_value = 2.0
    b.inputs["Base Color"].default_value = (0.3, 0.3, 0.3, 1)
    tc = nt.nodes.new("ShaderNodeTexCoord")
    sx = nt.nodes.new("ShaderNodeSeparateXYZ")
    nt.links.new(tc.outputs["UV"], sx.inputs["Vector"])
    mr = nt.nodes.new("ShaderNodeMapRange")
    mr.inputs["From Min"].default_value, mr.inputs["From Max"].default_value = 0.2, 0.8
    nt.links.new(sx.outputs["X"], mr.inputs["Value"])
    tr = nt.nodes.new("ShaderNodeBsdfTransparent")
    mix = nt.nodes.new("ShaderNodeMixShader")
    nt.links.new(mr.outputs["Result"], mix.inputs["Fac"])
    nt.links.new(tr.outputs[0], mix.inputs[1])
    nt.links.new(b.outputs[0], mix.inputs[2])
    out = nt.nodes["Material Output"]
    nt.links.new(mix.outputs[0], out.inputs["Surface"])
    return m


def vector_math_clamp():
    """Vector Math (Scale, Absolute, Dot Product), Clamp (Range), Combine XYZ, Fresnel as a Mix factor."""
    m, nt, b = _new("vector_math_clamp")
    tc = nt.nodes.new("ShaderNodeTexCoord")
    vm = nt.nodes.new("ShaderNodeVectorMath")
    vm.operation = "SCALE"
    vm.inputs["Scale"].default_value = 2.0
    nt.links.new(tc.outputs["UV"], vm.inputs[0])
    vs = nt.nodes.new("ShaderNodeVectorMath")
    vs.operation = "SUBTRACT"
    vs.inputs[1].default_value = (1.0, 1.0, 0.0)
    nt.links.new(vm.outputs["Vector"], vs.inputs[0])
    va = nt.nodes.new("ShaderNodeVectorMath")
    va.operation = "ABSOLUTE"
    nt.links.new(vs.outputs["Vector"], va.inputs[0])
    cl = nt.nodes.new("ShaderNodeClamp")
    cl.clamp_type = "RANGE"
    cl.inputs["Min"].default_value, cl.inputs["Max"].default_value = 0.9, 0.1
    dot = nt.nodes.new("ShaderNodeVectorMath")
    dot.operation = "DOT_PRODUCT"
    dot.inputs[1].default_value = (0.5, 0.5, 0.0)
    nt.links.new(va.outputs["Vector"], dot.inputs[0])
    nt.links.new(dot.outputs["Value"], cl.inputs["Value"])
    comb = nt.nodes.new("ShaderNodeCombineXYZ")
    nt.links.new(cl.outputs["Result"], comb.inputs["X"])
    comb.inputs["Y"].default_value = 0.4
    nt.links.new(va.outputs["Vector"], comb.inputs["Z"])
    fr = nt.nodes.new("ShaderNodeFresnel")
    mix = nt.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    nt.links.new(fr.outputs["Fac"], mix.inputs["Factor"])
    nt.links.new(comb.outputs["Vector"], mix.inputs["A"])
    mix.inputs["B"].default_value = (1, 1, 1, 1)
    nt.links.new(mix.outputs["Result"], b.inputs["Base Color"])
    return m


def _quad(name, plane, mat, y, x0, x1, z0=-0.85, z1=0.85):
    """A quad parallel to `plane`, y in front of it (toward the camera), over x0..x1, z0..z1 of it."""
    px = plane.location.x
    verts = [(px + x0, y, z0), (px + x1, y, z0), (px + x1, y, z1), (px + x0, y, z1)]
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], [(0, 1, 2, 3)])
    me.uv_layers.new(name="UVMap")
    me.materials.append(mat)
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def _textured(name, seed):
    m, nt, b = _new(name)
    t = _tex(nt, _image(name, 4, 4, seed), "Linear", "REPEAT")
    nt.links.new(t.outputs["Color"], b.inputs["Base Color"])
    return m


def alpha_shadow():
    """Transparent shadows and camera pass-through: a quad in front of the plane whose Principled
    Alpha is a Checker's Fac mapped to 0.25 / 0.75 (Map Range), and one whose Mix Shader (Fac 0.3)
    mixes a Principled of constant Alpha 0.4 and a Diffuse BSDF, each casting a partial shadow."""
    occ, nt, b = _new("alpha_occluder")
    b.inputs["Base Color"].default_value = (0.9, 0.6, 0.2, 1)
    _checker_range(nt, 2.0, 0.25, 0.75, b.inputs["Alpha"])
    occ2, nt, b = _new("alpha_constant_mix")
    b.inputs["Base Color"].default_value = (0.9, 0.6, 0.2, 1)
    b.inputs["Alpha"].default_value = 0.4
    df, mix = nt.nodes.new("ShaderNodeBsdfDiffuse"), nt.nodes.new("ShaderNodeMixShader")
    df.inputs["Color"].default_value = (0.2, 0.5, 0.9, 1)
    mix.inputs["Fac"].default_value = 0.3
    nt.links.new(b.outputs[0], mix.inputs[1])
    nt.links.new(df.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], nt.nodes["Material Output"].inputs["Surface"])
    return _textured("alpha_shadow", 10), lambda ob: (_quad("alpha_occ", ob, occ, -0.35, -0.9, 0.3),
                                                       _quad("alpha_occ2", ob, occ2, -0.3, 0.35, 0.9))


def transparent_bsdf_shadow():
    """A Mix Shader of a coloured Transparent BSDF (factor 0.6) and a Diffuse BSDF on a quad in
    front of the plane: camera rays through it and its shadow keep 60 % of the light, times the
    Transparent BSDF's colour."""
    occ = bpy.data.materials.new("transparent_occluder")
    occ.use_nodes = True
    nt = occ.node_tree
    nt.nodes.remove(nt.nodes["Principled BSDF"])
    tr, df, mix = (nt.nodes.new(t) for t in ("ShaderNodeBsdfTransparent", "ShaderNodeBsdfDiffuse",
                                             "ShaderNodeMixShader"))
    df.inputs["Color"].default_value = (0.2, 0.5, 0.9, 1)
    tr.inputs["Color"].default_value = (0.9, 0.5, 0.2, 1)
    mix.inputs["Fac"].default_value = 0.4
    nt.links.new(tr.outputs[0], mix.inputs[1])
    nt.links.new(df.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], nt.nodes["Material Output"].inputs["Surface"])
    return _textured("transparent_bsdf_shadow", 11), lambda ob: _quad("tr_occ", ob, occ, -0.35, -0.3, 0.9)


def _transparent_stack(n, emission):
    """A recipe: a textured Principled BSDF (Emission Color `emission`, strength 1) behind n white
    Transparent BSDF quads (2.1 × 2.1, covering the plane, 0.08 apart): Cycles' Transparent bounce
    limit (8) decides how much of the plane the camera sees and how many quads its shadow rays
    cross."""
    def recipe():
        tr = bpy.data.materials.get("white_transparent")
        if tr is None:
            tr = bpy.data.materials.new("white_transparent")
            tr.use_nodes = True
            nt = tr.node_tree
            nt.nodes.remove(nt.nodes["Principled BSDF"])
            nt.links.new(nt.nodes.new("ShaderNodeBsdfTransparent").outputs[0],
                         nt.nodes["Material Output"].inputs["Surface"])
        m = _textured(f"transparent_stack_{n}", 20 + n)
        b = m.node_tree.nodes["Principled BSDF"]
        b.inputs["Emission Color"].default_value = (*emission, 1.0)
        b.inputs["Emission Strength"].default_value = 1.0
        return m, lambda ob: [_quad(f"stack_{n}_{j}", ob, tr, -0.05 - 0.08 * j, -1.05, 1.05, -1.05, 1.05)
                              for j in range(n)]
    recipe.__name__ = f"transparent_stack_{n}"
    return recipe


def sheen_bsdf():
    """Sheen BSDF alone (Microfiber, constant Color and Roughness): the plane is lit by the world and the
    sun at an angle (a Sheen BSDF facing the camera shows its off-specular part)."""
    m = bpy.data.materials.new("sheen_bsdf")
    m.use_nodes = True
    nt = m.node_tree
    nt.nodes.remove(nt.nodes["Principled BSDF"])
    sh = nt.nodes.new("ShaderNodeBsdfSheen")
    sh.distribution = "MICROFIBER"
    sh.inputs["Color"].default_value = (0.9, 0.6, 0.3, 1)
    sh.inputs["Roughness"].default_value = 0.5
    nt.links.new(sh.outputs[0], nt.nodes["Material Output"].inputs["Surface"])
    return m


def _sheen_node(nt, distribution, img_seed, lo):
    """A Sheen BSDF whose Color is an image and Roughness that image's red channel mapped to
    [lo, 1] (Separate Color, Map Range)."""
    sh = nt.nodes.new("ShaderNodeBsdfSheen")
    sh.distribution = distribution
    t = _tex(nt, _image(f"sh{img_seed}", 4, 3, img_seed), "Linear", "REPEAT", _mapping(nt, (1.5, 1.5, 1)))
    sep = nt.nodes.new("ShaderNodeSeparateColor")
    nt.links.new(t.outputs["Color"], sep.inputs["Color"])
    mr = nt.nodes.new("ShaderNodeMapRange")
    mr.inputs["To Min"].default_value, mr.inputs["To Max"].default_value = lo, 1.0
    nt.links.new(sep.outputs[0], mr.inputs["Value"])
    nt.links.new(t.outputs["Color"], sh.inputs["Color"])
    nt.links.new(mr.outputs["Result"], sh.inputs["Roughness"])
    return sh


def sheen_textured():
    """Sheen BSDF alone (Microfiber) with a textured Color and Roughness (per hit: program.O_SHEEN)."""
    m = bpy.data.materials.new("sheen_textured")
    m.use_nodes = True
    nt = m.node_tree
    nt.nodes.remove(nt.nodes["Principled BSDF"])
    sh = _sheen_node(nt, "MICROFIBER", 21, 0.5)
    nt.links.new(sh.outputs[0], nt.nodes["Material Output"].inputs["Surface"])
    return m


def velvet_added():
    """A Principled (textured Base Color) + Add Shader + Sheen BSDF (Ashikhmin, textured Color and
    Roughness): one closure, the velvet added to the Principled's lobes."""
    m, nt, b = _new("velvet_added")
    t = _tex(nt, _image("vb", 3, 3, 22), "Linear", "REPEAT")
    nt.links.new(t.outputs["Color"], b.inputs["Base Color"])
    b.inputs["Roughness"].default_value = 0.6
    sh = _sheen_node(nt, "ASHIKHMIN", 23, 0.2)
    add = nt.nodes.new("ShaderNodeAddShader")
    nt.links.new(b.outputs[0], add.inputs[0])
    nt.links.new(sh.outputs[0], add.inputs[1])
    nt.links.new(add.outputs[0], nt.nodes["Material Output"].inputs["Surface"])
    return m


def principled_sheen_textured():
    """Principled Sheen (weight 1) with a textured Sheen Tint and a Checker Sheen Roughness, over a
    blue dielectric."""
    m, nt, b = _new("principled_sheen_textured")
    b.inputs["Base Color"].default_value = (0.1, 0.2, 0.6, 1)
    b.inputs["Sheen Weight"].default_value = 1.0
    t = _tex(nt, _image("pst", 4, 4, 24), "Linear", "REPEAT")
    nt.links.new(t.outputs["Color"], b.inputs["Sheen Tint"])
    ch = nt.nodes.new("ShaderNodeTexChecker")
    ch.inputs["Scale"].default_value = 3.0
    ch.inputs["Color1"].default_value = (0.2, 0.2, 0.2, 1)
    ch.inputs["Color2"].default_value = (0.9, 0.9, 0.9, 1)
    nt.links.new(ch.outputs["Fac"], b.inputs["Sheen Roughness"])
    return m


RECIPES = {f.__name__: f for f in (image_linear_repeat, image_closest_extend, image_cubic_mirror, image_clip_alpha,
                                   checker_mix_math, colour_ops, vertex_colour_group, normal_map_metal_rough,
                                   emission_transparent, vector_math_clamp, alpha_shadow,
                                   transparent_bsdf_shadow, normal_map_object, image_sequence,
                                   mix_shader_varying, holdout_mix, object_holdout, glass_two_roughness,
                                   bump_procedural,
                                   normal_inward, sheen_bsdf, sheen_textured, velvet_added,
                                   principled_sheen_textured)}
RECIPES.update({f"transparent_stack_{n}": _transparent_stack(n, (0.25, 0.25, 0.25)) for n in (7, 8, 9, 10)})
RECIPES.update({f"transparent_stack_{n}_dark": _transparent_stack(n, (0.0, 0.0, 0.0)) for n in (6, 7, 8, 9)})


def _plane(k, K):
    bpy.ops.mesh.primitive_plane_add(size=2.0, location=(2.2 * (k - (K - 1) / 2), 0.0, 0.0),
                                     rotation=(math.pi / 2, 0.0, 0.0))
    ob = bpy.context.object
    me = ob.data
    ca = me.color_attributes.new("Col", "FLOAT_COLOR", "CORNER")
    cols = [(0.9, 0.1, 0.2, 1), (0.1, 0.8, 0.3, 1), (0.2, 0.3, 0.9, 1), (0.9, 0.9, 0.1, 1)]
    for i, d in enumerate(ca.data):
        d.color = cols[i % 4]
    return ob


OUT = ""


def main(out, spec):
    global OUT
    OUT = os.path.abspath(out)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    w = bpy.data.worlds.new("World")
    sc.world = w
    w.use_nodes = True
    w.node_tree.nodes["Background"].inputs["Color"].default_value = (*spec.get("world", (1, 1, 1)), 1.0)
    if spec.get("sun"):
        sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
        sun.data.energy = spec["sun"]
        sun.data.angle = 0.0
        sun.rotation_euler = (1.2, -0.5, 0.3)
        sc.collection.objects.link(sun)
    K = len(spec["planes"])
    for k, name in enumerate(spec["planes"]):
        ob = _plane(k, K)
        made = RECIPES[name]()
        mat, extra = made if isinstance(made, tuple) else (made, None)    # extra(plane): more objects
        ob.data.materials.append(mat)
        if extra is not None:
            extra(ob)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    sc.collection.objects.link(cam)
    sc.camera = cam
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 2.2 * K
    cam.location = (0.0, -10.0, 0.0)
    cam.rotation_euler = (math.pi / 2, 0.0, 0.0)
    sc.render.resolution_x, sc.render.resolution_y = 32 * K, 32
    sc.render.film_transparent = bool(spec.get("film_transparent"))
    if spec.get("transparent_glass") is not None:
        sc.cycles.film_transparent_glass = True
        sc.cycles.film_transparent_roughness = spec["transparent_glass"]
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(out))


for _out, _spec in zip(sys.argv[1::2], sys.argv[2::2]):
    main(_out, json.loads(_spec))
sys.stdout.flush()
os._exit(0)
