"""Figures of the paper's demonstration: data plotted, events marked, axes handling."""

import numpy as np
import pytest

from adrc_design.paper import paper_design, paper_scenario
from adrc_design.paper import paper_actuator, paper_hysteresis
from adrc_design.studies.figures import (
    plot_error_and_control,
    plot_error_comparison,
    plot_hysteresis_compensation,
    plot_reference,
)
from adrc_design.studies.simulation import make_controller
from sim.models import PiezoModel

DESIGN = paper_design(h=1e-8)


@pytest.fixture(scope="module")
def run():
    from sim.closed_loop import simulate

    sc = paper_scenario()
    return sc, simulate(make_controller("ladrc", DESIGN), scenario=sc,
                        model=PiezoModel(paper_actuator(), paper_hysteresis()))


def _linear_residual(u, y):
    # relative RMS residual of the best straight line y ~ a u + c
    A = np.vstack([u, np.ones_like(u)]).T
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    return np.sqrt(np.mean((y - A @ coef) ** 2)) / np.std(y)


def test_reference_figure(run):
    from matplotlib.figure import Figure

    sc, _ = run
    fig = plot_reference(sc)
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    line = ax.lines[0]
    np.testing.assert_array_equal(line.get_ydata(), sc.reference_samples())
    # the four segment boundaries (gaps) are marked
    vlines = [ln for ln in ax.lines[1:] if ln.get_linestyle() == ":"]
    assert sorted(float(ln.get_xdata()[0]) for ln in vlines) == pytest.approx(
        [t * 1e6 for t in sc.boundaries])


def test_fig4_hysteresis_inside_linear_outside(run):
    """Fig. 4 of the paper: the actuator's internal map v -> x is a wide hysteresis loop, the
    closed-loop map r -> y is nearly linear (what remains is the designed phase lag)."""
    _, res = run
    fig = plot_hysteresis_compensation(res)
    a, b = fig.axes
    np.testing.assert_array_equal(a.lines[0].get_xdata(), res.v)
    np.testing.assert_array_equal(a.lines[0].get_ydata(), res.x)
    np.testing.assert_array_equal(b.lines[0].get_xdata(), res.r)
    inner = _linear_residual(res.v, res.x)
    outer = _linear_residual(res.r, res.y)
    assert inner > 0.05 and outer < 0.5 * inner


def test_fig5_errors_controls_and_events(run):
    from sim.metrics import ideal_closed_loop

    sc, res = run
    fig = plot_error_and_control(res, sc, DESIGN.wc, order=DESIGN.order)
    a, b, c = fig.axes[:3]
    e = 100 * (ideal_closed_loop(res.r, DESIGN.wc, sc.h) - res.y) / 0.7
    np.testing.assert_allclose(a.lines[0].get_ydata(), e)
    np.testing.assert_allclose(b.lines[0].get_ydata(), 100 * (res.r - res.y) / 0.7)
    np.testing.assert_array_equal(c.lines[0].get_ydata(), res.u)
    # events on every panel: 3 disturbance steps (dashed), 4 boundaries (dotted),
    # 4 noise windows (shaded)
    for ax in (a, b, c):
        dashed = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
        dotted = [ln for ln in ax.lines if ln.get_linestyle() == ":"]
        assert len(dashed) == len(sc.input_disturbance) == 3
        assert len(dotted) == 4
        assert len(ax.patches) == 4
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "input disturbance step" in labels and "feedback noise" in labels


def test_axes_handling(run):
    from matplotlib.figure import Figure

    sc, res = run
    fig = Figure()
    axes = fig.subplots(1, 2)
    assert plot_hysteresis_compensation(res, ax=axes) is fig
    with pytest.raises(ValueError, match="ax must hold 2 axes"):
        plot_hysteresis_compensation(res, ax=axes[0])
    with pytest.raises(ValueError, match="results must not be empty"):
        plot_error_comparison({}, sc, DESIGN.wc, order=DESIGN.order)


def test_error_comparison_envelope(run):
    sc, res = run
    fig = plot_error_comparison({"ladrc": res, "again": res}, sc, DESIGN.wc, order=DESIGN.order,
                                block=1e-6)
    ax = fig.axes[0]
    steps = [ln for ln in ax.lines if ln.get_label() in ("ladrc", "again")]
    assert len(steps) == 2
    env = steps[0].get_ydata()
    assert env.size == sc.n_steps // 100
    # the envelope's peak is the run's peak compensation error (the 'max' figure)
    from sim.metrics import compute_metrics

    m = compute_metrics(res, sc, DESIGN.wc)
    assert env.max() == pytest.approx(m.errors_vs_ideal.max, rel=1e-9)
    assert ax.get_yscale() == "log"


def test_figures_speak_of_their_own_scenario(run):
    """Labels come from the scenario and the order given, not from the paper: the error scale,
    the ideal loop's order, the segment names only where the reference has them, the control
    panel scaled to the applied control."""
    from sim.references import SineReference
    from sim.scenario import Scenario

    sc, res = run
    other = sc.replace(error_scale=0.5)
    fig = plot_error_and_control(res, other, DESIGN.wc, order=3)
    a, b, c = fig.axes[:3]
    assert a.get_ylabel() == "(y_ideal − y) / 0.5 [%]" and b.get_ylabel() == "(r − y) / 0.5 [%]"
    assert "ω_c³/(s+ω_c)³" in a.get_title()
    peak = float(np.max(np.abs(res.u_applied)))
    assert c.get_ylim() == pytest.approx((-1.6 * peak, 1.6 * peak))
    # the paper's reference names its segments, a sine does not
    assert [t.get_text() for t in plot_reference(sc).axes[0].texts] == ["A", "B", "C", "quiescent"]
    sine = Scenario(h=1e-6, duration=2e-3, reference=SineReference(amplitude=0.3, frequency=1e3))
    ax = plot_reference(sine).axes[0]
    assert list(ax.texts) == []
    assert "1 kHz" in ax.get_title() and "gaps" not in ax.get_title()
