"""Play and Prandtl-Ishlinskii operators (sim.hysteresis), and their relation to the Preisach
operator (Brokate & Sprekels 1996; Krejci 1996)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.hysteresis import PrandtlIshlinskii, PreisachModel, play

SETTINGS = settings(max_examples=30, deadline=None)


def _play_loop(u, r, p):
    out = []
    for x in u:
        p = max(x - r, min(x + r, p))
        out.append(p)
    return np.array(out)


def _random_pi(seed, n=None):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 10)) if n is None else n
    radii = np.sort(rng.choice(np.linspace(0.0, 1.0, 41), n, replace=False))
    return PrandtlIshlinskii(radii, rng.uniform(0.0, 1.0, n), a0=rng.uniform(0.2, 2.0))


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), r=st.floats(0.0, 1.0), p0=st.floats(-1.0, 1.0))
def test_play_matches_its_definition(seed, r, p0):
    rng = np.random.default_rng(seed)
    u = np.cumsum(rng.normal(0, 0.3, 200))
    np.testing.assert_array_equal(play(u, r, p0), _play_loop(u, r, p0))
    ub = np.stack([u, -u])
    out = play(ub, r, np.array([p0, -p0]))
    np.testing.assert_array_equal(out[1], _play_loop(-u, r, -p0))


def test_preisach_relay_equals_sign_of_play_minus_s():
    """The play representation of a relay (Krejci 1996; Brokate & Sprekels 1996):
    R_{a,b}[u] = sign(p_r[u] - s), r = (a-b)/2, s = (a+b)/2, whenever the play is not exactly
    at s (where the relay keeps its last switch)."""
    rng = np.random.default_rng(3)
    t = np.array([-0.6, 0.1, 0.5])
    u = np.clip(np.cumsum(rng.normal(0, 0.25, 400)), -1.0, 1.0)
    w = np.zeros((3, 3))
    w[2, 0] = 1.0  # the single relay alpha = 0.5, beta = -0.6
    y = PreisachModel(t, w).apply(u)
    r, s = 0.55, -0.05
    p = play(u, r, -1.0 - r)  # negative saturation: play below s
    off = np.abs(p - s) > 1e-12
    np.testing.assert_array_equal(y[off], np.sign(p - s)[off])


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_prandtl_ishlinskii_is_a0_u_plus_weighted_plays(seed):
    pi = _random_pi(seed)
    rng = np.random.default_rng(seed + 1)
    u = np.cumsum(rng.normal(0, 0.2, 150))
    expected = pi.a0 * u + sum(wi * _play_loop(u, ri, 0.0) for ri, wi in
                               zip(pi.radii, pi.weights))
    np.testing.assert_allclose(pi.apply(u), expected, rtol=0, atol=1e-12)


@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_prandtl_ishlinskii_inverse_round_trip(seed):
    pi = _random_pi(seed)
    inv = pi.inverse()
    rng = np.random.default_rng(seed + 2)
    u = np.cumsum(rng.normal(0, 0.2, 200))
    # from a non-trivial state left by a history, with the matching inverse state
    state = pi.new_state(history=rng.normal(0, 1, 30))
    inv_state = pi.inverse_state(state)
    y = pi.apply(u, state)
    np.testing.assert_allclose(inv.apply(y, inv_state), u, rtol=0, atol=1e-11)
    # the other order: PI[PI^-1[y]] = y from the virgin state
    np.testing.assert_allclose(pi.apply(inv.apply(u)), u, rtol=0, atol=1e-11)
    # batch
    ub = np.stack([u, 0.5 * u])
    np.testing.assert_allclose(inv.apply(pi.apply(ub)), ub, rtol=0, atol=1e-11)


def test_inverse_loading_curve_is_the_inverse_function():
    pi = PrandtlIshlinskii(np.array([0.0, 0.2, 0.5]), np.array([0.5, 1.0, 2.0]), a0=1.0)
    inv = pi.inverse()
    r = np.linspace(0, 2, 41)
    np.testing.assert_allclose(inv.loading_curve(pi.loading_curve(r)), r, atol=1e-13)
    # closed form by hand: slopes 1.5, 2.5, 4.5 -> radii phi(r_j) = 0, 0.3, 1.05
    np.testing.assert_allclose(inv.radii, [0.0, 0.3, 1.05], atol=1e-15)
    np.testing.assert_allclose(inv.weights, [1 / 1.5 - 1, 1 / 2.5 - 1 / 1.5, 1 / 4.5 - 1 / 2.5])
    assert inv.a0 == 1.0


def test_bad_play_and_pi_parameters():
    with pytest.raises(ValueError, match="radius"):
        play(np.zeros(3), -0.1)
    with pytest.raises(ValueError, match="u must be finite"):
        play(np.array([0.0, np.nan]), 0.1)
    with pytest.raises(ValueError, match="strictly increasing"):
        PrandtlIshlinskii(np.array([0.2, 0.1]), np.array([1.0, 1.0]))
    with pytest.raises(ValueError, match="shape"):
        PrandtlIshlinskii(np.array([0.1, 0.2]), np.array([1.0]))
    with pytest.raises(ValueError, match="a0"):
        PrandtlIshlinskii(np.array([0.1]), np.array([1.0]), a0=0.0)
    with pytest.raises(ValueError, match="loading curve"):
        PrandtlIshlinskii(np.array([0.1, 0.2]), np.array([1.0, -2.5]), a0=1.0)
    pi = PrandtlIshlinskii(np.array([0.1, 0.2]), np.array([1.0, 1.0]))
    with pytest.raises(ValueError, match="state must be"):
        pi.apply(np.zeros(4), np.zeros(3))
