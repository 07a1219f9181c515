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
                               d.k.tolist(), d.b0, d.p_on, None, None, d.feedforward_gains.tolist(),
                               None, 1.0)
        ns: dict = {}
        exec(src, ns)
        self._make = ns["make"]
        self.reset(np.zeros(d.order + 1))

    def reset(self, z0):
        self.step, _, self._get = self._make(tuple(z0), tuple(z0), 0.0, 0.0, 0.0, None, 0.0, 0)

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


# ------------------------------------------------------------------ the fuller controller
class RefLADRC:
    """Reference implementation written here (numpy, no code generation): current estimator,
    feedforward law, rate limit, limits, status, the non-finite-input hold, the applied-u
    correction, bumpless start and bumpless retune with a decaying offset, as documented."""

    def __init__(self, d, u_min=None, u_max=None, rate=None):
        self.u_min, self.u_max, self.rate = u_min, u_max, rate
        self._set(d)
        N = d.order + 1
        self.x = np.zeros(N)
        self.z = np.zeros(N)
        self.u = 0.0
        self.o = 0.0
        self.g = math.exp(-d.wc * d.h)
        self.status = 0
        self.last = (0.0, 0.0, None)

    def _set(self, d):
        m = d.discrete_matrices()
        self.d = d
        self.Phi, self.Gam = np.array(m.Phi), np.array(m.Gamma[:, 0])
        self.L, self.k, self.b0 = np.array(d.beta_current), np.array(d.k), d.b0

    def law_without_f(self, r, y, z, rd):
        n = self.d.order
        p = (r - y) if self.d.p_on == "measured" else (r - z[0])
        ff = np.zeros(n) if rd is None else np.asarray(rd)  # c = [k1..kn, 1]: r^(i-1) with k_i
        c = np.r_[self.k[1:], 1.0]
        return self.k[0] * p + float(np.sum(c * ff)) - float(self.k[1:] @ z[1:n])

    def law(self, r, y, z, rd):
        return (self.law_without_f(r, y, z, rd) - z[-1]) / self.b0

    def _finite(self, *vals):
        return all(np.all(np.isfinite(np.asarray(v, dtype=float))) for v in vals if v is not None)

    def hold(self):
        self.z = self.x.copy()
        self.o *= self.g
        self.x = self.Phi @ self.z + self.Gam * self.u
        self.status = 4
        return self.u

    def step(self, r, y, rd=None):
        if not self._finite(r, y, rd):
            return self.hold()
        self.z = self.x + self.L * (y - self.x[0])
        self.o *= self.g
        v = self.law(r, y, self.z, rd) + self.o
        st = 0
        if self.rate is not None:
            du = self.rate * self.d.h
            vr = min(max(v, self.u - du), self.u + du)
            st |= 2 if vr != v else 0
            v = vr
        lo = -np.inf if self.u_min is None else self.u_min
        hi = np.inf if self.u_max is None else self.u_max
        st |= 1 if not lo <= v <= hi else 0
        v = min(max(v, lo), hi)
        self.u = v
        self.status = st
        self.last = (r, y, rd)
        self.x = self.Phi @ self.z + self.Gam * v
        return v

    def step_applied(self, r, y, ua, rd=None):
        if not self._finite(r, y, ua, rd):
            return self.hold()
        self.x = self.x + self.Gam * (ua - self.u)
        self.u = ua
        return self.step(r, y, rd)

    def bumpless(self, y, u):
        N = self.d.order + 1
        self.z = np.r_[y, np.zeros(N - 2), -self.b0 * u]
        self.x = self.z.copy()
        self.u = u
        self.o = 0.0
        self.last = (y, y, None)

    def retune(self, d, tau=None):
        r, y, rd = self.last
        v_old = self.law(r, y, self.z, rd) + self.o
        self.z = self.z.copy()
        self.z[-1] += (self.b0 - d.b0) * self.u
        self.x = self.x.copy()
        self.x[-1] = self.z[-1]
        self._set(d)
        self.g = math.exp(-d.h / (1.0 / d.wc if tau is None else tau))
        self.o = v_old - self.law(r, y, self.z, rd)


def _signals(n_steps, order, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n_steps)
    r = (0.5 * np.sin(2e-2 * t) + 0.3 * (t > n_steps // 3)).tolist()
    y = (0.9 * np.array(r) + 0.05 * rng.standard_normal(n_steps)).tolist()
    rd = [tuple(float(v) for v in rng.standard_normal(order) * 10.0 ** np.arange(1, order + 1))
          for _ in range(n_steps)]
    return r, y, rd


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("p_on", ["estimate", "measured"])
def test_rate_limit_limits_and_feedforward_against_the_reference(n, p_on):
    d = LADRCDesign(order=n, b0=40.0, wo=200.0, wc=60.0, h=1e-3, p_on=p_on)
    ctl = d.runtime(u_min=-2.0, u_max=1.5, rate_limit=300.0)
    ref = RefLADRC(d, -2.0, 1.5, 300.0)
    r, y, rd = _signals(400, n)
    rate_active = 0
    seen = set()
    for k in range(400):
        dk = rd[k] if k % 3 else None  # the feedforward input, on and off
        prev = ctl.u
        u = ctl.step(r[k], y[k], dk)
        u_ref = ref.step(r[k], y[k], dk)
        assert u == pytest.approx(u_ref, rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(ctl.z, ref.z, rtol=1e-10, atol=1e-10 * np.abs(ref.z).max())
        assert int(ctl.status) == ref.status
        seen.add(ref.status)
        assert abs(u - prev) <= 300.0 * d.h * (1 + 1e-12)
        rate_active += abs(abs(u - prev) - 0.3) < 1e-12
    assert rate_active > 20  # the rate limit was active
    # rate-limited and saturated samples were both checked
    assert any(st & 1 for st in seen) and any(st & 2 for st in seen)


def test_feedforward_with_exact_derivatives_tracks_a_sine():
    """On the exact ZOH chain (b = b0) the feedforward removes the 2 w / wc lag of the ideal loop."""
    n, wo, h, b0 = 2, 3e3, 2e-5, 5.0
    d = LADRCDesign(order=n, b0=b0, wo=wo, wc=wo / 3, h=h)
    Phi_p, Gam_p = zoh_chain(n, b0, h)
    w = 50.0
    errs = {}
    for ff in (False, True):
        ctl = d.runtime()
        xp = np.zeros(n)
        e = []
        for k in range(20000):
            t = k * h
            r = math.sin(w * t)
            e.append(r - xp[0])
            u = ctl.step(r, xp[0], (w * math.cos(w * t), -w * w * r) if ff else None)
            xp = Phi_p @ xp + Gam_p * u
        errs[ff] = np.max(np.abs(e[10000:]))
    s = 1j * w  # the ideal loop's r -> e: 1 - wc^2 / (s + wc)^2
    # (sampled at wc h = 0.02: the continuous value to a few per cent)
    assert errs[False] == pytest.approx(abs(s * (s + 2 * d.wc) / (s + d.wc) ** 2), rel=0.03)
    assert errs[True] < 1e-3 * errs[False]


def test_bad_inputs_are_named_and_leave_the_state_alone(paper_discrete):
    ctl = paper_discrete.runtime()
    ctl.step(0.1, 0.0)
    before = (ctl.z.tolist(), ctl.z_pred.tolist(), ctl.u)
    # 'ab' unpacks into two characters: the elements are checked before any state changes
    for bad in ((1.0,), (1.0, 2.0, 3.0), 5.0, "ab", (1.0, "x"), (None, 1.0)):
        with pytest.raises(ValueError, match="r_derivatives must be a sequence of the 2"):
            ctl.step(0.1, 0.0, bad)
        with pytest.raises(ValueError, match="r_derivatives must be a sequence of the 2"):
            ctl.step_applied(0.1, 0.0, 0.0, bad)
    for r, y in (("a", 0.0), (0.0, None)):
        with pytest.raises(TypeError, match="r and y must be real numbers"):
            ctl.step(r, y)
    with pytest.raises(TypeError, match="u_applied must be real numbers"):
        ctl.step_applied(0.1, 0.0, "1")
    assert (ctl.z.tolist(), ctl.z_pred.tolist(), ctl.u) == before


@pytest.mark.parametrize("n", [1, 2, 3])
def test_nonfinite_input_holds_the_sample(n):
    """NaN or inf in r, y, a derivative or u_applied: zero innovation, u held, the prediction
    advanced with it, status NONFINITE_INPUT; the state stays finite and the run continues as
    the reference's (which implements the documented policy independently)."""
    from adrc_design.runtime import Status

    d = LADRCDesign(order=n, b0=-3.0, wo=300.0, wc=90.0, h=1e-3)
    ctl = d.runtime(u_min=-2.0, u_max=2.0, rate_limit=500.0)
    ref = RefLADRC(d, -2.0, 2.0, 500.0)
    r, y, rd = _signals(300, n, seed=4)
    bad = (math.nan, math.inf, -math.inf)
    holds = 0
    for k in range(300):
        rk, yk, dk, ua = r[k], y[k], (rd[k] if k % 2 else None), None
        if k % 7 == 3:
            which = k % 4
            v = bad[k % 3]
            if which == 0:
                rk = v
            elif which == 1:
                yk = v
            elif which == 2:
                dk = (v,) + rd[k][1:]
            else:
                ua = v
        if k % 5 == 1 and ua is None:
            ua = 0.5 * ctl.u  # an external limiter halved the last control
        u_before = ctl.u
        if ua is None:
            u, u_ref = ctl.step(rk, yk, dk), ref.step(rk, yk, dk)
        else:
            u, u_ref = ctl.step_applied(rk, yk, ua, dk), ref.step_applied(rk, yk, ua, dk)
        assert u == pytest.approx(u_ref, rel=1e-12, abs=1e-12)
        assert np.all(np.isfinite(ctl.z)) and np.all(np.isfinite(ctl.z_pred))
        np.testing.assert_allclose(ctl.z_pred, ref.x, rtol=1e-10, atol=1e-10 * np.abs(ref.x).max())
        if ref.status == 4:
            holds += 1
            assert ctl.status == Status.NONFINITE_INPUT and u == u_before
    assert holds == len([k for k in range(300) if k % 7 == 3])


@pytest.mark.parametrize("p_on", ["estimate", "measured"])
def test_step_applied_with_the_returned_u_is_step(p_on):
    d = LADRCDesign(order=2, b0=7.0, wo=250.0, wc=70.0, h=1e-3, p_on=p_on)
    a, b = d.runtime(u_min=-1.0, u_max=1.0), d.runtime(u_min=-1.0, u_max=1.0)
    r, y, rd = _signals(200, 2, seed=8)
    for k in range(200):
        dk = rd[k] if k % 2 else None
        assert a.step_applied(r[k], y[k], a.u, dk) == b.step(r[k], y[k], dk)  # to the last bit
    assert a.z_pred.tolist() == b.z_pred.tolist()


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("p_on", ["estimate", "measured"])
def test_bumpless_start(n, p_on):
    """reset(y, u): the next control equals u when r = y and nothing moves, and stays there on a
    plant at rest holding u (its disturbance cancels b0 u)."""
    b0 = -3.3
    d = LADRCDesign(order=n, b0=b0, wo=400.0, wc=100.0, h=1e-3, p_on=p_on)
    ctl = d.runtime(u_min=-1.0, u_max=1.0, rate_limit=50.0)
    ref = RefLADRC(d, -1.0, 1.0, 50.0)
    rng = np.random.default_rng(n)
    for y0, u0 in zip(rng.uniform(-1, 1, 25), rng.uniform(-1, 1, 25)):
        ctl.reset(y=float(y0), u=float(u0))
        assert ctl.u == u0 and ctl.z[0] == y0
        np.testing.assert_allclose(ctl.z, np.r_[y0, np.zeros(n - 1), -b0 * u0], rtol=1e-15)
        # to the last bit (exactly when a float f makes -f / b0 round to it)
        assert abs(ctl.step(float(y0), float(y0)) - u0) <= math.ulp(u0)
    # the plant at rest: y^(n) = b0 (u + d), d = -u0; the loop stays put
    y0, u0 = 0.25, 0.4
    ctl.reset(y=y0, u=u0)
    ref.bumpless(y0, u0)
    Phi_p, Gam_p = zoh_chain(n, b0, d.h)
    xp = np.r_[y0, np.zeros(n - 1)]
    for _ in range(200):
        u = ctl.step(y0, xp[0])
        assert u == pytest.approx(ref.step(y0, xp[0]), rel=1e-12)
        xp = Phi_p @ xp + Gam_p * (u - u0)
    assert abs(u - u0) < 1e-10 and abs(xp[0] - y0) < 1e-10


def test_bumpless_reset_checks_its_arguments(paper_discrete):
    ctl = paper_discrete.runtime(u_min=-1.0, u_max=1.0)
    with pytest.raises(ValueError, match="needs both y and u"):
        ctl.reset(y=0.1)
    with pytest.raises(ValueError, match="z0 or \\(y, u\\), not both"):
        ctl.reset([0.0, 0.0, 0.0], y=0.1, u=0.0)
    with pytest.raises(ValueError, match="u must lie within the limits"):
        ctl.reset(y=0.1, u=1.5)
    with pytest.raises(ValueError, match="y must be a finite float"):
        ctl.reset(y=float("nan"), u=0.0)
    with pytest.raises(ValueError, match="rate_limit must be a finite float > 0"):
        paper_discrete.runtime(rate_limit=0.0)


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("change", [{"wc": 40.0}, {"wo": 250.0}, {"b0": 30.0},
                                    {"wo": 500.0, "wc": 150.0, "b0": 70.0, "tau": 0.02}])
def test_retune_keeps_the_estimate_and_matches_the_reference(n, change):
    d = LADRCDesign(order=n, b0=50.0, wo=400.0, wc=100.0, h=1e-3)
    ctl = d.runtime(u_min=-5.0, u_max=5.0)
    ref = RefLADRC(d, -5.0, 5.0)
    Phi_p, Gam_p = zoh_chain(n, 60.0, d.h)  # b = 1.2 b0: a real model error
    r, _, rd = _signals(300, n, seed=2)
    design_change = {k: v for k, v in change.items() if k != "tau"}
    xp = np.zeros(n)
    for k in range(300):
        dk = rd[k] if k % 2 else None
        if k == 150:
            z, x, u_last = ctl.z, ctl.z_pred, ctl.u
            ctl.retune(**change)
            ref.retune(d.replace(**design_change), change.get("tau"))
            assert ctl.design == d.replace(**design_change)
            # kept: the estimate (f moved by (b0 - b0') u), the prediction, the last u
            df = (d.b0 - ctl.design.b0) * u_last
            assert ctl.z.tolist() == z[:-1].tolist() + [z[-1] + df]
            assert ctl.z_pred.tolist() == x[:-1].tolist() + [z[-1] + df] and ctl.u == u_last
            assert ctl.offset == pytest.approx(ref.o, rel=1e-9, abs=1e-12)
            # the law does not change with wo; a new b0 with the moved f gives the same u (unless
            # the last u was limited: then the offset carries the law's excess)
            if set(design_change) <= {"wo", "b0"} and abs(u_last) < 5.0:
                assert abs(ctl.offset) <= 1e-12 * max(1.0, abs(u_last))
        u = ctl.step(r[k], xp[0], dk)
        assert u == pytest.approx(ref.step(r[k], xp[0], dk), rel=1e-9, abs=1e-12)
        xp = Phi_p @ xp + Gam_p * u


def _paper_sine_run(retune, k0=2000, steps=60):
    """The paper design on its own model (b0/s^2 at 100 MHz) tracking 0.7 sin(2 pi 20 kHz t)
    without feedforward; ``retune(ctl)`` is called before sample ``k0``."""
    from adrc_design.paper import paper_design

    d = paper_design(h=1e-8)
    Phi_p, Gam_p = zoh_chain(2, d.b0, d.h)
    w = 2 * math.pi * 20e3
    ctl = d.runtime()
    xp = np.zeros(2)
    us = []
    for k in range(k0 + steps):
        if k == k0:
            retune(ctl)
        u = ctl.step(0.7 * math.sin(w * k * d.h), xp[0])
        us.append(u)
        xp = Phi_p @ xp + Gam_p * u
    return np.array(us), ctl


def test_retune_departs_from_the_old_course_no_faster_than_the_offset_decays():
    """The stated bound over the 50 samples after a retune (paper design, 20 kHz sine, wc
    4.44e6 -> 6e6): |u(k) - u_old(k)| <= 1.05 |delta| (1 - g^k) + |u_old(k) - u_old(k0-1)| / 10
    with u_old the run without the retune, delta the offset at the call, g = exp(-wc' h): u
    leaves the old controller's course from zero, continuously (the 5 % cover the new gains'
    own reaction to the state's motion, 1.7 % at the first sample). Absorbing the change into f
    (the earlier behaviour) or swapping the gains both break it at the first sample."""
    k0, K = 2000, 50
    u_old, _ = _paper_sine_run(lambda c: None, k0, K)
    u_new, ctl = _paper_sine_run(lambda c: c.retune(wc=6e6), k0, K)
    delta = ctl.offset / math.exp(-6e6 * 1e-8) ** K  # the offset at the call
    g = math.exp(-6e6 * 1e-8)
    k = np.arange(1, K + 1)
    dev = np.abs(u_new[k0:] - u_old[k0:])
    drift = np.abs(u_old[k0:] - u_old[k0 - 1]) / 10  # the old course's own motion, with room
    bound = 1.05 * abs(delta) * (1 - g**k) + drift
    assert np.all(dev <= bound), float(np.max(dev / bound))
    assert dev[0] > 0.5 * abs(delta) * (1 - g)  # not vacuous: the first sample uses the room

    def absorbed(c):  # the earlier retune: f set so that the new law gives the last u
        r, y, z, u = c._get()[3], c._get()[4], c.z, c.u
        new = c.design.replace(wc=6e6)
        k1, k2 = new.k
        z[-1] = k1 * (r - z[0]) - k2 * z[1] - new.b0 * u
        dm = new.discrete_matrices()
        fresh = new.runtime()
        fresh._install(dm.Phi @ z + dm.Gamma[:, 0] * u, z, u, r, y, None)
        c.__dict__.update(fresh.__dict__)

    def swapped(c):
        fresh = c.design.replace(wc=6e6).runtime()
        fresh.reset(c.z_pred)
        fresh._install(c.z_pred, c.z, c.u, 0.0, 0.0, None)
        c.__dict__.update(fresh.__dict__)

    for other in (absorbed, swapped):
        u_o, _ = _paper_sine_run(other, k0, K)
        assert abs(u_o[k0] - u_old[k0]) > 1.5 * bound[0], other.__name__


def test_retune_rejects_bad_values_and_keeps_the_controller():
    d = LADRCDesign(order=2, b0=2.0, wo=300.0, wc=100.0, h=1e-3)
    ctl = d.runtime()
    ctl.step(1.0, 0.1)
    before = (ctl.z.tolist(), ctl.z_pred.tolist(), ctl.u, ctl.design)
    for kw, exc in (({"wc": -1.0}, ValueError), ({"wo": math.nan}, ValueError), ({"b0": 0.0}, ValueError),
                    ({"wc": "5"}, TypeError), ({"tau": 0.0}, ValueError), ({"wc": 1e9}, ValueError)):
        with pytest.raises(exc):
            ctl.retune(**kw)
        assert (ctl.z.tolist(), ctl.z_pred.tolist(), ctl.u, ctl.design) == before
