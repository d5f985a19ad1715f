"""Build the Blender extension zip(s) of GI Stylise.

    .venv/bin/python tools/build_extension.py [--platforms linux-x64,...] [--output-dir dist]
                                              [--no-split] [--offline]

Steps:
1. Wheels. blender_manifest.toml lists the exact wheel files (the file names pin name, version,
   Python and platform). Each is taken from ./wheels/ if put there by hand (offline builds), else
   from .cache/wheels, else fetched into .cache/wheels with
   `pip download NAME==VERSION --no-deps --only-binary=:all: --python-version 3.X --platform TAG`
   (wheels are not committed). Blender bundles numpy and OpenImageIO.
2. Dependency check. Every third-party module imported by the add-on or the core must be
   bundled by Blender or come from listed wheels that serve every selected platform under every
   Python in PYTHONS (matched as Blender's installer matches them, see wheel_serves); the build
   stops otherwise.
3. Staging (build/extension/stage). gistyle_addon/* becomes the extension's top level and the
   core `native/` is copied in as the subpackage `native`; every absolute import of `native` or
   `gistyle_addon` is rewritten to a relative one ("vendorizing", as Blender's manual calls
   it), so the extension imports its own copy and never touches sys.path. The repository-only
   files (the headless CLI render.py, the legacy-add-on helper _repo_path.py) are left out.
   The staged manifest lists only the selected platforms and their wheels.
4. `blender_ext.py build` (the builder bundled with bpy, no Blender binary needed), split per
   platform unless --no-split or a single platform, then `blender_ext.py validate` on each zip.

Prints the zip paths, one per line, last.
"""
from __future__ import annotations

import argparse
import ast
import glob
import os
import re
import shutil
import subprocess
import sys
import tomllib

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MANIFEST = os.path.join(ROOT, "blender_manifest.toml")
CACHE = os.path.join(ROOT, ".cache", "wheels")
STAGE = os.path.join(ROOT, "build", "extension", "stage")
DIST = os.path.join(ROOT, "dist")

# The project's own packages: absolute imports of these are rewritten to relative ones.
PROJECT_PACKAGES = ("native", "gistyle_addon")
# Files of gistyle_addon/ that stay in the repository.
REPO_ONLY = {"render.py", "_repo_path.py"}
# Modules that Blender itself provides (its Python ships numpy and OpenImageIO).
BLENDER_PROVIDED = {
    "bpy", "bpy_extras", "bpy_types", "bmesh", "mathutils", "gpu", "gpu_extras", "bl_ui",
    "bl_operators", "bl_math", "blf", "bgl", "aud", "idprop", "imbuf", "freestyle", "addon_utils",
    "rna_prop_ui", "bl_app_override", "_bpy", "numpy", "OpenImageIO", "PyOpenColorIO", "MaterialX",
}
# Optional imports deliberately left out of the zip, with the reason (an optional import is one
# inside try/except ImportError; the code says what is missing when it is reached).
NOT_BUNDLED = {
    "distributed": "cluster renders (native/distributed/) run from a Python with requirements.txt "
                   "installed (the headless command, the Dask workers), not from Blender's own",
}
# Importable module -> wheel distribution names (normalised) that provide it.
MODULE_WHEELS = {
    "embreex": ("embreex",),
    "colour": ("colour_science", "scipy", "imageio", "pillow", "typing_extensions"),
    "numba": ("numba", "llvmlite"),
    "llvmlite": ("llvmlite",),
    "scipy": ("scipy",),
    "imageio": ("imageio", "pillow"),
    "PIL": ("pillow",),
}
# The Pythons of the Blender releases the zip supports: 3.11 is Blender 4.2-5.0, 3.13 Blender 5.1+.
PYTHONS = ((3, 11), (3, 13))
# Blender platform name -> test on a wheel platform tag.
PLATFORM_TAGS = {
    "linux-x64": lambda t: t.endswith("linux_x86_64") or (t.startswith("manylinux") and t.endswith("x86_64")),
    "linux-arm64": lambda t: ("linux" in t) and t.endswith("aarch64"),
    "windows-x64": lambda t: t == "win_amd64",
    "windows-arm64": lambda t: t == "win_arm64",
    "macos-arm64": lambda t: t.startswith("macosx") and (t.endswith("arm64") or t.endswith("universal2")),
    "macos-x64": lambda t: t.startswith("macosx") and (t.endswith("x86_64") or t.endswith("universal2")),
}


class BuildError(RuntimeError):
    pass


# ---- Wheels --------------------------------------------------------------------------------------
def parse_wheel_name(filename: str) -> dict:
    """PEP 427 file name -> name, version, python, abi, platforms (a tuple of tags)."""
    base = os.path.basename(filename)
    if not base.endswith(".whl"):
        raise BuildError(f"not a wheel: {base}")
    parts = base[:-4].split("-")
    if len(parts) == 6:  # with a build tag
        parts = parts[:2] + parts[3:]
    if len(parts) != 5:
        raise BuildError(f"malformed wheel name: {base}")
    name, version, py, abi, plat = parts
    return {"name": name, "version": version, "python": py, "abi": abi,
            "platforms": tuple(plat.split(".")), "file": base}


def wheel_platforms(info: dict) -> set:
    """The Blender platforms a wheel serves ('any' serves all)."""
    if info["platforms"] == ("any",):
        return set(PLATFORM_TAGS)
    return {p for p, test in PLATFORM_TAGS.items() if any(test(t) for t in info["platforms"])}


def wheel_pythons(info: dict) -> set:
    """The Python versions a wheel's tags name: {(3, 11)} for cp311, {(3,)} for py3 (for a
    stable-ABI cp311-abi3 wheel (3, 11) is the oldest it serves: see wheel_serves)."""
    out = set()
    for tag in info["python"].split("."):
        m = re.fullmatch(r"(cp|py)(\d)(\d*)", tag)
        if m is None:
            raise BuildError(f"{info['file']}: cannot read the Python tag {tag!r}")
        out.add((int(m.group(2)),) + ((int(m.group(3)),) if m.group(3) else ()))
    return out


def wheel_serves(info: dict, platform: str, python: tuple) -> bool:
    """Would Blender on `platform` with Python `python` (major, minor) install this wheel?

    The rule of Blender's installer (bl_pkg/bl_extension_ops.py, _extensions_wheel_filter_for_this_system,
    the same in 4.2-5.2): the platform tag must match the system (any; manylinux* of the same
    architecture, any glibc; macosx_* of the same architecture or universal2, any macOS version),
    and one of the Python tags must be the running Python: `cpXY` exactly X.Y, `py3` any 3.x, and a
    stable-ABI (abi3) `cpXY` wheel any 3.Z with Z >= Y.
    """
    if platform not in wheel_platforms(info):
        return False
    abi3 = "abi3" in info["abi"].split(".")
    for v in wheel_pythons(info):
        if len(v) == 1 and v[0] == python[0]:
            return True
        if v == tuple(python[:2]) or (abi3 and v[0] == python[0] and tuple(python[:2]) >= v):
            return True
    return False


def fetch_wheel(info: dict, cache: str, offline: bool = False) -> str:
    """Return the path of the wheel: ./wheels/ (dropped in by hand), else the cache, else pip."""
    by_hand = os.path.join(ROOT, "wheels", info["file"])
    if os.path.isfile(by_hand):
        return by_hand
    path = os.path.join(cache, info["file"])
    if os.path.isfile(path):
        return path
    if offline:
        raise BuildError(f"wheel {info['file']} is not in {cache} (and --offline)")
    os.makedirs(cache, exist_ok=True)
    cmd = [sys.executable, "-m", "pip", "download", f"{info['name']}=={info['version']}", "--no-deps",
           "--only-binary=:all:", "--dest", cache, "--quiet", "--disable-pip-version-check"]
    if info["platforms"] != ("any",):
        py = info["python"]
        cmd += ["--python-version", py[2] + "." + py[3:] if py.startswith("cp") else "3.11",
                "--implementation", py[:2], "--abi", info["abi"]]
        for tag in info["platforms"]:
            cmd += ["--platform", tag]
    print("fetching", info["file"], flush=True)
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0 or not os.path.isfile(path):
        got = sorted(os.listdir(cache))
        raise BuildError(f"pip could not fetch {info['file']}:\n{proc.stderr.strip()}\n(cache holds {got})")
    return path


# ---- Dependency check ----------------------------------------------------------------------------
def _optional(node, parents) -> bool:
    """True if an import sits in a `try` whose handlers catch ImportError (an optional dependency)."""
    for p in parents:
        if isinstance(p, ast.Try) and node in _walk_body(p.body):
            for h in p.handlers:
                names = []
                if h.type is None:
                    return True
                for t in (h.type.elts if isinstance(h.type, ast.Tuple) else [h.type]):
                    if isinstance(t, ast.Name):
                        names.append(t.id)
                if {"ImportError", "ModuleNotFoundError", "Exception"} & set(names):
                    return True
    return False


def _walk_body(body):
    for stmt in body:
        yield from ast.walk(stmt)


def third_party_imports(paths) -> dict:
    """Top-level module names imported absolutely by the files -> (required, [files])."""
    found = {}
    for path in paths:
        with open(path, encoding="utf-8") as f:
            tree = ast.parse(f.read(), path)
        parents = {}
        for node in ast.walk(tree):
            for child in ast.iter_child_nodes(node):
                parents[child] = node
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                mods = [node.module]
            else:
                continue
            chain, p = [], parents.get(node)
            while p is not None:
                chain.append(p)
                p = parents.get(p)
            optional = _optional(node, chain)
            for m in mods:
                top = m.split(".")[0]
                if top in sys.stdlib_module_names or top in PROJECT_PACKAGES or top == "__future__":
                    continue
                req, files = found.get(top, (False, []))
                found[top] = (req or not optional, files + [os.path.relpath(path, ROOT)])
    return found


def _dist(name: str) -> str:
    return re.sub(r"[-_.]+", "_", name).lower()


def check_dependencies(paths, wheel_infos, platforms=tuple(PLATFORM_TAGS), pythons=PYTHONS) -> list:
    """Raise BuildError for a required import that Blender does not provide and that the listed
    wheels do not cover on one of `platforms` under one of `pythons` (as Blender would pick them).

    Returns warnings for optional imports (inside try/except ImportError) that are not covered,
    but for those NOT_BUNDLED on purpose.
    """
    missing, warnings = [], []
    for mod, (required, files) in sorted(third_party_imports(paths).items()):
        if mod in BLENDER_PROVIDED or (mod in NOT_BUNDLED and not required):
            continue
        dists = MODULE_WHEELS.get(mod, (_dist(mod),))
        gaps = []
        for platform in platforms:
            for py in pythons:
                served = {_dist(w["name"]) for w in wheel_infos if wheel_serves(w, platform, py)}
                lacking = [d for d in dists if d not in served]
                if lacking:
                    gaps.append(f"{', '.join(lacking)} for {platform} Python {py[0]}.{py[1]}")
        if gaps:
            msg = f"'{mod}' (imported by {', '.join(sorted(set(files)))}) has no wheel: {'; '.join(gaps)}"
            (missing if required else warnings).append(msg)
    if missing:
        raise BuildError("third-party modules not bundled; add their wheels to blender_manifest.toml:\n  "
                         + "\n  ".join(missing))
    return warnings


# ---- Import rewriting ("vendorizing") -------------------------------------------------------------
def _relative(module: str, dots: str) -> str:
    """'native.scene' -> '.native.scene' (for depth 0); 'gistyle_addon.x' -> '.x' (the root)."""
    top, _, rest = module.partition(".")
    if top == "gistyle_addon":
        return dots + rest
    return dots + module


def rewrite_imports(source: str, depth: int) -> str:
    """Rewrite absolute imports of the project packages to relative ones.

    depth: how many packages deep the module sits below the extension root (0 for the root's own
    modules, 1 for export/*.py and native/__init__.py, ...). The extension root is the add-on
    package; `native` is its subpackage; `gistyle_addon.x` becomes `x` of the root.
    Raises BuildError for importlib/__import__ calls with a project module name as a string.
    """
    tree = ast.parse(source)
    dots = "." * (depth + 1)
    edits = []  # (start_line, start_col, end_line, end_col, text)

    def is_project(name):
        return name.split(".")[0] in PROJECT_PACKAGES

    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            fn = node.func
            fname = fn.attr if isinstance(fn, ast.Attribute) else getattr(fn, "id", "")
            if fname in ("import_module", "__import__") and node.args \
                    and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str) \
                    and is_project(node.args[0].value):
                raise BuildError(f"line {node.lineno}: {fname}({node.args[0].value!r}) cannot be vendorized;"
                                 " use a relative import")
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module and is_project(node.module):
            names = ", ".join(ast.unparse(a) for a in node.names)
            rel = _relative(node.module, dots)
            if rel == dots:  # "from gistyle_addon import x" -> "from . import x"
                text = f"from {dots} import {names}"
            else:
                text = f"from {rel} import {names}"
            edits.append((node.lineno, node.col_offset, node.end_lineno, node.end_col_offset, text))
        elif isinstance(node, ast.Import) and any(is_project(a.name) for a in node.names):
            parts = []
            for a in node.names:
                if not is_project(a.name):
                    parts.append(f"import {ast.unparse(a)}")
                    continue
                top, _, rest = a.name.partition(".")
                if a.asname:  # import native.x.y as z -> from .native.x import y as z
                    if rest:
                        head, _, leaf = a.name.rpartition(".")
                        parts.append(f"from {_relative(head, dots)} import {leaf} as {a.asname}"
                                     if _relative(head, dots) != dots else
                                     f"from {dots} import {leaf} as {a.asname}")
                    else:
                        if top != "native":
                            raise BuildError(f"line {node.lineno}: 'import {a.name} as ...' cannot be "
                                             "vendorized; use a relative import")
                        parts.append(f"from {dots} import native as {a.asname}")
                else:  # import native[.x.y]: binds `native`; also load the submodule
                    if top == "gistyle_addon":
                        raise BuildError(f"line {node.lineno}: 'import {a.name}' cannot be vendorized; "
                                         "use a relative import")
                    parts.append(f"from {dots} import native")
                    if rest:
                        head, _, leaf = a.name.rpartition(".")
                        parts.append(f"from {_relative(head, dots)} import {leaf} as _vendored_{leaf}")
            edits.append((node.lineno, node.col_offset, node.end_lineno, node.end_col_offset, "; ".join(parts)))
    if not edits:
        return source
    lines = source.splitlines(keepends=True)
    # Apply from the end so earlier offsets stay valid (ast columns are UTF-8 byte offsets).
    for sl, sc, el, ec, text in sorted(edits, reverse=True):
        first = lines[sl - 1].encode()
        last = lines[el - 1].encode()
        new = first[:sc] + text.encode() + last[ec:]
        lines[sl - 1:el] = [new.decode()]
    out = "".join(lines)
    ast.parse(out)  # the rewrite must stay valid Python
    return out


# ---- Staging -------------------------------------------------------------------------------------
def _copy_tree(src: str, dst: str, skip_top=()) -> list:
    """Copy src to dst without caches; returns the copied .py files (destination paths)."""
    py = []
    for dirpath, dirnames, filenames in os.walk(src):
        dirnames[:] = sorted(d for d in dirnames if d != "__pycache__" and not d.startswith("."))
        rel = os.path.relpath(dirpath, src)
        for fn in sorted(filenames):
            if fn.endswith((".pyc", ".pyo")) or (rel == "." and fn in skip_top):
                continue
            target = os.path.join(dst, rel, fn)
            os.makedirs(os.path.dirname(target), exist_ok=True)
            shutil.copy2(os.path.join(dirpath, fn), target)
            if fn.endswith(".py"):
                py.append(target)
    return py


def _toml_list(key: str, values) -> str:
    body = "".join(f'  "{v}",\n' for v in values)
    return f"{key} = [\n{body}]"


def staged_manifest(text: str, platforms, wheels) -> str:
    """The repository manifest with `platforms` and `wheels` replaced by the selection."""
    def sub(key, values, text):
        pat = re.compile(rf"^{key}\s*=\s*\[.*?\]", re.S | re.M)
        if not pat.search(text):
            raise BuildError(f"blender_manifest.toml has no '{key} = [...]' list")
        return pat.sub(lambda _m: _toml_list(key, values), text, count=1)
    text = sub("platforms", platforms, text)
    return sub("wheels", wheels, text)


def stage(platforms, offline=False, stage_dir=STAGE, cache=CACHE) -> str:
    with open(MANIFEST, "rb") as f:
        manifest = tomllib.load(f)
    known = manifest.get("platforms", [])
    for p in platforms:
        if p not in known:
            raise BuildError(f"platform {p!r} is not in the manifest's platforms {known}")
    infos = [parse_wheel_name(w) for w in manifest.get("wheels", [])]
    selected = [w for w in infos if wheel_platforms(w) & set(platforms)]
    for p in platforms:
        if not any(p in wheel_platforms(w) for w in selected if w["platforms"] != ("any",)) \
                and any(w["platforms"] != ("any",) for w in infos):
            raise BuildError(f"no binary wheel in the manifest serves platform {p}")

    if os.path.isdir(stage_dir):
        shutil.rmtree(stage_dir)
    os.makedirs(stage_dir)
    py_files = _copy_tree(os.path.join(ROOT, "gistyle_addon"), stage_dir, skip_top=REPO_ONLY)
    if os.path.exists(os.path.join(stage_dir, "native")):
        raise BuildError("gistyle_addon/ already has a 'native' entry")
    py_files += _copy_tree(os.path.join(ROOT, "native"), os.path.join(stage_dir, "native"))

    # Every third-party import must be provided (checked on the staged sources).
    for w in check_dependencies(py_files, selected, platforms):
        print("warning: optional dependency not bundled:", w, flush=True)

    for path in py_files:
        rel = os.path.relpath(path, stage_dir)
        depth = rel.count(os.sep)
        with open(path, encoding="utf-8") as f:
            src = f.read()
        try:
            new = rewrite_imports(src, depth)
        except BuildError as e:
            raise BuildError(f"{rel}: {e}") from None
        if new != src:
            with open(path, "w", encoding="utf-8") as f:
                f.write(new)

    wheel_paths = []
    os.makedirs(os.path.join(stage_dir, "wheels"))
    for w in selected:
        src = fetch_wheel(w, cache, offline)
        shutil.copy2(src, os.path.join(stage_dir, "wheels", w["file"]))
        wheel_paths.append("./wheels/" + w["file"])
    with open(MANIFEST, encoding="utf-8") as f:
        text = f.read()
    with open(os.path.join(stage_dir, "blender_manifest.toml"), "w", encoding="utf-8") as f:
        f.write(staged_manifest(text, list(platforms), wheel_paths))
    return stage_dir


# ---- Build ---------------------------------------------------------------------------------------
def blender_ext_script() -> str:
    import importlib.util
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.origin:
        raise BuildError("the bpy module is not installed: it provides Blender's extension builder")
    base = os.path.dirname(spec.origin)
    hits = sorted(glob.glob(os.path.join(base, "*", "scripts", "addons_core", "bl_pkg", "cli", "blender_ext.py")))
    if not hits:
        raise BuildError(f"blender_ext.py not found under {base}")
    return hits[-1]


def _run(cmd) -> str:
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{' '.join(cmd[1:3])} failed:\n{proc.stdout}{proc.stderr}")
    return proc.stdout


def build(platforms=None, output_dir=DIST, split=True, offline=False, stage_dir=STAGE) -> list:
    """Stage (in stage_dir), build and validate; returns the zip paths."""
    with open(MANIFEST, "rb") as f:
        manifest = tomllib.load(f)
    platforms = list(platforms or manifest.get("platforms", []))
    stage_dir = stage(platforms, offline, stage_dir=stage_dir)
    os.makedirs(output_dir, exist_ok=True)
    script = blender_ext_script()
    stem = f"{manifest['id']}-{manifest['version']}"
    split = split and len(platforms) > 1
    for old in glob.glob(os.path.join(output_dir, stem + "*.zip")):
        os.remove(old)
    cmd = [sys.executable, script, "build", "--source-dir", stage_dir]
    if split:
        cmd += ["--output-dir", output_dir, "--split-platforms"]
    elif len(platforms) == 1:  # name it like a split build would
        cmd += ["--output-filepath", os.path.join(output_dir, f"{stem}-{platforms[0].replace('-', '_')}.zip")]
    else:
        cmd += ["--output-dir", output_dir]
    _run(cmd)
    zips = sorted(glob.glob(os.path.join(output_dir, stem + "*.zip")))
    if not zips:
        raise BuildError(f"the builder wrote no zip to {output_dir}")
    for z in zips:
        _run([sys.executable, script, "validate", z])
    return zips


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--platforms", help="comma-separated Blender platforms (default: all in the manifest)")
    ap.add_argument("--output-dir", default=DIST)
    ap.add_argument("--no-split", action="store_true", help="one zip for all platforms")
    ap.add_argument("--offline", action="store_true", help="use cached wheels only")
    args = ap.parse_args(argv)
    platforms = args.platforms.split(",") if args.platforms else None
    try:
        zips = build(platforms, args.output_dir, split=not args.no_split, offline=args.offline)
    except BuildError as e:
        print(f"build_extension: error: {e}", file=sys.stderr)
        return 1
    for z in zips:
        print(f"{z}  ({os.path.getsize(z) / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
