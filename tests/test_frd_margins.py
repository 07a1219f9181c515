"""Margins on a measured plant (FRD): agreement with the model path, Nyquist, range warnings.

References: the model (LTI) path of :mod:`analysis.margins` on the transfer function the FRD
is sampled from; the Routh-Hurwitz criterion and polynomial roots for the Nyquist counts of
closed-form loops; the Nyquist criterion Z = N + P itself for the plant-pole count.
"""

import json
import math
import warnings

import control
import numpy as np
import pytest

from analysis import (
    FRDLoops,
    MeasuredRangeWarning,
    NumericallyUnreliableWarning,
    bode_margins,
    discretize_zoh,
    frd_loops,
    frd_margins,
    ideal_plant,
    loops,
    margins,
    nyquist_plot,
    sensitivity_plot,
)

B0, WO = 1.78e10, 4e7 / 3
WC = WO / 3
H = 1e-8
RTOL = 5e-3  # the task: the model path's margins to 0.5 %


# --- plants (the FRDs are sampled from these) -------------------------------------------
def piezo_plant():
    """The paper's actuator, small signal: m x'' + k x = K F with k/m = b (resonance
    wn = 4e5/3 rad/s, undamped: dissipation is in the hysteresis, absent here), in series
    with an elastic harmonic of unit DC gain: zero pair at 4e5, pole pair at 4.4e5 rad/s,
    damping 0.01 (our choice; the paper does not list them)."""
    b, wn, wz, wp, z = B0, 4e5 / 3, 4e5, 4.4e5, 0.01
    actuator = control.tf([b], [1.0, 0.0, wn**2])
    harmonic = control.tf([1 / wz**2, 2 * z / wz, 1.0], [1 / wp**2, 2 * z / wp, 1.0])
    return actuator * harmonic


def stage_plant():
    """A lightly damped two-mode stage: modes at 4e5/3 (damping 0.02) and 5e5 rad/s (0.01)
    with modal participations 0.7 and 0.3, so that P -> b/s^2 above both (b = b0)."""
    w1, w2 = 4e5 / 3, 5e5
    return (control.tf([0.7 * B0], [1.0, 2 * 0.02 * w1, w1**2])
            + control.tf([0.3 * B0], [1.0, 2 * 0.01 * w2, w2**2]))


PLANTS = {"piezo": piezo_plant, "stage": stage_plant}


def grid(P, lo, hi, per_decade=200):
    """A log grid refined around the lightly damped roots (an even count: never on a root),
    as a measurement would be."""
    parts = [np.geomspace(lo, hi, int(per_decade * math.log10(hi / lo)) + 1)]
    for r in np.concatenate([P.poles(), P.zeros()]):
        wn = abs(r)
        zeta = max(-r.real / wn, 1e-3)
        if zeta < 0.3 and lo < wn < hi:
            parts.append(wn * (1.0 + zeta * np.linspace(-20.0, 20.0, 200)))
    w = np.unique(np.concatenate(parts))
    w = w[(w >= lo) & (w <= hi)]
    return w[np.concatenate([[True], np.diff(np.log(w)) > 1e-9])]


def sampled(P, w, h=None):
    """FRD of P on w: continuous, or of its zero-order-hold equivalent at h (dt = h)."""
    if h is None:
        return control.frd(P(1j * w), w)
    Pd = discretize_zoh(P, h)
    return control.frd(Pd(np.exp(1j * w * h)), w, dt=h)


def quiet(fn, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", (MeasuredRangeWarning, NumericallyUnreliableWarning))
        return fn(*args, **kw)


def quiet_unreliable(fn, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericallyUnreliableWarning)
        return fn(*args, **kw)


def controller(h, ladrc_continuous, ladrc_discrete, b0=B0):
    return ladrc_continuous(2, b0, WO, WC) if h is None else ladrc_discrete(2, b0, WO, WC, h)[0]


def assert_same_margins(lti, frd, rtol=RTOL, gm_below=math.inf, peak_wtol=None):
    """Every margin of the model path; peak frequencies to ``peak_wtol`` (a flat maximum
    locates to about the square root of the value's precision)."""
    peak_wtol = rtol if peak_wtol is None else peak_wtol
    assert frd.closed_loop_stable is lti.closed_loop_stable is True
    assert frd.nyquist.closed_loop_unstable_poles == 0
    assert len(frd.gain_crossovers) == len(lti.gain_crossovers)
    for a, b in zip(lti.gain_crossovers, frd.gain_crossovers):
        assert b.rad_s == pytest.approx(a.rad_s, rel=rtol)
        assert b.phase_margin_deg == pytest.approx(a.phase_margin_deg, rel=rtol)
    for name in ("phase_margin_deg", "crossover_rad_s", "delay_margin_s", "ms", "mt",
                 "noise_gain_peak", "ps_peak"):
        assert getattr(frd, name) == pytest.approx(getattr(lti, name), rel=rtol), name
    for name in ("ms_rad_s", "mt_rad_s", "noise_gain_peak_rad_s", "ps_peak_rad_s"):
        assert getattr(frd, name) == pytest.approx(getattr(lti, name), rel=peak_wtol), name
    ref = [g for g in lti.gain_margins if g.rad_s < gm_below]
    got = [g for g in frd.gain_margins if g.rad_s < gm_below and g.resolved]
    # a phase step of 180 deg between two points (an undamped resonance): the phase crosses
    # -180 deg along an arc at infinity, at a loop gain the data bound on one side only (the
    # model, undamped, crosses at infinity: factor 0)
    for g in frd.gain_margins:
        if not g.resolved:
            assert g.factor_range[0] == 0.0 or g.factor_range[1] == math.inf
    assert [g.kind for g in got] == [g.kind for g in ref]
    for a, b in zip(ref, got):
        assert b.rad_s == pytest.approx(a.rad_s, rel=rtol)
        assert b.factor == pytest.approx(a.factor, rel=rtol)
        assert b.db == pytest.approx(a.db, rel=rtol, abs=1e-3)
    np.testing.assert_allclose(frd.b_ratio_stable, lti.b_ratio_stable, rtol=rtol)


# --- agreement with the model path ------------------------------------------------------
def test_ideal_plant_frd_equals_model(ladrc_continuous):
    # b/s^2 is a power law: log|P| and its phase are linear in log w, so the interpolation is
    # exact and the two paths agree to round-off, even on a coarse grid (5 points/decade)
    K = ladrc_continuous(2, B0, WO, WC)
    lti = margins(loops(K, ideal_plant(B0, 2)))
    w = np.geomspace(1e3, 1e10, 36)
    m = margins(frd_loops(K, control.frd(B0 / (1j * w) ** 2, w), plant_integrators=2))
    assert m.source == "measured" and m.stability_method == "Nyquist criterion"
    assert_same_margins(lti, m, rtol=1e-8, peak_wtol=1e-6)
    assert not np.any(np.isclose(w, m.crossover_rad_s, rtol=1e-3))  # found between points
    assert m.range_warnings == () and m.reliable


@pytest.mark.parametrize("h", [None, H], ids=["continuous", "h=1e-8"])
@pytest.mark.parametrize("plant", sorted(PLANTS))
def test_frd_gives_the_model_margins(plant, h, ladrc_continuous, ladrc_discrete):
    P = PLANTS[plant]()
    K = controller(h, ladrc_continuous, ladrc_discrete)
    lti = quiet(margins, loops(K, P))
    w = grid(P, 1e3, 1e10 if h is None else math.pi / h)
    m = quiet(margins, frd_loops(K, sampled(P, w, h)))
    assert_same_margins(lti, m)
    assert m.frequency_range_rad_s == (w[0], w[-1]) and m.frequency_points == w.size
    if h is not None:  # |C S| at the Nyquist frequency, a measured point here
        assert m.noise_gain_hf == pytest.approx(lti.noise_gain_hf, rel=RTOL)


@pytest.mark.parametrize("plant", sorted(PLANTS))
def test_continuous_frd_under_a_discrete_controller(plant, ladrc_discrete):
    # P_h(e^{jwh}) ~ P(jw)(1 - e^{-jwh})/(jwh): the first term of the aliasing sum, good
    # wherever |P| above pi/h is negligible; the margin at pi/h itself is not available
    P = PLANTS[plant]()
    K = ladrc_discrete(2, B0, WO, WC, H)[0]
    for delay in (0, 1):
        lti = quiet(margins, loops(K, P, extra_delay=delay))
        w = grid(P, 1e3, 0.999 * math.pi / H)
        m = quiet(margins, frd_loops(K, sampled(P, w), extra_delay=delay))
        assert_same_margins(lti, m, gm_below=0.5 * math.pi / H)


def test_extra_delay_on_a_discrete_frd(ladrc_discrete):
    P = stage_plant()
    K = ladrc_discrete(2, B0, WO, WC, H)[0]
    w = grid(P, 1e3, math.pi / H)
    lti = quiet(margins, loops(K, P, extra_delay=2))
    m = quiet(margins, frd_loops(K, sampled(P, w, H), extra_delay=2))
    assert_same_margins(lti, m)


# --- degradation and range --------------------------------------------------------------
def test_sparse_grid_degrades_gracefully_and_says_so(ladrc_continuous):
    P = piezo_plant()
    K = ladrc_continuous(2, B0, WO, WC)
    lti = quiet(margins, loops(K, P))
    w = np.geomspace(1e3, 1e10, 71)  # 10 points per decade, nothing refined
    with pytest.warns(MeasuredRangeWarning, match="does not resolve the plant"):
        m = quiet_unreliable(margins, frd_loops(K, control.frd(P(1j * w), w)))
    assert m.frequency_points == 71 and m.frequency_range_rad_s == (1e3, 1e10)
    assert any("does not resolve" in t for t in m.range_warnings)
    # the loop near crossover is smooth: the verdict and the headline numbers survive, and
    # the headline crossover's bounds hold the model's values
    assert m.closed_loop_stable is True
    top = m.headline_crossover
    assert top.resolved
    assert top.phase_margin_range_deg[0] <= lti.phase_margin_deg <= top.phase_margin_range_deg[1]
    assert top.rad_s_range[0] <= lti.crossover_rad_s <= top.rad_s_range[1]
    for name in ("phase_margin_deg", "crossover_rad_s", "ms", "mt", "noise_gain_peak"):
        assert getattr(m, name) == pytest.approx(getattr(lti, name), rel=RTOL), name
        lo, hi = getattr(m, name.replace("_deg", "").replace("_rad_s", "") + "_range") if (
            name in ("ms", "mt", "noise_gain_peak")) else (-math.inf, math.inf)
        assert lo <= getattr(lti, name) <= hi, name
    np.testing.assert_allclose(m.b_ratio_stable, lti.b_ratio_stable, rtol=RTOL)
    # the crossings inside the unresolved resonance are not all found: fewer, never more,
    # and the data say where they may lie
    assert len([g for g in m.gain_margins if g.resolved]) <= len(lti.gain_margins)
    assert m.undecided and not m.resolved
    for u in m.undecided:
        assert u.rad_s_range[0] < 4e5 < 4.4e5 < u.rad_s_range[1]  # the modes' interval
        assert u.points_per_decade > u.points_per_decade_now


def test_range_ending_before_crossover_is_undecided_and_warned(ladrc_continuous):
    P = piezo_plant()
    K = ladrc_continuous(2, B0, WO, WC)
    w = np.geomspace(1e3, 5e6, 741)  # the gain crossover (1.03e7 rad/s) is not measured
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        m = margins(frd_loops(K, control.frd(P(1j * w), w)))
    texts = [str(r.message) for r in rec if r.category is MeasuredRangeWarning]
    assert [r.category for r in rec].count(NumericallyUnreliableWarning) == 1
    assert any("highest measured frequency" in t for t in texts)
    assert any("edge of the measured range" in t for t in texts)
    assert set(texts) <= set(m.range_warnings)
    assert m.closed_loop_stable is None and not m.reliable
    assert any("ends before the loop gain falls below 1" in t for t in m.reliability_notes)
    assert m.phase_margin_deg is None and m.delay_margin_s is None
    d = m.to_dict()
    assert d["frequency_range_rad_s"] == [1e3, 5e6] and d["frequency_points"] == 741
    assert d["source"] == "measured" and d["closed_loop_stable"] is None
    json.dumps(d, allow_nan=False)


def test_range_starting_above_the_resonance_is_not_trusted(ladrc_continuous):
    # from 1e6 rad/s the plant looks like b/s^2 but is taken flat below the data: the
    # Nyquist count is inconsistent (Z < 0) and the verdict is withheld
    P = piezo_plant()
    K = ladrc_continuous(2, B0, WO, WC)
    w = np.geomspace(1e6, 1e10, 801)
    m = quiet(margins, frd_loops(K, control.frd(P(1j * w), w)))
    assert m.closed_loop_stable is None and not m.reliable
    assert m.nyquist.closed_loop_unstable_poles < 0
    # declaring the two integrators the data suggest gives back the model's verdict
    m2 = quiet(margins, frd_loops(K, control.frd(P(1j * w), w), plant_integrators=2))
    assert m2.closed_loop_stable is True


# --- Nyquist: unstable closed loops and unstable plants ---------------------------------
@pytest.mark.parametrize("h", [None, H], ids=["continuous", "h=1e-8"])
@pytest.mark.parametrize("plant", sorted(PLANTS))
def test_b0_ten_times_too_large_is_unstable_by_nyquist(plant, h, ladrc_continuous,
                                                        ladrc_discrete):
    P = PLANTS[plant]()
    K = controller(h, ladrc_continuous, ladrc_discrete, b0=10 * B0)  # b/b0 = 0.1 < 0.18
    lti = quiet(margins, loops(K, P))
    poles = lti.closed_loop_poles
    z_model = int(np.sum(np.abs(poles) > 1)) if h else int(np.sum(poles.real > 0))
    assert lti.closed_loop_stable is False and z_model > 0
    w = grid(P, 1e3, 1e10 if h is None else math.pi / h)
    m = quiet(margins, frd_loops(K, sampled(P, w, h)))
    assert m.closed_loop_stable is False and m.stability_text == "UNSTABLE"
    assert m.nyquist.closed_loop_unstable_poles == z_model
    assert m.delay_margin_s is None and m.b_ratio_stable is None
    # the stable interval moved by the factor 10 (model path)
    np.testing.assert_allclose(m.b_ratio_stable_intervals, lti.b_ratio_stable_intervals,
                               rtol=RTOL)


@pytest.mark.parametrize("h", [None, H], ids=["continuous", "h=1e-8"])
def test_unstable_plant_pole_count_enters_as_the_criterion_says(h, ladrc_continuous,
                                                                 ladrc_discrete):
    a = 2e5  # P = b/(s^2 - a^2): one pole at +a, stabilized by the LADRC loop
    P = control.tf([B0], [1.0, 0.0, -a**2])
    K = controller(h, ladrc_continuous, ladrc_discrete)
    lti = quiet(margins, loops(K, P))
    assert lti.closed_loop_stable is True
    w = np.geomspace(1e3, 1e10 if h is None else math.pi / h, 1401)
    frd = sampled(P, w, h)
    right = quiet(margins, frd_loops(K, frd, unstable_plant_poles=1))
    wrong = quiet(margins, frd_loops(K, frd))
    assert right.nyquist.encirclements == wrong.nyquist.encirclements == -1  # one ccw
    assert right.nyquist.closed_loop_unstable_poles == 0 and right.closed_loop_stable is True
    np.testing.assert_allclose(right.b_ratio_stable, lti.b_ratio_stable, rtol=RTOL)
    # with P = 0 the criterion gives Z = -1: impossible, so no verdict
    assert wrong.nyquist.closed_loop_unstable_poles == -1
    assert wrong.closed_loop_stable is None and not wrong.reliable
    # and a stable plant declared unstable: Z = 0 + 1, the verdict flips to unstable
    S = stage_plant()
    ws = grid(S, 1e3, 1e10 if h is None else math.pi / h)
    flipped = quiet(margins, frd_loops(K, sampled(S, ws, h), unstable_plant_poles=1))
    assert flipped.nyquist.closed_loop_unstable_poles == 1
    assert flipped.closed_loop_stable is False


def _integral_controller(k, h=None):
    """u = k/s (r - y) (or k h/(z - 1) (r - y)): one pole at s = 0 (z = 1)."""
    if h is None:
        return control.ss([[0.0]], [[k, -k]], [[1.0]], [[0.0, 0.0]], inputs=["r", "y"],
                          outputs=["u"])
    return control.ss([[1.0]], [[k * h, -k * h]], [[1.0]], [[0.0, 0.0]], h,
                      inputs=["r", "y"], outputs=["u"])


@pytest.mark.parametrize("k", [0.5, 2.0, 5.5, 6.5, 20.0])
def test_nyquist_count_matches_routh_hurwitz(k):
    # k/s around 1/((s+1)(s+2)): s^3 + 3 s^2 + 2 s + k, stable for 0 < k < 6 (Routh)
    w = np.geomspace(1e-3, 1e3, 601)
    P = control.frd(1.0 / ((1j * w + 1) * (1j * w + 2)), w)
    lp = frd_loops(_integral_controller(k), P)
    assert lp.controller_integrators == 1 and lp.controller_unstable_poles == 0
    m = quiet(margins, lp)
    z_roots = int(np.sum(np.roots([1.0, 3.0, 2.0, k]).real > 0))
    assert m.nyquist.closed_loop_unstable_poles == z_roots
    assert m.closed_loop_stable is (k < 6)
    # the phase crossover at w = sqrt(2) gives the Routh bound 6/k on the gain factor: within
    # the stated bound, and to the accuracy of linear interpolation in ln P at 100 points
    # per decade (its error is about (ln 10/100)^2/8 |(ln P)"| ~ 1e-5)
    (g,) = m.gain_margins
    assert g.resolved and g.factor_range[0] <= 6.0 / k <= g.factor_range[1]
    assert g.factor_range[1] / g.factor_range[0] < 1 + 2e-3
    assert g.rad_s_range[0] <= math.sqrt(2) <= g.rad_s_range[1]
    assert g.rad_s == pytest.approx(math.sqrt(2), rel=1e-5)
    assert g.factor == pytest.approx(6.0 / k, rel=3e-5)
    stable_ivs = [(0.0, 6.0 / k)]
    np.testing.assert_allclose(m.b_ratio_stable_intervals, stable_ivs, rtol=3e-5)
    ((lo_lo, lo_hi), (hi_lo, hi_hi)), = m.b_ratio_stable_bounds
    assert lo_lo == lo_hi == 0.0 and hi_lo <= 6.0 / k <= hi_hi


@pytest.mark.parametrize("k", [0.2, 1.0, 3.0])
def test_discrete_nyquist_count_matches_the_roots(k):
    # k h/(z - 1) around the ZOH of 1/(s + 1) at h = 0.5: closed loop
    # (z - 1)(z - e) + k h (1 - e) = 0 with e = exp(-h)
    h = 0.5
    e = math.exp(-h)
    w = np.geomspace(1e-4, math.pi / h, 801)
    z = np.exp(1j * w * h)
    P = control.frd((1 - e) / (z - e), w, dt=h)
    m = quiet(margins, frd_loops(_integral_controller(k, h), P))
    z_roots = int(np.sum(np.abs(np.roots([1.0, -(1 + e), e + k * h * (1 - e)])) > 1))
    assert m.nyquist.closed_loop_unstable_poles == z_roots
    assert m.closed_loop_stable is (z_roots == 0)


def test_unstable_controller_poles_come_from_its_model():
    # u = k/(s - a) (r - y) around 1/(s + 1): s^2 + (1 - a) s + (k - a), stable for a < 1 < k/a
    a, k = 0.5, 2.0
    K = control.ss([[a]], [[k, -k]], [[1.0]], [[0.0, 0.0]], inputs=["r", "y"], outputs=["u"])
    w = np.geomspace(1e-3, 1e3, 601)
    lp = frd_loops(K, control.frd(1.0 / (1j * w + 1), w))
    assert lp.controller_unstable_poles == 1 and lp.controller_integrators == 0
    m = quiet(margins, lp)
    assert m.nyquist.encirclements == -1 and m.nyquist.closed_loop_unstable_poles == 0
    assert m.closed_loop_stable is bool(np.all(np.roots([1.0, 1 - a, k - a]).real < 0))


# --- API --------------------------------------------------------------------------------
def test_measured_margins_plot_and_serialize(ladrc_continuous):
    from matplotlib.figure import Figure

    P = stage_plant()
    K = ladrc_continuous(2, B0, WO, WC)
    w = grid(P, 1e3, 1e10)
    lp = frd_loops(K, sampled(P, w))
    assert isinstance(lp, FRDLoops) and lp.frequency_points == w.size
    m = quiet(frd_margins, lp)
    for fn in (bode_margins, sensitivity_plot, nyquist_plot):
        assert isinstance(fn(m), Figure)
    np.testing.assert_allclose(lp.frequency_response("L", w[::50]),
                               lp.controller_response(w[::50]) * P(1j * w[::50]), rtol=1e-12)
    with pytest.raises(ValueError, match="measured range"):
        lp.frequency_response("S", [1.0])
    d = m.to_dict()
    json.dumps(d, allow_nan=False)
    assert d["nyquist"]["closed_loop_unstable_poles"] == 0 and d["range_warnings"] == []


def test_bad_input_is_named(ladrc_continuous, ladrc_discrete):
    K = ladrc_continuous(2, B0, WO, WC)
    w = np.geomspace(1e3, 1e10, 50)
    F = control.frd(B0 / (1j * w) ** 2, w)
    with pytest.raises(TypeError, match="plant_frd"):
        frd_loops(K, ideal_plant(B0, 2))
    with pytest.raises(ValueError, match="unstable_plant_poles"):
        frd_loops(K, F, unstable_plant_poles=-1)
    with pytest.raises(TypeError, match="plant_integrators"):
        frd_loops(K, F, plant_integrators=1.5)
    with pytest.raises(ValueError, match="at least 4 points"):
        frd_loops(K, control.frd(B0 / (1j * w[:3]) ** 2, w[:3]))
    with pytest.raises(ValueError, match="non-zero"):
        frd_loops(K, control.frd(np.zeros(w.size), w))
    with pytest.raises(ValueError, match="continuous plant_frd"):
        frd_loops(K, control.frd(np.ones(w.size), w, dt=H))
    with pytest.raises(ValueError, match="extra_delay"):
        frd_loops(K, F, extra_delay=1)
    Kd = ladrc_discrete(2, B0, WO, WC, H)[0]
    with pytest.raises(ValueError, match="differs"):
        frd_loops(Kd, control.frd(np.ones(w.size), w, dt=2 * H))
    with pytest.raises(TypeError, match="FRDLoops"):
        frd_margins(loops(K, ideal_plant(B0, 2)))
