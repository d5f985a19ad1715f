"""bpy script: tests/bpy_scripts/node_row.py's rows with the extra recipes below (bench/node_planes/run.py).

    python recipes_bpy.py OUT.blend SPEC_JSON [...]     (SPEC_JSON as node_row.py's)
"""
import json
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = open(os.path.join(HERE, "..", "..", "tests", "bpy_scripts", "node_row.py")).read()
g = {"__name__": "node_row"}
exec(compile(SRC[:SRC.index("for _out, _spec in zip")], "node_row.py", "exec"), g)
bpy = g["bpy"]


def _principled_glass(name, color, roughness=None):
    m, nt, b = g["_new"](name)
    b.inputs["Base Color"].default_value = (*color, 1)
    b.inputs["Transmission Weight"].default_value = 1.0
    b.inputs["IOR"].default_value = 1.45
    if roughness is None:
        b.inputs["Roughness"].default_value = 0.05
    else:                                  # per hit: a Checker's Fac mapped to the two roughnesses
        g["_checker_range"](nt, 2.0, roughness[0], roughness[1], b.inputs["Roughness"])
    return m


def glass_tint_const():
    """Principled glass, Base Color (0.9, 0.8, 0.6), Roughness 0.05: constant."""
    return _principled_glass("glass_tint_const", (0.9, 0.8, 0.6))


def glass_tint_hit_lo():
    """The same per hit (Roughness 0.05 / 0.0501 by a Checker)."""
    return _principled_glass("glass_tint_hit_lo", (0.9, 0.8, 0.6), (0.05, 0.0501))


def glass_white_hit_lo():
    """White, per hit (Roughness 0.05 / 0.0501)."""
    return _principled_glass("glass_white_hit_lo", (1.0, 1.0, 1.0), (0.05, 0.0501))


def glass_tint_hit():
    """glass_two_roughness tinted: Base Color (0.9, 0.8, 0.6), Roughness 0.05 / 0.4 by a Checker."""
    return _principled_glass("glass_tint_hit", (0.9, 0.8, 0.6), (0.05, 0.4))


def glass_bsdf_tint():
    """A Glass BSDF node, Color (0.9, 0.8, 0.6), Roughness 0.05, IOR 1.45."""
    m = bpy.data.materials.new("glass_bsdf_tint")
    m.use_nodes = True
    nt = m.node_tree
    nt.nodes.remove(nt.nodes["Principled BSDF"])
    gl = nt.nodes.new("ShaderNodeBsdfGlass")
    gl.inputs["Color"].default_value = (0.9, 0.8, 0.6, 1)
    gl.inputs["Roughness"].default_value = 0.05
    gl.inputs["IOR"].default_value = 1.45
    nt.links.new(gl.outputs[0], nt.nodes["Material Output"].inputs["Surface"])
    return m


def alpha_const():
    """A quad of constant Principled Alpha 0.4 in front of a textured plane (pass-through, shadow)."""
    occ, nt, b = g["_new"]("alpha_const_occ")
    b.inputs["Base Color"].default_value = (0.9, 0.6, 0.2, 1)
    b.inputs["Alpha"].default_value = 0.4
    return g["_textured"]("alpha_const", 10), lambda ob: g["_quad"]("alpha_cocc", ob, occ, -0.35, -0.9, 0.3)


def _mix_quad(name, alpha_socket, second):
    """A quad whose Mix Shader (Fac 0.3) mixes a Principled (its Alpha set by alpha_socket) and
    `second`(nodes) in front of a textured plane."""
    def recipe():
        m, nt, b = g["_new"](f"{name}_occ")
        b.inputs["Base Color"].default_value = (0.9, 0.6, 0.2, 1)
        alpha_socket(nt, b.inputs["Alpha"])
        mix = nt.nodes.new("ShaderNodeMixShader")
        mix.inputs["Fac"].default_value = 0.3
        nt.links.new(b.outputs[0], mix.inputs[1])
        nt.links.new(second(nt).outputs[0], mix.inputs[2])
        nt.links.new(mix.outputs[0], nt.nodes["Material Output"].inputs["Surface"])
        return g["_textured"](name, 12), lambda ob: g["_quad"](f"{name}_q", ob, m, -0.35, -0.9, 0.3)
    recipe.__name__ = name
    return recipe


def _diffuse(nt):
    df = nt.nodes.new("ShaderNodeBsdfDiffuse")
    df.inputs["Color"].default_value = (0.2, 0.5, 0.9, 1)
    return df


def _metal(nt):
    b2 = nt.nodes.new("ShaderNodeBsdfPrincipled")
    b2.inputs["Base Color"].default_value = (0.2, 0.5, 0.9, 1)
    b2.inputs["Metallic"].default_value = 1.0
    return b2


def _const_alpha(nt, sock):
    sock.default_value = 0.4


def _varying_alpha(nt, sock):          # 0.4 / 0.4001: per hit, the same opacity
    g["_checker_range"](nt, 2.0, 0.4, 0.4001, sock)


mix_alpha_const = _mix_quad("mix_alpha_const", _const_alpha, _diffuse)
mix_alpha_var = _mix_quad("mix_alpha_var", _varying_alpha, _diffuse)
mix_alpha_glossy = _mix_quad("mix_alpha_glossy", _const_alpha, _metal)

for f in (glass_tint_const, glass_tint_hit_lo, glass_white_hit_lo, glass_tint_hit, glass_bsdf_tint, alpha_const,
          mix_alpha_const, mix_alpha_var, mix_alpha_glossy):
    g["RECIPES"][f.__name__] = f
for _out, _spec in zip(sys.argv[1::2], sys.argv[2::2]):
    g["main"](_out, json.loads(_spec))
sys.stdout.flush()
os._exit(0)
