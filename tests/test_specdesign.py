"""Design to a specification (adrc_design.specdesign) and the design verb: the validated scan
range, every root, the constraints and the rule that picks one root, the refusals, and the exit
codes. Targets are checked against python-control's own margins and responses (independent of
analysis); the measured-data cases on known transfer functions are in test_specdesign_truth.py.
"""

from __future__ import annotations

import json
import math
import re
import warnings
from pathlib import Path

import control
import numpy as np
import pytest

from adrc_design import LADRCDesign
from adrc_design.cli import main
from adrc_design.errors import InvalidParameterError
from adrc_design.identify import identify_frd
from adrc_design.limits import MAX_WO_H
from adrc_design.measured import MeasuredFRD
from adrc_design.specdesign import (
    CONSTRAINTS,
    DesignConstraints,
    SpecificationNotMetError,
    check_constraints,
    design_to_spec,
    free_bandwidth_range,
    high_frequency_gain,
    plant_margins,
)
from sim.actuator import PiezoParameters, linearize_ss

EXAMPLE_FRD = Path(__file__).resolve().parents[1] / "examples" / "your-stage" / "frd.csv"
STAGE = PiezoParameters(b=5e9, wn=2 * math.pi * 7e3, harmonic_zero=2 * math.pi * 25e3,
                        harmonic_zero_damping=0.02, harmonic_pole=2 * math.pi * 29e3,
                        harmonic_pole_damping=0.015, elastic_harmonic=True)
#: the paper's plant b/s^2 (b = 1.78e10)
B = 1.78e10
PAPER_PLANT = control.tf([B], [1, 0, 0])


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


def _pc_phase_margin(design, plant=PAPER_PLANT):
    """python-control's phase margin of the loop (discretized plant for a discrete design)."""
    P = plant if design.h is None else control.c2d(control.ss(plant), design.h, "zoh")
    L = -control.ss(design.controller_ss()[0, 1]) * control.ss(P)
    with warnings.catch_warnings():
        # python-control's note that it evaluates on a grid ('frd') rather than on polynomials
        warnings.simplefilter("ignore", UserWarning)
        gm, pm, *_ = control.stability_margins(L)
    return pm


# --- the scan range ------------------------------------------------------------------------
@pytest.mark.parametrize("kw, free", [
    (dict(k=3.0, h=1e-8), "wc"), (dict(k=1000.0), "wc"), (dict(wo=4e7, h=1e-8), "wc"),
    (dict(wc=4e6, h=2.5e-8), "wo"), (dict(wc=4e6), "wo"),
])
def test_free_bandwidth_range_is_the_validated_one(kw, free):
    """Both ends give valid designs; a hair beyond either end, LADRCDesign refuses the design
    (the range is exactly the documented one of adrc_design.limits)."""
    lo, hi = free_bandwidth_range(2, B, **kw)

    def make(x):
        if free == "wo":
            return LADRCDesign(order=2, b0=B, wo=x, wc=kw["wc"], h=kw.get("h"))
        wo = kw.get("wo", kw.get("k", 3.0) * x)
        return LADRCDesign(order=2, b0=B, wo=wo, wc=x, h=kw.get("h"))

    make(lo), make(hi)
    for x in (lo / (1 + 1e-6), hi * (1 + 1e-6)):
        with pytest.raises(InvalidParameterError):
            make(x)
    if kw.get("h") is not None and free == "wo":
        assert hi * kw["h"] == pytest.approx(MAX_WO_H, rel=1e-9)


def test_free_bandwidth_range_refusals_name_what_was_given():
    with pytest.raises(InvalidParameterError, match=r"^--k must be in \[0.1, 1000\]"):
        free_bandwidth_range(2, B, k=1e9, names={"k": "--k"})
    with pytest.raises(InvalidParameterError, match=r"^--wo \* --h must be in"):
        free_bandwidth_range(2, B, wo=4e8, h=1e-8, names={"wo": "--wo", "h": "--h"})
    with pytest.raises(InvalidParameterError, match=r"^--wc makes the gain wc\^2"):
        free_bandwidth_range(2, B, wc=1e200, names={"wc": "--wc"})


def test_scan_stays_inside_2_over_h_with_wc_fixed():
    """Once the observer scan ran to pi/h and the design crashed past the validated 2/h."""
    h = 2.5e-8
    res = design_to_spec(PAPER_PLANT, b0=B, target="phase_margin", value=45.0, wc=2e6, h=h,
                         scan_points=10)
    assert max(res.scan["x"]) * h <= MAX_WO_H
    assert res.search_range[1] * h == pytest.approx(MAX_WO_H, rel=1e-9)
    with pytest.raises(ValueError, match=r"^search_range must lie within"):
        design_to_spec(PAPER_PLANT, b0=B, target="phase_margin", value=45.0, wc=2e6, h=h,
                       search_range=(1e6, math.pi / h))


# --- every root, the rule, the constraints -------------------------------------------------
@pytest.fixture(scope="module")
def two_roots():
    """b/s^2 with wc = 4e6 fixed and h = 10 ns: PM = 45 deg at a slow observer (k about 0.15)
    and at a fast one (k about 7.4)."""
    return design_to_spec(PAPER_PLANT, b0=B, target="phase_margin", value=45.0, wc=4e6, h=1e-8)


def test_every_root_is_found_and_the_fastest_is_taken(two_roots):
    res = two_roots
    assert len(res.roots) == 2 and res.free == "wo"
    slow, fast = res.roots
    assert slow < 4e6 < fast
    # the rule: the largest free bandwidth of the roots meeting every constraint
    assert res.design.wo == fast and [c.x for c in res.alternatives] == [slow]
    assert res.alternatives[0].meets
    for x in res.roots:  # each is a root on python-control's margins
        d = LADRCDesign(order=2, b0=B, wo=x, wc=4e6, h=1e-8)
        assert _pc_phase_margin(d) == pytest.approx(45.0, abs=0.05)
    d = res.to_dict()
    assert d["target"]["rule"].startswith("of the roots of the target that meet every")
    (alt,) = d["alternatives"]
    assert alt["wo"] == slow and alt["broken"] == [] and alt["meets_constraints"] is True
    assert alt["margins"]["phase_margin_deg"] == pytest.approx(45.0, abs=0.05)


@pytest.mark.parametrize("cons, broken", [
    (DesignConstraints(max_ms=1.5), "ms"),  # Ms 1.55 (fast) and 1.47 (slow)
    (DesignConstraints(max_noise_gain=1000.0), "noise_gain"),  # 3.6e4 and 249
])
def test_a_constraint_rejects_the_fastest_root(two_roots, cons, broken):
    res = design_to_spec(PAPER_PLANT, b0=B, target="phase_margin", value=45.0, wc=4e6, h=1e-8,
                         constraints=cons)
    slow, fast = two_roots.roots
    assert res.design.wo == pytest.approx(slow, rel=1e-6)
    (alt,) = res.alternatives
    assert alt.x == pytest.approx(fast, rel=1e-6) and alt.broken == (broken,)
    assert not check_constraints(res.margins, cons)


def test_max_wo_h_bounds_the_scan(two_roots):
    """--max-wo-h 0.05 keeps the observer below 5e6 rad/s: only the slow root is left."""
    res = design_to_spec(PAPER_PLANT, b0=B, target="phase_margin", value=45.0, wc=4e6, h=1e-8,
                         constraints=DesignConstraints(max_wo_h=0.05))
    assert max(res.scan["x"]) * 1e-8 <= 0.05 and res.roots == pytest.approx(two_roots.roots[:1])


def test_every_root_breaking_a_constraint_is_not_met():
    """With Ms <= 1.4 neither root holds: exit with the fastest root's broken constraint and
    the best achievable among the designs that meet every constraint."""
    cons = DesignConstraints(max_ms=1.4)
    with pytest.raises(SpecificationNotMetError) as exc:
        design_to_spec(PAPER_PLANT, b0=B, target="phase_margin", value=45.0, wc=4e6, h=1e-8,
                       constraints=cons)
    e = exc.value
    assert len(e.candidates) == 2 and all(c.broken == ("ms",) for c in e.candidates)
    assert e.violations[0].name == "ms" and re.search(r"Ms = 1\.5\d* > 1\.4", str(e))
    assert "best achievable meeting every constraint" in str(e) and "\n" not in str(e)
    # the best achievable is the scanned design nearest to 45 deg that meets every constraint
    feasible = [(abs(v - 45.0), x) for x, v, ok in zip(e.best.scan["x"], e.best.scan["value"],
                                                       e.best.scan["meets"]) if ok]
    near = min(feasible)[0] + 0.05  # ties to the target's tolerance go to the larger wo
    assert e.best_at == max(x for dist, x in feasible if dist <= near)
    assert not check_constraints(e.best.margins, cons)
    assert e.to_dict()["met"] is False and len(e.to_dict()["alternatives"]) == 2


@pytest.mark.parametrize("value, end", [(1e30, 1), (1e-30, 0)])
def test_best_achievable_is_at_the_right_end_of_the_range(value, end):
    """A crossover beyond every design: the best achievable is the nearest end (once it was
    always the low end: all distances to 1e30 round to 1e30)."""
    with pytest.raises(SpecificationNotMetError, match="an end of the range") as exc:
        design_to_spec(PAPER_PLANT, b0=B, target="crossover", value=value, scan_points=8)
    e = exc.value
    assert e.best_at == pytest.approx(e.search_range[end], rel=1e-9)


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


def test_phase_margin_45_on_measured_holds_on_the_true_plant(measured, true_plant):
    b0 = identify_frd(measured).require_trusted().b
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = design_to_spec(measured, b0=b0, target="phase_margin", value=45.0, wc=1e6,
                             scan_points=16)
    assert res.free == "wo" and res.achieved == pytest.approx(45.0, abs=0.05)
    true = plant_margins(res.design, true_plant)
    assert true.closed_loop_stable is True and true.ms <= 2
    lo, hi = res.achieved_range
    assert lo - 0.05 <= true.phase_margin_deg <= hi + 0.05
    assert not check_constraints(true)
    d = res.to_dict()
    for key in ("order", "b0", "wo", "wc", "phase_margin_deg", "ms", "gain_margins",
                "constraints", "alternatives"):
        assert key in d


def test_default_k3_cannot_reach_45_deg_and_says_where(measured):
    b0 = identify_frd(measured).b
    with pytest.raises(SpecificationNotMetError, match="best achievable") as exc:
        design_to_spec(measured, b0=b0, target="phase_margin", value=45.0, scan_points=8,
                       search_range=(1e5, 3e6))
    e = exc.value
    assert e.best_value is not None and e.best_value < 45.0 and e.best_at > 0
    assert e.best.design.wo == pytest.approx(3 * e.best.design.wc)
    vals = [v for v, ok in zip(e.best.scan["value"], e.best.scan["meets"]) if ok]
    assert e.best_value == pytest.approx(max(vals), abs=0.05)
    assert "\n" not in str(e)


# --- refusals ------------------------------------------------------------------------------
def test_bad_input():
    plant = control.tf([1.0], [1, 0, 0])
    with pytest.raises(ValueError, match="target must be one of"):
        design_to_spec(plant, b0=1.0, target="bandwidth", value=1.0)
    with pytest.raises(ValueError, match="Ms"):
        design_to_spec(plant, b0=1.0, target="ms", value=0.9)
    with pytest.raises(ValueError, match="at most one of k, wo, wc"):
        design_to_spec(plant, b0=1.0, target="ms", value=1.5, k=3, wc=1.0)
    with pytest.raises(ValueError, match="search_range must satisfy"):
        design_to_spec(plant, b0=1.0, target="ms", value=1.5, search_range=(2.0, 1.0))
    with pytest.raises(ValueError, match=r"^ms = 2.5 is above the constraint max_ms = 2"):
        design_to_spec(plant, b0=1.0, target="ms", value=2.5)
    with pytest.raises(ValueError, match=r"below the constraint min_phase_margin_deg = 30"):
        design_to_spec(plant, b0=1.0, target="phase_margin", value=20.0)
    with pytest.raises(TypeError, match="constraints must be a DesignConstraints"):
        design_to_spec(plant, b0=1.0, target="ms", value=1.5, constraints={"max_ms": 2})


@pytest.mark.parametrize("field, value, err", [
    ("max_ms", 1.0, ValueError), ("max_ms", math.nan, ValueError),
    ("min_phase_margin_deg", -1.0, ValueError), ("min_phase_margin_deg", 180.0, ValueError),
    ("min_gain_margin_db", -1.0, ValueError), ("min_gain_margin_db", math.inf, ValueError),
    ("max_noise_gain", 0.0, ValueError), ("max_wo_h", 2.5, ValueError),
    ("max_wo_h", 0.0, ValueError), ("max_ms", "2", TypeError),
    ("require_resolved", "yes", TypeError),
])
def test_constraints_refuse_bad_values_naming_the_field(field, value, err):
    with pytest.raises(err, match=rf"^{field} must"):
        DesignConstraints(**{field: value})
    with pytest.raises(err, match=r"^--opt must"):
        DesignConstraints.from_options({field: "--opt"}, **{field: value})


def test_constraints_defaults_and_names():
    c = DesignConstraints()
    assert (c.max_ms, c.min_phase_margin_deg, c.min_gain_margin_db) == (2.0, 30.0, 6.0)
    assert c.max_wo_h == MAX_WO_H and c.max_noise_gain == math.inf
    assert c.to_dict()["max_noise_gain"] == "inf"
    assert set(CONSTRAINTS) == {"decided", "stable", "ms", "phase_margin", "gain_margin",
                                "noise_gain", "measured", "resolved"}


def test_high_frequency_gain():
    assert high_frequency_gain(control.tf([3.0, 1.0], [2.0, 1.0, 5.0, 7.0]), 2) == pytest.approx(1.5)
    assert high_frequency_gain(linearize_ss(STAGE), 2) == pytest.approx(
        STAGE.b * (STAGE.harmonic_pole / STAGE.harmonic_zero) ** 2, rel=1e-9)
    with pytest.raises(ValueError, match="relative degree is 2, not the order 3"):
        high_frequency_gain(control.tf([1.0], [1.0, 0, 0]), 3)


# --- the verb ------------------------------------------------------------------------------
def _run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_design_phase_margin_on_frd(capsys, frd_csv, true_plant):
    code, out, err = _run(capsys, "design", "--plant-frd", frd_csv, "--phase-margin", "45",
                          "--wc", "1e6", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["met"] is True and d["b0_source"] == "identified from the frequency response"
    for key in ("order", "b0", "wo", "wc", "closed_loop_stable", "phase_margin_deg",
                "frequency_range_rad_s", "notes", "design", "plant", "constraints",
                "alternatives", "target"):
        assert key in d
    assert d["constraints"]["max_ms"] == 2.0 and d["target"]["free"] == "wo"
    design = LADRCDesign(order=d["order"], b0=d["b0"], wo=d["wo"], wc=d["wc"])
    true = plant_margins(design, true_plant)
    assert true.closed_loop_stable and abs(true.phase_margin_deg - 45.0) <= 2.5


def test_cli_design_failure_is_one_line_exit_1(capsys, frd_csv):
    code, out, err = _run(capsys, "design", "--plant-frd", frd_csv, "--phase-margin", "45",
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


@pytest.mark.parametrize("argv", [
    ["--plant-tf", "1e8", "1,20,0", "--noise-gain", "2000", "--scan-points", "8"],  # met: 0
    ["--plant-tf", "1", "1,0,0", "--phase-margin", "45", "--scan-points", "8"],  # not met: 1
    ["--plant-tf", "1", "1,0,0", "--ms", "0.5"],  # invalid: 2
])
def test_cli_exit_codes_are_the_same_with_json(capsys, argv):
    code, out, err = _run(capsys, "design", *argv)
    code_json, out_json, err_json = _run(capsys, "design", *argv, "--json")
    assert code == code_json
    if code in (0, 1):
        d = json.loads(out_json)
        assert d["met"] is (code == 0)
    if code == 1:
        assert err == err_json and len(err.splitlines()) == 1


def test_cli_unidentifiable_b0_exits_1_in_text_and_json(capsys, tmp_path):
    flat = tmp_path / "flat.csv"
    w = np.geomspace(10.0, 1e5, 60)
    flat.write_text("omega_rad_s,re,im\n" + "".join(f"{x:.9g},1,0\n" for x in w))
    for extra in ([], ["--json"]):
        code, out, err = _run(capsys, "design", "--plant-frd", flat, "--phase-margin", "45",
                              *extra)
        assert code == 1 and "b0 cannot be identified" in err
        if extra:
            assert json.loads(out)["met"] is False


def test_cli_text_lists_the_rule_the_constraints_and_the_other_roots(capsys):
    code, out, err = _run(capsys, "design", "--plant-tf", "1.78e10", "1,0,0", "--phase-margin",
                          "45", "--wc", "4e6", "--h", "1e-8", "--max-ms", "1.5")
    assert code == 0, err
    assert "rule: of the roots of the target that meet every constraint, the largest" in out
    assert "constraints: stable (decided), Ms <= 1.5" in out
    assert re.search(r"other roots \(1\):\n  wo = 2\.95\d*e\+07 rad/s .*breaks Ms = 1\.5\d* > "
                     r"1\.5 \(--max-ms\)", out), out


def test_cli_example_stage_fixed_wc_discrete_answers(capsys):
    """Once exit 2 "wo*h ... got 2.01" on the example's own data."""
    code, out, err = _run(capsys, "design", "--plant-frd", EXAMPLE_FRD, "--phase-margin", "45",
                          "--wc", "3e6", "--h", "2e-8", "--scan-points", "8", "--json")
    assert code in (0, 1), err
    d = json.loads(out)
    lo, hi = d["target"]["search_range_rad_s"]
    assert hi * 2e-8 == pytest.approx(MAX_WO_H, rel=1e-9)


@pytest.mark.parametrize("argv, match", [
    (["--phase-margin", "nan"], "--phase-margin must be finite"),
    (["--ms", "1.0"], "--ms must be > 1"),
    (["--phase-margin", "200"], r"\(0, 180\)"),
    (["--phase-margin", "45", "--k", "-1"], r"^adrc-design design: error: --k must be in "
                                            r"\[0.1, 1000\]"),
    (["--phase-margin", "45", "--k", "1e9"], r"error: --k must be in \[0.1, 1000\].*got 1e\+09"),
    (["--phase-margin", "45", "--range", "1e-300", "1e300"],
     r"error: --range must lie within \S+ to \S+ rad/s .*got 1e-300 1e\+300"),
    (["--phase-margin", "45", "--extra-delay", "1"], "needs a discrete design"),
    (["--phase-margin", "45", "--max-ms", "1"], "^adrc-design design: error: --max-ms must be > 1"),
    (["--phase-margin", "45", "--max-ms", "nan"], "--max-ms must be a number"),
    (["--phase-margin", "45", "--min-phase-margin", "200"], "--min-phase-margin must be in"),
    (["--phase-margin", "45", "--min-gain-margin", "-3"], "--min-gain-margin must be finite"),
    (["--phase-margin", "45", "--max-noise-gain", "0"], "--max-noise-gain must be > 0"),
    (["--phase-margin", "45", "--max-wo-h", "3"], r"--max-wo-h must be in \(1e-15, 2\]"),
    (["--phase-margin", "45", "--scan-points", "1"], r"--scan-points must be an integer"),
    (["--phase-margin", "20"], "--phase-margin = 20 is below the constraint --min-phase-margin"),
    (["--ms", "3"], "--ms = 3 is above the constraint --max-ms = 2"),
    (["--phase-margin", "45", "--unstable-plant-poles", "1"], "applies to a measured plant"),
])
def test_cli_design_refuses_bad_options(capsys, argv, match):
    code, out, err = _run(capsys, "design", "--plant-tf", "1", "1,0,0", *argv)
    assert code == 2 and re.search(match, err), err
    assert len([x for x in err.splitlines() if x.strip()]) == 1
    assert out == ""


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
