"""Directional albedos of GGX lobes: the Principled layer weight and Multiscatter GGX's tables.

1. The Principled dielectric layer. Cycles' Principled BSDF weights its diffuse base by 1 − A(μo),
   A the albedo estimate of the dielectric specular layer above it. The layer's true directional
   albedo is

       E_F(μo) = ∫ F(ωo·h) D(h) G2(ωo, ωi) / (4 μo μi) μi dωi = E_{h ~ VNDF(ωo)} [ F(ωo·h) G2 / G1(ωo) ]

   (the VNDF form follows from pdf(ωi) = G1 D (ωo·h) / (4 μo (ωo·h))). Cycles' estimate is not
   E_F but the lobe-averaged Fresnel A = E_F / E_1, E_1 the same lobe's albedo with F = 1.
   Measured with Cycles 4.5 (roughness 0.3, IOR 1.5, white world, max bounces 0): at μo = 0.15,
   0.3, 0.5, 0.8 Cycles' lobe albedo is 0.2884, 0.1759, 0.0868, 0.0443 (our E_F: 0.2887, 0.1764,
   0.0870, 0.0444) and its diffuse loses 0.324, 0.186, 0.0892, 0.0448 (our A: see
   tests/test_albedo.py). We integrate A per material (`dielectric_albedo_table`) and look it up
   by linear interpolation in μo. Cycles reads A from a coarser table (16 nodes per axis): at
   roughness 0.8 its A is up to 4 % (4e-3) above ours at grazing angles. With Multiscatter GGX the layer's closure weight carries the
   compensation's E(μo) (1 + F_ms (1 − E)/E) (below), and so does the albedo the diffuse loses:
   A (E + F_ms (1 − E)) (`layer_albedo_table`).

2. Multiscatter GGX (Blender's default distribution) as Cycles 4.x implements it
   (kernel/closure/bsdf_microfacet.h, microfacet_ggx_preserve_energy): the single-scattering lobe
   times a per-channel factor that depends on ωo only, after Kulla and Conty 2017 ("Revisiting
   Physically Based Shading at Imageworks", appendix, one F_ss cancelled against the lobe's own
   Fresnel):

       f_ms = f_ss · (1 + F_ms (1 − E(μo)) / E(μo)),   F_ms = F_ss E_avg / (1 − F_ss (1 − E_avg))

   E(μo) the lobe's directional albedo with white Fresnel, E_avg = ∫ 2 μ E(μ) dμ, F_ss the lobe's
   cosine-averaged Fresnel colour (`fresnel_average` and native/bsdfs.MaterialTable). Sampling and
   pdf are the single-scattering lobe's; the factor is a weight. F_ss = 1 gives 1/E: a white lobe
   reflects (or, for glass, reflects and transmits) all the light at every roughness.
   The tables (`ggx_tables`) use Cycles' parameterisation (so that their linear interpolation
   errs where Cycles' does), with values we integrate (`native/kernels/albedo.py`):
       ggx_E      (32, 32) float64 [μ node y, roughness node x]: reflection lobe, F = 1
       ggx_Eavg   (32,)    float64 [roughness node x]
       glass_E    (2, 16, 16, 16) float64 [table t, z node, μ node y, roughness node x]: glass
                  lobe (reflection + refraction, white tint); t = 0 for relative IOR η > 1, t = 1
                  for η < 1 (looked up at 1/η)
       glass_Eavg (2, 16, 16) float64 [t, z node, roughness node x]
   Node k of n sits at k/(n − 1): roughness √α (clamped to ≥ 1e-4), μ (≥ 1e-4), and
   z = √|(η − 1)/(η + 1)| (clamped to [1e-4, 0.99]; η = (1 + z²)/(1 − z²)). Values are clamped to
   [0, 1]. They are committed in native/data/ggx_albedo.npz (made by `make_ggx_tables`: 10946
   visible normals per entry, native/kernels/albedo.py, and a 32-point Gauss–Legendre rule in μ
   for the averages; about 3 minutes on 2 cores).
"""
from __future__ import annotations

import functools
import os

import numpy as np

from .kernels import albedo as _K

MU_STEPS = 48            # Principled layer table resolution in μo (nodes at μ = k/(K−1))
LAYER_POINTS = 2584      # visible normals (a Fibonacci lattice) per μo of the layer table
GGX_N, GLASS_N = 32, 16  # Multiscatter table resolution per axis (as Cycles')
TABLE_POINTS = 10946     # visible normals (a Fibonacci lattice) per Multiscatter table entry
TABLES_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "ggx_albedo.npz")
_tables = None


def _lobe_fresnel(alpha: float, mu: np.ndarray, ior: float) -> np.ndarray:
    """A = E_F / E_1 at each μ (the lobe-averaged Fresnel) of GGX α, relative IOR `ior`."""
    out = np.empty(len(mu))
    for i, m in enumerate(mu):
        e1, ef = _K.ggx_reflection_albedo(float(alpha), float(m), float(ior), LAYER_POINTS)
        out[i] = ef / max(e1, 1e-12)
    return out


def dielectric_albedo_table(alpha: float, ior: float) -> np.ndarray:
    """(MU_STEPS,) A(μo) at μo = linspace(0, 1) for GGX α and relative IOR `ior` (outside → inside).

    A pure function of (α, ior), kept per pair: every render (and every viewport restart) builds
    its material table."""
    return _layer_table(float(alpha), float(ior)).copy()


@functools.lru_cache(maxsize=1024)
def _layer_table(alpha: float, ior: float) -> np.ndarray:
    return _lobe_fresnel(alpha, np.linspace(0.0, 1.0, MU_STEPS), ior)


def lookup(table: np.ndarray, mu: np.ndarray) -> np.ndarray:
    """A at μ (N,) in [0, 1] by linear interpolation in a (MU_STEPS,) table (nodes at μ = k/(K−1))."""
    return np.interp(np.clip(mu, 0.0, 1.0), np.linspace(0.0, 1.0, len(table)), table)


# -- Multiscatter GGX -----------------------------------------------------------------------------

def _nodes(n: int, lo: float = 1e-4, hi: float = 1.0) -> np.ndarray:
    return np.clip(np.arange(n) / (n - 1), lo, hi)


def ior_from_z(z: np.ndarray) -> np.ndarray:
    """Relative IOR η ≥ 1 of the glass tables' z = √((η − 1)/(η + 1)): F0 = z⁴ (Cycles' choice)."""
    s = np.sqrt(np.minimum(np.asarray(z, np.float64) ** 4, 0.99))
    return (1.0 + s) / (1.0 - s)


@functools.lru_cache(maxsize=None)
def _gauss_legendre01(n: int) -> tuple:
    """Gauss–Legendre nodes and weights on [0, 1], n of each (as Python floats: computed once per n,
    since every material's export asks for them)."""
    x, w = np.polynomial.legendre.leggauss(n)
    return tuple(zip((0.5 * (x + 1.0)).tolist(), (0.5 * w).tolist()))


def _average(e_of_mu, n_mu: int = 32) -> np.ndarray:
    """∫₀¹ 2 μ E(μ) dμ by Gauss–Legendre; e_of_mu(μ) returns an array per μ node."""
    return sum(wi * 2.0 * m * e_of_mu(m) for m, wi in _gauss_legendre01(n_mu))


def make_ggx_tables(points: int = TABLE_POINTS, n_ggx: int = GGX_N, n_glass: int = GLASS_N) -> dict:
    """Integrate the Multiscatter tables (see the module docstring; a few seconds at the defaults)."""
    rough = _nodes(n_ggx)
    E = np.empty((n_ggx, n_ggx))
    _K.ggx_reflection_table(rough, _nodes(n_ggx), points, E)

    def e_row(m):
        out = np.empty((1, n_ggx))
        _K.ggx_reflection_table(rough, np.array([m]), points, out)
        return out[0]
    Eavg = _average(e_row)
    rg = _nodes(n_glass)
    etas = ior_from_z(_nodes(n_glass, 1e-4, 0.99))
    gE = np.empty((2, n_glass, n_glass, n_glass))
    gA = np.empty((2, n_glass, n_glass))
    for t, eta in enumerate((etas, 1.0 / etas)):
        _K.ggx_glass_table(rg, _nodes(n_glass), eta, points, gE[t])

        def g_row(m, eta=eta):
            out = np.empty((len(eta), 1, n_glass))
            _K.ggx_glass_table(rg, np.array([m]), eta, points, out)
            return out[:, 0]
        gA[t] = _average(g_row)
    c = lambda a: np.clip(a, 0.0, 1.0)  # noqa: E731
    return {"ggx_E": c(E), "ggx_Eavg": c(Eavg), "glass_E": c(gE), "glass_Eavg": c(gA)}


def ggx_tables() -> dict:
    """The committed Multiscatter tables (native/data/ggx_albedo.npz), loaded once."""
    global _tables
    if _tables is None:
        with np.load(TABLES_PATH) as f:
            _tables = {k: np.asarray(f[k], np.float64) for k in f.files}
    return _tables


def _lerp_axis(table: np.ndarray, x: float, axis: int) -> np.ndarray:
    """Linear interpolation of `table` along `axis` at x ∈ [0, 1] (nodes at k/(n − 1))."""
    n = table.shape[axis]
    t = min(max(float(x), 0.0), 1.0) * (n - 1)
    i = min(int(t), n - 1)
    i1 = min(i + 1, n - 1)
    f = t - i
    return np.take(table, i, axis) * (1 - f) + np.take(table, i1, axis) * f


def ggx_E_row(alpha: float):
    """(E at the GGX_N μ nodes (GGX_N,), E_avg) of a reflection lobe of GGX α, interpolated in
    roughness √α as Cycles' lookup_table_read_2D does (linear in μ between the rows' nodes)."""
    t = ggx_tables()
    r = np.sqrt(max(alpha, 0.0))
    return _lerp_axis(t["ggx_E"], r, 1), float(_lerp_axis(t["ggx_Eavg"], r, 0))


def glass_E_row(alpha: float, eta: float):
    """(E at the GLASS_N μ nodes (GLASS_N,), E_avg) of a glass lobe of GGX α and relative IOR eta."""
    t = ggx_tables()
    k = 0 if eta >= 1.0 else 1
    e = eta if eta >= 1.0 else 1.0 / max(eta, 1e-6)
    z = np.sqrt(abs((e - 1.0) / (e + 1.0)))
    r = np.sqrt(max(alpha, 0.0))
    rows = _lerp_axis(t["glass_E"][k], z, 0)                      # (μ, rough)
    return _lerp_axis(rows, r, 1), float(_lerp_axis(_lerp_axis(t["glass_Eavg"][k], z, 0), r, 0))


@functools.lru_cache(maxsize=1024)
def fresnel_average(ior: float, n: int = 64) -> float:
    """F_ss = ∫₀¹ 2 μ F(μ) dμ of the dielectric Fresnel at relative IOR `ior` (Gauss–Legendre; a
    pure function of (ior, n), kept per pair as dielectric_albedo_table is)."""
    from .kernels.fresnel import fresnel_dielectric
    return float(_average(lambda m: np.array(fresnel_dielectric(m, ior)), n))


def multiscatter_fms(fss: np.ndarray, e_avg: float) -> np.ndarray:
    """F_ms (3,) of a lobe with cosine-averaged Fresnel colour F_ss (3,) in [0, 1]: exactly 1 where
    F_ss = 1 (the white lobe's factor is then 1/E)."""
    fss = np.clip(np.asarray(fss, np.float64), 0.0, 1.0)
    fms = fss * e_avg / np.maximum(1.0 - fss * (1.0 - e_avg), 1e-12)
    return np.where(fss == 1.0, 1.0, fms)


def layer_albedo_table(alpha: float, ior: float, multiscatter: bool) -> np.ndarray:
    """(MU_STEPS,) the albedo the Principled diffuse loses under its dielectric layer: A(μo), times
    E(μo) + F_ms (1 − E(μo)) with Multiscatter GGX (the compensation in the layer's weight)."""
    a = dielectric_albedo_table(alpha, ior)
    if not multiscatter:
        return a
    row, e_avg = ggx_E_row(alpha)
    e = np.interp(np.linspace(0.0, 1.0, MU_STEPS), np.linspace(0.0, 1.0, len(row)), row)
    fms = float(multiscatter_fms(np.full(3, fresnel_average(ior)), e_avg)[0])
    return a * (e + fms * (1.0 - e))


# -- sheen ----------------------------------------------------------------------------------------
# Cycles' sheen (native/kernels/sheen.py): A (albedo), a, b of its linearly transformed cosine on a
# SHEEN_N × SHEEN_N grid of (roughness, μo) nodes k/(SHEEN_N − 1), read bilinearly, roughness
# clamped to [1e-3, 1] (as Cycles). Measured from Cycles' renders by tools/measure_sheen_ltc.py.
SHEEN_N = 32
SHEEN_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "sheen_ltc.npz")
_npz_tables = {}


def _npz_table(path: str, key: str) -> np.ndarray:
    """Array `key` of the .npz at path as float64, read once per process."""
    if key not in _npz_tables:
        with np.load(path) as z:
            _npz_tables[key] = np.asarray(z[key], np.float64)
    return _npz_tables[key]


def sheen_table() -> np.ndarray:
    """(3, SHEEN_N, SHEEN_N) float64: (A, a, b) × roughness node × μo node."""
    return _npz_table(SHEEN_PATH, "sheen_ltc")


def sheen_rows(roughness: float) -> np.ndarray:
    """(3, SHEEN_N): (A, a, b) at the μo nodes for one roughness (linear in roughness, as Cycles)."""
    r = min(max(float(roughness), 1e-3), 1.0) if roughness == roughness else 1e-3
    return _lerp_axis(sheen_table(), r, 1)


# Cycles' Ashikhmin velvet (native/kernels/sheen.py): its directional albedo E on the same grid
# (roughness node i/(SHEEN_N − 1), σ = max(r, 0.01), × μo node), by tools/measure_velvet_albedo.py;
# a material row holds (E, 1, 0) where a microfiber holds (A, a, b).
VELVET_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "velvet_albedo.npz")


def velvet_table() -> np.ndarray:
    """(SHEEN_N, SHEEN_N) float64: the velvet's E × roughness node × μo node."""
    return _npz_table(VELVET_PATH, "velvet_E")


def velvet_rows(roughness: float) -> np.ndarray:
    """(3, SHEEN_N): the velvet's (E, 1, 0) at the μo nodes for one roughness (linear in it)."""
    r = min(max(float(roughness), 0.0), 1.0) if roughness == roughness else 0.0
    out = np.zeros((3, SHEEN_N))
    out[0] = _lerp_axis(velvet_table(), r, 0)
    out[1] = 1.0
    return out


def sheen_hit_tables() -> np.ndarray:
    """(4, SHEEN_N, SHEEN_N) float64: the microfiber's A, a, b and the velvet's E over (roughness,
    μo) nodes, for a sheen whose roughness is per hit (kernels/sheen.sheen_table_at)."""
    return np.ascontiguousarray(np.concatenate([sheen_table(), velvet_table()[None]]), np.float64)
