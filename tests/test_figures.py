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


# ----------------------------------------------------------------------------- time axes
def _run_of(duration):
    """A b/s^2 loop (b = b0) on a sine, 1000 samples whatever the duration: the bandwidths
    scale with 1/duration (wc = 400/duration, wo h = 0.16), one input step at mid-run and a
    feedback-noise window over the middle third."""
    from adrc_design import LADRCDesign
    from sim.closed_loop import simulate
    from sim.models import LTIModel
    from sim.references import SineReference
    from sim.scenario import Scenario

    h = duration / 1000
    d = LADRCDesign(order=2, b0=1.0, wo=160 / duration, wc=40 / duration, h=h)
    sc = Scenario(h=h, duration=duration, seed=1,
                  reference=SineReference(amplitude=0.3, frequency=5 / duration),
                  input_disturbance=((duration / 2, 1e-3 / duration**2),),
                  noise_amplitude=1e-4,
                  feedback_noise_windows=((duration / 3, 2 * duration / 3),))
    res = simulate(make_controller("ladrc", d), scenario=sc, model=LTIModel.from_tf([1.0],
                   [1.0, 0.0, 0.0]), ideal_wc=d.wc, ideal_order=2)
    return d, sc, res


def test_time_unit_follows_the_span():
    from sim.scenario import time_unit

    # the largest unit in which the span reads at least 1
    for span, want in ((2.0, ("s", 1.0)), (1.0, ("s", 1.0)), (0.1, ("ms", 1e3)),
                       (1e-3, ("ms", 1e3)), (500e-6, ("µs", 1e6)), (1e-6, ("µs", 1e6)),
                       (2e-8, ("ns", 1e9)), (1e-12, ("ns", 1e9))):
        assert time_unit(span) == want, span
    for bad in (0.0, -1e-3, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="span must be finite and > 0"):
            time_unit(bad)
    for bad in ("1", True, None):
        with pytest.raises(TypeError, match="span must be a real number"):
            time_unit(bad)


@pytest.mark.parametrize("duration, unit, factor", [(0.1, "ms", 1e3), (500e-6, "µs", 1e6),
                                                    (2.0, "s", 1.0)])
def test_every_time_axis_in_the_unit_of_the_run(duration, unit, factor):
    """A 100 ms run is drawn in ms, a 500 µs run in µs, a 2 s run in s: the data, the event
    marks and the limits in that unit, in every time-domain figure."""
    d, sc, res = _run_of(duration)
    label = f"t [{unit}]"
    t_step, (w0, w1) = sc.input_disturbance[0][0], sc.feedback_noise_windows[0]

    ref = plot_reference(sc).axes[0]
    assert ref.get_xlabel() == label
    assert ref.get_xlim() == pytest.approx((0.0, duration * factor))
    np.testing.assert_allclose(ref.lines[0].get_xdata(), sc.time() * factor)

    fig = plot_error_and_control(res, sc, d.wc, order=2)
    a, b, c = fig.axes[:3]
    assert c.get_xlabel() == label
    for ax in (a, b, c):
        np.testing.assert_allclose(ax.lines[0].get_xdata(), res.t * factor)
        dashed = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
        assert [float(ln.get_xdata()[0]) for ln in dashed] == pytest.approx([t_step * factor])
        (patch,) = ax.patches
        x0, x1 = patch.get_path().get_extents(patch.get_transform()).intervalx
        lo, hi = ax.transData.inverted().transform([[x0, 0.0], [x1, 0.0]])[:, 0]
        assert (lo, hi) == pytest.approx((w0 * factor, w1 * factor), rel=1e-6)

    # a sine's only boundary is t = 0, on the axis: it gets no legend entry
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "input disturbance step" in labels and "segment boundary" not in labels

    cmp = plot_error_comparison({"ladrc": res}, sc, d.wc, order=2, block=duration / 100)
    ax = cmp.axes[0]
    assert ax.get_xlabel() == label
    assert ax.get_xlim() == pytest.approx((0.0, duration * factor))
    step = next(ln for ln in ax.lines if ln.get_label() == "ladrc")
    assert float(step.get_xdata()[-1]) == pytest.approx(0.99 * duration * factor)
    # the block of the envelope in its own unit: 1/100 of the run (1 ms of 100 ms)
    block_unit, block_factor = {0.1: ("ms", 1e3), 500e-6: ("µs", 1e6), 2.0: ("ms", 1e3)}[
        duration]
    assert f"peak per {duration / 100 * block_factor:g} {block_unit}" in ax.get_title()

    sim_fig = res.plot()
    assert sim_fig.axes[1].get_xlabel() == label
    np.testing.assert_allclose(sim_fig.axes[0].lines[0].get_xdata(), res.t * factor)


# ----------------------------------------------------------------------------- the r - y panel
def test_tracking_panel_says_which_part_dominates_from_the_run():
    """r - y = (r - y_ideal) + (y_ideal - y): the panel's title names the larger part from the
    run's own peaks, never by assumption."""
    from types import SimpleNamespace

    from adrc_design.studies.figures import lag_verdict

    d, sc, res = _run_of(0.1)
    scale = 100 / sc.error_scale
    lag = scale * float(np.max(np.abs(res.r - res.y_ideal)))
    comp = scale * float(np.max(np.abs(res.y_ideal - res.y)))
    assert lag > 2 * comp  # b = b0: the designed lag is the larger part here
    title = plot_error_and_control(res, sc, d.wc, order=2).axes[1].get_title()
    assert f"the designed lag r − y_ideal dominates: peak {lag:.3g} % against {comp:.3g} %" \
        in title
    # a run whose ideal loop is the reference itself (the lag gone) and whose output misses
    # it: the compensation error is what the panel shows
    miss = 0.01 * np.sin(2 * np.pi * 7 / 0.1 * res.t)
    fake = SimpleNamespace(t=res.t, r=res.r, y_ideal=res.r.copy(), y=res.r - miss, u=res.u,
                           u_applied=res.u_applied, controller="test")
    title = plot_error_and_control(fake, sc, d.wc, order=2).axes[1].get_title()
    assert "the compensation error y_ideal − y dominates" in title and "lag r − y_ideal " \
        "dominates" not in title
    assert f"peak {scale * float(np.max(np.abs(miss))):.3g} % against 0 %" in title
    # alike: both quoted, neither called dominant
    alike = lag_verdict(1.0, 0.8)
    assert "dominates" not in alike and "1 %" in alike and "0.8 %" in alike


def test_output_disturbance_steps_are_marked_dash_dot():
    """An output step is drawn (red dash-dot, its own legend entry) where it happens, apart
    from the input steps (red dashed), in every panel."""
    d, sc, res = _run_of(0.1)
    both = sc.replace(output_disturbance=((0.07, 0.01),))
    fig = plot_error_and_control(res, both, d.wc, order=2)
    for ax in fig.axes[:3]:
        dashdot = [float(ln.get_xdata()[0]) for ln in ax.lines if ln.get_linestyle() == "-."]
        dashed = [float(ln.get_xdata()[0]) for ln in ax.lines if ln.get_linestyle() == "--"]
        assert dashdot == pytest.approx([70.0]) and dashed == pytest.approx([50.0])
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "output disturbance step" in labels and "input disturbance step" in labels


def test_format_time_reads_in_the_unit_of_its_size():
    from sim.scenario import format_time

    assert format_time(0.048459) == "48.459 ms"
    assert format_time(3.9e-7, ".4g") == "390 ns"
    assert format_time(2.5e-5) == "25 µs" and format_time(2.5e-5, ascii=True) == "25 us"
    assert format_time(-2e-3) == "-2 ms"  # the unit from the size
    assert format_time(0.0) == "0 s" and format_time(12.0) == "12 s"
    with pytest.raises(ValueError, match="span must be finite"):
        format_time(float("nan"))
