"""The extension zip: vendoring rules, build + validate, and install + render in fresh Blenders.

The install test runs in a subprocess with BLENDER_USER_RESOURCES pointing at a temporary folder
(nothing touches the user's Blender), installs the zip with
bpy.ops.extensions.package_install_files, renders a tiny scene with every available method and
checks the images, then renders a sample scene with PT through the engine and compares its mean
with that Blender's own Cycles. It runs on both Python lines the zip supports (tests/blenders.py):
bpy 4.5 (this venv: Python 3.11, numpy 1.26) and bpy 5.2.3 LTS (Python 3.13, numpy 2, a venv of
its own under .cache/bpy-venvs/, made once with pip; it fails, not skips, when Python 3.13 or the
package index is missing). Building needs the bundled wheels: cached under .cache/wheels
(downloaded once with pip from the package index; it fails, not skips, without them).
"""
from __future__ import annotations

import ast
import concurrent.futures
import glob
import inspect
import json
import os
import subprocess
import sys
import textwrap
import zipfile

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools"))
sys.path.insert(0, os.path.join(ROOT, "tests"))

import build_extension as bx  # noqa: E402
import blenders  # noqa: E402
from cycles_ref import _configure as configure_like_cycles_ref, _read_exr, render_cycles_seeds  # noqa: E402,F401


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
    win311 = dict(platforms=("windows-x64",), pythons=((3, 11),))
    assert bx.check_dependencies([str(good)], wheels, **win311) == []
    with pytest.raises(bx.BuildError, match="somethingunbundled"):
        bx.check_dependencies([str(bad)], wheels, **win311)
    assert len(bx.check_dependencies([str(opt)], wheels, **win311)) == 1  # optional: a warning only
    # A wheel for one Python does not serve the other.
    with pytest.raises(bx.BuildError, match=r"embreex for windows-x64 Python 3\.13"):
        bx.check_dependencies([str(good)], wheels, platforms=("windows-x64",), pythons=((3, 11), (3, 13)))


@pytest.mark.parametrize("name, platform, python, served", [
    ("embreex-4.4.0.post1-cp313-cp313-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl", "linux-x64", (3, 13), True),
    ("embreex-4.4.0.post1-cp313-cp313-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl", "linux-x64", (3, 11), False),
    ("embreex-4.4.0.post1-cp313-cp313-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl", "windows-x64", (3, 13), False),
    ("numba-0.62.1-cp311-cp311-macosx_10_15_x86_64.whl", "macos-x64", (3, 11), True),
    ("numba-0.62.1-cp311-cp311-macosx_10_15_x86_64.whl", "macos-arm64", (3, 11), False),
    ("pillow-13.0.0-cp311-cp311-macosx_11_0_universal2.whl", "macos-arm64", (3, 11), True),
    ("colour_science-0.4.6-py3-none-any.whl", "windows-x64", (3, 13), True),
    ("x-1.0-cp311-abi3-win_amd64.whl", "windows-x64", (3, 13), True),     # stable ABI: 3.11 and newer
    ("x-1.0-cp311-abi3-win_amd64.whl", "windows-x64", (3, 10), False),
])
def test_wheel_serves_as_blender_picks(name, platform, python, served):
    assert bx.wheel_serves(bx.parse_wheel_name(name), platform, python) is served


def _manifest() -> dict:
    import tomllib
    with open(bx.MANIFEST, "rb") as f:
        return tomllib.load(f)


def _sources() -> list:
    return [os.path.join(d, f) for top in ("gistyle_addon", "native") for d, _, fs in os.walk(os.path.join(ROOT, top))
            for f in fs if f.endswith(".py")]


def test_manifest_covers_every_platform_and_python():
    m = _manifest()
    assert m["schema_version"] == "1.0.0" and m["id"] == "gistyle" and m["type"] == "add-on"
    assert m["blender_version_min"] == "4.2.0"
    assert "blender_version_max" not in m, "no Blender release is known to break"
    assert all(lic.startswith("SPDX:") for lic in m["license"])
    assert m["platforms"] == ["linux-x64", "windows-x64", "macos-arm64", "macos-x64"]
    infos = [bx.parse_wheel_name(w) for w in m["wheels"]]
    assert {p for w in infos for p in bx.wheel_pythons(w)} == {(3,), (3, 11), (3, 13)}
    # Every required import of the add-on and the core, on every platform, under both Pythons.
    assert bx.check_dependencies(_sources(), infos, m["platforms"], bx.PYTHONS) == []
    # Per platform and Python exactly one wheel of each distribution: Blender would install it.
    for platform in m["platforms"]:
        for py in bx.PYTHONS:
            names = [bx._dist(w["name"]) for w in infos if bx.wheel_serves(w, platform, py)]
            assert sorted(names) == sorted(set(names)), (platform, py, names)


def test_build_refuses_a_missing_python():
    """Without one cp313 wheel (scipy for Windows) the build stops before staging anything."""
    infos = [bx.parse_wheel_name(w) for w in _manifest()["wheels"]]
    gap = [w for w in infos if not (w["name"] == "scipy" and w["python"] == "cp313" and "win_amd64" in w["platforms"])]
    assert len(gap) == len(infos) - 1
    with pytest.raises(bx.BuildError, match=r"'colour'.*scipy for windows-x64 Python 3\.13"):
        bx.check_dependencies(_sources(), gap, ["linux-x64", "windows-x64"], bx.PYTHONS)


# ---- Build, validate, install, render ------------------------------------------------------------------
@pytest.fixture(scope="module")
def zip_path(tmp_path_factory):
    """The linux-x64 zip. Fails (never skips) when a wheel is neither cached nor downloadable."""
    out = tmp_path_factory.mktemp("dist")
    try:
        zips = bx.build(["linux-x64"], str(out), stage_dir=str(out / "stage"))
    except bx.BuildError as e:
        pytest.fail(f"the extension did not build (the wheels are fetched once into .cache/wheels): {e}",
                    pytrace=False)
    assert len(zips) == 1
    return zips[0]


def test_zip_contents(zip_path):
    with zipfile.ZipFile(zip_path) as z:
        names = z.namelist()
        assert "blender_manifest.toml" in names and "__init__.py" in names
        assert "native/__init__.py" in names and "native/render.py" in names
        assert "engine.py" in names and "ui.py" in names
        assert "render.py" not in names and "_repo_path.py" not in names, "repository-only files"
        data = sorted(os.path.relpath(f, ROOT) for f in glob.glob(os.path.join(ROOT, "native", "data", "*")))
        assert data and set(data) <= set(names), sorted(set(data) - set(names))
        wheels = [n for n in names if n.startswith("wheels/")]
        binary = [w for w in wheels if not w.endswith("-none-any.whl")]
        assert binary and all("manylinux" in w for w in binary), "linux wheels only"
        assert {w.split("-")[2] for w in binary} == {"cp311", "cp313"}, "both Pythons"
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
    # One platform, per Python: embreex 15 MB, scipy/pillow 42 MB, numba/llvmlite 60-64 MB; colour-science,
    # imageio and typing-extensions 3 MB once (240.5 MB in all).
    assert os.path.getsize(zip_path) < 260e6


def _scene_source() -> str:
    import test_addon_engine as t
    parts = [f"W, H = {t.W}, {t.H}"]
    for fn in (t.clear_scene, t._mesh_object, t.diffuse_material, t.cube, t.build_tiny_scene,
               t.exr_settings):
        parts.append(inspect.getsource(fn))
    return "\n\n".join(parts)


INSTALL_SCRIPT = """
import json, os, sys, importlib, glob, time
import bpy, addon_utils
import numpy as np

JOB = json.loads(sys.argv[-1])
ZIP, OUT = JOB["zip"], JOB["out"]
report = {"methods": {}, "pt_sample": [], "seconds": {}}
t0 = time.perf_counter()
bpy.ops.extensions.package_install_files(filepath=ZIP, repo="user_default", enable_on_install=True)
mod_name = "bl_ext.user_default.gistyle"
report["enabled"] = mod_name in {m.__name__ for m in addon_utils.modules()} and \\
    addon_utils.check(mod_name)[1]
report["engine"] = "GISTYLE" in [getattr(e, "bl_idname", "") for e in bpy.types.RenderEngine.__subclasses__()]
ext = importlib.import_module(mod_name)
report["native_file"] = ext.native.__file__
import pkgutil
report["unimportable"] = []
for m in pkgutil.walk_packages(ext.native.__path__, mod_name + ".native."):
    try:
        importlib.import_module(m.name)
    except Exception as e:
        report["unimportable"].append(f"{m.name}: {e}")
sites = glob.glob(os.path.join(os.environ["BLENDER_USER_RESOURCES"], "extensions", ".local", "lib",
                               "python*", "site-packages"))
report["wheel_site"] = sorted(os.listdir(sites[0])) if sites else []
report["blender"] = bpy.app.version_string
report["python"] = list(sys.version_info[:2])
report["numpy"] = np.__version__
report["numpy_file"] = np.__file__

%(scene_source)s

def read(path):
    try:
        import OpenImageIO as oiio
    except ImportError:  # the bpy 4.2 module has no OpenImageIO: Blender reads it
        img = bpy.data.images.load(path)
        px = np.empty(img.size[0] * img.size[1] * img.channels, np.float32)
        img.pixels.foreach_get(px)
        px = px.reshape(img.size[1], img.size[0], img.channels)
        bpy.data.images.remove(img)
        return px
    inp = oiio.ImageInput.open(path)
    px = np.asarray(inp.read_image("float"))
    inp.close()
    return px

report["seconds"]["install"] = time.perf_counter() - t0
try:
    t0 = time.perf_counter()
    scene = build_tiny_scene(width=32, height=32, samples=4, seed=1)
    scene.objects["Cube"].gistyle.remap = True
    for method in JOB["methods"]:
        scene.gistyle.method = method
        path = os.path.join(OUT, method + ".exr")
        exr_settings(scene, path)
        entry = report["methods"][method] = {}
        try:
            bpy.ops.render.render(write_still=True, scene=scene.name)
        except RuntimeError as e:
            entry["error"] = str(e).strip()
        entry["written"] = os.path.exists(path)
    for method, entry in report["methods"].items():
        if entry.pop("written"):
            px = read(os.path.join(OUT, method + ".exr"))
            entry.update(shape=list(px.shape), finite=bool(np.isfinite(px).all()), mean=float(px[..., :3].mean()))
    report["seconds"]["methods"] = time.perf_counter() - t0
    # PT through the engine on a sample scene, set up as tests/cycles_ref.py sets up Cycles.
    t0 = time.perf_counter()
    sys.path.insert(0, JOB["tests"])
    from cycles_ref import _configure
    for seed in JOB["pt_seeds"]:
        bpy.ops.wm.open_mainfile(filepath=JOB["blend"], load_ui=False)
        scene = bpy.context.scene
        path = os.path.join(OUT, f"pt_{seed}.exr")
        _configure(scene, dict(JOB["pt"], seed=seed, out=path))
        scene.render.engine = "GISTYLE"
        for key, value in dict(JOB["gistyle"], seed=seed).items():
            setattr(scene.gistyle, key, value)
        bpy.ops.render.render(write_still=True, scene=scene.name)
        report["pt_sample"].append(path)
    report["seconds"]["pt_sample"] = time.perf_counter() - t0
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


# What a Blender binary's own Python has besides the standard library (its site-packages): what
# the bpy module requires (5.2 adds attrs and cattrs, for remote asset libraries).
BLENDER_BUNDLED = ("numpy", "numpy.libs", "requests", "certifi", "charset_normalizer", "idna", "urllib3",
                   "zstandard", "attrs", "cattrs")


def blender_like_path(tmp_path, blender) -> str:
    """A PYTHONPATH with only bpy and what Blender bundles, for `python -S`.

    The venvs hold embreex, colour-science, scipy, numba...: visible to the extension, they would
    hide a wheel missing from the zip. With -S and this path the extension has to bring its own.
    """
    bpy_dir = os.path.join(blender.site, "bpy")
    d = tmp_path / "blender_site"
    d.mkdir()
    for name in ("bpy",) + BLENDER_BUNDLED:
        src = os.path.join(blender.site, name)
        if os.path.exists(src):
            (d / name).symlink_to(src)
    # Blender's Python also ships OpenImageIO, MaterialX, PyOpenColorIO: the bpy module keeps
    # them in its own python/lib/python3.X/site-packages.
    bundled = glob.glob(os.path.join(bpy_dir, "*", "python", "lib", "python3.*", "site-packages"))
    return os.pathsep.join([str(d)] + sorted(b for b in bundled if os.path.isdir(b)))


# PT against Cycles on one sample scene: test_cycles_match's set-up (48², 32 spp, 8 replicates with
# seeds 0..7, box filter, bounces 8/4/4/8), so the 4.5 side reuses its cached Cycles renders.
PT_BLEND = os.path.join(ROOT, "sample_blends", "fig02.blend")
PT_REPS, PT_SPP, PT_RES = 8, 32, 48
PT_BOUNCES = dict(max_bounces=8, diffuse=4, glossy=4, transmission=8)
PT_CYCLES = dict(width=PT_RES, height=PT_RES, samples=PT_SPP, threads=2, **PT_BOUNCES)
PT_GISTYLE = dict(method="PT", samples=PT_SPP, filter_type="BOX", max_bounces=8, diffuse_bounces=4,
                  glossy_bounces=4, transmission_bounces=8)


# What each Blender renders through the installed zip, on a tiny scene (and PT on fig02 against
# its Cycles). Every module of the zip's core is imported in each (a module the zip lacks fails
# there) and test_zip_contents finds native/data's files in it; the methods themselves are the same
# code on every Blender (test_numpy2 renders every method on numpy 2 and Python 3.13), and each
# method compiles its own kernels: minutes per Blender.
INSTALL_METHODS = ["PT"]


def start_install(zip_path, tmp_path, blender) -> tuple:
    """Start a subprocess that installs the zip into a fresh user folder of `blender`, renders
    INSTALL_METHODS on a tiny scene and PT on the sample scene, and a thread that
    renders that Blender's Cycles references (cycles_seeds): (process, blender, user folder, out
    folder, Cycles future)."""
    user = tmp_path / "blender_user"
    user.mkdir()
    out = tmp_path / "out"
    out.mkdir()
    script = tmp_path / "install_and_render.py"
    script.write_text(INSTALL_SCRIPT % {"scene_source": textwrap.dedent(_scene_source())})
    job = {"zip": zip_path, "out": str(out), "tests": os.path.join(ROOT, "tests"), "blend": PT_BLEND,
           "pt_seeds": list(range(PT_REPS)), "pt": PT_CYCLES, "gistyle": PT_GISTYLE,
           "methods": INSTALL_METHODS}
    env = blenders.clean_env(BLENDER_USER_RESOURCES=str(user), PYTHONPATH=blender_like_path(tmp_path, blender))
    # cwd outside the repository: the extension must not find the repository's `native`; -S: no
    # venv site-packages, the extension's wheels must provide every third-party module.
    proc = subprocess.Popen([blender.python, "-S", str(script), json.dumps(job)], cwd=str(tmp_path),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    return proc, blender, user, out, _CYCLES_POOL.submit(cycles_seeds, blender)


_CYCLES_POOL = concurrent.futures.ThreadPoolExecutor(1)


def cycles_seeds(blender) -> np.ndarray:
    """(PT_REPS, PT_RES, PT_RES, 3) float64: `blender`'s Cycles on PT_BLEND, seeds 0..PT_REPS − 1."""
    return np.stack([img for img, _ in render_cycles_seeds(
        PT_BLEND, PT_RES, PT_RES, PT_SPP, range(PT_REPS), **PT_BOUNCES, python=blender.python)]).astype(np.float64)


def finish_install(started) -> dict:
    """Wait for start_install's process; checks what holds for every Blender version and returns
    the report."""
    proc, blender, user, out, _cycles = started
    try:
        stdout, stderr = proc.communicate(timeout=1200)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    proc = subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    report = json.loads((out / "report.json").read_text())
    assert report["enabled"] and report["engine"] and report["unregistered"], (report, proc.stderr[-3000:])
    assert report["blender"].split()[0] == blender.bpy_version, report["blender"]
    assert report["native_file"].startswith(str(user)), "the extension's own copy of the core"
    for module, where in report["third_party"].items():
        assert where.startswith(str(user)), f"{module} came from {where}, not from the extension's wheels"
    assert not report["top_level_native_imported"]
    # Blender's own numpy (the venv's, as pip resolved bpy's requirement), not one from a wheel.
    assert os.path.realpath(report["numpy_file"]).startswith(os.path.realpath(blender.site)), report["numpy_file"]
    # Blender unpacked exactly the wheels for its Python (docs/blender-versions.md, "How Blender picks the wheels").
    python = tuple(report["python"])
    m = _manifest()
    want = {f"{w['name']}-{w['version']}.dist-info" for w in map(bx.parse_wheel_name, m["wheels"])
            if bx.wheel_serves(w, "linux-x64", python)}
    got = {n for n in report["wheel_site"] if n.endswith(".dist-info")}
    assert got == want, (python, sorted(got ^ want))
    assert not report["unimportable"], report["unimportable"]
    assert report["methods"], "no method available"
    for method, entry in report["methods"].items():
        assert "error" not in entry, f"{method}: {entry.get('error')}"
        assert entry["shape"] == [32, 32, 4] and entry["finite"], (method, entry)
        assert entry["mean"] > 0, f"{method}: black image"
    return report


@pytest.fixture(scope="module", params=blenders.NAMES)
def blender(request):
    return blenders.get(request.param)


@pytest.fixture(scope="module")
def installs(request, zip_path, tmp_path_factory):
    """start_install for every Blender the selected cases of test_install_imports_and_renders
    name, all started at once (each compiles the installed core's numba kernels on one core: the
    two run side by side); {name: started, or the error blenders.get raised}."""
    started = {}
    for name in blenders.NAMES:
        if not any(getattr(it, "module", None) is request.module and
                   getattr(getattr(it, "callspec", None), "params", {}).get("blender") == name
                   for it in request.session.items):
            continue
        try:
            started[name] = start_install(zip_path, tmp_path_factory.mktemp(f"install-{name}"), blenders.get(name))
        except (Exception, pytest.fail.Exception) as e:  # that Blender's case reports it
            started[name] = e
    yield started
    for job in started.values():
        if isinstance(job, tuple) and job[0].poll() is None:
            job[0].kill()
            job[0].wait()


def test_install_imports_and_renders(blender, installs):
    """The zip in bpy 4.5 (Python 3.11, numpy 1.26) and bpy 5.2.3 (Python 3.13, numpy 2): every
    module of its core imports, INSTALL_METHODS render through the engine, finite and lit; PT's
    image mean on fig02 is within 1 % of that Blender's own Cycles (8 replicates, seeds 0..7,
    each side; the same set-up as test_cycles_match, which bounds the per-pixel differences too)."""
    if isinstance(installs[blender.name], BaseException):
        raise installs[blender.name]
    report = finish_install(installs[blender.name])
    assert sorted(report["methods"]) == sorted(INSTALL_METHODS), sorted(report["methods"])
    ours = np.stack([_read_exr(p)[..., :3] for p in report["pt_sample"]]).astype(np.float64)          # (R, H, W, 3)
    cycles = installs[blender.name][4].result()
    assert ours.shape == cycles.shape == (PT_REPS, PT_RES, PT_RES, 3) and np.isfinite(ours).all()
    m_o, m_c = ours.mean(axis=(1, 2)), cycles.mean(axis=(1, 2))                               # (R, 3)
    mo, mc = m_o.mean(axis=0), m_c.mean(axis=0)
    # Standard error of the difference from the replicates' spread (independent seeds).
    se = np.sqrt(m_o.var(axis=0, ddof=1) / PT_REPS + m_c.var(axis=0, ddof=1) / PT_REPS)
    assert np.all(4 * se < 0.01 * mc), f"too noisy to resolve 1 %: s.e. {se}, mean {mc}"
    rel = np.abs(mo - mc) / mc
    print(f"bpy {blender.bpy_version}: seconds {report['seconds']}; PT {mo} Cycles {mc} rel {rel} s.e. {se}")
    assert np.all(rel < 0.01), f"Blender {blender.bpy_version}: PT {mo}, Cycles {mc} (rel {rel}, s.e. {se})"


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
