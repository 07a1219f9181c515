"""The precision check on a case's own closed loop (:class:`CaseLoop`): the paper case's verdict
is the word-length study's, a case whose loop needs more bits than the design's own ``b0/s^n``
loop is refused where that loop passes, the loop's figures against an independent closed loop,
the limits it refuses, and ``export --config``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sim.metrics import ideal_closed_loop
from sim.models import LTIModel
from sim.references import SineReference
from sim.scenario import Scenario

from adrc_design import LADRCDesign
from adrc_design.case import Case
from adrc_design.cli import main
from adrc_design.export.fixed import FixedPointController, fixed_point_plan
from adrc_design.export.precision import Float32Controller, check_precision
from adrc_design.paper import paper_case
from adrc_design.studies.wordlength import CaseLoop, amplifier_limits, wordlength_study

STAGE = __import__("pathlib").Path(__file__).resolve().parents[1] / "examples" / "your-stage"

#: order 1 on its own model b/s (b = b0), a slow sine tracked to 0.004 % of the ideal loop and
#: an input disturbance step: wo h = 1.5 keeps the double pole easy to hold (18 bits), and the
#: small nominal figure makes the arithmetic's rounding count
SMALL = LADRCDesign(order=1, b0=1.0, wo=1500.0, wc=500.0, h=1e-3)
SMALL_SCENARIO = Scenario(h=1e-3, duration=2.0,
                          reference=SineReference(amplitude=1.0, frequency=0.25, ramp=0.2),
                          input_disturbance=((1.0, 100.0),), disturbance_window=0.2)


@pytest.fixture(scope="module")
def small_loop():
    case = Case(design=SMALL, scenario=SMALL_SCENARIO, model=LTIModel.ideal(1.0, 1), name="slow")
    return CaseLoop(case)


def _independent_figures(ctl, loop):
    """The case's loop written out: y(k) read, u(k) = ctl.step(r, y), the exact ZOH of b/s
    (b = 1) driven by u + d_in; figures max |y_ideal - y| in % of the amplitude per window."""
    sc = SMALL_SCENARIO
    r, d = sc.reference_samples(), sc.input_disturbance_signal()
    y_id = ideal_closed_loop(r, SMALL.wc, SMALL.h, 1, "foh")
    x, ys = 0.0, []
    for k in range(sc.n_steps):
        ys.append(x)
        x += SMALL.h * (ctl.step(float(r[k]), x) + d[k])
    e = np.abs(y_id - np.array(ys))
    masks = sc.window_masks()
    return {w: 100.0 * float(np.max(e[masks[w]])) / sc.error_scale for w in loop.windows}


def test_the_double_loop_is_the_independent_loop(small_loop):
    got = _independent_figures(SMALL.runtime(), small_loop)
    assert small_loop.windows == ("nominal", "disturbance", "max")  # no noise window
    for w, v in got.items():
        assert small_loop.double_errors[w] == pytest.approx(v, rel=1e-9)
    assert small_loop.run(SMALL.runtime()) == {w: small_loop.double_errors[w] for w in got}


def test_a_case_needing_more_bits_than_its_own_model_loop_is_refused(small_loop):
    """At 18 bits the poles hold (0.63 % < 1 %) and the b0/s loop's figures equal double's
    (its persistent disturbance keeps double's error high), but on the case the nominal error
    grows 3x: refused, naming 20 bits. The refusal is real: the bit-exact 18-bit controller in
    the independent loop has 2.9x double's nominal error too."""
    ranges = small_loop.ranges()
    plan = fixed_point_plan(SMALL, 18, ranges, u_min=small_loop.u_min, u_max=small_loop.u_max)
    own = check_precision(SMALL, "fixed", plan=plan)
    assert own.adequate and "b0/s^1" in own.loop
    case = check_precision(SMALL, "fixed", plan=plan, loop=small_loop)
    assert case.pole_deviation == own.pole_deviation <= 0.01
    assert not case.adequate and case.failed == (f"error figures {case.error_ratio:.3g}x > 2x "
                                                 "double's",)
    assert case.smallest_adequate == ("fixed", 20) and "'slow'" in case.loop
    true = _independent_figures(FixedPointController(plan), small_loop)
    assert true["nominal"] / small_loop.double_errors["nominal"] > 2.0
    # the loop's figure (compiled loop + the rounding's bound) is close to the bit-exact loop's
    assert case.errors["nominal"] == pytest.approx(true["nominal"], rel=0.1)


def test_float_figures_on_the_case_match_the_bit_exact_float_loop(small_loop):
    got = small_loop.run(Float32Controller(SMALL))
    true = _independent_figures(Float32Controller(SMALL), small_loop)
    for w in small_loop.windows:
        assert got[w] == pytest.approx(true[w], rel=0.01)
    assert got["nominal"] != small_loop.double_errors["nominal"]  # float's rounding is counted


def test_the_loop_refuses_other_controllers_and_designs(small_loop):
    with pytest.raises(TypeError, match="controller must be"):
        small_loop.run(object())
    with pytest.raises(ValueError, match="another design"):
        small_loop.run(SMALL.replace(wo=1400.0).runtime())


def test_limits_that_clip_otherwise_than_the_amplifier_are_refused():
    """The paper's loop reaches u = -1.006 at 20.2 us (the disturbance step): the amplifier
    applies -1, a controller without limits would feed its observer -1.006."""
    case = paper_case()
    assert amplifier_limits(case.model) == (-1.0, 1.0)
    with pytest.raises(ValueError, match=r"u_limits None, None .* amplifier .* t = 2\.02"):
        CaseLoop(case, u_limits=(None, None))
    loop = CaseLoop(case, u_limits=(-1.0, 2.0))  # never reached above: acts as the amplifier's
    assert (loop.u_min, loop.u_max) == (-1.0, 2.0)
    with pytest.raises(ValueError, match="no time-domain model"):
        CaseLoop(case.replace(model=None))


@pytest.mark.slow
def test_the_paper_case_loop_gives_the_wordlength_verdict():
    """README: the word-length study's min_word_bits is 29 for the paper's design; the export's
    check on the paper case's loop names the same word from 16 bits."""
    case = paper_case()
    study = wordlength_study(case)
    assert study.min_word_bits == 29
    loop = CaseLoop(case)
    plan = fixed_point_plan(case.design, 16, loop.ranges(), u_min=-1.0, u_max=1.0)
    rg = plan.ranges
    assert (rg.position, rg.states, rg.u) == (study.ranges.position, study.ranges.states,
                                              study.ranges.u)
    found = check_precision(case.design, "fixed", plan=plan, loop=loop)
    assert not found.adequate and found.smallest_adequate == ("fixed", study.min_word_bits)
    rows = {r.word_bits: r for r in study.rows}
    at29 = check_precision(case.design, "fixed", plan=fixed_point_plan(
        case.design, 29, loop.ranges(), u_min=-1.0, u_max=1.0), loop=loop)
    assert at29.adequate and at29.pole_deviation == rows[29].pole_deviation
    assert at29.error_ratio == pytest.approx(rows[29].error_ratio, rel=1e-12)


def _code(argv):
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def test_cli_export_config_checks_on_the_case(tmp_path, capsys):
    """The stage's case: fixed point at 29 bits moves its observer poles 1.46 % (> 1 %); the
    check runs on the stage's loop (its model and raster scan), exit 1 naming 30 bits; the
    output limits default to its amplifier's."""
    out = tmp_path / "o"
    cfg = str(STAGE / "stage.toml")
    assert _code(["export", "--lang", "c", "--config", cfg, "--precision", "fixed",
                  "--word-bits", "29", "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "(--word-bits 30)" in err and not out.exists()
    assert _code(["export", "--lang", "c", "--config", cfg, "--precision", "fixed",
                  "--word-bits", "30", "--out", str(out), "--quiet", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["case"] == "stage" and d["u_limits"] == [-1.0, 1.0]
    assert d["design"]["wo"] == 7.29278e6 and d["precision_check"]["adequate"]
    assert "the closed loop of the case 'stage'" in d["precision_check"]["loop"]
    assert "the closed loop of the case 'stage'" in (out / "adrc.h").read_text()


def test_cli_export_config_options_replace_the_case_design(tmp_path, capsys):
    cfg = str(STAGE / "stage.toml")
    assert _code(["export", "--lang", "c", "--config", cfg, "--wo", "6e6", "--out",
                  str(tmp_path / "o"), "--quiet", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["design"]["wo"] == 6e6 and d["design"]["wc"] == 2e6  # wo/3, the rule
    assert d["design"]["b0"] == 6.73513e9 and d["design"]["h"] == 2e-8
    # a sample time the stage's scenario (1 ms) cannot be cut into
    assert _code(["export", "--lang", "c", "--config", cfg, "--h", "3e-8", "--out",
                  str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--h" in err


def test_cli_export_paper_design_is_checked_on_the_paper_case(tmp_path, capsys):
    """The paper's numbers: its case (limits +-1 by default); other numbers: the b0/s^n loop."""
    assert _code(["export", "--lang", "c", "--h", "1e-8", "--precision", "fixed", "--out",
                  str(tmp_path / "a"), "--quiet", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["case"] == "paper" and d["u_limits"] == [-1.0, 1.0]
    assert "the closed loop of the case 'paper'" in d["precision_check"]["loop"]
    assert _code(["export", "--lang", "c", "--h", "1e-8", "--wo", "1.2e7", "--precision",
                  "float", "--accept-precision-loss", "--out", str(tmp_path / "b"), "--quiet",
                  "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["case"] is None and d["u_limits"] == [None, None]
    assert "b0/s^2" in d["precision_check"]["loop"]


@pytest.mark.parametrize("argv, option", [
    (["--h", "1e-8", "--precision", "fixed", "--u-min", "-2", "--u-max", "2"], "--u-min, --u-max"),
    (["--config", "nonexistent.toml"], "nonexistent.toml"),
    (["--config", str(STAGE / "stage.toml"), "--u-min", "5"], "--u-min/--u-max"),
])
def test_cli_export_case_refusals_name_the_option(tmp_path, capsys, argv, option):
    code = _code(["export", "--lang", "c", *argv, "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and option in err, err
    assert not (tmp_path / "o").exists()


def test_cli_wordlength_config_runs_the_case(tmp_path, capsys):
    assert _code(["wordlength", "--config", str(STAGE / "stage.toml"), "--duration", "1e-4",
                  "--word-bits-min", "30", "--word-bits-max", "32", "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["case"] == "stage" and d["design"]["h"] == 2e-8 and d["scenario"]["n_steps"] == 5000
    assert d["u_limits"] == [-1.0, 1.0] and "case" in d["ranges"]["source"]
    assert math.isfinite(d["rows"][0]["pole_deviation"])


def test_cli_case_too_long_for_the_check_is_refused_before_any_work(tmp_path, capsys):
    cfg = tmp_path / "long.toml"
    cfg.write_text("[scenario]\nduration = 0.1\n")  # 10 million samples of 10 ns
    for argv in (["export", "--lang", "c", "--config", str(cfg), "--precision", "fixed",
                  "--out", str(tmp_path / "o")],
                 ["wordlength", "--config", str(cfg)]):
        assert _code(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "10000000 samples" in err, err


SLOW_TOML = """
[design]
order = 1
b0 = 1.0
wo = 1500.0
wc = 500.0
h = 1e-3

[plant]
kind = "ideal"

[scenario]
kind = "sine"
amplitude = 1.0
frequency = 0.25
ramp = 0.2
duration = 2.0
input_disturbance = [[1.0, 100.0]]
disturbance_window = 0.2
noise_amplitude = 0.0
robustness = false
"""


def test_cli_export_refuses_on_the_case_what_the_numbers_alone_pass(tmp_path, capsys, small_loop):
    """The case above as a file: export --config refuses 18 bits (exit 1, naming 20) and
    wordlength --config agrees on 20; the same numbers and ranges without the case pass on
    b0/s."""
    cfg = tmp_path / "slow.toml"
    cfg.write_text(SLOW_TOML)
    assert _code(["export", "--lang", "c", "--config", str(cfg), "--precision", "fixed",
                  "--word-bits", "18", "--out", str(tmp_path / "a"), "--quiet"]) == 1
    err = capsys.readouterr().err.strip()
    assert "(--word-bits 20)" in err and "error figures 3.03x > 2x" in err
    rg = small_loop.ranges()
    ranges = ",".join(repr(v) for v in (rg.position, *rg.states, rg.u))
    assert _code(["export", "--lang", "c", "--order", "1", "--b0", "1", "--wo", "1500", "--wc",
                  "500", "--h", "1e-3", "--precision", "fixed", "--word-bits", "18", "--ranges",
                  ranges, "--out", str(tmp_path / "b"), "--quiet", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["case"] is None and d["precision_check"]["adequate"]
    assert _code(["wordlength", "--config", str(cfg), "--word-bits-min", "16", "--word-bits-max",
                  "24", "--json", "--quiet"]) == 0
    assert json.loads(capsys.readouterr().out)["min_word_bits"] == 20


def test_a_case_without_a_model_has_no_study_and_says_why(tmp_path, capsys):
    """A tf plant of 9 states has no time-domain model: the report's section says why, the
    verbs refuse (exit 2) naming --config; double needs no loop and exports."""
    from adrc_design.config import parse_config
    from adrc_design.report import build_report

    table = {"plant": {"kind": "tf", "num": [1.0], "den": [1.0] * 10}}
    res = build_report(parse_config(table), tmp_path / "r", sections=["wordlength"], quiet=True)
    s = json.loads(res.summary_json.read_text())["wordlength"]
    assert "9 states" in s["skipped"] and "No word-length study" in res.index_html.read_text()
    cfg = tmp_path / "tf9.toml"
    cfg.write_text('[plant]\nkind = "tf"\nnum = [1.0]\nden = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, '
                   '1.0, 1.0, 1.0]\n')
    for argv in (["wordlength", "--config", str(cfg)],
                 ["export", "--lang", "c", "--config", str(cfg), "--precision", "fixed",
                  "--out", str(tmp_path / "o")]):
        assert _code(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "--config" in err and "9 states" in err, err
    assert _code(["export", "--lang", "c", "--config", str(cfg), "--out", str(tmp_path / "d"),
                  "--quiet"]) == 0
