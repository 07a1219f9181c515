"""Baselines: the PI rule on the piezo plant and on a damped plant, the pole-placed PID, and the
controller state space against the simulation kernel."""

import math

import numpy as np
import pytest

from adrc_design.baselines import (
    BASELINE_NAMES,
    PI_BASELINES,
    pid_controller_ss,
    pole_placed_pid,
    tune_pi,
)
from adrc_design.paper import paper_actuator, paper_case, paper_scenario
from sim.models import PiezoModel

B, WN = 1.78e10, 4e5 / 3
WC, H = 4e7 / 9, 1e-8


def _piezo():
    from sim.actuator import linearize_ss

    return linearize_ss(paper_actuator())


@pytest.fixture(scope="module")
def paper_pi():
    return paper_case().build_baselines().pi


def test_no_pi_reaches_45_degrees_on_the_piezo_plant(paper_pi):
    """Routh on b/(s^2 + wn^2) with a PI: s^3 + 0 s^2 + (wn^2 + b kp) s + b ki has no s^2 term,
    so only the harmonic's 1 % damping can stabilize; the rule falls back to the most damped PI."""
    p = paper_pi
    assert p.feasible is False and p.rule == "decay"
    assert 0 < p.n_stable < p.n_candidates
    assert p.best_stable_phase_margin_deg < 5.0
    assert p.margins.closed_loop_stable
    assert 0 < p.phase_margin_deg < 5.0 and p.ms > 20
    # barely stable: the slowest pole is slower than the 500 us run
    assert 0 < p.decay_rate < 1 / 500e-6
    # the stiffness kp raises moves the primary resonance wn sqrt(1 + kp) up to the harmonic's
    # damped mode (3 wn ... 3.3 wn): that is where the damping comes from
    assert 3.0 * WN < WN * math.sqrt(1 + p.kp) < 3.5 * WN
    assert "No PI reaches" in p.describe()


def test_pi_decay_is_a_local_optimum(paper_pi):
    """Independent check of the fallback: the kernel's discrete PI loop on the actuator's linear
    model, zero-order-hold discretized here with scipy, decays fastest at the chosen gains.
    (Discrete, not continuous: with ~0.5 % damping the ZOH's half-sample lag moves the decay
    rate of the 3.5e5 rad/s poles by ~100 1/s.)"""
    import scipy.signal

    from sim.actuator import linearize

    lin = linearize(paper_actuator())
    Ad, Bd, Cd, _, _ = scipy.signal.cont2discrete((lin.A, lin.B, lin.C, lin.D), H)

    def decay(kp, ki):
        # x' = Ad x + Bd u, u = kp e + I, I' = I + ki h e, e = -C x
        A = np.zeros((5, 5))
        A[:4, :4] = Ad - kp * Bd @ Cd
        A[:4, 4] = Bd[:, 0]
        A[4, :4] = -ki * H * Cd[0]
        A[4, 4] = 1.0
        return -math.log(np.max(np.abs(np.linalg.eigvals(A)))) / H

    d0 = decay(paper_pi.kp, paper_pi.ki)
    assert d0 == pytest.approx(paper_pi.decay_rate, rel=1e-3)
    for fkp, fki in ((1.05, 1), (0.95, 1), (1, 1.1), (1, 0.9), (1.05, 1.05), (0.95, 0.95)):
        assert decay(paper_pi.kp * fkp, paper_pi.ki * fki) < d0 * 1.001


def test_pi_bandwidth_rule_on_a_damped_plant():
    """On wn^2/(s^2 + 1.4 wn s + wn^2) PIs can reach 45 deg: the rule returns the largest
    crossover with PM >= 45 deg; python-control's margin() on the continuous loop agrees and the
    constraint is active (a faster integral gain loses the phase margin)."""
    import control

    w = 1e5
    P = control.tf([w * w], [1, 1.4 * w, w * w])
    p = tune_pi(P, h=H)
    assert p.feasible and p.rule == "bandwidth"
    assert p.phase_margin_deg >= 45.0
    _, pm, _, wcg = control.margin(control.tf([p.kp, p.ki], [1, 0]) * P)
    assert pm == pytest.approx(p.phase_margin_deg, abs=0.5)
    assert wcg == pytest.approx(p.crossover_rad_s, rel=0.01)
    _, pm_faster, _, _ = control.margin(control.tf([p.kp, 1.5 * p.ki], [1, 0]) * P)
    assert pm_faster < 45.0


def test_pi_rule_bad_input():
    with pytest.raises(ValueError, match="phase_margin_deg"):
        tune_pi(_piezo(), h=H, phase_margin_deg=95)
    with pytest.raises(ValueError, match="kp_grid"):
        tune_pi(_piezo(), h=H, kp_grid=[-1.0])
    with pytest.raises(ValueError, match="h must be"):
        tune_pi(_piezo(), h=0.0)
    # a grid where no PI stabilizes (pure integrators of tiny gain are unstable here)
    with pytest.raises(ValueError, match=r"no PI among the 2 candidate gains \(kp in \[0, 0\], "
                                         r"ki in \[1, 10\] 1/s\) stabilizes"):
        tune_pi(_piezo(), h=H, kp_grid=[0.0], ki_grid=[1.0, 10.0])


def test_pole_placed_pid_places_the_nominal_poles():
    """(s + wc)^3 on b/(s^2 + wn^2): b kd = 3 wc, wn^2 + b kp = 3 wc^2, b ki = wc^3; the
    closed loop with a fast derivative filter has its three slow poles near -wc."""
    p = pole_placed_pid(WC, b=B, wn=WN, h=H, plant=_piezo())
    assert B * p.kd == pytest.approx(3 * WC)
    assert WN**2 + B * p.kp == pytest.approx(3 * WC**2)
    assert B * p.ki == pytest.approx(WC**3)
    assert p.tf == pytest.approx(1 / (10 * WC))
    # continuous characteristic polynomials built here with numpy, C = kp + ki/s + kd s/(tf s + 1)
    def roots(tf):
        num_c = np.polyadd(np.polymul([p.kp, p.ki], [tf, 1]), [p.kd, 0, 0])
        den_c = np.polymul([1, 0], [tf, 1])
        return np.roots(np.polyadd(np.polymul(den_c, [1, 0, WN**2]), B * num_c))

    # unfiltered: exactly the triple pole at -wc (np.roots resolves a triple root to ~eps^(1/3))
    r0 = roots(0.0)
    assert np.allclose(r0.real, -WC, rtol=1e-3) and np.max(np.abs(r0.imag)) < 1e-3 * WC
    # the 1/(10 wc) filter moves the dominant pair to ~0.68 wc (the third pole to ~4.7 wc)
    slow = np.sort(np.abs(roots(p.tf)))[:2]
    assert np.all(slow > 0.5 * WC) and np.all(slow < 1.0 * WC)
    assert np.all(roots(p.tf).real < 0)
    assert p.closed_loop_stable and p.phase_margin_deg > 30
    with pytest.raises(ValueError, match="kp >= 0"):
        pole_placed_pid(1e4, b=B, wn=WN, h=H)


def test_pid_state_space_matches_the_kernel():
    """The controller state space (analysis input) reproduces the simulation kernel's PID,
    with and without prefilter, on the linear plant (hysteresis off, no noise, no saturation)."""
    import control

    from sim.closed_loop import simulate
    from sim.controllers import PIDController

    sc = paper_scenario(duration=20e-6, noise_amplitude=0.0, input_disturbance=())
    act = paper_actuator(u_max=math.inf)
    for pre in (None, WC):
        p = pole_placed_pid(WC, b=B, wn=WN, h=H, prefilter_bandwidth=pre)
        res = simulate(PIDController(kp=p.kp, ki=p.ki, kd=p.kd, tf=p.tf, h=H,
                                     prefilter_bandwidth=pre),
                       scenario=sc, model=PiezoModel(act, None))
        # feed the recorded y back through the controller ss: u must agree
        C = pid_controller_ss(p.kp, p.ki, H, p.kd, p.tf, pre)
        resp = control.forced_response(C, T=res.t, U=np.vstack([res.r, res.y]))
        u = np.asarray(resp.outputs).ravel()
        # the kernel skips the derivative update at k = 0 (D(0) = 0): compare from k = 1 on,
        # after the derivative state has forgotten it
        k0 = 50
        assert np.max(np.abs(u[k0:] - res.u[k0:])) < 1e-6 * np.max(np.abs(res.u))


def test_baseline_set():
    bl = paper_case().build_baselines()
    from sim.controllers import InverseFeedforwardPID, PIDController

    assert set(PI_BASELINES) <= set(BASELINE_NAMES)
    c = bl.controllers()
    assert isinstance(c["pi"], PIDController) and c["pi"].kd == 0
    assert isinstance(c["inverse-pi"], InverseFeedforwardPID)
    assert c["inverse-pi"].pid == c["pi"] and c["inverse-pi"].hysteresis is bl.hysteresis
    assert c["inverse-pid"].pid == c["pid"] and c["pid"].prefilter_bandwidth == bl.wc
    with pytest.raises(ValueError, match="baseline must be one of"):
        bl.controller("lqr")
    d = bl.to_dict()
    assert d["pi"]["rule"] == "decay" and d["pi_baselines"] == ["pi", "inverse-pi"]
