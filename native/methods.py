"""What each rendering method is, for its clients: name, label, the settings that apply, the passes
it produces for a scene, and whether it can re-apply ramps to a kept render.

The table is declarative, imports nothing and is the one list of methods: `Settings` takes its
method choices from it, the add-on builds its method menu, its panels and its render passes from it
(as Cycles' blender/sync.cpp takes the film's pass list from the core), and
native.integrators.registry holds one integrator per entry. A method added here (or at run time with
`register`) appears in every client without their code naming it.
"""
from __future__ import annotations

from typing import NamedTuple

# The groups of native.settings.SPECS a method reads (a setting added to a group reaches every
# method that reads the group, and its panel, without an edit here).
PER_SAMPLE_GROUPS = ("Method", "Sampling", "Light Paths", "Film", "Performance")
FTV_GROUPS = PER_SAMPLE_GROUPS + ("FTV",)


class MethodInfo(NamedTuple):
    """One rendering method.

    name: the identifier (Settings.method); label, description: for menus and help.
    groups: the settings groups it reads; ignores: settings of those groups it does not read.
    passes: its extra passes besides Combined, in order;
    object_passes: for each remapping object, sorted by name, one pass per prefix, named prefix +
    object name. can_reapply: its Result.state takes new remap records without tracing
    (native.reapply). needs_remap: it stylises remapping objects (without one it renders PT's image).
    """
    name: str
    label: str
    description: str
    groups: tuple = PER_SAMPLE_GROUPS
    ignores: tuple = ()
    passes: tuple = ()
    object_passes: tuple = ()
    can_reapply: bool = False
    needs_remap: bool = True

    def pass_names(self, remap_object_names) -> list:
        """The extra passes a render of a scene with these remapping objects produces, in order."""
        return list(self.passes) + [p + name for name in sorted(remap_object_names) for p in self.object_passes]

    def uses(self, spec) -> bool:
        """Whether this method reads the setting `spec` (a native.settings.Spec)."""
        return spec.group in self.groups and spec.name not in self.ignores


_TABLE = [
    MethodInfo("PT", "Path tracing", "Photorealistic path tracer: the image Cycles would render", needs_remap=False),
    MethodInfo("ACP", "ACP", "Paper §4: every one-sample estimate on a remapping object becomes w·t(u)"),
    MethodInfo("A1", "A1 (light angle)", "Paper §4.2: u = max(n·ωi, 0), ωi sampled toward the lights"),
    MethodInfo("A2", "A2 (direct light)", "Paper §4.2: u from the direct illumination through Eq. 2"),
    MethodInfo("A3", "A3 (path angle)", "Paper §4.2: u = max(n·ωi, 0), ωi sampled by the path tracer"),
    # "PT": the photorealistic image; "Weight <object>": the weight image f.
    MethodInfo("B", "B (image blend)", "Paper §4.2: PT blended with its texture-converted copy",
               passes=("PT",), object_passes=("Weight ",)),
    # "NonTarget": light reaching the camera with no remapping vertex; "Remap <object>": radiance
    # converted at that object's remapping vertices.
    MethodInfo("FTV", "FTV", "Paper §5: one remapping vertex per path, radiance by progressive photon mapping",
               groups=FTV_GROUPS, ignores=("samples", "passes"),
               passes=("NonTarget",), object_passes=("Remap ",), can_reapply=True),
    MethodInfo("CEL", "Cel shading", "Paper §5.4 [LMHB00]: u from the normal and the direction to the light"),
    # "Select": 1 + the object chosen per pixel (0: none); "Weight <object>", "Converted <object>":
    # fr, fl and cr, cl of Fig. 9.
    MethodInfo("IMAGE", "Image processing", "Paper §5.4: PT recoloured with the weight images fr, fl, fd",
               passes=("PT", "Select"), object_passes=("Weight ", "Converted ")),
]


def all_methods() -> tuple:
    """Every method, in menu order."""
    return tuple(_TABLE)


def names() -> tuple:
    return tuple(m.name for m in _TABLE)


def get(name: str) -> MethodInfo | None:
    """The method called `name`, None for an unknown name."""
    return next((m for m in _TABLE if m.name == name), None)


def register(method: MethodInfo) -> None:
    """Add a method (an integrator for it goes in native.integrators.registry.INTEGRATORS)."""
    if get(method.name) is not None:
        raise ValueError(f"method '{method.name}' is already registered")
    _TABLE.append(method)


def unregister(name: str) -> None:
    _TABLE[:] = [m for m in _TABLE if m.name != name]
