"""Design to a specification (adrc_design.specdesign) and the verbs design / margins on a
measured plant: targets met on the measured data are checked on the true transfer function, and
against loop responses computed here with python-control."""

from __future__ import annotations

import json
import math
import re
import warnings

import control
import numpy as np
import pytest

from adrc_design import LADRCDesign
from adrc_design.cli import main
from adrc_design.identify import identify_frd
from adrc_design.measured import MeasuredFRD
from adrc_design.specdesign import (
    SpecificationNotMetError,
    design_to_spec,
    high_frequency_gain,
    plant_margins,
)
from sim.actuator import PiezoParameters, linearize_ss

STAGE = PiezoParameters(b=5e9, wn=2 * math.pi * 7e3, harmonic_zero=2 * math.pi * 25e3,
                        harmonic_zero_damping=0.02, harmonic_pole=2 * math.pi * 29e3,
                        harmonic_pole_damping=0.015, elastic_harmonic=True)


@pytest.fixture(scope="module")
def true_plant():
    return linearize_ss(STAGE)


@pytest.fixture(scope="module")
def measured(true_plant):
    """The stage's response, 100 Hz to 2 MHz, 500 points, 1 % complex noise."""
    w = 2 * np.pi * np.geomspace(100.0, 2e6, 500)
    P = np.asarray(true_plant.frequency_response(w).complex).ravel()
    g = np.random.default_rng(7)
    P = P * (1 + 0.01 * (g.standard_normal(w.size) + 1j * g.standard_normal(w.size)) / math.sqrt(2))
    return MeasuredFRD(omega=w, response=P)


@pytest.fixture(scope="module")
def frd_csv(measured, tmp_path_factory):
    p = tmp_path_factory.mktemp("frd") / "frd.csv"
    with p.open("w") as fh:
        fh.write("omega_rad_s,re,im\n")
        for w, z in zip(measured.omega, measured.response):
            fh.write(f"{w:.17g},{z.real:.17g},{z.imag:.17g}\n")
    return p


def _loop_cs(design, plant, w):
    """|C S| and |L| on a grid from python-control's frequency responses (independent of
    analysis): C_y = -(y -> u channel) of the controller (r, y) -> u."""
    C = design.controller_ss()
    cy = -np.asarray(C.frequency_response(w).complex)[0, 1, :]
    p = np.asarray(plant.frequency_response(w).complex).ravel()
    L = cy * p
    return np.abs(cy / (1 + L)), np.abs(L)


def test_phase_margin_45_on_measured_holds_on_the_true_plant(measured, true_plant):
    b0 = identify_frd(measured).require_trusted().b
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = design_to_spec(measured, b0=b0, target="phase_margin", value=45.0, wc=1e6,
                             scan_points=16)
    assert res.free == "wo" and res.achieved == pytest.approx(45.0, abs=0.05)
    true = plant_margins(res.design, true_plant)
    assert true.closed_loop_stable is True
    assert abs(true.phase_margin_deg - 45.0) <= 1.0
    d = res.to_dict()
    for key in ("order", "b0", "wo", "wc", "phase_margin_deg", "ms", "gain_margins"):
        assert key in d


def test_default_k3_cannot_reach_45_deg_and_says_where(measured):
    b0 = identify_frd(measured).b
    with pytest.raises(SpecificationNotMetError, match="best achievable") as exc:
        design_to_spec(measured, b0=b0, target="phase_margin", value=45.0, scan_points=10)
    e = exc.value
    assert e.best_value is not None and e.best_value < 45.0 and e.best_at > 0
    assert e.best.design.wo == pytest.approx(3 * e.best.design.wc)
    # the best value is the scan's value closest to the target
    vals = [v for v in e.best.scan["value"] if v is not None]
    assert e.best_value == max(vals)
    assert "\n" not in str(e)


def test_noise_gain_target_matches_an_independent_response():
    plant = control.tf([1e8], [1, 20.0, 0])  # b = 1e8, order 2
    res = design_to_spec(plant, b0=1e8, target="noise_gain", value=2000.0, scan_points=16)
    w = np.geomspace(1e2, 1e7, 40000)
    cs, _ = _loop_cs(res.design, plant, w)
    assert cs.max() == pytest.approx(2000.0, rel=2e-3)
    assert res.design.wo == pytest.approx(3 * res.design.wc)


def test_crossover_and_ms_targets():
    plant = control.tf([1e8], [1, 20.0, 0])
    res = design_to_spec(plant, b0=1e8, target="crossover", value=5e4, scan_points=12)
    w = np.geomspace(1e2, 1e7, 20001)
    _, L = _loop_cs(res.design, plant, np.array([5e4]))
    assert L[0] == pytest.approx(1.0, rel=1e-3)
    ms = design_to_spec(plant, b0=1e8, target="ms", value=1.6, wc=2e4, scan_points=12)
    assert ms.free == "wo" and ms.design.wc == 2e4
    cy = -np.asarray(ms.design.controller_ss().frequency_response(w).complex)[0, 1, :]
    S = 1 / (1 + cy * np.asarray(plant.frequency_response(w).complex).ravel())
    assert np.abs(S).max() == pytest.approx(1.6, rel=2e-3)


def test_bad_input():
    plant = control.tf([1.0], [1, 0, 0])
    with pytest.raises(ValueError, match="target must be one of"):
        design_to_spec(plant, b0=1.0, target="bandwidth", value=1.0)
    with pytest.raises(ValueError, match="Ms"):
        design_to_spec(plant, b0=1.0, target="ms", value=0.9)
    with pytest.raises(ValueError, match="at most one of k, wo, wc"):
        design_to_spec(plant, b0=1.0, target="ms", value=1.5, k=3, wc=1.0)
    with pytest.raises(ValueError, match="search range"):
        design_to_spec(plant, b0=1.0, target="ms", value=1.5, search_range=(2.0, 1.0))


def test_high_frequency_gain():
    assert high_frequency_gain(control.tf([3.0, 1.0], [2.0, 1.0, 5.0, 7.0]), 2) == pytest.approx(1.5)
    assert high_frequency_gain(linearize_ss(STAGE), 2) == pytest.approx(
        STAGE.b * (STAGE.harmonic_pole / STAGE.harmonic_zero) ** 2, rel=1e-9)
    with pytest.raises(ValueError, match="relative degree is 2, not the order 3"):
        high_frequency_gain(control.tf([1.0], [1.0, 0, 0]), 3)


def _run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_design_phase_margin_on_frd(capsys, frd_csv, true_plant):
    code, out, err = _run(capsys, "design", "--plant-frd", str(frd_csv), "--phase-margin", "45",
                          "--wc", "1e6", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["met"] is True and d["b0_source"] == "identified from the frequency response"
    for key in ("order", "b0", "wo", "wc", "closed_loop_stable", "phase_margin_deg",
                "frequency_range_rad_s", "notes", "design", "plant"):
        assert key in d
    design = LADRCDesign(order=d["order"], b0=d["b0"], wo=d["wo"], wc=d["wc"])
    assert abs(plant_margins(design, true_plant).phase_margin_deg - 45.0) <= 1.0


def test_cli_design_failure_is_one_line_exit_1(capsys, frd_csv):
    code, out, err = _run(capsys, "design", "--plant-frd", str(frd_csv), "--phase-margin", "45",
                          "--range", "3e5", "2e6")
    assert code == 1
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and "best achievable" in lines[0] and "wc =" in lines[0]


def test_cli_design_tf_b0_from_the_model(capsys):
    code, out, err = _run(capsys, "design", "--plant-tf", "1e8", "1,20,0", "--noise-gain",
                          "2000", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["b0"] == pytest.approx(1e8) and d["b0_source"].startswith("high-frequency gain")
    assert d["noise_gain_peak"] == pytest.approx(2000.0, rel=1e-3)


@pytest.mark.parametrize("argv, match", [
    (["--phase-margin", "nan"], "--phase-margin must be finite"),
    (["--ms", "1.0"], "--ms must be > 1"),
    (["--phase-margin", "200"], r"\(0, 180\)"),
    (["--phase-margin", "45", "--k", "-1"], "--k must be finite and > 0"),
    (["--phase-margin", "45", "--extra-delay", "1"], "needs a discrete design"),
])
def test_cli_design_refuses_bad_options(capsys, argv, match):
    code, out, err = _run(capsys, "design", "--plant-tf", "1", "1,0,0", *argv)
    assert code == 2 and re.search(match, err), err
    assert len([x for x in err.splitlines() if x.strip()]) == 1


def test_cli_margins_on_frd(capsys, frd_csv):
    code, out, err = _run(capsys, "margins", "--plant-frd", str(frd_csv), "--b0", "6.7e9",
                          "--wo", "7e6", "--wc", "1e6", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["source"] == "measured" and d["frequency_points"] == 500
    assert d["stability_method"] == "Nyquist criterion" and d["closed_loop_stable"] is True
    assert d["frequency_range_rad_s"][0] == pytest.approx(2 * math.pi * 100.0)
    assert any("does not resolve" in n for n in d["notes"])  # the undamped resonance
    code, out, err = _run(capsys, "margins", "--unstable-plant-poles", "1")
    assert code == 2 and "applies to a measured plant" in err
    bad = frd_csv.parent / "bad.csv"
    bad.write_text("omega_rad_s,re,im\n1,1,0\n2,1,0\n2,1,0\n3,1,0\n")
    code, out, err = _run(capsys, "margins", "--plant-frd", str(bad))
    assert code == 2 and "line 4, column 'omega_rad_s': duplicate" in err
