"""Reference-tracking maps r -> y, r -> e with and without feedforward: ``margins`` and helpers.

References are computed here independently: the ideal continuous loop of LADRC tracks with
``T_ry = wc^2 / (s + wc)^2`` (Tian & Gao 2007; the separation of observer and controller on
``b / s^2`` with ``b = b0``), and the sampled loop is simulated below with its own current
estimator (Miklosovic, Radke & Gao 2006, the gains of the design's documentation).
"""

import json
import math

import numpy as np
import pytest

from adrc_design.cli import main
from adrc_design.paper import constants as paper
from adrc_design.paper import paper_design
from adrc_design.report.frequency import (
    ROUNDOFF,
    TrackingErrorGain,
    check_tracking_frequency,
    plot_tracking_maps,
    tracking_error_gain,
    tracking_maps,
)
from analysis import ideal_plant


def _json(capsys, *argv):
    assert main(["margins", "--json", *argv]) == 0
    return json.loads(capsys.readouterr().out)


def _ideal_error(f_hz, wc):
    s = 2j * math.pi * f_hz
    return abs(1 - wc ** 2 / (s + wc) ** 2)


def test_continuous_paper_design_none_is_the_ideal_loop_and_exact_tracks(capsys):
    d = _json(capsys)
    g = d["tracking_error_gain"]
    assert d["feedforward"] == "exact" and g["frequency_hz"] == paper.FREQUENCY
    ref = _ideal_error(paper.FREQUENCY, paper.WC)
    # |1 - wc^2/(jw + wc)^2| at 20 kHz with wc = 4e7/9: about 5.65 %
    assert 0.056 < ref < 0.057
    assert g["none"] == pytest.approx(ref, rel=1e-9)
    # b = b0 and exact derivatives: T_ry = 1, e = 0 up to round-off
    assert g["exact"] < ROUNDOFF
    # another frequency, another closed form
    g2 = _json(capsys, "--tracking-frequency", "1e5", "--feedforward", "none")["tracking_error_gain"]
    assert set(g2) == {"frequency_hz", "none"}
    assert g2["none"] == pytest.approx(_ideal_error(1e5, paper.WC), rel=1e-9)


def _simulate_error_amplitude(design, f_hz, feedforward, periods=2):
    """Steady-state ``|e/r|`` of the sampled loop on ``b0/s^2`` for ``r = sin(w t)``.

    Own implementation: ZOH double integrator, current estimator with the closed-form gains
    ``L_c = [1 - beta^3, 3/(2h) (1-beta)^2 (1+beta), (1-beta)^3/h^2]``, ``beta = exp(-wo h)``,
    continuous controller gains ``[wc^2, 2 wc]``.
    """
    h, b0, wo, wc = design.h, design.b0, design.wo, design.wc
    be = math.exp(-wo * h)
    l1, l2, l3 = 1 - be ** 3, 1.5 / h * (1 - be) ** 2 * (1 + be), (1 - be) ** 3 / h ** 2
    k1, k2 = wc ** 2, 2 * wc
    w = 2 * math.pi * f_hz
    n = round(periods / (f_hz * h))
    x1 = x2 = 0.0
    z1 = z2 = z3 = 0.0
    u = 0.0
    e = np.empty(n)
    for k in range(n):
        t = k * h
        r, r1, r2 = math.sin(w * t), w * math.cos(w * t), -w * w * math.sin(w * t)
        y = x1
        # predict with the applied input, then correct with the new measurement
        p1 = z1 + h * z2 + h * h / 2 * z3 + b0 * h * h / 2 * u
        p2 = z2 + h * z3 + b0 * h * u
        p3 = z3
        innov = y - p1
        z1, z2, z3 = p1 + l1 * innov, p2 + l2 * innov, p3 + l3 * innov
        if feedforward:
            u0 = k1 * (r - z1) + k2 * (r1 - z2) + r2
        else:
            u0 = k1 * (r - z1) - k2 * z2
        u = (u0 - z3) / b0
        e[k] = r - y
        x1, x2 = x1 + h * x2 + b0 * h * h / 2 * u, x2 + b0 * h * u
    last = slice(n // periods * (periods - 1), n)
    t = np.arange(n)[last] * h
    M = np.column_stack([np.sin(w * t), np.cos(w * t)])
    c, *_ = np.linalg.lstsq(M, e[last], rcond=None)
    return float(np.hypot(*c))


def test_discrete_paper_design_against_own_simulation(capsys):
    d = _json(capsys, "--h", "1e-8")
    g = d["tracking_error_gain"]
    design = paper_design(h=1e-8)
    # 20 kHz at h = 10 ns: 5000 samples a period, the transients (poles <= 0.956) long gone
    none = _simulate_error_amplitude(design, paper.FREQUENCY, False)
    exact = _simulate_error_amplitude(design, paper.FREQUENCY, True)
    assert g["none"] == pytest.approx(none, rel=1e-4)
    assert g["exact"] == pytest.approx(exact, rel=1e-3)
    # sampling: close to the continuous ideal without feedforward; the exact feedforward leaves
    # only the sampled observer's error, five decades smaller
    assert g["none"] == pytest.approx(_ideal_error(paper.FREQUENCY, paper.WC), rel=1e-3)
    assert 1e-7 < g["exact"] < 1e-5 and g["none"] / g["exact"] > 1e4


def test_feedforward_leaves_every_margin_unchanged(capsys):
    base = _json(capsys, "--h", "1e-8", "--feedforward", "none")
    for ff in ("exact", "preview", "td"):
        d = _json(capsys, "--h", "1e-8", "--feedforward", ff)
        for k in ("phase_margin_deg", "gain_margins", "delay_margin_s", "ms", "b_ratio_stable"):
            assert d[k] == base[k]
        assert set(d["tracking_error_gain"]) == {"frequency_hz", "none", ff}
        assert d["tracking_error_gain"][ff] < d["tracking_error_gain"]["none"] / 50
    out_args = ["margins", "--h", "1e-8", "--feedforward", "preview"]
    assert main(out_args) == 0
    out = capsys.readouterr().out
    assert "|e/r| at 20000 Hz: none 0.0565" in out and "preview" in out
    assert "every margin above are the same" in out


def test_controller_tuning_discrete_reaches_the_design(capsys):
    c = _json(capsys, "--h", "1e-8")
    d = _json(capsys, "--h", "1e-8", "--controller-tuning", "discrete")
    assert d["design"]["controller_tuning"] == "discrete"
    # other gains, other loop: the margins move, a little (wc h = 0.044)
    assert d["phase_margin_deg"] != c["phase_margin_deg"]
    assert abs(d["phase_margin_deg"] - c["phase_margin_deg"]) < 2
    ref = tracking_error_gain(paper_design(h=1e-8).replace(controller_tuning="discrete"),
                              ideal_plant(paper.B, 2), paper.FREQUENCY, "exact")
    # the CLI's wc = wo/3 and the paper's 4e7/9 differ in the last bit
    assert d["tracking_error_gain"] == pytest.approx(ref.to_dict(), rel=1e-9)


@pytest.mark.parametrize("argv, match", [
    (["--tracking-frequency", "nan"], "--tracking-frequency must be finite"),
    (["--tracking-frequency", "inf"], "--tracking-frequency must be finite"),
    (["--tracking-frequency", "-inf"], "--tracking-frequency must be finite"),
    (["--tracking-frequency", "0"], "--tracking-frequency must be finite and > 0"),
    (["--tracking-frequency", "-2e4"], "--tracking-frequency must be finite and > 0"),
    (["--tracking-frequency", "1e300"], "--tracking-frequency must be"),
    (["--tracking-frequency", "1e-9"], "--tracking-frequency must be >="),
    (["--tracking-frequency", "abc"], "--tracking-frequency"),
    (["--tracking-frequency", "2e4", "3"], "unrecognized"),
    (["--h", "1e-8", "--tracking-frequency", "5e7"], "Nyquist"),
    (["--controller-tuning", "discrete"], "--controller-tuning discrete needs"),
    (["--controller-tuning", "fast"], "--controller-tuning"),
    (["--feedforward", "preview"], "--feedforward preview needs"),
    (["--feedforward", "magic"], "--feedforward"),
    (["--h", "1e-7", "--feedforward", "td"], "--feedforward td"),
])
def test_bad_new_options_exit_2_with_one_line(capsys, argv, match):
    try:
        status = main(["margins", *argv])
    except SystemExit as exc:  # argparse's own refusals (type, choice) exit from the parser
        status = exc.code
    assert status == 2
    cap = capsys.readouterr()
    assert match in cap.err and len(cap.err.strip().splitlines()) == 1 and cap.out == ""


def test_default_frequency_out_of_range_is_a_note_and_frd_is_skipped(capsys, tmp_path):
    # the user's own design: the paper's 20 kHz reference is not applied to it (the option asks)
    d = _json(capsys, "--wo", "1e3", "--b0", "1", "--h", "1e-4")
    assert d["tracking_error_gain"] is None
    assert any("no reference frequency for this design and plant (--b0, --wo given" in n
               and "give --tracking-frequency" in n for n in d["notes"])
    # ... nor to the paper's design on the user's own plant, nor with another b0 alone
    for argv in (["--plant-tf", "2e9,1e14", "1,4000,9.03e8,9e11"], ["--b0", "1e10"]):
        d = _json(capsys, *argv)
        assert d["tracking_error_gain"] is None, argv
        assert any(f"({argv[0]} given" in n for n in d["notes"]), argv
    # given, it is computed at that frequency for any design (h = 1e-4: Nyquist 5 kHz)
    d = _json(capsys, "--wo", "1e3", "--b0", "1", "--h", "1e-4", "--tracking-frequency", "10")
    assert d["tracking_error_gain"]["frequency_hz"] == 10.0
    # a measured plant: the maps need a model
    w = np.geomspace(1e5, 1e8, 60)
    P = paper.B / (1j * w) ** 2
    f = tmp_path / "p.csv"
    f.write_text("freq_hz,re,im\n" + "".join(f"{wi / (2 * math.pi):.17g},{p.real:.17g},{p.imag:.17g}\n"
                                             for wi, p in zip(w, P)))
    d = _json(capsys, "--plant-frd", str(f), "--plant-integrators", "2")  # b/s^2: 2
    assert d["tracking_error_gain"] is None
    assert any("measured response" in n for n in d["notes"])


def test_library_helpers():
    design = paper_design(h=1e-8)
    with pytest.raises(TypeError, match="freq"):
        check_tracking_frequency(design, "2e4", "freq")
    with pytest.raises(TypeError, match="freq"):
        check_tracking_frequency(design, True, "freq")
    g = TrackingErrorGain(2e4, "none", 0.05, None, 0.999, None)
    assert g.to_dict() == {"frequency_hz": 2e4, "none": 0.05}
    assert g.text() == "|e/r| at 20000 Hz: none 0.05"
    # one sample of computation delay enters r -> e too (the loop changes)
    P = ideal_plant(paper.B, 2)
    g0 = tracking_error_gain(design, P, 2e4, "exact")
    g1 = tracking_error_gain(design, P, 2e4, "exact", extra_delay=1)
    assert g1.with_feedforward != g0.with_feedforward
    maps = [tracking_maps(design, P, ff, omega=np.geomspace(1e4, 1e8, 30))
            for ff in ("none", "exact")]
    fig = plot_tracking_maps(maps, marker_hz=2e4)
    assert len(fig.axes) == 2 and len(fig.axes[1].get_lines()) == 4  # 2 maps, marker, floor
    import matplotlib.pyplot as plt

    plt.close(fig)
