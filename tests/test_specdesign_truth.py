"""Design to a specification on measured data, checked on the TRUE transfer function.

Frequency responses are generated here from known transfer functions with lightly damped modes
(the three stages of a user trial: a two-mode piezo, a voice coil with a delay and noise, a stage
with one mode), sampled at 120, 300 and 2000 points. Every design returned as met must satisfy its
target and every default constraint (stable, Ms <= 2, |PM| >= 30 deg at every crossover, gain
margins beyond +-6 dB) on the true transfer function, evaluated here independently: python-control
for the controller's transfer function and the closed-loop poles, numpy for the loop on a dense
grid. Every other answer must be an honest exit 1 that names what is broken.
"""

from __future__ import annotations

import json
import math
import warnings

import control
import numpy as np
import pytest

from adrc_design import LADRCDesign
from adrc_design.cli import main
from adrc_design.identify import identify_frd
from adrc_design.limits import MAX_WO_H
from adrc_design.measured import MeasuredFRD
from adrc_design.specdesign import (
    DesignConstraints,
    SpecificationNotMetError,
    design_to_spec,
)

TWO_PI = 2 * math.pi


def _mode(w, z):
    """s^2 + 2 z w s + w^2."""
    return [1.0, 2 * z * w, w * w]


#: two-mode piezo: b = 8e10 (high-frequency gain), modes 40 kHz (zeta 0.01) and 110 kHz
#: (zeta 0.005), a collocated zero pair at 70 kHz (zeta 0.01); measured 100 Hz to 20 MHz, clean
PIEZO = dict(tf=control.tf(8e10 * np.array(_mode(TWO_PI * 70e3, 0.01)),
                           np.polymul(_mode(TWO_PI * 40e3, 0.01), _mode(TWO_PI * 110e3, 0.005))),
             delay=0.0, noise=0.0, hz=(100.0, 20e6))
#: voice coil: b = 3e8, suspension 25 Hz (zeta 0.1), a mode at 2 kHz (zeta 0.02) with its
#: collocated zero pair at 1.6 kHz (zeta 0.02), a 2 us delay; 1 Hz to 100 kHz, 1 % noise
VOICE_COIL = dict(tf=control.tf(3e8 * np.array(_mode(TWO_PI * 1.6e3, 0.02)),
                                np.polymul(_mode(TWO_PI * 25.0, 0.1), _mode(TWO_PI * 2e3, 0.02))),
                  delay=2e-6, noise=0.01, hz=(1.0, 1e5))
#: stage with one lightly damped mode: b = 5e10, zeta 0.02 at 2e5 rad/s; 1 Hz to 1 MHz, clean
STAGE = dict(tf=control.tf([5e10], _mode(2e5, 0.02)), delay=0.0, noise=0.0, hz=(1.0, 1e6))
PLANTS = {"piezo": PIEZO, "voice_coil": VOICE_COIL, "stage": STAGE}


def _sample(plant, points, seed=1):
    w = TWO_PI * np.geomspace(*plant["hz"], points)
    P = np.asarray(plant["tf"].frequency_response(w).complex).ravel()
    P = P * np.exp(-1j * w * plant["delay"])
    if plant["noise"]:
        g = np.random.default_rng(seed)
        P = P * (1 + plant["noise"] * (g.standard_normal(points)
                                       + 1j * g.standard_normal(points)) / math.sqrt(2))
    return MeasuredFRD(omega=w, response=P)


@pytest.fixture(scope="module")
def frds():
    return {(name, n): _sample(p, n) for name, p in PLANTS.items() for n in (120, 300, 2000)}


@pytest.fixture(scope="module")
def csv_files(frds, tmp_path_factory):
    d = tmp_path_factory.mktemp("frd")
    out = {}
    for (name, n), m in frds.items():
        p = d / f"{name}{n}.csv"
        with p.open("w") as fh:
            fh.write("omega_rad_s,re,im\n")
            for w, z in zip(m.omega, m.response):
                fh.write(f"{w:.17g},{z.real:.17g},{z.imag:.17g}\n")
        out[(name, n)] = p
    return out


# --- the true loop, evaluated independently ------------------------------------------------
def _true_loop(design, plant, w):
    """L(jw) of the design on the true plant: the controller's y -> u transfer function from
    python-control (continuous, or in z = exp(jwh) with the plant's zero-order-hold factor)."""
    cy = control.tf(design.controller_ss()[0, 1])
    num, den = (np.asarray(v[0][0], dtype=float) for v in (cy.num, cy.den))
    pn, pd = (np.asarray(v[0][0], dtype=float) for v in (plant["tf"].num, plant["tf"].den))
    s = 1j * w
    P = np.polyval(pn, s) / np.polyval(pd, s) * np.exp(-s * plant["delay"])
    if design.h is None:
        C = np.polyval(num, s) / np.polyval(den, s)
    else:
        z = np.exp(s * design.h)
        C = np.polyval(num, z) / np.polyval(den, z)
        P = P * (1 - np.exp(-s * design.h)) / (s * design.h)
    return -C * P


def _true_stable(design, plant):
    """Closed-loop poles of the design on the true plant (its delay as an 8th-order Pade)."""
    P = plant["tf"]
    if plant["delay"]:
        P = P * control.tf(*control.pade(plant["delay"], 8))
    P = control.ss(P)
    if design.h is not None:
        P = control.c2d(P, design.h, "zoh")
    cl = control.feedback(P, control.ss(design.controller_ss()[0, 1]), sign=1)
    p = np.linalg.eigvals(np.asarray(cl.A))
    return bool(np.all(np.abs(p) < 1)) if design.h is not None else bool(np.all(p.real < 0))


def _truth(design, plant):
    """Every crossover's PM, every phase crossover's gain margin, Ms, stability: dense grid
    (23,000 points a decade resolve a damping of 0.005) two decades around the data."""
    lo, hi = TWO_PI * plant["hz"][0] / 100, TWO_PI * plant["hz"][1] * 10
    if design.h is not None:
        hi = min(hi, math.pi / design.h * (1 - 1e-9))
    w = np.geomspace(lo, hi, int(23000 * math.log10(hi / lo)))
    L = _true_loop(design, plant, w)
    lm = np.log(np.abs(L))
    pms = []
    for j in np.nonzero(np.sign(lm[:-1]) != np.sign(lm[1:]))[0]:
        t = lm[j] / (lm[j] - lm[j + 1])
        ph = np.angle(L[j]) + t * np.angle(L[j + 1] / L[j])
        pms.append((float(w[j] * (w[j + 1] / w[j]) ** t),
                    math.degrees(math.remainder(ph + math.pi, 2 * math.pi))))
    ang = np.angle(L)
    gms = [float(-20 * np.log10(abs(L[j])))
           for j in np.nonzero((np.sign(ang[:-1]) != np.sign(ang[1:])) & (L.real[:-1] < 0))[0]]
    return {"pms": pms, "gms": gms, "ms": float(np.max(np.abs(1 / (1 + L)))),
            "stable": _true_stable(design, plant)}


def _assert_true_design_meets(design, plant, target, value, achieved_range,
                              cons=DesignConstraints()):
    t = _truth(design, plant)
    where = f"{design} on the true plant: {t}"
    assert t["stable"], where
    assert t["ms"] <= cons.max_ms + 1e-3, where
    assert all(abs(pm) >= cons.min_phase_margin_deg - 0.05 for _, pm in t["pms"]), where
    assert all(abs(g) >= cons.min_gain_margin_db - 0.01 for g in t["gms"]), where
    lo, hi = achieved_range
    if target == "phase_margin":
        true = min((pm for _, pm in t["pms"]), key=abs)
        assert lo - 0.05 <= true <= hi + 0.05 and abs(true - value) <= 0.5 + (hi - lo), where
    elif target == "ms":
        assert lo * (1 - 1e-3) <= t["ms"] <= hi * (1 + 1e-3), where


def _design(frd, **kw):
    b0 = identify_frd(frd).require_trusted().b
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            return design_to_spec(frd, b0=b0, **kw), None
        except SpecificationNotMetError as exc:
            return None, exc


# --- the grid sweep: met designs hold on the truth, the rest say why ------------------------
SWEEP = {
    "piezo": dict(target="phase_margin", value=45.0, wc=1e6, search_range=(3e6, 2e7),
                  scan_points=8),
    "voice_coil": dict(target="phase_margin", value=40.0, search_range=(100.0, 1e3),
                       scan_points=8),
    "stage": dict(target="phase_margin", value=45.0, wc=2e4, search_range=(1e5, 1e6),
                  scan_points=8),
}


@pytest.fixture(scope="module")
def sweep(frds):
    return {(name, n): _design(frds[(name, n)], **SWEEP[name])
            for name in PLANTS for n in (120, 300, 2000)}


@pytest.mark.parametrize("name", sorted(PLANTS))
@pytest.mark.parametrize("points", [120, 300, 2000])
def test_met_designs_hold_on_the_true_plant(sweep, name, points):
    res, exc = sweep[(name, points)]
    spec = SWEEP[name]
    if res is not None:
        _assert_true_design_meets(res.design, PLANTS[name], spec["target"], spec["value"],
                                  res.achieved_range)
        assert res.free == ("wo" if "wc" in spec else "wc")
    else:
        assert exc.violations or exc.best is not None, str(exc)
        assert "\n" not in str(exc)
        # every root is listed with the constraint it breaks
        assert all(c.violations for c in exc.candidates)


def test_the_sweep_meets_where_the_data_resolve_the_loop(sweep):
    """Not a vacuous sweep: on 2000 (and 300) points the one-mode stage and the voice coil are
    resolved and designed; on 120 points the stage's mode (2 zeta = 0.04 wide, 0.11 between
    points) is not, and the piezo's notch under the crossover leaves its stability undecided at
    120 and 300 points."""
    met = {k for k, (res, _) in sweep.items() if res is not None}
    assert {("stage", 2000), ("stage", 300), ("voice_coil", 2000)} <= met
    assert ("stage", 120) not in met
    for n in (120, 300):
        res, exc = sweep[("piezo", n)]
        assert res is None and any("decided" in c.broken for c in exc.candidates)


# --- the user trial's commands ---------------------------------------------------------------
def _cli(capsys, *argv):
    code = main(["design", *map(str, argv)])
    out = capsys.readouterr()
    return code, out.out, out.err


def _cli_json(capsys, *argv):
    code, out, err = _cli(capsys, *argv, "--json")
    lines = [x for x in err.splitlines() if x.strip()]
    assert code in (0, 1), err
    d = json.loads(out)
    assert d["met"] is (code == 0)
    if code == 1:
        assert len(lines) == 1, err
    return code, d, err


def _design_of(d):
    return LADRCDesign(order=d["order"], b0=d["b0"], wo=d["wo"], wc=d["wc"], h=d["h"])


@pytest.mark.parametrize("points, args", [
    (120, ["--phase-margin", 45, "--k", 8]),
    (2000, ["--phase-margin", 45, "--k", 8, "--range", 1e5, 3e6, "--scan-points", 8]),
])
def test_piezo_phase_margin_k8_is_not_a_false_met(capsys, csv_files, points, args):
    """Once "met" with an unstable (120 points) or Ms 3.1 (2000 points) true loop."""
    code, d, err = _cli_json(capsys, "--plant-frd", csv_files[("piezo", points)], *args)
    if code == 0:
        _assert_true_design_meets(_design_of(d), PIEZO, "phase_margin", 45.0,
                                  d["target"]["achieved_range"])
    else:
        roots = d["alternatives"]
        assert roots and all(r["broken"] for r in roots)
        true = [_truth(LADRCDesign(order=2, b0=d["b0"], wo=r["wo"], wc=r["wc"]), PIEZO)
                for r in roots]
        # a root that truly breaks Ms or stability is never without a broken constraint
        for r, t in zip(roots, true):
            if not t["stable"] or t["ms"] > 2:
                assert {b["name"] for b in r["broken"]} & {"decided", "stable", "ms", "resolved",
                                                          "phase_margin", "gain_margin"}


def test_voice_coil_noise_gain_lists_every_root(capsys, csv_files):
    """Once "met" with Ms 16.9 and a gain margin of -0.65 dB. The noise-gain target has three
    roots in wo; the slow ones ring on the mode (Ms of tens, gain margin under 1 dB) and the fast
    one (about 1.9e5) exceeds Ms = 2: no root is met, each is listed with what it breaks."""
    args = ["--plant-frd", csv_files[("voice_coil", 300)], "--noise-gain", 100, "--wc", 3e4,
            "--range", 1e4, 1e6]
    code, d, err = _cli_json(capsys, *args)
    roots = d["alternatives"]
    assert len(roots) >= 2
    names = [{b["name"] for b in r["broken"]} for r in roots]
    assert any("ms" in n for n in names)
    for r in roots:
        design = LADRCDesign(order=2, b0=d["b0"], wo=r["wo"], wc=r["wc"])
        t = _truth(design, VOICE_COIL)
        if t["ms"] > 2.05:
            assert {b["name"] for b in r["broken"]} & {"ms", "resolved"}
        assert r["achieved"] == pytest.approx(100.0, rel=2e-3)
    if code == 0:
        _assert_true_design_meets(_design_of(d), VOICE_COIL, "noise_gain", 100.0,
                                  d["target"]["achieved_range"])
    else:
        assert err.startswith("adrc-design design: error:") and "--max-ms" in err


def test_voice_coil_phase_margin_crossover_inside_the_data(capsys, csv_files):
    """Once "met" with wc = 27 rad/s and its crossover below the measured range (the scan starts a
    decade below the data, as by default)."""
    code, d, err = _cli_json(capsys, "--plant-frd", csv_files[("voice_coil", 300)],
                             "--phase-margin", 40, "--range", 0.63, 3e3)
    lo, hi = d["frequency_range_rad_s"] if code == 0 else (None, None)
    if code == 0:
        assert all(lo <= c["rad_s"] <= hi for c in d["gain_crossovers"])
        _assert_true_design_meets(_design_of(d), VOICE_COIL, "phase_margin", 40.0,
                                  d["target"]["achieved_range"])
    for r in d["alternatives"]:
        lo, hi = r["margins"]["frequency_range_rad_s"]
        outside = [c for c in r["margins"]["gain_crossovers"] if not lo <= c["rad_s"] <= hi]
        if outside:
            assert "measured" in {b["name"] for b in r["broken"]}


def test_a_root_below_the_data_is_an_alternative_that_breaks_measured(frds):
    """The stage with wc fixed low: a slow observer root crosses over below the data (1 Hz):
    listed, breaking "measured", never chosen."""
    m = frds[("stage", 300)]
    res, exc = _design(m, target="phase_margin", value=45.0, wc=2e4)
    cands = (res.alternatives if res is not None else exc.candidates)
    chosen = [] if res is None else [res]
    for c in (*cands, *chosen):
        lo, hi = c.margins.frequency_range_rad_s
        if any(not lo <= g.rad_s <= hi for g in c.margins.gain_crossovers):
            assert "measured" in c.broken
    if res is not None:
        lo, hi = res.margins.frequency_range_rad_s
        assert all(lo <= g.rad_s <= hi for g in res.margins.gain_crossovers)


def test_piezo_ms_target_discrete_holds_on_the_truth(capsys, csv_files):
    """--ms 1.6 --k 6 --h 2.5e-8: once met with a crossover at 11 rad/s; now every crossover lies
    in the data and the design holds on the true plant (or the answer is an honest exit 1)."""
    code, d, err = _cli_json(capsys, "--plant-frd", csv_files[("piezo", 2000)], "--ms", 1.6,
                             "--k", 6, "--h", 2.5e-8, "--range", 1e6, 4e6)
    if code == 0:
        lo, hi = d["frequency_range_rad_s"]
        assert all(lo <= c["rad_s"] <= hi for c in d["gain_crossovers"])
        _assert_true_design_meets(_design_of(d), PIEZO, "ms", 1.6, d["target"]["achieved_range"])
    else:
        assert d["broken"]


def test_stage_phase_margin_root_on_the_resonance_is_rejected(capsys):
    """The stage with one mode at k = 3: PM = 45 deg is reached where the resonance peak starts
    to cross 0 dB (crossovers at 59, 1.996e5 and 2.001e5 rad/s, the headline on the peak,
    gain margin +3.4 dB, Ms 3.8): once "met"; now the root is found, listed, and rejected for
    its gain margin and Ms."""
    code, d, err = _cli_json(capsys, "--plant-tf", "5e10", "1,8000,4e10", "--phase-margin", 45,
                             "--range", 1e4, 3e4)
    assert code == 1 and d["broken"][0]["name"] == "gain_margin"
    (root,) = d["alternatives"]
    assert {b["name"] for b in root["broken"]} == {"gain_margin", "ms"}
    crossings = [c["rad_s"] for c in root["margins"]["gain_crossovers"]]
    assert len(crossings) == 3 and 1.99e5 < crossings[1] < 2e5 < crossings[2] < 2.01e5
    assert root["margins"]["crossover_rad_s"] == crossings[2]
    t = _truth(LADRCDesign(order=2, b0=d["b0"], wo=root["wo"], wc=root["wc"]), STAGE)
    assert t["ms"] > 2 and min(abs(g) for g in t["gms"]) < 6  # broken on the truth too
    assert min((pm for _, pm in t["pms"]), key=abs) == pytest.approx(45.0, abs=0.05)


def test_stage_phase_margin_on_the_data_holds_on_the_truth(capsys, csv_files):
    """The same specification on the stage's 300-point response: a design met holds on the true
    plant, and every root the truth rejects carries a broken constraint."""
    code, d, err = _cli_json(capsys, "--plant-frd", csv_files[("stage", 300)],
                             "--phase-margin", 45, "--k", 8, "--range", 3e4, 3e5)
    if code == 0:
        _assert_true_design_meets(_design_of(d), STAGE, "phase_margin", 45.0,
                                  d["target"]["achieved_range"])
    for r in d["alternatives"]:
        t = _truth(LADRCDesign(order=2, b0=d["b0"], wo=r["wo"], wc=r["wc"]), STAGE)
        if any(abs(g) < 6 for g in t["gms"]) or t["ms"] > 2.05:
            assert r["broken"]


@pytest.mark.parametrize("points, wc, h", [(2000, 2e6, 2.5e-8), (300, 3e6, 2e-8)])
def test_fixed_wc_discrete_scan_stays_below_2_over_h(frds, points, wc, h):
    """Once a crash ("wo*h ... got 2.05"): the observer scan ran to pi/h. Now it answers, and
    every design it evaluated has wo h <= 2."""
    res, exc = _design(frds[("piezo", points)], target="phase_margin", value=45.0, wc=wc, h=h,
                       scan_points=8)
    r = res if res is not None else exc
    lo, hi = r.search_range
    assert hi * h <= MAX_WO_H and hi * h > 0.99 * MAX_WO_H
    scan = res.scan if res is not None else (exc.best.scan if exc.best is not None else None)
    if scan is not None:
        assert max(scan["x"]) * h <= MAX_WO_H
    if res is not None:
        _assert_true_design_meets(res.design, PIEZO, "phase_margin", 45.0, res.achieved_range)
