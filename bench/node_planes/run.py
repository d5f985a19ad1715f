"""Planes of node setups (tests/bpy_scripts/node_row.py's recipes and recipes_bpy.py's), PT against
Cycles as tests/test_shader_nodes.py renders its rows (its settings, Tabulated Sobol, box filter),
per plane the inner 24² pixels' mean per channel, ours / Cycles − 1, the standard error from the
replicates and the share of pixels within the test's Welch t.

    nice -n 19 .venv/bin/python bench/node_planes/run.py NAME '{"world": [0.4, 0.4, 0.4], "sun": 3.0,
        "planes": ["glass_tint_const", ...]}' [REPLICATES=6] [SPP=32]

Files go to /tmp/node_planes/NAME (the .blend is made anew; Cycles' renders are cached in .cache).
"""
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, REPO)
os.chdir(REPO)

import numpy as np  # noqa: E402

from tests import test_shader_nodes as T  # noqa: E402
from tests.export_batch import export_files  # noqa: E402


def main(name, spec, reps=6, spp=32):
    d = f"/tmp/node_planes/{name}"
    os.makedirs(d, exist_ok=True)
    blend, npz = f"{d}/{name}.blend", f"{d}/{name}.npz"
    subprocess.run([sys.executable, os.path.join(HERE, "recipes_bpy.py"), blend, json.dumps(spec)], check=True,
                   capture_output=True)
    t0 = time.time()
    log = export_files([(blend, npz)])
    print("export messages:", [ln for ln in log.splitlines() if "warning" in ln])
    K, PX = len(spec["planes"]), T.PX
    ours, cyc = T._ours_and_cycles({name: (blend, npz, PX * K, PX, spp, range(reps), range(reps))}, alpha=True,
                                   film_transparent={name} if spec.get("film_transparent") else ())[name]
    print(f"rendered in {time.time() - t0:.1f} s")
    y, x = np.mgrid[0:PX, 0:PX] + 0.5
    inner = (abs(x - PX / 2) < 12) & (abs(y - PX / 2) < 12)
    for k, plane in enumerate(spec["planes"]):
        sl = slice(k * PX, (k + 1) * PX)
        o, c = ours[:, :, sl, :3][:, inner], cyc[:, :, sl, :3][:, inner]
        mo, mc = o.mean(axis=(0, 1)), c.mean(axis=(0, 1))
        se = np.sqrt(o.mean(axis=1).var(axis=0, ddof=1) / reps + c.mean(axis=1).var(axis=0, ddof=1) / reps)
        var = o.var(axis=0, ddof=1) / reps + c.var(axis=0, ddof=1) / reps + (1e-4 * mc) ** 2
        t = np.abs(o.mean(axis=0) - c.mean(axis=0)) / np.sqrt(var)
        print(f"{plane}: alpha {ours[:, :, sl, 3].mean():.4f} / {cyc[:, :, sl, 3].mean():.4f}; "
              f"ours {np.round(mo, 5).tolist()} Cycles {np.round(mc, 5).tolist()} "
              f"ours/Cycles − 1 (%) {np.round(100 * (mo / mc - 1), 2).tolist()} se (%) "
              f"{np.round(100 * se / mc, 2).tolist()} within t {float((t < T.T_CRIT).all(axis=1).mean()):.3f}")


if __name__ == "__main__":
    main(sys.argv[1], json.loads(sys.argv[2]), *map(int, sys.argv[3:5]))
