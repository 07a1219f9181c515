"""The report: end to end into a temporary folder, and the section framework."""

import json
import re

import pytest

from adrc_design import report as rep
from adrc_design.config import parse_config
from adrc_design.paper import paper_design
from adrc_design.report import ReportFigure, Section, build_report
from adrc_design.report.frequency import ROUNDOFF
from adrc_design.paper import paper_actuator


def _fake_section(ctx):
    from matplotlib.figure import Figure

    fig = Figure()
    fig.subplots().plot([0, 1], [1, 0])
    return Section(title="Fake <section>", html="<p>hello</p>",
                   figures=(ReportFigure("line", "a line", "test", fig),),
                   summary={"answer": 42, "big": float("inf"), "missing": float("nan")})


def test_section_registry_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setitem(rep.SECTIONS, "fake", _fake_section)
    res = build_report(parse_config({"design": {"h": "continuous"}}), tmp_path / "out",
                       sections=["fake"], quiet=True)
    s = json.loads(res.summary_json.read_text())
    assert s["fake"] == {"answer": 42, "big": "inf", "missing": None}
    assert s["config"]["design"]["h"] is None
    html = res.index_html.read_text()
    assert "Fake &lt;section&gt;" in html and "<p>hello</p>" in html
    assert (tmp_path / "out" / "figures" / "fake-line.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert res.figure_files == (tmp_path / "out" / "figures" / "fake-line.png",)


def test_bad_arguments(tmp_path):
    with pytest.raises(ValueError, match="unknown report section 'nope'"):
        build_report(None, tmp_path, sections=["nope"], quiet=True)
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(ValueError, match="out_dir"):
        build_report(None, f, sections=[], quiet=True)
    with pytest.raises(TypeError, match="config"):
        build_report(42, tmp_path, quiet=True)


def test_report_end_to_end(paper_report):
    """The paper case's report (the session's ``report --tune``, conftest.py)."""
    from analysis import loops, margins
    from sim.actuator import linearize_ss

    s, html, out = paper_report.summary, paper_report.html, paper_report.out
    m = s["frequency"]["margins"]
    # the margins in the summary are those of the paper design on the default plant (the
    # piezo actuator's small-signal model), computed directly here
    d = paper_design(h=1e-8)
    ref = margins(loops(d.controller_ss(), linearize_ss(paper_actuator())))
    assert m["closed_loop_stable"] is True
    assert m["phase_margin_deg"] == pytest.approx(ref.phase_margin_deg, rel=1e-9)
    # the lightly damped modes add phase crossovers beyond the ideal plant's two margins
    kinds = [g["kind"] for g in m["gain_margins"]]
    assert kinds == [g.kind for g in ref.gain_margins]
    assert {"decrease", "increase"} <= set(kinds)
    assert [g["db"] for g in m["gain_margins"]] == pytest.approx(
        [g.db for g in ref.gain_margins], rel=1e-9)
    assert m["b_ratio_stable"] == pytest.approx(list(ref.b_ratio_stable), rel=1e-9)
    mc = s["frequency"]["margins_continuous"]
    assert mc["discrete"] is False and abs(mc["phase_margin_deg"] - m["phase_margin_deg"]) < 1
    # self-contained: every image embedded, no external references
    assert not re.search(r"(?:src|href)\s*=\s*\"(?!data:|#)", html)
    assert "http://" not in html and "https://" not in html and "<script" not in html
    n_png = len(list((out / "figures").glob("*.png")))
    assert n_png >= 6 and html.count("data:image/png;base64,") == n_png
    assert "UNSTABLE" not in html
    # the sections in registry order: frequency, time domain, then the requested tuning
    assert [k for k in s if k not in ("config", "alerts")] == ["frequency", "timedomain", "tuning"]
    assert s["alerts"] == []  # the paper design on its plant: nothing to flag
    assert s["timedomain"]["paper_comparison"]["nominal"]["ours"] < 0.1


@pytest.mark.slow
def test_report_cli_with_config_file(tmp_path, capsys):
    import control

    from adrc_design import LADRCDesign
    from adrc_design.cli import main
    from adrc_design.report.frequency import design_margins

    cfg = tmp_path / "c.toml"
    # continuous design on a plant with 20 % more gain than b0 and a lightly damped mode; a
    # short scenario without the robustness study (this test reads the frequency section)
    cfg.write_text('[design]\nh = "continuous"\nwo = 1.2e7\n'
                   '[plant]\nkind = "tf"\nnum = [2.136e10]\nden = [1.0, 2.0e3, 0.0]\n'
                   '[scenario]\nduration = 100e-6\nrobustness = false\n')
    out = tmp_path / "rep"
    assert main(["report", "--config", str(cfg), "--out", str(out), "--quiet"]) == 0
    assert capsys.readouterr().out.strip() == str(out / "index.html")
    s = json.loads((out / "summary.json").read_text())
    assert s["config"]["source"] == str(cfg) and s["config"]["plant"]["kind"] == "tf"
    d = LADRCDesign(b0=1.78e10, wo=1.2e7, wc=4e6)
    ref = design_margins(d, control.tf([2.136e10], [1.0, 2.0e3, 0.0]))
    m = s["frequency"]["margins"]
    assert m["discrete"] is False and "margins_continuous" not in s["frequency"]
    assert m["phase_margin_deg"] == pytest.approx(ref.phase_margin_deg, rel=1e-9)
    assert m["b_ratio_stable"] == pytest.approx(list(ref.b_ratio_stable), rel=1e-9)
    assert s["frequency"]["studies"]["wo_h"]["marker"] is None


def _tracking_ctx(frequency):
    from types import SimpleNamespace

    scen = SimpleNamespace(frequency=frequency)
    return SimpleNamespace(config=SimpleNamespace(tables={"scenario": scen}),
                           progress=lambda msg: None)


def test_frequency_section_tracking_paragraph_from_the_numbers():
    import math

    import control
    import matplotlib.pyplot as plt
    import numpy as np

    from adrc_design.report.frequency import ROUNDOFF, _tracking
    from analysis import ideal_plant

    d = paper_design()
    P = ideal_plant(d.b0, 2)
    fig, html, summary = _tracking(_tracking_ctx(20e3), d, P, False, 0)
    # closed form of the ideal loop without feedforward: 1 - wc^2/(s + wc)^2
    s = 2j * math.pi * 20e3
    ref = abs(1 - d.wc ** 2 / (s + d.wc) ** 2)
    assert summary["frequency_hz"] == 20e3 and summary["none"] == pytest.approx(ref, rel=1e-9)
    assert summary["exact"] < ROUNDOFF and "zero to round-off" in html
    assert f"{ref:.4g}" in html and "20000 Hz" in html
    assert fig.name == "tracking" and len(fig.figure.axes) == 2
    plt.close(fig.figure)
    # an aperiodic reference: wc/10
    fig, html, summary = _tracking(_tracking_ctx(None), d, P, False, 0)
    assert summary["frequency_hz"] == pytest.approx(d.wc / 10 / (2 * math.pi), rel=1e-12)
    assert "no single frequency" in summary["reason"]
    plt.close(fig.figure)
    # sampled design on the actuator model: the feedforward leaves a small residual, stated
    from sim.actuator import linearize_ss

    dd = paper_design(h=1e-8)
    fig, html, summary = _tracking(_tracking_ctx(20e3), dd, linearize_ss(paper_actuator()),
                                   False, 0)
    assert ROUNDOFF < summary["exact"] < summary["none"] / 100
    assert f"{summary['none'] / summary['exact']:.3g} times smaller" in html
    plt.close(fig.figure)
    # a measured plant: skipped with the reason
    frd = control.frd(P, np.geomspace(1e5, 1e8, 20))
    fig, html, summary = _tracking(_tracking_ctx(20e3), d, frd, True, 0)
    assert fig is None and "measured plant" in html and "skipped" in summary


def test_frequency_section_carries_the_tracking_maps(paper_report):
    """The tracking maps of the paper case's report (the sampled design on the actuator model:
    the feedforward leaves a small residual, see the paragraph test above)."""
    t = paper_report.summary["frequency"]["tracking"]
    assert set(t) >= {"frequency_hz", "none", "exact", "r_to_y_none", "r_to_y_exact"}
    assert ROUNDOFF < t["exact"] < t["none"] / 100
    assert "Reference tracking at 20000 Hz" in paper_report.html
    assert (paper_report.out / "figures" / "frequency-tracking.png").stat().st_size > 1000
