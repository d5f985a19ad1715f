"""The fused per-bounce kernel of native/integrators/path.py (and camera rays, hit attributes).

One `shade` call does, for every active ray of bounce k, everything between two embree queries
(paper Eq. 4 terms, as path.py's docstring defines them):

  1. the closest analytic emitter before the surface (lights.intersect; camera rays skip lights
     hidden from the camera), emission found by the ray with its MIS weight against NEE from the
     previous vertex (E_k), or the world and angular suns for rays that escape;
  2. at surface hits: position, shading normal (barycentric interpolation), geometric normal,
     material and object; mesh emission with MIS (E_k); the object id;
  3. for rays that may scatter: the closure (bsdfs.Closure), one light sample (lights.sample) and
     its unoccluded MIS-weighted contribution with a shadow ray (D_k before visibility), one BSDF
     sample, Russian roulette, Cycles' bounce limits, W_k, and the continuation ray.

The kernels are serial loops over chunks of rays claimed from an atomic counter (kernels/sched.py
runs them on the calling thread and the pool threads). Each ray writes only its own record row
and its own output slot, so the result does not depend on the number of threads.
Sampler dimensions: 2 + DIMS_PER_BOUNCE·k + (0 light selection, 1-2 light position, 3 lobe,
4-5 direction, 6 roulette, 7 the closure of a per-hit material: native/shading/hit.py), as path.py.

Materials with a varying shader program (sh, native/shading/hit.pack) get their closure at each
hit from shading.hit.closure_inputs: a material-table row, colours, normal and emission; with
probability 1 − Alpha the ray passes through the surface unchanged (stochastic transparency;
it counts as a bounce of the wavefront). Constant materials read the table as before.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import bsdf as B
from . import lights as LK
from . import sampler as S
from . import shaded
from ..shading import hit as SH
from .geom import dot, finite3, luminance, mis_power, normalize, offset_origin
from .sched import claim, done

DIMS_PER_BOUNCE = 8
D_LIGHT_SEL, D_LIGHT_POS, D_LOBE, D_BSDF, D_RR, D_HIT = 0, 1, 3, 4, 6, 7
INF = math.inf

_J = dict(cache=True, nogil=True, error_model="numpy")
_S = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_J)
def _r3(a, i):
    return (a[i, 0], a[i, 1], a[i, 2])


@njit(**_J)
def _put3(a, i, v):
    a[i, 0] = v[0]
    a[i, 1] = v[1]
    a[i, 2] = v[2]


@njit(**_J)
def _add_E(Ek, R, beta, i, acc, e0, e1, e2):
    """E_k of record row R; acc: Ek is the radiance accumulator, which gets β ⊙ E_k (β = the
    throughput Π W_j up to this vertex, so Σ_k β_k (E_k + D_k) = the backward sweep's L_0)."""
    if acc:
        Ek[R, 0] += beta[i, 0] * e0
        Ek[R, 1] += beta[i, 1] * e1
        Ek[R, 2] += beta[i, 2] * e2
    else:
        Ek[R, 0] += e0
        Ek[R, 1] += e1
        Ek[R, 2] += e2


@njit(**_J)
def _stack_add(P, T, depth, stride, R, e0, e1, e2):
    """ACP's fused form: add T ⊙ e to the innermost open level of path R (row level·stride + R of
    P, T: the level's partial sum and its throughput from the level's remapping vertex; stride = the
    number of paths, so each level of all paths is contiguous)."""
    top = depth[R] * stride + R
    P[top, 0] += T[top, 0] * e0
    P[top, 1] += T[top, 1] * e1
    P[top, 2] += T[top, 2] * e2


@njit(**_J)
def _open_level(P, T, objs, q, ob):
    """ACP's fused form: row q starts a level of object ob (−1: the eye's) with sum 0, throughput 1."""
    _put3(P, q, (0.0, 0.0, 0.0))
    _put3(T, q, (1.0, 1.0, 1.0))
    objs[q] = ob


@njit(**_J)
def convert(r, g, b, o, y_min, y_max, w_min, ramps, ramp_off, ramp_len, constant):
    """ACP's conversion (§4) of one one-sample estimate (r, g, b) at a vertex on remapping object
    o: w · t(u) (Eq. 1, 2, 5, as remap.RemapTable.convert: non-finite -> 0, y = max(Y, 0),
    w = max(y, w_min), u = clamp((y - y_min) / (y_max - y_min), 0, 1), a step at y_min when
    y_min == y_max; t from the object's table ramps[ramp_off[o]:+ramp_len[o]], LINEAR or
    CONSTANT as remap.ramp_lookup)."""
    if not (math.isfinite(r) and math.isfinite(g) and math.isfinite(b)):
        r = g = b = 0.0
    y = max(luminance((r, g, b)), 0.0)
    w = max(y, w_min[o])                                                # Eq. 1
    span = y_max[o] - y_min[o]
    if span > 0:
        u = min(max((y - y_min[o]) / span, 0.0), 1.0)                   # Eq. 2
    else:
        u = 1.0 if y >= y_min[o] else 0.0
    n = ramp_len[o]
    base = ramp_off[o]
    x = u * (n - 1)
    if constant[o]:
        j = min(int(math.floor(x + 1e-9)), n - 1)
        return (w * ramps[base + j, 0], w * ramps[base + j, 1], w * ramps[base + j, 2])     # Eq. 5
    if n == 1:
        return (w * ramps[base, 0], w * ramps[base, 1], w * ramps[base, 2])
    j = min(int(math.floor(x)), n - 2)
    f = x - j
    return (w * (ramps[base + j, 0] * (1.0 - f) + ramps[base + j + 1, 0] * f),
            w * (ramps[base + j, 1] * (1.0 - f) + ramps[base + j + 1, 1] * f),
            w * (ramps[base + j, 2] * (1.0 - f) + ramps[base + j + 1, 2] * f))


@njit(**_J)
def hit_attributes(tri_p, tri_n, tri_ng, prim, b1, b2):
    """Position, interpolated shading normal and geometric normal of a hit (path.SurfaceHit).
    b1, b2: float32 barycentrics of corners 1 and 2 (taken as float64)."""
    u = np.float64(b1)
    v = np.float64(b2)
    w = 1.0 - u - v
    p = (w * tri_p[prim, 0, 0] + u * tri_p[prim, 1, 0] + v * tri_p[prim, 2, 0],
         w * tri_p[prim, 0, 1] + u * tri_p[prim, 1, 1] + v * tri_p[prim, 2, 1],
         w * tri_p[prim, 0, 2] + u * tri_p[prim, 1, 2] + v * tri_p[prim, 2, 2])
    n = normalize((w * tri_n[prim, 0, 0] + u * tri_n[prim, 1, 0] + v * tri_n[prim, 2, 0],
                   w * tri_n[prim, 0, 1] + u * tri_n[prim, 1, 1] + v * tri_n[prim, 2, 1],
                   w * tri_n[prim, 0, 2] + u * tri_n[prim, 1, 2] + v * tri_n[prim, 2, 2]))
    return p, n, (tri_ng[prim, 0], tri_ng[prim, 1], tri_ng[prim, 2])


@njit(**_S)
def surface_hits(ctr, chunk, nrows, rows, prim, b1, b2, tri_p, tri_n, tri_ng, p_out, n_out, ng_out):
    """path.SurfaceHit: attributes of the hits rows (K,) of a Hits record."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for j in range(a_, b_):
            r = rows[j]
            p, n, ng = hit_attributes(tri_p, tri_n, tri_ng, prim[r], b1[r], b2[r])
            _put3(p_out, j, p)
            _put3(n_out, j, n)
            _put3(ng_out, j, ng)
        done(ctr, b_ - a_)



@njit(**_J)
def _filter_offset(table, u):
    """film.filter_offsets for one coordinate: Cycles' lookup_table_read of the inverse-CDF table
    at clamp(u, 0, 1)·(size − 1), minus the pixel centre."""
    size = len(table)
    s = min(max(u, 0.0), 1.0) * (size - 1)
    j0 = min(int(s), size - 1)
    j1 = min(j0 + 1, size - 1)
    t = s - j0
    return (1.0 - t) * table[j0] + t * table[j1] - 0.5

@njit(**_S)
def camera_rays(ctr, chunk, nrows, seed, pixel, index, width, height, table, frame3, rot, pos, persp, clip_start,
                o_out, d_out):
    """path.camera_rays. pixel (N,) int64 flat ids (row 0 = top), index (N,) int64.

    Position in the pixel: film.filter_offsets (Cycles' inverse-CDF table `table` at the sampler's
    dimensions 0-1); ray: camera.generate_rays (frame3 = top-left corner, right and down edges of
    the view frame in camera space; rot (3, 3), pos (3,) camera to world). Outputs (N, 3) float64
    holding float32-rounded values, as camera.generate_rays returns float32."""
    size = len(table)
    key = S.dim_key(seed, 0)
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            ux, uy = S.get2k(key, pixel[i], index[i])
            px = (pixel[i] % width) + 0.5 + _filter_offset(table, np.float64(ux))
            py = (pixel[i] // width) + 0.5 + _filter_offset(table, np.float64(uy))
            u = px / width
            v = py / height
            p = (frame3[0, 0] + u * frame3[1, 0] + v * frame3[2, 0],
                 frame3[0, 1] + u * frame3[1, 1] + v * frame3[2, 1],
                 frame3[0, 2] + u * frame3[1, 2] + v * frame3[2, 2])
            if persp:
                ln = math.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
                d = (p[0] / ln, p[1] / ln, p[2] / ln)
                k = clip_start / -d[2]
                o = (d[0] * k, d[1] * k, d[2] * k)
            else:
                o = (p[0], p[1], -clip_start)
                d = (0.0, 0.0, -1.0)
            for c in range(3):
                oc = o[0] * rot[c, 0] + o[1] * rot[c, 1] + o[2] * rot[c, 2] + pos[c]
                o_out[i, c] = np.float64(np.float32(oc))
            dw = (d[0] * rot[0, 0] + d[1] * rot[0, 1] + d[2] * rot[0, 2],
                  d[0] * rot[1, 0] + d[1] * rot[1, 1] + d[2] * rot[1, 2],
                  d[0] * rot[2, 0] + d[1] * rot[2, 1] + d[2] * rot[2, 2])
            ln = math.sqrt(dw[0] * dw[0] + dw[1] * dw[1] + dw[2] * dw[2])
            for c in range(3):
                d_out[i, c] = np.float64(np.float32(dw[c] / ln))
        done(ctr, b_ - a_)


@njit(**_S)
def shade(ctr, chunk, nrows, k, seed, lim, o, d, act, beta, prev_pdf, prev_p, cnt, terminal, pix, idx,
          hit, t_hit, prim, b1, b2,
          tri_p, tri_n, tri_ng, tri_mat, tri_obj, emissive, emission, mt, lt, sh,
          Ek, Wk, objk, want, ex_n, ex_wi, ex_lwi, ex_kind,
          depth, stride, remap_on,
          sh_on, sh_o, sh_d, sh_t, sh_c,
          alive, live, nx_o, nx_d, nx_beta, nx_pdf, nx_p, nx_cnt, nx_term):
    """Bounce k of path.trace for A active rays (see the module docstring); a sched.run kernel.

    k: bounce; seed: sampler seed; lim (5,) int64: max_bounces, diffuse, glossy, transmission
    bounce limits, rr_depth. Ray state (A rows): o, d (A, 3) float64; act (A,) record rows;
    beta (A, 3) throughput; prev_pdf (A,) BSDF pdf of the ray (0: camera / delta); prev_p (A, 3)
    its origin; cnt (A, 3) int32 diffuse/glossy/transmission bounce counters; terminal (A,) bool;
    pix, idx (A,) int64 sampler pixel and index. Hits (A): hit bool, t_hit float32, prim int64,
    b1, b2 float32. Scene: triangle arrays (T, ...), emissive (M,) bool, emission (M, 3),
    mt = MaterialTable.packed(), lt = LightSet.packed() (one flat array each), sh the shader
    programs (shading.hit.pack: a tuple of arrays).
    Record rows (N): Ek, Wk (N, 3) (zeros on entry), objk (N,) (−1 on entry); want (6,) bool: the
    extras n, wi, light_wi, kind (arrays (N, ...) when wanted, else empty), `accumulate`: then
    Ek is the radiance L (N, 3) += β ⊙ (E_k + D_k) and Wk, objk are not written (path.radiance),
    and `stack` (ACP fused, path.radiance_acp): per path R a stack of open levels, level 0 the eye
    and one more per remapping vertex reached (remap_on (O,) bool per object), rows level·stride + R
    (stride = N: level-major) of Ek = P (L·N, 3) the level's partial sum, Wk = T (L·N, 3) its
    throughput from its vertex, objk (L·N,) its object; depth (N,) int64 the innermost level. A vertex on a
    remapping object opens a level; E_k, D_k go to the innermost level times its T, and W_k
    multiplies that T; `unwind` then sums and converts the levels (Eq. 5 at each).
    Outputs per ray (A): shadow ray sh_on, sh_o / sh_d (A, 3) float32, sh_t (A,) float32 and the
    unoccluded NEE contribution sh_c (A, 3); alive (A,) and the continuation nx_* (A, ...);
    live (A,) bool: the ray reached a surface and may scatter."""
    camera = k == 0
    stack = want[5]
    write_rec = not want[4] and not stack          # E_k, W_k, obj_k rows of a PathRecord
    n_obj = len(remap_on)
    has_lights = LK._g(lt, LK.SCALARS, 3) != 0.0
    dim = 2 + DIMS_PER_BOUNCE * k
    # Sampler keys of this bounce's dimensions (constant over the wavefront).
    key_sel = S.dim_key(seed, dim + D_LIGHT_SEL)
    key_pos = S.dim_key(seed, dim + D_LIGHT_POS)
    key_lobe = S.dim_key(seed, dim + D_LOBE)
    key_bsdf = S.dim_key(seed, dim + D_BSDF)
    key_rr = S.dim_key(seed, dim + D_RR)
    key_hit = S.dim_key(seed, dim + D_HIT)
    per_hit = sh[5]
    em_var = sh[15]
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            sh_on[i] = False
            alive[i] = False
            live[i] = False
            R = act[i]
            if stack and camera:
                # Level 0 of the stack: the eye, throughput 1.
                depth[R] = 0
                _open_level(Ek, Wk, objk, R, -1)
            oi = _r3(o, i)
            di = _r3(d, i)
            t_surf = np.float64(t_hit[i]) if hit[i] else INF
            t_l, Le_l, pdf_l = LK.intersect(lt, oi, di, t_surf, camera)
            light_first = math.isfinite(t_l)
            bsdf_ray = prev_pdf[i] > 0
            e0 = 0.0
            e1 = 0.0
            e2 = 0.0
            if light_first:
                # An analytic emitter in front of the surface (Eq. 4: E_k, MIS against NEE).
                w = mis_power(prev_pdf[i], pdf_l) if bsdf_ray else 1.0
                e0 += Le_l[0] * w
                e1 += Le_l[1] * w
                e2 += Le_l[2] * w
            elif not hit[i]:
                # Escaped: the world and suns with an angle.
                for j in range(LK._n(lt, LK.ESC)):
                    Le, pe = LK.escape_term(lt, j, di, camera)
                    w = mis_power(prev_pdf[i], pe) if bsdf_ray else 1.0
                    e0 += Le[0] * w
                    e1 += Le[1] * w
                    e2 += Le[2] * w
            if light_first or not hit[i]:
                if stack:
                    _stack_add(Ek, Wk, depth, stride, R, e0, e1, e2)
                else:
                    _add_E(Ek, R, beta, i, want[4], e0, e1, e2)
                continue
            # A surface: hit attributes, mesh emission with MIS.
            pr = prim[i]
            p, n, ng = hit_attributes(tri_p, tri_n, tri_ng, pr, b1[i], b2[i])
            m = tri_mat[pr]
            row = m
            if per_hit[m]:
                # The material's program at this hit (native/shading/hit.py).
                u_h = np.float64(S.get1k(key_hit, pix[i], idx[i]))
                through, row, n, tint_d, tint_s, f0, em = SH.closure_inputs(
                    sh, m, pr, b1[i], b2[i], p, n, ng, (-di[0], -di[1], -di[2]), camera, u_h)
                if through:
                    # Transparent here: the ray goes on unchanged (its MIS state too).
                    live[i] = True
                    alive[i] = k + 1 <= lim[0]
                    _put3(nx_beta, i, _r3(beta, i))
                    _put3(nx_o, i, offset_origin(p, ng, di))
                    _put3(nx_d, i, di)
                    nx_pdf[i] = prev_pdf[i]
                    _put3(nx_p, i, _r3(prev_p, i))
                    nx_cnt[i, 0] = cnt[i, 0]
                    nx_cnt[i, 1] = cnt[i, 1]
                    nx_cnt[i, 2] = cnt[i, 2]
                    nx_term[i] = terminal[i]
                    continue
                if em_var[m]:
                    e0 += em[0]
                    e1 += em[1]
                    e2 += em[2]
            if emissive[m]:
                pe = LK.pdf_mesh(lt, pr, _r3(prev_p, i), p, ng)
                w = mis_power(prev_pdf[i], pe) if bsdf_ray else 1.0
                e0 += emission[m, 0] * w
                e1 += emission[m, 1] * w
                e2 += emission[m, 2] * w
            if stack:
                ob = tri_obj[pr]
                if ob >= 0 and ob < n_obj and remap_on[ob]:
                    # A remapping vertex (§4): a new level; everything after it is converted with it.
                    depth[R] += 1
                    _open_level(Ek, Wk, objk, depth[R] * stride + R, ob)
                _stack_add(Ek, Wk, depth, stride, R, e0, e1, e2)
            else:
                _add_E(Ek, R, beta, i, want[4], e0, e1, e2)
            if write_rec:
                objk[R] = tri_obj[pr]
            # A ray past a bounce limit only collects emission: the path ends here.
            if terminal[i]:
                continue
            live[i] = True
            wo = (-di[0], -di[1], -di[2])
            lb, cn, cng, ct, cb, wo_l, _ent, _FL = B.setup(row, n, ng, wo, mt)
            if per_hit[m]:
                lb = shaded.tint_lobes(lb, tint_d, tint_s, f0, sh[16][row])
            if want[0]:
                _put3(ex_n, R, cn)
            P = pix[i]
            I = idx[i]
            # Next-event estimation: one light sample, one shadow ray, MIS against the BSDF.
            if has_lights:
                u_sel = np.float64(S.get1k(key_sel, P, I))
                ua, ub = S.get2k(key_pos, P, I)
                lwi, ldist, Li, lpdf, ldelta = LK.sample(lt, p, u_sel, np.float64(ua), np.float64(ub))
                f, pdf_b = B.eval_world(lb, cn, ct, cb, cng, wo_l, lwi)
                if want[2]:
                    _put3(ex_lwi, R, lwi)
                if lpdf > 0 and luminance(f) > 0:
                    cos = abs(dot(lwi, cn))
                    w = 1.0 if ldelta else mis_power(lpdf, pdf_b)
                    s = cos * w / lpdf
                    if stack:
                        # D_k enters the innermost level times its throughput (apply_visibility_stack).
                        top = depth[R] * stride + R
                        sh_c[i, 0] = f[0] * Li[0] * s * Wk[top, 0]
                        sh_c[i, 1] = f[1] * Li[1] * s * Wk[top, 1]
                        sh_c[i, 2] = f[2] * Li[2] * s * Wk[top, 2]
                    else:
                        sh_c[i, 0] = f[0] * Li[0] * s
                        sh_c[i, 1] = f[1] * Li[1] * s
                        sh_c[i, 2] = f[2] * Li[2] * s
                    org = offset_origin(p, cng, lwi)
                    tmax = ldist * (1 - 1e-4) - 1e-4 if math.isfinite(ldist) else 1e30
                    for c in range(3):
                        sh_o[i, c] = org[c]
                        sh_d[i, c] = lwi[c]
                    sh_t[i] = tmax
                    sh_on[i] = True
            # Sample the BSDF for the continuation.
            u_lobe = np.float64(S.get1k(key_lobe, P, I))
            ua, ub = S.get2k(key_bsdf, P, I)
            wi, weight, bpdf, kind, delta = B.sample(lb, cn, ct, cb, cng, wo_l, u_lobe, np.float64(ua), np.float64(ub))
            if want[1]:
                _put3(ex_wi, R, wi)
            if want[3]:
                ex_kind[R] = kind
            # Bounce limits (Cycles): past a limit the next ray only collects emission.
            nd = cnt[i, 0] + (1 if kind == B.KIND_DIFFUSE else 0)
            ngl = cnt[i, 1] + (1 if kind == B.KIND_GLOSSY else 0)
            ntr = cnt[i, 2] + (1 if kind == B.KIND_TRANSMISSION else 0)
            term = (k + 1 > lim[0]) or (nd > lim[1]) or (ngl > lim[2]) or (ntr > lim[3])
            # Russian roulette after rr_depth bounces, on the throughput.
            bt = _r3(beta, i)
            if k >= lim[4]:
                q = min(max(bt[0] * weight[0], max(bt[1] * weight[1], bt[2] * weight[2])), 1.0)
                u_rr = np.float64(S.get1k(key_rr, P, I))
                if u_rr < q:
                    qq = max(q, 1e-30)
                    weight = (weight[0] / qq, weight[1] / qq, weight[2] / qq)
                else:
                    weight = (0.0, 0.0, 0.0)
            ok = kind != B.KIND_NONE and max(weight[0], max(weight[1], weight[2])) > 0 and finite3(weight)
            if not ok:
                continue
            if write_rec:
                _put3(Wk, R, weight)
            elif stack:
                top = depth[R] * stride + R
                Wk[top, 0] *= weight[0]
                Wk[top, 1] *= weight[1]
                Wk[top, 2] *= weight[2]
            alive[i] = True
            _put3(nx_beta, i, (bt[0] * weight[0], bt[1] * weight[1], bt[2] * weight[2]))
            _put3(nx_o, i, offset_origin(p, cng, wi))
            _put3(nx_d, i, wi)
            nx_pdf[i] = 0.0 if delta else bpdf
            _put3(nx_p, i, p)
            nx_cnt[i, 0] = nd
            nx_cnt[i, 1] = ngl
            nx_cnt[i, 2] = ntr
            nx_term[i] = term
        done(ctr, b_ - a_)


@njit(**_S)
def apply_visibility(rows, occluded, act, sh_c, Dk, want_vis, ex_vis, want_direct, ex_direct, acc, beta):
    """D_k = unoccluded contribution × visibility for the shadow rays of rays `rows`; acc: Dk is
    the radiance accumulator, which gets β ⊙ D_k."""
    for j in range(len(rows)):
        i = rows[j]
        R = act[i]
        if not occluded[j]:
            if acc:
                Dk[R, 0] += beta[i, 0] * sh_c[i, 0]
                Dk[R, 1] += beta[i, 1] * sh_c[i, 1]
                Dk[R, 2] += beta[i, 2] * sh_c[i, 2]
            else:
                Dk[R, 0] = sh_c[i, 0]
                Dk[R, 1] = sh_c[i, 1]
                Dk[R, 2] = sh_c[i, 2]
            if want_vis:
                ex_vis[R] = True
        if want_direct:
            ex_direct[R, 0] = Dk[R, 0]
            ex_direct[R, 1] = Dk[R, 1]
            ex_direct[R, 2] = Dk[R, 2]


@njit(**_S)
def apply_visibility_stack(rows, occluded, act, sh_c, P, depth, stride):
    """The stack form of apply_visibility: the visible NEE contributions of rays `rows` (already
    times the innermost level's throughput, in shade) into that level's partial sum."""
    for j in range(len(rows)):
        if not occluded[j]:
            i = rows[j]
            R = act[i]
            top = depth[R] * stride + R
            P[top, 0] += sh_c[i, 0]
            P[top, 1] += sh_c[i, 1]
            P[top, 2] += sh_c[i, 2]


@njit(**_S)
def unwind(ctr, chunk, nrows, P, T, objs, depth, stride, y_min, y_max, w_min, ramps, ramp_off, ramp_len, constant,
           out):
    """ACP's estimate L_0 (N, 3) from the stacks of shade's `stack` mode, innermost level first:
    L = P_l + T_l ⊙ L, converted (Eq. 1, 2, 5) at every level but the eye's (the one-sample
    estimate at level l's remapping vertex is everything after it: PathRecord.sweep's L_k)."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for R in range(a_, b_):
            r = g = b = 0.0
            for lv in range(depth[R], -1, -1):
                q = lv * stride + R
                r = P[q, 0] + T[q, 0] * r
                g = P[q, 1] + T[q, 1] * g
                b = P[q, 2] + T[q, 2] * b
                if lv > 0:
                    r, g, b = convert(r, g, b, objs[q], y_min, y_max, w_min, ramps, ramp_off, ramp_len, constant)
            out[R, 0] = r
            out[R, 1] = g
            out[R, 2] = b
        done(ctr, b_ - a_)


@njit(**_S)
def gather(keep, act, pix, idx, nx_o, nx_d, nx_beta, nx_pdf, nx_p, nx_cnt, nx_term,
           act2, pix2, idx2, o2, d2, o32, d32, beta2, pdf2, p2, cnt2, term2):
    """Compact the continuation state to the surviving rays keep (K,)."""
    for j in range(len(keep)):
        i = keep[j]
        act2[j] = act[i]
        pix2[j] = pix[i]
        idx2[j] = idx[i]
        for c in range(3):
            o2[j, c] = nx_o[i, c]
            d2[j, c] = nx_d[i, c]
            o32[j, c] = nx_o[i, c]
            d32[j, c] = nx_d[i, c]
            beta2[j, c] = nx_beta[i, c]
            p2[j, c] = nx_p[i, c]
            cnt2[j, c] = nx_cnt[i, c]
        pdf2[j] = nx_pdf[i]
        term2[j] = nx_term[i]


@njit(**_S)
def sweep(ctr, chunk, nrows, buf, K, do_convert, objs, enabled, y_min, y_max, w_min, ramps, ramp_off, ramp_len,
          constant, out):
    """PathRecord.sweep: L_k = E_k + D_k + W_k L_{k+1} for vertices k < K of buf (K', 3, N, 3) =
    (E, D, W) per vertex, the same operation order as the numpy form; L_0 into out (N, 3). A
    sched.run kernel over rows (vertex-major inside each chunk).
    do_convert: ACP's conversion (§4, the function `convert`) after each sum at a vertex on a
    remapping object, L_k -> w · t(u). Then objs (K', N) int64 is the object of vertex k (-1: none)
    and per object o: enabled (O,), y_min, y_max, w_min (O,), its table
    ramps[ramp_off[o]:+ramp_len[o]] (sum K_o, 3), constant (O,) bool; unread without do_convert."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            for c in range(3):
                out[i, c] = 0.0
        for k in range(K - 1, -1, -1):
            for i in range(a_, b_):
                for c in range(3):
                    out[i, c] = buf[k, 0, i, c] + buf[k, 1, i, c] + buf[k, 2, i, c] * out[i, c]
                if not do_convert:
                    continue
                o = objs[k, i]
                if o < 0 or not enabled[o]:
                    continue
                # Eq. 1, 2, 5 on this vertex's one-sample estimate.
                r, g, b = convert(out[i, 0], out[i, 1], out[i, 2], o, y_min, y_max, w_min, ramps, ramp_off,
                                  ramp_len, constant)
                out[i, 0] = r
                out[i, 1] = g
                out[i, 2] = b
        done(ctr, b_ - a_)


