"""Studies over parameter grids and the figures."""

import json

import matplotlib
import numpy as np
import pytest

from analysis import (
    bode_margins,
    ideal_plant,
    loops,
    margins,
    nyquist_plot,
    sensitivity_plot,
    study_b_ratio,
    study_k,
    study_sample_time,
)

matplotlib.use("Agg")


def test_study_k_matches_pointwise_margins_and_trend(ladrc_continuous):
    P = ideal_plant(1.0, 2)
    k = np.array([2.0, 3.0, 6.0, 12.0])
    st = study_k(lambda v: ladrc_continuous(2, 1.0, v, 1.0), P, k, marker=3.0)
    for i, v in enumerate(k):
        m = margins(loops(ladrc_continuous(2, 1.0, v, 1.0), P))
        assert st.phase_margin_deg[i] == m.phase_margin_deg
        assert st.ms[i] == m.ms and st.noise_gain_peak[i] == m.noise_gain_peak
    assert np.all(st.stable)
    # a faster observer buys phase margin and costs noise gain (the paper's trade-off)
    assert np.all(np.diff(st.phase_margin_deg) > 0)
    assert np.all(np.diff(st.noise_gain_peak) > 0)
    json.dumps(st.to_dict(), allow_nan=False)


def test_study_b_ratio_stability_matches_interval(ladrc_continuous):
    K = ladrc_continuous(2, 1.0, 3.0, 1.0)
    P = ideal_plant(1.0, 2)
    lo, hi = margins(loops(K, P)).b_ratio_stable
    r = np.geomspace(0.05, 20, 37)
    st = study_b_ratio(K, P, r)
    np.testing.assert_array_equal(st.stable, (r > lo) & (r < hi))
    # b_ratio columns are relative to the mismatched plant: low * r is the nominal low end
    ok = st.stable
    np.testing.assert_allclose(st.b_ratio_low[ok] * r[ok], lo, rtol=1e-6)
    assert np.all(np.isnan(st.b_ratio_low[~ok]))


def test_study_sample_time_converges_and_degrades(ladrc_continuous, ladrc_discrete):
    P = ideal_plant(1.0, 2)
    h = np.array([1e-3, 1e-2, 5e-2, 1e-1])
    st = study_sample_time(lambda hh: ladrc_discrete(2, 1.0, 3.0, 1.0, hh)[0], P, h, wo=3.0)
    np.testing.assert_allclose(st.values, 3.0 * h)
    cont = margins(loops(ladrc_continuous(2, 1.0, 3.0, 1.0), P))
    assert st.phase_margin_deg[0] == pytest.approx(cont.phase_margin_deg, rel=1e-3)
    assert np.all(np.diff(st.phase_margin_deg) < 0)


def test_study_validation(ladrc_continuous):
    P = ideal_plant(1.0, 2)
    with pytest.raises(ValueError, match="k_values"):
        study_k(lambda v: ladrc_continuous(2, 1.0, v, 1.0), P, [0.0, 2.0])
    with pytest.raises(ValueError, match="ratios"):
        study_b_ratio(ladrc_continuous(2, 1.0, 3.0, 1.0), P, [-1.0])
    with pytest.raises(ValueError, match="wo"):
        study_sample_time(lambda hh: None, P, [0.1], wo=-1)


def _lines(fig):
    return sum(len(a.get_lines()) for a in fig.axes)


def test_figures_are_returned_and_drawn(ladrc_continuous):
    from matplotlib.figure import Figure

    K = ladrc_continuous(2, 1.0, 3.0, 1.0)
    m = margins(loops(K, ideal_plant(1.0, 2)))
    for fn, naxes in ((bode_margins, 2), (sensitivity_plot, 2), (nyquist_plot, 1)):
        fig = fn(m)
        assert isinstance(fig, Figure) and len(fig.axes) == naxes
        assert _lines(fig) >= 3
    # the Ms circle in the Nyquist plot: radius 1/Ms around -1
    fig = nyquist_plot(m)
    circ = [ln for ln in fig.axes[0].get_lines() if "Ms circle" in (ln.get_label() or "")]
    x, y = circ[0].get_data()
    np.testing.assert_allclose(np.hypot(x + 1, y), 1 / m.ms, rtol=1e-12)
    # drawing into given axes
    fig2 = Figure()
    a, b = fig2.subplots(2, 1)
    assert bode_margins(m, ax=(a, b)) is fig2 and len(a.get_lines()) > 0
    with pytest.raises(TypeError, match="pair"):
        bode_margins(m, ax=a)
    st = study_k(lambda v: ladrc_continuous(2, 1.0, v, 1.0), ideal_plant(1.0, 2),
                 [2.0, 3.0, 4.0], marker=3.0)
    f = st.plot()
    assert len(f.axes) == 3
    fig = m.plot()
    assert isinstance(fig, Figure)


def test_discrete_figures(ladrc_discrete):
    K, _ = ladrc_discrete(2, 1.78e10, 4e7 / 3, 4e7 / 9, 1e-8)
    m = margins(loops(K, ideal_plant(1.78e10, 2)))
    fig = bode_margins(m)
    # phase drawn on the branch of the reported PM: -180 + PM at the crossover
    ax_phase = fig.axes[1]
    xdata, ydata = ax_phase.get_lines()[0].get_data()
    i = np.argmin(np.abs(np.log(xdata / m.crossover_rad_s)))
    assert ydata[i] == pytest.approx(m.phase_margin_deg - 180, abs=1.0)
    assert sensitivity_plot(m) is not None and nyquist_plot(m) is not None
