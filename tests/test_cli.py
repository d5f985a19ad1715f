"""The headless command `python -m gistyle_addon.render`: renders a .blend to EXR like F12, fails cleanly."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import bpy  # noqa: E402

import blenders  # noqa: E402
from native.settings import SPECS  # noqa: E402
from test_addon_engine import addon, build_tiny_scene, clear_scene, f12, read_exr  # noqa: E402,F401

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CLI = ["-m", "gistyle_addon.render"]


def run_cli(*args, timeout=300, python=sys.executable):
    """The command run by `python` (default: this venv's) from the repository root."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run([python] + CLI + [str(a) for a in args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout, env=env)


@pytest.fixture(scope="module")
def blends(addon, tmp_path_factory):
    """tiny.blend (16×12, 2 spp, seed 3, Film > Transparent) with its in-process F12 render, and nocam.blend."""
    d = tmp_path_factory.mktemp("cli")
    scene = build_tiny_scene(width=16, height=12, samples=2, seed=3)
    scene.render.film_transparent = True
    ref, err = f12(scene, str(d / "ref.exr"))
    assert err is None, err
    tiny = d / "tiny.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(tiny), copy=True)
    build_tiny_scene(camera=False, width=16, height=12, samples=2)
    nocam = d / "nocam.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(nocam), copy=True)
    clear_scene()
    return {"dir": d, "tiny": tiny, "nocam": nocam, "ref": ref}


@pytest.mark.parametrize("blender_name", blenders.NAMES)
def test_cli_renders_exr_equal_to_f12(blends, blender_name):
    """Under bpy 4.5 and bpy 5.2.3 (Python 3.13, numpy 2) the command writes the very image this
    process's F12 (bpy 4.5) rendered: the same arithmetic on both numpy lines (test_numpy2.py)."""
    out = blends["dir"] / "out" / blender_name / "tiny.exr"
    proc = run_cli(blends["tiny"], "-o", out, python=blenders.get(blender_name).python, timeout=900)
    assert proc.returncode == 0, proc.stderr
    assert "wrote" in proc.stdout and "Traceback" not in proc.stderr
    img, channels = read_exr(str(out))
    assert img.shape == (12, 16, 4) and channels == ["R", "G", "B", "A"]
    assert np.isfinite(img).all()
    # The file saved 16×12 at 2 spp, seed 3: the command renders exactly what F12 rendered.
    np.testing.assert_array_equal(img, blends["ref"])
    # Film > Transparent: the sky above the floor has alpha 0 and no colour, the floor alpha 1.
    sky, floor = img[..., 3] == 0.0, img[..., 3] == 1.0
    assert sky[0].all() and floor[-1].all() and (img[sky, :3] == 0.0).all(), img[..., 3]


def test_cli_flags_override_the_file(blends):
    out = blends["dir"] / "small.exr"
    proc = run_cli(blends["tiny"], "-o", out, "--width", 8, "--height", 6, "--samples", 1, "--seed", 9,
                   "--method", "PT", "--frame", 1)
    assert proc.returncode == 0, proc.stderr
    img, _ = read_exr(str(out))
    assert img.shape == (6, 8, 4) and np.isfinite(img).all()


def test_cli_missing_file():
    proc = run_cli("/nonexistent/nothing.blend", "-o", "/tmp/never.exr", timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no such file" in lines[0], proc.stderr


def test_cli_render_error_is_one_line(blends):
    out = blends["dir"] / "nocam.exr"
    proc = run_cli(blends["nocam"], "-o", out)
    assert proc.returncode == 1
    assert "Traceback" not in proc.stderr + proc.stdout
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("gistyle: error:") and "camera" in last.lower(), proc.stderr
    assert not out.exists()


def test_cli_bad_arguments(blends):
    proc = run_cli(blends["tiny"], "-o", blends["dir"] / "x.exr", "--samples", 0, timeout=60)
    assert proc.returncode == 2 and "--samples" in proc.stderr
    proc = run_cli(blends["tiny"], "-o", blends["dir"] / "x.bmpx", timeout=60)
    assert proc.returncode == 2 and "extension" in proc.stderr


def test_cli_flags_cover_the_settings_table():
    proc = run_cli("--help", timeout=60)
    assert proc.returncode == 0
    for spec in SPECS:
        assert "--" + spec.name.replace("_", "-") in proc.stdout, spec.name
