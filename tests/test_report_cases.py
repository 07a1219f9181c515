"""The report written for cases that are not the paper's: every sentence, caption, axis label and
study row from the case (its plant, model, amplitude, events), "paper" only for the paper's.

Three cases: a third-order transfer function (through ``adrc-design report --config``), a
measured frequency response simulated on its identified model, and an ideal plant b/s^2 on a
steps reference. Each claim is read against the case's own numbers.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from adrc_design.cli import main
from adrc_design.config import load_config, parse_config
from adrc_design.report import build_report

from test_any_case import DEN, DESIGN, NUM, SCENARIO, write_case

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "your-stage"


def _text(html: str, section: str | None = None) -> str:
    """The visible text of the page (or of one section), tags and images dropped."""
    import html as html_mod

    if section is not None:
        start = html.index(f'<section id="{section}">')
        html = html[start:html.index("</section>", start)]
    html = re.sub(r"<img[^>]*>", " ", html)
    return html_mod.unescape(re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", html)))


def _scaled_labels(section) -> list:
    """Every axis label, title and suptitle of a section's figures that divides by a number."""
    out = []
    for f in section.figures:
        fig = f.figure
        texts = [t.get_text() for t in fig.texts]
        if getattr(fig, "_suptitle", None) is not None:
            texts.append(fig._suptitle.get_text())
        for ax in fig.axes:
            texts += [ax.get_ylabel(), ax.get_xlabel(), ax.get_title()]
        out += [t for t in texts if re.search(r"/ [0-9]", t)]
    return out


def _errors_scaled_by(section, scale: float) -> None:
    labels = _scaled_labels(section)
    assert len(labels) >= 3, labels  # the error panels and the comparison at least
    for t in labels:
        assert all(float(v) == scale for v in re.findall(r"/ ([0-9][0-9.e+-]*)", t)), t


# ----------------------------------------------------------------------------- the tf case
@pytest.fixture(scope="module")
def tf_report(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tf")
    f = write_case(tmp / "stage.toml", {"design": DESIGN, "plant": {
        "kind": "tf", "num": NUM, "den": DEN}, "scenario": {**SCENARIO, "robustness": True}})
    out = tmp / "report"
    code = main(["report", "--config", str(f), "--out", str(out), "--quiet"])
    return (code, json.loads((out / "summary.json").read_text()),
            (out / "index.html").read_text(), load_config(f))


@pytest.mark.slow
def test_report_config_on_a_tf_plant_is_about_that_plant(tf_report):
    from sim.closed_loop import simulate
    from sim.controllers import DiscreteLADRC
    from sim.metrics import compute_metrics
    from sim.models import LTIModel

    code, s, html, cfg = tf_report
    assert code == 0 and s["alerts"] == []
    td = s["timedomain"]
    # the simulation is the transfer function's own (an independent run of the library on it)
    sc = cfg.case.scenario
    m = compute_metrics(simulate(DiscreteLADRC.from_design(cfg.case.design), scenario=sc,
                                 model=LTIModel.from_tf(NUM, DEN), ideal_wc=DESIGN["wc"]), sc)
    assert td["ladrc"]["errors_vs_ideal_pct"]["nominal"] == pytest.approx(
        m.errors_vs_ideal.nominal, rel=1e-12)
    assert td["model"] == {"kind": "lti", "order": 3, "hysteresis": None, "delay_samples": 0,
                           "u_min": "-inf", "u_max": "inf"} and "actuator" not in td
    # no hysteresis: no hysteresis rows, no hysteresis drift, no inverse rows; b always
    assert list(td["robustness"]["sweeps"]) == ["b_scale"]
    assert list(td["comparison"]) == ["ladrc", "pi", "pid"]
    assert td["drift"] == {"b_scale": 1.3} and td["comparison"]["ladrc"]["drift"] == 1.3
    # the error budget switches off only what this case has (its input step and its noise)
    assert set(td["error_budget_nominal_pct"]) <= {"as simulated", "input disturbance off",
                                                   "noise off", "sampled 10x faster (h / 10)"}
    text = _text(html, "timedomain")
    for word in ("paper", "spring", "elastic harmonic", "Preisach", "piezo", "hysteresis_scale",
                 "/ 0.7"):
        assert word not in text, word
    assert "paper" not in _text(html).lower()
    assert "an LTI plant of 3 states" in text and "% of 0.3 (the reference amplitude)" in text
    # the caption of the one input step says what it is, not a "±" of it
    assert "red dashed: input disturbance steps -0.002 at 1.5 ms" in text and "±0.002" not in text
    # the findings quote the comparison's numbers
    lad = td["comparison"]["ladrc"]["nominal_plant"]["errors_vs_ideal_pct"]["nominal"]
    pi = td["comparison"]["pi"]["nominal_plant"]["errors_vs_ideal_pct"]["nominal"]
    assert f"{pi / lad:.3g}× smaller than the best of the PI baselines (pi)" in td["findings"]
    assert "b/b_nominal = 1.3" in td["findings"]


# ----------------------------------------------------------------------------- measured / ideal
def _frd_case(tmp):
    shutil.copy(EXAMPLE / "frd.csv", tmp / "frd.csv")
    # the example stage's design (45° on its data), a raster scan of amplitude 0.3 with one
    # input step; simulated on the identified b/s^2 with its modes (asked for)
    return write_case(tmp / "measured.toml", {
        "design": {"order": 2, "b0": 6.73513e9, "wo": 7.29278e6, "wc": 1e6, "h": 2e-8},
        "plant": {"kind": "frd", "file": "frd.csv",
                  "simulation": {"model": "identified", "damping": 0.02, "u_min": -1.0,
                                 "u_max": 1.0}},
        "scenario": {"kind": "triangle", "amplitude": 0.3, "frequency": 2e3, "rounding": 0.1,
                     "duration": 2.5e-4, "input_disturbance": [[1.5e-4, 0.1]],
                     "disturbance_window": 2e-5, "robustness": False}})


@pytest.mark.slow
def test_measured_and_ideal_cases_speak_of_themselves(tmp_path):
    frd = load_config(_frd_case(tmp_path))
    ideal = parse_config({
        "design": {"order": 2, "b0": 1e9, "wo": 6e5, "wc": 2e5, "h": 2e-7},
        "plant": {"kind": "ideal", "b": 1.2e9},
        "scenario": {"kind": "steps", "times": [0.0, 3e-4], "levels": [0.2, 0.1],
                     "rise_time": 2e-5, "duration": 6e-4, "output_disturbance": [[4.5e-4, 0.01]],
                     "disturbance_window": 5e-5, "robustness": True}})
    for cfg, name, scale in ((frd, "frd", 0.3), (ideal, "ideal", 0.2)):
        res = build_report(cfg, tmp_path / name, sections=["frequency", "timedomain"],
                           quiet=True)
        html = res.index_html.read_text()
        s = json.loads(res.summary_json.read_text())
        td = s["timedomain"]
        text = _text(html)
        assert "paper" not in text.lower(), name
        sections = dict(res.sections)
        _errors_scaled_by(sections["timedomain"], scale)
        tdt = _text(html, "timedomain")
        assert f"% of {scale:g} (the reference amplitude)" in tdt
        assert "spring" not in tdt and "Preisach" not in tdt and "piezo" not in tdt
        if name == "frd":
            # the measured data: Nyquist, not closed-loop poles; the scale of the data
            ft = _text(html, "frequency")
            assert "Stability is decided by the Nyquist criterion" in ft
            assert "closed-loop poles" not in ft and "the geometric mean of the measured range" in ft
            # L = C P: the controller's integrator, none declared for the measured plant
            assert "L has 1 integrator(s): 1 of the controller and 0 declared for the plant" in ft
            assert "triple integrator" not in ft
            # the simulated model is the identified one, 4 states, limits ±1
            assert td["model"]["order"] == 4 and td["model"]["u_max"] == 1.0
            assert "an LTI plant of 4 states" in tdt and "amplifier limits ±1" in tdt
            assert "input disturbance steps +0.1 at 150 µs" in tdt and "±0.1" not in tdt
            # the ω_o h study reaches the design's own ω_o h
            woh = s["frequency"]["wo_h"]
            assert max(s["frequency"]["studies"]["wo_h"]["values"]) >= woh
        else:
            # b/s^2: no PI stabilizes it (Routh), said with the reason, not "widen a grid"
            assert list(td["comparison"]) == ["ladrc", "pid"]
            assert "Routh" in tdt and "widen" not in tdt and "kp_grid" not in tdt
            assert "pid: a 2-DOF PID placed at (s + ω_c)³ on the plant itself (b/s², b = 1.2e+09)" \
                in tdt
            # an output step only: the disturbance rows say so; no hysteresis rows
            assert "output disturbance steps +0.01 at 450 µs" in tdt
            assert list(td["robustness"]["sweeps"]) == ["b_scale"]
            assert "an LTI plant of 2 states" in tdt and "no amplifier limit" in tdt
            # L = C b/s^2: the controller's integrator and the plant's two
            assert "L has 3 integrator(s)" in _text(html, "frequency")
            if "rejects" in td["findings"]:
                assert "rejects the output steps better than this case's LADRC" in td["findings"]


def test_a_measured_case_without_a_model_says_so_and_simulates_nothing(tmp_path):
    shutil.copy(EXAMPLE / "frd.csv", tmp_path / "frd.csv")
    cfg = parse_config({"plant": {"kind": "frd", "file": "frd.csv"},
                        "scenario": {"kind": "sine", "amplitude": 0.3, "frequency": 1e3,
                                     "duration": 1e-4}}, base_dir=tmp_path)
    res = build_report(cfg, tmp_path / "r", sections=["timedomain", "tuning"], quiet=True)
    summary = json.loads(res.summary_json.read_text())
    td = summary["timedomain"]
    assert "[plant.simulation]" in td["skipped"] and res.figure_files == ()
    # nor is it tuned (the tuner simulates the case): the same reason
    assert summary["tuning"]["skipped"] == td["skipped"]
    text = _text(res.index_html.read_text(), "timedomain")
    assert text.count("Nothing is simulated") == 1 and 'model = "identified"' in text
    assert "paper" not in text.lower()


def test_findings_say_what_the_nominal_figure_is_measured_on():
    """On a steps reference the nominal window holds the step responses: the PI sentence says so
    (and "larger" where LADRC is worse); on a periodic reference it adds nothing."""
    from types import SimpleNamespace

    from adrc_design.report.timedomain import _findings
    from adrc_design.studies.simulation import ModelTraits

    def entry(nominal, disturbance=1.0):
        m = {"errors_vs_ideal_pct": {"nominal": nominal, "disturbance": disturbance}}
        return {"nominal_plant": m, "drifted_plant": m}

    cases = {k: parse_config({"plant": {"kind": "ideal"}, "scenario": sc}).case for k, sc in (
        ("steps", {"kind": "steps", "times": [0.0], "levels": [0.1], "duration": 1e-5}),
        ("sine", {"kind": "sine", "amplitude": 0.1, "frequency": 1e4, "duration": 1e-5}))}
    traits = ModelTraits("lti", 2, None, "", 0, -np.inf, np.inf)
    pi = SimpleNamespace(feasible=True, crossover_rad_s=1e3, phase_margin_deg=50.0,
                         phase_margin_target_deg=45.0)
    bl = SimpleNamespace(pi=pi, pid_model="")
    drift = {"text": "+30 % plant gain"}
    for kind, ratio, word in (("steps", 306.0, "306× smaller"), ("sine", 0.5, "2× larger")):
        comp = {"ladrc": entry(1.0), "pi": entry(ratio)}
        f = _findings(comp, cases[kind], traits, bl, drift)
        assert word in f
        assert ("responses to the reference steps" in f) == (kind == "steps")
        assert "paper" not in f
