"""Render settings, each defined once: name, type, default, bounds, meaning.

The same table drives `Settings` (the core), the add-on's `scene.gistyle` PropertyGroup, the
headless command's flags and the README's settings table, so they cannot drift apart.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass


@dataclass(frozen=True)
class Spec:
    name: str
    type: type
    default: object
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple = ()
    group: str = "Sampling"


# Method names: the paper's two methods and its comparisons (registry in native/integrators).
METHODS = (
    ("PT", "Path tracing", "Photorealistic path tracer: the image Cycles would render"),
    ("ACP", "ACP", "Paper §4: every one-sample estimate on a remapping object becomes w·t(u)"),
    ("A1", "A1 (light angle)", "Paper §4.2: u = max(n·ωi, 0), ωi sampled toward the lights"),
    ("A2", "A2 (direct light)", "Paper §4.2: u from the direct illumination through Eq. 2"),
    ("A3", "A3 (path angle)", "Paper §4.2: u = max(n·ωi, 0), ωi sampled by the path tracer"),
    ("B", "B (image blend)", "Paper §4.2: PT blended with its texture-converted copy"),
    ("FTV", "FTV", "Paper §5: one remapping vertex per path, radiance by progressive photon mapping"),
    ("CEL", "Cel shading", "Paper §5.4 [LMHB00]: u from the normal and the direction to the light"),
    ("IMAGE", "Image processing", "Paper §5.4: PT recoloured with the weight images fr, fl, fd"),
)

SPECS = (
    Spec("method", str, "PT", "Rendering method", choices=tuple(m[0] for m in METHODS), group="Method"),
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
)

SPEC_BY_NAME = {s.name: s for s in SPECS}


@dataclass
class Settings:
    method: str = "PT"
    samples: int = 64
    seed: int = 0
    max_bounces: int = 8
    diffuse_bounces: int = 4
    glossy_bounces: int = 4
    transmission_bounces: int = 8
    rr_depth: int = 3
    filter_type: str = "BLACKMAN_HARRIS"
    filter_width: float = 1.5
    threads: int = 0
    passes: int = 0
    ftv_rays_per_pixel: int = 16
    ftv_photons: int = 20000
    ftv_iterations: int = 100
    ftv_alpha: float = 0.6
    ftv_radius: float = 0.0
    ftv_radius_relative: float = 0.05
    ftv_glossy_samples: int = 8
    ftv_direct_samples: int = 0
    ftv_radius_schedule: str = "PROGRESSIVE"

    def validated(self) -> "Settings":
        """Return a copy with types coerced; raise SettingsError naming a bad setting."""
        out = {}
        for f in dataclasses.fields(self):
            spec = SPEC_BY_NAME[f.name]
            v = getattr(self, f.name)
            if spec.type is int and isinstance(v, float) and not v.is_integer():
                raise SettingsError(f"setting '{f.name}' must be a whole number, got {v!r}")
            try:
                v = spec.type(v)
            except (TypeError, ValueError, OverflowError):  # OverflowError: int(inf)
                raise SettingsError(f"setting '{f.name}' must be {spec.type.__name__}, got {v!r}") from None
            if spec.choices and v not in spec.choices:
                raise SettingsError(f"setting '{f.name}' must be one of {', '.join(spec.choices)}, got {v!r}")
            if spec.type in (int, float):
                if v != v:
                    raise SettingsError(f"setting '{f.name}' is NaN")
                if spec.min is not None and v < spec.min or spec.max is not None and v > spec.max:
                    raise SettingsError(f"setting '{f.name}' = {v} is outside [{spec.min}, {spec.max}]")
            out[f.name] = v
        return Settings(**out)


assert [f.name for f in dataclasses.fields(Settings)] == [s.name for s in SPECS]
assert all(getattr(Settings(), s.name) == s.default for s in SPECS)


class SettingsError(ValueError):
    """A setting out of range; the message is meant for the user."""
