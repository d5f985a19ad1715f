"""Operators: colour-ramp presets for a remapping object, "Re-apply ramps" after a render whose
method keeps its state (native.methods: can_reapply; FTV), and "Auto Range" (y_min / y_max from the
luminance the object receives)."""
from __future__ import annotations

import colorsys

import bpy

# Preset colours, scene-linear RGBA (ColorRamp colours are scene-linear).
TWO_TONE_DARK = (0.06, 0.07, 0.16, 1.0)
TWO_TONE_LIGHT = (0.93, 0.80, 0.62, 1.0)
WHITE = (1.0, 1.0, 1.0, 1.0)
HUE_STOPS = 7


def _srgb_to_linear(c: float) -> float:
    """IEC 61966-2-1 sRGB decoding."""
    return c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4


def preset_stops(preset: str, current=None):
    """(interpolation, [(position, (r, g, b, a)), ...]) for a preset.

    TWO_TONE: quantised two-colour toon ramp (CONSTANT: dark below u = 0.5, light above).
    HUE:      a hue sweep from blue (u = 0) to red (u = 1), linear interpolation.
    WHITE:    constant white (the remapping object shows w·1: the weight alone).
    INVERT:   `current` (interpolation, stops) mirrored, t'(u) = t(1 - u); for CONSTANT ramps the
              steps are rebuilt so each colour keeps its interval.
    """
    if preset == "TWO_TONE":
        return "CONSTANT", [(0.0, TWO_TONE_DARK), (0.5, TWO_TONE_LIGHT)]
    if preset == "HUE":
        stops = []
        for k in range(HUE_STOPS):
            u = k / (HUE_STOPS - 1)
            r, g, b = colorsys.hsv_to_rgb((1.0 - u) * 2.0 / 3.0, 1.0, 1.0)  # hue 240° -> 0°
            stops.append((u, (_srgb_to_linear(r), _srgb_to_linear(g), _srgb_to_linear(b), 1.0)))
        return "LINEAR", stops
    if preset == "WHITE":
        return "LINEAR", [(0.0, WHITE), (1.0, WHITE)]
    if preset == "INVERT":
        if current is None:
            raise ValueError("INVERT needs the current ramp")
        interp, stops = current
        stops = sorted(stops, key=lambda s: s[0])
        if interp == "CONSTANT":
            # Colour c_i holds on [p_i, p_{i+1}) (c_0 also below p_0): mirrored, c_last starts at
            # 0 and c_{i-1} starts at 1 - p_i.
            out = [(0.0, stops[-1][1])]
            out += [(1.0 - stops[i][0], stops[i - 1][1]) for i in range(len(stops) - 1, 0, -1)]
            return interp, out
        return interp, [(1.0 - p, c) for p, c in reversed(stops)]
    raise ValueError(f"unknown ramp preset {preset!r}")


def read_ramp(ramp):
    """(interpolation, [(position, rgba), ...]) of a bpy ColorRamp."""
    return ramp.interpolation, [(e.position, tuple(e.color)) for e in ramp.elements]


class GISTYLE_OT_ramp_preset(bpy.types.Operator):
    """Set the remapping colour ramp t(u) of the active object to a preset"""
    bl_idname = "gistyle.ramp_preset"
    bl_label = "Ramp Preset"
    bl_options = {"REGISTER", "UNDO"}

    preset: bpy.props.EnumProperty(
        name="Preset",
        items=(
            ("TWO_TONE", "Two-tone", "Quantised two-colour toon ramp: dark below u = 0.5, light above"),
            ("HUE", "Hue sweep", "Hues from blue (u = 0) to red (u = 1)"),
            ("INVERT", "Invert", "Mirror the current ramp: t(u) becomes t(1 - u)"),
            ("WHITE", "White", "Constant white: shows the weight w alone"),
        ),
        default="TWO_TONE",
    )

    @classmethod
    def poll(cls, context):
        obj = context.object
        return obj is not None and getattr(obj, "gistyle", None) is not None

    def execute(self, context):
        from . import properties
        obj = context.object
        ramp = properties.ensure_ramp(obj)
        try:
            interp, stops = preset_stops(self.preset, read_ramp(ramp))
            # Positions of mirrored stops can round just outside [0, 1].
            stops = [(min(max(p, 0.0), 1.0), c) for p, c in stops]
            properties.set_ramp(obj, stops, interpolation=interp, color_mode="RGB")
        except ValueError as e:
            self.report({"ERROR"}, str(e))
            return {"CANCELLED"}
        obj.update_tag()
        return {"FINISHED"}


class GISTYLE_OT_reapply_ramps(bpy.types.Operator):
    """Apply the current colour ramps, y min, y max and w min to the last render without tracing again"""
    bl_idname = "gistyle.reapply_ramps"
    bl_label = "Re-apply ramps"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        from . import last_render
        scene = context.scene
        last = last_render.LAST_RENDER.get(scene.name) if scene is not None else None
        if last is None or not last.can_reapply:
            cls.poll_message_set("Needs a finished render of this scene with a method that keeps its state (FTV)")
            return False
        return True

    def execute(self, context):
        import native
        from . import last_render
        try:
            last_render.reapply_ramps(context.scene, invoke=not bpy.app.background)
        except (native.SceneError, RuntimeError) as e:
            self.report({"ERROR"}, str(e).strip().removeprefix("Error: "))
            return {"CANCELLED"}
        return {"FINISHED"}


class GISTYLE_OT_auto_range(bpy.types.Operator):
    """Set Y Min and Y Max of the active remapping object from the luminance it receives (percentiles of its remapping vertices: from the last FTV render, else from a quick low-sample pass)"""
    bl_idname = "gistyle.auto_range"
    bl_label = "Auto Range"
    bl_options = {"REGISTER", "UNDO"}

    low: bpy.props.FloatProperty(name="Low Percentile", description="Y Min: this percentile of the luminance",
                                 default=5.0, min=0.0, max=100.0)
    high: bpy.props.FloatProperty(name="High Percentile", description="Y Max: this percentile of the luminance",
                                  default=95.0, min=0.0, max=100.0)

    @classmethod
    def poll(cls, context):
        obj = context.object
        if obj is None or getattr(obj, "gistyle", None) is None or not obj.gistyle.remap:
            cls.poll_message_set("Needs an active remapping object")
            return False
        return True

    def execute(self, context):
        import native
        from native import autorange
        from . import last_render
        from .export import ExportError, export_scene
        from .properties import settings_from_scene
        scene, obj = context.scene, context.object
        last = last_render.LAST_RENDER.get(scene.name)
        try:
            if last is not None and last.can_reapply and obj.name in last.state.names:
                state, source = last.state, f"the last {last.method} render"
            else:
                nscene, _ = export_scene(context.evaluated_depsgraph_get())
                state = autorange.quick_state(nscene, settings_from_scene(scene))
                source = "a quick low-sample pass"
            y = autorange.object_luminance(state, obj.name)
            y_min, y_max = autorange.fit_range(y, self.low, self.high)
        except (ExportError, native.SceneError, native.SettingsError, ValueError) as e:
            self.report({"ERROR"}, f"Auto range: {e}")
            return {"CANCELLED"}
        last_render.LUMINANCE.setdefault(scene.name, {})[obj.name] = autorange.summary(y)
        props = obj.gistyle
        # y_max first when it rises, so that y_max >= y_min holds at every step (each set re-textures).
        if y_max >= props.y_max:
            props.y_max, props.y_min = y_max, y_min
        else:
            props.y_min, props.y_max = y_min, y_max
        self.report({"INFO"}, f"Y Min {y_min:.4g}, Y Max {y_max:.4g}: the {self.low:g}th and {self.high:g}th "
                              f"percentiles of {len(y)} vertices from {source}")
        return {"FINISHED"}


classes = (GISTYLE_OT_ramp_preset, GISTYLE_OT_reapply_ramps, GISTYLE_OT_auto_range)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        if getattr(cls, "is_registered", False):
            bpy.utils.unregister_class(cls)
