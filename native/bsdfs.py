"""BSDFs, vectorised over N shading points: Lambert, GGX reflection, dielectric glass, mixed.

Every material is a fixed set of weighted lobes (native.scene.Material). A `Closure` gathers the
lobes of N hit points; all lobes share the same interface:

    closure.eval(wi)            -> f (N, 3) (no cosine), pdf (N,) over the non-delta lobes
    closure.sample(u_lobe, u2)  -> BSDFSample: wi, weight = f |cos| / pdf, pdf, kind, delta

Conventions follow Cycles (../shared/notes/cycles-conventions.md):
- Diffuse: f = ρ / π.
- GGX: α = roughness², D = α² / (π (1 + (α² − 1) cos²θh)²), height-correlated Smith
  G2 = 1 / (1 + Λ(ωi) + Λ(ωo)), Λ = (√(1 + α² tan²θ) − 1) / 2, f = F·D·G2 / (4 cosθi cosθo);
  below α² = ALPHA2_MIRROR a perfect mirror. Sampling: visible normals (Heitz 2018).
- Glass: exact unpolarised Fresnel, IOR inverted on back faces, the tint on both reflection and
  refraction, reflection vs refraction chosen ∝ Fresnel, no 1/η² radiance scaling.
- Lobe selection ∝ the luminance of each lobe's weight at ωo.
Normals: n (shading) and ng (geometric) are flipped to the side of ωo, so local +z faces ωo.
"""
from __future__ import annotations

import numpy as np

from .geometry import cosine_hemisphere, dot, frame, normalize, to_local, to_world
from .image_io import luminance

ALPHA2_MIRROR = 5e-7
# Sampled lobe kinds (for bounce limits): none (absorbed), diffuse, glossy reflection, transmission.
KIND_NONE, KIND_DIFFUSE, KIND_GLOSSY, KIND_TRANSMISSION = 0, 1, 2, 3
FRESNEL_NONE, FRESNEL_DIELECTRIC, FRESNEL_CONDUCTOR = 0, 1, 2


class MaterialTable:
    """The scene's materials as arrays (M rows)."""

    def __init__(self, materials):
        m = materials or []
        self.diffuse = np.array([x.diffuse for x in m], np.float64).reshape(-1, 3)
        self.glossy = np.array([x.glossy for x in m], np.float64).reshape(-1, 3)
        self.glossy_alpha = np.array([x.glossy_alpha for x in m], np.float64)
        self.glossy_fresnel = np.array([("NONE", "DIELECTRIC", "CONDUCTOR").index(x.glossy_fresnel) for x in m],
                                       np.int8)
        self.glass = np.array([x.glass for x in m], np.float64).reshape(-1, 3)
        self.glass_alpha = np.array([x.glass_alpha for x in m], np.float64)
        self.ior = np.array([max(x.ior, 1e-3) for x in m], np.float64)
        self.emission = np.array([x.emission for x in m], np.float64).reshape(-1, 3)
        for a in (self.diffuse, self.glossy, self.glass, self.emission):
            np.nan_to_num(a, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
            np.maximum(a, 0.0, out=a)
        # Principled dielectric layer: directional albedo E(μo) of the specular layer per material,
        # (M, albedo.MU_STEPS); the diffuse beneath it is weighted by 1 − E(μo), as in Cycles.
        from .albedo import MU_STEPS, dielectric_albedo_table
        self.layer_albedo = np.zeros((len(m), MU_STEPS))
        for i, x in enumerate(m):
            if x.glossy_fresnel == "DIELECTRIC":
                self.layer_albedo[i] = dielectric_albedo_table(float(x.glossy_alpha), float(self.ior[i]))
        # Per material: does it have a non-specular (photon-gatherable) part, a specular part?
        self.has_diffuse = luminance(self.diffuse) > 0 if len(m) else np.zeros(0, bool)


class BSDFSample:
    """wi: (N, 3) world direction; weight: (N, 3) f |cos θi| / pdf (delta lobes: their weight /
    lobe probability); pdf: (N,) solid-angle pdf (delta: 0 and delta True); kind: (N,) int8."""
    __slots__ = ("wi", "weight", "pdf", "kind", "delta")

    def __init__(self, wi, weight, pdf, kind, delta):
        self.wi, self.weight, self.pdf, self.kind, self.delta = wi, weight, pdf, kind, delta


# -- microfacet and Fresnel helpers (local coordinates: +z is the normal) --------------------------

def fresnel_dielectric(cos_i: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """Unpolarised Fresnel reflectance for relative IOR eta = η_t / η_i; 1 under total reflection."""
    c = np.abs(cos_i)
    g2 = eta * eta - 1.0 + c * c
    g = np.sqrt(np.maximum(g2, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (g - c) / (g + c)
        b = (c * (g + c) - 1.0) / (c * (g - c) + 1.0)
        f = 0.5 * a * a * (1.0 + b * b)
    return np.where(g2 > 0, np.nan_to_num(f, nan=1.0), 1.0)


def schlick(f0: np.ndarray, cos: np.ndarray) -> np.ndarray:
    """Schlick's Fresnel (N, 3) for conductors, F0 = base colour."""
    m = np.clip(1.0 - np.abs(cos), 0.0, 1.0)[:, None]
    return f0 + (1.0 - f0) * m ** 5


def ggx_D(hz: np.ndarray, a2: np.ndarray) -> np.ndarray:
    """GGX normal distribution of local half vectors with cosine hz."""
    c2 = hz * hz
    d = 1.0 + (a2 - 1.0) * c2
    return np.where(hz > 0, a2 / (np.pi * d * d), 0.0)


def ggx_lambda(wz: np.ndarray, a2: np.ndarray) -> np.ndarray:
    """Smith Λ of a direction with local cosine wz."""
    c2 = np.maximum(wz * wz, 1e-12)
    tan2 = np.maximum(1.0 - c2, 0.0) / c2
    return 0.5 * (np.sqrt(1.0 + a2 * tan2) - 1.0)


def sample_vndf(wo: np.ndarray, alpha: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Visible-normal sample (N, 3) of GGX for local wo with wo.z > 0 (Heitz 2018, isotropic)."""
    vh = normalize(np.stack([alpha * wo[:, 0], alpha * wo[:, 1], wo[:, 2]], axis=1))
    lensq = vh[:, 0] ** 2 + vh[:, 1] ** 2
    inv = 1.0 / np.sqrt(np.maximum(lensq, 1e-30))
    t1 = np.where(lensq[:, None] > 1e-14, np.stack([-vh[:, 1] * inv, vh[:, 0] * inv, np.zeros_like(inv)], axis=1),
                  np.array([1.0, 0.0, 0.0]))
    t2 = np.cross(vh, t1)
    r = np.sqrt(u[:, 0])
    phi = 2.0 * np.pi * u[:, 1]
    p1 = r * np.cos(phi)
    p2 = r * np.sin(phi)
    s = 0.5 * (1.0 + vh[:, 2])
    p2 = (1.0 - s) * np.sqrt(np.maximum(0.0, 1.0 - p1 * p1)) + s * p2
    nh = p1[:, None] * t1 + p2[:, None] * t2 + np.sqrt(np.maximum(0.0, 1.0 - p1 * p1 - p2 * p2))[:, None] * vh
    return normalize(np.stack([alpha * nh[:, 0], alpha * nh[:, 1], np.maximum(nh[:, 2], 1e-7)], axis=1))


def reflect(wo: np.ndarray, h: np.ndarray) -> np.ndarray:
    return 2.0 * dot(wo, h)[:, None] * h - wo


def refract(wo: np.ndarray, h: np.ndarray, eta: np.ndarray):
    """Refract wo about h (wo·h > 0) with eta = η_t / η_i. Returns (wi, valid)."""
    c = dot(wo, h)
    sin2_t = np.maximum(0.0, 1.0 - c * c) / (eta * eta)
    valid = sin2_t < 1.0
    cos_t = np.sqrt(np.maximum(0.0, 1.0 - sin2_t))
    wi = -wo / eta[:, None] + (c / eta - cos_t)[:, None] * h
    return wi, valid


def _albedo_lookup(tables: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """Row-wise linear interpolation of (K, S) albedo tables at μ (K,) in [0, 1] (nodes at (s/(S−1))²)."""
    S = tables.shape[1]
    # Fix (tests/test_bsdfs.py, hostile input): a NaN μ (NaN normals or wo) cast to int64 gave an
    # out-of-bounds index (IndexError); it reads the μ = 1 entry instead (those rows die anyway).
    x = np.sqrt(np.clip(np.nan_to_num(mu, nan=1.0), 0.0, 1.0)) * (S - 1)
    i = np.minimum(x.astype(np.int64), S - 2)
    f = x - i
    r = np.arange(len(mu))
    return tables[r, i] * (1 - f) + tables[r, i + 1] * f


def valid_specular_normal(ng: np.ndarray, wo: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Shading normals (N, 3) bent toward ng so that the mirror direction of wo stays above the
    geometric surface: reflect(wo, n')·ng ≥ t = min(0.9 (wo·ng), 0.01).

    n' = sin φ x + cos φ ng, x the unit tangent toward n; φ is the largest angle in [0, φ_n] that
    satisfies the bound (φ = 0, n' = ng, always does since reflect(wo, ng)·ng = wo·ng), found by
    bisection where the original n fails. Rows that pass keep n unchanged.
    """
    wz = dot(wo, ng)
    t = np.minimum(0.9 * wz, 0.01)
    r_n = 2.0 * dot(n, wo) * dot(n, ng) - wz                       # reflect(wo, n)·ng
    bad = np.nonzero(r_n < t)[0]
    if len(bad) == 0:
        return n
    g, w, nb, tb = ng[bad], wo[bad], n[bad], t[bad]
    x = nb - dot(nb, g)[:, None] * g
    xl = np.sqrt(dot(x, x))
    x = np.where(xl[:, None] > 1e-12, x / np.maximum(xl, 1e-12)[:, None], 0.0)
    phi_n = np.arctan2(xl, dot(nb, g))
    wx, wzb = dot(w, x), dot(w, g)
    lo, hi = np.zeros(len(bad)), phi_n
    for _ in range(40):                                            # bisection to ~1e-12 rad
        mid = 0.5 * (lo + hi)
        c, s = np.cos(mid), np.sin(mid)
        ok = 2.0 * (wx * s + wzb * c) * c - wzb >= tb
        lo = np.where(ok, mid, lo)
        hi = np.where(ok, hi, mid)
    out = n.copy()
    out[bad] = np.sin(lo)[:, None] * x + np.cos(lo)[:, None] * g
    return out


# -- the closure ---------------------------------------------------------------------------------

class Closure:
    """The BSDF at N hit points.

    mt: MaterialTable; mat: (N,) material indices; n, ng: (N, 3) shading and geometric normals;
    wo: (N, 3) unit direction toward the viewer (minus the incoming ray direction).
    """

    def __init__(self, mt: MaterialTable, mat: np.ndarray, n: np.ndarray, ng: np.ndarray, wo: np.ndarray):
        # Flip the normals to the side of wo: local +z faces the viewer.
        side = np.where(dot(ng, wo) >= 0, 1.0, -1.0)
        self.entering = side > 0                                     # wo on the front of the surface
        ng = ng * side[:, None]
        n = n * side[:, None]
        # A shading normal whose mirror direction of wo falls below the geometric surface would
        # give black rims at grazing angles (smooth-shaded water, low-poly spheres): bend it toward
        # ng just enough, as Cycles does for its specular closures (for a material with a glossy or
        # glass lobe, every lobe of it uses the bent normal).
        spec = (luminance(mt.glossy[mat]) > 0) | (luminance(mt.glass[mat]) > 0) if len(mat) else np.zeros(0, bool)
        if spec.any():
            n = n.copy()
            n[spec] = valid_specular_normal(ng[spec], wo[spec], n[spec])
        # Diffuse-only materials keep n; a shading normal facing away from wo falls back to ng.
        bad = dot(n, wo) < 1e-4
        n = np.where(bad[:, None], ng, n)
        self.n, self.ng, self.wo = n, ng, wo
        self.t, self.b = frame(n)
        self.wo_l = to_local(wo, self.t, self.b, n)
        self.wo_l[:, 2] = np.maximum(self.wo_l[:, 2], 1e-7)
        self.N = len(mat)
        cos_o = self.wo_l[:, 2]

        # Gather the lobes.
        self.diffuse = mt.diffuse[mat]
        self.glossy = mt.glossy[mat]
        self.g_a2 = mt.glossy_alpha[mat] ** 2
        self.g_fres = mt.glossy_fresnel[mat]
        self.glass = mt.glass[mat]
        self.s_a2 = mt.glass_alpha[mat] ** 2
        ior = mt.ior[mat]
        self.ior = ior
        self.eta = np.where(self.entering, ior, 1.0 / ior)        # η_t / η_i for glass
        self.g_mirror = self.g_a2 < ALPHA2_MIRROR
        # Fix (tests/test_bsdfs.py): at an IOR of ~1 the refraction half vector degenerates (wi = −wo
        # for every microfacet), so rough glass rendered black; like Cycles (bsdf_microfacet.h: "If the
        # IOR is close enough to 1.0, just treat the interaction as specular") it becomes smooth there.
        self.s_smooth = (self.s_a2 < ALPHA2_MIRROR) | (np.abs(ior - 1.0) < 1e-4)
        # Principled dielectric layer: the diffuse beneath is weighted by 1 − E(n·ωo), E the
        # layer's directional albedo (native/albedo.py), which is also its selection weight.
        diel = self.g_fres == FRESNEL_DIELECTRIC
        self.F_layer = np.zeros(len(mat))
        if diel.any():
            self.F_layer[diel] = _albedo_lookup(mt.layer_albedo[mat[diel]], cos_o[diel])
        self.diffuse = self.diffuse * (1.0 - self.F_layer)[:, None]

        # Lobe selection probabilities ∝ luminance of each lobe's weight at wo.
        w_d = luminance(self.diffuse)
        g_est = np.where((self.g_fres == FRESNEL_CONDUCTOR)[:, None], schlick(self.glossy, cos_o), self.glossy)
        g_est = np.where(diel[:, None], self.glossy * self.F_layer[:, None], g_est)
        w_g = luminance(g_est)
        w_s = luminance(self.glass)
        tot = w_d + w_g + w_s
        inv = np.divide(1.0, tot, out=np.zeros_like(tot), where=tot > 0)
        self.p_d, self.p_g, self.p_s = w_d * inv, w_g * inv, w_s * inv

    # -- evaluation ----------------------------------------------------------------------------
    def _glossy_F(self, cos_h, m):
        """Glossy lobe colour × Fresnel (K, 3) at the points of mask m (K true), cosines cos_h (K,)."""
        F = self.glossy[m].copy()
        mode = self.g_fres[m]
        cond = mode == FRESNEL_CONDUCTOR
        if cond.any():
            F[cond] = schlick(F[cond], cos_h[cond])
        diel = mode == FRESNEL_DIELECTRIC
        if diel.any():
            F[diel] = F[diel] * fresnel_dielectric(cos_h[diel], self.ior[m][diel])[:, None]
        return F

    def eval_local(self, wi_l: np.ndarray):
        """f (N, 3) and pdf (N,) of the non-delta lobes for local wi (N, 3)."""
        wo_l = self.wo_l
        ci, co = wi_l[:, 2], wo_l[:, 2]
        refl = ci > 0
        f = np.zeros((self.N, 3))
        pdf = np.zeros(self.N)

        # Lambert: f = ρ/π, pdf = cos/π.
        m = refl & (self.p_d > 0)
        f[m] += self.diffuse[m] / np.pi
        pdf[m] += self.p_d[m] * ci[m] / np.pi

        # GGX reflection.
        m = refl & (self.p_g > 0) & ~self.g_mirror
        if m.any():
            a2 = self.g_a2[m]
            h = normalize(wi_l[m] + wo_l[m])
            D = ggx_D(h[:, 2], a2)
            lo, li = ggx_lambda(co[m], a2), ggx_lambda(ci[m], a2)
            G2 = 1.0 / (1.0 + lo + li)
            G1o = 1.0 / (1.0 + lo)
            F = self._glossy_F(dot(wo_l[m], h), m)
            f[m] += F * (D * G2 / (4.0 * ci[m] * co[m]))[:, None]
            pdf[m] += self.p_g[m] * G1o * D / (4.0 * co[m])

        # Rough glass: reflection and refraction.
        m = (self.p_s > 0) & ~self.s_smooth & (ci != 0)
        if m.any():
            fs, ps = self._eval_rough_glass(wi_l[m], wo_l[m], self.s_a2[m], self.eta[m], self.glass[m])
            f[m] += fs
            pdf[m] += self.p_s[m] * ps
        return f, pdf

    @staticmethod
    def _eval_rough_glass(wi, wo, a2, eta, tint):
        """Microfacet dielectric (Walter et al. 2007, pbrt-v4 form without 1/η² scaling)."""
        ci, co = wi[:, 2], wo[:, 2]
        refl = ci > 0
        # Generalised half vector, oriented to +z.
        etap = np.where(refl, 1.0, eta)
        h = normalize(wi * etap[:, None] + wo)
        h = h * np.where(h[:, 2] < 0, -1.0, 1.0)[:, None]
        doh, dih = dot(wo, h), dot(wi, h)
        # Discard back-facing microfacets.
        ok = (doh > 0) & (dih * ci > 0) & (h[:, 2] > 0)
        F = fresnel_dielectric(doh, eta)
        D = ggx_D(h[:, 2], a2)
        lo, li = ggx_lambda(co, a2), ggx_lambda(ci, a2)
        G2 = 1.0 / (1.0 + lo + li)
        G1o = 1.0 / (1.0 + lo)
        dvis = G1o * np.maximum(doh, 0) * D / co                    # visible-normal density
        # Reflection.
        fr = F * D * G2 / np.maximum(4.0 * np.abs(ci) * co, 1e-30)
        pr = F * dvis / np.maximum(4.0 * doh, 1e-30)
        # Refraction.
        denom = (dih + doh / eta) ** 2
        ft = (1.0 - F) * D * G2 * np.abs(dih * doh) / np.maximum(np.abs(ci) * co * denom, 1e-30)
        pt = (1.0 - F) * dvis * np.abs(dih) / np.maximum(denom, 1e-30)
        f = np.where(refl, fr, ft)
        p = np.where(refl, pr, pt)
        f = np.where(ok, f, 0.0)
        p = np.where(ok, p, 0.0)
        return tint * f[:, None], p

    def eval(self, wi: np.ndarray):
        """f (N, 3) and pdf (N,) for world directions wi (N, 3) (delta lobes contribute 0)."""
        wi_l = to_local(wi, self.t, self.b, self.n)
        f, pdf = self.eval_local(wi_l)
        # Light leaking through the geometric surface: reflection must stay on ng's side.
        g = dot(wi, self.ng)
        bad = (wi_l[:, 2] > 0) != (g > 0)
        # Fix (tests/test_bsdfs.py, hostile input): non-finite normals or directions give 0, not NaN.
        bad |= ~(np.isfinite(f).all(axis=1) & np.isfinite(pdf))
        f[bad] = 0
        pdf[bad] = 0
        return f, pdf

    # -- sampling ------------------------------------------------------------------------------
    def sample(self, u_lobe: np.ndarray, u2: np.ndarray) -> BSDFSample:
        """Choose a lobe by u_lobe (N,), then a direction by u2 (N, 2)."""
        N = self.N
        wo_l = self.wo_l
        wi_l = np.zeros((N, 3))
        kind = np.zeros(N, np.int8)
        delta = np.zeros(N, bool)
        dweight = np.zeros((N, 3))                                   # weights of delta samples
        lobe_d = u_lobe < self.p_d
        lobe_g = (~lobe_d) & (u_lobe < self.p_d + self.p_g)
        lobe_s = (~lobe_d) & (~lobe_g) & (u_lobe < self.p_d + self.p_g + self.p_s)

        # Diffuse: cosine-weighted hemisphere.
        m = lobe_d
        wi_l[m] = cosine_hemisphere(u2[m])
        kind[m] = KIND_DIFFUSE

        # Glossy: a perfect mirror or a GGX visible normal.
        m = lobe_g & self.g_mirror
        if m.any():
            wi_l[m] = wo_l[m] * np.array([-1.0, -1.0, 1.0])
            delta[m] = True
            F = self._glossy_F(wo_l[m, 2], m)
            dweight[m] = F / self.p_g[m][:, None]
        kind[lobe_g] = KIND_GLOSSY
        m = lobe_g & ~self.g_mirror
        if m.any():
            h = sample_vndf(wo_l[m], np.sqrt(self.g_a2[m]), u2[m])
            wi_l[m] = reflect(wo_l[m], h)

        # Glass: reflect or refract, chosen ∝ Fresnel (smooth: about n; rough: about a sampled h).
        m = lobe_s
        if m.any():
            idx = np.nonzero(m)[0]
            smooth = self.s_smooth[idx]
            h = np.tile([0.0, 0.0, 1.0], (len(idx), 1))
            rough = ~smooth
            if rough.any():
                h[rough] = sample_vndf(wo_l[idx[rough]], np.sqrt(self.s_a2[idx[rough]]), u2[idx[rough]])
            eta = self.eta[idx]
            F = fresnel_dielectric(dot(wo_l[idx], h), eta)
            # Reuse the lobe number's remaining digits for the reflect/refract choice.
            lo = self.p_d[idx] + self.p_g[idx]
            u_r = np.clip((u_lobe[idx] - lo) / np.maximum(self.p_s[idx], 1e-30), 0.0, 1.0)
            do_refl = u_r < F
            wr = reflect(wo_l[idx], h)
            wt, valid = refract(wo_l[idx], h, eta)
            w = np.where(do_refl[:, None], wr, wt)
            w[~do_refl & ~valid] = 0.0
            wi_l[idx] = w
            kind[idx] = np.where(do_refl, KIND_GLOSSY, KIND_TRANSMISSION)
            delta[idx[smooth]] = True
            dweight[idx[smooth]] = self.glass[idx[smooth]] / self.p_s[idx[smooth]][:, None]

        absorbed = ~(lobe_d | lobe_g | lobe_s)
        kind[absorbed] = KIND_NONE
        wi = to_world(wi_l, self.t, self.b, self.n)
        wi = normalize(wi)

        # Non-delta samples: weight = (Σ f) |cos| / (Σ p·pdf) over all non-delta lobes.
        weight = dweight
        pdf = np.zeros(N)
        nd = ~delta & ~absorbed
        if nd.any():
            f, p = self.eval_local(wi_l)
            cos = np.abs(wi_l[:, 2])
            ok = nd & (p > 0)
            weight = np.where(ok[:, None], f * (cos / np.where(ok, p, 1.0))[:, None], weight)
            pdf = np.where(ok, p, 0.0)
            kind[nd & ~ok] = KIND_NONE
        # Samples below the geometric surface for reflection (or above it for refraction) die.
        g = dot(wi, self.ng)
        wrong = np.where(kind == KIND_TRANSMISSION, g >= 0, g <= 0) & (kind != KIND_NONE)
        # Fix (tests/test_bsdfs.py): the same for the shading normal. A rough-glass reflection that
        # lands below n (or a refraction above it) was weighted with eval_local's density of the
        # *other* event, which eval() then set to 0 for that direction: with shading normals ≠ ng the
        # sample weight disagreed with eval and added up to ~4% energy. Such samples now die, so the
        # surviving density is exactly eval()'s pdf.
        wrong |= np.where(kind == KIND_TRANSMISSION, wi_l[:, 2] >= 0, wi_l[:, 2] <= 0) & (kind != KIND_NONE)
        # Hostile input (NaN normals or wo): no non-finite direction, weight or pdf leaves here.
        wrong |= ~(np.isfinite(wi).all(axis=1) & np.isfinite(weight).all(axis=1) & np.isfinite(pdf))
        kind[wrong] = KIND_NONE
        dead = kind == KIND_NONE
        weight[dead] = 0
        pdf[dead] = 0
        delta[dead] = False
        wi[~np.isfinite(wi).all(axis=1)] = 0.0
        return BSDFSample(wi, weight, pdf, kind, delta)
