"""LADRC against the two PI baselines on the paper scenario, nominal and drifted.

Baseline rules (documented here; the adrc_design level tunes the PI with ``analysis`` later):

* rule A, the literal PI baseline: a PI (no derivative, no hysteresis model) "tuned as well
  as the linear plant allows" = the gains that maximize the decay rate of the slowest pole of
  the small-signal closed loop (grid search below). The quasilinear plant has no viscous
  damping, so the best PI is barely stable (slowest pole about -1.7e3 1/s);
* rule B, a stronger model-free comparison: a 2-DOF PID placed at (s + wc)^3 on the nominal
  linear plant b/(s^2 + wn^2), derivative filter 1/(10 wc), reference prefilter wc^2/(s+wc)^2
  (the LADRC's ideal loop), i.e. the same closed-loop bandwidth as the paper's LADRC.

The model-based baseline is :class:`sim.controllers.InverseFeedforwardPID` with the NOMINAL
hysteresis model plus the same PI/PID. "+20 % drift" scales the plant's Preisach density by 1.2
while every controller keeps its tuning and model. All figures: compensation error against the
ideal loop (sim.metrics), in % of 0.7.
"""

import math

import numpy as np
import pytest

from adrc_design.paper import paper_hysteresis, paper_scenario
from sim.actuator import linearize
from sim.closed_loop import PlantVariation, simulate_batch
from sim.controllers import DiscreteLADRC, InverseFeedforwardPID, PIDController
from sim.metrics import compute_metrics_batch
from sim.models import PiezoModel
from adrc_design.paper import paper_actuator

#: the nominal linear model the inverse feedforward inverts (the paper actuator: b, wn, the
#: elastic harmonic; prefilter at the paper tuning's wc = 4e7/9)
PAPER_NOMINAL = {"b_nom": 1.78e10, "wn_nom": 4e5 / 3, "prefilter_bandwidth": 4e7 / 9,
                 "harmonic": (4e5, 0.01, 4.4e5, 0.01)}

B, WN2 = 1.78e10, (4e5 / 3) ** 2
WO, WC, H = 4e7 / 3, 4e7 / 9, 1e-8

pytestmark = pytest.mark.slow


def ladrc():
    be = math.exp(-WO * H)
    return DiscreteLADRC([[1, H, H * H / 2], [0, 1, H], [0, 0, 1]], [B * H * H / 2, B * H, 0],
                         [1, 0, 0], [1 - be**3, 1.5 / H * (1 - be) ** 2 * (1 + be), (1 - be) ** 3 / H**2],
                         [WC**2, 2 * WC], B, H)


def best_pi():
    """Rule A: PI gains maximizing the slowest decay rate of the linear closed loop."""
    lin = linearize(paper_actuator())
    A, Bu, C = lin.A, lin.B, lin.C

    def decay(kp, ki):
        Acl = np.zeros((5, 5))
        Acl[:4, :4] = A - kp * Bu @ C
        Acl[:4, 4] = Bu[:, 0]
        Acl[4, :4] = -ki * C[0]
        return -np.max(np.linalg.eigvals(Acl).real)

    d, kp, ki = max((decay(kp, ki), kp, ki) for kp in np.logspace(-2, 3, 41)
                    for ki in np.logspace(0, 9, 41))
    return d, PIDController(kp=kp, ki=ki, h=H)


def pole_placed_pid(wp, prefilter=None):
    """Rule B: (s + wp)^3 on b/(s^2 + wn^2): b kd = 3 wp, wn^2 + b kp = 3 wp^2, b ki = wp^3."""
    return PIDController(kp=(3 * wp**2 - WN2) / B, ki=wp**3 / B, kd=3 * wp / B, tf=1 / (10 * wp),
                         h=H, prefilter_bandwidth=prefilter)


@pytest.fixture(scope="module")
def runs():
    sc = paper_scenario()
    hm = paper_hysteresis()
    nominal, drift = PlantVariation(), PlantVariation(hysteresis_scale=1.2)
    lad = simulate_batch(ladrc(), scenario=sc, model=PiezoModel(paper_actuator(), hm),
                         plants=[nominal, drift])
    decay, pi = best_pi()
    pid = pole_placed_pid(WC, prefilter=WC)
    ctrls = [pi, InverseFeedforwardPID(pi, **PAPER_NOMINAL, hysteresis=hm), pid, InverseFeedforwardPID(pid, **PAPER_NOMINAL, hysteresis=hm)]
    base = simulate_batch(ctrls * 2, scenario=sc, model=PiezoModel(paper_actuator(), hm),
                          plants=[nominal] * 4 + [drift] * 4)
    m_lad = compute_metrics_batch(lad, sc, WC)
    m_base = compute_metrics_batch(base, sc, WC)
    names = ["pi", "inverse-pi", "pid", "inverse-pid"]
    out = {("ladrc", 1.0): m_lad[0], ("ladrc", 1.2): m_lad[1]}
    for i, name in enumerate(names):
        out[(name, 1.0)] = m_base[i]
        out[(name, 1.2)] = m_base[4 + i]
    return decay, out


def test_best_pi_is_barely_stable(runs):
    decay, _ = runs
    # no viscous damping: the best PI's slowest closed-loop pole is slower than the 500 us run
    assert 0 < decay < 1 / 500e-6


def test_ladrc_beats_both_baselines_of_rule_a(runs):
    _, m = runs
    lad = m[("ladrc", 1.0)].errors_vs_ideal
    for name in ("pi", "inverse-pi"):
        other = m[(name, 1.0)].errors_vs_ideal
        for fig in ("nominal", "disturbance", "max", "noise"):
            assert getattr(lad, fig) < 0.1 * getattr(other, fig), (name, fig)


def test_drift_hurts_the_model_based_baseline_more(runs):
    """Under +20 % drift LADRC's figures stay put; the inverse-feedforward baseline with the
    rule-B PID degrades by more. (With the rule-A PI, the inverse baseline's ~8 % error is
    dominated by the PI's lightly damped loop, and the drift moves it by a few % either way:
    there the feedforward's model error is not what limits it.)"""
    _, m = runs
    lad0, lad1 = m[("ladrc", 1.0)].errors_vs_ideal.nominal, m[("ladrc", 1.2)].errors_vs_ideal.nominal
    # LADRC keeps its tuning and does not notice the drift (within 5 %)
    assert abs(lad1 - lad0) < 0.05 * lad0
    d0, d1 = m[("ladrc", 1.0)].errors_vs_ideal.disturbance, m[("ladrc", 1.2)].errors_vs_ideal.disturbance
    assert abs(d1 - d0) < 0.05 * d0
    for name in ("inverse-pid",):
        inv0 = m[(name, 1.0)].errors_vs_ideal.nominal
        inv1 = m[(name, 1.2)].errors_vs_ideal.nominal
        assert inv1 - inv0 > abs(lad1 - lad0)


def test_rule_b_findings(runs):
    """What the model shows with an equally fast, model-based PID (reported, not tuned away):
    calibrated (nominal) model inversion beats LADRC in the nominal window, loses that lead
    by a factor > 2 under +20 % drift; the 2-DOF PID (stronger integral action at the same
    pole location) rejects the input steps better than the paper-tuned LADRC."""
    _, m = runs
    lad = m[("ladrc", 1.0)].errors_vs_ideal
    inv0 = m[("inverse-pid", 1.0)].errors_vs_ideal
    inv1 = m[("inverse-pid", 1.2)].errors_vs_ideal
    pid = m[("pid", 1.0)].errors_vs_ideal
    assert inv0.nominal < lad.nominal
    assert inv1.nominal > 2 * inv0.nominal
    assert pid.disturbance < lad.disturbance
    # both stay far below the 0.1 % mark the paper's LADRC is held to
    assert max(lad.nominal, pid.nominal, inv1.nominal) < 0.1
