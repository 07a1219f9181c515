"""The "your stage" path: the example's data and case file (examples/your-stage), the plant and
scenario kinds of the configuration, and the report's frequency section on a measured plant."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from analysis import MeasuredRangeWarning

from adrc_design.config import ConfigError, load_config, parse_config
from adrc_design.identify import identify_forc, identify_frd, identify_step
from adrc_design.measured import load_forc, load_frd, load_step
from adrc_design.report.frequency import design_margins
from sim.models import PiezoModel

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "your-stage"
TOML = EXAMPLE / "stage.toml"

# the example's true stage (make_data.py): b (wp/wz)^2 is the high-frequency gain
TRUE_B_HF = 5e9 * (29.0 / 25.0) ** 2


def test_example_files_identify_the_true_gain():
    frd = identify_frd(load_frd(EXAMPLE / "frd.csv"))
    step = identify_step(load_step(EXAMPLE / "step.csv"))
    forc = identify_forc(load_forc(EXAMPLE / "forc.csv"))
    assert frd.trusted and step.trusted and forc.trusted
    assert frd.order == step.order == 2
    assert abs(frd.b / TRUE_B_HF - 1) < 0.02
    assert abs(step.b / TRUE_B_HF - 1) < 0.05
    # the primary resonance (7 kHz) and the harmonic (25 / 29 kHz) found in the data
    assert np.asarray(frd.resonances_rad_s) / (2 * math.pi) == pytest.approx([7e3, 29e3], rel=0.02)
    assert np.asarray(frd.antiresonances_rad_s) / (2 * math.pi) == pytest.approx([25e3], rel=0.02)


def test_example_case_loads_from_its_files_only():
    cfg = load_config(TOML)
    assert cfg.plant.kind == "frd"
    p = cfg.plant.params
    assert Path(p["file"]) == EXAMPLE / "frd.csv" and p["rows"] == 500
    assert p["identification"]["trusted"] is True
    assert cfg.design.b0 == pytest.approx(p["identification"]["b"], rel=1e-5)
    act, hyst = cfg.plant.actuator(), cfg.plant.hysteresis()
    assert act.u_max == 1.0 and act.elastic_harmonic and hyst.n == 30
    assert cfg.plant.params["simulation"]["hysteresis"]["forc_file"] == str(EXAMPLE / "forc.csv")
    sc = cfg.table("scenario")
    assert sc.kind == "triangle" and sc.scenario().n_steps == 50000
    # the designed phase margin holds on the measured plant
    with pytest.warns(MeasuredRangeWarning) as caught:
        m = design_margins(cfg.design, cfg.plant.lti(cfg.design))
    # the undamped resonance between two points, and gains beyond the measured range
    assert any("does not resolve the plant" in str(w.message) for w in caught)
    assert m.source == "measured" and m.closed_loop_stable is True
    assert m.phase_margin_deg == pytest.approx(45.0, abs=0.05)


def test_example_time_domain_pieces_run():
    """The simulate-level pieces of the case: its actuator, identified hysteresis and raster
    scan, in a short run (two turnarounds)."""
    from sim.closed_loop import simulate
    from sim.controllers import DiscreteLADRC
    from sim.metrics import compute_metrics

    cfg = load_config(TOML)
    sc = cfg.table("scenario").scenario().replace(duration=4e-4, input_disturbance=(),
                                                  feedback_noise_windows=())
    d = cfg.design
    r = simulate(DiscreteLADRC.from_design(d), scenario=sc,
                 model=PiezoModel(cfg.plant.actuator(), cfg.plant.hysteresis()), ideal_wc=d.wc)
    m = compute_metrics(r, sc)
    assert np.max(np.abs(r.y)) == pytest.approx(0.5, rel=0.02)
    assert m.errors_vs_ideal.nominal < 0.05  # % of the amplitude, away from the turnarounds


@pytest.mark.slow
def test_make_data_reproduces_the_committed_files(tmp_path):
    shutil.copy(EXAMPLE / "make_data.py", tmp_path / "make_data.py")
    run = subprocess.run([sys.executable, str(tmp_path / "make_data.py")], capture_output=True,
                         text=True, timeout=300, env={"MPLBACKEND": "Agg", "PATH": ""},
                         cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    for name in ("frd.csv", "step.csv", "forc.csv", "stage.toml"):
        assert (tmp_path / name).read_text() == (EXAMPLE / name).read_text(), name


@pytest.mark.slow
def test_report_frequency_section_on_the_example(tmp_path):
    """The frequency section on the example's files (built on its own: conftest.build_section;
    writing figures is tested on the paper report)."""
    from conftest import build_section

    section, s = build_section(load_config(TOML), "frequency", tmp_path / "r")
    assert s["plant_data"]["rows"] == 500
    assert s["plant_data"]["frequency_range_rad_s"][0] == pytest.approx(2 * math.pi * 100)
    assert s["margins"]["source"] == "measured"
    assert s["margins"]["phase_margin_deg"] == pytest.approx(45.0, abs=0.05)
    html = section.html
    assert "Where the plant comes from" in html and "frd.csv" in html and "500 measured" in html
    assert "measured-bode" in [f.name for f in section.figures]


# --------------------------------------------------------------------- the configuration
def _toml(tmp_path, text, name="case.toml"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_frd_plant_paths_resolve_against_the_toml_folder(tmp_path, monkeypatch):
    sub = tmp_path / "case"
    sub.mkdir()
    shutil.copy(EXAMPLE / "frd.csv", sub / "data.csv")
    cfg = load_config(_toml(sub, '[plant]\nkind = "frd"\nfile = "data.csv"\n'))
    assert cfg.plant.params["file"] == str(sub / "data.csv")
    monkeypatch.chdir(tmp_path)  # without a file, relative to the working directory
    cfg2 = parse_config({"plant": {"kind": "frd", "file": "case/data.csv"}})
    assert cfg2.plant.params["rows"] == 500


@pytest.mark.parametrize("plant, match", [
    ({"kind": "frd"}, r"missing key 'plant\.file'"),
    ({"kind": "frd", "file": "nope.csv"}, r"plant\.file: no such file"),
    ({"kind": "frd", "file": "bad.csv"}, r"plant\.file: .*bad\.csv, line 3, column 'im': not a number"),
    ({"kind": "frd", "file": "frd.csv", "unstable_plant_poles": -1},
     r"plant\.unstable_plant_poles must be >= 0"),
    ({"kind": "frd", "file": "frd.csv", "band": [2.0, 1.0]}, r"plant\.band must be \[lo, hi\]"),
    ({"kind": "frd", "file": "frd.csv", "simulation": {"wn": -1.0}},
     r"plant\.simulation\.wn must be > 0"),
    ({"kind": "piezo", "u_max": 0}, r"plant\.u_max must be > 0"),
    ({"kind": "piezo", "hysteresis": {"density": "lorentz"}}, r"plant\.hysteresis\.density"),
    ({"kind": "piezo", "hysteresis": {"r_width": -1.0}}, r"\[plant\.hysteresis\]: r_width"),
    ({"kind": "piezo", "hysteresis": {"forc_file": "forc.csv", "n": 3}},
     r"unknown key 'plant\.hysteresis\.n'"),
    ({"kind": "piezo", "hysteresis": {"density": "none", "n": 3}}, "takes no other keys"),
])
def test_plant_config_errors(tmp_path, plant, match):
    shutil.copy(EXAMPLE / "frd.csv", tmp_path / "frd.csv")
    shutil.copy(EXAMPLE / "forc.csv", tmp_path / "forc.csv")
    (tmp_path / "bad.csv").write_text("omega_rad_s,re,im\n1,1,0\n2,1,x\n3,1,0\n4,1,0\n")
    with pytest.raises(ConfigError, match=match):
        parse_config({"plant": plant}, base_dir=tmp_path)


def test_piezo_plant_fully_configurable(tmp_path):
    from sim.hysteresis import PreisachModel

    shutil.copy(EXAMPLE / "forc.csv", tmp_path / "forc.csv")
    c = parse_config({"plant": {"kind": "piezo", "b": 5e9, "wn": 4e4, "u_max": 2.5,
                                "elastic_harmonic": False,
                                "hysteresis": {"r_width": 0.2, "s_center": 0.1, "n": 40}}})
    act = c.plant.actuator()
    assert (act.b, act.wn, act.u_max, act.elastic_harmonic) == (5e9, 4e4, 2.5, False)
    ref = PreisachModel.gaussian(n=40, r_width=0.2, s_center=0.1, r_center=0.0,
                                 s_width=c.plant.params["hysteresis"]["s_width"],
                                 saturation=c.plant.params["hysteresis"]["saturation"])
    np.testing.assert_array_equal(c.plant.hysteresis().weights, ref.weights)
    none = parse_config({"plant": {"kind": "piezo", "u_max": math.inf,
                                   "hysteresis": {"density": "none"}}})
    assert none.plant.hysteresis() is None and none.plant.actuator().u_max == math.inf
    forc = parse_config({"plant": {"kind": "piezo", "hysteresis": {"forc_file": "forc.csv"}}},
                        base_dir=tmp_path)
    assert forc.plant.hysteresis().n == 30 and forc.plant.extras["forc"].trusted
    # an untrusted identification is refused, with its reasons
    rows = (tmp_path / "forc.csv").read_text().splitlines()
    noisy = [rows[0], rows[1]] + [
        f"{r.split(',')[0]},{r.split(',')[1]},{float(r.split(',')[2]) + (0.3 if i % 2 else -0.3)}"
        for i, r in enumerate(rows[2:])]
    (tmp_path / "noisy.csv").write_text("\n".join(noisy) + "\n")
    with pytest.raises(ConfigError, match="cannot be trusted: the identified model misses"):
        parse_config({"plant": {"kind": "piezo", "hysteresis": {"forc_file": "noisy.csv"}}},
                     base_dir=tmp_path)


@pytest.mark.parametrize("table, check", [
    ({"kind": "sine", "amplitude": 0.3, "frequency": 1e4, "ramp": 1e-4, "stop": 4e-4,
      "duration": 5e-4}, lambda s: s.tracking_end == 4e-4 and s.reference.ramp == 1e-4),
    ({"kind": "triangle", "amplitude": 0.5, "frequency": 2e3, "rounding": 0.2,
      "duration": 5e-4}, lambda s: s.boundaries[:2] == (0.0, 1.25e-4)),
    ({"kind": "steps", "times": [0.0, 2e-4], "levels": [0.2, -0.1], "rise_time": 5e-5,
      "duration": 5e-4}, lambda s: s.amplitude == 0.2 and s.reference_samples()[-1] == -0.1),
    ({"kind": "multisine", "frequencies": [1e3, 3e3], "amplitudes": [0.1, 0.05],
      "duration": 5e-4}, lambda s: s.amplitude == pytest.approx(0.15)),
    ({"kind": "chirp", "amplitude": 0.2, "f0": 1e2, "f1": 1e4, "sweep_time": 4e-4,
      "method": "logarithmic", "duration": 5e-4}, lambda s: s.tracking_end == 4e-4),
    ({"kind": "paper", "amplitude": 0.5, "duration": 1e-4},
     lambda s: s.amplitude == 0.5 and s.input_disturbance[0] == (20e-6, 0.5)),
])
def test_scenario_kinds(table, check):
    c = parse_config({"design": {"h": 1e-7}, "scenario": table})
    sc = c.table("scenario")
    s = sc.scenario()
    assert sc.kind == table["kind"] and check(s)
    if table["kind"] != "paper":  # the generic kinds have no events unless configured
        assert s.input_disturbance == () and s.noise_amplitude == 0.0
    json.dumps(sc.to_dict())


def test_scenario_events_windows_and_file(tmp_path):
    t = np.arange(0, 200) * 1e-6
    r = 0.4 * np.sin(2 * np.pi * 5e3 * t)
    d_in = np.where(np.arange(200) >= 100, 0.1, 0.0)  # from the sample at 100 us on
    (tmp_path / "ref.csv").write_text("t,r,d_in\n" + "\n".join(
        f"{a:.9g},{b:.9g},{c:.9g}" for a, b, c in zip(t, r, d_in)))
    c = parse_config({"design": {"h": 1e-7}, "scenario": {
        "kind": "file", "file": "ref.csv", "boundary_guard": 1e-5, "disturbance_window": 2e-5,
        "feedback_noise_windows": [[1.5e-4, 1.8e-4]], "noise_amplitude": 1e-6,
        "error_scale": 0.5}}, base_dir=tmp_path)
    sc = c.table("scenario")
    s = sc.scenario()
    assert s.duration == pytest.approx(2e-4) and s.n_steps == 2000
    assert s.input_disturbance == ((pytest.approx(1e-4), 0.1),)
    w = s.windows()
    assert w["disturbance"] == ((pytest.approx(1e-4), pytest.approx(1.2e-4)),)
    assert w["noise"] == ((1.5e-4, 1.8e-4),) and s.error_scale == 0.5
    np.testing.assert_allclose(s.reference_samples()[::10], r, atol=1e-12)
    with pytest.raises(ConfigError, match="has a d_in column already"):
        parse_config({"design": {"h": 1e-7}, "scenario": {
            "kind": "file", "file": "ref.csv", "input_disturbance": [[0.0, 0.1]]}},
            base_dir=tmp_path)


@pytest.mark.parametrize("table, match", [
    ({"kind": "sine", "amplitude": 0.3, "frequency": 1e4}, r"missing key 'scenario\.duration'"),
    ({"kind": "sine", "frequency": 1e4, "duration": 1e-4}, r"missing key 'scenario\.amplitude'"),
    ({"kind": "sine", "amplitude": 0.3, "frequency": -1.0, "duration": 1e-4},
     r"\[scenario\] kind = \"sine\": frequency must be finite and > 0"),
    ({"kind": "triangle", "amplitude": 0.3, "frequency": 1e3, "times": [0.0],
      "duration": 1e-4}, r"unknown key 'scenario\.times'"),
    ({"kind": "steps", "times": [0.0], "levels": [1.0], "duration": 1e-4,
      "input_disturbance": [[1e-5]]}, r"scenario\.input_disturbance\[0\] must be a pair"),
    ({"kind": "steps", "times": [0.0], "levels": [1.0], "duration": 1e-4,
      "feedback_noise_windows": [[2e-5, 1e-5]]}, r"start < end"),
    ({"kind": "file", "file": "nope.csv"}, r"scenario\.file: no such file"),
    ({"kind": "orbit"}, r"scenario\.kind must be one of"),
])
def test_scenario_errors(tmp_path, table, match):
    with pytest.raises(ConfigError, match=match):
        parse_config({"design": {"h": 1e-7}, "scenario": table}, base_dir=tmp_path)
