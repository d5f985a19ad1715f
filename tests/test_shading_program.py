"""native/shading: the program interpreter and the image store against plain-Python oracles.

Every oracle below is written from Blender's documented node behaviour (and Cycles' SVM where
Blender leaves an edge case open), independently of native/shading/eval.py: Python's math and
colorsys, numpy matrices. Deterministic inputs (seeded numpy generators).
"""
import colorsys
import math

import numpy as np
import pytest

from native.shading import builder, program as P, textures as T
from native.shading.eval import run

RNG = np.random.default_rng(13)


def evaluate(prog, attrs=None, store=None):
    """Outputs (O_N,) of one program at one hit."""
    pk = P.pack([prog])
    a = np.zeros(P.ATTR_N) if attrs is None else attrs
    st = store or T.ImageStore()
    if not st.names:
        st.add(np.zeros((1, 1, 4), np.uint8), "unused")
    out = np.zeros(P.O_N)
    run(pk.code, pk.init, pk.table, pk.outs, pk.curves, 0, a, *st.arrays(), out)
    return out


def hit_value(make, attrs_values: dict, width=1):
    """Build a program where attribute registers stand for the operands (so nothing folds), run
    it, return the `width` values of `make(b, operands)` put in O_BASE (3) or O_ROUGHNESS (1)."""
    b = builder.Builder()
    ops = {}
    attrs = np.zeros(P.ATTR_N)
    off = P.A_UV
    for name, v in attrs_values.items():
        v = np.atleast_1d(np.asarray(v, np.float64))
        attrs[off:off + len(v)] = v
        ops[name] = b.attr(off, len(v))
        off += len(v)
    res = make(b, ops)
    slot = P.O_BASE if width == 3 else P.O_ROUGHNESS
    if res.width == 4:
        res = b.part(res, 0, 3)
    prog = b.finish({slot: res}, np.zeros(P.O_N))
    assert prog.varying
    out = evaluate(prog, attrs)
    return out[slot:slot + width] if width == 3 else out[slot]


def py_math(name, a, b, c):
    """Blender's Math node (its manual), Cycles' safe variants at the singular points."""
    safe_div = lambda x, y: x / y if y != 0 else 0.0  # noqa: E731
    table = {
        "ADD": a + b, "SUBTRACT": a - b, "MULTIPLY": a * b, "DIVIDE": safe_div(a, b),
        "MULTIPLY_ADD": a * b + c,
        "POWER": (a ** b if (a > 0 or (a < 0 and b == int(b)) or (a == 0 and b >= 0)) else 0.0),
        "LOGARITHM": math.log(a) / math.log(b) if a > 0 and b > 0 and b != 1 else 0.0,
        "SQRT": math.sqrt(a) if a > 0 else 0.0, "INVERSE_SQRT": 1 / math.sqrt(a) if a > 0 else 0.0,
        "ABSOLUTE": abs(a), "EXPONENT": math.exp(a), "MINIMUM": min(a, b), "MAXIMUM": max(a, b),
        "LESS_THAN": float(a < b), "GREATER_THAN": float(a > b), "SIGN": float(np.sign(a)),
        "COMPARE": float(abs(a - b) <= max(c, 1e-5)), "ROUND": math.floor(a + 0.5), "FLOOR": math.floor(a),
        "CEIL": math.ceil(a), "TRUNC": float(math.trunc(a)), "FRACT": a - math.floor(a),
        "MODULO": math.fmod(a, b) if b != 0 else 0.0,
        "FLOORED_MODULO": a - math.floor(a / b) * b if b != 0 else 0.0,
        "WRAP": a - (b - c) * math.floor((a - c) / (b - c)) if b != c else c,
        "SNAP": math.floor(safe_div(a, b)) * b,
        "PINGPONG": abs(((a - b) / (2 * b)) % 1.0 * 2 * b - b) if b != 0 else 0.0,
        "SINE": math.sin(a), "COSINE": math.cos(a), "TANGENT": math.tan(a),
        "ARCSINE": math.asin(a) if abs(a) <= 1 else 0.0, "ARCCOSINE": math.acos(a) if abs(a) <= 1 else 0.0,
        "ARCTANGENT": math.atan(a), "ARCTAN2": math.atan2(a, b), "SINH": math.sinh(a), "COSH": math.cosh(a),
        "TANH": math.tanh(a), "RADIANS": math.radians(a), "DEGREES": math.degrees(a),
        "SMOOTH_MIN": (min(a, b) - (max(c - abs(a - b), 0) / c) ** 3 * c / 6) if c != 0 else min(a, b),
        "SMOOTH_MAX": (max(a, b) + (max(c - abs(a - b), 0) / c) ** 3 * c / 6) if c != 0 else max(a, b),
    }
    return table[name]


MATH_CASES = [(1.5, 2.0, 0.5), (-2.25, 3.0, 0.1), (0.7, -0.4, 2.0), (-0.3, 0.0, 0.0), (4.0, 0.5, 1.0),
              (0.0, -1.0, 0.25), (2.0, 2.0, 0.0)]


@pytest.mark.parametrize("name", [n for n in P.MATH_OPS if n not in ("CLAMP01", "GAMMA", "CLAMP")])
def test_math_matches_blender(name):
    for a, b, c in MATH_CASES:
        want = py_math(name, a, b, c)
        got = hit_value(lambda bl, o: bl.op(P.OP_MATH, 1, a=o["a"], b=o["b"], c=o["c"], p=P.MATH[name]),
                        {"a": a, "b": b, "c": c})
        assert got == pytest.approx(want, rel=1e-9, abs=1e-12), (name, a, b, c)


def py_blend(name, t, a, b):
    """Blender's Mix node blend modes (Blender manual; Cycles svm_mix for the clamped ones)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    lerp = lambda x, y: x + (y - x) * t  # noqa: E731
    if name in ("HUE", "SATURATION", "VALUE", "COLOR"):
        h1, s1, v1 = colorsys.rgb_to_hsv(*a)
        h2, s2, v2 = colorsys.rgb_to_hsv(*b)
        if name == "HUE":
            return a if s2 == 0 else lerp(a, np.array(colorsys.hsv_to_rgb(h2, s1, v1)))
        if name == "SATURATION":
            return a if s1 == 0 else np.array(colorsys.hsv_to_rgb(h1, (1 - t) * s1 + t * s2, v1))
        if name == "VALUE":
            return np.array(colorsys.hsv_to_rgb(h1, s1, (1 - t) * v1 + t * v2))
        return a if s2 == 0 else lerp(a, np.array(colorsys.hsv_to_rgb(h2, s2, v1)))
    out = {
        "MIX": lerp(a, b), "DARKEN": lerp(a, np.minimum(a, b)), "LIGHTEN": lerp(a, np.maximum(a, b)),
        "MULTIPLY": lerp(a, a * b), "SCREEN": lerp(a, 1 - (1 - a) * (1 - b)), "ADD": a + t * b,
        "SUBTRACT": a - t * b, "DIFFERENCE": lerp(a, abs(a - b)),
        "EXCLUSION": np.maximum(lerp(a, a + b - 2 * a * b), 0),
        "OVERLAY": np.where(a < 0.5, lerp(a, 2 * a * b), lerp(a, 1 - 2 * (1 - a) * (1 - b))),
        "DIVIDE": np.where(b != 0, lerp(a, a / np.where(b != 0, b, 1)), a),
        "SOFT_LIGHT": lerp(a, (1 - a) * b * a + a * (1 - (1 - b) * (1 - a))),
        "LINEAR_LIGHT": a + t * (2 * b - 1),
        "DODGE": np.array([x if x == 0 else (1.0 if 1 - t * y <= 0 else min(x / (1 - t * y), 1.0))
                           for x, y in zip(a, b)]),
        "BURN": np.array([0.0 if (1 - t + t * y) <= 0 else min(max(1 - (1 - x) / (1 - t + t * y), 0), 1)
                          for x, y in zip(a, b)]),
    }
    return out[name]


@pytest.mark.parametrize("name", P.BLEND_OPS)
def test_mix_blend_modes(name):
    for _ in range(6):
        t = float(RNG.uniform(0, 1))
        a, b = RNG.uniform(0, 1.2, 3), RNG.uniform(0, 1.2, 3)
        got = hit_value(lambda bl, o: bl.op(P.OP_MIX, 3, a=o["t"], b=o["a"], c=o["b"], p=P.BLEND[name]),
                        {"t": t, "a": a, "b": b}, width=3)
        np.testing.assert_allclose(got, py_blend(name, t, a, b), rtol=1e-9, atol=1e-12, err_msg=name)


def test_colour_conversions_match_colorsys():
    for _ in range(20):
        c = RNG.uniform(0, 1, 3)
        hsv = hit_value(lambda bl, o: bl.op(P.OP_COLOR, 3, a=o["c"], p=P.COL_RGB2HSV), {"c": c}, 3)
        np.testing.assert_allclose(hsv, colorsys.rgb_to_hsv(*c), atol=1e-12)
        rgb = hit_value(lambda bl, o: bl.op(P.OP_COLOR, 3, a=o["c"], p=P.COL_HSV2RGB), {"c": c}, 3)
        np.testing.assert_allclose(rgb, colorsys.hsv_to_rgb(*c), atol=1e-12)
        h, l, s = colorsys.rgb_to_hls(*c)
        hsl = hit_value(lambda bl, o: bl.op(P.OP_COLOR, 3, a=o["c"], p=P.COL_RGB2HSL), {"c": c}, 3)
        np.testing.assert_allclose(hsl, (h, s, l), atol=1e-12)
        back = hit_value(lambda bl, o: bl.op(P.OP_COLOR, 3, a=o["c"], p=P.COL_HSL2RGB), {"c": (h, s, l)}, 3)
        np.testing.assert_allclose(back, c, atol=1e-9)


def euler(rx, ry, rz):
    X = np.array([[1, 0, 0], [0, math.cos(rx), -math.sin(rx)], [0, math.sin(rx), math.cos(rx)]])
    Y = np.array([[math.cos(ry), 0, math.sin(ry)], [0, 1, 0], [-math.sin(ry), 0, math.cos(ry)]])
    Z = np.array([[math.cos(rz), -math.sin(rz), 0], [math.sin(rz), math.cos(rz), 0], [0, 0, 1]])
    return Z @ Y @ X


@pytest.mark.parametrize("kind", ["POINT", "TEXTURE", "VECTOR", "NORMAL"])
def test_mapping(kind):
    v, loc, rot, sc = RNG.normal(size=3), RNG.normal(size=3), RNG.uniform(-3, 3, 3), RNG.uniform(0.2, 2, 3)
    R = euler(*rot)
    want = {"POINT": R @ (v * sc) + loc, "TEXTURE": (R.T @ (v - loc)) / sc, "VECTOR": R @ (v * sc),
            "NORMAL": (R @ (v / sc)) / np.linalg.norm(R @ (v / sc))}[kind]
    got = hit_value(lambda bl, o: bl.op(P.OP_MAPPING, 3, a=o["v"], b=o["lrs"], p=P.MAPPING_TYPES[kind]),
                    {"v": v, "lrs": np.concatenate([loc, rot, sc])}, 3)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


def test_checker_hsv_bricon_invert_maprange():
    # Checker: parity of the cell index sum; Color1 on odd cells (Cycles svm_checker: the cell at
    # the origin is Color2).
    for _ in range(20):
        v = RNG.uniform(-3, 3, 3)
        c1, c2 = RNG.uniform(0, 1, 3), RNG.uniform(0, 1, 3)
        sc = 2.0
        cell = np.floor((v * sc + 1e-6) * 0.999999)
        odd = int(abs(cell[0]) + abs(cell[1]) + abs(cell[2])) % 2 == 1
        got = hit_value(lambda bl, o: bl.op(P.OP_CHECKER, 4, a=o["v"], b=o["cs"]),
                        {"v": v, "cs": np.concatenate([c1, c2, [sc]])}, 3)
        np.testing.assert_allclose(got, c1 if odd else c2)
    c = RNG.uniform(0, 1, 3)
    h, s, v = colorsys.rgb_to_hsv(*c)
    want = np.array(colorsys.hsv_to_rgb((h + 0.1) % 1.0, min(s * 1.3, 1), v * 0.8)) * 0.7 + 0.3 * c
    got = hit_value(lambda bl, o: bl.op(P.OP_HSV, 3, a=o["c"], b=o["hsvf"]),
                    {"c": c, "hsvf": (0.6, 1.3, 0.8, 0.7)}, 3)  # hue 0.5 is no shift
    np.testing.assert_allclose(got, want, atol=1e-12)
    got = hit_value(lambda bl, o: bl.op(P.OP_BRICON, 3, a=o["c"], b=o["b"], c=o["k"]),
                    {"c": c, "b": 0.1, "k": 0.4}, 3)
    np.testing.assert_allclose(got, np.maximum((1.4) * c + 0.1 - 0.2, 0))
    got = hit_value(lambda bl, o: bl.op(P.OP_INVERT, 3, a=o["f"], b=o["c"]), {"f": 0.25, "c": c}, 3)
    np.testing.assert_allclose(got, 0.75 * c + 0.25 * (1 - c))
    # STEPPED: factor floor(f (steps + 1)) / steps, f = 0.6 -> 3/4
    for kind, x, want in (("LINEAR", 0.25, 2.0 + 0.5 * 4.0), ("STEPPED", 0.3, 2.0 + 0.75 * 4.0),
                          ("SMOOTHSTEP", 0.25, 2.0 + 0.5 * 4.0), ("SMOOTHERSTEP", 0.25, 2.0 + 0.5 * 4.0),
                          ("LINEAR", 2.0, 6.0)):
        # from [0, 0.5] to [2, 6], 4 steps, clamped; x = 0.25 is the middle (all types give 0.5)
        got = hit_value(lambda bl, o: bl.op(P.OP_MAPRANGE, 1, a=o["x"], b=o["r"], c=1,
                                            p=P.MAPRANGE_TYPES[kind]),
                        {"x": x, "r": (0.0, 0.5, 2.0, 6.0, 4.0)})
        assert got == pytest.approx(want), kind


def test_constant_material_compiles_to_constants():
    b = builder.Builder()
    col = b.op(P.OP_MIX, 3, a=b.const(0.25), b=b.const((1.0, 0.0, 0.0)), c=b.const((0.0, 0.0, 1.0)),
               p=P.BLEND["MIX"])
    rough = b.op(P.OP_MATH, 1, a=b.const(0.5), b=b.const(0.5), p=P.MATH["MULTIPLY"])
    prog = b.finish({P.O_BASE: col, P.O_ROUGHNESS: rough}, np.full(P.O_N, 7.0))
    assert not prog.varying and len(prog.code) == 0
    out = prog.constant_outputs()
    np.testing.assert_allclose(out[P.O_BASE:P.O_BASE + 3], (0.75, 0.0, 0.25))
    assert out[P.O_ROUGHNESS] == 0.25 and out[P.O_METALLIC] == 7.0
    np.testing.assert_allclose(evaluate(prog), out)


# -- textures -------------------------------------------------------------------------------------------

def oracle_lookup(img, x, y, interp, ext):
    """Filtered lookup of img (H, W, 4) float64 (row 0 bottom) written with numpy index maths."""
    H, W = img.shape[:2]

    def texel(i, j):
        if ext == "REPEAT":
            i, j = i % W, j % H
        elif ext == "EXTEND":
            i, j = min(max(i, 0), W - 1), min(max(j, 0), H - 1)
        elif ext == "MIRROR":
            i, j = i % (2 * W), j % (2 * H)
            i = i if i < W else 2 * W - 1 - i
            j = j if j < H else 2 * H - 1 - j
        elif not (0 <= i < W and 0 <= j < H):
            return np.zeros(4)
        return img[j, i]
    if interp == "Closest":
        return texel(math.floor(x * W), math.floor(y * H))
    px, py = x * W - 0.5, y * H - 0.5
    i0, j0 = math.floor(px), math.floor(py)
    tx, ty = px - i0, py - j0
    if interp == "Linear":
        wx, wy, off = [1 - tx, tx], [1 - ty, ty], 0
    else:
        B = lambda t: [(1 - t) ** 3 / 6, (3 * t ** 3 - 6 * t ** 2 + 4) / 6,  # noqa: E731
                       (-3 * t ** 3 + 3 * t ** 2 + 3 * t + 1) / 6, t ** 3 / 6]
        wx, wy, off = B(tx), B(ty), -1
    return sum(wx[i] * wy[j] * texel(i0 + off + i, j0 + off + j) for i in range(len(wx)) for j in range(len(wy)))


def tex_program(k, interp, ext):
    b = builder.Builder()
    uv = b.attr(P.A_UV, 3)
    t = b.op(P.OP_TEX, 4, a=uv, b=T.INTERPOLATIONS[interp], c=T.EXTENSIONS[ext], p=k, ints=("b", "c"))
    return b.finish({P.O_BASE: b.part(t, 0, 3), P.O_ALPHA: b.part(t, 3)}, np.zeros(P.O_N))


@pytest.mark.parametrize("interp", ["Closest", "Linear", "Cubic"])
@pytest.mark.parametrize("ext", ["REPEAT", "EXTEND", "CLIP", "MIRROR"])
def test_image_lookup(interp, ext):
    img8 = RNG.integers(0, 256, (5, 7, 4)).astype(np.uint8)
    imgf = RNG.uniform(0, 4, (5, 7, 3)).astype(np.float32)
    st = T.ImageStore()
    k8 = st.add(img8, "bytes", srgb=True)
    kf = st.add(imgf, "float")
    for x, y in list(RNG.uniform(-1.3, 2.2, (12, 2))) + [(0.0, 0.0), (1.0, 1.0), (0.5, 0.999)]:
        attrs = np.zeros(P.ATTR_N)
        attrs[P.A_UV:P.A_UV + 2] = (x, y)
        out = evaluate(tex_program(k8, interp, ext), attrs, st)
        want = oracle_lookup(img8.astype(np.float64) / 255, x, y, interp, ext)
        want[:3] = T.srgb_to_linear(want[:3])  # decoded after filtering (Cycles' byte sRGB)
        np.testing.assert_allclose(out[P.O_BASE:P.O_BASE + 3], want[:3], rtol=1e-9, atol=1e-12)
        assert out[P.O_ALPHA] == pytest.approx(want[3], abs=1e-12)
        out = evaluate(tex_program(kf, interp, ext), attrs, st)
        half = np.concatenate([imgf.astype(np.float16).astype(np.float64), np.ones((5, 7, 1))], axis=2)
        want = oracle_lookup(half, x, y, interp, ext)
        np.testing.assert_allclose(out[P.O_BASE:P.O_BASE + 3], want[:3], rtol=1e-9, atol=1e-12)


def test_image_storage_is_compact_and_exact_enough():
    st = T.ImageStore()
    st.add(np.zeros((4, 4, 3), np.uint8), "bytes")
    smooth = RNG.uniform(0.01, 10, (8, 8, 4)).astype(np.float32)
    k = st.add(smooth, "half ok")
    assert st.meta[k, T.META_KIND] == T.KIND_F16
    hdr = smooth.copy()
    hdr[0, 0, 0] = 1e6  # beyond half's range: kept as float32
    k2 = st.add(hdr, "hdr")
    assert st.meta[k2, T.META_KIND] == T.KIND_F32
    assert st.nbytes == 4 * 4 * 4 + 8 * 8 * 4 * 2 + 8 * 8 * 4 * 4
    # the half bits decode to numpy's float16 values, specials included
    bits = np.array([0.0, -0.0, 1e-7, 65504.0, np.inf, -2.5, 3.14159], np.float16)
    from native.shading.textures import _half
    for h in bits:
        assert _half(int(h.view(np.uint16))) == float(h)
    assert math.isnan(_half(int(np.array(np.nan, np.float16).view(np.uint16))))
    with pytest.raises(ValueError, match="zero"):
        st.add(np.zeros((0, 4, 4), np.uint8), "zero")


@pytest.mark.parametrize("interp", ["Closest", "Linear"])
def test_associated_alpha(interp):
    """Straight alpha associated at load (in the stored 8-bit sRGB codes, as Cycles' Blender image
    loader), the colour unassociated after filtering and before the sRGB decode when asked (the
    Alpha output used)."""
    img = RNG.integers(0, 256, (4, 5, 4)).astype(np.uint8)
    st = T.ImageStore()
    k = st.add(img, "rgba", srgb=True, associate=True)
    assoc = img.astype(np.float64)
    assoc[..., :3] = np.floor(assoc[..., :3] * assoc[..., 3:] / 255.0 + 1e-9)
    assoc /= 255.0
    for x, y in RNG.uniform(0, 1, (10, 2)):
        attrs = np.zeros(P.ATTR_N)
        attrs[P.A_UV:P.A_UV + 2] = (x, y)
        f = oracle_lookup(assoc, x, y, interp, "REPEAT")
        for unassoc in (False, True):
            b = builder.Builder()
            t = b.op(P.OP_TEX, 4, a=b.attr(P.A_UV, 3), b=T.INTERPOLATIONS[interp],
                     c=T.EXT_REPEAT | (T.UNASSOCIATE if unassoc else 0), p=k, ints=("b", "c"))
            out = evaluate(b.finish({P.O_BASE: b.part(t, 0, 3)}, np.zeros(P.O_N)), attrs, st)
            rgb = f[:3] / f[3] if unassoc and 0 < f[3] < 1 else f[:3]
            np.testing.assert_allclose(out[P.O_BASE:P.O_BASE + 3], T.srgb_to_linear(rgb), rtol=1e-9, atol=1e-12)


def test_bump_tilts_the_normal_by_the_surface_gradient():
    """OP_BUMP (Cycles' svm_node_set_bump) on a height h = sin(4 x) + 0.5 cos(3 z) of the world
    position, its banks at offsets along two skew edge directions: the normal is
    normalize(s · normalize(N − d ∇h) + (1 − s) · N) (Mikkelsen's surface gradient of a plane
    with normal N = −y), to the accuracy of the finite difference."""
    b = builder.Builder()
    hs = []
    for bank in range(P.BUMP_BANKS):
        b.bank = bank
        pos = b.attr(P.A_P, 3)
        hx = b.op(P.OP_MATH, 1, a=b.op(P.OP_MATH, 1, a=b.part(pos, 0), b=b.const(4.0), c=b.const(0.0),
                                       p=P.MATH["MULTIPLY"]), b=b.const(0.0), c=b.const(0.0), p=P.MATH["SINE"])
        hz = b.op(P.OP_MATH, 1, a=b.op(P.OP_MATH, 1, a=b.part(pos, 2), b=b.const(3.0), c=b.const(0.0),
                                       p=P.MATH["MULTIPLY"]), b=b.const(0.0), c=b.const(0.0), p=P.MATH["COSINE"])
        hs.append(b.op(P.OP_MATH, 1, a=hz, b=b.const(0.5), c=hx, p=P.MATH["MULTIPLY_ADD"]))
    b.bank = 1
    p1 = b.attr(P.A_P, 3)
    b.bank = 2
    p2 = b.attr(P.A_P, 3)
    b.bank = 0
    p0 = b.attr(P.A_P, 3)
    sub = lambda u, v: b.join([b.op(P.OP_MATH, 1, a=b.part(u, i), b=b.part(v, i), c=b.const(0.0),  # noqa: E731
                                    p=P.MATH["SUBTRACT"]) for i in range(3)])
    dx, dy = sub(p1, p0), sub(p2, p0)
    strength, dist = 0.9, 0.6
    args = b.join([b.const(strength), b.const(dist)] + hs)
    dp = b.join([b.part(dx, i) for i in range(3)] + [b.part(dy, i) for i in range(3)])
    nrm = b.op(P.OP_BUMP, 3, a=args, b=b.attr(P.A_N, 3), c=dp)
    prog = b.finish({P.O_NORMAL: nrm}, np.zeros(P.O_N))
    pk = P.pack([prog])
    x, z = 0.3, -0.4
    e1, e2 = np.array([1e-3, 0.0, 4e-4]), np.array([-3e-4, 0.0, 1.2e-3])    # skew offsets in the plane
    attrs = np.zeros(P.ATTR_N)
    for k, off in enumerate((np.zeros(3), e1, e2)):
        attrs[k * P.ATTR_BANK + P.A_P:k * P.ATTR_BANK + P.A_P + 3] = np.array([x, 0.0, z]) + off
        attrs[k * P.ATTR_BANK + P.A_N:k * P.ATTR_BANK + P.A_N + 3] = (0.0, -1.0, 0.0)
    out = np.empty(P.O_N)
    run(pk.code, pk.init, pk.table, pk.outs, pk.curves, 0, attrs, np.zeros((1, 4), np.int64), np.zeros(4, np.uint8),
        np.zeros(4, np.uint16), np.zeros(4, np.float32), out)
    grad = np.array([4 * math.cos(4 * x), 0.0, -1.5 * math.sin(3 * z)])
    n = np.array([0.0, -1.0, 0.0])
    tilted = (n - dist * grad) / np.linalg.norm(n - dist * grad)
    want = strength * tilted + (1 - strength) * n
    np.testing.assert_allclose(out[P.O_NORMAL:P.O_NORMAL + 3], want / np.linalg.norm(want), atol=5e-3)
