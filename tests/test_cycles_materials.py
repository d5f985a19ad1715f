"""Blender's default materials against Cycles: Multiscatter GGX, the F82-tint metal, Oren–Nayar
diffuse, the clear coat, and the albedo tables behind them.

Cycles' tests: rows of spheres under a uniform white world and no lights (a white furnace),
written by tests/bpy_scripts/sphere_row.py, rendered by Cycles (tests/cycles_ref.py) and by PT
after gistyle_addon.export.to_file, REPS replicates each (seeds 0..REPS−1), box filter. A white
lobe that keeps its energy renders 1; single-scattering GGX loses up to half of it at roughness 1.
The mean over the inner 90 % (by radius) of each sphere must agree within 1 % per channel (for
rough glass only up to roughness 0.5: test_furnace_dielectric_matches_cycles says why); the
standard error of the difference, from the replicates, must be below 0.3 % so that the 1 % bound
is decided by the renderers and not the noise. Tests that share a world and lights share one row
(module fixtures `white_row`, `layers_row`), each test asserting on its own spheres; the rows of
the selected tests are made together (fixture `rows`): one bpy process writes every .blend, one
exports them all, one Cycles process renders every row's seeds.
"""
import concurrent.futures
import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from native import Scene, Settings, albedo, render
from native.bsdfs import Closure, MaterialTable
from native.scene import Material
from tests.cycles_ref import render_cycles_batch
from tests.export_batch import export_files

HERE = os.path.dirname(os.path.abspath(__file__))
ROUGH = (0.1, 0.3, 0.5, 0.75, 1.0)
REPS, SPP, PX = 4, 32, 32
GLASS_SPP = 256
BOUNCES = dict(max_bounces=16, diffuse=4, glossy=16, transmission=16)


def sphere_rows(tmp_path, specs):
    """{name: (blend path, exported native Scene)} of tests/bpy_scripts/sphere_row.py with each of
    `specs` ({name: spec}): one bpy process writes every .blend, one exports them all."""
    blends = {name: str(tmp_path / f"{name}.blend") for name in specs}
    outs = {name: str(tmp_path / f"{name}.npz") for name in specs}
    subprocess.run([sys.executable, os.path.join(HERE, "bpy_scripts", "sphere_row.py")]
                   + [a for name in specs for a in (blends[name], json.dumps(specs[name]))],
                   check=True, capture_output=True, timeout=600)
    export_files([(blends[name], outs[name]) for name in specs])
    return {name: (blends[name], Scene.load(outs[name])) for name in specs}


def sphere_means(img, K):
    """(K, 3) mean over the inner 90 % of each sphere of a (PX, PX K, 3) image."""
    y, x = np.mgrid[0:PX, 0:PX] + 0.5
    inner = (x - PX / 2) ** 2 + (y - PX / 2) ** 2 < (0.9 * PX / 3) ** 2
    return np.stack([img[:, k * PX:(k + 1) * PX][inner].mean(axis=0) for k in range(K)])


def measure(tmp_path, spheres, spp=SPP, world=(1, 1, 1), sun=None, reps=REPS):
    """(ours, Cycles, standard error of the difference): (K, 3) sphere means over `reps` seeds."""
    return measure_rows(tmp_path, {"row": (spheres, spp, world, sun, reps)})["row"]


def measure_rows(tmp_path, rows):
    """measure(tmp_path, *args) for each {name: args} of `rows`, the Cycles renders of all in one process."""
    specs = {}
    for name, (spheres, spp, world, sun, reps) in rows.items():
        specs[name] = {"world": list(world), "spheres": spheres}
        if sun is not None:
            specs[name]["sun"] = list(sun)
    made = sphere_rows(tmp_path, specs)
    with concurrent.futures.ThreadPoolExecutor(1) as pool:      # Cycles' process renders while PT does
        cycles = pool.submit(render_cycles_batch, [dict(blend_path=made[name][0], width=PX * len(spheres), height=PX,
                                                        samples=spp, seeds=range(reps), **BOUNCES)
                                                   for name, (spheres, spp, world, sun, reps) in rows.items()])
        ours = {}
        for name, (spheres, spp, world, sun, reps) in rows.items():
            st = Settings(method="PT", samples=spp, filter_type="BOX", max_bounces=BOUNCES["max_bounces"],
                          diffuse_bounces=BOUNCES["diffuse"], glossy_bounces=BOUNCES["glossy"],
                          transmission_bounces=BOUNCES["transmission"])
            ours[name] = np.stack([sphere_means(render(made[name][1], dataclasses.replace(st, seed=r)).rgb
                                                .astype(np.float64), len(spheres)) for r in range(reps)])
        cycles = cycles.result()
    out = {}
    for (name, (spheres, spp, world, sun, reps)), cyc_row in zip(rows.items(), cycles):
        cyc = np.stack([sphere_means(im.astype(np.float64), len(spheres)) for im, _ in cyc_row])
        se = np.sqrt(ours[name].var(axis=0, ddof=1) / reps + cyc.var(axis=0, ddof=1) / reps)
        out[name] = ours[name].mean(axis=0), cyc.mean(axis=0), se
    return out


def assert_row(row, what, spheres=slice(None), within=slice(None)):
    """Assert the 1 % bound on row = measure(...)[spheres] at the spheres `within` of those, once
    the standard error is below 0.3 % of the mean; returns (ours, Cycles) of `spheres`."""
    mo, mc, se = (x[spheres] for x in row)
    rel = np.abs(mo - mc) / mc
    report = (f"{what}: ours {np.round(mo, 4).tolist()} Cycles {np.round(mc, 4).tolist()} "
              f"SE/mean per sphere {np.round(np.max(se / mc, axis=1), 4).tolist()}")
    print(report)                                    # (pytest -s shows it; docs/materials.md quotes it)
    assert np.all(se < 0.003 * mc), f"too noisy to decide (largest SE {np.max(se / mc):.2%} of the mean): " + report
    assert np.all(rel[within] < 0.01), report
    return mo, mc


def compare(tmp_path, spheres, what, spp=SPP, check=slice(None), world=(1, 1, 1), sun=None, reps=REPS):
    """measure + check over the whole row (docs/materials.md's command)."""
    return assert_row(measure(tmp_path, spheres, spp, world, sun, reps), what, within=check)


# One row under the white world, no lights, shared by the conductor furnace, the single-scattering
# GGX and the metals (one render of 11 spheres instead of three rows).
CONDUCTORS = [{"node": "GLOSSY", "distribution": "MULTI_GGX", "color": [1, 1, 1], "roughness": r} for r in ROUGH]
SINGLE = [{"node": "GLOSSY", "distribution": "GGX", "color": [1, 1, 1], "roughness": r} for r in (0.5, 1.0)]
GOLD = [1.0, 0.766, 0.336]
METALS = [{"node": "PRINCIPLED", "metallic": 1.0, "color": GOLD, "roughness": 0.5},
          {"node": "PRINCIPLED", "metallic": 1.0, "color": GOLD, "roughness": 1.0},
          {"node": "PRINCIPLED", "metallic": 1.0, "color": [0.9, 0.5, 0.4], "roughness": 0.4,
           "specular_tint": [0.3, 0.6, 1.0]},
          {"node": "PRINCIPLED", "metallic": 1.0, "color": [1, 1, 1], "roughness": 1.0}]
_C, _S = slice(0, 5), slice(5, 7)
_M = slice(7, 11)


GLASSES = [{"node": "GLASS", "distribution": "MULTI_GGX", "color": [1, 1, 1], "roughness": r, "ior": 1.5}
           for r in ROUGH]


def test_furnace_conductor_matches_cycles(white_row):
    """White Glossy BSDF (Multiscatter GGX) at five roughnesses: ≈ 1 in both."""
    mo, _ = assert_row(white_row, "conductor furnace", _C)
    assert np.all(np.abs(mo - 1) < 0.02)


def test_furnace_dielectric_matches_cycles(glass_row):
    """White Glass BSDF (Multiscatter GGX, IOR 1.5) at five roughnesses: within 1 % of Cycles'.

    Neither keeps all the energy at roughness ≥ 0.75 (0.98): Cycles' glass tables (and ours,
    native/kernels/albedo.py) count refractions about the sampled microfacet that leave on the
    viewer's side, which its renderer rejects, so leaving the glass at low μ the compensation
    divides by an E up to 0.2 above the lobe's albedo (docs/materials.md, "White furnace").
    Below 1 also by the paths the bounce limit (16) cuts: rays trapped by total internal
    reflection (most at roughness 0.3: 0.988, and 0.986 in Cycles)."""
    assert_row(glass_row, "dielectric furnace")


def test_single_scatter_ggx_still_loses_energy(white_row):
    """Plain GGX stays single-scattering (as Cycles'): a white rough conductor renders below 1."""
    mo, _ = assert_row(white_row, "single-scatter furnace", _S)
    assert np.all(mo[1] < 0.85)


def test_colored_metals_match_cycles(white_row):
    """Default Principled metals (Multiscatter GGX, F82 tint): gold at roughness 0.5 and 1, a
    Specular Tint that bends the edge colour, and white at roughness 1 (the issue's 0.41)."""
    assert_row(white_row, "metals", _M)


def test_white_multiscatter_lobes_keep_energy():
    """Closure-level furnace (no Cycles): the sampled weight's mean is the lobe's albedo; white
    Multiscatter conductor and glass entering keep 1 within the tables' interpolation error
    (1 %), glass leaving (IOR 1/1.5) at μ = 0.9 too and never gains (at low μ it loses, as
    Cycles' does: 0.84 at roughness 1, μ = 0.15; test_furnace_dielectric_matches_cycles),
    single-scattering GGX loses > 20 % at roughness 1. Seed 7, 2^17 samples per case: the
    weights' standard error is < 2e-3."""
    rng = np.random.default_rng(7)
    N = 1 << 17
    for r in (0.3, 0.6, 1.0):
        mats = [Material(diffuse=(0, 0, 0), glossy=(1, 1, 1), glossy_alpha=r * r, glossy_fresnel="CONDUCTOR",
                         glossy_distribution=d) for d in ("MULTI_GGX", "GGX")]
        mats.append(Material(diffuse=(0, 0, 0), glass=(1, 1, 1), glass_alpha=r * r, ior=1.5,
                             glass_distribution="MULTI_GGX"))
        mt = MaterialTable(mats)
        for mu in (0.15, 0.5, 0.9):
            for mi, side in ((0, 1), (1, 1), (2, 1), (2, -1)):
                wo = np.tile([np.sqrt(1 - mu * mu), 0.0, side * mu], (N, 1))
                n = np.tile([0.0, 0.0, 1.0], (N, 1))
                s = Closure(mt, np.full(N, mi), n, n.copy(), wo).sample(rng.random(N), rng.random((N, 2)))
                e = s.weight[:, 1].mean()
                if mi == 1:
                    if r == 1.0:
                        assert e < 0.8, (r, mu, e)
                elif side == 1 or mu > 0.8:
                    assert abs(e - 1) < 0.01, (r, mu, mi, side, e)
                else:
                    assert e < 1.01, (r, mu, mi, side, e)


def test_tables_match_a_finer_integration():
    """The committed tables against fresh integrals with 2.6× the visible normals (a Fibonacci
    lattice of 28657 points) at a sample of entries: the lattice rule's error is ~1e-4."""
    t = albedo.ggx_tables()
    assert t["ggx_E"].shape == (32, 32) and t["glass_E"].shape == (2, 16, 16, 16)
    from native.kernels import albedo as K
    for y, x in ((0, 31), (5, 8), (16, 16), (31, 3), (10, 31)):
        r = max(x / 31, 1e-4)
        e = K.ggx_reflection_albedo(r * r, max(y / 31, 1e-4), -1.0, 28657)[0]
        assert abs(t["ggx_E"][y, x] - e) < 5e-4, (y, x)
    for k, z, y, x in ((0, 5, 3, 10), (1, 5, 3, 10), (0, 12, 8, 15), (1, 3, 1, 6)):
        eta = float(albedo.ior_from_z(min(max(z / 15, 1e-4), 0.99)))
        eta = eta if k == 0 else 1 / eta
        r = max(x / 15, 1e-4)
        e = K.ggx_glass_albedo(r * r, max(y / 15, 1e-4), eta, 28657)
        assert abs(t["glass_E"][k, z, y, x] - e) < 5e-4, (k, z, y, x)
    # Cycles' table_ggx_glass_inv_E (scene/shader.tables, 09cf492) where the refractions that
    # leave on the viewer's side matter (native/kernels/albedo.py): leaving, μ node 1.
    for (z, y, x), c in (((1, 1, 3), 0.832222), ((5, 1, 11), 0.745763), ((2, 1, 6), 0.700137)):
        assert abs(t["glass_E"][1, z, y, x] - c) < 1e-3, (z, y, x, t["glass_E"][1, z, y, x])
    # E_avg = ∫ 2μ E dμ: the table's rows integrated by the trapezoid rule agree to 1e-2.
    mu = np.linspace(0, 1, 32)
    assert np.allclose(np.trapz(2 * mu[:, None] * t["ggx_E"], mu, axis=0), t["ggx_Eavg"], atol=1e-2)


OREN_NAYAR = [{"node": "PRINCIPLED", "color": [0.8, 0.8, 0.8], "roughness": 0.5, "diffuse_roughness": 0.0},
              {"node": "PRINCIPLED", "color": [0.8, 0.8, 0.8], "roughness": 0.5, "diffuse_roughness": 0.5},
              {"node": "PRINCIPLED", "color": [0.8, 0.4, 0.2], "roughness": 0.5, "diffuse_roughness": 1.0},
              {"node": "DIFFUSE", "color": [0.5, 0.5, 0.5], "roughness": 1.0},
              {"node": "DIFFUSE", "color": [0.9, 0.6, 0.3], "roughness": 0.3}]


def test_oren_nayar_matches_cycles(oren_nayar_row):
    """Diffuse Roughness (Principled, Blender 4.3+) and the Diffuse BSDF's Roughness: Cycles'
    energy-preserving Oren–Nayar, lit by a sun from near the view direction and a dim world: the
    back-scattering of rough diffuse and its multiple-scattering colour."""
    mo, _ = assert_row(oren_nayar_row, "Oren-Nayar")
    # Lit from near the view direction, rough diffuse back-scatters: 7 % brighter than Lambert here
    # (so a Lambert stand-in would fail the 1 % comparison).
    assert mo[1, 0] > mo[0, 0] * 1.03


# One row (dim world and a sun from the side) shared by the coat and the sheen tests.
RED, BLUE = [0.8, 0.5, 0.3], [0.2, 0.3, 0.6]
COATS = [{"node": "PRINCIPLED", "color": RED, "roughness": 0.6},
         {"node": "PRINCIPLED", "color": RED, "roughness": 0.6, "coat": [1.0, 0.15, 1.5, [1, 1, 1]]},
         {"node": "PRINCIPLED", "color": RED, "roughness": 0.6, "coat": [0.7, 0.4, 1.8, [0.5, 0.8, 1.0]]},
         {"node": "PRINCIPLED", "color": [0.9, 0.6, 0.3], "metallic": 1.0, "roughness": 0.5,
          "coat": [1.0, 0.2, 1.5, [1, 1, 1]]},
         {"node": "PRINCIPLED", "color": [0.3, 0.5, 0.8], "roughness": 0.4, "diffuse_roughness": 1.0,
          "coat": [0.5, 0.0, 1.4, [0.9, 0.7, 0.4]]}]
SHEENS = [{"node": "PRINCIPLED", "color": BLUE, "roughness": 0.5},
          {"node": "PRINCIPLED", "color": BLUE, "roughness": 0.5, "sheen": [1.0, 0.3, [1, 1, 1]]},
          {"node": "PRINCIPLED", "color": BLUE, "roughness": 0.5, "sheen": [0.8, 1.0, [1.0, 0.7, 0.3]]},
          {"node": "PRINCIPLED", "color": [0.9, 0.6, 0.3], "metallic": 1.0, "roughness": 0.4,
           "sheen": [1.0, 0.5, [1, 1, 1]], "coat": [0.6, 0.2, 1.5, [1, 1, 1]]},
          {"node": "SHEEN", "color": [0.8, 0.8, 0.8], "roughness": 0.8}]
LAYERS_SPP = 192


def test_coat_matches_cycles(layers_row):
    """Principled Coat (weight, roughness, IOR, tint) over a dielectric, a metal and a rough
    diffuse, dim world and a sun: the coat's own reflection, what the base loses beneath it and
    the tint's absorption along the refracted path."""
    mo, _ = assert_row(layers_row, "coat", slice(0, 5))
    # The coat is seen: its white reflection lifts the orange base's blue by 5 %, the blue tint
    # takes a third of its red (so ignoring the coat would fail the 1 % comparison).
    assert mo[1, 2] > 1.03 * mo[0, 2] and mo[2, 0] < 0.8 * mo[0, 0]


def test_sheen_matches_cycles(layers_row):
    """Principled Sheen (weight, roughness, tint: Cycles' microfiber sheen, its table measured from
    Cycles' renders by tools/measure_sheen_ltc.py) over a dielectric, over a coated metal, and a
    Sheen BSDF alone; dim world and a sun from the side, where the sheen (a grazing lobe) shows."""
    mo, _ = assert_row(layers_row, "sheen", slice(5, 10))
    # The sheen is seen: the rough orange sheen doubles the blue base's red (so ignoring it would
    # fail the 1 % comparison).
    assert mo[2, 0] > 1.5 * mo[0, 0], mo


def test_default_principled_grid_matches_cycles(grid_row):
    """The issue's grid: default Principled BSDFs (Blender's Multiscatter GGX, every input as Blender
    makes it but Base Color, Roughness and Metallic) at roughness 0, 0.25, 0.5, 0.75, 1 × metallic
    0 and 1, under a white world and a sun; 8 seeds (4 leave one sphere's standard error above the
    0.3 % that lets the 1 % bound decide)."""
    assert_row(grid_row, "default Principled grid")


def test_default_principled_coat_and_sheen_variants_match_cycles(variants_row):
    """The grid's coat and sheen variants: Blender's default Coat (IOR 1.5, roughness 0.03, white
    tint) and Sheen (roughness 0.5, white tint) at weight 1 over a dielectric and a metal, and the
    two bases without them, under the white world alone: the layering's energy (what the coat reflects, what
    the base keeps beneath it; the sheen's albedo), where leaving out the coat or the sheen moves
    a channel by 5–30 %.

    Not under the grid's sun: the default coat mirrors a sun as a highlight far smaller than a
    pixel (α = 0.03², D's peak 1/(πα²)), and the neighbouring coats reflect it onto the spheres
    as caustics; the sphere mean's estimator is then heavy-tailed in both renderers. Measured
    (bench/coat_highlight_seeds.py, 16 seeds × 256 spp): at Blender's default sun angle, 0.526°,
    the per-seed s.d. of a coat sphere's mean is 1.2–1.9 % in ours and 0.55–3.7 % in Cycles, and
    the 0.3 % gate on the standard error over 4 + 4 seeds calls Cycles against Cycles too noisy in
    95 % of draws (67 % with angle 0): no seed count this suite can afford lets the 1 % bound
    decide there. Under a uniform world every estimate is bounded: at 32 spp × 4 seeds the largest
    standard error was 0.35 % (the coat over the dielectric in blue, the sheen over the metal in
    red); SE ∝ spp^−1/2 puts it at 0.18 % at 128 spp, under the 0.3 % with a 1.7× margin for the
    scatter of a standard error estimated from 4 + 4 seeds. The coat's highlight from a light is
    test_coat_matches_cycles' (rougher coats)."""
    mo, _ = assert_row(variants_row, "default Principled coat and sheen", _V)
    # The layers are seen: the coat lifts the dielectric's blue and the sheen the rough metal's
    # (so a material without them would fail the 1 % comparison).
    no_layer = assert_row(variants_row, "default Principled without coat or sheen", _V0)[0]
    assert mo[0, 2] > 1.05 * no_layer[0, 2] and mo[3, 2] > 1.05 * no_layer[1, 2], (mo, no_layer)


GRID = [{"node": "PRINCIPLED", "color": c, "roughness": r, "metallic": m}
        for m, c in ((0.0, [0.8, 0.3, 0.2]), (1.0, [1.0, 0.766, 0.336])) for r in (0.0, 0.25, 0.5, 0.75, 1.0)]
VARIANTS = [{"node": "PRINCIPLED", "color": [0.8, 0.3, 0.2], "roughness": 0.5, "coat": [1.0, 0.03, 1.5, [1, 1, 1]]},
            {"node": "PRINCIPLED", "color": [1.0, 0.766, 0.336], "metallic": 1.0, "roughness": 0.5,
             "coat": [1.0, 0.03, 1.5, [1, 1, 1]]},
            {"node": "PRINCIPLED", "color": [0.8, 0.3, 0.2], "roughness": 0.5, "sheen": [1.0, 0.5, [1, 1, 1]]},
            {"node": "PRINCIPLED", "color": [1.0, 0.766, 0.336], "metallic": 1.0, "roughness": 1.0,
             "sheen": [1.0, 0.5, [1, 1, 1]]}]
# The coat and sheen variants' bases without the layers (the variants' row, under the white world).
NO_LAYER = [{"node": "PRINCIPLED", "color": [0.8, 0.3, 0.2], "roughness": 0.5},
            {"node": "PRINCIPLED", "color": [1.0, 0.766, 0.336], "metallic": 1.0, "roughness": 1.0}]
_V, _V0 = slice(0, 4), slice(4, 6)
# The rows: measure()'s (spheres, spp, world, sun, replicates), each a module fixture of its name.
ROWS = {"white_row": (CONDUCTORS + SINGLE + METALS, SPP, (1, 1, 1), None, REPS),
        "glass_row": (GLASSES, GLASS_SPP, (1, 1, 1), None, REPS),
        "oren_nayar_row": (OREN_NAYAR, SPP, (0.05, 0.05, 0.05), (3.0, 1.0, -0.5), REPS),
        "layers_row": (COATS + SHEENS, LAYERS_SPP, (0.3, 0.3, 0.3), (2.0, 0.8, -0.6), REPS),
        "grid_row": (GRID, 256, (1, 1, 1), (1.0, 0.9, -0.5), 8),
        "variants_row": (VARIANTS + NO_LAYER, 128, (1, 1, 1), None, REPS)}


@pytest.fixture(scope="module")
def rows(request, tmp_path_factory):
    """measure_rows of the rows the selected tests of this module use."""
    wanted = [name for name in ROWS if any(getattr(it, "module", None) is request.module and name in it.fixturenames
                                           for it in request.session.items)]
    return measure_rows(tmp_path_factory.mktemp("rows"), {name: ROWS[name] for name in wanted})


def _row_fixture(name):
    @pytest.fixture(scope="module", name=name)
    def row(rows):
        return rows[name]
    return row


white_row, glass_row, oren_nayar_row, layers_row, grid_row, variants_row = map(_row_fixture, ROWS)
