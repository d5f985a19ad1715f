"""Auto range: y_min / y_max of a remapping object from the luminance its remapping vertices receive.

Eq. 2 maps luminance y to the ramp coordinate u = (y - y_min) / (y_max - y_min); with a fixed
y_max = 1 an ordinary scene (a 1000 W point light, a 3 W/m² sun) may never reach the upper stops.
The luminance an object receives is what FTV keeps per remapping vertex (FTVState.y, the converged
radiance's luminance, paper §5); a range between two percentiles of it puts the ramp's stops on
the object.

    y = object_luminance(state, "Sphere")          # (V,) float64 from a kept FTV state
    y_min, y_max = fit_range(y, low=5, high=95)
    state = quick_state(scene, settings)           # no kept state: a quick low-sample FTV pass
"""
from __future__ import annotations

import dataclasses

import numpy as np

# The quick pass: 1/4 resolution, one eye ray per pixel, a few photon passes.
QUICK_SCALE = 4
QUICK = dict(ftv_rays_per_pixel=1, ftv_iterations=4, ftv_glossy_samples=1)


def object_luminance(state, name: str) -> np.ndarray:
    """(V,) float64 luminance at the remapping vertices of object `name` in an FTV state."""
    if state.obj_start is None:
        state.sort()
    idx = [i for i, n in enumerate(state.names) if n == name]
    if not idx:
        raise ValueError(f"object '{name}' is not in the render")
    parts = [state.y[int(state.obj_start[o]):int(state.obj_start[o + 1])] for o in idx]
    return np.concatenate(parts).astype(np.float64) if parts else np.zeros(0)


def fit_range(y, low: float = 5.0, high: float = 95.0) -> tuple:
    """(y_min, y_max): the `low` and `high` percentiles of y (finite values only).

    Raises ValueError when there is nothing to fit (no vertex, every value non-finite) or the
    percentiles are not 0 <= low < high <= 100. A constant y gives y_min = y_max (a step)."""
    if not 0.0 <= low < high <= 100.0:
        raise ValueError(f"percentiles must satisfy 0 <= low < high <= 100, got {low}, {high}")
    y = np.asarray(y, np.float64)
    y = y[np.isfinite(y)]
    if y.size == 0:
        raise ValueError("the object received no light samples: nothing to fit")
    lo, hi = np.percentile(y, [low, high])
    return float(lo), float(hi)


def summary(y) -> dict:
    """What the remap panel shows of y: min, p5, median, p95, max, vertices, and quantiles
    (101,) float64 (the 0th..100th percentiles, for `fraction_below`); {} without vertices."""
    y = np.asarray(y, np.float64)
    y = y[np.isfinite(y)]
    if y.size == 0:
        return {}
    q = np.percentile(y, np.arange(101))
    return {"min": float(q[0]), "p5": float(q[5]), "median": float(q[50]), "p95": float(q[95]),
            "max": float(q[100]), "vertices": int(y.size), "quantiles": q}


def fraction_below(summ: dict, y: float) -> float:
    """Fraction (0..1, to 1 %) of the object's vertices with luminance below y."""
    q = summ["quantiles"]
    return float(np.searchsorted(q, y, side="left")) / (len(q) - 1) if y <= q[-1] else 1.0


def quick_state(scene, settings, scale: int = QUICK_SCALE, progress=None):
    """An FTV state from a quick low-sample pass (resolution / scale, QUICK settings, the scene's
    photons per pass and seed). The ramps do not matter: only the luminance is read."""
    from .render import render
    from .settings import Settings
    from .scene import Object
    st = dataclasses.replace(settings or Settings(), method="FTV", **QUICK)
    # Any valid interval will do (the user's may be the inverted one being repaired).
    objects = [Object(o.name, dataclasses.replace(o.remap, y_min=0.0, y_max=1.0, w_min=0.0)) for o in scene.objects]
    sc = dataclasses.replace(scene, objects=objects, width=max(1, scene.width // scale),
                             height=max(1, scene.height // scale))
    return render(sc, st, progress=progress).state
