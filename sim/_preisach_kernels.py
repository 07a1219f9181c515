"""Compiled (numba ``@njit``) kernels of the discrete Preisach operator.

The public, validated API lives in :mod:`sim.preisach`; this module holds the compiled kernels and
is the documented interface for other ``@njit`` code (the closed-loop simulation kernels) that
needs the hysteresis per sample on ONE trajectory. Nothing here validates its input: callers must
pass finite floats and arrays of the documented shapes and dtypes (the public API does).

Model
-----
A Preisach operator on a grid of ``N`` strictly increasing thresholds ``t[0] < ... < t[N-1]``
(Mayergoyz 1991; Brokate & Sprekels 1996). Relay ``(i, j)``, ``i >= j``, has switch-up threshold
``alpha = t[i]`` and switch-down threshold ``beta = t[j]`` and weight ``w[i, j] >= 0``; the output
is ``P[u] = sum_ij w[i, j] R_ij[u]`` with ``R_ij`` in ``{-1, +1}``.

Threshold convention (exact, shared with :mod:`sim.hysteresis_reference`): a relay switches UP
when ``u >= alpha`` and DOWN when ``u < beta``; otherwise it keeps its value. A diagonal relay
(``alpha == beta``) is therefore the step ``+1 if u >= t else -1``. Equivalently, the relays only
see the input's *level* ``q(u) = #{m : t[m] <= u}`` in ``0..N`` (:func:`locate_level`):
relay ``(i, j)`` goes up when ``q >= i + 1`` and down when ``q <= j``. An input equal to a
threshold belongs to the level above it. Below ``t[0]`` every relay is down (output ``-W``), at or
above ``t[N-1]`` every relay is up (``+W``), ``W = sum w``.

Kernel: memory sequence with the Everett function (chosen over the play representation from the
speed figures of design notes section 6, and because it is exact on the integer levels).
``everett[M, m]`` (``0 <= m < M <= N``) is the total weight of the relays with
``m <= j < i + 1 <= M``, i.e. the relays switched up by rising from level ``m`` to ``M`` after all
relays with ``beta`` at or above ``t[m]`` were down; ``everett[M, m] = 0`` for ``M <= m``.
The memory is the alternating stack of dominant extrema (as levels)
``e_0 = 0 < e_2 < e_4 < ... <= ... < e_3 < e_1`` whose top ``e_k`` is the current level; odd
entries are maxima, even entries minima, and ``e_0 = 0`` stands for negative saturation. Output
after the stack ``e_0..e_i`` is ``y_0 = -W``, ``y_i = y_{i-1} + 2 everett[e_i, e_{i-1}]`` (``i``
odd) or ``y_{i-1} - 2 everett[e_{i-1}, e_i]`` (``i`` even). A new level replaces or pushes the top
and wipes out the pairs it passes (``>=`` a previous maximum, ``<=`` a previous minimum), so the
cost is O(1) amortized per sample plus the level search.

State arrays (one trajectory; batch code uses one row per trajectory)
--------------------------------------------------------------------
``istate`` : int64, shape ``(N + 2,)``
    ``istate[0] = k`` (index of the top of the stack, ``0 <= k <= N``);
    ``istate[1 + i] = e_i`` for ``i = 0..k`` (levels in ``0..N``; ``istate[1] = 0`` always).
    Entries above the top are scratch.
``fstate`` : float64, shape ``(N + 1,)``
    ``fstate[i] = y_i`` for ``i = 0..k``; the current output is ``fstate[k]`` and
    ``fstate[0] = -W``. Entries above the top are scratch.
Negative saturation is ``istate[0] = 0, istate[1] = 0, fstate[0] = -W``
(:func:`reset_negative_saturation`). The stack holds distinct levels of ``0..N``, so its
length never exceeds ``N + 1``.

Get both from a model: ``thresholds, everett, istate0, fstate0 = model.kernel_arrays(state)``
(:meth:`sim.preisach.PreisachModel.kernel_arrays`; the states are fresh copies), or use the rows
``state.istate[b]``, ``state.fstate[b]`` of a :class:`sim.preisach.PreisachState` in place.

Parameter arrays (shared by all trajectories, read-only)
-------------------------------------------------------
``thresholds`` : float64, shape ``(N,)``, strictly increasing, finite.
``everett`` : float64, shape ``(N + 1, N + 1)``, as above (``everett[N, 0] = W``).

Per-sample functions for other ``@njit`` code
---------------------------------------------
``y = preisach_update(istate, fstate, thresholds, everett, u)``
    Advance the state by input ``u`` and return the output ``P[u]``.
``y = preisach_output(istate, fstate)``
    Current output, no change.
``v = inverse_identity_plus_preisach(istate, fstate, thresholds, everett, x)``
    Solve ``x = v + P[v]`` for ``v`` on the current memory state (the input moves monotonically
    from its current level to ``v`` within the sample) and advance the state to ``v``. ``v + P[v]``
    is strictly increasing in ``v`` with upward jumps (``P`` is piecewise constant), so the
    solution is unique and found exactly by a monotone search over levels (``v = x - y(q)`` on
    the level ``q`` that contains it; no iteration tolerance is involved). When ``x`` falls
    inside a jump at threshold ``t[m]`` (no ``v`` solves it exactly), ``v = t[m]`` and the state
    is left on the side the input came from: rising, the relays with ``alpha = t[m]`` are NOT
    switched (level ``m``, the limit ``v -> t[m]`` from below); falling, the state is level
    ``m + 1``, which is also what the threshold convention gives for ``u = t[m]``. This makes ``v``
    a continuous function of ``x`` along any path; the residual ``v + P[v] - x`` is then at most
    the jump height.
``u = inverse_preisach_update(istate, fstate, thresholds, everett, y)``
    Inverse Preisach: the input that drives the output from the current state to ``y``; see the
    function docstring for the convention on unreachable targets.
``y = preisach_update_level(istate, fstate, everett, q)``
    Advance the state to level ``q`` (``0..N``) directly and return the output.
``reset_negative_saturation(istate, fstate, everett)``
    Put one trajectory into negative saturation.
``y = preisach_trial_output(istate, fstate, everett, q)``
    Output the operator would have if the input moved to level ``q`` now (no change).
``q = locate_level(thresholds, u, guess)``
    ``#{m : t[m] <= u}`` (exact comparisons against the stored thresholds).

Cost (measured on the 2-core development machine, 100 x 100 grid): a call of
``preisach_update`` / ``inverse_identity_plus_preisach`` from a compiled loop takes about 20 ns
when no relay switches (state is read from memory every call) plus ~20 ns per level crossed;
the whole-record kernels keep the stack top in registers and run at 2-13 ns per sample.

Batch kernels (``*_batch``: ``prange`` over trajectories; ``*_serial``: the same without threads,
for small workloads) serve the array API of :mod:`sim.preisach`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = [
    "locate_level",
    "reset_negative_saturation",
    "preisach_output",
    "preisach_trial_output",
    "preisach_update_level",
    "preisach_update",
    "inverse_identity_plus_preisach",
    "inverse_preisach_update",
    "level_input",
    "apply_batch",
    "apply_serial",
    "inverse_identity_plus_serial",
    "inverse_preisach_serial",
    "inverse_identity_plus_batch",
    "inverse_preisach_batch",
    "play_batch",
    "prandtl_ishlinskii_batch",
]


@njit(cache=True, nogil=True)
def locate_level(thresholds, u, guess):
    """Level ``#{m : thresholds[m] <= u}`` of input ``u`` (``guess`` = a likely answer, e.g. the
    current level; checked first, then its neighbours, then binary search)."""
    n = thresholds.shape[0]
    q = guess
    if q < 0:
        q = 0
    elif q > n:
        q = n
    # level q means t[q-1] <= u < t[q] (t[-1] = -inf, t[n] = +inf)
    lo_ok = q == 0 or thresholds[q - 1] <= u
    hi_ok = q == n or u < thresholds[q]
    if lo_ok and hi_ok:
        return q
    if lo_ok:
        # u >= t[q]: try the next level before a full search
        if q + 1 == n or u < thresholds[q + 1]:
            return q + 1
        lo = q + 2
        hi = n
    else:
        if q - 1 == 0 or thresholds[q - 2] <= u:
            return q - 1
        lo = 0
        hi = q - 2
    # invariant: answer in [lo, hi]; answer = first index m with u < t[m], or n
    while lo < hi:
        mid = (lo + hi) // 2
        if u < thresholds[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo


@njit(cache=True, nogil=True)
def reset_negative_saturation(istate, fstate, everett):
    """Set one trajectory's state to negative saturation (all relays down)."""
    n = everett.shape[0] - 1
    istate[0] = 0
    istate[1] = 0
    fstate[0] = -everett[n, 0]


@njit(cache=True, nogil=True)
def preisach_output(istate, fstate):
    """Current output of one trajectory (no change)."""
    return fstate[istate[0]]


@njit(cache=True, nogil=True)
def _target_slot(istate, q):
    """Stack index the new level ``q`` would occupy after wiping out (no change)."""
    k = istate[0]
    c = istate[1 + k]
    if q > c:
        # rising: the new maximum sits on an odd index
        j = k if (k % 2 == 1) else k + 1
        while j >= 3 and q >= istate[1 + j - 2]:
            j -= 2
    else:
        j = k if (k % 2 == 0) else k + 1
        while j >= 2 and q <= istate[1 + j - 2]:
            j -= 2
    return j


@njit(cache=True, nogil=True)
def preisach_trial_output(istate, fstate, everett, q):
    """Output if the input moved (monotonically) from its current level to level ``q`` now."""
    k = istate[0]
    c = istate[1 + k]
    if q == c:
        return fstate[k]
    j = _target_slot(istate, q)
    if j == 0:
        return fstate[0]
    prev = istate[1 + j - 1]
    if q > c:
        return fstate[j - 1] + 2.0 * everett[q, prev]
    return fstate[j - 1] - 2.0 * everett[prev, q]


@njit(cache=True, nogil=True)
def preisach_update_level(istate, fstate, everett, q):
    """Advance one trajectory to level ``q`` (``0..N``) and return the output."""
    k = istate[0]
    c = istate[1 + k]
    if q == c:
        return fstate[k]
    j = _target_slot(istate, q)
    istate[0] = j
    if j == 0:
        return fstate[0]
    prev = istate[1 + j - 1]
    istate[1 + j] = q
    if q > c:
        y = fstate[j - 1] + 2.0 * everett[q, prev]
    else:
        y = fstate[j - 1] - 2.0 * everett[prev, q]
    fstate[j] = y
    return y


@njit(cache=True, nogil=True)
def _commit(istate, fstate, j, q, y):
    # put level q with output y on slot j of the stack (j == 0 only for q == 0: the base)
    istate[0] = j
    if j > 0:
        istate[1 + j] = q
        fstate[j] = y


# The per-sample functions below are written out in one body each (no calls on the common
# path): numba adds reference counting around calls with array arguments, which cost several
# times the update itself in measurements here.


@njit(cache=True, nogil=True)
def preisach_update(istate, fstate, thresholds, everett, u):
    """Advance one trajectory by input ``u`` (finite float) and return ``P[u]``."""
    n = thresholds.shape[0]
    k = istate[0]
    c = istate[1 + k]
    q = c
    if q < n and thresholds[q] <= u:
        q += 1
        if q < n and thresholds[q] <= u:
            lo = q + 1
            hi = n
            while lo < hi:
                mid = (lo + hi) >> 1
                if u < thresholds[mid]:
                    hi = mid
                else:
                    lo = mid + 1
            q = lo
    elif q > 0 and thresholds[q - 1] > u:
        q -= 1
        if q > 0 and thresholds[q - 1] > u:
            lo = 0
            hi = q - 1
            while lo < hi:
                mid = (lo + hi) >> 1
                if u < thresholds[mid]:
                    hi = mid
                else:
                    lo = mid + 1
            q = lo
    else:
        return fstate[k]  # same level: no relay switches
    # stack entry e_i lives at istate[1 + i]
    if q > c:
        j = k if (k & 1) == 1 else k + 1
        while j >= 3 and q >= istate[j - 1]:
            j -= 2
        y = fstate[j - 1] + 2.0 * everett[q, istate[j]]
    else:
        j = k if (k & 1) == 0 else k + 1
        while j >= 2 and q <= istate[j - 1]:
            j -= 2
        if j == 0:
            istate[0] = 0
            return fstate[0]
        y = fstate[j - 1] - 2.0 * everett[istate[j], q]
    istate[0] = j
    istate[1 + j] = q
    fstate[j] = y
    return y


@njit(cache=True, nogil=True)
def inverse_identity_plus_preisach(istate, fstate, thresholds, everett, x):
    """Solve ``x = v + P[v]`` on the current memory state, advance the state to ``v``, return
    ``v`` (see the module docstring for the jump convention)."""
    n = thresholds.shape[0]
    k = istate[0]
    c = istate[1 + k]
    v = x - fstate[k]
    if c < n and v >= thresholds[c]:
        # rising: try levels c+1, c+2, ...; the slot j of the new maximum only moves down
        j = k if (k & 1) == 1 else k + 1
        q = c
        jp = j
        yp = fstate[k]
        while True:
            q += 1
            while j >= 3 and q >= istate[j - 1]:
                j -= 2
            yq = fstate[j - 1] + 2.0 * everett[q, istate[j]]
            vq = x - yq
            if vq < thresholds[q - 1]:
                # x inside the jump at t[q-1]: stop below it (relays at t[q-1] unswitched)
                if q - 1 > c:
                    _commit(istate, fstate, jp, q - 1, yp)
                return thresholds[q - 1]
            if q == n or vq < thresholds[q]:
                _commit(istate, fstate, j, q, yq)
                return vq
            jp = j
            yp = yq
    if c > 0 and v < thresholds[c - 1]:
        j = k if (k & 1) == 0 else k + 1
        q = c
        jp = j
        yp = fstate[k]
        while True:
            q -= 1
            while j >= 2 and q <= istate[j - 1]:
                j -= 2
            if j == 0:
                yq = fstate[0]
            else:
                yq = fstate[j - 1] - 2.0 * everett[istate[j], q]
            vq = x - yq
            if vq >= thresholds[q]:
                # x inside the jump at t[q]: v = t[q] is on level q + 1 (relays at t[q] stay up)
                if q + 1 < c:
                    _commit(istate, fstate, jp, q + 1, yp)
                return thresholds[q]
            if q == 0 or vq >= thresholds[q - 1]:
                _commit(istate, fstate, j, q, yq)
                return vq
            jp = j
            yp = yq
    return v  # stays on the current level: no relay switches


@njit(cache=True, nogil=True)
def level_input(thresholds, q):
    """Canonical input of level ``q``: the midpoint of ``[t[q-1], t[q])``; for the outer levels
    the first/last threshold moved out by half the neighbouring spacing (or by 1 if ``N == 1``)."""
    n = thresholds.shape[0]
    if n == 1:
        if q == 0:
            return thresholds[0] - 1.0
        return thresholds[0] + 1.0
    if q == 0:
        return thresholds[0] - 0.5 * (thresholds[1] - thresholds[0])
    if q == n:
        return thresholds[n - 1] + 0.5 * (thresholds[n - 1] - thresholds[n - 2])
    return 0.5 * (thresholds[q - 1] + thresholds[q])


@njit(cache=True, nogil=True)
def inverse_preisach_update(istate, fstate, thresholds, everett, y):
    """Inverse Preisach operator, one sample: return an input ``u`` that drives the output from
    the current state towards ``y`` and advance the state to ``u``.

    ``u`` is the canonical input (:func:`level_input`) of the level nearest to the current one
    whose output reaches ``y``: rising (``y`` above the current output) the lowest level with
    output ``>= y``, falling the highest level with output ``<= y``, unchanged if ``y`` equals
    the current output. For a reachable ``y`` (an output the operator can take from this state)
    ``P[u] == y`` exactly; otherwise ``P[u]`` is the first attainable output beyond ``y``.
    Targets beyond ``[-W, W]`` end at saturation (the public API rejects them)."""
    n = thresholds.shape[0]
    k = istate[0]
    c = istate[1 + k]
    y0 = fstate[k]
    if y > y0 and c < n:
        j = k if (k & 1) == 1 else k + 1
        q = c
        while True:
            q += 1
            while j >= 3 and q >= istate[j - 1]:
                j -= 2
            yq = fstate[j - 1] + 2.0 * everett[q, istate[j]]
            if yq >= y or q == n:
                break
        _commit(istate, fstate, j, q, yq)
        return level_input(thresholds, q)
    if y < y0 and c > 0:
        j = k if (k & 1) == 0 else k + 1
        q = c
        while True:
            q -= 1
            while j >= 2 and q <= istate[j - 1]:
                j -= 2
            if j == 0:
                yq = fstate[0]
            else:
                yq = fstate[j - 1] - 2.0 * everett[istate[j], q]
            if yq <= y or q == 0:
                break
        _commit(istate, fstate, j, q, yq)
        return level_input(thresholds, q)
    return level_input(thresholds, c)  # no level change: an input inside the current level


@njit(cache=True, nogil=True)
def _apply_row(istate, fstate, thresholds, everett, u, y):
    # preisach_update over a whole record with the stack top kept in registers
    n = thresholds.shape[0]
    k = istate[0]
    c = istate[1 + k]
    out = fstate[k]
    for t in range(u.shape[0]):
        x = u[t]
        q = c
        if q < n and thresholds[q] <= x:
            q += 1
            if q < n and thresholds[q] <= x:
                lo = q + 1
                hi = n
                while lo < hi:
                    mid = (lo + hi) >> 1
                    if x < thresholds[mid]:
                        hi = mid
                    else:
                        lo = mid + 1
                q = lo
        elif q > 0 and thresholds[q - 1] > x:
            q -= 1
            if q > 0 and thresholds[q - 1] > x:
                lo = 0
                hi = q - 1
                while lo < hi:
                    mid = (lo + hi) >> 1
                    if x < thresholds[mid]:
                        hi = mid
                    else:
                        lo = mid + 1
                q = lo
        else:
            y[t] = out
            continue
        if q > c:
            j = k if (k & 1) == 1 else k + 1
            while j >= 3 and q >= istate[j - 1]:
                j -= 2
            out = fstate[j - 1] + 2.0 * everett[q, istate[j]]
        else:
            j = k if (k & 1) == 0 else k + 1
            while j >= 2 and q <= istate[j - 1]:
                j -= 2
            if j == 0:
                out = fstate[0]
            else:
                out = fstate[j - 1] - 2.0 * everett[istate[j], q]
        if j > 0:
            istate[1 + j] = q
            fstate[j] = out
        k = j
        c = q
        y[t] = out
    istate[0] = k


@njit(cache=True, nogil=True)
def _inverse_identity_plus_row(istate, fstate, thresholds, everett, x, v):
    # inverse_identity_plus_preisach over a record; the no-switch test runs on registers and
    # the full solve is called only when the level changes (same conditions, same results)
    n = thresholds.shape[0]
    k = istate[0]
    c = istate[1 + k]
    out = fstate[k]
    lo = thresholds[c - 1] if c > 0 else -np.inf
    hi = thresholds[c] if c < n else np.inf
    for t in range(x.shape[0]):
        vt = x[t] - out
        if vt >= lo and vt < hi:
            v[t] = vt
            continue
        v[t] = inverse_identity_plus_preisach(istate, fstate, thresholds, everett, x[t])
        k = istate[0]
        c = istate[1 + k]
        out = fstate[k]
        lo = thresholds[c - 1] if c > 0 else -np.inf
        hi = thresholds[c] if c < n else np.inf


@njit(cache=True, parallel=True)
def apply_batch(istate, fstate, thresholds, everett, u, y):
    """``y[b, t] = P[u[b, :t+1]]`` for every trajectory ``b`` (``prange``), advancing the states
    (``istate`` shape ``(B, N+2)``, ``fstate`` ``(B, N+1)``, ``u``/``y`` ``(B, T)``)."""
    for b in prange(u.shape[0]):
        _apply_row(istate[b], fstate[b], thresholds, everett, u[b], y[b])


@njit(cache=True, parallel=True)
def inverse_identity_plus_batch(istate, fstate, thresholds, everett, x, v):
    """``v[b, t]`` solving ``x = v + P[v]`` sample by sample, advancing the states."""
    for b in prange(x.shape[0]):
        _inverse_identity_plus_row(istate[b], fstate[b], thresholds, everett, x[b], v[b])


@njit(cache=True, parallel=True)
def inverse_preisach_batch(istate, fstate, thresholds, everett, y, u):
    """``u[b, t]`` from the inverse Preisach operator sample by sample, advancing the states."""
    nb = y.shape[0]
    nt = y.shape[1]
    for b in prange(nb):
        ist = istate[b]
        fst = fstate[b]
        for t in range(nt):
            u[b, t] = inverse_preisach_update(ist, fst, thresholds, everett, y[b, t])


@njit(cache=True)
def apply_serial(istate, fstate, thresholds, everett, u, y):
    """:func:`apply_batch` without threads (small workloads: no thread-pool start-up)."""
    for b in range(u.shape[0]):
        _apply_row(istate[b], fstate[b], thresholds, everett, u[b], y[b])


@njit(cache=True)
def inverse_identity_plus_serial(istate, fstate, thresholds, everett, x, v):
    """:func:`inverse_identity_plus_batch` without threads."""
    for b in range(x.shape[0]):
        _inverse_identity_plus_row(istate[b], fstate[b], thresholds, everett, x[b], v[b])


@njit(cache=True)
def inverse_preisach_serial(istate, fstate, thresholds, everett, y, u):
    """:func:`inverse_preisach_batch` without threads."""
    for b in range(y.shape[0]):
        ist = istate[b]
        fst = fstate[b]
        for t in range(y.shape[1]):
            u[b, t] = inverse_preisach_update(ist, fst, thresholds, everett, y[b, t])


@njit(cache=True, nogil=True)
def _play(p, r, u):
    # Play (backlash) operator, Krejci 1996: p <- max(u - r, min(u + r, p))
    lo = u - r
    hi = u + r
    if p < lo:
        return lo
    if p > hi:
        return hi
    return p


@njit(cache=True, parallel=True)
def play_batch(p, radii, u, out):
    """Play outputs ``out[b, i, t]`` of radii ``radii[i]``; ``p[b, i]`` are the play states."""
    nb = u.shape[0]
    nt = u.shape[1]
    nr = radii.shape[0]
    for b in prange(nb):
        for t in range(nt):
            ut = u[b, t]
            for i in range(nr):
                p[b, i] = _play(p[b, i], radii[i], ut)
                out[b, i, t] = p[b, i]


@njit(cache=True, parallel=True)
def prandtl_ishlinskii_batch(p, radii, weights, a0, u, y):
    """``y[b, t] = a0 u + sum_i weights[i] p_{radii[i]}[u]``; ``p[b, i]`` are the play states."""
    nb = u.shape[0]
    nt = u.shape[1]
    nr = radii.shape[0]
    for b in prange(nb):
        for t in range(nt):
            ut = u[b, t]
            acc = a0 * ut
            for i in range(nr):
                pi = _play(p[b, i], radii[i], ut)
                p[b, i] = pi
                acc += weights[i] * pi
            y[b, t] = acc
