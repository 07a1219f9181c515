"""Trust on measured frequency responses: the interpolation bound and the verdicts it allows.

References: transfer functions evaluated exactly (the truth), their margins by the model path
of :func:`analysis.margins` (closed-loop poles), and the true interpolation error of the
chord of ``ln P`` computed on a dense grid inside every measured interval.

The two-mode piezo: b = 8e10, modes at 40 kHz (damping 0.01) and 110 kHz (0.005), a zero pair
at 70 kHz (damping 0.01 unless said), under LADRC b0 = 8e10, wo = 6e6, wc = 1e6 rad/s; the true
loop has two right-half-plane poles (PM -5.6 deg at 4.31e5 rad/s).  Sampled at 120, 300 and 2000
log-spaced points over 100 Hz - 20 MHz.
"""

from __future__ import annotations

import json
import math
import warnings

import control
import numpy as np
import pytest

from adrc_design.cli import main
from adrc_design.design import LADRCDesign
from analysis import (
    MeasuredRangeWarning,
    NumericallyUnreliableWarning,
    frd_loops,
    loops,
    margins,
    resolution,
)

B, B0, WO, WC = 8e10, 8e10, 6e6, 1e6
F_LO, F_HI = 100.0, 20e6


def piezo(zero_damping=0.01):
    w1, w2, wz = 2 * math.pi * 40e3, 2 * math.pi * 110e3, 2 * math.pi * 70e3
    return control.tf([B, 2 * zero_damping * wz * B, wz**2 * B],
                      np.polymul([1, 2 * 0.01 * w1, w1**2], [1, 2 * 0.005 * w2, w2**2]))


def grid(n, offset=0.0):
    """n log-spaced points over 100 Hz - 20 MHz (rad/s), shifted by ``offset`` spacings."""
    w = 2 * math.pi * np.geomspace(F_LO, F_HI, n)
    return w * (F_HI / F_LO) ** (offset / (n - 1))


def sampled(P, w, noise=0.0, seed=1):
    v = P(1j * w)
    if noise:
        rng = np.random.default_rng(seed)
        v = v * (1 + noise * (rng.standard_normal(w.size) + 1j * rng.standard_normal(w.size))
                 / math.sqrt(2))
    return control.frd(v, w)


def quiet(fn, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", (MeasuredRangeWarning, NumericallyUnreliableWarning))
        return fn(*args, **kw)


@pytest.fixture(scope="module")
def controller():
    return LADRCDesign(order=2, b0=B0, wo=WO, wc=WC).controller_ss()


@pytest.fixture(scope="module")
def truth(controller):
    return {z: quiet(margins, loops(controller, piezo(z), frequency_scale=WC))
            for z in (0.01, 0.02)}


def nearest(items, w):
    return min(items, key=lambda c: abs(math.log(c.rad_s / w)))


def assert_bounds_hold(m, true):
    """Every stated range of the measured margins holds the true value."""
    for c in m.gain_crossovers:
        t = nearest(true.gain_crossovers, c.rad_s)
        assert c.rad_s_range[0] <= t.rad_s <= c.rad_s_range[1], (c, t)
        assert c.phase_margin_range_deg[0] <= t.phase_margin_deg <= c.phase_margin_range_deg[1]
    for g in m.gain_margins:
        t = nearest(true.gain_margins, g.rad_s)
        assert g.factor_range[0] <= t.factor <= g.factor_range[1], (g, t)
    for name in ("ms", "mt", "noise_gain_peak", "ps_peak"):
        lo, hi = getattr(m, name + "_range")
        assert lo <= getattr(true, name) <= hi, name


# --- the bound against the true interpolation error --------------------------------------
def _true_error(P, w, res):
    """Largest |ln P - chord| inside each interval, on the chord's branch (dense grid)."""
    f = res.log_response
    u = np.log(w)
    t = np.linspace(0.0, 1.0, 65)
    uu = u[:-1, None] + (u[1:] - u[:-1])[:, None] * t  # one row per interval
    v = np.asarray(P(1j * np.exp(uu).ravel())).reshape(uu.shape)
    ph = np.unwrap(np.angle(v), axis=1)
    ph += 2 * math.pi * np.round((f[:-1].imag[:, None] - ph[:, :1]) / (2 * math.pi))
    chord = f[:-1, None] + (f[1:] - f[:-1])[:, None] * t
    return np.max(np.abs(np.log(np.abs(v)) + 1j * ph - chord), axis=1)


CASES = {
    "mode z=0.3": (lambda s: 1 / (s * s + 0.6 * s + 1), 1e-2, 1e2),
    "mode z=0.03": (lambda s: 1 / (s * s + 0.06 * s + 1), 1e-2, 1e2),
    "mode z=0.003": (lambda s: 1 / (s * s + 0.006 * s + 1), 1e-2, 1e2),
    "zero pair z=0.01": (lambda s: (s * s + 0.02 * s + 1) / (s + 1) ** 2, 1e-2, 1e2),
    "delay": (lambda s: np.exp(-s), 1e-2, 3.0),
}


@pytest.mark.parametrize("per_decade", [10, 40, 150, 600])
@pytest.mark.parametrize("case", sorted(CASES))
def test_bound_covers_the_true_interpolation_error(case, per_decade):
    """Wherever the data bound the response (every interval but the unbounded ones), the
    true error of the chord stays within the stated bound, for every placement of the grid."""
    P, lo, hi = CASES[case]
    n = int(per_decade * math.log10(hi / lo)) + 1
    for offset in (0.0, 0.31, 0.77):
        w = np.geomspace(lo, hi, n) * (hi / lo) ** (offset / (n - 1))
        res = resolution(w, P(1j * w))
        err = _true_error(P, w, res)
        ok = ~res.unbounded
        assert np.all(err[ok] <= 0.8 * res.bound[ok]), (
            case, per_decade, offset, float(np.max((err / res.bound)[ok])))
        # unflagged intervals: the curvature estimate alone covers it with room to spare
        plain = ~res.flagged
        assert np.all(err[plain] <= 0.75 * res.bound[plain] + 1e-15)


def test_piezo_bound_and_flags_follow_the_density():
    P = piezo()
    flagged = {}
    for n in (120, 300, 2000):
        w = grid(n)
        res = resolution(w, P(1j * w))
        err = _true_error(P, w, res)
        ok = ~res.unbounded
        assert np.all(err[ok] <= res.bound[ok])
        flagged[n] = (int(res.flagged.sum()), int(res.unbounded.sum()))
    # 120 and 300 points leave the modes unbounded (phase steps of 90 deg or more); 2000
    # points bound every interval
    assert flagged[120][1] > 0 and flagged[300][1] > 0 and flagged[2000][1] == 0
    assert 0 < flagged[2000][0] < 20


def test_noise_is_estimated_from_the_data():
    P = piezo()
    w = grid(2000)
    clean = resolution(w, P(1j * w))
    noisy = resolution(w, sampled(P, w, noise=0.01).frdata.ravel())
    # complex relative noise of 1 %: 0.7 % in each of ln|P| and the phase, hypot 1 %
    assert noisy.noise_sigma == pytest.approx(0.01, rel=0.25)
    assert clean.noise_sigma < 1e-4
    assert noisy.noise_bound == pytest.approx(3 * noisy.noise_sigma)


# --- the verdicts on the piezo -----------------------------------------------------------
@pytest.mark.parametrize("n", [120, 300])
def test_coarse_grids_do_not_decide(n, controller, truth):
    """120 and 300 points do not resolve the zero pair next to the crossover: no verdict, the
    band named with the density it needs (the true loop is unstable; the old answer at 120
    points was 'stable', PM 43 deg)."""
    m = quiet(margins, frd_loops(controller, sampled(piezo(), grid(n))))
    assert truth[0.01].closed_loop_stable is False
    assert m.closed_loop_stable is None and m.verdict == "undecided"
    assert m.delay_margin_s is None and m.b_ratio_stable is None
    assert not m.nyquist.decided
    (u,) = [u for u in m.undecided if u.what == "stability"]
    lo, hi = u.rad_s_range
    wz = 2 * math.pi * 70e3
    assert lo < truth[0.01].crossover_rad_s < hi and lo < wz < hi and hi / lo < 1.3
    # a zero of damping 0.01 needs a spacing well below 0.01 in ln w (several hundred points
    # per decade); the data have ~22 (120) and ~56 (300)
    assert u.points_per_decade >= 300 > 5 * u.points_per_decade_now
    assert_bounds_hold(m, truth[0.01])


@pytest.mark.parametrize("zero_damping", [0.01, 0.02])
def test_dense_grid_gives_the_true_verdict_and_margins(zero_damping, controller, truth):
    true = truth[zero_damping]
    m = quiet(margins, frd_loops(controller, sampled(piezo(zero_damping), grid(2000))))
    assert m.closed_loop_stable is true.closed_loop_stable and m.decided
    z_true = int(np.sum(true.closed_loop_poles.real > 0))
    assert m.nyquist.closed_loop_unstable_poles == z_true and m.nyquist.decided
    assert len(m.gain_crossovers) == len(true.gain_crossovers)
    assert all(c.resolved for c in m.gain_crossovers)
    assert_bounds_hold(m, true)
    # the stated stable b/b0 intervals hold the true ones' ends
    assert len(m.b_ratio_stable_intervals) == len(true.b_ratio_stable_intervals)
    for ((a0, a1), (b0, b1)), (lo, hi) in zip(m.b_ratio_stable_bounds,
                                              true.b_ratio_stable_intervals):
        assert a0 <= lo <= a1 and b0 <= hi <= b1
    if true.closed_loop_stable:
        lo, hi = m.delay_margin_range_s
        assert lo <= true.delay_margin_s <= hi
        (a0, a1), (b0, b1) = m.b_ratio_stable_range
        assert a0 <= true.b_ratio_stable[0] <= a1 and b0 <= true.b_ratio_stable[1] <= b1


@pytest.mark.parametrize("n, offset", [(150, 0.0), (400, 0.5), (1000, 0.0), (1000, 0.5),
                                       (3000, 0.25)])
def test_stated_phase_margin_holds_the_truth_whenever_resolved(n, offset, controller, truth):
    """On any grid, a crossover reported as resolved has the true crossover in its band and
    the true phase margin in its range, and a decided verdict is the true one."""
    for z in (0.01, 0.02):
        m = quiet(margins, frd_loops(controller, sampled(piezo(z), grid(n, offset))))
        for c in m.gain_crossovers:
            if c.resolved:
                t = nearest(truth[z].gain_crossovers, c.rad_s)
                assert c.rad_s_range[0] <= t.rad_s <= c.rad_s_range[1]
                assert c.phase_margin_range_deg[0] <= t.phase_margin_deg \
                    <= c.phase_margin_range_deg[1]
        assert m.closed_loop_stable in (None, truth[z].closed_loop_stable)


def test_noise_gives_one_crossing_per_true_crossover(controller, truth):
    """1 % noise on 2000 points: one crossing per true crossover (not two or three 0.5 %
    apart), each with a band and range that hold the truth; no tiny false b/b0 interval."""
    true = truth[0.01]
    for seed in (1, 2, 3):
        m = quiet(margins, frd_loops(controller, sampled(piezo(), grid(2000), 0.01, seed)))
        assert len(m.gain_crossovers) == len(true.gain_crossovers) == 3
        assert m.closed_loop_stable is False
        assert_bounds_hold(m, true)
        assert len(m.b_ratio_stable_intervals) == len(true.b_ratio_stable_intervals)
        for ((a0, a1), (b0, b1)), (lo, hi) in zip(m.b_ratio_stable_bounds,
                                                  true.b_ratio_stable_intervals):
            assert a0 <= lo <= a1 and b0 <= hi <= b1
        # the main crossover (3.2e6 rad/s) is one band a few % wide, its PM within a few deg
        c = nearest(m.gain_crossovers, 3.2e6)
        assert c.rad_s_range[1] / c.rad_s_range[0] < 1.2
        assert c.phase_margin_range_deg[1] - c.phase_margin_range_deg[0] < 10.0


def test_measured_json_says_per_margin_whether_it_is_resolved(controller):
    m = quiet(margins, frd_loops(controller, sampled(piezo(), grid(300))))
    d = m.to_dict()
    json.dumps(d, allow_nan=False)
    assert d["verdict"] == "undecided" and d["closed_loop_stable"] is None
    assert set(d["resolved"]) >= {"closed_loop_stable", "phase_margin", "gain_margins", "ms",
                                  "delay_margin", "b_ratio_stable"}
    assert d["resolved"]["closed_loop_stable"] is False
    for c in d["gain_crossovers"]:
        assert set(c) >= {"rad_s_range", "phase_margin_range_deg", "resolved"}
    assert d["ms_range"][1] == "inf"
    assert any(u["what"] == "stability" and "points per decade" in u["text"]
               for u in d["undecided"])
    assert d["nyquist"]["decided"] is False
    assert d["resolution"]["flagged_rad_s"]


# --- the command line --------------------------------------------------------------------
def _write(tmp_path, name, P, w, noise=0.0):
    v = P(1j * w)
    if noise:
        v = np.asarray(sampled(P, w, noise).frdata).ravel()
    p = tmp_path / name
    p.write_text("freq_hz,re,im\n" + "\n".join(
        f"{x / (2 * math.pi):.12g},{z.real:.12g},{z.imag:.12g}" for x, z in zip(w, v)))
    return p


def _cli(capsys, *argv):
    code = main(["margins", "--b0", "8e10", "--wo", "6e6", "--wc", "1e6", *argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("n", [120, 300])
def test_cli_undecided_exits_1_in_text_and_json(n, tmp_path, capsys):
    f = _write(tmp_path, "p.csv", piezo(), grid(n))
    code, out, err = _cli(capsys, "--plant-frd", str(f))
    jcode, jout, jerr = _cli(capsys, "--plant-frd", str(f), "--json")
    assert code == jcode == 1 and err == jerr
    (line,) = err.strip().splitlines()
    assert "not decided by the data between" in line and "points per decade" in line
    assert "Hz" in line
    assert "(unstable)" not in out and "UNSTABLE" not in out
    assert "not decided" in out and "NOT resolved" in out
    d = json.loads(jout)
    assert d["closed_loop_stable"] is None and d["delay_margin_s"] is None


def test_cli_decided_loops_exit_0(tmp_path, capsys):
    f = _write(tmp_path, "p.csv", piezo(), grid(2000))
    code, out, err = _cli(capsys, "--plant-frd", str(f))
    assert code == 0 and err == ""
    assert "UNSTABLE (Nyquist criterion)" in out and "resolved" in out
    assert _cli(capsys, "--plant-frd", str(f), "--json")[0] == 0


@pytest.mark.parametrize("kind", ["flat", "delay", "tiny"])
def test_cli_degenerate_responses_are_undecided_not_unstable(kind, tmp_path, capsys):
    """A flat, pure-delay or tiny-magnitude response: no verdict, exit 1, and no line that
    calls the loop unstable."""
    w = grid(500)
    P = {"flat": lambda s: np.ones_like(s),
         "delay": lambda s: np.exp(-s * 1e-7),
         "tiny": lambda s: 1e-30 * B / s**2}[kind]
    f = _write(tmp_path, f"{kind}.csv", P, w)
    code, out, err = _cli(capsys, "--plant-frd", str(f))
    assert code == 1 and "stability not decided" in err
    assert "(unstable)" not in out and "UNSTABLE" not in out
    assert "delay margin            not defined" in out or "not defined" in out
    assert _cli(capsys, "--plant-frd", str(f), "--json")[0] == 1


@pytest.mark.parametrize("option, value", [
    ("--plant-integrators", "1000"), ("--plant-integrators", "-1"),
    ("--unstable-plant-poles", str(10**30)), ("--unstable-plant-poles", "257"),
])
def test_cli_counts_are_bounded_and_named(option, value, tmp_path, capsys):
    f = _write(tmp_path, "p.csv", piezo(), grid(120))
    code, out, err = _cli(capsys, "--plant-frd", str(f), option, value)
    assert code == 2
    (line,) = err.strip().splitlines()
    assert option in line and "[0, " in line


def test_report_exit_code_follows_the_verdict(monkeypatch, capsys, tmp_path, controller):
    """report exits as margins does: 1 with the same line when the frequency section's
    verdict is not decided, 0 otherwise (the report is written either way)."""
    import adrc_design.report as report
    from adrc_design.cli.margins import undecided_reason

    undecided = quiet(margins, frd_loops(controller, sampled(piezo(), grid(300))))
    decided = quiet(margins, frd_loops(controller, sampled(piezo(), grid(2000))))
    for m, code in ((undecided, 1), (decided, 0)):
        class Result:
            index_html = tmp_path / "index.html"
            summary = {"frequency": {"margins": m.to_dict()}}

        monkeypatch.setattr(report, "build_report", lambda *a, **k: Result())
        assert main(["report", "--quiet", "--out", str(tmp_path / "r")]) == code
        out, err = capsys.readouterr()
        assert out.strip() == str(Result.index_html)
        if code:
            assert err.strip() == f"adrc-design report: {undecided_reason(m)}"
        else:
            assert err == ""


# --- the report's frequency section ------------------------------------------------------
def _frequency_section(tmp_path, tables):
    """The section's summary and its text (html and captions); built on its own, no figure
    drawn (conftest.build_section)."""
    import re
    from html import unescape

    from conftest import build_section

    from adrc_design.config import parse_config

    section, summary = build_section(parse_config(tables), "frequency", tmp_path / "r")
    text = unescape(re.sub(r"<[^>]+>", " ", section.html))
    text += " ".join(f.caption for f in section.figures)
    return summary, re.sub(r"\s+", " ", text)


@pytest.mark.slow
def test_report_sentences_follow_a_measured_case(tmp_path):
    """A measured plant, a sampled design at wo h = 0.375 and a grid that does not decide:
    the section says what the data resolve and how stability was (not) decided; no sentence
    about closed-loop poles, a triple integrator or a paper; the wo h study reaches past the
    design's own value."""
    f = _write(tmp_path, "p.csv", piezo(), grid(300))
    h = 6.25e-8  # wo h = 0.375: pi/h < 10 wo, where the study used to stop short of it
    s, text = _frequency_section(tmp_path, {
        "design": {"order": 2, "b0": B0, "wo": WO, "wc": WC, "h": h},
        "plant": {"kind": "frd", "file": str(f)}})
    m = s["margins"]
    assert m["verdict"] == "undecided"
    assert "The data cannot decide the stability verdict" in text
    assert "points per decade" in text and "not resolved by the data" in text
    assert "Nyquist criterion, Z = N + P, with 0 unstable plant pole(s)" in text
    assert "L has 1 integrator(s): 1 of the controller and 0 declared for the plant" in text
    for stale in ("confirmed from the closed-loop poles", "triple integrator", "paper",
                  "conditionally stable", "— (unstable)", "normalized by ω_c"):
        assert stale not in text, stale
    woh = s["studies"]["wo_h"]["values"]
    assert min(woh) < 0.375 < max(woh) and any(abs(v - 0.375) < 1e-9 for v in woh)


@pytest.mark.slow
def test_report_sentences_follow_a_model_case(tmp_path):
    """b/s^2 under LADRC: three integrators in L, both kinds of gain margin, stability from
    the closed-loop poles; the normalization quoted is the design's wc."""
    s, text = _frequency_section(tmp_path, {
        "design": {"order": 2, "b0": B0, "wo": WO, "wc": WC, "h": "continuous"},
        "plant": {"kind": "ideal", "b": B0, "order": 2}})
    assert s["margins"]["verdict"] == "stable"
    assert "L has 3 integrator(s)" in text and "conditionally stable" in text
    assert "Stability is decided from the closed-loop poles." in text
    assert f"normalized by {WC:.4g} rad/s" in text
    assert "paper" not in text and "Resolution of the measured data" not in text
