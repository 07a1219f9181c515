"""Sources of the feedforward's reference derivatives: analytic, previewed, tracking differentiator.

References: finite differences of the paper reference's own values (its analytic derivatives);
polynomials, on which a central-difference stencil of 2p+1 points is exact up to degree 2p;
the closed form ``s^j wd^(n+1) / (s + wd)^(n+1)`` of the differentiator's states; and an
independent integration (``scipy.integrate.solve_ivp``) of the continuous differentiator driven
by the straight-line interpolation of the samples, which its sampled form must reproduce.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.integrate

from adrc_design import LADRCDesign
from adrc_design.paper import paper_design, paper_scenario
from adrc_design.paper.scenario import PaperReference
from sim.scenario import DifferentiableReference, Scenario

REF = PaperReference()


def _near(t, points, tol):
    return np.any(np.abs(t[:, None] - np.asarray(points)[None, :]) < tol, axis=1)


def test_paper_reference_derivatives_match_its_values_and_finite_differences():
    t = np.linspace(-2e-6, 200e-6, 40001)
    D = REF.derivatives(t, 4)
    assert D.shape == (5, t.size)
    np.testing.assert_allclose(D[0], REF(t), rtol=0, atol=1e-11)
    T = REF.period
    # the segment boundaries and the joints of the ramp's polynomial pieces (E is C3 there)
    kinks = list(REF.boundaries) + [0.2 * T, 0.8 * T]
    dt = 1e-10
    for j in range(1, 5):
        num = (REF.derivatives(t + dt, j - 1)[j - 1] - REF.derivatives(t - dt, j - 1)[j - 1]) / (2 * dt)
        ok = ~_near(t, kinks, 3 * dt)
        scale = np.max(np.abs(D[j]))
        # central difference: truncation (dt^2 r^(j+2)) and rounding (eps r^(j-1) / dt)
        assert np.max(np.abs(num[ok] - D[j][ok])) <= 1e-5 * scale, j


def test_paper_reference_is_c2_at_its_boundaries():
    """r, r', r'' continuous at every segment boundary (the C2 design of the reference)."""
    for tb in REF.boundaries[1:]:
        left = REF.derivatives(np.array([tb - 1e-13]), 2)[:, 0]
        right = REF.derivatives(np.array([tb]), 2)[:, 0]
        a, w = REF.amplitude, 2 * math.pi * REF.frequency
        scales = np.array([a, a * w, a * w * w])
        assert np.all(np.abs(left - right) <= 1e-6 * scales), tb
    assert isinstance(REF, DifferentiableReference)


def test_scenario_reference_derivatives_are_gap_free_samples():
    sc = paper_scenario(duration=60e-6)
    D = sc.reference_derivatives(2)
    assert D.shape == (3, sc.n_steps)
    np.testing.assert_allclose(D[0], sc.reference_continuous(sc.time()), rtol=0, atol=1e-11)
    # the gap at 50 us is in the commanded samples only
    k = int(round(50e-6 / sc.h))
    assert sc.reference_samples()[k] == sc.reference_samples()[k - 1] != D[0][k]


def test_a_reference_without_derivatives_is_named():
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Plain:
        amplitude: float = 1.0
        boundaries: tuple = (0.0,)
        tracking_end: float | None = None

        def __call__(self, t):
            return np.sin(np.asarray(t))

    sc = Scenario(h=1e-3, duration=1.0, reference=Plain())
    with pytest.raises(TypeError, match="Plain has no analytic derivatives"):
        sc.reference_derivatives(2)
    with pytest.raises(ValueError, match="order must be an integer >= 0"):
        paper_scenario(duration=10e-6).reference_derivatives(-1)


@pytest.mark.parametrize("n,p", [(1, 1), (2, 1), (2, 2), (3, 2), (4, 2), (4, 3)])
def test_preview_stencil_is_exact_on_polynomials(n, p):
    h = 0.01
    d = LADRCDesign(order=n, b0=1.0, wo=30.0, wc=10.0, h=h)
    W = d.preview_stencil(p)
    assert W.shape == (n, 2 * p + 1) and not W.flags.writeable
    offsets = np.arange(-p, p + 1) * h
    t0 = 0.37
    for deg in range(2 * p + 1):
        vals = (t0 + offsets) ** deg
        for j in range(1, n + 1):
            exact = math.perm(deg, j) * t0 ** (deg - j) if deg >= j else 0.0
            # rounding of the samples, amplified by the weights (~ h^-j)
            tol = 1e-14 * np.abs(W[j - 1]).sum() * max(1.0, np.max(np.abs(vals)))
            assert W[j - 1] @ vals == pytest.approx(exact, rel=1e-9, abs=tol)


def test_preview_stencil_error_is_second_order_on_a_sine():
    w = 2 * math.pi * 20e3
    errs = []
    for h in (1e-7, 5e-8):
        d = LADRCDesign(order=2, b0=1.0, wo=1e6, h=h)
        W = d.preview_stencil()
        vals = np.sin(w * (0.3e-5 + np.arange(-1, 2) * h))
        errs.append(abs(W[1] @ vals + w * w * math.sin(w * 0.3e-5)) / (w * w))
    assert errs[0] / errs[1] == pytest.approx(4.0, rel=0.05)
    with pytest.raises(ValueError, match="lookahead must be >= ceil"):
        LADRCDesign(order=3, b0=1.0, wo=1.0, h=0.1).preview_stencil(1)
    with pytest.raises(ValueError, match="needs a sample time"):
        LADRCDesign(order=2, b0=1.0, wo=1.0).preview_stencil()


@pytest.mark.parametrize("n", [1, 2, 3])
def test_tracking_differentiator_states_are_derivatives_of_the_filtered_reference(n):
    wd = 5.0
    td = LADRCDesign(order=n, b0=1.0, wo=3.0).tracking_differentiator(wd)
    assert td.Phi is None
    sys = td.ss()
    for w in (0.3, 2.0, 40.0):
        s = 1j * w
        G = np.asarray(sys(s)).reshape(-1)
        lowpass = wd ** (n + 1) / (s + wd) ** (n + 1)
        np.testing.assert_allclose(G, [s**j * lowpass for j in range(n + 1)], rtol=1e-12)


@pytest.mark.parametrize("n", [1, 2])
def test_sampled_differentiator_follows_the_interpolated_samples(n):
    """x(k) equals the continuous differentiator driven by straight lines between the samples."""
    wd, h = 3.0, 0.1
    d = LADRCDesign(order=n, b0=1.0, wo=3.0, h=h)
    td = d.tracking_differentiator(wd)
    rng = np.random.default_rng(3)
    r = rng.standard_normal(30)
    x = np.zeros(n + 1)
    rprev = 0.0
    ours = []
    for rk in r:
        x = td.Phi @ x + td.G_prev * rprev + td.G_curr * rk
        rprev = rk
        ours.append(x.copy())
    A, B = np.asarray(td.A), np.asarray(td.B)
    tk = np.arange(r.size) * h
    samples = np.r_[0.0, r]          # r(-1) = 0: from rest
    times = np.r_[-h, tk]

    def f(t, xx):
        return A @ xx + B * np.interp(t, times, samples)

    sol = scipy.integrate.solve_ivp(f, (-h, tk[-1]), np.zeros(n + 1), t_eval=tk, rtol=1e-11,
                                    atol=1e-12, max_step=h / 8)
    np.testing.assert_allclose(np.array(ours), sol.y.T, rtol=0, atol=1e-8)


def test_sampled_differentiator_response_at_the_paper_scale():
    """FOH form at the paper's scale (wd h = 0.4): its derivatives match the continuous ones to
    2e-4 at 20 kHz (a zero-order hold would bias r'' by wd^2 r' h, as large as r'' itself)."""
    d, dc = paper_design(h=1e-8), paper_design()
    w = 2 * math.pi * 20e3
    Gd = np.asarray(d.tracking_differentiator(4e7).ss()(np.exp(1j * w * 1e-8))).reshape(-1)
    Gc = np.asarray(dc.tracking_differentiator(4e7).ss()(1j * w)).reshape(-1)
    np.testing.assert_allclose(Gd, Gc, rtol=2e-4)


def test_differentiator_bandwidth_range():
    d = paper_design(h=1e-8)
    with pytest.raises(ValueError, match=r"bandwidth \* h must be in \[1e-15, 2\]"):
        d.tracking_differentiator(3e8)
    with pytest.raises(ValueError, match="bandwidth must be a finite float > 0"):
        d.tracking_differentiator(-1.0)
    assert d.tracking_differentiator(2e8).Phi.shape == (3, 3)
