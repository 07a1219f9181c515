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


def _short_studies(mp) -> None:
    """The frequency section's study grids with their ends kept and 5-7 points instead of
    23-41 (the design's own value is added to each as always): every sentence is the same
    computation, the sweeps take a fifth of the time."""
    import adrc_design.report.frequency as freq

    mp.setattr(freq, "K_GRID", np.geomspace(freq.K_GRID[0], freq.K_GRID[-1], 5))
    mp.setattr(freq, "B_RATIO_GRID", np.geomspace(freq.B_RATIO_GRID[0], freq.B_RATIO_GRID[-1], 7))
    mp.setattr(freq, "WOH_GRID", np.geomspace(freq.WOH_GRID[0], freq.WOH_GRID[-1], 5))


def _skip_png(mp) -> None:
    """build_report without rasterizing its figures: every figure object, caption, sentence and
    summary is built as always, only the PNG files are not drawn (half of a small case's
    render; the PNGs are the paper report's tests'). The page embeds an empty image."""
    import adrc_design.report as report_pkg

    def save_nothing(built, out_dir, *, dpi=110):
        return [], {(key, f.name): "" for key, sec in built for f in sec.figures}

    mp.setattr(report_pkg, "save_figures", save_nothing)


@pytest.fixture
def quick_render(monkeypatch):
    _skip_png(monkeypatch)
    _short_studies(monkeypatch)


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
    with pytest.MonkeyPatch.context() as mp:
        _skip_png(mp)
        _short_studies(mp)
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
def test_measured_and_ideal_cases_speak_of_themselves(tmp_path, quick_render):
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


# ----------------------------------------------------------------------------- a drift that diverges
def test_a_drifted_run_that_diverges_leaves_the_nominal_figures_standing(tmp_path, monkeypatch):
    """An LADRC on b/s^2 (b = b0) is stable for b/b0 in about 0.22 ... 4.37 (`adrc-design
    margins --b0 1e9 --wo 6e5 --wc 2e5 --h 2e-7`): at 5× b the drifted run diverges, the
    nominal one does not. The table keeps the nominal figures (those of an independent run)
    and says in the drift columns only when and why the drift diverged (the time of the
    library's own divergence error); the section goes on."""
    from sim.closed_loop import PlantVariation, SimulationDivergedError, simulate
    from sim.controllers import DiscreteLADRC
    from sim.metrics import compute_metrics

    import adrc_design.report.timedomain as td_mod

    monkeypatch.setattr(td_mod, "B_DRIFT", 5.0)
    cfg = parse_config({
        "design": {"order": 2, "b0": 1e9, "wo": 6e5, "wc": 2e5, "h": 2e-7},
        "plant": {"kind": "ideal", "b": 1e9},
        "scenario": {"kind": "sine", "amplitude": 0.3, "frequency": 2e3, "duration": 1e-3,
                     "input_disturbance": [[5e-4, 0.01]], "noise_amplitude": 1e-5,
                     "feedback_noise_windows": [[3e-4, 6e-4]], "robustness": False}})
    res = build_report(cfg, tmp_path / "r", sections=["timedomain"], quiet=True)
    s = json.loads(res.summary_json.read_text())["timedomain"]
    case = cfg.case
    lad = DiscreteLADRC.from_design(case.design)
    m = compute_metrics(simulate(lad, scenario=case.scenario, model=case.model, ideal_wc=2e5),
                        case.scenario)
    with pytest.raises(SimulationDivergedError) as exc:
        simulate(lad, scenario=case.scenario, model=case.model, ideal_wc=2e5,
                 plant=PlantVariation(b_scale=5.0))
    when = f"diverged at t = {exc.value.time * 1e6:g} µs"
    assert "ladrc_diverged" not in s
    c = s["comparison"]["ladrc"]
    assert c["nominal_plant"]["errors_vs_ideal_pct"]["nominal"] == pytest.approx(
        m.errors_vs_ideal.nominal, rel=1e-12)
    assert c["drifted_plant"] is None and c["drifted_diverged"].startswith(when)
    assert "exceeded the simulation's bound" in c["drifted_diverged"]
    # the PID (no drift divergence) keeps both columns
    assert s["comparison"]["pid"]["drifted_plant"] is not None
    text = _text(res.index_html.read_text(), "timedomain")
    row = text[text.index(" ladrc ", text.index("controller nominal disturbance")):]
    row = row[:row.index(" pid ")]
    # the nominal columns hold numbers, the drift column the divergence, the ratio a dash
    nominal = [f"{m.errors_vs_ideal.nominal:.3g}", f"{m.errors_vs_ideal.disturbance:.3g}"]
    assert row.split()[1:3] == nominal, row
    assert when in row and "—" in row and row.count("diverged") == 1
    assert f"Under +400 % plant gain (b/b_nominal = 5) the LADRC run {when}" in s["findings"]
    assert f"ladrc {c['drifted_diverged']} under +400 % plant gain (b/b_nominal = 5)." in text


# ----------------------------------------------------------------------------- sentences
def test_error_budget_sentences_say_what_each_run_is():
    """A source is switched off; the finer sampling switches nothing off: each is said for
    what it is, in the negligible-runs sentence and in the verdict."""
    from adrc_design.report.timedomain import (
        _SAMPLING,
        _budget_sentence,
        _negligible_sentence,
    )

    both = _negligible_sentence({"noise off": 0.5, _SAMPLING: 0.501})
    assert both.startswith(" Switching off noise changes it by less than 1 % (0.5 %); "
                           "sampling ten times faster (h / 10")
    assert "less than 1 % too (0.501 %): not listed." in both
    assert "Switching off sampled" not in both and "off sampled" not in both
    alone = _negligible_sentence({_SAMPLING: 0.5})
    assert alone.startswith(" Sampling ten times faster") and "off" not in alone
    assert _negligible_sentence({}) == ""
    # the verdict: the sampling's share is the sampling's, not "what 'sampled ...' removes"
    s = _budget_sentence({"as simulated": 1.0, "hysteresis off": 0.9, _SAMPLING: 0.2})
    assert "the largest share is the sampling's: sampling ten times faster (h / 10) lowers " \
        "it ×0.2" in s and "removes" not in s
    s = _budget_sentence({"as simulated": 1.0, "hysteresis off": 0.3, _SAMPLING: 0.9})
    assert "the largest share comes from what 'hysteresis off' removes (×0.3)" in s
    s = _budget_sentence({"as simulated": 1.0, "hysteresis off": 0.9, _SAMPLING: 0.95})
    assert "no single source dominates (switching any one off, or sampling ten times faster," \
        in s


def test_findings_compare_the_pid_by_its_ratios_and_the_inverse_by_its_drift():
    """The PID is "better" only below 0.95× LADRC's disturbance figure, "worse" above 1.05×,
    else "about as well"; the nominal ratio is quoted. The model-based controller's advantage
    is said to shrink only when its ratio to LADRC grows under the drift."""
    from types import SimpleNamespace

    from adrc_design.report.timedomain import _findings
    from adrc_design.studies.simulation import ModelTraits

    case = parse_config({"plant": {"kind": "ideal"}, "scenario": {
        "kind": "sine", "amplitude": 0.1, "frequency": 1e4, "duration": 1e-5,
        "input_disturbance": [[5e-6, 0.1]]}}).case
    traits = ModelTraits("lti", 2, None, "", 0, -np.inf, np.inf)
    bl = SimpleNamespace(pi=None, pid_model="the plant itself (b/s²)")
    drift = {"text": "+30 % plant gain"}

    def entry(nominal, disturbance, drifted=None):
        m = {"errors_vs_ideal_pct": {"nominal": nominal, "disturbance": disturbance}}
        d = {"errors_vs_ideal_pct": {"nominal": drifted or nominal, "disturbance": disturbance}}
        return {"nominal_plant": m, "drifted_plant": d}

    for rd, how in ((0.5, "better than"), (0.988, "about as well as"), (2.0, "worse than")):
        comp = {"ladrc": entry(1.0, 1.0), "pid": entry(0.25, rd)}
        f = _findings(comp, case, traits, bl, drift)
        assert f"rejects the input steps {how} this case's LADRC" in f, f
        assert f"{rd:.3g}× LADRC's disturbance figure; its nominal figure is 0.25× LADRC's" in f
    # inverse-pid 0.1× LADRC nominal; drifted: LADRC 1 -> 1, inverse 0.1 -> 0.05 (it still
    # gains): no "shrinks"
    comp = {"ladrc": entry(1.0, 1.0), "inverse-pid": entry(0.1, 1.0, drifted=0.05)}
    f = _findings(comp, case, traits, bl, drift)
    assert "its advantage holds under this drift" in f and "shrinks" not in f
    comp = {"ladrc": entry(1.0, 1.0), "inverse-pid": entry(0.1, 1.0, drifted=0.5)}
    f = _findings(comp, case, traits, bl, drift)
    assert "changes by 5× under the drift (then 0.5× LADRC's error): what it gains" in f


def test_paper_noise_difference_quotes_the_share_above_wc():
    """White noise spreads its power evenly up to π/h: the share above ω_c is 1 − ω_c h/π
    (98.6 % for the paper's ω_c = 4e7/9 rad/s at h = 10 ns), computed, not asserted."""
    import math

    from adrc_design.paper import paper_scenario
    from adrc_design.report.timedomain import _differences

    sc = paper_scenario()
    cmp = {"noise": {"ratio": 0.19}}
    for wc in (4e7 / 9, 1e8):
        share = 100 * (1 - wc * sc.h / math.pi)
        assert f"{share:.3g} % of its power above ω_c" in _differences(cmp, sc, {}, wc)
    assert "98.6 %" in _differences(cmp, sc, {}, 4e7 / 9)


def test_tracking_sentence_compares_with_the_designed_lag():
    """The frequency section names the designed lag as the cause of |e/r| only when |e/r| is
    within 10 % of |1 − ω_c^n/(jω + ω_c)^n| (closed form written here); otherwise it says
    the loop departs from its design, with the ratio."""
    import math

    from types import SimpleNamespace

    from adrc_design.report.frequency import _tracking, tracking_error_gain

    def sentence(b, f):
        # the frequency section's tracking paragraph alone (the section's own function)
        cfg = parse_config({"design": {"order": 2, "b0": 1e9, "wo": 6e5, "wc": 2e5, "h": 2e-7},
                            "plant": {"kind": "ideal", "b": b},
                            "scenario": {"kind": "sine", "amplitude": 0.3, "frequency": f,
                                         "duration": 1e-4, "robustness": False}})
        d = cfg.case.design
        ctx = SimpleNamespace(config=cfg, progress=lambda *a, **k: None)
        _, html, _ = _tracking(ctx, d, cfg.plant.lti(d), False, 0)
        text = _text(html)
        return cfg, text[text.index("Reference tracking at"):]

    lag = abs(1 - (2e5 / (2j * math.pi * 2e3 + 2e5)) ** 2)
    _, s = sentence(1e9, 2e3)
    assert f"within 10 % of the |1 − ω_c^2/(jω + ω_c)^2| = {lag:.4g} of the designed closed " \
        "loop alone: the designed lag sets it" in s
    # near ω_c on a plant of 4× the gain, the loop is not its design there
    cfg, s = sentence(4e9, 3e4)
    g = tracking_error_gain(cfg.case.design, cfg.plant.lti(cfg.case.design), 3e4, "exact")
    lag = abs(1 - (2e5 / (2j * math.pi * 3e4 + 2e5)) ** 2)
    assert not 0.9 <= g.none / lag <= 1.1
    assert f"{g.none / lag:.3g}× the |1 − ω_c^2/(jω + ω_c)^2| = {lag:.4g}" in s
    assert "the loop departs from its design" in s


def test_findings_on_output_steps_do_not_rank_by_the_step_itself():
    """An output step reaches y before any feedback acts: when both disturbance figures are
    the step's height (% of the error scale, computed here) the findings say so instead of
    ranking; on a steps reference the first nominal sentence says what the window holds."""
    from types import SimpleNamespace

    from adrc_design.report.timedomain import _findings
    from adrc_design.studies.simulation import ModelTraits

    case = parse_config({"plant": {"kind": "ideal"}, "scenario": {
        "kind": "steps", "times": [0.0], "levels": [0.2], "duration": 1e-5,
        "output_disturbance": [[5e-6, 0.01]]}}).case
    step = 100 * 0.01 / 0.2  # 5 % of the error scale 0.2
    traits = ModelTraits("lti", 2, None, "", 0, -np.inf, np.inf)
    bl = SimpleNamespace(pi=None, pid_model="the plant itself (b/s²)")

    def entry(nominal, disturbance):
        m = {"errors_vs_ideal_pct": {"nominal": nominal, "disturbance": disturbance}}
        return {"nominal_plant": m, "drifted_plant": m}

    comp = {"ladrc": entry(1.0, step), "pid": entry(3.0, step * 1.001)}
    f = _findings(comp, case, traits, bl, {"text": "+30 % plant gain"})
    assert "is the output step itself (5 % of 0.2" in f and "ranks neither" in f
    assert "rejects" not in f and "the PID's nominal figure is 3× LADRC's" in f
    assert "LADRC's nominal error (measured in the nominal window, which for a steps " \
        "reference holds the responses to the reference steps" in f
    # a PID that really rejects the step (its peak below the step's height) is ranked
    comp = {"ladrc": entry(1.0, step), "pid": entry(3.0, 0.5 * step)}
    f = _findings(comp, case, traits, bl, {"text": "+30 % plant gain"})
    assert "rejects the output steps better than this case's LADRC" in f


def test_the_piezo_pid_is_placed_on_the_case_s_actuator_model():
    """The PID of a piezo case is placed on its own actuator model's b and ω_n (a measured
    stage's identified values, not a data sheet's): the sentence quotes the baselines' own
    numbers, here those of the example stage's [plant.simulation]."""
    from types import SimpleNamespace

    from adrc_design.report.timedomain import _baselines_text
    from adrc_design.studies.simulation import ModelTraits

    cfg = load_config(EXAMPLE / "stage.toml")
    pid = SimpleNamespace(phase_margin_deg=50.0, ms=1.4)
    bl = SimpleNamespace(pi=None, pid=pid, names=("pid",), absent={}, basis="",
                         b_nom=4.90272e9, wn_nom=43924.8, pid_model="")
    traits = ModelTraits("piezo", 4, None, "", 0, -1.0, 1.0)
    text = _baselines_text(bl, traits, cfg.case.scenario)
    assert "data-sheet" not in text
    assert "the actuator model's gain and primary resonance (b = 4.903e+09, ω_n = 4.392e+04 " \
        "rad/s)" in text
    assert text.startswith("Baselines (every one sees the same noise, disturbances and "
                           "amplifier limits).")


def test_a_diverged_robustness_run_says_when(tmp_path):
    """The same loop's robustness grid with b/b0 = 5 beyond its stable range (0.22 ... 4.37): the
    table cell says "diverged" and a line below names the run, when (the time of the library's
    own divergence error) and which signal."""
    from sim.closed_loop import PlantVariation, SimulationDivergedError, simulate
    from sim.controllers import DiscreteLADRC

    cfg = parse_config({
        "design": {"order": 2, "b0": 1e9, "wo": 6e5, "wc": 2e5, "h": 2e-7},
        "plant": {"kind": "ideal", "b": 1e9},
        "scenario": {"kind": "sine", "amplitude": 0.3, "frequency": 2e3, "duration": 1e-3,
                     "robustness": True, "b_scales": [5.0]}})
    res = build_report(cfg, tmp_path / "r", sections=["timedomain"], quiet=True)
    case = cfg.case
    with pytest.raises(SimulationDivergedError) as exc:
        simulate(DiscreteLADRC.from_design(case.design), scenario=case.scenario,
                 model=case.model, ideal_wc=2e5, plant=PlantVariation(b_scale=5.0))
    text = _text(res.index_html.read_text(), "timedomain")
    assert (f"Diverged runs: ladrc at b / b_nominal = 5 diverged at t = "
            f"{exc.value.time * 1e6:g} µs (") in text and exc.value.signal in text
