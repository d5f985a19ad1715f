"""Blender node materials -> native.scene.Material (a fixed set of weighted lobes).

The node tree is walked from the Cycles material output's Surface input. Understood shader nodes
and how each maps onto the lobe slots of native.scene.Material:

    Diffuse BSDF     diffuse = Color, diffuse_roughness = Roughness (Cycles' Oren–Nayar; 0: Lambert).
    Glossy BSDF      glossy = Color, glossy_alpha = Roughness², glossy_fresnel "NONE",
                     glossy_distribution = the node's distribution: "MULTI_GGX" (Blender's
                     default, Cycles' energy compensation) or "GGX"; Beckmann and Ashikhmin–Shirley
                     are rendered as GGX (warning). Anisotropy a (clamped to ±0.99, Cycles):
                     glossy_aspect 1 / (1 − a) for a > 0, 1 + a below (αx = α / aspect along
                     the Tangent turned by Rotation, αy = α · aspect), glossy_rotation = Rotation.
    Glass BSDF       glass = Color, glass_alpha = Roughness², ior = IOR, glass_distribution as
                     above (Beckmann: GGX, warning).
    Sheen BSDF       sheen = Color, sheen_roughness = Roughness, added to the other lobes,
                     sheen_distribution = the node's: Cycles' microfiber sheen or Ashikhmin velvet.
    Emission         emission = Color × Strength.
    Principled BSDF  (Cycles' v2 layering, top to bottom; m = Metallic, t = Transmission Weight)
                     metallic:     glossy = Base Color (clamped to 1), fresnel "CONDUCTOR" (F82-tint,
                                   F0 = base, tint = Specular Tint clamped to 1, as Cycles)
                     transmission: glass = sqrt(Base Color) × t, glass_reflect = t (Cycles tints
                                   the refraction by sqrt(base) per interface and reflects
                                   white), glass_alpha = α, ior = IOR
                     dielectric:   diffuse = Base Color × (1 − t), diffuse_roughness = Diffuse
                                   Roughness (Blender 4.3+), glossy = Specular Tint × (1 − t)
                                   with fresnel "DIELECTRIC" at the IOR adjusted by Specular IOR
                                   Level (F0 = F0(IOR) · 2 · level, Cycles' rule), α = Roughness²
                     emission:     Emission Color × Emission Strength
                     coat:         coat = Coat Weight, coat_alpha = Coat Roughness², coat_ior,
                                   coat_tint (over every other lobe; its Coat Normal per hit)
                     anisotropy:   glossy_aspect = √(1 − 0.9 Anisotropic), glossy_rotation =
                                   Anisotropic Rotation (Cycles' Principled); the Tangent per hit
                                   (shader_graph.py: unlinked, Cycles' radial tangent about Z);
                                   textured, both per hit (program.O_ANISO); the transmission
                                   stays isotropic (Cycles' closure.h)
                     sheen:        sheen = Sheen Weight × Sheen Tint, sheen_roughness = Sheen
                                   Roughness, the top layer (over the coat)
                     Every lobe takes the node's distribution (Multiscatter GGX or GGX).
                     A fractional Metallic is rounded to 0 or 1 (one glossy lobe per material):
                     warning. Subsurface (treated as diffuse), Thin Film and Thin Wall (5.2) are ignored with a
                     warning when active; Alpha is the shader program's (shader_graph.py:
                     a pass-through per hit; without a program, Alpha < 1 renders opaque, with
                     a warning); the glass lobe is isotropic. A coat also covers what a Mix Shader adds to its Principled (one closure per material).
    Mix Shader       (1 − Fac) · Shader 1 + Fac · Shader 2: every lobe weight scaled and summed.
    Add Shader       Shader 1 + Shader 2.

Lobes are summed slot by slot. Where two components disagree on a scalar of the one lobe a slot
has (glossy α, glossy Fresnel mode, glass α, IOR) the value is a weighted mean (α, IOR; weights =
luminance of the lobe weights) or the dominant component's (Fresnel mode), with a warning.

Constant inputs only. An input linked to an RGB, Value or Reroute node is followed (their outputs
are constants). Any other link (a texture, a maths node, a node group, ...) gives a warning naming
the material and the node, and the socket's own default value is used instead. A shader node we
do not understand gives a warning and a grey diffuse (0.8) in its place. A material without a
node tree uses its viewport colour as a diffuse colour (as Cycles does); a missing material is
Cycles' default surface (default_material: a grey diffuse before Blender 5.0, a default Principled
BSDF from 5.0).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from native import scene as native_scene

GREY = (0.8, 0.8, 0.8)
REC709_Y = np.array([0.2126, 0.7152, 0.0722])  # luminance weights of linear Rec. 709


# The inputs of a new Principled BSDF node (the same in Blender 4.5 and 5.2), those _Converter
# .principled reads: the surface Cycles gives objects without a material from Blender 5.0 on.
PRINCIPLED_DEFAULTS = {
    "Base Color": (0.8, 0.8, 0.8), "Metallic": 0.0, "Roughness": 0.5, "IOR": 1.5, "Alpha": 1.0,
    "Diffuse Roughness": 0.0, "Subsurface Weight": 0.0, "Specular IOR Level": 0.5,
    "Specular Tint": (1.0, 1.0, 1.0), "Anisotropic": 0.0, "Anisotropic Rotation": 0.0,
    "Transmission Weight": 0.0, "Coat Weight": 0.0, "Coat Roughness": 0.03, "Coat IOR": 1.5,
    "Coat Tint": (1.0, 1.0, 1.0), "Sheen Weight": 0.0, "Sheen Roughness": 0.5, "Sheen Tint": (1.0, 1.0, 1.0),
    "Emission Color": (1.0, 1.0, 1.0), "Emission Strength": 0.0, "Thin Film Thickness": 0.0,
}
DEFAULT_PRINCIPLED_SINCE = (5, 0, 0)  # the first Blender whose Cycles gives them a Principled BSDF


class _Socket:
    """An unlinked input socket holding `default_value`, as Blender stores it (float32)."""
    is_linked = False

    def __init__(self, value):
        f32 = lambda x: float(np.float32(x))  # noqa: E731
        self.default_value = tuple(map(f32, value)) if isinstance(value, tuple) else f32(value)


class _DefaultPrincipled:
    """A Principled BSDF node as Blender creates it (PRINCIPLED_DEFAULTS, Multiscatter GGX)."""
    type, name, distribution, subsurface_method = "BSDF_PRINCIPLED", "Principled BSDF", "MULTI_GGX", "RANDOM_WALK"

    def __init__(self):
        self.inputs = {k: _Socket(v) for k, v in PRINCIPLED_DEFAULTS.items()}


def default_material(name: str = "Default", blender=None) -> "native_scene.Material":
    """Cycles' surface for objects without a material in Blender `blender` (a version tuple;
    None: the running one): a grey (0.8) diffuse before DEFAULT_PRINCIPLED_SINCE, a default
    Principled BSDF from then on (measured: a material-less plane under a sun renders in Cycles
    5.0.1, 5.1.2 and 5.2.3 as a new Principled BSDF does, in 4.5.17 as a 0.8 Diffuse BSDF)."""
    if blender is None:
        import bpy
        blender = tuple(bpy.app.version)
    if tuple(blender) < DEFAULT_PRINCIPLED_SINCE:
        return native_scene.Material(name=name, diffuse=GREY)
    node = _DefaultPrincipled()
    conv = _Converter(native_scene.Material(name=name), [])
    return conv.reduce(conv.principled(node), node)


def _lum(rgb) -> float:
    return float(np.dot(np.asarray(rgb, np.float64), REC709_Y))


def alpha_from_roughness(roughness: float) -> float:
    """GGX α = roughness², roughness clamped to [0, 1] (Cycles)."""
    r = min(max(float(roughness), 0.0), 1.0)
    return r * r


def f0_from_ior(ior: float) -> float:
    return ((ior - 1.0) / (ior + 1.0)) ** 2


def ior_from_f0(f0: float) -> float:
    s = math.sqrt(min(max(f0, 0.0), 0.99))
    return (1.0 + s) / (1.0 - s)


@dataclass
class Lobes:
    """A linear combination of lobes before it is reduced to one native Material.

    diffuse, emission: (3,) float64 weights. glossy: list of (weight (3,), alpha, fresnel, ior or
    None, distribution, Multiscatter colour (3,) or None, F82 tint (3,), anisotropic aspect,
    rotation (turns)); glass: list of (weight
    (3,), alpha, ior, distribution, Multiscatter colour (3,), reflection weight (3,)); diffuse_sigma: list of (weight (3,),
    Oren–Nayar roughness) of the diffuse components; coat: list of (weight, alpha, IOR, tint (3,));
    sheen: list of (colour (3,), roughness, "LAYER" (Principled) or "ADDED", distribution); holdout: the
    Holdout closures' weight (Cycles' holdout_weight). A weight scales with Mix Shaders;
    the colours do not (Cycles' F_ss is the closure's colour, not its mix weight).
    """
    diffuse: np.ndarray = field(default_factory=lambda: np.zeros(3))
    emission: np.ndarray = field(default_factory=lambda: np.zeros(3))
    glossy: list = field(default_factory=list)
    glass: list = field(default_factory=list)
    diffuse_sigma: list = field(default_factory=list)
    coat: list = field(default_factory=list)
    sheen: list = field(default_factory=list)
    holdout: float = 0.0

    def scaled(self, s: float) -> "Lobes":
        return Lobes(self.diffuse * s, self.emission * s,
                     [(g[0] * s,) + tuple(g[1:]) for g in self.glossy],
                     [(g[0] * s,) + tuple(g[1:5]) + (g[5] * s,) for g in self.glass],
                     [(w * s, r) for w, r in self.diffuse_sigma],
                     [(c[0] * s,) + tuple(c[1:]) for c in self.coat],
                     [(c[0] * s,) + tuple(c[1:]) for c in self.sheen], self.holdout * s)

    def __add__(self, other: "Lobes") -> "Lobes":
        return Lobes(self.diffuse + other.diffuse, self.emission + other.emission,
                     self.glossy + other.glossy, self.glass + other.glass,
                     self.diffuse_sigma + other.diffuse_sigma, self.coat + other.coat,
                     self.sheen + other.sheen, self.holdout + other.holdout)


def _rgb(value) -> np.ndarray:
    v = np.asarray(tuple(value), np.float64).ravel()
    return v[:3] if len(v) >= 3 else np.full(3, float(v[0]) if len(v) else 0.0)


class _Converter:
    """alpha_per_hit: the material's shader program carries its Alpha (shader_graph.py: a
    pass-through of probability 1 − Alpha per hit), so an Alpha < 1 is not a loss here."""

    def __init__(self, material, warnings: list, alpha_per_hit: bool = False):
        self.mat = material
        self.warnings = warnings
        self.stack = set()
        self.alpha_per_hit = alpha_per_hit

    def warn(self, node, text: str) -> None:
        self.warnings.append(f"material '{self.mat.name}', node '{node.name}': {text}")

    # -- constant inputs ------------------------------------------------------------------------
    def value(self, node, name: str):
        """The constant value of input `name` of `node` (float or (3,) array)."""
        sock = node.inputs.get(name)
        if sock is None:
            raise KeyError(name)
        return self._socket_value(node, sock)

    def _socket_value(self, node, sock):
        default = sock.default_value
        default = _rgb(default) if hasattr(default, "__len__") else float(default)
        link = _active_link(sock)
        if link is None:
            return default
        src = link.from_node
        seen = 0
        while src.type == "REROUTE" and seen < 64:
            inner = _active_link(src.inputs[0]) if src.inputs else None
            if inner is None:  # an unconnected reroute: Cycles reads the socket's default value
                return default
            src, seen = inner.from_node, seen + 1
        if src.type in ("RGB", "VALUE") and not src.mute:
            out = src.outputs[0].default_value
            out = _rgb(out) if hasattr(out, "__len__") else float(out)
            if isinstance(default, float) and not isinstance(out, float):  # colour into a value
                out = float(np.dot(out, REC709_Y))
            elif not isinstance(default, float) and isinstance(out, float):  # value into a colour
                out = np.full(3, out)
            return out
        self.warn(node, f"input '{sock.name}' is linked to '{src.name}' ({src.bl_idname}), which is "
                        f"not a constant: using the socket's own value {_fmt(default)}")
        return default

    # -- shader graph ---------------------------------------------------------------------------
    def shader_socket(self, node, sock) -> Lobes:
        """The lobes of whatever is connected to shader input `sock` of `node` (none: nothing)."""
        link = _active_link(sock)
        if link is None:
            return Lobes()
        src = link.from_node
        seen = 0
        while src.type == "REROUTE" and seen < 64:
            inner = _active_link(src.inputs[0]) if src.inputs else None
            if inner is None:
                return Lobes()
            src, seen = inner.from_node, seen + 1
        if link.from_socket.type != "SHADER" and src.type != "REROUTE":
            self.warn(src, f"output '{link.from_socket.name}' is not a shader but is connected to "
                           f"'{sock.name}' of '{node.name}': using a grey diffuse")
            return Lobes(diffuse=np.array(GREY))
        return self.shader(src)

    def shader(self, node) -> Lobes:
        if node.as_pointer() in self.stack:  # cycles are impossible in valid trees; be safe
            self.warn(node, "the node tree has a cycle: using a grey diffuse")
            return Lobes(diffuse=np.array(GREY))
        self.stack.add(node.as_pointer())
        try:
            handler = _HANDLERS.get(node.type)
            if node.mute or handler is None:
                what = "is muted" if node.mute else f"({node.bl_idname}) is not supported"
                self.warn(node, f"shader node {what}: using a grey diffuse in its place")
                return Lobes(diffuse=np.array(GREY))
            return handler(self, node)
        finally:
            self.stack.discard(node.as_pointer())

    # -- node kinds -----------------------------------------------------------------------------
    def diffuse(self, node) -> Lobes:
        c = _clamp0(self.value(node, "Color"))
        return Lobes(diffuse=c, diffuse_sigma=[(c, min(max(self.value(node, "Roughness"), 0.0), 1.0))])

    def distribution(self, node) -> str:
        """The node's microfacet distribution as native.scene.DISTRIBUTIONS: Multiscatter GGX or
        GGX; the others are rendered as GGX (warning)."""
        d = getattr(node, "distribution", "MULTI_GGX")
        if d in native_scene.DISTRIBUTIONS:
            return d
        self.warn(node, f"the {d.replace('_', ' ').title()} distribution is not supported: rendered as GGX")
        return "GGX"

    def glossy(self, node) -> Lobes:
        aspect, rotation = 1.0, 0.0
        if "Anisotropy" in node.inputs and abs(self.value(node, "Anisotropy")) > 1e-4:  # Cycles' isotropic cut
            k = min(max(self.value(node, "Anisotropy"), -0.99), 0.99)
            aspect = 1.0 / (1.0 - k) if k > 0.0 else 1.0 + k
            rotation = self.value(node, "Rotation") if "Rotation" in node.inputs else 0.0
        a = alpha_from_roughness(self.value(node, "Roughness"))
        c = _clamp0(self.value(node, "Color"))
        return Lobes(glossy=[(c, a, "NONE", None, self.distribution(node), c, np.ones(3), aspect, rotation)])

    def glass(self, node) -> Lobes:
        a = alpha_from_roughness(self.value(node, "Roughness"))
        c = _clamp0(self.value(node, "Color"))
        return Lobes(glass=[(c, a, max(self.value(node, "IOR"), 1e-3), self.distribution(node), c, c)])

    def sheen(self, node) -> Lobes:
        d = getattr(node, "distribution", "MICROFIBER")
        r = min(max(self.value(node, "Roughness"), 0.0), 1.0)
        return Lobes(sheen=[(_clamp0(self.value(node, "Color")), r, "ADDED",
                             d if d in native_scene.SHEEN_DISTRIBUTIONS else "MICROFIBER")])

    def emission(self, node) -> Lobes:
        return Lobes(emission=_clamp0(self.value(node, "Color") * max(self.value(node, "Strength"), 0.0)))

    def mix(self, node) -> Lobes:
        fac = min(max(self.value(node, "Fac"), 0.0), 1.0)
        s1, s2 = node.inputs[1], node.inputs[2]
        out = Lobes()
        if fac < 1.0:
            out = out + self.shader_socket(node, s1).scaled(1.0 - fac)
        if fac > 0.0:
            out = out + self.shader_socket(node, s2).scaled(fac)
        return out

    def add(self, node) -> Lobes:
        return self.shader_socket(node, node.inputs[0]) + self.shader_socket(node, node.inputs[1])

    def principled(self, node) -> Lobes:
        v = lambda name: self.value(node, name)  # noqa: E731
        base = _clamp0(v("Base Color"))
        metallic = min(max(v("Metallic"), 0.0), 1.0)
        t = min(max(v("Transmission Weight"), 0.0), 1.0)
        alpha = alpha_from_roughness(v("Roughness"))
        ior = max(v("IOR"), 1e-3)
        for name, what in (("Subsurface Weight", "subsurface (rendered as diffuse)"),
                           ("Thin Film Thickness", "thin film"), ("Thin Wall", "thin wall (Blender 5.2)")):
            if name in node.inputs and v(name) > 0.0:
                self.warn(node, f"{what} is not supported and ignored")
        if v("Alpha") < 1.0 and not self.alpha_per_hit:
            self.warn(node, "Alpha < 1 (transparency) is not supported: rendered opaque")
        out = Lobes(emission=_clamp0(v("Emission Color") * max(v("Emission Strength"), 0.0)))
        aspect, rotation = 1.0, 0.0
        if "Anisotropic" in node.inputs and v("Anisotropic") > 0.0:
            aspect = math.sqrt(1.0 - 0.9 * min(v("Anisotropic"), 1.0))
            rotation = v("Anisotropic Rotation")
        if "Coat Weight" in node.inputs and v("Coat Weight") > 0.0:
            out.coat.append((min(v("Coat Weight"), 1.0), alpha_from_roughness(v("Coat Roughness")),
                             max(v("Coat IOR"), 1.0), _clamp0(v("Coat Tint"))))
        if "Sheen Weight" in node.inputs and v("Sheen Weight") > 0.0:
            out.sheen.append((v("Sheen Weight") * _clamp0(v("Sheen Tint")),
                              min(max(v("Sheen Roughness"), 0.0), 1.0), "LAYER", "MICROFIBER"))
        if 0.0 < metallic < 1.0:
            rounded = 1.0 if metallic >= 0.5 else 0.0
            self.warn(node, f"Metallic {metallic:.3g} is rounded to {rounded:.0f} "
                            "(only metallic 0 or 1 is exact)")
            metallic = rounded
        dist = self.distribution(node)
        if metallic == 1.0:  # metallic layer: F82-tint with F0 = base colour, tint = Specular Tint
            tint = np.minimum(_clamp0(v("Specular Tint")), 1.0)
            out.glossy.append((np.minimum(base, 1.0), alpha, "CONDUCTOR", None, dist, None, tint, aspect, rotation))
            return out
        if t > 0.0:  # transmission layer
            tr = np.sqrt(np.minimum(base, 1.0))
            out.glass.append((tr * t, alpha, ior, dist, tr, np.full(3, t)))
        if t < 1.0:  # dielectric specular over diffuse
            level = max(v("Specular IOR Level"), 0.0)
            eta = ior
            if level != 0.5:  # Cycles: F0 scaled by 2·level, IOR recomputed from it
                eta = ior_from_f0(f0_from_ior(ior) * 2.0 * level)
                if ior < 1.0:
                    eta = 1.0 / eta
            tint = _clamp0(v("Specular Tint"))
            out.diffuse = out.diffuse + base * (1.0 - t)
            if "Diffuse Roughness" in node.inputs:
                sigma = min(max(v("Diffuse Roughness"), 0.0), 1.0)
                out.diffuse_sigma.append((base * (1.0 - t), sigma))
            out.glossy.append((tint * (1.0 - t), alpha, "DIELECTRIC", eta, dist, None, np.ones(3), aspect, rotation))
        return out

    # -- reduction to one native Material -------------------------------------------------------
    def reduce(self, lobes: Lobes, anchor) -> "native_scene.Material":
        m = native_scene.Material(name=self.mat.name, diffuse=tuple(map(float, lobes.diffuse)),
                                  emission=tuple(map(float, lobes.emission)), holdout=min(lobes.holdout, 1.0))
        iors = []  # (ior, weight) of every lobe that uses `ior`
        if lobes.coat:
            w = [c[0] for c in lobes.coat]
            m.coat = float(min(sum(w), 1.0))
            m.coat_alpha = _weighted(self, anchor, [c[1] for c in lobes.coat], w, "coat roughness")
            m.coat_ior = _weighted(self, anchor, [c[2] for c in lobes.coat], w, "coat IOR")
            m.coat_tint = _mean_rgb([c[3] for c in lobes.coat], w)
        if lobes.sheen:
            w = [_lum(c[0]) for c in lobes.sheen]
            m.sheen = tuple(map(float, sum(c[0] for c in lobes.sheen)))
            m.sheen_roughness = _weighted(self, anchor, [c[1] for c in lobes.sheen], w, "sheen roughness")
            m.sheen_layered = _dominant(self, anchor, [c[2] for c in lobes.sheen], w, "sheen layering") == "LAYER"
            m.sheen_distribution = _dominant(self, anchor, [c[3] for c in lobes.sheen], w, "sheen distribution")
        if lobes.diffuse_sigma:
            m.diffuse_roughness = _weighted(self, anchor, [r for _, r in lobes.diffuse_sigma],
                                            [_lum(w) for w, _ in lobes.diffuse_sigma], "diffuse roughness")
        if lobes.glossy:
            w = [_lum(g[0]) for g in lobes.glossy]
            m.glossy = tuple(map(float, sum(g[0] for g in lobes.glossy)))
            m.glossy_alpha = _weighted(self, anchor, [g[1] for g in lobes.glossy], w, "glossy roughness")
            modes = {}
            for g, wi in zip(lobes.glossy, w):
                modes[g[2]] = modes.get(g[2], 0.0) + wi
            m.glossy_fresnel = max(modes, key=modes.get)
            if len(modes) > 1:
                self.warn(anchor, f"glossy lobes with different Fresnel modes ({', '.join(sorted(modes))}) "
                                  f"are merged into one with '{m.glossy_fresnel}'")
            iors += [(g[3], wi) for g, wi in zip(lobes.glossy, w) if g[3] is not None]
            m.glossy_distribution = _dominant(self, anchor, [g[4] for g in lobes.glossy], w, "glossy distribution")
            m.glossy_f82_tint = _mean_rgb([g[6] for g in lobes.glossy], w)
            m.glossy_aspect = _weighted(self, anchor, [g[7] for g in lobes.glossy], w, "anisotropy")
            m.glossy_rotation = _weighted(self, anchor, [g[8] for g in lobes.glossy], w, "anisotropic rotation")
            plain = [(g[5], wi) for g, wi in zip(lobes.glossy, w) if g[5] is not None]
            if m.glossy_fresnel == "NONE" and plain:  # (the Fresnel modes derive theirs)
                m.glossy_ms_color = _mean_rgb([c for c, _ in plain], [wi for _, wi in plain])
        if lobes.glass:
            w = [_lum(g[0]) for g in lobes.glass]
            m.glass = tuple(map(float, sum(g[0] for g in lobes.glass)))
            m.glass_alpha = _weighted(self, anchor, [g[1] for g in lobes.glass], w, "glass roughness")
            iors = [(g[2], wi) for g, wi in zip(lobes.glass, w)] + iors
            m.glass_distribution = _dominant(self, anchor, [g[3] for g in lobes.glass], w, "glass distribution")
            m.glass_ms_color = _mean_rgb([g[4] for g in lobes.glass], w)
            refl = tuple(map(float, sum(g[5] for g in lobes.glass)))
            m.glass_reflect = None if np.allclose(refl, m.glass, rtol=0, atol=1e-12) else refl
        if iors:
            m.ior = _weighted(self, anchor, [i for i, _ in iors], [wi for _, wi in iors], "IOR")
        return m


def _weighted(conv, anchor, values, weights, what: str) -> float:
    values = [float(x) for x in values]
    if max(values) - min(values) <= 1e-6 * max(1.0, abs(max(values))):
        return values[0]
    ws = np.asarray(weights, np.float64)
    ws = ws if ws.sum() > 0 else np.ones(len(values))
    mean = float(np.dot(ws, values) / ws.sum())
    conv.warn(anchor, f"lobes with different {what} ({', '.join(f'{x:.3g}' for x in values)}) "
                      f"share one slot: using their weighted mean {mean:.3g}")
    return mean


def _dominant(conv, anchor, values, weights, what: str) -> str:
    """The value with the largest summed weight; a warning when the lobes disagree."""
    tot = {}
    for x, wi in zip(values, weights):
        tot[x] = tot.get(x, 0.0) + wi
    best = max(tot, key=tot.get)
    if len(tot) > 1:
        conv.warn(anchor, f"lobes with different {what} ({', '.join(sorted(tot))}) share one slot: using '{best}'")
    return best


def _mean_rgb(colours, weights) -> tuple:
    """Weighted mean (weights: lobe luminances; all zero: plain mean) of (3,) colours, as a tuple."""
    ws = np.asarray(weights, np.float64)
    ws = ws if ws.sum() > 0 else np.ones(len(colours))
    return tuple(map(float, np.tensordot(ws / ws.sum(), np.asarray(colours, np.float64), axes=1)))


def _clamp0(rgb) -> np.ndarray:
    return np.maximum(_rgb(rgb) if not isinstance(rgb, np.ndarray) else rgb, 0.0)


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def _active_link(sock):
    """The enabled link into an input socket, or None."""
    if not sock.is_linked:
        return None
    for link in sock.links:
        if not link.is_muted and link.is_valid:
            return link
    return None


_HANDLERS = {
    "BSDF_DIFFUSE": _Converter.diffuse,
    "BSDF_GLOSSY": _Converter.glossy,
    "BSDF_ANISOTROPIC": _Converter.glossy,
    "BSDF_GLASS": _Converter.glass,
    "EMISSION": _Converter.emission,
    "BSDF_SHEEN": _Converter.sheen,
    "MIX_SHADER": _Converter.mix,
    "ADD_SHADER": _Converter.add,
    "BSDF_PRINCIPLED": _Converter.principled,
    # Holdout: no light leaves it; where a camera path sees it the alpha falls (kernels/holdout.py).
    "HOLDOUT": lambda self, node: Lobes(holdout=1.0),
}


def convert_material(material, warnings: list) -> "native_scene.Material":
    """One Blender material as a native Material; problems are appended to `warnings`.

    material None -> Cycles' default surface (default_material). See the module docstring.
    """
    if material is None:
        return default_material()
    conv = _Converter(material, warnings)
    tree = material.node_tree if material.use_nodes else None
    if tree is None:
        return native_scene.Material(name=material.name, diffuse=tuple(float(c) for c in material.diffuse_color[:3]))
    out = tree.get_output_node("CYCLES")
    if out is None:
        warnings.append(f"material '{material.name}': no material output node: rendered black")
        return native_scene.Material(name=material.name, diffuse=(0.0, 0.0, 0.0))
    surface = out.inputs.get("Surface")
    if surface is None or _active_link(surface) is None:  # Cycles: no surface shader is black
        return native_scene.Material(name=material.name, diffuse=(0.0, 0.0, 0.0))
    lobes = conv.shader_socket(out, surface)
    for name in ("Volume", "Displacement"):
        sock = out.inputs.get(name)
        if sock is not None and _active_link(sock) is not None:
            conv.warn(out, f"the {name.lower()} input is not supported and ignored")
    m = conv.reduce(lobes, out)
    if m.glossy_aspect != 1.0:          # (shader_graph.py gives a lone Principled or Glossy its tangent)
        conv.warn(out, "anisotropy under a Mix or Add Shader is not supported: rendered isotropic")
        m = dataclasses.replace(m, glossy_aspect=1.0, glossy_rotation=0.0)
    return m
