"""The core on numpy 1.26 (this venv, Python 3.11) and numpy 2 (the bpy 5.2.3 venv, Python 3.13)
renders the same image for the same scene, settings and seed.

NEP 50 (numpy 2) changed how Python scalars and numpy scalars promote with float32 arrays: in
numpy 1.x `float32_array * np.float64(2)` stays float32, in 2.x it becomes float64, and a
kernel fed float64 instead of float32 compiles another specialisation with other rounding. Every
method renders here on both, with glossy, glass, remapping, an area and a point light, and the
images must be bit-identical: the arithmetic is the same on both (measured: all nine methods
identical, numpy 1.26.4 + numba 0.62.1 against numpy 2.5.5 + numba 0.68.1). A difference is a
dtype that depends on the numpy version.

Audit behind it: numpy 1.26's `np._set_promotion_state("weak_and_warn")` warns wherever NEP 50
would change a result's dtype; run over the core's tests and every method it flagged only
`np.where(hit, t_float32, np.inf).astype(np.float64)` (photons.py, ftv.py), which gave the same
values either way and now casts first.
"""
from __future__ import annotations

import json
import os
import subprocess

import numpy as np

import blenders
from native import Light, Material, Settings, render, shapes
from native.integrators import registry
from scenes import sphere_on_floor

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SETTINGS = dict(samples=4, seed=5, ftv_photons=2000, ftv_iterations=3, ftv_rays_per_pixel=2, ftv_glossy_samples=2)

SCRIPT = """
import json, sys
import numpy as np
from native import Scene, Settings, render
from native.integrators import registry
job = json.loads(sys.argv[1])
scene = Scene.load(job["scene"])
images = {m: render(scene, Settings(method=m, **job["settings"])).image for m in sorted(registry.INTEGRATORS)}
np.savez(job["out"], numpy=np.array(np.__version__), **images)
"""


def _scene():
    s = sphere_on_floor(remap=True, ramp=[[0.1, 0.2, 0.8], [1.0, 0.9, 0.2]], res=20, floor_glossy=0.3)
    glass = s.add_material(Material("Glass", diffuse=(0.0, 0.0, 0.0), glass=(1.0, 1.0, 1.0), glass_alpha=0.05))
    p, n = shapes.uv_sphere((-1.6, 0.5, 0.6), 0.6, 24, 12)
    s.add_mesh(p, n, glass, s.add_object("Glass"))
    m = np.eye(4)
    m[:3, 3] = [-2.0, -1.0, 3.0]
    s.lights.append(Light(type="POINT", color=(40.0, 30.0, 20.0), matrix=m, radius=0.1, name="Point"))
    return s


def test_same_image_on_numpy_1_and_2(tmp_path):
    scene = _scene()
    path = str(tmp_path / "scene.npz")
    scene.save(path)
    b52 = blenders.get("5.2")
    out = str(tmp_path / "numpy2.npz")
    proc = subprocess.run([b52.python, "-c", SCRIPT, json.dumps({"scene": path, "settings": SETTINGS, "out": out})],
                          cwd=ROOT, capture_output=True, text=True, timeout=900, env=blenders.clean_env())
    assert proc.returncode == 0, proc.stderr[-3000:]
    theirs = np.load(out)
    assert np.__version__.startswith("1.") and str(theirs["numpy"]).startswith("2."), \
        (np.__version__, str(theirs["numpy"]))
    assert set(theirs.files) - {"numpy"} == set(registry.INTEGRATORS)
    differ = []
    for method in sorted(registry.INTEGRATORS):
        ours = render(scene, Settings(method=method, **SETTINGS)).image
        assert ours.dtype == theirs[method].dtype == np.float32 and np.isfinite(ours).all()
        assert ours[..., :3].mean() > 0, f"{method}: black image"
        if not np.array_equal(ours, theirs[method]):
            d = np.abs(ours.astype(np.float64) - theirs[method])
            differ.append(f"{method}: {np.count_nonzero(d)} values differ, largest {d.max():.3g}")
    assert not differ, "numpy 1.26 and numpy 2 rendered different images:\n" + "\n".join(differ)
