"""The extension zip: vendoring rules, build + validate, and install + render in a fresh bpy.

The install test runs in a subprocess with BLENDER_USER_RESOURCES pointing at a temporary folder
(nothing touches the user's Blender), installs the zip with
bpy.ops.extensions.package_install_files, renders a tiny scene with every available method and
checks the images. Building needs the bundled wheels: cached under .cache/wheels (downloaded
once with pip from the package index). The same install test then runs on a second Blender
release, bpy 5.0.1 (GISTYLE_OTHER_BPY), in its own venv under .cache/bpy-venvs/ (made once with
pip; it fails, not skips, when the index is unreachable and the venv is not cached yet).
"""
from __future__ import annotations

import ast
import inspect
import json
import os
import subprocess
import sys
import textwrap
import zipfile

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import build_extension as bx  # noqa: E402


# ---- Import rewriting and the dependency check (no bpy) --------------------------------------------
@pytest.mark.parametrize("src, depth, expected", [
    ("import native\n", 0, "from . import native\n"),
    ("import native as n\n", 1, "from .. import native as n\n"),
    ("from native import Scene, render\n", 0, "from .native import Scene, render\n"),
    ("from native.integrators import ftv\n", 1, "from ..native.integrators import ftv\n"),
    ("import native.integrators.ftv as ftv\n", 0, "from .native.integrators import ftv as ftv\n"),
    ("from gistyle_addon.export import export_scene\n", 0, "from .export import export_scene\n"),
    ("from gistyle_addon import properties\n", 1, "from .. import properties\n"),
    ("import os, native\n", 0, "import os; from . import native\n"),
    ("def f():\n    from native.settings import (SPECS,\n        METHODS)\n", 0,
     "def f():\n    from .native.settings import SPECS, METHODS\n"),
    ("import numpy as np\nx = 'import native'\n", 0, "import numpy as np\nx = 'import native'\n"),
])
def test_rewrite_imports(src, depth, expected):
    assert bx.rewrite_imports(src, depth) == expected


def test_rewrite_rejects_dynamic_imports():
    with pytest.raises(bx.BuildError):
        bx.rewrite_imports("import importlib\nimportlib.import_module('native.scene')\n", 0)


def test_dependency_check(tmp_path):
    good = tmp_path / "good.py"
    good.write_text("import numpy\nimport bpy\nimport embreex\nimport os\nfrom . import x\n")
    bad = tmp_path / "bad.py"
    bad.write_text("import somethingunbundled\n")
    opt = tmp_path / "opt.py"
    opt.write_text("try:\n    import numba\nexcept ImportError:\n    numba = None\n")
    wheels = [bx.parse_wheel_name("embreex-4.4.0.post1-cp311-cp311-win_amd64.whl")]
    assert bx.check_dependencies([str(good)], wheels) == []
    with pytest.raises(bx.BuildError, match="somethingunbundled"):
        bx.check_dependencies([str(bad)], wheels)
    assert len(bx.check_dependencies([str(opt)], wheels)) == 1  # optional: a warning only


def test_manifest_wheels_cover_every_platform():
    import tomllib
    with open(bx.MANIFEST, "rb") as f:
        m = tomllib.load(f)
    assert m["schema_version"] == "1.0.0" and m["id"] == "gistyle" and m["type"] == "add-on"
    assert m["blender_version_min"] == "4.2.0"
    assert m["blender_version_max"] == "5.1.0", "cp311 wheels: Blender 5.1 runs Python 3.13"
    assert all(lic.startswith("SPDX:") for lic in m["license"])
    infos = [bx.parse_wheel_name(w) for w in m["wheels"]]
    for platform in m["platforms"]:
        assert any(platform in bx.wheel_platforms(w) for w in infos), platform
    # Blender 4.2 to 5.0 run Python 3.11.
    assert all(w["python"] in ("cp311", "py3") for w in infos)


# ---- Build, validate, install, render ------------------------------------------------------------------
@pytest.fixture(scope="module")
def zip_path(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    zips = bx.build(["linux-x64"], str(out), stage_dir=str(out / "stage"))
    assert len(zips) == 1
    return zips[0]


def test_zip_contents(zip_path):
    with zipfile.ZipFile(zip_path) as z:
        names = z.namelist()
        assert "blender_manifest.toml" in names and "__init__.py" in names
        assert "native/__init__.py" in names and "native/render.py" in names
        assert "engine.py" in names and "ui.py" in names
        assert "render.py" not in names and "_repo_path.py" not in names, "repository-only files"
        wheels = [n for n in names if n.startswith("wheels/")]
        binary = [w for w in wheels if not w.endswith("-none-any.whl")]
        assert binary and all("manylinux" in w for w in binary), "linux wheels only"
        manifest = z.read("blender_manifest.toml").decode()
        assert 'platforms = [\n  "linux-x64",\n]' in manifest
        # Vendored: no absolute import of the project's packages is left anywhere.
        for n in names:
            if n.endswith(".py"):
                tree = ast.parse(z.read(n).decode(), n)
                for node in ast.walk(tree):
                    if isinstance(node, ast.Import):
                        assert not any(a.name.split(".")[0] in bx.PROJECT_PACKAGES for a in node.names), n
                    elif isinstance(node, ast.ImportFrom) and node.level == 0:
                        assert (node.module or "").split(".")[0] not in bx.PROJECT_PACKAGES, n
    # One platform: embreex 15 MB, colour-science with scipy/pillow 45 MB, numba/llvmlite 60 MB.
    assert os.path.getsize(zip_path) < 130e6


def _scene_source() -> str:
    import test_addon_engine as t
    parts = [f"W, H = {t.W}, {t.H}"]
    for fn in (t.clear_scene, t._mesh_object, t.diffuse_material, t.cube, t.build_tiny_scene,
               t.exr_settings):
        parts.append(inspect.getsource(fn))
    return "\n\n".join(parts)


INSTALL_SCRIPT = """
import json, os, sys, importlib, math
import bpy, addon_utils
import numpy as np

ZIP, OUT = sys.argv[-2], sys.argv[-1]
report = {"methods": {}}
bpy.ops.extensions.package_install_files(filepath=ZIP, repo="user_default", enable_on_install=True)
mod_name = "bl_ext.user_default.gistyle"
report["enabled"] = mod_name in {m.__name__ for m in addon_utils.modules()} and \\
    addon_utils.check(mod_name)[1]
report["engine"] = "GISTYLE" in [getattr(e, "bl_idname", "") for e in bpy.types.RenderEngine.__subclasses__()]
ext = importlib.import_module(mod_name)
report["native_file"] = ext.native.__file__
registry = importlib.import_module(mod_name + ".native.integrators.registry")
import glob
sites = glob.glob(os.path.join(os.environ["BLENDER_USER_RESOURCES"], "extensions", ".local", "lib",
                               "python*", "site-packages"))
report["wheel_site"] = sorted(os.listdir(sites[0])) if sites else []
report["blender"] = bpy.app.version_string
report["numpy"] = np.__version__
report["numpy_file"] = np.__file__

%(scene_source)s

try:
    scene = build_tiny_scene(width=32, height=32, samples=4, seed=1)
    scene.objects["Cube"].gistyle.remap = True
    for method in sorted(registry.INTEGRATORS):
        scene.gistyle.method = method
        path = os.path.join(OUT, method + ".exr")
        exr_settings(scene, path)
        entry = {}
        try:
            bpy.ops.render.render(write_still=True, scene=scene.name)
        except RuntimeError as e:
            entry["error"] = str(e).strip()
        if os.path.exists(path):
            try:
                import OpenImageIO as oiio
            except ImportError:  # the bpy 4.2 module has no OpenImageIO: Blender reads it
                img = bpy.data.images.load(path)
                px = np.empty(img.size[0] * img.size[1] * img.channels, np.float32)
                img.pixels.foreach_get(px)
                px = px.reshape(img.size[1], img.size[0], img.channels)
                bpy.data.images.remove(img)
            else:
                inp = oiio.ImageInput.open(path)
                px = np.asarray(inp.read_image("float"))
                inp.close()
            entry.update(shape=list(px.shape), finite=bool(np.isfinite(px).all()), mean=float(px[..., :3].mean()))
        report["methods"][method] = entry
    report["top_level_native_imported"] = "native" in sys.modules
    report["third_party"] = {m: getattr(sys.modules.get(m), "__file__", "") or "" for m in
                             ("embreex", "colour", "scipy", "numba") if m in sys.modules}
finally:
    addon_utils.disable(mod_name, default_set=True)
    report["unregistered"] = "GISTYLE" not in [getattr(e, "bl_idname", "") for e in
                                               bpy.types.RenderEngine.__subclasses__()
                                               if getattr(e, "is_registered", False)]
    with open(os.path.join(OUT, "report.json"), "w") as f:
        json.dump(report, f)
"""


# What a Blender binary's own Python has besides the standard library (its site-packages).
BLENDER_BUNDLED = ("numpy", "numpy.libs", "requests", "certifi", "charset_normalizer", "idna", "urllib3",
                   "zstandard")


def blender_like_path(tmp_path, site=None) -> str:
    """A PYTHONPATH with only bpy and what Blender bundles, for `python -S`.

    The venv holds embreex, colour-science, scipy, numba...: visible to the extension, they would
    hide a wheel missing from the zip. With -S and this path the extension has to bring its own.
    site: the site-packages holding bpy (default: this interpreter's).
    """
    import importlib.util
    if site is None:
        site = os.path.dirname(os.path.dirname(importlib.util.find_spec("bpy").origin))
    bpy_dir = os.path.join(site, "bpy")
    d = tmp_path / "blender_site"
    d.mkdir()
    for name in ("bpy",) + BLENDER_BUNDLED:
        src = os.path.join(site, name)
        if os.path.exists(src):
            (d / name).symlink_to(src)
    # Blender's Python also ships OpenImageIO, MaterialX, PyOpenColorIO: the bpy module keeps
    # them in its own python/lib/python3.X/site-packages.
    bundled = [os.path.join(bpy_dir, v, "python", "lib", f"python3.{sys.version_info[1]}", "site-packages")
               for v in os.listdir(bpy_dir)]
    return os.pathsep.join([str(d)] + [b for b in bundled if os.path.isdir(b)])


def install_and_render(zip_path, tmp_path, python=sys.executable, site=None) -> dict:
    """Install the zip into a fresh user folder of the bpy in `site`, render every method; the report.

    Checks what holds for every Blender version and returns the report for the rest.
    """
    user = tmp_path / "blender_user"
    user.mkdir()
    out = tmp_path / "out"
    out.mkdir()
    script = tmp_path / "install_and_render.py"
    script.write_text(INSTALL_SCRIPT % {"scene_source": textwrap.dedent(_scene_source())})
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["BLENDER_USER_RESOURCES"] = str(user)
    env["PYTHONPATH"] = blender_like_path(tmp_path, site)
    # cwd outside the repository: the extension must not find the repository's `native`; -S: no
    # venv site-packages, the extension's wheels must provide every third-party module.
    proc = subprocess.run([python, "-S", str(script), zip_path, str(out)], cwd=str(tmp_path),
                          capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    report = json.loads((out / "report.json").read_text())
    assert report["enabled"] and report["engine"] and report["unregistered"]
    assert report["native_file"].startswith(str(user)), "the extension's own copy of the core"
    for module, where in report["third_party"].items():
        assert where.startswith(str(user)), f"{module} came from {where}, not from the extension's wheels"
    assert not report["top_level_native_imported"]
    # Blender unpacked the bundled wheels into the extensions' site-packages.
    for module in ("embreex", "colour", "scipy", "numba", "llvmlite"):
        assert module in report["wheel_site"], report["wheel_site"]
    assert report["methods"], "no method available"
    for method, entry in report["methods"].items():
        assert "error" not in entry, f"{method}: {entry.get('error')}"
        assert entry["shape"] == [32, 32, 4] and entry["finite"], (method, entry)
        assert entry["mean"] > 0, f"{method}: black image"
    return report


def test_install_and_render_every_method(zip_path, tmp_path):
    report = install_and_render(zip_path, tmp_path)
    import bpy
    assert report["blender"] == bpy.app.version_string


# ---- A second Blender version ------------------------------------------------------------------------
# The issue asks for CI on bpy 4.5 (the venv) and one other release. Blender 5.0 is the other one:
# the newest Python 3.11 release, with the most API change against 4.5 (4.2 LTS is closer).
# GISTYLE_OTHER_BPY overrides the version (e.g. 4.2.23). Its bpy comes from the package index into
# a venv of its own under .cache/bpy-venvs/ (gitignored; made once, ~380 MB download, then reused).
OTHER_BPY = os.environ.get("GISTYLE_OTHER_BPY", "5.0.1")
BPY_VENVS = os.path.join(ROOT, ".cache", "bpy-venvs")


def bpy_venv(version: str):
    """(python, site-packages) of .cache/bpy-venvs/bpy-<version>: a venv with only bpy==version and what
    bpy itself requires (pip resolves that: numpy, cython, requests, zstandard), with numpy < 2 as
    every Python 3.11 Blender (4.2-5.0) ships (bpy 4.4+ say so; bpy 4.2's wheel does not, and pip
    would take numpy 2.x). Made on first use, under a lock, and marked complete only once pip
    succeeded; an unfinished one is remade.

    Fails (never skips) when the package index cannot deliver: CI must not pass untested.
    """
    import fcntl
    import shutil
    import time
    os.makedirs(BPY_VENVS, exist_ok=True)
    venv = os.path.join(BPY_VENVS, f"bpy-{version}")
    marker = os.path.join(venv, "gistyle-complete")
    site = os.path.join(venv, "lib", f"python3.{sys.version_info[1]}", "site-packages")
    python = os.path.join(venv, "bin", "python")
    with open(os.path.join(BPY_VENVS, f"bpy-{version}.lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if os.path.isfile(marker):
            return python, site
        shutil.rmtree(venv, ignore_errors=True)
        t0 = time.perf_counter()
        steps = [
            [getattr(sys, "_base_executable", sys.executable), "-m", "venv", venv],
            [python, "-m", "pip", "install", "--disable-pip-version-check",
             "--only-binary=:all:", f"bpy=={version}", "numpy<2"],
        ]
        for cmd in steps:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
            if proc.returncode != 0:
                pytest.fail(f"could not make the bpy {version} venv in {venv} ({' '.join(cmd[2:])}): "
                            f"{proc.stdout[-2000:]}{proc.stderr[-2000:]}\n"
                            "This test needs the package index once (then .cache/bpy-venvs is reused).",
                            pytrace=False)
        with open(marker, "w") as f:
            f.write(f"made in {time.perf_counter() - t0:.0f} s\n")
    return python, site


def test_install_and_render_other_blender(request, tmp_path):
    """The same install + render-every-method check on a second Blender (bpy 5.0.1 by default),
    with that release's own numpy: the bundled wheels (scipy, numba, embreex) must load on it."""
    python, site = bpy_venv(OTHER_BPY)  # first: an unreachable index fails here, before zip_path skips
    zip_path = request.getfixturevalue("zip_path")
    report = install_and_render(zip_path, tmp_path, python=python, site=site)
    assert report["blender"].split()[0] == OTHER_BPY, report["blender"]
    # Blender's own numpy (the venv's, as pip resolved bpy's requirement), not one from a wheel.
    assert os.path.realpath(report["numpy_file"]).startswith(site), report["numpy_file"]


def test_legacy_addon_finds_the_core(tmp_path):
    """gistyle_addon/ linked into a scripts/addons folder finds native/ in its checkout."""
    addons = tmp_path / "addons"
    addons.mkdir()
    (addons / "gistyle_addon").symlink_to(os.path.join(ROOT, "gistyle_addon"))
    code = (f"import sys; sys.path.insert(0, {str(addons)!r}); import gistyle_addon, native; "
            "print(native.__file__); print(gistyle_addon.bl_info['name'])")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run([sys.executable, "-c", code], cwd=str(tmp_path), capture_output=True, text=True,
                          timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    native_file, name = proc.stdout.split()[:2]
    assert native_file == os.path.join(ROOT, "native", "__init__.py") and name == "GI"
