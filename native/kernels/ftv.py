"""FTV's two kernels at remapping vertices (paper §5.3, §5.6), on the path kernel's pieces.

    classify        §5.3 at the hits where eye paths reach a remapping object: a photon-mapping
                    vertex (case 1), an emission-only vertex, or a specular sample that continues
                    the path as a chain (case 3); a per-hit material's program runs there
                    (kernels/shaded.material_at), and where its Alpha lets the ray through the
                    ray goes on unchanged (CASE_THROUGH)
    put_chains      the chains' vertex data (case 3) into the eye paths' chain rows
    vertex_scatter  the first bounce of a sub-path from a path-tracing vertex (3c): next-event
                    estimation and a sample of the vertex's specular lobes

Both write the continuation rays in a state.Bounce record, which path.gather turns into rays of
the path driver (native/integrators/path.py). Cases: see CASE_* below.
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

from . import bsdf as B
from . import lights as LK
from . import sampler as S
from .geom import luminance, offset_origin
from .path import (_put3, _r3, bounce_limits, hit_attributes, light_sample, opaque_closure, put_counts, put_ray,
                   put_shadow, specular_part, surface_emission, valid_weight)
from .sched import claim, done
from .shaded import NO_TINT, TINT_N, closure_at, material_at
from .state import DIRECTION, LIGHT_POSITION, LIGHT_SELECT, LOBE, SHADER, bounce_dim

CASE_NONE, CASE_PHOTON, CASE_EMIT_TERMINAL, CASE_EMIT, CASE_CHAIN, CASE_THROUGH, CASE_THROUGH_PHOTON = range(7)
# At a surface of Alpha α < 1 (shading.hit.closure_inputs' a1), as path.shade lights every hit
# there with α × an opaque closure (Cycles lights a hit before it picks the transparent closure):
# the case-1 choice is made on every sample, its photon-mapping vertex weighted α (attenuation
# α β / p_d, emission Le / α: its expectation unchanged); where the ray passes (probability
# 1 − α) that vertex is of an opaque closure drawn anew (path.opaque_closure) and the ray goes on
# (CASE_THROUGH_PHOTON: both); a chain (case 3) starts only where the ray did not pass, as PT's
# BSDF sample. A path can then keep a vertex at each transparent remapping surface it crosses.

# Per classified hit (K rows): case int8; Le, atten, rho (K, 3) float64: emission, attenuation
# (β / the case's probability, × Alpha at case 1), diffuse weight; p, n, ng, wo (K, 3) the hit
# point, its shading and geometric normals as interpolated and the direction to the viewer; ns,
# ngs (K, 3) the normals turned to the viewer's side (the closure's); for a chain: wi0, w0 (K, 3)
# the specular sample and its weight f cos / pdf, pdf0 (K,), delta0 (K,) bool, kind0 (K,) int64;
# row (K,) int64 the material-table row of the hit's closure and tint (K, TINT_N) its colours and
# orientation (kernels/shaded.NO_TINT's layout; n is then the program's normal).
Classified = namedtuple("Classified", ["case", "Le", "atten", "rho", "p", "n", "ng", "wo", "ns", "ngs", "wi0", "w0",
                                       "pdf0", "delta0", "kind0", "row", "tint"])

# Path-tracing vertices (K rows): p, n, ng, wo (K, 3) float64 as Classified; mat (K,) int64;
# cnt (K, 3) int32 bounce counters before the vertex's sample; pix, index (K,) int64 the sub-path's
# sampler pixel and index; wi0, w0, pdf0, delta0, kind0: the eye path's own specular sample; mat
# and tint (K, TINT_N) float64: the closure's row and colours (Classified's row, tint).
Vertices = namedtuple("Vertices", ["p", "n", "ng", "wo", "mat", "cnt", "pix", "index", "wi0", "w0", "pdf0", "delta0",
                                   "kind0", "tint"])


@njit(cache=True, nogil=True, error_model="numpy")
def _r11(a, i, o):
    return (a[i, o], a[i, o + 1], a[i, o + 2], a[i, o + 3], a[i, o + 4], a[i, o + 5], a[i, o + 6], a[i, o + 7],
            a[i, o + 8], a[i, o + 9], a[i, o + 10])


@njit(cache=True, nogil=True, error_model="numpy")
def _tint_at(a, i):
    """Row i of a (K, TINT_N) tint array as the tuple closure_at takes (NO_TINT's layout)."""
    return _r11(a, i, 0) + _r11(a, i, 11) + _r11(a, i, 22) + _r11(a, i, 33)


assert TINT_N == 44, "_tint_at spells out TINT_N values"


@njit(cache=True, nogil=True, error_model="numpy")
def _photon_vertex(lb, u_lobe, a, b, Le, j, fr, p, ng, wo, res):
    """Case 1 of closure lb (frame fr = path.light_sample's) at row j of res (Classified) if the
    lobe number u_lobe picks it (probability p_d, 1 without specular lobes) and lb has a diffuse
    lobe: attenuation a β / p_d (β = b; a: the surface's Alpha, 1 where opaque), emission Le / a,
    the hit p, ng, wo and the closure's normals and diffuse weight. Returns whether it did."""
    p_d = lb.p_d
    p_sp = lb.p_g + lb.p_s + lb.p_c + lb.p_sh
    if not ((u_lobe < p_d or p_sp <= 0) and luminance(lb.diffuse) > 0):
        return False
    s = p_d if p_sp > 0 else 1.0
    if a < 1.0:
        _put3(res.atten, j, (b[0] * a / s, b[1] * a / s, b[2] * a / s))
        _put3(res.Le, j, (Le[0] / a, Le[1] / a, Le[2] / a))
    else:
        _put3(res.atten, j, (b[0] / s, b[1] / s, b[2] / s))
        _put3(res.Le, j, Le)
    _put3(res.p, j, p)
    _put3(res.ng, j, ng)
    _put3(res.wo, j, wo)
    _put3(res.ns, j, fr[0])
    _put3(res.ngs, j, fr[3])
    _put3(res.rho, j, lb.diffuse)
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def classify(ctr, chunk, nrows, k, seed, rows, scene, ray, hits, res, out):
    """§5.3 for the rays rows (K,) of `ray` (state.Rays) at bounce k, whose hits (state.Hits)
    are on remapping objects: res (Classified) per row, and in out (state.Bounce) rows the chain's
    continuation (alive, o, d, beta, pdf, p, cnt, terminal), or for CASE_THROUGH(_PHOTON) the ray
    itself continued past the hit."""
    tri_p, tri_n, tri_ng, tri_mat = scene.tri_p, scene.tri_n, scene.tri_ng, scene.tri_mat
    emissive, emission, mt, lim = scene.emissive, scene.emission, scene.materials, scene.limits
    prim, b1, b2 = hits.prim, hits.b1, hits.b2
    d, beta, cnt, terminal, pix, idx = ray.d, ray.beta, ray.cnt, ray.terminal, ray.pix, ray.idx
    prev_pdf, prev_p, shaders = ray.prev_pdf, ray.prev_p, scene.shaders
    per_hit, em_var = shaders[5], shaders[15]
    row_o, tint_o = res.row, res.tint
    case, Le_o, atten, rho, p_o, n_o, ng_o, wo_o = res.case, res.Le, res.atten, res.rho, res.p, res.n, res.ng, res.wo
    ns_o, ngs_o, wi0, w0, pdf0, delta0, kind0 = res.ns, res.ngs, res.wi0, res.w0, res.pdf0, res.delta0, res.kind0
    alive, nx_o, nx_d, nx_beta, nx_pdf, nx_p = out.alive, out.o, out.d, out.beta, out.pdf, out.p
    nx_cnt, nx_term = out.cnt, out.terminal
    dim = bounce_dim(k)
    key_lobe = S.dim_key(seed, dim + LOBE)
    key_dir = S.dim_key(seed, dim + DIRECTION)
    key_shader = S.dim_key(seed, dim + SHADER)
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for j in range(a_, b_):
            i = rows[j]
            alive[j] = False
            case[j] = CASE_NONE
            pr = prim[i]
            p, n, ng = hit_attributes(tri_p, tri_n, tri_ng, pr, b1[i], b2[i])
            n_s = n
            wo = (-d[i, 0], -d[i, 1], -d[i, 2])
            _e, Le = surface_emission(tri_mat, emissive, emission, pr)
            m = tri_mat[pr]
            through = False
            row = m
            tint = NO_TINT
            em = (0.0, 0.0, 0.0)
            a = 1.0
            u_h = 0.0
            if per_hit[m]:
                # The material's program at this hit, as in path.shade (the same SHADER dimension).
                u_h = np.float64(S.get1k(key_shader, pix[i], idx[i]))
                through, row, n, tint, em, a = material_at(shaders, m, pr, b1[i], b2[i], p, n, ng, wo, k == 0, u_h)
                if em_var[m]:
                    Le = (Le[0] + em[0], Le[1] + em[1], Le[2] + em[2])
            row_o[j] = row
            for c in range(TINT_N):
                tint_o[j, c] = tint[c]
            b = _r3(beta, i)
            u_lobe = np.float64(S.get1k(key_lobe, pix[i], idx[i]))
            if through:
                # Transparent here: the ray goes on times the Transparent BSDF's colour (its MIS
                # state and counters unchanged); its per-hit emission (closure_inputs: α × the
                # program's on either side) is added as an emission vertex's, unless the opaque
                # closure's photon-mapping vertex (α × its light, see CASE_THROUGH_PHOTON; drawn
                # with the rest of the SHADER uniform above α) carries it.
                case[j] = CASE_THROUGH
                Le_t = em if em_var[m] else (0.0, 0.0, 0.0)
                _put3(Le_o, j, Le_t)
                _put3(atten, j, b)
                if a > 0.0 and not terminal[i]:
                    u_o = min((u_h - a) / (1.0 - a), 1.0 - 1e-12)
                    ok, lb, fr = opaque_closure(shaders, mt, m, pr, (b1[i], b2[i]), p, n_s, ng, wo, k == 0, a * u_o)
                    if ok and _photon_vertex(lb, u_lobe, a, b, Le_t, j, fr, p, ng, wo, res):
                        case[j] = CASE_THROUGH_PHOTON
                alive[j] = k + 1 <= lim[0]
                _put3(nx_beta, j, (beta[i, 0] * tint[0], beta[i, 1] * tint[1], beta[i, 2] * tint[2]))
                _put3(nx_o, j, offset_origin(p, ng, (-wo[0], -wo[1], -wo[2])))
                _put3(nx_d, j, (-wo[0], -wo[1], -wo[2]))
                nx_pdf[j] = prev_pdf[i]
                _put3(nx_p, j, _r3(prev_p, i))
                put_counts(nx_cnt, nx_term, j, cnt[i, 0], cnt[i, 1], cnt[i, 2], terminal[i])
                continue
            _put3(Le_o, j, Le)
            _put3(p_o, j, p)
            _put3(n_o, j, n)
            _put3(ng_o, j, ng)
            _put3(wo_o, j, wo)
            if terminal[i]:
                # Past a bounce limit: only the object's emission (as in PT).
                if luminance(Le) > 0:
                    case[j] = CASE_EMIT_TERMINAL
                    _put3(atten, j, b)
                continue
            lb, cn, cng, ct, cb, wo_l, _ent, _fl = closure_at(shaders, mt, row, n, ng, wo, tint, n_s)
            ua, ub = S.get2k(key_dir, pix[i], idx[i])
            p_d = lb.p_d
            p_sp = lb.p_g + lb.p_s + lb.p_c + lb.p_sh
            if u_lobe < p_d or p_sp <= 0:
                # Case 1: a photon-mapping vertex (emission-only without a diffuse lobe).
                if _photon_vertex(lb, u_lobe, a, b, Le, j, (cn, ct, cb, cng, wo_l), p, ng, wo, res):
                    case[j] = CASE_PHOTON
                elif luminance(Le) > 0:
                    case[j] = CASE_EMIT
                    s = p_d if p_sp > 0 else 1.0
                    _put3(atten, j, (b[0] / s, b[1] / s, b[2] / s))
                continue
            # Case 3: sample the specular lobes; the path continues as a chain.
            case[j] = CASE_CHAIN
            u2 = min(max((u_lobe - p_d) / max(p_sp, 1e-30), 0.0), 1.0 - 1e-12)
            wi, weight, bpdf, kind, delta = B.sample(specular_part(lb), cn, ct, cb, cng, wo_l, u2, np.float64(ua),
                                                     np.float64(ub))
            at = (b[0] / p_sp, b[1] / p_sp, b[2] / p_sp)
            _put3(atten, j, at)
            _put3(wi0, j, wi)
            _put3(w0, j, weight)
            pdf0[j] = bpdf
            delta0[j] = delta
            kind0[j] = kind
            if p_d > 0:
                _put3(Le_o, j, (0.0, 0.0, 0.0))          # the emission goes with case 1
            nd, ngl, ntr, term = bounce_limits(lim, k, kind, cnt, i)
            if valid_weight(kind, weight):
                alive[j] = True
                _put3(nx_beta, j, (at[0] * weight[0], at[1] * weight[1], at[2] * weight[2]))
                put_ray(nx_o, nx_d, nx_pdf, nx_p, j, p, ng, wi, bpdf, delta)
                put_counts(nx_cnt, nx_term, j, nd, ngl, ntr, term)
        done(ctr, b_ - a_)


@njit(cache=True, nogil=True, error_model="numpy")
def put_chains(ctr, chunk, nrows, c3, rows, k, res, obj, cnt, f_off, chain_f, chain_i):
    """The chain vertices c3 (C,) of a classify call (rows of `res`, Classified) into rows
    rows (C,) of the paths' chain columns: chain_f (N, F) float64 at column offsets f_off (11,)
    int64 (p, n, ng, wo, atten, wi0, w0, Le, then pdf0, delta0, tint: ftv/vertices.CHAIN_FLOATS),
    chain_i (N, 7) int64: material row, object obj (K,), bounce k, counters cnt[:, :3] (cnt (C, 4)
    int32, the rays' state.Rays.cnt), kind0."""
    vec = (res.p, res.n, res.ng, res.wo, res.atten, res.wi0, res.w0, res.Le)
    pdf0, delta0, kind0, row, tint = res.pdf0, res.delta0, res.kind0, res.row, res.tint
    o_pdf, o_delta, o_tint = f_off[8], f_off[9], f_off[10]
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for q in range(a_, b_):
            j = c3[q]
            R = rows[q]
            for v in range(8):
                a = vec[v]
                for c in range(3):
                    chain_f[R, f_off[v] + c] = a[j, c]
            chain_f[R, o_pdf] = pdf0[j]
            chain_f[R, o_delta] = 1.0 if delta0[j] else 0.0
            for c in range(TINT_N):
                chain_f[R, o_tint + c] = tint[j, c]
            chain_i[R, 0] = row[j]
            chain_i[R, 1] = obj[j]
            chain_i[R, 2] = k
            chain_i[R, 3] = cnt[q, 0]
            chain_i[R, 4] = cnt[q, 1]
            chain_i[R, 5] = cnt[q, 2]
            chain_i[R, 6] = kind0[j]
        done(ctr, b_ - a_)


@njit(cache=True, nogil=True, error_model="numpy")
def vertex_scatter(ctr, chunk, nrows, k, seed, first, scene, verts, out):
    """The first bounce of one sub-path from each path-tracing vertex of bounce k (Vertices):
    next-event estimation through the vertex's specular lobes (shadow ray into out.sh_*) and the
    continuation (out.alive, o, d, pdf, p, cnt, terminal; out.beta = its weight f cos / pdf):
    first: the eye path's own sample (wi0 ...), else a fresh sample of the specular lobes."""
    tri_obj, mt, lt, remap, shaders = scene.tri_obj, scene.materials, scene.lights, scene.remap, scene.shaders
    skip_remap, lim = scene.skip_remap_emitters, scene.limits
    vp, vn, vng, vwo, mat, cnt, pix, index = verts.p, verts.n, verts.ng, verts.wo, verts.mat, verts.cnt, verts.pix, \
        verts.index
    wi0, w0, pdf0, delta0, kind0, tint = verts.wi0, verts.w0, verts.pdf0, verts.delta0, verts.kind0, verts.tint
    sh_on, sh_o, sh_d, sh_t, sh_c = out.sh_on, out.sh_o, out.sh_d, out.sh_t, out.sh_c
    alive, nx_o, nx_d, nx_beta, nx_pdf, nx_p = out.alive, out.o, out.d, out.beta, out.pdf, out.p
    nx_cnt, nx_term = out.cnt, out.terminal
    has_lights = LK._g(lt, LK.SCALARS, 3) != 0.0
    dim = bounce_dim(k)
    key_sel = S.dim_key(seed, dim + LIGHT_SELECT)
    key_pos = S.dim_key(seed, dim + LIGHT_POSITION)
    key_lobe = S.dim_key(seed, dim + LOBE)
    key_dir = S.dim_key(seed, dim + DIRECTION)
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            alive[i] = False
            sh_on[i] = False
            p = _r3(vp, i)
            # (the vertex keeps its shading normal only: its sheen goes without the bump term)
            vn_i = _r3(vn, i)
            lb0, cn, cng, ct, cb, wo_l, _ent, _fl = closure_at(shaders, mt, mat[i], vn_i, _r3(vng, i), _r3(vwo, i),
                                                               _tint_at(tint, i), vn_i)
            lb = specular_part(lb0)
            P = pix[i]
            I = index[i]
            if has_lights:
                on, c, org, tmax, lwi = light_sample(lt, tri_obj, remap, skip_remap, (key_sel, key_pos), P, I, p, lb,
                                                     (cn, ct, cb, cng, wo_l))
                put_shadow(sh_on, sh_o, sh_d, sh_t, sh_c, i, on, c, org, lwi, tmax)
            if first:
                wi = _r3(wi0, i)
                weight = _r3(w0, i)
                bpdf = pdf0[i]
                delta = delta0[i]
                kind = kind0[i]
            else:
                u_lobe = np.float64(S.get1k(key_lobe, P, I))
                ua, ub = S.get2k(key_dir, P, I)
                wi, weight, bpdf, kind, delta = B.sample(lb, cn, ct, cb, cng, wo_l, u_lobe, np.float64(ua),
                                                         np.float64(ub))
            if not valid_weight(kind, weight):
                continue
            nd, ngl, ntr, term = bounce_limits(lim, k, kind, cnt, i)
            alive[i] = True
            _put3(nx_beta, i, weight)
            put_ray(nx_o, nx_d, nx_pdf, nx_p, i, p, cng, wi, bpdf, delta)
            put_counts(nx_cnt, nx_term, i, nd, ngl, ntr, term)
        done(ctr, b_ - a_)
