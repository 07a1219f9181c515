"""Tests of sim.closed_loop: the compiled loop against independent references.

The LADRC gains are computed here in closed form (Miklosovic, Radke &
Gao 2006: ZOH model and current-estimator gains with all observer poles at exp(-wo h)), not
taken from the code under test.
"""

import math

import control
import numpy as np
import pytest
import scipy.linalg

from adrc_design.paper import paper_actuator, paper_hysteresis, paper_scenario
from sim.actuator import linearize
from sim.closed_loop import (
    BatchResult,
    PlantVariation,
    SimulationDivergedError,
    SimulationResult,
    simulate,
    simulate_batch,
)
from sim.controllers import DiscreteLADRC, PIDController
from sim.hysteresis.reference import RelayGrid
from sim.metrics import compute_metrics
from sim.hysteresis import demagnetizing_history
from sim.models import PiezoModel

B_PAPER = 1.78e10
WO, WC, H = 4e7 / 3, 4e7 / 9, 1e-8


def ladrc(wo=WO, wc=WC, b0=B_PAPER, h=H, p_on="estimate"):
    """Second-order discrete LADRC, closed-form current-estimator gains (Miklosovic, Radke & Gao 2006)."""
    be = math.exp(-wo * h)
    Lc = [1 - be**3, 1.5 / h * (1 - be) ** 2 * (1 + be), (1 - be) ** 3 / h**2]
    Phi = [[1, h, h * h / 2], [0, 1, h], [0, 0, 1]]
    Gam = [b0 * h * h / 2, b0 * h, 0]
    return DiscreteLADRC(Phi, Gam, [1, 0, 0], Lc, [wc**2, 2 * wc], b0, h, p_on=p_on)


def test_observer_poles_of_the_design():
    """The implemented update equations on the controller's own model have the observer poles
    exp(-wo h) (check an implementation against its design)."""
    eig = ladrc().closed_loop_on_model_eigenvalues()
    beta = math.exp(-WO * H)
    assert np.sum(np.abs(eig - beta) < 1e-4) == 3


def ladrc_any_order(n, wo, wc, b0=B_PAPER, h=H, p_on="estimate"):
    """Order-n discrete LADRC built here: ZOH chain of integrators, current-estimator gain by
    Ackermann's formula on the dual of (I - L H) Phi (all poles exp(-wo h)), k from (s + wc)^n."""
    m = n + 1
    Phi = scipy.linalg.expm(np.eye(m, k=1) * h)
    Gam = b0 * (scipy.linalg.expm(np.block([[np.eye(m, k=1), np.eye(m)[:, [n - 1]]],
                                            [np.zeros((1, m + 1))]]) * h)[:m, m])
    Hm = np.eye(m)[0]
    beta = math.exp(-wo * h)
    # in the states z_i h^i the model is the one with h = 1 (well conditioned for acker)
    Phi1 = scipy.linalg.expm(np.eye(m, k=1))
    L1 = np.asarray(control.acker(Phi1.T, (Hm @ Phi1)[:, None], [beta] * m)).ravel()
    L = L1 / h ** np.arange(m)
    k = np.array([math.comb(n, i) * wc ** (n - i) for i in range(n)])  # (s+wc)^n: k_1 = wc^n ...
    return DiscreteLADRC(Phi, Gam, Hm, np.asarray(L).ravel(), k, b0, h, p_on=p_on)


@pytest.mark.parametrize("order,p_on", [(2, "estimate"), (2, "measured"), (1, "estimate"), (3, "estimate")])
def test_linear_loop_matches_independent_lti_simulation(order, p_on):
    """Hysteresis off, no saturation: the kernel equals a python-control simulation of the same
    discrete loop, built here from the plant's exact ZOH and the controller equations."""
    sc = paper_scenario(duration=300e-6, output_disturbance=((120e-6, 0.01),),
                  reference_noise_windows=((60e-6, 90e-6),), feedback_noise_windows=((80e-6, 100e-6),))
    act = paper_actuator(u_max=math.inf)
    if order == 2:
        c = ladrc(p_on=p_on)
        # the closed form agrees with the general construction
        g = ladrc_any_order(2, WO, WC, p_on=p_on)
        np.testing.assert_allclose(g.L_c, c.L_c, rtol=1e-9)
        np.testing.assert_allclose(g.Gamma, c.Gamma, rtol=1e-12)
        res = simulate(c, scenario=sc, model=PiezoModel(act, None, 3))
    else:
        # orders 1 and 3 do not fit this relative-degree-2 plant: only very low gains keep the
        # loop stable (spectral radius checked below); the comparison is of implementations
        c = ladrc_any_order(order, 1e6, 3e5, b0=1e16)
        res = simulate(c, scenario=sc, model=PiezoModel(act, None, 3))
    sig = sc.signals()
    lin = linearize(act)
    n = 4
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = lin.A * H
    M[:n, n] = lin.B[:, 0] * H
    E = scipy.linalg.expm(M)
    Ad, Bd, Cp = E[:n, :n], E[:n, n], lin.C[0]
    Phi, Gam, Hm, Lc = (np.asarray(a) for a in (c.Phi, c.Gamma, c.H, c.L_c))
    m = Phi.shape[0]
    kk = np.asarray(c.k)
    # state X = [xi (4), z(k-1) (m), u(k-1)]; inputs U = [r_c, d_in, ym - C xi]
    nX = n + m + 1
    Z_X = np.zeros((m, nX))
    Z_U = np.zeros((m, 3))
    ILH = np.eye(m) - np.outer(Lc, Hm)
    Z_X[:, :n] = np.outer(Lc, Cp)
    Z_X[:, n:n + m] = ILH @ Phi
    Z_X[:, n + m] = ILH @ Gam
    Z_U[:, 2] = Lc
    # u = (k1 (r - z1) - k2 z2 - ... - kn zn - z_{n+1}) / b0
    Kz = np.r_[0.0 if p_on == "measured" else kk[0], kk[1:], 1.0] / c.b0
    U_X = -(Kz @ Z_X)
    U_U = -(Kz @ Z_U)
    U_U[0] += kk[0] / c.b0
    if p_on == "measured":
        U_X[:n] -= kk[0] / c.b0 * Cp
        U_U[2] -= kk[0] / c.b0
    A = np.zeros((nX, nX))
    Bm = np.zeros((nX, 3))
    A[:n, :n] = Ad
    A[:n] += np.outer(Bd, U_X)
    Bm[:n] = np.outer(Bd, U_U)
    Bm[:n, 1] += Bd
    A[n:n + m] = Z_X
    Bm[n:n + m] = Z_U
    A[n + m] = U_X
    Bm[n + m] = U_U
    assert np.max(np.abs(np.linalg.eigvals(A))) < 1.0 + 1e-12  # (marginally) stable loop
    Cout = np.vstack([np.r_[Cp, np.zeros(m + 1)], U_X])
    Dout = np.vstack([np.zeros(3), U_U])
    sysd = control.ss(A, Bm, Cout, Dout, dt=H)
    U = np.vstack([sig.r + sig.n_ref, sig.d_in, sig.d_out + sig.n_fb])
    out = control.forced_response(sysd, T=sig.t, U=U)
    x_lti, u_lti = out.outputs
    xs = max(1.0, np.max(np.abs(x_lti)))
    us = max(1.0, np.max(np.abs(u_lti)))
    np.testing.assert_allclose(res.x, x_lti, rtol=0, atol=1e-10 * xs)
    np.testing.assert_allclose(res.u, u_lti, rtol=0, atol=1e-9 * us)
    np.testing.assert_allclose(res.y, x_lti + sig.d_out, rtol=0, atol=1e-10 * xs)
    # not trivially zero
    assert np.max(np.abs(res.x)) > 1e-3 and np.max(np.abs(res.u)) > (0.1 if order == 2 else 0.0)


def test_position_equals_identity_plus_preisach_of_v_along_a_run():
    """x = v + s P[v - c] along a run, P from the relay-grid reference (independent): exactly
    where v is off the thresholds, within the jump where the solve holds v on one."""
    sc = paper_scenario(duration=120e-6)
    model = paper_hysteresis()
    scale, shift = 1.2, 0.03
    res = simulate(ladrc(), scenario=sc, model=PiezoModel(paper_actuator(), model),
                   plant=PlantVariation(hysteresis_scale=scale, hysteresis_shift=shift))
    u = res.v - shift
    thr = model.thresholds
    # inputs that sit on a threshold (up to the round-off of the shift) are snapped onto it
    near = thr[np.clip(np.searchsorted(thr, u), 1, thr.size - 1) - np.array([1, 0])[:, None]]
    idx = np.argmin(np.abs(near - u), axis=0)
    nearest = near[idx, np.arange(u.size)]
    on_thr = np.abs(nearest - u) < 1e-14
    u = np.where(on_thr, nearest, u)
    # samples where the solve stopped on a threshold while rising keep the relays there down:
    # that is the input just below the threshold (kernel docstring, jump convention)
    u_eff = u.copy()
    last = 0.0
    for k in range(u.size):
        if k > 0 and u[k] != u[k - 1]:
            last = u[k - 1]  # the previous distinct input: tells the direction of arrival
        if on_thr[k] and last < u[k]:
            u_eff[k] = np.nextafter(u[k], -np.inf)
    demag = demagnetizing_history(thr)
    grid = RelayGrid(thr, model.weights)
    p = grid.apply(np.concatenate([demag, u_eff]))[demag.size:]
    resid = res.x - res.v - scale * p
    # exact wherever v is not held on a threshold
    assert np.max(np.abs(resid[~on_thr])) < 1e-12
    # held on threshold t_m (x inside the jump of v + P[v] there): x lies inside that jump, i.e.
    # within the weight of the relays with a threshold at t_m (kernel jump convention)
    w = model.weights
    m = np.searchsorted(thr, u[on_thr])
    jump = 2 * scale * (w[m, :].sum(axis=1) + w[:, m].sum(axis=0))
    assert np.all(np.abs(resid[on_thr]) <= jump + 1e-12)
    assert on_thr.mean() < 0.5
    # the hysteresis is really exercised: P moves by a good fraction of its range
    assert np.ptp(p) > 0.3 * model.total_weight


def test_constant_input_disturbance_leaves_no_steady_state_error():
    """A constant input disturbance is part of the total disturbance the ESO estimates (the
    integral action of LADRC): the error decays to zero; without the extended state it stays."""
    sc = paper_scenario(duration=400e-6, reference_gaps=False, noise_amplitude=0.0,
                  input_disturbance=((200e-6, 0.4),))
    hm = paper_hysteresis()
    t = sc.time()
    late = t >= 300e-6
    # without the elastic harmonic the error vanishes to round-off
    res = simulate(ladrc(), scenario=sc, model=PiezoModel(paper_actuator(elastic_harmonic=False), hm))
    e = res.r - res.y
    peak = np.max(np.abs(e[(t >= 200e-6) & (t < 210e-6)]))
    assert peak > 1e-5
    assert np.max(np.abs(e[late])) < 1e-9 * peak
    # with it, the lightly damped harmonic mode (time constant 1/(0.01 wz) = 250 us) still rings
    # at a few 1e-6 but around zero: no offset
    res = simulate(ladrc(), scenario=sc, model=PiezoModel(paper_actuator(), hm))
    e = res.r - res.y
    peak = np.max(np.abs(e[(t >= 200e-6) & (t < 210e-6)]))
    offset = abs(np.mean(e[late]))
    assert offset < 2e-3 * peak
    # the same loop without the f estimate (L_c[2] = 0: a state observer + PD) keeps an offset
    c = ladrc()
    no_eso = DiscreteLADRC(c.Phi, c.Gamma, c.H, np.r_[c.L_c[:2], 0.0], c.k, c.b0, c.h)
    e2 = (lambda r: r.r - r.y)(simulate(no_eso, scenario=sc, model=PiezoModel(paper_actuator(), hm)))
    assert abs(np.mean(e2[late])) > 100 * offset
    assert np.ptp(e2[late]) < 0.2 * abs(np.mean(e2[late]))   # a steady offset, not a transient


def test_batch_equals_one_by_one_and_seeds():
    sc = paper_scenario(duration=150e-6, reference_noise_windows=((100e-6, 150e-6),))
    hm = paper_hysteresis()
    ctrls = [ladrc(), ladrc(wo=1.2e7, wc=4e6), ladrc(b0=1.5e10), ladrc(p_on="measured")]
    plants = [PlantVariation(), PlantVariation(hysteresis_scale=0.8), PlantVariation(b_scale=1.2),
              PlantVariation(hysteresis_shift=-0.05)]
    seeds = [0, 1, 2, 0]
    batch = simulate_batch(ctrls, scenario=sc, model=PiezoModel(paper_actuator(), hm), plants=plants,
                           seeds=seeds, chunk=3)
    assert isinstance(batch, BatchResult) and len(batch) == 4
    for i in range(4):
        one = simulate(ctrls[i], scenario=sc, model=PiezoModel(paper_actuator(), hm), plant=plants[i],
                       seed=seeds[i])
        assert isinstance(one, SimulationResult)
        for name in ("y", "u", "u_applied", "x", "v", "aux"):
            assert np.array_equal(getattr(one, name), getattr(batch, name)[i]), name
    # same seed, same result; another seed changes the noisy part only
    a = simulate(ctrls[0], scenario=sc, model=PiezoModel(paper_actuator(), hm), seed=5)
    b = simulate(ctrls[0], scenario=sc, model=PiezoModel(paper_actuator(), hm), seed=5)
    c = simulate(ctrls[0], scenario=sc, model=PiezoModel(paper_actuator(), hm), seed=6)
    assert np.array_equal(a.y, b.y) and np.array_equal(a.u, b.u)
    k0 = sc._index(100e-6)
    assert np.array_equal(a.y[:k0 + 1], c.y[:k0 + 1]) and not np.array_equal(a.y, c.y)


def test_broadcasting_and_time_first_results():
    sc = paper_scenario(duration=20e-6)
    res = simulate_batch(ladrc(), scenario=sc, model=PiezoModel(paper_actuator(), None),
                         plants=[PlantVariation(b_scale=s) for s in (0.9, 1.0, 1.1)])
    assert res.y.shape == (3, sc.n_steps) and res.t.shape == (sc.n_steps,)
    assert list(res.__dataclass_fields__)[0] == "t"
    assert not np.array_equal(res.y[0], res.y[2])
    assert list(res.trajectory(1).arrays())[0] == "t"
    np.testing.assert_array_equal(res.arrays()["y"][2], res.trajectory(2).y)
    with pytest.raises(IndexError):
        res.trajectory(3)


@pytest.mark.slow
def test_paper_tuning_compensation_error_and_substep_convergence():
    """Paper tuning on the paper scenario: compensation error in the undisturbed tracking window
    below 0.1 %, and the integration converges as the plant substep is halved.

    Holding the hysteresis force over a substep is a first-order splitting, so the error of the
    trajectory against a fine reference (32 substeps) must be non-zero and roughly halve with the
    substep (ratio 1.5-3). If substeps had no effect the error would be zero and this would fail.
    """
    sc = paper_scenario()
    runs = {n: simulate(ladrc(), scenario=sc, model=PiezoModel(paper_actuator(), paper_hysteresis(), n))
            for n in (1, 2, 4, 32)}
    ref = runs[32].x
    err = {n: float(np.max(np.abs(runs[n].x - ref))) for n in (1, 2, 4)}
    assert err[1] > 0.0
    assert 1.5 <= err[1] / err[2] <= 3.0 and 1.5 <= err[2] / err[4] <= 3.0
    figs = {}
    for n, res in runs.items():
        m = compute_metrics(res, sc, WC)
        figs[n] = np.array([m.errors_vs_ideal.nominal, m.errors_vs_ideal.disturbance,
                            m.errors_vs_ideal.noise, m.u_rms])
    assert figs[1][0] < 0.1
    # the paper's figures are already converged at one substep (to 0.1 % of their value)
    assert np.all(np.abs(figs[1] - figs[32]) <= 1e-3 * np.abs(figs[32]))


def test_observer_is_fed_the_applied_saturated_input():
    """Anti-windup of LADRC: the observer's input is the applied (clipped) u, not the computed one.

    An independent Python implementation of the current-estimator loop, driven by the recorded
    outputs, reproduces the kernel's controls only when fed the applied input; fed the raw u it
    does not (the check discriminates). Noise off so the measurement equals y.
    """
    sc = paper_scenario(duration=30e-6, noise_amplitude=0.0)
    ctl = ladrc()
    act = paper_actuator(u_max=0.3)  # saturates during the transient and the +0.5 step
    res = simulate(ctl, scenario=sc, model=PiezoModel(act, None))
    assert np.mean(res.u != res.u_applied) > 0.01

    def replay(feed_applied: bool) -> np.ndarray:
        Phi, Gam, H, L = (np.asarray(a, dtype=float) for a in (ctl.Phi, ctl.Gamma, ctl.H, ctl.L_c))
        k = np.asarray(ctl.k, dtype=float)
        q = np.zeros(Phi.shape[0])
        out = np.empty(res.y.size)
        for i, (r_i, y_i) in enumerate(zip(res.r, res.y)):
            z = q + L * (y_i - H @ q)
            u = (k[0] * (r_i - z[0]) - k[1:] @ z[1:-1] - z[-1]) / ctl.b0
            out[i] = u
            fed = res.u_applied[i] if feed_applied else u
            q = Phi @ z + Gam * fed
        return out

    np.testing.assert_allclose(replay(True), res.u, rtol=1e-9, atol=1e-9)
    assert np.max(np.abs(replay(False) - res.u)) > 1e-3


def test_divergence_is_reported_with_time_and_signal():
    # b0 ten times too small: the loop gain is far beyond the LADRC's upper gain margin; without
    # amplifier saturation the loop grows without bound
    with pytest.raises(SimulationDivergedError, match=r"t = .* us") as info:
        simulate(ladrc(b0=B_PAPER / 10), scenario=paper_scenario(duration=100e-6),
                 model=PiezoModel(paper_actuator(u_max=math.inf), None))
    err = info.value
    assert err.signal in ("position y", "control u", "controller state")
    assert 0 < err.time < 100e-6 and err.row == 0


def test_bad_arguments():
    sc = paper_scenario(duration=10e-6)
    with pytest.raises(ValueError, match="sample time"):
        simulate(ladrc(h=2e-8), scenario=sc, model=PiezoModel(paper_actuator(), None))
    with pytest.raises(TypeError, match="only DiscreteLADRC or only PID"):
        simulate_batch([ladrc(), PIDController(kp=1, ki=1, h=H)], scenario=sc,
                       model=PiezoModel(paper_actuator(), None))
    with pytest.raises(ValueError, match="length 1 or a common length"):
        simulate_batch([ladrc()] * 2, scenario=sc, model=PiezoModel(paper_actuator(), None),
                       seeds=[1, 2, 3])
    with pytest.raises(ValueError, match="substeps"):
        simulate(ladrc(), scenario=sc, model=PiezoModel(paper_actuator(), None, 0))
    with pytest.raises(TypeError, match="hysteresis"):
        simulate(ladrc(), scenario=sc, model=PiezoModel(paper_actuator(), 42))
    with pytest.raises(ValueError, match="hysteresis_scale"):
        PlantVariation(hysteresis_scale=0.0)
    with pytest.raises(ValueError, match="b0"):
        DiscreteLADRC(np.eye(3), [0, 0, 0], [1, 0, 0], [0, 0, 0], [1, 1], 0.0, H)
    with pytest.raises(ValueError, match="Phi"):
        DiscreteLADRC(np.eye(2), [0, 0, 0], [1, 0, 0], [0, 0, 0], [1, 1], 1.0, H)


def test_plot_returns_figure_and_uses_given_axes():
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    res = simulate(ladrc(), scenario=paper_scenario(duration=10e-6),
                   model=PiezoModel(paper_actuator(), None))
    fig = res.plot()
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    fig2 = Figure()
    axes = fig2.subplots(2, 1)
    assert res.plot(ax=axes) is fig2
    assert len(axes[0].lines) == 2 and len(axes[1].lines) == 2


def test_results_carry_the_ideal_loop_they_are_measured_against():
    """With ideal_wc the result carries y_ideal = wc^n/(s + wc)^n r (sim.metrics.ideal_closed_loop,
    computed here independently of the simulation), and the metrics use it: the same figures as
    passing wc, per batch row, and an error when neither is there."""
    from sim.metrics import compute_metrics_batch, ideal_closed_loop

    sc = paper_scenario(duration=60e-6)
    wcs = [WC, 0.5 * WC]
    res = simulate_batch([ladrc(), ladrc()], scenario=sc, model=PiezoModel(paper_actuator(), None),
                         ideal_wc=wcs)
    for i, w in enumerate(wcs):
        np.testing.assert_array_equal(res.y_ideal[i], ideal_closed_loop(res.r, w, sc.h, 2))
        assert res.trajectory(i).ideal_wc == w and "y_ideal" in res.trajectory(i).arrays()
    carried = compute_metrics_batch(res, sc)
    given = compute_metrics_batch(res, sc, np.array(wcs))
    assert repr(carried) == repr(given)  # repr: the 60 us run has no noise window (NaN figures)
    assert carried[0].errors_vs_ideal.nominal != carried[1].errors_vs_ideal.nominal
    plain = simulate(ladrc(), scenario=sc, model=PiezoModel(paper_actuator(), None))
    assert plain.y_ideal is None and "y_ideal" not in plain.arrays()
    with pytest.raises(ValueError, match="wc is needed"):
        compute_metrics(plain, sc)
