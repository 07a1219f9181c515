"""Compiled (numba) closed-loop kernel: a plant model and a discrete controller, rows in parallel.

No validation here: :mod:`sim.closed_loop` builds and checks every array. One call runs ``G``
independent rows (``prange`` in :func:`closed_loop_batch`, a plain loop in
:func:`closed_loop_serial`); each row has its own controller, plant, hysteresis tables and noise,
and is computed in the same order as alone, so batch rows equal one-by-one runs bit for bit.
Both entry points release the GIL (``nogil``): threads of one process run them in parallel.

Parameters come in three numpy structured arrays (records, one per row) and a few flat arrays:

``ladrc`` (:func:`ladrc_dtype`), ``pid`` (:func:`pid_dtype`), ``plant`` (:func:`plant_dtype`)
    The state sizes are the shapes of nested arrays: ``m = n + 1`` of the LADRC, ``ns`` of the
    plant. They are compile-time constants, so the loops over states unroll and each
    ``(m, ns, plant kind)`` gets its own compiled specialization; rows of one call share them.
    A call of PID rows passes a one-row ``ladrc`` record of ``m = 1`` (no LADRC has it): the
    controller kind is a compile-time constant too, and the other controller's code is removed.
    The plant kind is the number of inputs of the linear part (``Bd`` has 1 column for an LTI
    model, 2 for the quasilinear piezo: the control and the hysteresis input ``w``).
``rowinfo (G, 2)`` int64
    Output row and noise row of each row.
``htab (L,)`` float64
    The rows' hysteresis tables, concatenated; the records hold offsets into it.
``istate (G, 2, W)`` int64, ``fstate (G, 2, W)`` float64
    Hysteresis memory of each row, advanced in place: slot 0 the plant's (Preisach stacks, or
    the play states of a Prandtl-Ishlinskii operator in ``fstate``), slot 1 the inverse
    feedforward's nominal Preisach operator (PID rows).
``dbuf (G, D)`` float64
    Input delay line of each row (length ``delay``; zero input before the start).
``sig (3, T)``
    Reference, input disturbance, output disturbance. ``noise (S, 2, T)``: reference and
    feedback noise rows. ``rd (Q, T, n)``: reference-derivative tables of the LADRC feedforward.
``bounds (2,)``
    Divergence bounds on ``|x|`` and ``|u|``.
``out (5, B, T)``
    Written: ``x`` (plant output at ``k h``), ``u`` (controller output), ``u_a`` (applied,
    saturated), ``v`` (plant internal input, below) and ``aux`` (LADRC: ``z_{n+1}``; PID:
    ``u_ff``). ``status (B, 2)``: code and sample index (``-1`` when none).

One sample ``k`` (the loop is written once for every controller and plant kind)
-------------------------------------------------------------------------------
1. Plant output ``x(k)``: the piezo's position ``xi[2]``; an LTI model's ``C xi + D v(k-1)``
   (sampled before the new input is applied, so a direct feedthrough sees the held input).
2. Controller on ``y_m = x + d_out + n_fb`` and ``r_c = r + n_ref``; ``u_a = clip(u, u_lo, u_hi)``.
3. Plant over ``[kh, (k+1)h)``, exact zero-order hold of the linear part
   ``xi <- Bd[:, 0] u_lin + Bd[:, 1] w + Ad xi`` (the sums in this order):

   * quasilinear piezo: ``u_lin = u_a + d_in`` held over the sample; ``w = x - v = s P[v - c]``
     held over each of ``n_sub`` substeps and updated after it by the exact solve
     ``v = c + (I + s P)^{-1}[x - c]`` (:func:`sim.hysteresis._kernels.inverse_identity_plus_preisach`,
     Everett table already scaled by ``s``), called only when ``x - c - P`` leaves the current
     level (:func:`sim.hysteresis._kernels.identity_plus_level_bounds`: same result). ``v(k)``
     is the elongation at ``k h``.
   * LTI (Hammerstein): ``u_d = u_a(k - delay)`` from the delay line, ``u_in = u_d + d_in``,
     ``v(k) = H[u_in]`` (none: ``u_in``; Preisach ``s P[u_in - c]``, updated only when
     ``u_in - c`` leaves the current level; Prandtl-Ishlinskii ``a0 (u_in - c) + sum_i s w_i
     p_i[u_in - c]``), held over the sample: ``u_lin = v(k)``.

Status codes: 0 ok; 1 position non-finite or beyond the bound; 2 control non-finite or beyond
the bound; 3 controller state non-finite. A diverging row stops at that sample; the others run on.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .hysteresis._kernels import (
    _play,
    identity_plus_level_bounds,
    inverse_identity_plus_preisach,
    preisach_update,
)

__all__ = ["closed_loop_batch", "closed_loop_serial", "ladrc_dtype", "pid_dtype", "plant_dtype",
           "HYST_NONE", "HYST_PREISACH", "HYST_PI", "STATUS_SIGNALS"]

#: the plant's input hysteresis (LTI) or whether the piezo has its Preisach operator
HYST_NONE, HYST_PREISACH, HYST_PI = 0, 1, 2

STATUS_SIGNALS = {1: "position y", 2: "control u", 3: "controller state"}

_I8, _F8 = np.int64, np.float64


def ladrc_dtype(m: int) -> np.dtype:
    """Record of one LADRC row with ``m = n + 1`` observer states (``m = 1``: the PID calls' dummy).

    ``Phi (m, m)``, ``Gamma, H, Lc (m,)`` the current estimator, ``K (n,)`` the gains (one
    entry for the dummy), ``b0``, ``p_meas`` (P term on the measurement), ``ff_mode`` (0 none,
    1 derivative table ``rd[rd_idx]``, 2 tracking differentiator ``Td*``), ``Cff (m,)`` the
    coefficients of ``r, r', ..., r^(n)`` in ``b0 u``.
    """
    return np.dtype([("b0", _F8), ("p_meas", _I8), ("ff_mode", _I8), ("rd_idx", _I8),
                     ("Phi", _F8, (m, m)), ("Gamma", _F8, (m,)), ("H", _F8, (m,)),
                     ("Lc", _F8, (m,)), ("K", _F8, (max(m - 1, 1),)), ("Cff", _F8, (m,)),
                     ("TdPhi", _F8, (m, m)), ("TdGp", _F8, (m,)), ("TdGc", _F8, (m,))],
                    align=True)


def pid_dtype() -> np.dtype:
    """Record of one PID row (:class:`sim.controllers.PIDController`, optionally inverse feedforward).

    ``kp, ki, kd, tf, h``; reference prefilter ``pf_on``, ``Af (2, 2), Bf (2,)`` (exact ZOH of
    ``wf^2/(s+wf)^2``, states ``[r_d, r_d']``); feedforward ``ff_on`` with the nominal model
    ``b_nom, wn2`` and the inverse elastic harmonic ``Ag (2, 2), Bg, Cg (2,), Dg`` (identity:
    ``Dg = 1``, the rest 0); ``ff_hyst`` whether it inverts a nominal Preisach operator (tables
    at ``ff_thr_off``/``ff_ev_off`` in ``htab``, ``ff_n`` thresholds, memory in slot 1).
    """
    return np.dtype([("kp", _F8), ("ki", _F8), ("kd", _F8), ("tf", _F8), ("h", _F8),
                     ("pf_on", _I8), ("ff_on", _I8), ("ff_hyst", _I8), ("ff_thr_off", _I8),
                     ("ff_n", _I8), ("ff_ev_off", _I8), ("b_nom", _F8), ("wn2", _F8),
                     ("Af", _F8, (2, 2)), ("Bf", _F8, (2,)), ("Ag", _F8, (2, 2)), ("Bg", _F8, (2,)),
                     ("Cg", _F8, (2,)), ("Dg", _F8)], align=True)


def plant_dtype(ns: int, n_inputs: int) -> np.dtype:
    """Record of one plant row: ``ns`` states, ``n_inputs`` inputs of the linear part (1 LTI, 2 piezo).

    ``Ad (ns, ns), Bd (ns, n_inputs)`` the exact ZOH over a substep, ``C (ns,), D`` the output
    (LTI), ``n_sub`` substeps (piezo), ``u_lo, u_hi`` the amplifier limits, ``delay`` samples
    (LTI), ``hyst`` (``HYST_*``) with ``n_hyst`` thresholds (Preisach) or plays (PI) at
    ``thr_off`` (thresholds, or play radii) and ``ev_off`` (the scaled Everett table, or the
    scaled play weights) in ``htab``, input shift ``shift`` and the PI's linear weight ``a0``.
    """
    return np.dtype([("n_sub", _I8), ("delay", _I8), ("hyst", _I8), ("n_hyst", _I8),
                     ("thr_off", _I8), ("ev_off", _I8), ("u_lo", _F8), ("u_hi", _F8),
                     ("shift", _F8), ("a0", _F8), ("D", _F8), ("Ad", _F8, (ns, ns)),
                     ("Bd", _F8, (ns, n_inputs)), ("C", _F8, (ns,))], align=True)


@njit(cache=True, nogil=True, error_model="numpy")
def _row(g, ladrc, pid, plant, rowinfo, htab, istate, fstate, dbuf, sig, noise, rd, bounds,
         out, status):
    b = rowinfo[g, 0]
    j = rowinfo[g, 1]
    r, d_in, d_out = sig[0], sig[1], sig[2]
    nrf, nfb = noise[j, 0], noise[j, 1]
    nt = r.shape[0]
    x_bound, u_bound = bounds[0], bounds[1]
    xo, uo, uao, vo, fo = out[0, b], out[1, b], out[2, b], out[3, b], out[4, b]

    # ---- controller (the kind is a compile-time constant: m == 1 only in PID calls)
    m = ladrc[0].Phi.shape[0]
    is_ladrc = m > 1
    lc = ladrc[g] if is_ladrc else ladrc[0]
    Ph, Ga, Hr, Lr, Kr, Cr = lc.Phi, lc.Gamma, lc.H, lc.Lc, lc.K, lc.Cff
    TPh, TGp, TGc = lc.TdPhi, lc.TdGp, lc.TdGc
    n = m - 1
    b0r = lc.b0
    pm = lc.p_meas
    mode = lc.ff_mode
    qd = lc.rd_idx
    z = np.zeros(m)
    q = np.zeros(m)
    rdv = np.zeros(m)
    xt = np.zeros(m)
    xtn = np.zeros(m)
    uprev = 0.0
    pc = pid[0] if is_ladrc else pid[g]
    kp, ki, kd, h = pc.kp, pc.ki, pc.kd, pc.h
    pf_on, ff_on, ff_hyst = pc.pf_on, pc.ff_on, pc.ff_hyst
    Af, Bf, Ag, Bg, Cg, Dg = pc.Af, pc.Bf, pc.Ag, pc.Bg, pc.Cg, pc.Dg
    b_nom, wn2 = pc.b_nom, pc.wn2
    a_f = pc.tf / (pc.tf + h)
    nf = pc.ff_n
    fthr = htab[pc.ff_thr_off:pc.ff_thr_off + nf]
    fev = htab[pc.ff_ev_off:pc.ff_ev_off + (nf + 1) * (nf + 1)].reshape((nf + 1, nf + 1))
    fist, ffst = istate[g, 1], fstate[g, 1]
    fout, flo, fhi = 0.0, 0.0, 0.0
    if not is_ladrc and ff_hyst:
        fout, flo, fhi = identity_plus_level_bounds(fist, ffst, fthr)
    integ = 0.0
    dterm = 0.0
    dprev = 0.0
    rprev = 0.0
    g0 = 0.0
    g1 = 0.0
    rdf = 0.0
    rddf = 0.0

    # ---- plant (its kind is a compile-time constant: the inputs of the linear part)
    p = plant[g]
    Ad, Bd, Cp = p.Ad, p.Bd, p.C
    ns = Ad.shape[0]
    piezo = Bd.shape[1] == 2
    n_sub, dl, hk, nh = p.n_sub, p.delay, p.hyst, p.n_hyst
    ulo, uhi, sh, a0, Dp = p.u_lo, p.u_hi, p.shift, p.a0, p.D
    thr = htab[p.thr_off:p.thr_off + nh]
    pw = htab[p.ev_off:p.ev_off + nh]  # PI: the scaled play weights
    if hk == HYST_PREISACH:
        ev = htab[p.ev_off:p.ev_off + (nh + 1) * (nh + 1)].reshape((nh + 1, nh + 1))
    else:
        ev = htab[0:1].reshape((1, 1))
    ist, fst = istate[g, 0], fstate[g, 0]
    dlb = dbuf[g]
    xi = np.zeros(ns)
    xn = np.zeros(ns)
    w = 0.0  # piezo: the hysteresis input x - v, held over a substep
    vprev = 0.0  # LTI: the input held over the last sample
    bi = 0  # delay line position
    hout, hlo, hhi = 0.0, 0.0, 0.0
    if hk == HYST_PREISACH:
        if piezo:
            w = -(sh + inverse_identity_plus_preisach(ist, fst, thr, ev, 0.0 - sh))
        hout, hlo, hhi = identity_plus_level_bounds(ist, fst, thr)

    status[b, 0] = 0
    status[b, 1] = -1
    for k in range(nt):
        if piezo:
            x = xi[2]
        else:
            x = Dp * vprev
            for a in range(ns):
                x += Cp[a] * xi[a]
        xo[k] = x
        if not (abs(x) <= x_bound):
            status[b, 0] = 1
            status[b, 1] = k
            break
        ym = x + d_out[k] + nfb[k]
        rk = r[k] + nrf[k]
        e = 0.0
        if is_ladrc:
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
                        rdv[a] = rd[qd, k, a - 1]
                else:
                    # tracking differentiator on the reference the controller sees (causal, FOH)
                    for a in range(m):
                        acc = TGp[a] * rprev + TGc[a] * rk
                        for c in range(m):
                            acc += TPh[a, c] * xt[c]
                        xtn[a] = acc
                    for a in range(m):
                        xt[a] = xtn[a]
                        rdv[a] = xtn[a]
                    rprev = rk
                # u0 = k1 (r - z1) + sum_{i>=2} (c_{i-1} r^(i-1) - k_i z_i) + c_n r^(n)
                for a in range(1, n):
                    u0 += Cr[a] * rdv[a] - Kr[a] * z[a]
                u0 += Cr[n] * rdv[n]
            u = (u0 - z[n]) / b0r
            if not math.isfinite(z[n]) or not math.isfinite(z[0]):
                status[b, 0] = 3
                status[b, 1] = k
                break
            aux = z[n]
        else:
            uff = 0.0
            if pf_on:
                # reference model: r_d, r_d' at (k+1)h, driven by the sample's midpoint value
                # extrapolated from r_c(k-1), r_c(k): the states then follow the model driven
                # by the interpolated reference (FOH) to O(h^2)
                rin = 1.5 * rk - 0.5 * rprev
                rd1 = Af[0, 0] * rdf + Af[0, 1] * rddf + Bf[0] * rin
                rdd1 = Af[1, 0] * rdf + Af[1, 1] * rddf + Bf[1] * rin
                if ff_on:
                    acc_mean = (rdd1 - rddf) / h
                    xmid = 0.5 * (rdf + rd1)
                    if ff_hyst:
                        vd = xmid - fout
                        if not (vd >= flo and vd < fhi):
                            vd = inverse_identity_plus_preisach(fist, ffst, fthr, fev, xmid)
                            fout, flo, fhi = identity_plus_level_bounds(fist, ffst, fthr)
                    else:
                        vd = xmid
                    fff = (acc_mean + wn2 * vd) / b_nom
                    # inverse of the nominal elastic harmonic (biproper, stable): u_ff = G_e^-1 F_ff
                    uff = Dg * fff + Cg[0] * g0 + Cg[1] * g1
                    g0n = Ag[0, 0] * g0 + Ag[0, 1] * g1 + Bg[0] * fff
                    g1 = Ag[1, 0] * g0 + Ag[1, 1] * g1 + Bg[1] * fff
                    g0 = g0n
                e = rdf - ym
                dsig = e  # smooth reference: derivative on the error
                rdf = rd1
                rddf = rdd1
            else:
                e = rk - ym
                dsig = -ym  # raw reference (steps, gaps): derivative on the measurement only
            rprev = rk
            if k > 0:
                dterm = a_f * dterm + kd * (1.0 - a_f) * (dsig - dprev) / h
            dprev = dsig
            u = uff + kp * e + integ + dterm
            aux = uff
        if not (abs(u) <= u_bound):
            uo[k] = u
            status[b, 0] = 2
            status[b, 1] = k
            break
        ua = u
        sat = 0
        if ua > uhi:
            ua = uhi
            sat = 1
        elif ua < ulo:
            ua = ulo
            sat = -1
        if is_ladrc:
            uprev = ua
        elif not ((sat == 1 and e > 0.0) or (sat == -1 and e < 0.0)):
            # conditional integration: hold the integrator while e pushes deeper into saturation
            integ += ki * h * e
        uo[k] = u
        uao[k] = ua
        fo[k] = aux

        # ---- the plant over the sample
        if piezo:
            vk = x - w
            u_lin = ua + d_in[k]
            reps = n_sub
        else:
            if dl > 0:
                ud = dlb[bi]
                dlb[bi] = ua
                bi += 1
                if bi == dl:
                    bi = 0
            else:
                ud = ua
            u_in = ud + d_in[k]
            if hk == HYST_PREISACH:
                us = u_in - sh
                if not (us >= hlo and us < hhi):
                    hout = preisach_update(ist, fst, thr, ev, us)
                    _, hlo, hhi = identity_plus_level_bounds(ist, fst, thr)
                u_lin = hout
            elif hk == HYST_PI:
                us = u_in - sh
                u_lin = a0 * us
                for a in range(nh):
                    pa = _play(fst[a], thr[a], us)
                    fst[a] = pa
                    u_lin += pw[a] * pa
            else:
                u_lin = u_in
            vk = u_lin
            vprev = u_lin
            reps = 1
        for _ in range(reps):
            # exact ZOH: the sums in the order of the matrix product Bd [u_lin, w] + Ad xi
            for a in range(ns):
                acc = Bd[a, 0] * u_lin
                if piezo:
                    acc += Bd[a, 1] * w
                for c in range(ns):
                    acc += Ad[a, c] * xi[c]
                xn[a] = acc
            for a in range(ns):
                xi[a] = xn[a]
            if piezo and hk == HYST_PREISACH:
                # w = x - v with v = c + (I + s P)^-1 [x - c]; the solve only off the level
                xs = xi[2] - sh
                vs = xs - hout
                if not (vs >= hlo and vs < hhi):
                    vs = inverse_identity_plus_preisach(ist, fst, thr, ev, xs)
                    hout, hlo, hhi = identity_plus_level_bounds(ist, fst, thr)
                w = xi[2] - (sh + vs)
        vo[k] = vk


@njit(cache=True, nogil=True, parallel=True)
def closed_loop_batch(ladrc, pid, plant, rowinfo, htab, istate, fstate, dbuf, sig, noise, rd,
                      bounds, out, status):
    """Every row of the call, in parallel (``prange`` over rows); arguments in the module docstring."""
    for g in prange(plant.shape[0]):
        _row(g, ladrc, pid, plant, rowinfo, htab, istate, fstate, dbuf, sig, noise, rd, bounds,
             out, status)


@njit(cache=True, nogil=True)
def closed_loop_serial(ladrc, pid, plant, rowinfo, htab, istate, fstate, dbuf, sig, noise, rd,
                       bounds, out, status):
    """:func:`closed_loop_batch` on the calling thread (one row, or one core per thread)."""
    for g in range(plant.shape[0]):
        _row(g, ladrc, pid, plant, rowinfo, htab, istate, fstate, dbuf, sig, noise, rd, bounds,
             out, status)
