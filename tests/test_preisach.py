"""Properties of the compiled Preisach operator (sim.hysteresis), checked against the plain
relay-grid reference (sim.hysteresis.reference.RelayGrid) and against the hysteresis properties of
Mayergoyz (1991, ch. 1): wiping-out, return-point memory, congruency of minor loops, rate
independence."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.hysteresis import (
    PreisachModel,
    PreisachState,
    demagnetizing_history,
    everett_table,
    loop_characteristics,
    measure_forc,
)
from sim.hysteresis.reference import RelayGrid, memory_sequence_python

SETTINGS = settings(max_examples=40, deadline=None)


def random_model(seed, n=None, sparse=False):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 13)) if n is None else n
    # distinct thresholds, some negative, not equally spaced
    t = np.sort(rng.choice(np.linspace(-1.0, 1.0, 4 * n + 1), size=n, replace=False))
    w = np.tril(rng.uniform(0.0, 1.0, (n, n)))
    if sparse:
        w[rng.random((n, n)) < 0.5] = 0.0
    if w.sum() == 0:
        w[0, 0] = 1.0
    return PreisachModel(t, w / w.sum() * rng.uniform(0.5, 2.0))


def random_input(seed, model, length=200):
    """Random walk + jumps, with ~1/3 of the samples exactly on a threshold."""
    rng = np.random.default_rng(seed + 1)
    t = model.thresholds
    span = 1.3
    u = np.clip(np.cumsum(rng.normal(0.0, 0.3, length)), -span, span)
    jumps = rng.random(length) < 0.2
    u[jumps] = rng.uniform(-span, span, jumps.sum())
    on = rng.random(length) < 0.35
    u[on] = t[rng.integers(0, t.size, on.sum())]
    return u


# ---------------------------------------------------------------------------------------------
# agreement with the reference


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), sparse=st.booleans())
def test_agrees_with_relay_grid_including_on_threshold_inputs(seed, sparse):
    model = random_model(seed, sparse=sparse)
    u = random_input(seed, model)
    ref = RelayGrid(model.thresholds, model.weights).apply(u)
    y = model.apply(u)
    np.testing.assert_allclose(y, ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(memory_sequence_python(model.thresholds, model.weights, u), ref,
                               rtol=0, atol=1e-12)


def test_threshold_convention_single_relay():
    # one relay alpha = 0.5, beta = -0.5 (weight 1): up at u >= 0.5, down at u < -0.5
    model = PreisachModel(np.array([-0.5, 0.5]), np.array([[0.0, 0.0], [1.0, 0.0]]))
    u = np.array([0.4999, 0.5, -0.5, np.nextafter(-0.5, -1), 0.0, 0.5])
    np.testing.assert_array_equal(model.apply(u), [-1, 1, 1, -1, -1, 1])
    # a diagonal relay is the step +1 if u >= t
    step = PreisachModel(np.array([0.0]), np.array([[1.0]]))
    np.testing.assert_array_equal(step.apply(np.array([-1e-300, 0.0, -0.0, -1e-300])),
                                  [-1, 1, 1, -1])


def test_agrees_with_reference_on_the_default_gaussian_grid():
    model = PreisachModel.gaussian()
    rng = np.random.default_rng(5)
    u = np.concatenate([np.sin(np.linspace(0, 20, 300)) * np.linspace(1.1, 0.1, 300),
                        model.thresholds[rng.integers(0, 100, 200)]])
    ref = RelayGrid(model.thresholds, model.weights).apply(u)
    np.testing.assert_allclose(model.apply(u), ref, rtol=0, atol=1e-12)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_initial_states_agree_with_reference(seed):
    model = random_model(seed)
    u = random_input(seed, model, 80)
    # positive saturation: every relay up
    ref = RelayGrid(model.thresholds, model.weights)
    ref.relays[:] = 1.0
    np.testing.assert_allclose(model.apply(u, initial="positive"), ref.apply(u), atol=1e-12)
    # demagnetized: the reference driven by the documented demagnetizing history
    h = demagnetizing_history(model.thresholds, center=0.1)
    ref = RelayGrid(model.thresholds, model.weights)
    ref.apply(h)
    state = model.new_state("demagnetized", center=0.1)
    np.testing.assert_allclose(model.apply(u, state), ref.apply(u), atol=1e-12)
    # a given history
    hist = random_input(seed + 7, model, 30)
    ref = RelayGrid(model.thresholds, model.weights)
    ref.apply(hist)
    state = model.new_state("history", history=hist)
    np.testing.assert_allclose(model.apply(u, state), ref.apply(u), atol=1e-12)


@pytest.mark.parametrize("center", [0.0, 0.13, -0.4])
def test_demagnetized_state_is_the_staircase_along_s_equals_center(center):
    model = random_model(21, n=11) if center else PreisachModel.gaussian()
    state = model.new_state("demagnetized", center=center)
    # independent construction of the documented staircase: relay up iff (alpha + beta)/2 < c
    t = model.thresholds
    ref = RelayGrid(t, model.weights)
    ref.relays[:] = np.where(0.5 * (ref.alpha + ref.beta) < center, 1.0, -1.0)
    assert state.output == pytest.approx(ref.step(center), abs=1e-12)
    u = random_input(3, model, 60)
    np.testing.assert_allclose(model.apply(u, state), ref.apply(u), atol=1e-12)
    mem = model.new_state("demagnetized", center=center).memory()
    maxima, minima = mem[1::2], mem[2::2]
    assert mem[0] == 0 and (np.diff(maxima) < 0).all() and (np.diff(minima) > 0).all()


def test_demagnetized_gaussian_output_is_minus_the_weight_on_the_line():
    model = PreisachModel.gaussian()
    n = model.n
    # thresholds are symmetric, so s = 0 is the anti-diagonal j = n - 1 - i
    on_line = sum(model.weights[i, n - 1 - i] for i in range(n // 2, n))
    assert model.new_state("demagnetized").output == pytest.approx(-on_line, abs=1e-12)
    assert abs(on_line) < 0.01


# ---------------------------------------------------------------------------------------------
# hysteresis properties


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), reps=st.integers(1, 4))
def test_rate_independence(seed, reps):
    """Only the sequence of values matters: repeating samples and filling monotone steps with
    intermediate values leaves the outputs at the original samples unchanged."""
    model = random_model(seed)
    u = random_input(seed, model, 60)
    pieces, marks = [], []
    for k in range(u.size):
        if k > 0:
            pieces.append(np.linspace(u[k - 1], u[k], reps + 2)[1:-1])  # monotone fill
        pieces.append(np.full(reps, u[k]))  # repeats
        marks.append(sum(p.size for p in pieces) - 1)
    slow = np.concatenate(pieces)
    np.testing.assert_array_equal(model.apply(slow)[marks], model.apply(u))


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_wiping_out(seed):
    """An excursion that stays within [u_end, M] after the prefix is erased once the input
    reaches M: the memory equals that of prefix + [M]."""
    rng = np.random.default_rng(seed)
    model = random_model(seed)
    prefix = random_input(seed, model, 40)
    top = max(prefix[-1], 0.0) + rng.uniform(0.0, 0.6)
    excursion = rng.uniform(prefix[-1], top, 25)
    a, b = model.new_state(), model.new_state()
    model.apply(np.concatenate([prefix, excursion, [top]]), a)
    model.apply(np.concatenate([prefix, [top]]), b)
    np.testing.assert_array_equal(a.memory(), b.memory())
    tail = random_input(seed + 3, model, 40)
    np.testing.assert_array_equal(model.apply(tail, a), model.apply(tail, b))


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), rising=st.booleans())
def test_return_point_memory(seed, rising):
    """After a monotone move from a reversal u0 to u1, any excursion between u1 and u0 that
    returns to u1 restores the output and the memory exactly."""
    rng = np.random.default_rng(seed)
    model = random_model(seed)
    prefix = random_input(seed, model, 40)
    u1 = rng.uniform(-1.0, 1.0)
    sign = 1.0 if rising else -1.0
    # reach u1 from u0 = u1 + 0.5 (falling) for an upward excursion, from below for a downward one
    lead = np.concatenate([prefix, [u1 + sign * 0.5, u1]])
    excursion = u1 + sign * rng.uniform(0.0, 0.5, 30)
    state = model.new_state()
    y_before = model.apply(lead, state)[-1]
    mem_before = state.memory()
    y_after = model.apply(np.concatenate([excursion, [u1]]), state)[-1]
    assert y_after == y_before
    np.testing.assert_array_equal(state.memory(), mem_before)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_congruency_of_minor_loops(seed):
    """Minor loops between the same two consecutive extrema after different histories are
    congruent: their outputs differ by a constant (Mayergoyz 1991, theorem 1.2)."""
    rng = np.random.default_rng(seed)
    model = random_model(seed)
    ua, ub = np.sort(rng.uniform(-1.1, 1.1, 2))
    cycle = np.concatenate([np.linspace(ua, ub, 15), np.linspace(ub, ua, 15)[1:],
                            np.linspace(ua, ub, 15)[1:], np.linspace(ub, ua, 15)[1:]])
    h1 = random_input(seed, model, 30)
    h2 = random_input(seed + 11, model, 30)
    y1 = model.apply(np.concatenate([h1, [ua], cycle]))[-cycle.size:]
    y2 = model.apply(np.concatenate([h2, [ua], cycle]))[-cycle.size:]
    # from the first arrival at ub on, the loop is history-independent up to a shift
    d = (y1 - y2)[14:]
    np.testing.assert_allclose(d, d[0], rtol=0, atol=1e-12)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_output_bounds_and_saturation(seed):
    model = random_model(seed)
    w = model.total_weight
    u = random_input(seed, model, 200)
    y = model.apply(u)
    assert (np.abs(y) <= w * (1 + 1e-14)).all()
    # at or above the top threshold: positive saturation; below the bottom one: negative
    t = model.thresholds
    probe = np.concatenate([u, [t[-1]], u, [np.nextafter(t[0], -np.inf)]])
    y = model.apply(probe)
    assert y[u.size] == pytest.approx(w, abs=1e-12)
    assert y[-1] == pytest.approx(-w, abs=1e-12)
    assert np.all(y[:-1][probe[:-1] >= t[-1]] == pytest.approx(w, abs=1e-12))
    assert np.all(y[:-1][probe[:-1] < t[0]] == pytest.approx(-w, abs=1e-12))


# ---------------------------------------------------------------------------------------------
# batch, chunking, step


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), batch=st.integers(1, 7))
def test_batch_equals_loop_over_trajectories(seed, batch):
    model = random_model(seed)
    u = np.stack([random_input(seed + 13 * b, model, 120) for b in range(batch)])
    yb = model.apply(u)
    assert yb.shape == u.shape
    for b in range(batch):
        np.testing.assert_array_equal(yb[b], model.apply(u[b]))


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), cuts=st.lists(st.integers(0, 150), max_size=5))
def test_chunked_streaming_equals_one_pass(seed, cuts):
    model = random_model(seed)
    u = np.stack([random_input(seed, model, 150), random_input(seed + 1, model, 150)])
    whole = model.apply(u, model.new_state("demagnetized", batch=2))
    state = model.new_state("demagnetized", batch=2)
    edges = [0] + sorted(cuts) + [150]
    parts = [model.apply(u[:, a:b], state) for a, b in zip(edges[:-1], edges[1:])]
    np.testing.assert_array_equal(np.concatenate(parts, axis=1), whole)
    # the per-sample step gives the same as well
    state = model.new_state("demagnetized", batch=2)
    stepped = np.stack([model.step(state, u[:, k]) for k in range(60)], axis=1)
    np.testing.assert_array_equal(stepped, whole[:, :60])
    one = model.new_state()
    assert [model.step(one, x) for x in u[0, :20]] == list(model.apply(u[0, :20]))


def test_state_output_level_and_copy():
    model = random_model(3, n=8)
    state = model.new_state(batch=2)
    model.apply(np.array([[0.3, -0.2], [1.5, 1.5]]), state)
    assert state.output[1] == pytest.approx(model.total_weight)
    assert state.level[1] == model.n
    snap = state.copy()
    model.apply(np.array([[-2.0], [-2.0]]), state)
    assert snap.output[1] == pytest.approx(model.total_weight)
    np.testing.assert_allclose(state.output, -model.total_weight)


# ---------------------------------------------------------------------------------------------
# inverses


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_inverse_preisach_round_trip_on_reachable_outputs(seed):
    model = random_model(seed)
    u = random_input(seed, model, 150)
    y = model.apply(u, model.new_state("demagnetized"))
    u_inv = model.inverse(y, model.new_state("demagnetized"))
    np.testing.assert_array_equal(model.apply(u_inv, model.new_state("demagnetized")), y)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_inverse_preisach_unreachable_targets_go_to_the_next_attainable_output(seed):
    rng = np.random.default_rng(seed)
    model = random_model(seed)
    w = model.total_weight
    y = rng.uniform(-w, w, 100)
    u_inv = model.inverse(y)
    y_got = model.apply(u_inv)
    prev = np.concatenate([[-w], y_got[:-1]])
    # moves in the direction of the target and never stops short of it
    up, down = y > prev, y < prev
    assert (y_got[up] >= y[up] - 1e-12).all()
    assert (y_got[down] <= y[down] + 1e-12).all()


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_inverse_identity_plus_preisach_round_trip(seed):
    model = random_model(seed)
    # off the thresholds: a float x = v + P[v] cannot record whether v sat exactly on one (the
    # rounding of (v + y) - y may move it by an ulp to the other side)
    v = random_input(seed, model, 200)
    on = np.isin(v, model.thresholds)
    v[on] += 1e-9
    x = v + model.apply(v)
    np.testing.assert_allclose(model.inverse_identity_plus(x), v, rtol=0, atol=1e-12)
    # batch form
    vb = np.stack([v, v[::-1]])
    xb = vb + model.apply(vb)
    np.testing.assert_allclose(model.inverse_identity_plus(xb), vb, rtol=0, atol=1e-12)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_inverse_identity_plus_preisach_on_arbitrary_targets(seed):
    """x = v + P[v] holds to 1e-12, except inside a jump, where v is the jump's threshold and x
    lies between the two sides of the jump."""
    rng = np.random.default_rng(seed)
    model = random_model(seed)
    x = np.cumsum(rng.normal(0.0, 0.4, 150))
    state = model.new_state()
    for xk in x:
        before = state.copy()
        v = model.inverse_identity_plus(np.array([xk]), state)[0]
        resid = v + state.output - xk
        if abs(resid) > 1e-12:
            m = int(np.flatnonzero(model.thresholds == v)[0])
            lo = v + model.apply(np.array([np.nextafter(v, -np.inf)]), before.copy())[0]
            hi = v + model.apply(np.array([v]), before.copy())[0]
            assert lo - 1e-12 <= xk <= hi + 1e-12, (m, lo, xk, hi)


def test_inverse_identity_plus_is_continuous_through_a_jump():
    # one relay of weight 0.5 at alpha = 0.2, beta = -0.2: relay down x = v - 0.5 (v < 0.2),
    # relay up x = v + 0.5 (v >= -0.2); (I + P) jumps by 1 at v = 0.2 (rising) / v = -0.2
    model = PreisachModel(np.array([-0.2, 0.2]), np.array([[0.0, 0.0], [0.5, 0.0]]))
    x = np.array([-1.0, -0.4, -0.2, 0.5, 0.8, 0.4, -0.4, -0.8, 0.0])
    # by hand: -1 -> -0.5 (down); -0.4 -> 0.1; -0.2 -> 0.3 would switch but 0.3 - 1 < 0.2:
    # inside the jump, v = 0.2 (relay stays down); 0.5 likewise; 0.8 -> 0.3 (up); 0.4 -> -0.1;
    # -0.4 -> jump at -0.2 (stays up); -0.8 -> -0.3 (down); 0.0 -> jump at 0.2
    expected = [-0.5, 0.1, 0.2, 0.2, 0.3, -0.1, -0.2, -0.3, 0.2]
    v = model.inverse_identity_plus(x)
    np.testing.assert_allclose(v, expected, rtol=0, atol=1e-15)
    assert np.max(np.abs(np.diff(v))) <= np.max(np.abs(np.diff(x))) + 1e-15


# ---------------------------------------------------------------------------------------------
# FORC identification, Everett table


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), sparse=st.booleans())
def test_forc_identification_recovers_the_weights(seed, sparse):
    model = random_model(seed, sparse=sparse)
    forc = measure_forc(model)
    ident = PreisachModel.from_forc(forc)
    np.testing.assert_allclose(ident.weights, model.weights, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(ident.thresholds, model.thresholds)


def test_forc_of_the_default_gaussian_and_reference_outputs():
    model = PreisachModel.gaussian(n=30)
    forc = measure_forc(model)
    # each FORC value independently from the relay grid: up to the reversal input, then down
    i = 17
    ref = RelayGrid(model.thresholds, model.weights)
    path = np.concatenate([[forc.reversal_inputs[i]], forc.descent_inputs[i + 1::-1]])
    np.testing.assert_allclose(forc.outputs[i, i + 1::-1], ref.apply(path)[1:], atol=1e-12)
    assert np.isnan(forc.outputs[i, i + 2:]).all()
    ident = PreisachModel.from_forc(forc)
    np.testing.assert_allclose(ident.weights, model.weights, rtol=0, atol=1e-13)


def test_everett_table_against_direct_sum():
    model = random_model(9, n=7)
    e = everett_table(model.weights)
    w = model.weights
    for big in range(8):
        for small in range(8):
            direct = sum(w[i, j] for i in range(small, big) for j in range(small, i + 1))
            assert e[big, small] == pytest.approx(direct, abs=1e-14)
    np.testing.assert_allclose(PreisachModel.from_everett(model.thresholds, e).weights, w,
                               atol=1e-14)


def test_from_forc_rejects_data_with_a_negative_density():
    model = random_model(4, n=6)
    forc = measure_forc(model)
    bad = forc.outputs.copy()
    bad[3, 1] += 0.3  # a FORC that bends the wrong way
    with pytest.raises(ValueError, match="negative"):
        PreisachModel.from_forc(type(forc)(forc.thresholds, forc.reversal_inputs,
                                           forc.descent_inputs, bad))


# ---------------------------------------------------------------------------------------------
# densities and loop figures


def _major_loop_width_by_reference(model):
    # independent: relay grid stepped over the level midpoints, up from -sat and back down
    t = model.thresholds
    mids = np.concatenate([[t[0] - 1], 0.5 * (t[1:] + t[:-1]), [t[-1] + 1]])
    ref = RelayGrid(t, model.weights)
    up = ref.apply(mids)
    down = ref.apply(mids[::-1])[::-1]
    return np.max(down - up) / (up[-1] - up[0])


def test_default_gaussian_major_loop_is_15_percent_of_range():
    model = PreisachModel.gaussian()
    assert model.n == 100 and model.total_weight == pytest.approx(1.0, abs=1e-12)
    w_ref = _major_loop_width_by_reference(model)
    assert 0.145 <= w_ref <= 0.155
    lc = loop_characteristics(model)
    assert lc.major_width == pytest.approx(w_ref, abs=1e-12)
    # symmetric density: point-symmetric loops
    assert np.max(lc.asymmetry) < 1e-12
    # a density shifted in s gives asymmetric loops about u = 0
    shifted = loop_characteristics(PreisachModel.gaussian(n=40, s_center=0.2))
    assert np.max(shifted.asymmetry) > 0.05


def test_uniform_density_gives_rayleigh_loops_of_half_width():
    """Uniform density: Everett E(L levels) = w L^2 / 2 exactly, so the branches are parabolas
    and the maximal width is half the span for an even number of levels in the loop."""
    model = PreisachModel.uniform(n=40)
    spacing = 2.0 / 40
    amps = spacing * np.array([2, 4, 10, 20])  # loop ends at thresholds+half: 2a/spacing levels
    lc = loop_characteristics(model, amplitudes=amps, center=0.0)
    np.testing.assert_allclose(lc.width, 0.5, atol=1e-12)
    e = everett_table(model.weights)
    w_off = model.weights[1, 0]
    np.testing.assert_allclose(e[10, 3], w_off * 7**2 / 2, rtol=1e-12)


def test_gaussian_parameters_change_the_loop_width():
    narrow = loop_characteristics(PreisachModel.gaussian(n=40, r_width=0.05), amplitudes=[1.0])
    wide = loop_characteristics(PreisachModel.gaussian(n=40, r_width=0.3), amplitudes=[1.0])
    assert narrow.major_width < 0.1 < wide.major_width


def test_major_loop_record():
    model = PreisachModel.gaussian(n=50)
    rec = model.major_loop(points=100)
    assert rec.u.shape == rec.y.shape == rec.t.shape == (200,)
    assert rec.y[99] == pytest.approx(1.0) and rec.y[-1] == pytest.approx(-1.0)


# ---------------------------------------------------------------------------------------------
# bad input


def test_bad_inputs_raise_clear_errors():
    model = random_model(1, n=5)
    with pytest.raises(ValueError, match=r"u must be finite.*entry 2"):
        model.apply(np.array([0.0, 0.1, np.nan]))
    with pytest.raises(ValueError, match="u must be finite"):
        model.apply(np.array([[0.0, np.inf]]))
    with pytest.raises(ValueError, match="x must be finite"):
        model.inverse_identity_plus(np.array([-np.inf]))
    with pytest.raises(ValueError, match="strictly increasing"):
        PreisachModel(np.array([0.0, 0.0, 1.0]), np.eye(3))
    with pytest.raises(ValueError, match="strictly increasing"):
        PreisachModel(np.array([1.0, 0.0]), np.eye(2))
    with pytest.raises(ValueError, match=r"weights.*>= 0"):
        PreisachModel(np.array([0.0, 1.0]), np.array([[1.0, 0.0], [-0.1, 1.0]]))
    with pytest.raises(ValueError, match="above the diagonal"):
        PreisachModel(np.array([0.0, 1.0]), np.array([[1.0, 0.5], [0.1, 1.0]]))
    with pytest.raises(ValueError, match=r"shape \(N, N\)"):
        PreisachModel(np.array([0.0, 1.0]), np.eye(3))
    with pytest.raises(ValueError, match="thresholds must be finite"):
        PreisachModel(np.array([0.0, np.nan]), np.eye(2))
    with pytest.raises(TypeError, match="real numbers"):
        model.apply(np.array(["a", "b"]))
    with pytest.raises(ValueError, match=r"shape \(time,\) or \(batch, time\)"):
        model.apply(np.zeros((2, 2, 2)))
    state = model.new_state(batch=3)
    with pytest.raises(ValueError, match="3"):
        model.apply(np.zeros((2, 10)), state)
    with pytest.raises(ValueError, match="batch"):
        model.apply(np.zeros(10), state)
    with pytest.raises(ValueError, match="one trajectory"):
        model.apply(np.zeros((1, 10)), model.new_state())
    with pytest.raises(ValueError, match="different Preisach model"):
        random_model(2, n=5).apply(np.zeros(3), model.new_state())
    with pytest.raises(TypeError, match="PreisachState"):
        model.apply(np.zeros(3), state={"k": 0})
    with pytest.raises(ValueError, match="output range"):
        model.inverse(np.array([0.0, 2 * model.total_weight]))
    with pytest.raises(ValueError, match="initial must be one of"):
        model.new_state("virgin")
    with pytest.raises(ValueError, match="batch"):
        model.new_state(batch=0)
    with pytest.raises(ValueError, match="r_width"):
        PreisachModel.gaussian(r_width=-1.0)
    with pytest.raises(ValueError, match="u must be a scalar"):
        model.step(model.new_state(), np.zeros(2))
    assert isinstance(model.new_state(), PreisachState)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), cut=st.integers(0, 120))
def test_inverses_stream_in_chunks_like_one_pass(seed, cut):
    model = random_model(seed)
    rng = np.random.default_rng(seed)
    x = np.stack([np.cumsum(rng.normal(0, 0.3, 120)) for _ in range(3)])
    whole = model.inverse_identity_plus(x, model.new_state(batch=3))
    state = model.new_state(batch=3)
    parts = [model.inverse_identity_plus(x[:, :cut], state),
             model.inverse_identity_plus(x[:, cut:], state)]
    np.testing.assert_array_equal(np.concatenate(parts, axis=1), whole)
    y = model.apply(x)  # reachable targets
    whole = model.inverse(y)
    state = model.new_state(batch=3)
    parts = [model.inverse(y[:, :cut], state), model.inverse(y[:, cut:], state)]
    np.testing.assert_array_equal(np.concatenate(parts, axis=1), whole)
