"""Reference LADRC controllers written from closed forms, for the analysis tests.

`analysis` must not depend on `adrc_design`, so its tests build controllers here, directly from
the published formulas: continuous LADRC (Gao 2003; design notes §2) and the discrete
current-estimator LADRC (Miklosovic, Radke & Gao 2006; design notes §3, CONTRACT.md).  The tests
in this file check the references themselves against those closed forms.
"""

from math import comb

import control
import numpy as np
import pytest
import scipy.linalg

__all__ = ["ladrc_continuous", "ladrc_discrete"]


def _gains(n, b0, wc, p_on):
    k = np.array([comb(n, i - 1) * wc ** (n - i + 1) for i in range(1, n + 1)])  # (s+wc)^n
    Kz = np.concatenate([k, [1.0]]) / b0
    Kr = k[0] / b0
    Dy = 0.0
    if p_on == "measured":  # P term on the measured y instead of z1
        Kz[0] = 0.0
        Dy = -k[0] / b0
    return Kz, Kr, Dy


def ladrc_continuous(n, b0, wo, wc, p_on="estimate"):
    """z' = A z + B u + L (y - z1), u = (k1 (r - z1) - k2 z2 - ... - z_{n+1}) / b0."""
    A = np.diag(np.ones(n), 1)
    B = np.zeros((n + 1, 1))
    B[n - 1, 0] = b0
    C = np.zeros((1, n + 1))
    C[0, 0] = 1.0
    L = np.array([[comb(n + 1, i) * wo**i] for i in range(1, n + 2)])  # (s+wo)^(n+1)
    Kz, Kr, Dy = _gains(n, b0, wc, p_on)
    Ac = A - L @ C - B @ Kz[None]
    Bc = np.hstack([B * Kr, L + B * Dy])
    return control.ss(Ac, Bc, -Kz[None], np.array([[Kr, Dy]]), inputs=["r", "y"], outputs=["u"])


def ladrc_discrete(n, b0, wo, wc, h, p_on="estimate"):
    """Current estimator: q(k-1) = Φ ẑ(k-1) + Γ u(k-1); ẑ(k) = q + L_c (y(k) - H q).

    The state is the prediction q(k); L_c places every eigenvalue of (I - L_c H) Φ at
    exp(-wo h) (Ackermann's formula on the pair (Φ, H Φ)).  Returns (controller, L_c).
    """
    A = np.diag(np.ones(n), 1)
    B = np.zeros((n + 1, 1))
    B[n - 1, 0] = b0
    H = np.zeros((1, n + 1))
    H[0, 0] = 1.0
    M = np.zeros((n + 2, n + 2))
    M[: n + 1, : n + 1] = A * h
    M[: n + 1, n + 1 :] = B * h
    E = scipy.linalg.expm(M)
    Phi, Gam = E[: n + 1, : n + 1], E[: n + 1, n + 1 :]
    beta = np.exp(-wo * h)
    Ct = H @ Phi
    O = np.vstack([Ct @ np.linalg.matrix_power(Phi, i) for i in range(n + 1)])
    coeffs = np.poly(np.full(n + 1, beta))
    pPhi = sum(c * np.linalg.matrix_power(Phi, n + 1 - i) for i, c in enumerate(coeffs))
    e = np.zeros((n + 1, 1))
    e[-1] = 1.0
    Lc = pPhi @ np.linalg.solve(O, e)
    Kz, Kr, Dy = _gains(n, b0, wc, p_on)
    Mi = np.eye(n + 1) - Lc @ H
    Cc = -Kz[None] @ Mi
    Dyy = -(Kz[None] @ Lc)[0, 0] + Dy
    Ac = Phi @ Mi + Gam @ Cc
    Bc = np.hstack([Gam * Kr, Phi @ Lc + Gam * Dyy])
    K = control.ss(Ac, Bc, Cc, np.array([[Kr, Dyy]]), h, inputs=["r", "y"], outputs=["u"])
    return K, Lc


# --- the references against their closed forms -------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 3])
def test_reference_observer_poles_continuous(n):
    wo, wc, b0 = 3.0, 1.0, 2.0
    A = np.diag(np.ones(n), 1)
    L = np.array([[comb(n + 1, i) * wo**i] for i in range(1, n + 2)])
    C = np.zeros((1, n + 1))
    C[0, 0] = 1
    # characteristic polynomial (s + wo)^(n+1)  (Gao 2003)
    np.testing.assert_allclose(np.poly(A - L @ C), np.poly(np.full(n + 1, -wo)), rtol=1e-12)
    assert ladrc_continuous(n, b0, wo, wc).nstates == n + 1


def test_reference_discrete_gain_closed_form():
    # n = 2 closed form of Miklosovic et al. 2006 (design notes §3)
    wo, h = 4e7 / 3, 1e-8
    _, Lc = ladrc_discrete(2, 1.78e10, wo, wo / 3, h)
    bt = np.exp(-wo * h)
    ref = [1 - bt**3, 1.5 / h * (1 - bt) ** 2 * (1 + bt), (1 - bt) ** 3 / h**2]
    np.testing.assert_allclose(Lc.ravel(), ref, rtol=1e-9)
