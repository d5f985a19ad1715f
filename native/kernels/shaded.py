"""The lobes of a per-hit material (native/shading/hit.py): a white material-table row's
bsdf.Lobes with the hit's colours, and the material at a hit for the kernels that set up a
closure outside the path kernel's shade (FTV's classification, photon scattering: material_at,
closure_at), as the path kernel sets it up."""
from __future__ import annotations

from numba import njit

from . import bsdf as B
from . import closure_mix as CM
from .bsdf import Lobes
from .geom import dot
from .materials import M_SHLAYER, M_SHSIG, _mg
from .sheen import VELVET_SIGMA_MIN, sheen_lobe, sheen_table_at
from .shading_normal import bump_params
from ..shading import hit as SH

_J = dict(cache=True, nogil=True, error_model="numpy")
_I = dict(cache=True, nogil=True, error_model="numpy", inline="always")

# One side's colours and orientation (dt, gt, f0, tangent, coat normal, lobe parameters) as SIDE_N
# floats (tint_of): diffuse tint, glass tint, glossy F0 (−1: the row's), the glossy lobe's tangent
# and the coat's normal (world, zero: none; bsdf.orient_lobes_at, setup_coat), the glossy lobe's
# aspect (−1: the row's) and rotation, the sheen's colour (−1: the row's) and roughness (hit.NO_LP,
# sheen_at); NO_SIDE leaves the row's lobes as they are. A hit's record (material_at, TINT_N
# floats): side 1's, then row2 (−1: one closure) and w2, then side 2's (a Mix Shader evaluated on
# both sides, shading/hit.closure_inputs' pair). Constant materials carry NO_TINT.
NO_SIDE = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0, -1.0, -1.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) + SH.NO_LP
SIDE_N = 21
NO_TINT = NO_SIDE + (-1.0, 0.0) + NO_SIDE
TINT_N = 2 * SIDE_N + 2


@njit(**_J)
def _tinted(diffuse, glossy, glass, g_ms_white, dt, gt, f0, e_avg):
    """(diffuse × dt, glossy, glass × gt, g_ms) with glossy F0 = f0 unless f0[0] < 0, and then the
    Multiscatter GGX factor of that F0 (see tint_lobes)."""
    g = glossy
    g_ms = g_ms_white
    if f0[0] >= 0:
        g = f0
        ms = [0.0, 0.0, 0.0]
        for c in range(3):
            fss = min(max(f0[c] + (1.0 - f0[c]) / 21.0, 0.0), 1.0)
            fms = 1.0 if fss == 1.0 else fss * e_avg / max(1.0 - fss * (1.0 - e_avg), 1e-12)
            ms[c] = 1.0 + fms * (g_ms_white[c] - 1.0)
        g_ms = (ms[0], ms[1], ms[2])
    return ((diffuse[0] * dt[0], diffuse[1] * dt[1], diffuse[2] * dt[2]), g,
            (glass[0] * gt[0], glass[1] * gt[1], glass[2] * gt[2]), g_ms)


@njit(**_J)
def tint_lobes(lb, dt, gt, f0, e_avg, bump):
    """bsdf.Lobes lb (set up from a white row) with the hit's colours and its bump shadowing term
    bump = (α², smooth normal in the frame) (shading_normal.bump_params): diffuse × dt, glass × gt,
    glossy F0 = f0 unless f0[0] < 0, and then the Multiscatter GGX factor of that F0: with
    F_ss = F0 + (1 − F0)/21 (∫ 2μ Schlick dμ) and the row's Ē = e_avg, F_ms = F_ss Ē / (1 − F_ss (1 − Ē))
    (albedo.multiscatter_fms), factor 1 + F_ms (1 − E)/E = 1 + F_ms (g_ms_white − 1). Lobe selection
    probabilities stay the white row's (any positive choice keeps the estimator unbiased: sample
    and eval use the same ones)."""
    d, g, gl, g_ms = _tinted(lb.diffuse, lb.glossy, lb.glass, lb.g_ms, dt, gt, f0, e_avg)
    return Lobes(d, g, lb.g_a2, lb.g_fres, gl, lb.s_a2, lb.ior, lb.eta,
                 lb.g_mirror, lb.s_smooth, lb.p_d, lb.p_g, lb.p_s, lb.g_b, g_ms, lb.s_ms, lb.d_a, lb.d_b,
                 lb.d_ms, lb.c_w, lb.c_a2, lb.c_ior, lb.c_mirror, lb.p_c, lb.base_w, lb.sh_w, lb.sh_a, lb.sh_b,
                 lb.sh_cx, lb.sh_cy, lb.p_sh, lb.g_ax, lb.g_ay, lb.g_tc, lb.g_ts, lb.c_n, bump[0], bump[1], lb.d_n,
                 lb.sh_v, lb.s_r)


@njit(**_I)
def material_at(shaders, m, prim, b1, b2, p, n, ng, wo, camera, u):
    """Material m at a hit (prim, barycentrics b1, b2; position p, normals n, ng, toward the
    viewer wo; camera: a camera ray; u uniform, the SHADER dimension): (through, row, normal,
    tint (TINT_N: NO_TINT's layout), emission (3), a1) for closure_at, as the path kernel sets the
    closure up (a Mix Shader on both sides where shading/mix_pairs allows, the same decisions
    from u). through: the hit passes the ray on (Alpha), times tint[0:3] (the Transparent BSDF's
    colour); row: the material-table row whose lobes to set up; emission: the program's (also when
    through), to be added where shaders[15][m] (the material's emission varies per hit; its row then
    emits nothing); a1: closure_inputs' (the material's Alpha, 0 where the ray passed at a Mix
    side's; 1 for a constant material)."""
    if shaders[5][m]:
        through, row, nn, dt, gt, f0, em, tg, cn, lp, row2, w2, dt2, gt2, f02, lp2, a1 = SH.closure_inputs(
            shaders, m, prim, b1, b2, p, n, ng, wo, camera, u, True)
        return through, row, nn, tint_of(dt, gt, f0, tg, cn, lp) + (float(row2), w2) + \
            tint_of(dt2, gt2, f02, tg, cn, lp2), em, a1
    return False, m, n, NO_TINT, (0.0, 0.0, 0.0), 1.0


@njit(**_I)
def closure_at(shaders, mt, row, n, ng, wo, tint, ns):
    """The closure of a hit's record (material_at): lobes_at of row, or where the record names a
    second side (row2 ≥ 0), mix_lobes_at of both, as the path kernel sets it up."""
    if tint[21] >= 0.0:                      # (literal slices: numba types them statically)
        return mix_lobes_at(shaders, mt, row, tint[0:21], int(tint[21]), tint[23:44], tint[22], n, ng, wo, ns)
    return lobes_at(shaders, mt, row, n, ng, wo, tint[0:21], ns)


assert SIDE_N == 21 and TINT_N == 44, "closure_at spells out the record's layout"


@njit(**_I)
def tint_of(dt, gt, f0, tangent, coat_n, lp):
    """One side's SIDE_N record (NO_SIDE's layout) of a hit's closure inputs
    (shading/hit.closure_inputs; lp its lobe parameters)."""
    return (dt[0], dt[1], dt[2], gt[0], gt[1], gt[2], f0[0], f0[1], f0[2], tangent[0], tangent[1], tangent[2],
            coat_n[0], coat_n[1], coat_n[2], lp[0], lp[1], lp[2], lp[3], lp[4], lp[5])


@njit(**_I)
def lobes_at(shaders, mt, row, n, ng, wo, tint, ns):
    """bsdf.setup of material-table row `row` with one side's tint record (tint_of): its coat
    normal, colours and tangent, and shading normal n; ns: the hit's smooth normal (n where there
    is no bump)."""
    lb, cn, cng, ct, cb, wo_l, ent, fl = B.setup_coat(row, n, ng, wo, mt, (tint[12], tint[13], tint[14]))
    lb = B.orient_lobes_at(lb, mt, row, cn, ct, cb, (tint[9], tint[10], tint[11]), (tint[15], tint[16]))
    bump = bump_at(ns, n, ng, wo, cn, ct, cb)
    if tint[6] >= 0 or tint[0] != 1.0 or tint[1] != 1.0 or tint[2] != 1.0 or tint[3] != 1.0 or tint[4] != 1.0 \
            or tint[5] != 1.0 or bump[0] >= 0.0:
        lb = tint_lobes(lb, (tint[0], tint[1], tint[2]), (tint[3], tint[4], tint[5]), (tint[6], tint[7], tint[8]),
                        shaders[16][row], bump)
    if tint[17] >= 0.0:
        lb = sheen_at(lb, mt, row, wo_l, (tint[17], tint[18], tint[19]), tint[20], shaders[21], dot(n, ng) > 0.0)
    return lb, cn, cng, ct, cb, wo_l, ent, fl


@njit(**_J)
def sheen_at(lb, mt, row, wo_l, col, r, tabs, reflects):
    """Lobes lb (set up from material-table row `row`) with the hit's sheen of colour col and
    roughness r, in the row's distribution and layering (tabs: native.albedo.sheen_hit_tables;
    reflects: the diffuse-type lobes can reflect, shading_normal.closure_normals' k_d). It
    replaces the row's sheen (a Sheen BSDF's, added); a Principled's rows have none
    (shading/hit.variants), so as the top layer it takes 1 − the largest channel of its albedo
    from every lobe beneath here (bsdf.setup_coat's rule). Its selection probability is
    w / (w + k), w its albedo's luminance, k what it leaves of the (white-row) lobes beneath; the
    others keep their ratios (any positive choice is unbiased: sample and eval share them)."""
    sig = _mg(mt, M_SHSIG, row)
    mu = wo_l[2]
    if sig > 0.0:
        sh = sheen_lobe(col, sheen_table_at(tabs, 3, r, mu), 1.0, 0.0, max(r, VELVET_SIGMA_MIN))
    else:
        sh = sheen_lobe(col, sheen_table_at(tabs, 0, r, mu), sheen_table_at(tabs, 1, r, mu),
                        sheen_table_at(tabs, 2, r, mu), 0.0)
    sh_w, sh_a, sh_b, sh_v, layer, w = sh
    if not reflects:
        w = 0.0
        sh_w = (0.0, 0.0, 0.0)
    k = 1.0 - min(max(layer, 0.0), 1.0) if w > 0.0 and _mg(mt, M_SHLAYER, row) != 0.0 else 1.0
    rest = lb.p_d + lb.p_g + lb.p_s + lb.p_c
    q = w / (w + k) if rest > 1e-12 else (1.0 if w > 0.0 else 0.0)
    f = (1.0 - q) / rest if rest > 1e-12 else 0.0
    return Lobes(_s3(lb.diffuse, k), lb.glossy, lb.g_a2, lb.g_fres, _s3(lb.glass, k), lb.s_a2, lb.ior, lb.eta,
                 lb.g_mirror, lb.s_smooth, lb.p_d * f, lb.p_g * f, lb.p_s * f, lb.g_b, lb.g_ms, lb.s_ms, lb.d_a,
                 lb.d_b, lb.d_ms, lb.c_w * k, lb.c_a2, lb.c_ior, lb.c_mirror, lb.p_c * f, _s3(lb.base_w, k), sh_w,
                 sh_a, sh_b, lb.sh_cx, lb.sh_cy, q, lb.g_ax, lb.g_ay, lb.g_tc, lb.g_ts, lb.c_n, lb.d_ba2, lb.d_ns,
                 lb.d_n, sh_v, _s3(lb.s_r, k))


@njit(**_J)
def _s3(v, k):
    return (v[0] * k, v[1] * k, v[2] * k)


@njit(**_I)
def bump_at(ns, n, ng, wo, cn, ct, cb):
    """shading_normal.bump_params of a closure set up (bsdf.setup) with shading normal n at a hit
    of smooth normal ns, geometric normal ng, seen from wo; (cn, ct, cb) its frame."""
    return bump_params(ns, n, 1.0 if dot(ng, wo) >= 0 else -1.0, cn, ct, cb)


@njit(**_J)
def mix_lobes_at(shaders, mt, row, ta, row2, tb, w2, n, ng, wo, ns):
    """lobes_at of a Mix Shader evaluated on both sides (shading/hit.closure_inputs with pair:
    rows row and row2 with their tint records ta, tb (tint_of: each side's colours and
    anisotropy, which only its own glossy lobe reads; one tangent and coat normal), the weight w2
    of row2's side, one normal): closure_mix.mix_lobes of the two in one frame. Where one side bent the normal for its
    specular lobes (shading_normal.closure_normals) and the other did not, the other is set up
    again with the bent normal, so both lobes share the frame as in a single Principled."""
    na = n
    nb = n
    for _ in range(2):                       # one pass, two where a side bent the normal
        la, cn, cng, ct, cb, wo_l, ent, fl = lobes_at(shaders, mt, row, na, ng, wo, ta, ns)
        lb, cn2, _g, _t, _b, _w, _e, _f = lobes_at(shaders, mt, row2, nb, ng, wo, tb, ns)
        if cn2 == cn:
            break
        side = 1.0 if dot(ng, wo) >= 0 else -1.0
        if (lb.p_g > 0.0 or lb.p_s > 0.0) and not (la.p_g > 0.0 or la.p_s > 0.0):
            na = (cn2[0] * side, cn2[1] * side, cn2[2] * side)
        else:
            nb = (cn[0] * side, cn[1] * side, cn[2] * side)
    return CM.mix_lobes(la, 1.0 - w2, lb, w2), cn, cng, ct, cb, wo_l, ent, fl
