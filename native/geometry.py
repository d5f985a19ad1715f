"""Small vectorised vector helpers shared by the kernels. All take and return (N, 3) arrays."""
from __future__ import annotations

import numpy as np


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(N,) row-wise dot product."""
    return np.einsum("ij,ij->i", a, b)


def normalize(v: np.ndarray) -> np.ndarray:
    """Row-wise unit vectors; zero rows stay zero."""
    n = np.sqrt(dot(v, v))[:, None]
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def frame(n: np.ndarray):
    """Orthonormal tangents (t, b) with t × b = n for unit n (N, 3) (Duff et al. 2017)."""
    x, y, z = n[:, 0], n[:, 1], n[:, 2]
    s = np.where(z >= 0, 1.0, -1.0)
    a = -1.0 / (s + z)
    bb = x * y * a
    t = np.stack([1 + s * x * x * a, s * bb, -s * x], axis=1)
    b = np.stack([bb, s + y * y * a, -y], axis=1)
    return t, b


def to_local(v, t, b, n):
    """World (N, 3) → local coordinates in the frame (t, b, n)."""
    return np.stack([dot(v, t), dot(v, b), dot(v, n)], axis=1)


def to_world(v, t, b, n):
    """Local (N, 3) in the frame (t, b, n) → world."""
    return v[:, 0:1] * t + v[:, 1:2] * b + v[:, 2:3] * n


def cosine_hemisphere(u: np.ndarray) -> np.ndarray:
    """Cosine-weighted directions about +z from u (N, 2) (Malley's method, concentric disk)."""
    d = concentric_disk(u)
    z = np.sqrt(np.maximum(0.0, 1.0 - (d ** 2).sum(axis=1)))
    return np.concatenate([d, z[:, None]], axis=1)


def concentric_disk(u: np.ndarray) -> np.ndarray:
    """Uniform points (N, 2) on the unit disk from u (N, 2), Shirley–Chiu concentric map."""
    a = 2.0 * u[:, 0] - 1.0
    b = 2.0 * u[:, 1] - 1.0
    big = np.abs(a) > np.abs(b)
    r = np.where(big, a, b)
    with np.errstate(divide="ignore", invalid="ignore"):
        phi = np.where(big, (np.pi / 4) * (b / a), (np.pi / 2) - (np.pi / 4) * (a / b))
    phi = np.where((a == 0) & (b == 0), 0.0, phi)
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)


def uniform_cone(u: np.ndarray, cos_max: np.ndarray) -> np.ndarray:
    """Uniform directions (N, 3) about +z within the cone cos θ ≥ cos_max (N,)."""
    cos_t = 1.0 - u[:, 0] * (1.0 - cos_max)
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t * cos_t))
    phi = 2.0 * np.pi * u[:, 1]
    return np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t], axis=1)


def uniform_sphere(u: np.ndarray) -> np.ndarray:
    """Uniform directions (N, 3) on the unit sphere."""
    z = 1.0 - 2.0 * u[:, 0]
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = 2.0 * np.pi * u[:, 1]
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def uniform_triangle(u: np.ndarray):
    """Barycentrics (b0, b1, b2), each (N,), uniform over a triangle (Heitz 2019 low-distortion map)."""
    u0, u1 = u[:, 0].copy(), u[:, 1].copy()
    first = u0 < u1
    b0 = np.where(first, u0 / 2, u0 - u1 / 2)
    b1 = np.where(first, u1 - u0 / 2, u1 / 2)
    return b0, b1, 1.0 - b0 - b1
