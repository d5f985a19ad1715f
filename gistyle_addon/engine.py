"""The render engine "GISTYLE": export the depsgraph, call native.render, show the passes.

The engine only delegates (BlendLuxCore's split): export/ builds the plain-data scene,
properties.settings_from_scene the settings, native.render does the work. What lives here is the
Blender side of a render: the result buffer, progress and stats, the stop request, error
reports, the render passes (the core's list: native.methods, as Cycles' sync_film takes the film's
passes from the core), and the last render of each scene (last_render.py's LastRender, which
"Re-apply ramps" and live ramps re-texture through `reapply_ramps`). The viewport's view_update / view_draw
are a thin layer over viewport.Viewport (the depsgraph sync and a native.session); view_draw only
adds the GPU texture and the status text.
"""
from __future__ import annotations

import logging
import time

import bpy
import numpy as np

import native

from . import last_render
from .last_render import LAST_RENDER, LUMINANCE, LastRender, reapply_ramps, remember_luminance  # noqa: F401
from .properties import ENGINE_ID

log = logging.getLogger("gistyle")


# ---- Panels of Blender's own UI shown for this engine -------------------------------------------
# Third-party engines add their idname to COMPAT_ENGINES of the built-in panels they support.
# From Blender's bl_ui modules (compat_panels) we take the engine-independent panels (those
# declared for the default 'BLENDER_RENDER' engine), plus a few EEVEE panels that draw plain
# Blender data we export.
_COMPAT_EXTRA = (
    "RENDER_PT_color_management",                    # properties_render: colour management
    "RENDER_PT_color_management_display_settings",
    "RENDER_PT_color_management_curves",
    "RENDER_PT_color_management_white_balance",
    "DATA_PT_EEVEE_light",            # colour, power, radius, soft falloff, angle, shape, size
    "DATA_PT_spot",                   # spot size and blend
    "EEVEE_WORLD_PT_surface",         # the world's Background node
    "EEVEE_MATERIAL_PT_context_material",  # material slots
    "EEVEE_MATERIAL_PT_surface",      # the material's surface node tree
    "OBJECT_PT_visibility",           # Show In, and Mask > Holdout (exported: export/__init__._held_out)
)
# Never for this engine: a second "Light" panel (duplicates DATA_PT_EEVEE_light), a light
# preview (needs bl_use_preview), depth of field (not rendered).
_COMPAT_EXCLUDE = {"DATA_PT_light", "NODE_DATA_PT_light", "DATA_PT_preview", "MATERIAL_PT_preview",
                   "DATA_PT_camera_dof", "DATA_PT_camera_dof_aperture"}

_compat_added: list = []  # panels we added ENGINE_ID to (and only those are cleaned up)


def compat_panels() -> list:
    """The built-in Panel classes this engine shows, in a stable order."""
    from bl_ui import (properties_data_camera, properties_data_light, properties_material, properties_output,
                       properties_world)
    out = []
    for mod in (properties_output,        # format/resolution (dimensions), frame range, output, ...
                properties_data_camera,   # lens, sensor, shift, clipping
                properties_data_light,    # light context
                properties_world,         # world context
                properties_material):     # custom properties
        for name in sorted(vars(mod)):
            cls = vars(mod)[name]
            if (isinstance(cls, type) and issubclass(cls, bpy.types.Panel)
                    and "BLENDER_RENDER" in getattr(cls, "COMPAT_ENGINES", ())
                    and name not in _COMPAT_EXCLUDE):
                out.append(cls)
    for name in _COMPAT_EXTRA:
        cls = getattr(bpy.types, name, None)
        if cls is not None and hasattr(cls, "COMPAT_ENGINES") and cls not in out:
            out.append(cls)
    return out


def _add_compat():
    for cls in compat_panels():
        if ENGINE_ID not in cls.COMPAT_ENGINES:
            cls.COMPAT_ENGINES.add(ENGINE_ID)
            _compat_added.append(cls)


def _remove_compat():
    while _compat_added:
        _compat_added.pop().COMPAT_ENGINES.discard(ENGINE_ID)


# ---- Passes ------------------------------------------------------------------------------------
def remap_objects(scene) -> list:
    """Objects of `scene` tagged as remapping objects (obj.gistyle.remap), sorted by name."""
    out = []
    for obj in scene.objects:
        props = getattr(obj, "gistyle", None)
        if props is not None and getattr(props, "remap", False) and not obj.hide_render:
            out.append(obj)
    return sorted(out, key=lambda o: o.name)


def expected_passes(scene) -> list:
    """Names of the extra passes (besides Combined) a render of `scene` will produce.

    Known before rendering (Blender fixes the pass list when the render result is created); the
    core says which (native.methods: e.g. FTV gives "NonTarget" and one "Remap <object name>"
    per remapping object).
    """
    props = getattr(scene, "gistyle", None)
    method = native.methods.get(getattr(props, "method", ""))
    if method is None:
        return []
    return method.pass_names(o.name for o in remap_objects(scene))


# ---- The last render of each scene (last_render.py; these names are the engine's face) -------------
def clear_cache():
    last_render.forget()
    from . import animation, live
    live.forget()
    animation.forget()


@bpy.app.handlers.persistent
def _clear_cache_on_load(*_args):
    """Opening a file drops the kept FTV state: its scene names would match the new file's."""
    clear_cache()


# ---- Stop requests -------------------------------------------------------------------------------
def _test_break(engine) -> bool:
    """Esc / cancel. A module function so tests can replace it (RNA methods cannot be patched)."""
    return bool(engine.test_break())


# ---- Result buffer -------------------------------------------------------------------------------
class _ResultWriter:
    """One RenderResult for the whole frame, refreshed after every pass."""

    def __init__(self, engine, width: int, height: int, layer: str):
        self.engine = engine
        self.width, self.height = width, height
        self.result = engine.begin_result(0, 0, width, height, layer=layer)
        self.unknown_logged = set()

    def write(self, res: native.Result) -> None:
        layer = self.result.layers[0]
        h, w = self.height, self.width
        img = np.asarray(res.image)
        if img.shape != (h, w, 4):
            raise RuntimeError(f"the core returned an image of shape {img.shape}, expected {(h, w, 4)}")
        # Result.image row 0 is the top; Blender's buffers run bottom to top.
        buf = np.ascontiguousarray(img[::-1], dtype=np.float32)  # (H, W, 4) float32
        layer.passes["Combined"].rect.foreach_set(buf.ravel())
        for name, arr in (res.passes or {}).items():
            bpass = layer.passes.get(name)
            if bpass is None:
                if name not in self.unknown_logged:
                    log.info("GI Stylise: pass %r was produced but not registered; skipped", name)
                    self.unknown_logged.add(name)
                continue
            arr = np.asarray(arr, np.float32)  # (H, W, C) float32
            c = bpass.channels
            if arr.shape[:2] != (h, w):
                raise RuntimeError(f"pass {name!r} has shape {arr.shape}, expected {(h, w)}")
            if arr.shape[2] != c:
                fixed = np.ones((h, w, c), np.float32)
                k = min(c, arr.shape[2])
                fixed[..., :k] = arr[..., :k]
                arr = fixed
            bpass.rect.foreach_set(np.ascontiguousarray(arr[::-1]).ravel())
        self.engine.update_result(self.result)

    def end(self) -> None:
        if self.result is not None:
            self.engine.end_result(self.result)
            self.result = None


def scene_warnings(nscene) -> list:
    """Problems the user should hear about that still render (an unlit scene renders black)."""
    out = []
    emissive = any(max(m.emission) > 0 for m in nscene.materials)
    if not nscene.lights and not emissive and max(nscene.world) <= 0:
        out.append("the scene has no light source (no lights, no emissive material, a black world): "
                   "the image will be black")
    if nscene.triangle_count == 0:
        out.append("the scene has no visible geometry")
    return out


def _expected_errors():
    errors = [native.SceneError, native.SettingsError]
    try:
        from .export import ExportError
        errors.insert(0, ExportError)
    except ImportError:  # pragma: no cover - export/ not present
        pass
    return tuple(errors)


class GISTYLE_RenderEngine(bpy.types.RenderEngine):
    bl_idname = ENGINE_ID
    bl_label = "GI Stylise"
    bl_use_preview = False
    # Show Blender's own shader nodes (we read Cycles/EEVEE node materials) and let the
    # Material Preview viewport use EEVEE.
    bl_use_shading_nodes_custom = False
    bl_use_eevee_viewport = True

    def __init__(self, *args, **kwargs):
        # bpy passes arguments through; a bare __init__(self) makes the render silently not run.
        super().__init__(*args, **kwargs)

    # Called by Blender when it builds the render result and the compositor's pass list.
    def update_render_passes(self, scene=None, renderlayer=None):
        self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", "COLOR")
        for name in expected_passes(scene):
            self.register_pass(scene, renderlayer, name, 3, "RGB", "COLOR")

    def should_stop(self) -> bool:
        return _test_break(self)

    # -- the viewport (Rendered shading): a thin layer over viewport.Viewport ------------------------
    def _viewport(self, create: bool = False):
        vp = getattr(self, "_vp", None)
        if vp is None and create:
            from .viewport import Viewport
            vp = self._vp = Viewport()
        return vp

    def view_update(self, context, depsgraph):
        vp = self._viewport()
        first = vp is None
        if first:
            vp = self._viewport(create=True)
        self.update_stats("", "Exporting")
        vp.sync(depsgraph, first=first)
        if vp.error:
            self.report({"ERROR"}, f"GI Stylise: {vp.error}")
        self.tag_redraw()

    def view_draw(self, context, depsgraph):
        vp = self._viewport()
        if vp is None:  # view_draw before view_update: Blender calls view_update next
            self.tag_redraw()
            return
        region, rv3d = context.region, context.region_data
        vp.set_view(region.width, region.height, rv3d.view_matrix, rv3d.window_matrix)
        frame = vp.session.frame()
        if frame is not None:
            import gpu
            if getattr(self, "_tex", None) is None:
                from .viewport import GPUImage
                self._tex = GPUImage()
            gpu.state.blend_set("ALPHA_PREMULT")
            self.bind_display_space_shader(depsgraph.scene)
            self._tex.draw(frame, region.width, region.height)  # stretched over the region
            self.unbind_display_space_shader()
            gpu.state.blend_set("NONE")
        self.update_stats("", f"GI Stylise | {vp.status()}")
        if vp.busy:
            self.tag_redraw()  # poll for the next pass (the worker thread never touches bpy)

    def __del__(self):
        # The viewport closed or the engine changed: stop its render and end the worker thread.
        try:
            vp = getattr(self, "_vp", None)
        except ReferenceError:                # the RNA struct is gone: nothing was attached to it
            vp = None
        if vp is not None:
            vp.close()
        free = getattr(super(), "__del__", None)
        if free is not None:
            free()

    def render(self, depsgraph):
        t0 = time.perf_counter()
        self._writer = None
        scene = depsgraph.scene
        try:
            last = LAST_RENDER.get(scene.name)
            shown = last.to_show if last is not None else None
            if shown is not None:
                last.to_show = None          # shown once: the next F12 renders
                self._show(depsgraph, last, shown)
            else:
                self._render(depsgraph, t0)
        except _expected_errors() as e:
            self.report({"ERROR"}, f"GI Stylise: {e}")
        except KeyboardInterrupt:  # Ctrl-C in a headless render
            self.report({"ERROR"}, "GI Stylise: interrupted")
        except Exception as e:  # a bug: one line for the user, the traceback in the log
            log.exception("GI Stylise: unexpected error while rendering")
            self.report({"ERROR"}, f"GI Stylise: unexpected error: {type(e).__name__}: {e} "
                                   "(details in the console)")
        finally:
            # End the result even after an error or a stop: the partial image stays visible.
            if self._writer is not None:
                self._writer.end()
            self._writer = None

    # -- the ordinary render ------------------------------------------------------------------------
    def _render(self, depsgraph, t0):
        from . import animation
        from .properties import settings_from_scene

        scene = depsgraph.scene
        self.update_stats("", "Exporting")
        self.update_progress(0.0)
        nscene, warnings = animation.export(depsgraph)   # only what changed, with Persistent Data
        warnings = list(warnings) + scene_warnings(nscene)
        for w in warnings:
            self.report({"WARNING"}, f"GI Stylise: {w}")
        settings = settings_from_scene(scene)
        t_export = time.perf_counter() - t0
        if self.should_stop():
            return

        self._writer = _ResultWriter(self, nscene.width, nscene.height, depsgraph.view_layer.name)
        stats = {"write": 0.0, "calls": 0}
        from .stats import done_info, progress_info
        where = f"{scene.name}, {depsgraph.view_layer.name}"

        def on_progress(p: native.Progress) -> bool:
            self.update_progress(p.fraction)
            # Like Cycles: the status goes in `info` (the only part a headless render prints).
            self.update_stats("", progress_info(p, settings, where, cluster=bool(scene.gistyle.cluster)))
            if p.result is not None:
                t = time.perf_counter()
                self._writer.write(p.result)
                stats["write"] += time.perf_counter() - t
                stats["calls"] += 1
            return self.should_stop()

        if scene.gistyle.cluster:
            from native import distributed
            self.update_stats("", f"Connecting to {scene.gistyle.cluster}")
            result = distributed.render(nscene, settings, scene.gistyle.cluster, progress=on_progress)
        else:
            result = native.render(nscene, settings, progress=on_progress)
        self._writer.write(result)
        for w in result.warnings:
            self.report({"WARNING"}, f"GI Stylise: {w}")
        if result.nan_count:
            self.report({"WARNING"}, f"GI Stylise: {result.nan_count} non-finite samples were discarded")
        last = LAST_RENDER[scene.name] = LastRender(settings.method, result.state, [o.name for o in nscene.objects],
                                                     nscene.width, nscene.height)
        if last.can_reapply:
            last_render.shown(scene.name, nscene.objects)
            remember_luminance(scene.name, result.state, [o.name for o in nscene.objects if o.remap.enabled])
        total = time.perf_counter() - t0
        status = "Stopped" if result.stopped else "Done"
        self.update_stats("", done_info(settings.method, result.samples, total, result.stopped, where))
        self.update_progress(1.0)
        log.info("GI Stylise: %s %s in %.2f s (export %.2f s, result updates %.3f s in %d calls)",
                 settings.method, status.lower(), total, t_export, stats["write"], stats["calls"])
        last.info = {
            "method": settings.method, "samples": result.samples, "stopped": result.stopped,
            "timings": {"total": total, "export": t_export, "result_updates": stats["write"],
                        "update_calls": stats["calls"], **result.timings}}

    # -- a Result made without tracing (reapply_ramps) --------------------------------------------------
    def _show(self, depsgraph, last, result):
        if (self.resolution_x, self.resolution_y) != (last.width, last.height):
            raise native.SceneError("the resolution changed since the last render: render again")
        self._writer = _ResultWriter(self, last.width, last.height, depsgraph.view_layer.name)
        self._writer.write(result)
        for w in result.warnings:
            self.report({"WARNING"}, f"GI Stylise: {w}")
        self.update_stats("", f"Done | ramps re-applied | {result.timings.get('Re-texturing', 0.0):.2f} s")


classes = (GISTYLE_RenderEngine,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    _add_compat()
    if _clear_cache_on_load not in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.append(_clear_cache_on_load)


def unregister():
    from .viewport import close_all
    close_all()
    while _clear_cache_on_load in bpy.app.handlers.load_pre:
        bpy.app.handlers.load_pre.remove(_clear_cache_on_load)
    _remove_compat()
    clear_cache()
    for cls in reversed(classes):
        if getattr(cls, "is_registered", False):
            bpy.utils.unregister_class(cls)
