"""The reference LADRC controllers of ``conftest.py`` against their published closed forms.

`analysis` must not depend on `adrc_design`, so its tests build controllers in
``tests/conftest.py`` (fixtures ``ladrc_continuous`` and ``ladrc_discrete``) directly from the
formulas of continuous LADRC (Gao 2003) and of the discrete current-estimator LADRC
(Miklosovic, Radke & Gao 2006).  These tests check the references themselves.
"""

from math import comb

import numpy as np
import pytest


@pytest.mark.parametrize("n", [1, 2, 3])
def test_reference_observer_poles_continuous(n, ladrc_continuous):
    wo, wc, b0 = 3.0, 1.0, 2.0
    A = np.diag(np.ones(n), 1)
    L = np.array([[comb(n + 1, i) * wo**i] for i in range(1, n + 2)])
    C = np.zeros((1, n + 1))
    C[0, 0] = 1
    # characteristic polynomial (s + wo)^(n+1)  (Gao 2003)
    np.testing.assert_allclose(np.poly(A - L @ C), np.poly(np.full(n + 1, -wo)), rtol=1e-12)
    assert ladrc_continuous(n, b0, wo, wc).nstates == n + 1


@pytest.mark.parametrize("n", [1, 2, 3])
def test_reference_closed_loop_separates_continuous(n, ladrc_continuous):
    # with b = b0 on b/s^n the closed loop has the poles (s + wc)^n (s + wo)^(n+1)
    import control

    wo, wc, b0 = 3.0, 1.0, 2.0
    K = ladrc_continuous(n, b0, wo, wc)
    P = control.tf([b0], [1] + [0] * n)
    Cy = -K[0, 1]
    cl = control.feedback(control.ss(P), Cy)
    expected = np.concatenate([np.full(n, -wc), np.full(n + 1, -wo)])
    np.testing.assert_allclose(np.poly(cl.poles()), np.poly(expected), rtol=1e-9, atol=1e-9)


def test_reference_discrete_gain_closed_form(ladrc_discrete):
    # n = 2 closed form of Miklosovic, Radke & Gao 2006
    wo, h = 4e7 / 3, 1e-8
    _, Lc = ladrc_discrete(2, 1.78e10, wo, wo / 3, h)
    bt = np.exp(-wo * h)
    ref = [1 - bt**3, 1.5 / h * (1 - bt) ** 2 * (1 + bt), (1 - bt) ** 3 / h**2]
    np.testing.assert_allclose(Lc.ravel(), ref, rtol=1e-9)
