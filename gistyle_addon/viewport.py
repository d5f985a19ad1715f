"""The viewport's Rendered shading: depsgraph -> native.session, view -> camera, image -> screen.

`Viewport` is what the engine's view_update / view_draw delegate to; everything in it but
`GPUImage` runs without a GPU (GPUImage needs Blender's GPU context, which background mode starts
only when something renders with it; tests/test_interactive.py starts it to draw offscreen):

    vp = Viewport()
    vp.sync(depsgraph, first=True)        # view_update: export what changed, restart if needed
    vp.set_view(w, h, view_m, window_m)   # view_draw: the region's size and view; restarts on change
    img = vp.image(w, h)                  # the newest image at the region's size (or None)
    vp.status()                           # status-bar text: Exporting, Compiling, pass n/m, Done
    vp.close()                            # the viewport closed or the engine changed

A sync whose only change is to remap records (a ramp, y_min, y_max, w_min) goes to
Session.update_remaps: FTV re-applies the ramps to its kept state, no tracing.
"""
from __future__ import annotations

import dataclasses
import logging
import time
import weakref

import numpy as np

import native
from native.session import Session

from .last_render import remap_key

log = logging.getLogger("gistyle")

_OPEN: "weakref.WeakSet[Viewport]" = weakref.WeakSet()  # closed all at once by unregister()


def _light_key(lt):
    return tuple((k, np.asarray(v).tobytes() if isinstance(v, np.ndarray) else v)
                 for k, v in dataclasses.asdict(lt).items())


def ramp_owners(updates) -> set:
    """Names of the objects whose ramp texture is among `updates`: the depsgraph flags such an
    object's geometry too, but a ramp edit changes no triangle."""
    from .properties import RAMP_OWNER_KEY
    out = set()
    for u in updates:
        idb = getattr(u.id, "original", None) or u.id
        if idb.bl_rna.identifier.endswith("Texture") and RAMP_OWNER_KEY in idb:
            out.add(idb[RAMP_OWNER_KEY])
    return out


class Viewport:
    """The viewport render of one RenderEngine instance (see the module docstring)."""

    def __init__(self, scales=(4, 1), on_frame=None):
        from .export import SceneSync
        self.sync_cache = SceneSync()
        self.session = Session(scales=scales, on_frame=on_frame)
        self.scene = None            # the exported scene (scene camera and resolution as exported)
        self.settings = None
        self.view = None             # (width, height, view bytes, window bytes)
        self.camera = None
        self.size = None
        self.export_seconds = 0.0
        self.exporting = False
        self.error = ""
        self.syncs = 0
        self.synced_at = -1.0
        _OPEN.add(self)

    # -- view_update --------------------------------------------------------------------------------
    def sync(self, depsgraph, first: bool = False) -> str:
        """Export the depsgraph (only what changed unless `first`) and tell the session.

        Returns what was done: "restart", "remaps" (ramps re-applied or the render restarted with
        new remap records only), "none" (nothing that shows changed) or "error".
        """
        from .export import ExportError
        from .properties import settings_from_scene
        self.exporting = True
        t0 = time.perf_counter()
        reads0 = sum(self.sync_cache.reads.values()) + sum(self.sync_cache.placements.values())
        from . import live
        updates = None if first else list(depsgraph.updates)
        # Objects flagged only because their remap settings or ramp changed keep their triangles.
        keep = ramp_owners(updates or ()) | live.remap_edits_since(self.synced_at)
        self.synced_at = time.perf_counter()
        try:
            nscene, _warnings = self.sync_cache.export(depsgraph, updates, need_camera=False, keep=keep)
            settings = settings_from_scene(depsgraph.scene)
        except (ExportError, native.SceneError, native.SettingsError) as e:
            self.error = str(e)
            self.session.stop()
            return "error"
        finally:
            self.exporting = False
            self.export_seconds = time.perf_counter() - t0
        self.error = ""
        self.syncs += 1
        geometry_same = (sum(self.sync_cache.reads.values()) + sum(self.sync_cache.placements.values()) == reads0)
        old, self.scene = self.scene, nscene
        if not first and old is not None and geometry_same and settings == self.settings \
                and self._same_but_remaps(old, nscene):
            nscene.positions, nscene.normals = old.positions, old.normals  # same arrays: same BVH input
            nscene.material_id, nscene.object_id = old.material_id, old.object_id
            if [remap_key(o.remap) for o in old.objects] == [remap_key(o.remap) for o in nscene.objects]:
                return "none"
            if self.camera is not None:
                self.session.update_remaps(nscene.objects)
            return "remaps"
        self.settings = settings
        self._restart()
        return "restart"

    @staticmethod
    def _same_but_remaps(a, b) -> bool:
        return ([o.name for o in a.objects] == [o.name for o in b.objects] and a.materials == b.materials
                and [_light_key(x) for x in a.lights] == [_light_key(x) for x in b.lights]
                and tuple(a.world) == tuple(b.world) and _same_map(a.world_map, b.world_map)
                and _same_map(a.world_map_camera, b.world_map_camera) and a.world_filter == b.world_filter
                and _same_map(a.world_map_frame, b.world_map_frame))

    # -- view_draw ----------------------------------------------------------------------------------
    def set_view(self, width: int, height: int, view_matrix, window_matrix) -> bool:
        """The region's size and view; restarts the render when they changed. Returns True then."""
        from .export.camera import view_camera
        V = np.asarray(view_matrix, np.float64)
        P = np.asarray(window_matrix, np.float64)
        key = (int(width), int(height), V.tobytes(), P.tobytes())
        if key == self.view:
            return False
        self.view = key
        self.camera = view_camera(V, P)
        self.size = (max(1, int(width)), max(1, int(height)))
        self._restart()
        return True

    def _restart(self) -> None:
        if self.scene is None or self.camera is None or self.settings is None:
            return
        w, h = self.size
        self.session.update(scene=dataclasses.replace(self.scene, camera=self.camera, width=w, height=h,
                                                      pixel_aspect=1.0),
                            settings=self.settings)

    def image(self, width: int, height: int):
        """The newest image as (height, width, 4) float32, row 0 at the BOTTOM (GPU order), or None."""
        img = self.session.latest(width, height)
        return None if img is None else np.ascontiguousarray(img[::-1])

    def status(self) -> str:
        if self.error:
            return f"Error: {self.error}"
        if self.exporting:
            return "Exporting"
        if self.scene is None or self.camera is None:
            return "Waiting for the view"
        s = self.session.status()
        f = self.session.frame()
        if f is not None and s == "Done":
            s += f" | {f.seconds:.1f} s"
        return s

    @property
    def busy(self) -> bool:
        return self.session.busy

    def close(self) -> None:
        self.session.close()
        _OPEN.discard(self)


def close_all() -> None:
    """Stop every viewport render (unregister: no worker thread may outlive the engine class)."""
    for vp in list(_OPEN):
        vp.close()


HALF_MAX = 65504.0  # the largest finite RGBA16F value


class GPUImage:
    """The GPU texture of the newest frame, made again only when the frame changes (view_draw
    only: it needs a GPU context). The texture holds linear RGBA (half floats, clipped to their
    range): the viewport's render framebuffer is scene-linear, Blender's GPUViewport applies the
    view transform when it shows it."""

    def __init__(self):
        self.texture = None
        self.frame = None

    def draw(self, frame, width: int, height: int) -> None:
        """Draw the frame stretched over (0, 0)-(width, height) in region pixel space."""
        import gpu
        from gpu_extras.presets import draw_texture_2d
        if frame is not self.frame or self.texture is None:
            # GPU rows run bottom to top.
            image = np.clip(frame.image[::-1], -HALF_MAX, HALF_MAX).astype(np.float32)  # (h, w, 4)
            h, w = image.shape[:2]
            buf = gpu.types.Buffer("FLOAT", w * h * 4, image.ravel())
            self.texture = gpu.types.GPUTexture((w, h), format="RGBA16F", data=buf)
            self.frame = frame
        draw_texture_2d(self.texture, (0, 0), width, height)


def _same_map(a, b) -> bool:
    """Two world maps (None or arrays) are equal."""
    if a is None or b is None:
        return a is b
    return a.shape == b.shape and bool(np.array_equal(a, b))
