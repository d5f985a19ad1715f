"""FTV phase 1 (paper §5.2 step 1, §5.3): eye paths with the classification, and the vertex tables.

The eye paths are driver.drive's: every ray carries state.STOP_AT_REMAP, so a path ends where it
first reaches a remapping object and the `on_bounce` hook classifies it there (kernels/ftv.py,
classify): a photon-mapping vertex (case 1), an emission-only vertex, or a chain (case 3) whose
continuation carries ONLY_REMAP as well. A chain ray that reaches a non-target (event LEFT),
that reaches a remapping object past its bounce limit, or that is still open at the bounce
limit stores the chain's last specular vertex as a path-tracing vertex (3c). Next-event
estimation skips emissive triangles of remapping objects (their light is the object's own).
A camera path's transparency (kernels/holdout.py) is the path kernel's up to a remapping object,
and `holdouts` adds what the remapping object takes (its Holdout, or all where it is held out).
"""
from __future__ import annotations

import numpy as np

from ...kernels import ftv as ftv_kernels
from ...kernels import state
from ...kernels.sched import run as _run
from .. import driver

# A chain's vertex (case 3), one row per path: float columns and integer columns.
CHAIN_FLOATS = {"p": slice(0, 3), "n": slice(3, 6), "ng": slice(6, 9), "wo": slice(9, 12), "atten": slice(12, 15),
                "wi0": slice(15, 18), "w0": slice(18, 21), "Le": slice(21, 24), "pdf0": 24, "delta0": 25,
                "tint": slice(26, 26 + ftv_kernels.TINT_N)}
N_CHAIN_FLOATS = 26 + ftv_kernels.TINT_N
CHAIN_INTS = {"mat": 0, "obj": 1, "k": 2, "nd": 3, "ngl": 4, "ntr": 5, "kind0": 6}    # kernels/ftv.put_chains' order
N_CHAIN_INTS = 7
# (11,) int64: the float columns' offsets in kernels/ftv.put_chains' order.
_CHAIN_OFFSETS = np.array([CHAIN_FLOATS[k].start for k in ("p", "n", "ng", "wo", "atten", "wi0", "w0", "Le")]
                          + [CHAIN_FLOATS["pdf0"], CHAIN_FLOATS["delta0"], CHAIN_FLOATS["tint"].start], np.int64)

# Photon-mapping vertex columns, in the dtypes they are used in (HitPoints keeps float32 positions
# and normals, the state int32 pixels and float32 attenuations); the eye index keys the vertex's
# light samples (direct.py); rho_pi: ρ_d / π, the factor of the irradiance in the radiance.
PHOTON_COLUMNS = (("pix", (), np.int32), ("idx", (), np.int32), ("obj", (), np.int32), ("p", (3,), np.float32),
                  ("ngs", (3,), np.float32), ("ns", (3,), np.float32), ("rho_pi", (3,), np.float64),
                  ("Le", (3,), np.float64), ("atten", (3,), np.float32))
# Integers are kept in int32 (pixels, eye indices, material rows, bounce counts; widened where used)
# and the emission-only vertices' attenuation in float32, the dtype of the state's table.
GLOSSY_COLUMNS = (("pix", (), np.int32), ("idx", (), np.int32), ("cf", (N_CHAIN_FLOATS,), np.float64),
                  ("ci", (N_CHAIN_INTS,), np.int32))
EMISSION_COLUMNS = (("pix", (), np.int32), ("obj", (), np.int32), ("atten", (3,), np.float32),
                    ("Le", (3,), np.float64))


class EyeVertices:
    """Vertices found by one chunk of eye paths (lists of tuples in the column orders above), and
    transparent: (N,) float64 the paths' transparency (kernels/holdout.py), None: not kept."""

    def __init__(self, transparent=None):
        self.photon = []
        self.glossy = []
        self.emission = []
        self.transparent = transparent


class Columns:
    """Rows of fixed columns, appended chunk by chunk into buffers sized ahead.

    columns: per tuple position, (shape tail, dtype). The buffers are np.empty, so a page is
    touched only when rows reach it: the cost of fresh memory (~0.5 s for the ~250 MB of vertex
    columns of a 512² render on the shared machine) is paid chunk by chunk in the eye phase,
    between stop checks, not in one step after it. The rows and their order are those of
    concatenating the tuples.
    """

    def __init__(self, spec):
        self.columns = [(tail, dt) for _name, tail, dt in spec]
        self.bufs = None
        self.n = 0

    def add(self, parts, expect: int) -> None:
        """Append the tuples of `parts`; expect: how many rows the buffers should end up holding."""
        k = sum(len(p[0]) for p in parts)
        if k == 0:
            return
        need = self.n + k
        cap = 0 if self.bufs is None else len(self.bufs[0])
        if need > cap:
            cap = max(2 * need, int(expect))      # doubling: each row is copied at most once more
            new = [np.empty((cap,) + tail, dt) for tail, dt in self.columns]
            if self.bufs is not None:
                for nb, ob in zip(new, self.bufs):
                    nb[:self.n] = ob[:self.n]
            self.bufs = new
        for p in parts:
            m = len(p[0])
            for i in range(len(self.columns)):
                self.bufs[i][self.n:self.n + m] = p[i]     # casts to the column's dtype
            self.n += m

    def column(self, i) -> np.ndarray:
        tail, dt = self.columns[i]
        if self.bufs is None:
            return np.zeros((0,) + tail, dt)
        return self.bufs[i][:self.n]


def remap_emitters(ctx) -> bool:
    """Does any remapping object carry emissive triangles (NEE must then skip them)?"""
    if not ctx.remap.any or not len(ctx.emissive_mat):
        return False
    em = ctx.emissive_mat[ctx.tri_mat]
    return bool((em & ctx.remap.is_remap(ctx.tri_obj)).any())


def _classified(K):
    f3 = lambda: np.empty((K, 3))  # noqa: E731
    return ftv_kernels.Classified(np.empty(K, np.int8), f3(), f3(), f3(), f3(), f3(), f3(), f3(), f3(), f3(), f3(),
                                  f3(), np.empty(K), np.empty(K, np.bool_), np.empty(K, np.int64),
                                  np.empty(K, np.int64), np.empty((K, ftv_kernels.TINT_N)))


def put_chains(c3, rows, k, res, obj, cnt, chain_f, chain_i, run=_run):
    """The chains c3 (C,) of a classification res (Classified) into the chain rows `rows` (C,):
    kernels/ftv.put_chains; obj (K,) the hits' objects, cnt (C, 4) int32 the rays' counters."""
    run(ftv_kernels.put_chains, len(c3), c3, rows, int(k), res, np.ascontiguousarray(obj, np.int64), cnt,
        _CHAIN_OFFSETS, chain_f, chain_i)


def warm_put_chains():
    """Compile or load put_chains' kernel (integrators/warmup.py: its scene may make no chain)."""
    none = np.zeros(0, np.int64)
    put_chains(none, none, 0, _classified(0), none, np.zeros((0, 4), np.int32), np.zeros((0, N_CHAIN_FLOATS)),
               np.zeros((0, N_CHAIN_INTS), np.int64), run=lambda kernel, n, *a: kernel(np.zeros(2, np.int64), 1, n, *a))


def classify(ctx, scene, k, rays, hits, sel, out: EyeVertices, chain_f, chain_i):
    """§5.3 at the rays sel of `rays` that reached a remapping object at bounce k: vertices into
    `out`, chains' vertex data into chain_f, chain_i (rows = paths); returns the continuation
    rays (or None) of the chains and of the rays a transparent hit lets through (these keep
    their flags)."""
    K = len(sel)
    res = _classified(K)
    nxt = driver.bounce_outputs(K)
    _run(ftv_kernels.classify, K, k, ctx.sampler.seed, np.ascontiguousarray(sel, np.int64), scene, rays, hits, res,
         nxt)
    P, I = rays.pix[sel], rays.idx[sel]
    obj = ctx.tri_obj[hits.prim[sel]]
    if out.transparent is not None:
        holdouts(ctx, k, rays, sel, obj, res, out.transparent)
    case = res.case
    e = np.flatnonzero(case == ftv_kernels.CASE_EMIT_TERMINAL)
    if len(e):
        out.emission.append((P[e], obj[e], res.atten[e], res.Le[e]))
    c1 = np.flatnonzero((case == ftv_kernels.CASE_PHOTON) | (case == ftv_kernels.CASE_THROUGH_PHOTON))
    if len(c1):
        out.photon.append((P[c1], I[c1], obj[c1], res.p[c1], res.ngs[c1], res.ns[c1], res.rho[c1] / np.pi, res.Le[c1],
                           res.atten[c1]))
    e = np.flatnonzero((case == ftv_kernels.CASE_EMIT)
                       | ((case == ftv_kernels.CASE_THROUGH) & (np.abs(res.Le).sum(axis=1) > 0)))
    if len(e):
        out.emission.append((P[e], obj[e], res.atten[e], res.Le[e]))
    c3 = np.flatnonzero(case == ftv_kernels.CASE_CHAIN)
    go = np.flatnonzero(((case == ftv_kernels.CASE_CHAIN) | (case == ftv_kernels.CASE_THROUGH)
                         | (case == ftv_kernels.CASE_THROUGH_PHOTON)) & nxt.alive)
    if len(go) == 0:
        return None
    if len(c3):
        sc = sel[c3]
        put_chains(c3, rays.row[sc], k, res, obj, rays.cnt[sc], chain_f, chain_i)
    # The continuation reads the rays' path, pixel, index and flags alone (kernels/wavefront.gather):
    # those of the rays sel, row for row with nxt.
    nx = driver.continuation(rays._replace(row=rays.row[sel], pix=P, idx=I,
                                           flags=rays.flags[sel]), nxt, go)
    nx.flags[case[go] == ftv_kernels.CASE_CHAIN] = state.STOP_AT_REMAP | state.ONLY_REMAP
    return nx


def holdouts(ctx, k, rays, sel, obj, res, T) -> None:
    """T (N,) += what the remapping surfaces reached by the camera paths among rays sel (at bounce
    k, objects obj) take off their alpha, as kernels/holdout.py does in the path kernel: the
    closure's Holdout weight (a per-hit Mix Shader's Holdout side: res.tint's row2, w2; where the
    ray passes through, that side's weight alone) × average(β); on a held-out object all of it,
    and the path ends there (no vertex: case CASE_NONE; where it passes through, no vertex and no
    emission, as path.shade adds neither at a held-out surface)."""
    cam = (k - rays.cnt[sel, 3]) == 0
    if not cam.any():
        return
    h_tab = ctx.materials.holdout                                  # (M',) per material-table row
    row2 = res.tint[:, 21].astype(np.int64)
    w2 = np.where(row2 >= 0, res.tint[:, 22], 0.0)
    through = (res.case == ftv_kernels.CASE_THROUGH) | (res.case == ftv_kernels.CASE_THROUGH_PHOTON)
    h = np.where(through, w2, (1.0 - w2) * h_tab[res.row] + w2 * h_tab[np.maximum(row2, 0)])
    held_obj = cam & ctx.held[obj] if len(ctx.held) else np.zeros(len(sel), bool)
    held = held_obj & ~through
    h[held] = 1.0
    res.case[held] = ftv_kernels.CASE_NONE
    res.case[held_obj & through] = ftv_kernels.CASE_THROUGH
    res.Le[held_obj & through] = 0.0
    np.add.at(T, rays.row[sel][cam], (h * rays.beta[sel].mean(axis=1))[cam])


def _chain_rows(ctx, N):
    """The paths' chain rows: chain_f (N, N_CHAIN_FLOATS) float64, chain_i (N, N_CHAIN_INTS)
    int64, kept on ctx between the eye chunks (fresh pages cost a fault each on first write).
    Unset: a row is read (store_glossy) only for a path whose chain classify wrote in this call."""
    buf = getattr(ctx, "_ftv_chains", None)
    if buf is None or len(buf[0]) < N:
        buf = ctx._ftv_chains = (np.empty((N, N_CHAIN_FLOATS)), np.empty((N, N_CHAIN_INTS), np.int64))
    return buf[0][:N], buf[1][:N]


class Dropped(Exception):
    """Raised from a path driver hook when a stop request ends a unit of work part-way."""


def eye_paths(ctx, pixel, index, scene, should_stop=None):
    """Phase 1 for N eye paths (pixel, index (N,)): non-target radiance (N, 3) and the vertices
    (EyeVertices, with the paths' transparency).
    scene: the kernels' Scene record (ctx.arrays(skip_remap_emitters=remap_emitters(ctx))).
    should_stop: optional callable() -> bool, asked after every bounce; True drops the paths
    (returns None)."""
    N = len(pixel)
    out = EyeVertices(driver.transparency(ctx, N))
    chain_f, chain_i = _chain_rows(ctx, N)
    sink = driver.ForwardSink(N, out.transparent)

    def store_glossy(rays, sel):
        """3c: the chain's last specular vertex becomes a path-tracing vertex."""
        if len(sel):
            r = rays.row[sel]
            out.glossy.append((rays.pix[sel], rays.idx[sel], chain_f[r], chain_i[r]))

    def on_bounce(k, rays, hits, res):
        if should_stop is not None and should_stop():
            raise Dropped
        store_glossy(rays, np.flatnonzero(res.event == state.LEFT))
        sel = np.flatnonzero(res.event == state.REMAPPING)
        # A chain past its glossy limit that reaches a remapping object stops there as 3c too.
        over = ((rays.flags[sel] & state.ONLY_REMAP) != 0) & rays.terminal[sel]
        store_glossy(rays, sel[over])
        sel = sel[~over]
        return classify(ctx, scene, k, rays, hits, sel, out, chain_f, chain_i) if len(sel) else None

    try:
        left = driver.drive(ctx, driver.camera_wavefront(ctx, pixel, index, flags=state.STOP_AT_REMAP), sink,
                            scene=scene, on_bounce=on_bounce)
    except Dropped:
        return None
    if left is not None:
        # Chains still open at the bounce limit end as 3c.
        store_glossy(left, np.flatnonzero((left.flags & state.ONLY_REMAP) != 0))
    return sink.L, out
