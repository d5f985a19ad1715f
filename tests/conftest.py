"""Shared pytest fixtures for tests that use bpy.

    bpy_factory   function-scoped: resets Blender to factory settings with an empty scene,
                  yields the bpy module, and at teardown unregisters every GI Stylise class
                  (and removes scene/object pointer properties and handlers), so no class with
                  Python methods stays registered (that makes the interpreter hang at exit).
    gistyle_props bpy_factory + gistyle_addon.properties registered (for exporter tests).

`unregister_gistyle()` does the same sweep by hand; it also runs when pytest finishes.
bpy is imported lazily so tests that do not need it never pay for it.

When a selected test uses tests/blenders.py, blenders.prepare_in_background() starts making the
Blender 5.2 venv and compiling its numba kernels at the start of the run (see there).
"""
from __future__ import annotations

import os
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if REPO not in sys.path:
    sys.path.insert(0, REPO)


def _is_gistyle(obj) -> bool:
    mod = getattr(obj, "__module__", "") or ""
    return "gistyle" in mod.lower()


def _bpy_struct_subclasses(bpy):
    seen, todo = set(), [bpy.types.bpy_struct]
    while todo:
        cls = todo.pop()
        for sub in cls.__subclasses__():
            if sub not in seen:
                seen.add(sub)
                todo.append(sub)
    return seen


def unregister_gistyle() -> None:
    """Unregister everything GI Stylise registered, whatever registered it. Safe to repeat."""
    if "bpy" not in sys.modules:
        return
    bpy = sys.modules["bpy"]
    # 1. The add-on's own unregister(), when its modules are loaded and registered.
    for name in ("gistyle_addon", "gistyle_addon.properties"):
        mod = sys.modules.get(name)
        if mod is not None and hasattr(mod, "unregister"):
            try:
                mod.unregister()
            except Exception:  # partly registered: the sweep below finishes the job
                pass
    # 2. Pointer properties, handlers and any class still registered.
    for owner in (bpy.types.Scene, bpy.types.Object):
        if hasattr(owner, "gistyle"):
            try:
                del owner.gistyle
            except Exception:
                pass
    for handlers in (bpy.app.handlers.depsgraph_update_post, bpy.app.handlers.load_post,
                     bpy.app.handlers.render_pre, bpy.app.handlers.render_post):
        for h in [h for h in handlers if _is_gistyle(h)]:
            handlers.remove(h)
    for _ in range(3):  # PropertyGroups used by others go last: retry a few rounds
        left = [c for c in _bpy_struct_subclasses(bpy)
                if _is_gistyle(c) and getattr(c, "is_registered", False)]
        if not left:
            break
        for cls in left:
            try:
                bpy.utils.unregister_class(cls)
            except Exception:
                pass


@pytest.fixture
def bpy_factory():
    """Factory-fresh empty Blender session; GI Stylise fully unregistered at teardown."""
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    try:
        yield bpy
    finally:
        unregister_gistyle()
        bpy.ops.wm.read_factory_settings(use_empty=True)


@pytest.fixture
def gistyle_props(bpy_factory):
    """bpy_factory with gistyle_addon.properties registered; yields the properties module."""
    from gistyle_addon import properties
    properties.register()
    yield properties


_background_users = []   # the tests/blenders.py module whose background work pytest_collection_finish started


def pytest_collection_finish(session):
    for mod in {getattr(it, "module", None) for it in session.items}:
        b = getattr(mod, "blenders", None)
        if hasattr(b, "prepare_in_background") and not _background_users:
            b.prepare_in_background()
            _background_users.append(b)


def pytest_unconfigure(config):
    unregister_gistyle()
    for b in _background_users:
        b.stop_background()
