"""Blender node trees -> shader programs (native/shading), after Cycles' ShaderGraph + SVMCompiler.

    compiled = compile_material(material, images, attributes, warnings)
    compiled.program   native.shading.program.Program (outputs: the lobe inputs program.O_*)
    compiled.kind      the surface's shader: "PRINCIPLED", "DIFFUSE", "EMISSION", "TRANSPARENT", "HOLDOUT",
                       "MIX" (compiled.subs: its two sides), None
    compiled.constants {Principled input name: folded constant} for the constant reduction

The surface shader is found through reroutes and node groups; the shaders understood at this
level are Principled BSDF, Diffuse BSDF, Sheen BSDF, Emission, Transparent BSDF, Holdout, a Mix
Shader with a Transparent BSDF on one side (its factor becomes Alpha), a Mix Shader of two other
shaders whose factor varies (kind "MIX": both sides compiled, evaluated together or one picked per
hit) and an Add Shader of a Principled or Diffuse BSDF and a Sheen BSDF (the sheen added to its
lobes). Every input those shaders read is
compiled demand-driven from the output back: each node an expression over the hit's attributes
(Builder folds whatever is constant), so a material whose inputs are all constant compiles to
constants (`Program.varying` False) and costs nothing at a hit.

Value nodes compiled (Blender's identifiers): Image Texture (TEX_IMAGE: interpolation,
extension, colour space, Alpha output, packed and external images, image sequences at the
scene's frame), Environment Texture
(TEX_ENVIRONMENT, equirectangular, worlds), Texture Coordinate (UV, Generated, Object, Normal,
Reflection), UV Map, Geometry (Position, Normal, True Normal, Incoming), Mapping, Mix (float,
vector, colour with every blend type) and the legacy MixRGB, Math, Vector Math, Separate /
Combine Color (RGB, HSV, HSL) / RGB / HSV / XYZ, Color Attribute and Attribute (colour
attributes and UV maps by name), Normal Map (tangent space with Blender's MikkTSpace tangents,
object and world space), Map Range (float), Clamp, Invert, Gamma, Hue/Saturation/Value, Bright/Contrast,
RGB to BW, RGB Curves, Color Ramp, Checker, Fresnel, Layer Weight, Light Path (ray type flags),
Value, RGB, Reroute, node groups (nested; an unconnected group input reads the group node's
own value). Implicit socket conversions as Cycles': colour -> float by luminance, vector ->
float by the mean of its components, float -> colour / vector by replication.

Bump (its Height evaluated at three points: program.BUMP_BANKS). Anything else (a Noise
Texture, ...) makes the shader input it feeds
fall back to that input's own value, and the material gets one message saying what the user
sees: "material 'Wood': its Noise Texture is not supported: Base Color renders as the constant
(0.8, 0.8, 0.8)". A node cycle or a group without a Group Output is reported the same way.
A missing or empty image renders magenta (Cycles' missing-texture colour) with its file named.
"""
from __future__ import annotations

import numpy as np

from native.shading import program as P
from native.shading.builder import Builder, Value
from native.shading.hit import needs_hit
from native.shading.textures import EXTENSIONS, INTERPOLATIONS, UNASSOCIATE

MAGENTA = (1.0, 0.0, 1.0)
PRINCIPLED_INPUTS = ("Base Color", "Metallic", "Roughness", "IOR", "Transmission Weight", "Emission Color",
                     "Emission Strength", "Alpha", "Normal", "Tangent", "Coat Normal", "Anisotropic",
                     "Anisotropic Rotation")
# The anisotropy's inputs: compiled only where they vary (program.O_ANISO: then both are read per
# hit); constant, they stay the material's (export/material.py, records.Material.glossy_aspect).
_ANISO_SLOTS = (P.O_ANISO, P.O_ANISO_ROT)
# The inputs that orient the closure: unlinked, the hit's own normal (Normal), none (Coat Normal),
# Cycles' default tangent where the lobe is anisotropic (Tangent: radial_tangent about Z).
_ORIENTING = (P.O_NORMAL, P.O_TANGENT, P.O_COAT_NORMAL)
# The slot defaults when a shader has no such input (a Diffuse BSDF's metallic, ...).
SLOT_DEFAULTS = P.ABSENT_OUTPUTS.copy()          # white transparent closures: 1 − Alpha
SLOT_DEFAULTS[P.O_BASE:P.O_BASE + 3] = 0.8
SLOT_DEFAULTS[P.O_ROUGHNESS] = 0.5
SLOT_DEFAULTS[P.O_IOR] = 1.5
SLOT_DEFAULTS[P.O_EMISSION:P.O_EMISSION + 3] = 1.0
SLOT_DEFAULTS[P.O_ALPHA] = 1.0


class Unsupported(Exception):
    """Compiling an input met something it cannot evaluate; `what` says what (for the message)."""

    def __init__(self, what: str):
        super().__init__(what)
        self.what = what


class Attributes:
    """The per-corner attributes the scene's programs read, by name, each with its set index in
    the hit's attribute array (program.A_UV / A_COLOR / A_TANGENT): "" is the mesh's active
    render UV map / the default colour attribute. tangents: the UV set indices whose MikkTSpace
    tangents are read. needs_generated / needs_object: Generated / Object coordinates are read."""

    def __init__(self):
        self.uv: list = []
        self.color: list = []
        self.tangents: set = set()
        self.needs_generated = False
        self.needs_object = False
        self.needs_object_normal = False      # object-space Normal Maps: the object's normal matrix
        self.needs_position = False           # Bump: world positions of the corners

    def _index(self, names: list, name: str, limit: int, what: str) -> int:
        if name not in names:
            if len(names) >= limit:
                raise Unsupported(f"{what} '{name}' (more than {limit} {what}s in one scene)")
            names.append(name)
        return names.index(name)

    def uv_set(self, name: str) -> int:
        return self._index(self.uv, name, P.MAX_UV, "UV map")

    def color_set(self, name: str) -> int:
        return self._index(self.color, name, P.MAX_COLOR, "colour attribute")


def _active_link(sock):
    if not sock.is_linked:
        return None
    for link in sock.links:
        if not link.is_muted and link.is_valid:
            return link
    return None


def _label(node) -> str:
    """How the user knows a node: its type name (e.g. 'Noise Texture'), and its label if set."""
    kind = node.bl_rna.name if hasattr(node, "bl_rna") else node.bl_idname
    for suffix in (" Node",):
        kind = kind[:-len(suffix)] if kind.endswith(suffix) else kind
    if node.type == "GROUP" and getattr(node, "node_tree", None) is not None:
        return f"node group '{node.node_tree.name}'"
    return f"{kind} '{node.label}'" if node.label and node.label != kind else kind


def _fmt(v) -> str:
    v = np.atleast_1d(np.asarray(v, np.float64))
    if len(v) == 1:
        return f"{v[0]:.4g}"
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def _sock_width(sock) -> int:
    return {"VALUE": 1, "INT": 1, "BOOLEAN": 1, "RGBA": 3, "VECTOR": 3}.get(sock.type, 0)


class _Compiler:
    def __init__(self, material, images, attrs: Attributes, warnings: list, world: bool = False):
        self.mat = material
        self.images = images
        self.attrs = attrs
        self.warnings = warnings
        self.world = world
        self.b = Builder()
        self.memo: dict = {}
        self.node_memo: dict = {}
        self.active: set = set()
        self.problems: list = []     # (what, shader input, fallback)
        self.uses = (set(), set())   # the UV map and colour attribute names this material reads
        self.notes: list = []        # other messages (missing images, ...)

    # -- sockets and links --------------------------------------------------------------------------
    def socket_default(self, sock, width: int) -> Value:
        dv = getattr(sock, "default_value", None)
        if dv is None:
            vals = np.zeros(width)
        elif hasattr(dv, "__len__"):
            vals = np.asarray(tuple(dv), np.float64)[:3]
        else:
            vals = np.array([float(dv)])
        return self.b.const(self.convert(vals, sock.type, width))

    @staticmethod
    def convert(vals, from_type: str, width: int):
        """Numbers of a socket of type from_type as `width` numbers (Cycles' implicit conversions)."""
        vals = np.atleast_1d(vals)
        if len(vals) == width:
            return vals
        if width == 1:
            if from_type == "RGBA":
                return np.array([0.2126 * vals[0] + 0.7152 * vals[1] + 0.0722 * vals[2]])
            return np.array([vals[:3].mean()])
        return np.full(width, vals[0])

    def conv_value(self, v: Value, from_type: str, width: int) -> Value:
        if v.width == width:
            return v
        if width == 1:
            if from_type == "RGBA":
                return self.b.op(P.OP_BW, 1, a=v)
            s = self.math("ADD", self.b.part(v, 0), self.b.part(v, 1))
            s = self.math("ADD", s, self.b.part(v, 2))
            return self.math("MULTIPLY", s, self.b.const(1.0 / 3.0))
        if v.width == 1:
            return self.b.join([v, v, v])
        return self.b.part(v, 0, width)

    def input(self, ctx, node, key, width: int) -> Value:
        """The value at input `key` (name, identifier or index) of node, as `width` numbers."""
        sock = self._in_sock(node, key)
        return self.sock_value(ctx, sock, width)

    @staticmethod
    def _in_sock(node, key):
        if isinstance(key, int):
            return node.inputs[key]
        for s in node.inputs:
            if s.identifier == key and s.enabled:
                return s
        for s in node.inputs:
            if s.name == key and s.enabled:
                return s
        sock = node.inputs.get(key)
        if sock is None:
            raise KeyError(f"{node.name} has no input {key}")
        return sock

    def sock_value_or_default(self, ctx, sock, width: int):
        """(sock_value, True), or where compiling it meets something unsupported (its own value,
        False) with the problem noted for the material's message."""
        try:
            return self.sock_value(ctx, sock, width), True
        except Unsupported as e:
            v = self.socket_default(sock, width)
            self.problems.append((e.what, sock.name, v.const))
            return v, False

    def sock_value(self, ctx, sock, width: int) -> Value:
        """The value reaching input socket `sock` (in group context ctx) as `width` numbers."""
        link = _active_link(sock)
        if link is None:
            return self.socket_default(sock, width)
        v, typ = self.output(ctx, link.from_node, link.from_socket, sock)
        return self.conv_value(v, typ, width)

    # -- node outputs -------------------------------------------------------------------------------
    def output(self, ctx, node, out, into):
        """(Value, socket type) of output socket `out` of node in group context ctx."""
        key = (ctx, node.as_pointer(), out.identifier, self.b.bank)
        if key in self.memo:
            return self.memo[key]
        if key in self.active:
            raise Unsupported(f"node tree has a cycle through '{node.name}'")
        self.active.add(key)
        try:
            if node.mute:
                res = self.muted(ctx, node, out, into)
            else:
                res = self.node_output(ctx, node, out, into)
        finally:
            self.active.discard(key)
        self.memo[key] = res
        return res

    def muted(self, ctx, node, out, into):
        """A muted node passes its first input of the output's type through (Blender's internal
        links); without one its output is the output's default."""
        for link in getattr(node, "internal_links", ()):
            if link.to_socket.identifier == out.identifier:
                w = _sock_width(out) or 3
                return self.sock_value(ctx, link.from_socket, w), out.type
        w = _sock_width(out) or 3
        return self.b.const(np.zeros(w)), out.type

    def node_output(self, ctx, node, out, into):
        t = node.type
        if t == "REROUTE":
            w = _sock_width(out) or 3
            link = _active_link(node.inputs[0])
            if link is None:
                return self.socket_default(into, _sock_width(into) or 3), into.type
            v, typ = self.output(ctx, link.from_node, link.from_socket, into)
            return v, typ
        if t == "GROUP":
            return self.group_output(ctx, node, out, into)
        if t == "GROUP_INPUT":
            if not ctx:
                raise Unsupported("Group Input node outside a group")
            group_node, outer = ctx[-1], ctx[:-1]
            sock = next((s for s in group_node.inputs if s.identifier == out.identifier), None)
            if sock is None:
                return self.socket_default(into, _sock_width(into) or 3), into.type
            w = _sock_width(sock) or 3
            return self.sock_value(outer, sock, w), sock.type
        handler = _NODES.get(t)
        if handler is None:
            raise Unsupported(f"its {_label(node)} is not supported")
        nkey = (ctx, node.as_pointer(), self.b.bank)
        res = self.node_memo.get(nkey)
        if res is None or not isinstance(res, dict):
            res = handler(self, ctx, node, out)
            if isinstance(res, dict):
                self.node_memo[nkey] = res          # every output of a node from one evaluation
        if isinstance(res, dict):
            v = res.get(out.identifier, res.get(out.name))
            if v is None:
                raise Unsupported(f"output '{out.name}' of its {_label(node)} is not supported")
        else:
            v = res
        return v, out.type

    def group_output(self, ctx, node, out, into):
        tree = getattr(node, "node_tree", None)
        if tree is None:
            raise Unsupported(f"its group node '{node.name}' has no node group")
        outs = [n for n in tree.nodes if n.type == "GROUP_OUTPUT"]
        gout = next((n for n in outs if n.is_active_output), outs[0] if outs else None)
        if gout is None:
            raise Unsupported(f"its node group '{tree.name}' has no Group Output")
        if len(ctx) > 32:
            raise Unsupported(f"its node group '{tree.name}' nests more than 32 deep")
        sock = next((s for s in gout.inputs if s.identifier == out.identifier), None)
        if sock is None:
            return self.socket_default(into, _sock_width(into) or 3), into.type
        w = _sock_width(sock) or _sock_width(out) or 3
        return self.sock_value(ctx + (node,), sock, w), sock.type

    # -- helpers for handlers -----------------------------------------------------------------------
    def math(self, name, a, b=None, c=None) -> Value:
        z = self.b.const(0.0)
        return self.b.op(P.OP_MATH, 1, a=a, b=b or z, c=c or z, p=P.MATH[name])

    def per_channel(self, name, v: Value, b=None, c=None) -> Value:
        parts = []
        for i in range(v.width):
            bi = b if b is None or b.width == 1 else self.b.part(b, i)
            ci = c if c is None or c.width == 1 else self.b.part(c, i)
            parts.append(self.math(name, self.b.part(v, i), bi, ci))
        return self.b.join(parts)

    def clamp01(self, v: Value) -> Value:
        return self.per_channel("CLAMP01", v)

    def uv(self, name: str = "") -> Value:
        if self.world:
            return self.b.const((0.0, 0.0, 0.0))
        self.uses[0].add(name)
        return self.b.attr(P.A_UV + 3 * self.attrs.uv_set(name), 3)

    def generated(self) -> Value:
        self.attrs.needs_generated = True
        return self.b.attr(P.A_GEN, 3)

    def normal(self) -> Value:
        return self.b.attr(P.A_N, 3)

    def radial_tangent(self, axis: str = "Z") -> Value:
        """Cycles' radial tangent (svm_node_tangent, and primitive_tangent for an unlinked Tangent
        input): about the object's `axis` through the centre of its Generated box, (−(g_y − ½),
        g_x − ½, 0) for Z, turned to world space by the object's normal matrix and made a unit
        vector orthogonal to the normal (N × normalize(t × N))."""
        if self.world:
            return self.b.const((0.0, 0.0, 0.0))
        g = [self.math("SUBTRACT", self.b.part(self.generated(), i), self.b.const(0.5)) for i in range(3)]
        zero = self.b.const(0.0)
        neg = lambda v: self.math("MULTIPLY", v, self.b.const(-1.0))  # noqa: E731
        t = {"X": (zero, neg(g[2]), g[1]), "Y": (neg(g[2]), zero, g[0]), "Z": (neg(g[1]), g[0], zero)}[axis]
        self.attrs.needs_object_normal = True
        mn = self.b.attr(P.A_OBJN, 9)
        w = []
        for i in range(3):
            acc = self.math("MULTIPLY", self.b.part(mn, 3 * i), t[0])
            for j in (1, 2):
                acc = self.math("MULTIPLY_ADD", self.b.part(mn, 3 * i + j), t[j], acc)
            w.append(acc)
        n = self.normal()
        cr = lambda a, b: self.b.op(P.OP_VMATH, 3, a=a, b=b, c=zero, p=P.VMATH["CROSS_PRODUCT"])  # noqa: E731
        unit = self.b.op(P.OP_VMATH, 3, a=cr(self.b.join(w), n), b=self.b.const((0.0, 0.0, 0.0)), c=zero,
                         p=P.VMATH["NORMALIZE"])
        return cr(n, unit)

    def vector_or(self, ctx, node, key, default) -> Value:
        sock = self._in_sock(node, key)
        if _active_link(sock) is None:
            return default()
        return self.sock_value(ctx, sock, 3)


# -- node handlers ------------------------------------------------------------------------------------
# Each returns the node's outputs: one Value, or {output identifier or name: Value}.

def _value(c, ctx, node, out):
    return c.b.const(float(node.outputs[0].default_value))


def _rgb(c, ctx, node, out):
    return c.b.const(tuple(node.outputs[0].default_value)[:3])


def _tex_image(c, ctx, node, out):
    image = node.image
    alpha_used = any(_active_link_out(s) for s in node.outputs if s.name == "Alpha")
    k, srgb_note = c.images.index_of(image, c, node.image_user) if image is not None else (None, None)
    if k is None:
        what = f"its Image Texture '{node.name}' has no image" if image is None else \
            f"image '{image.name}' ({image.filepath or 'packed'}) is missing or empty"
        if image is not None and image.source == "SEQUENCE":
            from .images import sequence_frame, sequence_path
            what = (f"frame {sequence_frame(node.image_user, c.images.frame)} of image sequence '{image.name}' "
                    f"({sequence_path(image, sequence_frame(node.image_user, c.images.frame))}) is missing")
        c.notes.append(f"{what}: it renders magenta")
        return {"Color": c.b.const(MAGENTA), "Alpha": c.b.const(1.0)}
    if node.projection != "FLAT":
        raise Unsupported(f"its Image Texture '{node.name}' uses {node.projection.title()} projection, "
                          "which is not supported")
    vec = c.vector_or(ctx, node, "Vector", c.uv)
    mode = getattr(image, "alpha_mode", "STRAIGHT")
    data = image.colorspace_settings.is_data
    # Cycles keeps images with associated alpha (images.py associates straight alpha): the
    # Color output alone stays associated; with the Alpha output used it is unassociated.
    ext = EXTENSIONS.get(node.extension, 0)
    if alpha_used and mode in ("STRAIGHT", "PREMUL") and not data:
        ext |= UNASSOCIATE
    rgba = c.b.op(P.OP_TEX, 4, a=vec, b=INTERPOLATIONS.get(node.interpolation, 0), c=ext, p=k, ints=("b", "c"))
    col, alpha = c.b.part(rgba, 0, 3), c.b.part(rgba, 3)
    if mode == "NONE":
        alpha = c.b.const(1.0)
    return {"Color": col, "Alpha": alpha}


def _active_link_out(sock):
    return any(not lk.is_muted and lk.is_valid for lk in sock.links) if sock.is_linked else False


def _tex_environment(c, ctx, node, out):
    image = node.image
    k = c.images.index_of(image, c)[0] if image is not None else None
    if k is None:
        what = f"its Environment Texture '{node.name}' has no image" if image is None else \
            f"image '{image.name}' ({image.filepath or 'packed'}) is missing or empty"
        c.notes.append(f"{what}: it renders magenta")
        return {"Color": c.b.const(MAGENTA), "Alpha": c.b.const(1.0)}
    if node.projection != "EQUIRECTANGULAR":
        raise Unsupported(f"its Environment Texture's {node.projection.title()} projection is not supported")
    vec = c.vector_or(ctx, node, "Vector", lambda: c.b.attr(P.A_GEN, 3))
    rgba = c.b.op(P.OP_ENV, 4, a=vec, b=INTERPOLATIONS.get(node.interpolation, 0), c=EXTENSIONS["REPEAT"],
                  p=k, ints=("b", "c"))
    return {"Color": c.b.part(rgba, 0, 3), "Alpha": c.b.part(rgba, 3)}


def _tex_coord(c, ctx, node, out):
    name = out.name
    if name == "UV":
        return c.uv()
    if name == "Generated":
        return c.generated()
    if name == "Normal":
        return c.normal()
    if name == "Object":
        if getattr(node, "object", None) is not None:
            raise Unsupported("its Texture Coordinate's Object output relative to another object is not supported")
        c.attrs.needs_object = True
        return c.b.attr(P.A_OBJ, 3)
    if name == "Reflection":
        inc = c.b.attr(P.A_I, 3)
        neg = c.per_channel("MULTIPLY", inc, c.b.const(-1.0))
        return c.b.op(P.OP_VMATH, 3, a=neg, b=c.normal(), c=c.b.const(0.0), p=P.VMATH["REFLECT"])
    raise Unsupported(f"its Texture Coordinate's {name} output is not supported")


def _uvmap(c, ctx, node, out):
    return c.uv(node.uv_map)


def _geometry(c, ctx, node, out):
    offsets = {"Position": P.A_P, "Normal": P.A_N, "True Normal": P.A_NG, "Incoming": P.A_I}
    if out.name == "Tangent":
        return c.radial_tangent("Z")
    if out.name not in offsets:
        raise Unsupported(f"its Geometry node's {out.name} output is not supported")
    return c.b.attr(offsets[out.name], 3)


def _tangent(c, ctx, node, out):
    """Tangent node: radial about an object axis, or the UV map's MikkTSpace tangent (the hit's
    interpolated tangent made orthogonal to the normal, native/shading/hit.py)."""
    if node.direction_type == "RADIAL":
        return c.radial_tangent(node.axis)
    if c.world:
        return c.b.const((0.0, 0.0, 0.0))
    uvset = c.attrs.uv_set(node.uv_map)
    c.uses[0].add(node.uv_map)
    c.attrs.tangents.add(uvset)
    return c.b.attr(P.A_TANGENT + 4 * uvset, 3)


def _mapping(c, ctx, node, out):
    kind = node.vector_type
    v = c.input(ctx, node, "Vector", 3)
    loc = c.input(ctx, node, "Location", 3) if kind in ("POINT", "TEXTURE") else c.b.const((0.0, 0.0, 0.0))
    lrs = c.b.join([c.b.part(loc, i) for i in range(3)] +
                   [c.b.part(c.input(ctx, node, "Rotation", 3), i) for i in range(3)] +
                   [c.b.part(c.input(ctx, node, "Scale", 3), i) for i in range(3)])
    return c.b.op(P.OP_MAPPING, 3, a=v, b=lrs, p=P.MAPPING_TYPES[kind])


def _mix(c, ctx, node, out):
    """ShaderNodeMix (Blender 3.4+): float, vector or colour."""
    dt = node.data_type
    if dt == "FLOAT":
        t = c.input(ctx, node, "Factor_Float", 1)
        if node.clamp_factor:
            t = c.clamp01(t)
        a, b = c.input(ctx, node, "A_Float", 1), c.input(ctx, node, "B_Float", 1)
        return {"Result_Float": c.math("MULTIPLY_ADD", c.math("SUBTRACT", b, a), t, a)}
    if dt == "VECTOR":
        uniform = getattr(node, "factor_mode", "UNIFORM") == "UNIFORM"
        t = c.input(ctx, node, "Factor_Float" if uniform else "Factor_Vector", 1 if uniform else 3)
        if node.clamp_factor:
            t = c.clamp01(t)
        a, b = c.input(ctx, node, "A_Vector", 3), c.input(ctx, node, "B_Vector", 3)
        d = c.per_channel("SUBTRACT", b, a)
        return {"Result_Vector": c.per_channel("MULTIPLY_ADD", d, t, a)}
    if dt != "RGBA":
        raise Unsupported(f"its Mix node's {dt.title()} mode is not supported")
    t = c.input(ctx, node, "Factor_Float", 1)
    if node.clamp_factor:
        t = c.clamp01(t)
    res = c.b.op(P.OP_MIX, 3, a=t, b=c.input(ctx, node, "A_Color", 3), c=c.input(ctx, node, "B_Color", 3),
                 p=P.BLEND[node.blend_type])
    if node.clamp_result:
        res = c.clamp01(res)
    return {"Result_Color": res}


def _mix_rgb(c, ctx, node, out):
    t = c.clamp01(c.input(ctx, node, "Fac", 1))
    res = c.b.op(P.OP_MIX, 3, a=t, b=c.input(ctx, node, 1, 3), c=c.input(ctx, node, 2, 3),
                 p=P.BLEND[node.blend_type])
    return c.clamp01(res) if node.use_clamp else res


def _math(c, ctx, node, out):
    op = node.operation
    if op not in P.MATH:
        raise Unsupported(f"its Math node's {op.title()} operation is not supported")
    r = c.math(op, c.input(ctx, node, 0, 1), c.input(ctx, node, 1, 1), c.input(ctx, node, 2, 1))
    return c.clamp01(r) if node.use_clamp else r


_VM_COMPONENTWISE = {"ADD": "ADD", "SUBTRACT": "SUBTRACT", "MULTIPLY": "MULTIPLY", "DIVIDE": "DIVIDE",
                     "MULTIPLY_ADD": "MULTIPLY_ADD", "ABSOLUTE": "ABSOLUTE", "POWER": "POWER", "SIGN": "SIGN",
                     "MINIMUM": "MINIMUM", "MAXIMUM": "MAXIMUM", "FLOOR": "FLOOR", "CEIL": "CEIL",
                     "FRACTION": "FRACT", "MODULO": "MODULO", "WRAP": "WRAP", "SNAP": "SNAP", "SINE": "SINE",
                     "COSINE": "COSINE", "TANGENT": "TANGENT"}


def _vector_math(c, ctx, node, out):
    op = node.operation
    a = c.input(ctx, node, 0, 3)
    b = c.input(ctx, node, 1, 3)
    if op == "SCALE":
        v = c.per_channel("MULTIPLY", a, c.input(ctx, node, "Scale", 1))
    elif op in _VM_COMPONENTWISE:
        third = c.input(ctx, node, 2, 3) if op in ("MULTIPLY_ADD", "WRAP") else None
        v = c.per_channel(_VM_COMPONENTWISE[op], a, b, third)
    elif op in P.VMATH:
        k = P.VMATH[op]
        if op == "REFRACT":
            third = c.input(ctx, node, "Scale", 1)
        elif op == "FACEFORWARD":
            third = c.input(ctx, node, 2, 3)
        else:
            third = c.b.const(0.0)
        width = 1 if k in P.VMATH_SCALAR else 3
        v = c.b.op(P.OP_VMATH, width, a=a, b=b, c=third, p=k)
        if width == 1:
            return {"Value": v, "Vector": c.b.join([v, v, v])}
    else:
        raise Unsupported(f"its Vector Math node's {op.title()} operation is not supported")
    return {"Vector": v, "Value": c.b.const(0.0)}


def _separate_color(c, ctx, node, out):
    col = c.input(ctx, node, 0, 3)
    mode = getattr(node, "mode", "RGB")
    if node.type == "SEPHSV":
        mode = "HSV"
    if mode == "HSV":
        col = c.b.op(P.OP_COLOR, 3, a=col, p=P.COL_RGB2HSV)
    elif mode == "HSL":
        col = c.b.op(P.OP_COLOR, 3, a=col, p=P.COL_RGB2HSL)
    outs = [s.identifier for s in node.outputs]
    return {outs[i]: c.b.part(col, i) for i in range(3)}


def _combine_color(c, ctx, node, out):
    col = c.b.join([c.input(ctx, node, i, 1) for i in range(3)])
    mode = getattr(node, "mode", "RGB")
    if node.type == "COMBHSV":
        mode = "HSV"
    if mode == "HSV":
        return c.b.op(P.OP_COLOR, 3, a=col, p=P.COL_HSV2RGB)
    if mode == "HSL":
        return c.b.op(P.OP_COLOR, 3, a=col, p=P.COL_HSL2RGB)
    return col


def _separate_xyz(c, ctx, node, out):
    v = c.input(ctx, node, 0, 3)
    return {"X": c.b.part(v, 0), "Y": c.b.part(v, 1), "Z": c.b.part(v, 2)}


def _combine_xyz(c, ctx, node, out):
    return c.b.join([c.input(ctx, node, i, 1) for i in range(3)])


def _colour_attr(c, ctx, name):
    if c.world:
        return {"Color": c.b.const((0.0, 0.0, 0.0)), "Alpha": c.b.const(0.0)}
    c.uses[1].add(name)
    rgba = c.b.attr(P.A_COLOR + 4 * c.attrs.color_set(name), 4)
    return {"Color": c.b.part(rgba, 0, 3), "Alpha": c.b.part(rgba, 3)}


def _vertex_color(c, ctx, node, out):
    return _colour_attr(c, ctx, node.layer_name)


def _attribute(c, ctx, node, out):
    if node.attribute_type != "GEOMETRY":
        raise Unsupported(f"its Attribute node of type {node.attribute_type.title()} is not supported")
    name = node.attribute_name
    import bpy
    is_uv = any(name in me.uv_layers for me in bpy.data.meshes) and \
        not any(name in getattr(me, "color_attributes", ()) for me in bpy.data.meshes)
    res = {"Color": c.uv(name), "Alpha": c.b.const(1.0)} if is_uv else _colour_attr(c, ctx, name)
    col = res["Color"]
    # Cycles: the Fac output is the average of the attribute's components
    return {"Color": col, "Vector": col, "Fac": c.conv_value(col, "VECTOR", 1), "Alpha": res["Alpha"]}


def _normal_map(c, ctx, node, out):
    space = node.space
    if space not in P.NORMALMAP_SPACES:
        raise Unsupported(f"its Normal Map in {space.replace('_', ' ').title()} space is not supported")
    if space in ("OBJECT", "BLENDER_OBJECT", "TANGENT") and not c.world:
        c.attrs.needs_object_normal = True          # tangent space too: combined in object space
    strength = c.input(ctx, node, "Strength", 1)
    col = c.input(ctx, node, "Color", 3)
    uvset = 0
    if space == "TANGENT":
        if c.world:
            return c.normal()
        uvset = c.attrs.uv_set(node.uv_map)
        c.uses[0].add(node.uv_map)
        c.attrs.tangents.add(uvset)
    return c.b.op(P.OP_NORMALMAP, 3, a=strength, b=col, c=uvset, p=P.NORMALMAP_SPACES[space], ints=("c",))


def _bump(c, ctx, node, out):
    """Cycles' Bump (svm_bump): the Height evaluated at the hit and at two offset points (the
    program's bump banks), the normal tilted by the surface gradient of their differences."""
    normal = c.vector_or(ctx, node, "Normal", c.normal)
    h = node.inputs.get("Height")
    if h is None or _active_link(h) is None or c.world:
        return normal
    if c.b.bank != 0:
        raise Unsupported("its Bump node's Height depends on another Bump node, which is not supported")
    hs = []
    try:
        for bank in range(P.BUMP_BANKS):
            c.b.bank = bank
            hs.append(c.input(ctx, node, "Height", 1))
        c.b.bank = 1
        p1 = c.b.attr(P.A_P, 3)
        c.b.bank = 2
        p2 = c.b.attr(P.A_P, 3)
    finally:
        c.b.bank = 0
    if all(v.known for v in hs):
        return normal
    c.attrs.needs_position = True
    p0 = c.b.attr(P.A_P, 3)
    dx, dy = c.per_channel("SUBTRACT", p1, p0), c.per_channel("SUBTRACT", p2, p0)
    args = c.b.join([c.input(ctx, node, "Strength", 1), c.input(ctx, node, "Distance", 1)] + hs)
    dp = c.b.join([c.b.part(dx, i) for i in range(3)] + [c.b.part(dy, i) for i in range(3)])
    return c.b.op(P.OP_BUMP, 3, a=args, b=normal, c=dp, p=1 if node.invert else 0)


def _checker(c, ctx, node, out):
    vec = c.vector_or(ctx, node, "Vector", c.generated)
    args = c.b.join([c.b.part(c.input(ctx, node, "Color1", 3), i) for i in range(3)] +
                    [c.b.part(c.input(ctx, node, "Color2", 3), i) for i in range(3)] +
                    [c.input(ctx, node, "Scale", 1)])
    r = c.b.op(P.OP_CHECKER, 4, a=vec, b=args)
    return {"Color": c.b.part(r, 0, 3), "Fac": c.b.part(r, 3)}


def _color_ramp(c, ctx, node, out):
    ramp = node.color_ramp
    xs = np.linspace(0.0, 1.0, P.CURVE_N)
    table = np.array([tuple(ramp.evaluate(float(x))) for x in xs], np.float64)
    k = c.b.curve_table(table)
    flags = 1 if ramp.interpolation == "CONSTANT" else 0
    r = c.b.op(P.OP_CURVE, 4, a=c.input(ctx, node, "Fac", 1), b=-1, c=flags, p=k, ints=("b", "c"))
    return {"Color": c.b.part(r, 0, 3), "Alpha": c.b.part(r, 3)}


def _rgb_curves(c, ctx, node, out):
    m = node.mapping
    m.initialize()
    xs = np.linspace(0.0, 1.0, P.CURVE_N)
    cv = m.curves
    table = np.array([[m.evaluate(cv[i], m.evaluate(cv[3], float(x))) for i in range(3)] + [1.0] for x in xs])
    k = c.b.curve_table(table)
    r = c.b.op(P.OP_CURVE, 4, a=c.input(ctx, node, "Fac", 1), b=c.input(ctx, node, "Color", 3), c=2, p=k)
    return c.b.part(r, 0, 3)


def _fresnel(c, ctx, node, out):
    return c.b.op(P.OP_FRESNEL, 1, a=c.input(ctx, node, "IOR", 1), b=c.vector_or(ctx, node, "Normal", c.normal))


def _layer_weight(c, ctx, node, out):
    r = c.b.op(P.OP_LAYER, 2, a=c.input(ctx, node, "Blend", 1), b=c.vector_or(ctx, node, "Normal", c.normal))
    return {"Fresnel": c.b.part(r, 0), "Facing": c.b.part(r, 1)}


def _light_path(c, ctx, node, out):
    if out.name not in P.RAY_FLAGS:
        raise Unsupported(f"its Light Path's {out.name} output is not supported")
    return c.b.attr(P.A_RAY + P.RAY_FLAGS.index(out.name), 1)


def _map_range(c, ctx, node, out):
    if node.data_type != "FLOAT":
        raise Unsupported("its Map Range in Vector mode is not supported")
    args = c.b.join([c.input(ctx, node, i, 1) for i in range(1, 6)])
    return {"Result": c.b.op(P.OP_MAPRANGE, 1, a=c.input(ctx, node, 0, 1), b=args, c=1 if node.clamp else 0,
                             p=P.MAPRANGE_TYPES[node.interpolation_type], ints=("c",))}


def _clamp(c, ctx, node, out):
    v, lo, hi = (c.input(ctx, node, k, 1) for k in ("Value", "Min", "Max"))
    if node.clamp_type == "RANGE":
        lo, hi = c.math("MINIMUM", lo, hi), c.math("MAXIMUM", lo, hi)
    return c.math("CLAMP", v, lo, hi)


def _invert(c, ctx, node, out):
    return c.b.op(P.OP_INVERT, 3, a=c.input(ctx, node, "Fac", 1), b=c.input(ctx, node, "Color", 3))


def _gamma(c, ctx, node, out):
    return c.per_channel("GAMMA", c.input(ctx, node, "Color", 3), c.input(ctx, node, "Gamma", 1))


def _hue_sat(c, ctx, node, out):
    args = c.b.join([c.input(ctx, node, k, 1) for k in ("Hue", "Saturation", "Value", "Fac")])
    return c.b.op(P.OP_HSV, 3, a=c.input(ctx, node, "Color", 3), b=args)


def _bright_contrast(c, ctx, node, out):
    return c.b.op(P.OP_BRICON, 3, a=c.input(ctx, node, "Color", 3), b=c.input(ctx, node, "Bright", 1),
                  c=c.input(ctx, node, "Contrast", 1))


def _rgb_to_bw(c, ctx, node, out):
    return c.b.op(P.OP_BW, 1, a=c.input(ctx, node, "Color", 3))


_NODES = {
    "VALUE": _value, "RGB": _rgb, "TEX_IMAGE": _tex_image, "TEX_ENVIRONMENT": _tex_environment,
    "TEX_COORD": _tex_coord, "UVMAP": _uvmap, "NEW_GEOMETRY": _geometry, "TANGENT": _tangent, "MAPPING": _mapping, "MIX": _mix,
    "MIX_RGB": _mix_rgb, "MATH": _math, "VECT_MATH": _vector_math, "SEPARATE_COLOR": _separate_color,
    "SEPRGB": _separate_color, "SEPHSV": _separate_color, "COMBINE_COLOR": _combine_color,
    "COMBRGB": _combine_color, "COMBHSV": _combine_color, "SEPXYZ": _separate_xyz, "COMBXYZ": _combine_xyz,
    "VERTEX_COLOR": _vertex_color, "ATTRIBUTE": _attribute, "NORMAL_MAP": _normal_map, "BUMP": _bump,
    "TEX_CHECKER": _checker, "VALTORGB": _color_ramp, "CURVE_RGB": _rgb_curves, "FRESNEL": _fresnel,
    "LAYER_WEIGHT": _layer_weight, "LIGHT_PATH": _light_path, "MAP_RANGE": _map_range, "CLAMP": _clamp,
    "INVERT": _invert, "GAMMA": _gamma, "HUE_SAT": _hue_sat, "BRIGHTCONTRAST": _bright_contrast,
    "RGBTOBW": _rgb_to_bw,
}
SUPPORTED_NODES = frozenset(_NODES) | {"REROUTE", "GROUP", "GROUP_INPUT"}


# -- shaders ------------------------------------------------------------------------------------------

class Compiled:
    """The result of compile_material (see the module docstring)."""

    def __init__(self, program, kind, constants, node=None, uses=(frozenset(), frozenset()), subs=(), added=None):
        self.program = program
        self.kind = kind
        self.constants = constants
        self.node = node          # the shader node the inputs were read from (None: none)
        self.uses = uses          # (UV map names, colour attribute names) its program reads
        self.subs = subs          # kind "MIX": the two shaders' Compiled (program.O_MIX picks one per hit)
        self.added = added        # (Sheen BSDF node, its constants) added to node's lobes (_added_sheen), or None


def _shader_source(c, ctx, sock):
    """(node, ctx) of the shader node feeding shader input sock, through reroutes and groups."""
    for _ in range(256):
        link = _active_link(sock)
        if link is None:
            return None, ctx
        node, out = link.from_node, link.from_socket
        if node.type == "REROUTE":
            sock = node.inputs[0]
            continue
        if node.type == "GROUP" and not node.mute:
            tree = node.node_tree
            outs = [n for n in tree.nodes if n.type == "GROUP_OUTPUT"] if tree is not None else []
            gout = next((n for n in outs if n.is_active_output), outs[0] if outs else None)
            if gout is None:
                raise Unsupported(f"its node group '{tree.name if tree else node.name}' has no Group Output")
            sock = next(s for s in gout.inputs if s.identifier == out.identifier)
            ctx = ctx + (node,)
            continue
        if node.type == "GROUP_INPUT" and ctx:
            group_node = ctx[-1]
            sock = next(s for s in group_node.inputs if s.identifier == out.identifier)
            ctx = ctx[:-1]
            continue
        return node, ctx
    raise Unsupported("its shader links loop through reroutes or groups")


def _slot_inputs(kind):
    if kind == "PRINCIPLED":
        return {name: (P.OUTPUT_NAMES[name], name) for name in PRINCIPLED_INPUTS}
    if kind == "DIFFUSE":
        return {"Color": (P.O_BASE, "Base Color"), "Normal": (P.O_NORMAL, "Normal")}
    if kind == "GLOSSY":
        return {"Normal": (P.O_NORMAL, "Normal"), "Tangent": (P.O_TANGENT, "Tangent"),
                "Anisotropy": (P.O_ANISO, "Anisotropy"), "Rotation": (P.O_ANISO_ROT, "Rotation")}
    if kind == "EMISSION":
        return {"Color": (P.O_EMISSION, "Emission Color"), "Strength": (P.O_EMISSION_STRENGTH, "Emission Strength")}
    if kind == "SHEEN":
        return {"Normal": (P.O_NORMAL, "Normal")}
    return {}


def _sheen_outputs(c, node, ctx, names, constants) -> dict:
    """{O_SHEEN: max(weight, 0) × max(colour, 0), O_SHEEN_ROUGHNESS: clamp01(roughness)} of a
    shader's sheen inputs `names` (_SHEEN_INPUTS) where one varies over the surface, {} where all
    are constant (they stay the material's); the constant ones go to constants (the reduction's)."""
    vals = []
    for name, w in zip(names, (1, 3, 1)):
        sock = node.inputs.get(name) if name is not None else None
        if sock is None:
            if name is not None:
                return {}
            vals.append(c.b.const(1.0))
            continue
        v, _ = c.sock_value_or_default(ctx, sock, w)
        if v.known:
            constants[name] = v.const if w > 1 else v.const[0]
        vals.append(v)
    if all(v.known for v in vals):
        return {}
    weight = c.math("MAXIMUM", vals[0], c.b.const(0.0))
    col = c.per_channel("MAXIMUM", vals[1], c.b.const(0.0))
    return {P.O_SHEEN: c.b.join([c.math("MULTIPLY", c.b.part(col, i), weight) for i in range(3)]),
            P.O_SHEEN_ROUGHNESS: c.clamp01(vals[2])}


def _added_sheen(c, node, ctx):
    """(base node, its ctx, Sheen BSDF node, its ctx) of an Add Shader of a Principled or Diffuse
    BSDF and a Sheen BSDF (one closure: the sheen added to the base's lobes, as material.py
    reduces it), or None: another Add Shader, a Principled with a sheen of its own (one sheen lobe
    per closure), or a Sheen BSDF with a Normal of its own (one normal)."""
    n1, c1 = _shader_source(c, ctx, node.inputs[0])
    n2, c2 = _shader_source(c, ctx, node.inputs[1])
    for b, bc, s, sc in ((n1, c1, n2, c2), (n2, c2, n1, c1)):
        if b is None or s is None or b.mute or s.mute or s.type != "BSDF_SHEEN" or \
                b.type not in ("BSDF_PRINCIPLED", "BSDF_DIFFUSE") or _active_link(s.inputs["Normal"]) is not None:
            continue
        w = b.inputs.get("Sheen Weight")
        if w is not None and (_active_link(w) is not None or w.default_value != 0.0):
            continue
        return b, bc, s, sc
    return None


_KINDS = {"BSDF_PRINCIPLED": "PRINCIPLED", "BSDF_DIFFUSE": "DIFFUSE", "EMISSION": "EMISSION",
          "BSDF_TRANSPARENT": "TRANSPARENT", "HOLDOUT": "HOLDOUT", "BSDF_GLOSSY": "GLOSSY",
          "BSDF_ANISOTROPIC": "GLOSSY", "BSDF_SHEEN": "SHEEN"}
# A shader's sheen inputs (weight, colour, roughness; None: weight 1): compiled only where one
# varies (program.O_SHEEN = weight × colour, O_SHEEN_ROUGHNESS); constant, they stay the material's.
_SHEEN_INPUTS = {"PRINCIPLED": ("Sheen Weight", "Sheen Tint", "Sheen Roughness"), "SHEEN": (None, "Color", "Roughness")}
# The input that makes a kind's glossy lobe anisotropic (its Tangent is read when it is not 0).
_ANISOTROPY = {"PRINCIPLED": "Anisotropic", "GLOSSY": "Anisotropy"}


MAX_MIX_DEPTH = 3        # nested Mix Shaders between opaque shaders compiled as per-hit choices


def _mix_of_shaders(c, node, ctx, alpha, transp, material, images, attrs, warnings, depth):
    """A Mix Shader between two shaders that are not Transparent BSDFs, whose factor varies over
    the surface or whose sides have per-hit inputs: a Compiled of kind "MIX" whose program gives
    the factor (program.O_MIX) and the opacity, and the two sides compiled on their own (the
    kernels evaluate both sides as one closure, (1 − factor) side 1 + factor side 2, as Cycles
    evaluates every closure, where their lobes fit one closure (native/shading/mix_pairs.py);
    otherwise one side per hit with probability 1 − factor / factor). None when the constant
    reduction is exact (material.py mixes the two sides' lobes) or a side is something else."""
    if depth >= MAX_MIX_DEPTH:
        return None
    n1, ctx1 = _shader_source(c, ctx, node.inputs[1])
    n2, ctx2 = _shader_source(c, ctx, node.inputs[2])
    if n1 is None or n2 is None:
        return None
    fac = c.clamp01(c.input(ctx, node, "Fac", 1))
    subs = [compile_material(material, images, attrs, warnings, start=(n, cx), depth=depth + 1)
            for n, cx in ((n1, ctx1), (n2, ctx2))]
    if not all(s.kind in ("PRINCIPLED", "DIFFUSE", "MIX", "HOLDOUT") for s in subs):
        return None
    if any(s.kind != "MIX" and (s.program.constant_outputs()[P.O_EMISSION_STRENGTH] != 0.0
                                 or P.O_EMISSION_STRENGTH in _varying_outputs(s.program)) for s in subs):
        return None                      # emission stays with the constant reduction (light sampling)
    if fac.known and not any(needs_hit(s.program) for s in subs):
        return None                      # (a side's constant Alpha < 1 is per hit too)
    outputs = {P.O_MIX: fac}
    if alpha is not None:
        outputs[P.O_ALPHA] = alpha
    if transp is not None:
        outputs[P.O_TRANSP] = transp
    prog = c.b.finish(outputs, SLOT_DEFAULTS)
    prog.varying = True                  # it runs at every hit: it picks the side
    uses = (frozenset(c.uses[0]).union(*(s.uses[0] for s in subs)),
            frozenset(c.uses[1]).union(*(s.uses[1] for s in subs)))
    return Compiled(prog, "MIX", {}, None, uses, subs)


def _add_transparent(c, transp, above, weight, source) -> None:
    """transp (compile_material's [weight, tinted]) plus a transparent closure of weight `weight`
    under the opaque weight `above` (None: 1) of the Mix Shaders above it; source: its Transparent
    BSDF (node, group context), None for a white one (Principled's Alpha)."""
    w = weight if above is None else c.math("MULTIPLY", above, weight)
    col = c.b.const((1.0, 1.0, 1.0))
    if source is not None:
        node, ctx = source
        col = c.per_channel("MAXIMUM", c.input(ctx, node, "Color", 3), c.b.const(0.0))
    if not (col.known and tuple(col.const) == (1.0, 1.0, 1.0)):
        transp[1] = True
    transp[0] = c.b.join([c.math("ADD", c.b.part(transp[0], i), c.math("MULTIPLY", c.b.part(col, i), w))
                          for i in range(3)])


def _varying_outputs(prog) -> set:
    """The output slots a program writes by an instruction (per hit)."""
    written = {int(r[1]) for r in prog.code} if len(prog.code) else set()
    return {slot for slot in range(P.O_N) if int(prog.outs[slot]) in written}


def compile_material(material, images, attrs: Attributes, warnings: list, start=None, depth=0) -> Compiled:
    """The program of one Blender material (see the module docstring); messages to warnings.
    start: (shader node, group context) to compile from instead of the output's Surface (one
    side of a Mix Shader); depth: Mix Shaders above it."""
    c = _Compiler(material, images, attrs, warnings)
    tree = material.node_tree if material is not None and material.use_nodes else None
    out = tree.get_output_node("CYCLES") if tree is not None else None
    surface = out.inputs.get("Surface") if out is not None else None
    outputs, constants, kind, shader = {}, {}, None, None
    alpha = added = None
    # The transparent closures' weight (program.O_TRANSP): kept as [weight, tinted] while every
    # Transparent BSDF met is white (then 1 − Alpha in the kernels).
    transp = [c.b.const((0.0, 0.0, 0.0)), False]
    try:
        if start is not None:
            node, ctx = start
        else:
            node, ctx = _shader_source(c, (), surface) if surface is not None else (None, ())
        # A Mix Shader with a Transparent BSDF on one side: its factor is the opacity.
        for _ in range(8):
            if node is None or node.type != "MIX_SHADER" or node.mute:
                break
            n1, ctx1 = _shader_source(c, ctx, node.inputs[1])
            n2, ctx2 = _shader_source(c, ctx, node.inputs[2])
            t1 = n1 is not None and n1.type == "BSDF_TRANSPARENT"
            t2 = n2 is not None and n2.type == "BSDF_TRANSPARENT"
            if not (t1 or t2) or (t1 and t2):
                break
            fac = c.clamp01(c.input(ctx, node, "Fac", 1))
            keep = c.math("SUBTRACT", c.b.const(1.0), fac) if t2 else fac
            _add_transparent(c, transp, alpha, c.math("SUBTRACT", c.b.const(1.0), keep),
                             (n1, ctx1) if t1 else (n2, ctx2))
            alpha = keep if alpha is None else c.math("MULTIPLY", alpha, keep)
            node, ctx = (n2, ctx2) if t1 else (n1, ctx1)
        if node is not None and node.type == "MIX_SHADER" and not node.mute:
            mixed = _mix_of_shaders(c, node, ctx, alpha, transp[0] if transp[1] else None, material, images,
                                    attrs, warnings, depth)
            if mixed is not None:
                _report(c, material, warnings)
                return mixed
        if node is not None and node.type == "ADD_SHADER" and not node.mute:
            added = _added_sheen(c, node, ctx)
            if added is not None:
                node, ctx = added[0], added[1]
    except Unsupported as e:
        c.problems.append((e.what, "Surface", None))
        node, ctx = None, ()
    if node is not None:
        kind = _KINDS.get(node.type)
        shader = node
    if added is not None and kind is not None:
        added_consts = {}
        outputs.update(_sheen_outputs(c, added[2], added[3], _SHEEN_INPUTS["SHEEN"], added_consts))
        added = (added[2], added_consts)
    if kind is not None:
        for sock_name, (slot, label) in _slot_inputs(kind).items():
            sock = node.inputs.get(sock_name)
            if sock is None:
                continue
            w = P.OUTPUT_WIDTH.get(slot, 1)
            try:
                if slot in _ORIENTING and _active_link(sock) is None:
                    continue                      # see _ORIENTING
                v = c.sock_value(ctx, sock, w)
            except Unsupported as e:
                v = c.socket_default(sock, w)
                c.problems.append((e.what, label, v.const))
            if v.known:
                constants[sock_name] = v.const if w > 1 else v.const[0]
                if slot in _ANISO_SLOTS:
                    continue
            elif slot == P.O_ANISO:               # clamped as Cycles' closures: ANISO_ABSENT stays out of reach
                v = c.clamp01(v) if kind == "PRINCIPLED" else c.math(
                    "MINIMUM", c.math("MAXIMUM", v, c.b.const(-0.99)), c.b.const(0.99))
            outputs[slot] = v
        if any(s in outputs for s in _ANISO_SLOTS):
            for sock_name, (slot, label) in _slot_inputs(kind).items():
                if slot in _ANISO_SLOTS and slot not in outputs:
                    sock = node.inputs.get(sock_name)
                    outputs[slot] = c.b.const(float(constants.get(sock_name, sock.default_value if sock else 0.0)))
        if kind in _SHEEN_INPUTS:
            outputs.update(_sheen_outputs(c, node, ctx, _SHEEN_INPUTS[kind], constants))
        # The shader's other inputs (Coat Weight, Specular Tint, ...): constants only.
        slots = set(_slot_inputs(kind)) | set(_SHEEN_INPUTS.get(kind, ()))
        for sock in node.inputs:
            if sock.name in slots or sock.type == "SHADER" or not sock.enabled or _active_link(sock) is None:
                continue
            w = _sock_width(sock)
            if not w:
                continue
            v, ok = c.sock_value_or_default(ctx, sock, w)
            if not ok:
                continue
            if v.known:
                constants[sock.name] = v.const if w > 1 else v.const[0]
            else:
                v = c.socket_default(sock, w)
                c.problems.append((f"its {sock.name} input varies over the surface, which is only supported "
                                   "for Base Color, Metallic, Roughness, Emission, Alpha, the anisotropy, the "
                                   "sheen and the normals and tangent", sock.name, v.const))
        if kind == "TRANSPARENT":
            _add_transparent(c, transp, alpha, c.b.const(1.0), (node, ctx))
            outputs[P.O_ALPHA] = c.b.const(0.0)
        elif transp[1] and P.O_ALPHA in outputs:
            # Principled's Alpha: a white transparent closure of weight 1 − Alpha beneath the rest
            _add_transparent(c, transp, alpha, c.math("SUBTRACT", c.b.const(1.0), outputs[P.O_ALPHA]), None)
        aniso = node.inputs.get(_ANISOTROPY.get(kind, ""))
        amount = constants.get(aniso.name, aniso.default_value) if aniso is not None and aniso.enabled else 0.0
        if amount == 0.0 and P.O_ANISO not in outputs:
            outputs.pop(P.O_TANGENT, None)        # isotropic: no tangent is read
        elif P.O_TANGENT not in outputs:
            outputs[P.O_TANGENT] = c.radial_tangent("Z")
    if alpha is not None:
        outputs[P.O_ALPHA] = alpha if P.O_ALPHA not in outputs else c.math("MULTIPLY", alpha, outputs[P.O_ALPHA])
    if transp[1]:
        outputs[P.O_TRANSP] = transp[0]
    if P.O_ALPHA in outputs and outputs[P.O_ALPHA].known:
        constants["Alpha"] = outputs[P.O_ALPHA].const[0]
    if P.O_NORMAL not in outputs:
        outputs[P.O_NORMAL] = c.b.const((0.0, 0.0, 0.0))     # the hit's own normal
    prog = c.b.finish(outputs, SLOT_DEFAULTS)
    if any(s in outputs and outputs[s].known and np.any(np.asarray(outputs[s].const) != 0.0) for s in (P.O_TANGENT, P.O_COAT_NORMAL)):
        prog.varying = True      # a constant tangent or coat normal is read at the hits too
    _report(c, material, warnings)
    return Compiled(prog, kind, constants, shader, c.uses, added=added if kind is not None else None)


def _report(c, material, warnings: list) -> None:
    """The material's one message (what could not be compiled, and what renders instead)."""
    name = material.name if material is not None else "Default"
    parts = [f"{what}: {label} renders as the constant {_fmt(fb)}" if fb is not None else what
             for what, label, fb in c.problems] + c.notes
    if parts:
        warnings.append(f"material '{name}': " + "; ".join(dict.fromkeys(parts)))


def compile_world(world, images, warnings: list):
    """The Program of a world whose Surface is a Background node (export/world.py bakes it):
    O_EMISSION is the background colour, O_EMISSION_STRENGTH its strength (constants folded:
    `varying` False when nothing depends on the direction). None when the Surface is not a
    Background, or a node is not supported (warned)."""
    if world is None or not world.use_nodes or world.node_tree is None:
        return None
    out = world.node_tree.get_output_node("CYCLES")
    surface = out.inputs.get("Surface") if out is not None else None
    c = _Compiler(world, images, Attributes(), warnings, world=True)
    node = None
    try:
        node, ctx = _shader_source(c, (), surface) if surface is not None else (None, ())
        if node is None or node.type != "BACKGROUND":
            return None
        col = c.input(ctx, node, "Color", 3)
        strength = c.input(ctx, node, "Strength", 1)
    except Unsupported as e:
        what = "the world renders as a constant"
        if node is not None and node.type == "BACKGROUND":
            rgb = np.maximum(np.asarray(node.inputs["Color"].default_value[:3], np.float64)
                             * max(float(node.inputs["Strength"].default_value), 0.0), 0.0)
            what = f"the world renders as the constant {_fmt(tuple(rgb))} (its Background's own Color × Strength)"
        warnings.append(f"world '{world.name}': {e.what}: {what}")
        return None
    for n in c.notes:
        warnings.append(f"world '{world.name}': {n}")
    return c.b.finish({P.O_EMISSION: col, P.O_EMISSION_STRENGTH: strength}, SLOT_DEFAULTS)


# -- the constant reduction of a compiled shader --------------------------------------------------------

class _Sock:
    """A socket with a folded constant, for material.py's converter (never linked)."""
    is_linked = False
    links = ()

    def __init__(self, sock, value):
        self.name = sock.name
        self.type = sock.type
        self.enabled = sock.enabled
        dv = sock.default_value if hasattr(sock, "default_value") else 0.0
        if value is None:
            self.default_value = dv
        elif hasattr(dv, "__len__"):
            v = list(value) if hasattr(value, "__len__") else [value] * 3
            self.default_value = tuple(v[:3]) + tuple(dv)[3:] if len(dv) > 3 else tuple(v[:len(dv)])
        else:
            self.default_value = float(value if not hasattr(value, "__len__") else value[0])


class _Inputs(list):
    def get(self, name, default=None):
        return next((s for s in self if s.name == name), default)

    def __getitem__(self, key):
        if isinstance(key, str):
            s = self.get(key)
            if s is None:
                raise KeyError(key)
            return s
        return list.__getitem__(self, key)

    def __contains__(self, name):
        return self.get(name) is not None


class _Node:
    """The compiled shader node as material.py's converter reads it: every input a constant
    (folded through groups and value nodes; a varying one its own socket value, which the
    per-hit program replaces)."""

    def __init__(self, node, constants):
        self._node = node
        self.type = node.type
        self.name = node.name
        self.bl_idname = node.bl_idname
        self.mute = False
        self.distribution = getattr(node, "distribution", "MULTI_GGX")
        self.inputs = _Inputs(_Sock(s, constants.get(s.name)) for s in node.inputs if s.enabled)

    def as_pointer(self):
        return self._node.as_pointer()


def constant_material(compiled: Compiled, material, warnings: list):
    """native.scene.Material of a compiled shader (its constant reduction: material.py's
    mapping of the shader node with every input at its folded constant)."""
    from native import scene as native_scene
    from .material import _Converter
    name = material.name if material is not None else "Default"
    if compiled.kind in ("TRANSPARENT", "HOLDOUT"):
        # no lobes: a Transparent BSDF's program lets every ray through; a Holdout absorbs, and
        # where a camera path sees it the alpha falls (kernels/holdout.py)
        return native_scene.Material(name=name, diffuse=(0.0, 0.0, 0.0),
                                     holdout=1.0 if compiled.kind == "HOLDOUT" else 0.0)
    conv = _Converter(material, warnings, alpha_per_hit=True)
    node = _Node(compiled.node, compiled.constants)
    lobes = conv.shader(node)
    if compiled.added is not None:                    # an Add Shader's Sheen BSDF (_added_sheen)
        lobes = lobes + conv.shader(_Node(*compiled.added))
    return conv.reduce(lobes, node)
