"""Build the light tree of a LightSet (native/kernels/light_tree.py samples it and explains it).

    build(lights) -> (F,) float64, the TREE field of LightSet.packed() (empty: no tree)

Leaves are the local emitters: point, spot and area lights and the emissive triangles as one
group; suns and the world are distant and stay outside, with their constant share of
`LightSet.nee_weight` (Cycles puts them in one node beside the local ones, scene/light_tree.cpp).
A node's Φ is the sum of its emitters' nee_weight (π × on-axis intensity, Cycles' energy). Nodes split their emitters in two at the
median of the centroids along the box's longest axis (top-down, like a BVH over few, small
primitives). A scene with fewer than TREE_MIN local emitters keeps selection ∝ nee_weight, which the
tree could only tie (one emitter) and which costs nothing to evaluate.

Orientation cones (axis, θ_o, θ_e): point lights and spheres (axis unused) (·, π, π/2); spots
(−Z, cone half-angle, 0): the cone factor is 0 outside the cone seen from the centre; area lights
(−Z, 0, π/2): one-sided, cosine; the emissive triangles (·, π, π/2): two-sided. A parent's cone
bounds its children's (Conty Estevez & Kulla 2018, Algorithm 1).
"""
from __future__ import annotations

import math

import numpy as np

from .kernels import light_tree as layout

POINT, SPOT, SUN, AREA_RECT, AREA_DISK = 0, 1, 2, 3, 4
TREE_MIN = 2


def _emitter_bounds(lights):
    """Per local emitter: entry, lo (3), hi (3), axis (3), θ_o, θ_e, nee_weight."""
    rows = []
    for i in range(lights.count):
        kind = int(lights.kind[i])
        if kind == SUN or lights.nee_weight[i] <= 0:
            continue
        c = lights.pos[i]
        if kind in (POINT, SPOT):
            r = float(lights.radius[i])
            lo, hi = c - r, c + r
            if kind == SPOT:
                axis, theta_o, theta_e = lights.normal[i], math.acos(np.clip(lights.cos_half[i], -1, 1)), 0.0
            else:
                axis, theta_o, theta_e = np.array([0.0, 0.0, 1.0]), math.pi, math.pi / 2
        else:
            ax, ay = np.abs(lights.axis_x[i]), np.abs(lights.axis_y[i])
            lo, hi = c - ax - ay, c + ax + ay
            axis, theta_o, theta_e = lights.normal[i], 0.0, math.pi / 2
        rows.append((i, lo, hi, np.asarray(axis, np.float64), theta_o, theta_e, float(lights.nee_weight[i])))
    n = lights.count
    if lights.nee_weight[n] > 0 and len(lights.tri_p):
        p = lights.tri_p.reshape(-1, 3)
        rows.append((n, p.min(axis=0), p.max(axis=0), np.array([0.0, 0.0, 1.0]), math.pi, math.pi / 2,
                     float(lights.nee_weight[n])))
    return rows


def _union_cone(a_axis, a_o, b_axis, b_o):
    """The smallest cone (axis, θ_o) holding cones a and b (Conty Estevez & Kulla 2018, Alg. 1)."""
    if b_o > a_o:
        a_axis, a_o, b_axis, b_o = b_axis, b_o, a_axis, a_o
    theta_d = math.acos(float(np.clip(np.dot(a_axis, b_axis), -1.0, 1.0)))
    if min(theta_d + b_o, math.pi) <= a_o:
        return a_axis, a_o
    theta_o = (a_o + theta_d + b_o) / 2
    if theta_o >= math.pi:
        return a_axis, math.pi
    theta_r = theta_o - a_o
    w = np.cross(a_axis, b_axis)
    if np.linalg.norm(w) < 1e-12:
        return a_axis, math.pi
    w = w / np.linalg.norm(w)
    # Rotate a's axis by θ_r about w (Rodrigues).
    axis = a_axis * math.cos(theta_r) + np.cross(w, a_axis) * math.sin(theta_r) + w * np.dot(w, a_axis) * (1 - math.cos(theta_r))
    return axis / np.linalg.norm(axis), theta_o


def build(lights) -> np.ndarray:
    """The TREE field of `lights` (a LightSet whose power, kinds and geometry are set)."""
    rows = _emitter_bounds(lights)
    if len(rows) < TREE_MIN:
        return np.zeros(0)
    E = lights.count + 2
    nodes = []                                   # [lo, hi, axis, θo, θe, power, left, right, parent, entry]

    def make(items, parent):
        k = len(nodes)
        nodes.append(None)
        lo = np.min([r[1] for r in items], axis=0)
        hi = np.max([r[2] for r in items], axis=0)
        power = sum(r[6] for r in items)
        if len(items) == 1:
            r = items[0]
            nodes[k] = [lo, hi, r[3], r[4], r[5], power, -1, -1, parent, r[0]]
            return k
        centres = np.array([(r[1] + r[2]) / 2 for r in items])
        dim = int(np.argmax(hi - lo))
        order = np.argsort(centres[:, dim], kind="stable")
        half = len(items) // 2
        left = make([items[j] for j in order[:half]], k)
        right = make([items[j] for j in order[half:]], k)
        axis, theta_o = _union_cone(nodes[left][2], nodes[left][3], nodes[right][2], nodes[right][3])
        theta_e = max(nodes[left][4], nodes[right][4])
        nodes[k] = [lo, hi, axis, theta_o, theta_e, power, left, right, parent, -1]
        return k

    make(rows, -1)
    leaf_of = np.full(E, -1.0)
    for k, nd in enumerate(nodes):
        if nd[9] >= 0:
            leaf_of[nd[9]] = k
    local = [r[0] for r in rows]
    distant = [j for j in range(E) if j not in local and lights.nee_pmf[j] > 0]
    p_distant = float(sum(lights.nee_pmf[j] for j in distant))
    p_local = 1.0 - p_distant if distant else 1.0
    distant_cdf = np.cumsum([lights.nee_pmf[j] for j in distant]) / p_distant if distant else np.zeros(0)
    flat = [np.array([len(nodes), p_local, len(distant)], np.float64), leaf_of, np.array(distant, np.float64),
            distant_cdf]
    for nd in nodes:
        rec = np.zeros(layout.NODE)
        rec[layout.LO:layout.LO + 3] = nd[0]
        rec[layout.HI:layout.HI + 3] = nd[1]
        rec[layout.AXIS:layout.AXIS + 3] = nd[2]
        rec[layout.THETA_O], rec[layout.THETA_E], rec[layout.POWER] = nd[3], nd[4], nd[5]
        rec[layout.LEFT], rec[layout.RIGHT], rec[layout.PARENT], rec[layout.ENTRY] = nd[6], nd[7], nd[8], nd[9]
        rec[layout.COS_O], rec[layout.SIN_O], rec[layout.COS_E] = math.cos(nd[3]), math.sin(nd[3]), math.cos(nd[4])
        flat.append(rec)
    return np.concatenate(flat)
