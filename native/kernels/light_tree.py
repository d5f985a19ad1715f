"""numba light tree: which local emitter next-event estimation samples from a shading point
(Conty Estevez & Kulla 2018, "Importance Sampling of Many Lights with Adaptive Tree Splitting";
the scheme of Cycles' light tree, without the splitting).

The local emitters (point, spot and area lights, and the emissive triangles as one group) are the
leaves of a binary tree built by native/lights.py (`build_light_tree`); a node bounds its lights
by a box, an orientation cone (axis, θ_o: the spread of the emission normals, θ_e: how far beyond
them light leaves) and their summed power Φ. From a point x, a node's importance is

    I(x) = Φ cos θ' / max(d², r²),   θ' = max(0, θ − θ_o − θ_u),   I = 0 where θ' > θ_e,

with d the distance from x to the box's centre, r the box's half diagonal, θ the angle between
the axis and the direction from the centre to x, θ_u the half-angle the box's bounding sphere
subtends from x (π inside it); both cone tests keep a margin (MARGIN in cosine) against
rounding. θ_u and θ_o make the
cone test conservative: I = 0 only where no light of the node can reach x, so no emitter that
contributes has zero probability (unbiased). Sampling descends from the root, choosing each child
with probability I_child / (I_left + I_right) (∝ Φ where both are 0) and rescaling u; `pmf` multiplies the same
probabilities along the leaf's path back to the root, so sampling and MIS agree exactly.

The distant emitters (suns, the world) are not in the tree: they are chosen with their constant
share of LightSet.nee_weight (native/lights.py, native/kernels/lights.py).

Layout (field TREE of the packed LightSet, light_layout.py):
    [0]                     node count K (0: no tree, every light ∝ nee_weight, NEE_CDF)
    [1]                     P_local, the probability of choosing a local emitter at all
    [2]                     D, the number of distant emitters
    [3 : 3 + E]             leaf node of each emitter entry (E = analytic lights + mesh + world;
                            −1: not in the tree)
    next D                  the distant emitters' entries
    next D                  their cumulative probabilities within the distant ones
    next K · NODE           the nodes: lo (3), hi (3), axis (3), θ_o, θ_e, Φ, left,
                            right, parent, entry (−1 for inner nodes; a leaf's left = right = −1),
                            cos θ_o, sin θ_o, cos θ_e
"""
from __future__ import annotations

import math

from numba import njit

from .geom import upper_bound_at
from .light_layout import CDF, TREE, length, offset

NODE = 19
LO, HI, AXIS, THETA_O, THETA_E, POWER, LEFT, RIGHT, PARENT, ENTRY, COS_O, SIN_O, COS_E = \
    0, 3, 6, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18
MARGIN = 1e-6

_JIT = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_JIT)
def node_count(lt):
    return int(lt[offset(lt, TREE)]) if length(lt, TREE) > 0 else 0


@njit(**_JIT)
def p_local(lt):
    return lt[offset(lt, TREE) + 1]


@njit(**_JIT)
def _node(lt, k):
    """Offset of node k's record."""
    base = offset(lt, TREE)
    return base + 3 + length(lt, CDF) + 2 * int(lt[base + 2]) + NODE * k


@njit(**_JIT)
def leaf_of(lt, entry):
    return int(lt[offset(lt, TREE) + 3 + entry])


@njit(**_JIT)
def sample_distant(lt, u):
    """A distant emitter entry chosen ∝ power among the distant ones (−1: there is none)."""
    base = offset(lt, TREE)
    count = int(lt[base + 2])
    if count == 0:
        return -1
    entries = base + 3 + length(lt, CDF)
    k = min(upper_bound_at(lt, entries + count, count, u), count - 1)
    return int(lt[entries + k])


@njit(**_JIT)
def importance(lt, k, x):
    """I(x) of node k (the module docstring), without inverse trigonometry: θ' ≤ 0 where
    cos θ ≥ cos(θ_o + θ_u), else cos θ' = cos(θ − (θ_o + θ_u)) by the angle-difference formula,
    and θ' > θ_e where cos θ' < cos θ_e; both tests keep a margin of MARGIN in cosine."""
    o = _node(lt, k)
    c0 = 0.5 * (lt[o + LO] + lt[o + HI])
    c1 = 0.5 * (lt[o + LO + 1] + lt[o + HI + 1])
    c2 = 0.5 * (lt[o + LO + 2] + lt[o + HI + 2])
    e0 = 0.5 * (lt[o + HI] - lt[o + LO])
    e1 = 0.5 * (lt[o + HI + 1] - lt[o + LO + 1])
    e2 = 0.5 * (lt[o + HI + 2] - lt[o + LO + 2])
    r2 = e0 * e0 + e1 * e1 + e2 * e2
    v0 = x[0] - c0
    v1 = x[1] - c1
    v2 = x[2] - c2
    d2 = v0 * v0 + v1 * v1 + v2 * v2
    power = lt[o + POWER] / max(d2, r2, 1e-12)
    if lt[o + THETA_O] >= math.pi or d2 <= r2:
        return power
    d = math.sqrt(d2)
    cos_t = min(max((v0 * lt[o + AXIS] + v1 * lt[o + AXIS + 1] + v2 * lt[o + AXIS + 2]) / d, -1.0), 1.0)
    sin_t = math.sqrt(max(0.0, 1.0 - cos_t * cos_t))
    sin_u = math.sqrt(r2 / d2)
    cos_u = math.sqrt(max(0.0, 1.0 - sin_u * sin_u))
    cos_o = lt[o + COS_O]
    sin_o = lt[o + SIN_O]
    cos_ou = cos_o * cos_u - sin_o * sin_u                  # cos(θ_o + θ_u)
    sin_ou = sin_o * cos_u + cos_o * sin_u
    if sin_ou < 0.0 or cos_t >= cos_ou - MARGIN:            # θ_o + θ_u ≥ π, or θ inside the cone
        return power
    cos_prime = cos_t * cos_ou + sin_t * sin_ou               # cos(θ − θ_o − θ_u), θ' in (0, π]
    if cos_prime < lt[o + COS_E] - MARGIN:
        return 0.0
    return power * max(cos_prime, 0.0)


@njit(**_JIT)
def _p_left(lt, left, right, x):
    """The probability of descending to the left child: by importance, or by power where
    neither child can reach x (the tree's probabilities then still sum to 1 over its leaves;
    such a sample carries no light)."""
    i_left = importance(lt, left, x)
    i_right = importance(lt, right, x)
    total = i_left + i_right
    if not total > 0.0:
        i_left = lt[_node(lt, left) + POWER]
        total = i_left + lt[_node(lt, right) + POWER]
    return i_left / total


@njit(**_JIT)
def sample(lt, x, u):
    """(entry, probability within the tree, u rescaled to [0, 1) for reuse) from point x."""
    k = 0
    p = 1.0
    while True:
        o = _node(lt, k)
        left = int(lt[o + LEFT])
        if left < 0:
            return int(lt[o + ENTRY]), p, u
        right = int(lt[o + RIGHT])
        p_left = _p_left(lt, left, right, x)
        if u < p_left:
            u = min(u / p_left, 1.0 - 1e-16)
            p *= p_left
            k = left
        else:
            u = min((u - p_left) / (1.0 - p_left), 1.0 - 1e-16)
            p *= 1.0 - p_left
            k = right


@njit(**_JIT)
def pmf(lt, x, entry):
    """The probability that sample(lt, x, ·) returns emitter entry (0 if it is not in the tree)."""
    k = leaf_of(lt, entry)
    if k < 0:
        return 0.0
    p = 1.0
    while True:
        parent = int(lt[_node(lt, k) + PARENT])
        if parent < 0:
            return p
        o = _node(lt, parent)
        left = int(lt[o + LEFT])
        right = int(lt[o + RIGHT])
        p_left = _p_left(lt, left, right, x)
        p *= p_left if k == left else 1.0 - p_left
        k = parent
