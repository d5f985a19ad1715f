"""The shared path-tracing kernel: wavefront over a chunk of camera paths, per-vertex terms kept.

A path's estimate is summed from its far end back to the eye (paper Eq. 4 at every vertex):

    L_k = E_k + D_k + W_k · L_{k+1}

E_k: emission arriving at vertex k−1 along its sampled ray (its MIS weight against NEE applied),
i.e. Le of the surface or light that ray found; D_k: next-event estimate at vertex k (MIS
weighted); W_k: f |cos| / p of the sampled continuation (Russian roulette included). Storing the
per-vertex terms and sweeping backwards once lets ACP replace L_k by w · t(u) at vertices on
remapping objects (§4) with no change to the tracing: PT is the same sweep without conversion.

Conventions: vertex 0 is the camera ray's first hit; E_0 is what the camera ray sees directly.
Bounce limits follow Cycles: a vertex reached after the limit only collects emission.
"""
from __future__ import annotations

import numpy as np

from .. import bsdfs, camera as cameras, film as films
from ..bsdfs import KIND_DIFFUSE, KIND_GLOSSY, KIND_NONE, KIND_TRANSMISSION
from ..geometry import dot, normalize
from ..image_io import luminance
from ..lights import LightSet
from ..remap import RemapTable
from ..sampler import Sampler
from ..tracer import Tracer, offset_origin

# Sampler dimensions: 0-1 pixel filter; then DIMS_PER_BOUNCE per vertex.
DIMS_PER_BOUNCE = 8
_D_LIGHT_SEL, _D_LIGHT_POS, _D_LOBE, _D_BSDF, _D_RR = 0, 1, 3, 4, 6


class Context:
    """Everything the kernel needs that does not change during a render."""

    def __init__(self, scene, settings, tracer: Tracer | None = None):
        self.scene = scene
        self.settings = settings
        self.tracer = tracer or Tracer(scene.positions, settings.threads)
        self.materials = bsdfs.MaterialTable(scene.materials)
        self.lights = LightSet(scene, self.materials.emission)
        self.remap = RemapTable(scene.objects)
        self.sampler = Sampler(settings.seed)
        p = scene.positions.astype(np.float64)
        # Per triangle (T, 3) geometric normals; (T, 3, 3) corners for interpolation.
        self.tri_p = p
        e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        self.tri_ng = normalize(np.cross(e1, e2)) if len(p) else np.zeros((0, 3))
        self.tri_n = scene.normals.astype(np.float64)
        self.tri_mat = scene.material_id.astype(np.int64)
        self.tri_obj = scene.object_id.astype(np.int64)
        # Camera rays see a light's shape only where Blender's Visibility > Camera is on.
        self.camera_sees_lights = any(lt.visible_camera for lt in scene.lights)
        self.emissive_mat = luminance(self.materials.emission) > 0 if len(self.materials.emission) \
            else np.zeros(0, bool)

    def close(self):
        self.tracer.close()


class SurfaceHit:
    """Hit records of K rays. p, n, ng: (K, 3) float64; mat, obj, prim: (K,) int64."""
    __slots__ = ("p", "n", "ng", "mat", "obj", "prim")

    def __init__(self, ctx: Context, hits, rows, o, d):
        prim = hits.prim[rows]
        b1 = hits.b1[rows].astype(np.float64)[:, None]
        b2 = hits.b2[rows].astype(np.float64)[:, None]
        b0 = 1.0 - b1 - b2
        tp = ctx.tri_p[prim]
        self.p = b0 * tp[:, 0] + b1 * tp[:, 1] + b2 * tp[:, 2]
        tn = ctx.tri_n[prim]
        self.n = normalize(b0 * tn[:, 0] + b1 * tn[:, 1] + b2 * tn[:, 2])
        self.ng = ctx.tri_ng[prim]
        self.mat = ctx.tri_mat[prim]
        self.obj = ctx.tri_obj[prim]
        self.prim = prim


class PathRecord:
    """Per-vertex terms of N paths, depth-major lists (one entry per vertex k).

    E, D, W: lists of (N, 3) float64; obj: list of (N,) int64 object id of vertex k (−1: none);
    extras: dict of per-vertex lists that methods asked for (see `trace`).
    """

    def __init__(self, N):
        self.N = N
        self.E, self.D, self.W, self.obj = [], [], [], []
        self.extras = {}

    def sweep(self, convert=None) -> np.ndarray:
        """Sum the terms from the far end back to the eye: L_k = E_k + D_k + W_k L_{k+1}.

        convert(k, L_k, obj_k) -> L_k', applied at each vertex after its sum (ACP, §4).
        Returns L_0 (N, 3). (E of the vertex after the last is folded into the last E.)
        """
        L = np.zeros((self.N, 3))
        for k in range(len(self.E) - 1, -1, -1):
            L = self.E[k] + self.D[k] + self.W[k] * L
            if convert is not None:
                L = convert(k, L, self.obj[k])
        return L


def mis_power(a, b):
    """Power heuristic weight of a against b (both pdfs, (N,)); 1 where b is 0."""
    a2, b2 = a * a, b * b
    return np.divide(a2, a2 + b2, out=np.ones_like(a), where=(a2 + b2) > 0)


def camera_rays(ctx: Context, pixel: np.ndarray, index: np.ndarray):
    """Camera rays for flat pixel ids (N,) (row 0 = top) and sample indices (N,)."""
    s = ctx.scene
    u = ctx.sampler.get2(pixel, index, 0)
    off = films.filter_offsets(ctx.settings.filter_type, ctx.settings.filter_width, u)
    px = (pixel % s.width) + 0.5 + off[:, 0]
    py = (pixel // s.width) + 0.5 + off[:, 1]
    o, d = cameras.generate_rays(s.camera, s.width, s.height, s.pixel_aspect, px, py)
    return o.astype(np.float64), d.astype(np.float64)


def trace(ctx: Context, pixel: np.ndarray, index: np.ndarray, want=()) -> PathRecord:
    """Trace N camera paths; return their per-vertex terms.

    want: extra per-vertex quantities to record, for the comparison methods:
      "n"      — (N, 3) shading normal at vertex k,
      "wi"     — (N, 3) the BSDF-sampled direction leaving vertex k,
      "light_wi" — (N, 3) the NEE direction at vertex k and "light_vis" (N,) its visibility,
      "direct" — (N, 3) the NEE estimate D_k alone (direct light at k),
      "kind"   — (N,) int8 lobe kind sampled at k.
    """
    st = ctx.settings
    N = len(pixel)
    rec = PathRecord(N)
    for w in want:
        rec.extras[w] = []
    tracer, lights = ctx.tracer, ctx.lights

    # Path state of the active paths (compacted each bounce): `act` maps to record rows.
    o, d = camera_rays(ctx, pixel, index)
    act = np.arange(N)
    beta = np.ones((N, 3))                   # (A, 3) throughput up to the current vertex
    prev_pdf = np.zeros(N)                   # (A,) BSDF pdf of the ray that reached here (0: delta/camera)
    prev_p = o.copy()                        # (A, 3) where that ray started
    n_diffuse = np.zeros(N, np.int32)
    n_glossy = np.zeros(N, np.int32)
    n_trans = np.zeros(N, np.int32)
    terminal = np.zeros(N, bool)             # this ray only collects emission, then the path ends
    pix, idx = pixel, index

    for k in range(st.max_bounces + 2):
        A = len(act)
        Ek = np.zeros((N, 3))
        Dk = np.zeros((N, 3))
        Wk = np.zeros((N, 3))
        objk = np.full(N, -1, np.int64)
        extras_k = {w: (np.zeros((N, 3)) if w in ("n", "wi", "light_wi", "direct") else np.zeros(N, np.int8)
                        if w == "kind" else np.zeros(N, bool)) for w in want}
        rec.E.append(Ek)
        rec.D.append(Dk)
        rec.W.append(Wk)
        rec.obj.append(objk)
        for w in want:
            rec.extras[w].append(extras_k[w])
        if A == 0:
            break

        # Find the closest surface and the closest analytic emitter along each ray.
        hits = tracer.intersect(o.astype(np.float32), d.astype(np.float32))
        t_surf = np.where(hits.hit, hits.t, np.inf).astype(np.float64)
        # Camera rays (k = 0) do not see lights hidden from the camera (per light).
        t_light, Le_light, pdf_light = lights.intersect(o, d, t_surf, camera=(k == 0))
        light_first = np.isfinite(t_light)
        surf = hits.hit & ~light_first
        escaped = ~hits.hit & ~light_first

        # Emission found by this ray, MIS-weighted against NEE from the previous vertex.
        bsdf_ray = prev_pdf > 0
        if light_first.any():
            w = np.where(bsdf_ray, mis_power(prev_pdf, pdf_light), 1.0)
            Ek[act[light_first]] += (Le_light * w[:, None])[light_first]
        if escaped.any():
            rows = np.nonzero(escaped)[0]
            for Le, pdf_e in lights.escape(d[rows], camera=(k == 0)):
                w = np.where(bsdf_ray[rows], mis_power(prev_pdf[rows], pdf_e), 1.0)
                Ek[act[rows]] += Le * w[:, None]
        rows = np.nonzero(surf)[0]
        if len(rows) == 0:
            break
        sh = SurfaceHit(ctx, hits, rows, o[rows], d[rows])
        emis = ctx.emissive_mat[sh.mat] if len(ctx.emissive_mat) else np.zeros(len(rows), bool)
        if emis.any():
            e = np.nonzero(emis)[0]
            Le = ctx.materials.emission[sh.mat[e]]
            pdf_e = lights.pdf_mesh(sh.prim[e], prev_p[rows[e]], sh.p[e], sh.ng[e])
            w = np.where(bsdf_ray[rows[e]], mis_power(prev_pdf[rows[e]], pdf_e), 1.0)
            Ek[act[rows[e]]] += Le * w[:, None]
        objk[act[rows]] = sh.obj

        # Paths whose ray was terminal end here (their emission is counted).
        live = ~terminal[rows]
        rows, sh_keep = rows[live], np.nonzero(live)[0]
        if len(rows) == 0:
            break
        p, n, ng, mat = sh.p[sh_keep], sh.n[sh_keep], sh.ng[sh_keep], sh.mat[sh_keep]
        wo = -d[rows]
        cl = bsdfs.Closure(ctx.materials, mat, n, ng, wo)
        R = act[rows]                                               # record rows of these vertices
        P, I = pix[rows], idx[rows]
        dim = 2 + DIMS_PER_BOUNCE * k
        if "n" in want:
            extras_k["n"][R] = cl.n

        # Next-event estimation: one light sample, one shadow ray, MIS against the BSDF.
        if lights.has_lights:
            u_sel = ctx.sampler.get1(P, I, dim + _D_LIGHT_SEL).astype(np.float64)
            u_pos = ctx.sampler.get2(P, I, dim + _D_LIGHT_POS).astype(np.float64)
            ls = lights.sample(p, u_sel, u_pos)
            f, pdf_b = cl.eval(ls.wi)
            cos = np.abs(dot(ls.wi, cl.n))
            ok = (ls.pdf > 0) & (luminance(f) > 0)
            if ok.any():
                m = np.nonzero(ok)[0]
                org = offset_origin(p[m], cl.ng[m], ls.wi[m])
                tmax = np.where(np.isfinite(ls.dist[m]), ls.dist[m] * (1 - 1e-4) - 1e-4, 1e30)
                vis = ~tracer.occluded(org, ls.wi[m].astype(np.float32), tmax.astype(np.float32))
                w = np.where(ls.delta[m], 1.0, mis_power(ls.pdf[m], pdf_b[m]))
                contrib = f[m] * ls.Li[m] * (cos[m] * w * vis / ls.pdf[m])[:, None]
                Dk[R[m]] = contrib
                if "light_vis" in want:
                    extras_k["light_vis"][R[m]] = vis
            if "light_wi" in want:
                extras_k["light_wi"][R] = ls.wi
            if "direct" in want:
                extras_k["direct"][R] = Dk[R]

        # Sample the BSDF for the continuation.
        u_lobe = ctx.sampler.get1(P, I, dim + _D_LOBE).astype(np.float64)
        u_dir = ctx.sampler.get2(P, I, dim + _D_BSDF).astype(np.float64)
        bs = cl.sample(u_lobe, u_dir)
        if "wi" in want:
            extras_k["wi"][R] = bs.wi
        if "kind" in want:
            extras_k["kind"][R] = bs.kind

        # Bounce limits (Cycles): past a limit the next ray only collects emission.
        nd = n_diffuse[rows] + (bs.kind == KIND_DIFFUSE)
        ng_ = n_glossy[rows] + (bs.kind == KIND_GLOSSY)
        nt = n_trans[rows] + (bs.kind == KIND_TRANSMISSION)
        term = (k + 1 > st.max_bounces) | (nd > st.diffuse_bounces) | (ng_ > st.glossy_bounces) | \
               (nt > st.transmission_bounces)

        # Russian roulette after rr_depth bounces, on the throughput.
        weight = bs.weight
        if k >= st.rr_depth:
            q = np.minimum(np.max(beta[rows] * weight, axis=1), 1.0)
            u_rr = ctx.sampler.get1(P, I, dim + _D_RR).astype(np.float64)
            survive = u_rr < q
            weight = np.where(survive[:, None], weight / np.maximum(q, 1e-30)[:, None], 0.0)
        alive = (bs.kind != KIND_NONE) & (np.max(weight, axis=1) > 0) & np.isfinite(weight).all(axis=1)
        Wk[R] = np.where(alive[:, None], weight, 0.0)

        # Compact to the surviving paths and spawn their rays.
        keep = np.nonzero(alive)[0]
        act = R[keep]
        beta = beta[rows[keep]] * weight[keep]
        wi = bs.wi[keep]
        o = offset_origin(p[keep], cl.ng[keep], wi).astype(np.float64)
        d = wi
        prev_pdf = np.where(bs.delta[keep], 0.0, bs.pdf[keep])
        prev_p = p[keep]
        n_diffuse, n_glossy, n_trans = nd[keep], ng_[keep], nt[keep]
        terminal = term[keep]
        pix, idx = P[keep], I[keep]
    return rec
