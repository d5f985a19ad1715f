"""A 100-frame camera move on fig12: what the export of each frame costs with and without the
animation cache (gistyle_addon/animation.py), and the whole headless sequence at a small size.

    .venv/bin/python bench/bench_animation.py [--scene fig12] [--frames 100] [--render 32x24]

Part 1, in this process: fig12.blend with its camera keyframed to dolly 1 m over --frames frames;
for every frame the depsgraph is evaluated (frame_set), then exported twice, interleaved: whole
(export_scene, every mesh read and placed) and through the animation cache (Persistent Data on:
only what changed is read or placed; here nothing but the camera moves). Prints the median and
total export time of each and what the cache read and placed.

Part 2 (--render WxH, default 32x24; "" to skip): the same animated file rendered by the headless
command, frames 1..N at WxH, 1 sample, PT, once with --persistent-data on and once off (each
process compiles nothing: the kernels are cached; its start and file load are in both), to PNG in
a temporary folder. Prints both wall times. The render is deliberately tiny, so the export is a
large part of each frame; at a production size the saving per frame is the same seconds.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from common import ROOT, machine  # noqa: E402

sys.path.insert(0, ROOT)


def animate_camera(bpy, frames: int) -> None:
    scene = bpy.context.scene
    cam = scene.camera
    start = cam.location.copy()
    direction = (cam.matrix_world.to_3x3() @ __import__("mathutils").Vector((0.0, 0.0, -1.0))).normalized()
    cam.location = start
    cam.keyframe_insert("location", frame=1)
    cam.location = start + direction * 1.0
    cam.keyframe_insert("location", frame=frames)
    scene.frame_start, scene.frame_end = 1, frames


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scene", default="fig12")
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--render", default="32x24", help="WxH of part 2 ('' to skip it)")
    a = ap.parse_args()
    import bpy
    import gistyle_addon
    from gistyle_addon import animation
    from gistyle_addon.export import export_scene
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "sample_blends", f"{a.scene}.blend"))
    gistyle_addon.register()
    try:
        animate_camera(bpy, a.frames)
        scene = bpy.context.scene
        scene.render.use_persistent_data = True
        whole, cached = [], []
        for f in range(1, a.frames + 1):
            scene.frame_set(f)
            dg = bpy.context.evaluated_depsgraph_get()
            t0 = time.perf_counter()
            s1, _ = export_scene(dg)
            t1 = time.perf_counter()
            s2, _ = animation.export(dg)
            t2 = time.perf_counter()
            whole.append(t1 - t0)
            cached.append(t2 - t1)
            assert (s1.positions == s2.positions).all() and (s1.camera.matrix == s2.camera.matrix).all()
        sync = animation.SYNCS[scene.name].sync
        tris = s1.triangle_count
        print(f"# {machine()}, load {os.getloadavg()[0]:.1f}")
        print(f"# {a.scene}: {tris} triangles, {len(s1.objects)} objects, camera dolly over {a.frames} frames")
        print(f"export per frame, whole: median {statistics.median(whole) * 1e3:.1f} ms, total {sum(whole):.2f} s")
        print(f"export per frame, cache: median {statistics.median(cached) * 1e3:.1f} ms, total {sum(cached):.2f} s "
              f"(first frame {cached[0] * 1e3:.1f} ms)")
        print(f"cache: meshes read {sum(sync.reads.values())} times for {len(sync.reads)} objects, placed "
              f"{sum(sync.placements.values())} times")
        if a.render:
            w, h = a.render.split("x")
            with tempfile.TemporaryDirectory() as tmp:
                blend = os.path.join(tmp, "anim.blend")
                bpy.ops.wm.save_as_mainfile(filepath=blend, copy=True)
                for pd in ("on", "off", "on", "off"):
                    t0 = time.perf_counter()
                    r = subprocess.run([sys.executable, "-m", "gistyle_addon.render", blend, "-o",
                                        os.path.join(tmp, pd, "f_####.png"), "--frames", f"1-{a.frames}",
                                        "--width", w, "--height", h, "--samples", "1", "--method", "PT",
                                        "--persistent-data", pd], cwd=ROOT, capture_output=True, text=True)
                    assert r.returncode == 0, r.stderr[-2000:]
                    print(f"headless {a.frames} frames at {w}x{h}, 1 spp, --persistent-data {pd}: "
                          f"{time.perf_counter() - t0:.2f} s (load {os.getloadavg()[0]:.1f})")
    finally:
        gistyle_addon.unregister()
        sys.stdout.flush()
        os._exit(0)


if __name__ == "__main__":
    main()
