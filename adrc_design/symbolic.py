"""Symbolic (sympy) derivation of every Linear ADRC formula, for any plant order n >= 1.

This module is the single source of truth for the numbers used in :mod:`adrc_design.design`
and :mod:`adrc_design.runtime`: each derivation below returns sympy objects, and the
``*_func`` helpers turn them into plain numeric functions **once** per order (``functools``
cache). Numeric code never retypes a formula.

Plant of order n (paper eq. 4, generalised): ``y^(n) = f + b0 u``. Extended state
``x = [y, y', ..., y^(n-1), f]`` (paper eqs. 7-8):

* ESO ``z' = A z + B u + L (y - z1)`` with ``det(sI - (A - L C)) = (s + wo)^(n+1)``
  (Gao 2003, bandwidth parameterisation; paper eq. 11 for n = 2).
* Control ``u = (k1 (r - z1) - k2 z2 - ... - kn zn - z_{n+1}) / b0`` with the ideal loop
  ``s^n + kn s^(n-1) + ... + k1 = (s + wc)^n`` (paper eq. 15 for n = 2). Variant
  ``p_on="measured"``: the P term uses the measured ``y`` instead of ``z1``.
* ZOH model ``(Phi, Gamma, H)`` and the current-estimator gains ``L_c`` with
  ``det(zI - (I - L_c H) Phi) = (z - beta)^(n+1)``, ``beta = exp(-wo h)``; predictive gains
  ``L_p = Phi L_c`` (Miklosovic, Radke & Gao 2006, "Discrete implementation and generalization
  of the extended state observer", ACC 2006).
* Reference feedforward ``u0 = sum_i k_i (r^(i-1) - z_i) + r^(n)`` (Gao; Herbst): the
  coefficients of ``r, r', ..., r^(n)`` that make the ideal error dynamics homogeneous
  (:func:`feedforward_gains`), and the central-difference stencils of a previewed reference
  and the tracking differentiator of order n+1 that can supply its derivatives.
* Exact discrete controller gains: ``k`` with every pole of the sampled ideal loop (ZOH chain
  of n integrators) at ``gamma = exp(-wc h)`` (:func:`discrete_controller_gains`).
* The controller as a system from ``(r, y)`` to ``u`` and its two-degree-of-freedom form
  ``u = C F r - C y`` (Tian & Gao 2007, "Frequency response analysis of active disturbance
  rejection based control system"), and the PI / PID-with-filter equivalents (n = 1, 2).

Numerical care
--------------
The discrete gains are derived in the *scaled* state ``w = S x``, ``S = diag(1, h, ..., h^n)``,
where ``S Phi S^-1`` has the pure numbers ``1/(j-i)!`` and the scaled gains
``lambda_i = h^(i-1) L_c,i`` are polynomials in ``beta`` only. Each is factored as
``(1 - beta)^m_i q_i(beta)``; the numeric function takes ``d = 1 - beta`` computed as
``-expm1(-wo h)`` so that no ``1 - beta`` cancellation happens when ``wo h`` is tiny (a naive
``1 - exp(-wo h)`` has relative error ``~eps / (wo h)``, raised to the power ``m_i``).

Examples
--------
The derivations are sympy objects in the symbols of this module (:data:`wo`, :data:`wc`,
:data:`beta`, :data:`h`, :data:`b0`); the ``*_func`` helpers are their numeric twins:

>>> from adrc_design import symbolic as S
>>> S.eso_gains(2)
(3*omega_o, 3*omega_o**2, omega_o**3)
>>> S.controller_gains(2)
(omega_c**2, 2*omega_c)
>>> S.eso_gains_func(2)(10.0)
[30.0, 300.0, 1000.0]
"""

from __future__ import annotations

import functools
from collections.abc import Callable

import sympy as sp

from . import _validation
from ._validation import check_choice, check_int
from .limits import MAX_LOOKAHEAD

__all__ = [
    "P_ON_VARIANTS",
    "s",
    "z",
    "b0",
    "wo",
    "wc",
    "h",
    "beta",
    "d",
    "gain_symbols",
    "extended_plant",
    "eso_gains",
    "controller_gains",
    "zoh_model",
    "scaled_zoh_model",
    "current_estimator_gains",
    "current_estimator_gains_factored",
    "predictive_estimator_gains",
    "controller_state_space",
    "discrete_controller_state_space",
    "two_dof",
    "discrete_two_dof",
    "filtered_pid",
    "ideal_discrete_loop_charpoly",
    "ideal_discrete_loop_scaled",
    "theta",
    "gamma",
    "dg",
    "wd",
    "CONTROLLER_TUNINGS",
    "feedforward_gains",
    "discrete_controller_gains",
    "discrete_controller_gains_factored",
    "central_difference_weights",
    "tracking_differentiator",
    "eso_gains_func",
    "controller_gains_func",
    "current_gains_func",
    "predictive_gains_func",
    "zoh_func",
    "extended_plant_func",
    "controller_ss_func",
    "two_dof_func",
    "filtered_pid_func",
    "ideal_discrete_loop_charpoly_func",
    "feedforward_gains_func",
    "discrete_controller_gains_func",
    "tracking_differentiator_gains_func",
    "ideal_discrete_loop_scaled_func",
]

#: allowed values of the P-term variant
P_ON_VARIANTS = _validation.P_ON_VARIANTS

# Laplace / z variables and design parameters (all positive reals except the variables)
s = sp.Symbol("s")
z = sp.Symbol("z")
b0 = sp.Symbol("b0", nonzero=True, real=True)
wo = sp.Symbol("omega_o", positive=True)
wc = sp.Symbol("omega_c", positive=True)
h = sp.Symbol("h", positive=True)
beta = sp.Symbol("beta", positive=True)
#: ``d = 1 - beta``, passed separately to the numeric functions (computed with expm1)
d = sp.Symbol("d", positive=True)
#: z-plane controller pole ``gamma = exp(-wc h)`` of the exact discrete controller tuning
gamma = sp.Symbol("gamma", positive=True)
#: ``dg = 1 - gamma`` (computed with expm1, as ``d``)
dg = sp.Symbol("d_gamma", positive=True)
#: bandwidth of the tracking differentiator (rad/s)
wd = sp.Symbol("omega_d", positive=True)

#: allowed values of the controller tuning: the continuous gains ``(s + wc)^n`` or the exact
#: discrete ones ``(z - exp(-wc h))^n``
CONTROLLER_TUNINGS = _validation.CONTROLLER_TUNINGS



def _check_n(n) -> int:
    return check_int("order", n, minimum=1)


def _check_p_on(p_on) -> str:
    return check_choice("p_on", p_on, P_ON_VARIANTS)


@functools.lru_cache(maxsize=None)
def gain_symbols(n: int) -> tuple[tuple[sp.Symbol, ...], tuple[sp.Symbol, ...]]:
    """Generic gain symbols ``(k1..kn)`` and observer gains ``(l1..l_{n+1})``.

    Structural results (controller matrices, transfer functions) are derived with these
    generic symbols; the numeric gain values are substituted afterwards. Keeping the
    structure generic keeps sympy fast and lets the numeric code evaluate accurate gains.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    k : tuple of sympy.Symbol
        ``k1, ..., kn`` (real), the controller gains.
    l : tuple of sympy.Symbol
        ``l1, ..., l_{n+1}`` (real), the observer gains.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import gain_symbols
    >>> gain_symbols(2)
    ((k1, k2), (l1, l2, l3))
    """
    _check_n(n)
    k = sp.symbols(f"k1:{n + 1}", real=True)
    l_ = sp.symbols(f"l1:{n + 2}", real=True)
    return tuple(k), tuple(l_)


# ----------------------------------------------------------------------------- continuous
@functools.lru_cache(maxsize=None)
def extended_plant(n: int) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """Extended plant ``x' = A x + B u + E f'``, ``y = C x`` of order n (paper eqs. 7-8).

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    A, B, C : sympy.Matrix
        ``A`` (n+1)x(n+1) shift matrix, ``B = b0 e_n``, ``C = e_1^T``.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import extended_plant
    >>> A, B, C = extended_plant(1)
    >>> A, B.T, C
    (Matrix([
    [0, 1],
    [0, 0]]), Matrix([[b0, 0]]), Matrix([[1, 0]]))
    """
    _check_n(n)
    N = n + 1
    A = sp.Matrix(N, N, lambda i, j: 1 if j == i + 1 else 0)
    B = sp.zeros(N, 1)
    B[n - 1, 0] = b0
    C = sp.zeros(1, N)
    C[0, 0] = 1
    return A, B, C


def _match_linear(charpoly: sp.Poly, target: sp.Poly, unknowns) -> dict:
    """Solve ``charpoly == target`` coefficient-wise for unknowns entering linearly."""
    eqs = [sp.expand(a - b) for a, b in zip(charpoly.all_coeffs()[1:], target.all_coeffs()[1:])]
    Amat, rhs = sp.linear_eq_to_matrix(eqs, list(unknowns))
    sol = Amat.LUsolve(rhs)
    return {u: sp.factor(sp.simplify(v)) for u, v in zip(unknowns, sol)}


@functools.lru_cache(maxsize=None)
def eso_gains(n: int) -> tuple[sp.Expr, ...]:
    """ESO gains ``beta_1..beta_{n+1}`` in ``omega_o`` from ``det(sI-(A-LC)) = (s+wo)^(n+1)``.

    Solved from the characteristic polynomial (not typed in): the result is
    ``beta_i = C(n+1, i) wo^i`` (Gao 2003; paper eq. 11 for n = 2).

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    tuple of sympy.Expr
        The n+1 gains ``beta_1, ..., beta_{n+1}`` as expressions in :data:`wo`.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> import sympy as sp
    >>> from adrc_design.symbolic import eso_gains, wo
    >>> eso_gains(3)
    (4*omega_o, 6*omega_o**2, 4*omega_o**3, omega_o**4)
    >>> all(g == sp.binomial(4, i) * wo**i for i, g in enumerate(eso_gains(3), start=1))
    True
    """
    A, _, C = extended_plant(n)
    _, l_ = gain_symbols(n)
    L = sp.Matrix(l_)
    cp = sp.Poly((A - L * C).charpoly(s).as_expr(), s)
    target = sp.Poly(sp.expand((s + wo) ** (n + 1)), s)
    sol = _match_linear(cp, target, l_)
    return tuple(sol[li] for li in l_)


@functools.lru_cache(maxsize=None)
def controller_gains(n: int) -> tuple[sp.Expr, ...]:
    """Controller gains ``k1..kn`` in ``omega_c`` from the ideal loop ``(s + wc)^n``.

    With a perfect estimate, ``u0 = k1 (r - y) - k2 y' - ... - kn y^(n-1)`` on the chain of n
    integrators gives ``s^n + kn s^(n-1) + ... + k1``; matching ``(s + wc)^n`` yields
    ``k_i = C(n, i-1) wc^(n-i+1)`` (n = 2: ``Kp = wc^2, Kd = 2 wc``, paper eq. 15; the
    bandwidth parameterisation of Gao 2003).

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    tuple of sympy.Expr
        The n gains ``k1, ..., kn`` as expressions in :data:`wc`.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import controller_gains
    >>> controller_gains(2)
    (omega_c**2, 2*omega_c)
    >>> controller_gains(3)
    (omega_c**3, 3*omega_c**2, 3*omega_c)
    """
    _check_n(n)
    k, _ = gain_symbols(n)
    Ap = sp.Matrix(n, n, lambda i, j: 1 if j == i + 1 else 0)
    Bp = sp.zeros(n, 1)
    Bp[n - 1, 0] = 1
    K = sp.Matrix([list(k)])
    cp = sp.Poly((Ap - Bp * K).charpoly(s).as_expr(), s)
    target = sp.Poly(sp.expand((s + wc) ** n), s)
    sol = _match_linear(cp, target, k)
    return tuple(sol[ki] for ki in k)


def _control_law_rows(n: int, p_on: str):
    """Row vectors of ``b0 u = k1 r - Kz z - ky y`` with generic gains (no feedforward)."""
    k, _ = gain_symbols(n)
    if p_on == "estimate":
        Kz = sp.Matrix([list(k) + [1]])
        ky = sp.Integer(0)
    else:  # P term on the measured output
        Kz = sp.Matrix([[0] + list(k[1:]) + [1]])
        ky = k[0]
    return Kz, k[0], ky


@functools.lru_cache(maxsize=None)
def feedforward_gains(n: int) -> tuple[sp.Expr, ...]:
    """Coefficients ``c_0..c_n`` of ``r, r', ..., r^(n)`` in the feedforward control law.

    With the law ``u0 = sum_j c_j r^(j) - sum_i k_i z_i`` and a perfect estimate on the chain
    of n integrators (``y^(n) = u0``), the error ``e = r - y`` obeys
    ``e^(n) + kn e^(n-1) + ... + k1 e = r^(n) + sum_i k_i r^(i-1) - sum_j c_j r^(j)``. Requiring
    the right side to vanish for every ``r`` (a linear system in the ``c_j``) gives
    ``c_{i-1} = k_i`` and ``c_n = 1``: ``u0 = sum_i k_i (r^(i-1) - z_i) + r^(n)`` (set-point
    feedforward of Gao; Herbst). The r -> y map of the ideal loop is then 1; ``c_0 = k1`` is
    the coefficient of the law without feedforward.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    tuple of sympy.Expr
        ``(c_0, ..., c_n)`` in the generic gain symbols of :func:`gain_symbols`.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import feedforward_gains
    >>> feedforward_gains(2)
    (k1, k2, 1)
    """
    _check_n(n)
    k, _ = gain_symbols(n)
    c = sp.symbols(f"c0:{n + 1}")
    # the r-dependent right side of the error equation, as a polynomial in s (r^(j) -> s^j)
    rhs = s**n + sum(k[i] * s**i for i in range(n)) - sum(c[j] * s**j for j in range(n + 1))
    eqs = sp.Poly(sp.expand(rhs), s).all_coeffs()
    sol = sp.solve(eqs, c, dict=True)[0]
    return tuple(sp.simplify(sol[cj]) for cj in c)


def _feedforward_columns(n: int, bu: sp.Matrix):
    """Input columns and feedthrough of ``r', ..., r^(n)``: ``u += c_j r^(j) / b0``.

    ``bu`` is the state's input vector of ``u`` (``B``, ``Gamma``, or their scaled twins).
    """
    c = feedforward_gains(n)
    cols = [bu * c[j] / b0 for j in range(1, n + 1)]
    dcols = [c[j] / b0 for j in range(1, n + 1)]
    return cols, dcols


def _insert_feedforward(n, Ac, Bc, Cc, Dc, bu):
    """``(A, B, C, D)`` with the columns of ``r', ..., r^(n)`` between ``r`` and ``y``."""
    cols, dcols = _feedforward_columns(n, bu)
    B2 = sp.Matrix.hstack(Bc[:, 0], *cols, Bc[:, 1])
    D2 = sp.Matrix([[Dc[0, 0], *dcols, Dc[0, 1]]])
    return Ac, B2, Cc, D2


@functools.lru_cache(maxsize=None)
def controller_state_space(n: int, p_on: str = "estimate", normalized: bool = False,
                           feedforward: bool = False):
    """Continuous controller ``(r, y) -> u`` as state-space matrices with generic gains.

    State: the ESO estimate ``z`` (or ``w_i = z_i / wo^(i-1)`` when ``normalized``, a
    diagonal similarity that balances the matrices at large ``wo``). Equations:
    ``z' = A z + B u + L (y - z1)``, ``u = (k1 r - Kz z - ky y) / b0`` where
    ``Kz = [k1, ..., kn, 1]``, ``ky = 0`` (``p_on="estimate"``) or ``Kz = [0, k2, ..., 1]``,
    ``ky = k1`` (``"measured"``).

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.
    p_on : {"estimate", "measured"}
        P term on the estimate ``z1`` or on the measured ``y``.
    normalized : bool
        Use the scaled state ``w`` instead of ``z``.
    feedforward : bool
        Add the inputs ``r', ..., r^(n)`` of the feedforward law of
        :func:`feedforward_gains` (``u += (k2 r' + ... + kn r^(n-1) + r^(n)) / b0``).

    Returns
    -------
    A, B, C, D : sympy.Matrix
        ``B`` and ``D`` have two columns, for ``r`` and ``y`` (``n + 2`` columns
        ``r, r', ..., r^(n), y`` with ``feedforward``); gains are the symbols of
        :func:`gain_symbols` plus ``b0`` (and ``omega_o`` when normalized).

    Raises
    ------
    TypeError
        ``n`` is not an int, or ``p_on`` is not a string.
    ValueError
        ``n < 1``, or ``p_on`` is not one of :data:`P_ON_VARIANTS`.

    Examples
    --------
    >>> from adrc_design.symbolic import controller_state_space
    >>> A, B, C, D = controller_state_space(2)
    >>> A.shape, B.shape, C.shape, D.shape
    ((3, 3), (3, 2), (1, 3), (1, 2))
    >>> D
    Matrix([[k1/b0, 0]])
    """
    _check_p_on(p_on)
    A, B, C = extended_plant(n)
    _, l_ = gain_symbols(n)
    L = sp.Matrix(l_)
    Kz, k1, ky = _control_law_rows(n, p_on)
    Cu = -Kz / b0
    Du = sp.Matrix([[k1 / b0, -ky / b0]])
    Ac = A - L * C + B * Cu
    Bc = sp.Matrix.hstack(B * Du[0, 0], L + B * Du[0, 1])
    Cc, Dc = Cu, Du
    if feedforward:
        Ac, Bc, Cc, Dc = _insert_feedforward(n, Ac, Bc, Cc, Dc, B)
    if normalized:
        T = sp.diag(*[wo ** (-i) for i in range(n + 1)])
        Ti = sp.diag(*[wo**i for i in range(n + 1)])
        Ac, Bc, Cc = T * Ac * Ti, T * Bc, Cc * Ti
    return tuple(sp.simplify(M) for M in (Ac, Bc, Cc, Dc))


# ----------------------------------------------------------------------------- discrete
@functools.lru_cache(maxsize=None)
def zoh_model(n: int) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """Exact zero-order-hold model of the extended plant with sample time ``h``.

    ``Phi = exp(A h)`` and ``Gamma = int_0^h exp(A t) dt B``; ``A`` is nilpotent
    (``A^(n+1) = 0``) so both series terminate and are exact. ``H = C``.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    Phi, Gamma, H : sympy.Matrix
        ``Phi`` (n+1)x(n+1) and ``Gamma`` (n+1)x1 in ``h`` and ``b0``; ``H`` 1x(n+1)
        (n = 2: ``Phi = [[1, h, h^2/2], [0, 1, h], [0, 0, 1]]``,
        ``Gamma = [b0 h^2/2, b0 h, 0]^T``, Miklosovic, Radke & Gao 2006).

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import zoh_model
    >>> Phi, Gamma, H = zoh_model(2)
    >>> Phi
    Matrix([
    [1, h, h**2/2],
    [0, 1,      h],
    [0, 0,      1]])
    >>> Gamma.T
    Matrix([[b0*h**2/2, b0*h, 0]])
    """
    A, B, C = extended_plant(n)
    N = n + 1
    t = sp.Symbol("t", positive=True)
    eAt = sp.zeros(N, N)
    Ak = sp.eye(N)
    for j in range(N):
        eAt += Ak * t**j / sp.factorial(j)
        Ak = Ak * A
    Phi = eAt.subs(t, h)
    Gamma = (eAt * B).applyfunc(lambda e: sp.integrate(e, (t, 0, h)))
    return Phi, Gamma, C


@functools.lru_cache(maxsize=None)
def scaled_zoh_model(n: int) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
    """ZOH model in the scaled state ``w = S x``, ``S = diag(h^0, ..., h^n)``.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    Phi_w, Gamma_w, H_w : sympy.Matrix
        ``S Phi S^-1`` (entries ``1/(j-i)!`` for ``j >= i``), ``S Gamma / (b0 h^n)`` and
        ``H S^-1``: pure numbers, free of ``h`` and ``b0`` (the input is scaled to
        ``b0 h^n u``).

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import scaled_zoh_model
    >>> Phi_w, Gamma_w, H_w = scaled_zoh_model(2)
    >>> Phi_w, Gamma_w.T
    (Matrix([
    [1, 1, 1/2],
    [0, 1,   1],
    [0, 0,   1]]), Matrix([[1/2, 1, 0]]))
    """
    Phi, Gamma, H = zoh_model(n)
    S = sp.diag(*[h**i for i in range(n + 1)])
    Si = sp.diag(*[h ** (-i) for i in range(n + 1)])
    return (
        sp.simplify(S * Phi * Si),
        sp.simplify(S * Gamma / (b0 * h**n)),
        sp.simplify(H * Si),
    )


@functools.lru_cache(maxsize=None)
def _scaled_current_gains(n: int) -> tuple[sp.Expr, ...]:
    """Scaled current-estimator gains ``lambda_i = h^(i-1) L_c,i`` as polynomials in beta.

    ``det(zI - (I - lambda H_w) Phi_w) = (z - beta)^(n+1)`` (similar to the unscaled
    matrix via S, so the same eigenvalues). The left side is affine in ``lambda``
    (rank-one update), so matching coefficients is a linear system with a rational matrix.
    """
    Phi_w, _, H_w = scaled_zoh_model(n)
    _, l_ = gain_symbols(n)
    lam = sp.Matrix(l_)
    M = (sp.eye(n + 1) - lam * H_w) * Phi_w
    cp = sp.Poly(M.charpoly(z).as_expr(), z)
    target = sp.Poly(sp.expand((z - beta) ** (n + 1)), z)
    sol = _match_linear(cp, target, l_)
    return tuple(sp.expand(sol[li]) for li in l_)


@functools.lru_cache(maxsize=None)
def current_estimator_gains(n: int) -> tuple[sp.Expr, ...]:
    """Current-estimator gains ``L_c`` (length n+1) in ``beta`` and ``h``.

    Update: ``zbar(k) = Phi zhat(k-1) + Gamma u(k-1)``,
    ``zhat(k) = zbar(k) + L_c (y(k) - H zbar(k))``; all n+1 poles at ``beta = exp(-wo h)``.
    n = 2 gives ``[1 - beta^3, 3 (1-beta)^2 (1+beta) / (2h), (1-beta)^3 / h^2]``
    (Miklosovic, Radke & Gao 2006).

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    tuple of sympy.Expr
        The n+1 entries of ``L_c`` (factored) in :data:`beta` and :data:`h`.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    The closed form of Miklosovic, Radke & Gao (2006) for n = 2:

    >>> import sympy as sp
    >>> from adrc_design.symbolic import beta, current_estimator_gains, h
    >>> closed_form = [1 - beta**3, 3 * (1 - beta)**2 * (1 + beta) / (2 * h), (1 - beta)**3 / h**2]
    >>> [sp.simplify(g - c) for g, c in zip(current_estimator_gains(2), closed_form)]
    [0, 0, 0]
    """
    lam = _scaled_current_gains(n)
    return tuple(sp.factor(li / h**i) for i, li in enumerate(lam))


@functools.lru_cache(maxsize=None)
def current_estimator_gains_factored(n: int) -> tuple[tuple[int, sp.Poly, int], ...]:
    """``L_c,i = (1 - beta)^m_i q_i(beta) / h^(i-1)`` as ``(m_i, q_i, i-1)`` per entry.

    ``q_i`` is a sympy ``Poly`` in ``beta`` with no root at ``beta = 1``. The numeric
    :func:`current_gains_func` evaluates this form with ``d = 1 - beta`` supplied separately.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    tuple of (int, sympy.Poly, int)
        Per entry (i = 1..n+1): the multiplicity ``m_i`` of the factor ``1 - beta``, the
        cofactor ``q_i`` and the power ``i-1`` of ``h`` in the denominator.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import current_estimator_gains_factored
    >>> [(m, q.as_expr(), e) for m, q, e in current_estimator_gains_factored(2)]
    [(1, beta**2 + beta + 1, 0), (2, 3*beta/2 + 3/2, 1), (3, 1, 2)]
    """
    out = []
    one_minus = sp.Poly(1 - beta, beta)
    for i, li in enumerate(_scaled_current_gains(n)):
        p = sp.Poly(li, beta)
        m = 0
        while True:
            qq, rr = sp.div(p, one_minus)
            if not rr.is_zero:
                break
            p, m = qq, m + 1
        out.append((m, p, i))
    return tuple(out)


def _factored_expr(n: int) -> list[sp.Expr]:
    """``L_c`` in terms of ``d = 1 - beta``, ``beta`` and ``h`` (q_i in Horner form)."""
    return [
        d**m * sp.horner(q.as_expr(), wrt=beta) / h**e
        for m, q, e in current_estimator_gains_factored(n)
    ]


@functools.lru_cache(maxsize=None)
def predictive_estimator_gains(n: int) -> tuple[sp.Expr, ...]:
    """Predictive-estimator gains ``L_p = Phi L_c`` (Miklosovic, Radke & Gao 2006).

    Same poles as the current estimator: ``Phi (I - L_c H)`` is similar to
    ``(I - L_c H) Phi``.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    tuple of sympy.Expr
        The n+1 entries of ``L_p`` (factored) in :data:`beta` and :data:`h`.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> import sympy as sp
    >>> from adrc_design.symbolic import beta, h, predictive_estimator_gains
    >>> # n = 1: L_c = [1 - beta^2, (1 - beta)^2 / h], Phi = [[1, h], [0, 1]]
    >>> [sp.simplify(g - c) for g, c in zip(predictive_estimator_gains(1),
    ...                                    [2 * (1 - beta), (1 - beta)**2 / h])]
    [0, 0]
    """
    Phi, _, _ = zoh_model(n)
    Lp = Phi * sp.Matrix(current_estimator_gains(n))
    return tuple(sp.factor(e) for e in Lp)


def _discrete_ss_core(n: int, p_on: str, Phi, Gamma, H, bscale):
    """``x+ = Phi zhat + Gamma u``, ``zhat = (I - L H) x + L y``, ``bscale u = k1 r - Kz zhat - ky y``."""
    _, l_ = gain_symbols(n)
    L = sp.Matrix(l_)
    Kz, k1, ky = _control_law_rows(n, p_on)
    M = sp.eye(n + 1) - L * H
    Cu = -Kz * M / bscale
    Dr = k1 / bscale
    Dy = -((Kz * L)[0, 0] + ky) / bscale
    Ad = Phi * M + Gamma * Cu
    Bd = sp.Matrix.hstack(Gamma * Dr, Phi * L + Gamma * Dy)
    Dd = sp.Matrix([[Dr, Dy]])
    return tuple(sp.expand(Mx) for Mx in (Ad, Bd, Cu, Dd))


def _dimensionless_subs(n: int) -> dict:
    """Generic dimensionless gains -> physical: ``kappa_i = k_i h^(n-i+1)``, ``lambda_i = h^(i-1) l_i``."""
    k, l_ = gain_symbols(n)
    sub = {ki: ki * h ** (n - i) for i, ki in enumerate(k)}
    sub.update({li: li * h**i for i, li in enumerate(l_)})
    return sub


@functools.lru_cache(maxsize=None)
def _dimensionless_discrete_ss(n: int, p_on: str):
    """The discrete controller in ``w = S x`` with input-output scaling ``u_hat = b0 h^n u``.

    Written with the generic symbols standing for the dimensionless gains ``kappa`` (k
    symbols) and ``lambda`` (l symbols): the matrices are free of ``h`` and ``b0``.
    """
    Phi_w, gamma, H_w = scaled_zoh_model(n)
    return _discrete_ss_core(n, p_on, Phi_w, gamma, H_w, sp.Integer(1))


@functools.lru_cache(maxsize=None)
def discrete_controller_state_space(n: int, p_on: str = "estimate", normalized: bool = False,
                                    feedforward: bool = False):
    """Discrete controller ``(r, y) -> u`` (current estimator, direct feedthrough).

    State ``x(k) = Phi zhat(k-1) + Gamma u(k-1)`` (the prediction; ``w = S x``,
    ``S = diag(1, h, ..., h^n)``, when ``normalized``). At sample k:
    ``zhat = (I - L_c H) x + L_c y``, ``u = (k1 r - Kz zhat - ky y) / b0``,
    ``x(k+1) = Phi zhat + Gamma u`` (the current-estimator update order of Miklosovic,
    Radke & Gao 2006: predict with the applied ``u``, correct with ``y(k)``, control from
    the corrected estimate; see the documentation's conventions page). The observer is fed
    the controller's own ``u``; with output limits the runtime controller feeds the applied
    one.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.
    p_on : {"estimate", "measured"}
        P term on the estimate ``z1`` or on the measured ``y``.
    normalized : bool
        Use the scaled state ``w = S x`` (derived on the dimensionless realisation, then the
        physical gains substituted).
    feedforward : bool
        Add the inputs ``r'(k), ..., r^(n)(k)`` of the feedforward law of
        :func:`feedforward_gains` (sampled derivatives of the reference).

    Returns
    -------
    A, B, C, D : sympy.Matrix
        In ``h``, ``b0``, ``k1..kn`` and the *physical* gains ``l1..l_{n+1}`` (= ``L_c``);
        ``B`` and ``D`` have two columns, for ``r`` and ``y`` (``n + 2`` columns
        ``r, r', ..., r^(n), y`` with ``feedforward``).

    Raises
    ------
    TypeError
        ``n`` is not an int, or ``p_on`` is not a string.
    ValueError
        ``n < 1``, or ``p_on`` is not one of :data:`P_ON_VARIANTS`.

    Examples
    --------
    >>> from adrc_design.symbolic import discrete_controller_state_space
    >>> A, B, C, D = discrete_controller_state_space(1)
    >>> A.shape, B.shape, D.shape
    ((2, 2), (2, 2), (1, 2))
    >>> D  # direct feedthrough from r(k) and y(k)
    Matrix([[k1/b0, -k1*l1/b0 - l2/b0]])
    """
    _check_p_on(p_on)
    Phi, Gamma, H = zoh_model(n)
    if not normalized:
        mats = _discrete_ss_core(n, p_on, Phi, Gamma, H, b0)
        if feedforward:
            mats = tuple(sp.expand(M) for M in _insert_feedforward(n, *mats, Gamma))
        return mats
    Ad, Bd, Cd, Dd = _dimensionless_discrete_ss(n, p_on)
    sub = _dimensionless_subs(n)
    out_scale = 1 / (b0 * h**n)
    mats = (
        Ad.subs(sub, simultaneous=True),
        Bd.subs(sub, simultaneous=True),
        (Cd * out_scale).subs(sub, simultaneous=True),
        (Dd * out_scale).subs(sub, simultaneous=True),
    )
    if feedforward:
        # the scaled state w = S x sees u through S Gamma
        S = sp.diag(*[h**i for i in range(n + 1)])
        mats = tuple(sp.expand(M) for M in _insert_feedforward(n, *mats, S * Gamma))
    return mats


@functools.lru_cache(maxsize=None)
def ideal_discrete_loop_charpoly(n: int) -> sp.Poly:
    """Characteristic polynomial (in z) of the sampled ideal loop with the continuous gains.

    A discrete LADRC that uses the continuous ``k`` (Miklosovic et al. 2006) puts the n
    controller poles at the eigenvalues of ``Phi_p - Gamma_p k / b0`` (ZOH chain of n
    integrators): close to, but not exactly, ``exp(-wc h)`` (they differ at order
    ``(wc h)^2``).

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    sympy.Poly
        Monic polynomial of degree n in :data:`z`, with coefficients in the generic ``k``
        symbols and ``h`` (``b0`` cancels).

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import ideal_discrete_loop_charpoly
    >>> ideal_discrete_loop_charpoly(1).as_expr()
    h*k1 + z - 1
    """
    _check_n(n)
    Phi, Gamma, _ = zoh_model(n)
    k, _ = gain_symbols(n)
    Pp = Phi[:n, :n]
    Gp = Gamma[:n, :] / b0
    cl = Pp - Gp * sp.Matrix([list(k)])
    return sp.Poly(sp.expand(cl.charpoly(z).as_expr()), z)


@functools.lru_cache(maxsize=None)
def _scaled_discrete_controller_gains(n: int) -> tuple[sp.Expr, ...]:
    """Scaled controller gains ``kappa_i = k_i h^(n-i+1)`` as polynomials in ``gamma``.

    In the scaled plant state ``w_j = h^(j-1) x_j`` (a similarity) the sampled ideal loop
    ``Phi_p - Gamma_p k / b0`` has pure-number entries and the gains enter as ``kappa``; its
    characteristic polynomial is affine in ``kappa`` (rank-one update), so matching
    ``(z - gamma)^n`` is a linear system with a rational matrix.
    """
    Phi_w, Gam_w, _ = scaled_zoh_model(n)
    k, _ = gain_symbols(n)
    # chain of n integrators: drop the disturbance state; the scaled input is h^n u (b0 = 1)
    Pp = Phi_w[:n, :n]
    Gp = Gam_w[:n, :]
    # scaled gains on w: u h^n = -sum kappa_i w_i (kappa_i = k_i h^(n-i+1))
    cl = Pp - Gp * sp.Matrix([list(k)])
    cp = sp.Poly(cl.charpoly(z).as_expr(), z)
    target = sp.Poly(sp.expand((z - gamma) ** n), z)
    sol = _match_linear(cp, target, k)
    return tuple(sp.expand(sol[ki]) for ki in k)


@functools.lru_cache(maxsize=None)
def discrete_controller_gains(n: int) -> tuple[sp.Expr, ...]:
    """Exact discrete controller gains: every pole of the sampled ideal loop at ``gamma``.

    The ZOH chain of n integrators ``(Phi_p, Gamma_p)`` under the control
    ``u = -k x / b0`` (a perfect estimate: with the current estimator the observer poles
    separate, so these are the controller poles of the whole loop) has the characteristic
    polynomial :func:`ideal_discrete_loop_charpoly`; solving it equal to ``(z - gamma)^n``,
    ``gamma = exp(-wc h)``, gives ``k``. n = 2: ``Kp = (1 - gamma)^2 / h^2``,
    ``Kd = (1 - gamma)(3 + gamma) / (2 h)``. As ``h -> 0`` they tend to the continuous
    ``C(n, i-1) wc^(n-i+1)`` of :func:`controller_gains`.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    tuple of sympy.Expr
        ``k1, ..., kn`` (factored) in :data:`gamma` and :data:`h`.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> import sympy as sp
    >>> from adrc_design.symbolic import discrete_controller_gains, gamma, h
    >>> closed_form = [(1 - gamma)**2 / h**2, (1 - gamma) * (3 + gamma) / (2 * h)]
    >>> [sp.simplify(g - c) for g, c in zip(discrete_controller_gains(2), closed_form)]
    [0, 0]
    """
    kap = _scaled_discrete_controller_gains(n)
    return tuple(sp.factor(ki / h ** (n - i)) for i, ki in enumerate(kap))


def _split_one_minus(poly_expr, var) -> tuple[int, sp.Poly]:
    """``poly = (1 - var)^m q(var)`` with ``q(1) != 0``: returns ``(m, q)``."""
    one_minus = sp.Poly(1 - var, var)
    p = sp.Poly(poly_expr, var)
    m = 0
    while not p.is_zero:
        qq, rr = sp.div(p, one_minus)
        if not rr.is_zero:
            break
        p, m = qq, m + 1
    return m, p


@functools.lru_cache(maxsize=None)
def discrete_controller_gains_factored(n: int) -> tuple[tuple[int, sp.Poly, int], ...]:
    """``k_i = (1 - gamma)^m_i q_i(gamma) / h^(n-i+1)`` as ``(m_i, q_i, n-i+1)`` per gain.

    The numeric :func:`discrete_controller_gains_func` evaluates this form with
    ``dg = 1 - gamma`` supplied separately (``-expm1(-wc h)``): no cancellation as
    ``wc h -> 0``, where ``k_i`` is of order ``wc^(n-i+1)`` while ``1 - gamma`` is ``wc h``.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    tuple of (int, sympy.Poly, int)
        Per gain (i = 1..n): the multiplicity ``m_i`` of ``1 - gamma`` (equal to
        ``n - i + 1``), the cofactor ``q_i`` and the power of ``h`` in the denominator.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import discrete_controller_gains_factored
    >>> [(m, q.as_expr(), e) for m, q, e in discrete_controller_gains_factored(2)]
    [(2, 1, 2), (1, gamma/2 + 3/2, 1)]
    """
    out = []
    for i, ki in enumerate(_scaled_discrete_controller_gains(n)):
        m, q = _split_one_minus(ki, gamma)
        out.append((m, q, n - i))
    return tuple(out)


@functools.lru_cache(maxsize=None)
def central_difference_weights(order: int, lookahead: int) -> tuple[tuple[sp.Rational, ...], ...]:
    """Central-difference weights of the derivatives 1..order on the samples ``k-p .. k+p``.

    ``r^(j)(k h) ~ sum_m w_jm r((k + m) h) / h^j`` with ``m = -p..p`` (``p`` the lookahead
    in samples): the weights exact for every polynomial of degree ``2p`` (Fornberg's
    algorithm, :func:`sympy.finite_diff_weights`); symmetric stencils are of accuracy order
    ``2p + 1 - j`` rounded down to even, e.g. ``[-1/2, 0, 1/2]`` and ``[1, -2, 1]`` for p = 1.

    Parameters
    ----------
    order : int
        Highest derivative ``n >= 1``.
    lookahead : int
        Samples ``p`` used on each side, ``2p >= order`` (at least ``ceil(order / 2)``).

    Returns
    -------
    tuple of tuple of sympy.Rational
        Row ``j - 1`` holds the ``2p + 1`` weights of derivative ``j`` (offsets ``-p..p``).

    Raises
    ------
    TypeError
        ``order`` or ``lookahead`` is not an int.
    ValueError
        ``order < 1``, ``2 lookahead < order`` or ``lookahead`` above
        :data:`adrc_design.limits.MAX_LOOKAHEAD`.

    Examples
    --------
    >>> from adrc_design.symbolic import central_difference_weights
    >>> central_difference_weights(2, 1)
    ((-1/2, 0, 1/2), (1, -2, 1))
    """
    _check_n(order)
    # bounded before sympy's cost (quadratic in the stencil) and any conversion
    p = check_int("lookahead", lookahead, minimum=1, maximum=MAX_LOOKAHEAD)
    if 2 * p < order:
        raise ValueError(f"lookahead must be >= ceil(order / 2) = {-(-order // 2)} samples for "
                         f"derivatives up to order {order}, got {p}")
    offsets = list(range(-p, p + 1))
    w = sp.finite_diff_weights(order, offsets, 0)
    # w[j][-1] holds the weights of derivative j using every point
    return tuple(tuple(sp.Rational(v) for v in w[j][-1]) for j in range(1, order + 1))


@functools.lru_cache(maxsize=None)
def tracking_differentiator(n: int) -> tuple[sp.Matrix, sp.Matrix]:
    """Linear tracking differentiator of order n+1: ``x' = A x + B r``, ``x = [r_f, ..., r_f^(n)]``.

    A chain of n+1 integrators ``x_j' = x_{j+1}``, ``x_{n+1}' = -sum_j g_j x_j + g_1 r`` whose
    characteristic polynomial is ``(s + wd)^(n+1)`` (the gains ``g`` are
    :func:`controller_gains` of order n+1 at ``wd``): ``r_f = wd^(n+1) / (s + wd)^(n+1) r``
    and ``x_{j+1} = s^j r_f``, so every derivative up to ``r^(n)`` is a state (strictly
    proper, no differentiation of the raw reference). Its derivatives lag the true ones by
    about ``(n + 1) / wd`` seconds.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1`` (derivatives up to ``r^(n)``).

    Returns
    -------
    A, B : sympy.Matrix
        ``A`` (n+1)x(n+1) and ``B`` (n+1)x1 in :data:`wd`.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> import sympy as sp
    >>> from adrc_design.symbolic import s, tracking_differentiator, wd
    >>> A, B = tracking_differentiator(1)
    >>> sp.factor((s * sp.eye(2) - A).det())
    (omega_d + s)**2
    """
    _check_n(n)
    N = n + 1
    g = [e.subs(wc, wd) for e in controller_gains(N)]
    A = sp.Matrix(N, N, lambda i, j: 1 if j == i + 1 else 0)
    for j in range(N):
        A[N - 1, j] = -g[j]
    B = sp.zeros(N, 1)
    B[N - 1, 0] = g[0]
    return A, B


#: dimensionless bandwidth ``theta = wc h`` of the scaled ideal loop
theta = sp.Symbol("theta", positive=True)


@functools.lru_cache(maxsize=None)
def ideal_discrete_loop_scaled(n: int) -> sp.Matrix:
    """The sampled ideal loop as ``N = (W (Phi_p - Gamma_p k / b0) W^-1 - I) / theta``.

    ``W = diag(wc^-(i-1))``, ``theta = wc h`` and the gains written ``k_i = q_i wc^(n-i+1)``
    (``q`` the generic gain symbols standing for the normalized gains; ``C(n, i-1)`` for the
    continuous tuning): every entry of ``N`` is O(1) and free of ``wc``, and the z-plane
    poles are ``1 + theta * eig(N)``. The poles cluster at ``z = 1`` as ``wc h -> 0``; in
    this form their distance from 1 is computed without cancellation.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    sympy.Matrix
        n x n, in the generic gain symbols (as ``q``) and :data:`theta`.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import ideal_discrete_loop_scaled
    >>> ideal_discrete_loop_scaled(1)
    Matrix([[-k1]])
    """
    _check_n(n)
    Phi, Gamma, _ = zoh_model(n)
    k, _ = gain_symbols(n)
    M = Phi[:n, :n] - Gamma[:n, :] / b0 * sp.Matrix([list(k)])
    W = sp.diag(*[wc ** (-i) for i in range(n)])
    Wi = sp.diag(*[wc**i for i in range(n)])
    N = (W * M * Wi - sp.eye(n)) / theta
    sub = {h: theta / wc}
    sub.update({ki: ki * wc ** (n - i) for i, ki in enumerate(k)})
    return sp.simplify(N.subs(sub, simultaneous=True))


# ----------------------------------------------------------------------------- 2-DOF form
def _charpoly(M: sp.Matrix, var: sp.Symbol) -> sp.Expr:
    """``det(var I - M)`` via sympy's polynomial-domain matrices (much faster than Expr)."""
    from sympy.polys.matrices import DomainMatrix

    dm = DomainMatrix.from_Matrix(M)
    coeffs = dm.charpoly()
    N = M.shape[0]
    return sp.expand(sum(dm.domain.to_sympy(c) * var ** (N - i) for i, c in enumerate(coeffs)))


def _tf_from_ss(A, B, C, D, var) -> tuple[sp.Poly, list[sp.Poly]]:
    """Common denominator and numerators of ``C (var I - A)^-1 B_j + D_j``.

    Uses ``C adj(vI - A) b = det(vI - A + b C) - det(vI - A)`` (rank-one determinant
    identity), so only characteristic polynomials of sparse matrices are needed.
    """
    den = sp.Poly(_charpoly(A, var), var)
    nums = []
    for j in range(B.shape[1]):
        bj = B[:, j]
        cpj = sp.Poly(_charpoly(A - bj * C, var), var)
        nums.append(sp.Poly(sp.expand(cpj.as_expr() - den.as_expr() + D[0, j] * den.as_expr()), var))
    return den, nums


@functools.lru_cache(maxsize=None)
def two_dof(n: int, p_on: str = "estimate") -> dict[str, sp.Poly]:
    """Continuous 2-DOF form ``u = CF(s) r - C(s) y`` (Tian & Gao 2007), generic gains.

    Obtained from :func:`controller_state_space` with the rank-one determinant identity
    ``C adj(sI - A) b = det(sI - A + b C) - det(sI - A)``.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.
    p_on : {"estimate", "measured"}
        P term on the estimate ``z1`` or on the measured ``y``.

    Returns
    -------
    dict
        ``C_num``, ``CF_num`` and the common ``den`` as sympy ``Poly`` in ``s``. ``C`` is
        strictly proper for ``"estimate"`` and biproper for ``"measured"``; ``CF`` is
        biproper. The prefilter ``F = CF / C`` itself is improper for ``"estimate"``.
        ``den = det(sI - A)`` of the controller, monic; coefficients in the symbols of
        :func:`gain_symbols` and ``b0``.

    Raises
    ------
    TypeError
        ``n`` is not an int, or ``p_on`` is not a string.
    ValueError
        ``n < 1``, or ``p_on`` is not one of :data:`P_ON_VARIANTS`.

    Examples
    --------
    >>> from adrc_design.symbolic import two_dof
    >>> tf = two_dof(2)
    >>> tf["den"].as_expr()
    s**3 + s**2*(k2 + l1) + s*(k1 + k2*l1 + l2)
    >>> tf["C_num"].degree(), tf["CF_num"].degree()
    (2, 3)
    """
    Ac, Bc, Cc, Dc = controller_state_space(n, p_on)
    den, (nr, ny) = _tf_from_ss(Ac, Bc, Cc, Dc, s)
    return {"C_num": sp.Poly(-ny.as_expr(), s), "CF_num": nr, "den": den}


@functools.lru_cache(maxsize=None)
def discrete_two_dof(n: int, p_on: str = "estimate") -> dict[str, sp.Poly]:
    """Discrete 2-DOF form ``u = CF(z) r - C(z) y`` of the current-estimator controller.

    Derived on the dimensionless realisation, then the physical gains are substituted
    (output scale ``1/(b0 h^n)``). Instead of the characteristic polynomials of the dense
    closed-loop matrix with ``B C`` products (slow in sympy beyond n = 3), the estimator
    is eliminated first. With ``E = (I - L H) Phi`` and ``g = (I - L H) Gamma``,
    ``(zI - E) zhat = g u + z L y`` and ``u = (k1 r - Kz zhat - ky y)``, so (rank-one
    determinant identity)

    ``den = det(zI - E + g Kz)``, ``CF_num = k1 det(zI - E)``,
    ``C_num = z (det(zI - E + L Kz) - det(zI - E)) + ky det(zI - E)``.

    Every matrix here is affine in the gain symbols, which keeps sympy fast.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.
    p_on : {"estimate", "measured"}
        P term on the estimate ``z1`` or on the measured ``y``.

    Returns
    -------
    dict
        Keys as :func:`two_dof`: ``C_num``, ``CF_num`` and ``den``, sympy ``Poly`` in ``z``
        (the denominator is monic), in ``h``, ``b0``, ``k1..kn`` and the physical gains
        ``l1..l_{n+1}`` (= ``L_c``).

    Raises
    ------
    TypeError
        ``n`` is not an int, or ``p_on`` is not a string.
    ValueError
        ``n < 1``, or ``p_on`` is not one of :data:`P_ON_VARIANTS`.

    Examples
    --------
    >>> from adrc_design.symbolic import discrete_two_dof
    >>> tf = discrete_two_dof(1)
    >>> tf["den"].degree(), tf["C_num"].degree(), tf["CF_num"].degree()
    (2, 2, 2)
    """
    _check_p_on(p_on)
    Phi_w, gamma, H_w = scaled_zoh_model(n)
    _, l_ = gain_symbols(n)
    lam = sp.Matrix(l_)
    Kz, k1, ky = _control_law_rows(n, p_on)
    M = sp.eye(n + 1) - lam * H_w
    E = M * Phi_w
    g = M * gamma
    dE = _charpoly(E, z)
    den = _charpoly(E - g * Kz, z)
    nL = _charpoly(E - lam * Kz, z) - dE
    sub = _dimensionless_subs(n)
    out_scale = 1 / (b0 * h**n)

    def phys(expr, scale):
        p = sp.Poly(sp.expand(expr), z)
        return sp.Poly.from_list(
            [sp.expand(c.subs(sub, simultaneous=True) * scale) for c in p.all_coeffs()], z
        )

    return {
        "C_num": phys(z * nL + ky * dE, out_scale),
        "CF_num": phys(k1 * dE, out_scale),
        "den": phys(den, 1),
    }


@functools.lru_cache(maxsize=None)
def filtered_pid(n: int, p_on: str = "estimate") -> dict[str, sp.Expr]:
    """PI / PID-with-filter equivalent of the continuous feedback part ``C(s)`` (n = 1, 2).

    ``C(s) = (kp + ki/s + kd s + kdd s^2) / (1 + tf1 s + tf2 s^2)`` exactly:
    n = 1, ``"estimate"``: PI with a first-order filter (``kd = kdd = tf2 = 0``);
    n = 2, ``"estimate"``: PID with a second-order filter (``kdd = 0``);
    ``"measured"`` adds one derivative order (the P term on y is a direct feedthrough).
    The denominator of ``C`` always has the factor ``s`` (the ESO's disturbance state gives
    integral action). Derived from :func:`two_dof` (Tian & Gao 2007).

    Parameters
    ----------
    n : {1, 2}
        Plant order.
    p_on : {"estimate", "measured"}
        P term on the estimate ``z1`` or on the measured ``y``.

    Returns
    -------
    dict
        Expressions in the generic gain symbols (and ``b0``) for
        ``kp, ki, kd, kdd, tf1, tf2``.

    Raises
    ------
    ValueError
        ``n`` is not 1 or 2, or ``p_on`` is not one of :data:`P_ON_VARIANTS`.
    TypeError
        ``p_on`` is not a string.

    Examples
    --------
    First order: a PI controller with a first-order filter (``kd = kdd = tf2 = 0``):

    >>> from adrc_design.symbolic import filtered_pid
    >>> pid = filtered_pid(1)
    >>> pid["kd"], pid["kdd"], pid["tf2"]
    (0, 0, 0)
    >>> pid["ki"]
    k1*l2/(b0*(k1 + l1))
    """
    if n not in (1, 2):
        raise ValueError(f"order must be 1 or 2 for the PI/PID equivalent, got {n}")
    tfs = two_dof(n, p_on)
    den = tfs["den"]
    num = tfs["C_num"]
    dcoef = den.all_coeffs()  # monic, highest first
    if dcoef[-1] != 0:
        raise AssertionError("the LADRC denominator lost its integrator")  # derivation bug
    # den = s * D1(s); normalise D1(0) = 1
    D1 = sp.Poly(sp.cancel(den.as_expr() / s), s)
    d0 = D1.all_coeffs()[-1]
    filt = [sp.factor(c / d0) for c in reversed(D1.all_coeffs())]  # ascending: 1, tf1, tf2
    ncoef = [sp.factor(c / d0) for c in reversed(num.all_coeffs())]  # ascending
    ncoef += [sp.Integer(0)] * (4 - len(ncoef))
    filt += [sp.Integer(0)] * (3 - len(filt))
    return {
        "ki": ncoef[0],
        "kp": ncoef[1],
        "kd": ncoef[2],
        "kdd": ncoef[3],
        "tf1": filt[1],
        "tf2": filt[2],
    }


# ----------------------------------------------------------------------------- numerics
def _lambdify(args, exprs) -> Callable:
    """Lambdify with the math module (scalar floats in, tuple of floats out)."""
    return sp.lambdify(args, exprs, modules="math", cse=True)


@functools.lru_cache(maxsize=None)
def eso_gains_func(n: int) -> Callable[[float], tuple[float, ...]]:
    """Numeric ``wo -> (beta_1, ..., beta_{n+1})`` from :func:`eso_gains` (Gao 2003).

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    callable
        ``f(wo)`` returning the n+1 ESO gains as a list of floats. Cached per ``n``.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import eso_gains_func
    >>> eso_gains_func(2)(10.0)
    [30.0, 300.0, 1000.0]
    """
    return _lambdify([wo], list(eso_gains(n)))


@functools.lru_cache(maxsize=None)
def controller_gains_func(n: int) -> Callable[[float], tuple[float, ...]]:
    """Numeric ``wc -> (k1, ..., kn)`` from :func:`controller_gains` (Gao 2003).

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    callable
        ``f(wc)`` returning the n controller gains as a list of floats. Cached per ``n``.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import controller_gains_func
    >>> controller_gains_func(2)(10.0)
    [100.0, 20.0]
    """
    return _lambdify([wc], list(controller_gains(n)))


@functools.lru_cache(maxsize=None)
def current_gains_func(n: int) -> Callable[[float, float, float], list[float]]:
    """Numeric ``(d, beta, h) -> L_c`` with ``d = 1 - beta`` supplied by the caller.

    Built from :func:`current_estimator_gains_factored` (Miklosovic, Radke & Gao 2006);
    call with ``d = -math.expm1(-wo h)``, ``beta = math.exp(-wo h)`` (see the module notes on
    cancellation).

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    callable
        ``f(d, beta, h)`` returning the n+1 entries of ``L_c`` as a list of floats. Cached
        per ``n``.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> import math
    >>> from adrc_design.symbolic import current_gains_func
    >>> x = 0.1                                  # wo * h
    >>> L_c = current_gains_func(2)(-math.expm1(-x), math.exp(-x), 1.0)
    >>> round(L_c[0], 12) == round(1 - math.exp(-3 * x), 12)
    True
    """
    return _lambdify([d, beta, h], _factored_expr(n))


@functools.lru_cache(maxsize=None)
def predictive_gains_func(n: int) -> Callable[[float, float, float], list[float]]:
    """Numeric ``(d, beta, h) -> L_p = Phi L_c`` (factored, cancellation-free entries).

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    callable
        ``f(d, beta, h)`` with ``d = 1 - beta`` supplied by the caller (as for
        :func:`current_gains_func`), returning the n+1 entries of ``L_p`` as a list of
        floats. Cached per ``n``.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> import math
    >>> from adrc_design.symbolic import predictive_gains_func
    >>> x = 0.1
    >>> L_p = predictive_gains_func(1)(-math.expm1(-x), math.exp(-x), 1.0)
    >>> [round(v, 12) for v in L_p] == [round(-2 * math.expm1(-x), 12), round(math.expm1(-x)**2, 12)]
    True
    """
    Phi, _, _ = zoh_model(n)
    Lp = Phi * sp.Matrix(_factored_expr(n))
    return _lambdify([d, beta, h], list(Lp))


@functools.lru_cache(maxsize=None)
def zoh_func(n: int) -> Callable:
    """Numeric ``(h, b0) -> (Phi, Gamma, H)`` as nested lists, from :func:`zoh_model`.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    callable
        ``f(h, b0)`` returning ``[Phi, Gamma, H]``, each a list of rows. Cached per ``n``.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import zoh_func
    >>> Phi, Gamma, H = zoh_func(1)(0.5, 2.0)
    >>> Phi, Gamma, H
    ([[1, 0.5], [0, 1]], [[1.0], [0]], [[1, 0]])
    """
    Phi, Gamma, H = zoh_model(n)
    return _lambdify([h, b0], [Phi.tolist(), Gamma.tolist(), H.tolist()])


@functools.lru_cache(maxsize=None)
def extended_plant_func(n: int) -> Callable:
    """Numeric ``b0 -> (A, B, C)`` as nested lists, from :func:`extended_plant`.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    callable
        ``f(b0)`` returning ``[A, B, C]``, each a list of rows. Cached per ``n``.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import extended_plant_func
    >>> A, B, C = extended_plant_func(1)(2.0)
    >>> B
    [[2.0], [0]]
    """
    A, B, C = extended_plant(n)
    return _lambdify([b0], [A.tolist(), B.tolist(), C.tolist()])


def _gain_args(n: int) -> list:
    k, l_ = gain_symbols(n)
    return [b0, h, wo, *k, *l_]


@functools.lru_cache(maxsize=None)
def controller_ss_func(n: int, p_on: str, discrete: bool, normalized: bool = False,
                       feedforward: bool = False) -> Callable:
    """Numeric ``(b0, h, wo, k1..kn, l1..l_{n+1}) -> (A, B, C, D)`` nested lists.

    ``l`` are the continuous ESO gains (``discrete=False``) or ``L_c`` (``discrete=True``).
    Unused arguments (``h`` for continuous, ``wo`` for discrete) are ignored.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.
    p_on : {"estimate", "measured"}
        P term on the estimate ``z1`` or on the measured ``y``.
    discrete : bool
        Lambdify :func:`discrete_controller_state_space` (current estimator) instead of
        :func:`controller_state_space`.
    normalized : bool
        Scaled state (see the two functions above).
    feedforward : bool
        With the inputs ``r', ..., r^(n)`` of the reference feedforward.

    Returns
    -------
    callable
        ``f(b0, h, wo, k1, ..., kn, l1, ..., l_{n+1})`` returning ``[A, B, C, D]``, each a
        list of rows (``B`` and ``D`` with columns for ``r`` and ``y``; ``r, r', ..., r^(n),
        y`` with ``feedforward``). Cached per arguments.

    Raises
    ------
    TypeError
        ``n`` is not an int, or ``p_on`` is not a string.
    ValueError
        ``n < 1``, or ``p_on`` is not one of :data:`P_ON_VARIANTS`.

    Examples
    --------
    >>> from adrc_design.symbolic import controller_ss_func
    >>> f = controller_ss_func(1, "estimate", False)
    >>> A, B, C, D = f(2.0, 1.0, 10.0, 5.0, 20.0, 100.0)   # b0, h, wo, k1, l1, l2
    >>> D
    [[2.5, 0]]
    """
    if discrete:
        mats = discrete_controller_state_space(n, p_on, normalized, feedforward)
    else:
        mats = controller_state_space(n, p_on, normalized, feedforward)
    return _lambdify(_gain_args(n), [M.tolist() for M in mats])


@functools.lru_cache(maxsize=None)
def two_dof_func(n: int, p_on: str, discrete: bool) -> Callable:
    """Numeric ``(b0, h, wo, k..., l...) -> (C_num, CF_num, den)`` coefficient lists.

    Coefficients highest power first (python-control / numpy order). For ``discrete`` the
    polynomials come from the scaled realisation; the output scaling ``1/(b0 h^n)`` and the
    gain scaling (``kappa_i = k_i h^(n-i+1)``, ``lambda_i = h^(i-1) l_i``) are substituted
    symbolically (in :func:`discrete_two_dof`).

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.
    p_on : {"estimate", "measured"}
        P term on the estimate ``z1`` or on the measured ``y``.
    discrete : bool
        Use :func:`discrete_two_dof` (in ``z``) instead of :func:`two_dof` (in ``s``).

    Returns
    -------
    callable
        ``f(b0, h, wo, k1, ..., kn, l1, ..., l_{n+1})`` returning
        ``[C_num, CF_num, den]``, each a list of coefficients (numbers). Cached per
        arguments.

    Raises
    ------
    TypeError
        ``n`` is not an int, or ``p_on`` is not a string.
    ValueError
        ``n < 1``, or ``p_on`` is not one of :data:`P_ON_VARIANTS`.

    Examples
    --------
    >>> from adrc_design.symbolic import two_dof_func
    >>> C_num, CF_num, den = two_dof_func(1, "estimate", False)(2.0, 1.0, 10.0, 5.0, 20.0, 100.0)
    >>> den
    [1, 25.0, 0]
    """
    if discrete:
        tfs = discrete_two_dof(n, p_on)
        var = z
    else:
        tfs = two_dof(n, p_on)
        var = s
    exprs = []
    for key in ("C_num", "CF_num", "den"):
        poly = sp.Poly(tfs[key].as_expr(), var)
        coefs = poly.all_coeffs()
        exprs.append(coefs)
    return _lambdify(_gain_args(n), exprs)


@functools.lru_cache(maxsize=None)
def filtered_pid_func(n: int, p_on: str) -> Callable:
    """Numeric ``(b0, h, wo, k..., l...) -> (kp, ki, kd, kdd, tf1, tf2)`` of :func:`filtered_pid`.

    Parameters
    ----------
    n : {1, 2}
        Plant order.
    p_on : {"estimate", "measured"}
        P term on the estimate ``z1`` or on the measured ``y``.

    Returns
    -------
    callable
        ``f(b0, h, wo, k1, ..., kn, l1, ..., l_{n+1})`` returning the list
        ``[kp, ki, kd, kdd, tf1, tf2]`` of floats (``h`` and ``wo`` are unused). Cached per
        arguments.

    Raises
    ------
    ValueError
        ``n`` is not 1 or 2, or ``p_on`` is not one of :data:`P_ON_VARIANTS`.
    TypeError
        ``p_on`` is not a string.

    Examples
    --------
    >>> from adrc_design.symbolic import filtered_pid_func
    >>> kp, ki, kd, kdd, tf1, tf2 = filtered_pid_func(1, "estimate")(2.0, 1.0, 10.0, 5.0, 20.0, 100.0)
    >>> kd, kdd, tf2
    (0, 0, 0)
    """
    eq = filtered_pid(n, p_on)
    return _lambdify(_gain_args(n), [eq[key] for key in ("kp", "ki", "kd", "kdd", "tf1", "tf2")])


@functools.lru_cache(maxsize=None)
def ideal_discrete_loop_charpoly_func(n: int) -> Callable:
    """Numeric ``(b0, h, wo, k..., l...) -> coefficients`` of :func:`ideal_discrete_loop_charpoly`.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    callable
        ``f(b0, h, wo, k1, ..., kn, l1, ..., l_{n+1})`` returning the n+1 coefficients,
        highest power of ``z`` first, as a list of floats (only ``h`` and ``k`` matter).
        Cached per ``n``.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import ideal_discrete_loop_charpoly_func
    >>> ideal_discrete_loop_charpoly_func(1)(2.0, 0.1, 10.0, 5.0, 20.0, 100.0)
    [1, -0.5]
    """
    return _lambdify(_gain_args(n), ideal_discrete_loop_charpoly(n).all_coeffs())


@functools.lru_cache(maxsize=None)
def feedforward_gains_func(n: int) -> Callable:
    """Numeric ``(k1, ..., kn) -> (c_0, ..., c_n)`` of :func:`feedforward_gains`.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    callable
        ``f(k1, ..., kn)`` returning the n+1 coefficients of ``r, r', ..., r^(n)`` as a
        list of floats. Cached per ``n``.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import feedforward_gains_func
    >>> feedforward_gains_func(2)(100.0, 20.0)
    [100.0, 20.0, 1]
    """
    k, _ = gain_symbols(n)
    return _lambdify(list(k), list(feedforward_gains(n)))


@functools.lru_cache(maxsize=None)
def discrete_controller_gains_func(n: int) -> Callable[[float, float, float], list[float]]:
    """Numeric ``(dg, gamma, h) -> k`` of :func:`discrete_controller_gains` (factored form).

    Call with ``dg = -math.expm1(-wc h)`` and ``gamma = math.exp(-wc h)``.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    callable
        ``f(dg, gamma, h)`` returning the n gains ``k1..kn`` as a list of floats. Cached per
        ``n``.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> import math
    >>> from adrc_design.symbolic import discrete_controller_gains_func
    >>> x = 0.01                                   # wc * h with h = 1
    >>> kp, kd = discrete_controller_gains_func(2)(-math.expm1(-x), math.exp(-x), 1.0)
    >>> round(kp / x**2, 6), round(kd / (2 * x), 6)  # -> wc^2, 2 wc as h -> 0
    (0.990058, 0.992541)
    """
    exprs = [dg**m * sp.horner(q.as_expr(), wrt=gamma) / h**e
             for m, q, e in discrete_controller_gains_factored(n)]
    return _lambdify([dg, gamma, h], exprs)


@functools.lru_cache(maxsize=None)
def tracking_differentiator_gains_func(n: int) -> Callable[[float], list]:
    """Numeric ``wd -> [A, B]`` (nested lists) of :func:`tracking_differentiator`.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    callable
        ``f(wd)`` returning ``[A, B]``, each a list of rows. Cached per ``n``.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import tracking_differentiator_gains_func
    >>> A, B = tracking_differentiator_gains_func(1)(10.0)
    >>> A, B
    ([[0, 1], [-100.0, -20.0]], [[0], [100.0]])
    """
    A, B = tracking_differentiator(n)
    return _lambdify([wd], [A.tolist(), B.tolist()])


@functools.lru_cache(maxsize=None)
def ideal_discrete_loop_scaled_func(n: int) -> Callable:
    """Numeric ``(q1, ..., qn, theta) -> N`` (nested lists) of :func:`ideal_discrete_loop_scaled`.

    Parameters
    ----------
    n : int
        Plant order, ``n >= 1``.

    Returns
    -------
    callable
        ``f(q1, ..., qn, theta)`` with ``q_i = k_i / wc^(n-i+1)`` and ``theta = wc h``,
        returning the n x n matrix as a list of rows. Cached per ``n``.

    Raises
    ------
    TypeError
        ``n`` is not an int (or is a bool).
    ValueError
        ``n < 1``.

    Examples
    --------
    >>> from adrc_design.symbolic import ideal_discrete_loop_scaled_func
    >>> ideal_discrete_loop_scaled_func(1)(1.0, 0.1)
    [[-1.0]]
    """
    k, _ = gain_symbols(n)
    return _lambdify([*k, theta], ideal_discrete_loop_scaled(n).tolist())
