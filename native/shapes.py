"""Triangle meshes of simple shapes, for tests and benchmarks that run without Blender.

Each returns (positions (T, 3, 3) float32, normals (T, 3, 3) float32) in world space.
"""
from __future__ import annotations

import numpy as np


def uv_sphere(center=(0, 0, 0), radius=1.0, segments=64, rings=32, smooth=True):
    """A UV sphere with smooth (exact radial) or flat corner normals."""
    th = np.linspace(0, np.pi, rings + 1)
    ph = np.linspace(0, 2 * np.pi, segments + 1)
    T, P = np.meshgrid(th, ph, indexing="ij")
    v = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], axis=-1)   # (R+1, S+1, 3)
    a, b, c, d = v[:-1, :-1], v[1:, :-1], v[1:, 1:], v[:-1, 1:]
    tris = np.concatenate([np.stack([a, b, c], axis=2).reshape(-1, 3, 3),
                           np.stack([a, c, d], axis=2).reshape(-1, 3, 3)])
    # Drop the degenerate triangles at the poles.
    area = np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
    tris = tris[area > 1e-12]
    n = tris.copy() if smooth else np.repeat(_flat(tris)[:, None], 3, axis=1)
    pos = tris * radius + np.asarray(center, np.float64)
    return pos.astype(np.float32), n.astype(np.float32)


def quad(center=(0, 0, 0), u=(1, 0, 0), v=(0, 1, 0)):
    """A parallelogram center ± u ± v (two triangles), normal u × v."""
    c, u, v = (np.asarray(x, np.float64) for x in (center, u, v))
    p = [c - u - v, c + u - v, c + u + v, c - u + v]
    tris = np.array([[p[0], p[1], p[2]], [p[0], p[2], p[3]]])
    n = np.repeat(_flat(tris)[:, None], 3, axis=1)
    return tris.astype(np.float32), n.astype(np.float32)


def box(center=(0, 0, 0), half=(1, 1, 1), inward=False):
    """An axis-aligned box; normals face outward (or inward, for a room)."""
    c = np.asarray(center, np.float64)
    h = np.asarray(half, np.float64)
    faces = []
    for axis in range(3):
        for s in (-1, 1):
            n = np.zeros(3)
            n[axis] = s
            a1, a2 = [(axis + 1) % 3, (axis + 2) % 3]
            u = np.zeros(3)
            u[a1] = h[a1]
            v = np.zeros(3)
            v[a2] = h[a2]
            if s < 0:
                u, v = v, u
            if inward:
                u, v = v, u
            faces.append(quad(c + n * h, u, v))
    return (np.concatenate([f[0] for f in faces]), np.concatenate([f[1] for f in faces]))


def cylinder(center=(0, 0, 0), radius=1.0, height=2.0, segments=64):
    """A closed cylinder along z, smooth side normals, flat caps."""
    c = np.asarray(center, np.float64)
    ph = np.linspace(0, 2 * np.pi, segments + 1)
    ring = np.stack([np.cos(ph), np.sin(ph), np.zeros_like(ph)], axis=1)
    lo = c + ring * radius - [0, 0, height / 2]
    hi = c + ring * radius + [0, 0, height / 2]
    side = np.concatenate([np.stack([lo[:-1], lo[1:], hi[1:]], axis=1), np.stack([lo[:-1], hi[1:], hi[:-1]], axis=1)])
    nside = np.concatenate([np.stack([ring[:-1], ring[1:], ring[1:]], axis=1),
                            np.stack([ring[:-1], ring[1:], ring[:-1]], axis=1)])
    top_c = np.repeat((c + [0, 0, height / 2])[None], segments, axis=0)
    bot_c = np.repeat((c - [0, 0, height / 2])[None], segments, axis=0)
    top = np.stack([top_c, hi[:-1], hi[1:]], axis=1)
    bot = np.stack([bot_c, lo[1:], lo[:-1]], axis=1)
    tris = np.concatenate([side, top, bot])
    n = np.concatenate([nside, np.repeat(_flat(top)[:, None], 3, axis=1), np.repeat(_flat(bot)[:, None], 3, axis=1)])
    return tris.astype(np.float32), n.astype(np.float32)


def _flat(tris):
    ng = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    return ng / np.maximum(np.linalg.norm(ng, axis=1, keepdims=True), 1e-30)


def look_at(eye, target, up=(0, 0, 1)) -> np.ndarray:
    """(4, 4) camera-to-world matrix of a Blender camera at eye looking at target."""
    eye, target, up = (np.asarray(x, np.float64) for x in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    if np.linalg.norm(r) < 1e-9:
        r = np.cross(f, [0, 1, 0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = r, u, -f, eye
    return m
