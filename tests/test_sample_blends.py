"""sample_blends/: make_scenes.py runs, and each committed .blend holds the scene it should."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

import bpy  # noqa: E402

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BLENDS = os.path.join(REPO, "sample_blends")
SCRIPT = os.path.join(BLENDS, "make_scenes.py")

# name -> (resolution, remapping objects -> (ramp interpolation, colour at u=0, colour at u=1),
#          other objects that must exist, lights (name -> type), scene.gistyle.method)
HUE = ("LINEAR", (0, 0, 1), (1, 0, 0))
WHITE = ("LINEAR", (1, 1, 1), (1, 1, 1))
EXPECTED = {
    "fig02": ((512, 512), {"Sphere": HUE}, {"Floor"}, {"KeyLight": "AREA", "FillLight": "AREA"}, "ACP"),
    "fig04": ((960, 540), {"Cylinder": WHITE, "CubeA": WHITE, "CubeB": WHITE, "BumpySphere": WHITE},
              {"Floor"}, {"Light": "AREA"}, "ACP"),
    "fig10": ((512, 512), {"RemapSphere": ("CONSTANT", (0.08, 0.12, 0.45), (1.0, 0.85, 0.25))},
              {"Floor", "GlassSphere"}, {"SphereLight": "POINT"}, "FTV"),
    "fig11": ((512, 512), {"RemapSphere": ("CONSTANT", (0.45, 0.05, 0.1), (1.0, 0.75, 0.35))},
              {"Floor", "GlassSlab"}, {"Light": "AREA"}, "FTV"),
    "fig12": ((512, 512), {"SphereRed": ("CONSTANT", (0.35, 0.02, 0.02), (1.0, 0.3, 0.25)),
                           "SphereGreen": ("CONSTANT", (0.02, 0.25, 0.05), (0.4, 1.0, 0.35))},
              {"Floor", "Ceiling", "BackWall", "LeftWall", "RightWall"}, {"CeilingLight": "AREA"}, "FTV"),
    "fig13": ((512, 256), {"RemapSphere": ("CONSTANT", (0.75, 0.08, 0.06), (1.0, 0.85, 0.2))},
              {"Water", "Pillar"}, {"Sun": "AREA"}, "FTV"),
    "lights64": ((512, 256), {}, {"Floor", "BackWall"} | {f"Pillar{k}" for k in range(8)},
                 {f"Light{k:02d}": "POINT" for k in range(64)}, "PT"),
    "principled": ((512, 256), {}, {"Floor"} | {f"Sphere{k}" for k in range(5)}, {"Sun": "SUN"}, "PT"),
}


def test_make_scenes_runs(tmp_path):
    """The script builds every scene from scratch (in a fresh process, into a temporary folder)."""
    proc = subprocess.run([sys.executable, SCRIPT, "--out", str(tmp_path)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    made = sorted(p.name for p in tmp_path.iterdir())
    assert made == sorted(f"{n}.blend" for n in EXPECTED)
    for name in made:  # small enough to commit
        assert os.path.getsize(tmp_path / name) < 1_000_000


def test_make_scenes_rejects_unknown_names(tmp_path):
    proc = subprocess.run([sys.executable, SCRIPT, "--out", str(tmp_path), "fig99"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode != 0 and "fig99" in proc.stdout + proc.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_blend_contents(gistyle_props, name):
    (res, remaps, others, lights, method) = EXPECTED[name]
    path = os.path.join(BLENDS, name + ".blend")
    assert os.path.exists(path), f"{path} is missing: run sample_blends/make_scenes.py"
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False)
    scene = bpy.context.scene
    assert scene.render.engine == "CYCLES"
    assert (scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage) == (*res, 100)
    assert scene.camera is not None and scene.gistyle.method == method
    objs = bpy.data.objects
    for obj_name in set(remaps) | others | set(lights):
        assert obj_name in objs, f"{name}: object {obj_name} is missing"
    assert {o.name for o in objs if o.gistyle.remap} == set(remaps)
    for obj_name, (interp, c0, c1) in remaps.items():
        table, lookup = gistyle_props.ramp_table(objs[obj_name], 64)
        assert lookup == ("CONSTANT" if interp == "CONSTANT" else "LINEAR")
        assert objs[obj_name].gistyle.ramp.color_ramp.interpolation == interp
        assert np.allclose(table[0], c0, atol=1e-6) and np.allclose(table[-1], c1, atol=1e-6)
        g = objs[obj_name].gistyle
        assert 0.0 <= g.y_min < g.y_max
    for light_name, kind in lights.items():
        assert objs[light_name].data.type == kind
    if name == "fig10":
        assert objs["SphereLight"].data.shadow_soft_size > 0 and not objs["SphereLight"].data.use_soft_falloff
    if name == "lights64":
        sizes = {objs[n].data.shadow_soft_size for n in lights}
        assert sizes == {0.05} or np.allclose(sorted(sizes), 0.05), sizes
        assert not any(objs[n].data.use_soft_falloff for n in lights)
    if name in ("fig04", "fig13"):
        mods = {m.type for o in objs for m in o.modifiers}
        assert "DISPLACE" in mods
    # Plain GGX everywhere (Cycles then matches a single-scatter tracer) but in `principled`, which
    # keeps Blender's default Multiscatter GGX.
    for mat in bpy.data.materials:
        for node in mat.node_tree.nodes:
            if node.type in ("BSDF_GLOSSY", "BSDF_GLASS", "BSDF_PRINCIPLED"):
                want = "MULTI_GGX" if name == "principled" else "GGX"
                assert node.distribution == want, f"{name}: {mat.name}/{node.name} uses {node.distribution}"


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_blend_exports_cleanly(gistyle_props, name):
    from gistyle_addon.export import export_scene
    bpy.ops.wm.open_mainfile(filepath=os.path.join(BLENDS, name + ".blend"), load_ui=False)
    scene, warnings = export_scene(bpy.context.evaluated_depsgraph_get())
    assert warnings == []
    assert scene.validate() == []
    assert 0 < scene.triangle_count < 300_000
    assert {o.name for o in scene.objects if o.remap.enabled} == set(EXPECTED[name][1])
    assert len(scene.lights) == len(EXPECTED[name][3])


def test_cycles_reference_render_and_cache(tmp_path):
    """cycles_ref: a tiny render (24×24, 4 spp), row 0 at the top, cached by content and parameters."""
    from tests.cycles_ref import render_cycles
    blend = os.path.join(BLENDS, "fig10.blend")
    img, info = render_cycles(blend, 24, 20, 4, cache_dir=tmp_path, return_info=True)
    assert img.shape == (20, 24, 3) and img.dtype == np.float32 and np.isfinite(img).all()
    assert not info["cached"] and info["render_seconds"] > 0 and os.path.exists(info["path"])
    # fig10: black world above the horizon, a lit floor at the bottom of the frame.
    assert img[0].max() == 0.0 and img[-1].mean() > 0.05
    again, info2 = render_cycles(blend, 24, 20, 4, cache_dir=tmp_path, return_info=True)
    assert info2["cached"] and info2["key"] == info["key"] and np.array_equal(again, img)
    other = render_cycles(blend, 24, 20, 4, seed=1, cache_dir=tmp_path, return_info=True)[1]
    assert other["key"] != info["key"] and not other["cached"]
