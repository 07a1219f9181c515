"""Tests of sim.actuator: paper values, the elastic harmonic, linearization and exact ZOH."""

import math

import numpy as np
import pytest
import scipy.linalg

from adrc_design.paper import constants as paper_constants
from adrc_design.paper import paper_actuator, paper_hysteresis
from sim.actuator import discretize, linearize, linearize_ss


def test_defaults_are_the_paper_values():
    p = paper_actuator()
    # paper Section IV.A: b = 1.78e10 and primary resonance 4e5/3 rad/s; amplifier +-1
    assert p.b == 1.78e10
    assert p.wn == pytest.approx(4e5 / 3)
    assert p.u_max == 1.0
    # k/m = wn^2 equals b to the paper's 3 digits: unit static gain u -> v
    assert p.wn**2 == pytest.approx(p.b, rel=2e-3)


def test_linearization_poles_zeros_and_gains_closed_form():
    p = paper_actuator()
    sys = linearize_ss(p)
    poles = np.sort_complex(np.asarray(sys.poles()))
    wp, zp = p.harmonic_pole, p.harmonic_pole_damping
    expected = np.sort_complex(np.array([
        1j * p.wn, -1j * p.wn,
        -zp * wp + 1j * wp * math.sqrt(1 - zp**2), -zp * wp - 1j * wp * math.sqrt(1 - zp**2)]))
    np.testing.assert_allclose(poles, expected, rtol=1e-9, atol=1e-6 * p.wn)
    zeros = np.sort_complex(np.asarray(sys.zeros()))
    wz, zz = p.harmonic_zero, p.harmonic_zero_damping
    ez = np.sort_complex(np.array([-zz * wz + 1j * wz * math.sqrt(1 - zz**2),
                                   -zz * wz - 1j * wz * math.sqrt(1 - zz**2)]))
    np.testing.assert_allclose(zeros, ez, rtol=1e-7)
    # DC gain: G_e(0) = 1, so x/u = b / wn^2
    assert float(np.real(sys(0.0))) == pytest.approx(p.b / p.wn**2, rel=1e-9)
    # high frequency: s^2 x/u -> b (wp/wz)^2 (the harmonic's HF gain)
    s = 1j * 1e9
    assert abs(complex(sys(s)) * s**2) == pytest.approx(p.b * p.harmonic_hf_gain, rel=1e-3)


def test_without_harmonic_and_with_hysteresis_slope():
    p = paper_actuator(elastic_harmonic=False)
    lin = linearize(p, hysteresis_slope=0.25)
    A, B, C = lin.A, lin.B, lin.C
    # x/u(0) = C (-A)^-1 B restricted to the mechanical states (harmonic states unused)
    dc = (C[:, 2:] @ np.linalg.solve(-A[2:, 2:], B[2:])).item()
    assert dc == pytest.approx(1.25 * p.b / p.wn**2, rel=1e-12)
    assert p.harmonic_hf_gain == 1.0


def test_discretization_is_exact_zoh():
    p = paper_actuator()
    d1 = discretize(p, 5e-9)
    d2 = discretize(p, 1e-8)
    # exactness: two half steps compose to one full step (semigroup property of the exact ZOH)
    np.testing.assert_allclose(d1.Ad @ d1.Ad, d2.Ad, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(d1.Ad @ d1.Bd + d1.Bd, d2.Bd, rtol=1e-10, atol=1e-20)
    # and Ad = expm(A dt) of the continuous model
    lin = linearize(p)
    np.testing.assert_allclose(d2.Ad, scipy.linalg.expm(lin.A * 1e-8), rtol=1e-12, atol=1e-14)
    assert d2.Bd.shape == (4, 2)
    # the hysteresis column is the force wn^2 w on the mass: Bd[:, 1] = (ZOH of A) applied to
    # [0, 0, 0, wn^2], checked against the control column of a model with b = wn^2 and no G_e
    q = paper_actuator(elastic_harmonic=False, b=p.wn**2)
    np.testing.assert_allclose(discretize(q, 1e-8).Bd[2:, 0], d2.Bd[2:, 1], rtol=1e-6)


@pytest.mark.parametrize("field,value", [("b", -1.0), ("wn", 0.0), ("harmonic_zero_damping", 1.5),
                                         ("u_max", float("nan")), ("harmonic_pole", float("inf"))])
def test_bad_parameters_raise(field, value):
    with pytest.raises(ValueError, match=field):
        paper_actuator(**{field: value})


def test_bad_types_raise():
    with pytest.raises(TypeError):
        paper_actuator(b="1e10")
    with pytest.raises(TypeError):
        paper_actuator().replace(nonsense=1)
    with pytest.raises(ValueError, match="hysteresis_slope"):
        linearize(paper_actuator(), hysteresis_slope=-1.0)
    with pytest.raises(ValueError, match="dt"):
        discretize(paper_actuator(), 0.0)


def test_unlimited_amplifier_allowed():
    assert paper_actuator(u_max=math.inf).u_max == math.inf


def test_paper_hysteresis_loop_width_is_piezo_like():
    """Traced by x = +-0.7 from the demagnetized state, the x-vs-v loop is 15-20 % wide."""
    model = paper_hysteresis()
    assert model.n == paper_constants.HYSTERESIS["n"] == 100
    st = model.new_state("demagnetized")
    x = np.concatenate([np.linspace(0, 0.7, 2001), np.linspace(0.7, -0.7, 4001),
                        np.linspace(-0.7, 0.7, 4001)])
    v = model.inverse_identity_plus(x, st)
    dn_v, dn_x = v[2001:6002][::-1], x[2001:6002][::-1]
    up_v, up_x = v[6002:], x[6002:]
    grid = np.linspace(max(dn_v.min(), up_v.min()), min(dn_v.max(), up_v.max()), 801)
    width = np.max(np.interp(grid, dn_v, dn_x) - np.interp(grid, up_v, up_x)) / 1.4
    assert 0.15 <= width <= 0.20
    with pytest.raises(TypeError):
        paper_hysteresis(bogus=1)
