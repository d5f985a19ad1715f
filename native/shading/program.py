"""The shader program format: what a compiled node tree is, for the kernels (after Cycles' SVM,
intern/cycles/kernel/svm/svm.h: nodes become instructions over a register array, constant
inputs are folded at compile time, scene/shader_graph.cpp).

A program is a list of instructions, each one int32 row (op, dst, a, b, c, p), over a float64
register array `regs` (R,). Operands a, b, c are register indices (a vector is 3 consecutive
registers, an RGBA 4) or small integers where the opcode says so; p is an opcode parameter (the
Math operation, the blend type, the image index, ...). Before the first instruction, regs is
`init` (R,): the folded constants at their registers, zeros elsewhere. The hit's attributes are
a float64 array `attrs` (ATTR_N,) laid out as A_* below; OP_ATTR copies from it.

Outputs: `outs` (O_N,) int32, the register holding each lobe input O_* (Principled's inputs and
the Mix Shader factors; a constant output points at a constant register). `varying` says whether
any output depends on the hit; a program that does not is a constant material and never runs.

All programs of a scene are packed into one set of arrays (`pack`):
    code   (I, 6) int32     every program's instructions, one after another
    init   (Rtot,) float64  every program's initial registers
    table  (M, 4) int64     per material: code offset, code length, init offset, register count
    outs   (M, O_N) int32   per material: output registers
    varying (M,) bool
    curves (C·CURVE_N, 4) float64  sampled Color Ramp / RGB Curves tables (RGBA rows)
Material m without a program has code length 0 and varying False.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# -- hit attributes (attrs layout) ------------------------------------------------------------------
MAX_UV = 4
MAX_COLOR = 4
A_P = 0           # world position (3)
A_N = 3           # shading normal, world space (3)
A_NG = 6          # geometric normal (3)
A_I = 9           # incoming: unit vector from the hit toward the ray origin (3)
A_GEN = 12        # generated coordinates (3): the object's bounding box mapped to [0, 1]³
A_OBJ = 15        # object coordinates (3)
A_RAY = 18        # Light Path: camera, shadow, diffuse, glossy, singular, reflection, transmission, depth
A_UV = 26         # MAX_UV sets of (u, v, 0)
A_COLOR = A_UV + 3 * MAX_UV          # MAX_COLOR sets of RGBA
A_TANGENT = A_COLOR + 4 * MAX_COLOR  # MAX_UV sets of (tangent xyz, bitangent sign), world space
A_OBJN = A_TANGENT + 4 * MAX_UV      # the object's normal matrix (M₃⁻ᵀ, 3 × 3 row-major): object -> world
A_POS = A_OBJN + 9       # world position interpolated from the corners (3; the bump banks' P)
ATTR_BANK = A_POS + 3
# Bump (Cycles' svm_bump): the Height input is evaluated three times, on the hit's attributes
# (bank 0) and on those at the barycentrics offset by BUMP_DELTA along each edge (banks 1, 2:
# attrs[bank · ATTR_BANK + A_*]); the finite differences give the surface gradient.
BUMP_BANKS = 3
BUMP_DELTA = 1e-3
ATTR_N = BUMP_BANKS * ATTR_BANK
RAY_FLAGS = ("Is Camera Ray", "Is Shadow Ray", "Is Diffuse Ray", "Is Glossy Ray", "Is Singular Ray",
             "Is Reflection Ray", "Is Transmission Ray", "Ray Depth")

# -- outputs (the lobe inputs a program computes) ---------------------------------------------------
O_BASE = 0            # Base Color (3)
O_METALLIC = 3
O_ROUGHNESS = 4
O_IOR = 5
O_TRANSMISSION = 6
O_EMISSION = 7        # Emission Color (3)
O_EMISSION_STRENGTH = 10
O_ALPHA = 11
O_NORMAL = 12         # shading normal, world space (3); (0, 0, 0): the hit's own normal
O_MIX = 15            # MAX_MIX Mix Shader factors
MAX_MIX = 4
O_TANGENT = O_MIX + MAX_MIX   # the anisotropic glossy lobe's tangent, world space (3); (0, 0, 0): none
O_COAT_NORMAL = O_TANGENT + 3  # the coat's own normal, world space (3); (0, 0, 0): the closure's normal
O_TRANSP = O_COAT_NORMAL + 3   # the transparent closures' weight (3); < 0: white, 1 − Alpha
O_ANISO = O_TRANSP + 3         # the glossy lobe's Anisotropic (Principled) / Anisotropy (Glossy) per hit
O_ANISO_ROT = O_ANISO + 1      # its Rotation (turns) per hit, read with O_ANISO
O_SHEEN = O_ANISO_ROT + 1      # the sheen's colour (3: Principled Sheen Weight × Tint, Sheen BSDF Color); < 0: the row's
O_SHEEN_ROUGHNESS = O_SHEEN + 3  # its roughness per hit, read with O_SHEEN
O_N = O_SHEEN_ROUGHNESS + 1
OUTPUT_NAMES = {"Base Color": O_BASE, "Metallic": O_METALLIC, "Roughness": O_ROUGHNESS, "IOR": O_IOR,
                "Transmission Weight": O_TRANSMISSION, "Emission Color": O_EMISSION,
                "Emission Strength": O_EMISSION_STRENGTH, "Alpha": O_ALPHA, "Normal": O_NORMAL,
                "Tangent": O_TANGENT, "Coat Normal": O_COAT_NORMAL, "Anisotropic": O_ANISO,
                "Anisotropic Rotation": O_ANISO_ROT}
OUTPUT_WIDTH = {O_BASE: 3, O_EMISSION: 3, O_NORMAL: 3, O_TANGENT: 3, O_COAT_NORMAL: 3, O_TRANSP: 3, O_SHEEN: 3}
# Outputs that only orient the closure (a material whose other outputs are constant keeps its
# own material-table row at a hit: hit.variants).
GEOMETRIC_OUTPUTS = (O_NORMAL, O_TANGENT, O_COAT_NORMAL, O_ANISO, O_ANISO_ROT)
# What an output reads in a program that does not set it (one saved before the output existed):
# zero, the transparent closures' weight −1 (white: 1 − Alpha), the anisotropy ANISO_ABSENT (the
# row's: a compiled Anisotropic is clamped to [0, 1], an Anisotropy to [−0.99, 0.99]), the sheen
# colour −1 (the row's: a compiled one is clamped to ≥ 0).
ANISO_ABSENT = -2.0
ABSENT_OUTPUTS = np.zeros(O_N)
ABSENT_OUTPUTS[O_TRANSP:O_TRANSP + 3] = -1.0
ABSENT_OUTPUTS[O_ANISO] = ANISO_ABSENT
ABSENT_OUTPUTS[O_SHEEN:O_SHEEN + 3] = -1.0

# -- opcodes --------------------------------------------------------------------------------------
OP_ATTR = 0        # regs[dst : dst+b] = attrs[a : a+b]
OP_COPY = 1        # regs[dst : dst+b] = regs[a : a+b]
OP_MATH = 2        # regs[dst] = math(p, regs[a], regs[b], regs[c])            (Math node)
OP_VMATH = 3       # dst = vmath(p, vec a, vec b, vec or scalar c)             (Vector Math)
OP_MIX = 4         # regs[dst:+3] = blend(p, fac regs[a] (not clamped), colour b, colour c)
OP_TEX = 5         # regs[dst:+4] = image p at (regs[a], regs[a+1]); b interpolation, c extension
OP_ENV = 6         # regs[dst:+4] = image p, equirectangular, at direction regs[a:+3]; b, c as OP_TEX
OP_COLOR = 7       # regs[dst:+3] = colour-space conversion p (COL_*) of regs[a:+3]
OP_HSV = 8         # regs[dst:+3] = Hue/Saturation/Value of colour a with (hue, sat, val, fac) at b
OP_BRICON = 9      # regs[dst:+3] = Bright/Contrast of colour a, bright regs[b], contrast regs[c]
OP_MAPPING = 10    # regs[dst:+3] = Mapping type p of vector a with location, rotation, scale at b (9)
OP_NORMALMAP = 11  # regs[dst:+3] = Normal Map space p, strength regs[a], colour b, UV set c
OP_CHECKER = 12    # regs[dst:+4] = Checker at vector a: colour1, colour2, scale at b (7); (rgb, fac)
OP_CURVE = 13      # regs[dst:+4] = curve table p at fac regs[a]; RGB Curves when b ≥ 0 (colour b)
OP_FRESNEL = 14    # regs[dst] = Fresnel, IOR regs[a], normal b
OP_LAYER = 15      # regs[dst:+2] = Layer Weight (fresnel, facing), blend regs[a], normal b
OP_MAPRANGE = 16   # regs[dst] = Map Range type p of value regs[a]; from/to min/max, steps at b (5); c clamp
OP_INVERT = 17     # regs[dst:+3] = Invert, fac regs[a], colour b
OP_BW = 18         # regs[dst] = luminance of colour a (colour into a float socket)
OP_SELECT = 19     # regs[dst] = regs[a] > 0.5 ? regs[b] : regs[c]   (Mix with Light Path flags)
OP_BUMP = 20       # regs[dst:+3] = Bump: strength, distance, h_c, h_x, h_y at a (5), normal b, dPdx dPdy at c (6); p invert
OP_NAMES = ("ATTR", "COPY", "MATH", "VMATH", "MIX", "TEX", "ENV", "COLOR", "HSV", "BRICON", "MAPPING",
            "NORMALMAP", "CHECKER", "CURVE", "FRESNEL", "LAYER", "MAPRANGE", "INVERT", "BW", "SELECT", "BUMP")
FOLDABLE = frozenset(range(1, 20)) - {OP_TEX, OP_ENV, OP_NORMALMAP, OP_FRESNEL, OP_LAYER}

# Math operations (Blender's NodeMathOperation identifiers, Cycles' svm_math).
MATH_OPS = ("ADD", "SUBTRACT", "MULTIPLY", "DIVIDE", "MULTIPLY_ADD", "POWER", "LOGARITHM", "SQRT",
            "INVERSE_SQRT", "ABSOLUTE", "EXPONENT", "MINIMUM", "MAXIMUM", "LESS_THAN", "GREATER_THAN",
            "SIGN", "COMPARE", "SMOOTH_MIN", "SMOOTH_MAX", "ROUND", "FLOOR", "CEIL", "TRUNC", "FRACT",
            "MODULO", "FLOORED_MODULO", "WRAP", "SNAP", "PINGPONG", "SINE", "COSINE", "TANGENT",
            "ARCSINE", "ARCCOSINE", "ARCTANGENT", "ARCTAN2", "SINH", "COSH", "TANH", "RADIANS",
            "DEGREES",
            # internal: clamp to [0, 1], Gamma (Cycles' svm_math_gamma_color), clamp a to [b, c]
            "CLAMP01", "GAMMA", "CLAMP")
MATH = {name: i for i, name in enumerate(MATH_OPS)}
# Vector Math operations that are not component-wise (the rest are lowered to OP_MATH per channel).
VMATH_OPS = ("CROSS_PRODUCT", "PROJECT", "REFLECT", "REFRACT", "FACEFORWARD", "DOT_PRODUCT", "DISTANCE",
             "LENGTH", "NORMALIZE")
VMATH = {name: i for i, name in enumerate(VMATH_OPS)}
VMATH_SCALAR = frozenset({VMATH["DOT_PRODUCT"], VMATH["DISTANCE"], VMATH["LENGTH"]})
# Mix (colour) blend types, Blender's identifiers (Cycles' svm_mix).
BLEND_OPS = ("MIX", "DARKEN", "MULTIPLY", "BURN", "LIGHTEN", "SCREEN", "DODGE", "ADD", "OVERLAY", "SUBTRACT",
             "DIVIDE", "DIFFERENCE", "EXCLUSION", "SOFT_LIGHT", "LINEAR_LIGHT", "HUE", "SATURATION", "VALUE",
             "COLOR")
BLEND = {name: i for i, name in enumerate(BLEND_OPS)}
COL_RGB2HSV, COL_HSV2RGB, COL_RGB2HSL, COL_HSL2RGB = 0, 1, 2, 3
MAPPING_TYPES = {"POINT": 0, "TEXTURE": 1, "VECTOR": 2, "NORMAL": 3}
MAPRANGE_TYPES = {"LINEAR": 0, "STEPPED": 1, "SMOOTHSTEP": 2, "SMOOTHERSTEP": 3}
# Normal Map spaces (Cycles' NodeNormalMapSpace); the BLENDER_ ones negate y and z first.
NORMALMAP_SPACES = {"TANGENT": 0, "OBJECT": 1, "WORLD": 2, "BLENDER_OBJECT": 3, "BLENDER_WORLD": 4}
CURVE_N = 256      # entries of a sampled Color Ramp / RGB Curves table (Cycles' RAMP_TABLE_SIZE)


@dataclass
class Program:
    """One material's program. code (I, 6) int32, init (R,) float64, outs (O_N,) int32;
    curves: the (CURVE_N, 4) float64 tables its OP_CURVE parameters p index (local numbering)."""
    code: np.ndarray
    init: np.ndarray
    outs: np.ndarray
    varying: bool
    curves: list = field(default_factory=list)

    def constant_outputs(self) -> np.ndarray:
        """(O_N,) float64: the outputs of a program that does not vary (its constant values)."""
        return self.init[self.outs]

    def __repr__(self):
        lines = [f"Program({len(self.code)} instructions, {len(self.init)} registers, varying={self.varying})"]
        for row in self.code:
            lines.append(f"  {OP_NAMES[row[0]]:9s} dst={row[1]} a={row[2]} b={row[3]} c={row[4]} p={row[5]}")
        return "\n".join(lines)


def constant_program(values) -> Program:
    """A program without instructions whose outputs are `values` (O_N,)."""
    v = np.asarray(values, np.float64).reshape(O_N)
    return Program(np.zeros((0, 6), np.int32), v.copy(), np.arange(O_N, dtype=np.int32), False)


@dataclass
class Packed:
    """All programs of a scene (see the module docstring for the arrays)."""
    code: np.ndarray
    init: np.ndarray
    table: np.ndarray
    outs: np.ndarray
    varying: np.ndarray
    curves: np.ndarray

    def arrays(self) -> tuple:
        return self.code, self.init, self.table, self.outs, self.curves


def pack(programs: list) -> Packed:
    """Pack per-material programs (None: no program) into one Packed; OP_CURVE's p renumbered."""
    codes, inits, curves = [], [], []
    table = np.zeros((len(programs), 4), np.int64)
    outs = np.zeros((len(programs), O_N), np.int32)
    varying = np.zeros(len(programs), bool)
    c_off = i_off = 0
    for m, prog in enumerate(programs):
        if prog is None:
            table[m] = (c_off, 0, i_off, 0)
            continue
        code = prog.code.copy()
        curve_base = len(curves)
        code[code[:, 0] == OP_CURVE, 5] += curve_base
        curves.extend(prog.curves)
        table[m] = (c_off, len(code), i_off, len(prog.init))
        outs[m] = prog.outs
        varying[m] = prog.varying
        codes.append(code)
        inits.append(prog.init)
        c_off += len(code)
        i_off += len(prog.init)
    code = np.concatenate(codes).astype(np.int32) if codes else np.zeros((0, 6), np.int32)
    init = np.concatenate(inits).astype(np.float64) if inits else np.zeros(1, np.float64)
    cv = np.concatenate(curves).astype(np.float64) if curves else np.zeros((CURVE_N, 4), np.float64)
    return Packed(code.reshape(-1, 6), init, table, outs, varying, cv.reshape(-1, 4))


# Register widths read through operands a, b, c (0: not a register; "n": b registers) and
# written at dst, per opcode: what `check` bounds.
_READS = {OP_ATTR: (0, 0, 0), OP_COPY: ("n", 0, 0), OP_MATH: (1, 1, 1), OP_VMATH: (3, 3, 1), OP_MIX: (1, 3, 3),
          OP_TEX: (2, 0, 0), OP_ENV: (3, 0, 0), OP_COLOR: (3, 0, 0), OP_HSV: (3, 4, 0), OP_BRICON: (3, 1, 1),
          OP_MAPPING: (3, 9, 0), OP_NORMALMAP: (1, 3, 0), OP_CHECKER: (3, 7, 0), OP_CURVE: (1, 3, 0),
          OP_FRESNEL: (1, 3, 0), OP_LAYER: (1, 3, 0), OP_MAPRANGE: (1, 5, 0), OP_INVERT: (1, 3, 0), OP_BW: (3, 0, 0),
          OP_SELECT: (1, 1, 1), OP_BUMP: (5, 3, 6)}
_WRITES = {OP_ATTR: "n", OP_COPY: "n", OP_MATH: 1, OP_VMATH: 3, OP_MIX: 3, OP_TEX: 4, OP_ENV: 4, OP_COLOR: 3,
           OP_HSV: 3, OP_BRICON: 3, OP_MAPPING: 3, OP_NORMALMAP: 3, OP_CHECKER: 4, OP_CURVE: 4, OP_FRESNEL: 1,
           OP_LAYER: 2, OP_MAPRANGE: 1, OP_INVERT: 3, OP_BW: 1, OP_SELECT: 1, OP_BUMP: 3}


def check(code, init, outs, n_curves: int, n_images: int | None = None) -> None:
    """Raise ValueError unless every instruction of a program reads and writes only its own
    registers, attributes, curve tables and images (a program read from a file is checked
    before the interpreter, which trusts it, runs it)."""
    R = len(init)
    if code.ndim != 2 or code.shape[1] != 6 or outs.shape != (O_N,):
        raise ValueError("a program's code must be (I, 6) and its outputs (O_N,)")
    if len(outs) and (outs.min() < 0 or outs.max() >= R) or (R == 0 and len(outs)):
        raise ValueError("a program's output refers to a register it does not have")
    for k, (op, d, a, b, c, p) in enumerate(code.tolist()):
        if op not in _READS:
            raise ValueError(f"instruction {k}: unknown opcode {op}")
        w = _WRITES[op]
        w = b if w == "n" else w
        if op == OP_ATTR and not (0 <= a and 0 <= b and a + b <= ATTR_N):
            raise ValueError(f"instruction {k}: attributes {a}..{a + b} out of range")
        if not (0 <= d and d + w <= R and w >= 0):
            raise ValueError(f"instruction {k}: writes past its registers")
        for v, need in zip((a, b, c), _READS[op]):
            need = b if need == "n" else need
            if op == OP_CURVE and v == b and b == -1:
                continue
            if need and not (0 <= v and v + need <= R):
                raise ValueError(f"instruction {k}: reads past its registers")
        if op == OP_MATH and not 0 <= p < len(MATH_OPS) or op == OP_MIX and not 0 <= p < len(BLEND_OPS):
            raise ValueError(f"instruction {k}: unknown operation {p}")
        if op == OP_CURVE and not 0 <= p < n_curves:
            raise ValueError(f"instruction {k}: curve table {p} does not exist")
        if op in (OP_TEX, OP_ENV) and n_images is not None and not 0 <= p < n_images:
            raise ValueError(f"instruction {k}: image {p} does not exist")
        if op == OP_NORMALMAP and not 0 <= c < MAX_UV:
            raise ValueError(f"instruction {k}: UV set {c} does not exist")
