"""``adrc-design simulate`` through the dispatcher: JSON fields, paper comparison, drift, files,
bad input (exit 2) and a diverging run (exit 1 with time and signal)."""

import json

import numpy as np
import pytest

from adrc_design.cli import main
from adrc_design.paper import paper_design, paper_scenario
from adrc_design.paper import paper_actuator, paper_hysteresis
from sim.models import PiezoModel

KEYS = ("nominal", "disturbance", "max", "noise")


def _json(capsys, *argv):
    code = main(["simulate", "--json", "--quiet", *argv])
    out = capsys.readouterr()
    return code, (json.loads(out.out) if out.out.strip() else None), out.err


def test_json_default_is_the_paper_run(capsys):
    """Defaults: paper tuning, paper scenario. The numbers equal a direct library run, and the
    paper-comparison ratios are ours / paper for the documented figure pairs."""
    from adrc_design.paper.results import PAPER_VALUES
    from sim.closed_loop import simulate
    from sim.controllers import DiscreteLADRC
    from sim.metrics import compute_metrics

    code, d, _ = _json(capsys)
    assert code == 0
    assert d["controller"] == "ladrc"
    for block in ("errors_vs_ideal_pct", "errors_vs_reference_pct"):
        assert set(d[block]) == set(KEYS)
    for k in ("u_max", "u_rms", "saturated_fraction", "paper_values", "design"):
        assert k in d
    design = paper_design(h=1e-8)
    assert d["design"]["wo"] == pytest.approx(design.wo)
    assert d["design"]["wc"] == pytest.approx(design.wc)
    m = compute_metrics(simulate(DiscreteLADRC.from_design(design), scenario=paper_scenario(),
                                 model=PiezoModel(paper_actuator(), paper_hysteresis())),
                        paper_scenario(), design.wc)
    assert d["errors_vs_ideal_pct"]["nominal"] == pytest.approx(m.errors_vs_ideal.nominal,
                                                                rel=1e-12)
    assert d["u_rms"] == pytest.approx(m.u_rms, rel=1e-12)
    cmp = d["paper_comparison"]
    for k in KEYS:
        assert cmp[k]["ratio"] == pytest.approx(cmp[k]["ours"] / PAPER_VALUES["errors_pct"][k])
    # the bound for the paper tuning, and the paper's |u| statement
    assert d["errors_vs_ideal_pct"]["nominal"] < 0.1
    assert d["u_max"] < PAPER_VALUES["u_max_bound"]
    # the one-sample gap at 50 us, where r moves at its peak slope a w: spike a w h / 0.7
    spike = 100 * 0.7 * 2 * np.pi * 20e3 * 1e-8 / 0.7
    assert d["reference_gap_spike_pct"] == pytest.approx(spike, rel=0.02)


def test_baseline_and_drift(capsys):
    code, nominal, _ = _json(capsys, "--controller", "inverse-pid")
    assert code == 0 and nominal["controller"] == "inverse-pid"
    assert nominal["baseline"]["pole"] == pytest.approx(4e7 / 9)
    code, drifted, _ = _json(capsys, "--controller", "inverse-pid", "--hysteresis-scale", "1.2")
    assert drifted["plant"]["hysteresis_scale"] == 1.2
    # the nominal inverse no longer matches the plant: the error grows
    assert drifted["errors_vs_ideal_pct"]["nominal"] > 2 * nominal["errors_vs_ideal_pct"]["nominal"]
    code, mism, _ = _json(capsys, "--b-mismatch", "-0.3")
    assert mism["plant"]["b_scale"] == pytest.approx(0.7)


def test_text_and_out(tmp_path, capsys):
    out = tmp_path / "sim"
    assert main(["simulate", "--quiet", "--seed", "3", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "vs ideal loop" in text and "gap spike" in text and "ours / paper" in text
    z = np.load(out / "traces.npz")
    for k in ("t", "y", "u", "u_applied", "r", "x", "v", "aux", "y_ideal"):
        assert z[k].shape == (50000,)
    for f in ("fig3_reference.png", "fig4_hysteresis.png", "fig5_error_control.png"):
        assert (out / f).read_bytes()[:4] == b"\x89PNG"
    res = json.loads((out / "result.json").read_text())
    assert res["seed"] == 3
    # the saved traces are those of the reported run
    err = 100 * np.max(np.abs(z["y_ideal"] - z["y"])) / 0.7
    assert err == pytest.approx(res["errors_vs_ideal_pct"]["max"], rel=1e-9)


def test_seed_changes_only_the_noise(capsys):
    _, a, _ = _json(capsys, "--seed", "1")
    _, b, _ = _json(capsys, "--seed", "2")
    _, a2, _ = _json(capsys, "--seed", "1")
    assert a["errors_vs_ideal_pct"] == a2["errors_vs_ideal_pct"]
    assert a["errors_vs_ideal_pct"]["noise"] != b["errors_vs_ideal_pct"]["noise"]
    assert a["errors_vs_ideal_pct"]["disturbance"] == pytest.approx(
        b["errors_vs_ideal_pct"]["disturbance"], rel=1e-9)


def test_diverging_run_exits_1_with_time_and_signal(capsys):
    """b0 = 10 (b/b0 = 1.8e9): the disturbance estimate, cancelled through -z3/b0, drives the
    controller output beyond the 1e9 bound within a microsecond."""
    code, d, err = _json(capsys, "--b0", "10")
    assert code == 1
    line = err.strip().splitlines()
    assert len(line) == 1 and "diverged" in line[0] and "control u" in line[0]
    assert d["diverged"]["signal"] == "control u" and 0 < d["diverged"]["time_s"] < 500e-6
    # the time in the unit that reads best (ns below 1 µs), equal to the JSON's
    t = d["diverged"]["time_s"]
    unit, factor = ("ns", 1e9) if t < 1e-6 else ("us", 1e6)
    assert f"at t = {t * factor:.6g} {unit} (" in line[0]


@pytest.mark.parametrize("argv, match", [
    (["--hysteresis-scale", "0"], "--hysteresis-scale"),
    (["--b-mismatch", "-1"], "--b-mismatch"),
    (["--wo", "-5"], "--wo"),
    (["--b0", "0"], "--b0"),
    (["--seed", "-1"], "--seed"),
    (["--controller", "pi", "--feedforward", "exact"], "--feedforward exact is an LADRC option"),
    (["--td-bandwidth", "1e8"], "--td-bandwidth needs --feedforward td"),
    (["--feedforward", "td", "--td-bandwidth", "-1"], "--td-bandwidth must be finite and > 0"),
    (["--feedforward", "td", "--td-bandwidth", "1e300"], "--td-bandwidth * h must be in"),
    (["--feedforward", "preview", "--lookahead", "0"], "--lookahead must be an integer >= ceil"),
    (["--lookahead", "2"], "--lookahead needs --feedforward preview"),
])
def test_bad_input_exits_2(capsys, argv, match):
    assert main(["simulate", "--quiet", *argv]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1


def test_out_is_a_file(tmp_path, capsys):
    f = tmp_path / "x"
    f.write_text("")
    assert main(["simulate", "--quiet", "--out", str(f)]) == 2
    assert "--out" in capsys.readouterr().err


def test_notes_flag_a_saturated_run_and_the_gap_spike(capsys):
    # b0 of the wrong sign: the amplifier sits at its limit nearly all the time
    assert main(["simulate", "--b0", "-1.78e10", "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["saturated_fraction"] > 0.5
    assert any("saturates" in n for n in d["notes"])
    assert any("gap spike" in n for n in d["notes"])


def test_exit_codes_come_from_one_table(monkeypatch, capsys):
    """The dispatcher maps error classes to exit codes: invalid input 2, a stated failure
    (divergence, numerically unreliable) 1, Ctrl-C 130; anything else is a bug and propagates."""
    import adrc_design.cli as cli
    from adrc_design.cli import gains
    from adrc_design.errors import ConfigError, NumericallyUnreliableError
    from sim.closed_loop import SimulationDivergedError

    cases = [(ConfigError("design.wo must be > 0"), 2), (TypeError("order must be an int"), 2),
             (NumericallyUnreliableError("poles cannot be trusted"), 1),
             (SimulationDivergedError(0, 1e-6, "position y", 1e9, 1e3), 1),
             (KeyboardInterrupt(), 130)]
    for exc, code in cases:
        def boom(args, exc=exc):
            raise exc
        monkeypatch.setattr(gains, "run", boom)
        assert cli.main(["gains"]) == code
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("adrc-design gains: ")
    monkeypatch.setattr(gains, "run", lambda args: 1 / 0)
    with pytest.raises(ZeroDivisionError):
        cli.main(["gains"])


@pytest.mark.parametrize("source", ["exact", "preview"])
def test_feedforward_reaches_the_paper_figure_against_r(capsys, source):
    """--feedforward exact/preview: errors_vs_reference_pct.nominal <= 0.043 (the paper's
    nominal figure), and the comparison with the paper is made against r."""
    code, d, _ = _json(capsys, "--feedforward", source)
    assert code == 0 and d["feedforward"]["source"] == source
    e = d["errors_vs_reference_pct"]
    assert e["nominal"] <= 0.043
    # against r the feedforward loop's error is its compensation error (no designed lag)
    assert e["nominal"] == pytest.approx(d["errors_vs_ideal_pct"]["nominal"], rel=0.05)
    assert d["paper_comparison"]["nominal"]["source"] == "errors_vs_reference_pct.nominal"
    assert d["paper_comparison"]["nominal"]["ours"] == e["nominal"]
    # the max against r is the one-sample gap at 50 us: a w h / 0.7 = 0.126 %
    assert e["max"] == pytest.approx(100 * 2 * np.pi * 20e3 * 1e-8, rel=0.03)
    assert any("one-sample reference gap" in n for n in d["notes"])
    assert d["u_max"] < 4


def test_tracking_differentiator_and_discrete_tuning(capsys):
    _, none, _ = _json(capsys)
    code, td, _ = _json(capsys, "--feedforward", "td")
    assert code == 0 and td["feedforward"]["td_bandwidth"] == pytest.approx(3 * 4e7 / 3)
    factor = none["errors_vs_reference_pct"]["nominal"] / td["errors_vs_reference_pct"]["nominal"]
    assert 50 < factor < 200
    # the exact discrete gains: their ideal loop sees the held reference (ZOH)
    code, disc, _ = _json(capsys, "--controller-tuning", "discrete")
    assert code == 0 and disc["design"]["controller_tuning"] == "discrete"
    assert disc["errors_vs_ideal_pct"]["nominal"] < 0.01
