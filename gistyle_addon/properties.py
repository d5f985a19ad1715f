"""Blender properties of GI Stylise: render settings on the scene, remap records on objects.

`scene.gistyle` (GISTYLE_SceneProps) is generated from `native.settings.SPECS`, so the settings
table stays the one place where a setting is defined. `settings_from_scene(scene)` turns it into
a `native.Settings`.

`obj.gistyle` (GISTYLE_ObjectProps) holds an object's remap record (paper §3, §4.1):

    remap          the object is a remapping object (ticking it creates the ramp, black → white)
    y_min, y_max   the interval of Eq. 2 (u = (y - y_min) / (y_max - y_min), clamped to [0, 1])
    w_min          the minimum weight of Eq. 1 (w = max(y, w_min))
    ramp           the 1D texture t: a `bpy.types.Texture` whose `color_ramp` is the ramp.
                   Draw it with `layout.template_color_ramp(obj.gistyle.ramp, "color_ramp",
                   expand=True)` (after `ensure_ramp(obj)`; a UI draw() may not create it).

Editing remap, y_min, y_max or w_min calls every function in REMAP_LISTENERS with the object
(the engine's live ramps and viewport listen).

Why a Texture: a ColorRamp only exists inside an ID (a texture or a node), and a texture ID
survives save/reload and is drawn by `template_color_ramp`.

Duplication. A pointer property is copied by reference, so Shift+D (or `obj.copy()`) first gives
the copy the *same* ramp texture — a correct ramp, but a shared one. Every ramp texture carries
the name of the object that owns it (`texture["gistyle_owner"]`); `ensure_ramp(obj)` and
`set_ramp(obj, ...)` give an object that is not the owner its own copy before anything is
changed, and a `depsgraph_update_post` handler (installed by `register()`) does the same for
every object whenever the number of objects in the file changes, i.e. right after a duplicate.
So editing the copy's ramp never changes the original's. Linked duplicates (Alt+D) get their own
ramp too: the ramp belongs to the object, not to its mesh.

Scripting API (plain functions, no operators):
    ramp_owner(obj) -> the ramp texture or None (never creates data: safe in draw())
    ensure_ramp(obj) -> bpy.types.ColorRamp
    set_ramp(obj, stops, interpolation="LINEAR", color_mode="RGB", hue_interpolation="NEAR")
    ramp_table(obj, samples=256) -> (table (K, 3) float32, lookup "LINEAR" | "CONSTANT")
    remap_record(obj) -> native.scene.Remap
    settings_from_scene(scene) -> native.Settings

This module imports only bpy, numpy and native/: it works without the rest of the add-on.
"""
from __future__ import annotations

import bpy
import numpy as np
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

# Absolute imports of native/ (the extension build rewrites them to relative ones).
from native import methods as native_methods
from native import scene as native_scene
from native import settings as native_settings

ENGINE_ID = "GISTYLE"                     # the RenderEngine bl_idname (engine.py)
RAMP_OWNER_KEY = "gistyle_owner"
RAMP_TEXTURE_PREFIX = ".GIStyle ramp "  # the leading dot hides it from ID selectors
RAMP_INTERPOLATIONS = ("EASE", "CARDINAL", "LINEAR", "B_SPLINE", "CONSTANT")
RAMP_COLOR_MODES = ("RGB", "HSV", "HSL")
RAMP_HUE_INTERPOLATIONS = ("NEAR", "FAR", "CW", "CCW")
MAX_RAMP_STOPS = 32  # Blender's ColorRamp limit (MAXCOLORBAND)


# -- scene settings, generated from native.settings.SPECS ---------------------------------------

def _enum_items(spec):
    """EnumProperty items for a Spec with choices (the method enum: the core's methods and labels)."""
    if spec.name == "method":
        return [(m.name, m.label, m.description) for m in native_methods.all_methods()]
    return [(c, c.replace("_", " ").title(), "") for c in spec.options()]


def _setting_edited(props, context):
    """Update callback of every setting: tag the scene, so that the change reaches the depsgraph
    (and a viewport in Rendered shading restarts) from a script as from the UI; Blender tags
    nothing for an add-on property without one."""
    props.id_data.update_tag()


def _property_for(spec):
    """The bpy.props definition of one setting."""
    kw = {"name": spec.name.replace("_", " ").title(), "description": spec.description, "update": _setting_edited}
    if spec.options():
        return EnumProperty(items=_enum_items(spec), default=spec.default, **kw)
    bounds = {}
    if spec.min is not None:
        bounds["min"] = spec.type(spec.min)
    if spec.max is not None:
        bounds["max"] = spec.type(spec.max)
    if spec.type is bool:
        return BoolProperty(default=spec.default, **kw)
    if spec.type is int:
        return IntProperty(default=spec.default, **bounds, **kw)
    if spec.type is float:
        return FloatProperty(default=spec.default, **bounds, **kw)
    if spec.type is str:
        return StringProperty(default=spec.default, **kw)
    raise TypeError(f"setting '{spec.name}': no Blender property for type {spec.type.__name__}")


def _scene_props_class():
    """The scene settings PropertyGroup, built from the table when the add-on registers (so the
    method menu lists the methods the core has then)."""
    return type(
        "GISTYLE_SceneProps",
        (bpy.types.PropertyGroup,),
        {
            "__doc__": "GI Stylise render settings (generated from native.settings.SPECS)",
            "__annotations__": {
                **{spec.name: _property_for(spec) for spec in native_settings.SPECS},
                # Where the frame renders, not how: not a setting of the core (native.distributed.render).
                "cluster": StringProperty(
                    name="Cluster", default="",
                    description="Address of a Dask scheduler (tcp://HOST:8786) whose workers render this frame "
                                "together; empty: this machine"),
                # How the seed is chosen per frame, not a setting of the core (animated_seed).
                "use_animated_seed": BoolProperty(
                    name="Animated Seed", default=False,
                    description="Use a different seed for each frame (Cycles' Use Animated Seed): the noise "
                                "changes from frame to frame instead of staying in place"),
            },
        },
    )


GISTYLE_SceneProps = _scene_props_class()


def animated_seed(seed: int, frame: int) -> int:
    """The seed of `frame` when the seed follows the frame: Cycles' hash_uint2(frame, seed)
    (Bob Jenkins' lookup3 final mix, intern/cycles/util/hash.h), kept to the seed's range
    [0, 2^31 - 1]."""
    m = 0xFFFFFFFF

    def rot(x, k):
        return ((x << k) | (x >> (32 - k))) & m
    a = b = c = (0xDEADBEEF + (2 << 2) + 13) & m
    a, b = (a + (frame & m)) & m, (b + (seed & m)) & m
    c ^= b; c = (c - rot(b, 14)) & m      # noqa: E702  lookup3 final(a, b, c)
    a ^= c; a = (a - rot(c, 11)) & m      # noqa: E702
    b ^= a; b = (b - rot(a, 25)) & m      # noqa: E702
    c ^= b; c = (c - rot(b, 16)) & m      # noqa: E702
    a ^= c; a = (a - rot(c, 4)) & m       # noqa: E702
    b ^= a; b = (b - rot(a, 14)) & m      # noqa: E702
    c ^= b; c = (c - rot(b, 24)) & m      # noqa: E702
    return c & 0x7FFFFFFF


def settings_from_scene(scene) -> "native_settings.Settings":
    """The scene's GI Stylise settings as a validated native.Settings.

    Raises native.settings.SettingsError (a user-readable message) for a value the table
    rejects; the property bounds make that rare.
    """
    props = scene.gistyle
    values = {spec.name: getattr(props, spec.name) for spec in native_settings.SPECS}
    for spec in native_settings.SPECS:
        if spec.type is float:  # Blender stores float32: give back the shortest decimal (0.6, not 0.6000000238)
            values[spec.name] = float(np.format_float_positional(np.float32(values[spec.name]), unique=True))
    if props.use_animated_seed:
        values["seed"] = animated_seed(values["seed"], scene.frame_current)
    return native_settings.Settings(**values).validated()


# -- per-object remap record ----------------------------------------------------------------------

# Called with the object after any of its remap settings changed (live ramps, the viewport).
REMAP_LISTENERS: list = []


def _remap_edited(props, context):
    """Update callback of y_min, y_max, w_min: tell the listeners."""
    obj = props.id_data
    for fn in list(REMAP_LISTENERS):
        fn(obj)


def _remap_toggled(props, context):
    """Update callback of the checkbox: a new remapping object gets its ramp at once."""
    obj = props.id_data
    if props.remap and getattr(obj, "library", None) is None:
        ensure_ramp(obj)
    _remap_edited(props, context)


class GISTYLE_ObjectProps(bpy.types.PropertyGroup):
    """The remap record of one object (paper §3; Eq. 1 and 2)."""

    remap: BoolProperty(
        name="Remapping Object",
        description="Stylise this object: its estimated radiance is converted to the colour ramp "
                    "(paper §3, the 'remapping object')",
        default=False, update=_remap_toggled)
    y_min: FloatProperty(
        name="Y Min",
        description="Eq. 2: luminance Y at or below which the ramp is read at u = 0 "
                    "(u = (Y - Y min) / (Y max - Y min), clamped to [0, 1])",
        default=0.0, soft_min=0.0, soft_max=10.0, precision=4, update=_remap_edited)
    y_max: FloatProperty(
        name="Y Max",
        description="Eq. 2: luminance Y at or above which the ramp is read at u = 1",
        default=1.0, soft_min=0.0, soft_max=10.0, precision=4, update=_remap_edited)
    w_min: FloatProperty(
        name="W Min",
        description="Eq. 1: minimum weight, w = max(Y, W min); the remapped radiance is w·t(u), "
                    "so a positive W min keeps dark parts from turning black",
        default=0.0, min=0.0, soft_max=1.0, precision=4, update=_remap_edited)
    ramp: PointerProperty(
        name="Ramp",
        description="The 1D texture t (a texture whose colour ramp is the ramp); "
                    "created by ensure_ramp(obj)",
        type=bpy.types.Texture)


def _owner_name(tex):
    return tex.get(RAMP_OWNER_KEY)


def _new_ramp_texture(obj):
    """A new ramp texture owned by obj, default ramp black → white (linear)."""
    tex = bpy.data.textures.new(RAMP_TEXTURE_PREFIX + obj.name, type="NONE")
    tex.use_color_ramp = True
    tex[RAMP_OWNER_KEY] = obj.name
    return tex


def _give_own_copy(obj, tex):
    copy = tex.copy()
    copy.name = RAMP_TEXTURE_PREFIX + obj.name
    copy[RAMP_OWNER_KEY] = obj.name
    obj.gistyle.ramp = copy
    return copy


def ramp_owner(obj):
    """The texture whose `color_ramp` is obj's ramp, or None. Never creates data (draw-safe)."""
    props = getattr(obj, "gistyle", None)
    tex = props.ramp if props is not None else None
    return tex if tex is not None and tex.use_color_ramp else None


def ensure_ramp(obj) -> "bpy.types.ColorRamp":
    """Return obj's colour ramp, creating it (black → white, linear) if it has none.

    If obj shares its ramp texture with the object that owns it (after a duplicate), obj first
    gets its own copy, so changing it leaves the other object alone. Must not be called from a
    UI draw() or a render thread (it may create data).
    """
    props = obj.gistyle
    tex = props.ramp
    if tex is None:
        tex = _new_ramp_texture(obj)
        props.ramp = tex
    else:
        owner = _owner_name(tex)
        if owner != obj.name:
            owner_obj = bpy.data.objects.get(owner) if owner else None
            if owner_obj is not None and owner_obj is not obj and owner_obj.gistyle.ramp == tex:
                tex = _give_own_copy(obj, tex)
            else:  # the owner was renamed or deleted: obj takes the texture over
                tex[RAMP_OWNER_KEY] = obj.name
        if not tex.use_color_ramp:
            tex.use_color_ramp = True
    return tex.color_ramp


def unshare_ramps() -> int:
    """Give every object that shares another object's ramp texture its own copy.

    Of the objects pointing at one texture, the one named in the texture's owner tag keeps it
    (else the first by name). Returns the number of copies made.
    """
    users = {}
    for obj in bpy.data.objects:
        if obj.library is not None:
            continue
        tex = obj.gistyle.ramp
        if tex is not None:
            users.setdefault(tex.name_full, (tex, []))[1].append(obj)
    made = 0
    for tex, objs in users.values():
        if len(objs) < 2:
            continue
        objs.sort(key=lambda o: o.name)
        keeper = next((o for o in objs if o.name == _owner_name(tex)), objs[0])
        tex[RAMP_OWNER_KEY] = keeper.name
        for obj in objs:
            if obj is not keeper:
                _give_own_copy(obj, tex)
                made += 1
    return made


_last_object_count = [-1]


@bpy.app.handlers.persistent
def _unshare_after_duplicate(scene, depsgraph=None):
    """depsgraph_update_post handler: run unshare_ramps() when the number of objects changed."""
    n = len(bpy.data.objects)
    if n == _last_object_count[0]:
        return
    _last_object_count[0] = n
    try:
        unshare_ramps()
    except (AttributeError, RuntimeError):  # data not writable in this context: try next time
        _last_object_count[0] = -1


def _parsed_stops(stops) -> list:
    """[(position, (r, g, b[, a])), ...] sorted by position, every value checked; else ValueError."""
    try:
        parsed = [(float(p), tuple(float(c) for c in col)) for p, col in stops]
    except (TypeError, ValueError):
        raise ValueError("set_ramp: stops must be (position, (r, g, b)) pairs of numbers") from None
    if not parsed:
        raise ValueError("set_ramp: at least one stop is needed")
    if len(parsed) > MAX_RAMP_STOPS:
        raise ValueError(f"set_ramp: a colour ramp holds at most {MAX_RAMP_STOPS} stops, got {len(parsed)}")
    for p, col in parsed:
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"set_ramp: stop position {p} is outside [0, 1]")
        if len(col) not in (3, 4):
            raise ValueError(f"set_ramp: a colour needs 3 or 4 components, got {col}")
        if not all(np.isfinite(col)):
            raise ValueError(f"set_ramp: the colour at {p} is not finite: {col}")
    return sorted(parsed, key=lambda s: s[0])


def set_ramp(obj, stops, interpolation="LINEAR", color_mode="RGB", hue_interpolation="NEAR"):
    """Replace obj's ramp by `stops`.

    stops: [(position, (r, g, b) or (r, g, b, a)), ...], 1 to MAX_RAMP_STOPS of them, positions
    in [0, 1], colours finite linear RGB (alpha defaults to 1; the renderer ignores it).
    interpolation: one of RAMP_INTERPOLATIONS; color_mode: "RGB", "HSV" or "HSL";
    hue_interpolation (HSV/HSL only): "NEAR", "FAR", "CW" or "CCW". Returns the ColorRamp.
    Everything is checked before the ramp is touched: a ValueError leaves it as it was.
    """
    stops = _parsed_stops(stops)
    if interpolation not in RAMP_INTERPOLATIONS:
        raise ValueError(f"set_ramp: interpolation must be one of {RAMP_INTERPOLATIONS}")
    if color_mode not in RAMP_COLOR_MODES:
        raise ValueError(f"set_ramp: color_mode must be one of {RAMP_COLOR_MODES}")
    if hue_interpolation not in RAMP_HUE_INTERPOLATIONS:
        raise ValueError(f"set_ramp: hue_interpolation must be one of {RAMP_HUE_INTERPOLATIONS}")
    ramp = ensure_ramp(obj)
    ramp.color_mode = color_mode
    ramp.interpolation = interpolation
    if color_mode != "RGB":
        ramp.hue_interpolation = hue_interpolation
    elements = ramp.elements
    while len(elements) > 1:  # a ColorRamp keeps at least one element
        elements.remove(elements[-1])
    first = elements[0]
    first.position = stops[0][0]
    first.color = stops[0][1] + (1.0,) * (4 - len(stops[0][1]))
    for p, col in stops[1:]:
        e = elements.new(p)  # inserted in sorted order, returns the new element
        e.color = col + (1.0,) * (4 - len(col))
    return ramp


DEFAULT_RAMP = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]], np.float32)


def ramp_table(obj, samples: int = 256):
    """Sample obj's ramp: t_k = ramp(u_k), u_k = k / (K - 1), k = 0 .. K-1 (K = samples).

    Returns (table (K, 3) float32 linear RGB, lookup) where lookup is "CONSTANT" if the ramp
    uses constant interpolation (the table keeps its exact colours) else "LINEAR". An object
    without a ramp gives the default black → white ramp (what ensure_ramp would create);
    nothing is created, so this is safe at render time.
    """
    samples = int(samples)
    if samples < 2:
        raise ValueError("ramp_table: samples must be at least 2")
    props = getattr(obj.original if obj.is_evaluated else obj, "gistyle", None)
    tex = props.ramp if props is not None else None
    ramp = tex.color_ramp if tex is not None and tex.use_color_ramp else None
    if ramp is None:
        u = np.linspace(0.0, 1.0, samples, dtype=np.float32)[:, None]  # (K, 1)
        return (DEFAULT_RAMP[0] + u * (DEFAULT_RAMP[1] - DEFAULT_RAMP[0])).astype(np.float32), "LINEAR"
    table = np.empty((samples, 3), np.float32)  # (K, 3)
    for k in range(samples):
        table[k] = ramp.evaluate(k / (samples - 1))[:3]
    lookup = "CONSTANT" if ramp.interpolation == "CONSTANT" else "LINEAR"
    return table, lookup


def remap_record(obj, samples: int = 256) -> "native_scene.Remap":
    """obj's remap record as a native.scene.Remap (disabled if obj has no gistyle properties)."""
    src = obj.original if obj.is_evaluated else obj
    props = getattr(src, "gistyle", None)
    if props is None:
        return native_scene.Remap()
    table, lookup = ramp_table(src, samples)
    return native_scene.Remap(enabled=bool(props.remap), ramp=table, lookup=lookup,
                              y_min=float(props.y_min), y_max=float(props.y_max), w_min=float(props.w_min))


# -- registration ---------------------------------------------------------------------------------

classes = (GISTYLE_SceneProps, GISTYLE_ObjectProps)


def register():
    global GISTYLE_SceneProps, classes
    if not getattr(GISTYLE_SceneProps, "is_registered", False):
        GISTYLE_SceneProps = _scene_props_class()
        classes = (GISTYLE_SceneProps, GISTYLE_ObjectProps)
    for cls in classes:
        if not getattr(cls, "is_registered", False):
            bpy.utils.register_class(cls)
    bpy.types.Scene.gistyle = PointerProperty(type=GISTYLE_SceneProps)
    bpy.types.Object.gistyle = PointerProperty(type=GISTYLE_ObjectProps)
    handlers = bpy.app.handlers.depsgraph_update_post
    if _unshare_after_duplicate not in handlers:
        handlers.append(_unshare_after_duplicate)
    _last_object_count[0] = -1


def unregister():
    handlers = bpy.app.handlers.depsgraph_update_post
    while _unshare_after_duplicate in handlers:
        handlers.remove(_unshare_after_duplicate)
    for owner in (bpy.types.Object, bpy.types.Scene):
        if hasattr(owner, "gistyle"):
            del owner.gistyle
    for cls in reversed(classes):
        if getattr(cls, "is_registered", False):
            bpy.utils.unregister_class(cls)
