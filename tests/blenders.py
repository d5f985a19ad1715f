"""The Blender releases the tests run on, one per Python line the extension supports.

    get("4.5")    the development venv's bpy (Python 3.11, numpy 1.26): this interpreter
    get("5.2")    bpy 5.2.3 LTS (Python 3.13, numpy 2) in a venv of its own, made on first use
    NAMES         ("4.5", "5.2"): what tests parametrize over
    prepare_in_background()   start making the 5.2 venv and compiling its numba kernels now
    stop_background()         end that (tests/conftest.py calls both)

A Blender is (name, python, site, bpy_version): `python` runs scripts with that bpy, `site` is the
site-packages that holds it. The 5.2 venv is .cache/bpy-venvs/bpy-5.2.3 (gitignored) with exactly
requirements-blender52.txt, made by `python3.13 -m venv` + `pip install -r` under a file lock and
marked complete (with the requirements' hash) only once pip succeeded: an unfinished or outdated
one is remade. It needs Python 3.13 (python3.13 on PATH, or pyenv's versions/3.13.*) and, once, the
package index; without either the test fails, never skips: CI must not pass untested.

prepare_in_background (tests/conftest.py calls it when a selected test uses this module) makes the
venv and runs `warmup.ensure()` under its Python on a thread, from the start of the run: single-
threaded work that then runs beside the tests before the first 5.2 case; get("5.2") waits for it,
so a case never compiles the kernels alongside it.
"""
from __future__ import annotations

import dataclasses
import glob
import hashlib
import os
import shutil
import subprocess
import sys
import threading
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BPY_VENVS = os.path.join(ROOT, ".cache", "bpy-venvs")
REQUIREMENTS_52 = os.path.join(ROOT, "requirements-blender52.txt")
BPY_52 = "5.2.3"
NAMES = ("4.5", "5.2")


@dataclasses.dataclass(frozen=True)
class Blender:
    name: str
    python: str
    site: str
    bpy_version: str


def _this_site() -> str:
    import importlib.util
    spec = importlib.util.find_spec("bpy")
    if spec is None:
        pytest.fail("bpy is not installed in this interpreter (pip install -r requirements.txt)", pytrace=False)
    return os.path.dirname(os.path.dirname(spec.origin))


def _python_version(exe) -> tuple | None:
    try:
        proc = subprocess.run([exe, "-c", "import sys; print(*sys.version_info[:2])"], capture_output=True,
                              text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if proc.returncode != 0:  # e.g. a pyenv shim for a version that is not the active one
        return None
    return tuple(int(x) for x in proc.stdout.split())


def python313() -> str:
    """A Python 3.13 interpreter: $GISTYLE_PYTHON313, python3.13 on PATH, or pyenv's 3.13.x."""
    candidates = [os.environ.get("GISTYLE_PYTHON313"), shutil.which("python3.13")]
    roots = [os.environ.get("PYENV_ROOT"), os.path.expanduser("~/.pyenv")]
    pyenv = shutil.which("pyenv")
    if pyenv:
        proc = subprocess.run([pyenv, "root"], capture_output=True, text=True)
        roots.insert(0, proc.stdout.strip() if proc.returncode == 0 else None)
    for root in filter(None, roots):
        candidates += sorted(glob.glob(os.path.join(root, "versions", "3.13*", "bin", "python3.13")), reverse=True)
    for exe in filter(None, candidates):
        if _python_version(exe) == (3, 13):
            return exe
    pytest.fail("Python 3.13 not found (tried $GISTYLE_PYTHON313, python3.13 on PATH, pyenv versions/3.13.*): "
                "it runs the Blender 5.2 tests. Install it (pyenv install 3.13) or point GISTYLE_PYTHON313 at it.",
                pytrace=False)


def _venv_52() -> tuple[str, str]:
    import fcntl
    os.makedirs(BPY_VENVS, exist_ok=True)
    venv = os.path.join(BPY_VENVS, f"bpy-{BPY_52}")
    python = os.path.join(venv, "bin", "python")
    site = os.path.join(venv, "lib", "python3.13", "site-packages")
    marker = os.path.join(venv, "gistyle-complete")
    with open(REQUIREMENTS_52, "rb") as f:
        want = hashlib.sha256(f.read()).hexdigest()
    with open(os.path.join(BPY_VENVS, f"bpy-{BPY_52}.lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if os.path.isfile(marker):
            with open(marker) as f:
                if f.readline().strip() == want:
                    return python, site
        shutil.rmtree(venv, ignore_errors=True)
        t0 = time.perf_counter()
        steps = [[python313(), "-m", "venv", venv],
                 [python, "-m", "pip", "install", "--disable-pip-version-check", "--only-binary=:all:",
                  "-r", REQUIREMENTS_52]]
        for cmd in steps:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
            if proc.returncode != 0:
                pytest.fail(f"could not make the bpy {BPY_52} venv in {venv} ({' '.join(cmd[1:])}):\n"
                            f"{proc.stdout[-2000:]}{proc.stderr[-2000:]}\n"
                            "This needs the package index once (then .cache/bpy-venvs is reused).", pytrace=False)
        with open(marker, "w") as f:
            f.write(f"{want}\nmade in {time.perf_counter() - t0:.0f} s\n")
    return python, site


_background = {}   # prepare_in_background's thread, its subprocess, and "stop"
_lock = threading.Lock()


def _prepare_52() -> None:
    try:
        python, _ = _venv_52()
    except BaseException:  # pytest.fail: the 5.2 cases report it themselves
        return
    with _lock:
        if _background.get("stop"):
            return
        _background["proc"] = proc = subprocess.Popen(
            [python, "-c", "from native.integrators import warmup; warmup.ensure()"], cwd=ROOT, env=clean_env(),
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    proc.wait()


def prepare_in_background() -> None:
    """Make the 5.2 venv and compile its numba kernels on a background thread (once)."""
    if "thread" not in _background:
        _background["thread"] = threading.Thread(target=_prepare_52, daemon=True)
        _background["thread"].start()


def stop_background() -> None:
    """End prepare_in_background's work (its kernel compile is killed; pip, if still running, finishes)."""
    if "thread" in _background:
        with _lock:
            _background["stop"] = True
            if "proc" in _background and _background["proc"].poll() is None:
                _background["proc"].kill()
        _background["thread"].join()


def get(name: str) -> Blender:
    if name == "4.5":
        from importlib.metadata import version
        return Blender(name, sys.executable, _this_site(), version("bpy"))
    if name == "5.2":
        if "thread" in _background and not _background.get("stop"):
            _background["thread"].join()        # the venv and its kernels are ready (or it failed)
        python, site = _venv_52()
        return Blender(name, python, site, BPY_52)
    raise ValueError(f"unknown Blender {name!r}; known: {NAMES}")


def clean_env(**extra) -> dict:
    """os.environ without PYTHONPATH (and the venv's own variables), plus `extra`."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env.update(extra)
    return env
