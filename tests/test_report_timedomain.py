"""The report's time-domain section, the [scenario] table and the piezo plant kind."""

import json

import numpy as np
import pytest

from adrc_design.config import ConfigError, default_config, parse_config
from adrc_design.paper import paper_design
from adrc_design.report import SECTIONS, build_report
from adrc_design.paper import paper_actuator
from adrc_design.paper import paper_hysteresis
from sim.models import PiezoModel

from test_report_cases import _skip_png

SHORT = {"duration": 100e-6, "hysteresis_scales": [1.2], "hysteresis_shifts": [0.05],
         "b_scales": [1.3]}


# ----------------------------------------------------------------------------- config
def test_piezo_is_the_default_plant():
    from sim.actuator import linearize_ss

    c = default_config()
    assert c.plant.kind == "piezo"
    P, ref = c.plant.lti(c.design), linearize_ss(paper_actuator())
    for name in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(getattr(P, name), getattr(ref, name))
    assert "b/b0 = 1" in c.plant.description


def test_piezo_plant_keys():
    import control

    # hysteresis slope sigma: stiffness wn^2 / (1 + sigma), static gain (1 + sigma) b / wn^2
    # (b / wn^2 = 1.78e10 / (4e5/3)^2 = 1.00125 for the paper's numbers)
    c = parse_config({"plant": {"hysteresis_slope": 0.25}})
    assert control.dcgain(c.plant.lti(c.design)) == pytest.approx(
        1.25 * 1.78e10 / (4e5 / 3) ** 2, rel=1e-9)
    # without the elastic harmonic: exactly b / (s^2 + wn^2)
    c = parse_config({"plant": {"elastic_harmonic": False, "b": 2.0e10}})
    P = c.plant.lti(c.design)
    for w in (1e4, 4.2e5, 1e6):
        s = 1j * w
        assert complex(P(s)) == pytest.approx(2.0e10 / (s * s + (4e5 / 3) ** 2), rel=1e-9)
    # with it (default): b G_e(s) / (s^2 + wn^2), G_e = (wp/wz)^2 (s^2 + 2 zz wz s + wz^2) /
    # (s^2 + 2 zp wp s + wp^2), written out here
    P1 = default_config().plant.lti(None)
    wz, wp, z = 4e5, 4.4e5, 0.01
    for w in (1e5, 4e5, 4.4e5):
        s = 1j * w
        ge = (wp / wz) ** 2 * (s * s + 2 * z * wz * s + wz**2) / (s * s + 2 * z * wp * s + wp**2)
        assert complex(P1(s)) == pytest.approx(1.78e10 * ge / (s * s + (4e5 / 3) ** 2), rel=1e-9)
    assert c.plant.params["b"] == 2.0e10


@pytest.mark.parametrize("table, match", [
    ({"hysteresis_slope": -1.0}, r"plant\.hysteresis_slope must be > -1"),
    ({"elastic_harmonic": "yes"}, r"plant\.elastic_harmonic must be true or false"),
    ({"harmonic_pole_damping": 2.0}, r"plant\.harmonic_pole_damping must be in \(0, 1\]"),
    ({"wn": 0.0}, r"plant\.wn must be > 0"),
    ({"order": 2}, r"unknown key 'plant\.order'"),
])
def test_piezo_plant_errors(table, match):
    with pytest.raises(ConfigError, match=match):
        parse_config({"plant": {"kind": "piezo", **table}})


def test_scenario_table():
    sc = default_config().table("scenario")
    assert sc.robustness is True and sc.h == 1e-8
    s = sc.scenario()
    assert (s.duration, s.amplitude, s.reference.frequency, s.h) == (500e-6, 0.7, 20e3, 1e-8)
    c = parse_config({"design": {"h": 2e-8}, "scenario": {"duration": 1e-4, "seed": 4,
                                                          "reference_gaps": False}})
    s = c.table("scenario").scenario()
    assert (s.h, s.n_steps, s.seed, s.reference_gaps) == (2e-8, 5000, 4, False)
    assert c.table("scenario").sweeps()["b_scale"] == (0.7, 1.3)


@pytest.mark.parametrize("table, match", [
    ({"duration": 1.5e-8}, r"scenario\.duration must be a whole number"),
    ({"amplitude": 1.5}, r"scenario\.amplitude must be in \(0, 1\]"),
    ({"seed": -1}, r"scenario\.seed must be >= 0"),
    ({"robustness": 1}, r"scenario\.robustness must be true or false"),
    ({"b_scales": [0.0]}, r"scenario\.b_scales must all be > 0"),
    ({"hysteresis_scales": []}, r"scenario\.hysteresis_scales must be a list"),
    ({"dt": 1}, r"unknown key 'scenario\.dt'"),
])
def test_scenario_errors(table, match):
    with pytest.raises(ConfigError, match=match):
        parse_config({"scenario": table})


# ----------------------------------------------------------------------------- section
def test_registered_between_frequency_and_tuning():
    keys = list(SECTIONS)
    assert keys.index("frequency") < keys.index("timedomain")
    if "tuning" in keys:
        assert keys.index("timedomain") < keys.index("tuning")


def test_section_short_scenario(tmp_path, monkeypatch):
    """A short run: the section's LADRC figures are those of a direct simulation; every
    controller is compared; the robustness grid of [scenario] is used."""
    from sim.closed_loop import simulate
    from sim.controllers import DiscreteLADRC
    from sim.metrics import compute_metrics

    cfg = parse_config({"scenario": SHORT})
    _skip_png(monkeypatch)  # the figures are built and named, not rasterized (half the time)
    res = build_report(cfg, tmp_path / "r", sections=["timedomain"], quiet=True)
    s = json.loads(res.summary_json.read_text())["timedomain"]
    sc = cfg.table("scenario").scenario()
    d = paper_design(h=1e-8)
    m = compute_metrics(simulate(DiscreteLADRC.from_design(d), scenario=sc,
                                 model=PiezoModel(paper_actuator(), paper_hysteresis())), sc, d.wc)
    assert s["ladrc"]["errors_vs_ideal_pct"]["nominal"] == pytest.approx(
        m.errors_vs_ideal.nominal, rel=1e-12)
    # the noise windows (300-425 us) lie outside a 100 us run: reported as not measured
    assert s["ladrc"]["errors_vs_ideal_pct"]["noise"] is None
    assert set(s["comparison"]) == {"ladrc", "pi", "inverse-pi", "pid", "inverse-pid"}
    lad = s["comparison"]["ladrc"]["nominal_plant"]["errors_vs_ideal_pct"]["nominal"]
    for name in ("pi", "inverse-pi"):
        assert s["comparison"][name]["nominal_plant"]["errors_vs_ideal_pct"]["nominal"] > 10 * lad
    rob = s["robustness"]["sweeps"]
    assert rob["b_scale"]["values"] == [1.0, 1.3]
    assert rob["hysteresis_shift"]["values"] == [0.0, 0.05]
    names = [f.name for f in dict(res.sections)["timedomain"].figures]
    assert names == ["fig3-reference", "fig4-hysteresis", "fig5-error-control",
                     "comparison-errors", "robustness"]
    html = res.index_html.read_text()
    assert "Findings." in html
    assert "Not measured: the noise figure (its window lies outside the run)" in html
    # the piezo's hysteresis: segment B traces its minor loops
    assert "B: decaying oscillation tracing nested minor loops" in html


def test_section_without_robustness_continuous_design_ideal_plant(tmp_path):
    cfg = parse_config({"design": {"h": "continuous"}, "plant": {"kind": "ideal"},
                        "scenario": {**SHORT, "robustness": False}})
    res = build_report(cfg, tmp_path / "r", sections=["timedomain"], quiet=True)
    s = json.loads(res.summary_json.read_text())["timedomain"]
    assert "robustness" not in s
    assert s["design"]["h"] == 1e-8
    assert any("continuous" in n for n in s["notes"])
    # the ideal plant simulates b/s^2 itself (not the paper's actuator): an LTI model without
    # hysteresis, so no hysteresis figure, no inverse rows, and no PI (Routh: no s^2 term)
    assert s["model"]["kind"] == "lti" and s["model"]["order"] == 2 and "actuator" not in s
    assert s["model"]["hysteresis"] is None
    assert list(s["comparison"]) == ["ladrc", "pid"]
    assert "Routh" in s["baselines"]["absent"]["pi"]
    assert "no hysteresis to invert" in s["baselines"]["absent"]["inverse-pid"]
    assert s["baselines"]["pid_model"].startswith("the plant itself (b/s²")
    # the paper's reference on a plant without hysteresis: no minor loops to trace, and the
    # baselines meet what this case has (the paper's disturbances; its noise windows lie past
    # this 100 µs run; no amplifier limit)
    html = res.index_html.read_text()
    assert "B: decaying oscillation, C:" in html and "minor loops" not in html
    assert "Baselines (every one sees the same disturbances)." in html
    # b = b0 on b0/s^2: what is left of the compensation error is the sampling's (h / 10
    # removes most of it)
    budget = s["error_budget_nominal_pct"]
    assert set(budget) == {"as simulated", "sampled 10x faster (h / 10)"}
    assert budget["sampled 10x faster (h / 10)"] < 0.5 * budget["as simulated"]
    assert [p.name for p in res.figure_files] == [
        "timedomain-fig3-reference.png", "timedomain-fig5-error-control.png",
        "timedomain-comparison-errors.png"]


@pytest.mark.slow
def test_section_paper_scenario(tmp_path, monkeypatch):
    """The default report section on the full paper scenario: the paper comparison and the
    findings appear in the summary."""
    _skip_png(monkeypatch)  # the summary is the test's: no PNG drawn
    res = build_report(None, tmp_path / "r", sections=["timedomain"], quiet=True)
    s = json.loads(res.summary_json.read_text())["timedomain"]
    cmp = s["paper_comparison"]
    assert cmp["nominal"]["ours"] < 0.1 and cmp["max"]["source"] == "reference_gap_spike_pct"
    c = s["comparison"]
    assert c["inverse-pid"]["drifted_plant"]["errors_vs_ideal_pct"]["nominal"] > \
        2 * c["inverse-pid"]["nominal_plant"]["errors_vs_ideal_pct"]["nominal"]
    assert len(s["robustness"]["sweeps"]["hysteresis_scale"]["values"]) == 3


def test_section_third_order_design_runs_ladrc_only(tmp_path):
    cfg = parse_config({"design": {"order": 3, "wo": 4e7, "wc": 4e6},
                        "scenario": {**SHORT, "robustness": False}})
    res = build_report(cfg, tmp_path / "r", sections=["timedomain"], quiet=True)
    s = json.loads(res.summary_json.read_text())["timedomain"]
    assert list(s["comparison"]) == ["ladrc"]
    # every baseline is absent, each with the reason, and the notes say so
    assert s["baselines"]["pi"] is None and s["baselines"]["pid"] is None
    assert all("order 3" in why for why in s["baselines"]["absent"].values())
    assert any("No baseline exists" in n and "order 3" in n for n in s["notes"])
    assert s["ladrc"]["wc"] == 4e6
