"""Identification of n and b from a frequency response and a step response, and of a Preisach
density from FORCs (adrc_design.identify), on synthetic stages whose true values are known in
closed form."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from adrc_design.identify import (
    FRD_RESIDUAL_BOUND,
    UntrustedIdentificationError,
    find_features,
    identify_forc,
    identify_frd,
    identify_step,
    repeated_integrals,
)
from adrc_design.measured import ForcMeasurement, MeasuredFRD, StepResponse
from sim.actuator import PiezoParameters, linearize_ss
from sim.hysteresis import PreisachModel

# a stage unlike the paper's: 7 kHz primary resonance, b = 5e9, elastic harmonic 25/29 kHz
STAGE = PiezoParameters(b=5e9, wn=2 * math.pi * 7e3, harmonic_zero=2 * math.pi * 25e3,
                        harmonic_zero_damping=0.02, harmonic_pole=2 * math.pi * 29e3,
                        harmonic_pole_damping=0.015, elastic_harmonic=True)
#: P(s) s^2 -> b (wp/wz)^2 as s -> infinity: the unit-DC-gain harmonic's high-frequency gain
B_HF = STAGE.b * (STAGE.harmonic_pole / STAGE.harmonic_zero) ** 2


def _frd(sys, f_lo=100.0, f_hi=5e5, n=400, noise=0.01, seed=0, delay=0.0):
    w = 2 * np.pi * np.geomspace(f_lo, f_hi, n)
    P = np.asarray(sys.frequency_response(w).complex).ravel() * np.exp(-1j * w * delay)
    g = np.random.default_rng(seed)
    P = P * (1 + noise * (g.standard_normal(n) + 1j * g.standard_normal(n)) / math.sqrt(2))
    return MeasuredFRD(omega=w, response=P)


def _step(sys, *, dt=1e-7, T=1e-4, t0=1e-5, u0=0.2, noise=0.0, seed=0, impulse=False):
    t = np.arange(0, T, dt)
    u = np.where(t >= t0 - 1e-15, u0, 0.0)
    if impulse:
        u = np.where(t < t0 + 5 * dt, u, 0.0)
    r = control.forced_response(control.c2d(control.ss(sys), dt, "zoh"), T=t, U=u)
    y = np.asarray(r.outputs).ravel() + 0.3  # an offset at rest
    return StepResponse(t=t, u=u, y=y + noise * np.random.default_rng(seed).standard_normal(t.size))


@pytest.fixture(scope="module")
def stage_ss():
    return linearize_ss(STAGE)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_frd_recovers_b_within_2_percent(stage_ss, seed):
    r = identify_frd(_frd(stage_ss, noise=0.01, seed=seed))
    assert r.trusted, r.reasons
    assert r.order == 2
    assert abs(r.b / B_HF - 1) < 0.02
    # the band starts BAND_SEPARATION above the highest feature, the harmonic's pole pair
    assert r.band_rad_s[0] == pytest.approx(3 * max(r.resonances_rad_s))
    assert r.residual < FRD_RESIDUAL_BOUND and r.points >= 6


def test_frd_features_are_the_plant_poles_and_zeros(stage_ss):
    P = _frd(stage_ss, noise=0.0, n=2000)
    res, anti = find_features(P.omega, P.response, 2)
    poles = np.sort(np.abs(np.imag(control.poles(stage_ss))))[::2]
    zeros = np.sort(np.abs(np.imag(control.zeros(stage_ss))))[::2]
    np.testing.assert_allclose(res, poles, rtol=0.005)
    np.testing.assert_allclose(anti, zeros, rtol=0.005)


def test_frd_order_sign_and_delay():
    sys3 = control.tf([1e12], [1, 2e3, 1e6, 0])  # b = 1e12, relative degree 3
    r = identify_frd(_frd(sys3, f_lo=1.0, f_hi=1e5, noise=0.005))
    assert r.trusted and r.order == 3 and abs(r.b / 1e12 - 1) < 0.02
    neg = identify_frd(_frd(-sys3, f_lo=1.0, f_hi=1e5, noise=0.005))
    assert neg.trusted and abs(neg.b / -1e12 - 1) < 0.02
    d = identify_frd(_frd(sys3, f_lo=1.0, f_hi=1e5, noise=0.0, delay=3e-6))
    assert d.delay_s == pytest.approx(3e-6, rel=0.02) and abs(d.b / 1e12 - 1) < 0.01


def test_frd_untrusted_cases_say_why(stage_ss):
    # data ending 1.4 x above the harmonic's resonance: no asymptote measured
    short = identify_frd(_frd(stage_ss, f_hi=4e4))
    assert not short.trusted and short.b is None
    assert any("high-frequency asymptote is not measured" in x for x in short.reasons)
    with pytest.raises(UntrustedIdentificationError, match="not measured"):
        short.require_trusted()
    with pytest.raises(UntrustedIdentificationError, match="no gain"):
        short.model()
    data = _frd(stage_ss)
    out = identify_frd(data, band=(1e6, 1e8))
    assert not out.trusted and any("outside the measured range" in x for x in out.reasons)
    low = identify_frd(data, band=(1e4, 1e5), order=2)
    assert not low.trusted and any("inside the band" in x for x in low.reasons)
    wrong = identify_frd(data, order=3)
    assert not wrong.trusted and any("dB/decade" in x for x in wrong.reasons)


def test_frd_model_and_dict(stage_ss):
    r = identify_frd(_frd(stage_ss, noise=0.0))
    m = r.model()
    w = 1e7
    assert abs(complex(m(1j * w)) * (1j * w) ** 2 - r.b) < 1e-9 * r.b
    d = r.to_dict()
    for key in ("order", "b", "band_rad_s", "residual", "trusted", "reasons"):
        assert key in d
    assert d["trusted"] is True and d["reasons"] == []


def test_frd_accepts_python_control_frd(stage_ss):
    P = _frd(stage_ss, noise=0.0)
    a = identify_frd(P)
    b = identify_frd(control.frd(P.response, P.omega))
    assert a.b == pytest.approx(b.b, rel=1e-12)
    with pytest.raises(TypeError, match="frd must be"):
        identify_frd([1, 2, 3])
    with pytest.raises(ValueError, match="band"):
        identify_frd(P, band=(10.0, 1.0))
    with pytest.raises(ValueError, match="order"):
        identify_frd(P, order=0)


def test_repeated_integrals_exact_for_held_input():
    t = np.sort(np.random.default_rng(0).uniform(0, 1, 40))
    t[0] = 0.0
    ones = repeated_integrals(t, np.ones_like(t), [1, 2, 3])
    np.testing.assert_allclose(ones[2], t**2 / 2, atol=1e-15)
    np.testing.assert_allclose(ones[3], t**3 / 6, atol=1e-15)
    # a held input that switches: I^1 is the exact area under the staircase
    u = np.random.default_rng(1).normal(size=t.size)
    area = np.concatenate([[0.0], np.cumsum(u[:-1] * np.diff(t))])
    np.testing.assert_allclose(repeated_integrals(t, u, [1])[1], area, atol=1e-14)


@pytest.mark.parametrize("seed", [0, 1])
def test_step_recovers_b_within_5_percent(stage_ss, seed):
    # sensor noise 1e-4 of the largest excursion, 10 MHz sampling (the early response must
    # resolve times below 1/w of the harmonic at 29 kHz)
    s = _step(stage_ss, noise=1e-4, seed=seed)
    r = identify_step(s)
    assert r.trusted, r.reasons
    assert r.order == 2 and abs(r.b / B_HF - 1) < 0.05
    assert r.window_s[0] == pytest.approx(1e-5) and r.window_s[1] > r.window_s[0]
    assert r.correction <= 0.1


def test_step_order_one_and_impulse():
    first = control.tf([2e4], [1, 1e3])  # y' = 2e4 u - 1e3 y: n = 1, b = 2e4
    r = identify_step(_step(first, dt=1e-6, T=2e-3, t0=1e-4, noise=1e-6))
    assert r.trusted and r.order == 1 and abs(r.b / 2e4 - 1) < 0.02
    second = linearize_ss(PiezoParameters(b=5e9, wn=2 * math.pi * 7e3))
    imp = identify_step(_step(second, impulse=True, noise=1e-7))
    assert imp.trusted, imp.reasons
    assert imp.order == 2 and abs(imp.b / 5e9 - 1) < 0.05


def test_step_noisy_or_bad_window_is_untrusted(stage_ss):
    r = identify_step(_step(stage_ss, noise=3e-2))
    assert not r.trusted and any("uncertain" in x for x in r.reasons)
    with pytest.raises(UntrustedIdentificationError, match="uncertain"):
        r.require_trusted()
    s = _step(stage_ss)
    out = identify_step(s, window=(0.0, 2e-5))
    assert not out.trusted and any("before the response can start" in x for x in out.reasons)
    few = identify_step(s, window=(1e-5, 1.05e-5))  # 6 samples
    assert few.b is None and any("a fit needs" in x for x in few.reasons)
    with pytest.raises(ValueError, match="never changes"):
        identify_step(StepResponse(t=np.arange(10.0), u=np.zeros(10), y=np.arange(10.0)))


def _measure(model, d, noise, seed=0):
    """FORCs of ``model`` at the grid inputs ``d``, by simulating each curve."""
    n = d.size - 1
    f = np.full((n, n + 1), np.nan)
    g = np.random.default_rng(seed)
    for i in range(n):
        path = np.concatenate([[-2.0, d[i + 1]], d[i + 1::-1]])
        y = model.apply(path, model.new_state())[2:]
        js = np.arange(i + 1, -1, -1)
        f[i, js] = y + noise * g.standard_normal(js.size)
    return f


ASYM = dict(n=100, r_width=0.25, s_center=0.15, s_width=0.4, saturation=0.5)


def test_forc_exact_on_its_grid_matches_from_forc():
    model = PreisachModel.gaussian(n=12, s_center=0.2)
    from sim.hysteresis import measure_forc

    forc = measure_forc(model)
    r = identify_forc(ForcMeasurement(inputs=forc.descent_inputs, outputs=forc.outputs))
    assert r.method == "exact" and r.trusted and r.residual < 1e-12
    np.testing.assert_allclose(r.model.weights, PreisachModel.from_forc(forc).weights, atol=1e-14)


def test_forc_noisy_asymmetric_density():
    true = PreisachModel.gaussian(**ASYM)
    d = np.linspace(-1.0, 1.0, 31)
    r = identify_forc(ForcMeasurement(inputs=d, outputs=_measure(true, d, 1e-3)))
    assert r.method == "nnls" and r.trusted, r.reasons
    assert r.negative_weight_fraction > 0.01  # the exact differences would be negative
    assert r.residual < 2e-3  # about the noise (1e-3 of a span near 1)
    assert r.total_weight == pytest.approx(0.5, rel=0.01)
    # on an input off the measured grid the noisy identification follows the true operator as
    # closely as the exact identification of noise-free curves on the same 30-level grid
    u = 0.9 * np.sin(np.linspace(0, 5 * np.pi, 400)) * np.linspace(1, 0.3, 400)
    exact = identify_forc(ForcMeasurement(inputs=d, outputs=_measure(true, d, 0.0)))
    assert exact.method == "exact"

    def rms(m):
        return float(np.sqrt(np.mean((m.apply(u) - true.apply(u)) ** 2)))

    assert rms(r.model) < rms(exact.model) + 2e-3
    assert rms(exact.model) < 0.02  # the grid's own discretization: under 2 % of the range 1
    bad = identify_forc(ForcMeasurement(inputs=d, outputs=_measure(true, d, 5e-2)))
    assert not bad.trusted and any("misses the curves" in x for x in bad.reasons)


def test_forc_residual_is_the_simulated_curves_and_needs_no_relay_matrix():
    """The residual (computed from 2-D prefix sums of the weights) equals the RMS difference to
    the identified model's own curves simulated point by point; and the memory stays that of
    the N x N weights: the (points x relays) matrix of N = 150 would take 2 GB."""
    import tracemalloc

    true = PreisachModel.gaussian(**{**ASYM, "n": 40})
    d = np.linspace(-1.0, 1.0, 21)
    meas = _measure(true, d, 2e-3)
    r = identify_forc(ForcMeasurement(inputs=d, outputs=meas))
    fit = _measure(r.model, d, 0.0)
    ok = np.isfinite(meas)
    span = np.max(meas[ok]) - np.min(meas[ok])
    assert r.residual == pytest.approx(np.sqrt(np.mean((fit[ok] - meas[ok]) ** 2)) / span,
                                       rel=1e-9)
    from sim.hysteresis import measure_forc

    big = measure_forc(PreisachModel.gaussian(n=150, s_center=0.2))
    forc = ForcMeasurement(inputs=big.descent_inputs, outputs=big.outputs)
    tracemalloc.start()
    try:
        res = identify_forc(forc)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert res.trusted and res.residual < 1e-12
    assert peak < 50e6, f"{peak / 1e6:.0f} MB"


def _delayed_step(sys, delay, noise, dt=1e-7):
    s = _step(sys, dt=dt, noise=0.0)
    k = int(round(delay / dt))
    y = np.concatenate([np.full(k, s.y[0]), s.y[:-k]])
    scale = np.max(np.abs(s.y - s.y[0]))
    y = y + noise * scale * np.random.default_rng(3).standard_normal(y.size)
    return StepResponse(t=s.t, u=s.u, y=y)


@pytest.mark.parametrize("delay, noise", [(2e-6, 1e-4), (1e-5, 0.0)])
def test_step_with_a_dead_time_names_it(stage_ss, delay, noise):
    """A dead time the series does not model is named (with the delay that makes the fit
    hold), not blamed on the window or the noise; that delay given, b is the stage's."""
    s = _delayed_step(stage_ss, delay, noise)
    r = identify_step(s)
    assert not r.trusted and len(r.reasons) == 1 and "dead time" in r.reasons[0], r.reasons
    assert r.dead_time_s == pytest.approx(delay, rel=0.05)
    again = identify_step(s, delay=r.dead_time_s)
    assert again.trusted and again.order == 2 and abs(again.b / B_HF - 1) < 0.05


def test_step_without_dead_time_names_none(stage_ss):
    noisy = identify_step(_step(stage_ss, noise=3e-2))
    assert not noisy.trusted and noisy.dead_time_s is None
    assert not any("dead time" in x for x in noisy.reasons)


# --------------------------------------------------------------------------- the verb
def _write_frd(path, data):
    with open(path, "w") as fh:
        fh.write("omega_rad_s,re,im\n")
        for w, z in zip(data.omega, data.response):
            fh.write(f"{w:.17g},{z.real:.17g},{z.imag:.17g}\n")


def _cli(capsys, *argv):
    import json

    from adrc_design.cli import main

    code = main(["identify", *argv])
    out = capsys.readouterr()
    return code, (json.loads(out.out) if "--json" in argv and out.out else out.out), out.err


def test_cli_identify_frd_step_forc(capsys, tmp_path, stage_ss):
    _write_frd(tmp_path / "frd.csv", _frd(stage_ss))
    code, d, err = _cli(capsys, "--frd", str(tmp_path / "frd.csv"), "--json")
    assert code == 0, err
    for key in ("order", "b", "band_rad_s", "residual", "trusted", "reasons"):
        assert key in d
    assert d["trusted"] is True and abs(d["b"] / B_HF - 1) < 0.02
    s = _step(stage_ss, noise=1e-4)
    (tmp_path / "step.csv").write_text("t,u,y\n" + "\n".join(
        f"{a:.17g},{b:.17g},{c:.17g}" for a, b, c in zip(s.t, s.u, s.y)))
    code, d, err = _cli(capsys, "--step", str(tmp_path / "step.csv"), "--json")
    assert code == 0 and "window_s" in d and abs(d["b"] / B_HF - 1) < 0.05
    code, text, err = _cli(capsys, "--step", str(tmp_path / "step.csv"))
    assert code == 0 and "trusted         yes" in text


def test_cli_identify_untrusted_exit_1_and_json_says_why(capsys, tmp_path, stage_ss):
    _write_frd(tmp_path / "short.csv", _frd(stage_ss, f_hi=4e4))
    code, d, err = _cli(capsys, "--frd", str(tmp_path / "short.csv"), "--json")
    assert code == 1
    assert d["trusted"] is False and d["b"] is None and d["reasons"]
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and "cannot be trusted" in lines[0]
    _write_frd(tmp_path / "frd.csv", _frd(stage_ss))
    code, d, err = _cli(capsys, "--frd", str(tmp_path / "frd.csv"), "--band", "1e6", "1e8",
                        "--json")
    assert code == 1 and d["b"] is None and d["b_fit"] is not None
    assert any("outside the measured range" in r for r in d["reasons"])


@pytest.mark.parametrize("argv, match", [
    (["--frd", "x.csv", "--band", "2", "1"], "--band must satisfy"),
    (["--step", "x.csv", "--band", "1", "2"], "--band applies to --frd only"),
    (["--frd", "x.csv", "--order", "0"], "--order must be an integer"),
    (["--forc", "x.csv", "--order", "2"], "--order does not apply"),
    (["--frd", "x.csv"], "cannot read the file"),
])
def test_cli_identify_refuses(capsys, tmp_path, argv, match):
    argv = [a.replace("x.csv", str(tmp_path / "x.csv")) for a in argv]
    code, _, err = _cli(capsys, *argv)
    assert code == 2 and match in err and len(err.strip().splitlines()) == 1


def test_cli_identify_malformed_file_names_line_and_column(capsys, tmp_path):
    (tmp_path / "bad.csv").write_text("freq_hz,re,im\n1,1,0\n2,1,0\n-3,1,0\n4,1,0\n")
    code, _, err = _cli(capsys, "--frd", str(tmp_path / "bad.csv"))
    assert code == 2 and "line 4, column 'freq_hz': negative frequency" in err
    (tmp_path / "bad_forc.csv").write_text("alpha,beta,y\n0,0,1\n0,-1,x\n")
    code, _, err = _cli(capsys, "--forc", str(tmp_path / "bad_forc.csv"))
    assert code == 2 and "line 3, column 'y': not a number" in err


def test_cli_identify_step_dead_time_suggests_delay(capsys, tmp_path, stage_ss):
    s = _delayed_step(stage_ss, 2e-6, 1e-4)
    (tmp_path / "step.csv").write_text("t,u,y\n" + "\n".join(
        f"{a:.17g},{b:.17g},{c:.17g}" for a, b, c in zip(s.t, s.u, s.y)))
    code, _, err = _cli(capsys, "--step", str(tmp_path / "step.csv"))
    lines = [x for x in err.splitlines() if x.strip()]
    assert code == 1 and len(lines) == 1, lines  # no numpy warning before it
    assert "dead time" in lines[0]
    given = float(lines[0].split("(give --delay ")[1].rstrip(")"))
    assert given == pytest.approx(2e-6, rel=0.05)
