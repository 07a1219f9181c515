"""Any configured case in the time domain: its own plant simulated, never the paper's.

The reference loop of the first tests is plain Python written here: the plant's zero-order hold
from ``scipy.signal.cont2discrete`` on scipy's realization of the transfer function, the
controller ``LADRCDesign(...).runtime()`` stepped sample by sample, and the project's open-loop
Preisach operator (``PreisachModel.step``) in series; the closed loop under test runs through the
command line (``adrc-design simulate --config FILE --out DIR``) and is read back from the
``traces.npz`` it writes.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.signal import cont2discrete, tf2ss

from adrc_design import LADRCDesign
from adrc_design.cli import main
from adrc_design.config import ConfigError, load_config, parse_config
from sim.hysteresis import PreisachModel

#: a third-order stage: (s + 1000)(s^2 + 3000 s + 9e8) below, a zero at -5e4, b = 2e9
NUM, DEN, H = [2e9, 1e14], [1, 4000, 9.03e8, 9e11], 1e-6
#: the LADRC for it (b0 the high-frequency gain, bandwidths above the resonance at 3e4 rad/s)
DESIGN = dict(order=2, b0=2e9, wo=1.6e5, wc=4e4, h=H)
#: a sine with an input-disturbance step and feedback noise in a window (3000 samples)
SCENARIO = dict(kind="sine", amplitude=0.3, frequency=500.0, duration=3e-3,
                input_disturbance=[[1.5e-3, -0.002]], noise_amplitude=1e-4,
                feedback_noise_windows=[[1e-3, 2e-3]], robustness=False)


def _toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(float(value)) if isinstance(value, float) else repr(value)


def write_case(path, tables: dict):
    """A TOML file of nested tables (``{"plant": {"simulation": {...}}}``)."""
    lines = []

    def emit(name, table):
        scalars = {k: v for k, v in table.items() if not isinstance(v, dict)}
        lines.append(f"[{name}]")
        lines.extend(f"{k} = {_toml(v)}" for k, v in scalars.items())
        lines.append("")
        for k, v in table.items():
            if isinstance(v, dict):
                emit(f"{name}.{k}", v)

    for name, table in tables.items():
        emit(name, table)
    path.write_text("\n".join(lines), encoding="utf-8")
    return path


def independent_loop(num, den, design, sc, *, u_min=None, u_max=None, hysteresis=None,
                     delay=0):
    """The closed loop in plain Python (the chain of sim.models, written out here).

    u_a = the runtime's clipped control, u_d = u_a(k - delay), v = P[u_d + d_in] (or
    u_d + d_in), x(k) = C xi(k) (strictly proper), xi <- Ad xi + Bd v. Returns x, u_a.
    """
    Ad, Bd, Cd, _, _ = cont2discrete(tf2ss(num, den), sc.h, method="zoh")
    sig = sc.signals()
    ctl = design.runtime(u_min=u_min, u_max=u_max)
    if hysteresis is not None:
        state = hysteresis.new_state("demagnetized")
    line = [0.0] * delay
    xi = np.zeros(Ad.shape[0])
    x, ua = np.empty(sc.n_steps), np.empty(sc.n_steps)
    for k in range(sc.n_steps):
        x[k] = float(Cd[0] @ xi)
        ua[k] = ctl.step(sig.r[k] + sig.n_ref[k], x[k] + sig.d_out[k] + sig.n_fb[k])
        line.append(ua[k])
        u_in = line.pop(0) + sig.d_in[k]
        v = hysteresis.step(state, u_in) if hysteresis is not None else u_in
        xi = Ad @ xi + Bd[:, 0] * v
    return x, ua


def _close(a, b, tol=1e-9):
    np.testing.assert_allclose(a, b, rtol=0, atol=tol * max(1.0, float(np.max(np.abs(b)))))


def _simulate_cli(tmp_path, tables, *extra):
    f = write_case(tmp_path / "stage.toml", tables)
    out = tmp_path / "sim"
    assert main(["simulate", "--config", str(f), "--out", str(out), "--quiet", *extra]) == 0
    return f, np.load(out / "traces.npz"), json.loads((out / "result.json").read_text()), out


def test_simulate_config_runs_the_tf_plant_itself(tmp_path, capsys):
    """The tf case through the command line equals the independent loop on that transfer
    function to 1e-9; the printed figures are in % of the case's amplitude, not the paper's."""
    f, z, res, out = _simulate_cli(tmp_path, {"design": DESIGN, "plant": {
        "kind": "tf", "num": NUM, "den": DEN}, "scenario": SCENARIO})
    sc = load_config(f).case.scenario
    x, ua = independent_loop(NUM, DEN, LADRCDesign(**DESIGN), sc)
    _close(z["x"], x)
    _close(z["u_applied"], ua)
    # a loop doing its job on its own plant (the paper's actuator would not track this at all)
    assert np.max(np.abs(z["x"])) > 0.29 and np.max(np.abs(z["r"] - z["y"])) < 0.05
    # the figures: % of the amplitude 0.3, no paper column, no paper figures
    assert res["error_scale"] == 0.3 and not res["case"]["is_paper"]
    assert "paper_values" not in res and "paper_comparison" not in res
    e = z["y_ideal"] - z["y"]
    assert res["errors_vs_ideal_pct"]["max"] == pytest.approx(100 * np.max(np.abs(e)) / 0.3,
                                                              rel=1e-9)
    text = capsys.readouterr().out
    assert "error / 0.3 [%]" in text and "paper" not in text and "LTI plant of 3 states" in text
    # no hysteresis: no hysteresis figure
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "fig3_reference.png",
        "fig5_error_control.png", "result.json", "traces.npz"]


def test_simulate_config_input_preisach_equals_the_operator_in_series(tmp_path):
    """[plant.simulation]: Preisach input hysteresis, one sample of delay, asymmetric limits;
    the loop equals the independent one with PreisachModel.step in series."""
    num = [c / 100 for c in NUM]  # the stage at a gain that uses the hysteresis' range
    sim = {"delay": 1, "u_min": -2.5, "u_max": 2.4,
           "hysteresis": {"n": 30, "u_min": -2.0, "u_max": 2.0, "saturation": 3.0}}
    design = {**DESIGN, "b0": 2e7}
    f, z, res, out = _simulate_cli(tmp_path, {"design": design, "plant": {
        "kind": "tf", "num": num, "den": DEN, "simulation": sim}, "scenario": SCENARIO})
    sc = load_config(f).case.scenario
    hyst = PreisachModel.gaussian(n=30, u_min=-2.0, u_max=2.0, saturation=3.0)
    x, ua = independent_loop(num, DEN, LADRCDesign(**design), sc, u_min=-2.5, u_max=2.4,
                             hysteresis=hyst, delay=1)
    _close(z["x"], x)
    _close(z["u_applied"], ua)
    # every part is exercised: the hysteresis takes many levels and is not the identity, both
    # limits are reached, the delay shifts the hysteresis input by one sample
    assert np.unique(z["v"]).size > 50
    assert np.max(np.abs(z["v"] - z["u_applied"])) > 0.1
    assert z["u_applied"].min() == -2.5 and z["u_applied"].max() == 2.4
    assert res["case"]["hysteresis"] and res["case"]["limits"] == "[-2.5, 2.4]"
    assert "fig4_hysteresis.png" in {p.name for p in out.iterdir()}


def test_simulate_config_refusals(tmp_path, capsys):
    """Each refusal is exit 2 with one line naming the option or what the file must add."""
    shutil_copy_frd(tmp_path)
    tf = write_case(tmp_path / "tf.toml", {"design": DESIGN, "plant": {
        "kind": "tf", "num": NUM, "den": DEN}, "scenario": SCENARIO})
    bad = tmp_path / "bad.toml"
    bad.write_text("[design\nwo = 1\n")
    unknown = write_case(tmp_path / "unknown.toml", {"plant": {
        "kind": "tf", "num": NUM, "den": DEN, "simulation": {"gain": 1.0}}})
    frd = write_case(tmp_path / "frd.toml", {"plant": {"kind": "frd", "file": "frd.csv"},
                                             "scenario": {**SCENARIO, "duration": 1e-4,
                                                          "input_disturbance": []}})
    cases = [
        (["--config", str(frd)], "add [plant.simulation]"),
        (["--config", str(tf), "--hysteresis-scale", "1.2"],
         "--hysteresis-scale: the case's time-domain model has no hysteresis"),
        (["--config", str(tf), "--controller", "inverse-pi"],
         "--controller inverse-pi: the case 'tf' has no such baseline: the model has no "
         "hysteresis to invert"),
        (["--config", str(tmp_path / "nope.toml")], "cannot read config file"),
        (["--config", str(tmp_path)], "cannot read config file"),
        (["--config", str(bad)], "is not valid TOML"),
        (["--config", str(unknown)], "unknown key 'plant.simulation.gain'"),
    ]
    for argv, match in cases:
        code = main(["simulate", "--quiet", *argv])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and match in err[0], (argv, err)


def shutil_copy_frd(tmp_path):
    import shutil
    from pathlib import Path

    shutil.copy(Path(__file__).resolve().parents[1] / "examples" / "your-stage" / "frd.csv",
                tmp_path / "frd.csv")


# ----------------------------------------------------------------------------- configuration
@pytest.mark.parametrize("sim, match", [
    ({"delay": -1}, r"plant\.simulation\.delay must be >= 0"),
    ({"delay": 1.5}, r"plant\.simulation\.delay must be an integer"),
    ({"delay": 2**21}, r"plant\.simulation\.delay must be an integer in \[0, 1048576\]"),
    ({"u_min": 1.0, "u_max": 1.0}, r"plant\.simulation\.u_min must be < plant\.simulation\.u_max"),
    ({"u_max": "1"}, r"plant\.simulation\.u_max must be a number"),
    ({"u_max": math.nan}, r"plant\.simulation\.u_max must be finite"),
    ({"gain": 1.0}, r"unknown key 'plant\.simulation\.gain'"),
    ({"hysteresis": {"operator": "bouc-wen"}}, r"plant\.simulation\.hysteresis\.operator must "
                                               r"be one of 'preisach', 'prandtl-ishlinskii'"),
    ({"hysteresis": {"n": 401}}, r"plant\.simulation\.hysteresis\.n must be at most 400"),
    ({"hysteresis": {"operator": "prandtl-ishlinskii", "radii": [0.0, 0.1], "weights": [1.0]}},
     r"plant\.simulation\.hysteresis\.weights must have one weight per radius"),
    ({"hysteresis": {"operator": "prandtl-ishlinskii", "radii": [0.1, 0.0],
                     "weights": [1.0, 1.0]}}, r"\[plant\.simulation\.hysteresis\]: radii must "
                                              r"be strictly increasing"),
    ({"hysteresis": {"operator": "prandtl-ishlinskii", "radii": [0.0], "weights": [1.0],
                     "a0": 0.0}}, r"plant\.simulation\.hysteresis\.a0 must be > 0"),
    ({"hysteresis": {"operator": "prandtl-ishlinskii", "radii": [0.0], "weights": [1.0],
                     "n": 3}}, r"unknown key 'plant\.simulation\.hysteresis\.n'"),
    ({"model": "identified"}, r"unknown key 'plant\.simulation\.model'"),
])
def test_lti_simulation_keys_are_validated(sim, match):
    with pytest.raises(ConfigError, match=match):
        parse_config({"plant": {"kind": "tf", "num": NUM, "den": DEN, "simulation": sim}})


def test_lti_simulation_builds_the_model():
    import sim.models as models
    from sim.hysteresis import PrandtlIshlinskii

    c = parse_config({"design": DESIGN, "plant": {"kind": "ideal", "simulation": {
        "delay": 3, "u_min": 0.0, "u_max": math.inf, "hysteresis": {
            "operator": "prandtl-ishlinskii", "radii": [0.0, 0.1, 0.2],
            "weights": [0.2, 0.1, 0.1], "a0": 0.5}}}})
    m = c.case.model
    assert isinstance(m, models.LTIModel) and m.order == 2 and m.delay == 3
    assert (m.u_min, m.u_max) == (0.0, math.inf)
    assert isinstance(m.hysteresis, PrandtlIshlinskii) and m.hysteresis.a0 == 0.5
    np.testing.assert_array_equal(m.hysteresis.weights, [0.2, 0.1, 0.1])
    assert c.plant.params["simulation"]["delay"] == 3
    # the ss kind: the same system as its transfer function
    A = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-9e11, -9.03e8, -4000.0]]
    s = parse_config({"design": DESIGN, "plant": {"kind": "ss", "A": A, "B": [[0.0], [0.0], [1.0]],
                                                  "C": [1e14, 2e9, 0.0]}})
    ms = s.case.model
    for w in (1e3, 3e4, 1e6):
        g = complex(ms.C @ np.linalg.solve(1j * w * np.eye(3) - ms.A, ms.B))
        ref = np.polyval(NUM, 1j * w) / np.polyval(DEN, 1j * w)
        assert g == pytest.approx(ref, rel=1e-10)
        assert complex(s.plant.lti(s.design)(1j * w)) == pytest.approx(ref, rel=1e-10)


@pytest.mark.parametrize("plant, match", [
    ({"kind": "ss", "A": [[0.0, 1.0]], "B": [0.0], "C": [1.0]}, r"plant\.A must be square"),
    ({"kind": "ss", "A": [[0.0]], "B": [0.0, 1.0], "C": [1.0]}, r"plant\.B must have 1 entries"),
    ({"kind": "ss", "A": [[0.0]], "B": [1.0], "C": [[1.0], [1.0]]}, r"plant\.C must have 1 "),
    ({"kind": "ss", "A": [[0.0]], "B": [1.0], "C": [0.0]}, r"B and C must not be all zeros"),
    ({"kind": "ss", "A": [[0.0, "x"], [0.0, 0.0]], "B": [0.0, 1.0], "C": [1.0, 0.0]},
     r"plant\.A\[0\]\[1\] must be a finite number"),
    # 65 states: beyond the analysis' budget (limits.MAX_SS_STATES), refused before any work
    ({"kind": "ss", "A": (-np.eye(65)).tolist(), "B": [1.0] * 65, "C": [1.0] * 65},
     r"plant\.A must have at most 64 states .*got 65"),
    ({"kind": "tf", "num": [1.0], "den": [1.0] * 10, "simulation": {}},
     r"plant\.simulation: the plant has 9 states; the time-domain model takes 1 to 8"),
])
def test_plant_kind_errors(plant, match):
    with pytest.raises(ConfigError, match=match):
        parse_config({"plant": plant})


def test_a_plant_beyond_the_model_has_none_and_says_why():
    c = parse_config({"plant": {"kind": "tf", "num": [1.0], "den": [1.0] * 10}})
    assert c.case.model is None and "9 states" in c.case.model_missing
    assert parse_config({"plant": {"kind": "tf", "num": [2.0], "den": [1.0]}}).case.model is None


def test_measured_plant_models(tmp_path):
    """A measured plant's [plant.simulation]: the user's piezo numbers, or the identified
    b/s^n with its modes (the transfer function written out here)."""
    shutil_copy_frd(tmp_path)
    base = {"kind": "frd", "file": "frd.csv"}
    with pytest.raises(ConfigError, match=r"missing keys 'plant\.simulation\.b', "
                                          r"'plant\.simulation\.harmonic_zero'"):
        parse_config({"plant": {**base, "simulation": {"wn": 4e4}}}, base_dir=tmp_path)
    with pytest.raises(ConfigError, match=r"missing keys 'plant\.simulation\.harmonic_zero'"):
        parse_config({"plant": {**base, "simulation": {"b": 5e9, "wn": 4e4}}}, base_dir=tmp_path)
    p = parse_config({"plant": {**base, "simulation": {"b": 5e9, "wn": 4e4,
                                                       "elastic_harmonic": False}}},
                     base_dir=tmp_path)
    act = p.case.model.actuator
    # no number of the paper's actuator: no limit, no hysteresis unless given
    assert (act.b, act.wn, act.u_max, act.elastic_harmonic) == (5e9, 4e4, math.inf, False)
    assert p.case.model.hysteresis is None
    with pytest.raises(ConfigError, match=r"missing key 'plant\.simulation\.damping'"):
        parse_config({"plant": {**base, "simulation": {"model": "identified"}}},
                     base_dir=tmp_path)
    with pytest.raises(ConfigError, match=r"plant\.simulation\.damping must be in \(0, 1\]"):
        parse_config({"plant": {**base, "simulation": {"model": "identified", "damping": 2.0}}},
                     base_dir=tmp_path)
    with pytest.raises(ConfigError, match=r"plant\.simulation\.model must be one of"):
        parse_config({"plant": {**base, "simulation": {"model": "fit"}}}, base_dir=tmp_path)
    c = parse_config({"plant": {**base, "simulation": {"model": "identified", "damping": 0.02,
                                                       "u_min": -1.0, "u_max": 1.0}}},
                     base_dir=tmp_path)
    ident = c.plant.extras["identification"]
    m = c.case.model
    assert m.order == 4 and (m.u_min, m.u_max) == (-1.0, 1.0)
    wr, wa = sorted(ident.resonances_rad_s), sorted(ident.antiresonances_rad_s)
    assert len(wr) == 2 and len(wa) == 1

    def quad(w, s):
        return s * s + 2 * 0.02 * w * s + w * w

    for w in (1e4, wr[0], wa[0], 3e6):
        s = 1j * w
        g = complex(m.C @ np.linalg.solve(s * np.eye(4) - m.A, m.B)) + m.D
        assert g == pytest.approx(ident.b * quad(wa[0], s) / (quad(wr[0], s) * quad(wr[1], s)),
                                  rel=1e-9)
    assert "identified b/s^2" in c.plant.description
    # the case says what its time domain runs on
    assert any("identification's model" in n and "0.02 assumed" in n for n in c.case.notes)


def test_model_sweeps_of_the_scenario():
    tf = {"kind": "tf", "num": NUM, "den": DEN}
    with pytest.raises(ConfigError, match=r"scenario\.delays: the plant's time-domain model has "
                                          r"no input delay"):
        parse_config({"scenario": {"delays": [1]}})
    with pytest.raises(ConfigError, match=r"scenario\.delays must be a list of integers"):
        parse_config({"plant": tf, "scenario": {"delays": [0.5]}})
    with pytest.raises(ConfigError, match=r"scenario\.limit_scales: the plant's time-domain "
                                          r"model has no amplifier limits"):
        parse_config({"plant": tf, "scenario": {"limit_scales": [0.9]}})
    c = parse_config({"plant": {**tf, "simulation": {"u_max": 1.0}},
                      "scenario": {"delays": [0, 2], "limit_scales": [0.5]}})
    sc = c.table("scenario")
    assert sc.delays == (0, 2) and sc.limit_scales == (0.5,)


# ----------------------------------------------------------------------------- what a case has
def _lti_case(sim=None, scenario=None):
    plant = {"kind": "tf", "num": [c / 100 for c in NUM], "den": DEN}
    if sim is not None:
        plant["simulation"] = sim
    return parse_config({"design": {**DESIGN, "b0": 2e7}, "plant": plant,
                         "scenario": {**SCENARIO, "duration": 1e-3,
                                      "input_disturbance": [[5e-4, -0.002]], **(scenario or {})}})


def test_error_budget_switches_off_only_what_the_case_has():
    from adrc_design.paper import paper_case
    from adrc_design.report.timedomain import _budget_runs
    from adrc_design.studies.simulation import model_traits

    def runs(case):
        return _budget_runs(case.design, case.scenario, case.model, model_traits(case.model))

    full = _lti_case({"delay": 2, "u_min": -2.0, "u_max": 2.0,
                      "hysteresis": {"n": 20, "u_min": -2.0, "u_max": 2.0}}).case
    r = runs(full)
    assert list(r) == ["hysteresis off", "input delay off", "amplifier limits off",
                       "input disturbance off", "noise off", "sampled 10x faster (h / 10)"]
    assert r["hysteresis off"][2].hysteresis is None and r["input delay off"][2].delay == 0
    assert math.isinf(r["amplifier limits off"][2].u_max)
    # the events keep their times (the error windows do not move), their levels are zero
    sc = r["input disturbance off"][1]
    assert sc.input_disturbance == ((5e-4, 0.0),) and sc.windows() == full.scenario.windows()
    assert r["noise off"][1].noise_amplitude == 0
    # ten times faster sampling keeps the delay in seconds
    d, sc10, m10 = r["sampled 10x faster (h / 10)"]
    assert d.h == sc10.h == H / 10 and m10.delay == 20
    # a plain transfer function under a plain sine: only the sampling to vary
    bare = _lti_case(scenario={"input_disturbance": [], "feedback_noise_windows": [],
                               "noise_amplitude": 0.0}).case
    assert list(runs(bare)) == ["sampled 10x faster (h / 10)"]
    # the piezo: its spring and elastic harmonic (and its hysteresis), the scenario's sources
    assert list(runs(paper_case())) == [
        "hysteresis off", "spring (and with it the hysteresis force) off", "elastic harmonic off",
        "input disturbance off", "noise off", "sampled 10x faster (h / 10)"]


def test_robustness_grid_follows_the_model():
    """No hysteresis rows without hysteresis; b always; the delay and the limits of an LTI
    model around its own values; each model row is the model changed (a direct run agrees)."""
    from sim.closed_loop import simulate
    from sim.controllers import DiscreteLADRC
    from sim.metrics import compute_metrics

    from adrc_design.report.timedomain import report_sweeps
    from adrc_design.studies.robustness import robustness_study
    from adrc_design.studies.simulation import model_traits

    cfg = _lti_case({"delay": 2, "u_min": -2.0, "u_max": 1.5})
    case = cfg.case
    sweeps, left = report_sweeps(cfg.table("scenario"), model_traits(case.model))
    assert sweeps == {"b_scale": (0.7, 1.3), "delay": (1, 3), "limit_scale": (0.8, 1.2)}
    assert left == ["no hysteresis rows: the model has no hysteresis"]
    study = robustness_study(case, sweeps=sweeps, controllers=("ladrc",))
    assert [p for p, _ in study.sweeps] == ["b_scale", "delay", "limit_scale"]
    assert dict(study.sweeps)["delay"] == (1, 2, 3) and study.nominal["delay"] == 2
    sc = case.scenario
    for model, (p, v) in ((case.model.replace(delay=3), ("delay", 3)),
                          (case.model.replace(u_min=-1.6, u_max=1.2), ("limit_scale", 0.8))):
        direct = compute_metrics(simulate(DiscreteLADRC.from_design(case.design), scenario=sc,
                                          model=model, ideal_wc=DESIGN["wc"]), sc)
        assert study.run("ladrc", p, v).figure("nominal") == pytest.approx(
            direct.errors_vs_ideal.nominal, rel=1e-12)
    # the nominal point of every sweep is the same run
    assert study.degradation("ladrc", "delay", 2) == 1.0
    assert study.run("ladrc", "delay", 2).figure("nominal") == \
        study.run("ladrc", "b_scale", 1.0).figure("nominal")
    # listed delays on a model of no delay, and a piezo's listed limit scales, are honoured
    piezo = parse_config({"scenario": {"limit_scales": [0.9]}})
    sw, _ = report_sweeps(piezo.table("scenario"), model_traits(piezo.case.model))
    assert sw["limit_scale"] == (0.9,) and "delay" not in sw and "hysteresis_scale" in sw


def test_robustness_study_refuses_what_the_case_lacks():
    from adrc_design.studies.robustness import robustness_study

    case = _lti_case().case
    with pytest.raises(ValueError, match="a hysteresis_scale sweep needs a model with hysteresis"):
        robustness_study(case, sweeps={"hysteresis_scale": (1.2,)}, controllers=("ladrc",))
    with pytest.raises(ValueError, match="a delay sweep needs a model with an input delay|"
                                         "limit_scale sweep needs a model with amplifier limits"):
        robustness_study(case, sweeps={"limit_scale": (1.2,)}, controllers=("ladrc",))
    with pytest.raises(ValueError, match="baseline 'inverse-pi' does not exist for this case: "
                                         "the model has no hysteresis to invert"):
        robustness_study(case, sweeps={"b_scale": (1.2,)}, controllers=("ladrc", "inverse-pi"))
    # the default controllers are the study's that the case has
    study = robustness_study(case.replace(scenario=case.scenario.replace(duration=2e-4)),
                             sweeps={"b_scale": (1.2,)})
    assert study.controllers == ("ladrc", "pi")
