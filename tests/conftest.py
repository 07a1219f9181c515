"""Shared fixtures and helpers for the adrc_design core tests (kept small).

Expensive results several test files read are built once per session here: the paper case's
report with its tuning section (:func:`paper_report`). A session fixture's result is shared:
tests read it and never modify it.

The notebooks (run by nbmake, ``testpaths``) read ``ADRC_DESIGN_NOTEBOOK_QUICK``: set here, so
the test command runs their studies at the quick size each documents; the kernel inherits this
process's environment. ``pytest notebooks`` alone runs the full studies unless it is set.

Child processes (the notebooks' kernels, the command-line runs) import the package from this
checkout, as the tests do (``PYTHONPATH``): they test the same code, and numba's compiled
kernels, cached beside the sources, are compiled once for all of them rather than once more
for an installed copy.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from adrc_design import LADRCDesign
from adrc_design.paper import paper_design

os.environ.setdefault("ADRC_DESIGN_NOTEBOOK_QUICK", "1")
_ROOT = str(Path(__file__).resolve().parents[1])
os.environ["PYTHONPATH"] = os.pathsep.join(
    p for p in (_ROOT, os.environ.get("PYTHONPATH", "")) if p)

#: machine epsilon of float64
EPS = float(np.finfo(float).eps)


@pytest.fixture
def paper_continuous() -> LADRCDesign:
    """The paper's tuning, continuous (n = 2, b0 = 1.78e10, wo = 4e7/3, wc = wo/3)."""
    return paper_design()


@pytest.fixture
def paper_discrete() -> LADRCDesign:
    """The paper's tuning sampled at 100 MHz (h = 10 ns, the paper scenario)."""
    return paper_design(h=10e-9)


def binomial_poly(root: float, m: int) -> np.ndarray:
    """Coefficients of ``(x - root)^m``, highest first, from ``math.comb`` (independent of numpy.poly)."""
    return np.array([math.comb(m, j) * (-root) ** j for j in range(m + 1)])


# --- reference LADRC controllers for the analysis tests ---------------------------------
# `analysis` must not depend on `adrc_design`, so its tests build controllers from the
# published closed forms: continuous LADRC (Gao 2003) and the discrete current-estimator
# LADRC (Miklosovic, Radke & Gao 2006).  test_analysis_helpers.py checks them.
def _ladrc_gains(n, b0, wc, p_on):
    k = np.array([math.comb(n, i - 1) * wc ** (n - i + 1) for i in range(1, n + 1)])  # (s+wc)^n
    Kz = np.concatenate([k, [1.0]]) / b0
    Kr = k[0] / b0
    Dy = 0.0
    if p_on == "measured":  # P term on the measured y instead of z1
        Kz[0] = 0.0
        Dy = -k[0] / b0
    return Kz, Kr, Dy


def _ladrc_continuous(n, b0, wo, wc, p_on="estimate"):
    """z' = A z + B u + L (y - z1), u = (k1 (r - z1) - k2 z2 - ... - z_{n+1}) / b0."""
    import control

    A = np.diag(np.ones(n), 1)
    B = np.zeros((n + 1, 1))
    B[n - 1, 0] = b0
    C = np.zeros((1, n + 1))
    C[0, 0] = 1.0
    L = np.array([[math.comb(n + 1, i) * wo**i] for i in range(1, n + 2)])  # (s+wo)^(n+1)
    Kz, Kr, Dy = _ladrc_gains(n, b0, wc, p_on)
    Ac = A - L @ C - B @ Kz[None]
    Bc = np.hstack([B * Kr, L + B * Dy])
    return control.ss(Ac, Bc, -Kz[None], np.array([[Kr, Dy]]), inputs=["r", "y"], outputs=["u"])


def _ladrc_discrete(n, b0, wo, wc, h, p_on="estimate"):
    """Current estimator: q(k-1) = Φ ẑ(k-1) + Γ u(k-1); ẑ(k) = q + L_c (y(k) - H q).

    The state is the prediction q(k); L_c places every eigenvalue of (I - L_c H) Φ at
    exp(-wo h) (Ackermann's formula on the pair (Φ, H Φ)).  Returns (controller, L_c).
    """
    import control
    import scipy.linalg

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
    Kz, Kr, Dy = _ladrc_gains(n, b0, wc, p_on)
    Mi = np.eye(n + 1) - Lc @ H
    Cc = -Kz[None] @ Mi
    Dyy = -(Kz[None] @ Lc)[0, 0] + Dy
    Ac = Phi @ Mi + Gam @ Cc
    Bc = np.hstack([Gam * Kr, Phi @ Lc + Gam * Dyy])
    K = control.ss(Ac, Bc, Cc, np.array([[Kr, Dyy]]), h, inputs=["r", "y"], outputs=["u"])
    return K, Lc


@pytest.fixture
def ladrc_continuous():
    """``ladrc_continuous(n, b0, wo, wc, p_on="estimate")``: continuous LADRC (r, y) -> u."""
    return _ladrc_continuous


@pytest.fixture
def ladrc_discrete():
    """``ladrc_discrete(n, b0, wo, wc, h, p_on="estimate")`` -> ``(controller, L_c)``."""
    return _ladrc_discrete


# --- the paper case's report, built once ------------------------------------------------
#: a coarse, quick tuning for the report's tuning section: a 3 x 3 grid check, no spread
#: start, two Pareto points (the tuner's own targets on the paper case are guarded by
#: tests/test_tuning_paper.py::test_cli_tune_meets_its_targets_on_the_paper_scenario)
QUICK_TUNE_TOML = "[tune]\ngrid = 3\nstarts = 0\npareto = [0.3, 3.0]\n"


class BuiltReport(NamedTuple):
    """A report folder written by the CLI, with what the CLI returned and printed."""

    code: int
    stdout: str
    config: Path
    out: Path
    summary: dict
    html: str


@pytest.fixture(scope="session")
def paper_report(tmp_path_factory) -> BuiltReport:
    """``adrc-design report --tune --config quick.toml --out rep``: the paper case's default
    sections (frequency, time domain) and the tuning section, built once for the session."""
    from adrc_design.cli import main

    root = tmp_path_factory.mktemp("paper-report")
    cfg = root / "quick.toml"
    cfg.write_text(QUICK_TUNE_TOML)
    out = root / "rep"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(["report", "--tune", "--quiet", "--config", str(cfg), "--out", str(out)])
    return BuiltReport(code, buf.getvalue(), cfg, out,
                       json.loads((out / "summary.json").read_text(encoding="utf-8")),
                       (out / "index.html").read_text(encoding="utf-8"))


def build_section(config, key: str = "frequency", out_dir: Path | None = None):
    """One report section built on its own, as :func:`adrc_design.report.build_report` builds
    it, without writing the report (no figure is drawn): ``(section, summary)`` with the summary
    made JSON-safe as ``summary.json`` holds it. Writing and embedding the figures is tested once
    on the session's paper report (tests/test_report.py::test_report_end_to_end)."""
    from analysis import json_safe

    from adrc_design.report import SECTIONS, ReportContext

    ctx = ReportContext(config=config, design=config.design,
                        plant=config.plant.lti(config.design), out_dir=Path(out_dir or "report"),
                        case=config.case)
    section = SECTIONS[key](ctx)
    return section, json_safe(section.summary)
