"""The Flamenco job type tools/flamenco/gistyle_render.js: its compiled commands run.

The job type is compiled with node standing for the Flamenco Manager (tests/flamenco_manager.js
gives compileJob the Manager's globals), and every task's `blender-render` command is run as a
Flamenco Worker runs it — `{blender} {blenderArgs} ARGS_BEFORE BLENDFILE ARGS` — with `{blender}`
the headless command (`python -m gistyle_addon.render`, which takes Blender's flags) and
`{blenderArgs}` the Manager's default `-b -y`. The lines the Worker reads (`^Saved: '(.*)'`,
`^Time: `) name every frame's file. A 16×16, 2-sample copy of fig02.blend.
"""
from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys

import pytest

from native.image_io import check_image

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
JOB_TYPE = os.path.join(ROOT, "tools", "flamenco", "gistyle_render.js")
MANAGER = os.path.join(ROOT, "tests", "flamenco_manager.js")
BLENDER = [sys.executable, "-m", "gistyle_addon.render"]      # {blender} on the Worker
BLENDER_ARGS = "-b -y"                                          # {blenderArgs}: the Manager's default

def make_tiny(bpy, src, dst):
    """A copy of src: 16×16 PNG, PT at 2 samples, GI Stylise (made in this process's bpy)."""
    import gistyle_addon
    bpy.ops.wm.open_mainfile(filepath=str(src))
    gistyle_addon.register()
    try:
        s = bpy.context.scene
        s.render.engine = "GISTYLE"
        s.render.resolution_x = s.render.resolution_y = 16
        s.render.resolution_percentage = 100
        s.render.image_settings.file_format = "PNG"
        s.gistyle.method, s.gistyle.samples = "PT", 2
        bpy.ops.wm.save_as_mainfile(filepath=str(dst), copy=True)
    finally:
        gistyle_addon.unregister()
        bpy.ops.wm.read_factory_settings(use_empty=True)


NO_NODE = shutil.which("node") is None
pytestmark = pytest.mark.skipif(NO_NODE, reason="node is not installed (it stands for the Flamenco Manager)")


def _env():
    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


def compile_job(tmp_path, settings):
    job = tmp_path / "job.json"
    job.write_text(json.dumps({"name": "shot", "created": "2026-12-17T19:40:00", "settings": settings}))
    r = subprocess.run(["node", MANAGER, JOB_TYPE, str(job)], capture_output=True, text=True, timeout=60)
    return r


def worker_argv(cmd) -> list:
    """The process a Flamenco Worker starts for a blender-render command."""
    p = cmd["parameters"]
    assert p["exe"] == "{blender}" and p["exeArgs"] == "{blenderArgs}"
    return BLENDER + shlex.split(BLENDER_ARGS) + p["argsBefore"] + [p["blendfile"]] + p["args"]


def test_the_job_types_commands_render_every_frame(bpy_factory, tmp_path):
    blend = tmp_path / "shot.blend"
    make_tiny(bpy_factory, os.path.join(ROOT, "sample_blends", "fig02.blend"), blend)
    assert blend.exists()
    out = tmp_path / "renders"
    settings = {"frames": "1-3, 7", "chunk_size": 2, "render_output_root": str(out), "add_path_components": 0,
                "render_output_path": str(out / "shot" / "{timestamp}" / "######"), "blendfile": str(blend),
                "format": "PNG", "engine": "GISTYLE"}
    r = compile_job(tmp_path, settings)
    assert r.returncode == 0, r.stderr
    job = json.loads(r.stdout)
    assert job["label"] == "GI Stylise Render"
    assert [t["name"] for t in job["tasks"]] == ["render-1-2", "render-3,7"]
    folder = out / "shot" / "20261217T194000"
    saved = []
    for task in job["tasks"]:
        (cmd,) = task["commands"]
        assert cmd["name"] == "blender-render"
        argv = worker_argv(cmd)
        assert argv[len(BLENDER):len(BLENDER) + 3] == ["-b", "-y", str(blend)] and "-E" in argv
        proc = subprocess.run(argv, cwd=ROOT, capture_output=True, text=True, timeout=300, env=_env())
        assert proc.returncode == 0, (proc.stdout + proc.stderr)[-3000:]
        lines = proc.stdout.splitlines()
        saved += [ln[len("Saved: '"):-1] for ln in lines if ln.startswith("Saved: '")]
        assert sum(ln.startswith("Time: ") for ln in lines) == 2        # a Worker's task steps
    assert saved == [str(folder / f"{f:06d}.png") for f in (1, 2, 3, 7)]
    for p in saved:
        assert check_image(p)[:2] == (16, 16)


def test_the_job_type_refuses_what_gi_stylise_cannot_render(tmp_path):
    base = {"frames": "1", "chunk_size": 1, "render_output_root": "/r", "add_path_components": 0,
            "render_output_path": "/r/######", "blendfile": "/b.blend", "format": "PNG", "engine": "GISTYLE"}
    r = compile_job(tmp_path, {**base, "format": "FFMPEG"})
    assert r.returncode != 0 and "GI Stylise writes" in r.stderr
    r = compile_job(tmp_path, {**base, "engine": "CYCLES"})
    assert r.returncode != 0 and "renders with CYCLES" in r.stderr
