"""The real files of ../shared/realworld (issue 13; README there: sources, licences, contents)
against Cycles, and ACP / FTV on them with their textured objects remapping.

Third-party files with their own licences, kept beside the checkout (../shared/realworld, or
$GISTYLE_REALWORLD), not in it: where they are absent (CI) these tests skip, saying so.

Cycles renders them with the Tabulated Sobol pattern (tests/cycles_ref.py `pattern`): its seeds
are independent Owen-scrambled sequences, which the seed-variance statistics below assume. The
default (AUTOMATIC, blue noise) is not: on damaged_helmet's highlight block (8, 16) it averages
5.84 ± 0.04 over 128 seeds at 256 spp against 5.98 ± 0.02 at 4096 spp (40 seeds) and 6.02 ± 0.04
with Tabulated Sobol at 256 spp (128 seeds); ours 5.98 (docs/shader-nodes.md).
"""
import concurrent.futures
import dataclasses
import hashlib
import os
import subprocess
import sys

import numpy as np
import pytest

from native import Scene, render
from native.image_io import luminance
from native.kernels import acp_stack
from tests.cycles_ref import render_cycles_batch
from tests.export_batch import export_files
from tests.test_acp import HUE
from tests.test_shader_nodes import BOUNCES, _selected, settings

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
REALWORLD = os.environ.get("GISTYLE_REALWORLD") or os.path.join(os.path.dirname(REPO), "shared", "realworld")
# file: (width, height, seeds, spp per seed) for each renderer. The files' cameras are 16:9.
# damaged_helmet's visor reflects its 1000 W point light as a highlight far smaller than a pixel:
# a few samples per pixel land on it, and its channel means need 4 seeds × 256 spp at 96 × 96 for
# their standard error to fall below 1 % (at 64 × 36 it is 2.9 %); at 48² its block is diluted
# below the noise.
RW_FILES = {"damaged_helmet": (96, 96, 4, 256), "node_groups": (48, 27, 2, 64), "collection_instances": (48, 27, 2, 64),
            "gn_nested_instances": (48, 27, 2, 64), "19_sheen": (48, 27, 2, 64),
            "10_custom_normals_with_modifier": (48, 27, 2, 64)}
RW_PATTERN = "TABULATED_SOBOL"
# Where the noise part of block_errors is above REFINE_NOISE, the blocks of largest seed variance
# (ours and Cycles' summed; at most REFINE_BLOCKS) are rendered again alone by both renderers at
# REFINE_SPP × the samples (ours REFINE_SPP_OURS ×: its variance per sample there is ≈ 1/10 of
# Cycles'), the same seeds, and replace the frames' blocks (Cycles: a border render, the frame's own
# pixels; ours: the camera zoomed onto the block, _crop): damaged_helmet's sub-pixel highlights
# cost a few seconds there instead of ≈ 16 × the frame (at 4 × 128 spp its image mean's standard
# error is 1.5 %: the frames stay at 256).
REFINE_NOISE, REFINE_BLOCKS, REFINE_SPP, REFINE_SPP_OURS = 0.05, 8, 16, 8
RW_KNOWN = {}   # file: why it does not match yet (none; measured in docs/shader-nodes.md, "The real files")
# The files that come as published, without a camera and a light (../shared/realworld/README.md).
RW_UNFRAMED = {"19_sheen", "10_custom_normals_with_modifier"}


def _blocks(x):
    """(..., H, W, 3) -> (..., H/4, W/4, 3) the means of 4 × 4-pixel blocks."""
    H, W = x.shape[-3:-1]
    x = x[..., :H // 4 * 4, :W // 4 * 4, :]
    return x.reshape(x.shape[:-3] + (H // 4, 4, W // 4, 4, 3)).mean(axis=(-4, -2))


def block_stats(reps):
    """(R, H, W, 3) seed replicates -> (mean, variance of that mean) of each 4 × 4 block and channel,
    both (H/4, W/4, 3) float64."""
    b = _blocks(np.asarray(reps, np.float64))
    return b.mean(axis=0), b.var(axis=0, ddof=1) / len(b)


def block_errors(a, b):
    """a, b: block_stats of ours and of Cycles. Returns (raw, systematic, noise): the relative RMSE of
    the block means; the same with the noise removed, √(max(0, mean_b[(Ā_b − B̄_b)² − v_A,b − v_B,b]))
    / mean(B̄) (v the variance of each block mean, from its seeds: E[(Ā − B̄)²] = (the systematic
    difference)² + Var Ā + Var B̄, so this estimates the systematic part without bias); and the
    noise part √(mean_b[v_A,b + v_B,b]) / mean(B̄)."""
    (ma, va), (mb, vb) = a, b
    mu = mb.mean()
    d2 = (ma - mb) ** 2
    v = va + vb
    return (float(np.sqrt(d2.mean()) / mu), float(np.sqrt(max(0.0, (d2 - v).mean())) / mu),
            float(np.sqrt(v.mean()) / mu))


def refine_blocks(a, b):
    """The (row, column) blocks to render again (see REFINE_NOISE), from block_stats a and b."""
    per = (a[1] + b[1]).sum(axis=-1)
    order = np.argsort(per, axis=None)[::-1]
    left, out = per.sum(), []
    for k in order[:REFINE_BLOCKS]:
        if np.sqrt(left / a[1].size) / b[0].mean() <= REFINE_NOISE:
            break
        out.append(tuple(int(i) for i in np.unravel_index(k, per.shape)))
        left -= per.flat[k]
    return out


def _crop(scene, x0, y0, n=4, m=4):
    """scene with an m × m image of the pixels x0 .. x0 + n, y0 .. y0 + n (row 0 at the top) of its
    frame: the lens × W/n (ortho scale / (W/n)) and the shift moved onto them (native/camera.py's
    frame, horizontally fitted; checked against it to 1e−15). None where the frame is fitted
    vertically or the pixels are not square."""
    cam, W, H = scene.camera, scene.width, scene.height
    if scene.pixel_aspect != 1.0 or cam.sensor_fit == "VERTICAL" or (cam.sensor_fit == "AUTO" and W < H):
        return None
    k = W / n
    c = dataclasses.replace(cam, shift_x=x0 / n - W / (2 * n) + cam.shift_x * k + 0.5,
                            shift_y=(H - y0 - n) / n - H / (2 * n) + cam.shift_y * k + 0.5)
    c = dataclasses.replace(c, lens=cam.lens * k) if cam.type == "PERSP" else \
        dataclasses.replace(c, ortho_scale=cam.ortho_scale / k)
    return dataclasses.replace(scene, camera=c, width=m, height=m)


def _realworld_blend(name, tmp_path):
    """The file of ../shared/realworld; for RW_UNFRAMED a copy with a camera and a sun added
    (tests/bpy_scripts/frame_scene.py), kept in .cache/realworld by the bytes of both (so that
    Cycles' renders of it stay cached)."""
    src = os.path.join(REALWORLD, f"{name}.blend")
    if not os.path.exists(src):
        pytest.skip("the real-world files are not beside this checkout: " + src)
    if name not in RW_UNFRAMED:
        return src
    script = os.path.join(HERE, "bpy_scripts", "frame_scene.py")
    h = hashlib.sha256()
    for p in (src, script):
        with open(p, "rb") as fh:
            h.update(fh.read())
    out = os.path.join(REPO, ".cache", "realworld", f"{name}_{h.hexdigest()[:16]}.blend")
    if not os.path.exists(out):
        os.makedirs(os.path.dirname(out), exist_ok=True)
        tmp = str(tmp_path / "framed.blend")
        subprocess.run([sys.executable, script, src, tmp], check=True, capture_output=True, timeout=600)
        os.replace(tmp, out)
    return out


def _cycles(blends, blocks=None):
    """Cycles' frames {file: (R, H, W, 3)} of blends {file: .blend}; with blocks {file: [(row,
    column)]}, those 4 × 4 blocks alone at REFINE_SPP × the samples, {file: [(R, 3) block means]}.
    One Cycles process for all."""
    job = lambda n, spp, **kw: dict(blend_path=blends[n], width=RW_FILES[n][0], height=RW_FILES[n][1],  # noqa: E731
                                    samples=spp, seeds=range(RW_FILES[n][2]), pattern=RW_PATTERN, **BOUNCES, **kw)
    if blocks is None:
        out = render_cycles_batch([job(n, RW_FILES[n][3]) for n in blends])
        return {n: np.stack([im.astype(np.float64) for im, _ in f]) for n, f in zip(blends, out)}
    todo = [(n, rc) for n in blends for rc in blocks[n]]
    out = render_cycles_batch([job(n, RW_FILES[n][3] * REFINE_SPP, border=(4 * c, 4 * r, 4 * c + 4, 4 * r + 4))
                               for n, (r, c) in todo])
    res = {n: [] for n in blends}
    for (n, _), crop in zip(todo, out):
        res[n].append(np.stack([im.astype(np.float64).mean(axis=(0, 1)) for im, _ in crop]))
    return res


def _refine(stats, means):
    """stats (block_stats) with each refined block's (R, 3) seed means in `means` {(row, column): ...}."""
    m, v = stats[0].copy(), stats[1].copy()
    for (r, c), x in means.items():
        m[r, c], v[r, c] = x.mean(axis=0), x.var(axis=0, ddof=1) / len(x)
    return m, v


@pytest.fixture(scope="module")
def realworld(request, tmp_path_factory):
    """{file: (ours, Cycles (frames), their block_stats with the refined blocks, the refined blocks,
    scene file)} for the selected files of RW_FILES beside this checkout: one export process per
    image size (to_file --width --height); Cycles (_cycles) in a thread while PT renders, then the
    refined blocks (refine_blocks) the same way."""
    tmp = tmp_path_factory.mktemp("realworld")
    blends = {}
    for name in sorted(set(_selected(request, "test_realworld_matches_cycles", "name"))
                       | set(_selected(request, "test_acp_ftv_on_realworld_textures", "name"))):
        try:
            blends[name] = _realworld_blend(name, tmp)
        except pytest.skip.Exception:
            pass
    npz = {name: str(tmp / f"{name}.npz") for name in blends}
    for W, H in sorted({RW_FILES[name][:2] for name in blends}):
        export_files([(blends[n], npz[n]) for n in blends if RW_FILES[n][:2] == (W, H)], "--width", str(W),
                     "--height", str(H), timeout=900)
    seeds = lambda n: range(RW_FILES[n][2])  # noqa: E731
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        cyc = pool.submit(_cycles, blends)
        scenes = {n: Scene.load(npz[n]) for n in blends}
        ours = {n: np.stack([render(scenes[n], settings(RW_FILES[n][3], r)).rgb.astype(np.float64) for r in seeds(n)])
                for n in blends}
        cyc = cyc.result()
        stats = {n: (block_stats(ours[n]), block_stats(cyc[n])) for n in blends}
        # 16 × 16 pixels per block, 1/16 of the samples each: the same samples, twice as fast as
        # 4 × 4 (the kernels batch by pixel)
        crops = {n: {rc: _crop(scenes[n], 4 * rc[1], 4 * rc[0], 4, 16) for rc in refine_blocks(*stats[n])}
                 for n in blends}
        blocks = {n: [rc for rc, sc in crops[n].items() if sc is not None] for n in blends}
        cref = pool.submit(_cycles, blends, blocks)
        oref = {n: {rc: np.stack([render(crops[n][rc], settings(RW_FILES[n][3] * REFINE_SPP_OURS // 16, r)).rgb
                                  .astype(np.float64).mean(axis=(0, 1)) for r in seeds(n)]) for rc in blocks[n]}
                for n in blends}
        cref = cref.result()
    return {n: (ours[n], cyc[n], _refine(stats[n][0], oref[n]), _refine(stats[n][1], dict(zip(blocks[n], cref[n]))),
                blocks[n], npz[n]) for n in blends}


def _file(realworld, name, tmp_path):
    if name not in realworld:
        _realworld_blend(name, tmp_path)            # skips, saying which file is not there
    return realworld[name]


@pytest.mark.parametrize("name", sorted(RW_FILES))
def test_realworld_matches_cycles(realworld, tmp_path, name):
    """RW_FILES[name]'s size, seeds (0, 1, ...) and spp for each renderer, box filter, bounces
    8/4/4/8: channel means within 2 % (the standard error of the difference, from the seeds, below
    1 %: a fixed-seed test that noise alone fails about once in 20 when the means agree); the
    relative RMSE of 4 × 4 block means at most 0.1 once the seeds' noise is removed (block_errors:
    the systematic part; the noisiest blocks refined, refine_blocks), where the noise part is
    below 0.1 (else the test cannot decide: it fails). RW_KNOWN: the files that do not match yet
    (expected failures, and why)."""
    ours, cyc, ostats, cstats, refined, _ = _file(realworld, name, tmp_path)
    mo, mc = ours.mean(axis=(0, 1, 2)), cyc.mean(axis=(0, 1, 2))
    se = np.sqrt(ours.mean(axis=(1, 2)).var(axis=0, ddof=1) / len(ours)
                 + cyc.mean(axis=(1, 2)).var(axis=0, ddof=1) / len(cyc))
    raw, sys_err, noise = block_errors(ostats, cstats)
    report = (f"{name}: ours {np.round(mo, 5).tolist()} Cycles {np.round(mc, 5).tolist()} se {np.round(se / mc, 4)}; "
              f"block rRMSE {raw:.3f}, systematic {sys_err:.3f}, noise {noise:.3f}; blocks refined {refined}")
    print(report)
    assert np.all(se < 0.01 * mc), "too noisy to decide: " + report
    ok = np.all(np.abs(mo - mc) < 0.02 * mc) and noise < 0.1 and sys_err <= 0.1
    if name in RW_KNOWN and not ok:
        # Decided per run: once it is within, it passes.
        pytest.xfail("known failure, real-world file: " + f"{name}: {RW_KNOWN[name]}; " + report)
    assert np.all(np.abs(mo - mc) < 0.02 * mc), report
    assert noise < 0.1, "too noisy to decide: " + report
    assert sys_err <= 0.1, report


@pytest.mark.parametrize("name", sorted(RW_FILES))
def test_acp_ftv_on_realworld_textures(realworld, tmp_path, name):
    """Every object of the file a remapping object, so its textured materials (per-hit programs)
    are on remapping objects. With a white ramp and w_min 0, FTV (2 seeds, 4 rays per pixel,
    2 × 4000 photons) renders finite, not black; its mean is printed beside PT's luminance, not
    asserted: at these photon counts its density estimate is biased (10_custom_normals_with_modifier:
    −5.6 %, −3.5 % at 16 × 100 000 photons; docs/shader-nodes.md). With the blue-green-red ramp
    over y 0…0.5, ACP's fused per-path stacks (path.radiance_acp) equal Eq. 1, 2, 5 applied vertex
    by vertex by the plain-Python oracle (tests/remap_reference.py) over the record of the same
    paths (2 samples per pixel, seed 3). (A white ramp's ACP is not PT's luminance where a path
    meets two remapping vertices with a coloured throughput between them: Y(T ⊙ (y, y, y)) ≠ Y(T ⊙ L).)"""
    from native.integrators import path
    from tests import remap_reference
    ours, *_, npz = _file(realworld, name, tmp_path)
    s = Scene.load(npz)
    textured = s.shading is not None and s.shading.any_varying()
    for ob in s.objects:
        ob.remap = dataclasses.replace(ob.remap, enabled=True, ramp=np.ones((2, 3), np.float32), w_min=0.0)
    st = settings(2, 3)                             # PT, box filter, the bounces of the comparison
    ftv = np.array([render(s, dataclasses.replace(st, method="FTV", seed=10 + 7 * r, ftv_rays_per_pixel=4,
                                                  ftv_photons=4000, ftv_iterations=2)).rgb for r in range(2)])
    y = np.mean([luminance(im).mean() for im in ours])
    print(f"{name} (textured: {textured}): FTV {ftv.mean():.5f}, PT luminance {y:.5f}")
    assert np.isfinite(ftv).all() and ftv.mean() > 0.2 * y
    for ob in s.objects:
        ob.remap = dataclasses.replace(ob.remap, ramp=np.array(HUE, np.float32), y_min=0.0, y_max=0.5)
    ctx = path.Context(s, dataclasses.replace(st, method="ACP").validated())
    try:
        n = s.width * s.height
        levels = 0
        for k in range(2):
            idx = np.full(n, k, np.uint32)
            fused = path.radiance_acp(ctx, np.arange(n), idx)
            levels = max(levels, int(acp_stack.levels(ctx._stack[0], ctx._stack[1][:n]).max()))
            rec = path.trace(ctx, np.arange(n), idx)
            ref = rec.sweep(lambda kk, L, obj: remap_reference.convert_rows(L, obj, s.objects))
            np.testing.assert_allclose(fused, ref, rtol=1e-9, atol=1e-12)
        assert levels >= 1
    finally:
        ctx.close()
