"""Plant models of the closed loop (sim.models) against independent loops written here.

The reference loops are plain Python: the plant's zero-order hold from
``scipy.signal.cont2discrete`` (on scipy's own realization of the transfer function), the
controller from ``LADRCDesign(...).runtime()`` stepped sample by sample, and the project's
open-loop hysteresis operators (``PreisachModel.step``, ``PrandtlIshlinskii.apply``) in series.
None of them shares code with the compiled kernel.
"""

import math
import threading

import numpy as np
import pytest
from scipy.signal import cont2discrete, tf2ss

from adrc_design import LADRCDesign
from sim.closed_loop import (
    BatchResult,
    PlantVariation,
    SimulationDivergedError,
    SimulationResult,
    simulate,
    simulate_batch,
)
from sim.controllers import DiscreteLADRC
from sim.hysteresis import PrandtlIshlinskii, PreisachModel
from sim.hysteresis._kernels import preisach_update
from sim.models import MAX_DELAY, LTIModel, PiezoModel
from sim.references import SineReference
from sim.scenario import Scenario

#: a third-order stage with a resonance near 3e4 rad/s: (s + 1000)(s^2 + 3000 s + 9e8) below, a zero at -5e4
NUM, DEN, H = [2e9, 1e14], [1, 4000, 9.03e8, 9e11], 1e-6
#: an LADRC for it: b0 the high-frequency gain, bandwidths above the resonance at 3e4 rad/s
DESIGN = LADRCDesign(order=2, b0=2e9, wo=1.6e5, wc=4e4, h=H)


def scenario(duration=4e-3, **kw):
    """A sine with input and output disturbance steps and both noises, h = 1 us."""
    base = dict(h=H, duration=duration, reference=SineReference(amplitude=0.5, frequency=500.0),
                input_disturbance=((2e-3, 0.1),), output_disturbance=((3e-3, 0.01),),
                noise_amplitude=1e-4, feedback_noise_windows=((1e-3, 2e-3),),
                reference_noise_windows=((1.5e-3, 2.5e-3),))
    base.update(kw)
    return Scenario(**base)


def independent_loop(ss, design, sc, *, u_min=None, u_max=None, hysteresis=None, delay=0,
                     scale=1.0, shift=0.0, b_scale=1.0, seed=None):
    """The closed loop in plain Python: scipy's ZOH of ``ss``, ``design.runtime()``, the operator.

    Chain per sample (sim.models): u_a from the runtime (it clips), u_d = u_a(k - delay),
    v = s H[u_d + d_in - c] (or u_d + d_in), x(k) = C xi(k) + D v(k-1), xi <- Ad xi + Bd v.
    Returns the output x and the applied control.
    """
    Ad, Bd, Cd, Dd, _ = cont2discrete(ss, sc.h, method="zoh")
    Bd, Dd = Bd[:, 0] * b_scale, float(Dd[0, 0]) * b_scale
    sig = sc.signals(seed)
    ctl = design.runtime(u_min=u_min, u_max=u_max)
    if isinstance(hysteresis, PreisachModel):
        state = hysteresis.new_state("demagnetized")
        op = lambda u: scale * hysteresis.step(state, u - shift)  # noqa: E731
    elif isinstance(hysteresis, PrandtlIshlinskii):
        drifted = PrandtlIshlinskii(hysteresis.radii, scale * hysteresis.weights, hysteresis.a0)
        pstate = drifted.new_state()
        op = lambda u: float(drifted.apply(np.array([u - shift]), pstate)[0])  # noqa: E731
    else:
        op = lambda u: u  # noqa: E731
    line = [0.0] * delay
    xi = np.zeros(Ad.shape[0])
    v_prev = 0.0
    x = np.empty(sc.n_steps)
    ua = np.empty(sc.n_steps)
    for k in range(sc.n_steps):
        x[k] = float(Cd[0] @ xi) + Dd * v_prev
        ua[k] = ctl.step(sig.r[k] + sig.n_ref[k], x[k] + sig.d_out[k] + sig.n_fb[k])
        line.append(ua[k])
        v = op(line.pop(0) + sig.d_in[k])
        xi = Ad @ xi + Bd * v
        v_prev = v
    return x, ua


def tf_ss():
    return tf2ss(NUM, DEN)


def assert_close(res, ref, tol=1e-9):
    x, ua = ref
    scale = max(1.0, float(np.max(np.abs(x))))
    np.testing.assert_allclose(res.x, x, rtol=0, atol=tol * scale)
    np.testing.assert_allclose(res.u_applied, ua, rtol=0, atol=tol * max(1.0, float(np.max(np.abs(ua)))))


def test_third_order_tf_plant_equals_the_independent_loop():
    sc = scenario()
    model = LTIModel.from_tf(NUM, DEN, u_min=-1, u_max=1)
    res = simulate(DiscreteLADRC.from_design(DESIGN), scenario=sc, model=model)
    assert_close(res, independent_loop(tf_ss(), DESIGN, sc, u_min=-1, u_max=1))
    # the loop does its job (not a trivially small signal): tracks the sine to a few percent
    assert np.max(np.abs(res.x)) > 0.45 and np.max(np.abs(res.r - res.y)) < 0.1
    # the model's fields mean what sim.models says: u_applied clipped, v = u_a + d_in here
    np.testing.assert_array_equal(res.v, res.u_applied + sc.input_disturbance_signal())
    assert np.all(res.u_min == -1) and np.all(res.u_max == 1)


@pytest.mark.parametrize("variation", [PlantVariation(),
                                       PlantVariation(hysteresis_scale=1.2, hysteresis_shift=0.05,
                                                      b_scale=0.9)])
def test_input_preisach_hysteresis_equals_the_open_loop_operator_in_series(variation):
    sc = scenario()
    hyst = PreisachModel.gaussian(n=30)
    model = LTIModel.from_tf(NUM, DEN, u_min=-1, u_max=1, hysteresis=hyst)
    res = simulate(DiscreteLADRC.from_design(DESIGN), scenario=sc, model=model, plant=variation)
    ref = independent_loop(tf_ss(), DESIGN, sc, u_min=-1, u_max=1, hysteresis=hyst,
                           scale=variation.hysteresis_scale, shift=variation.hysteresis_shift,
                           b_scale=variation.b_scale)
    assert_close(res, ref)
    # the hysteresis is exercised: its output takes many levels and differs from its input
    assert np.unique(res.v).size > 20
    assert np.max(np.abs(res.v - (res.u_applied + sc.input_disturbance_signal()))) > 0.05


def test_input_prandtl_ishlinskii_hysteresis_delay_and_asymmetric_limits():
    sc = scenario()
    pi_op = PrandtlIshlinskii(np.linspace(0.0, 0.3, 6), np.full(6, 0.1), a0=0.6)
    model = LTIModel.from_tf(NUM, DEN, u_min=-0.3, u_max=0.4, hysteresis=pi_op, delay=3)
    var = PlantVariation(hysteresis_scale=0.8, hysteresis_shift=-0.02)
    res = simulate(DiscreteLADRC.from_design(DESIGN), scenario=sc, model=model, plant=var)
    ref = independent_loop(tf_ss(), DESIGN, sc, u_min=-0.3, u_max=0.4, hysteresis=pi_op, delay=3,
                           scale=0.8, shift=-0.02)
    assert_close(res, ref)
    # both limits are reached
    assert res.u_applied.min() == -0.3 and res.u_applied.max() == 0.4
    assert np.mean(res.u != res.u_applied) > 0.01


@pytest.mark.parametrize("plant,delay", [("tf", 2), ("ideal", 20)])
def test_input_delay_is_a_shift_register(plant, delay):
    sc = scenario()
    if plant == "tf":
        # the lightly damped plant at the tuning above tolerates two samples (three diverge)
        model, ss, design = LTIModel.from_tf(NUM, DEN, delay=delay), tf_ss(), DESIGN
    else:
        model = LTIModel.ideal(2e9, 2, delay=delay)
        ss = (np.eye(2, k=1), np.array([[0.0], [2e9]]), np.array([[1.0, 0.0]]), np.zeros((1, 1)))
        design = LADRCDesign(order=2, b0=2e9, wo=4e4, wc=1e4, h=H)
    res = simulate(DiscreteLADRC.from_design(design), scenario=sc, model=model)
    assert_close(res, independent_loop(ss, design, sc, delay=delay))
    # v(k) is the input applied delay samples before (plus this sample's d_in)
    d_in = sc.input_disturbance_signal()
    np.testing.assert_array_equal(res.v[delay:], res.u_applied[:-delay] + d_in[delay:])
    assert np.all(res.v[:delay] == d_in[:delay])
    assert np.max(np.abs(res.x)) > 0.3


def test_biproper_plant_sees_the_held_input_through_its_feedthrough():
    """num of the same degree as den: x(k) = C xi(k) + D v(k-1) (sampled before the new input)."""
    sc = scenario()
    num = [0.05, 300.0, 2e9, 1e14]
    model = LTIModel.from_tf(num, DEN, u_min=-1, u_max=1)
    assert model.D == 0.05
    res = simulate(DiscreteLADRC.from_design(DESIGN), scenario=sc, model=model)
    assert_close(res, independent_loop(tf2ss(num, DEN), DESIGN, sc, u_min=-1, u_max=1))
    # the feedthrough is seen: the same loop without it differs by about D |v|
    plain = simulate(DiscreteLADRC.from_design(DESIGN), scenario=sc, model=model.replace(D=0.0))
    assert np.max(np.abs(res.x - plain.x)) > 1e-3


def test_first_and_eighth_order_plants():
    sc = scenario()
    # first order b / (s + a) with a first-order LADRC
    d1 = LADRCDesign(order=1, b0=1e4, wo=1.2e5, wc=3e4, h=H)
    m1 = LTIModel.from_tf([1e4], [1.0, 100.0], u_min=-50, u_max=50)
    r1 = simulate(DiscreteLADRC.from_design(d1), scenario=sc, model=m1)
    assert_close(r1, independent_loop(tf2ss([1e4], [1.0, 100.0]), d1, sc, u_min=-50, u_max=50))
    assert np.max(np.abs(r1.r - r1.y)) < 0.1
    # eighth order: a dominant mode w0^2 / (s^2 + w0 s + w0^2) in series with three fast,
    # well damped second-order modes (unit DC gain), realized here as a cascade
    w0 = 1e4
    blocks = [(w0, 0.5)] + [(w, 0.7) for w in (3e5, 5e5, 8e5)]
    A = np.zeros((8, 8))
    B = np.zeros(8)
    for i, (w, z) in enumerate(blocks):
        j = 2 * i
        A[j, j + 1] = 1.0
        A[j + 1, j] = -w * w
        A[j + 1, j + 1] = -2 * z * w
        if i == 0:
            B[j + 1] = w * w
        else:
            A[j + 1, j - 2] = w * w  # driven by the previous block's output
    C = np.zeros(8)
    C[6] = 1.0
    m8 = LTIModel(A, B, C, 0.0, u_min=-5, u_max=5)
    assert m8.order == 8
    d8 = LADRCDesign(order=2, b0=w0 * w0, wo=8e4, wc=2e4, h=H)
    r8 = simulate(DiscreteLADRC.from_design(d8), scenario=sc, model=m8)
    assert_close(r8, independent_loop((A, B[:, None], C[None, :], np.zeros((1, 1))), d8, sc,
                                      u_min=-5, u_max=5))
    assert np.max(np.abs(r8.x)) > 0.45 and np.max(np.abs(r8.r - r8.y)) < 0.2


def test_zoh_of_the_ideal_plant_is_the_closed_form_and_balancing_keeps_the_io_map():
    b, h = 1.78e10, 1e-8
    Phi, Gam = LTIModel.ideal(b, 2).zoh(h)
    np.testing.assert_allclose(Phi, [[1, h], [0, 1]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(Gam, [b * h * h / 2, b * h], rtol=1e-14)
    # the tf model's (balanced) ZOH has the Markov parameters C Phi^k Gamma of scipy's
    model = LTIModel.from_tf(NUM, DEN)
    Phi, Gam = model.zoh(H)
    Cb = model.output_row()
    Ad, Bd, Cd, _, _ = cont2discrete(tf_ss(), H, method="zoh")
    for k in range(6):
        mine = Cb @ np.linalg.matrix_power(Phi, k) @ Gam
        ref = (Cd @ np.linalg.matrix_power(Ad, k) @ Bd)[0, 0]
        assert mine == pytest.approx(ref, rel=1e-12)


def test_rows_of_a_batch_equal_the_runs_alone_bit_for_bit():
    """Per-row models (kinds, orders, hysteresis, delay, limits), controllers, variations and
    seeds in one batch: every row equals the same run alone."""
    from adrc_design.paper import paper_actuator, paper_hysteresis

    sc = scenario(duration=2e-3)
    pre = PreisachModel.gaussian(n=20)
    pi_op = PrandtlIshlinskii(np.linspace(0.0, 0.2, 4), np.full(4, 0.1))
    rows = [
        (DESIGN, LTIModel.from_tf(NUM, DEN, u_min=-1, u_max=1), PlantVariation(), 0),
        (DESIGN, LTIModel.from_tf(NUM, DEN, hysteresis=pre, u_min=-1, u_max=1),
         PlantVariation(hysteresis_scale=1.2, hysteresis_shift=0.05, b_scale=0.9), 1),
        (DESIGN, LTIModel.from_tf(NUM, DEN, hysteresis=pi_op, delay=2, u_min=-0.5, u_max=0.9),
         PlantVariation(hysteresis_scale=0.7), 2),
        (LADRCDesign(order=2, b0=2e9, wo=1.6e5, wc=4e4, h=H), LTIModel.ideal(2e9, 2),
         PlantVariation(b_scale=1.3), 0),
        (LADRCDesign(order=1, b0=1e4, wo=4e4, wc=1e4, h=H), LTIModel.from_tf([1e4], [1, 100]),
         PlantVariation(), 3),
        (LADRCDesign(order=3, b0=1e14, wo=1e5, wc=2e4, h=H), LTIModel.ideal(1e14, 3),
         PlantVariation(), 1),
        (LADRCDesign(order=2, b0=1.78e10, wo=4e5, wc=1e5, h=H),
         PiezoModel(paper_actuator(elastic_harmonic=False), paper_hysteresis(), substeps=2),
         PlantVariation(hysteresis_scale=1.1), 0),
    ]
    ctrls = [DiscreteLADRC.from_design(d) for d, _, _, _ in rows]
    models = [m for _, m, _, _ in rows]
    plants = [p for _, _, p, _ in rows]
    seeds = [s for _, _, _, s in rows]
    batch = simulate_batch(ctrls, scenario=sc, model=models, plants=plants, seeds=seeds,
                           chunk=3, on_divergence="record")
    assert isinstance(batch, BatchResult) and len(batch) == len(rows)
    assert not batch.diverged.any()
    for i in range(len(rows)):
        one = simulate(ctrls[i], scenario=sc, model=models[i], plant=plants[i], seed=seeds[i])
        assert isinstance(one, SimulationResult)
        for name in ("y", "u", "u_applied", "x", "v", "aux"):
            assert np.array_equal(getattr(one, name), getattr(batch, name)[i]), (i, name)
        assert batch.trajectory(i).model is models[i] and batch.model[i] is models[i]
    # the rows differ (each its own plant): not one trajectory repeated
    assert len({batch.y[i].tobytes() for i in range(len(rows))}) == len(rows)


def test_record_divergence_keeps_the_other_rows_and_says_when_and_why():
    sc = scenario(duration=2e-3, input_disturbance=(), noise_amplitude=0.0)
    model = LTIModel.from_tf(NUM, DEN)  # no limits: an unstable loop grows without bound
    good = DiscreteLADRC.from_design(DESIGN)
    bad = DiscreteLADRC.from_design(DESIGN.replace(b0=DESIGN.b0 / 20))
    rec = simulate_batch([good, bad, good], scenario=sc, model=model, seeds=[0, 1, 2],
                         on_divergence="record")
    ref = simulate_batch([good, good], scenario=sc, model=model, seeds=[0, 2])
    for name in ("y", "u", "u_applied", "x", "v", "aux"):
        assert np.array_equal(getattr(rec, name)[[0, 2]], getattr(ref, name)), name
    assert rec.diverged.tolist() == [False, True, False]
    err = rec.divergence[1]
    assert rec.divergence[0] is None and isinstance(err, SimulationDivergedError)
    assert err.row == 1 and 0 < err.time < sc.duration
    k = int(round(err.time / sc.h))
    assert err.signal in ("position y", "control u", "controller state")
    # defined up to the divergence, NaN after it
    assert np.all(np.isfinite(rec.u[1, :k])) and np.all(np.isnan(rec.u_applied[1, k:]))
    assert np.all(np.isnan(rec.x[1, k + 1:])) and np.all(np.isnan(rec.y[1, k + 1:]))
    if err.signal == "position y":
        assert not abs(rec.x[1, k]) <= 1e3 and rec.x[1, k] == err.value
    # the same row alone: the same record; and the default raises naming the row and time
    alone = simulate(bad, scenario=sc, model=model, seed=1, on_divergence="record")
    assert alone.diverged and alone.divergence.time == err.time
    with pytest.raises(SimulationDivergedError) as info:
        simulate_batch([good, bad, good], scenario=sc, model=model, seeds=[0, 1, 2])
    assert info.value.row == 1 and info.value.time == err.time


def test_the_model_is_required_and_the_actuator_keywords_are_gone():
    from adrc_design.paper import paper_actuator, paper_scenario

    sc = paper_scenario(duration=1e-6)
    ctrl = DiscreteLADRC.from_design(LADRCDesign(order=2, b0=1.78e10, wo=4e7 / 3, wc=4e7 / 9,
                                                 h=sc.h))
    with pytest.raises(TypeError, match="model"):
        simulate(ctrl, scenario=sc)
    with pytest.raises(TypeError, match="actuator"):
        simulate(ctrl, scenario=sc, model=PiezoModel(paper_actuator(), None),
                 actuator=paper_actuator())
    with pytest.raises(TypeError, match="hysteresis"):
        simulate_batch([ctrl], scenario=sc, model=PiezoModel(paper_actuator(), None),
                       hysteresis=None)


def test_threads_run_batches_side_by_side_with_the_same_results():
    """The kernel releases the GIL; concurrent calls from threads give the results of one call."""
    sc = scenario(duration=1e-3)
    models = [LTIModel.from_tf(NUM, DEN, hysteresis=PreisachModel.gaussian(n=20)),
              LTIModel.from_tf(NUM, DEN)]
    ctrl = DiscreteLADRC.from_design(DESIGN)
    ref = simulate_batch([ctrl], scenario=sc, model=models, seeds=[4, 5])
    outs = [None, None]

    def work(i):
        outs[i] = simulate(ctrl, scenario=sc, model=models[i], seed=4 + i)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for i in range(2):
        assert np.array_equal(outs[i].y, ref.y[i])


def test_preisach_update_equals_the_record_operator_on_and_off_thresholds():
    rng = np.random.default_rng(3)
    model = PreisachModel.gaussian(n=25)
    u = np.concatenate([rng.uniform(-1.2, 1.2, 400), rng.choice(model.thresholds, 200),
                        np.cumsum(rng.normal(0, 0.05, 400))])
    state = model.new_state("demagnetized")
    ka = model.kernel_arrays(state)
    ist, fst = ka.istate0.copy(), ka.fstate0.copy()
    y = np.array([preisach_update(ist, fst, ka.thresholds, ka.everett, float(v)) for v in u])
    np.testing.assert_array_equal(y, model.apply(u, state))
    np.testing.assert_array_equal(ist, state.istate[0])


@pytest.mark.parametrize("make,exc,match", [
    (lambda: LTIModel(np.eye(9), np.ones(9), np.ones(9)), ValueError, r"1 to 8 states, got 9"),
    (lambda: LTIModel(np.zeros((2, 3)), [1, 1], [1, 1]), ValueError, r"A must be a square"),
    (lambda: LTIModel(np.eye(2), [1, 1, 1], [1, 1]), ValueError, r"B must have shape \(2,\)"),
    (lambda: LTIModel(np.eye(2), [1, 1], [1, np.nan]), ValueError, r"C must be finite"),
    (lambda: LTIModel(np.eye(2), [1, 1], [1, 1], D=[1, 2]), ValueError, r"D must be a scalar"),
    (lambda: LTIModel("abc", [1], [1]), TypeError, r"A must be an array of real numbers"),
    (lambda: LTIModel.from_tf([1, 2, 3], [1, 2]), ValueError, r"proper: deg num = 2 > deg den = 1"),
    (lambda: LTIModel.from_tf([1], [1, np.inf]), ValueError, r"den must be finite"),
    (lambda: LTIModel.from_tf([np.nan], [1, 1]), ValueError, r"num must be finite"),
    (lambda: LTIModel.from_tf([1], [0, 1, 1]), ValueError, r"den\[0\]"),
    (lambda: LTIModel.from_tf([1], [3.0]), ValueError, r"degree 1 to 8"),
    (lambda: LTIModel.from_tf([1], np.ones(10)), ValueError, r"degree 1 to 8 .* got degree 9"),
    (lambda: LTIModel.from_tf([1], [1, 1], delay=-1), ValueError, r"delay must be in \[0, "),
    (lambda: LTIModel.from_tf([1], [1, 1], delay=MAX_DELAY + 1), ValueError, r"delay must be in"),
    (lambda: LTIModel.from_tf([1], [1, 1], delay=1.5), TypeError, r"delay must be an integer"),
    (lambda: LTIModel.from_tf([1], [1, 1], u_min=1, u_max=1), ValueError, r"u_min must be < u_max"),
    (lambda: LTIModel.from_tf([1], [1, 1], u_min=2, u_max=-1), ValueError, r"u_min must be < u_max"),
    (lambda: LTIModel.from_tf([1], [1, 1], u_max=math.nan), ValueError, r"NaN"),
    (lambda: LTIModel.from_tf([1], [1, 1], u_max="1"), TypeError, r"u_max must be a real number"),
    (lambda: LTIModel.from_tf([1], [1, 1], hysteresis="P"), TypeError, r"hysteresis must be"),
    (lambda: LTIModel.ideal(0.0, 2), ValueError, r"b must be finite and non-zero"),
    (lambda: LTIModel.ideal(1.0, 9), ValueError, r"order must be in \[1, 8\]"),
    (lambda: LTIModel.ideal(1.0, 2.0), TypeError, r"order must be an integer"),
    (lambda: PiezoModel("piezo", None), TypeError, r"actuator must be a sim.actuator.PiezoParameters"),
])
def test_bad_model_arguments_name_the_parameter_and_its_range(make, exc, match):
    with pytest.raises(exc, match=match):
        make()


def test_bad_simulation_arguments():
    sc = scenario(duration=1e-4)
    ctrl = DiscreteLADRC.from_design(DESIGN)
    model = LTIModel.from_tf(NUM, DEN)
    with pytest.raises(ValueError, match="on_divergence must be 'raise' or 'record'"):
        simulate(ctrl, scenario=sc, model=model, on_divergence="ignore")
    with pytest.raises(TypeError, match="model entries must be LTIModel or PiezoModel"):
        simulate_batch([ctrl], scenario=sc, model=[model, "tf"])
    with pytest.raises(ValueError, match="length 1 or a common length"):
        simulate_batch([ctrl] * 3, scenario=sc, model=[model, model])
    with pytest.raises(TypeError, match="simulate takes one model"):
        simulate(ctrl, scenario=sc, model=[model])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jump_fast_path_is_the_solve_without_the_call(seed):
    """identity_plus_jump_outputs: inside the jump of v + P[v] at a bound of the current level
    the solve returns that bound and leaves the memory alone, and only there (the closed-loop
    kernel skips the call on exactly these inputs)."""
    from sim.hysteresis._kernels import (
        identity_plus_jump_outputs,
        identity_plus_level_bounds,
        inverse_identity_plus_preisach,
    )

    rng = np.random.default_rng(seed)
    model = PreisachModel.gaussian(n=30)
    hits = {"up": 0, "down": 0}
    for _ in range(40):
        state = model.new_state("history", history=rng.uniform(-1.2, 1.2, 30))
        ka = model.kernel_arrays(state)
        out, lo, hi = identity_plus_level_bounds(ka.istate0, ka.fstate0, ka.thresholds)
        y_up, y_dn = identity_plus_jump_outputs(ka.istate0, ka.fstate0, ka.thresholds, ka.everett)
        # inputs inside, at the edges of and beyond both jumps
        cands = []
        if np.isfinite(y_up):
            cands += [hi + out + f * (y_up - out) for f in (0.0, 0.3, 0.999999, 1.0, 1.2)]
        if np.isfinite(y_dn):
            cands += [lo + out - f * (out - y_dn) for f in (1e-9, 0.3, 0.999999, 1.0, 1.2)]
        for x in cands:
            ist, fst = ka.istate0.copy(), ka.fstate0.copy()
            v = inverse_identity_plus_preisach(ist, fst, ka.thresholds, ka.everett, x)
            same = np.array_equal(ist[:ist[0] + 2], ka.istate0[:ka.istate0[0] + 2])
            vs = x - out
            if vs >= hi and x - y_up < hi:
                assert v == hi and same
                hits["up"] += 1
            elif vs < lo and x - y_dn >= lo:
                assert v == lo and same
                hits["down"] += 1
            elif not (lo <= vs < hi):
                assert not same  # the level changes: the kernel must call the solve
    assert hits["up"] > 20 and hits["down"] > 20


def test_noise_is_the_seeded_stream_drawn_inside_the_windows():
    """Scenario.noise (from noise_samples) is the stream written here: two generators spawned
    from the seed, each drawing only the samples of its windows, in time order."""
    sc = scenario()
    n_ref, n_fb = sc.noise(7)
    g_ref, g_fb = (np.random.default_rng(s) for s in np.random.SeedSequence(7).spawn(2))
    t = sc.time()
    for x, g, windows in ((n_ref, g_ref, sc.reference_noise_windows),
                          (n_fb, g_fb, sc.feedback_noise_windows)):
        on = np.zeros(sc.n_steps, dtype=bool)
        for a, b in windows:
            on[(t >= a - 1e-9 * sc.h) & (t < b - 1e-9 * sc.h)] = True
        ref = np.zeros(sc.n_steps)
        ref[on] = g.uniform(-sc.noise_amplitude, sc.noise_amplitude, int(on.sum()))
        np.testing.assert_array_equal(x, ref)
        assert on.sum() > 100
