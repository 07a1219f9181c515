"""Compiled (numba ``@njit``) kernels of the discrete Preisach, play and Prandtl-Ishlinskii operators.

The public, validated API lives in :mod:`sim.hysteresis`; this module holds the compiled kernels
and is the documented interface for other ``@njit`` code (the closed-loop simulation kernels)
that needs the hysteresis per sample on ONE trajectory. Nothing here validates its input: callers
must pass finite floats and arrays of the documented shapes and dtypes (the public API does).
Importing this module imports numba; :mod:`sim.hysteresis` imports it only on first use.

Model
-----
A Preisach operator on a grid of ``N`` strictly increasing thresholds ``t[0] < ... < t[N-1]``
(Mayergoyz 1991; Brokate & Sprekels 1996). Relay ``(i, j)``, ``i >= j``, has switch-up threshold
``alpha = t[i]`` and switch-down threshold ``beta = t[j]`` and weight ``w[i, j] >= 0``; the output
is ``P[u] = sum_ij w[i, j] R_ij[u]`` with ``R_ij`` in ``{-1, +1}``.

Threshold convention (exact, shared with :mod:`sim.hysteresis.reference`): a relay switches UP
when ``u >= alpha`` and DOWN when ``u < beta``; otherwise it keeps its value. A diagonal relay
(``alpha == beta``) is therefore the step ``+1 if u >= t else -1``. Equivalently, the relays only
see the input's *level* ``q(u) = #{m : t[m] <= u}`` in ``0..N``: relay ``(i, j)`` goes up when
``q >= i + 1`` and down when ``q <= j``. An input equal to a threshold belongs to the level above
it. Below ``t[0]`` every relay is down (output ``-W``), at or above ``t[N-1]`` every relay is up
(``+W``), ``W = sum w``.

Kernel: memory sequence with the Everett function (rather than the play representation: it is
exact on the integer levels and O(1) amortized per sample; ``benchmarks/hysteresis.py`` measures
it). ``everett[M, m]`` (``0 <= m < M <= N``) is the total weight of the relays with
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
Negative saturation is ``istate[0] = 0, istate[1] = 0, fstate[0] = -W``. The stack holds
distinct levels of ``0..N``, so its length never exceeds ``N + 1``.

Get both from a model: ``thresholds, everett, istate0, fstate0 = model.kernel_arrays(state)``
(:meth:`sim.hysteresis.PreisachModel.kernel_arrays`; the states are fresh copies), or use the
rows ``state.istate[b]``, ``state.fstate[b]`` of a :class:`sim.hysteresis.PreisachState` in place.

Parameter arrays (shared by all trajectories, read-only)
-------------------------------------------------------
``thresholds`` : float64, shape ``(N,)``, strictly increasing, finite.
``everett`` : float64, shape ``(N + 1, N + 1)``, as above (``everett[N, 0] = W``).

Per-sample functions for other ``@njit`` code
---------------------------------------------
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
``out, lo, hi = identity_plus_level_bounds(istate, fstate, thresholds)``
    The register fast path of the solve: while ``lo <= x - out < hi`` the solve would return
    ``x - out`` and leave the state alone, so a compiled loop keeps ``out, lo, hi`` in registers
    and calls the solve (and this function) only when the test fails.
``y = preisach_update(istate, fstate, thresholds, everett, u)``
    The forward operator, one sample: advance the state by ``u`` and return ``P[u]`` (the
    level search and wiping-out of the record kernels).
``u = level_input(thresholds, q)``
    Canonical input (midpoint) of level ``q``.
The current output of a trajectory is ``fstate[istate[0]]``.

Inlined copies
--------------
The level search, the wiping-out of the stack and the Everett update are written out inside
each kernel instead of being called: numba adds reference counting around calls with array
arguments, which measured several times the cost of the update itself. Each inlined copy
names its plain twin in a "keep in sync" comment; the twins (``locate_level``, ``_target_slot``, ``preisach_trial_output``,
``preisach_update_level``) live in the tests, which compare every copy with them on random
inputs, including inputs exactly on thresholds.

Cost (measured on the 2-core development machine, 100 x 100 grid): a call of
``inverse_identity_plus_preisach`` from a compiled loop takes about 20 ns when no relay switches
(state is read from memory every call) plus ~20 ns per level crossed; the whole-record kernels
keep the stack top in registers and run at 2-13 ns per sample.

Batch kernels (``*_batch``: ``prange`` over trajectories; ``*_serial``: the same without threads,
for small workloads) serve the array API of :mod:`sim.hysteresis`. The kernels are compiled with
``cache=True`` (the cache is keyed by this file's path).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

__all__ = [
    "inverse_identity_plus_preisach",
    "preisach_update",
    "identity_plus_level_bounds",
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
def _commit(istate, fstate, j, q, y):
    # put level q with output y on slot j of the stack (j == 0 only for q == 0: the base)
    istate[0] = j
    if j > 0:
        istate[1 + j] = q
        fstate[j] = y


# The per-sample functions below are written out in one body each (no calls on the common
# path): numba adds reference counting around calls with array arguments, which cost several
# times the update itself in measurements here. Their twins are in tests/test_preisach_njit.py.


@njit(cache=True, nogil=True)
def inverse_identity_plus_preisach(istate, fstate, thresholds, everett, x):
    """Solve ``x = v + P[v]`` on the current memory state and advance the state to ``v``.

    See the module docstring for the convention inside a jump of ``v + P[v]``.

    Parameters
    ----------
    istate : numpy.ndarray, int64, shape (N + 2,)
        Stack of dominant extrema of one trajectory (advanced in place).
    fstate : numpy.ndarray, float64, shape (N + 1,)
        Its output stack (advanced in place).
    thresholds : numpy.ndarray, float64, shape (N,)
        Strictly increasing thresholds.
    everett : numpy.ndarray, float64, shape (N + 1, N + 1)
        Everett table.
    x : float
        Finite target of ``v + P[v]``.

    Returns
    -------
    float
        ``v``.
    """
    n = thresholds.shape[0]
    k = istate[0]
    c = istate[1 + k]
    v = x - fstate[k]
    if c < n and v >= thresholds[c]:
        # rising: try levels c+1, c+2, ...; the slot j of the new maximum only moves down.
        # keep in sync with `_target_slot` and `preisach_trial_output` (test twins): the slot
        # walk and the Everett update of each trial level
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
        # falling; keep in sync with `_target_slot` and `preisach_trial_output` (test twins)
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
    # stays on the current level: no relay switches. Keep in sync with
    # `identity_plus_level_bounds` (the register fast path of the compiled loops)
    return v


@njit(cache=True, nogil=True)
def level_input(thresholds, q):
    """Canonical input of level ``q``: the midpoint of ``[t[q-1], t[q])``.

    For the outer levels, the first/last threshold moved out by half the neighbouring spacing
    (or by 1 if ``N == 1``).

    Parameters
    ----------
    thresholds : numpy.ndarray, float64, shape (N,)
        Strictly increasing thresholds.
    q : int
        Level in ``0..N``.

    Returns
    -------
    float
        The input.
    """
    # keep in sync with `sim.hysteresis.forc_inputs` (the same midpoints; compared in the tests)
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
    """Inverse Preisach operator, one sample: the input that drives the output towards ``y``.

    ``u`` is the canonical input (:func:`level_input`) of the level nearest to the current one
    whose output reaches ``y``: rising (``y`` above the current output) the lowest level with
    output ``>= y``, falling the highest level with output ``<= y``, unchanged if ``y`` equals
    the current output. For a reachable ``y`` (an output the operator can take from this state)
    ``P[u] == y`` exactly; otherwise ``P[u]`` is the first attainable output beyond ``y``.
    Targets beyond ``[-W, W]`` end at saturation (the public API rejects them). The state is
    advanced to ``u``.

    Parameters
    ----------
    istate : numpy.ndarray, int64, shape (N + 2,)
        Stack of dominant extrema of one trajectory (advanced in place).
    fstate : numpy.ndarray, float64, shape (N + 1,)
        Its output stack (advanced in place).
    thresholds : numpy.ndarray, float64, shape (N,)
        Strictly increasing thresholds.
    everett : numpy.ndarray, float64, shape (N + 1, N + 1)
        Everett table.
    y : float
        Target output.

    Returns
    -------
    float
        The input ``u``.
    """
    n = thresholds.shape[0]
    k = istate[0]
    c = istate[1 + k]
    y0 = fstate[k]
    if y > y0 and c < n:
        # keep in sync with `_target_slot` and `preisach_trial_output` (test twins)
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
        # keep in sync with `_target_slot` and `preisach_trial_output` (test twins)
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
    # the Preisach update over a whole record with the stack top kept in registers
    n = thresholds.shape[0]
    k = istate[0]
    c = istate[1 + k]
    out = fstate[k]
    for t in range(u.shape[0]):
        x = u[t]
        q = c
        # level of x; keep in sync with `locate_level` (test twin)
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
        # wipe out and push; keep in sync with `preisach_update_level` (test twin)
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
def preisach_update(istate, fstate, thresholds, everett, u):
    """Advance one trajectory's Preisach memory by the input sample ``u``; the new output.

    The per-sample form of :func:`apply_batch` (the same level search and wiping-out, written
    out here: see "Inlined copies"). Compiled loops that drive a Preisach operator sample by
    sample (the Hammerstein input hysteresis of the closed-loop kernel) call it only when ``u``
    leaves the current level, whose bounds :func:`identity_plus_level_bounds` gives: inside
    the level the output is ``fstate[istate[0]]`` and nothing changes.

    Parameters
    ----------
    istate : numpy.ndarray, int64, shape (N + 2,)
        Stack of dominant extrema of one trajectory (advanced in place).
    fstate : numpy.ndarray, float64, shape (N + 1,)
        Its output stack (advanced in place).
    thresholds : numpy.ndarray, float64, shape (N,)
        Strictly increasing thresholds.
    everett : numpy.ndarray, float64, shape (N + 1, N + 1)
        Everett table.
    u : float
        Finite input.

    Returns
    -------
    float
        ``P[u]`` after the sample.
    """
    n = thresholds.shape[0]
    k = istate[0]
    c = istate[1 + k]
    q = c
    # level of u; keep in sync with `locate_level` (test twin) and `_apply_row`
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
        return fstate[k]
    # wipe out and push; keep in sync with `preisach_update_level` (test twin) and `_apply_row`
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
    _commit(istate, fstate, j, q, out)
    return out


@njit(cache=True, nogil=True)
def identity_plus_level_bounds(istate, fstate, thresholds):
    """The register fast path of :func:`inverse_identity_plus_preisach`: output and level bounds.

    With ``out, lo, hi`` from this function, ``v = x - out`` satisfies ``lo <= v < hi`` exactly
    when the solve leaves the state alone and returns ``x - out`` (the no-switch branch: same
    conditions, same result, also for a NaN ``x``, which fails the test and goes to the solve).
    Compiled loops keep the three values in registers and call the solve (then this function)
    only when the test fails.

    Parameters
    ----------
    istate : numpy.ndarray, int64, shape (N + 2,)
        Stack of dominant extrema of one trajectory.
    fstate : numpy.ndarray, float64, shape (N + 1,)
        Its output stack.
    thresholds : numpy.ndarray, float64, shape (N,)
        Strictly increasing thresholds.

    Returns
    -------
    tuple of float
        ``(out, lo, hi)``: the current output ``P``, and the bounds ``t[c-1]`` and ``t[c]`` of
        the current level ``c`` (``-inf`` / ``inf`` for the outer levels).
    """
    # keep in sync with the no-switch branch of `inverse_identity_plus_preisach`
    n = thresholds.shape[0]
    k = istate[0]
    c = istate[1 + k]
    lo = thresholds[c - 1] if c > 0 else -np.inf
    hi = thresholds[c] if c < n else np.inf
    return fstate[k], lo, hi


@njit(cache=True, nogil=True)
def _inverse_identity_plus_row(istate, fstate, thresholds, everett, x, v):
    # inverse_identity_plus_preisach over a record; the no-switch test runs on registers and
    # the full solve is called only when the level changes. Keep in sync with
    # `identity_plus_level_bounds` (the same test; the closed-loop kernels inline it too)
    out, lo, hi = identity_plus_level_bounds(istate, fstate, thresholds)
    for t in range(x.shape[0]):
        vt = x[t] - out
        if vt >= lo and vt < hi:
            v[t] = vt
            continue
        v[t] = inverse_identity_plus_preisach(istate, fstate, thresholds, everett, x[t])
        out, lo, hi = identity_plus_level_bounds(istate, fstate, thresholds)


@njit(cache=True, parallel=True)
def apply_batch(istate, fstate, thresholds, everett, u, y):
    """Preisach outputs ``y[b, t] = P[u[b, :t+1]]`` of every trajectory ``b`` (``prange``).

    Parameters
    ----------
    istate : numpy.ndarray, int64, shape (B, N + 2)
        Stacks of dominant extrema, one row per trajectory (advanced in place).
    fstate : numpy.ndarray, float64, shape (B, N + 1)
        Output stacks (advanced in place).
    thresholds : numpy.ndarray, float64, shape (N,)
        Strictly increasing thresholds.
    everett : numpy.ndarray, float64, shape (N + 1, N + 1)
        Everett table.
    u : numpy.ndarray, float64, shape (B, T)
        Finite inputs.
    y : numpy.ndarray, float64, shape (B, T)
        Outputs (written).
    """
    for b in prange(u.shape[0]):
        _apply_row(istate[b], fstate[b], thresholds, everett, u[b], y[b])


@njit(cache=True, parallel=True)
def inverse_identity_plus_batch(istate, fstate, thresholds, everett, x, v):
    """``v[b, t]`` solving ``x = v + P[v]`` sample by sample (``prange`` over trajectories).

    Parameters
    ----------
    istate : numpy.ndarray, int64, shape (B, N + 2)
        Stacks of dominant extrema, one row per trajectory (advanced in place).
    fstate : numpy.ndarray, float64, shape (B, N + 1)
        Output stacks (advanced in place).
    thresholds : numpy.ndarray, float64, shape (N,)
        Strictly increasing thresholds.
    everett : numpy.ndarray, float64, shape (N + 1, N + 1)
        Everett table.
    x : numpy.ndarray, float64, shape (B, T)
        Finite targets.
    v : numpy.ndarray, float64, shape (B, T)
        Solutions (written).
    """
    for b in prange(x.shape[0]):
        _inverse_identity_plus_row(istate[b], fstate[b], thresholds, everett, x[b], v[b])


@njit(cache=True, parallel=True)
def inverse_preisach_batch(istate, fstate, thresholds, everett, y, u):
    """Inverse Preisach inputs ``u[b, t]`` sample by sample (``prange`` over trajectories).

    Parameters
    ----------
    istate : numpy.ndarray, int64, shape (B, N + 2)
        Stacks of dominant extrema, one row per trajectory (advanced in place).
    fstate : numpy.ndarray, float64, shape (B, N + 1)
        Output stacks (advanced in place).
    thresholds : numpy.ndarray, float64, shape (N,)
        Strictly increasing thresholds.
    everett : numpy.ndarray, float64, shape (N + 1, N + 1)
        Everett table.
    y : numpy.ndarray, float64, shape (B, T)
        Target outputs.
    u : numpy.ndarray, float64, shape (B, T)
        Inputs (written).
    """
    nb = y.shape[0]
    nt = y.shape[1]
    for b in prange(nb):
        ist = istate[b]
        fst = fstate[b]
        for t in range(nt):
            u[b, t] = inverse_preisach_update(ist, fst, thresholds, everett, y[b, t])


@njit(cache=True)
def apply_serial(istate, fstate, thresholds, everett, u, y):
    """:func:`apply_batch` without threads (small workloads: no thread-pool start-up).

    Parameters
    ----------
    istate : numpy.ndarray, int64, shape (B, N + 2)
        Stacks of dominant extrema, one row per trajectory (advanced in place).
    fstate : numpy.ndarray, float64, shape (B, N + 1)
        Output stacks (advanced in place).
    thresholds : numpy.ndarray, float64, shape (N,)
        Strictly increasing thresholds.
    everett : numpy.ndarray, float64, shape (N + 1, N + 1)
        Everett table.
    u : numpy.ndarray, float64, shape (B, T)
        Finite inputs.
    y : numpy.ndarray, float64, shape (B, T)
        Outputs (written).
    """
    for b in range(u.shape[0]):
        _apply_row(istate[b], fstate[b], thresholds, everett, u[b], y[b])


@njit(cache=True)
def inverse_identity_plus_serial(istate, fstate, thresholds, everett, x, v):
    """:func:`inverse_identity_plus_batch` without threads.

    Parameters
    ----------
    istate : numpy.ndarray, int64, shape (B, N + 2)
        Stacks of dominant extrema, one row per trajectory (advanced in place).
    fstate : numpy.ndarray, float64, shape (B, N + 1)
        Output stacks (advanced in place).
    thresholds : numpy.ndarray, float64, shape (N,)
        Strictly increasing thresholds.
    everett : numpy.ndarray, float64, shape (N + 1, N + 1)
        Everett table.
    x : numpy.ndarray, float64, shape (B, T)
        Finite targets.
    v : numpy.ndarray, float64, shape (B, T)
        Solutions (written).
    """
    for b in range(x.shape[0]):
        _inverse_identity_plus_row(istate[b], fstate[b], thresholds, everett, x[b], v[b])


@njit(cache=True)
def inverse_preisach_serial(istate, fstate, thresholds, everett, y, u):
    """:func:`inverse_preisach_batch` without threads.

    Parameters
    ----------
    istate : numpy.ndarray, int64, shape (B, N + 2)
        Stacks of dominant extrema, one row per trajectory (advanced in place).
    fstate : numpy.ndarray, float64, shape (B, N + 1)
        Output stacks (advanced in place).
    thresholds : numpy.ndarray, float64, shape (N,)
        Strictly increasing thresholds.
    everett : numpy.ndarray, float64, shape (N + 1, N + 1)
        Everett table.
    y : numpy.ndarray, float64, shape (B, T)
        Target outputs.
    u : numpy.ndarray, float64, shape (B, T)
        Inputs (written).
    """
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
    """Play outputs ``out[b, i, t]`` of radii ``radii[i]`` (``prange`` over trajectories).

    Parameters
    ----------
    p : numpy.ndarray, float64, shape (B, R)
        Play states (advanced in place).
    radii : numpy.ndarray, float64, shape (R,)
        Radii ``>= 0``.
    u : numpy.ndarray, float64, shape (B, T)
        Finite inputs.
    out : numpy.ndarray, float64, shape (B, R, T)
        Play outputs (written).
    """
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
    """Prandtl-Ishlinskii outputs ``y[b, t] = a0 u + sum_i weights[i] p_{radii[i]}[u]``.

    Parameters
    ----------
    p : numpy.ndarray, float64, shape (B, R)
        Play states (advanced in place).
    radii : numpy.ndarray, float64, shape (R,)
        Radii ``>= 0``.
    weights : numpy.ndarray, float64, shape (R,)
        Play weights.
    a0 : float
        Weight of the linear part.
    u : numpy.ndarray, float64, shape (B, T)
        Finite inputs.
    y : numpy.ndarray, float64, shape (B, T)
        Outputs (written).
    """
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
