"""Converged references of each method, rendered once and kept on disk.

    cache = RefCache(root)                        # root: e.g. <repo>/.cache/eval
    ref = cache.get(scene, "ACP", budget, tag="fig02/base")
    ref.image (H, W, 3) float32, ref.cached (bool), ref.noise_rmse, ref.info (the JSON record)

A reference is the mean of two renders with independent seeds (REF_SEEDS) at the reference
budget: for the per-sample methods each half takes half the samples (so the pair is one render
of the full sample count, in expectation); FTV's halves each take the full (rays, photons,
iterations), because PPM's radius schedule makes two half-length runs a different estimator.
The half difference gives the reference's own noise: noise_rmse = sqrt(mean(((h1 − h2) / 2)²)),
an estimate of the RMSE between the reference and the method's expectation (its bias is common
to both halves and not seen). Errors measured against the reference include noise_rmse² in
their mean square error.

On disk: <root>/refs/<key>.exr (the mean, RGBA, via native.image_io), <key>_half.exr (the half
difference (h1 − h2) / 2) and <key>.json: method, the exact Settings of both halves, the scene's
content hash (scene_hash), tag, render seconds, the git commit and a hash of native/*.py when it
was made. key = SHA-256 of (method, settings, scene hash, CACHE_VERSION). A reference is reused
when a file with that key exists and its JSON repeats the same settings and scene hash; a
reference made by other core code (native/ source hash differs) is still reused — the core is
meant to give the same images faster — and `info["stale_code"]` says so; with
RefCache(refresh_stale=True) (evaluate.py --refresh-stale) it is rendered again instead.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import subprocess
import time
from dataclasses import dataclass

import numpy as np

from native import Settings, render
from native.image_io import read_image, write_image

CACHE_VERSION = 1
REF_SEEDS = (100_001, 100_002)
BOUNCES = dict(max_bounces=8, diffuse_bounces=4, glossy_bounces=4, transmission_bounces=8)
FTV_KEYS = ("ftv_rays_per_pixel", "ftv_photons", "ftv_iterations", "ftv_glossy_samples")
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def make_settings(method: str, budget: dict, seed: int, passes: int = 0) -> Settings:
    """The evaluation's settings: Cycles' box filter (as tests/cycles_ref.py sets Cycles), the
    default bounce limits, threads = one per core, plus the budget (samples or FTV_KEYS)."""
    return Settings(method=method, seed=int(seed), filter_type="BOX", passes=int(passes),
                    **BOUNCES, **{k: int(v) for k, v in budget.items()})


def is_ftv(method: str) -> bool:
    return method == "FTV"


def _arr(h, a) -> None:
    a = np.ascontiguousarray(a)
    h.update(str(a.dtype).encode() + str(a.shape).encode())
    h.update(a.tobytes())


def scene_hash(scene, include_remap: bool = True) -> str:
    """SHA-256 (hex, 24 chars) of everything in a native.Scene that can change an image.
    include_remap=False leaves the remap records out (PT never reads them), so one PT reference
    serves every ramp variant of a scene."""
    h = hashlib.sha256()
    for a in (scene.positions, scene.normals, scene.material_id, scene.object_id,
              np.asarray(scene.camera.matrix, np.float64)):
        _arr(h, a)
    head = {"world": list(map(float, scene.world)), "w": scene.width, "h": scene.height,
            "aspect": scene.pixel_aspect,
            "materials": [dataclasses.asdict(m) for m in scene.materials],
            "camera": {k: v for k, v in dataclasses.asdict(scene.camera).items() if k != "matrix"},
            "lights": [{k: v for k, v in dataclasses.asdict(lt).items() if k != "matrix"} for lt in scene.lights],
            "objects": [o.name for o in scene.objects]}
    h.update(json.dumps(head, sort_keys=True, default=_jsonable).encode())
    for lt in scene.lights:
        _arr(h, np.asarray(lt.matrix, np.float64))
    if include_remap:
        for o in scene.objects:
            r = o.remap
            h.update(json.dumps([r.enabled, r.lookup, float(r.y_min), float(r.y_max), float(r.w_min)]).encode())
            _arr(h, np.asarray(r.ramp, np.float32))
    return h.hexdigest()[:24]


def _jsonable(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    return str(v)


def native_source_hash() -> str:
    h = hashlib.sha256()
    base = os.path.join(ROOT, "native")
    for d, _, files in sorted(os.walk(base)):
        for f in sorted(files):
            if f.endswith(".py"):
                with open(os.path.join(d, f), "rb") as fh:
                    h.update(f.encode() + fh.read())
    return h.hexdigest()[:16]


def git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                              text=True, timeout=10).stdout.strip() or "?"
    except Exception:
        return "?"


@dataclass
class Reference:
    image: np.ndarray          # (H, W, 3) float32, the mean of the two halves
    half_diff: np.ndarray      # (H, W, 3) float32, (h1 − h2) / 2
    cached: bool
    seconds: float             # render time of both halves when it was made
    load_seconds: float        # time this call took (reading from disk, or rendering)
    info: dict

    @property
    def noise_rmse(self) -> float:
        return float(np.sqrt(np.mean(self.half_diff.astype(np.float64) ** 2)))

    def noise_rmse_on(self, mask) -> float:
        if mask is None or not mask.any():
            return float("nan")
        return float(np.sqrt(np.mean(self.half_diff[mask].astype(np.float64) ** 2)))


class RefCache:
    def __init__(self, root: str, refresh_stale: bool = False):
        self.refresh_stale = refresh_stale
        self.root = os.path.join(root, "refs")
        os.makedirs(self.root, exist_ok=True)
        self._src = native_source_hash()
        self.hits = 0
        self.misses = 0

    def half_settings(self, method: str, budget: dict) -> list:
        b = dict(budget)
        if not is_ftv(method):
            b["samples"] = max(1, int(b["samples"]) // 2)
        return [make_settings(method, b, seed) for seed in REF_SEEDS]

    def key(self, method, settings_list, shash) -> str:
        payload = {"method": method, "settings": [dataclasses.asdict(s) for s in settings_list],
                   "scene": shash, "v": CACHE_VERSION}
        return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()[:32]

    def get(self, scene, method: str, budget: dict, tag: str = "", log=print) -> Reference:
        t0 = time.perf_counter()
        sts = self.half_settings(method, budget)
        shash = scene_hash(scene, include_remap=method != "PT")
        key = self.key(method, sts, shash)
        exr = os.path.join(self.root, key + ".exr")
        half = os.path.join(self.root, key + "_half.exr")
        meta = os.path.join(self.root, key + ".json")
        want = [dataclasses.asdict(s) for s in sts]
        if os.path.exists(exr) and os.path.exists(half) and os.path.exists(meta):
            with open(meta) as f:
                info = json.load(f)
            stale = info.get("native_source") != self._src
            if info.get("settings") == want and info.get("scene_hash") == shash and \
                    not (stale and self.refresh_stale):
                img = read_image(exr)[..., :3]
                hd = read_image(half)[..., :3]
                info["stale_code"] = info.get("native_source") != self._src
                self.hits += 1
                return Reference(img, hd, True, float(info["seconds"]), time.perf_counter() - t0, info)
        # Render both halves. Passes sized so each holds about 2^16 paths (fewer, larger chunks;
        # the image is the same for any pass split: samples are indexed, not drawn in sequence).
        halves, secs, warn = [], 0.0, []
        for st in sts:
            if not is_ftv(method):
                paths = st.samples * scene.width * scene.height
                st = dataclasses.replace(st, passes=max(1, min(st.samples, -(-paths // (1 << 16)))))
            ta = time.perf_counter()
            r = render(scene, st)
            secs += time.perf_counter() - ta
            warn += r.warnings
            halves.append(r.rgb.astype(np.float64))
        mean = ((halves[0] + halves[1]) / 2).astype(np.float32)
        hd = ((halves[0] - halves[1]) / 2).astype(np.float32)
        info = {"method": method, "tag": tag, "settings": want, "scene_hash": shash, "seconds": secs,
                "made": time.strftime("%Y-%m-%d %H:%M:%S"), "git": git_commit(), "native_source": self._src,
                "width": scene.width, "height": scene.height, "warnings": sorted(set(warn)),
                "cache_version": CACHE_VERSION}
        tmp = f".{os.getpid()}.tmp"
        write_image(exr + tmp + ".exr", mean)
        write_image(half + tmp + ".exr", hd)
        os.replace(exr + tmp + ".exr", exr)
        os.replace(half + tmp + ".exr", half)
        with open(meta + tmp, "w") as f:
            json.dump(info, f, indent=1)
        os.replace(meta + tmp, meta)
        info["stale_code"] = False
        self.misses += 1
        if log:
            log(f"    reference {method:5s} {tag}: rendered in {secs:.1f} s")
        return Reference(mean, hd, False, secs, time.perf_counter() - t0, info)
