"""Shared fixtures and helpers for the adrc_design core tests (kept small)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adrc_design import LADRCDesign

#: machine epsilon of float64
EPS = float(np.finfo(float).eps)


@pytest.fixture
def paper_continuous() -> LADRCDesign:
    """The paper's tuning, continuous (n = 2, b0 = 1.78e10, wo = 4e7/3, wc = wo/3)."""
    return LADRCDesign.paper()


@pytest.fixture
def paper_discrete() -> LADRCDesign:
    """The paper's tuning sampled at 100 MHz (h = 10 ns, design notes §5)."""
    return LADRCDesign.paper(h=10e-9)


def binomial_poly(root: float, m: int) -> np.ndarray:
    """Coefficients of ``(x - root)^m``, highest first, from ``math.comb`` (independent of numpy.poly)."""
    return np.array([math.comb(m, j) * (-root) ** j for j in range(m + 1)])
