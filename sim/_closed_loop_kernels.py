"""Compiled (numba) closed-loop kernels: actuator + discrete controller, ``prange`` over a batch.

No validation here: :mod:`sim.closed_loop` builds and checks every array. One call runs ``B``
independent trajectories (``prange``); each trajectory has its own controller row, plant matrices,
hysteresis scale/shift and noise row, so batch results equal one-by-one results bit for bit.

Plant integration (between controller samples)
----------------------------------------------
The linear part ``xi' = A xi + B_u u + B_w w`` (states ``[e1, e2, x, x']``, :mod:`sim.actuator`)
is stepped with its exact zero-order-hold discretization over a substep ``dt = h / n_sub``:
``xi <- Ad xi + Bd[:, 0] u_in + Bd[:, 1] w``. ``u_in = sat(u) + d_in`` is constant over the
sample (ZOH amplifier); the hysteresis input ``w = x - v = s P[v - c]`` (``s`` density scale, ``c``
input shift) is held over each substep and updated after it from the new position by the exact
solve ``v = c + (I + s P)^{-1}[x - c]`` on the current Preisach memory state
(:func:`sim.hysteresis._kernels.inverse_identity_plus_preisach`; the scale enters through a
per-trajectory Everett table ``s * everett``, one per distinct scale). The only approximation is holding ``w`` over a
substep (first order in ``dt``); ``n_sub`` refines it.

Speed: the plant state and matrices live in scalars, the row's views are taken once, and the
solve is called only when ``x - c - P`` leaves the current level (the register fast path of
:func:`sim.hysteresis._kernels.identity_plus_level_bounds`, which returns the same value and
leaves the memory alone otherwise); results are bit-identical to the plain per-sample solve.

Status codes (``status[b]``, with the sample index in ``status_k[b]``)
----------------------------------------------------------------------
0 ok; 1 position non-finite or beyond ``x_bound``; 2 control non-finite or beyond ``u_bound``;
3 controller state non-finite.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .hysteresis._kernels import identity_plus_level_bounds, inverse_identity_plus_preisach

__all__ = ["ladrc_batch", "ladrc_serial", "pid_batch", "pid_serial", "STATUS_SIGNALS"]

STATUS_SIGNALS = {1: "position y", 2: "control u", 3: "controller state"}


@njit(cache=True, nogil=True)
def _hyst_solve(ist, fst, thresholds, ev, shift, x):
    # v solving x = v + s P[v - c]  (ev already scaled by s)
    return shift + inverse_identity_plus_preisach(ist, fst, thresholds, ev, x - shift)


@njit(cache=True, nogil=True)
def _ladrc_row(b, Phi, Gamma, H, Lc, K, b0, p_meas, ff_mode, Cff, RD, rd_idx, TdPhi, TdGp, TdGc,
               Ad, Bd, u_max, n_sub, hyst, thresholds, everett, ev_idx, shift, istate0, fstate0,
               r, d_in, d_out, n_ref, n_fb, noise_idx, x_bound, u_bound,
               x_out, u_out, ua_out, v_out, f_out, status, status_k):
    m = Phi.shape[1]
    n = m - 1
    nt = r.shape[0]
    z = np.zeros(m)
    q = np.zeros(m)
    # feedforward: the reference derivatives r', ..., r^(n) of this sample (rd[0] unused)
    mode = ff_mode[b]
    rd = np.zeros(m)
    xt = np.zeros(m)
    xtn = np.zeros(m)
    rprev = 0.0
    qd = rd_idx[b]
    ist = istate0[b].copy()
    fst = fstate0[b].copy()
    ev = everett[ev_idx[b]]
    sh = shift[b]
    j = noise_idx[b]
    um = u_max[b]
    uprev = 0.0
    # this row's views, taken once (a view per sample costs more than the arithmetic)
    Ph, Ga, Hr, Lr, Kr = Phi[b], Gamma[b], H[b], Lc[b], K[b]
    Cr, TPh, TGp, TGc = Cff[b], TdPhi[b], TdGp[b], TdGc[b]
    nfb, nrf = n_fb[j], n_ref[j]
    xo, uo, uao, vo, fo = x_out[b], u_out[b], ua_out[b], v_out[b], f_out[b]
    b0r = b0[b]
    pm = p_meas[b]
    # plant: state and matrices in scalars (keep in sync with the plant of `_pid_row`)
    x0 = x1 = x2 = x3 = 0.0
    A = Ad[b]
    Bm = Bd[b]
    a00, a01, a02, a03 = A[0, 0], A[0, 1], A[0, 2], A[0, 3]
    a10, a11, a12, a13 = A[1, 0], A[1, 1], A[1, 2], A[1, 3]
    a20, a21, a22, a23 = A[2, 0], A[2, 1], A[2, 2], A[2, 3]
    a30, a31, a32, a33 = A[3, 0], A[3, 1], A[3, 2], A[3, 3]
    b00, b01, b10, b11 = Bm[0, 0], Bm[0, 1], Bm[1, 0], Bm[1, 1]
    b20, b21, b30, b31 = Bm[2, 0], Bm[2, 1], Bm[3, 0], Bm[3, 1]
    if hyst:
        w = -_hyst_solve(ist, fst, thresholds, ev, sh, 0.0)
        hout, hlo, hhi = identity_plus_level_bounds(ist, fst, thresholds)
    else:
        w = 0.0
        hout, hlo, hhi = 0.0, 0.0, 0.0
    status[b] = 0
    status_k[b] = -1
    for k in range(nt):
        x = x2
        xo[k] = x
        vo[k] = x - w
        if not (abs(x) <= x_bound):
            status[b] = 1
            status_k[b] = k
            break
        ym = x + d_out[k] + nfb[k]
        rk = r[k] + nrf[k]
        # current estimator: predict with the applied input, correct with y_m(k)
        for a in range(m):
            acc = Ga[a] * uprev
            for c in range(m):
                acc += Ph[a, c] * z[c]
            q[a] = acc
        innov = ym
        for a in range(m):
            innov -= Hr[a] * q[a]
        for a in range(m):
            z[a] = q[a] + Lr[a] * innov
        if pm:
            u0 = Kr[0] * (rk - ym)
        else:
            u0 = Kr[0] * (rk - z[0])
        if mode == 0:
            for a in range(1, n):
                u0 -= Kr[a] * z[a]
        else:
            if mode == 1:
                # derivatives from a table (analytic or previewed trajectory)
                for a in range(1, m):
                    rd[a] = RD[qd, k, a - 1]
            else:
                # tracking differentiator on the reference the controller sees (causal, FOH)
                for a in range(m):
                    acc = TGp[a] * rprev + TGc[a] * rk
                    for c in range(m):
                        acc += TPh[a, c] * xt[c]
                    xtn[a] = acc
                for a in range(m):
                    xt[a] = xtn[a]
                    rd[a] = xtn[a]
                rprev = rk
            # u0 = k1 (r - z1) + sum_{i>=2} (c_{i-1} r^(i-1) - k_i z_i) + c_n r^(n)
            for a in range(1, n):
                u0 += Cr[a] * rd[a] - Kr[a] * z[a]
            u0 += Cr[n] * rd[n]
        u = (u0 - z[n]) / b0r
        if not math.isfinite(z[n]) or not math.isfinite(z[0]):
            status[b] = 3
            status_k[b] = k
            break
        if not (abs(u) <= u_bound):
            uo[k] = u
            status[b] = 2
            status_k[b] = k
            break
        ua = u
        if ua > um:
            ua = um
        elif ua < -um:
            ua = -um
        uprev = ua
        uo[k] = u
        uao[k] = ua
        fo[k] = z[n]
        # exact ZOH over n_sub substeps, w held over each; the sums in the order of the matrix
        # product (xn = Bd[:, 0] u_in + Bd[:, 1] w + Ad xi). The solve is called only when
        # x - c - P leaves the current level (`identity_plus_level_bounds`); otherwise it
        # would return exactly that value and leave the memory alone
        u_in = ua + d_in[k]
        for _ in range(n_sub):
            n0 = b00 * u_in + b01 * w + a00 * x0 + a01 * x1 + a02 * x2 + a03 * x3
            n1 = b10 * u_in + b11 * w + a10 * x0 + a11 * x1 + a12 * x2 + a13 * x3
            n2 = b20 * u_in + b21 * w + a20 * x0 + a21 * x1 + a22 * x2 + a23 * x3
            n3 = b30 * u_in + b31 * w + a30 * x0 + a31 * x1 + a32 * x2 + a33 * x3
            x0, x1, x2, x3 = n0, n1, n2, n3
            if hyst:
                xs = x2 - sh
                vs = xs - hout
                if not (vs >= hlo and vs < hhi):
                    vs = inverse_identity_plus_preisach(ist, fst, thresholds, ev, xs)
                    hout, hlo, hhi = identity_plus_level_bounds(ist, fst, thresholds)
                w = x2 - (sh + vs)
            else:
                w = 0.0


@njit(cache=True, parallel=True)
def ladrc_batch(Phi, Gamma, H, Lc, K, b0, p_meas, ff_mode, Cff, RD, rd_idx, TdPhi, TdGp, TdGc,
                Ad, Bd, u_max, n_sub, hyst, thresholds, everett, ev_idx, shift, istate0, fstate0,
                r, d_in, d_out, n_ref, n_fb, noise_idx, x_bound, u_bound,
                x_out, u_out, ua_out, v_out, f_out, status, status_k):
    """Discrete LADRC (current estimator) in closed loop with the actuator, for every row ``b``.

    Shapes: ``Phi (B,m,m)``, ``Gamma/H/Lc (B,m)``, ``K (B,n)``, ``b0/p_meas/u_max (B,)``,
    reference feedforward ``ff_mode (B,)`` (0 none, 1 derivatives from the table
    ``RD[rd_idx[b], k, j-1] = r^(j)(k h)`` of shape ``(Q,T,n)``, 2 the tracking differentiator
    ``x(k) = TdPhi x(k-1) + TdGp r_c(k-1) + TdGc r_c(k)`` of shapes ``(B,m,m), (B,m), (B,m)``
    on the reference the controller sees), ``Cff (B,m)`` the coefficients of
    ``r, r', ..., r^(n)`` in ``b0 u``,
    ``Ad (B,4,4)``, ``Bd (B,4,2)``, ``everett (S,N+1,N+1)`` (scaled tables) with the
    row index ``ev_idx (B,)``, ``shift (B,)``,
    ``istate0 (B,N+2)``, ``fstate0 (B,N+1)`` (initial Preisach states, copied), ``r/d_in/d_out
    (T,)``, ``n_ref/n_fb (S,T)``, ``noise_idx (B,)``; outputs ``(B,T)`` and ``status/status_k (B,)``.
    ``x_out`` is the position at ``k h`` (before the sample's plant update), ``v_out`` the internal
    elongation then, ``u_out`` the controller output, ``ua_out`` the applied (saturated) control,
    ``f_out`` the total-disturbance estimate ``z_{n+1}``.
    """
    for b in prange(Phi.shape[0]):
        _ladrc_row(b, Phi, Gamma, H, Lc, K, b0, p_meas, ff_mode, Cff, RD, rd_idx, TdPhi, TdGp, TdGc,
                   Ad, Bd, u_max, n_sub, hyst, thresholds, everett, ev_idx, shift, istate0, fstate0,
                   r, d_in, d_out, n_ref, n_fb, noise_idx, x_bound, u_bound,
                   x_out, u_out, ua_out, v_out, f_out, status, status_k)


@njit(cache=True)
def ladrc_serial(Phi, Gamma, H, Lc, K, b0, p_meas, ff_mode, Cff, RD, rd_idx, TdPhi, TdGp, TdGc,
                 Ad, Bd, u_max, n_sub, hyst, thresholds, everett, ev_idx, shift, istate0, fstate0,
                 r, d_in, d_out, n_ref, n_fb, noise_idx, x_bound, u_bound,
                 x_out, u_out, ua_out, v_out, f_out, status, status_k):
    """:func:`ladrc_batch` without threads (small batches: no thread start-up cost)."""
    for b in range(Phi.shape[0]):
        _ladrc_row(b, Phi, Gamma, H, Lc, K, b0, p_meas, ff_mode, Cff, RD, rd_idx, TdPhi, TdGp, TdGc,
                   Ad, Bd, u_max, n_sub, hyst, thresholds, everett, ev_idx, shift, istate0, fstate0,
                   r, d_in, d_out, n_ref, n_fb, noise_idx, x_bound, u_bound,
                   x_out, u_out, ua_out, v_out, f_out, status, status_k)


@njit(cache=True, nogil=True)
def _pid_row(b, kp, ki, kd, tf, h, pf_on, ff_on, Af, Bf, Ag, Bg, Cg, Dg, b_nom, wn2_nom,
             ff_hyst, ff_everett, ff_istate0, ff_fstate0,
             Ad, Bd, u_max, n_sub, hyst, thresholds, everett, ev_idx, shift, istate0, fstate0,
             r, d_in, d_out, n_ref, n_fb, noise_idx, x_bound, u_bound,
             x_out, u_out, ua_out, v_out, f_out, status, status_k):
    nt = r.shape[0]
    ist = istate0[b].copy()
    fst = fstate0[b].copy()
    fist = ff_istate0.copy()
    ffst = ff_fstate0.copy()
    ev = everett[ev_idx[b]]
    sh = shift[b]
    j = noise_idx[b]
    um = u_max[b]
    # this row's views, taken once
    nfb, nrf = n_fb[j], n_ref[j]
    xo, uo, uao, vo, fo = x_out[b], u_out[b], ua_out[b], v_out[b], f_out[b]
    # plant: state and matrices in scalars (keep in sync with the plant of `_ladrc_row`)
    x0 = x1 = x2 = x3 = 0.0
    A = Ad[b]
    Bm = Bd[b]
    a00, a01, a02, a03 = A[0, 0], A[0, 1], A[0, 2], A[0, 3]
    a10, a11, a12, a13 = A[1, 0], A[1, 1], A[1, 2], A[1, 3]
    a20, a21, a22, a23 = A[2, 0], A[2, 1], A[2, 2], A[2, 3]
    a30, a31, a32, a33 = A[3, 0], A[3, 1], A[3, 2], A[3, 3]
    b00, b01, b10, b11 = Bm[0, 0], Bm[0, 1], Bm[1, 0], Bm[1, 1]
    b20, b21, b30, b31 = Bm[2, 0], Bm[2, 1], Bm[3, 0], Bm[3, 1]
    if hyst:
        w = -_hyst_solve(ist, fst, thresholds, ev, sh, 0.0)
        hout, hlo, hhi = identity_plus_level_bounds(ist, fst, thresholds)
    else:
        w = 0.0
        hout, hlo, hhi = 0.0, 0.0, 0.0
    # the feedforward's nominal inverse: the same register fast path
    if ff_hyst:
        fout, flo, fhi = identity_plus_level_bounds(fist, ffst, thresholds)
    else:
        fout, flo, fhi = 0.0, 0.0, 0.0
    integ = 0.0
    dterm = 0.0
    dprev = 0.0
    rprev = 0.0
    g0 = 0.0
    g1 = 0.0
    rd = 0.0
    rdd = 0.0
    a_f = tf[b] / (tf[b] + h)
    status[b] = 0
    status_k[b] = -1
    for k in range(nt):
        x = x2
        xo[k] = x
        vo[k] = x - w
        if not (abs(x) <= x_bound):
            status[b] = 1
            status_k[b] = k
            break
        ym = x + d_out[k] + nfb[k]
        rk = r[k] + nrf[k]
        uff = 0.0
        if pf_on[b]:
            # reference model: r_d, r_d' at (k+1)h from r_c(k) held over the sample
            # driven by the sample's midpoint value, extrapolated from r_c(k-1), r_c(k): the
            # states then follow the model driven by the interpolated reference (FOH) to O(h^2)
            rin = 1.5 * rk - 0.5 * rprev
            rd1 = Af[b, 0, 0] * rd + Af[b, 0, 1] * rdd + Bf[b, 0] * rin
            rdd1 = Af[b, 1, 0] * rd + Af[b, 1, 1] * rdd + Bf[b, 1] * rin
            if ff_on[b]:
                acc_mean = (rdd1 - rdd) / h
                xmid = 0.5 * (rd + rd1)
                if ff_hyst:
                    vd = xmid - fout
                    if not (vd >= flo and vd < fhi):
                        vd = inverse_identity_plus_preisach(fist, ffst, thresholds, ff_everett, xmid)
                        fout, flo, fhi = identity_plus_level_bounds(fist, ffst, thresholds)
                else:
                    vd = xmid
                fff = (acc_mean + wn2_nom[b] * vd) / b_nom[b]
                # inverse of the nominal elastic harmonic (biproper, stable): u_ff = G_e^-1 F_ff
                uff = Dg[b] * fff + Cg[b, 0] * g0 + Cg[b, 1] * g1
                g0n = Ag[b, 0, 0] * g0 + Ag[b, 0, 1] * g1 + Bg[b, 0] * fff
                g1 = Ag[b, 1, 0] * g0 + Ag[b, 1, 1] * g1 + Bg[b, 1] * fff
                g0 = g0n
            e = rd - ym
            dsig = e  # smooth reference: derivative on the error
            rd = rd1
            rdd = rdd1
        else:
            e = rk - ym
            dsig = -ym  # raw reference (steps, gaps): derivative on the measurement only
        rprev = rk
        if k > 0:
            dterm = a_f * dterm + kd[b] * (1.0 - a_f) * (dsig - dprev) / h
        dprev = dsig
        u = uff + kp[b] * e + integ + dterm
        if not (abs(u) <= u_bound):
            uo[k] = u
            status[b] = 2
            status_k[b] = k
            break
        ua = u
        sat = 0
        if ua > um:
            ua = um
            sat = 1
        elif ua < -um:
            ua = -um
            sat = -1
        # conditional integration: hold the integrator while e pushes deeper into saturation
        if not ((sat == 1 and e > 0.0) or (sat == -1 and e < 0.0)):
            integ += ki[b] * h * e
        uo[k] = u
        uao[k] = ua
        fo[k] = uff
        # exact ZOH over n_sub substeps, w held over each; the sums in the order of the matrix
        # product (xn = Bd[:, 0] u_in + Bd[:, 1] w + Ad xi). The solve is called only when
        # x - c - P leaves the current level (`identity_plus_level_bounds`); otherwise it
        # would return exactly that value and leave the memory alone
        u_in = ua + d_in[k]
        for _ in range(n_sub):
            n0 = b00 * u_in + b01 * w + a00 * x0 + a01 * x1 + a02 * x2 + a03 * x3
            n1 = b10 * u_in + b11 * w + a10 * x0 + a11 * x1 + a12 * x2 + a13 * x3
            n2 = b20 * u_in + b21 * w + a20 * x0 + a21 * x1 + a22 * x2 + a23 * x3
            n3 = b30 * u_in + b31 * w + a30 * x0 + a31 * x1 + a32 * x2 + a33 * x3
            x0, x1, x2, x3 = n0, n1, n2, n3
            if hyst:
                xs = x2 - sh
                vs = xs - hout
                if not (vs >= hlo and vs < hhi):
                    vs = inverse_identity_plus_preisach(ist, fst, thresholds, ev, xs)
                    hout, hlo, hhi = identity_plus_level_bounds(ist, fst, thresholds)
                w = x2 - (sh + vs)
            else:
                w = 0.0


@njit(cache=True, parallel=True)
def pid_batch(kp, ki, kd, tf, h, pf_on, ff_on, Af, Bf, Ag, Bg, Cg, Dg, b_nom, wn2_nom,
              ff_hyst, ff_everett, ff_istate0, ff_fstate0,
              Ad, Bd, u_max, n_sub, hyst, thresholds, everett, ev_idx, shift, istate0, fstate0,
              r, d_in, d_out, n_ref, n_fb, noise_idx, x_bound, u_bound,
              x_out, u_out, ua_out, v_out, f_out, status, status_k):
    """PID (optionally with nominal-model inversion feedforward) in closed loop, per row ``b``.

    Controller rows: ``kp, ki, kd, tf, pf_on, ff_on (B,)``; reference model (rows with ``pf_on``)
    ``Af (B,2,2)``, ``Bf (B,2)`` (exact ZOH of ``wf^2/(s+wf)^2``, states ``[r_d, r_d']``); the
    feedforward (rows with ``ff_on``) uses the nominal model ``b_nom, wn2_nom (B,)`` and the
    discrete inverse elastic harmonic ``Ag (B,2,2), Bg (B,2), Cg (B,2), Dg (B,)`` (identity rows:
    ``Dg = 1``, the rest 0);
    ``ff_hyst`` whether the feedforward inverts the nominal Preisach operator (``ff_everett
    (N+1,N+1)`` unscaled, states ``ff_istate0/ff_fstate0 (N+2,)/(N+1,)``, thresholds shared with the
    plant). ``f_out`` records the feedforward ``u_ff``. Other arguments as :func:`ladrc_batch`.
    """
    for b in prange(kp.shape[0]):
        _pid_row(b, kp, ki, kd, tf, h, pf_on, ff_on, Af, Bf, Ag, Bg, Cg, Dg, b_nom, wn2_nom,
                 ff_hyst, ff_everett, ff_istate0, ff_fstate0,
                 Ad, Bd, u_max, n_sub, hyst, thresholds, everett, ev_idx, shift, istate0, fstate0,
                 r, d_in, d_out, n_ref, n_fb, noise_idx, x_bound, u_bound,
                 x_out, u_out, ua_out, v_out, f_out, status, status_k)


@njit(cache=True)
def pid_serial(kp, ki, kd, tf, h, pf_on, ff_on, Af, Bf, Ag, Bg, Cg, Dg, b_nom, wn2_nom,
               ff_hyst, ff_everett, ff_istate0, ff_fstate0,
               Ad, Bd, u_max, n_sub, hyst, thresholds, everett, ev_idx, shift, istate0, fstate0,
               r, d_in, d_out, n_ref, n_fb, noise_idx, x_bound, u_bound,
               x_out, u_out, ua_out, v_out, f_out, status, status_k):
    """:func:`pid_batch` without threads."""
    for b in range(kp.shape[0]):
        _pid_row(b, kp, ki, kd, tf, h, pf_on, ff_on, Af, Bf, Ag, Bg, Cg, Dg, b_nom, wn2_nom,
                 ff_hyst, ff_everett, ff_istate0, ff_fstate0,
                 Ad, Bd, u_max, n_sub, hyst, thresholds, everett, ev_idx, shift, istate0, fstate0,
                 r, d_in, d_out, n_ref, n_fb, noise_idx, x_bound, u_bound,
                 x_out, u_out, ua_out, v_out, f_out, status, status_k)
