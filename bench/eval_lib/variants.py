"""The stability suite's scene variants: edits of a loaded native.Scene (never the .blend files).

Each Case names the paper's failure mode (or an extreme input) it probes, the sample scene it
starts from, the methods it runs and an `edit(scene, info) -> scene` that returns an edited deep
copy. `info` carries what an edit may need from the base scene: "median_y", the median PT
luminance on the remapping object's pixels (rounded to 2 significant digits so the variant, and
the cache key of its references, do not move with the reference's noise).
"""
from __future__ import annotations

import copy
import dataclasses
from dataclasses import dataclass, field

import numpy as np

from native import Material, Remap, shapes
from native.image_io import luminance

RED, BLUE = (1.0, 0.05, 0.05), (0.05, 0.05, 1.0)   # bench_acp.py's Fig. 5 ramp


@dataclass
class Case:
    name: str
    scene: str
    what: str
    methods: tuple
    edit: object
    extreme: bool = False
    notes: dict = field(default_factory=dict)


def _copy(scene):
    s = dataclasses.replace(scene, objects=copy.deepcopy(scene.objects), lights=copy.deepcopy(scene.lights),
                            materials=copy.deepcopy(scene.materials), camera=copy.deepcopy(scene.camera))
    return s


def _remap_objects(scene):
    return [i for i, o in enumerate(scene.objects) if o.remap.enabled]


def _first(scene):
    return _remap_objects(scene)[0]


def _set_remap(scene, **kw):
    s = _copy(scene)
    for i in _remap_objects(s):
        s.objects[i].remap = dataclasses.replace(s.objects[i].remap, **kw)
    return s


def identity(scene, info):
    return _copy(scene)


def quantised(scene, info):
    """§4.3 / Fig. 5: a two-colour constant ramp whose step sits at the median luminance."""
    ramp = np.array([RED] * 64 + [BLUE] * 64, np.float32)
    return _set_remap(scene, ramp=ramp, lookup="CONSTANT", y_min=0.0, y_max=2 * info["median_y"], w_min=0.05)


def glossy(scene, info):
    """§5.6: a shiny remapping object (PPM cannot see the direction of incidence)."""
    s = _copy(scene)
    o = _first(s)
    mats = np.unique(s.material_id[s.object_id == o])
    for m in mats:
        s.materials[m] = dataclasses.replace(s.materials[m], diffuse=(0.1, 0.1, 0.1), glossy=(0.9, 0.9, 0.9),
                                             glossy_alpha=0.01, glossy_fresnel="NONE")
    return s


def _grey(lo, hi, n=64):
    return np.repeat(np.linspace(lo, hi, n, dtype=np.float32)[:, None], 3, axis=1)


def _key_light_only(scene):
    """Keep only the most powerful light: the side of the object away from it is lit by
    inter-reflection alone, a genuinely dark region with few photons."""
    s = _copy(scene)
    if s.lights:
        power = [float(luminance(np.asarray(lt.color, np.float64))) for lt in s.lights]
        s.lights = [s.lights[int(np.argmax(power))]]
    return s


def grey_ramp(scene, info):
    """Baseline of `inverted`: the key light only; a grey LINEAR ramp dark (0.1) → white over
    y in [0, 2 · median], w_min = the median, so the dark half has the constant weight w_min and
    the output's sensitivity to y there, w_min · |dt/du| / y_max, is the same for both ramps."""
    return _set_remap(_key_light_only(scene), ramp=_grey(0.1, 1.0), lookup="LINEAR", y_min=0.0,
                      y_max=2 * info["median_y"], w_min=info["median_y"])


def inverted(scene, info):
    """§5.6: a texture that inverts the colour: `grey_ramp` reversed (white at u = 0), so the
    darkest regions, where PPM has the fewest photons, take the brightest colour."""
    return _set_remap(_key_light_only(scene), ramp=_grey(1.0, 0.1), lookup="LINEAR", y_min=0.0,
                      y_max=2 * info["median_y"], w_min=info["median_y"])


def enclose(scene, info):
    """An unreachable remapping object: a closed diffuse box (a non-remapping object) around it,
    so no camera ray and no photon reaches it."""
    s = _copy(scene)
    o = _first(s)
    p = s.positions[s.object_id == o].reshape(-1, 3).astype(np.float64)
    lo, hi = p.min(axis=0), p.max(axis=0)
    c, half = (lo + hi) / 2, (hi - lo) / 2 * 1.05 + 1e-3
    mat = s.add_material(Material("EnclosureGrey", diffuse=(0.5, 0.5, 0.5)))
    obj = s.add_object("Enclosure")
    bp, bn = shapes.box(c, half)
    s.add_mesh(bp, bn, mat, obj)
    return s


def unlit(scene, info):
    """No light at all, w_min = 0.1: every method must show w_min · t(0) on the object."""
    s = _set_remap(scene, w_min=0.1)
    s.lights = [dataclasses.replace(lt, color=(0.0, 0.0, 0.0)) for lt in s.lights]
    s.world = (0.0, 0.0, 0.0)
    for m in range(len(s.materials)):
        s.materials[m] = dataclasses.replace(s.materials[m], emission=(0.0, 0.0, 0.0))
    return s


def ymin_eq_ymax(scene, info):
    """y_min = y_max: u becomes a step at y_min (native/remap.py's limit of Eq. 2)."""
    return _set_remap(scene, y_min=info["median_y"], y_max=info["median_y"])


def wmin_zero(scene, info):
    """w_min = 0 with y_min at the median: the darker half maps to t(0) scaled by y → 0."""
    return _set_remap(scene, w_min=0.0, y_min=info["median_y"], y_max=max(2 * info["median_y"], 1e-3))


def one_stop(scene, info):
    """A one-stop ramp (K = 1): Scene.validate repeats it; t is constant."""
    s = _copy(scene)
    for i in _remap_objects(s):
        r = s.objects[i].remap
        s.objects[i].remap = dataclasses.replace(r, ramp=np.asarray(r.ramp)[-1:].copy())
    return s


def behind_camera(scene, info):
    """The camera turned 180° about its up axis: the remapping object is behind it."""
    s = _copy(scene)
    s.camera.matrix = np.asarray(s.camera.matrix, np.float64) @ np.diag([-1.0, 1.0, -1.0, 1.0])
    return s


def one_pixel_wide(scene, info):
    """A render 1 pixel wide (the camera fit switches to the vertical axis)."""
    s = _copy(scene)
    s.width = 1
    return s


CASES = (
    Case("quantised", "fig02", "ACP with a quantised ramp: two-colour constant ramp (§4.3, Fig. 5)", ("ACP", "FTV"), quantised),
    Case("glossy", "fig02", "FTV with a glossy remapping object (§5.6)", ("FTV", "ACP"), glossy),
    Case("grey_ramp", "fig02", "baseline for the next case: key light only, grey ramp dark → white, w_min = median y", ("FTV", "ACP"), grey_ramp),
    Case("inverted", "fig02", "FTV with an inverting ramp in dark regions: the same ramp white → dark (§5.6)", ("FTV", "ACP"), inverted),
    Case("multi_remap", "fig12", "paths over several remapping objects: two glossy spheres reflecting each other (§5.6, §6)", ("FTV", "ACP"), identity),
    Case("unreachable", "fig02", "unreachable remapping object: enclosed in a closed box", ("FTV", "ACP"), enclose),
    Case("unlit", "fig02", "no light reaches the remapping object (all lights off), w_min = 0.1", ("FTV", "ACP"), unlit),
    Case("ymin_eq_ymax", "fig02", "extreme: y_min = y_max (at the median luminance)", ("ACP", "FTV"), ymin_eq_ymax, True),
    Case("wmin_zero", "fig02", "extreme: w_min = 0, y_min at the median luminance", ("ACP", "FTV"), wmin_zero, True),
    Case("one_stop", "fig02", "extreme: a one-stop ramp", ("ACP", "FTV"), one_stop, True),
    Case("behind_camera", "fig02", "extreme: the remapping object behind the camera", ("PT", "ACP", "FTV"), behind_camera, True),
    Case("one_pixel_wide", "fig02", "extreme: a 1-pixel-wide render", ("PT", "ACP", "FTV"), one_pixel_wide, True),
)
CASE_BY_NAME = {c.name: c for c in CASES}


def expected_unlit(scene) -> dict:
    """Per remapping object the exact colour of the `unlit` case: w_min · t(0) (Eq. 1, 2, 5)."""
    from native.remap import ramp_lookup
    out = {}
    for i in _remap_objects(scene):
        r = scene.objects[i].remap
        t0 = ramp_lookup(np.asarray(r.ramp, np.float64).reshape(-1, 3), r.lookup, np.zeros(1))[0]
        out[i] = r.w_min * t0
    return out


def remap_fields(r: Remap) -> dict:
    return {"lookup": r.lookup, "y_min": float(r.y_min), "y_max": float(r.y_max), "w_min": float(r.w_min),
            "stops": int(len(np.unique(np.asarray(r.ramp).reshape(-1, 3), axis=0)))}
