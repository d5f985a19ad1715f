"""Reference renders with Blender Cycles (CPU), set up for a fair comparison with our tracer.

    img = render_cycles("sample_blends/fig02.blend", 64, 64, samples=256)      # (H, W, 3) float32
    img, info = render_cycles(..., return_info=True)   # info: render_seconds, cached, path, key, alpha (H, W)
    [(img, info), ...] = render_cycles_seeds(blend, 64, 64, 256, seeds=range(8), python=other_bpy_python)
    [[(img, info), ...], ...] = render_cycles_batch([dict(blend_path=blend, width=64, height=64, samples=256,
                                                          seeds=range(8)), ...])

Each call renders in a fresh `python` subprocess (bpy loaded there; `python=` picks another venv's
bpy; render_cycles_seeds renders all its seeds in one, render_cycles_batch every .blend's seeds),
so the caller's bpy session is untouched and nothing stays registered. Cycles is configured as
../shared/notes/cycles-conventions.md asks: box pixel filter (1 px), Filter Glossy 0, clamps 0,
adaptive sampling and denoising off, reflective and refractive caustics on, the given bounce
limits (transparent bounces 8, volume 0), fixed seed (not animated), 2 threads, no compositor or
sequencer, Film > Transparent off (on for a job with film_transparent=True). The image is written as a 32-bit linear EXR (the view transform does not apply to it)
and read back with OpenImageIO: row 0 is the top of the image.

A job may also give `pattern` (Cycles' sampling pattern, e.g. "TABULATED_SOBOL": Owen-scrambled
Sobol, whose seeds are independent; the default AUTOMATIC is the blue-noise pattern, which
correlates neighbouring pixels' samples) and `border` (x0, y0, x1, y1) in pixels, row 0 at the
top: only that region is rendered (render.use_border, cropped), an (y1 − y0, x1 − x0) image whose
pixels are those of the full frame at the same seed and samples (measured: bit-identical).

Results are cached on disk keyed by a SHA-256 of (the .blend file's bytes, every parameter, the
bpy version, CACHE_VERSION), under cache_dir (default: <repo>/.cache/cycles, gitignored). Each
cached image has a JSON sidecar with the parameters and the measured render time (seconds of
`bpy.ops.render.render`, without start-up and file loading).
"""
from __future__ import annotations

import functools
import hashlib
import json
import os
import subprocess
import sys
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_CACHE = os.path.join(REPO, ".cache", "cycles")
CACHE_VERSION = 1  # bump when the Cycles set-up below changes
THREADS = 2

last_info: dict = {}  # the info of the most recent render_cycles call


@functools.lru_cache(maxsize=None)
def _bpy_version(python=None) -> str:
    """The bpy version of `python` (default: this interpreter)."""
    try:
        if python is None:
            from importlib.metadata import version
            return version("bpy")
        proc = subprocess.run([python, "-c", "from importlib.metadata import version; print(version('bpy'))"],
                              capture_output=True, text=True, timeout=120)
        return proc.stdout.strip() if proc.returncode == 0 else "unknown"
    except Exception:  # pragma: no cover
        return "unknown"


def render_cycles(blend_path, width, height, samples, seed=0, max_bounces=8, diffuse=4, glossy=4,
                  transmission=8, cache_dir=None, return_info=False, timeout=3600, python=None):
    """Render `blend_path`'s active scene with Cycles CPU; returns (H, W, 3) float32 linear RGB.

    With return_info=True returns (image, info) where info holds render_seconds (the render
    itself, as measured when the image was made, even if it now comes from the cache), cached
    (bool), path (the EXR) and key. The same info is kept in the module attribute `last_info`.
    python: the interpreter whose bpy renders (default: this one); its bpy version is in the key.
    """
    (image, info), = render_cycles_seeds(blend_path, width, height, samples, [seed], max_bounces, diffuse,
                                         glossy, transmission, cache_dir, timeout, python)
    last_info.clear()
    last_info.update(info)
    return (image, info) if return_info else image


def render_cycles_seeds(blend_path, width, height, samples, seeds, max_bounces=8, diffuse=4, glossy=4,
                        transmission=8, cache_dir=None, timeout=3600, python=None) -> list:
    """render_cycles for each seed: [(image, info)], the renders not in the cache made in one process."""
    return render_cycles_batch([dict(blend_path=blend_path, width=width, height=height, samples=samples, seeds=seeds,
                                     max_bounces=max_bounces, diffuse=diffuse, glossy=glossy,
                                     transmission=transmission)], cache_dir, timeout, python)[0]


def render_cycles_batch(jobs, cache_dir=None, timeout=3600, python=None) -> list:
    """render_cycles_seeds for each of `jobs` (dicts of its arguments blend_path … transmission):
    [[(image, info), ...] per job], the renders not in the cache, of every job, made in one process."""
    cache_dir = os.fspath(cache_dir) if cache_dir is not None else DEFAULT_CACHE
    os.makedirs(cache_dir, exist_ok=True)
    bpy_version = _bpy_version(python)
    plans, work = [], []
    for j in jobs:
        blend_path = os.path.abspath(os.fspath(j["blend_path"]))
        with open(blend_path, "rb") as f:
            blend_bytes = f.read()
        items = []
        for seed in j["seeds"]:
            params = {"width": int(j["width"]), "height": int(j["height"]), "samples": int(j["samples"]),
                      "seed": int(seed), "max_bounces": int(j.get("max_bounces", 8)),
                      "diffuse": int(j.get("diffuse", 4)), "glossy": int(j.get("glossy", 4)),
                      "transmission": int(j.get("transmission", 8)), "threads": THREADS}
            if j.get("film_transparent"):             # only then: the other renders keep their cache keys
                params["film_transparent"] = True
            if j.get("pattern"):                 # only when given: the other keys stay as they were
                params["pattern"] = str(j["pattern"])
            if j.get("border") is not None:
                params["border"] = [int(b) for b in j["border"]]
            h = hashlib.sha256(blend_bytes)
            h.update(json.dumps({"params": params, "bpy": bpy_version, "v": CACHE_VERSION}, sort_keys=True).encode())
            key = h.hexdigest()[:32]
            exr, meta = os.path.join(cache_dir, key + ".exr"), os.path.join(cache_dir, key + ".json")
            items.append({"params": params, "key": key, "exr": exr, "meta": meta, "blend": blend_path,
                          "cached": os.path.exists(exr) and os.path.exists(meta),
                          "tmp": os.path.join(cache_dir, f"{key}.{os.getpid()}.tmp.exr")})
        todo = [it for it in items if not it["cached"]]
        if todo:
            work.append((todo, dict(todo[0]["params"], blend=blend_path,
                                    renders=[{"seed": it["params"]["seed"], "out": it["tmp"]} for it in todo])))
        plans.append((j, items))
    if work:
        todo = [it for t, _ in work for it in t]
        proc = subprocess.run([python or sys.executable, os.path.abspath(__file__), json.dumps([w for _, w in work])],
                              capture_output=True, text=True, timeout=timeout)
        lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("CYCLES_REF ")]
        if proc.returncode != 0 or len(lines) != len(todo) or not all(os.path.exists(it["tmp"]) for it in todo):
            blends = sorted({it["blend"] for it in todo})
            raise RuntimeError(f"Cycles render of {', '.join(blends)} failed (exit {proc.returncode}):\n"
                               f"{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}")
        for it, line in zip(todo, lines):
            result = json.loads(line[len("CYCLES_REF "):])
            record = {"blend": it["blend"], "params": it["params"], "render_seconds": result["render_seconds"],
                      "bpy": bpy_version, "made": time.strftime("%Y-%m-%d %H:%M:%S")}
            os.replace(it["tmp"], it["exr"])
            with open(it["meta"], "w") as f:
                json.dump(record, f, indent=1)
    out = []
    for j, items in plans:
        res = []
        for it in items:
            with open(it["meta"]) as f:
                record = json.load(f)
            rgba = _read_exr(it["exr"])
            x0, y0, x1, y1 = j.get("border") or (0, 0, int(j["width"]), int(j["height"]))
            if rgba.shape[:2] != (y1 - y0, x1 - x0):
                raise RuntimeError(f"{it['exr']}: expected {x1 - x0}×{y1 - y0}, "
                                   f"got {rgba.shape[1]}×{rgba.shape[0]}")
            res.append((np.ascontiguousarray(rgba[..., :3]),
                        {"render_seconds": float(record["render_seconds"]), "cached": it["cached"],
                         "path": it["exr"], "key": it["key"], "alpha": np.ascontiguousarray(rgba[..., 3])}))
        out.append(res)
    return out


def _read_exr(path) -> np.ndarray:
    """(H, W, 4) float32 RGBA of a render (alpha 1 where the file has none), row 0 = top."""
    import OpenImageIO as oiio
    inp = oiio.ImageInput.open(path)
    if inp is None:
        raise RuntimeError(f"cannot open {path}: {oiio.geterror()}")
    try:
        spec = inp.spec()
        pixels = inp.read_image(0, 0, 0, min(4, spec.nchannels), "float")  # (H, W, C), row 0 = top
    finally:
        inp.close()
    px = np.asarray(pixels, np.float32).reshape(spec.height, spec.width, -1)
    out = np.ones((spec.height, spec.width, 4), np.float32)
    out[..., :min(4, px.shape[2])] = px[..., :4]
    return out


# ---- the subprocess -----------------------------------------------------------------------------
def _configure(scene, job) -> None:
    """Cycles set-up for a fair, deterministic reference (see the module docstring)."""
    r = scene.render
    r.engine = "CYCLES"
    r.resolution_x, r.resolution_y, r.resolution_percentage = job["width"], job["height"], 100
    r.use_border = False
    r.film_transparent = bool(job.get("film_transparent", False))
    r.threads_mode, r.threads = "FIXED", job["threads"]
    r.use_compositing = False
    r.use_sequencer = False
    r.use_persistent_data = False
    c = scene.cycles
    c.device = "CPU"
    c.samples = job["samples"]
    c.seed, c.use_animated_seed = job["seed"], False
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.time_limit = 0.0
    c.pixel_filter_type = "BOX"
    c.blur_glossy = 0.0  # "Filter Glossy"
    c.sample_clamp_direct = 0.0
    c.sample_clamp_indirect = 0.0
    c.caustics_reflective = True
    c.caustics_refractive = True
    c.max_bounces = job["max_bounces"]
    c.diffuse_bounces = job["diffuse"]
    c.glossy_bounces = job["glossy"]
    c.transmission_bounces = job["transmission"]
    c.transparent_max_bounces = 8
    c.volume_bounces = 0
    if job.get("pattern"):
        c.sampling_pattern = job["pattern"]
    if job.get("border") is not None:
        x0, y0, x1, y1 = job["border"]
        W, H = job["width"], job["height"]
        r.use_border, r.use_crop_to_border = True, True
        r.border_min_x, r.border_max_x = x0 / W, x1 / W
        r.border_min_y, r.border_max_y = (H - y1) / H, (H - y0) / H      # Blender's y runs upward
    img = r.image_settings
    img.file_format = "OPEN_EXR"
    img.color_depth = "32"
    img.exr_codec = "ZIP"
    img.color_mode = "RGBA"
    r.use_file_extension = False
    r.filepath = job["out"]


def _worker(job) -> None:
    import bpy
    bpy.ops.wm.open_mainfile(filepath=job["blend"], load_ui=False)
    scene = bpy.context.scene
    if scene.camera is None:
        raise SystemExit(f"{job['blend']}: the scene has no camera")
    for item in job["renders"]:
        _configure(scene, dict(job, **item))
        t0 = time.perf_counter()
        bpy.ops.render.render(write_still=True, scene=scene.name)
        dt = time.perf_counter() - t0
        print("CYCLES_REF " + json.dumps({"seed": item["seed"], "render_seconds": dt}), flush=True)


if __name__ == "__main__":
    _jobs = json.loads(sys.argv[1])          # one job (a dict) or a list of jobs, one .blend each
    _code = 0
    try:
        for _job in (_jobs if isinstance(_jobs, list) else [_jobs]):
            _worker(_job)
    except BaseException as e:  # report, then leave without running bpy's exit handlers
        import traceback
        traceback.print_exc()
        _code = e.code if isinstance(e, SystemExit) and isinstance(e.code, int) else 1
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(_code)
