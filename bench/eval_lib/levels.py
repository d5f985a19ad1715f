"""The three sizes of the evaluation. Budgets only: every time in the results is measured.

A budget is a dict of Settings fields: {"samples": n} for the per-sample methods (PT, ACP, A1–A3,
B, CEL, IMAGE), {"ftv_rays_per_pixel", "ftv_photons", "ftv_iterations"} for FTV (paper
Table 1's "ray per pixel", "photon emission per photon tracing phase", "number of iterations"),
plus on the ladders "ftv_glossy_samples" (the path-traced sub-paths per glossy remapping
vertex, §5.6: its radiance is converted once, so its bias falls only as they grow).
"""
from __future__ import annotations

from dataclasses import dataclass

ALL_SCENES = ("fig02", "fig04", "fig10", "fig11", "fig12", "fig13")
ALL_METHODS = ("PT", "ACP", "A1", "A2", "A3", "B", "FTV", "CEL", "IMAGE")


def ftv(rpp, photons, iterations, glossy=None) -> dict:
    b = {"ftv_rays_per_pixel": rpp, "ftv_photons": photons, "ftv_iterations": iterations}
    if glossy is not None:
        b["ftv_glossy_samples"] = glossy
    return b


@dataclass(frozen=True)
class Level:
    name: str
    width: int                 # image width; height follows the scene's own aspect ratio
    scenes: tuple
    methods: tuple
    spp: tuple                 # ladder of the per-sample methods
    ref_spp: int               # their reference (two halves of ref_spp / 2)
    ftv: tuple                 # ladder of FTV budgets
    ref_ftv: dict              # FTV reference budget (each of the two halves)
    reps: int                  # seeds per ladder point
    cycles_spp: int            # Cycles reference (two seeds, for the PT agreement), 0: skip
    stab_width: int            # stability suite image width
    stab_seeds: int
    blur_seeds: int            # seeds per point of the quantised-ramp boundary-width ladder
    stab_spp: int              # the budget the suite's seeds run at
    stab_ftv: dict
    stab_cases: tuple          # names in variants.CASES (empty: all)
    stab_ladder_seeds: int     # seeds per point of the §5.6 cases' error-against-budget ladders
    cost_widths: tuple         # resolution ladder (fig02 at width × width)
    cost_segments: tuple       # sphere segments (≈ segments² triangles)
    ftv_split_scenes: tuple = ("fig02", "fig12")
    cost_methods: tuple = ("PT", "ACP", "FTV")
    cost_spp: int = 4
    cost_ftv: dict = None
    # The §5.6 cases (variants.CASES) also run over the method's whole ladder (error against budget).
    stab_ladder_cases: tuple = ("glossy", "grey_ramp", "inverted", "multi_remap", "unreachable")


LEVELS = {
    # Minutes on 2 cores: the smoke test runs this (tests/test_evaluate.py).
    "quick": Level(
        name="quick", width=32, scenes=("fig02", "fig12"), methods=ALL_METHODS,
        spp=(1, 4, 16), ref_spp=256,
        ftv=(ftv(1, 500, 2, 4), ftv(4, 1000, 8, 8), ftv(16, 2000, 16, 16)), ref_ftv=ftv(32, 4000, 32, 64),
        # 3 seeds: on fig12's glossy spheres one 32² render's remap-pixel RMSE can be several times
        # another seed's (heavy-tailed); "error falls" is a paired test over them (evaluate.falls).
        reps=3, cycles_spp=128,
        stab_width=16, stab_seeds=5, blur_seeds=2, stab_spp=8, stab_ftv=ftv(4, 1000, 8),
        stab_cases=("quantised", "inverted", "unlit", "ymin_eq_ymax", "one_pixel_wide"), stab_ladder_seeds=2,
        cost_widths=(16, 32), cost_segments=(16, 64), cost_ftv=ftv(2, 1000, 2)),
    # What docs/results.md shows (about an hour on 2 cores).
    "medium": Level(
        name="medium", width=64, scenes=ALL_SCENES, methods=ALL_METHODS,
        spp=(1, 4, 16, 64), ref_spp=1024,
        ftv=(ftv(1, 1000, 4, 4), ftv(4, 2000, 8, 8), ftv(8, 5000, 16, 16), ftv(16, 10000, 32, 32)),
        ref_ftv=ftv(64, 20000, 128, 128),
        reps=2, cycles_spp=1024,
        stab_width=48, stab_seeds=5, blur_seeds=5, stab_spp=16, stab_ftv=ftv(8, 5000, 16), stab_cases=(),
        stab_ladder_seeds=3,
        cost_widths=(32, 64, 128, 256), cost_segments=(16, 64, 256, 512), cost_ftv=ftv(4, 5000, 4)),
    # The committed-charts level (docs/results.md): 128² images, ladders to 256 spp, 2048-spp
    # references (57 min on this 2-core machine with the numba kernels, shared with other jobs).
    "full": Level(
        name="full", width=128, scenes=ALL_SCENES, methods=ALL_METHODS,
        spp=(1, 4, 16, 64, 256), ref_spp=2048,
        ftv=(ftv(1, 1000, 4, 4), ftv(4, 2000, 8, 8), ftv(8, 5000, 16, 16), ftv(16, 10000, 32, 32),
             ftv(32, 20000, 64, 64)),
        ref_ftv=ftv(64, 20000, 256, 256),
        reps=2, cycles_spp=2048,
        stab_width=64, stab_seeds=5, blur_seeds=5, stab_spp=32, stab_ftv=ftv(8, 10000, 16), stab_cases=(),
        stab_ladder_seeds=3,
        cost_widths=(64, 128, 256, 512), cost_segments=(16, 64, 256, 512, 1024), cost_ftv=ftv(4, 10000, 4)),
}


def budget_label(b: dict) -> str:
    if "samples" in b:
        return f"{b['samples']} spp"
    g = f" × {b['ftv_glossy_samples']} gl" if "ftv_glossy_samples" in b else ""
    return f"{b['ftv_rays_per_pixel']} rpp × {b['ftv_photons']} ph × {b['ftv_iterations']} it{g}"
