"""Loops: channel identities, discretization, delay, plants, validation."""

import control
import numpy as np
import pytest

from analysis import CHANNELS, discretize_zoh, ideal_plant, loops

B0, WO, WC = 1.78e10, 4e7 / 3, 4e7 / 9


def _eval_tf(num, den, s):
    return np.polyval(num, s) / np.polyval(den, s)


def test_channel_identities_against_direct_evaluation(ladrc_continuous):
    # evaluate controller and plant independently (python-control on the twin) and compare
    K = ladrc_continuous(2, 1.0, 3.0, 1.0)
    P = ideal_plant(1.0, 2)
    lp = loops(K, P)
    w = np.geomspace(0.01, 100, 57)
    Kr = np.array([complex(control.evalfr(K[0, 0], 1j * x)) for x in w])
    Ky = np.array([complex(control.evalfr(K[0, 1], 1j * x)) for x in w])
    Pw = 1.0 / (1j * w) ** 2
    Lw = -Ky * Pw
    ref = {"L": Lw, "S": 1 / (1 + Lw), "T": Lw / (1 + Lw), "CS": -Ky / (1 + Lw),
           "PS": Pw / (1 + Lw), "ry": Pw * Kr / (1 + Lw), "ru": Kr / (1 + Lw)}
    for name in CHANNELS:
        np.testing.assert_allclose(lp.frequency_response(name, w), ref[name], rtol=1e-9,
                                   err_msg=name)


def test_closed_loop_poles_separate_at_b_equal_b0(ladrc_continuous):
    # ideal plant with b = b0: closed-loop poles are (s + wc)^2 (s + wo)^3 (separation)
    lp = loops(ladrc_continuous(2, B0, WO, WC), ideal_plant(B0, 2))
    p = lp.closed_loop_poles()
    np.testing.assert_allclose(np.poly(p / WC), np.poly([-1, -1, -3, -3, -3]), rtol=1e-9,
                               atol=1e-9)
    assert lp.is_stable()


def test_ideal_plant_and_its_transfer_function_agree_at_paper_scale(ladrc_continuous):
    K = ladrc_continuous(2, B0, WO, WC)
    a = loops(K, ideal_plant(B0, 2))
    b = loops(K, control.tf([B0], [1, 0, 0]))
    w = np.geomspace(1e4, 1e10, 31)
    for name in ("L", "S", "CS", "PS"):
        np.testing.assert_allclose(b.frequency_response(name, w), a.frequency_response(name, w),
                                   rtol=1e-9)


def test_zoh_of_double_integrator_closed_form():
    # ZOH of b/s^2: b h^2 (z + 1) / (2 (z - 1)^2)
    h = 1e-8
    Pd = discretize_zoh(ideal_plant(B0, 2), h)
    assert Pd.dt == h
    z = np.exp(1j * np.linspace(0.01, 3.0, 17))
    got = np.array([complex(control.evalfr(Pd, zz)) for zz in z])
    np.testing.assert_allclose(got, B0 * h**2 * (z + 1) / (2 * (z - 1) ** 2), rtol=1e-9)


def test_discrete_controller_discretizes_continuous_plant(ladrc_discrete):
    h = 1e-8
    K, _ = ladrc_discrete(2, B0, WO, WC, h)
    lp = loops(K, ideal_plant(B0, 2))
    assert lp.discrete and lp.dt == h and lp.nyquist_rad_s == pytest.approx(np.pi / h)
    theta = np.linspace(0.001, 3.0, 11)
    z = np.exp(1j * theta)
    Ky = np.array([complex(control.evalfr(K[0, 1], zz)) for zz in z])
    Pz = B0 * h**2 * (z + 1) / (2 * (z - 1) ** 2)
    np.testing.assert_allclose(lp.frequency_response("L", theta / h), -Ky * Pz, rtol=1e-8)
    # the observer poles exp(-wo h) are closed-loop poles (separation at b = b0)
    p = lp.closed_loop_poles()
    assert np.sum(np.abs(p - np.exp(-WO * h)) < 1e-4) == 3


def test_extra_delay_multiplies_loop_by_inverse_z(ladrc_discrete):
    h = 1e-8
    K, _ = ladrc_discrete(2, B0, WO, WC, h)
    a = loops(K, ideal_plant(B0, 2))
    b = loops(K, ideal_plant(B0, 2), extra_delay=2)
    theta = np.linspace(0.01, 3.0, 13)
    np.testing.assert_allclose(b.frequency_response("L", theta / h),
                               np.exp(-2j * theta) * a.frequency_response("L", theta / h),
                               rtol=1e-9)
    assert b.closed_loop.nstates == a.closed_loop.nstates + 2


def test_with_plant_gain_scales_loop(ladrc_continuous):
    lp = loops(ladrc_continuous(2, 1.0, 3.0, 1.0), ideal_plant(1.0, 2))
    w = np.geomspace(0.1, 10, 7)
    g = lp.with_plant_gain(2.5)
    np.testing.assert_allclose(g.frequency_response("L", w), 2.5 * lp.frequency_response("L", w),
                               rtol=1e-12)
    # factors are absolute (relative to the original plant), not cumulative
    np.testing.assert_allclose(g.with_plant_gain(0.5).frequency_response("L", w),
                               0.5 * lp.frequency_response("L", w), rtol=1e-12)


def test_positional_inputs_when_unlabelled(ladrc_continuous):
    K = ladrc_continuous(2, 1.0, 3.0, 1.0)
    K2 = control.ss(K.A, K.B, K.C, K.D)  # default labels u[0], u[1]
    w = np.geomspace(0.1, 10, 5)
    np.testing.assert_allclose(loops(K2, ideal_plant(1.0, 2)).frequency_response("L", w),
                               loops(K, ideal_plant(1.0, 2)).frequency_response("L", w))


def test_transfer_function_controller_is_accepted(ladrc_continuous):
    K = ladrc_continuous(2, B0, WO, WC)
    Ktf = control.ss2tf(K)
    w = np.geomspace(1e5, 1e9, 9)
    a = loops(K, ideal_plant(B0, 2)).frequency_response("L", w)
    b = loops(Ktf, ideal_plant(B0, 2)).frequency_response("L", w)
    np.testing.assert_allclose(b, a, rtol=1e-6)


def test_bad_input_is_named(ladrc_continuous, ladrc_discrete):
    K = ladrc_continuous(2, 1.0, 3.0, 1.0)
    P = ideal_plant(1.0, 2)
    with pytest.raises(ValueError, match="extra_delay"):
        loops(K, P, extra_delay=1)
    with pytest.raises(ValueError, match="extra_delay"):
        loops(ladrc_discrete(2, 1.0, 3.0, 1.0, 0.01)[0], P, extra_delay=-1)
    with pytest.raises(TypeError, match="extra_delay"):
        loops(K, P, extra_delay=1.5)
    with pytest.raises(ValueError, match="2 inputs"):
        loops(P, P)
    with pytest.raises(TypeError, match="controller"):
        loops(np.eye(2), P)
    with pytest.raises(TypeError, match="plant"):
        loops(K, "b/s^2")
    with pytest.raises(ValueError, match="continuous plant"):
        loops(K, discretize_zoh(P, 0.01))
    with pytest.raises(ValueError, match="differs"):
        loops(ladrc_discrete(2, 1.0, 3.0, 1.0, 0.01)[0], discretize_zoh(P, 0.02))
    with pytest.raises(ValueError, match="order"):
        ideal_plant(1.0, 0)
    with pytest.raises(ValueError, match="b must be"):
        ideal_plant(0.0, 2)
    with pytest.raises(ValueError, match="frequency_scale"):
        loops(K, P, frequency_scale=-1.0)
    with pytest.raises(ValueError, match="Nyquist"):
        loops(ladrc_discrete(2, 1.0, 3.0, 1.0, 0.01)[0], P).frequency_response("L", [1e3])
    with pytest.raises(ValueError, match="proper"):
        loops(K, control.tf([1, 0, 0], [1, 1]))
