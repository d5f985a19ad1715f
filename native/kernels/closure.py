"""numba loops behind bsdfs.Closure and bsdfs' vectorised helpers (sched.run kernels, one row per
shading point), over the scalar functions of bsdf.py, microfacet.py, fresnel.py, shading_normal.py."""
from __future__ import annotations

from numba import njit

from .bsdf import Lobes, eval_local, eval_world, orient_lobes_at, sample, setup_coat
from .fresnel import fresnel_dielectric
from .microfacet import ggx_D, ggx_lambda, reflect, refract, sample_vndf
from .sched import claim, done
from .shading_normal import valid_specular_normal

_J = dict(cache=True, nogil=True, error_model="numpy")
_F = dict(cache=True, nogil=True, error_model="numpy")

# -- loops behind bsdfs.Closure (sched.run kernels, one row per shading point) --------------------
# The closure's state is one C-contiguous (N, STATE_WIDTH) float64 array S, a row per point: the
# frame (n, ng, t, b, wo_l) then the fields of bsdf.Lobes in their order (flags and codes as floats),
# the columns STATE lists (name, width).
STATE = (("n", 3), ("ng", 3), ("t", 3), ("b", 3), ("wo_l", 3),
         ("diffuse", 3), ("glossy", 3), ("g_a2", 1), ("g_fres", 1), ("glass", 3), ("s_a2", 1), ("ior", 1), ("eta", 1),
         ("g_mirror", 1), ("s_smooth", 1), ("p_d", 1), ("p_g", 1), ("p_s", 1), ("g_b", 3), ("g_ms", 3), ("s_ms", 3),
         ("d_a", 1), ("d_b", 1), ("d_ms", 3), ("c_w", 1), ("c_a2", 1), ("c_ior", 1), ("c_mirror", 1), ("p_c", 1),
         ("base_w", 3), ("sh_w", 3), ("sh_a", 1), ("sh_b", 1), ("sh_cx", 1), ("sh_cy", 1), ("p_sh", 1),
         ("g_ax", 1), ("g_ay", 1), ("g_tc", 1), ("g_ts", 1), ("c_n", 3), ("d_ba2", 1), ("d_ns", 3), ("d_n", 3),
         ("sh_v", 1), ("s_r", 3))
STATE_WIDTH = 82
# lobes_at and put_lobes spell these columns out: the two lists must stay one.
assert tuple(name for name, _ in STATE[5:]) == Lobes._fields and sum(w for _, w in STATE) == STATE_WIDTH


@njit(**_J)
def _row(a, i):
    """Row i of an (N, 3) array."""
    return (a[i, 0], a[i, 1], a[i, 2])


@njit(**_J)
def _g3(S, i, o):
    """Columns o, o + 1, o + 2 of row i."""
    return (S[i, o], S[i, o + 1], S[i, o + 2])


@njit(**_J)
def _p3(S, i, o, v):
    S[i, o] = v[0]
    S[i, o + 1] = v[1]
    S[i, o + 2] = v[2]


@njit(**_J)
def lobes_at(S, i):
    """Lobes of row i of the closure state S (columns as STATE lists them)."""
    return Lobes(_g3(S, i, 15), _g3(S, i, 18), S[i, 21], int(S[i, 22]), _g3(S, i, 23), S[i, 26], S[i, 27], S[i, 28],
                 S[i, 29] != 0.0, S[i, 30] != 0.0, S[i, 31], S[i, 32], S[i, 33], _g3(S, i, 34), _g3(S, i, 37),
                 _g3(S, i, 40), S[i, 43], S[i, 44], _g3(S, i, 45), S[i, 48], S[i, 49], S[i, 50], S[i, 51] != 0.0,
                 S[i, 52], _g3(S, i, 53), _g3(S, i, 56), S[i, 59], S[i, 60], S[i, 61], S[i, 62], S[i, 63],
                 S[i, 64], S[i, 65], S[i, 66], S[i, 67], _g3(S, i, 68), S[i, 71], _g3(S, i, 72), _g3(S, i, 75),
                 S[i, 78], _g3(S, i, 79))


@njit(**_J)
def put_lobes(S, i, lb, n, ng, t, b, wo_l):
    """Write the frame and the Lobes of one point into row i of the closure state S."""
    _p3(S, i, 0, n)
    _p3(S, i, 3, ng)
    _p3(S, i, 6, t)
    _p3(S, i, 9, b)
    _p3(S, i, 12, wo_l)
    _p3(S, i, 15, lb.diffuse)
    _p3(S, i, 18, lb.glossy)
    S[i, 21], S[i, 22] = lb.g_a2, lb.g_fres
    _p3(S, i, 23, lb.glass)
    S[i, 26], S[i, 27], S[i, 28] = lb.s_a2, lb.ior, lb.eta
    S[i, 29], S[i, 30] = 1.0 if lb.g_mirror else 0.0, 1.0 if lb.s_smooth else 0.0
    S[i, 31], S[i, 32], S[i, 33] = lb.p_d, lb.p_g, lb.p_s
    _p3(S, i, 34, lb.g_b)
    _p3(S, i, 37, lb.g_ms)
    _p3(S, i, 40, lb.s_ms)
    S[i, 43], S[i, 44] = lb.d_a, lb.d_b
    _p3(S, i, 45, lb.d_ms)
    S[i, 48], S[i, 49], S[i, 50], S[i, 51], S[i, 52] = lb.c_w, lb.c_a2, lb.c_ior, 1.0 if lb.c_mirror else 0.0, lb.p_c
    _p3(S, i, 53, lb.base_w)
    _p3(S, i, 56, lb.sh_w)
    S[i, 59], S[i, 60], S[i, 61], S[i, 62], S[i, 63] = lb.sh_a, lb.sh_b, lb.sh_cx, lb.sh_cy, lb.p_sh
    S[i, 64], S[i, 65], S[i, 66], S[i, 67] = lb.g_ax, lb.g_ay, lb.g_tc, lb.g_ts
    _p3(S, i, 68, lb.c_n)
    S[i, 71] = lb.d_ba2
    _p3(S, i, 72, lb.d_ns)
    _p3(S, i, 75, lb.d_n)
    S[i, 78] = lb.sh_v
    _p3(S, i, 79, lb.s_r)


@njit(**_F)
def closure_setup(ctr, chunk, nrows, mat, n_in, ng_in, wo, extra, mt, S, entering, F_layer):
    """bsdfs.Closure.__init__: fill the state S (N, STATE_WIDTH) (and entering, F_layer (N,)) for N
    points. mat (N,) int64; n_in, ng_in, wo (N, 3) float64; extra (N, 6) float64: the hits'
    tangents (bsdf.orient_lobes_at) and coat normals (bsdf.setup_coat), world, zero: none;
    mt = MaterialTable.packed()."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            lb, n, ng, t, b, wo_l, ent, FL = setup_coat(mat[i], _row(n_in, i), _row(ng_in, i), _row(wo, i), mt,
                                                        _g3(extra, i, 3))
            lb = orient_lobes_at(lb, mt, mat[i], n, t, b, _g3(extra, i, 0), (-1.0, 0.0))
            put_lobes(S, i, lb, n, ng, t, b, wo_l)
            entering[i] = ent
            F_layer[i] = FL
        done(ctr, b_ - a_)


@njit(**_F)
def closure_eval(ctr, chunk, nrows, S, wi, world, f_out, pdf_out):
    """f (N, 3), pdf (N,) for directions wi (N, 3): world (eval) or local (eval_local)."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            lb = lobes_at(S, i)
            w = _row(wi, i)
            wo_l = (S[i, 12], S[i, 13], S[i, 14])
            if world:
                f, p = eval_world(lb, (S[i, 0], S[i, 1], S[i, 2]), (S[i, 6], S[i, 7], S[i, 8]),
                                  (S[i, 9], S[i, 10], S[i, 11]), (S[i, 3], S[i, 4], S[i, 5]), wo_l, w)
            else:
                f, p = eval_local(lb, wo_l, w)
            f_out[i, 0] = f[0]
            f_out[i, 1] = f[1]
            f_out[i, 2] = f[2]
            pdf_out[i] = p
        done(ctr, b_ - a_)


@njit(**_F)
def closure_sample(ctr, chunk, nrows, S, u_lobe, u2, wi_out, weight_out, pdf_out, kind_out, delta_out):
    """bsdfs.Closure.sample for N points: u_lobe (N,), u2 (N, 2) float64."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            lb = lobes_at(S, i)
            wi, w, p, k, dl = sample(lb, (S[i, 0], S[i, 1], S[i, 2]), (S[i, 6], S[i, 7], S[i, 8]),
                                     (S[i, 9], S[i, 10], S[i, 11]), (S[i, 3], S[i, 4], S[i, 5]),
                                     (S[i, 12], S[i, 13], S[i, 14]), u_lobe[i], u2[i, 0], u2[i, 1])
            for c in range(3):
                wi_out[i, c] = wi[c]
                weight_out[i, c] = w[c]
            pdf_out[i] = p
            kind_out[i] = k
            delta_out[i] = dl
        done(ctr, b_ - a_)


# -- elementwise loops behind bsdfs' vectorised helpers -----------------------------------------

@njit(**_F)
def fresnel_dielectric_n(ctr, chunk, nrows, c, eta, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            out[i] = fresnel_dielectric(c[i], eta[i])
        done(ctr, b_ - a_)


@njit(**_F)
def ggx_D_n(ctr, chunk, nrows, hz, a2, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            out[i] = ggx_D(hz[i], a2[i])
        done(ctr, b_ - a_)


@njit(**_F)
def ggx_lambda_n(ctr, chunk, nrows, wz, a2, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            out[i] = ggx_lambda(wz[i], a2[i])
        done(ctr, b_ - a_)


@njit(**_F)
def sample_vndf_n(ctr, chunk, nrows, wo, alpha, u, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            h = sample_vndf(_row(wo, i), alpha[i], u[i, 0], u[i, 1])
            out[i, 0] = h[0]
            out[i, 1] = h[1]
            out[i, 2] = h[2]
        done(ctr, b_ - a_)


@njit(**_F)
def reflect_n(ctr, chunk, nrows, wo, h, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            r = reflect(_row(wo, i), _row(h, i))
            out[i, 0] = r[0]
            out[i, 1] = r[1]
            out[i, 2] = r[2]
        done(ctr, b_ - a_)


@njit(**_F)
def refract_n(ctr, chunk, nrows, wo, h, eta, out, valid):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            r, v = refract(_row(wo, i), _row(h, i), eta[i])
            out[i, 0] = r[0]
            out[i, 1] = r[1]
            out[i, 2] = r[2]
            valid[i] = v
        done(ctr, b_ - a_)


@njit(**_F)
def valid_specular_normal_n(ctr, chunk, nrows, ng, wo, n, out):
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            r = valid_specular_normal(_row(ng, i), _row(wo, i), _row(n, i))
            out[i, 0] = r[0]
            out[i, 1] = r[1]
            out[i, 2] = r[2]
        done(ctr, b_ - a_)
