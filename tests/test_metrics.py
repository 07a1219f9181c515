"""Tests of sim.metrics: the exact ideal closed loop, the windows and the figures."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from adrc_design.paper import paper_actuator, paper_scenario
from sim.closed_loop import simulate
from sim.controllers import DiscreteLADRC
from sim.metrics import (
    WINDOW_NAMES,
    compute_metrics,
    compute_metrics_batch,
    ideal_closed_loop,
)
from sim.models import PiezoModel

WC, H = 4e7 / 9, 1e-8


def test_ideal_step_response_closed_form():
    # ZOH is exact for a held step: y = 1 - (1 + wc t) exp(-wc t) (order 2, closed form)
    t = np.arange(2000) * H
    y = ideal_closed_loop(np.ones_like(t), WC, H, hold="zoh")
    np.testing.assert_allclose(y, 1 - (1 + WC * t) * np.exp(-WC * t), atol=1e-12)
    # order 3: y = 1 - exp(-wt) (1 + wt + (wt)^2 / 2)
    y3 = ideal_closed_loop(np.ones_like(t), WC, H, order=3, hold="zoh")
    wt = WC * t
    np.testing.assert_allclose(y3, 1 - np.exp(-wt) * (1 + wt + wt**2 / 2), atol=1e-12)


def test_ideal_ramp_response_foh_exact_and_zoh_half_sample_late():
    # FOH is exact for a ramp r = t: y = t - 2/wc + (t + 2/wc) exp(-wc t) (partial fractions)
    t = np.arange(5000) * H
    y = ideal_closed_loop(t, WC, H, hold="foh")
    exact = t - 2 / WC + (t + 2 / WC) * np.exp(-WC * t)
    np.testing.assert_allclose(y, exact, rtol=0, atol=1e-15)
    # the held (ZOH) ramp lags it by h/2 once settled
    yz = ideal_closed_loop(t, WC, H, hold="zoh")
    np.testing.assert_allclose((y - yz)[-100:], H / 2, rtol=1e-6)


def test_discrete_ladrc_on_its_nominal_plant_follows_the_foh_ideal():
    """Why the FOH ideal: the discrete LADRC on the ideal double integrator (b = b0, no spring,
    no harmonic, no hysteresis) tracks it within 1e-3 %, the ZOH ideal only within ~0.06 %."""
    wo = 3 * WC
    b0 = 1.78e10
    be = math.exp(-wo * H)
    c = DiscreteLADRC([[1, H, H * H / 2], [0, 1, H], [0, 0, 1]], [b0 * H * H / 2, b0 * H, 0],
                      [1, 0, 0], [1 - be**3, 1.5 / H * (1 - be) ** 2 * (1 + be), (1 - be) ** 3 / H**2],
                      [WC**2, 2 * WC], b0, H)
    sc = paper_scenario(reference_gaps=False, input_disturbance=(), noise_amplitude=0.0, duration=190e-6)
    act = paper_actuator(elastic_harmonic=False, wn=1e-3, b=b0)
    res = simulate(c, scenario=sc, model=PiezoModel(act, None))
    foh = compute_metrics(res, sc, WC).errors_vs_ideal.nominal
    zoh = compute_metrics(res, sc, WC, hold="zoh").errors_vs_ideal.nominal
    assert foh < 1e-3
    # half a sample at the peak slope of the 0.7-amplitude 20 kHz reference, in % of 0.7
    half = 100 * (2 * math.pi * 20e3) * H / 2
    assert zoh == pytest.approx(half, rel=0.1)


def _fake(sc, y, u=None, ua=None):
    r = sc.reference_samples()
    u = np.zeros_like(r) if u is None else u
    return SimpleNamespace(t=sc.time(), r=r, y=y, u=u, u_applied=u if ua is None else ua)


def test_figures_follow_the_windows():
    sc = paper_scenario()
    r = sc.reference_samples()
    t = sc.time()
    masks = sc.window_masks()
    y = r.copy()
    # plant an error of known size in one sample of each window
    marks = {"nominal": (100e-6, 0.0007), "disturbance": (22e-6, 0.0014), "noise": (310e-6, 0.00007)}
    for name, (tm, err) in marks.items():
        k = int(round(tm / sc.h))
        assert masks[name][k]
        y[k] -= err
    ua = np.clip(np.where(t < 1e-6, 2.0, 0.1), -1, 1)
    u = np.where(t < 1e-6, 2.0, 0.1)
    m = compute_metrics(_fake(sc, y, u, ua), sc, WC)
    f = m.errors_vs_reference
    assert f.nominal == pytest.approx(0.1) and f.disturbance == pytest.approx(0.2)
    assert f.noise == pytest.approx(0.01) and f.max == pytest.approx(0.2)
    assert m.u_max == 2.0
    assert m.u_rms == pytest.approx(math.sqrt(np.mean(u**2)))
    assert m.saturated_fraction == pytest.approx(100 / sc.n_steps)
    assert m.saturated_time == pytest.approx(1e-6)
    d = m.to_dict()
    assert set(d["errors_vs_ideal_pct"]) == set(WINDOW_NAMES)
    assert {"errors_vs_reference_pct", "u_max", "u_rms", "saturated_fraction"} <= set(d)
    # against the ideal loop the planted error adds to the (large) tracking lag of r itself
    assert m.errors_vs_ideal.nominal > 1.0


def test_batch_metrics_per_row():
    sc = paper_scenario(duration=200e-6)
    r = sc.reference_samples()
    y = np.stack([r, r - 0.0007, r + 0.0014])
    res = SimpleNamespace(t=sc.time(), r=r, y=y, u=np.zeros_like(y), u_applied=np.zeros_like(y))
    ms = compute_metrics_batch(res, sc, WC)
    assert [round(m.errors_vs_reference.nominal, 9) for m in ms] == [0.0, 0.1, 0.2]
    assert np.isnan(ms[0].errors_vs_reference.noise)   # no noise window in 200 us
    with pytest.raises(ValueError, match="samples"):
        compute_metrics_batch(res, paper_scenario(duration=100e-6), WC)
    with pytest.raises(ValueError, match="one trajectory"):
        compute_metrics(res, sc, WC)


@pytest.mark.parametrize("kw,match", [({"wc": 0.0}, "wc"), ({"h": -1.0}, "h"),
                                      ({"order": 0}, "order"), ({"hold": "tustin"}, "hold")])
def test_ideal_bad_arguments(kw, match):
    args = {"r": np.ones(4), "wc": WC, "h": H, **kw}
    with pytest.raises(ValueError, match=match):
        ideal_closed_loop(**args)
