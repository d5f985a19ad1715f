"""numba loops behind bsdfs.Closure and bsdfs' vectorised helpers (sched.run kernels, one row per
shading point), over the scalar functions of bsdf.py, microfacet.py, fresnel.py, shading_normal.py."""
from __future__ import annotations

from numba import njit

from .bsdf import Lobes, eval_local, eval_world, sample, setup
from .fresnel import fresnel_dielectric
from .microfacet import ggx_D, ggx_lambda, reflect, refract, sample_vndf
from .sched import claim, done
from .shading_normal import valid_specular_normal

_J = dict(cache=True, nogil=True, error_model="numpy")
_F = dict(cache=True, nogil=True, error_model="numpy")

# -- loops behind bsdfs.Closure (sched.run kernels, one row per shading point) --------------------
# The closure's state (bsdfs.Closure._state()) comes as 30 flat C-contiguous float64 arguments (not a
# tuple: reading arrays out of a tuple costs atomic reference counts per row): n_, ng_, t_, bt_, wol_
# (3N each); dif_, glo_ (3N); ga2_ (N); gf_ (N, the FRESNEL_* code); gla_ (3N); sa2_, ior_, eta_ (N);
# gm_, ss_ (N, 0/1); pd_, pg_, ps_ (N); gb_, gms_, sms_ (3N); da_, db_ (N), dms_ (3N); cw_, ca2_, cior_,
# cm_ (0/1), pc_ (N), bw_ (3N).

@njit(**_J)
def _row(a, i):
    """Row i of an (N, 3) array."""
    return (a[i, 0], a[i, 1], a[i, 2])


@njit(**_J)
def _f3(a, i):
    """Row i of a flattened (N, 3) field."""
    return (a[3 * i], a[3 * i + 1], a[3 * i + 2])


@njit(**_J)
def lobes_at(dif_, glo_, ga2_, gf_, gla_, sa2_, ior_, eta_, gm_, ss_, pd_, pg_, ps_, gb_, gms_, sms_, da_, db_, dms_,
             cw_, ca2_, cior_, cm_, pc_, bw_, i):
    """Lobes of row i of the closure state."""
    return Lobes(_f3(dif_, i), _f3(glo_, i), ga2_[i], int(gf_[i]), _f3(gla_, i), sa2_[i], ior_[i], eta_[i],
                 gm_[i] != 0.0, ss_[i] != 0.0, pd_[i], pg_[i], ps_[i], _f3(gb_, i), _f3(gms_, i), _f3(sms_, i),
                 da_[i], db_[i], _f3(dms_, i), cw_[i], ca2_[i], cior_[i], cm_[i] != 0.0, pc_[i], _f3(bw_, i))


@njit(**_F)
def closure_setup(ctr, chunk, nrows, mat, n_in, ng_in, wo, mt, n_, ng_, t_, bt_, wol_, dif_, glo_, ga2_, gf_, gla_,
                  sa2_, ior_, eta_, gm_, ss_, pd_, pg_, ps_, gb_, gms_, sms_, da_, db_, dms_,
                  cw_, ca2_, cior_, cm_, pc_, bw_, entering, F_layer):
    """bsdfs.Closure.__init__: fill the state arrays (and entering, F_layer (N,)) for N points.
    mat (N,) int64; n_in, ng_in, wo (N, 3) float64; mt = MaterialTable.packed()."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            m = mat[i]
            lb, n, ng, t, b, wo_l, ent, FL = setup(m, _row(n_in, i), _row(ng_in, i), _row(wo, i), mt)
            for c in range(3):
                n_[3 * i + c] = n[c]
                ng_[3 * i + c] = ng[c]
                t_[3 * i + c] = t[c]
                bt_[3 * i + c] = b[c]
                wol_[3 * i + c] = wo_l[c]
                dif_[3 * i + c] = lb.diffuse[c]
                glo_[3 * i + c] = lb.glossy[c]
                gla_[3 * i + c] = lb.glass[c]
                gb_[3 * i + c] = lb.g_b[c]
                gms_[3 * i + c] = lb.g_ms[c]
                sms_[3 * i + c] = lb.s_ms[c]
                dms_[3 * i + c] = lb.d_ms[c]
                bw_[3 * i + c] = lb.base_w[c]
            cw_[i] = lb.c_w
            ca2_[i] = lb.c_a2
            cior_[i] = lb.c_ior
            cm_[i] = 1.0 if lb.c_mirror else 0.0
            pc_[i] = lb.p_c
            da_[i] = lb.d_a
            db_[i] = lb.d_b
            ga2_[i] = lb.g_a2
            gf_[i] = lb.g_fres
            sa2_[i] = lb.s_a2
            ior_[i] = lb.ior
            eta_[i] = lb.eta
            gm_[i] = 1.0 if lb.g_mirror else 0.0
            ss_[i] = 1.0 if lb.s_smooth else 0.0
            pd_[i] = lb.p_d
            pg_[i] = lb.p_g
            ps_[i] = lb.p_s
            entering[i] = ent
            F_layer[i] = FL
        done(ctr, b_ - a_)


@njit(**_F)
def closure_eval(ctr, chunk, nrows, n_, ng_, t_, bt_, wol_, dif_, glo_, ga2_, gf_, gla_, sa2_, ior_, eta_, gm_, ss_,
                 pd_, pg_, ps_, gb_, gms_, sms_, da_, db_, dms_, cw_, ca2_, cior_, cm_, pc_, bw_,
                 wi, world, f_out, pdf_out):
    """f (N, 3), pdf (N,) for directions wi (N, 3): world (eval) or local (eval_local)."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            lb = lobes_at(dif_, glo_, ga2_, gf_, gla_, sa2_, ior_, eta_, gm_, ss_, pd_, pg_, ps_, gb_, gms_, sms_, da_,
                          db_, dms_, cw_, ca2_, cior_, cm_, pc_, bw_, i)
            w = _row(wi, i)
            if world:
                f, p = eval_world(lb, _f3(n_, i), _f3(t_, i), _f3(bt_, i), _f3(ng_, i), _f3(wol_, i),
                                  w)
            else:
                f, p = eval_local(lb, _f3(wol_, i), w)
            f_out[i, 0] = f[0]
            f_out[i, 1] = f[1]
            f_out[i, 2] = f[2]
            pdf_out[i] = p
        done(ctr, b_ - a_)


@njit(**_F)
def closure_sample(ctr, chunk, nrows, n_, ng_, t_, bt_, wol_, dif_, glo_, ga2_, gf_, gla_, sa2_, ior_, eta_, gm_, ss_,
                   pd_, pg_, ps_, gb_, gms_, sms_, da_, db_, dms_, cw_, ca2_, cior_, cm_, pc_, bw_,
                   u_lobe, u2, wi_out, weight_out, pdf_out, kind_out, delta_out):
    """bsdfs.Closure.sample for N points: u_lobe (N,), u2 (N, 2) float64."""
    while True:
        a_ = claim(ctr, chunk, nrows)
        if a_ < 0:
            break
        b_ = min(nrows, a_ + chunk)
        for i in range(a_, b_):
            lb = lobes_at(dif_, glo_, ga2_, gf_, gla_, sa2_, ior_, eta_, gm_, ss_, pd_, pg_, ps_, gb_, gms_, sms_, da_,
                          db_, dms_, cw_, ca2_, cior_, cm_, pc_, bw_, i)
            wi, w, p, k, dl = sample(lb, _f3(n_, i), _f3(t_, i), _f3(bt_, i), _f3(ng_, i),
                                     _f3(wol_, i), u_lobe[i], u2[i, 0], u2[i, 1])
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
