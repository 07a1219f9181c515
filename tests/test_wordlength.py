"""The word-length study: quantized closed-loop poles against an independent construction, the
deviation measure, the input-sensitivity filter against a direct loop, the verdict, and the
``wordlength`` verb (a short paper scenario keeps it fast)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from adrc_design import LADRCDesign
from adrc_design.cli import main
from adrc_design.export.fixed import SignalRanges, fixed_point_plan
from adrc_design.export.precision import designed_poles, pole_deviation, quantized_closed_loop_poles
from adrc_design.paper import paper_actuator, paper_case, paper_design, paper_scenario
from adrc_design.studies.wordlength import ERROR_WINDOWS, input_sensitivity_filter, wordlength_study

PAPER = paper_design(h=1e-8)
RANGES = SignalRanges(0.7, (8.8e4, 1.6e10), 44.0)


def _step_closed_loop(design, plan, X):
    """One sample of plant chain + implemented controller, written out independently (floats)."""
    n = design.order
    N = n + 1
    c = {k: v.quantized for k, v in plan.coefficients.items()}
    dm = design.discrete_matrices()
    Phi = np.array(dm.Phi)
    Gam = np.array(dm.Gamma)[:, 0]
    p, x = X[:n], X[n:]
    y = p[0]
    e = y - x[0]
    z = np.array([x[i] + c[f"L{i + 1}"] * e for i in range(N)])
    d = -(y if design.p_on == "measured" else z[0])  # r = 0
    v = c["KV1"] * d + sum(c[f"KV{i}"] * z[i - 1] for i in range(2, N + 1))
    xn = np.zeros(N)
    for i in range(N):
        xn[i] = z[i] + sum(c[f"PHI{i + 1}{j + 1}"] * z[j] for j in range(i + 1, N))
        if f"G{i + 1}" in c:
            xn[i] += c[f"G{i + 1}"] * v
    pn = Phi[:n, :n] @ p + Gam[:n] * v
    return np.concatenate([pn, xn])


@pytest.mark.parametrize("design, W", [(PAPER, 16), (PAPER, 20),
                                       (LADRCDesign(order=1, b0=2.0, wo=300.0, wc=80.0, h=1e-3,
                                                    p_on="measured"), 16),
                                       (LADRCDesign(order=3, b0=-5.0, wo=60.0, wc=15.0, h=1e-3), 18)])
def test_quantized_poles_match_an_independent_construction(design, W):
    """Columns of the closed-loop matrix from stepping unit states; numpy eigenvalues (double,
    accurate to ~eps**(1/3) at the triple pole: compared where quantization moves poles far more)."""
    rg = RANGES if design is PAPER else SignalRanges(1.0, (1.0,) * design.order, 10.0)
    plan = fixed_point_plan(design, W, rg)
    dim = 2 * design.order + 1
    T = np.column_stack([_step_closed_loop(design, plan, np.eye(dim)[:, j]) for j in range(dim)])
    ev = np.linalg.eigvals(T)
    zq = quantized_closed_loop_poles(design, plan)
    assert pole_deviation(zq, ev, 1.0, 1.0) < 1e-4
    # and the quantization really moved them (the comparison is not trivial)
    assert pole_deviation(zq, designed_poles(design), design.wc, design.h) > 1e-3


def test_designed_coefficients_give_the_designed_poles():
    """Double coefficients: exp(-wo h) three times and the sampled ideal loop's pair (Miklosovic,
    Radke & Gao 2006: the current estimator separates), to the floor set by double rounding."""
    zq = quantized_closed_loop_poles(PAPER)
    assert pole_deviation(zq, designed_poles(PAPER), PAPER.wc, PAPER.h) < 1e-4
    assert np.allclose(np.sort(np.abs(zq)), np.sort(np.abs(designed_poles(PAPER))), atol=1e-5)


def test_pole_deviation_is_the_s_plane_distance_in_units_of_wc():
    zd = np.array([0.9, 0.8 + 0.1j, 0.8 - 0.1j])
    wc, h = 100.0, 1e-3
    zq = zd * np.exp(np.array([0.02, -0.01, 0.005]) * wc * h)  # s shifted by 2 %, 1 %, 0.5 % of wc
    assert pole_deviation(zq[::-1], zd, wc, h) == pytest.approx(0.02, rel=1e-9)
    assert pole_deviation(np.array([0.0, 0.8, 0.8]), zd, wc, h) == math.inf


def test_input_sensitivity_filter_equals_the_loop_with_an_input_disturbance():
    """The filter's output equals the runtime controller on the ZOH chain plant with the
    disturbance added at the plant input (the controller does not see it)."""
    from adrc_design.export import _kernels as K

    d = PAPER
    rng = np.random.default_rng(2)
    du = rng.normal(size=400) * 1e-3
    A, B, C = input_sensitivity_filter(d)
    dy = np.empty_like(du)
    K.lti_filter(A, B, C, du, dy)
    ctl = d.runtime()
    dm = d.discrete_matrices()
    Phi, Gam = np.array(dm.Phi)[:2, :2], np.array(dm.Gamma)[:2, 0]
    p = np.zeros(2)
    ys = []
    for k in range(len(du)):
        ys.append(p[0])
        u = ctl.step(0.0, p[0])
        p = Phi @ p + Gam * (u + du[k])
    np.testing.assert_allclose(dy, ys, rtol=1e-6, atol=1e-9 * np.max(np.abs(ys)))
    assert np.max(np.abs(ys)) > 0


@pytest.fixture(scope="module")
def study():
    return wordlength_study(paper_case().replace(scenario=paper_scenario(duration=30e-6)),
                            word_bits=(16, 20, 24, 28, 32, 40, 64))


def test_study_rows_and_verdict(study):
    rows = {r.word_bits: r for r in study.rows}
    assert rows[64].pole_deviation < 1e-3 < rows[16].pole_deviation
    assert rows[16].du_max > rows[32].du_max > rows[64].du_max
    # the verdict follows its definition: the smallest W from which on every row meets all
    ok = [r.meets for r in study.rows]
    expect = next((study.rows[i].word_bits for i in range(len(ok)) if all(ok[i:])), None)
    assert study.min_word_bits == expect
    for r in study.rows:
        assert r.meets == (r.pole_deviation <= 0.01 and r.stable and r.error_ratio <= 2.0)
        for k in ERROR_WINDOWS:
            if r.combined_pct is not None and math.isfinite(r.errors_pct[k]):
                assert r.combined_pct[k] == pytest.approx(r.errors_pct[k] + r.state_quantization_pct[k])
    # at 64 bits the quantized controller is double's
    assert rows[64].error_ratio == pytest.approx(1.0, abs=1e-3)
    d = study.to_dict()
    assert isinstance(d["min_word_bits"], int) and d["min_word_bits_reason"].startswith(
        f"W = {d['min_word_bits']}")
    json.dumps(d, allow_nan=False)


def test_study_rejects_bad_input():
    from sim.models import PiezoModel

    case = paper_case().replace(scenario=paper_scenario(duration=1e-6),
                                model=PiezoModel(paper_actuator(), None))
    with pytest.raises(ValueError, match="tolerance_poles"):
        wordlength_study(case, tolerance_poles=0.0)
    with pytest.raises(ValueError, match="tolerance_errors"):
        wordlength_study(case, tolerance_errors=0.5)
    with pytest.raises(ValueError, match="word_bits"):
        wordlength_study(case, word_bits=(8, 16))
    with pytest.raises(ValueError, match="h"):  # the case refuses a design of another h
        wordlength_study(case.replace(design=paper_design(h=2e-8)))


def test_cli_wordlength_json(capsys):
    assert main(["wordlength", "--json", "--duration", "2e-5", "--word-bits-min", "26",
                 "--word-bits-max", "34"]) == 0
    cap = capsys.readouterr()
    d = json.loads(cap.out)
    assert [r["word_bits"] for r in d["rows"]] == list(range(26, 35))
    assert d["min_word_bits"] is None or isinstance(d["min_word_bits"], int)
    assert isinstance(d["min_word_bits_reason"], str) and d["runtime_s"] > 0
    assert "open-loop replay" in d["method"]  # says how the state quantization was evaluated
    assert "wordlength:" in cap.err  # progress on stderr


def test_cli_wordlength_text(capsys):
    assert main(["wordlength", "--duration", "1e-5", "--word-bits-min", "60", "--quiet"]) == 0
    cap = capsys.readouterr()
    assert "min_word_bits = " in cap.out and cap.err == ""


@pytest.mark.parametrize("argv, option", [
    (["--tolerance-poles", "nan"], "--tolerance-poles"), (["--tolerance-poles", "0"], "--tolerance-poles"),
    (["--tolerance-poles", "-0.1"], "--tolerance-poles"), (["--tolerance-poles", "1e300"], "--tolerance-poles"),
    (["--tolerance-poles", "x"], "--tolerance-poles"), (["--tolerance-errors", "inf"], "--tolerance-errors"),
    (["--tolerance-errors", "0.5"], "--tolerance-errors"), (["--tolerance-errors", "1e9"], "--tolerance-errors"),
    (["--word-bits-min", "8"], "--word-bits-min"), (["--word-bits-max", "65"], "--word-bits-max"),
    (["--word-bits-min", "40", "--word-bits-max", "30"], "--word-bits-min"),
    (["--word-bits-max", "1.5"], "--word-bits-max"), (["--headroom-bits", "-1"], "--headroom-bits"),
    (["--duration", "0"], "--duration"), (["--duration", "nan"], "--duration"),
    (["--duration", "1e300"], "--duration"), (["--duration", "-1e-5"], "--duration"),
    (["--duration", "1e-9"], "--duration"),
])
def test_cli_wordlength_bad_input(capsys, argv, option):
    try:
        code = main(["wordlength", *argv])
    except SystemExit as exc:  # argparse (wrong type)
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and option in err, err


def test_cli_wordlength_ctrl_c_exits_130(capsys, monkeypatch):
    import adrc_design.studies.wordlength as wl

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(wl, "wordlength_study", interrupted)
    assert main(["wordlength", "--duration", "1e-5"]) == 130
    assert "interrupted" in capsys.readouterr().err


def test_worst_pole_names_whose_pole_moved():
    """With the current estimator the observer and controller poles separate: a law coefficient
    off by 5 % moves only controller poles, an observer gain off by 1e-6 only observer poles."""
    from fractions import Fraction

    from adrc_design.export.precision import implemented_coefficients
    from adrc_design.export.precision import closed_loop_poles, worst_pole

    d = LADRCDesign(order=2, b0=3.0, wo=300.0, wc=100.0, h=1e-3)
    c = implemented_coefficients(d, "double")
    law = dict(c, KV1=c["KV1"] * Fraction(105, 100))
    obs = dict(c, L1=c["L1"] * (1 + Fraction(1, 10**6)))
    dev_law, who_law = worst_pole(closed_loop_poles(d, law), d)
    dev_obs, who_obs = worst_pole(closed_loop_poles(d, obs), d)
    assert who_law == "controller" and dev_law > 1e-3
    assert who_obs == "observer" and dev_obs > 1e-3  # a triple pole: 1e-6 moves it ~1e-2
