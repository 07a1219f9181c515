"""Reference feedforward u0 = sum_i k_i (r^(i-1) - z_i) + r^(n): symbolic core, designs, maps, loop.

References: the error equation of the ideal chain of integrators written here with sympy (the law
must make it homogeneous, Gao; Herbst); the loop equations of the continuous ESO and of the
current estimator solved here, frequency by frequency, with numpy (independent of the symbolic
core's state spaces); and a per-sample Python re-implementation of the feedforward law driving the
actuator's exact ZOH model, against which the compiled kernel must agree.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
import sympy as sp

from adrc_design import LADRCDesign
from adrc_design import symbolic as S
from adrc_design.design import reference_maps
from adrc_design.paper import paper_actuator, paper_design, paper_hysteresis, paper_scenario
from analysis import ideal_plant
from sim.actuator import linearize
from sim.closed_loop import simulate
from sim.controllers import DiscreteLADRC, ReferenceFeedforward
from sim.metrics import compute_metrics, ideal_closed_loop
from sim.models import PiezoModel


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_feedforward_gains_make_the_ideal_error_equation_homogeneous(n):
    t = sp.Symbol("t")
    r = sp.Function("r")(t)
    e = sp.Function("e")(t)
    k = S.gain_symbols(n)[0]
    c = S.feedforward_gains(n)
    y = r - e
    # perfect estimate: z_i = y^(i-1); plant y^(n) = u0
    u0 = sum(c[j] * r.diff(t, j) for j in range(n + 1)) - sum(k[i] * y.diff(t, i) for i in range(n))
    residual = sp.expand(y.diff(t, n) - u0)
    # what remains must be -(e^(n) + k_n e^(n-1) + ... + k_1 e): no r left
    want = -(e.diff(t, n) + sum(k[i] * e.diff(t, i) for i in range(n)))
    assert sp.simplify(residual - sp.expand(want)) == 0
    assert c == (*k, 1)
    d = LADRCDesign(order=n, b0=2.0, wo=30.0, wc=10.0)
    np.testing.assert_allclose(d.feedforward_gains, np.r_[d.k, 1.0], rtol=1e-15)


@pytest.mark.parametrize("h,normalized", [(None, False), (None, True), (1e-3, False), (1e-3, True)])
@pytest.mark.parametrize("p_on", ["estimate", "measured"])
def test_feedforward_adds_reference_inputs_and_leaves_the_loop_alone(h, normalized, p_on):
    d = LADRCDesign(order=3, b0=2.5, wo=300.0, wc=100.0, h=h, p_on=p_on)
    A, B, C, D = d.controller_matrices(normalized)
    Af, Bf, Cf, Df = d.controller_matrices(normalized, feedforward=True)
    assert Bf.shape == (4, 5) and Df.shape == (1, 5)
    np.testing.assert_array_equal(Af, A)
    np.testing.assert_array_equal(Cf, C)
    np.testing.assert_allclose(Bf[:, [0, -1]], B, rtol=1e-14, atol=0)
    np.testing.assert_allclose(Df[:, [0, -1]], D, rtol=1e-14, atol=0)
    # the columns of r^(j): the input vector of u times c_j / b0
    if h is None:
        bu = d.eso_matrices().B[:, 0]
        if normalized:
            bu = bu / d.wo ** np.arange(4.0)
    else:
        bu = d.discrete_matrices().Gamma[:, 0]
        if normalized:
            bu = bu * h ** np.arange(4.0)
    c = d.feedforward_gains
    for j in range(1, 4):
        np.testing.assert_allclose(Bf[:, j], bu * c[j] / d.b0, rtol=1e-13, atol=1e-300)
        assert Df[0, j] == pytest.approx(c[j] / d.b0, rel=1e-14)
    K = d.controller_ss(normalized, feedforward=True)
    assert K.input_labels == ["r", "r_d1", "r_d2", "r_d3", "y"]


# ------------------------------------------------------------------------- frequency domain
def _continuous_loop_response(d, b, w, derivative):
    """T_ry(jw) of the continuous loop, from the ESO and plant equations solved here.

    Unknowns X = [z (n+1), u, y]: (s - A + L C) z - B u - L y = 0, b0 u + Kz z - sum c_j D_j r = 0,
    s^n y - b u = 0 (plant b / s^n), r = 1.
    """
    n = d.order
    m = n + 1
    s = 1j * w
    L = np.asarray(d.beta)
    k = np.asarray(d.k)
    M = np.zeros((m + 2, m + 2), dtype=complex)
    rhs = np.zeros(m + 2, dtype=complex)
    A = np.eye(m, k=1)
    M[:m, :m] = s * np.eye(m) - A + np.outer(L, np.eye(m)[0])
    M[n - 1, m] = -d.b0
    M[:m, m + 1] = -L
    M[m, :m] = np.r_[k, 1.0]
    M[m, m] = d.b0
    rhs[m] = k[0] + sum((k[j] if j < n else 1.0) * derivative(s, j) for j in range(1, n + 1))
    M[m + 1, m] = -b
    M[m + 1, m + 1] = s**n
    return np.linalg.solve(M, rhs)[m + 1]


def _discrete_loop_response(d, b, w, derivative):
    """T_ry(e^{jwh}) of the sampled loop (current estimator, exact ZOH of b/s^n), solved here.

    Unknowns [x (prediction, n+1), zhat (n+1), u, y] with z = e^{jwh}:
    z x = Phi zhat + Gamma u;  zhat = x + L_c (y - x_1);  b0 u = sum c_j D_j - Kz zhat;
    y = P_zoh(z) u with P_zoh from Van Loan's matrix exponential of the chain (built here).
    """
    n, h = d.order, d.h
    m = n + 1
    z = np.exp(1j * w * h)
    M = np.zeros((2 * m + 2, 2 * m + 2), dtype=complex)
    rhs = np.zeros(2 * m + 2, dtype=complex)
    Aug = np.zeros((m + 1, m + 1))
    Aug[:m, :m] = np.eye(m, k=1)
    Aug[n - 1, m] = d.b0
    E = scipy.linalg.expm(Aug * h)
    Phi, Gam = E[:m, :m], E[:m, m]
    Lc = np.asarray(d.beta_current)
    k = np.asarray(d.k)
    ix, iz, iu, iy = slice(0, m), slice(m, 2 * m), 2 * m, 2 * m + 1
    M[ix, ix] = z * np.eye(m)
    M[ix, iz] = -Phi
    M[ix, iu] = -Gam
    M[iz, iz] = np.eye(m)
    M[iz, ix] = -(np.eye(m) - np.outer(Lc, np.eye(m)[0]))
    M[iz, iy] = -Lc
    M[iu, iz] = np.r_[k, 1.0]
    M[iu, iu] = d.b0
    rhs[iu] = k[0] + sum((k[j] if j < n else 1.0) * derivative(z, j) for j in range(1, n + 1))
    # plant: ZOH of b / s^n
    Augp = np.zeros((n + 1, n + 1))
    Augp[:n, :n] = np.eye(n, k=1)
    Augp[n - 1, n] = b
    Ep = scipy.linalg.expm(Augp * h)
    Pz = np.eye(n)[0] @ np.linalg.solve(z * np.eye(n) - Ep[:n, :n], Ep[:n, n])
    M[iy, iy] = 1.0
    M[iy, iu] = -Pz
    return np.linalg.solve(M, rhs)[iy]


W_PAPER = np.array([2 * math.pi * 20e3, 1e6, 4e6])


@pytest.mark.parametrize("b_ratio", [1.0, 1.3])
def test_continuous_reference_maps_match_the_loop_equations(b_ratio):
    d = paper_design()
    P = ideal_plant(d.b0 * b_ratio, 2)
    for ff, deriv in (("none", lambda s, j: 0.0), ("exact", lambda s, j: s**j)):
        maps = reference_maps(d, P, ff, omega=W_PAPER)
        T = np.array([_continuous_loop_response(d, d.b0 * b_ratio, w, deriv) for w in W_PAPER])
        got = np.asarray(maps.r_to_y(1j * W_PAPER) if ff == "none" else maps.r_to_y.frdata[0, 0])
        np.testing.assert_allclose(np.ravel(got), T, rtol=1e-7)
        np.testing.assert_allclose(maps.magnitude("r_to_e"), np.abs(1 - T), rtol=1e-6, atol=1e-13)
    if b_ratio == 1.0:
        # b = b0: the observer is exact, the feedforward loop follows r exactly
        assert np.max(reference_maps(d, P, "exact", omega=W_PAPER).magnitude()) < 1e-12
        # and without it the ideal loop: 1 - wc^2/(s + wc)^2
        s = 1j * W_PAPER
        np.testing.assert_allclose(reference_maps(d, P, "none", omega=W_PAPER).magnitude(),
                                   np.abs(s * (s + 2 * d.wc) / (s + d.wc) ** 2), rtol=1e-7)


def test_continuous_td_map_is_the_closed_form_on_the_nominal_plant():
    d = paper_design()
    wd = 4e7
    maps = reference_maps(d, ideal_plant(d.b0, 2), "td", td_bandwidth=wd, omega=W_PAPER)
    s = 1j * W_PAPER
    G = wd**3 / (s + wd) ** 3
    kp, kd = d.k
    T = (kp + (kd * s + s * s) * G) / (s * s + kd * s + kp)
    np.testing.assert_allclose(maps.magnitude("r_to_e"), np.abs(1 - T), rtol=1e-6)


@pytest.mark.parametrize("b_ratio", [1.0, 0.8])
def test_discrete_reference_maps_match_the_loop_equations(b_ratio):
    d = paper_design(h=1e-8)
    P = ideal_plant(d.b0 * b_ratio, 2)
    W = d.preview_stencil()
    sources = {
        "none": lambda z, j: 0.0,
        "exact": lambda z, j: (1j * np.angle(z) / d.h) ** j,
        "preview": lambda z, j: sum(W[j - 1, m + 1] * z**m for m in (-1, 0, 1)),
    }
    for ff, deriv in sources.items():
        maps = reference_maps(d, P, ff, omega=W_PAPER)
        T = np.array([_discrete_loop_response(d, d.b0 * b_ratio, w, deriv) for w in W_PAPER])
        if ff == "none":
            got = np.ravel(maps.r_to_y(np.exp(1j * W_PAPER * d.h)))
        else:
            got = maps.r_to_y.frdata[0, 0]
        np.testing.assert_allclose(got, T, rtol=1e-6)
    # at 20 kHz the feedforward removes the designed lag: |T_re| from 5.7e-2 to ~5e-7
    e_none = reference_maps(d, P, "none", omega=W_PAPER[:1]).magnitude()[0]
    e_exact = reference_maps(d, P, "exact", omega=W_PAPER[:1]).magnitude()[0]
    assert e_none == pytest.approx(2 * W_PAPER[0] / d.wc, rel=0.02)
    assert e_exact < 1e-5 * (1 if b_ratio == 1.0 else 3e2)


def test_reference_maps_reject_bad_input():
    d = paper_design(h=1e-8)
    P = ideal_plant(d.b0, 2)
    with pytest.raises(ValueError, match="feedforward must be one of"):
        reference_maps(d, P, "analytic")
    with pytest.raises(ValueError, match="needs td_bandwidth"):
        reference_maps(d, P, "td")
    with pytest.raises(ValueError, match="needs a discrete design"):
        reference_maps(paper_design(), P, "preview")
    with pytest.raises(ValueError, match="Nyquist"):
        reference_maps(d, P, "none", omega=[1e9])
    with pytest.raises(TypeError, match="plant must be"):
        reference_maps(d, "b/s^2")


# ------------------------------------------------------------------------- time domain
def _independent_run(c: DiscreteLADRC, sc, act, ff_table=None, td=None):
    """Per-sample loop written here: actuator exact ZOH (linear, no hysteresis), current
    estimator, feedforward law u0 = k1 (r - z1) + sum (c_j r^(j) - k_{j+1} z_{j+1}) + r^(n)."""
    sig = sc.signals()
    lin = linearize(act)
    ns = lin.A.shape[0]
    M = np.zeros((ns + 1, ns + 1))
    M[:ns, :ns] = lin.A * sc.h
    M[:ns, ns] = lin.B[:, 0] * sc.h
    E = scipy.linalg.expm(M)
    Ad, Bd, Cp = E[:ns, :ns], E[:ns, ns], lin.C[0]
    n = c.order
    Phi, Gam, H, L, k = (np.asarray(a) for a in (c.Phi, c.Gamma, c.H, c.L_c, c.k))
    xi = np.zeros(ns)
    z = np.zeros(n + 1)
    uprev = 0.0
    xt = np.zeros(n + 1)
    rprev = 0.0
    us = []
    for kk in range(sc.n_steps):
        ym = Cp @ xi + sig.d_out[kk] + sig.n_fb[kk]
        rc = sig.r[kk] + sig.n_ref[kk]
        q = Phi @ z + Gam * uprev
        z = q + L * (ym - H @ q)
        if td is not None:
            xt = td.Phi @ xt + td.G_prev * rprev + td.G_curr * rc
            rprev = rc
            rd = xt[1:]
        else:
            rd = ff_table[kk]
        u0 = k[0] * (rc - z[0]) + sum(k[j] * (rd[j - 1] - z[j]) for j in range(1, n)) + rd[n - 1]
        u = (u0 - z[n]) / c.b0
        us.append(u)
        uprev = u
        xi = Ad @ xi + Bd * (u + sig.d_in[kk])
    return np.array(us)


@pytest.mark.parametrize("source", ["exact", "preview", "td"])
def test_kernel_feedforward_equals_an_independent_loop(source):
    sc = paper_scenario(duration=12e-6, reference_noise_windows=((2e-6, 8e-6),),
                        input_disturbance=((5e-6, 0.2),))
    act = paper_actuator(u_max=math.inf)
    d = paper_design(h=1e-8)
    c = DiscreteLADRC.from_design(d, source, td_bandwidth=4e7)
    res = simulate(c, scenario=sc, model=PiezoModel(act, None))
    if source == "td":
        ref = _independent_run(c, sc, act, td=d.tracking_differentiator(4e7))
    elif source == "exact":
        ref = _independent_run(c, sc, act, ff_table=sc.reference_derivatives(2)[1:].T)
    else:
        # central differences of the gap-free trajectory, written out
        h = sc.h
        t = sc.time()
        rr = sc.reference_continuous
        tab = np.column_stack([(rr(t + h) - rr(t - h)) / (2 * h),
                               (rr(t + h) - 2 * rr(t) + rr(t - h)) / h**2])
        ref = _independent_run(c, sc, act, ff_table=tab)
    np.testing.assert_allclose(res.u, ref, rtol=0, atol=1e-9 * np.max(np.abs(ref)))
    assert np.max(np.abs(res.u)) > 0.05


def test_feedforward_table_and_controller_checks():
    d = paper_design(h=1e-8)
    with pytest.raises(ValueError, match="needs td_bandwidth"):
        DiscreteLADRC.from_design(d, "td")
    with pytest.raises(ValueError, match="feedforward must be None"):
        DiscreteLADRC.from_design(d, "analytic")
    with pytest.raises(ValueError, match="order 3, the controller of order 2"):
        DiscreteLADRC.from_design(d).__class__(
            **{**{f: getattr(DiscreteLADRC.from_design(d), f) for f in
                  ("Phi", "Gamma", "H", "L_c", "k", "b0", "h")},
               "feedforward": ReferenceFeedforward("exact", 3)})
    with pytest.raises(ValueError, match="runs inside the loop"):
        DiscreteLADRC.from_design(d, "td", td_bandwidth=1e7).feedforward.derivative_table(
            paper_scenario(duration=1e-6))
    c = DiscreteLADRC.from_design(d, "preview", lookahead=2)
    assert c.feedforward.lookahead == 2 and "lookahead 2" in c.feedforward.describe()
    np.testing.assert_array_equal(c.c_ff, d.feedforward_gains)


@pytest.mark.parametrize("n", [1, 2])
def test_ideal_loop_with_a_tracking_differentiator_is_its_transfer_function(n):
    """Steady state of a sine through the sampled ideal loop = |T(jw)|, T in closed form."""
    wc, wd, h = 1.0, 6.0, 2e-3
    w = 0.7
    t = np.arange(int(60 / h)) * h
    y = ideal_closed_loop(np.sin(w * t), wc, h, n, feedforward="td", td_bandwidth=wd)
    s = 1j * w
    k = [math.comb(n, i - 1) * wc ** (n - i + 1) for i in range(1, n + 1)]
    G = wd ** (n + 1) / (s + wd) ** (n + 1)
    num = k[0] + sum(k[i - 1] * s ** (i - 1) * G for i in range(2, n + 1)) + s**n * G
    T = num / (s + wc) ** n
    tail = t > 40
    want = np.abs(T) * np.sin(w * t + np.angle(T))
    np.testing.assert_allclose(y[tail], want[tail], rtol=0, atol=1e-5)
    # exact / preview: the smooth trajectory plus the loop's response to the gaps
    sm = np.sin(w * t)
    assert np.array_equal(ideal_closed_loop(sm, wc, h, n, feedforward="exact", smooth=sm), sm)
    with pytest.raises(ValueError, match="td_bandwidth"):
        ideal_closed_loop(sm, wc, h, n, feedforward="td")


@pytest.mark.slow
def test_paper_scenario_errors_against_r_with_feedforward():
    """The headline figures against r: exact and preview reach the paper's nominal 0.043 %."""
    d = paper_design(h=1e-8)
    sc = paper_scenario()
    out = {}
    for src in ("exact", "preview", "td", None):
        c = DiscreteLADRC.from_design(d, src, td_bandwidth=4e7)
        res = simulate(c, scenario=sc, model=PiezoModel(paper_actuator(), paper_hysteresis()),
                       ideal_wc=d.wc)
        out[src] = compute_metrics(res, sc)
    for src in ("exact", "preview"):
        m = out[src]
        assert m.errors_vs_reference.nominal <= 0.043
        # with exact derivatives the error against r is the compensation error
        assert m.errors_vs_reference.nominal == pytest.approx(m.errors_vs_ideal.nominal, rel=0.05)
        # the max is the one-sample gap at 50 us: a w h / 0.7 = 0.126 %
        assert m.errors_vs_reference.max == pytest.approx(0.126, abs=0.005)
    # the tracking differentiator (wd = 3 wo): about 100x better than without feedforward
    ratio = out[None].errors_vs_reference.nominal / out["td"].errors_vs_reference.nominal
    assert 50 < ratio < 200
