"""The per-sample njit kernel API of sim._preisach_kernels (used by the closed-loop kernels),
checked against the plain relay grid of sim.hysteresis_reference."""

import numpy as np
import pytest

from sim import _preisach_kernels as K
from sim.hysteresis_reference import RelayGrid, memory_sequence_python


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


def _new_state(n, e):
    ist = np.zeros(n + 2, dtype=np.int64)
    fst = np.zeros(n + 1)
    K.reset_negative_saturation(ist, fst, e)
    return ist, fst


def test_locate_level_matches_searchsorted_including_thresholds():
    rng = np.random.default_rng(0)
    t = np.sort(rng.uniform(-1, 1, 17))
    u = np.concatenate([t, rng.uniform(-1.5, 1.5, 200), [-np.inf, np.inf]])
    for guess in (0, 5, 17):
        got = [K.locate_level(t, x, guess) for x in u]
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
    got = np.array([K.preisach_update(ist, fst, t, e, x) for x in u])
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(memory_sequence_python(t, w, u), ref, rtol=0, atol=1e-12)
    # the documented state layout: current output is fstate[istate[0]]
    assert K.preisach_output(ist, fst) == got[-1]
    assert ist[1] == 0 and fst[0] == pytest.approx(-1.0)


def test_inverse_identity_plus_preisach_round_trip_and_residual():
    rng = np.random.default_rng(2)
    n = 10
    t, w = _random_model(rng, n)
    e = _everett(w)
    v = np.cumsum(rng.normal(0, 0.15, 300))
    v = np.clip(v, -1.3, 1.3)
    # forward: x = v + P[v]
    ist, fst = _new_state(n, e)
    x = np.array([vk + K.preisach_update(ist, fst, t, e, vk) for vk in v])
    ist2, fst2 = _new_state(n, e)
    v2 = np.array([K.inverse_identity_plus_preisach(ist2, fst2, t, e, xk) for xk in x])
    np.testing.assert_allclose(v2, v, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ist2[: ist2[0] + 2], ist[: ist[0] + 2])

    # arbitrary targets: either an exact solution or v on a threshold with x inside its jump
    ist3, fst3 = _new_state(n, e)
    xs = rng.uniform(-2.5, 2.5, 300)
    for xk in xs:
        before = (ist3.copy(), fst3.copy())
        vk = K.inverse_identity_plus_preisach(ist3, fst3, t, e, xk)
        resid = vk + K.preisach_output(ist3, fst3) - xk
        if abs(resid) > 1e-12:
            assert vk in t  # jump case: v sits on a threshold
            m = int(np.flatnonzero(t == vk)[0])
            lo = vk + K.preisach_trial_output(before[0], before[1], e, m)
            hi = vk + K.preisach_trial_output(before[0], before[1], e, m + 1)
            assert lo - 1e-12 <= xk <= hi + 1e-12


def test_model_kernel_arrays_drive_the_njit_functions_like_apply():
    from sim.preisach import PreisachModel

    model = PreisachModel.gaussian(n=30)
    rng = np.random.default_rng(4)
    u = np.clip(np.cumsum(rng.normal(0, 0.1, 500)), -1.2, 1.2)
    state = model.new_state("demagnetized")
    thr, ev, ist, fst = model.kernel_arrays(state)
    ka = model.kernel_arrays()
    assert ka.istate0.shape == (ka.istate_size,) and ka.fstate0.shape == (ka.fstate_size,)
    assert ka.total_weight == pytest.approx(model.total_weight)
    assert ka.istate0[0] == 0 and ka.fstate0[0] == pytest.approx(-model.total_weight)
    got = np.array([K.preisach_update(ist, fst, thr, ev, x) for x in u])
    np.testing.assert_array_equal(got, model.apply(u, state))
    # the state arrays of the public object are the same layout (rows of istate/fstate)
    np.testing.assert_array_equal(ist[: ist[0] + 2], state.istate[0, : ist[0] + 2])
