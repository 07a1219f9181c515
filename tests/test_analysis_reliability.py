"""Trustworthy verdicts: numerical reliability of stability and margins, bounded sizes.

Reference facts used here:

* LADRC of order n on its ideal plant b0/s^n with b = b0 has the closed-loop poles
  (s + ω_c)^n (s + ω_o)^(n+1) (separation of observer and state feedback; Gao 2003), so
  every design below is stable: a reliable verdict must say so.
* An m-fold eigenvalue of a Jordan block moves by about δ^(1/m) under a perturbation δ
  (Wilkinson 1965), so -a I + N (N the nilpotent shift) loses its verdict when a is below
  that radius.
"""

import json
import math
import warnings

import control
import numpy as np
import pytest

from analysis import (
    MeasuredRangeWarning,
    NumericallyUnreliableError,
    NumericallyUnreliableWarning,
    ideal_plant,
    loops,
    margins,
)
from analysis._scaling import NormalizedSISO
from analysis.reliability import (
    MAX_GRID_POINTS,
    MAX_POINTS_PER_DECADE,
    MAX_STATES,
    MIN_POINTS_PER_DECADE,
    SAFETY_FACTOR,
    spectrum_verdict,
)

B0, WO = 1.78e10, 4e7 / 3
WC = WO / 3


def _quiet_margins(lp):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NumericallyUnreliableWarning)
        return margins(lp)


# --- the stability verdict on matrices with a known spectrum ----------------------------
@pytest.mark.parametrize("m", [2, 4, 8])
def test_jordan_block_verdict_follows_the_perturbation_radius(m):
    # a Jordan block in a random orthonormal basis: its rounding is dense, as in a loop
    Q, _ = np.linalg.qr(np.random.default_rng(m).standard_normal((m, m)))
    N = np.diag(np.ones(m - 1), 1)

    def block(a):
        return Q @ (-a * np.eye(m) + N) @ Q.T

    for a in (1.0, -1.0):  # far from the axis: reliably stable / unstable
        v = spectrum_verdict(block(a), 0.0)
        assert v.reliable and v.stable is (a > 0) and v.reason == ""
        assert v.abscissa == pytest.approx(-a, abs=SAFETY_FACTOR * v.uncertainty + 1e-12)
    # perturbation radius about eps^(1/m): 1.5e-8 (m = 2) ... 1.1e-2 (m = 8)
    radius = np.finfo(float).eps ** (1.0 / m)
    v = spectrum_verdict(block(1e-2 * radius), 0.0)
    assert not v.reliable and v.stable is None and "numerically unreliable" in v.reason
    assert v.uncertainty > 1e-2 * radius


def test_discrete_verdict_uses_the_unit_circle():
    J = 0.9 * np.eye(3) + np.diag([1e-3, 1e-3], 1)
    v = spectrum_verdict(J, 1e-8)
    assert v.reliable and v.stable is True
    assert v.abscissa == pytest.approx(0.9, abs=1e-4)
    v = spectrum_verdict(-1.1 * np.eye(2), 1e-8)
    assert v.reliable and v.stable is False and v.abscissa == pytest.approx(1.1)


# --- LADRC of high order: never a wrong verdict -----------------------------------------
@pytest.mark.parametrize("n", list(range(2, 16)))
def test_high_order_ladrc_verdict_is_right_or_unreliable(n, ladrc_continuous):
    lp = loops(ladrc_continuous(n, B0, WO, WC), ideal_plant(B0, n), frequency_scale=WC)
    v = lp.stability()
    assert v.stable in (True, None)  # the design is stable (Gao 2003): never "unstable"
    if v.reliable:
        # the rightmost exact poles are -wc: within the stated uncertainty
        assert abs(v.abscissa + WC) <= SAFETY_FACTOR * v.uncertainty + 1e-9 * WC
        assert lp.is_stable() is True
    else:
        assert "numerically unreliable" in v.reason
        with pytest.raises(NumericallyUnreliableError, match="numerically unreliable"):
            lp.is_stable()
    if n <= 5:  # well-conditioned enough to decide (measured: up to n = 7 at k = 3)
        assert v.reliable
    m = _quiet_margins(lp)
    assert m.closed_loop_stable is v.stable
    assert m.stability_uncertainty == v.uncertainty
    if not v.reliable:
        assert not m.reliable and m.stability_text == "numerically unreliable"
        assert m.delay_margin_s is None and m.b_ratio_stable is None
        d = m.to_dict()
        assert d["closed_loop_stable"] is None and d["reliable"] is False
        json.dumps(d, allow_nan=False)


def test_order_15_is_unreliable_not_unstable(ladrc_continuous):
    # the analysis that once printed "closed loop UNSTABLE" (largest real part +8.2e5 rad/s)
    lp = loops(ladrc_continuous(15, B0, WO, WC), ideal_plant(B0, 15), frequency_scale=WC)
    with pytest.warns(NumericallyUnreliableWarning, match="numerically unreliable"):
        m = margins(lp)
    assert m.closed_loop_stable is None and not m.reliable
    assert any("eigenvalues numerically unreliable" in note for note in m.reliability_notes)
    # the loop response itself is uncertain at this order (equivalent realizations differ)
    assert m.response_error > 1e-6


def test_order_30_raises_the_unreliable_error_not_linalg(ladrc_continuous):
    lp = loops(ladrc_continuous(30, B0, WO, WC), ideal_plant(B0, 30), frequency_scale=WC)
    assert lp.stability().stable is None
    with pytest.raises(NumericallyUnreliableError, match="cannot be evaluated reliably"):
        margins(lp)
    # it is a ValueError (bad input for double precision), never a raw LinAlgError
    assert issubclass(NumericallyUnreliableError, ValueError)
    assert not issubclass(NumericallyUnreliableError, np.linalg.LinAlgError)


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_discrete_high_order_is_decided(n, ladrc_discrete):
    # the delta-operator form keeps the digits near z = 1: decided where the shift form
    # (spectral radius uncertain by 0.2 at n = 5) was not
    K, _ = ladrc_discrete(n, B0, WO, WC, 1e-8)
    v = loops(K, ideal_plant(B0, n)).stability()
    assert v.reliable and v.stable is True and v.uncertainty < 1e-2
    # observer poles exp(-wo h) (n+1)-fold and the feedback poles near exp(-wc h)
    assert np.exp(-WO * 1e-8) < v.abscissa < 1.0


def test_reliably_unstable_loop_is_reported_as_unstable(ladrc_continuous):
    lp = loops(ladrc_continuous(3, B0, WO, WC), ideal_plant(10 * B0, 3))
    v = lp.stability()
    assert v.reliable and v.stable is False and v.abscissa > 0
    m = margins(lp)
    assert m.closed_loop_stable is False and m.stability_text == "UNSTABLE"


def test_singular_evaluation_gives_inf_not_linalg_error():
    # s = 0 is a pole of 1/s: the solve there is exactly singular
    ev = NormalizedSISO(np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)),
                        0.0, 1.0)
    out = ev.eval_point(np.array([0.0, 1j, 2j]))
    assert np.isinf(out[0]) and out[1:] == pytest.approx([1 / 1j, 1 / 2j])


# --- bounded sizes ----------------------------------------------------------------------
def test_extra_delay_is_bounded_before_allocating(ladrc_discrete):
    K, _ = ladrc_discrete(2, B0, WO, WC, 1e-8)
    top = MAX_STATES - 2 - 3  # plant 2 + controller 3 states
    with pytest.raises(ValueError, match=rf"extra_delay must be an int in \[0, {top}\] samples"):
        loops(K, ideal_plant(B0, 2), extra_delay=1000)
    lp = loops(K, ideal_plant(B0, 2), extra_delay=top)  # the bound itself is allowed
    assert lp.closed_loop.nstates == MAX_STATES
    with pytest.raises(ValueError, match="extra_delay"):
        loops(K, ideal_plant(B0, 2), extra_delay=-1)


def test_grid_density_is_bounded(ladrc_continuous):
    lp = loops(ladrc_continuous(2, 1.0, 3.0, 1.0), ideal_plant(1.0, 2))
    rng = rf"\[{MIN_POINTS_PER_DECADE}, {MAX_POINTS_PER_DECADE}\]"
    for bad in (MIN_POINTS_PER_DECADE - 1, MAX_POINTS_PER_DECADE + 1, 10**9):
        with pytest.raises(ValueError, match="points_per_decade must be an int in " + rng):
            margins(lp, points_per_decade=bad)
        with pytest.raises(ValueError, match="points_per_decade"):
            lp.frequency_grid(points_per_decade=bad)
    with pytest.raises(TypeError, match="points_per_decade"):
        margins(lp, points_per_decade=200.5)
    # lags at 1e-10 and 1e10 rad/s: a grid of over 20 decades holds at most MAX_GRID_POINTS
    lags = [control.ss([[-p]], [[p]], [[1.0]], [[0.0]]) for p in (1e-10, 1e10)]
    P = control.series(*lags, ideal_plant(1.0, 2))
    wide = loops(ladrc_continuous(2, 1.0, 3.0, 1.0), P)
    with pytest.raises(ValueError, match=r"points_per_decade must be an int in \[20, \d+\] "
                                         r"for this loop"):
        wide.frequency_grid(points_per_decade=MAX_POINTS_PER_DECADE)
    assert wide.frequency_grid(points_per_decade=200).size <= MAX_GRID_POINTS


def test_plant_and_transfer_function_orders_are_bounded():
    with pytest.raises(ValueError, match=rf"order must be an integer in \[1, {MAX_STATES}\]"):
        ideal_plant(1.0, 10**6)
    with pytest.raises(ValueError, match=rf"degree must be in \[0, {MAX_STATES}\]"):
        loops(_unity(), control.tf([1.0], np.ones(MAX_STATES + 2)))


def _unity():
    return control.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), [[1.0, -1.0]],
                      inputs=["r", "y"], outputs=["u"])


def test_warning_classes_are_user_warnings():
    assert issubclass(NumericallyUnreliableWarning, UserWarning)
    assert issubclass(MeasuredRangeWarning, UserWarning)
    assert math.isfinite(SAFETY_FACTOR)
