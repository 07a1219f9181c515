"""The report's sentences follow the case's numbers (two contrasting cases side by side).

Case A is the paper's case (the session's paper report, tests/conftest.py); case B changes
what the sentences must notice: a b0 twenty times too small (1e9 against b = 1.78e10: the loop
is unstable) and a slower sample time (its frequency section, on a short scenario). Every claim checked here is read
from the same run's summary, so a sentence written for the paper and left standing would fail.
"""

from __future__ import annotations

import json

import pytest

from adrc_design.config import parse_config
from adrc_design.report import build_report

SHORT = {"duration": 100e-6, "robustness": False}


def _report(tmp_path, name, design, sections):
    cfg = parse_config({"design": design, "scenario": SHORT})
    res = build_report(cfg, tmp_path / name, sections=sections, quiet=True)
    return json.loads(res.summary_json.read_text()), res.index_html.read_text()


@pytest.mark.slow
def test_sentences_change_with_the_case(tmp_path, paper_report):
    a, html_a = paper_report.summary, paper_report.html
    # the frequency section decides the loop's stability and states the sample time
    b, html_b = _report(tmp_path, "b", {"b0": 1e9, "h": 1e-7}, ["frequency"])
    # the unstable loop is stated first, and only where it is so
    assert a["alerts"] == [] and 'id="alerts"' not in html_a
    assert any("UNSTABLE" in x or "diverged" in x for x in b["alerts"])
    assert html_b.index('id="alerts"') < html_b.index('id="frequency"')
    # the error budget is computed per case and its sentence quotes its own numbers
    budget = a["timedomain"]["error_budget_nominal_pct"]
    assert set(budget) >= {"as simulated", "hysteresis off", "elastic harmonic off"}
    base = budget["as simulated"]
    assert f"{base:.3g}" in html_a.replace("\u2009", "")
    # the sample time in the text is the case's
    assert "1e-07 s" in html_b and "1e-07 s" not in html_a
    assert "1e-08 s" in html_a and "1e-08 s" not in html_b


def test_report_shows_the_error_against_r_with_and_without_feedforward(paper_report):
    """Exact feedforward removes the designed lag: the nominal error against r drops by orders of
    magnitude (to the compensation error), and the sentence quotes both numbers."""
    ff = paper_report.summary["timedomain"]["feedforward"]
    none = ff["none"]["errors_vs_reference_pct"]["nominal"]
    exact = ff["exact"]["errors_vs_reference_pct"]["nominal"]
    assert exact < none / 100
    # with exact derivatives the error against r is the compensation error of the plain loop
    assert exact == pytest.approx(ff["none"]["errors_vs_ideal_pct"]["nominal"], rel=0.2)
    assert f"{none:.3g} %" in paper_report.html and f"{exact:.3g} %" in paper_report.html
