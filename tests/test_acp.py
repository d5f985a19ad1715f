"""ACP (paper §4) and its comparison methods A1, A2, A3, B (§4.2)."""
import dataclasses

import numpy as np
import pytest

from native import Remap, Settings, render
from native.image_io import luminance
from native.kernels import acp_stack
from native.remap import RemapTable, ramp_lookup
from native.scene import Object
from tests.scenes import sphere_on_floor, veiled_quad

HUE = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]          # blue → green → red, as Fig. 3


def test_acp_with_white_ramp_equals_pt_luminance():
    """All-grey scene, white ramp, w_min = 0: w·t(u) = y at every remap vertex, so ACP = PT (same seed)."""
    s = sphere_on_floor(remap=True, ramp=[[1, 1, 1], [1, 1, 1]], res=16, floor_glossy=0.3)
    s.objects[0].remap = Remap(enabled=True, ramp=np.ones((2, 3), np.float32))      # the floor too
    st = Settings(samples=4, seed=3, max_bounces=6)
    pt = render(s, dataclasses.replace(st, method="PT")).rgb
    acp = render(s, dataclasses.replace(st, method="ACP")).rgb
    y = luminance(pt)
    assert np.abs(pt - y[..., None]).max() < 1e-5                  # grey scene: PT is grey
    np.testing.assert_allclose(acp, np.repeat(y[..., None], 3, axis=2), rtol=1e-5, atol=1e-6)


def _floor_chroma(img, scene):
    """Mean chroma (max − min channel) / mean over the floor pixels right around the sphere's base."""
    H, W = img.shape[:2]
    yy, xx = np.mgrid[0:H, 0:W]
    band = (yy > 0.70 * H) & (yy < 0.9 * H) & (np.abs(xx - W / 2) < 0.3 * W)
    px = img[band].astype(np.float64)
    mean = px.mean(axis=1)
    ok = mean > 1e-3
    return float(((px.max(axis=1) - px.min(axis=1))[ok] / mean[ok]).mean())


def test_converted_colours_bleed_into_the_floor():
    """The floor under the remapped sphere picks up the ramp's hues in ACP, not in PT, A1 or A2 (Fig. 3)."""
    s = sphere_on_floor(remap=True, ramp=HUE, res=32, floor_glossy=0.3)
    st = Settings(samples=16, seed=5, max_bounces=4)
    chroma = {m: _floor_chroma(render(s, dataclasses.replace(st, method=m)).rgb, s)
              for m in ("PT", "A1", "A2", "ACP", "A3")}
    # PT, A1 and A2 convert nothing that reaches the floor: the grey floor stays exactly grey.
    for m in ("PT", "A1", "A2"):
        assert chroma[m] < 1e-5, chroma
    assert chroma["ACP"] > 0.05, chroma
    assert chroma["A3"] > 0.05, chroma


def test_every_comparison_method_renders_finite():
    s = sphere_on_floor(remap=True, ramp=HUE, res=16)
    for m in ("A1", "A2", "A3", "B", "ACP"):
        r = render(s, Settings(method=m, samples=2, seed=1))
        assert np.isfinite(r.image).all() and r.image.shape == (16, 16, 4), m
        assert r.rgb.max() > 0, m
    r = render(s, Settings(method="B", samples=2))
    assert "Weight Sphere" in r.passes


def test_a1_shows_only_ramp_colours_on_the_sphere():
    """A1 replaces the visible sphere by t(n·ωl): with a 2-entry constant ramp every sample is a ramp colour,
    so a pixel fully on the sphere is a mixture of the two colours only (no third hue)."""
    ramp = [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    s = sphere_on_floor(remap=True, ramp=ramp, res=24)
    s.objects[1].remap.lookup = "CONSTANT"
    img = render(s, Settings(method="A1", samples=8, seed=2, filter_type="BOX")).rgb
    c = img[8, 12]                                                  # a pixel on the sphere
    assert abs(c[1]) < 1e-6 and abs(c[0] + c[2] - 1.0) < 1e-5


# -- Eq. 1, 2 and 5, and the edges ---------------------------------------------------------------

def _table(**kw):
    r = Remap(enabled=True, ramp=np.array([[0, 0, 0], [1, 0.5, 0.25]], np.float32), **kw)
    return RemapTable([Object("o", r)])


@pytest.mark.parametrize("lookup", ["LINEAR", "CONSTANT"])
def test_conversion_equals_the_plain_python_oracle(lookup):
    """RemapTable.convert, texture and u_of_y (kernels/remap.py) equal tests/remap_reference.py on
    random estimates and the edges: y below y_min, above y_max, exactly on table entries, w_min,
    y_min == y_max, a one-stop ramp, non-finite and negative estimates."""
    from tests import remap_reference as ref
    rng = np.random.default_rng(4)
    for ramp, y_min, y_max, w_min in ((rng.random((5, 3)), 0.1, 0.9, 0.0), (rng.random((5, 3)), 0.2, 0.6, 0.5),
                                      (rng.random((4, 3)), 0.4, 0.4, 0.1), (rng.random((1, 3)), 0.0, 1.0, 0.0)):
        r = Remap(enabled=True, ramp=ramp.astype(np.float32), lookup=lookup, y_min=y_min, y_max=y_max, w_min=w_min)
        table = RemapTable([Object("A", r)])
        L = rng.random((400, 3)) * 1.2
        L[:50] = (y_min + (y_max - y_min) * np.arange(50)[:, None] / 49.0 * np.ones(3))   # on/near steps
        L[50:55] = [[np.nan, 0, 0], [np.inf, 1, 1], [-1, -1, -1], [0, 0, 0], [-np.inf, 0, 0]]
        obj = np.zeros(len(L), np.int64)
        want = np.array([ref.convert(row, r) for row in L])
        np.testing.assert_allclose(table.convert(L, obj), want, rtol=1e-12, atol=1e-15)
        u = np.linspace(-0.1, 1.1, 97)
        t = np.asarray(r.ramp, np.float64).reshape(-1, 3)
        np.testing.assert_allclose(table.texture(u, obj[:97]), [ref.ramp_at(t, lookup, x) for x in u], rtol=1e-12,
                                   atol=1e-15)
        y = np.linspace(-0.5, 1.5, 41)
        np.testing.assert_array_equal(table.u_of_y(y, obj[:41]), [ref.u_of_y(x, y_min, y_max) for x in y])


def test_eq2_u_and_eq1_w():
    t = _table(y_min=0.2, y_max=0.6, w_min=0.1)
    y = np.array([-1.0, 0.0, 0.2, 0.4, 0.6, 5.0])
    np.testing.assert_allclose(t.u_of_y(y, np.zeros(6, int)), [0, 0, 0, 0.5, 1, 1])
    L = np.stack([y, y, y], axis=1)
    out = t.convert(L, np.zeros(6, int))
    w = np.maximum(np.maximum(y, 0), 0.1)
    u = np.clip((np.maximum(y, 0) - 0.2) / 0.4, 0, 1)
    np.testing.assert_allclose(out, w[:, None] * (u[:, None] * [1, 0.5, 0.25]), rtol=1e-12)


def test_degenerate_interval_nan_and_negative_estimates_stay_finite():
    t = _table(y_min=0.5, y_max=0.5, w_min=0.0)
    y = np.array([0.4, 0.5, 0.6, np.nan, -np.inf, np.inf, -3.0])
    L = np.stack([y, y, y], axis=1)
    out = t.convert(L, np.zeros(len(y), int))
    assert np.isfinite(out).all()
    np.testing.assert_allclose(t.u_of_y(np.array([0.4, 0.5, 0.6]), np.zeros(3, int)), [0, 1, 1])
    assert np.all(out[3:5] == 0) and np.all(out[6] == 0)


def test_constant_lookup_returns_exact_table_entries():
    table = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], np.float64)
    u = np.linspace(0, 1, 1001)
    out = ramp_lookup(table, "CONSTANT", u)
    assert all(any(np.array_equal(o, t) for t in table) for o in out)
    lin = ramp_lookup(table, "LINEAR", np.array([0.5 / 3]))
    np.testing.assert_allclose(lin[0], [0.5, 0.5, 0])


@pytest.mark.parametrize("method", ["ACP", "A2"])
def test_y_min_equals_y_max_renders(method):
    s = sphere_on_floor(remap=True, ramp=HUE, res=12)
    s.objects[1].remap.y_min = s.objects[1].remap.y_max = 0.3
    r = render(s, Settings(method=method, samples=2))
    assert np.isfinite(r.image).all()
    assert any("y_min equals y_max" in w for w in r.warnings)


@pytest.mark.parametrize("remap", [
    Remap(enabled=True, ramp=np.array(HUE, np.float32), y_min=0.0, y_max=0.6),
    Remap(enabled=True, ramp=np.array(HUE, np.float32), lookup="CONSTANT", y_min=0.05, y_max=0.5, w_min=0.2),
    Remap(enabled=True, ramp=np.array([[0.3, 0.6, 0.9]], np.float32)),                        # one stop
    Remap(enabled=True, ramp=np.array(HUE, np.float32), lookup="CONSTANT", y_min=0.2, y_max=0.2),  # a step
], ids=["linear", "constant", "one_stop", "ymin_eq_ymax"])
def test_numba_sweep_equals_the_plain_python_conversion(remap):
    """ACP's sweep with Eq. 1, 2, 5 in the numba kernel equals the plain-Python oracle
    (tests/remap_reference.py) applied vertex by vertex, on the same recorded paths (sphere and
    glossy floor both remapping)."""
    from native.integrators import path
    from tests import remap_reference
    s = sphere_on_floor(remap=True, ramp=HUE, res=16, floor_glossy=0.3)
    s.objects[1].remap = remap
    s.objects[0].remap = dataclasses.replace(remap, ramp=np.array(remap.ramp[::-1]))
    ctx = path.Context(s, Settings(samples=1, max_bounces=6).validated())
    try:
        n = s.width * s.height
        for k in range(3):
            rec = path.trace(ctx, np.arange(n), np.full(n, k, np.uint32))
            fast = rec.sweep(ctx.remap)
            ref = rec.sweep(lambda kk, L, obj: remap_reference.convert_rows(L, obj, s.objects))
            np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-12)
    finally:
        ctx.close()


@pytest.mark.parametrize("remap", [
    Remap(enabled=True, ramp=np.array(HUE, np.float32), y_min=0.0, y_max=0.6),
    Remap(enabled=True, ramp=np.array(HUE, np.float32), lookup="CONSTANT", y_min=0.05, y_max=0.5, w_min=0.2),
    Remap(enabled=True, ramp=np.array(HUE, np.float32), lookup="CONSTANT", y_min=0.2, y_max=0.2),  # a step
], ids=["linear", "constant", "ymin_eq_ymax"])
@pytest.mark.parametrize("limits", [dict(max_bounces=6), dict(max_bounces=3, diffuse_bounces=1, rr_depth=0)],
                         ids=["deep", "limited_rr"])
def test_stack_form_equals_the_record_sweep(remap, limits):
    """ACP's fused form (path.radiance_acp: per-path stacks of partial sums, unwound with Eq. 1,
    2, 5 at each level) equals the backward sweep of the full record, on paths that cross two
    remapping objects many times (sphere and glossy floor both remapping, the sphere also
    emitting), with bounce limits and Russian roulette from the first bounce."""
    from native.integrators import path
    s = sphere_on_floor(remap=True, ramp=HUE, res=16, floor_glossy=0.3)
    s.objects[1].remap = remap
    s.objects[0].remap = dataclasses.replace(remap, ramp=np.array(remap.ramp[::-1]))
    sph = s.material_id[s.object_id == 1][0]
    s.materials[sph] = dataclasses.replace(s.materials[sph], emission=(0.3, 0.2, 0.1))
    ctx = path.Context(s, Settings(samples=1, **limits).validated())
    try:
        n = s.width * s.height
        levels = 0
        for k in range(3):
            idx = np.full(n, k, np.uint32)
            rec = path.trace(ctx, np.arange(n), idx)
            ref = rec.sweep(ctx.remap)
            fused = path.radiance_acp(ctx, np.arange(n), idx)
            levels = max(levels, int(acp_stack.levels(ctx._stack[0], ctx._stack[1][:n]).max()))
            np.testing.assert_allclose(fused, ref, rtol=1e-10, atol=1e-12)
        assert levels >= 2                      # some path converted at two or more vertices
    finally:
        ctx.close()


def test_transparent_tint_reaches_the_levels_and_the_record():
    """A remapping quad (white ramp) seen and lit through a pure Transparent BSDF of colour C
    (tests/scenes.veiled_quad; PT is exactly C² ρ/π S cos θ): the converted value at the quad is
    its luminance y = Y(C ρ/π S cos θ), and the camera ray takes C on its way, so ACP is C · y,
    exactly, in its stacks (the level's throughput takes the tint as PT's β does) and in the
    backward sweep of the record (the pass-through vertex's W_k = C)."""
    from native.integrators import path
    C = np.array([0.9, 0.5, 0.2])
    s, expect = veiled_quad(C)
    want = C * luminance(expect / C)[..., None]
    np.testing.assert_allclose(render(s, Settings(method="ACP", samples=4, filter_type="BOX")).rgb, want, rtol=1e-5)
    ctx = path.Context(s, Settings(samples=1, filter_type="BOX").validated())
    try:
        n = s.width * s.height
        rec = path.trace(ctx, np.arange(n), np.zeros(n, np.uint32))
        np.testing.assert_allclose(rec.sweep(ctx.remap), want.reshape(-1, 3), rtol=1e-5)
        np.testing.assert_allclose(rec.sweep(), expect.reshape(-1, 3), rtol=1e-5)     # PT's sum too
    finally:
        ctx.close()


def _closed_remapping_sphere(res=64):
    """The camera inside a closed emitting sphere that remaps (ρ = 0.9, flat normals: no sampled
    direction falls below the surface), behind a quad it sees through (Alpha 0, a tinted
    Transparent BSDF): every surface vertex of every path is a remapping vertex, and every camera
    ray first passes a surface."""
    from gistyle_addon.export.shader_graph import SLOT_DEFAULTS
    from native import Camera, Material, Scene, shapes
    from native.shading import builder, hit as H, program as P
    s = Scene(width=res, height=res)
    o = s.add_object("Shell", Remap(enabled=True, ramp=np.array([[0.2, 0.4, 0.9], [1.0, 0.9, 0.8]], np.float32),
                                    y_min=0.0, y_max=2.0, w_min=0.0))
    m = s.add_material(Material("Shell", diffuse=(0.9,) * 3, emission=(0.2, 0.2, 0.2)))
    p, n = shapes.uv_sphere((0, 0, 0), 3.0, 32, 16, smooth=False)
    s.add_mesh(p, n, m, o)
    veil = s.add_object("Veil")
    mv = s.add_material(Material("Veil", diffuse=(0.0,) * 3))
    s.add_mesh(*shapes.quad((0, 0, 1), (2, 0, 0), (0, 2, 0)), mv, veil)
    b = builder.Builder()
    prog = b.finish({P.O_ALPHA: b.const(0.0), P.O_TRANSP: b.const((0.9, 0.8, 0.7))}, SLOT_DEFAULTS)
    s.shading = H.ShadingData([None, prog], [None, "TRANSPARENT"])
    s.camera = Camera(matrix=shapes.look_at((0, 0, 2), (0, 0, -1), up=(0, 1, 0)), lens=20.0)
    return s


def test_stack_pool_holds_a_push_at_every_vertex():
    """ACP's level pool (acp_stack, driver.StackSink.pool_rows) at its worst case: inside a closed
    remapping shell, without Russian roulette, every path pushes a level at each of its
    max_bounces + 2 surface vertices (the last one only collects emission) after passing a
    Transparent surface, on two threads claiming blocks; no write past the pool (claim_rows
    raises), and the stacks equal the record's backward sweep. With a pool too small for them
    the render raises instead of writing past it."""
    from native.integrators import driver, path
    s = _closed_remapping_sphere()
    st = Settings(samples=1, max_bounces=5, diffuse_bounces=5, rr_depth=64, threads=2).validated()
    ctx = path.Context(s, st)
    try:
        n = s.width * s.height
        pixel, index = np.arange(n), np.zeros(n, np.uint32)
        fused = path.radiance_acp(ctx, pixel, index)
        lv = acp_stack.levels(ctx._stack[0], ctx._stack[1][:n])
        assert (lv == st.max_bounces + 2).all()           # a push at every surface vertex
        assert ctx._stack[2][0] <= driver.StackSink.pool_rows(ctx, n) <= len(ctx._stack[0])
        ref = path.trace(ctx, pixel, index).sweep(ctx.remap)
        np.testing.assert_allclose(fused, ref, rtol=1e-10, atol=1e-12)
        assert (fused > 0).all()
        kept = driver.StackSink.__dict__["pool_rows"]        # the staticmethod itself, to put back
        try:
            driver.StackSink.pool_rows = staticmethod(lambda ctx, N: N * (st.max_bounces + 2))
            del ctx._stack
            with pytest.raises(RuntimeError, match="pool is full"):
                path.radiance_acp(ctx, pixel, index)
        finally:
            driver.StackSink.pool_rows = kept
    finally:
        ctx.close()


def _record_comparisons(ctx, pixel, index):
    """A1, A2, A3 and B's parts from the full per-vertex record and its backward sweep (the form
    the per-path sinks replace): {method: L (N, 3)}, plus B's {o: (L_o, k_o)}."""
    from native.integrators import comparisons_acp as ca
    from native.integrators import path
    from native.image_io import luminance
    out = {}
    rec = path.trace(ctx, pixel, index, want=("n", "light_wi", "wi"))
    obj0 = rec.obj[0]
    m = ctx.remap.is_remap(obj0)
    L = rec.sweep()
    a1 = L.copy()
    u = np.maximum(np.einsum("ij,ij->i", rec.extras["n"][0][m], rec.extras["light_wi"][0][m]), 0.0)
    a1[m] = ctx.remap.texture(u, obj0[m])
    a2 = L.copy()
    direct = rec.D[0][m] + rec.W[0][m] * rec.E[1][m]
    a2[m] = ctx.remap.texture(ctx.remap.u_of_y(np.maximum(luminance(direct), 0.0), obj0[m]), obj0[m])
    out["A1"], out["A2"] = a1, a2
    parts = {}
    for o in np.nonzero(ctx.remap.enabled)[0]:
        Lk, Lo, Ko = np.zeros_like(L), np.zeros_like(L), np.zeros(len(L))
        for k in range(len(rec.E) - 1, -1, -1):
            Lk = rec.E[k] + rec.D[k] + rec.W[k] * Lk
            on = rec.obj[k] == o
            Lo = np.where(on[:, None], Lk, rec.W[k] * Lo)
            Ko = np.where(on, float(k), Ko)
        parts[o] = (Lo, Ko)
    rho = ca._object_diffuse(ctx)
    for k in range(len(rec.E)):
        mk = ctx.remap.is_remap(rec.obj[k])
        u = np.maximum(np.einsum("ij,ij->i", rec.extras["n"][k][mk], rec.extras["wi"][k][mk]), 0.0)
        t, r = ctx.remap.texture(u, rec.obj[k][mk]), rho[rec.obj[k][mk]]
        s = np.divide(t, r, out=np.zeros_like(t), where=r > 1e-6)
        rec.D[k][mk] *= s
        rec.W[k][mk] *= s
    out["A3"] = rec.sweep()
    return out, L, parts


def test_per_path_comparisons_equal_the_record_sweep():
    """A1, A2, A3, B and IMAGE sum per path (driver.FirstVertexSink, PathSink); on the same paths
    they equal the backward sweep of the full vertex record up to float rounding: sphere and
    glossy floor both remapping (paths cross them many times, B's parts start at the first vertex
    on each), Russian roulette from the first bounce."""
    from native.integrators import comparisons_acp as ca
    from native.integrators import path
    s = sphere_on_floor(remap=True, ramp=HUE, res=16, floor_glossy=0.3)
    s.objects[0].remap = dataclasses.replace(s.objects[1].remap, ramp=np.array(HUE[::-1], np.float32))
    ctx = path.Context(s, Settings(samples=1, max_bounces=5, rr_depth=0).validated())
    try:
        n = s.width * s.height
        pixel, index = np.arange(n), np.full(n, 1, np.uint32)
        ref, L, parts = _record_comparisons(ctx, pixel, index)
        for m, est in (("A1", ca.estimate_a1), ("A2", ca.estimate_a2), ("A3", ca.estimate_a3)):
            np.testing.assert_allclose(est(ctx, pixel, index)[0], ref[m], rtol=1e-10, atol=1e-12, err_msg=m)
        Lb, ids, Lo, depth = ca.object_parts(ctx, pixel, index)
        np.testing.assert_allclose(Lb, L, rtol=1e-10, atol=1e-12)
        assert len(ids) == 2
        for j, o in enumerate(ids):
            np.testing.assert_allclose(Lo[j], parts[o][0], rtol=1e-10, atol=1e-12)
            np.testing.assert_array_equal(depth[j], parts[o][1])
            assert (depth[j] > 0).any() and (Lo[j] > 0).any()
        assert not np.allclose(ref["A3"], L)                # A3 changes light beyond the first vertex
    finally:
        ctx.close()
