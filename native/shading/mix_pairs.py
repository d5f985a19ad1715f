"""Which Mix Shaders of two shaders the path kernel evaluates on both sides as one closure
(shading/hit.closure_inputs' pair, kernels/closure_mix.mix_lobes): their two sides' lobes must
fit one bsdf.Lobes."""
from __future__ import annotations

import numpy as np

from .kinds import KIND_DIFFUSE, KIND_MIX, KIND_PRINCIPLED

# A material-table row's lobes (records.Material fields) for mix_pairs.
_LOBES = ("diffuse", "glossy", "glass", "coat", "sheen")


def _row_lobes(mat) -> dict:
    """{lobe: present} of one material-table row."""
    coat = float(mat.coat) > 0.0
    return {"diffuse": max(mat.diffuse) > 0.0, "glossy": max(mat.glossy) > 0.0, "glass": max(mat.glass) > 0.0,
            "coat": coat, "sheen": max(mat.sheen) > 0.0}


def mix_pairs(kinds, mixes, rows, materials, progs, sheen_hit) -> np.ndarray:
    """(M,) bool: Mix Shader materials whose two sides can be evaluated together
    (closure_inputs' pair, kernels/closure_mix.mix_lobes): both sides Principled or Diffuse
    BSDFs with programs, and over every material-table row a side can use (its own, or its
    variant rows) no lobe on both sides except a Lambert diffuse (colours add), and one IOR where
    one side's dielectric glossy lobe meets the other's glass. sheen_hit (M,) bool: materials
    with a per-hit sheen (their rows have none: kernels/shaded.sheen_at gives it)."""
    M = len(kinds)
    pairs = np.zeros(M, np.bool_)
    for m in range(M):
        if kinds[m] != KIND_MIX or mixes[m, 0] < 0:
            continue
        sides, sheens = [], [bool(sheen_hit[s]) for s in mixes[m]]
        for s in mixes[m]:
            if kinds[s] not in (KIND_PRINCIPLED, KIND_DIFFUSE) or progs[s] is None:
                break
            rs = rows[s][rows[s] >= 0]
            sides.append([materials[r] for r in (sorted(set(rs.tolist())) if len(rs) else [s])])
        if len(sides) != 2:
            continue
        have = [{k: any(_row_lobes(r)[k] for r in rs) for k in _LOBES} for rs in sides]
        for h, sh in zip(have, sheens):
            h["sheen"] |= sh
        ok = not any(have[0][k] and have[1][k] for k in _LOBES if k != "diffuse")
        if have[0]["diffuse"] and have[1]["diffuse"]:
            ok &= all(float(r.diffuse_roughness) == 0.0 for rs in sides for r in rs)
        for a, b in ((0, 1), (1, 0)):
            diel = [float(r.ior) for r in sides[a] if max(r.glossy) > 0 and r.glossy_fresnel == "DIELECTRIC"]
            glass = [float(r.ior) for r in sides[b] if max(r.glass) > 0]
            ok &= all(x == y for x in diel for y in glass)
        pairs[m] = ok
    return pairs
