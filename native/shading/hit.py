"""A material's program at a path vertex: the closure inputs of one hit (numba), and the scene-
side data it reads (`ShadingData`, bpy-free; the add-on's exporter fills it).

The lobes stay native/kernels/bsdf.py's fixed set. For a material with a varying program the
exporter's material (the constant reduction, native.scene.Material) is the template, and
`variants` adds rows to the material table: white-coloured copies of it at ROUGH_BINS
roughnesses (ROUGH_VALUES), dielectric and (when Metallic varies) metallic. At a hit
(`closure_inputs`):

  1. the program runs on the hit's attributes (position, normals, incoming, UV sets, colour
     attributes, MikkTSpace tangents, Generated / Object coordinates, ray type);
  2. Alpha: with probability 1 − α the ray passes through (stochastic transparency, as Cycles'
     transparent BSDF; the caller continues it times the pass-through tint: the transparent
     closures' weight program.O_TRANSP / (1 − α), white without a tinted Transparent BSDF); the
     emission is α × the program's whichever way the ray goes (as Cycles, which adds the
     emission closure at every hit and picks only the continuation);
  3. Metallic m: the metallic row with probability m, else the dielectric one (the mixture
     (1 − m)·dielectric + m·metal of Principled v2, one component per sample);
     Roughness r: one of the two ROUGH_VALUES around r, the upper with probability
     (r − r_j)/(r_j+1 − r_j) (linear interpolation of the closure in roughness, one row per sample);
  4. the colours: diffuse × Base Color, the glass's refraction × √Base Color (Principled's
     transmission tint; its reflection stays white),
     metallic F0 = Base Color (clamped to 1), emission = α × Emission Color × Strength; the normal
     the program's Normal when it gives one (native/kernels/shaded.py puts them on the lobes);
     the glossy lobe's Tangent and the coat's Coat Normal (zero: none). A material of which only
     these vectors vary (program.GEOMETRIC_OUTPUTS, with a Tangent or Coat Normal among them)
     keeps its own row and colours (no variants), and so does a Glossy BSDF's.

A Mix Shader of two shaders (kind MIX, `mixes`: its sides' materials): in the path kernel
(closure_inputs' pair) both sides are evaluated where their lobes fit one closure
(shading/mix_pairs.py: no lobe on both sides but a Lambert diffuse one), both are opaque at the
hit and share its normal, tangent and coat normal (each side keeps its own anisotropy, which only
its own glossy lobe reads): the closure is (1 − Fac) side 1 + Fac side 2 as in Cycles, which
evaluates every closure (kernels/closure_mix.py); FTV's classification and photons set up the same
closure (kernels/shaded.material_at, closure_at). A Holdout side is weighed too: its weight goes
to the transparency and the other side's closure carries the rest. Otherwise one side per hit:
side 2 with probability Fac.

One uniform number decides 2-3 (it is rescaled after each decision, so each decision sees a
uniform number). Non-finite program outputs take the material's constant values (`fallback`).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from . import program as P
from .eval import run
from .kinds import KIND_DIFFUSE, KIND_HOLDOUT, KIND_MIX, KIND_NONE, KIND_PRINCIPLED, KINDS
from .mix_pairs import mix_pairs
from .textures import ImageStore
from .weights import aniso_aspect, through_tint

# The roughnesses of the variant rows: dense where a small change of roughness changes a
# highlight most (the lobe's peak grows as 1/α²), 0.05 apart above 0.3. Linear interpolation
# between rows biases the closure by its curvature in roughness × spacing²/8: a Multiscatter GGX
# gold's directional albedo by at most 0.16 % (B, at μ = 0.3; 0.59 % with rows 0.1 apart above
# 0.2; bench/rough_rows_bias.py, docs/benchmarks.md). The kernels read them from pack's tuple.
ROUGH_VALUES = np.array([0.0, 0.01, 0.02, 0.035, 0.05, 0.075, 0.1, 0.125, 0.15, 0.175, 0.2, 0.225, 0.25, 0.275,
                         0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.65, 0.7, 0.75, 0.8, 0.85, 0.9, 0.95, 1.0])
ROUGH_BINS = len(ROUGH_VALUES)
MAX_MIX_CHAIN = 4          # Mix Shaders of shaders followed at one hit (the compiler nests at most 3)
# A side's lobe parameters per hit (closure_inputs): the glossy lobe's aspect (−1: the row's) and
# rotation, the sheen's colour (3; −1: the row's) and roughness.
NO_LP = (-1.0, 0.0, -1.0, -1.0, -1.0, -1.0)
# Corner attribute layout (ShadingData.layout): column of UV set j, colour set j, tangent set j
# (−1: absent), then Generated and Object coordinates and the object's normal matrix.
L_UV = 0
L_COLOR = L_UV + P.MAX_UV
L_TANGENT = L_COLOR + P.MAX_COLOR
L_GEN = L_TANGENT + P.MAX_UV
L_OBJ = L_GEN + 1
L_OBJN = L_OBJ + 1
L_POS = L_OBJN + 1          # world positions of the corners (Bump: the offset banks' P)
L_N = L_POS + 1

_J = dict(cache=True, nogil=True, error_model="numpy")


@dataclass
class ShadingData:
    """Per-hit shading of a scene (native.scene.Scene.shading; None: every material constant).

    programs: per material a program.Program or None (constant).
    kinds:    per material the shader its program feeds (KINDS key).
    images:   textures.ImageStore.
    corner:   (T, 3, C) float32 per-triangle-corner attributes, columns per `layout`:
              UV (u, v), colour (r, g, b, a), tangent (world xyz, bitangent sign), Generated (3),
              Object (3), object normal matrix (9, M₃⁻ᵀ row-major, equal at the 3 corners); C may be 0.
    layout:   (L_N,) int64 column of each attribute set, −1 when absent.
    world:    a program for the world's background (O_EMISSION × O_EMISSION_STRENGTH at the
              escaped direction), or None.
    transparent_max: Cycles' Transparent bounce limit (scene.cycles.transparent_max_bounces):
              surfaces a path passes through, and transparent surfaces a shadow ray crosses.
    mixes:    (M, 2) int64: for a material of kind "MIX" (a Mix Shader of two shaders) the
              material indices of its two sides, −1 elsewhere (None: no such material).
    """
    programs: list = field(default_factory=list)
    kinds: list = field(default_factory=list)
    images: ImageStore = field(default_factory=ImageStore)
    corner: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 0), np.float32))
    layout: np.ndarray = field(default_factory=lambda: np.full(L_N, -1, np.int64))
    world: object = None
    transparent_max: int = 8
    mixes: object = None

    def any_varying(self) -> bool:
        return any(needs_hit(p) for p in self.programs)

    def any_transparent(self) -> bool:
        """Can any surface let a ray through (Alpha below 1 somewhere, a Transparent BSDF)?"""
        return any(self.passable())

    def passable(self) -> list:
        """Per material: can its surface let rays through (can_pass), for a Mix Shader of two
        shaders (`mixes`) also where one of its sides can."""
        out = [can_pass(p, k) for p, k in zip(self.programs, self.kinds)]
        mixes = self.mixes if self.mixes is not None else ()
        for _ in range(MAX_MIX_CHAIN):
            for m, (a, b) in enumerate(mixes[:len(out)]):
                if a >= 0 and not out[m]:
                    out[m] = bool(out[a] or out[b])
        return out


def needs_hit(prog) -> bool:
    """Does material's program run at hits: it varies, or its constant Alpha is below 1."""
    return prog is not None and (prog.varying or prog.constant_outputs()[P.O_ALPHA] < 1.0)


def can_pass(prog, kind) -> bool:
    """Can material's surface let rays through: a Transparent BSDF, or an Alpha that varies or is
    below 1 (program.O_ALPHA)."""
    if prog is None:
        return False
    return kind == "TRANSPARENT" or bool(_varying_slots(prog)[P.O_ALPHA]) or prog.constant_outputs()[P.O_ALPHA] < 1.0


def variants(materials: list, shading: ShadingData | None):
    """(materials', rows (M, 2, ROUGH_BINS) int64, emission_varies (M,) bool): the scene's
    materials followed by the white rows of each varying material (see the module docstring;
    rows[m, metal, bin], −1 where unused) and which materials' emission is per hit (their
    template's emission is 0 in materials', so they are not sampled as lights)."""
    M = len(materials)
    rows = np.full((M, 2, ROUGH_BINS), -1, np.int64)
    em_var = np.zeros(M, bool)
    out = list(materials)
    if shading is None:
        return out, rows, em_var
    for m, prog in enumerate(shading.programs[:M]):
        if not needs_hit(prog):
            continue
        kind = KINDS.get(shading.kinds[m] if m < len(shading.kinds) else None, KIND_NONE)
        const = prog.constant_outputs()
        varies = _varying_slots(prog)
        base = materials[m]
        if varies[P.O_EMISSION] or varies[P.O_EMISSION_STRENGTH]:
            em_var[m] = True
            out[m] = dataclasses.replace(base, emission=(0.0, 0.0, 0.0))
        if kind not in (KIND_PRINCIPLED, KIND_DIFFUSE):
            continue
        moving = set(np.flatnonzero(varies).tolist())
        if moving <= set(P.GEOMETRIC_OUTPUTS) and moving & {P.O_TANGENT, P.O_COAT_NORMAL, P.O_ANISO, P.O_ANISO_ROT}:
            continue                       # only oriented per hit: its own row (rows stay −1)
        white = (1.0, 1.0, 1.0)
        t = min(max(float(const[P.O_TRANSMISSION]), 0.0), 1.0)
        metals = (0, 1) if (kind == KIND_PRINCIPLED and varies[P.O_METALLIC]) else \
            ((1,) if kind == KIND_PRINCIPLED and const[P.O_METALLIC] >= 0.5 else (0,))
        bins = range(ROUGH_BINS) if (kind == KIND_PRINCIPLED and varies[P.O_ROUGHNESS]) else (None,)
        for metal in metals:
            for j in bins:
                kw = {"emission": (0.0, 0.0, 0.0), "name": f"{base.name} (per hit)"}
                if varies[P.O_SHEEN] or varies[P.O_SHEEN_ROUGHNESS]:
                    kw["sheen"] = (0.0, 0.0, 0.0)        # the hit's (kernels/shaded.sheen_at)
                if kind == KIND_DIFFUSE:
                    kw["diffuse"] = white
                else:
                    if j is not None:
                        a = float(ROUGH_VALUES[j]) ** 2
                        kw.update(glossy_alpha=a, glass_alpha=a)
                    if metal:
                        kw.update(diffuse=(0.0, 0.0, 0.0), glass=(0.0, 0.0, 0.0), glass_reflect=None, glossy=white,
                                  glossy_fresnel="CONDUCTOR", glossy_ms_color=None, ior=base.ior or 1.5)
                    else:
                        kw.update(diffuse=(1.0 - t,) * 3, glass=(t,) * 3 if t > 0 else (0.0, 0.0, 0.0),
                                  glass_reflect=None)           # white: the hit tints the refraction
                        if base.glossy_fresnel == "CONDUCTOR":   # the template rounded Metallic to 1
                            kw.update(glossy=(1.0 - t,) * 3, glossy_fresnel="DIELECTRIC", glossy_f82_tint=white)
                row = len(out)
                out.append(dataclasses.replace(base, **kw))
                for jj in (range(ROUGH_BINS) if j is None else (j,)):
                    rows[m, metal, jj] = row
        if len(metals) == 1:
            rows[m, 1 - metals[0]] = rows[m, metals[0]]
    return out, rows, em_var


def _varying_slots(prog) -> np.ndarray:
    """(O_N,) bool: output slots whose register is written by an instruction."""
    written = np.zeros(len(prog.init), bool)
    widths = {P.OP_ATTR: None, P.OP_COPY: None, P.OP_TEX: 4, P.OP_ENV: 4, P.OP_CHECKER: 4, P.OP_CURVE: 4,
              P.OP_LAYER: 2, P.OP_MATH: 1, P.OP_FRESNEL: 1, P.OP_MAPRANGE: 1, P.OP_BW: 1, P.OP_SELECT: 1}
    for row in prog.code:
        w = widths.get(int(row[0]), 3)
        if w is None:
            w = int(row[3])
        if int(row[0]) == P.OP_VMATH and int(row[5]) in P.VMATH_SCALAR:
            w = 1
        written[row[1]:row[1] + w] = True
    return written[prog.outs]


def pack(shading: ShadingData | None, rows: np.ndarray, em_var: np.ndarray, materials: list,
         n_triangles: int, e_avg: np.ndarray, sheen_tabs: np.ndarray) -> tuple:
    """The tuple the path kernel reads (`closure_inputs`' sh): program arrays (program.pack),
    per material varying (M,) bool, fallback (M, O_N), kinds (M,), variant rows, the image
    store's arrays, corner (T, 3, C) float32, layout (L_N,) int64, emission per hit (M,) bool, Ē
    per material-table row (M',) float64 (e_avg: the glossy lobe's Multiscatter GGX Ē, 1 without;
    native.albedo, which the caller reads: this package sits beside the kernels and imports
    nothing above them), mixes (M, 2) int64 (ShadingData.mixes), banks (M,) bool: the program
    reads the bump banks, pairs (M,) bool: Mix Shaders whose two sides are evaluated together
    (mix_pairs), ROUGH_VALUES (ROUGH_BINS,) float64, sheen_tabs (4, N, N) float64 (a per-hit sheen's
    tables, native.albedo.sheen_hit_tables). materials: the table's rows (variants included)."""
    n_materials = len(materials)
    progs = list(shading.programs[:n_materials]) if shading is not None else []
    progs += [None] * (n_materials - len(progs))
    pk = P.pack(progs)
    pk.varying[:] = [needs_hit(p) for p in progs]
    kinds = np.zeros(n_materials, np.int64)
    fallback = np.zeros((n_materials, P.O_N), np.float64)
    for m, prog in enumerate(progs):
        if prog is not None:
            fallback[m] = prog.constant_outputs()
            kinds[m] = KINDS.get(shading.kinds[m] if m < len(shading.kinds) else None, KIND_NONE)
    images = shading.images if shading is not None else ImageStore()
    if not images.names:
        images = ImageStore()
        images.add(np.zeros((1, 1, 4), np.uint8), "none")
    meta, u8, u16, f32 = images.arrays()
    corner = shading.corner if shading is not None and shading.corner.size else np.zeros((max(n_triangles, 1), 3, 1),
                                                                                          np.float32)
    layout = shading.layout if shading is not None else np.full(L_N, -1, np.int64)
    mixes = np.full((n_materials, 2), -1, np.int64)
    if shading is not None and shading.mixes is not None and len(shading.mixes):
        k = min(len(shading.mixes), n_materials)
        mixes[:k] = shading.mixes[:k]
    # Materials whose program reads the bump banks (or one of whose Mix Shader sides does).
    banks = np.zeros(n_materials, np.bool_)
    for m in range(n_materials):
        c0, n = pk.table[m, 0], pk.table[m, 1]
        rows_ = pk.code[c0:c0 + n]
        banks[m] = bool(((rows_[:, 0] == P.OP_ATTR) & (rows_[:, 2] >= P.ATTR_BANK)).any()) if n else False
    for _ in range(MAX_MIX_CHAIN):
        for m in np.flatnonzero(mixes[:, 0] >= 0):
            banks[m] |= banks[mixes[m, 0]] | banks[mixes[m, 1]]
    sheen_hit = [p is not None and p.varying and bool(_varying_slots(p)[P.O_SHEEN:P.O_SHEEN_ROUGHNESS + 1].any())
                 for p in progs]
    pairs = mix_pairs(kinds, mixes, rows, materials, progs, sheen_hit)
    return (pk.code, pk.init, pk.table, pk.outs, pk.curves, np.ascontiguousarray(pk.varying, np.bool_), fallback,
            kinds, np.ascontiguousarray(rows, np.int64), meta, u8, u16, f32,
            np.ascontiguousarray(corner, np.float32), np.ascontiguousarray(layout, np.int64),
            np.ascontiguousarray(np.concatenate([em_var, np.zeros(n_materials - len(em_var), bool)]), np.bool_),
            np.ascontiguousarray(e_avg, np.float64), mixes, banks, pairs, ROUGH_VALUES.astype(np.float64),
            np.ascontiguousarray(sheen_tabs, np.float64))


@njit(**_J)
def _corner(corner, prim, w, u, v, col, n, attrs, off):
    for j in range(n):
        attrs[off + j] = (w * corner[prim, 0, col + j] + u * corner[prim, 1, col + j]
                          + v * corner[prim, 2, col + j])


@njit(**_J)
def hit_attributes(sh, prim, b1, b2, p, n, ng, wo, camera, banks=False):
    """The hit's attribute array (program.ATTR_N,) float64 (program.A_* layout); with banks,
    banks 1 and 2 too: the attributes at barycentrics (b1 + δ, b2) and (b1, b2 + δ), δ =
    program.BUMP_DELTA (the same normals, ray and object). Without banks the array is bank 0's
    (ATTR_BANK,): the program reads no further (pack's banks flag comes from its code)."""
    attrs = np.zeros(P.ATTR_N if banks else P.ATTR_BANK)
    _bank(sh, prim, np.float64(b1), np.float64(b2), p, n, ng, wo, camera, attrs, 0)
    if banks:
        for k in range(1, P.BUMP_BANKS):
            o = k * P.ATTR_BANK
            for j in range(P.ATTR_BANK):
                attrs[o + j] = attrs[j]
            u = np.float64(b1) + (P.BUMP_DELTA if k == 1 else 0.0)
            v = np.float64(b2) + (P.BUMP_DELTA if k == 2 else 0.0)
            _bank(sh, prim, u, v, p, n, ng, wo, camera, attrs, o)
            layout = sh[14]
            if layout[L_POS] >= 0:
                _corner(sh[13], prim, 1.0 - u - v, u, v, layout[L_POS], 3, attrs, o + P.A_P)
    return attrs


@njit(**_J)
def _bank(sh, prim, u, v, p, n, ng, wo, camera, attrs, base):
    """One bank of hit_attributes at barycentrics (u, v), written from attrs[base]."""
    corner = sh[13]
    layout = sh[14]
    for j in range(3):
        attrs[base + P.A_P + j] = p[j]
        attrs[base + P.A_N + j] = n[j]
        attrs[base + P.A_NG + j] = ng[j]
        attrs[base + P.A_I + j] = wo[j]
    attrs[base + P.A_RAY] = 1.0 if camera else 0.0
    attrs[base + P.A_RAY + 5] = 0.0 if camera else 1.0
    w = 1.0 - u - v
    for s in range(P.MAX_UV):
        c = layout[L_UV + s]
        if c >= 0:
            _corner(corner, prim, w, u, v, c, 2, attrs, base + P.A_UV + 3 * s)
        c = layout[L_TANGENT + s]
        if c >= 0:
            _corner(corner, prim, w, u, v, c, 4, attrs, base + P.A_TANGENT + 4 * s)
            o = base + P.A_TANGENT + 4 * s
            # Cycles: the tangent orthogonalised against the interpolated normal, the sign kept
            tn = attrs[o] * n[0] + attrs[o + 1] * n[1] + attrs[o + 2] * n[2]
            t0 = attrs[o] - tn * n[0]
            t1 = attrs[o + 1] - tn * n[1]
            t2 = attrs[o + 2] - tn * n[2]
            ln = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            if ln > 0.0:
                attrs[o] = t0 / ln
                attrs[o + 1] = t1 / ln
                attrs[o + 2] = t2 / ln
            attrs[o + 3] = -1.0 if attrs[o + 3] < 0.0 else 1.0
    for s in range(P.MAX_COLOR):
        c = layout[L_COLOR + s]
        if c >= 0:
            _corner(corner, prim, w, u, v, c, 4, attrs, base + P.A_COLOR + 4 * s)
    if layout[L_GEN] >= 0:
        _corner(corner, prim, w, u, v, layout[L_GEN], 3, attrs, base + P.A_GEN)
    if layout[L_OBJ] >= 0:
        _corner(corner, prim, w, u, v, layout[L_OBJ], 3, attrs, base + P.A_OBJ)
    if layout[L_OBJN] >= 0:
        for j in range(9):
            attrs[base + P.A_OBJN + j] = corner[prim, 0, layout[L_OBJN] + j]


@njit(**_J)
def closure_inputs(sh, m, prim, b1, b2, p, n, ng, wo, camera, u, pair=False):
    """The closure of material m (varying: sh[5][m]) at one hit; see the module docstring.

    Returns (through, row, normal, diffuse_tint (3), glass_tint (3), f0 (3; −1: keep the row's),
    emission (3), tangent (3), coat normal (3), lobe parameters, row2, w2, diffuse_tint2,
    glass_tint2, f0_2, lobe parameters2, a1): through: the ray passes on, its throughput times
    diffuse_tint (nothing else is meaningful then); a1: the material's own Alpha (the first
    choice's), 0 where the ray passed at a Mix side's Alpha (the path kernel's next-event weight:
    kernels/path.py); row: the material-table row whose lobes to set
    up; tangent, coat normal: world, not normalised, zero: none (kernels/bsdf.orient_lobes_at,
    setup_coat); lobe parameters (NO_LP's layout): the glossy lobe's aspect and rotation at this
    hit (`aniso_aspect`), aspect −1: the row's; the sheen's colour and roughness (colour −1: the
    row's; kernels/shaded.sheen_at). row2 ≥ 0 (only with pair): a Mix Shader of two shaders
    evaluated on both sides, as Cycles evaluates every closure of a shader (kernels/closure_mix.py):
    the closure is (1 − w2) × row's lobes + w2 × row2's, each with its own tints and lobe
    parameters, in one frame; or row2 a Holdout side's row (no lobes) and w2 its weight, which the
    caller adds to the camera path's transparency (kernels/holdout.at_hit), also where the ray
    passes through (its tint then times 1 − w2); row2 = −1: one closure (row's)."""
    kinds, mixes = sh[7], sh[17]
    attrs = hit_attributes(sh, prim, b1, b2, p, n, ng, wo, camera, sh[18][m])
    out = np.empty(P.O_N)
    one = (1.0, 1.0, 1.0)
    # A Holdout side of a Mix Shader is weighed, not chosen (Cycles sums the holdout closures'
    # weights, surface_shader_apply_holdout): keep is the weight left to the other side, hrow the
    # Holdout's row, returned as row2 with w2 = 1 − keep (its lobes are none).
    keep, hrow = 1.0, -1
    a1 = -1.0
    for _ in range(MAX_MIX_CHAIN):
        _run(sh, m, attrs, out)
        alpha = min(max(out[P.O_ALPHA], 0.0), 1.0)
        if u >= alpha:
            # The emission on this side of the Alpha choice too (`_emission`).
            em = _emission(out) if kinds[m] != KIND_MIX else (0.0, 0.0, 0.0)
            tt = through_tint(out, alpha)
            return True, m, n, (tt[0] * keep, tt[1] * keep, tt[2] * keep), one, (-1.0, -1.0, -1.0), \
                (em[0] * keep, em[1] * keep, em[2] * keep), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), NO_LP, hrow, 1.0 - keep, \
                one, one, (-1.0, -1.0, -1.0), NO_LP, alpha if a1 < 0.0 else 0.0
        if a1 < 0.0:
            a1 = alpha
        u = u / alpha if alpha > 0 else 0.0
        if kinds[m] != KIND_MIX:
            break
        f = min(max(out[P.O_MIX], 0.0), 1.0)
        ha = kinds[mixes[m, 0]] == KIND_HOLDOUT
        hb = kinds[mixes[m, 1]] == KIND_HOLDOUT
        if pair and ha != hb and hrow < 0 and (f < 1.0 if hb else f > 0.0):
            keep *= (1.0 - f) if hb else f
            hrow = mixes[m, 1] if hb else mixes[m, 0]
            m = mixes[m, 0] if hb else mixes[m, 1]
            continue
        if pair and sh[19][m] and 0.0 < f < 1.0 and hrow < 0:
            # Both sides (pack's pairs: their lobes fit one closure) when both are opaque here
            # and share their orientation; else one side, as below.
            a = mixes[m, 0]
            b = mixes[m, 1]
            out2 = np.empty(P.O_N)
            _run(sh, b, attrs, out2)
            _run(sh, a, attrs, out)
            if out[P.O_ALPHA] >= 1.0 and out2[P.O_ALPHA] >= 1.0:
                row, nrm, dt, gt, f0, em, tg, cn, an = _leaf(sh, a, out, n, u)
                row2, nrm2, dt2, gt2, f02, em2, tg2, cn2, an2 = _leaf(sh, b, out2, n, u)
                if nrm == nrm2 and tg == tg2 and cn == cn2:
                    g = 1.0 - f
                    em = (g * em[0] + f * em2[0], g * em[1] + f * em2[1], g * em[2] + f * em2[2])
                    return False, row, nrm, dt, gt, f0, em, tg, cn, an, row2, f, dt2, gt2, f02, an2, a1
        # A Mix Shader of two shaders: side 2 with probability Fac (Cycles picks a closure in
        # proportion to its weight), the number rescaled for the next decision.
        if u < 1.0 - f:
            u = u / (1.0 - f)
            m = mixes[m, 0]
        else:
            u = (u - (1.0 - f)) / f if f > 0.0 else 0.0
            m = mixes[m, 1]
    row, normal, dt, gt, f0, em, tangent, coat_n, aniso = _leaf(sh, m, out, n, u)
    return False, row, normal, dt, gt, f0, (em[0] * keep, em[1] * keep, em[2] * keep), tangent, coat_n, aniso, hrow, \
        1.0 - keep, one, one, (-1.0, -1.0, -1.0), NO_LP, a1


@njit(**_J)
def _run(sh, m, attrs, out):
    """Material m's program on attrs into out (O_N,); non-finite outputs take its constant values."""
    run(sh[0], sh[1], sh[2], sh[3], sh[4], m, attrs, sh[9], sh[10], sh[11], sh[12], out)
    for j in range(P.O_N):
        if not math.isfinite(out[j]):
            out[j] = sh[6][m, j]


@njit(**_J)
def _emission(out):
    """The emission (3) of program outputs out: α × Emission Color × Strength on either side of
    the Alpha choice (Cycles adds the emission closure, whose weight the Mix with the Transparent
    BSDF scales, at every hit; only the continuation is chosen)."""
    s = max(out[P.O_EMISSION_STRENGTH], 0.0) * min(max(out[P.O_ALPHA], 0.0), 1.0)
    return (max(out[P.O_EMISSION] * s, 0.0), max(out[P.O_EMISSION + 1] * s, 0.0), max(out[P.O_EMISSION + 2] * s, 0.0))


@njit(**_J)
def _leaf(sh, m, out, n, u):
    """The closure inputs (row, normal, dt, gt, f0, emission, tangent, coat normal, lobe
    parameters: NO_LP's layout) of material m (not a Mix) from its program outputs out; u chooses
    its metallic and roughness rows (steps 3-4 of the module docstring)."""
    kinds, rows, rv = sh[7], sh[8], sh[20]
    one = (1.0, 1.0, 1.0)
    kind = kinds[m]
    em = _emission(out)
    nn = (out[P.O_NORMAL], out[P.O_NORMAL + 1], out[P.O_NORMAL + 2])
    ln = math.sqrt(nn[0] * nn[0] + nn[1] * nn[1] + nn[2] * nn[2])
    normal = (nn[0] / ln, nn[1] / ln, nn[2] / ln) if ln > 0.5 else n
    tangent = (out[P.O_TANGENT], out[P.O_TANGENT + 1], out[P.O_TANGENT + 2])
    coat_n = (out[P.O_COAT_NORMAL], out[P.O_COAT_NORMAL + 1], out[P.O_COAT_NORMAL + 2])
    asp, rot = -1.0, 0.0
    if out[P.O_ANISO] > P.ANISO_ABSENT:
        asp, rot = aniso_aspect(kind, out[P.O_ANISO]), out[P.O_ANISO_ROT]
    sr, sg, sb = out[P.O_SHEEN], out[P.O_SHEEN + 1], out[P.O_SHEEN + 2]
    if sr >= 0.0:           # per hit (the row's when absent, −1: its compiled value is clamped to ≥ 0)
        sr, sg, sb = max(sr, 0.0), max(sg, 0.0), max(sb, 0.0)
    aniso = (asp, rot, sr, sg, sb, min(max(out[P.O_SHEEN_ROUGHNESS], 0.0), 1.0))
    row = m
    dt = one
    gt = one
    f0 = (-1.0, -1.0, -1.0)
    if (kind == KIND_PRINCIPLED or kind == KIND_DIFFUSE) and rows[m, 0, 0] >= 0:
        base = (max(out[P.O_BASE], 0.0), max(out[P.O_BASE + 1], 0.0), max(out[P.O_BASE + 2], 0.0))
        metal = 0
        if kind == KIND_PRINCIPLED:
            mt = min(max(out[P.O_METALLIC], 0.0), 1.0)
            if u < mt:
                metal = 1
                u = u / mt
            else:
                u = (u - mt) / (1.0 - mt) if mt < 1.0 else 0.0
        r = min(max(out[P.O_ROUGHNESS], 0.0), 1.0)
        j = 0
        while j < len(rv) - 2 and r >= rv[j + 1]:
            j += 1
        if u < (r - rv[j]) / (rv[j + 1] - rv[j]):
            j += 1
        row = rows[m, metal, j]
        if metal == 1:
            f0 = (min(base[0], 1.0), min(base[1], 1.0), min(base[2], 1.0))
        else:
            dt = base
            gt = (math.sqrt(min(base[0], 1.0)), math.sqrt(min(base[1], 1.0)), math.sqrt(min(base[2], 1.0)))
    return row, normal, dt, gt, f0, em, tangent, coat_n, aniso


def masked(shading: ShadingData | None, keep: np.ndarray):
    """shading with the per-triangle arrays of the triangles `keep` (T,) bool only (validation
    drops degenerate triangles)."""
    if shading is None or shading.corner.shape[0] != len(keep):
        return shading
    return dataclasses.replace(shading, corner=shading.corner[keep])
