"""Exact discrete controller tuning: every pole of the sampled ideal loop at gamma = exp(-wc h).

References: the closed form for n = 2, ``Kp = (1 - gamma)^2 / h^2``,
``Kd = (1 - gamma)(3 + gamma) / (2 h)`` (solving ``det(zI - Phi_p + Gamma_p k) = (z - gamma)^2``
by hand: trace ``2 - Kp h^2/2 - Kd h = 2 gamma``, determinant ``1 - Kd h + Kp h^2/2 = gamma^2``);
for every order an independent plant model built here (Van Loan's augmented matrix exponential)
whose closed-loop polynomial must be ``(z - gamma)^n``; and the implemented update probed through
``LADRCController.step``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
import sympy as sp
from conftest import binomial_poly

from adrc_design import InvalidParameterError, LADRCDesign
from adrc_design import symbolic as S
from adrc_design.paper import paper_design


def zoh_chain(n: int, b: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH of y^(n) = b u (Van Loan), independent of the library."""
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = np.eye(n, k=1)
    M[n - 1, n] = b
    E = scipy.linalg.expm(M * h)
    return E[:n, :n], E[:n, n]


def test_closed_form_order_two():
    g, hh = S.gamma, S.h
    closed = [(1 - g) ** 2 / hh**2, (1 - g) * (3 + g) / (2 * hh)]
    assert [sp.simplify(a - b) for a, b in zip(S.discrete_controller_gains(2), closed)] == [0, 0]
    # the numeric function (cancellation-free form) agrees with the closed form
    h, wc = 1e-8, 4e7 / 9
    gam = math.exp(-wc * h)
    dg = -math.expm1(-wc * h)
    kp, kd = S.discrete_controller_gains_func(2)(dg, gam, h)
    assert kp == pytest.approx(dg**2 / h**2, rel=1e-14)
    assert kd == pytest.approx(dg * (3 + gam) / (2 * h), rel=1e-14)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
@pytest.mark.parametrize("x", [1e-3, 0.05, 0.4])
def test_sampled_ideal_loop_has_every_pole_at_gamma(n, x):
    """Independent ZOH plant: det(zI - Phi_p + Gamma_p k / b0) = (z - gamma)^n."""
    h, b0 = 1e-4, 3.7
    d = LADRCDesign(order=n, b0=b0, wo=3 * x / h, wc=x / h, h=h, controller_tuning="discrete")
    Phi, Gam = zoh_chain(n, b0, h)
    M = Phi - np.outer(Gam / b0, d.k)
    # scaled state w_i = h^(i-1) x_i: O(1) entries; compare the polynomial of M - I around z = 1
    Sx = np.diag(h ** np.arange(float(n)))
    Ms = Sx @ M @ np.linalg.inv(Sx)
    np.testing.assert_allclose(np.poly(Ms), binomial_poly(math.exp(-x), n), rtol=0, atol=1e-11)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_discrete_gains_tend_to_the_continuous_ones(n):
    wc = 2.0e3
    kc = LADRCDesign(order=n, b0=1.0, wo=3 * wc, wc=wc, h=1e-3 / wc).k
    for x in (1e-3, 1e-5):
        kd = LADRCDesign(order=n, b0=1.0, wo=3 * wc, wc=wc, h=x / wc, controller_tuning="discrete").k
        # k_i(discrete) = k_i(continuous) (1 + O(wc h))
        np.testing.assert_allclose(kd / kc, 1.0, rtol=2 * n * x)
        assert np.all(kd < kc)  # the ZOH delay is compensated by slightly lower gains


def test_paper_poles_within_1e_9_of_exp_minus_wc_h():
    d = paper_design(h=1e-8).replace(controller_tuning="discrete")
    target = math.exp(-d.wc * d.h)
    assert d.controller_pole_z_target == target
    assert np.max(np.abs(np.asarray(d.controller_poles_z) - target)) < 1e-9
    # the continuous gains split the double pole by about +-0.71 (wc h)^1.5 (measured)
    c = paper_design(h=1e-8)
    split = np.abs(np.asarray(c.controller_poles_z) - np.mean(c.controller_poles_z))
    theta = c.wc * c.h
    assert split == pytest.approx(np.full(2, 0.71 * theta**1.5), rel=0.05)


def probe_closed_loop(ctl, Phi_p, Gam_p, h):
    """Closed-loop update matrix of (plant state, controller prediction), probed through step."""
    n = len(Gam_p)
    N = n + 1
    s_p = h ** np.arange(float(n))
    s_o = h ** np.arange(float(N))
    M = np.zeros((n + N, n + N))
    for j in range(n + N):
        e = np.zeros(n + N)
        e[j] = 1.0
        xp = e[:n] / s_p
        ctl.reset(e[n:] / s_o)
        u = ctl.step(0.0, xp[0])
        M[:n, j] = (Phi_p @ xp + Gam_p * u) * s_p
        M[n:, j] = ctl.z_pred * s_o
    return M


@pytest.mark.parametrize("tuning", ["continuous", "discrete"])
@pytest.mark.parametrize("n,x", [(1, 0.2), (2, 4e7 / 3 * 1e-8), (3, 0.05), (4, 0.3)])
def test_implemented_loop_has_the_designed_eigenvalues(n, x, tuning):
    """Probed through ctl.step: observer exp(-wo h) x (n+1) and the design's controller poles
    (discrete tuning: exp(-wc h) x n; continuous: the computed controller_poles_z)."""
    wo = 2e4
    h = x / wo
    b0 = 5.0
    d = LADRCDesign(order=n, b0=b0, wo=wo, wc=wo / 3, h=h, controller_tuning=tuning)
    Phi_p, Gam_p = zoh_chain(n, b0, h)
    eig = np.linalg.eigvals(probe_closed_loop(d.runtime(), Phi_p, Gam_p, h))
    if tuning == "discrete":
        ctrl = binomial_poly(math.exp(-d.wc * h), n)
    else:
        ctrl = np.real(np.poly(d.controller_poles_z))
    designed = np.polymul(binomial_poly(math.exp(-wo * h), n + 1), ctrl)
    np.testing.assert_allclose(np.poly(eig), designed, rtol=0, atol=1e-9)


def test_margins_see_the_discrete_gains_through_controller_ss():
    """The loop of controller_ss() on the ZOH ideal plant has the designed closed-loop polynomial,
    and the margins of the two tunings differ (they are computed from controller_ss)."""
    import control

    from analysis import ideal_plant, loops, margins

    d = paper_design(h=1e-8).replace(controller_tuning="discrete")
    K = d.controller_ss(normalized=True)
    P = control.c2d(ideal_plant(d.b0, 2), d.h, "zoh")
    cl = control.feedback(P, -K[0, 1], sign=-1)  # u = K_y y: negative feedback through -K_y
    # (z - beta)^3 (z - gamma)^2 in the variable z - 1 scaled by wc h (no cancellation)
    poles = np.linalg.eigvals(np.asarray(control.ss(cl).A))
    theta = d.wc * d.h
    got = np.poly((poles - 1.0) / theta)
    want = np.polymul(binomial_poly((math.exp(-d.wo * d.h) - 1.0) / theta, 3),
                      binomial_poly((math.exp(-theta) - 1.0) / theta, 2))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6 * np.max(np.abs(want)))
    plant = ideal_plant(d.b0, 2)
    m_d = margins(loops(d.controller_ss(), plant, frequency_scale=d.wc))
    m_c = margins(loops(paper_design(h=1e-8).controller_ss(), plant, frequency_scale=d.wc))
    assert m_d.closed_loop_stable and m_c.closed_loop_stable
    assert m_d.phase_margin_deg != pytest.approx(m_c.phase_margin_deg, abs=1e-3)


def test_discrete_tuning_needs_h_and_a_known_name():
    with pytest.raises(InvalidParameterError, match="controller_tuning='discrete' needs a sample time"):
        LADRCDesign(order=2, b0=1.0, wo=10.0, controller_tuning="discrete")
    with pytest.raises(ValueError, match="controller_tuning"):
        LADRCDesign(order=2, b0=1.0, wo=10.0, h=1e-3, controller_tuning="exact")
    d = LADRCDesign(order=2, b0=1.0, wo=10.0, h=1e-3, controller_tuning="discrete")
    with pytest.raises(InvalidParameterError, match="needs a sample time"):
        d.replace(h=None)
    assert LADRCDesign.from_dict(d.to_dict()) == d
    # a dict written before the field existed reads as the continuous tuning
    old = {k: v for k, v in d.to_dict().items() if k != "controller_tuning"}
    assert LADRCDesign.from_dict(old).controller_tuning == "continuous"
