"""Render settings, each defined once: name, type, default, bounds, meaning.

The same table drives `Settings` (the core), the add-on's `scene.gistyle` PropertyGroup, the
headless command's flags and the README's settings table, so they cannot drift apart.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from . import methods


@dataclass(frozen=True)
class Spec:
    name: str
    type: type
    default: object
    description: str
    min: float | None = None
    max: float | None = None
    choices: object = ()      # the allowed values: a tuple, or a function returning one (the method table)
    group: str = "Sampling"

    def options(self) -> tuple:
        """The allowed values now (the method table can grow at run time: native.methods.register)."""
        return tuple(self.choices()) if callable(self.choices) else tuple(self.choices)


SPECS = (
    Spec("method", str, "PT", "Rendering method", choices=methods.names, group="Method"),
    Spec("samples", int, 64, "Samples per pixel (PT, ACP and the §4.2 comparisons)", 1, 1 << 20),
    Spec("seed", int, 0, "Random seed: the same scene, settings and seed give the same image", 0, 2**31 - 1),
    Spec("max_bounces", int, 8, "Total bounce limit", 0, 1024, group="Light Paths"),
    Spec("diffuse_bounces", int, 4, "Diffuse bounce limit", 0, 1024, group="Light Paths"),
    Spec("glossy_bounces", int, 4, "Glossy bounce limit", 0, 1024, group="Light Paths"),
    Spec("transmission_bounces", int, 8, "Transmission bounce limit", 0, 1024, group="Light Paths"),
    Spec("rr_depth", int, 3, "Bounces before Russian roulette may end a path", 0, 1024, group="Light Paths"),
    Spec("filter_type", str, "BLACKMAN_HARRIS", "Pixel filter", choices=("BLACKMAN_HARRIS", "BOX"),
         group="Film"),
    Spec("filter_width", float, 1.5, "Pixel filter width in pixels (Blackman–Harris)", 0.01, 10.0, group="Film"),
    Spec("threads", int, 0, "Worker threads (0: one per core)", 0, 256, group="Performance"),
    Spec("passes", int, 0, "Progressive passes (0: automatic, about one per 4 spp)", 0, 1 << 20,
         group="Performance"),
    # FTV, paper Table 1.
    Spec("ftv_rays_per_pixel", int, 16, "FTV: eye paths per pixel (Table 1 'Ray per pixel')", 1, 4096, group="FTV"),
    Spec("ftv_photons", int, 20000, "FTV: photons emitted per photon pass", 1, 1 << 28, group="FTV"),
    Spec("ftv_iterations", int, 100, "FTV: photon passes (Table 1 'Number of iterations')", 1, 1 << 20, group="FTV"),
    Spec("ftv_alpha", float, 0.6, "FTV: PPM radius reduction ratio α", 0.01, 1.0, group="FTV"),
    Spec("ftv_radius", float, 0.0, "FTV: initial gather radius in scene units (0: use the relative radius)",
         0.0, 1e6, group="FTV"),
    Spec("ftv_radius_relative", float, 0.05,
         "FTV: initial radius as a fraction of the remapping object's bounding-box diagonal", 0.0, 1.0,
         group="FTV"),
    Spec("ftv_glossy_samples", int, 8,
         "FTV: path-traced sub-paths per remapping vertex on a glossy or mirror surface (§5.6); its "
         "radiance is their mean, converted once, so more sub-paths lower both noise and bias", 1, 1 << 16,
         group="FTV"),
    Spec("ftv_direct_samples", int, 0,
         "FTV: light samples per photon-mapping vertex for its direct light (next-event estimation; "
         "photons then carry the indirect light only). 0: all light from photons, as the paper", 0, 4096,
         group="FTV"),
    Spec("ftv_radius_schedule", str, "PROGRESSIVE",
         "FTV: photon gather radius per pass. PROGRESSIVE: the paper's PPM, each pass shrinks a vertex's "
         "radius by the photons it found; PROBABILISTIC: Knaus & Zwicker 2011, pass i's radius depends "
         "on i and α only, so passes are independent", choices=("PROGRESSIVE", "PROBABILISTIC"), group="FTV"),
    Spec("ftv_photon_emission", str, "UNIFORM",
         "FTV: UNIFORM: photons as the paper; GUIDED: more toward remapping vertices, reweighted (PROGRESSIVE only)",
         choices=("UNIFORM", "GUIDED"), group="FTV"),
)

SPEC_BY_NAME = {s.name: s for s in SPECS}


def _validated(self) -> "Settings":
    """Return a copy with types coerced; raise SettingsError naming a bad setting."""
    out = {}
    for spec in SPECS:
        v = getattr(self, spec.name)
        if spec.type is int and isinstance(v, float) and not v.is_integer():
            raise SettingsError(f"setting '{spec.name}' must be a whole number, got {v!r}")
        try:
            v = spec.type(v)
        except (TypeError, ValueError, OverflowError):  # OverflowError: int(inf)
            raise SettingsError(f"setting '{spec.name}' must be {spec.type.__name__}, got {v!r}") from None
        options = spec.options()
        if options and v not in options:
            raise SettingsError(f"setting '{spec.name}' must be one of {', '.join(options)}, got {v!r}")
        if spec.type in (int, float):
            if v != v:
                raise SettingsError(f"setting '{spec.name}' is NaN")
            if spec.min is not None and v < spec.min or spec.max is not None and v > spec.max:
                raise SettingsError(f"setting '{spec.name}' = {v} is outside [{spec.min}, {spec.max}]")
        out[spec.name] = v
    return Settings(**out)


# One field per row of the table, in table order, with its default.
Settings = dataclasses.make_dataclass(
    "Settings", [(s.name, s.type, dataclasses.field(default=s.default)) for s in SPECS],
    namespace={"validated": _validated, "__doc__": "Render settings: one field per row of SPECS (native.settings)."})
Settings.__module__ = __name__       # pickles (a cluster render sends it) as native.settings.Settings


class SettingsError(ValueError):
    """A setting out of range; the message is meant for the user."""
