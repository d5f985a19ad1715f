"""The reference loops of FTV's eye phase, glossy sub-paths and CEL, in numpy (a test oracle).

The same estimator as native/integrators/ftv (vertices.eye_paths, glossy.subpath_round) and
comparisons_ftv.estimate_cel, written as vectorised numpy loops over bsdfs.Closure and
lights.LightSet, with the same sampler dimensions: tests/test_ftv.py checks that the renderer's
kernels give the same images. NEE skips remapping emitters by tracing past the sampled point (the
kernels test the sampled triangle's object instead).
"""
from __future__ import annotations

import copy

import numpy as np

from native import bsdfs
from native.bsdfs import KIND_DIFFUSE, KIND_GLOSSY, KIND_NONE, KIND_TRANSMISSION
from native.geometry import dot
from native.image_io import luminance
from native.integrators import path
from native.integrators.path import SurfaceHit, mis_power
from native.kernels.shaded import NO_TINT, TINT_N
from native.kernels.state import DIRECTION as _D_BSDF, LIGHT_POSITION as _D_LIGHT_POS, LIGHT_SELECT as _D_LIGHT_SEL
from native.kernels.state import LOBE as _D_LOBE, PER_BOUNCE as DIMS_PER_BOUNCE, ROULETTE as _D_RR
from native.tracer import offset_origin


def _remap_emitters(ctx) -> bool:
    """Does any remapping object carry emissive triangles (NEE must then skip them)?"""
    if not ctx.remap.any or not len(ctx.emissive_mat):
        return False
    em = ctx.emissive_mat[ctx.tri_mat]
    return bool((em & ctx.remap.is_remap(ctx.tri_obj)).any())


def _light_hits(ctx, o, d, t_surf, camera: bool):
    """lights.intersect; camera rays do not see lights hidden from the camera (Blender's
    Visibility > Camera), as in path.trace."""
    return ctx.lights.intersect(o, d, t_surf, camera=camera)


def _escape_terms(ctx, d, camera: bool):
    """lights.escape terms for rays leaving the scene (camera rays: hidden suns give 0)."""
    return ctx.lights.escape(d, camera=camera)


def _shadow_test(ctx, p, ng, ls, m):
    """Shadow rays from points p[m] (offset off their surface along ng[m]) toward the light
    samples ls[m]: (origins (K, 3) float32, visible (K,) bool)."""
    org = offset_origin(p[m], ng[m], ls.wi[m])
    tmax = np.where(np.isfinite(ls.dist[m]), ls.dist[m] * (1 - 1e-4) - 1e-4, 1e30)
    return org, ~ctx.tracer.occluded(org, ls.wi[m].astype(np.float32), tmax.astype(np.float32))


def _nee(ctx, cl, p, P, I, dim, block_remap_emitters=False) -> np.ndarray:
    """Next-event estimate (A, 3) at points p through closure cl: one light sample, one shadow
    ray, MIS against the BSDF. block_remap_emitters: emissive triangles of remapping objects
    count as blocked (their light is part of the object's own radiance)."""
    lights = ctx.lights
    A = len(p)
    D = np.zeros((A, 3))
    if not lights.has_lights or A == 0:
        return D
    u_sel = ctx.sampler.get1(P, I, dim + _D_LIGHT_SEL).astype(np.float64)
    u_pos = ctx.sampler.get2(P, I, dim + _D_LIGHT_POS).astype(np.float64)
    ls = lights.sample(p, u_sel, u_pos)
    f, pdf_b = cl.eval(ls.wi)
    cos = np.abs(dot(ls.wi, cl.n))
    ok = (ls.pdf > 0) & (luminance(f) > 0)
    if not ok.any():
        return D
    m = np.nonzero(ok)[0]
    org, vis = _shadow_test(ctx, p, cl.ng, ls, m)
    if block_remap_emitters:
        # The sampled emissive triangle: does it belong to a remapping object?
        tri = lights.sampled_triangle(p[m], u_sel[m])
        obj = np.where(tri >= 0, ctx.tri_obj[np.maximum(tri, 0)], -1) if len(ctx.tri_obj) else np.full(len(m), -1)
        vis[ctx.remap.is_remap(obj)] = False
    w = np.where(ls.delta[m], 1.0, mis_power(ls.pdf[m], pdf_b[m]))
    D[m] = f[m] * ls.Li[m] * (cos[m] * w * vis / ls.pdf[m])[:, None]
    return D


def _limits(st, k, kind, nd, ngl, ntr):
    """Cycles' bounce limits after sampling `kind` at vertex k: new counters and `terminal`."""
    nd = nd + (kind == KIND_DIFFUSE)
    ngl = ngl + (kind == KIND_GLOSSY)
    ntr = ntr + (kind == KIND_TRANSMISSION)
    term = (k + 1 > st.max_bounces) | (nd > st.diffuse_bounces) | (ngl > st.glossy_bounces) | \
           (ntr > st.transmission_bounces)
    return nd, ngl, ntr, term


def _scatter(ctx, cl, P, I, dim, k, beta):
    """BSDF sample with Russian roulette (as path.trace). Returns bs, weight (A, 3), alive (A,)."""
    st = ctx.settings
    bs = cl.sample(ctx.sampler.get1(P, I, dim + _D_LOBE).astype(np.float64),
                   ctx.sampler.get2(P, I, dim + _D_BSDF).astype(np.float64))
    weight = bs.weight
    if k >= st.rr_depth:
        q = np.minimum(np.max(beta * weight, axis=1), 1.0)
        u_rr = ctx.sampler.get1(P, I, dim + _D_RR).astype(np.float64)
        survive = u_rr < q
        weight = np.where(survive[:, None], weight / np.maximum(q, 1e-30)[:, None], 0.0)
    alive = (bs.kind != KIND_NONE) & (np.max(weight, axis=1) > 0) & np.isfinite(weight).all(axis=1)
    return bs, weight, alive


def _specular_part(cl):
    """The closure with its diffuse lobe removed and the other lobes renormalised (case 3)."""
    s = copy.copy(cl)
    tot = cl.p_g + cl.p_s + cl.p_c + cl.p_sh
    inv = np.divide(1.0, tot, out=np.zeros_like(tot), where=tot > 0)
    s.p_d = np.zeros_like(cl.p_d)
    s.p_g = cl.p_g * inv
    s.p_s = cl.p_s * inv
    s.p_c = cl.p_c * inv
    s.p_sh = cl.p_sh * inv
    return s


def _emission_hits(ctx, sh, prev_pdf, prev_p):
    """Mesh emission (K, 3) found by rays at surface hits sh, MIS-weighted against NEE."""
    K = len(sh.mat)
    out = np.zeros((K, 3))
    if not len(ctx.emissive_mat):
        return out
    e = np.nonzero(ctx.emissive_mat[sh.mat])[0]
    if len(e):
        Le = ctx.materials.emission[sh.mat[e]]
        pdf_e = ctx.lights.pdf_mesh(sh.prim[e], prev_p[e], sh.p[e], sh.ng[e])
        w = np.where(prev_pdf[e] > 0, mis_power(prev_pdf[e], pdf_e), 1.0)
        out[e] = Le * w[:, None]
    return out


def pt_rays(ctx, o, d, prev_pdf, prev_p, pix, idx, k0, nd, ngl, ntr, terminal, dim_base,
            stop_first_remap=False, cel=None):
    """Path-trace N rays (o, d) leaving vertex k0 − 1: radiance (N, 3) they bring back.

    prev_pdf (N,): BSDF pdf of each ray (0: camera or delta); prev_p (N, 3): its origin; pix, idx:
    sampler pixel and index; nd/ngl/ntr (N,) bounce counters and terminal (N,) bool as after the
    sample that made the ray; dim_base: sampler dimension of vertex 0.
    stop_first_remap: a ray whose first hit is a remapping object returns 0; the second return
    value first_nt (N,) tells which rays' first hit was not a remapping object.
    cel(p, n, ng, wo, obj) -> (K, 3): CEL hook (K hits: position, shading and geometric normal
    as stored, direction to the viewer, object); a path still made only of delta bounces (or
    the camera ray) that reaches a remapping object ends there with β · cel(...).
    """
    st = ctx.settings
    tracer, lights, remap = ctx.tracer, ctx.lights, ctx.remap
    N = len(o)
    L = np.zeros((N, 3))
    first_nt = np.ones(N, bool)
    act = np.arange(N)
    beta = np.ones((N, 3))
    chain = np.ones(N, bool)                  # CEL: only delta bounces so far
    for k in range(k0, st.max_bounces + 2):
        if len(act) == 0:
            break
        hits = tracer.intersect(o.astype(np.float32), d.astype(np.float32))
        t_surf = np.where(hits.hit, hits.t.astype(np.float64), np.inf)                 # (N,) float64
        camera = k == 0
        t_light, Le_light, pdf_light = _light_hits(ctx, o, d, t_surf, camera)
        light_first = np.isfinite(t_light)
        surf = hits.hit & ~light_first
        escaped = ~hits.hit & ~light_first
        bsdf_ray = prev_pdf > 0
        if light_first.any():
            w = np.where(bsdf_ray, mis_power(prev_pdf, pdf_light), 1.0)
            m = np.nonzero(light_first)[0]
            L[act[m]] += beta[m] * Le_light[m] * w[m, None]
        if escaped.any():
            rows = np.nonzero(escaped)[0]
            for Le, pdf_e in _escape_terms(ctx, d[rows], camera):
                w = np.where(bsdf_ray[rows], mis_power(prev_pdf[rows], pdf_e), 1.0)
                L[act[rows]] += beta[rows] * Le * w[:, None]
        rows = np.nonzero(surf)[0]
        if len(rows) == 0:
            break
        sh = SurfaceHit(ctx, hits, rows, o[rows], d[rows])
        is_rm = remap.is_remap(sh.obj)
        stop = np.zeros(len(rows), bool)
        if stop_first_remap and k == k0:
            first_nt[act[rows[is_rm]]] = False
            stop |= is_rm
        if cel is not None:
            c = is_rm & chain[rows]
            if c.any():
                ci = np.nonzero(c)[0]
                L[act[rows[ci]]] += beta[rows[ci]] * cel(sh.p[ci], sh.n[ci], sh.ng[ci], -d[rows[ci]], sh.obj[ci])
                stop |= c
        Em = _emission_hits(ctx, sh, prev_pdf[rows], prev_p[rows])
        ok = ~stop
        L[act[rows[ok]]] += beta[rows[ok]] * Em[ok]
        live = ok & ~terminal[rows]
        keep_sh = np.nonzero(live)[0]
        rows = rows[keep_sh]
        if len(rows) == 0:
            break
        p, n, ng, mat = sh.p[keep_sh], sh.n[keep_sh], sh.ng[keep_sh], sh.mat[keep_sh]
        wo = -d[rows]
        cl = bsdfs.Closure(ctx.materials, mat, n, ng, wo)
        P, I = pix[rows], idx[rows]
        dim = dim_base + DIMS_PER_BOUNCE * k
        b = beta[rows]
        L[act[rows]] += b * _nee(ctx, cl, p, P, I, dim)
        bs, weight, alive = _scatter(ctx, cl, P, I, dim, k, b)
        nd2, ngl2, ntr2, term = _limits(st, k, bs.kind, nd[rows], ngl[rows], ntr[rows])
        keep = np.nonzero(alive)[0]
        act = act[rows[keep]]
        beta = b[keep] * weight[keep]
        chain = chain[rows[keep]] & bs.delta[keep]
        wi = bs.wi[keep]
        o = offset_origin(p[keep], cl.ng[keep], wi).astype(np.float64)
        d = wi
        prev_pdf = np.where(bs.delta[keep], 0.0, bs.pdf[keep])
        prev_p = p[keep]
        nd, ngl, ntr, terminal = nd2[keep], ngl2[keep], ntr2[keep], term[keep]
        pix, idx = P[keep], I[keep]
    return L, first_nt



# Chain (case 3) vertex columns: floats and ints, one row per path in a chain.
_CF = {"p": slice(0, 3), "n": slice(3, 6), "ng": slice(6, 9), "wo": slice(9, 12), "atten": slice(12, 15),
       "wi0": slice(15, 18), "w0": slice(18, 21), "Le": slice(21, 24), "pdf0": 24, "delta0": 25,
       "tint": slice(26, 26 + TINT_N)}
_NCF = 26 + TINT_N
_CI = {"mat": 0, "obj": 1, "k": 2, "nd": 3, "ngl": 4, "ntr": 5, "kind0": 6}
_NCI = 7


class _EyeOut:
    """Vertices found by one chunk of eye paths (lists of arrays, appended to _Columns)."""

    def __init__(self):
        self.ppm = []      # tuples (pix, idx, obj, p, ngs, ns, rho / pi, Le, atten)
        self.pt = []       # tuples (pix, idx, cf (K, _NCF), ci (K, _NCI))
        self.emit = []     # tuples (pix, obj, atten, Le)


def _classify(ctx, out, k, sh, wo, beta, P, I, terminal):
    """§5.3 at K hits sh on remapping objects reached with throughput beta (K, 3).

    Returns (rows, cf, ci, bs, weight) of the hits that continue as a specular chain (case 3):
    the chain vertex data and the specular sample taken there.
    """
    st = ctx.settings
    K = len(sh.mat)
    mt = ctx.materials
    Le = mt.emission[sh.mat] if len(mt.emission) else np.zeros((K, 3))
    # Rays past a bounce limit only collect emission (as in PT).
    t = np.nonzero(terminal)[0]
    if len(t):
        e = t[luminance(Le[t]) > 0]
        if len(e):
            out.emit.append((P[e], sh.obj[e], beta[e], Le[e]))
    live = np.nonzero(~terminal)[0]
    empty = (np.zeros(0, np.int64), None, None, None, None)
    if len(live) == 0:
        return empty
    cl = bsdfs.Closure(mt, sh.mat[live], sh.n[live], sh.ng[live], wo[live])
    dim = 2 + DIMS_PER_BOUNCE * k
    Pl, Il = P[live], I[live]
    u_lobe = ctx.sampler.get1(Pl, Il, dim + _D_LOBE).astype(np.float64)
    u_dir = ctx.sampler.get2(Pl, Il, dim + _D_BSDF).astype(np.float64)
    p_d = cl.p_d
    p_sp = cl.p_g + cl.p_s + cl.p_c + cl.p_sh
    case1 = (u_lobe < p_d) | (p_sp <= 0)
    b = beta[live]
    # Case 1: a photon-mapping vertex (or emission-only if it has no diffuse lobe).
    c1 = np.nonzero(case1)[0]
    if len(c1):
        atten = b[c1] / np.where(p_sp[c1] > 0, p_d[c1], 1.0)[:, None]
        rho = cl.diffuse[c1]
        has_d = luminance(rho) > 0
        r = live[c1]
        if has_d.any():
            h = np.nonzero(has_d)[0]
            out.ppm.append((Pl[c1[h]], Il[c1[h]], sh.obj[r[h]], sh.p[r[h]],
                            cl.ng[c1[h]], cl.n[c1[h]], rho[h] / np.pi, Le[r[h]], atten[h]))
        nh = np.nonzero(~has_d & (luminance(Le[r]) > 0))[0]
        if len(nh):
            out.emit.append((Pl[c1[nh]], sh.obj[r[nh]], atten[nh], Le[r[nh]]))
    # Case 3: sample the specular lobes; the path continues as a chain.
    c3 = np.nonzero(~case1)[0]
    if len(c3) == 0:
        return empty
    r = live[c3]
    spec = _specular_part(cl)
    sub = _subset_closure(spec, c3)
    u2 = np.clip((u_lobe[c3] - p_d[c3]) / np.maximum(p_sp[c3], 1e-30), 0.0, 1.0 - 1e-12)
    bs = sub.sample(u2, u_dir[c3])
    atten = b[c3] / p_sp[c3][:, None]
    cf = np.zeros((len(c3), _NCF))
    cf[:, _CF["p"]] = sh.p[r]
    cf[:, _CF["n"]] = sh.n[r]
    cf[:, _CF["ng"]] = sh.ng[r]
    cf[:, _CF["wo"]] = wo[r]
    cf[:, _CF["atten"]] = atten
    cf[:, _CF["wi0"]] = bs.wi
    cf[:, _CF["w0"]] = bs.weight
    cf[:, _CF["Le"]] = np.where((p_d[c3] > 0)[:, None], 0.0, Le[r])       # Le of case 1 if it has one
    cf[:, _CF["pdf0"]] = bs.pdf
    cf[:, _CF["delta0"]] = bs.delta
    cf[:, _CF["tint"]] = NO_TINT                    # the oracle's materials are constant
    ci = np.zeros((len(c3), _NCI), np.int64)
    ci[:, _CI["mat"]] = sh.mat[r]
    ci[:, _CI["obj"]] = sh.obj[r]
    ci[:, _CI["k"]] = k
    ci[:, _CI["kind0"]] = bs.kind
    return r, cf, ci, bs, sub


def _subset_closure(cl, rows):
    """A closure restricted to rows (copies the per-point arrays)."""
    s = copy.copy(cl)
    for name, v in vars(cl).items():
        if isinstance(v, np.ndarray) and v.shape[:1] == (cl.N,):
            setattr(s, name, v[rows])
    s.N = len(rows)
    return s


def trace_eye(ctx, pixel, index, block_emit):
    """Phase 1 for N eye paths (pixel, index (N,)): non-target radiance (N, 3) and the vertices."""
    st = ctx.settings
    tracer, lights, remap = ctx.tracer, ctx.lights, ctx.remap
    N = len(pixel)
    L = np.zeros((N, 3))
    out = _EyeOut()
    o, d = path.camera_rays(ctx, pixel, index)
    act = np.arange(N)
    beta = np.ones((N, 3))
    prev_pdf = np.zeros(N)
    prev_p = o.copy()
    nd = np.zeros(N, np.int64)
    ngl = np.zeros(N, np.int64)
    ntr = np.zeros(N, np.int64)
    terminal = np.zeros(N, bool)
    pix, idx = pixel, index
    chain = np.zeros(N, bool)
    cf = np.zeros((N, _NCF))
    ci = np.zeros((N, _NCI), np.int64)

    def store_pt(rows):
        """3c: the chain's last specular vertex becomes a path-tracing vertex."""
        if len(rows):
            c = ci[rows].copy()
            out.pt.append((pix[rows], idx[rows], cf[rows].copy(), c))

    for k in range(st.max_bounces + 2):
        if len(act) == 0:
            break
        hits = tracer.intersect(o.astype(np.float32), d.astype(np.float32))
        t_surf = np.where(hits.hit, hits.t.astype(np.float64), np.inf)                 # (N,) float64
        t_light, Le_light, pdf_light = _light_hits(ctx, o, d, t_surf, k == 0)
        light_first = np.isfinite(t_light)
        surf = hits.hit & ~light_first
        escaped = ~hits.hit & ~light_first
        bsdf_ray = prev_pdf > 0
        nt = ~chain
        # Non-target paths: emission of lights and the world (MIS as in PT).
        m = np.nonzero(light_first & nt)[0]
        if len(m):
            w = np.where(bsdf_ray[m], mis_power(prev_pdf[m], pdf_light[m]), 1.0)
            L[act[m]] += beta[m] * Le_light[m] * w[:, None]
        m = np.nonzero(escaped & nt)[0]
        if len(m):
            for Le, pdf_e in _escape_terms(ctx, d[m], k == 0):
                w = np.where(bsdf_ray[m], mis_power(prev_pdf[m], pdf_e), 1.0)
                L[act[m]] += beta[m] * Le * w[:, None]
        # Chains that leave toward a light or the world: case 3c.
        store_pt(np.nonzero(chain & ~surf)[0])
        rows = np.nonzero(surf)[0]
        if len(rows) == 0:
            break
        sh = SurfaceHit(ctx, hits, rows, o[rows], d[rows])
        is_rm = remap.is_remap(sh.obj)
        ch = chain[rows]
        # Chains that reach a non-target surface: case 3c.
        store_pt(rows[ch & ~is_rm])
        # A chain past its glossy limit that reaches a remapping object stops there as 3c too.
        over = ch & is_rm & terminal[rows]
        store_pt(rows[over])
        # Remapping hits: classify (cases 1, 3, 3a, 3b).
        g_rm = np.nonzero(is_rm & ~over)[0]
        next_parts = []
        if len(g_rm):
            r = rows[g_rm]
            shr = _subset_hit(sh, g_rm)
            res = _classify(ctx, out, k, shr, -d[r], beta[r], pix[r], idx[r], terminal[r] & ~chain[r])
            r3, cf3, ci3, bs3, _ = res
            if len(r3):
                rr = r[r3]
                # Counters: inherited, plus the specular sample.
                ci3[:, _CI["nd"]] = nd[rr]
                ci3[:, _CI["ngl"]] = ngl[rr]
                ci3[:, _CI["ntr"]] = ntr[rr]
                nd3, ngl3, ntr3, term3 = _limits(st, k, bs3.kind, nd[rr], ngl[rr], ntr[rr])
                alive = (bs3.kind != KIND_NONE) & np.isfinite(bs3.weight).all(axis=1) & \
                        (np.max(bs3.weight, axis=1) > 0)
                kk = np.nonzero(alive)[0]
                if len(kk):
                    p0 = cf3[kk, _CF["p"]]
                    ng0 = shr.ng[r3[kk]]
                    wi = bs3.wi[kk]
                    next_parts.append(dict(
                        act=act[rr[kk]], beta=cf3[kk, _CF["atten"]] * bs3.weight[kk],
                        o=offset_origin(p0, ng0, wi).astype(np.float64), d=wi,
                        prev_pdf=np.where(bs3.delta[kk], 0.0, bs3.pdf[kk]), prev_p=p0,
                        nd=nd3[kk], ngl=ngl3[kk], ntr=ntr3[kk], terminal=term3[kk],
                        pix=pix[rr[kk]], idx=idx[rr[kk]], chain=np.ones(len(kk), bool),
                        cf=cf3[kk], ci=ci3[kk]))
        # Non-target surfaces on non-target paths: emission, NEE, continuation (as PT).
        g_nt = np.nonzero(~is_rm & ~ch)[0]
        if len(g_nt):
            r = rows[g_nt]
            shn = _subset_hit(sh, g_nt)
            Em = _emission_hits(ctx, shn, prev_pdf[r], prev_p[r])
            L[act[r]] += beta[r] * Em
            lv = np.nonzero(~terminal[r])[0]
            r, shn = r[lv], _subset_hit(shn, lv)
            if len(r):
                wo = -d[r]
                cl = bsdfs.Closure(ctx.materials, shn.mat, shn.n, shn.ng, wo)
                P, I = pix[r], idx[r]
                dim = 2 + DIMS_PER_BOUNCE * k
                b = beta[r]
                L[act[r]] += b * _nee(ctx, cl, shn.p, P, I, dim, block_emit)
                bs, weight, alive = _scatter(ctx, cl, P, I, dim, k, b)
                nd2, ngl2, ntr2, term = _limits(st, k, bs.kind, nd[r], ngl[r], ntr[r])
                kk = np.nonzero(alive)[0]
                if len(kk):
                    wi = bs.wi[kk]
                    next_parts.append(dict(
                        act=act[r[kk]], beta=b[kk] * weight[kk],
                        o=offset_origin(shn.p[kk], cl.ng[kk], wi).astype(np.float64), d=wi,
                        prev_pdf=np.where(bs.delta[kk], 0.0, bs.pdf[kk]), prev_p=shn.p[kk],
                        nd=nd2[kk], ngl=ngl2[kk], ntr=ntr2[kk], terminal=term[kk],
                        pix=P[kk], idx=I[kk], chain=np.zeros(len(kk), bool),
                        cf=np.zeros((len(kk), _NCF)), ci=np.zeros((len(kk), _NCI), np.int64)))
        if not next_parts:
            break
        cat = {key: np.concatenate([q[key] for q in next_parts]) for key in next_parts[0]}
        act, beta, o, d = cat["act"], cat["beta"], cat["o"], cat["d"]
        prev_pdf, prev_p = cat["prev_pdf"], cat["prev_p"]
        nd, ngl, ntr, terminal = cat["nd"], cat["ngl"], cat["ntr"], cat["terminal"]
        pix, idx, chain, cf, ci = cat["pix"], cat["idx"], cat["chain"], cat["cf"], cat["ci"]
    else:
        # Loop ran to the bounce limit with chains still open: they end as 3c.
        store_pt(np.nonzero(chain)[0])
    return L, out


def _subset_hit(sh, rows):
    s = SurfaceHit.__new__(SurfaceHit)
    for name in SurfaceHit.__slots__:
        setattr(s, name, getattr(sh, name)[rows])
    return s



def subpath_round(ctx, V, j, M, block_emit, index_base):
    """Sub-path j of every path-tracing vertex. V: dict of vertex arrays (see _FTV._build_vertices).

    Sampler: the vertex's pixel, index index_base + eye index · M + j (never an eye path's index:
    index_base = rays per pixel), dimensions 2 + 8k from the vertex's bounce k on (as PT).
    Returns c (K, 3), the one-sample estimate of the specular radiance from non-target
    directions, and nt (K,) bool, whether the sub-path left toward a non-target.
    """
    st = ctx.settings
    K = len(V["pix"])
    if K == 0:
        return np.zeros((0, 3)), np.zeros(0, bool)
    cl = _specular_part(bsdfs.Closure(ctx.materials, V["mat"], V["n"], V["ng"], V["wo"]))
    P = V["pix"].astype(np.int64)
    I = index_base + V["idx"].astype(np.int64) * M + j
    k = V["k"]
    c = np.zeros((K, 3))
    nt = np.zeros(K, bool)
    for kv in np.unique(k):
        m = np.nonzero(k == kv)[0]
        clm = _subset_closure(cl, m)
        dim = 2 + DIMS_PER_BOUNCE * int(kv)
        p = V["p"][m]
        c[m] = _nee(ctx, clm, p, P[m], I[m], dim, block_emit)
        if j == 0:
            wi, w = V["wi0"][m], V["w0"][m]
            pdf, delta, kind = V["pdf0"][m], V["delta0"][m] > 0.5, V["kind0"][m]
        else:
            bs = clm.sample(ctx.sampler.get1(P[m], I[m], dim + _D_LOBE).astype(np.float64),
                            ctx.sampler.get2(P[m], I[m], dim + _D_BSDF).astype(np.float64))
            wi, w, pdf, delta, kind = bs.wi, bs.weight, bs.pdf, bs.delta, bs.kind
        alive = (kind != KIND_NONE) & np.isfinite(w).all(axis=1) & (np.max(w, axis=1) > 0)
        a = np.nonzero(alive)[0]
        if len(a):
            nd, ngl, ntr, term = _limits(st, int(kv), kind[a], V["nd"][m[a]], V["ngl"][m[a]], V["ntr"][m[a]])
            o = offset_origin(p[a], clm.ng[a], wi[a]).astype(np.float64)
            Lr, first_nt = pt_rays(ctx, o, wi[a], np.where(delta[a], 0.0, pdf[a]), p[a], P[m[a]], I[m[a]],
                                   int(kv) + 1, nd, ngl, ntr, term, 2, stop_first_remap=True)
            c[m[a]] += w[a] * Lr
            nt[m[a]] = first_nt
    if j == 0:
        nt[:] = True                     # the eye path's own direction left toward a non-target
    return c, nt



# -- adapters to the renderer's interfaces ---------------------------------------------------------

def eye_paths(ctx, pixel, index, scene, should_stop=None):
    """native.integrators.ftv.vertices.eye_paths, by trace_eye (no stop checks inside)."""
    from native.integrators.ftv import vertices
    L, out = trace_eye(ctx, pixel, index, bool(scene.skip_remap_emitters))
    found = vertices.EyeVertices()
    found.photon, found.glossy, found.emission = out.ppm, out.pt, out.emit
    return L, found


def glossy_round(ctx, verts, j, M, scene, index_base, should_stop=None):
    """native.integrators.ftv.glossy.subpath_round, by subpath_round (no stop checks inside)."""
    return subpath_round(ctx, verts, j, M, bool(scene.skip_remap_emitters), index_base)


def estimate_cel(ctx, pixel, index):
    """native.integrators.comparisons_ftv.estimate_cel, by pt_rays."""
    from native.integrators import comparisons_ftv
    if not hasattr(ctx, "_cel_hook"):
        ctx._cel_hook = comparisons_ftv._cel_hook(ctx)
    o, d = path.camera_rays(ctx, pixel, index)
    N = len(pixel)
    z = np.zeros(N, np.int64)
    L, _ = pt_rays(ctx, o, d, np.zeros(N), o.copy(), pixel, index, 0, z, z.copy(), z.copy(), np.zeros(N, bool), 2,
                   cel=ctx._cel_hook)
    return L, {}
