"""FTV phase 3 (paper §5, Eq. 1, 2, 5): the kept state, the accumulation, and re-texturing.

`Result.state` (an FTVState) keeps every remapping vertex's pixel, object, attenuation and
converged radiance, so `reapply(state, objects)` re-textures with new ramps / y_min / y_max /
w_min without tracing.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ...image_io import luminance
from ...kernels import remap as remap_kernels
from ...kernels.sched import run as _run
from ...remap import RemapTable
from ...result import Result
from .steps import to_end

# Vertex kinds.
PHOTON_VERTEX, GLOSSY_VERTEX, EMISSION_VERTEX = 0, 1, 2


@dataclass
class FTVState:
    """What `reapply` needs: every remapping vertex and the non-target image.

    width, height; counts (H·W,) int64 eye paths per pixel; nontarget (H·W, 3) float64 sums;
    per vertex, sorted by object (object o owns rows obj_start[o]:obj_start[o + 1]):
    pixel (V,) int32, obj (V,) int32, kind (V,) int8 (PHOTON_VERTEX, GLOSSY_VERTEX, EMISSION_VERTEX), atten (V, 3)
    float32, radiance (V, 3) float32 (the converged estimate), y (V,) float64 its luminance;
    order (V,) int64: row r of the sorted table is row order[r] of the order vertices were found
    in; names: object names; info: counts of vertices, photons, passes; transparent (H·W,)
    float64 the eye paths' transparency summed per pixel (kernels/holdout.py; None: opaque).
    """
    width: int
    height: int
    counts: np.ndarray
    nontarget: np.ndarray
    pixel: np.ndarray
    obj: np.ndarray
    kind: np.ndarray
    atten: np.ndarray
    radiance: np.ndarray
    y: np.ndarray
    names: list
    order: np.ndarray = None
    obj_start: np.ndarray = None
    info: dict = field(default_factory=dict)
    transparent: np.ndarray = None
    # accumulate's per-object sums (n, 3) float64 and passes by remap record (int keys), for the
    # radiance they were made from: re-texturing after one object's ramp changed recomputes that
    # object alone; and its non-target pass and buffers (str keys).
    contributions: dict = field(default_factory=dict, repr=False, compare=False)

    def sort(self):
        """Permute the vertex arrays so that each object's vertices are one slice."""
        self.contributions.clear()
        order = stable_order(self.obj, len(self.names))
        for name in ("pixel", "obj", "kind", "atten", "radiance", "y"):
            if getattr(self, name) is not None:
                setattr(self, name, np.ascontiguousarray(getattr(self, name)[order]))
        self.order = order if self.order is None else self.order[order]
        self.obj_start = np.searchsorted(self.obj, np.arange(len(self.names) + 1))

    def set_radiance(self, rad_found_order: np.ndarray):
        """Set the radiance (V, 3), given in the order vertices were found in."""
        self.set_sorted_radiance(np.take(np.asarray(rad_found_order, np.float64), self.order, axis=0))

    def set_sorted_radiance(self, rad: np.ndarray):
        """Set the radiance from (V, 3) float64 rows in the state's sorted order."""
        self.radiance = rad.astype(np.float32)
        self.y = np.maximum(luminance(rad), 0.0)
        # The objects' sums were made from the old radiance; the non-target pass and the buffers
        # (keys of arrays the state still holds) stay.
        for k in [k for k in self.contributions if isinstance(k, int)]:
            del self.contributions[k]

    @property
    def nbytes(self) -> int:
        return int(sum(getattr(self, n).nbytes for n in ("counts", "nontarget", "pixel", "obj", "kind", "atten",
                                                           "radiance", "y", "order")))


def stable_order(obj: np.ndarray, n_objects: int) -> np.ndarray:
    """(V,) int64: the stable sort of obj (V,) ints in [0, n_objects) — np.argsort(obj,
    kind="stable"), by numpy's radix sort when the ids fit in 16 bits (one pass over the rows,
    ~10× faster than the merge sort at a million rows; the same permutation)."""
    key = obj.astype(np.int16) if n_objects < (1 << 15) else obj
    return np.argsort(key, kind="stable")


def _frozen(a: np.ndarray) -> np.ndarray:
    """a, read-only: kept in FTVState.contributions and shared by the Results made from it."""
    a.flags.writeable = False
    return a


# Vertices per block of the per-pixel sum (retexture); at most RETEXTURE_BLOCKS blocks, so the
# sum's order, hence its bits, depends on the vertices alone, not on the thread count.
RETEXTURE_BLOCK = 1 << 16
RETEXTURE_BLOCKS = 4


def _blocks(pixel, y, atten, o, remap: RemapTable, n_pixels: int, cache=None) -> np.ndarray:
    """(B, n_pixels, 3) float64: block b's Σ atten · w · t(u(y)) per pixel over its vertices
    (kernels/remap.retexture); B ≤ RETEXTURE_BLOCKS depends on the vertex count alone.
    cache: a dict keeping the buffer between calls (zeroed again, not allocated: ~25 MB at 512²
    whose fresh pages cost more than the zeroing); the result is valid until the next call."""
    blocks = max(1, min(RETEXTURE_BLOCKS, len(pixel) // RETEXTURE_BLOCK))
    shape = (blocks, n_pixels, 3)
    out = None if cache is None else cache.get("blocks")
    if out is None or out.shape != shape:
        out = np.zeros(shape)
        if cache is not None:
            cache["blocks"] = out
    else:
        out.fill(0.0)
    if len(pixel):
        _run(remap_kernels.retexture, blocks, np.ascontiguousarray(pixel, np.int32),
             np.ascontiguousarray(y, np.float64), np.ascontiguousarray(atten, np.float32), int(o), remap.record, out,
             chunk=1)
    return out


def retexture(pixel, y, atten, o, remap: RemapTable, n_pixels: int) -> np.ndarray:
    """(n_pixels, 3) float64: Σ atten · w · t(u(y)) per pixel over the vertices of object o.
    pixel (V,) int32, y (V,) float64 luminance, atten (V, 3) float32."""
    out = _blocks(pixel, y, atten, o, remap, n_pixels)
    return out.sum(axis=0) if len(out) > 1 else out[0]


def _parts(cache: dict, state: FTVState, n: int):
    """The per-object sums (K, n, 3) float64, one slot per object with vertices (in object
    order), kept in the cache with the slots; rebuilt (and every object's entry dropped) when
    the vertices changed."""
    key = (id(state.pixel), n)
    got = cache.get("parts")
    if got is None or got[0] != key:
        for k in [k for k in cache if isinstance(k, int)]:
            del cache[k]
        with_vertices = [o for o in range(len(state.names)) if state.obj_start[o + 1] > state.obj_start[o]]
        got = cache["parts"] = (key, {o: k for k, o in enumerate(with_vertices)},
                                np.zeros((len(with_vertices), n, 3)))
    return got[1], got[2]


def accumulate(state: FTVState, remap: RemapTable, timings=None, stopped=False, warnings=None,
               nan_count=0) -> Result:
    """Phase 3: pixel = non-target + Σ attenuation · w · t(u) over the pixel's vertices / rays
    (accumulate_steps run to its end)."""
    return to_end(accumulate_steps(state, remap, timings, stopped, warnings, nan_count))


def accumulate_steps(state: FTVState, remap: RemapTable, timings=None, stopped=False, warnings=None, nan_count=0):
    """Phase 3 as a generator of the phases' step/stop protocol (steps.py): yields before each
    object it re-textures; sent True (a stop request), returns None, else the Result.

    The conversion is kernels/remap.py's (Eq. 1, 2, 5), summed per pixel by its retexture kernel
    (`retexture`; tests check it against the plain-Python oracle tests/remap_reference.py), and
    the image composed by its compose kernel. Each object's sum (a slot of `_parts`) and pass are
    kept in state.contributions by its remap record, so only objects whose record changed are
    re-textured; the passes are read-only arrays shared with earlier Results of the same state.
    """
    W, H = state.width, state.height
    n = W * H
    if state.obj_start is None:
        state.sort()
    cache = state.contributions
    nt_key = (id(state.nontarget), id(state.counts))
    if cache.get("NonTarget", (None,))[0] != nt_key:
        cnt = np.maximum(state.counts, 1).astype(np.float64)                      # (n,)
        nt_pass = (state.nontarget / cnt[:, None]).reshape(H, W, 3).astype(np.float32)
        cache["NonTarget"] = (nt_key, cnt, _frozen(nt_pass))
    _, cnt, nt_pass = cache["NonTarget"]
    slot, parts = _parts(cache, state, n)
    passes = {"NonTarget": nt_pass}
    for o, name in enumerate(state.names):
        a, b = int(state.obj_start[o]), int(state.obj_start[o + 1])
        if b <= a:
            continue
        key = (id(state.y), bool(remap.enabled[o]), np.asarray(remap.ramps[o]).tobytes(), remap.lookup[o],
               float(remap.y_min[o]), float(remap.y_max[o]), float(remap.w_min[o]))
        hit = cache.get(o)
        if hit is None or hit[0] != key:
            if (yield None):
                return None
            cache.pop(o, None)                         # its slot is rewritten now
            mean = np.empty((n, 3), np.float32)
            if remap.enabled[o]:
                blocks = _blocks(state.pixel[a:b], state.y[a:b], state.atten[a:b], o, remap, n, cache)
            else:
                # The object is no longer remapped: its vertices show their radiance unconverted.
                val = state.atten[a:b].astype(np.float64) * state.radiance[a:b]
                blocks = np.stack([np.bincount(state.pixel[a:b], weights=val[:, ch], minlength=n)
                                   for ch in range(3)], axis=1)[None]
            _run(remap_kernels.sum_blocks, n, blocks, cnt, parts[slot[o]], mean)
            hit = cache[o] = (key, _frozen(mean.reshape(H, W, 3)))
        passes[f"Remap {name}"] = hit[1]
    rgba = np.empty((n, 4), np.float32)
    bad = np.empty(n, np.bool_)
    _run(remap_kernels.compose, n, np.ascontiguousarray(state.nontarget, np.float64), parts, cnt, rgba, bad)
    nan_count += int(np.count_nonzero(bad))
    if state.transparent is not None:        # alpha = saturate(1 − mean t), as native/film.py
        rgba[:, 3] = np.clip(1.0 - state.transparent / cnt, 0.0, 1.0)
    return Result(image=rgba.reshape(H, W, 4), passes=passes, samples=int(state.counts.min()) if n else 0,
                  stopped=stopped, nan_count=nan_count, timings=dict(timings or {}), warnings=list(warnings or []),
                  state=state)


def reapply(state: FTVState, objects) -> Result:
    """Re-texture an FTV render with changed ramps / y_min / y_max / w_min, without tracing.

    objects: list of native.scene.Object in the scene's order (the remapping set itself cannot
    change, §5.6: vertices keep the object they were classified to; an object whose remap is
    now disabled shows its vertices' radiance unconverted).
    """
    from ...scene import Scene, SceneError
    t0 = time.perf_counter()
    objs = list(objects)
    if len(objs) != len(state.names):
        raise SceneError(f"re-applying ramps needs {len(state.names)} objects (got {len(objs)})")
    checked = Scene(objects=objs)
    warnings = checked.validate()                  # repaired records (one-stop ramps) are new objects
    res = accumulate(state, RemapTable(checked.objects), warnings=warnings)
    res.timings["Re-texturing"] = time.perf_counter() - t0
    return res

