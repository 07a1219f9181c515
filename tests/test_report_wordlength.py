"""The report's word-length section: built on request, its verdict and curves from the study."""

from __future__ import annotations

import json

import pytest

from adrc_design.config import parse_config
from adrc_design.report import OPTIONAL_SECTIONS, build_report


@pytest.mark.slow
def test_wordlength_section(tmp_path):
    assert "wordlength" in OPTIONAL_SECTIONS  # the default report stays as fast as before
    cfg = parse_config({"scenario": {"duration": 60e-6, "robustness": False}})
    res = build_report(cfg, tmp_path / "r", sections=["wordlength"], quiet=True)
    s = json.loads(res.summary_json.read_text())["wordlength"]
    html = res.index_html.read_text()
    rows = s["rows"]
    assert [r["word_bits"] for r in rows] == list(range(16, 65))
    # the verdict is the smallest W from which every longer word meets the tolerances
    w = s["min_word_bits"]
    assert isinstance(w, int) and all(r["meets"] for r in rows if r["word_bits"] >= w)
    assert not next(r for r in rows if r["word_bits"] == w - 1)["meets"]
    assert f"<b>{w} bits</b>" in html
    assert (tmp_path / "r" / "figures" / "wordlength-curves.png").exists()
    # the criterion is stated as the measure it is, and whose pole moved most comes from the rows
    whose = {r["worst_pole"] for r in rows}
    assert whose <= {"observer", "controller"} and "ln z<sub>q</sub>" in html
    assert ("an observer pole at every word length studied" in html) == (whose == {"observer"})
