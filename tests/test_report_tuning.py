"""``adrc-design report --tune``: the tuning section end to end, and the ``[tune]`` table."""

import json

import pytest

from adrc_design.cli import main
from adrc_design.config import ConfigError, parse_config
from adrc_design.studies.tuning import tuning_problem


@pytest.mark.slow
def test_report_with_tuning_section(tmp_path, capsys):
    cfg = tmp_path / "quick.toml"
    # a coarse, quick tuning: 3x3 grid check, one start, two Pareto points
    cfg.write_text("[tune]\ngrid = 3\nstarts = 0\npareto = [0.3, 3.0]\n")
    out = tmp_path / "rep"
    assert main(["report", "--tune", "--quiet", "--config", str(cfg), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    res = summary["tuning"]["result"]
    assert res["success"] and res["improvement_ratio"] > 1.0
    assert all(c["satisfied"] for c in res["constraints"])
    # the tuned design's error against the fixed ideal loop beats the heuristic's in the
    # paper's nominal figure; every figure is listed with its factor
    cmp = summary["tuning"]["comparison"]
    assert cmp["tuned"]["errors_vs_ideal_pct"]["nominal"] < cmp["heuristic"]["errors_vs_ideal_pct"]["nominal"]
    assert summary["tuning"]["figure_factors"]["errors_vs_ideal_pct"]["nominal"] > 1.0
    assert cmp["tuned"]["u_max"] <= 4.0
    assert len(summary["tuning"]["pareto"]["noise_weight"]) == 2
    for name in ("landscape", "pareto", "time"):
        assert (out / "figures" / f"tuning-{name}.png").stat().st_size > 1000
    assert "Automatic tuning" in (out / "index.html").read_text()


def test_report_without_tune_has_no_tuning_section(tmp_path):
    from adrc_design.report import build_report

    res = build_report(out_dir=tmp_path / "r", sections=["frequency"], quiet=True)
    assert "tuning" not in res.summary


@pytest.mark.parametrize(
    "toml, key",
    [
        ({"tune": {"grid": 1}}, "tune.grid"),
        ({"tune": {"pareto": [1.0, -1.0]}}, "tune.pareto"),
        ({"tune": {"weights": {"tracking": -1.0}}}, "tune.weights.tracking"),
        ({"tune": {"limits": {"phase_margin_deg": 95.0}}}, "tune.limits"),
        ({"tune": {"box": {"wo": [2.0, 1.0]}}}, "tune.box.wo"),
        ({"tune": {"box": {"b0": [1.0, 2.0]}}}, "tune.box.b0"),
        ({"tune": {"robust": "yes"}}, "tune.robust"),
        ({"tune": {"aggregate": "median"}}, "tune.aggregate"),
        ({"tune": {"feedforward": "analytic"}}, "tune.feedforward"),
        ({"tune": {"td_bandwidth": 1e8}}, "tune.td_bandwidth"),
        ({"tune": {"feedforward": "preview", "lookahead": 0}}, "tune.lookahead"),
        ({"tune": {"lookahead": 2}}, "tune.lookahead"),
        ({"tune": {"limits": {"saturated_fraction": 1.5}}}, "tune.limits"),
        ({"tune": {"limits": {"u_max": 0.0}}}, "tune.limits.u_max"),
    ],
)
def test_bad_tune_tables_name_the_key(toml, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        parse_config(toml)


def test_tune_table_builds_the_problem_it_describes():
    cfg = parse_config({"tune": {"weights": {"noise": 0.0}, "limits": {"ms": 1.8},
                                 "box": {"wc": [1e6, 1e7]}}})
    problem = tuning_problem(cfg.case)
    assert problem.weights["noise"] == 0.0 and problem.weights["tracking"] == 1.0
    assert [c.limit for c in problem.constraints if c.name == "ms"] == [1.8]
    assert problem.box.wc == (1e6, 1e7)
    assert problem.reference == (cfg.design.wo, cfg.design.wc, cfg.design.b0)


def test_tune_table_limits_and_feedforward():
    cfg = parse_config({"tune": {"feedforward": "td", "td_bandwidth": 3e7,
                                 "limits": {"u_max": 3.0, "saturated_fraction": 0.0}}})
    problem = tuning_problem(cfg.case)
    lim = {c.name: c.limit for c in problem.constraints}
    assert lim["u_peak"] == 3.0 and lim["saturated_fraction"] == 0.0
    # with feedforward the default weights tune for the error against r
    assert problem.weights["compensation"] == 0.0 and problem.weights["tracking"] == 1.0
    assert problem.terms.feedforward == "td" and problem.terms.td_bandwidth == 3e7
    # the yardstick of the compensation term is the reference design's ideal loop
    assert problem.terms.ideal_wc == cfg.design.wc
    with pytest.raises(ConfigError, match=r"tune\.td_bandwidth \* design\.h must be in"):
        parse_config({"tune": {"feedforward": "td", "td_bandwidth": 1e9}})
    # the CLI's --feedforward overrides the table
    assert tuning_problem(cfg.case, feedforward="none").terms.feedforward is None
