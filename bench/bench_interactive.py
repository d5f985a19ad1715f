"""Interactive timings: the viewport's first image after a change, a live ramp edit, an incremental sync.

    .venv/bin/python bench/bench_interactive.py                       # all three parts
    .venv/bin/python bench/bench_interactive.py --part first --repeat 5
    .venv/bin/python bench/bench_interactive.py --part ramp --ftv-iterations 2
    .venv/bin/python bench/bench_interactive.py --part sync --triangles 1000000
    .venv/bin/python bench/bench_interactive.py --part stop --repeat 8

first  fig12 at its 512² resolution in a Viewport (the add-on's view_update / view_draw layer
       without the GPU): kernels warmed by one render first, then per repeat an object is moved
       (Blender's own depsgraph_update_post runs the sync, as view_update does) and the time to
       the first published image of the new generation (the 1/4-resolution rung) is taken.
       Target: <= 0.5 s. Per method in --methods.
ramp   fig12 rendered with FTV at 512² by F12 (Table 1's rays per pixel, --ftv-iterations photon
       passes: the pass count does not change what a re-application costs), then y_max of a
       remapping object is set --repeat times (the property's update callback re-textures the
       Render Result through the render pipeline): the time of the assignment, and of
       ftv.reapply alone. Target: <= 0.1 s.
stop   Session.stop() on fig12 at full resolution with the default settings, requested 0-1 s into
       the full-resolution rung (PT's path tracing, FTV's photon passes). Target: < 0.2 s.
sync   a scene of --triangles triangles in --objects grids (each its own mesh; then again as
       --objects collection instances of one grid): a full export (export_scene) against the
       incremental sync after moving one object / instancer (SceneSync.export with the
       depsgraph's updates), with the meshes each one read.

Times are medians over --repeat runs; the machine's speed drifts, compare within one run.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "bench"))


class Hook:
    """Runs fn(depsgraph) inside Blender's depsgraph_update_post (where depsgraph.updates is valid)."""

    def __init__(self, fn):
        self.fn = fn

    def __call__(self, scene, depsgraph):
        self.fn(depsgraph)

    def __enter__(self):
        import bpy
        bpy.app.handlers.depsgraph_update_post.append(self)
        return self

    def __exit__(self, *exc):
        import bpy
        bpy.app.handlers.depsgraph_update_post.remove(self)


def open_sample(name):
    import bpy
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "sample_blends", f"{name}.blend"), load_ui=False)
    scene = bpy.context.scene
    scene.render.engine = "GISTYLE"
    return scene


def camera_view(scene, w, h):
    import bpy
    import numpy as np
    dg = bpy.context.evaluated_depsgraph_get()
    cam = scene.camera.evaluated_get(dg)
    return np.array(cam.matrix_world.inverted()), np.array(cam.calc_matrix_camera(dg, x=w, y=h))


def part_first(args):
    import bpy
    from gistyle_addon.export.camera import render_resolution
    from gistyle_addon.viewport import Viewport
    scene = open_sample("fig12")
    w, h = render_resolution(scene.render)
    mover = next(o for o in scene.objects if o.type == "MESH" and o.gistyle.remap)
    rows = []
    for method in args.methods.split(","):
        scene.gistyle.method = method
        vp = Viewport(scales=(4, 1))
        try:
            vp.sync(bpy.context.evaluated_depsgraph_get(), first=True)
            vp.set_view(w, h, *camera_view(scene, w, h))
            # Warm: the kernels compile (or load) and the first image arrives.
            vp.session.wait(lambda f: f is not None and f.generation == vp.session.generation, timeout=600)
            vp.session.stop()
            firsts, syncs, scales = [], [], set()
            for k in range(args.repeat):
                t0 = time.perf_counter()
                with Hook(vp.sync):
                    mover.location.x += 0.01 if k % 2 == 0 else -0.01
                    bpy.context.view_layer.update()
                gen = vp.session.generation
                ok = vp.session.wait(lambda f: f is not None and f.generation == gen, timeout=120)
                t1 = time.perf_counter()
                f = vp.session.frame()
                vp.session.stop()
                if not ok:
                    raise RuntimeError(f"{method}: no image within 120 s ({vp.status()})")
                firsts.append(t1 - t0)
                syncs.append(vp.export_seconds)
                scales.add(f.scale)
            rows.append((method, statistics.median(firsts), min(firsts), statistics.median(syncs), sorted(scales)))
        finally:
            vp.close()
    print(f"\n## first viewport image after a move (fig12, {w}x{h}, scales 1/4 then 1, warm kernels)")
    print("| method | change -> first image, median (s) | min (s) | sync (s) | image scale |")
    print("|---|---|---|---|---|")
    for method, med, mn, sync, scales in rows:
        print(f"| {method} | {med:.3f} | {mn:.3f} | {sync:.3f} | 1/{scales[0]} |")


def part_stop(args):
    """Session.stop() latency on fig12 at full resolution, default settings, requests at spread times."""
    import random
    import native
    from common import load
    from native.session import Session
    scene = load("fig12")
    rows = []
    for method in args.methods.split(","):
        st = native.Settings(method=method, samples=1 << 16, ftv_iterations=1 << 16)
        from native.integrators import registry
        phase = "Photon pass" if method == "FTV" else registry.per_sample(method).phase
        session = Session(scales=(4, 1))
        rng = random.Random(0)
        lat = []
        try:
            for k in range(args.repeat):
                session.update(scene, st)
                t_end = time.perf_counter() + 600
                while not (session.phase == phase and session.scale == 1 and session.step >= 1):
                    if time.perf_counter() > t_end:
                        raise RuntimeError(f"{method}: never reached {phase}")
                    time.sleep(0.005)
                time.sleep(rng.uniform(0.0, 1.0))
                t0 = time.perf_counter()
                session.stop(timeout=30)
                lat.append(time.perf_counter() - t0)
        finally:
            session.close()
        rows.append((method, statistics.median(lat), max(lat)))
    print(f"\n## Session.stop() latency (fig12 {scene.width}x{scene.height}, default settings, "
          f"{args.repeat} requests 0-1 s into the full-resolution {'/'.join(r[0] for r in rows)} render)")
    print("| method | median (s) | max (s) |")
    print("|---|---|---|")
    for method, med, mx in rows:
        print(f"| {method} | {med:.3f} | {mx:.3f} |")


def part_ramp(args):
    import bpy
    import native
    from native.integrators import ftv
    from gistyle_addon import engine, live, properties
    scene = open_sample("fig12")
    g = scene.gistyle
    g.method = "FTV"
    g.ftv_iterations = args.ftv_iterations
    scene.render.resolution_x = scene.render.resolution_y = args.size
    scene.render.resolution_percentage = 100
    t0 = time.perf_counter()
    bpy.ops.render.render(scene=scene.name)
    t_render = time.perf_counter() - t0
    last = engine.LAST_RENDER[scene.name]
    obj = next(scene.objects[n] for n in last.object_names if scene.objects[n].gistyle.remap)
    edits, cores = [], []
    live.APPLIED.clear()
    y0 = obj.gistyle.y_max
    for k in range(args.repeat):
        t0 = time.perf_counter()
        obj.gistyle.y_max = y0 * (0.6 + 0.05 * (k % 2))   # the update callback re-textures Render Result
        edits.append(time.perf_counter() - t0)
        objs = [native.Object(n, properties.remap_record(scene.objects[n])) for n in last.object_names]
        last.state.contributions.pop(last.state.names.index(obj.name), None)  # as after an edit of obj
        t0 = time.perf_counter()
        ftv.reapply(last.state, objs)
        cores.append(time.perf_counter() - t0)
    if len(live.APPLIED) != args.repeat:
        raise RuntimeError(f"expected {args.repeat} live re-applications, got {len(live.APPLIED)}")
    obj.gistyle.y_max = y0
    V = len(last.state.pixel)
    print(f"\n## ramp edit -> Render Result (fig12 FTV {args.size}², {g.ftv_rays_per_pixel} rays/px, "
          f"{V} remapping vertices; F12 took {t_render:.1f} s)")
    print("| step | median (s) | min (s) |")
    print("|---|---|---|")
    print(f"| y_max set -> Render Result updated (live path, render pipeline) | {statistics.median(edits):.3f} | "
          f"{min(edits):.3f} |")
    print(f"| ftv.reapply alone (the edited object re-textured) | {statistics.median(cores):.3f} | "
          f"{min(cores):.3f} |")
    if args.profile:
        import cProfile
        import pstats
        pr = cProfile.Profile()
        pr.enable()
        obj.gistyle.y_max = y0 * 0.7
        pr.disable()
        pstats.Stats(pr).sort_stats("cumtime").print_stats(15)


def part_sync(args):
    import bpy
    from gistyle_addon.export import SceneSync, export_scene
    rows = []
    for layout in ("objects", "instances"):
        bpy.ops.wm.read_homefile(use_empty=True)
        scene = bpy.context.scene
        per = args.triangles // args.objects
        n = max(2, int(round((per / 2) ** 0.5)))  # an n × n quad grid has 2 n² triangles
        movers = []
        if layout == "objects":  # --objects grids, each its own mesh
            for i in range(args.objects):
                bpy.ops.mesh.primitive_grid_add(x_subdivisions=n + 1, y_subdivisions=n + 1, size=2.0,
                                                location=(3.0 * i, 0.0, 0.0))
                movers.append(bpy.context.object)
        else:  # one grid in a hidden collection, --objects collection instances of it
            bpy.ops.mesh.primitive_grid_add(x_subdivisions=n + 1, y_subdivisions=n + 1, size=2.0)
            grid = bpy.context.object
            coll = bpy.data.collections.new("Source")
            scene.collection.objects.unlink(grid)
            coll.objects.link(grid)
            for i in range(args.objects):
                empty = bpy.data.objects.new(f"Instancer{i}", None)
                empty.instance_type, empty.instance_collection = "COLLECTION", coll
                empty.location = (3.0 * i, 0.0, 0.0)
                scene.collection.objects.link(empty)
                movers.append(empty)
        cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
        scene.collection.objects.link(cam)
        cam.location = (0.0, -10.0, 5.0)
        scene.camera = cam
        dg = bpy.context.evaluated_depsgraph_get()
        fulls = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            nscene, _ = export_scene(dg)
            fulls.append(time.perf_counter() - t0)
        T = nscene.triangle_count
        sync = SceneSync()
        sync.export(dg)
        full_reads = sum(sync.reads.values())
        reads0 = sum(sync.reads.values())
        incs = []
        with Hook(lambda d: incs.append(_timed_export(sync, d))):
            for k in range(args.repeat):
                movers[0].location.z += 0.1 if k % 2 == 0 else -0.1
                bpy.context.view_layer.update()
        reads = sum(sync.reads.values()) - reads0
        rows.append((layout, T, fulls, full_reads, incs, reads))
    for layout, T, fulls, full_reads, incs, reads in rows:
        what = (f"{args.objects} objects" if layout == "objects" else
                f"{args.objects} collection instances of one mesh")
        print(f"\n## incremental sync after moving one object ({T} triangles in {what})")
        print("| export | median (s) | min (s) | meshes read |")
        print("|---|---|---|---|")
        print(f"| full (export_scene) | {statistics.median(fulls):.3f} | {min(fulls):.3f} | {full_reads} |")
        print(f"| incremental (SceneSync, one {'object' if layout == 'objects' else 'instancer'} moved) | "
              f"{statistics.median(incs):.3f} | {min(incs):.3f} | {reads} in {len(incs)} syncs |")


def _timed_export(sync, depsgraph):
    t0 = time.perf_counter()
    sync.export(depsgraph, depsgraph.updates)
    return time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--part", choices=("first", "stop", "ramp", "sync", "all"), default="all")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--methods", default="PT,FTV")
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--ftv-iterations", type=int, default=2)
    ap.add_argument("--triangles", type=int, default=1_000_000)
    ap.add_argument("--objects", type=int, default=4)
    ap.add_argument("--profile", action="store_true", help="ramp: profile one live edit")
    args = ap.parse_args(argv)
    import gistyle_addon
    from common import machine
    print(f"machine: {machine()}")
    gistyle_addon.register()
    try:
        for part in (("first", "stop", "ramp", "sync") if args.part == "all" else (args.part,)):
            {"first": part_first, "stop": part_stop, "ramp": part_ramp, "sync": part_sync}[part](args)
    finally:
        gistyle_addon.unregister()
    sys.stdout.flush()
    os._exit(0)  # no bpy teardown (a class left registered would hang the exit)


if __name__ == "__main__":
    main()
