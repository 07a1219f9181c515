"""The compiled kernels of sim.hysteresis._kernels: the per-sample interface used by the closed-loop
kernels, and every inlined copy against its plain twin.

The kernels write the level search, the wiping-out of the stack and the Everett update out
inside each loop (calls with array arguments cost more than the update itself in numba). The
plain versions of those pieces live here, as the twins the kernels' "keep in sync" comments
name: ``locate_level``, ``_target_slot``, ``preisach_trial_output``, ``preisach_update_level``
(and their composition ``preisach_update``). The twins are checked against the relay grid of
sim.hysteresis.reference, and each kernel against the twins on random inputs (about a third of
them exactly on a threshold) and random starting memories.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from sim.hysteresis import PreisachModel, everett_table, forc_inputs
from sim.hysteresis import _kernels as K
from sim.hysteresis.reference import RelayGrid, memory_sequence_python

SETTINGS = settings(max_examples=30, deadline=None)


# ---------------------------------------------------------------------------------------------
# plain twins of the inlined kernel code (same state layout as sim.hysteresis._kernels)


@njit(cache=True)
def locate_level(thresholds, u, guess):
    """Level ``#{m : thresholds[m] <= u}`` of input ``u`` (``guess`` = a likely answer: checked
    first, then its neighbours, then binary search)."""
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


@njit(cache=True)
def reset_negative_saturation(istate, fstate, everett):
    """One trajectory's state in negative saturation (all relays down)."""
    n = everett.shape[0] - 1
    istate[0] = 0
    istate[1] = 0
    fstate[0] = -everett[n, 0]


@njit(cache=True)
def preisach_output(istate, fstate):
    """Current output of one trajectory."""
    return fstate[istate[0]]


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
def preisach_update(istate, fstate, thresholds, everett, u):
    """Advance one trajectory by input ``u`` and return ``P[u]``."""
    current = istate[1 + istate[0]]
    return preisach_update_level(istate, fstate, everett, locate_level(thresholds, u, current))


def _solve_identity_plus(ist, fst, t, e, x):
    """``v`` with ``x = v + P[v]`` by the plain monotone search over trial levels, with the jump
    convention of the kernel docstring (rising: stop below the jump; falling: above it)."""
    n = t.shape[0]
    k = ist[0]
    c = ist[1 + k]
    v = x - fst[k]
    if c < n and v >= t[c]:
        q = c
        while True:
            q += 1
            vq = x - preisach_trial_output(ist, fst, e, q)
            if vq < t[q - 1]:
                if q - 1 > c:
                    preisach_update_level(ist, fst, e, q - 1)
                return t[q - 1]
            if q == n or vq < t[q]:
                preisach_update_level(ist, fst, e, q)
                return vq
    if c > 0 and v < t[c - 1]:
        q = c
        while True:
            q -= 1
            vq = x - preisach_trial_output(ist, fst, e, q)
            if vq >= t[q]:
                if q + 1 < c:
                    preisach_update_level(ist, fst, e, q + 1)
                return t[q]
            if q == 0 or vq >= t[q - 1]:
                preisach_update_level(ist, fst, e, q)
                return vq
    return v


def _inverse_preisach(ist, fst, t, e, y, mids):
    """Inverse Preisach sample by the plain search: the nearest level whose output reaches
    ``y``, returned as its canonical input ``mids[q]`` (forc_inputs)."""
    n = t.shape[0]
    k = ist[0]
    c = ist[1 + k]
    y0 = fst[k]
    q = c
    if y > y0 and c < n:
        q += 1
        while not (preisach_trial_output(ist, fst, e, q) >= y or q == n):
            q += 1
    elif y < y0 and c > 0:
        q -= 1
        while not (preisach_trial_output(ist, fst, e, q) <= y or q == 0):
            q -= 1
    preisach_update_level(ist, fst, e, q)
    return mids[q]


# ---------------------------------------------------------------------------------------------
# helpers


def _everett(w):
    # E[M, m] = sum_{m <= j <= i <= M-1} w[i, j]; written here as an explicit loop (independent
    # of the library's cumulative-sum version)
    n = w.shape[0]
    e = np.zeros((n + 1, n + 1))
    for big in range(n + 1):
        for small in range(big):
            e[big, small] = sum(w[i, j] for i in range(small, big) for j in range(small, i + 1))
    return e


def _random_model(rng, n):
    t = np.sort(rng.uniform(-1.0, 1.0, n))
    w = np.tril(rng.uniform(0.0, 1.0, (n, n)))
    w /= w.sum()
    return t, w


def _random_case(seed, length=200, dyadic=False):
    """A model on 1..12 random thresholds (some weights zero), an input with about a third of
    the samples exactly on a threshold, and a starting memory left by a random history.

    ``dyadic``: thresholds in steps of 1/8 and weights in steps of 1/64, so every output and
    every sum ``threshold + output`` is exact in floating point."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 13))
    if dyadic:
        t = np.sort(rng.choice(np.arange(-12, 13) / 8.0, size=n, replace=False))
        w = np.tril(rng.integers(0, 5, (n, n)) / 64.0)
        w[0, 0] += 1.0 / 64.0
    else:
        t = np.sort(rng.choice(np.linspace(-1.0, 1.0, 4 * n + 1), size=n, replace=False))
        w = np.tril(rng.uniform(0.0, 1.0, (n, n)))
        w[rng.random((n, n)) < 0.3] = 0.0
        w[0, 0] += 1e-3
        w /= w.sum()
    e = everett_table(w)
    u = np.clip(np.cumsum(rng.normal(0.0, 0.3, length)), -1.3, 1.3)
    jumps = rng.random(length) < 0.2
    u[jumps] = rng.uniform(-1.3, 1.3, jumps.sum())
    on = rng.random(length) < 0.35
    u[on] = t[rng.integers(0, n, on.sum())]
    ist, fst = _new_state(n, e)
    for x in rng.uniform(-1.3, 1.3, int(rng.integers(0, 12))):
        preisach_update(ist, fst, t, e, x)
    return rng, t, e, u, ist, fst


def _new_state(n, e):
    ist = np.zeros(n + 2, dtype=np.int64)
    fst = np.zeros(n + 1)
    reset_negative_saturation(ist, fst, e)
    return ist, fst


def _stack(ist, fst):
    k = int(ist[0])
    return ist[: k + 2].copy(), fst[: k + 1].copy()


# ---------------------------------------------------------------------------------------------
# the twins against independent references


def test_locate_level_matches_searchsorted_including_thresholds():
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(-1, 1, 17))
    u = np.concatenate([t, rng.uniform(-1.5, 1.5, 200), [-np.inf, np.inf]])
    for guess in (0, 5, 17):
        got = [locate_level(t, x, guess) for x in u]
        np.testing.assert_array_equal(got, np.searchsorted(t, u, side="right"))


def test_preisach_update_matches_relay_grid_on_and_off_thresholds():
    rng = np.random.default_rng(1)
    n = 12
    t, w = _random_model(rng, n)
    e = _everett(w)
    # random inputs mixed with inputs landing exactly on thresholds
    u = rng.uniform(-1.2, 1.2, 400)
    on = rng.random(400) < 0.4
    u[on] = t[rng.integers(0, n, on.sum())]
    ref = RelayGrid(t, w).apply(u)
    ist, fst = _new_state(n, e)
    got = np.array([preisach_update(ist, fst, t, e, x) for x in u])
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(memory_sequence_python(t, w, u), ref, rtol=0, atol=1e-12)
    # the documented state layout: current output is fstate[istate[0]]
    assert preisach_output(ist, fst) == got[-1]
    assert ist[1] == 0 and fst[0] == pytest.approx(-1.0)


def test_trial_output_is_the_output_after_the_move():
    _, t, e, u, ist, fst = _random_case(7)
    for x in u:
        q = locate_level(t, x, 0)
        trial = preisach_trial_output(ist, fst, e, q)
        before = _stack(ist, fst)
        assert preisach_update(ist, fst, t, e, x) == trial
        if q == before[0][-1]:
            np.testing.assert_array_equal(_stack(ist, fst)[0], before[0])


# ---------------------------------------------------------------------------------------------
# each inlined kernel against its twins


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_apply_kernels_match_the_per_sample_twin(seed):
    """_apply_row (apply_serial, apply_batch) inlines locate_level and preisach_update_level."""
    _, t, e, u, ist, fst = _random_case(seed)
    ist_ref, fst_ref = ist.copy(), fst.copy()
    ref = np.array([preisach_update(ist_ref, fst_ref, t, e, x) for x in u])
    for kernel in (K.apply_serial, K.apply_batch):
        ist2, fst2 = np.stack([ist, ist]), np.stack([fst, fst])
        y = np.empty((2, u.size))
        kernel(ist2, fst2, t, e, np.stack([u, u]), y)
        np.testing.assert_array_equal(y[0], ref)
        np.testing.assert_array_equal(y[1], ref)
        for b in range(2):
            got, want = _stack(ist2[b], fst2[b]), _stack(ist_ref, fst_ref)
            np.testing.assert_array_equal(got[0], want[0])
            np.testing.assert_array_equal(got[1], want[1])


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), spread=st.sampled_from([0.05, 0.4, 1.5]),
       dyadic=st.booleans())
def test_inverse_identity_plus_kernels_match_the_plain_solver(seed, spread, dyadic):
    """inverse_identity_plus_preisach inlines _target_slot and preisach_trial_output;
    _inverse_identity_plus_row (the serial and batch kernels) inlines its no-switch branch.
    Some targets put ``v = x - P`` exactly on a threshold of the current memory (exact with
    dyadic numbers), the boundary of the no-switch test."""
    rng, t, e, _, ist, fst = _random_case(seed, dyadic=dyadic)
    walk = np.cumsum(rng.normal(0.0, spread, 150))
    walk[rng.random(walk.size) < 0.2] = rng.uniform(-2.5, 2.5)
    on_boundary = rng.random(walk.size) < 0.3
    ist_ref, fst_ref = ist.copy(), fst.copy()
    ist_k, fst_k = ist.copy(), fst.copy()
    x = np.empty_like(walk)
    for i, xk in enumerate(walk):
        if on_boundary[i]:
            xk = t[rng.integers(0, t.size)] + preisach_output(ist_ref, fst_ref)
        x[i] = xk
        want = _solve_identity_plus(ist_ref, fst_ref, t, e, xk)
        assert K.inverse_identity_plus_preisach(ist_k, fst_k, t, e, xk) == want
        got, ref = _stack(ist_k, fst_k), _stack(ist_ref, fst_ref)
        np.testing.assert_array_equal(got[0], ref[0])
        np.testing.assert_array_equal(got[1], ref[1])
    ist_one, fst_one = ist.copy(), fst.copy()
    per_sample = np.array([K.inverse_identity_plus_preisach(ist_one, fst_one, t, e, xk)
                           for xk in x])
    for kernel in (K.inverse_identity_plus_serial, K.inverse_identity_plus_batch):
        ist2, fst2 = np.stack([ist, ist]), np.stack([fst, fst])
        v = np.empty((2, x.size))
        kernel(ist2, fst2, t, e, np.stack([x, x]), v)
        np.testing.assert_array_equal(v[0], per_sample)
        np.testing.assert_array_equal(v[1], per_sample)
        np.testing.assert_array_equal(_stack(ist2[0], fst2[0])[0], _stack(ist_one, fst_one)[0])
    # sample by sample through the record kernel: the memory after every sample as well
    ist_one, fst_one = ist.copy(), fst.copy()
    ist2, fst2 = ist[None, :].copy(), fst[None, :].copy()
    v = np.empty((1, 1))
    for xk in x:
        K.inverse_identity_plus_serial(ist2, fst2, t, e, np.array([[xk]]), v)
        assert v[0, 0] == K.inverse_identity_plus_preisach(ist_one, fst_one, t, e, xk)
        np.testing.assert_array_equal(_stack(ist2[0], fst2[0])[0], _stack(ist_one, fst_one)[0])


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_inverse_preisach_serial_and_batch_match_the_plain_search(seed):
    """inverse_preisach_update inlines _target_slot and preisach_trial_output; its inputs are
    level_input, the twin of forc_inputs."""
    rng, t, e, u, ist, fst = _random_case(seed)
    w = e[t.size, 0]
    # reachable targets (outputs of the operator) mixed with arbitrary ones
    ist_f, fst_f = ist.copy(), fst.copy()
    y = np.array([preisach_update(ist_f, fst_f, t, e, x) for x in u])
    y[rng.random(y.size) < 0.4] = rng.uniform(-w, w)
    _, mids = forc_inputs(t)
    ist_ref, fst_ref = ist.copy(), fst.copy()
    ref = np.array([_inverse_preisach(ist_ref, fst_ref, t, e, yk, mids) for yk in y])
    for kernel in (K.inverse_preisach_serial, K.inverse_preisach_batch):
        ist2, fst2 = np.stack([ist, ist]), np.stack([fst, fst])
        out = np.empty((2, y.size))
        kernel(ist2, fst2, t, e, np.stack([y, y]), out)
        np.testing.assert_array_equal(out[0], ref)
        np.testing.assert_array_equal(out[1], ref)
        got, want = _stack(ist2[1], fst2[1]), _stack(ist_ref, fst_ref)
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), dyadic=st.booleans())
def test_register_fast_path_equals_the_plain_solve_on_level_boundaries(seed, dyadic):
    """The closed-loop kernels and _inverse_identity_plus_row keep ``out, lo, hi`` of
    identity_plus_level_bounds in registers and skip the solve while ``lo <= x - out < hi``.
    Targets here put ``x - out`` exactly on the current level's bounds ``t[c-1]``, ``t[c]``
    (exact with dyadic numbers) and one ulp either side, where the test must agree with the
    plain solver: same ``v``, same memory after every sample."""
    rng, t, e, _, ist, fst = _random_case(seed, dyadic=dyadic)
    ist_ref, fst_ref = ist.copy(), fst.copy()
    ist_k, fst_k = ist.copy(), fst.copy()
    out, lo, hi = K.identity_plus_level_bounds(ist_k, fst_k, t)
    skipped = solved = 0
    for _ in range(120):
        c = int(ist_ref[1 + ist_ref[0]])
        p = preisach_output(ist_ref, fst_ref)
        # the bounds of the current level, from the plain state
        assert (lo, hi) == (t[c - 1] if c > 0 else -np.inf, t[c] if c < t.size else np.inf)
        assert out == p
        edges = [b for b in (lo, hi) if np.isfinite(b)] or [0.0]
        edge = edges[rng.integers(0, len(edges))]
        kind = rng.integers(0, 4)
        if kind == 0:
            xk = edge + p
        elif kind == 1:
            xk = np.nextafter(edge + p, np.inf)
        elif kind == 2:
            xk = np.nextafter(edge + p, -np.inf)
        else:
            xk = rng.uniform(-2.5, 2.5)
        want = _solve_identity_plus(ist_ref, fst_ref, t, e, xk)
        vk = xk - out
        if vk >= lo and vk < hi:
            got = vk
            skipped += 1
        else:
            got = K.inverse_identity_plus_preisach(ist_k, fst_k, t, e, xk)
            out, lo, hi = K.identity_plus_level_bounds(ist_k, fst_k, t)
            solved += 1
        assert got == want
        a, b = _stack(ist_k, fst_k), _stack(ist_ref, fst_ref)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
    assert skipped > 0 and solved > 0


@pytest.mark.parametrize("n", [1, 2, 5, 13])
def test_level_input_matches_forc_inputs(n):
    rng = np.random.default_rng(n)
    t = np.sort(rng.choice(np.linspace(-2.0, 3.0, 8 * n + 1), size=n, replace=False))
    _, mids = forc_inputs(t)
    assert mids.shape == (n + 1,)
    np.testing.assert_array_equal([K.level_input(t, q) for q in range(n + 1)], mids)
    # each canonical input lies in its level
    np.testing.assert_array_equal(np.searchsorted(t, mids, side="right"), np.arange(n + 1))


# ---------------------------------------------------------------------------------------------
# the per-sample interface for other compiled code


def test_inverse_identity_plus_preisach_round_trip_and_residual():
    rng = np.random.default_rng(2)
    n = 10
    t, w = _random_model(rng, n)
    e = _everett(w)
    v = np.cumsum(rng.normal(0, 0.15, 300))
    v = np.clip(v, -1.3, 1.3)
    # forward: x = v + P[v]
    ist, fst = _new_state(n, e)
    x = np.array([vk + preisach_update(ist, fst, t, e, vk) for vk in v])
    ist2, fst2 = _new_state(n, e)
    v2 = np.array([K.inverse_identity_plus_preisach(ist2, fst2, t, e, xk) for xk in x])
    np.testing.assert_allclose(v2, v, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ist2[: ist2[0] + 2], ist[: ist[0] + 2])

    # arbitrary targets: either an exact solution or v on a threshold with x inside its jump
    ist3, fst3 = _new_state(n, e)
    xs = rng.uniform(-2.5, 2.5, 300)
    jumps = 0
    for xk in xs:
        before = (ist3.copy(), fst3.copy())
        vk = K.inverse_identity_plus_preisach(ist3, fst3, t, e, xk)
        resid = vk + preisach_output(ist3, fst3) - xk
        if abs(resid) > 1e-12:
            jumps += 1
            assert vk in t  # jump case: v sits on a threshold
            m = int(np.flatnonzero(t == vk)[0])
            lo = vk + preisach_trial_output(before[0], before[1], e, m)
            hi = vk + preisach_trial_output(before[0], before[1], e, m + 1)
            assert lo - 1e-12 <= xk <= hi + 1e-12
    assert jumps > 0  # the jump branch was exercised


def test_model_kernel_arrays_drive_the_njit_functions_like_apply():
    model = PreisachModel.gaussian(n=30)
    rng = np.random.default_rng(4)
    u = np.clip(np.cumsum(rng.normal(0, 0.1, 500)), -1.2, 1.2)
    state = model.new_state("demagnetized")
    thr, ev, ist, fst = model.kernel_arrays(state)
    ka = model.kernel_arrays()
    assert ka.istate0.shape == (ka.istate_size,) and ka.fstate0.shape == (ka.fstate_size,)
    assert ka.total_weight == pytest.approx(model.total_weight)
    assert ka.istate0[0] == 0 and ka.fstate0[0] == pytest.approx(-model.total_weight)
    got = np.array([preisach_update(ist, fst, thr, ev, x) for x in u])
    np.testing.assert_array_equal(got, model.apply(u, state))
    # the state arrays of the public object are the same layout (rows of istate/fstate)
    np.testing.assert_array_equal(ist[: ist[0] + 2], state.istate[0, : ist[0] + 2])
    # the inverse solve on the model's arrays equals the public method
    x = u + model.apply(u)
    _, ev2, ist2, fst2 = model.kernel_arrays()
    v = np.array([K.inverse_identity_plus_preisach(ist2, fst2, thr, ev2, xk) for xk in x])
    np.testing.assert_array_equal(v, model.inverse_identity_plus(x))
