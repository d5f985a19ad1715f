"""Measure the table of Cycles' sheen (Zeltner, Burley and Chiang 2022, "Practical Multiple-Scattering
Sheen Using Linearly Transformed Cosines") by rendering it, and write native/data/sheen_ltc.npz.

    .venv/bin/python tools/measure_sheen_ltc.py [--out native/data/sheen_ltc.npz] [--suns 96]

Cycles' sheen lobe at a view cosine μ and roughness r is f cos θi = A · D(ωi), D a linearly
transformed cosine: D(ω) = (z/π) (a / ((a x + b z)² + (a y)² + z²))² in the frame (T, B, N) whose T
lies in the plane of N and the view direction; (A, a, b) are read from a 32 × 32 table at nodes
μ = i/31, r = j/31 and interpolated bilinearly. This script measures that table: a grid of flat
planes (row i tilted so that the orthographic camera sees it at μ_i, column j of roughness r_j, a
white Sheen BSDF each, plus a row of white Diffuse BSDF planes to check the radiometry) lit by one
sun of strength 1 (angle 0, no shadows) and nothing else, rendered by Cycles with no bounces, once
per sun direction (a Fibonacci set). A plane's pixels are then exactly A · D(ωi) at that sun
direction; (A, a, b) per plane come from a least-squares fit over the suns above it. Node 0
of μ (edge-on) is measured at a tenth of a step, of r at Cycles' clamp 1e-3 (no roughness below it
is ever read), and the nodes solved from the bilinear interpolation. Where Cycles drops the lobe
(A or a below 1e-5: roughness near 0 away from grazing) the measured A is 0. The fit's residual (printed) says
whether the lobe is this LTC: it is ~1e-6 of the value where it is.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
N = 32                       # table nodes per axis (Cycles' sheen table: 32 × 32)
CELL = 8                     # pixels per plane cell
SIZE = 0.6                   # projected plane size (a cell is 1 × 1)


R0 = 1e-3                    # Cycles clamps the sheen roughness to [1e-3, 1]
MU0 = 0.1 / (N - 1)          # μ = 0 is edge-on: node 0 is measured a tenth of a step in


def nodes(first: float) -> np.ndarray:
    """Measured positions (of μ or r): i/31, node 0 moved to `first`."""
    p = np.arange(N) / (N - 1)
    p[0] = first
    return p


def interp_matrix(first: float) -> np.ndarray:
    """W with (values at the measured positions) = W (values at the nodes): linear interpolation."""
    W = np.eye(N)
    f = first * (N - 1)
    W[0, :2] = 1.0 - f, f
    return W


def sun_dirs(k: int) -> np.ndarray:
    """(k, 3) Fibonacci directions toward the sun over the sphere's z > −0.3 part (world)."""
    i = np.arange(k) + 0.5
    z = 1.0 - 1.3 * i / k
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    s = np.sqrt(1.0 - z * z)
    return np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)


def plane_frames():
    """Per row i: the plane normal n_i = (0, sin θ, cos θ), cos θ = μ_i, and T toward the view (+z)."""
    mu = nodes(MU0)
    n = np.stack([np.zeros(N), np.sqrt(1 - mu * mu), mu], axis=1)
    t = np.stack([np.zeros(N), -mu, np.sqrt(1 - mu * mu)], axis=1)     # (v − n (n·v)) normalised, v = +z
    b = np.cross(n, t)
    return n, t, b


# ---- inside Blender's Python -------------------------------------------------------------------
def worker(out_dir: str, suns: list) -> None:
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    w = bpy.data.worlds.new("World")
    sc.world = w
    w.use_nodes = True
    w.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    mats = []
    for j, r in enumerate(nodes(R0)):
        m = bpy.data.materials.new(f"Sheen{j}")
        m.use_nodes = True
        nt = m.node_tree
        out = nt.nodes["Material Output"]
        for x in list(nt.nodes):
            if x != out:
                nt.nodes.remove(x)
        s = nt.nodes.new("ShaderNodeBsdfSheen")
        s.inputs["Color"].default_value = (1, 1, 1, 1)
        s.inputs["Roughness"].default_value = float(r)
        nt.links.new(s.outputs[0], out.inputs["Surface"])
        mats.append(m)
    d = bpy.data.materials.new("Diffuse")
    d.use_nodes = True
    d.node_tree.nodes["Principled BSDF"].inputs["Roughness"].default_value = 1.0
    nt = d.node_tree
    out = nt.nodes["Material Output"]
    nt.nodes.remove(nt.nodes["Principled BSDF"])
    s = nt.nodes.new("ShaderNodeBsdfDiffuse")
    s.inputs["Color"].default_value = (1, 1, 1, 1)
    s.inputs["Roughness"].default_value = 0.0
    nt.links.new(s.outputs[0], out.inputs["Surface"])
    mats.append(d)
    # Planes: row i (y) at μ_i, column j (x) of roughness r_j; row N: diffuse at μ_i = column's μ.
    n, t, _ = plane_frames()
    verts, faces, fmat = [], [], []
    for i in range(N + 1):
        for j in range(N):
            row = i if i < N else j
            c = np.array([j - N / 2, i - N / 2, 0.0])
            ex = np.array([SIZE / 2, 0.0, 0.0])
            ey = -t[row] * (SIZE / 2) / n[row, 2]          # tangent ⊥ x, projected half-height SIZE/2
            if ey[1] < 0:
                ey = -ey
            k = len(verts)
            verts += [tuple(c - ex - ey), tuple(c + ex - ey), tuple(c + ex + ey), tuple(c - ex + ey)]
            faces.append((k, k + 1, k + 2, k + 3))
            fmat.append(j if i < N else N)
    me = bpy.data.meshes.new("Planes")
    me.from_pydata(verts, [], faces)
    me.update()
    for m in mats:
        me.materials.append(m)
    for f, mi in zip(me.polygons, fmat):
        f.material_index = mi
        f.use_smooth = False
    ob = bpy.data.objects.new("Planes", me)
    sc.collection.objects.link(ob)
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    sc.collection.objects.link(cam)
    sc.camera = cam
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = float(N + 1)
    cam.data.clip_end = 5000.0
    cam.location = (0.0, 0.0, 1000.0)
    cam.rotation_euler = (0.0, 0.0, 0.0)
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy = 1.0
    sun.data.angle = 0.0
    sun.data.use_shadow = False
    sc.collection.objects.link(sun)
    sc.render.engine = "CYCLES"
    cy = sc.cycles
    cy.device = "CPU"
    cy.samples = 4
    cy.use_adaptive_sampling = False
    cy.use_denoising = False
    cy.max_bounces = 0
    cy.pixel_filter_type = "BOX"
    cy.filter_width = 1.0
    sc.render.threads_mode = "FIXED"
    sc.render.threads = 2
    sc.render.resolution_x = CELL * (N + 1)
    sc.render.resolution_y = CELL * (N + 1)
    sc.render.resolution_percentage = 100
    sc.render.image_settings.file_format = "OPEN_EXR"
    sc.render.image_settings.color_depth = "32"
    from mathutils import Vector
    for k, s in enumerate(suns):
        # The sun shines along its −Z: point its +Z at s.
        sun.rotation_euler = Vector(s).to_track_quat("Z", "Y").to_euler()
        sc.render.filepath = os.path.join(out_dir, f"sun{k:03d}.exr")
        bpy.ops.render.render(write_still=True)


# ---- the fit -----------------------------------------------------------------------------------
def ltc(p, x, y, z):
    A, a, b = p
    L = (a * x + b * z) ** 2 + (a * y) ** 2 + z ** 2
    return A * z / np.pi * (a / L) ** 2


def fit(values, local):
    """(A, a, b) and the relative RMS residual from values (K,) at local directions (K, 3)."""
    from scipy.optimize import least_squares
    x, y, z = local.T
    if values.max() < 1e-7:
        return np.array([0.0, 1.0, 0.0]), 0.0
    p0 = np.array([np.pi * np.mean(values / z), 1.0, 0.0])
    res = least_squares(lambda p: (ltc(p, x, y, z) - values) / values.max(), p0, xtol=1e-14, ftol=1e-14,
                        gtol=1e-14)
    r = np.sqrt(np.mean(res.fun ** 2))
    p = res.x
    if p[1] < 0:                          # (a, b) and (−a, −b) give the same lobe
        p[1:] = -p[1:]
    return p, r


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(ROOT, "native", "data", "sheen_ltc.npz"))
    ap.add_argument("--suns", type=int, default=96)
    ap.add_argument("--raw", help="keep (or reuse) the rendered planes in this .npy file")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args()
    suns = sun_dirs(args.suns)
    if args.worker:
        worker(args.worker, suns.tolist())
        sys.stdout.flush()
        os._exit(0)
    sys.path.insert(0, ROOT)
    from native.image_io import read_image
    if args.raw and os.path.exists(args.raw):
        imgs = np.load(args.raw)
    else:
        with tempfile.TemporaryDirectory() as d:
            subprocess.run([sys.executable, os.path.abspath(__file__), "--suns", str(args.suns), "--worker", d],
                           check=True, capture_output=True, timeout=3600)
            imgs = np.stack([read_image(os.path.join(d, f"sun{k:03d}.exr"))[..., :3] for k in range(len(suns))])
        if args.raw:
            np.save(args.raw, imgs)
    imgs = imgs.astype(np.float64).mean(axis=-1)               # white lobes: grey
    n, t, b = plane_frames()

    def cell(i, j):                                            # row 0 of the image is its top
        y0 = (N - i) * CELL + CELL // 4
        x0 = j * CELL + CELL // 4
        return imgs[:, y0:y0 + CELL // 2, x0:x0 + CELL // 2].mean(axis=(1, 2))

    # Radiometry check: the diffuse planes render max(cos θi, 0) / π.
    cos_d = np.stack([suns @ n[j] for j in range(N)], axis=1)
    diff = np.stack([cell(N, j) for j in range(N)], axis=1)
    err_d = np.abs(diff - np.maximum(cos_d, 0) / np.pi).max()
    print(f"diffuse planes: max |rendered − cos/π| = {err_d:.2e}")
    meas = np.zeros((3, N, N))                                 # (A, a, b) at (r_j measured, μ_i measured)
    resid = np.zeros((N, N))
    for i in range(N):
        loc = np.stack([suns @ t[i], suns @ b[i], suns @ n[i]], axis=1)
        up = loc[:, 2] > 0.02
        for j in range(N):
            p, r = fit(cell(i, j)[up], loc[up])
            meas[:, j, i] = p
            resid[j, i] = r
    worst = float(resid.max())
    print(f"LTC fit: relative RMS residual median {np.median(resid):.2e}, worst {worst:.2e} at (r, μ) node "
          f"{np.unravel_index(np.argmax(resid), resid.shape)}")
    # Nodes from the bilinear interpolation at the measured positions: M = W N Wᵀ per parameter.
    Wr, Wm = np.linalg.inv(interp_matrix(R0)), np.linalg.inv(interp_matrix(MU0))
    table = np.stack([Wr @ m @ Wm.T for m in meas])
    np.savez_compressed(args.out, sheen_ltc=table.astype(np.float64),
                        meta=json.dumps({"axes": "(A, a, b) × roughness node × μ node", "nodes": N,
                                         "suns": int(args.suns), "diffuse_check": float(err_d),
                                         "fit_residual": float(worst)}))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
