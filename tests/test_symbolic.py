"""The sympy derivations against closed forms and independent derivations."""

from __future__ import annotations

import sys

import numpy as np
import pytest
import scipy.linalg
import sympy as sp

from adrc_design import symbolic as S

ORDERS = [1, 2, 3, 4]


def _zero(expr) -> bool:
    return sp.simplify(sp.expand(expr)) == 0


@pytest.mark.parametrize("n", ORDERS)
def test_eso_and_controller_gains_closed_form(n):
    # Gao 2003: beta_i = C(n+1, i) wo^i ; k_i = C(n, i-1) wc^(n-i+1)
    for i, b in enumerate(S.eso_gains(n), start=1):
        assert _zero(b - sp.binomial(n + 1, i) * S.wo**i)
    for i, k in enumerate(S.controller_gains(n), start=1):
        assert _zero(k - sp.binomial(n, i - 1) * S.wc ** (n - i + 1))


def test_paper_equations_11_and_15():
    assert S.eso_gains(2) == (3 * S.wo, 3 * S.wo**2, S.wo**3)
    assert S.controller_gains(2) == (S.wc**2, 2 * S.wc)
    A, B, C = S.extended_plant(2)  # paper eq. 8
    assert A == sp.Matrix([[0, 1, 0], [0, 0, 1], [0, 0, 0]])
    assert B == sp.Matrix([0, S.b0, 0]) and C == sp.Matrix([[1, 0, 0]])


def test_current_gains_closed_forms_n1_n2():
    b, h = S.beta, S.h
    # n = 1 by hand (see test_design._lc_closed_form); n = 2: Miklosovic 2006
    ref = {
        1: [1 - b**2, (1 - b) ** 2 / h],
        2: [1 - b**3, sp.Rational(3, 2) / h * (1 - b) ** 2 * (1 + b), (1 - b) ** 3 / h**2],
    }
    for n, r in ref.items():
        for got, want in zip(S.current_estimator_gains(n), r):
            assert _zero(got - want)


@pytest.mark.parametrize("n", ORDERS)
def test_current_gains_exact_charpoly_unscaled(n):
    """Exact check in the *unscaled* coordinates (the derivation used the scaled ones)."""
    Phi, _, H = S.zoh_model(n)
    L = sp.Matrix(S.current_estimator_gains(n))
    M = (sp.eye(n + 1) - L * H) * Phi
    # rational beta and h: exact arithmetic, independent of the symbolic solve
    vals = {S.beta: sp.Rational(3, 7), S.h: sp.Rational(2, 5)}
    Mv = M.subs(vals)
    cp = sp.Poly(Mv.charpoly(S.z).as_expr(), S.z)
    assert cp == sp.Poly((S.z - vals[S.beta]) ** (n + 1), S.z)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_predictive_gains_exact_charpoly(n):
    Phi, _, H = S.zoh_model(n)
    Lp = sp.Matrix(S.predictive_estimator_gains(n))
    vals = {S.beta: sp.Rational(5, 9), S.h: sp.Rational(1, 3)}
    cp = sp.Poly((Phi - Lp * H).subs(vals).charpoly(S.z).as_expr(), S.z)
    assert cp == sp.Poly((S.z - vals[S.beta]) ** (n + 1), S.z)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
def test_factored_gains_have_positive_coefficients(n):
    """The numeric form d^m q(beta) / h^e is accurate only if it equals L_c and q(beta) has
    no cancellation on 0 < beta < 1: all coefficients of q positive (Horner then has relative
    error <= 2 deg(q) eps). Also L_c,i ~ (1 - beta)^i / h^(i-1) (1-based i): the h -> 0 order."""
    for i, ((m, q, e), li) in enumerate(zip(S.current_estimator_gains_factored(n), S.current_estimator_gains(n))):
        assert _zero((1 - S.beta) ** m * q.as_expr() / S.h**e - li)
        assert all(c > 0 for c in q.all_coeffs())
        assert m == i + 1 and e == i
        assert q.eval(1) != 0


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_lc_series_first_order(n):
    """L_c,i / (h beta_i) = 1 - (n+1) x / 2 + O(x^2), x = wo h (used by the h -> 0 test)."""
    x = sp.Symbol("x", positive=True)
    for Li, bi in zip(S.current_estimator_gains(n), S.eso_gains(n)):
        ratio = (Li.subs(S.beta, sp.exp(-x)).subs(S.h, x / S.wo)) / (bi * x / S.wo)
        ser = sp.series(sp.simplify(ratio), x, 0, 2).removeO()
        assert _zero(ser - (1 - sp.Rational(n + 1, 2) * x))


@pytest.mark.parametrize("n", [1, 2, 3])
def test_zoh_model_against_van_loan(n):
    """Phi, Gamma vs scipy's expm of the augmented matrix [[A, B], [0, 0]] (Van Loan)."""
    h, b0 = 0.37, 2.5
    Phi, Gamma, H = S.zoh_func(n)(h, b0)
    A, B, _ = S.extended_plant(n)
    N = n + 1
    M = np.zeros((N + 1, N + 1))
    M[:N, :N] = np.array(A, dtype=float)
    M[:N, N] = np.array(B.subs(S.b0, b0), dtype=float).ravel()
    E = scipy.linalg.expm(M * h)
    np.testing.assert_allclose(np.array(Phi, dtype=float), E[:N, :N], rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(np.array(Gamma, dtype=float).ravel(), E[:N, N], rtol=1e-13, atol=1e-15)


def _laplace_tf(n, p_on):
    """Independent derivation: solve the Laplace-domain equations for U(R, Y) with sympy."""
    A, B, C = S.extended_plant(n)
    k, l_ = S.gain_symbols(n)
    Z = sp.Matrix(sp.symbols(f"Z1:{n + 2}"))
    U, R, Y = sp.symbols("U R Y")
    eqs = list(S.s * Z - (A * Z + B * U + sp.Matrix(l_) * (Y - Z[0])))
    p = Y if p_on == "measured" else Z[0]
    law = k[0] * (R - p) - sum(k[i] * Z[i] for i in range(1, n)) - Z[n]
    eqs.append(S.b0 * U - law)
    sol = sp.solve(eqs, list(Z) + [U], dict=True)[0]
    u = sp.expand(sol[U])
    return sp.together(u.coeff(R)), sp.together(-u.coeff(Y))


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("p_on", ["estimate", "measured"])
def test_two_dof_continuous_vs_direct_solve(n, p_on):
    tfs = S.two_dof(n, p_on)
    CF_ref, C_ref = _laplace_tf(n, p_on)
    den = tfs["den"].as_expr()
    assert sp.cancel(tfs["CF_num"].as_expr() / den - CF_ref) == 0
    assert sp.cancel(tfs["C_num"].as_expr() / den - C_ref) == 0


def test_two_dof_n2_closed_form_and_prefilter_degree():
    """n = 2 (Tian & Gao 2007 form): C(s) = [(k1 l1 + k2 l2 + l3) s^2 + (k1 l2 + k2 l3) s + k1 l3]
    / (b0 s (s^2 + (k2 + l1) s + (k1 + k2 l1 + l2)))."""
    (k1, k2), (l1, l2, l3) = S.gain_symbols(2)
    s = S.s
    tfs = S.two_dof(2)
    C = tfs["C_num"].as_expr() / tfs["den"].as_expr()
    ref = ((k1 * l1 + k2 * l2 + l3) * s**2 + (k1 * l2 + k2 * l3) * s + k1 * l3) / (
        S.b0 * s * (s**2 + (k2 + l1) * s + (k1 + k2 * l1 + l2)))
    assert sp.cancel(C - ref) == 0
    # F = CF / C: numerator degree 3 over 2 (Tian & Gao 2007)
    assert tfs["CF_num"].degree() == 3 and tfs["C_num"].degree() == 2


def _ss_tf_slow(A, B, C, D, var):
    """Reference transfer functions by explicit (var I - A)^-1 (fine for n <= 2)."""
    G = C * (var * sp.eye(A.shape[0]) - A).inv() * B + D
    return [sp.together(g) for g in G]


@pytest.mark.parametrize("n", [1, 2])
@pytest.mark.parametrize("p_on", ["estimate", "measured"])
def test_discrete_two_dof_vs_state_space(n, p_on):
    """The elimination formulas equal the transfer functions of the physical discrete ss."""
    A, B, C, D = S.discrete_controller_state_space(n, p_on)
    g_r, g_y = _ss_tf_slow(A, B, C, D, S.z)
    tfs = S.discrete_two_dof(n, p_on)
    den = tfs["den"].as_expr()
    assert sp.cancel(tfs["CF_num"].as_expr() / den - g_r) == 0
    assert sp.cancel(-tfs["C_num"].as_expr() / den - g_y) == 0


@pytest.mark.parametrize("n", [1, 2, 3])
def test_normalized_realisations_are_similar(n):
    N = n + 1
    S_ = sp.diag(*[S.h**i for i in range(N)])
    for p_on in S.P_ON_VARIANTS:
        A, B, C, D = S.discrete_controller_state_space(n, p_on)
        An, Bn, Cn, Dn = S.discrete_controller_state_space(n, p_on, normalized=True)
        assert sp.simplify(S_ * A * S_.inv() - An) == sp.zeros(N, N)
        assert sp.simplify(S_ * B - Bn) == sp.zeros(N, 2)
        assert sp.simplify(C * S_.inv() - Cn) == sp.zeros(1, N)
        assert sp.simplify(D - Dn) == sp.zeros(1, 2)
        T = sp.diag(*[S.wo ** (-i) for i in range(N)])
        A, B, C, D = S.controller_state_space(n, p_on)
        An, Bn, Cn, Dn = S.controller_state_space(n, p_on, normalized=True)
        assert sp.simplify(T * A * T.inv() - An) == sp.zeros(N, N)
        assert sp.simplify(C * T.inv() - Cn) == sp.zeros(1, N)


@pytest.mark.parametrize("n", [1, 2])
@pytest.mark.parametrize("p_on", ["estimate", "measured"])
def test_filtered_pid_equals_C_exactly(n, p_on):
    eq = S.filtered_pid(n, p_on)
    s = S.s
    pid = (eq["kp"] + eq["ki"] / s + eq["kd"] * s + eq["kdd"] * s**2) / (1 + eq["tf1"] * s + eq["tf2"] * s**2)
    tfs = S.two_dof(n, p_on)
    assert sp.cancel(pid - tfs["C_num"].as_expr() / tfs["den"].as_expr()) == 0
    if p_on == "estimate":
        assert eq["kdd"] == 0 and (n == 2 or eq["kd"] == 0)


def test_continuous_law_structure_matches_contract():
    """u = (k1 (r - z1) - k2 z2 - z3) / b0 and z' = A z + B u + L (y - z1) for n = 2."""
    (k1, k2), (l1, l2, l3) = S.gain_symbols(2)
    A, B, C, D = S.controller_state_space(2, "estimate")
    assert C == sp.Matrix([[-k1 / S.b0, -k2 / S.b0, -1 / S.b0]])
    assert D == sp.Matrix([[k1 / S.b0, 0]])
    assert B[:, 1] == sp.Matrix([l1, l2, l3])
    Am, Bm, Cm, Dm = S.controller_state_space(2, "measured")
    assert Cm == sp.Matrix([[0, -k2 / S.b0, -1 / S.b0]]) and Dm == sp.Matrix([[k1 / S.b0, -k1 / S.b0]])


def test_invalid_arguments():
    with pytest.raises(ValueError, match="order must be an int >= 1"):
        S.eso_gains(0)
    with pytest.raises(TypeError, match="order must be an int"):
        S.eso_gains(True)
    with pytest.raises(ValueError, match="p_on must be one of"):
        S.two_dof(2, "y")
    with pytest.raises(ValueError, match="order must be 1 or 2"):
        S.filtered_pid(3)


def test_lambdified_functions_are_cached():
    assert S.current_gains_func(3) is S.current_gains_func(3)
    assert S.controller_ss_func(2, "estimate", True) is S.controller_ss_func(2, "estimate", True)


def test_import_is_light():
    """Importing adrc_design pulls in neither casadi, matplotlib nor sympy (checked in a
    fresh interpreter, since this test process has imported them already)."""
    import subprocess

    code = ("import sys, adrc_design; "
            "print(sorted(m for m in ('casadi', 'matplotlib', 'sympy', 'control') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert res.stdout.strip() == "[]"
