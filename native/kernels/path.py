"""The fused per-bounce kernel of native/integrators/path.py (and camera rays).

One `shade` call does, for every ray of bounce k, everything between two embree queries (paper
Eq. 4 terms, as integrators/path.py's docstring defines them):

  1. the analytic emitters before the surface (lights.emission_along; camera rays skip lights
     hidden from the camera; the ray goes on through them, as in Cycles), emission found by the
     ray with its MIS weight against NEE from the previous vertex (E_k), and the world and
     angular suns for rays that escape (with Terms.T, a camera path's Holdout weight and, under
     Film > Transparent, the world it sees go to its transparency instead: kernels/holdout.py);
  2. at surface hits: position, shading normal (barycentric interpolation), geometric normal,
     the material (`surface_emission`, `surface_closure`; a material with a varying shader
     program gets its closure inputs from shading.hit.closure_inputs, and with probability
     1 − Alpha the ray passes through unchanged: a transparent vertex, not a bounce; past
     Cycles' Transparent limit (more than limits[5] + 1 passed) a surface adds its emission only) and
     object; mesh emission with MIS;
  3. for rays that may scatter: one light sample (lights.sample) and its unoccluded MIS-weighted
     contribution with a shadow ray (`light_sample`: D_k before visibility; at a surface of Alpha
     α < 1, as Cycles lights a hit before it picks the transparent closure or another: α × D_k
     of the opaque closure on every sample, drawn anew where the ray passes), one BSDF sample,
     Russian roulette, Cycles' bounce limits (`bounce_limits`), W_k, and the continuation ray.

A ray's flags (state.STOP_AT_REMAP, ONLY_REMAP) end it at remapping surfaces, or anywhere else,
before step 1 adds anything: the caller then sees the event (FTV's classification, CEL, the
sub-paths that stop at their first remapping hit). The records are kernels/state.py's.

The kernels are serial loops over chunks of rays claimed from an atomic counter (kernels/sched.py
runs them on the calling thread and the pool threads). Each ray writes only its own output slot
and its own path's rows, so the result does not depend on the number of threads.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import acp_stack as AS
from . import bsdf as B
from . import holdout as HK
from . import lights as LK
from . import sampler as S
from . import shaded
from ..shading import hit as SH
from .geom import dot, finite3, luminance, mis_power, offset_origin
from .sched import claim, done
from .surface_hit import _put3, hit_attributes, surface_hits  # noqa: F401 (kernels/ftv, photons, shadow import them here)
from .state import (DIRECTION, LEFT, LIGHT_POSITION, LIGHT_SELECT, LOBE, ONLY_REMAP, REMAPPING, ROULETTE, SHADER,
                    STOP_AT_REMAP, TRACED, bounce_dim)

INF = math.inf

_J = dict(cache=True, nogil=True, error_model="numpy")
# Helpers that read several arrays: inlined at numba-IR level (a call LLVM does not inline copies them).
_I = dict(cache=True, nogil=True, error_model="numpy", inline="always")


@njit(**_J)
def _r3(a, i):
    return (a[i, 0], a[i, 1], a[i, 2])


@njit(**_J)
def _add_E(E, R, beta, i, acc, e, S, lv):
    """E_k into row R; acc: E is the radiance accumulator, which gets β ⊙ E_k (β = the throughput
    Π W_j up to this vertex, so Σ_k β_k (E_k + D_k) = the backward sweep's L_0); lv ≥ 0: into ACP's
    innermost remapping level instead, row lv of S (kernels/acp_stack.py), times its own T."""
    if lv >= 0:
        S[lv, 0] += S[lv, AS.T0] * e[0]
        S[lv, 1] += S[lv, AS.T0 + 1] * e[1]
        S[lv, 2] += S[lv, AS.T0 + 2] * e[2]
    elif acc:
        E[R, 0] += beta[i, 0] * e[0]
        E[R, 1] += beta[i, 1] * e[1]
        E[R, 2] += beta[i, 2] * e[2]
    else:
        E[R, 0] += e[0]
        E[R, 1] += e[1]
        E[R, 2] += e[2]


# -- the material at a hit: the two places that read material parameters ------------------------

@njit(**_I)
def surface_emission(tri_mat, emissive, emission, prim):
    """(emits, Le) of the material on triangle prim."""
    m = tri_mat[prim]
    return emissive[m], (emission[m, 0], emission[m, 1], emission[m, 2])


@njit(**_I)
def surface_closure(tri_mat, materials, prim, n, ng, wo):
    """The closure of the material on triangle prim at a hit with normals n, ng seen from wo
    (bsdf.setup: lobes, flipped normals n', ng', frame t, b, wo in it, entering, layer Fresnel)."""
    return B.setup(tri_mat[prim], n, ng, wo, materials)


@njit(**_J)
def specular_part(lb):
    """The closure with its diffuse lobe removed and the other lobes' probabilities renormalised
    (FTV's case 3, §5.3)."""
    tot = lb.p_g + lb.p_s + lb.p_c + lb.p_sh
    inv = 1.0 / tot if tot > 0 else 0.0
    return B.Lobes(lb.diffuse, lb.glossy, lb.g_a2, lb.g_fres, lb.glass, lb.s_a2, lb.ior, lb.eta, lb.g_mirror,
                   lb.s_smooth, 0.0, lb.p_g * inv, lb.p_s * inv, lb.g_b, lb.g_ms, lb.s_ms, lb.d_a, lb.d_b, lb.d_ms,
                   lb.c_w, lb.c_a2, lb.c_ior, lb.c_mirror, lb.p_c * inv, lb.base_w, lb.sh_w, lb.sh_a, lb.sh_b,
                   lb.sh_cx, lb.sh_cy, lb.p_sh * inv, lb.g_ax, lb.g_ay, lb.g_tc, lb.g_ts, lb.c_n, lb.d_ba2, lb.d_ns,
                   lb.d_n, lb.sh_v, lb.s_r)


# -- scattering at a surface point --------------------------------------------------------------

@njit(**_I)
def light_sample(lights, tri_obj, remap, skip_remap, keys, P, I, p, lb, fr):
    """Next-event estimation at p: one light sample (sampler keys = light selection, light
    position; path pixel P, index I), MIS against the BSDF lb in frame fr = (n, t, b, ng, wo
    local) (Eq. 4's D_k before visibility). skip_remap: emissive triangles of remapping objects
    give nothing. Returns (on, contribution (3), shadow origin, tmax, direction wi)."""
    cn, ct, cb, cng, wo_l = fr
    u_sel = np.float64(S.get1k(keys[0], P, I))
    ua, ub = S.get2k(keys[1], P, I)
    lwi, ldist, Li, lpdf, ldelta = LK.sample(lights, p, u_sel, np.float64(ua), np.float64(ub))
    f, pdf_b = B.eval_world(lb, cn, ct, cb, cng, wo_l, lwi)
    zero = (0.0, 0.0, 0.0)
    if not (lpdf > 0 and luminance(f) > 0):
        return False, zero, zero, 0.0, lwi
    if skip_remap:
        tri = LK.sampled_triangle(lights, p, u_sel)
        if tri >= 0 and tri_obj[tri] >= 0 and tri_obj[tri] < len(remap) and remap[tri_obj[tri]]:
            return False, zero, zero, 0.0, lwi
    cos = abs(dot(lwi, cn))
    w = 1.0 if ldelta else mis_power(lpdf, pdf_b)
    s = cos * w / lpdf
    org = offset_origin(p, cng, lwi)
    tmax = ldist * (1 - 1e-4) - 1e-4 if math.isfinite(ldist) else 1e30
    return True, (f[0] * Li[0] * s, f[1] * Li[1] * s, f[2] * Li[2] * s), org, tmax, lwi


@njit(**_J)
def bounce_limits(limits, k, kind, cnt, i):
    """Cycles' bounce limits after sampling `kind` at vertex k from counters cnt[i]: the new
    diffuse, glossy, transmission counters and whether the next ray only collects emission."""
    nd = cnt[i, 0] + (1 if kind == B.KIND_DIFFUSE else 0)
    ngl = cnt[i, 1] + (1 if kind == B.KIND_GLOSSY else 0)
    ntr = cnt[i, 2] + (1 if kind == B.KIND_TRANSMISSION else 0)
    term = (k + 1 > limits[0]) or (nd > limits[1]) or (ngl > limits[2]) or (ntr > limits[3])
    return nd, ngl, ntr, term


@njit(**_J)
def valid_weight(kind, weight):
    return kind != B.KIND_NONE and max(weight[0], max(weight[1], weight[2])) > 0 and finite3(weight)


@njit(**_J)
def put_shadow(out_on, out_o, out_d, out_t, out_c, i, on, c, org, lwi, tmax):
    out_on[i] = on
    if on:
        _put3(out_c, i, c)
        for j in range(3):
            out_o[i, j] = org[j]
            out_d[i, j] = lwi[j]
        out_t[i] = tmax


@njit(**_I)
def per_hit_lobes(shaders, mt, ci, ng, wo, n_s):
    """The closure of a hit's shading.hit.closure_inputs ci (an opaque one), as kernels/shaded.py
    sets it up: both sides of a Mix Shader (mix_lobes_at) or one row (lobes_at)."""
    row, n, tint_d, tint_s, f0, tangent, coat_n, aniso, row2, w2 = ci[1], ci[2], ci[3], ci[4], ci[5], ci[7], \
        ci[8], ci[9], ci[10], ci[11]
    tint = shaded.tint_of(tint_d, tint_s, f0, tangent, coat_n, aniso)
    if row2 >= 0:
        return shaded.mix_lobes_at(shaders, mt, row, tint, row2, shaded.tint_of(ci[12], ci[13], ci[14], tangent,
                                                                                 coat_n, ci[15]), w2, n, ng, wo, n_s)
    return shaded.lobes_at(shaders, mt, row, n, ng, wo, tint, n_s)


@njit(**_J)
def opaque_closure(shaders, mt, m, pr, bary, p, n_s, ng, wo, cam, u):
    """At a hit of material m that let the ray through (Alpha α = shading.hit.closure_inputs' a1
    > 0): the opaque closure a hit there sets up, drawn anew with u = α × a uniform (u < α picks
    the opaque side, u / α the Mix sides), as Cycles lights a hit before it picks the transparent
    closure or another. Returns (ok: False where the draw passes again, lobes, frame (n, t, b,
    ng, wo local) for light_sample); bary: the hit's barycentrics, n_s its smooth normal."""
    ci = SH.closure_inputs(shaders, m, pr, bary[0], bary[1], p, n_s, ng, wo, cam, u, True)
    lb, cn, cng, ct, cb, wo_l, _ent, _fl = per_hit_lobes(shaders, mt, ci, ng, wo, n_s)
    return not ci[0], lb, (cn, ct, cb, cng, wo_l)


@njit(**_I)
def next_event(nee, keys, P, I, p, lb, fr, a, R, W, top, stack):
    """`light_sample` at a hit of path R with the closure lb in frame fr: (on, contribution × a,
    shadow origin, tmax, wi) for ray i's shadow slot (put_shadow), × the innermost level's
    throughput in ACP's level pool (stack: terms.want[5]; W, top: the Terms'). nee = (lights,
    tri_obj, remap, skip_remap_emitters) of the Scene. It takes the arrays it reads, not the
    records: an IR-inlined helper's record argument costs two atomic reference-count updates per
    array of it per call (~60 per ray for Scene, Terms and Bounce)."""
    lights, tri_obj, remap, skip_remap = nee
    on, c, org, tmax, lwi = light_sample(lights, tri_obj, remap, skip_remap, keys, P, I, p, lb, fr)
    c = (c[0] * a, c[1] * a, c[2] * a)
    if on and stack and top[R] > 0:
        # D_k enters the innermost remapping level times its throughput (acp_stack.apply_visibility;
        # at the eye's level, times β there, as PT's).
        Tl = AS.throughput(W, top[R] - 1)
        c = (c[0] * Tl[0], c[1] * Tl[1], c[2] * Tl[2])
    return on, c, org, tmax, lwi


@njit(**_J)
def put_ray(o, d, pdf, pp, i, p, cng, wi, bpdf, delta):
    """Continuation ray i: from p (offset off the surface along cng) toward wi, its BSDF pdf
    (0 for delta) and origin."""
    _put3(o, i, offset_origin(p, cng, wi))
    _put3(d, i, wi)
    pdf[i] = 0.0 if delta else bpdf
    _put3(pp, i, p)


@njit(**_J)
def put_counts(cnt, term, i, nd, ngl, ntr, terminal):
    """Counters of continuation i (the transparent count, column 3, and the transparent-glass
    count, column 4, set to 0: the callers that keep them set them)."""
    cnt[i, 0] = nd
    cnt[i, 1] = ngl
    cnt[i, 2] = ntr
    for c in range(3, cnt.shape[1]):
        cnt[i, c] = 0
    term[i] = terminal


@njit(cache=True, nogil=True, error_model="numpy")
def shade(ctr, chunk, nrows, k, seed, scene, ray, hits, terms, out):
    """Bounce k for the rays `ray` (state.Rays) with their hits; a sched.run kernel.

    terms (state.Terms): want = n, wi, light_wi, kind extras wanted; accumulate: E is the
    radiance L (N, 3) += β ⊙ (E_k + D_k) and W is not written, obj_k only if given (path.radiance,
    the comparison methods' sinks in integrators/driver.py); stack (ACP fused, path.radiance_acp):
    E (N, 3) is the eye's level's partial sum (PT's L, times β) and W (rows, 8), top, free the
    per-path stacks of kernels/acp_stack.py above it (a level's P, T, object and link in one row
    of a pool), whose innermost remapping level is row top[R] − 1 of W: E_k, D_k go to it times its
    T, W_k multiplies that T, and a remapping vertex pushes a new one (acp_stack.push). Otherwise E, W, obj are the rows
    of a PathRecord vertex (zeros / −1 on entry). Writes out (state.Bounce) per ray."""
    camera = k == 0
    o, d, beta, prev_pdf, prev_p = ray.o, ray.d, ray.beta, ray.prev_pdf, ray.prev_p
    cnt, terminal, pix, idx, act, flags = ray.cnt, ray.terminal, ray.pix, ray.idx, ray.row, ray.flags
    hit, t_hit, prim, b1, b2 = hits.hit, hits.t, hits.prim, hits.b1, hits.b2
    tri_p, tri_n, tri_ng, tri_mat, tri_obj = scene.tri_p, scene.tri_n, scene.tri_ng, scene.tri_mat, scene.tri_obj
    emissive, emission, mt, lt, remap = scene.emissive, scene.emission, scene.materials, scene.lights, scene.remap
    lim, shaders, hold_obj = scene.limits, scene.shaders, scene.holdout
    per_hit, em_var = shaders[5], shaders[15]
    nee = (lt, tri_obj, remap, scene.skip_remap_emitters)
    Ek, Wk, objk, top, free = terms.E, terms.W, terms.obj, terms.top, terms.free
    ex_n, ex_wi, ex_lwi, ex_kind, want = terms.n, terms.wi, terms.light_wi, terms.kind, terms.want
    sh_on, sh_o, sh_d, sh_t, sh_c = out.sh_on, out.sh_o, out.sh_d, out.sh_t, out.sh_c
    alive, nx_o, nx_d, nx_beta, nx_pdf, nx_p = out.alive, out.o, out.d, out.beta, out.pdf, out.p
    nx_cnt, nx_term, live, event = out.cnt, out.terminal, out.live, out.event
    stack = want[5]
    T_cam = terms.T                            # camera paths' transparency (kernels/holdout.py; empty: none)
    cut_world = len(T_cam) > 0 and lim[6] != 0  # Film > Transparent
    acc = want[4] or stack                     # E gets T ⊙ e: β's (PT's sum) or the innermost level's
    write_rec = not acc                        # E_k, W_k, obj_k rows of a PathRecord
    write_obj = not stack and len(objk) > 0    # obj_k: a PathRecord's, or a per-path sink's (accumulate)
    n_obj = len(remap)
    has_lights = LK._g(lt, LK.SCALARS, 3) != 0.0
    hittable = LK.any_hittable(lt)
    dim = bounce_dim(k)
    # Sampler keys of this bounce's dimensions (constant over the wavefront).
    key_sel = S.dim_key(seed, dim + LIGHT_SELECT)
    key_pos = S.dim_key(seed, dim + LIGHT_POSITION)
    key_lobe = S.dim_key(seed, dim + LOBE)
    key_bsdf = S.dim_key(seed, dim + DIRECTION)
    key_rr = S.dim_key(seed, dim + ROULETTE)
    key_shader = S.dim_key(seed, dim + SHADER)
    cur = end = 0                              # this thread's block of ACP's level pool (acp_stack)
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            sh_on[i] = False
            alive[i] = False
            live[i] = False
            event[i] = TRACED
            R = act[i]
            if stack and camera:
                top[R] = 0
            lv = top[R] - 1 if stack else -1       # ACP: the row of a remapping level (< 0: E, PT's sum)
            oi = _r3(o, i)
            di = _r3(d, i)
            # The path's bounce: vertices passed through (transparent) do not count (Cycles).
            n_tr = cnt[i, 3]
            kb = k - n_tr
            cam = kb == 0
            tbg = HK.background_kept(cnt, i, kb)      # the film's transparent background (kernels/holdout.py)
            t_surf = np.float64(t_hit[i]) if hit[i] else INF
            bsdf_ray = prev_pdf[i] > 0
            t_l, Le_l = INF, (0.0, 0.0, 0.0)
            if hittable:
                t_l, Le_l = LK.emission_along(lt, oi, di, t_surf, cam, prev_pdf[i] if bsdf_ray else 0.0)
            light_first = math.isfinite(t_l)
            if flags[i] != 0:
                ob = tri_obj[prim[i]] if hit[i] else -1
                on_remap = (not light_first) and ob >= 0 and ob < n_obj and remap[ob]
                if on_remap and (flags[i] & STOP_AT_REMAP) != 0:
                    event[i] = REMAPPING
                    continue
                if not on_remap and (flags[i] & ONLY_REMAP) != 0:
                    event[i] = LEFT
                    continue
            # The analytic emitters in front of the surface (Eq. 4: E_k, MIS against NEE); the ray
            # goes on through them, as Cycles' (lights are not occluders). Flagged rays (FTV's
            # sub-paths) end at the first one.
            e0 = Le_l[0]
            e1 = Le_l[1]
            e2 = Le_l[2]
            ends = not hit[i] or (light_first and flags[i] != 0)
            if light_first and flags[i] != 0:
                _t, Le1, pdf1 = LK.intersect(lt, oi, di, t_surf, cam)
                w = mis_power(prev_pdf[i], pdf1) if bsdf_ray else 1.0
                e0, e1, e2 = Le1[0] * w, Le1[1] * w, Le1[2] * w
            elif not hit[i]:
                # Escaped: the world and suns with an angle (Film > Transparent: not the world a
                # camera path sees, which is transparent there instead).
                if cut_world and tbg:
                    HK.add(T_cam, R, beta, i, 1.0)
                for j in range(LK._n(lt, LK.ESC)):
                    if cut_world and tbg and LK.value(lt, LK.ESC, j) < 0:
                        continue
                    Le, pe = LK.escape_term(lt, j, di, cam)
                    w = mis_power(prev_pdf[i], pe) if bsdf_ray else 1.0
                    e0 += Le[0] * w
                    e1 += Le[1] * w
                    e2 += Le[2] * w
            if ends:
                _add_E(Ek, R, beta, i, acc, (e0, e1, e2), Wk, lv)
                continue
            # A surface: hit attributes, mesh emission with MIS.
            pr = prim[i]
            p, n, ng = hit_attributes(tri_p, tri_n, tri_ng, pr, b1[i], b2[i])
            n_s = n
            m = tri_mat[pr]
            row = m
            held = tbg and len(T_cam) > 0 and HK.held_out(hold_obj, tri_obj[pr])    # ends there (kernels/holdout)
            if per_hit[m]:
                # The material's program at this hit (native/shading/hit.py).
                u_h = np.float64(S.get1k(key_shader, pix[i], idx[i]))
                ci = SH.closure_inputs(shaders, m, pr, b1[i], b2[i], p, n, ng, (-di[0], -di[1], -di[2]), cam, u_h, True)
                through, row, n, tint_d, em, row2, w2, a_nee = ci[0], ci[1], ci[2], ci[3], ci[6], ci[10], ci[11], ci[16]
                if tbg and len(T_cam) > 0:
                    HK.at_hit(T_cam, R, beta, i, mt, through, row, row2, w2, held)
                if em_var[m] and not held:
                    e0, e1, e2 = e0 + em[0], e1 + em[1], e2 + em[2]
                if through:
                    # What this vertex adds, though the ray goes on: the emitters in front of it
                    # and its emission (closure_inputs: α × the program's on either side).
                    _add_E(Ek, R, beta, i, acc, (e0, e1, e2), Wk, lv)
                    if n_tr > lim[5]:
                        continue                   # past the Transparent limit: the path ends
                    if has_lights and a_nee > 0.0 and not terminal[i] and not held:
                        # α × the light an opaque closure of this hit gets (drawn with the LOBE
                        # dimension, unused here); where the ray passed at a Mix side, a_nee = 0.
                        ok, lb, fr = opaque_closure(shaders, mt, m, pr, (b1[i], b2[i]), p, n_s, ng,
                                                    (-di[0], -di[1], -di[2]), cam,
                                                    a_nee * np.float64(S.get1k(key_lobe, pix[i], idx[i])))
                        if ok:
                            on, c, org, tmax, lwi = next_event(nee, (key_sel, key_pos), pix[i], idx[i], p, lb, fr,
                                                               a_nee, R, Wk, top, stack)
                            if want[2]:
                                _put3(ex_lwi, R, lwi)
                            put_shadow(sh_on, sh_o, sh_d, sh_t, sh_c, i, on, c, org, lwi, tmax)
                    # Transparent here: the ray goes on times the Transparent BSDF's colour (its
                    # MIS state unchanged), one more transparent vertex (the next sampler
                    # dimensions), not one more bounce.
                    live[i] = True
                    alive[i] = True
                    _put3(nx_beta, i, (beta[i, 0] * tint_d[0], beta[i, 1] * tint_d[1], beta[i, 2] * tint_d[2]))
                    if lv >= 0:                    # ACP's level throughput follows β; a record's W_k
                        AS.scale(Wk, lv, tint_d)
                    elif write_rec:
                        _put3(Wk, R, tint_d)
                    _put3(nx_o, i, offset_origin(p, ng, di))
                    _put3(nx_d, i, di)
                    nx_pdf[i] = prev_pdf[i]
                    _put3(nx_p, i, _r3(prev_p, i))
                    put_counts(nx_cnt, nx_term, i, cnt[i, 0], cnt[i, 1], cnt[i, 2], terminal[i])
                    nx_cnt[i, 3] = n_tr + 1
                    HK.carry(nx_cnt, cnt, i, tbg, lim, -1, 0.0)
                    continue
            if tbg and len(T_cam) > 0:
                HK.at_surface(T_cam, R, beta, i, mt, row, per_hit[m], held)
            emits, Le_s = surface_emission(tri_mat, emissive, emission, pr)
            if emits and not held:
                pe = LK.pdf_mesh(lt, pr, _r3(prev_p, i), p, ng)
                w = mis_power(prev_pdf[i], pe) if bsdf_ray else 1.0
                e0 += Le_s[0] * w
                e1 += Le_s[1] * w
                e2 += Le_s[2] * w
            if stack and not held:
                ob = tri_obj[pr]
                if ob >= 0 and ob < n_obj and remap[ob]:
                    # A remapping vertex (§4): a new level; everything after it is converted with it.
                    lv, cur, end = AS.push(Wk, top, free, R, ob, beta, i, cur, end)
            _add_E(Ek, R, beta, i, acc, (e0, e1, e2), Wk, lv)
            if write_obj:
                objk[R] = tri_obj[pr]
            # A ray past a bounce limit only collects emission, and so does one past the Transparent
            # limit: Cycles' kernel limit is L + 1 (scene/integrator.cpp); after that many pass-
            # throughs the next surface ends the path after its emission (path_state_next's
            # PATH_RAY_TERMINATE_ON_NEXT_SURFACE, integrate_surface_terminate before direct light);
            # a held-out surface ends it too.
            if terminal[i] or held or n_tr > lim[5]:
                continue
            live[i] = True
            wo = (-di[0], -di[1], -di[2])
            if per_hit[m]:
                # (A Mix Shader evaluated on both sides, as Cycles: kernels/closure_mix.py.)
                lb, cn, cng, ct, cb, wo_l, _ent, _fl = per_hit_lobes(shaders, mt, ci, ng, wo, n_s)
            else:
                lb, cn, cng, ct, cb, wo_l, _ent, _fl = B.setup(row, n, ng, wo, mt)
                a_nee = 1.0
            if want[0]:
                _put3(ex_n, R, cn)
            P = pix[i]
            I = idx[i]
            # Next-event estimation: one light sample, one shadow ray, MIS against the BSDF.
            if has_lights:
                on, c, org, tmax, lwi = next_event(nee, (key_sel, key_pos), P, I, p, lb, (cn, ct, cb, cng, wo_l),
                                                   a_nee, R, Wk, top, stack)
                if want[2]:
                    _put3(ex_lwi, R, lwi)
                put_shadow(sh_on, sh_o, sh_d, sh_t, sh_c, i, on, c, org, lwi, tmax)
            # Sample the BSDF for the continuation.
            u_lobe = np.float64(S.get1k(key_lobe, P, I))
            ua, ub = S.get2k(key_bsdf, P, I)
            wi, weight, bpdf, kind, delta = B.sample(lb, cn, ct, cb, cng, wo_l, u_lobe, np.float64(ua), np.float64(ub))
            if want[1]:
                _put3(ex_wi, R, wi)
            if want[3]:
                ex_kind[R] = kind
            # Bounce limits (Cycles): past a limit the next ray only collects emission.
            nd, ngl, ntr, term = bounce_limits(lim, kb, kind, cnt, i)
            # Russian roulette after rr_depth bounces, on the throughput.
            bt = _r3(beta, i)
            if kb >= lim[4]:
                q = min(max(bt[0] * weight[0], max(bt[1] * weight[1], bt[2] * weight[2])), 1.0)
                u_rr = np.float64(S.get1k(key_rr, P, I))
                if u_rr < q:
                    qq = max(q, 1e-30)
                    weight = (weight[0] / qq, weight[1] / qq, weight[2] / qq)
                else:
                    weight = (0.0, 0.0, 0.0)
            if not valid_weight(kind, weight):
                continue
            if write_rec:
                _put3(Wk, R, weight)
            elif lv >= 0:
                AS.scale(Wk, lv, weight)
            alive[i] = True
            _put3(nx_beta, i, (bt[0] * weight[0], bt[1] * weight[1], bt[2] * weight[2]))
            put_ray(nx_o, nx_d, nx_pdf, nx_p, i, p, cng, wi, bpdf, delta)
            put_counts(nx_cnt, nx_term, i, nd, ngl, ntr, term)
            nx_cnt[i, 3] = n_tr
            HK.carry(nx_cnt, cnt, i, tbg, lim, kind, lb.s_a2)
        done(ctr, b_ - a_)


@njit(cache=True, nogil=True, error_model="numpy")
def apply_visibility(rows, occluded, ray, sh_c, terms, D, want_vis, ex_vis, want_direct, ex_direct):
    """D_k = unoccluded contribution × visibility for the shadow rays of rays `rows`; with the
    Terms' `accumulate`, D is the radiance accumulator, which gets β ⊙ D_k."""
    act, beta = ray.row, ray.beta
    acc = terms.want[4]
    for j in range(len(rows)):
        i = rows[j]
        R = act[i]
        if not occluded[j]:
            if acc:
                D[R, 0] += beta[i, 0] * sh_c[i, 0]
                D[R, 1] += beta[i, 1] * sh_c[i, 1]
                D[R, 2] += beta[i, 2] * sh_c[i, 2]
            else:
                D[R, 0] = sh_c[i, 0]
                D[R, 1] = sh_c[i, 1]
                D[R, 2] = sh_c[i, 2]
            if want_vis:
                ex_vis[R] = True
        if want_direct:
            ex_direct[R, 0] = D[R, 0]
            ex_direct[R, 1] = D[R, 1]
            ex_direct[R, 2] = D[R, 2]
