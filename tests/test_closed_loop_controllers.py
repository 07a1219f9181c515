"""The PID-type kernels against independent references, and the controller containers."""

import math
from types import SimpleNamespace

import control
import numpy as np
import pytest

from adrc_design.paper import paper_actuator, paper_hysteresis, paper_scenario
from sim.actuator import discretize
from sim.closed_loop import simulate
from sim.controllers import DiscreteLADRC, InverseFeedforwardPID, PIDController
from sim.metrics import compute_metrics
from sim.models import PiezoModel
from adrc_design.paper import paper_design

#: the nominal linear model the inverse feedforward inverts (the paper actuator: b, wn, the
#: elastic harmonic; prefilter at the paper tuning's wc = 4e7/9)
PAPER_NOMINAL = {"b_nom": 1.78e10, "wn_nom": 4e5 / 3, "prefilter_bandwidth": 4e7 / 9,
                 "harmonic": (4e5, 0.01, 4.4e5, 0.01)}

B, WN2, H, WC = 1.78e10, (4e5 / 3) ** 2, 1e-8, 4e7 / 9


def test_pid_loop_matches_independent_lti_simulation():
    """Plain PID (derivative on the measurement, filtered) without saturation or hysteresis
    equals a python-control simulation of the loop written here."""
    sc = paper_scenario(duration=200e-6, reference_gaps=False)
    wp = 1e6
    c = PIDController(kp=(3 * wp**2 - WN2) / B, ki=wp**3 / B, kd=3 * wp / B, tf=1 / (10 * wp), h=H)
    act = paper_actuator(u_max=math.inf)
    res = simulate(c, scenario=sc, model=PiezoModel(act, None))
    sig = sc.signals()
    d = discretize(act, H)
    Ad, Bu = d.Ad, d.Bd[:, 0]
    Cy = np.array([0, 0, 1.0, 0])
    a = c.tf / (c.tf + H)
    g = c.kd * (1 - a) / H
    # X = [xi (4), I, D, y_m(k-1)], inputs [r_c, d_in, n_fb]; y_m = Cy xi + n_fb
    nx = 7
    # D(k) = a D(k-1) - g (y_m(k) - y_m(k-1))  (k >= 1; y_m(-1) = y_m(0) = 0 here: rest, no noise)
    D_X = np.zeros(nx)
    D_X[5] = a
    D_X[:4] = -g * Cy
    D_X[6] = g
    D_U = np.array([0.0, 0.0, -g])
    U_X = D_X.copy()
    U_X[:4] -= c.kp * Cy
    U_X[4] = 1.0
    U_U = D_U + np.array([c.kp, 0.0, -c.kp])
    A = np.zeros((nx, nx))
    Bm = np.zeros((nx, 3))
    A[:4, :4] = Ad
    A[:4] += np.outer(Bu, U_X)
    Bm[:4] = np.outer(Bu, U_U)
    Bm[:4, 1] += Bu
    A[4, :4] = -c.ki * H * Cy
    A[4, 4] = 1.0
    Bm[4] = c.ki * H * np.array([1.0, 0.0, -1.0])
    A[5] = D_X
    Bm[5] = D_U
    A[6, :4] = Cy
    Bm[6, 2] = 1.0
    sysd = control.ss(A, Bm, np.vstack([np.r_[Cy, 0, 0, 0], U_X]), np.vstack([np.zeros(3), U_U]), dt=H)
    out = control.forced_response(sysd, T=sig.t, U=np.vstack([sig.r + sig.n_ref, sig.d_in, sig.n_fb]))
    np.testing.assert_allclose(res.x, out.outputs[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.u, out.outputs[1], rtol=0, atol=1e-9)
    assert np.max(np.abs(res.u)) > 0.1


@pytest.mark.slow
def test_inverse_feedforward_is_exact_for_an_exact_model():
    """Feedforward with a weak PID (poles at 1e5 rad/s, 5x below the 20 kHz reference: it only
    holds the undamped resonance from drifting), noise and disturbances off: with the true
    hysteresis as its nominal model the plant follows the ideal loop closely; the same
    feedforward without the hysteresis inverse is far off; one for a wrong density in between."""
    sc = paper_scenario(reference_gaps=False, input_disturbance=(), noise_amplitude=0.0, duration=190e-6)
    hm = paper_hysteresis()
    wp = 1e5
    weak = PIDController(kp=(3 * wp**2 - WN2) / B, ki=wp**3 / B, kd=3 * wp / B, tf=1 / (10 * wp), h=H)
    errs = {}
    for name, model in (("exact", hm), ("none", None), ("wrong", paper_hysteresis(saturation=0.5))):
        res = simulate(InverseFeedforwardPID(weak, **PAPER_NOMINAL, hysteresis=model), scenario=sc,
                       model=PiezoModel(paper_actuator(), hm))
        errs[name] = compute_metrics(res, sc, WC).errors_vs_ideal.nominal
    assert errs["exact"] < 0.05
    assert errs["none"] > 1000 * errs["exact"]
    assert errs["exact"] < errs["wrong"] < errs["none"]


def test_pid_prefilter_targets_the_ideal_loop():
    """A strong 2-DOF PID follows the prefiltered trajectory: its error against the ideal loop is
    far below its error against the raw reference (which carries the designed lag)."""
    sc = paper_scenario(duration=190e-6, input_disturbance=(), noise_amplitude=0.0)
    wp = WC
    c = PIDController(kp=(3 * wp**2 - WN2) / B, ki=wp**3 / B, kd=3 * wp / B, tf=1 / (10 * wp), h=H,
                      prefilter_bandwidth=WC)
    m = compute_metrics(simulate(c, scenario=sc, model=PiezoModel(paper_actuator(), None)), sc, WC)
    assert m.errors_vs_ideal.nominal < 0.01 < 1.0 < m.errors_vs_reference.nominal


def test_from_design_duck_typed():
    h, b0, wo, wc = H, B, 4e7 / 3, 4e7 / 9
    be = math.exp(-wo * h)
    mats = SimpleNamespace(Phi=np.array([[1, h, h * h / 2], [0, 1, h], [0, 0, 1]]),
                           Gamma=np.array([b0 * h * h / 2, b0 * h, 0]), H=np.array([1.0, 0, 0]))
    design = SimpleNamespace(h=h, b0=b0, k=np.array([wc**2, 2 * wc]), p_on="measured",
                             beta_current=np.array([1 - be**3, 1.5 / h * (1 - be) ** 2 * (1 + be),
                                                    (1 - be) ** 3 / h**2]),
                             discrete_matrices=lambda: mats)
    c = DiscreteLADRC.from_design(design)
    assert c.order == 2 and c.p_on == "measured" and c.b0 == b0
    np.testing.assert_array_equal(c.Phi, mats.Phi)
    assert not c.Phi.flags.writeable
    with pytest.raises(ValueError, match="discrete"):
        DiscreteLADRC.from_design(SimpleNamespace(h=None))


def test_from_real_design_if_available():
    adrc = pytest.importorskip("adrc_design")
    if not hasattr(adrc, "LADRCDesign"):
        pytest.skip("adrc_design.LADRCDesign not available yet")
    d = paper_design(h=H)
    c = DiscreteLADRC.from_design(d)
    be = math.exp(-d.wo * H)
    # closed form (Miklosovic, Radke & Gao 2006) for the current-estimator gains
    L_closed = [1 - be**3, 1.5 / H * (1 - be) ** 2 * (1 + be), (1 - be) ** 3 / H**2]
    np.testing.assert_allclose(c.L_c, L_closed, rtol=1e-9)
    # and it runs the same loop as the closed-form controller
    ref = DiscreteLADRC([[1, H, H * H / 2], [0, 1, H], [0, 0, 1]], [d.b0 * H * H / 2, d.b0 * H, 0],
                        [1, 0, 0], L_closed, [d.wc**2, 2 * d.wc], d.b0, H)
    sc = paper_scenario(duration=60e-6)
    a = simulate(c, scenario=sc, model=PiezoModel(paper_actuator(), paper_hysteresis()))
    b = simulate(ref, scenario=sc, model=PiezoModel(paper_actuator(), paper_hysteresis()))
    np.testing.assert_allclose(a.y, b.y, rtol=0, atol=1e-9)


@pytest.mark.parametrize("kw,exc,match", [
    ({"kp": -1.0}, ValueError, "kp"), ({"ki": float("nan")}, ValueError, "ki"),
    ({"h": 0.0}, ValueError, "h"), ({"kd": "1"}, TypeError, "kd"),
    ({"prefilter_bandwidth": -5.0}, ValueError, "prefilter_bandwidth"),
])
def test_pid_validation(kw, exc, match):
    args = {"kp": 1.0, "ki": 1.0, "h": H, **kw}
    with pytest.raises(exc, match=match):
        PIDController(**args)


def test_inverse_feedforward_validation():
    pid = PIDController(kp=1.0, ki=1.0, h=H)
    nominal = {"b_nom": 1.78e10, "wn_nom": 4e5 / 3, "prefilter_bandwidth": 4e7 / 9}
    with pytest.raises(TypeError, match="pid"):
        InverseFeedforwardPID(pid=1.0, **nominal)
    with pytest.raises(ValueError, match="b_nom"):
        InverseFeedforwardPID(pid, **{**nominal, "b_nom": 0.0})
    with pytest.raises(TypeError, match="harmonic"):
        InverseFeedforwardPID(pid, **nominal, harmonic=(1.0, 2.0))
    with pytest.raises(ValueError, match=r"harmonic\[1\]"):
        InverseFeedforwardPID(pid, **nominal, harmonic=(4e5, -0.01, 4.4e5, 0.01))
    assert InverseFeedforwardPID(pid, **nominal).h == H


def test_ladrc_validation():
    with pytest.raises(ValueError, match="p_on"):
        DiscreteLADRC(np.eye(3), [0, 0, 0], [1, 0, 0], [0, 0, 0], [1, 1], 1.0, H, p_on="y")
    with pytest.raises(ValueError, match="finite"):
        DiscreteLADRC(np.eye(3), [0, 0, np.inf], [1, 0, 0], [0, 0, 0], [1, 1], 1.0, H)
    with pytest.raises(ValueError, match="h"):
        DiscreteLADRC(np.eye(3), [0, 0, 0], [1, 0, 0], [0, 0, 0], [1, 1], 1.0, -H)
