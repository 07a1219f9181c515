"""Numeric LADRC design objects: gains vs closed forms, eigenvalues, systems, validation."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from conftest import EPS
from hypothesis import given, settings
from hypothesis import strategies as st

from adrc_design import InvalidParameterError, LADRCDesign
from adrc_design.paper import constants as paper_constants
from adrc_design.paper import paper_design

ORDERS = [1, 2, 3, 4]


# ----------------------------------------------------------------------------- closed forms
def test_paper_gains_match_paper_equations(paper_continuous):
    d = paper_continuous
    wo, wc = 4e7 / 3, 4e7 / 9  # paper section IV.A
    # paper eq. 11: beta = [3 wo, 3 wo^2, wo^3]; eq. 15: Kp = wc^2, Kd = 2 wc
    np.testing.assert_allclose(d.beta, [3 * wo, 3 * wo**2, wo**3], rtol=1e-15)
    np.testing.assert_allclose(d.k, [wc**2, 2 * wc], rtol=1e-15)
    assert d.k_ratio == pytest.approx(3.0, rel=1e-15)
    assert (d.order, d.b0, d.p_on, d.h) == (2, 1.78e10, "estimate", None)


@pytest.mark.parametrize("n", ORDERS)
def test_continuous_gains_closed_form(n):
    wo, wc = 7.3e5, 1.9e5
    d = LADRCDesign(order=n, b0=2.5, wo=wo, wc=wc)
    # (s + wo)^(n+1) -> beta_i = C(n+1, i) wo^i ; (s + wc)^n -> k_i = C(n, i-1) wc^(n-i+1)
    beta_ref = [math.comb(n + 1, i) * wo**i for i in range(1, n + 2)]
    k_ref = [math.comb(n, i - 1) * wc ** (n - i + 1) for i in range(1, n + 1)]
    np.testing.assert_allclose(d.beta, beta_ref, rtol=4 * EPS)
    np.testing.assert_allclose(d.k, k_ref, rtol=4 * EPS)


def _lc_closed_form(n, wo, h):
    """Closed forms: n = 2 from Miklosovic et al. 2006; n = 1 derived
    by hand: (I - L H) Phi = [[1-l1, h(1-l1)], [-l2, 1-l2 h]] has det 1-l1 and trace
    2-l1-l2 h; matching (z-beta)^2 gives l1 = 1-beta^2, l2 = (1-beta)^2/h."""
    b = math.exp(-wo * h)
    if n == 1:
        return [1 - b**2, (1 - b) ** 2 / h]
    if n == 2:
        return [1 - b**3, 1.5 / h * (1 - b) ** 2 * (1 + b), (1 - b) ** 3 / h**2]
    raise ValueError(n)


def _lc_ackermann(n, wo, h):
    """Independent reference: Ackermann's formula for the current estimator (Franklin,
    Powell & Workman, Digital Control): L_c = alpha(Phi) O^-1 e_N, O = [H Phi; ...; H Phi^N],
    alpha(z) = (z - beta)^N, in scaled coordinates (h = 1) then unscaled by h^-(i-1)."""
    N = n + 1
    Phi = np.array([[1.0 / math.factorial(j - i) if j >= i else 0.0 for j in range(N)] for i in range(N)])
    H = np.zeros((1, N))
    H[0, 0] = 1.0
    # alpha(Phi) = (Phi - beta I)^N as a matrix power; the diagonal 1 - beta via expm1 so the
    # reference itself does not suffer the cancellation it is meant to check
    base = Phi - np.eye(N) * np.diag(Phi) + np.eye(N) * -math.expm1(-wo * h)
    alpha = np.linalg.matrix_power(base, N)
    O = np.vstack([H @ np.linalg.matrix_power(Phi, i) for i in range(1, N + 1)])
    e = np.zeros(N)
    e[-1] = 1.0
    lam = alpha @ np.linalg.solve(O, e)
    return lam / h ** np.arange(N)


@pytest.mark.parametrize("n", [1, 2])
@pytest.mark.parametrize("x", [0.01, 0.133, 1.0, 2.0])  # wo h (<= 2, adrc_design.limits): not small, so the naive closed form is exact enough
def test_current_gains_closed_form(n, x):
    wo = 4e7 / 3
    h = x / wo
    d = LADRCDesign(order=n, b0=1.78e10, wo=wo, wc=wo / 3, h=h)
    # naive 1 - beta loses ~eps/x relative: tolerance 1e-12 covers x >= 0.01
    np.testing.assert_allclose(d.beta_current, _lc_closed_form(n, wo, h), rtol=1e-12)


@pytest.mark.parametrize("n", ORDERS)
@pytest.mark.parametrize("x", [0.05, 0.5, 2.0])
def test_current_gains_vs_ackermann(n, x):
    wo = 3.0e4
    h = x / wo
    d = LADRCDesign(order=n, b0=1.78e10, wo=wo, wc=wo / 4, h=h)
    # Ackermann in float: O is unit-triangular-like with entries <= N^N/N!, cond(O) < 1e4 for
    # N <= 5, so ~1e-11 relative is what the reference itself guarantees
    np.testing.assert_allclose(d.beta_current, _lc_ackermann(n, wo, h), rtol=1e-10)


@pytest.mark.parametrize("n", ORDERS)
def test_predictive_gains_are_phi_times_current(n):
    d = LADRCDesign(order=n, b0=1.78e10, wo=2e3, wc=5e2, h=1e-4)
    Phi = d.discrete_matrices().Phi
    np.testing.assert_allclose(d.beta_predictive, Phi @ d.beta_current, rtol=1e-14)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("x", [1e-3, 1e-6, 1e-9, 1e-12])
def test_h_to_zero_limit_of_discrete_gains(n, x):
    """L_c,i / h -> beta_i (continuous) as h -> 0, with the known first-order term.

    Series (sympy, see test_symbolic.test_lc_series_first_order): L_c,i / (h beta_i) =
    1 - (n+1) x / 2 + c_i x^2 with 0 < c_i <= 6 for n <= 5, x = wo h. So after removing the
    first-order term the residual is <= 6 x^2 + rounding (~ (n+2) eps from the product
    d^m q(beta) / h^e). A naive ``1 - exp(-x)`` would leave a relative error ~ m eps / x:
    ~ 1e-4 at x = 1e-12, caught here.
    """
    wo = 4e7 / 3
    h = x / wo
    d = LADRCDesign(order=n, b0=1.78e10, wo=wo, wc=wo / 3, h=h)
    ratio = d.beta_current / (h * d.beta)
    resid = ratio - (1 - (n + 1) * x / 2)
    assert np.all(np.abs(resid) <= 6 * x**2 + 16 * (n + 2) * EPS), resid


def test_observer_poles_z_and_discrete_matrices(paper_discrete):
    d = paper_discrete
    b = math.exp(-d.wo * d.h)
    np.testing.assert_allclose(d.observer_poles_z, [b] * 3, rtol=1e-15)
    h, b0 = d.h, d.b0
    m = d.discrete_matrices()
    # Miklosovic et al. 2006, n = 2
    np.testing.assert_allclose(m.Phi, [[1, h, h**2 / 2], [0, 1, h], [0, 0, 1]], rtol=1e-15)
    np.testing.assert_allclose(m.Gamma.ravel(), [b0 * h**2 / 2, b0 * h, 0], rtol=1e-15)
    np.testing.assert_array_equal(m.H, [[1, 0, 0]])
    e = d.eso_matrices()
    np.testing.assert_array_equal(e.A, [[0, 1, 0], [0, 0, 1], [0, 0, 0]])  # paper eq. 8
    np.testing.assert_array_equal(e.B.ravel(), [0, b0, 0])
    np.testing.assert_array_equal(e.C, [[1, 0, 0]])


# ----------------------------------------------------------------------------- eigenvalues
def _cluster_check(eigs, target, m, scale_norm):
    """Eigenvalues of a matrix with one designed eigenvalue of multiplicity m.

    A backward-stable eigen solver returns exact eigenvalues of M + E, |E| ~ eps |M|; an
    m-fold defective eigenvalue then moves by up to ~ (eps |M|)^(1/m) (Lidskii), but the
    mean of the cluster moves only by ~ eps |M| (the trace is linear in E). So: mean to
    ~ 1e3 eps |M|, each eigenvalue to 10 (1e3 eps |M|)^(1/m) (factor 10 for the constant).
    """
    eigs = np.asarray(eigs)
    tol_mean = 1e3 * EPS * scale_norm
    assert abs(eigs.mean() - target) <= tol_mean * max(1.0, abs(target))
    tol_each = 10 * (1e3 * EPS * scale_norm) ** (1.0 / m)
    assert np.max(np.abs(eigs - target)) <= tol_each * max(1.0, abs(target))


_orders = st.integers(min_value=1, max_value=5)
_log_w = st.floats(min_value=-2.0, max_value=8.0)  # log10 of wo in rad/s
_ratio = st.floats(min_value=1.0, max_value=20.0)  # wo / wc
_log_x = st.floats(min_value=-4.0, max_value=math.log10(2.0))  # log10 of wo h (<= 2: adrc_design.limits)


@settings(max_examples=60, deadline=None)
@given(n=_orders, lw=_log_w, kr=_ratio)
def test_continuous_eigenvalues_where_designed(n, lw, kr):
    wo = 10.0**lw
    d = LADRCDesign(order=n, b0=3.0, wo=wo, wc=wo / kr)
    e = d.eso_matrices()
    # observer: A - L C in the scaled state w_i = z_i / wo^(i-1), divided by wo: eigenvalue -1
    T = np.diag(wo ** -np.arange(n + 1.0))
    M = T @ (e.A - np.outer(d.beta, e.C[0])) @ np.linalg.inv(T) / wo
    _cluster_check(np.linalg.eigvals(M), -1.0, n + 1, np.linalg.norm(M))
    # controller: ideal loop Ap - e_n k on the chain of n integrators, scaled by wc
    wc = d.wc
    Ap = np.eye(n, k=1)
    Ap[-1, :] -= d.k
    Tc = np.diag(wc ** -np.arange(float(n)))
    Mc = Tc @ Ap @ np.linalg.inv(Tc) / wc
    _cluster_check(np.linalg.eigvals(Mc), -1.0, n, np.linalg.norm(Mc))


@settings(max_examples=60, deadline=None)
@given(n=_orders, lw=_log_w, kr=_ratio, lx=_log_x)
def test_discrete_eigenvalues_where_designed(n, lw, kr, lx):
    wo = 10.0**lw
    h = 10.0**lx / wo
    d = LADRCDesign(order=n, b0=3.0, wo=wo, wc=wo / kr, h=h)
    m = d.discrete_matrices()
    N = n + 1
    Mphys = (np.eye(N) - np.outer(d.beta_current, m.H[0])) @ m.Phi
    # scaled state w = S x, S = diag(h^i): entries O(1), same eigenvalues
    S = np.diag(h ** np.arange(float(N)))
    M = S @ Mphys @ np.linalg.inv(S)
    b = math.exp(-wo * h)
    _cluster_check(np.linalg.eigvals(M), b, N, np.linalg.norm(M))
    np.testing.assert_allclose(d.observer_poles_z, b, rtol=1e-15)
    # predictive form: Phi - L_p H has the same eigenvalues
    Mp = S @ (m.Phi - np.outer(d.beta_predictive, m.H[0])) @ np.linalg.inv(S)
    _cluster_check(np.linalg.eigvals(Mp), b, N, np.linalg.norm(Mp))
    # controller poles: sampled ideal loop Phi_p - Gamma_p k / b0, built here from the matrices
    Pp = m.Phi[:n, :n] - np.outer(m.Gamma[:n, 0] / d.b0, d.k)
    Sp = S[:n, :n]
    Pps = Sp @ Pp @ np.linalg.inv(Sp)
    np.testing.assert_allclose(np.poly(np.linalg.eigvals(Pps)), np.poly(d.controller_poles_z), atol=1e-9)
    # and they approach exp(-wc h): the mean deviates by ~(n+1)/4 (wc h)^2 (measured series)
    xc = d.wc * h
    assert abs(np.mean(d.controller_poles_z) - math.exp(-xc)) <= 0.4 * (n + 1) * xc**2 + 1e-12


# ----------------------------------------------------------------------------- systems
def _freq_points(rng, scale, k=6):
    return scale * 10.0 ** rng.uniform(-2, 2, size=k)


def _ss_response(A, B, C, D, x):
    """C (x I - A)^-1 B + D at complex x (dense solve; an independent evaluation)."""
    N = A.shape[0]
    return (C @ np.linalg.solve(x * np.eye(N) - A, B) + D)[0]


@pytest.mark.parametrize("n", ORDERS)
@pytest.mark.parametrize("p_on", ["estimate", "measured"])
@pytest.mark.parametrize("h", [None, 1e-4])
def test_state_space_and_transfer_function_agree(n, p_on, h):
    rng = np.random.default_rng(100 * n + (h is None))
    wo = 2.0e3
    d = LADRCDesign(order=n, b0=40.0, wo=wo, wc=wo / 3.5, h=h, p_on=p_on)
    sys_ss = d.controller_ss()
    sys_tf = d.controller_tf()
    two = d.two_dof()
    A, B, C, D = (np.array(M) for M in d.controller_matrices(normalized=True))
    for w in _freq_points(rng, d.wc):
        x = 1j * w if h is None else np.exp(1j * w * h)
        ref = _ss_response(A, B, C, D, x)  # the normalized realisation, evaluated here
        g_ss = np.array(sys_ss(x)).ravel()
        g_tf = np.array(sys_tf(x)).ravel()
        # the normalized realisation is well conditioned (entries O(wo)); 1e-8 relative leaves
        # room for cond(xI - A) ~ (wo/w)^(n+1) at the lowest test frequency
        np.testing.assert_allclose(g_ss, ref, rtol=1e-8)
        np.testing.assert_allclose(g_tf, ref, rtol=1e-8)
        np.testing.assert_allclose(complex(two.CF(x)), ref[0], rtol=1e-8)
        np.testing.assert_allclose(complex(two.C(x)), -ref[1], rtol=1e-8)


def test_paper_scale_systems_agree_with_normalized_twin(paper_discrete, paper_continuous):
    """Paper scale (coefficients over ~20 decades) vs the same design in time units of 1/wc."""
    for d in (paper_continuous, paper_discrete):
        scale = d.wc
        twin = d.replace(wo=d.wo / scale, wc=1.0, b0=d.b0 / scale**2,
                         h=None if d.h is None else d.h * scale)
        rng = np.random.default_rng(7)
        for w in _freq_points(rng, 1.0):
            x = 1j * w if d.h is None else np.exp(1j * w * twin.h)
            xs = 1j * w * scale if d.h is None else x
            # u = (k1 r - ...) / b0: in the twin r -> u and y -> u are identical (b0, k scale alike)
            g = np.array(d.controller_tf()(xs)).ravel()
            gt = np.array(twin.controller_tf()(x)).ravel()
            np.testing.assert_allclose(g, gt, rtol=1e-9)
            g2 = np.array(d.controller_ss(normalized=True)(xs)).ravel()
            np.testing.assert_allclose(g2, gt, rtol=1e-9)


def test_system_names_and_dt(paper_discrete, paper_continuous):
    for d in (paper_discrete, paper_continuous):
        for sys in (d.controller_ss(), d.controller_tf()):
            assert sys.input_labels == ["r", "y"]
            assert sys.output_labels == ["u"]
            assert sys.dt == (d.h if d.h else 0)
    assert paper_discrete.controller_ss().nstates == 3


def test_discrete_controller_follows_contract_convention(paper_discrete):
    """controller_ss state/equations == the current-estimator convention of docs/conventions."""
    d = paper_discrete
    A, B, C, D = d.controller_matrices()
    m = d.discrete_matrices()
    L, k, b0 = d.beta_current, d.k, d.b0
    rng = np.random.default_rng(3)
    x = rng.normal(size=3) * [1, d.wo, d.wo**2]
    r, y = 0.3, -0.2
    zhat = x + L * (y - x[0])
    u = (k[0] * (r - zhat[0]) - k[1] * zhat[1] - zhat[2]) / b0
    xn = m.Phi @ zhat + m.Gamma[:, 0] * u
    np.testing.assert_allclose(C @ x + D @ [r, y], [u], rtol=1e-12)
    np.testing.assert_allclose(A @ x + B @ [r, y], xn, rtol=1e-12, atol=1e-12 * np.abs(xn).max())


@pytest.mark.parametrize("n", [1, 2])
@pytest.mark.parametrize("p_on", ["estimate", "measured"])
def test_filtered_pid_reproduces_feedback_tf(n, p_on):
    d = LADRCDesign(order=n, b0=5.0, wo=300.0, wc=80.0, p_on=p_on)
    pid = d.filtered_pid()
    C = d.two_dof().C
    for w in [1.0, 17.0, 80.0, 300.0, 5e3]:
        s = 1j * w
        direct = (pid.kp + pid.ki / s + pid.kd * s + pid.kdd * s**2) / (1 + pid.tf1 * s + pid.tf2 * s**2)
        np.testing.assert_allclose(direct, complex(C(s)), rtol=1e-12)
        np.testing.assert_allclose(complex(pid.tf()(s)), direct, rtol=1e-12)
    if p_on == "estimate":
        assert pid.kdd == 0.0 and (n == 2 or (pid.kd == 0.0 and pid.tf2 == 0.0))
    else:
        assert (pid.kd if n == 1 else pid.kdd) > 0


def test_prefilter_is_improper_for_estimate_variant(paper_continuous):
    num, den = paper_continuous.two_dof().prefilter()
    # Tian & Gao 2007: n = 2, F numerator degree 3, denominator degree 2
    assert (len(np.trim_zeros(num, "f")) - 1, len(np.trim_zeros(den, "f")) - 1) == (3, 2)


# ----------------------------------------------------------------------------- validation
BAD = [
    ({"order": 0}, ValueError, r"order .*>= 1"),
    ({"order": -2}, ValueError, r"order .*>= 1"),
    ({"order": True}, TypeError, r"order must be an int"),
    ({"order": 2.0}, TypeError, r"order must be an int"),
    ({"order": "2"}, TypeError, r"order must be an int"),
    ({"b0": 0.0}, ValueError, r"b0 must be a finite nonzero float"),
    ({"b0": float("nan")}, ValueError, r"b0 must be a finite nonzero"),
    ({"b0": float("inf")}, ValueError, r"b0 must be a finite nonzero"),
    ({"b0": "1"}, TypeError, r"b0 must be"),
    ({"wo": 0.0}, ValueError, r"wo must be a finite float > 0"),
    ({"wo": -1.0}, ValueError, r"wo must be a finite float > 0"),
    ({"wo": float("nan")}, ValueError, r"wo must be a finite float > 0"),
    ({"wo": float("inf")}, ValueError, r"wo must be a finite float > 0"),
    ({"wo": 1j}, TypeError, r"wo must be"),
    ({"wc": 0.0}, ValueError, r"wc must be a finite float > 0"),
    ({"wc": float("-inf")}, ValueError, r"wc must be a finite float > 0"),
    ({"wc": "3"}, TypeError, r"wc must be"),
    ({"h": 0.0}, ValueError, r"h must be None or a finite float > 0"),
    ({"h": -1e-8}, ValueError, r"h must be None or a finite float > 0"),
    ({"h": float("nan")}, ValueError, r"h must be None or a finite float > 0"),
    ({"h": True}, TypeError, r"h must be"),
    ({"p_on": "y"}, ValueError, r"p_on must be one of \('estimate', 'measured'\)"),
    ({"p_on": 1}, TypeError, r"p_on must be one of"),
]


@pytest.mark.parametrize("kw,exc,msg", BAD)
def test_invalid_fields_raise_clear_errors(kw, exc, msg):
    base = {"b0": 1.78e10, "wo": 4e7 / 3}
    with pytest.raises(exc, match=msg):
        LADRCDesign(**{**base, **kw})
    with pytest.raises(exc, match=msg):
        LADRCDesign(**base).replace(**kw)


@pytest.mark.parametrize("attr", ["beta_current", "beta_predictive", "observer_poles_z", "controller_poles_z"])
def test_discrete_properties_need_h(paper_continuous, attr):
    with pytest.raises(ValueError, match=r"h must be a finite float > 0"):
        getattr(paper_continuous, attr)


def test_discrete_methods_need_h(paper_continuous, paper_discrete):
    with pytest.raises(ValueError, match="h must be"):
        paper_continuous.discrete_matrices()
    with pytest.raises(ValueError, match="h must be"):
        paper_continuous.runtime()
    with pytest.raises(ValueError, match="h must be None"):
        paper_discrete.filtered_pid()
    with pytest.raises(ValueError, match="order must be 1 or 2"):
        paper_continuous.replace(order=3).filtered_pid()


def test_frozen_normalised_and_readonly(paper_discrete):
    d = paper_discrete
    with pytest.raises(dataclasses.FrozenInstanceError):
        d.wo = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        d.beta[0] = 0.0  # read-only arrays: cached values cannot be corrupted
    d2 = LADRCDesign(order=np.int64(2), b0=np.float32(2.0), wo=1, wc=np.float64(0.3), h=1)
    assert type(d2.order) is int and all(type(v) is float for v in (d2.b0, d2.wo, d2.wc, d2.h))
    assert d == paper_design(h=1e-8) and hash(d) == hash(paper_design(h=1e-8))
    assert d.replace(h=None) == paper_design()
    # the paper states wc = 4e7/9 and wo = 4e7/3 (section IV.A): the rule wc = wo/3
    assert paper_constants.WC == pytest.approx(paper_constants.WO / 3, rel=1e-15)
    assert re.search(r"wo=13333333\.3", repr(d))


@pytest.mark.parametrize("order", [2, 3])
def test_discrete_tf_form_warns_when_its_polynomials_lose_accuracy(order):
    """Independent check: at wo*h = 1e-4 the z-polynomials of an n >= 2 design cancel (poles
    (z - exp(-wo h))^(n+1) expanded), and the TF form must say so instead of being silently
    wrong; at the paper's wo*h = 0.133 it stays silent (relative deviation ~1e-8)."""
    import warnings

    from adrc_design import ConditioningWarning

    fine = LADRCDesign(order=order, wo=1e4, wc=1e4 / 3, b0=1.0, h=1e-8)
    with pytest.warns(ConditioningWarning, match="controller_ss"):
        fine.controller_tf()
    with warnings.catch_warnings():
        warnings.simplefilter("error", ConditioningWarning)
        paper_design(h=1e-8).replace(order=order).controller_tf()


def test_matrix_results_are_named_dataclasses():
    from adrc_design import ControllerMatrices

    m = paper_design(h=1e-8).controller_matrices()
    assert isinstance(m, ControllerMatrices) and m.B.shape == (3, 2) and m.D.shape == (1, 2)
    A, B, C, D = m
    assert A is m.A and D is m.D


@pytest.mark.parametrize("design", [
    LADRCDesign(order=2, b0=1.78e10, wo=4e7 / 3, wc=4e7 / 9, h=1e-8),
    LADRCDesign(order=3, b0=-2.5, wo=10.0, h=None, p_on="measured"),
    LADRCDesign(order=1, b0=np.float32(3.0), wo=np.int64(7)),
    LADRCDesign(order=2, b0=1.78e10, wo=4e7 / 3, h=1e-8, controller_tuning="discrete"),
])
def test_to_dict_round_trip(design):
    d = design.to_dict()
    assert set(d) == {"order", "b0", "wo", "wc", "h", "p_on", "controller_tuning"}
    assert LADRCDesign.from_dict(d) == design
    assert LADRCDesign.from_dict(d).to_dict() == d
    import json

    assert LADRCDesign.from_dict(json.loads(json.dumps(d))) == design


def test_from_dict_names_unknown_keys():
    with pytest.raises(InvalidParameterError, match="unknown design key.*'w0'"):
        LADRCDesign.from_dict({"order": 2, "b0": 1.0, "w0": 3.0})
    with pytest.raises(TypeError, match="mapping"):
        LADRCDesign.from_dict([("b0", 1.0)])


def test_wc_defaults_to_the_bandwidth_rule():
    """Without wc the design applies wc = wo / 3, as every command line verb does."""
    d = LADRCDesign(order=2, b0=1.78e10, wo=1e7)
    assert d.wc == 1e7 / 3
    # replace keeps a stored wc unless wc=None asks for the rule again
    assert d.replace(wo=2e7).wc == 1e7 / 3 and d.replace(wo=2e7, wc=None).wc == 2e7 / 3
    with pytest.raises(TypeError, match="needs b0"):
        LADRCDesign(order=2, wo=1e7)
    with pytest.raises(ValueError, match="wo must be a finite float > 0"):
        LADRCDesign(order=2, b0=1.0, wo=float("nan"))
