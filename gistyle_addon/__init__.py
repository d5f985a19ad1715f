"""GI Stylise: the Blender add-on (a render engine for "Global Illumination-Aware Stylised Shading").

The add-on is a thin client of the bpy-free render core `native/`:

    properties  scene.gistyle (the settings table) and obj.gistyle (the remap record)
    export      depsgraph -> native.Scene
    operators   ramp presets, "Re-apply ramps", "Auto Range"
    ui          Render and Object Properties panels
    engine      the RenderEngine "GISTYLE" (F12; view_update / view_draw over viewport)
    viewport    Rendered shading: depsgraph sync -> native.session, image -> screen
    live        live ramps: a remap edit re-textures the last FTV render by itself

Layouts. In the repository, `native` is a top-level package beside this one and the repository
root is on sys.path (tests, `python -m gistyle_addon.render`). In the extension zip built by
tools/build_extension.py, `native` is copied into this package and every absolute import of
`native` / `gistyle_addon` is rewritten to a relative one (what Blender's manual calls
"vendorizing"): the extension never touches sys.path. Symlinked into scripts/addons as a legacy
add-on, `_repo_path` finds the repository beside it.
"""
try:
    import native  # noqa: F401  (repository layout; relative import inside the extension)
except ImportError:  # legacy add-on linked from a repository checkout
    from . import _repo_path  # noqa: F401
    import native  # noqa: F401

# Legacy add-on metadata (Blender < 4.2 or "Install legacy Add-on"); extensions use
# blender_manifest.toml instead and ignore this.
bl_info = {
    "name": "GI Stylise",
    "author": "GI Stylise authors",
    "version": (0, 1, 0),
    "blender": (4, 2, 0),
    "location": "Properties > Render > Render Engine > GI Stylise",
    "description": "Global-illumination-aware stylised shading (Doi, Morimoto, Tsuruno 2021)",
    "category": "Render",
}

def _modules():
    """The modules that register something, in registration order: the panels and operators
    refer to the property groups, the engine's update_render_passes reads obj.gistyle."""
    from . import engine, live, operators, properties, ui
    return [properties, operators, ui, engine, live]


def register():
    done = []
    try:
        for mod in _modules():
            mod.register()
            done.append(mod)
    except Exception:
        # Leave nothing half-registered: a registered class left behind makes bpy hang at exit.
        for mod in reversed(done):
            try:
                mod.unregister()
            except Exception:  # pragma: no cover - best effort
                pass
        raise


def unregister():
    errors = []
    for mod in reversed(_modules()):
        try:
            mod.unregister()
        except Exception as e:  # keep going: unregister everything we can
            errors.append(f"{mod.__name__}: {e}")
    if errors:
        raise RuntimeError("GI Stylise: unregister failed for " + "; ".join(errors))
