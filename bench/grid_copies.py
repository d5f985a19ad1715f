"""The hit-point grid's copies into grid order (ppm._vgrid_copy_steps, _vgrid_steps): numpy's fancy
indexing against kernels/photon_map.take, on fig12's 1.45 M hit points (random order, seed 0),
interleaved, median of 11; CPU time of the process and wall time.

    .venv/bin/python bench/grid_copies.py
"""
import time, os, sys
import numpy as np
sys.path.insert(0, os.getcwd())
from native.kernels import photon_map, sched
V = 1_450_000
rng = np.random.default_rng(0)
order = rng.permutation(V).astype(np.int64)
arrs = [rng.random((V, 3)).astype(np.float32), rng.random((V, 3)).astype(np.float32), rng.integers(0, 9, V).astype(np.int32), rng.random(V)]
for a in arrs: assert np.array_equal(photon_map.take(a, order), a[order])
to, tn, wo, wn = [], [], [], []
for _ in range(11):
    c = time.process_time(); w = time.perf_counter(); [np.ascontiguousarray(a[order]) for a in arrs]; to.append(time.process_time() - c); wo.append(time.perf_counter() - w)
    c = time.process_time(); w = time.perf_counter(); [photon_map.take(a, order) for a in arrs]; tn.append(time.process_time() - c); wn.append(time.perf_counter() - w)
r = np.array(tn) / np.array(to)
print(f"grid copies (pos, ngs, obj, R2 at V = {V}): numpy {np.median(to):.3f} s CPU, take {np.median(tn):.3f} s CPU, median ratio {np.median(r):.3f} (11 pairs, {sched.threads()} threads, load {os.getloadavg()[0]:.1f})")
print(f"wall: numpy {np.median(wo):.3f} s, take {np.median(wn):.3f} s, median ratio {np.median(np.array(wn) / np.array(wo)):.3f}")
