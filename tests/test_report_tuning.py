"""``adrc-design report --tune``: the tuning section end to end, and the ``[tune]`` table."""

import json

import pytest

from adrc_design.cli import main
from adrc_design.config import ConfigError, parse_config
from adrc_design.report import Section
from adrc_design.studies.tuning import tuning_problem


def test_report_with_tuning_section(paper_report):
    """``report --tune`` (the session's paper report, conftest.py: a 3 x 3 grid check, no
    spread start, two Pareto points)."""
    out, summary = paper_report.out, paper_report.summary
    assert paper_report.code == 0 and paper_report.stdout.strip() == str(out / "index.html")
    res = summary["tuning"]["result"]
    assert res["success"] and res["improvement_ratio"] > 1.0
    assert all(c["satisfied"] for c in res["constraints"])
    # the tuned design's error against the fixed ideal loop beats the heuristic's in the
    # paper's nominal figure; every figure is listed with its factor
    cmp = summary["tuning"]["comparison"]
    assert cmp["tuned"]["errors_vs_ideal_pct"]["nominal"] < cmp["heuristic"]["errors_vs_ideal_pct"]["nominal"]
    assert summary["tuning"]["figure_factors"]["errors_vs_ideal_pct"]["nominal"] > 1.0
    assert cmp["tuned"]["u_max"] <= 4.0
    assert summary["tuning"]["pareto"]["noise_weight"] == [0.3, 3.0]  # the [tune] table's
    for name in ("landscape", "pareto", "time"):
        assert (out / "figures" / f"tuning-{name}.png").stat().st_size > 1000
    assert "Automatic tuning" in paper_report.html


def _fake(key):
    def build(ctx):
        return Section(title=f"fake {key}", html="<p>x</p>", summary={"built": key})
    return build


@pytest.mark.parametrize("flags, extra", [([], []), (["--tune"], ["tuning"]),
                                          (["--wordlength", "--population"],
                                           ["wordlength", "population"])])
def test_optional_sections_only_on_request(tmp_path, monkeypatch, flags, extra):
    """The library's default and the CLI's flags choose the sections (every builder replaced
    by a stub here: what each real section computes is tested on its own)."""
    from adrc_design import report as rep

    for key in list(rep.SECTIONS):
        monkeypatch.setitem(rep.SECTIONS, key, _fake(key))
    default = [k for k in rep.SECTIONS if k not in rep.OPTIONAL_SECTIONS]
    assert default == ["frequency", "timedomain"] and "tuning" in rep.OPTIONAL_SECTIONS
    if not flags:
        res = rep.build_report(out_dir=tmp_path / "lib", quiet=True)
        assert [k for k in res.summary if k not in ("config", "alerts")] == default
    assert main(["report", "--quiet", *flags, "--out", str(tmp_path / "cli")]) == 0
    s = json.loads((tmp_path / "cli" / "summary.json").read_text())
    assert [k for k in s if k not in ("config", "alerts")] == default + extra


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
