"""χ² goodness-of-fit of a direction sampler against its pdf on the unit sphere.

The method of pbrt-v4 (src/pbrt/bsdfs_test.cpp) and Mitsuba 3 (mitsuba.chi2):

1. Bin the sampled directions in (cos θ, φ) of a chosen frame: `cos_edges` (ascending, −1 … 1)
   × `n_phi` equal φ bins. dω = d(cos θ) dφ, so a bin is a rectangle in (cos θ, φ).
2. Expected counts: N × ∫_bin pdf dω by the midpoint rule on k × k sub-cells per bin. Bins are
   refined adaptively (k → 2k, up to `k_max`) until the k and 2k results differ by less than
   `int_tol` standard deviations of that bin's count (σ = √expected), so quadrature error
   cannot move χ² by more than ~int_tol² per bin; pdfs with edges (area lights, the horizon)
   are thereby integrated to the statistical resolution of the test; bins an edge of the
   support runs through (or may run through) start finer (`k_edge`). The last two levels are
   Richardson-extrapolated (midpoint error ∝ k⁻²), so that a small error of the same sign in
   thousands of smooth bins does not add up in ∫ pdf dω (which step 3 tests to ~1e-5).
3. One more cell holds the samples that found no direction (absorbed, delta, below the
   horizon, ...): observed N − Σ binned, expected N (1 − ∫ pdf dω). So the test also checks that
   ∫ pdf dω over the sphere equals 1 minus the fraction of samples without a density.
4. Cells with expected count < 5 are pooled (sorted by expected count, pooled until the pool
   holds ≥ 5, exactly as pbrt-v4's Chi2Test); a pool with expected 0 and observed > 0 fails.
5. p-value from the χ² distribution with (cells − 1) degrees of freedom; a test passes when
   p ≥ α_Šidák = 1 − (1 − α)^(1/m) for m tests in a suite (`sidak`).

Samples must come from fixed seeds (numpy default_rng(seed)), so each test is deterministic.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy import stats

ALPHA = 0.01          # suite-wide significance level
MIN_EXPECTED = 5.0    # pool cells below this expected count


def sidak(m: int, alpha: float = ALPHA) -> float:
    """Per-test significance so that m independent tests together reject with probability α."""
    return 1.0 - (1.0 - alpha) ** (1.0 / max(int(m), 1))


def make_frame(axis, hint=None):
    """Orthonormal (t, b, n) (each (3,)) with n = axis/|axis|, t × b = n."""
    n = np.asarray(axis, np.float64)
    n = n / np.linalg.norm(n)
    h = np.asarray(hint if hint is not None else ([1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0]), float)
    t = h - n * (h @ n)
    t /= np.linalg.norm(t)
    b = np.cross(n, t)
    return t, b, n


def cos_edges_uniform(n_theta: int) -> np.ndarray:
    """(n_theta + 1,) bin edges uniform in cos θ over the whole sphere."""
    return np.linspace(-1.0, 1.0, n_theta + 1)


def cos_edges_theta(n_theta: int, theta_max: float = np.pi) -> np.ndarray:
    """Edges uniform in θ on [0, theta_max] (finer near the pole, for peaky pdfs), plus one
    bin [−1, cos theta_max] for the rest of the sphere when theta_max < π. Ascending (n,)."""
    c = np.cos(np.linspace(theta_max, 0.0, n_theta + 1))
    c[-1] = 1.0
    if theta_max < np.pi - 1e-12:
        c = np.concatenate([[-1.0], c])
    else:
        c[0] = -1.0
    return c


def chunked(fn, size: int):
    """Wrap fn, which only accepts exactly `size` directions (a Closure built for `size` rows),
    as a pdf of any number M of directions (M, 3) -> (M,): pads the last chunk."""
    def pdf(d):
        out = np.empty(len(d))
        for s in range(0, len(d), size):
            part = d[s:s + size]
            k = len(part)
            if k < size:
                part = np.concatenate([part, np.tile([0.0, 0.0, 1.0], (size - k, 1))])
            out[s:s + k] = fn(part)[:k]
        return out
    return pdf


def _directions(frame, cos_t, phi):
    """(M, 3) world directions of local (cos θ, φ) (each (M,)): (sin θ cos φ, sin θ sin φ, cos θ) @ (t, b, n)."""
    s = np.sqrt(np.maximum(0.0, 1.0 - cos_t * cos_t))
    local = np.empty((len(cos_t), 3))
    np.multiply(s, np.cos(phi), out=local[:, 0])
    np.multiply(s, np.sin(phi), out=local[:, 1])
    local[:, 2] = cos_t
    return local @ np.stack(frame)


def _bin_integrals(pdf, frame, c_lo, c_hi, p_lo, p_hi, k, max_points=1 << 20):
    """∫ pdf dω over the bins [c_lo, c_hi] × [p_lo, p_hi] (each (B,)), midpoint rule, k × k.
    Returns the integrals (B,) and whether each bin's sub-samples vary by more than half their
    largest value (B,) bool: an edge of the pdf (or a steep peak) may run through it."""
    B = len(c_lo)
    out = np.zeros(B)
    mixed = np.zeros(B, bool)
    g = (np.arange(k) + 0.5) / k                                      # (k,) sub-cell centres
    per = max(1, max_points // (k * k))
    for s in range(0, B, per):
        e = min(B, s + per)
        cl, ch, pl, ph = c_lo[s:e], c_hi[s:e], p_lo[s:e], p_hi[s:e]
        ct = (cl[:, None, None] + (ch - cl)[:, None, None] * g[None, :, None]) * np.ones((1, 1, k))
        ph_ = (pl[:, None, None] + (ph - pl)[:, None, None] * g[None, None, :]) * np.ones((1, k, 1))
        v = pdf(_directions(frame, ct.ravel(), ph_.ravel()))
        v = np.where(np.isfinite(v), v, np.nan).reshape(e - s, k * k)   # a non-finite pdf poisons its bin
        out[s:e] = v.mean(axis=1) * (ch - cl) * (ph - pl)
        # A jump (≥ half the bin's largest value) between sub-samples: an edge of the support or of
        # one emitter over a background, or a steep peak.
        vmax, vmin = np.nanmax(np.abs(v), axis=1), np.nanmin(np.abs(v), axis=1)
        mixed[s:e] = vmax - vmin > 0.5 * vmax
    return out, mixed


def integrate_bins(pdf, frame, cos_edges, n_phi, n_samples, k0=4, k_max=256, int_tol=0.1, k_edge=32):
    """Expected probability (n_theta, n_phi) of every bin, and the worst remaining quadrature
    error in units of σ (see the module docstring, step 2).

    Bins are refined (k → 2k) while the k and 2k estimates differ by more than int_tol σ. Bins
    with a jump between sub-samples (an edge of the support, or of one emitter over another's
    density) and their 8 neighbours (a thin sliver of support can fall between all sub-samples
    of both coarse grids), start at k_edge instead: the coarse estimates cannot see their error.
    Returns p (n_theta, n_phi), and the unresolved errors q (in σ of their bins) of the bins
    still not converged at k_max."""
    ce = np.asarray(cos_edges, np.float64)
    nt = len(ce) - 1
    pe = np.linspace(0.0, 2 * np.pi, n_phi + 1)
    I, J = np.meshgrid(np.arange(nt), np.arange(n_phi), indexing="ij")
    I, J = I.ravel(), J.ravel()
    c_lo, c_hi, p_lo, p_hi = ce[I], ce[I + 1], pe[J], pe[J + 1]
    a, mixed_a = _bin_integrals(pdf, frame, c_lo, c_hi, p_lo, p_hi, k0)
    b, mixed_b = _bin_integrals(pdf, frame, c_lo, c_hi, p_lo, p_hi, 2 * k0)
    k = np.full(len(I), 2 * k0)
    # Edge bins and the empty neighbours (8-neighbourhood, φ wraps around) of non-empty bins.
    nonempty = ((a != 0) | (b != 0)).reshape(nt, n_phi)
    jump = (mixed_a | mixed_b).reshape(nt, n_phi)
    def dilate(m):
        """Bins with m true in their 8-neighbourhood (φ wraps around, θ does not)."""
        out = np.zeros_like(m)
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                sh = np.roll(m, dj, axis=1)
                if di > 0:
                    sh = np.vstack([np.zeros((1, n_phi), bool), sh[:-1]])
                elif di < 0:
                    sh = np.vstack([sh[1:], np.zeros((1, n_phi), bool)])
                out |= sh
        return out
    # Jump bins, their neighbours, and empty bins next to non-empty ones.
    edge = np.nonzero((dilate(jump) | (dilate(nonempty) & ~nonempty)).ravel())[0]
    if len(edge) and k_edge > 2 * k0:
        a[edge], _ = _bin_integrals(pdf, frame, c_lo[edge], c_hi[edge], p_lo[edge], p_hi[edge], k_edge // 2)
        b[edge], _ = _bin_integrals(pdf, frame, c_lo[edge], c_hi[edge], p_lo[edge], p_hi[edge], k_edge)
        k[edge] = k_edge
    while True:
        sigma = np.sqrt(np.maximum(n_samples * b, 1.0))
        err = np.abs(b - a) * n_samples / sigma
        bad = err > int_tol
        stuck = bad & (2 * k > k_max)
        todo = np.nonzero(bad & ~stuck)[0]
        if len(todo) == 0:
            break
        for kk in np.unique(k[todo]):
            t = todo[k[todo] == kk]
            a[t] = b[t]
            b[t], _ = _bin_integrals(pdf, frame, c_lo[t], c_hi[t], p_lo[t], p_hi[t], 2 * kk)
            k[t] = 2 * kk
    # Richardson extrapolation of the midpoint rule (error ∝ 1/k² on smooth bins): removes the
    # error that is systematic over many bins (same sign everywhere), which the per-bin criterion
    # alone would let add up in ∫ pdf dω. On bins with edges the correction is below int_tol σ.
    return (b + (b - a) / 3.0).reshape(nt, n_phi), err[stuck]


def histogram(dirs, frame, cos_edges, n_phi):
    """Counts (n_theta, n_phi) of unit directions dirs (M, 3) in the bins of `frame`."""
    t, b, n = frame
    ct = np.clip(dirs @ n, -1.0, 1.0)
    phi = np.mod(np.arctan2(dirs @ b, dirs @ t), 2 * np.pi)
    nt = len(cos_edges) - 1
    i = np.clip(np.searchsorted(cos_edges, ct, side="right") - 1, 0, nt - 1)
    j = np.clip((phi / (2 * np.pi) * n_phi).astype(np.int64), 0, n_phi - 1)
    return np.bincount(i * n_phi + j, minlength=nt * n_phi).reshape(nt, n_phi).astype(np.float64)


def chi2_pvalue(observed, expected, min_expected=MIN_EXPECTED):
    """χ² statistic, degrees of freedom and p-value of observed vs expected counts (flat arrays),
    pooling cells with expected count < min_expected (pbrt-v4's Chi2Test)."""
    obs = np.asarray(observed, np.float64).ravel()
    exp = np.asarray(expected, np.float64).ravel()
    order = np.argsort(exp, kind="stable")
    obs, exp = obs[order], exp[order]
    chsq, dof = 0.0, 0
    pool_o = pool_e = 0.0
    # Cells below the threshold, then more cells (smallest first) until the pool reaches it.
    low = exp < min_expected
    n_low = int(low.sum())
    pool_o, pool_e = obs[:n_low].sum(), exp[:n_low].sum()
    i = n_low
    while 0 < pool_e < min_expected and i < len(exp):
        pool_o += obs[i]
        pool_e += exp[i]
        i += 1
    rest_o, rest_e = obs[i:], exp[i:]
    chsq = float(np.sum((rest_o - rest_e) ** 2 / rest_e))
    dof = len(rest_e)
    if pool_e > 0 or pool_o > 0:
        if pool_e <= 0:
            return np.inf, max(dof, 1), 0.0
        chsq += (pool_o - pool_e) ** 2 / pool_e
        dof += 1
    dof -= 1
    if dof < 1:
        return chsq, dof, 1.0
    return chsq, dof, float(stats.chi2.sf(chsq, dof))


@dataclasses.dataclass
class Chi2Result:
    pvalue: float
    chi2: float
    dof: int
    integral: float          # ∫ pdf dω over the sphere (from the bins)
    binned_fraction: float   # fraction of the N samples that gave a binned direction
    n_samples: int
    quadrature_error: float  # Σ q² of the unresolved quadrature errors q (in σ of their bins; 0: none)
    observed: np.ndarray     # (n_theta, n_phi)
    expected: np.ndarray     # (n_theta, n_phi)

    def quadrature_ok(self) -> bool:
        """Unresolved quadrature errors q_i (σ units) move χ² by about Σq² ± 2√Σq² (the cross term
        with the cells' N(0, 1) deviations): require that to stay below a tenth of χ²'s own
        standard deviation √(2 dof)."""
        q2 = self.quadrature_error
        return q2 + 2 * np.sqrt(q2) <= 0.1 * np.sqrt(2 * max(self.dof, 1))

    def describe(self) -> str:
        o, e = self.observed, self.expected
        z = (o - e) / np.sqrt(np.maximum(e, 1.0))
        i, j = np.unravel_index(np.argmax(np.abs(z)), z.shape)
        return (f"p={self.pvalue:.3g} chi2={self.chi2:.1f} dof={self.dof} ∫pdf={self.integral:.5f} "
                f"binned={self.binned_fraction:.5f} unresolved Σq²={self.quadrature_error:.3g} "
                f"worst cell ({i},{j}): obs {o[i, j]:.0f} exp {e[i, j]:.1f}")


def chi2_directions(dirs, n_samples, pdf, frame, cos_edges, n_phi, **integrate_kw) -> Chi2Result:
    """χ² test of sampled unit directions dirs (M, 3) — the M ≤ n_samples samples that have a
    density — against pdf ((K, 3) -> (K,), solid-angle density over those samples' directions,
    normalised to the n_samples draws). See the module docstring."""
    dirs = np.asarray(dirs, np.float64)
    cos_edges = np.asarray(cos_edges, np.float64)
    expected_p, q = integrate_bins(pdf, frame, cos_edges, n_phi, n_samples, **integrate_kw)
    quad = float(np.sum(q * q))
    observed = histogram(dirs, frame, cos_edges, n_phi)
    expected = expected_p * n_samples
    integral = float(expected_p.sum())
    rest_o = n_samples - len(dirs)
    rest_e = max(n_samples * (1.0 - integral), 0.0)
    if not np.isfinite(expected).all():
        return Chi2Result(0.0, np.inf, 0, integral, len(dirs) / n_samples, n_samples, quad, observed, expected)
    chsq, dof, p = chi2_pvalue(np.append(observed.ravel(), rest_o), np.append(expected.ravel(), rest_e))
    return Chi2Result(p, chsq, dof, integral, len(dirs) / n_samples, n_samples, quad, observed, expected)
