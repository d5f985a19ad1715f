"""Tests of native/kernels (numba): the scalar kernels agree with their numpy references, the
renderer is deterministic across thread counts, and warm-up reports its phase.

Seeds: numpy default_rng seeds are stated per test; all tests are deterministic.
"""
from __future__ import annotations

import numpy as np
import pytest

from native.sampler import Sampler
from tests.sampler_oracle import reference_get1, reference_get2


@pytest.mark.parametrize("seed", [0, 12345, 2**31 - 1])
def test_sampler_kernel_is_bit_identical_to_numpy_reference(seed):
    """Sampler.get1/get2 (numba, uint64 with 32-bit masking) == the numpy uint32 construction, for
    pixel/index values past 2^32 (only the low 32 bits count), several dims, any integer dtype."""
    rng = np.random.default_rng(5)
    pix = rng.integers(0, 2**40, 50000)
    idx = rng.integers(0, 2**33, 50000)
    s = Sampler(seed)
    for dim in (0, 1, 7, 4096 + 3):
        assert np.array_equal(s.get1(pix, idx, dim), reference_get1(seed, pix, idx, dim))
        assert np.array_equal(s.get2(pix, idx, dim), reference_get2(seed, pix, idx, dim))
    p32, i32 = pix.astype(np.uint64), idx.astype(np.uint32)
    assert np.array_equal(s.get2(p32, i32, 2), reference_get2(seed, p32, i32, 2))
    with pytest.raises(TypeError):
        s.get1(np.zeros(3), idx[:3], 0)


def _camera_light_scene():
    """A perfect mirror floor seen from above (orthographic, 4 m wide); three 0.5 m area lights at
    z = 1: A facing up, visible to the camera; B facing up, hidden from the camera; C facing down
    (toward the mirror), hidden from the camera."""
    from native import Light, Material, Scene, shapes
    from tests.scenes import ortho_camera_at
    s = Scene(world=(0.0, 0.0, 0.0), width=32, height=32)
    o = s.add_object("Floor")
    m = s.add_material(Material("mirror", diffuse=(0.0, 0.0, 0.0), glossy=(1.0, 1.0, 1.0), glossy_alpha=0.0))
    s.add_mesh(*shapes.quad((0, 0, 0), (4, 0, 0), (0, 4, 0)), m, o)
    s.camera = ortho_camera_at((0, 0, 5), scale=4.0)
    up = np.diag([1.0, -1.0, -1.0, 1.0])                 # local −Z (the emitting side) → world +Z
    for name, pos, mat, vis in (("A", (-1.0, 0.0, 1.0), up, True), ("B", (1.0, 0.0, 1.0), up, False),
                                ("C", (0.0, 1.0, 1.0), np.eye(4), False)):
        mm = mat.copy()
        mm[:3, 3] = pos
        s.lights.append(Light("AREA", (5.0, 5.0, 5.0), mm, shape="SQUARE", size_x=0.5, name=name,
                              visible_camera=vis))
    return s


def test_camera_visibility_is_per_light():
    """Camera rays see light A (visible_camera on) but pass through B (off) to the mirror and the
    black sky; C (off) is seen in the mirror, since reflected rays see every light. Exact values:
    L = P / (π A) (cycles-conventions.md), the mirror's weight is 1, no MIS after a delta bounce."""
    from native import Settings, render
    s = _camera_light_scene()
    img = render(s, Settings(samples=4, seed=1, filter_type="BOX", max_bounces=0)).rgb
    L = 5.0 / (np.pi * 0.25)
    # Pixel (row, col) of world (x, y): col = (x + 2) / 4 · 32, row = (2 − y) / 4 · 32.
    assert np.allclose(img[15:17, 7:9], L, rtol=1e-5)          # A, directly
    assert np.allclose(img[15:17, 23:25], 0.0)                 # B hidden: mirror → black sky
    assert np.allclose(img[7:9, 15:17], L, rtol=1e-5)          # C, in the mirror


def test_same_seed_same_image_for_any_thread_count():
    """Every ray writes only its own record row: 1 and 2 threads (numba and embree) give
    bit-identical images (sphere_on_floor, seed 3)."""
    import dataclasses

    from native import Settings, render
    from tests.scenes import sphere_on_floor
    s = sphere_on_floor()
    st = Settings(samples=8, seed=3, filter_type="BOX")
    a = render(s, dataclasses.replace(st, threads=1)).image
    b = render(s, dataclasses.replace(st, threads=2)).image
    assert np.array_equal(a, b)


def test_first_render_in_a_fresh_process_reports_compiling_first():
    """A new process reports the phase "Compiling" before anything else (the numba kernels are
    compiled or loaded from the cache then), and not again for a second render."""
    import subprocess
    import sys
    code = (
        "from native import Settings, render\n"
        "from tests.scenes import sphere_on_floor\n"
        "phases = []\n"
        "cb = lambda p: phases.append(p.phase) and False\n"
        "render(sphere_on_floor(), Settings(samples=1), cb)\n"
        "n = len(phases)\n"
        "render(sphere_on_floor(), Settings(samples=1), cb)\n"
        "print('PHASES', phases[0], phases[n - 1], 'Compiling' in phases[n:], sep='|')\n")
    import os
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run([sys.executable, "-c", code], cwd=root, capture_output=True, text=True, timeout=600)
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("PHASES")]
    assert line, out.stderr[-2000:]
    first, last, again = line[0].split("|")[1:]
    assert first == "Compiling"
    assert last == "Path tracing"
    assert again == "False"


def test_radiance_equals_the_record_sweep():
    """path.radiance (β-weighted terms accumulated in the kernel, what PT uses) equals
    path.trace(...).sweep() (the per-vertex record ACP converts) up to float rounding, on a glossy
    floor with every path length (seed 4, 2^13 paths, roulette from bounce 1)."""
    from native import Settings
    from native.integrators import path
    from tests.scenes import sphere_on_floor
    s = sphere_on_floor(floor_glossy=0.3)
    s.validate()
    ctx = path.Context(s, Settings(samples=1, seed=4, rr_depth=1))
    try:
        rng = np.random.default_rng(4)
        pixel = rng.integers(0, s.width * s.height, 1 << 13)
        index = rng.integers(0, 256, 1 << 13)
        a = path.trace(ctx, pixel, index).sweep()
        b = path.radiance(ctx, pixel, index)
    finally:
        ctx.close()
    assert a.any()
    assert np.allclose(a, b, rtol=1e-12, atol=0.0)


def test_path_kernels_take_at_most_twelve_arguments():
    """The path kernels take named records (kernels/state.py), not argument lists: no function in
    the path, camera, remap, FTV, state and scheduling kernels has more than 12 parameters."""
    import ast
    import os
    root = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "native", "kernels")
    wide = []
    for name in ("path.py", "camera.py", "remap.py", "ftv.py", "state.py", "sched.py"):
        with open(os.path.join(root, name)) as f:
            tree = ast.parse(f.read())
        wide += [f"{name}:{n.name}" for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and len(n.args.args) > 12]
    assert not wide, wide

