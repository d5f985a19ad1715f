"""Photon emission guided toward the remapping vertices (ftv_photon_emission = GUIDED).

A photon is a function of its emission uniforms u = (u_sel, u_pos (2), u_dir (2)) in [0, 1)^5
(kernels/photons.emit: the light chosen by u_sel, then its sample_le). The guide partitions that
unit cube into C cells (`bins` per uniform) and learns, for each cell c, the flux the photons
emitted from it deposited near the remapping vertices,

    I_c ≈ ∫_c f(u) du,   f(u) = luminance of the deposits of photon u within a voxel of a vertex,

estimated without bias from every pass so far whatever the emission of those passes was: a
deposit's power already carries its photon's 1 / p(u) (below), so Σ f / N_emitted per cell is an
unbiased estimate of I_c. The learned distribution P(c) is half I_c / Σ I and half the product
of its five marginals (each uniform's own histogram: far more photons per bin than per cell, so
it is usable after a pass or two; the joint part is sharper once the passes add up). Later
passes emit from the mixture (defensive sampling, Hesterberg 1995)

    p(u) = eps + (1 − eps) · C · P(c(u)),

drawing a cell from the learned distribution with probability 1 − eps and the point inside it
from the photon's own (stratified) uniforms, and divide the photon's power by p(u). The flux
estimate Σ β / N_emitted then keeps its expectation (E_p[β / p] = ∫ β du), and so does every PPM
density estimate τ / (π R² N_emitted): the estimator's own normalisation by the emitted count is
unchanged. eps > 0 keeps every cell's density ≥ eps, so no light path loses its probability and
no weight exceeds 1 / eps.

The distribution changes only at fixed pass numbers (after passes 1, 2, 4, 8, …: `refresh_due`),
from the deposits of the passes before, so for a seed the photons of every pass are fixed,
whatever the batches, the chunks or the thread count. The PROBABILISTIC schedule's passes are
independent (any subset can run elsewhere), so they emit uniformly.
"""
from __future__ import annotations

import numpy as np

from .image_io import luminance
from .kernels.photons import GUIDED_DIMS, EmissionGuide

EMISSIONS = ("UNIFORM", "GUIDED")
DEFENSIVE = 0.25          # eps: the uniform share of the guided mixture
BINS = 8                  # cells per position and direction uniform
SELECT_BINS = 4           # cells of u_sel when there are several lights
JOINT_SHARE = 0.5         # the learned joint distribution's share; the rest the product of its marginals

# The uniform emission: one cell, no learned distribution (every photon weight 1).
UNIFORM_TABLE = EmissionGuide(np.ones(GUIDED_DIMS, np.int64), np.zeros(0), np.ones(1), 0.0)


def _voxel_keys(pos: np.ndarray, inv_h: float) -> np.ndarray:
    """(N,) int64 key of the voxel of side 1 / inv_h holding each point of pos (N, 3)."""
    q = np.floor(np.asarray(pos, np.float64) * inv_h).astype(np.int64) + (1 << 20)
    q = np.clip(q, 0, (1 << 21) - 1)
    return (q[:, 0] << 42) | (q[:, 1] << 21) | q[:, 2]


class PhotonGuide:
    """The learned emission of one render: n_lights emitters, the remapping vertices' positions
    vertex_pos (V, 3) and their largest initial gather radius h (a deposit counts when it lies in
    a voxel of side h next to one holding a vertex: within h of it, or nearly)."""

    def __init__(self, n_lights: int, vertex_pos: np.ndarray, h: float, eps: float = DEFENSIVE):
        self.bins = np.array([SELECT_BINS if n_lights > 1 else 1] + [BINS] * (GUIDED_DIMS - 1), np.int64)
        self.C = int(np.prod(self.bins))
        self.eps = float(eps)
        self.importance = np.zeros(self.C)          # (C,) Σ deposited luminance per cell
        self.table = EmissionGuide(self.bins, np.zeros(0), np.ones(self.C), self.eps)
        self.inv_h = 1.0 / max(float(h), 1e-12)
        keys = np.unique(_voxel_keys(vertex_pos, self.inv_h))
        off = np.array([(a << 42) + (b << 21) + c for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)],
                       np.int64)
        self.near_keys = np.unique((keys[:, None] + off[None, :]).reshape(-1))   # (K,) sorted, dilated

    def near(self, pos: np.ndarray) -> np.ndarray:
        """(K,) bool: deposits pos (K, 3) in a voxel next to a vertex's."""
        k = _voxel_keys(pos, self.inv_h)
        j = np.minimum(np.searchsorted(self.near_keys, k), len(self.near_keys) - 1)
        return self.near_keys[j] == k if len(self.near_keys) else np.zeros(len(k), bool)

    def learn(self, cells: np.ndarray, rows: np.ndarray, power: np.ndarray, pos: np.ndarray) -> None:
        """Deposits pos, power (K, 3) of the photons in rows (K,) of a batch whose guide cells are
        cells (N,) int32: their luminance near the vertices added to their cells' importance."""
        if not len(rows):
            return
        m = self.near(pos)
        y = luminance(np.asarray(power[m], np.float64))
        self.importance += np.bincount(cells[rows[m]], weights=np.maximum(y, 0.0), minlength=self.C)[:self.C]

    @staticmethod
    def refresh_due(passes_done: int) -> bool:
        """Whether the distribution is renewed before pass `passes_done` (1, 2, 4, 8, …)."""
        return passes_done > 0 and passes_done & (passes_done - 1) == 0

    def refresh(self) -> None:
        """The mixture from the importance learned so far (uniform while none was found)."""
        total = float(self.importance.sum())
        if not (total > 0 and np.isfinite(total)):
            return
        joint = (self.importance / total).reshape(tuple(self.bins))      # P(c) learned, over the cells
        prod = np.ones(())
        for k in range(len(self.bins)):                                  # the product of its marginals
            prod = np.multiply.outer(prod, joint.sum(axis=tuple(j for j in range(len(self.bins)) if j != k)))
        q = (JOINT_SHARE * joint + (1.0 - JOINT_SHARE) * prod).reshape(-1)   # (C,)
        cdf = np.cumsum(q)
        cdf[-1] = 1.0
        self.table = EmissionGuide(self.bins, cdf, self.eps + (1.0 - self.eps) * self.C * q, self.eps)
