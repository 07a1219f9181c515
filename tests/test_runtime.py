"""The per-sample runtime controller: implemented update equations vs the design."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from conftest import binomial_poly

from adrc_design import LADRCController, LADRCDesign
from adrc_design.runtime import _generate_source


def zoh_chain(n: int, b: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH of y^(n) = b u, independent of the library: Van Loan's augmented expm."""
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = np.eye(n, k=1)
    M[n - 1, n] = b
    E = scipy.linalg.expm(M * h)
    return E[:n, :n], E[:n, n]


def probe_closed_loop(ctl: LADRCController, Phi_p, Gam_p, h):
    """Closed-loop update matrix of (plant state, controller prediction) by probing ``step``.

    The loop is linear (r = 0, no limits), so column j is the image of unit vector j. Work
    in the scaled state S = diag(h^i) (plant and observer alike) where all entries are O(1);
    a similarity, so the eigenvalues are unchanged.
    """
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
        xp_next = Phi_p @ xp + Gam_p * u
        M[:n, j] = xp_next * s_p
        M[n:, j] = ctl.z_pred * s_o
    return M


CASES = [
    # (n, wo, k_ratio, wo*h, p_on)
    (1, 5.0e3, 3.0, 0.2, "estimate"),
    (2, 4e7 / 3, 3.0, 4e7 / 3 * 1e-8, "estimate"),  # the paper's design at 100 MHz
    (2, 4e7 / 3, 3.0, 4e7 / 3 * 1e-8, "measured"),
    (3, 1.0e2, 5.0, 0.05, "estimate"),
    (4, 2.0e4, 4.0, 0.3, "measured"),
]


@pytest.mark.parametrize("n,wo,kr,x,p_on", CASES)
def test_closed_loop_eigenvalues_of_implementation_are_designed(n, wo, kr, x, p_on):
    h = x / wo
    b0 = 1.78e10 if n == 2 else 7.0
    d = LADRCDesign(order=n, b0=b0, wo=wo, wc=wo / kr, h=h, p_on=p_on)
    ctl = d.runtime()
    Phi_p, Gam_p = zoh_chain(n, b0, h)  # exact plant, b = b0
    M = probe_closed_loop(ctl, Phi_p, Gam_p, h)
    eig = np.linalg.eigvals(M)
    # designed: observer exp(-wo h) x (n+1) (separation principle) and the sampled ideal loop
    # Phi_p - Gamma_p k / b0 (continuous gains, Miklosovic et al. 2006), from the independent
    # plant model here. Repeated eigenvalues are ill conditioned (~eps^(1/m)), so compare the
    # characteristic polynomial coefficients (backward error ~ eps |M|, |M| = O(10) scaled).
    ideal = Phi_p - np.outer(Gam_p / b0, d.k)
    sp_ = np.diag(h ** np.arange(float(n)))
    ideal_poly = np.poly(np.linalg.eigvals(sp_ @ ideal @ np.linalg.inv(sp_)))
    designed = np.polymul(binomial_poly(math.exp(-wo * h), n + 1), ideal_poly)
    np.testing.assert_allclose(np.poly(eig), designed, atol=1e-9)
    assert abs(eig.mean() - np.roots(designed).mean()) < 1e-12
    # the controller part is exp(-wc h) x n up to O((wc h)^2) (mean: (n+1)/4 (wc h)^2)
    xc = d.wc * h
    assert abs(np.roots(ideal_poly).mean() - math.exp(-xc)) <= 0.4 * (n + 1) * xc**2


class _EulerGammaController:
    """The kind of bug a check against the design catches: the same generated update, but the
    observer's input vector is the Euler ``B h`` instead of the exact ZOH ``Gamma``."""

    def __init__(self, d):
        m = d.discrete_matrices()
        gamma_euler = (d.eso_matrices().B * d.h).tolist()
        src = _generate_source(m.Phi.tolist(), gamma_euler, m.H[0].tolist(), d.beta_current.tolist(),
                               d.k.tolist(), d.b0, d.p_on, None, None)
        ns: dict = {}
        exec(src, ns)
        self._make = ns["make"]
        self.reset(np.zeros(d.order + 1))

    def reset(self, z0):
        self.step, self._get, _ = self._make(tuple(z0), tuple(z0))

    @property
    def z_pred(self):
        return np.array(self._get()[1])


def test_probe_catches_a_wrong_observer_input_vector():
    """Sanity of the check itself: it must reject an implementation with a wrong input vector."""
    d = LADRCDesign(order=2, b0=3.0, wo=1e3, wc=300.0, h=1e-4)
    Phi_p, Gam_p = zoh_chain(2, d.b0, d.h)
    good = np.poly(np.linalg.eigvals(probe_closed_loop(d.runtime(), Phi_p, Gam_p, d.h)))
    bad = np.poly(np.linalg.eigvals(probe_closed_loop(_EulerGammaController(d), Phi_p, Gam_p, d.h)))
    np.testing.assert_allclose(good, np.polymul(binomial_poly(math.exp(-0.1), 3),
                                                np.poly(np.linalg.eigvals(Phi_p - np.outer(Gam_p / 3.0, d.k)))),
                               atol=1e-9)
    # the wrong one misses by far more than the 1e-9 tolerance of the check above
    assert np.max(np.abs(good - bad)) > 1e-6


def simulate(ctl, Phi_p, Gam_p, r, dist, steps, b_scale=1.0):
    n = len(Gam_p)
    xp = np.zeros(n)
    ys, us = [], []
    for _ in range(steps):
        y = xp[0]
        u = ctl.step(r, y)
        xp = Phi_p @ xp + Gam_p * b_scale * (u + dist)
        ys.append(y)
        us.append(u)
    return np.array(ys), np.array(us)


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("p_on", ["estimate", "measured"])
@pytest.mark.parametrize("b_scale", [1.0, 1.4])
def test_constant_input_disturbance_leaves_no_steady_state_error(n, p_on, b_scale):
    wo = 1.0e4
    h = 0.1 / wo
    d = LADRCDesign(order=n, b0=50.0, wo=wo, wc=wo / 3, h=h, p_on=p_on)
    ctl = d.runtime()
    Phi_p, Gam_p = zoh_chain(n, d.b0, h)
    r, dist = 0.7, -0.5  # paper: steps of 0.5 control units at the actuator input
    steps = 4000  # wc h = 1/30: slowest mode ~ exp(-4000/30) ~ 1e-58 (1e-30 with 1.4 b0)
    y, u = simulate(ctl, Phi_p, Gam_p, r, dist, steps, b_scale)
    assert abs(y[-1] - r) < 1e-12
    # u cancels the disturbance up to rounding: the rounding of y and of the states (~eps |r|
    # per sample) acts like measurement noise amplified by the feedback controller C(z),
    # whose peak gain is huge for n = 3 (k_i L_i products); bound it by 100 eps |r| max|C|
    C = d.two_dof().C
    w = np.pi / h * np.logspace(-4, 0, 200)
    peak = np.max(np.abs(C(np.exp(1j * w * h))))
    tol = 100 * np.finfo(float).eps * (abs(r) * peak + abs(dist))
    assert abs(u[-1] + dist) < tol
    # the ESO's last state is the total disturbance f = b d + (b - b0) u; it enters u as -f/b0
    f = d.b0 * b_scale * (u[-1] + dist) - d.b0 * u[-1]
    assert abs(ctl.z[-1] - f) < 10 * abs(d.b0) * tol


@pytest.mark.parametrize("n", [1, 2, 4])
@pytest.mark.parametrize("p_on", ["estimate", "measured"])
def test_runtime_equals_controller_state_space(n, p_on):
    wo = 3e5
    h = 0.15 / wo
    d = LADRCDesign(order=n, b0=1e6, wo=wo, wc=wo / 3, h=h, p_on=p_on)
    ctl = d.runtime()
    A, B, C, D = (np.array(M) for M in d.controller_matrices())
    rng = np.random.default_rng(n)
    x = np.zeros(n + 1)
    for _ in range(200):
        r, y = rng.normal(size=2)
        u_ref = (C @ x + D @ [r, y])[0]
        x = A @ x + B @ [r, y]
        u = ctl.step(r, y)
        assert u == pytest.approx(u_ref, rel=1e-9, abs=1e-12 * abs(u_ref) + 1e-300)
    np.testing.assert_allclose(ctl.z_pred, x, rtol=1e-8, atol=1e-8 * np.abs(x).max())


def test_limits_feed_the_applied_input_to_the_observer(paper_discrete):
    d = paper_discrete
    ctl = d.runtime(u_min=-1.0, u_max=1.0)
    m = d.discrete_matrices()
    L, k, b0 = d.beta_current, d.k, d.b0
    x = np.zeros(3)
    rng = np.random.default_rng(5)
    saturated = 0
    for i in range(300):
        r = 0.7 if i % 100 < 50 else -0.7  # steps: saturate at every edge
        y = 1e-4 * rng.normal()
        # plain reference implementation of the documented update order with the limited u
        zhat = x + L * (y - x[0])
        u_raw = (k[0] * (r - zhat[0]) - k[1] * zhat[1] - zhat[2]) / b0
        u_ref = min(max(u_raw, -1.0), 1.0)
        saturated += u_ref != u_raw
        x = m.Phi @ zhat + m.Gamma[:, 0] * u_ref
        u = ctl.step(r, y)
        assert -1.0 <= u <= 1.0
        assert u == pytest.approx(u_ref, rel=1e-9, abs=1e-12)
        np.testing.assert_allclose(ctl.z, zhat, rtol=1e-9, atol=1e-9 * np.abs(zhat).max())
    assert saturated > 10  # the limits were active
    assert ctl.u == u


def test_one_sided_limit_and_unlimited():
    d = LADRCDesign(order=1, b0=1.0, wo=10.0, wc=3.0, h=0.01)
    hi = d.runtime(u_max=0.5)
    free = d.runtime()
    assert hi.step(100.0, 0.0) == 0.5
    assert free.step(100.0, 0.0) > 0.5
    lo = d.runtime(u_min=-0.25)
    assert lo.step(-100.0, 0.0) == -0.25


def test_nan_input_propagates_not_clamped():
    ctl = LADRCDesign(order=2, b0=1.0, wo=10.0, wc=3.0, h=0.01).runtime(-1.0, 1.0)
    assert math.isnan(ctl.step(0.0, float("nan")))


def test_reset_state_and_copies():
    d = LADRCDesign(order=2, b0=2.0, wo=50.0, wc=10.0, h=1e-3)
    ctl = d.runtime()
    np.testing.assert_array_equal(ctl.z, [0, 0, 0])
    u1 = [ctl.step(1.0, 0.0) for _ in range(5)]
    z = ctl.z
    z[0] = 123.0  # a copy: the controller is not affected
    assert ctl.z[0] != 123.0
    ctl.reset()
    assert ctl.u == 0.0 and np.all(ctl.z == 0) and np.all(ctl.z_pred == 0)
    assert [ctl.step(1.0, 0.0) for _ in range(5)] == u1  # deterministic after reset
    ctl.reset([0.5, 0.0, 0.0])
    np.testing.assert_array_equal(ctl.z, [0.5, 0, 0])
    # measurement equal to the prior: no correction, and with r = y no P action
    assert ctl.step(0.5, 0.5) == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(ctl.z, [0.5, 0, 0], atol=1e-15)


@pytest.mark.parametrize(
    "kwargs,exc,msg",
    [
        ({"u_min": 1.0, "u_max": 1.0}, ValueError, r"u_min must be < u_max"),
        ({"u_min": 2.0, "u_max": -1.0}, ValueError, r"u_min must be < u_max"),
        ({"u_min": float("nan")}, ValueError, r"u_min must be None or a finite float"),
        ({"u_max": float("inf")}, ValueError, r"u_max must be None or a finite float"),
        ({"u_max": "1"}, TypeError, r"u_max must be None or a finite float"),
    ],
)
def test_invalid_limits(paper_discrete, kwargs, exc, msg):
    with pytest.raises(exc, match=msg):
        paper_discrete.runtime(**kwargs)


def test_invalid_design_and_reset(paper_discrete, paper_continuous):
    with pytest.raises(TypeError, match="design must be an LADRCDesign"):
        LADRCController({"order": 2})
    with pytest.raises(ValueError, match=r"h must be a finite float > 0"):
        LADRCController(paper_continuous)
    ctl = paper_discrete.runtime()
    with pytest.raises(ValueError, match=r"z0 must have shape \(3,\)"):
        ctl.reset([0.0, 0.0])
    with pytest.raises(ValueError, match="z0 must be finite"):
        ctl.reset([0.0, float("nan"), 0.0])
    with pytest.raises(TypeError, match="z0 must be real numbers"):
        ctl.reset(["a", "b", "c"])
