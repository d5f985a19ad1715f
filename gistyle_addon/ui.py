"""Panels: Render Properties for scene.gistyle, Object Properties for obj.gistyle (the remap record).

The render panels are generated from the settings table (native.settings.SPECS): one panel per
group, in table order, so a setting added to the table appears here without UI code. What a panel
shows for the chosen method comes from the core's description of it (native.methods: the settings
it reads, whether it needs a remapping object, whether it can re-apply ramps); no method is named here.
"""
from __future__ import annotations

import bpy

from native import methods
from native.settings import SPECS

from .properties import ENGINE_ID

# Objects that have surfaces the core renders (and so can be remapping objects).
REMAP_OBJECT_TYPES = {"MESH", "CURVE", "SURFACE", "META", "FONT"}


def _groups() -> list:
    """[(group name, [spec, ...])] in first-appearance order of the table."""
    out = {}
    for spec in SPECS:
        out.setdefault(spec.group, []).append(spec)
    return list(out.items())


def _used(method_name: str, spec) -> bool:
    """Whether the method reads the setting (a method the core does not describe: show everything)."""
    method = methods.get(method_name)
    return method is None or method.uses(spec)


def _slug(group: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in group.lower()).strip("_")


class GistyleRenderPanel:
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"
    COMPAT_ENGINES = {ENGINE_ID}
    group = ""
    specs = ()

    @classmethod
    def poll(cls, context):
        props = getattr(context.scene, "gistyle", None)
        return (context.engine in cls.COMPAT_ENGINES and props is not None
                and any(_used(props.method, spec) for spec in cls.specs))

    def draw_specs(self, context, props):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        col = layout.column()
        for spec in self.specs:
            if not _used(props.method, spec):
                continue
            if spec.name == "seed":     # Cycles' seed row: the value and the animated-seed toggle
                row = col.row(align=True)
                row.prop(props, "seed")
                row.prop(props, "use_animated_seed", text="", icon="TIME")
                continue
            col.prop(props, spec.name)

    def draw(self, context):
        self.draw_specs(context, context.scene.gistyle)


class _MethodPanelMixin:
    def draw(self, context):
        props = context.scene.gistyle
        self.draw_specs(context, props)
        method = methods.get(props.method)
        if method is None:
            return
        box = self.layout.box()
        box.label(text=method.description, icon="INFO")
        if method.needs_remap:
            from . import engine
            if not engine.remap_objects(context.scene):
                self.layout.label(text="No remapping object: tag one in Object Properties", icon="ERROR")
        if method.can_reapply:
            row = self.layout.row()
            row.operator("gistyle.reapply_ramps", icon="FILE_REFRESH")


class _PerformancePanelMixin:
    def draw(self, context):
        props = context.scene.gistyle
        self.draw_specs(context, props)
        self.layout.prop(props, "cluster")      # where the frame renders (native.distributed)
        self.layout.prop(context.scene.render, "use_persistent_data")   # keep the export between frames


class _FilmPanelMixin:
    def draw(self, context):
        self.draw_specs(context, context.scene.gistyle)
        # Blender's own Film > Transparent (the world seen by the camera gets alpha 0), as Cycles'
        # Film panel shows it
        self.layout.prop(context.scene.render, "film_transparent", text="Transparent")
        cyc = getattr(context.scene, "cycles", None)      # Transparent Glass: the Cycles add-on's properties
        if cyc is not None and hasattr(cyc, "film_transparent_glass"):
            col = self.layout.column()
            col.active = context.scene.render.film_transparent
            col.prop(cyc, "film_transparent_glass", text="Transparent Glass")
            sub = col.column()
            sub.active = context.scene.render.film_transparent and cyc.film_transparent_glass
            sub.prop(cyc, "film_transparent_roughness", text="Roughness Threshold")


def _make_render_panels() -> tuple:
    classes = []
    for group, specs in _groups():
        mixins = []
        if group == "Method":
            mixins.append(_MethodPanelMixin)
        elif group == "Performance":
            mixins.append(_PerformancePanelMixin)
        elif group == "Film":
            mixins.append(_FilmPanelMixin)
        name = f"GISTYLE_RENDER_PT_{_slug(group)}"
        attrs = {"bl_label": group, "bl_idname": name, "group": group, "specs": tuple(specs)}
        if group != "Method":
            attrs["bl_options"] = {"DEFAULT_CLOSED"} if group in ("Performance",) else set()
        classes.append(type(name, (*mixins, GistyleRenderPanel, bpy.types.Panel), attrs))
    return tuple(classes)


RENDER_PANELS = _make_render_panels()
globals().update({cls.__name__: cls for cls in RENDER_PANELS})  # ui.GISTYLE_RENDER_PT_ftv, ...


def ramp_owner(obj):
    """The texture whose `color_ramp` is obj's ramp, or None (never creates data: draw-safe)."""
    from . import properties
    return properties.ramp_owner(obj)


class GISTYLE_OBJECT_PT_remap(bpy.types.Panel):
    bl_label = "GI Stylise Remap"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "object"
    COMPAT_ENGINES = {ENGINE_ID}

    @classmethod
    def poll(cls, context):
        obj = context.object
        return (context.engine in cls.COMPAT_ENGINES and obj is not None
                and obj.type in REMAP_OBJECT_TYPES and getattr(obj, "gistyle", None) is not None)

    def draw_header(self, context):
        self.layout.prop(context.object.gistyle, "remap", text="")

    def draw(self, context):
        layout = self.layout
        obj = context.object
        props = obj.gistyle
        layout.active = bool(props.remap)

        owner = ramp_owner(obj)
        col = layout.column()
        col.label(text="Colour ramp t(u)")
        if owner is not None:
            col.template_color_ramp(owner, "color_ramp", expand=True)
        else:
            col.label(text="No ramp yet: tick the checkbox or pick a preset", icon="INFO")

        row = layout.row(align=True)
        for preset, label in (("TWO_TONE", "Two-tone"), ("HUE", "Hue"), ("WHITE", "White")):
            op = row.operator("gistyle.ramp_preset", text=label)
            op.preset = preset
        op = row.operator("gistyle.ramp_preset", text="", icon="ARROW_LEFTRIGHT")
        op.preset = "INVERT"

        layout.use_property_split = True
        layout.use_property_decorate = False
        col = layout.column(align=True)
        col.prop(props, "y_min")
        col.prop(props, "y_max")
        col.operator("gistyle.auto_range", icon="AUTO")
        layout.prop(props, "w_min")
        if props.y_max < props.y_min:
            layout.label(text="Y Max is below Y Min: the render will stop with an error", icon="ERROR")
        elif props.y_max == props.y_min:
            layout.label(text="Y Min equals Y Max: the ramp becomes a step", icon="INFO")
        self.draw_luminance(context, obj, owner)

    @staticmethod
    def luminance_lines(summ: dict, y_min: float, y_max: float, stops) -> list:
        """The lines of the luminance box: the range received, then where each ramp stop falls."""
        from native.autorange import fraction_below
        lines = [f"Y received: {summ['min']:.3g} – {summ['max']:.3g} (5%: {summ['p5']:.3g}, "
                 f"median {summ['median']:.3g}, 95%: {summ['p95']:.3g})"]
        for k, p in enumerate(stops):
            y = y_min + p * (y_max - y_min)
            lines.append(f"Stop {k + 1} (u {p:.2f}) at Y {y:.3g}: {100 * fraction_below(summ, y):.0f}% of the "
                         "object below")
        return lines

    def draw_luminance(self, context, obj, owner):
        from . import last_render
        summ = last_render.LUMINANCE.get(context.scene.name, {}).get(obj.name)
        box = self.layout.box()
        if not summ:
            box.label(text="Luminance: render with FTV or use Auto Range to see it", icon="INFO")
            return
        props = obj.gistyle
        stops = [e.position for e in owner.color_ramp.elements] if owner is not None else [0.0, 1.0]
        for line in self.luminance_lines(summ, props.y_min, props.y_max, stops):
            box.label(text=line)


classes = (*RENDER_PANELS, GISTYLE_OBJECT_PT_remap)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        if getattr(cls, "is_registered", False):
            bpy.utils.unregister_class(cls)
