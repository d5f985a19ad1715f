"""native.tracer against embreex's own queries: the scene built through embree's C API and the
queries as kernels (kernels/embree.py) give embreex's hits bit for bit, at any thread count, and so
does the embreex path the tracer keeps for when the library is not found."""
from __future__ import annotations

import numpy as np
import pytest
from embreex import rtcore_scene
from embreex.mesh_construction import TriangleMesh

from native import shapes, tracer


def _triangles():
    """(T, 3, 3) float32: a UV sphere, a floor quad and a small box-ish sphere inside the big one."""
    parts = [shapes.uv_sphere((0.0, 0.0, 1.0), 1.0, 32, 16), shapes.uv_sphere((0.3, 0.2, 1.1), 0.25, 12, 6),
             shapes.quad((0.0, 0.0, 0.0), (4.0, 0.0, 0.0), (0.0, 4.0, 0.0))]
    return np.concatenate([np.asarray(p[0], np.float32).reshape(-1, 3, 3) for p in parts])


def _rays(n, seed=1):
    rng = np.random.default_rng(seed)
    o = rng.uniform(-2.5, 2.5, (n, 3)).astype(np.float32)
    o[:, 2] = rng.uniform(-0.5, 3.0, n)
    d = rng.normal(size=(n, 3)).astype(np.float32)
    return o, d


def _embreex(P, o, d, tmax=None, query="INTERSECT"):
    s = rtcore_scene.EmbreeScene()
    TriangleMesh(s, P)
    if query == "OCCLUDED":
        return s.run(o, d, dists=tmax.copy(), query="OCCLUDED") == 0
    r = s.run(o, d, output=1, **({} if tmax is None else {"dists": tmax.copy()}))
    prim = r["primID"].astype(np.int64)
    hit = prim >= 0
    return hit, np.where(hit, r["tfar"], np.inf).astype(np.float32), prim, r["u"], r["v"]


@pytest.mark.parametrize("threads", [1, 2])
@pytest.mark.parametrize("library", [True, False])
def test_hits_are_embreex_hits(threads, library, monkeypatch):
    from native import kernels
    kernels.set_threads(threads)
    if not library:
        monkeypatch.setattr(tracer, "_library", lambda: None)
    P = _triangles()
    o, d = _rays(20000)
    tmax = np.random.default_rng(2).uniform(0.1, 3.0, len(o)).astype(np.float32)
    t = tracer.Tracer(P, threads)
    assert (t._lib is not None) == library
    try:
        for tm in (None, tmax):
            hit, tt, prim, b1, b2 = _embreex(P, o, d, tm)
            h = t.intersect(o, d, tm)
            assert 0.2 < hit.mean() < 0.95
            np.testing.assert_array_equal(h.hit, hit)
            np.testing.assert_array_equal(h.prim, prim)
            np.testing.assert_array_equal(h.t, tt)
            np.testing.assert_array_equal(h.b1[hit], b1[hit])          # embreex leaves u, v of a miss unset
            np.testing.assert_array_equal(h.b2[hit], b2[hit])
            assert h.prim.dtype == np.int64 and h.t.dtype == np.float32 and h.hit.dtype == np.bool_
        occ = _embreex(P, o, d, tmax, "OCCLUDED")
        assert 0.1 < occ.mean() < 0.9
        np.testing.assert_array_equal(t.occluded(o, d, tmax), occ)
        # occluded_rows reads float64 rays and rounds them as `occluded` does.
        rows = np.flatnonzero(np.arange(len(o)) % 3 != 1)
        o64, d64, t64 = (o.astype(np.float64) + 1e-9, d.astype(np.float64), tmax.astype(np.float64) * (1 + 1e-9))
        np.testing.assert_array_equal(t.occluded_rows(rows, o64, d64, t64),
                                      t.occluded(o64[rows], d64[rows], t64[rows]))
    finally:
        t.close()
        kernels.set_threads(0)


def test_empty_scene_and_empty_batches():
    t = tracer.Tracer(np.zeros((0, 3, 3), np.float32))
    o, d = _rays(10)
    h = t.intersect(o, d)
    assert not h.hit.any() and (h.prim == -1).all() and np.isinf(h.t).all()
    assert not t.occluded(o, d, np.ones(10, np.float32)).any()
    t.close()
    t = tracer.Tracer(_triangles())
    assert len(t.intersect(o[:0], d[:0]).hit) == 0 and len(t.occluded(o[:0], d[:0], np.ones(0)).shape) == 1
    assert len(t.occluded_rows(np.zeros(0, np.int64), o, d, np.ones(10))) == 0
    t.close()
    t.close()                                  # closing twice releases the scene once
