"""BSDFs, vectorised over N shading points: Lambert, GGX reflection, dielectric glass, mixed.

Every material is a fixed set of weighted lobes (native.scene.Material). A `Closure` gathers the
lobes of N hit points; all lobes share the same interface:

    closure.eval(wi)            -> f (N, 3) (no cosine), pdf (N,) over the non-delta lobes
    closure.sample(u_lobe, u2)  -> BSDFSample: wi, weight = f |cos| / pdf, pdf, kind, delta

Conventions follow Cycles (../shared/notes/cycles-conventions.md):
- Diffuse: f = ρ / π; with roughness σ > 0 Cycles' energy-preserving Oren–Nayar (Fujii's
  improved model plus OpenPBR's multiple-scattering term, native/kernels/diffuse.py), sampled
  cosine-weighted as Lambert.
- Multiscatter GGX: the GGX and glass lobes × 1 + F_ms (1 − E(μo))/E(μo) per channel (Cycles'
  energy compensation, native/albedo.py); sampling and pdf unchanged.
- Conductor Fresnel: F82-tint (Schlick − b μ (1 − μ)⁶), F0 = the glossy colour.
- GGX: α = roughness², D = α² / (π (1 + (α² − 1) cos²θh)²), height-correlated Smith
  G2 = 1 / (1 + Λ(ωi) + Λ(ωo)), Λ = (√(1 + α² tan²θ) − 1) / 2, f = F·D·G2 / (4 cosθi cosθo);
  below α² = ALPHA2_MIRROR a perfect mirror. Sampling: visible normals (Heitz 2018).
- Glass: exact unpolarised Fresnel, IOR inverted on back faces, the tint `glass` on the
  refraction and `glass_reflect` (None: the same) on the reflection, reflection vs refraction
  chosen ∝ F · lum(reflection tint) against (1 − F) · lum(refraction tint) (Cycles'), no 1/η²
  radiance scaling.
- Clear coat: a GGX dielectric reflection over the other lobes, which lose its albedo and take
  its tint along the refracted path (Cycles' Principled layering).
- Lobe selection ∝ the luminance of each lobe's weight at ωo.
Normals: n (shading) and ng (geometric) are flipped to the side of ωo, so local +z faces ωo.

Implementation: every formula lives once, as a numba scalar function in native/kernels/ (bsdf.py
layers the lobes of fresnel.py, microfacet.py, diffuse.py; closure.py loops over them);
the vectorised functions and `Closure` methods here are thin wrappers over loops of those
functions (so the tests of this module exercise exactly the code the path kernel runs).
"""
from __future__ import annotations

import numpy as np

from . import albedo
from .image_io import luminance
from .kernels import closure as _KC
from .kernels import diffuse as _KD
from .kernels import materials as _KM
from .kernels.sched import run as _run
from .kernels.sheen import VELVET_SIGMA_MIN

ALPHA2_MIRROR = 5e-7
ON_MIN_ROUGHNESS = _KD.ON_MIN_ROUGHNESS
# Sampled lobe kinds (for bounce limits): none (absorbed), diffuse, glossy reflection, transmission.
KIND_NONE, KIND_DIFFUSE, KIND_GLOSSY, KIND_TRANSMISSION = 0, 1, 2, 3
FRESNEL_NONE, FRESNEL_DIELECTRIC, FRESNEL_CONDUCTOR = 0, 1, 2


def _ms_color(color, weight) -> np.ndarray:
    """F_ss (3,) of a Glossy or Glass lobe: its Multiscatter colour, else its weight, in [0, 1]."""
    c = weight if color is None else np.asarray(color, np.float64).reshape(3)
    return np.clip(np.nan_to_num(c, nan=0.0), 0.0, 1.0)


class MaterialTable:
    """The scene's materials as arrays (M rows)."""

    def __init__(self, materials):
        m = materials or []
        self.diffuse = np.array([x.diffuse for x in m], np.float64).reshape(-1, 3)
        self.glossy = np.array([x.glossy for x in m], np.float64).reshape(-1, 3)
        self.glossy_alpha = np.array([x.glossy_alpha for x in m], np.float64)
        self.glossy_fresnel = np.array([("NONE", "DIELECTRIC", "CONDUCTOR").index(x.glossy_fresnel) for x in m],
                                       np.int8)
        # Anisotropy (records.Material.glossy_aspect, glossy_rotation): aspect > 0, finite.
        asp = np.nan_to_num(np.array([float(x.glossy_aspect) for x in m], np.float64), nan=1.0, posinf=1.0)
        self.glossy_aspect = np.where(asp > 0, asp, 1.0)
        self.glossy_rotation = np.nan_to_num(np.array([float(x.glossy_rotation) for x in m], np.float64)) % 1.0
        self.glass = np.array([x.glass for x in m], np.float64).reshape(-1, 3)
        self.glass_reflect = np.array([x.glass if x.glass_reflect is None else x.glass_reflect for x in m],
                                      np.float64).reshape(-1, 3)        # (M, 3) records.Material.glass_reflect
        self.glass_alpha = np.array([x.glass_alpha for x in m], np.float64)
        self.ior = np.array([max(x.ior, 1e-3) for x in m], np.float64)
        self.emission = np.array([x.emission for x in m], np.float64).reshape(-1, 3)
        for a in (self.diffuse, self.glossy, self.glass, self.glass_reflect, self.emission):
            np.nan_to_num(a, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
            np.maximum(a, 0.0, out=a)
        # Oren–Nayar diffuse (native/kernels/diffuse.py, oren_nayar): roughness σ (M,) and the
        # multiple-scattering colour E_ms (M, 3) of albedo ρ = the diffuse colour clamped to 1.
        self.diffuse_roughness = np.clip(np.nan_to_num(np.array([float(x.diffuse_roughness) for x in m],
                                                                np.float64)), 0.0, 1.0)
        self.on_ms = np.zeros((len(m), 3))
        for i, sig in enumerate(self.diffuse_roughness):
            if sig >= ON_MIN_ROUGHNESS:
                a, b = _KD.oren_nayar(float(sig))
                e_avg = a * np.pi + (2.0 * np.pi - 5.6) / 3.0 * b          # ∫ 2μ E(μ) dμ
                rho = np.clip(self.diffuse[i], 0.0, 1.0)
                self.on_ms[i] = rho * rho * (e_avg / (1.0 - e_avg)) / (np.pi * (1.0 - rho * (1.0 - e_avg)))
        # F82-tint conductor Fresnel: F = Schlick(F0, μ) − b μ (1 − μ)⁶ with b set so that
        # F(1/7) = tint · Schlick(F0, 1/7) (Kutz et al. 2021, "Novel aspects of the Adobe Standard
        # Material"; Cycles' Principled metal): b = Schlick(F0, 1/7) (1 − tint) / ((1/7)(6/7)⁶).
        f0 = np.clip(self.glossy, 0.0, 1.0)
        tint = np.array([x.glossy_f82_tint for x in m], np.float64).reshape(-1, 3)
        tint = np.clip(np.nan_to_num(tint, nan=1.0), 0.0, 1.0)
        s82 = (6.0 / 7.0) ** 5
        self.f82_b = (f0 + (1.0 - f0) * s82) * (1.0 - tint) / ((1.0 / 7.0) * (6.0 / 7.0) ** 6)
        self.f82_b[self.glossy_fresnel != FRESNEL_CONDUCTOR] = 0.0
        # Multiscatter GGX (native/albedo.py): per material the compensation's E at the tables' μ
        # nodes for the glossy lobe (M, GGX_N) and the glass lobe entering and leaving
        # (M, 2, GLASS_N), and F_ms of each ((M, 3), (M, 2, 3)); single scattering has E = 1 (factor 1).
        self.glossy_E = np.ones((len(m), albedo.GGX_N))
        self.glossy_fms = np.ones((len(m), 3))
        self.glass_E = np.ones((len(m), 2, albedo.GLASS_N))
        self.glass_fms = np.ones((len(m), 2, 3))
        # Principled dielectric layer: directional albedo E(μo) of the specular layer per material,
        # (M, albedo.MU_STEPS); the diffuse beneath it is weighted by 1 − E(μo), as in Cycles.
        self.layer_albedo = np.zeros((len(m), albedo.MU_STEPS))
        for i, x in enumerate(m):
            g_ms = x.glossy_distribution == "MULTI_GGX" and luminance(self.glossy[i]) > 0
            if x.glossy_fresnel == "DIELECTRIC":
                self.layer_albedo[i] = albedo.layer_albedo_table(float(x.glossy_alpha), float(self.ior[i]), g_ms)
            if g_ms:
                self.glossy_E[i], e_avg = albedo.ggx_E_row(float(x.glossy_alpha))
                if x.glossy_fresnel == "DIELECTRIC":
                    fss = np.full(3, albedo.fresnel_average(float(self.ior[i])))
                elif x.glossy_fresnel == "CONDUCTOR":
                    fss = f0[i] + (1.0 - f0[i]) / 21.0 - self.f82_b[i] / 126.0     # ∫ 2μ F(μ) dμ
                else:
                    fss = _ms_color(x.glossy_ms_color, self.glossy[i])
                self.glossy_fms[i] = albedo.multiscatter_fms(fss, e_avg)
            if x.glass_distribution == "MULTI_GGX" and luminance(self.glass[i]) > 0:
                fss = _ms_color(x.glass_ms_color, self.glass[i])
                for k, eta in enumerate((self.ior[i], 1.0 / self.ior[i])):    # entering, leaving
                    self.glass_E[i, k], e_avg = albedo.glass_E_row(float(x.glass_alpha), float(eta))
                    self.glass_fms[i, k] = albedo.multiscatter_fms(fss, e_avg)
        # Clear coat: weight (M,), α (M,), IOR (M,), tint (M, 3), its albedo A (E + F_ms (1 − E))
        # at MU_STEPS μ nodes (M, S) (what the lobes beneath lose), its E row (M, GGX_N) and F_ms (M,).
        self.coat = np.clip(np.nan_to_num(np.array([float(x.coat) for x in m], np.float64)), 0.0, 1.0)
        self.coat_alpha = np.clip(np.nan_to_num(np.array([float(x.coat_alpha) for x in m], np.float64)), 0.0, 1.0)
        self.coat_ior = np.maximum(np.nan_to_num(np.array([float(x.coat_ior) for x in m], np.float64), nan=1.5), 1.0)
        self.coat_tint = np.maximum(np.nan_to_num(np.array([x.coat_tint for x in m], np.float64).reshape(-1, 3)), 0.0)
        self.coat_layer = np.zeros((len(m), albedo.MU_STEPS))
        self.coat_E = np.ones((len(m), albedo.GGX_N))
        self.coat_fms = np.ones(len(m))
        for i in np.nonzero(self.coat > 0)[0]:
            a, ior = float(self.coat_alpha[i]), float(self.coat_ior[i])
            self.coat_layer[i] = albedo.layer_albedo_table(a, ior, True)
            self.coat_E[i], e_avg = albedo.ggx_E_row(a)
            self.coat_fms[i] = albedo.multiscatter_fms(np.full(3, albedo.fresnel_average(ior)), e_avg)[0]
        # Sheen: colour (M, 3) and its (A, a, b) rows at the μ nodes for its roughness (M, 3, SHEEN_N).
        self.sheen = np.clip(np.nan_to_num(np.array([x.sheen for x in m], np.float64).reshape(-1, 3)), 0.0, None)
        self.sheen_roughness = np.clip(np.nan_to_num(np.array([float(x.sheen_roughness) for x in m], np.float64),
                                                     nan=0.5), 0.0, 1.0)
        self.sheen_layer = np.array([1.0 if x.sheen_layered else 0.0 for x in m], np.float64)
        # An Ashikhmin velvet's σ (M,) (0: microfiber) and its rows: its albedo E, then 1, 0.
        self.sheen_sigma = np.array([max(float(self.sheen_roughness[i]), VELVET_SIGMA_MIN)
                                     if x.sheen_distribution == "ASHIKHMIN" else 0.0 for i, x in enumerate(m)])
        self.sheen_ltc = np.zeros((len(m), 3, albedo.SHEEN_N))
        for i in np.nonzero(self.sheen.max(axis=1, initial=0.0) > 0)[0]:
            if self.sheen_sigma[i] > 0:
                self.sheen_ltc[i] = albedo.velvet_rows(float(self.sheen_roughness[i]))
            else:
                self.sheen_ltc[i] = albedo.sheen_rows(float(self.sheen_roughness[i]))
        # Holdout closure weight (M,) in [0, 1] (records.Material.holdout).
        self.holdout = np.clip(np.nan_to_num(np.array([float(x.holdout) for x in m], np.float64)), 0.0, 1.0)
        # Per material: does it have a non-specular (photon-gatherable) part, a specular part?
        self.has_diffuse = luminance(self.diffuse) > 0 if len(m) else np.zeros(0, bool)

    def packed(self) -> np.ndarray:
        """What the numba kernels read, as one flat float64 array: a header of M_NF + 1 offsets,
        then the columns of native/kernels/materials.COLUMNS (this table's attributes of those
        names, flattened). One array, as for the lights (native/kernels/lights.py explains why)."""
        fields = [np.asarray(getattr(self, name), np.float64).reshape(-1) for name, _, _ in _KM.COLUMNS]
        head = _KM.M_NF + 1
        offsets = head + np.concatenate([[0], np.cumsum([len(f) for f in fields])])
        return np.concatenate([offsets.astype(np.float64)] + fields)


class BSDFSample:
    """wi: (N, 3) world direction; weight: (N, 3) f |cos θi| / pdf (delta lobes: their weight /
    lobe probability); pdf: (N,) solid-angle pdf (delta: 0 and delta True); kind: (N,) int8."""
    __slots__ = ("wi", "weight", "pdf", "kind", "delta")

    def __init__(self, wi, weight, pdf, kind, delta):
        self.wi, self.weight, self.pdf, self.kind, self.delta = wi, weight, pdf, kind, delta


def _f64(a, shape_tail=()) -> np.ndarray:
    return np.ascontiguousarray(a, np.float64)


def _bcast(*arrays):
    """Broadcast to a common 1-D shape; C-contiguous float64 copies for the kernels."""
    b = np.broadcast_arrays(*[np.asarray(a, np.float64) for a in arrays])
    return [np.ascontiguousarray(x.reshape(-1)) for x in b], b[0].shape


# -- microfacet and Fresnel helpers (local coordinates: +z is the normal) --------------------------
# Thin wrappers over native/kernels/closure.py's loops (same names in microfacet.py, fresnel.py, one value at a time).

def fresnel_dielectric(cos_i: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """Unpolarised Fresnel reflectance for relative IOR eta = η_t / η_i; 1 under total reflection."""
    (c, e), shape = _bcast(cos_i, eta)
    out = np.empty(len(c))
    _run(_KC.fresnel_dielectric_n, len(c), c, e, out)
    return out.reshape(shape)


def ggx_D(hz: np.ndarray, a2: np.ndarray) -> np.ndarray:
    """GGX normal distribution of local half vectors with cosine hz."""
    (h, a), shape = _bcast(hz, a2)
    out = np.empty(len(h))
    _run(_KC.ggx_D_n, len(h), h, a, out)
    return out.reshape(shape)


def ggx_lambda(wz: np.ndarray, a2: np.ndarray) -> np.ndarray:
    """Smith Λ of a direction with local cosine wz."""
    (w, a), shape = _bcast(wz, a2)
    out = np.empty(len(w))
    _run(_KC.ggx_lambda_n, len(w), w, a, out)
    return out.reshape(shape)


def sample_vndf(wo: np.ndarray, alpha: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Visible-normal sample (N, 3) of GGX for local wo (N, 3) with wo.z > 0 (Heitz 2018, isotropic);
    alpha (N,), u (N, 2)."""
    wo = _f64(wo)
    out = np.empty((len(wo), 3))
    _run(_KC.sample_vndf_n, len(wo), wo, _f64(np.broadcast_to(alpha, (len(wo),))), _f64(u), out)
    return out


def reflect(wo: np.ndarray, h: np.ndarray) -> np.ndarray:
    """2 (wo·h) h − wo, rows of (N, 3)."""
    wo = _f64(wo)
    out = np.empty((len(wo), 3))
    _run(_KC.reflect_n, len(wo), wo, _f64(h), out)
    return out


def refract(wo: np.ndarray, h: np.ndarray, eta: np.ndarray):
    """Refract wo about h (wo·h > 0) with eta = η_t / η_i. Returns (wi (N, 3), valid (N,))."""
    wo = _f64(wo)
    out = np.empty((len(wo), 3))
    valid = np.empty(len(wo), bool)
    _run(_KC.refract_n, len(wo), wo, _f64(h), _f64(np.broadcast_to(eta, (len(wo),))), out, valid)
    return out, valid


def valid_specular_normal(ng: np.ndarray, wo: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Shading normals (N, 3) bent toward ng so that the mirror direction of wo stays above the
    geometric surface: reflect(wo, n')·ng ≥ t = min(0.9 (wo·ng), 0.01).

    n' = sin φ x + cos φ ng, x the unit tangent toward n; φ is the largest angle in [0, φ_n] that
    satisfies the bound (φ = 0, n' = ng, always does since reflect(wo, ng)·ng = wo·ng), found by
    bisection where the original n fails. Rows that pass keep n unchanged.
    """
    ng = _f64(ng)
    out = np.empty((len(ng), 3))
    _run(_KC.valid_specular_normal_n, len(ng), ng, _f64(wo), _f64(n), out)
    return out


# -- the closure ---------------------------------------------------------------------------------

# Per-point fields of a Closure: native/kernels/closure.STATE (name, width), the dtype of the flags
# and codes among them here (the kernels keep every column as float64).
_DTYPES = {"g_fres": np.int8, "g_mirror": np.bool_, "s_smooth": np.bool_, "c_mirror": np.bool_}
_STATE = tuple((name, w if w > 1 else 0, _DTYPES.get(name, np.float64)) for name, w in _KC.STATE)
_FLOAT_FIELDS = tuple(name for name, _, dt in _STATE if dt == np.float64)
_CONVERTED = tuple((name, int(sum(max(w, 1) for _, w in _KC.STATE[:i])))
                   for i, (name, w) in enumerate(_KC.STATE) if name in _DTYPES)   # (name, column), width 1


class Closure:
    """The BSDF at N hit points.

    mt: MaterialTable; mat: (N,) material indices; n, ng: (N, 3) shading and geometric normals;
    wo: (N, 3) unit direction toward the viewer (minus the incoming ray direction); tangent:
    (N, 3) the hits' tangents for anisotropic glossy lobes (kernels/bsdf.orient_lobes_at; None: none,
    every lobe isotropic); coat_normal: (N, 3) the coats' own normals, oriented like n
    (kernels/bsdf.setup_coat; None: n).

    Fields (all per point, rows of N): n, ng (N, 3) flipped to wo's side (n bent for specular
    lobes, bsdfs.valid_specular_normal; ng where n faces away from wo; the lobes that cannot
    reflect there black: kernels/shading_normal.closure_normals); t, b (N, 3) the frame;
    wo (the input), wo_l (N, 3) in the frame; entering (N,) bool; diffuse (N, 3) (× (1 − F_layer)),
    glossy, glass (N, 3); g_a2, s_a2 (N,) GGX α²; g_fres (N,) int8 FRESNEL_*; ior, eta (N,);
    g_mirror, s_smooth (N,) bool; F_layer (N,) the Principled layer's albedo at wo; p_d, p_g, p_s
    (N,) lobe selection probabilities; g_b (N, 3) the F82-tint b; g_ms, s_ms (N, 3) the glossy and
    glass lobes' Multiscatter GGX factors at wo (1: single scattering); d_a, d_b (N,), d_ms (N, 3)
    the Oren–Nayar terms (Lambert: 1/π, 0, 0); c_w, c_a2, c_ior, c_mirror, p_c (N,) the clear coat
    (its weight × Multiscatter factor, α², IOR, perfect mirror, selection probability); base_w
    (N, 3) what the coat and the sheen leave of the lobes beneath them at wo (1 without);
    sh_w (N, 3), sh_a, sh_b, sh_cx, sh_cy, p_sh (N,) the sheen (its colour × albedo at wo, its
    LTC, its frame's x axis, selection probability); g_ax, g_ay, g_tc, g_ts (N,) the glossy lobe's
    α along its tangent and bitangent, the tangent's (cos, sin) in the frame; c_n (N, 3) the coat's
    normal in the frame ((0, 0, 1): the closure's); d_ba2 (N,), d_ns (N, 3) the bump shadowing term
    of the diffuse-type lobes (kernels/shading_normal.bump_shadowing; −1: none, as here); d_n
    (N, 3) the diffuse lobe's normal in the frame (the unbent n where n is bent; (0, 0, 1)). eval/sample
    read these fields, so a caller may change the selection probabilities (FTV's specular part) or
    take a subset of rows.
    """

    def __init__(self, mt: MaterialTable, mat: np.ndarray, n: np.ndarray, ng: np.ndarray, wo: np.ndarray,
                 tangent: np.ndarray = None, coat_normal: np.ndarray = None):
        mat = np.asarray(mat).astype(np.int64, copy=True).reshape(-1)
        N = len(mat)
        M = len(mt.ior)
        if N and (mat.min() < -M or mat.max() >= M):
            raise IndexError(f"material index out of range for {M} materials")
        mat[mat < 0] += M                                             # numpy's negative indexing
        self.N = N
        self.wo = wo
        # The kernel fills one (N, STATE_WIDTH) float64 state; the fields are its columns (the flag
        # and code fields converted to their dtypes).
        S = np.empty((N, _KC.STATE_WIDTH))
        self.entering = np.empty(N, bool)                             # wo on the front of the surface
        self.F_layer = np.empty(N)
        if N:
            extra = np.zeros((N, 6))                                  # tangent, coat normal (0: none)
            if tangent is not None:
                extra[:, :3] = tangent
            if coat_normal is not None:
                extra[:, 3:] = coat_normal
            _run(_KC.closure_setup, N, mat, _f64(n), _f64(ng), _f64(wo), extra, mt.packed(), S, self.entering,
                 self.F_layer)
        o = 0
        for name, w, dt in _STATE:
            a = S[:, o:o + w] if w else S[:, o]
            setattr(self, name, a if dt == np.float64 else a.astype(dt))
            o += max(w, 1)
        # S itself serves as the state while every float64 field is still its own column (edits in
        # place included); only the converted fields are written back (_state).
        self._S = S
        self._views = tuple(getattr(self, name) for name, _, dt in _STATE if dt == np.float64)

    def _state(self) -> np.ndarray:
        """The per-point fields as the kernels' state: one C-contiguous (N, STATE_WIDTH) float64
        array, columns in the order of _STATE (built from the fields, which a caller may replace)."""
        if all(getattr(self, name) is v for name, v in zip(_FLOAT_FIELDS, self._views)):
            S = self._S
            for name, o in _CONVERTED:
                S[:, o] = getattr(self, name)
            return S
        S = np.empty((self.N, _KC.STATE_WIDTH))
        o = 0
        for name, w, _ in _STATE:
            if w:
                S[:, o:o + w] = getattr(self, name)
            else:
                S[:, o] = getattr(self, name)
            o += max(w, 1)
        return S

    # -- evaluation ----------------------------------------------------------------------------
    def eval_local(self, wi_l: np.ndarray):
        """f (N, 3) and pdf (N,) of the non-delta lobes for local wi (N, 3)."""
        f = np.empty((self.N, 3))
        pdf = np.empty(self.N)
        if self.N:
            _run(_KC.closure_eval, self.N, self._state(), _f64(wi_l), False, f, pdf)
        return f, pdf

    def eval(self, wi: np.ndarray):
        """f (N, 3) and pdf (N,) for world directions wi (N, 3) (delta lobes contribute 0).

        Light leaking through the geometric surface (reflection on the other side of ng than of
        n) and non-finite input give 0."""
        f = np.empty((self.N, 3))
        pdf = np.empty(self.N)
        if self.N:
            _run(_KC.closure_eval, self.N, self._state(), _f64(wi), True, f, pdf)
        return f, pdf

    # -- sampling ------------------------------------------------------------------------------
    def sample(self, u_lobe: np.ndarray, u2: np.ndarray) -> BSDFSample:
        """Choose a lobe by u_lobe (N,), then a direction by u2 (N, 2).

        Samples that land on the wrong side of ng or n for their event (reflection below, refraction
        above), or with non-finite values, die (kind KIND_NONE, weight and pdf 0); so the density
        of the surviving samples is exactly eval()'s pdf."""
        N = self.N
        wi = np.empty((N, 3))
        weight = np.empty((N, 3))
        pdf = np.empty(N)
        kind = np.empty(N, np.int8)
        delta = np.empty(N, bool)
        if N:
            _run(_KC.closure_sample, N, self._state(), _f64(u_lobe).reshape(-1), _f64(u2).reshape(N, 2), wi, weight,
                 pdf, kind, delta)
        return BSDFSample(wi, weight, pdf, kind, delta)
