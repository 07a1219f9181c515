"""Compiled (numba) replays of a :class:`~adrc_design.export.fixed.FixedPointPlan` for the
word-length study: the bit-exact integer update, the same update in double precision, and a
linear state-space filter.

The operation list of a plan is encoded as flat arrays (:func:`encode`): slot of every signal,
per operation its target, kind (0 sum, 1 clamp) and term range; per term its source slot,
kind (0 plain, 1 product), sign, coefficient word, coefficient value and shift. The integer
products are formed exactly in 128 bits from 32-bit limbs (numba has no 128-bit integer), with
the rounding of :func:`adrc_design.export.fixed.mul_round`; tests compare this replay with the
pure-Python model word for word.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["encode", "replay_fixed", "replay_float", "lti_filter", "mulr"]


def encode(plan, coefficient_values: str = "quantized"):
    """Flat arrays of a plan's update (see the module docstring).

    Parameters
    ----------
    plan : FixedPointPlan
    coefficient_values : {"quantized", "designed"} or mapping of str to float
        Coefficient values used by :func:`replay_float`: the plan's words, the designed
        values, or a value for every coefficient the update multiplies by.

    Returns
    -------
    dict of str to ndarray or int
    """
    if not isinstance(coefficient_values, str):
        missing = {t.coef for a in plan.step for t in a.terms if t.coef is not None} - set(
            coefficient_values)
        if missing:
            raise ValueError(f"coefficient values missing for {sorted(missing)}")
    elif coefficient_values not in ("quantized", "designed"):
        raise ValueError(f"coefficient_values must be 'quantized', 'designed' or a mapping, "
                         f"got {coefficient_values!r}")
    sigs = plan.signals()
    slot = {s: i for i, s in enumerate(sigs)}
    op_target, op_kind, op_start, op_end = [], [], [], []
    t_src, t_kind, t_sign, t_q, t_val, t_shift = [], [], [], [], [], []
    for a in plan.step:
        op_target.append(slot[a.target])
        op_kind.append(1 if a.clamp is not None else 0)
        op_start.append(len(t_src))
        for t in a.terms:
            t_src.append(slot[t.src])
            if t.coef is None:
                t_kind.append(0)
                t_sign.append(t.sign)
                t_q.append(0)
                t_val.append(0.0)
                t_shift.append(0)
            else:
                c = plan.coefficients[t.coef]
                t_kind.append(1)
                t_sign.append(1)
                t_q.append(c.q)
                t_val.append(c.quantized if coefficient_values == "quantized" else
                             c.value if coefficient_values == "designed" else
                             float(coefficient_values[t.coef]))
                t_shift.append(t.shift)
        op_end.append(len(t_src))
    lo, hi = plan.u_limits
    lof, hif = plan.u_limits_float
    N = plan.n_states
    i64 = np.int64
    return {
        "op_target": np.array(op_target, i64), "op_kind": np.array(op_kind, i64),
        "op_start": np.array(op_start, i64), "op_end": np.array(op_end, i64),
        "t_src": np.array(t_src, i64), "t_kind": np.array(t_kind, i64),
        "t_sign": np.array(t_sign, i64), "t_q": np.array(t_q, i64),
        "t_val": np.array(t_val, np.float64), "t_shift": np.array(t_shift, i64),
        "n_slots": len(sigs), "slot_r": slot["r"], "slot_y": slot["y"], "slot_u": slot["u"],
        "x_slots": np.array([slot[f"x{i}"] for i in range(1, N + 1)], i64),
        "wmax": (1 << (plan.word_bits - 1)) - 1,
        "frac_in": plan.formats["position"].frac, "frac_u": plan.formats["u"].frac,
        "has_lo": lo is not None, "has_hi": hi is not None,
        "lo_q": 0 if lo is None else lo, "hi_q": 0 if hi is None else hi,
        "lo_f": 0.0 if lof is None else lof, "hi_f": 0.0 if hif is None else hif,
    }


@njit(cache=True)
def mulr(a, b, s, wmax):
    """``saturate(round(a * b / 2**s))`` half away from zero (``s < 0``: left shift), exact."""
    neg = (a < 0) != (b < 0)
    ua = np.uint64(-a) if a < 0 else np.uint64(a)
    ub = np.uint64(-b) if b < 0 else np.uint64(b)
    uw = np.uint64(wmax)
    m32 = np.uint64(0xFFFFFFFF)
    s32 = np.uint64(32)
    a0 = ua & m32
    a1 = ua >> s32
    b0 = ub & m32
    b1 = ub >> s32
    p00 = a0 * b0
    p01 = a0 * b1
    p10 = a1 * b0
    p11 = a1 * b1
    mid = (p00 >> s32) + (p01 & m32) + (p10 & m32)
    lo = (mid << s32) | (p00 & m32)
    hi = p11 + (p01 >> s32) + (p10 >> s32) + (mid >> s32)
    zero = np.uint64(0)
    one = np.uint64(1)
    if s > 0:
        if s > 128:
            hi = zero
            lo = zero
        else:
            t = s - 1
            if t >= 64:
                lo = hi >> np.uint64(t - 64)
                hi = zero
            elif t > 0:
                lo = (lo >> np.uint64(t)) | (hi << np.uint64(64 - t))
                hi = hi >> np.uint64(t)
            lo = lo + one
            if lo == zero:
                hi = hi + one
            lo = (lo >> one) | (hi << np.uint64(63))
            hi = hi >> one
    elif s < 0 and (hi != zero or lo != zero):
        t = -s
        if hi != zero or t >= 64 or lo > (uw >> np.uint64(t)):
            hi = zero
            lo = uw
        else:
            lo = lo << np.uint64(t)
    if hi != zero or lo > uw:
        lo = uw
    r = np.int64(lo)
    return -r if neg else r


@njit(cache=True)
def _sat_add(a, b, wmax):
    if b > 0 and a > wmax - b:
        return wmax
    if b < 0 and a < -wmax - b:
        return -wmax
    return a + b


@njit(cache=True)
def _from_double(x, frac, wmax):
    # round(ldexp(x, frac)) half away from zero, saturated, NaN -> 0 (as the generated C)
    if x != x:
        return np.int64(0)
    v = math.ldexp(x, frac)
    if abs(v) >= 4503599627370496.0:  # 2**52: already an integer (or inf)
        t = v
    else:
        t = math.trunc(v)  # v - t is exact below 2**52
        if abs(v - t) >= 0.5:
            t = t + 1.0 if v > 0 else t - 1.0
    wd = float(wmax)
    if t >= wd:
        return np.int64(wmax)
    if t <= -wd:
        return np.int64(-wmax)
    return np.int64(t)


@njit(cache=True)
def replay_fixed(op_target, op_kind, op_start, op_end, t_src, t_kind, t_sign, t_q, t_shift,
                 n_slots, slot_r, slot_y, slot_u, wmax, frac_in, has_lo, has_hi, lo_q, hi_q,
                 r, y, u_out):
    """Integer update from zero state on the doubles ``r``, ``y``; applied words into ``u_out``."""
    s = np.zeros(n_slots, dtype=np.int64)
    for k in range(r.shape[0]):
        s[slot_r] = _from_double(r[k], frac_in, wmax)
        s[slot_y] = _from_double(y[k], frac_in, wmax)
        for o in range(op_target.shape[0]):
            if op_kind[o] == 1:
                v = s[t_src[op_start[o]]]
                if has_hi and v > hi_q:
                    v = hi_q
                if has_lo and v < lo_q:
                    v = lo_q
                s[op_target[o]] = v
                continue
            acc = np.int64(0)
            for j in range(op_start[o], op_end[o]):
                if t_kind[j] == 0:
                    val = s[t_src[j]] if t_sign[j] > 0 else -s[t_src[j]]
                else:
                    val = mulr(t_q[j], s[t_src[j]], t_shift[j], wmax)
                acc = val if j == op_start[o] else _sat_add(acc, val, wmax)
            s[op_target[o]] = acc
        u_out[k] = s[slot_u]


@njit(cache=True)
def replay_float(op_target, op_kind, op_start, op_end, t_src, t_kind, t_sign, t_val,
                 n_slots, slot_r, slot_y, slot_u, has_lo, has_hi, lo_f, hi_f, r, y, u_out,
                 max_abs):
    """The same update in double precision (no rounding but the double's); ``max_abs[slot]``
    collects the largest magnitude of every signal and, for the target of a sum, of its terms
    and partial sums."""
    s = np.zeros(n_slots)
    for k in range(r.shape[0]):
        s[slot_r] = r[k]
        s[slot_y] = y[k]
        for o in range(op_target.shape[0]):
            if op_kind[o] == 1:
                v = s[t_src[op_start[o]]]
                if has_hi and v > hi_f:
                    v = hi_f
                if has_lo and v < lo_f:
                    v = lo_f
                s[op_target[o]] = v
                continue
            acc = 0.0
            tgt = op_target[o]
            for j in range(op_start[o], op_end[o]):
                if t_kind[j] == 0:
                    val = s[t_src[j]] if t_sign[j] > 0 else -s[t_src[j]]
                else:
                    val = t_val[j] * s[t_src[j]]
                acc += val
                # the target's format must hold every term and partial sum, not only the result
                a = max(abs(val), abs(acc))
                if a > max_abs[tgt] or a != a:
                    max_abs[tgt] = a
            s[tgt] = acc
        for i in range(n_slots):
            a = abs(s[i])
            if a > max_abs[i] or a != a:
                max_abs[i] = a
        u_out[k] = s[slot_u]


@njit(cache=True)
def lti_filter(A, B, C, u, y_out):
    """``x+ = A x + B u``, ``y = C x`` from rest (scalar input and output)."""
    n = A.shape[0]
    x = np.zeros(n)
    xn = np.zeros(n)
    for k in range(u.shape[0]):
        acc = 0.0
        for i in range(n):
            acc += C[i] * x[i]
        y_out[k] = acc
        for i in range(n):
            a = B[i] * u[k]
            for j in range(n):
                a += A[i, j] * x[j]
            xn[i] = a
        for i in range(n):
            x[i] = xn[i]
