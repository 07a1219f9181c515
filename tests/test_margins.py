"""Margins of LADRC loops: independent cross-checks, scaling law, stability boundaries."""

import json
import math

import control
import numpy as np
import pytest
import sympy as sp
from scipy.optimize import brentq, minimize_scalar

from analysis import ideal_plant, loops, margins

WO_PAPER = 4e7 / 3
WC_PAPER = 4e7 / 9
B0_PAPER = 1.78e10


# --- an independent computation, written here -------------------------------------------
def _normalized_loop_tf(k, p_on, n=2):
    """Exact L(s) at ω_c = 1, ω_o = k, b0 = b = 1 from the LADRC equations (sympy)."""
    s = sp.symbols("s")
    wo, wc = sp.Integer(k), sp.Integer(1)
    A = sp.zeros(n + 1)
    for i in range(n):
        A[i, i + 1] = 1
    B = sp.zeros(n + 1, 1)
    B[n - 1] = 1
    C = sp.zeros(1, n + 1)
    C[0] = 1
    L = sp.Matrix([sp.binomial(n + 1, i) * wo**i for i in range(1, n + 2)])
    kk = [sp.binomial(n, i - 1) * wc ** (n - i + 1) for i in range(1, n + 1)]
    Kz = sp.Matrix([[*kk, 1]])
    Dy = 0
    if p_on == "measured":
        Kz[0] = 0
        Dy = -kk[0]
    Ac = A - L * C - B * Kz
    # u_y(s) = (-Kz (sI - Ac)^-1 (L + B Dy) + Dy) y ;  C_y = -u_y / y
    Cy = -((-Kz * (s * sp.eye(n + 1) - Ac).inv() * (L + B * Dy))[0] + Dy)
    Ls = sp.cancel(sp.together(Cy / s**n))
    num, den = sp.fraction(Ls)
    return (np.array(sp.Poly(num, s).all_coeffs(), dtype=float),
            np.array(sp.Poly(den, s).all_coeffs(), dtype=float))


def _independent_margins(num, den):
    """Dense grid (2e5 points) + Brent refinement on |L| = 1 and on Im L = 0 (Re L < 0)."""
    w = np.geomspace(1e-3, 1e3, 200_001)
    Lw = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)

    def L(x):
        return np.polyval(num, 1j * x) / np.polyval(den, 1j * x)

    g = np.log(np.abs(Lw))
    idx = np.nonzero(np.sign(g[:-1]) != np.sign(g[1:]))[0]
    gc = [brentq(lambda x: np.log(abs(L(x))), w[i], w[i + 1], xtol=1e-15) for i in idx]
    pm = [math.degrees(np.angle(L(x)) % (2 * np.pi) - np.pi) for x in gc]
    im = Lw.imag
    idx = np.nonzero((np.sign(im[:-1]) != np.sign(im[1:])) & (Lw.real[:-1] < 0))[0]
    pc = [brentq(lambda x: L(x).imag, w[i], w[i + 1], xtol=1e-15) for i in idx]
    gm_db = [-20 * np.log10(abs(L(x))) for x in pc]
    S = 1 / np.abs(1 + Lw)
    i = int(np.argmax(S))
    res = minimize_scalar(lambda x: -1 / abs(1 + L(x)), bounds=(w[i - 1], w[i + 1]),
                          method="bounded", options={"xatol": 1e-13})
    return {"gc": gc, "pm": pm, "pc": pc, "gm_db": gm_db, "ms": -res.fun}


@pytest.mark.parametrize("k", [2, 3, 5, 10])
@pytest.mark.parametrize("p_on", ["estimate", "measured"])
def test_margins_match_independent_computation_at_paper_scale(k, p_on, ladrc_continuous):
    ref = _independent_margins(*_normalized_loop_tf(k, p_on))
    wc = WC_PAPER
    K = ladrc_continuous(2, B0_PAPER, k * wc, wc, p_on)
    m = margins(loops(K, ideal_plant(B0_PAPER, 2)))
    assert m.closed_loop_stable
    assert len(m.gain_crossovers) == len(ref["gc"]) == 1
    np.testing.assert_allclose(m.crossover_rad_s / wc, ref["gc"][0], rtol=1e-7)
    np.testing.assert_allclose(m.phase_margin_deg, ref["pm"][0], rtol=1e-7)
    # conditionally stable: exactly one decrease and one increase margin (Tian & Gao 2007)
    assert [g.kind for g in m.gain_margins] == ["decrease", "increase"]
    assert len(ref["pc"]) == 2
    np.testing.assert_allclose([g.rad_s / wc for g in m.gain_margins], ref["pc"], rtol=1e-7)
    np.testing.assert_allclose([g.db for g in m.gain_margins], ref["gm_db"], rtol=1e-7)
    np.testing.assert_allclose(m.ms, ref["ms"], rtol=1e-7)


def test_p_term_variants_differ(ladrc_continuous):
    a = margins(loops(ladrc_continuous(2, 1.0, 3.0, 1.0, "estimate"), ideal_plant(1.0, 2)))
    b = margins(loops(ladrc_continuous(2, 1.0, 3.0, 1.0, "measured"), ideal_plant(1.0, 2)))
    assert a.closed_loop_stable and b.closed_loop_stable
    assert abs(a.phase_margin_deg - b.phase_margin_deg) > 0.5
    # the P term on measured y gives C_y a feedthrough: |C S| tends to k1/b0 = wc^2/b0 = 1
    assert a.noise_gain_hf == 0.0 and a.noise_gain_rolloff_db_dec == -20.0
    assert b.noise_gain_hf == pytest.approx(1.0, rel=1e-9)


# --- scaling law and the paper-scale twin ------------------------------------------------
def _scale_free(m, wc, b0):
    return np.array([
        m.phase_margin_deg, m.crossover_rad_s / wc,
        *[g.db for g in m.gain_margins], *[g.rad_s / wc for g in m.gain_margins],
        m.delay_margin_s * wc, m.ms, m.ms_rad_s / wc, m.mt, m.mt_rad_s / wc,
        m.noise_gain_peak * b0 / wc**2, m.noise_gain_peak_rad_s / wc,
        m.ps_peak * wc**2 / b0, *m.b_ratio_stable,
    ])


@pytest.mark.parametrize("p_on", ["estimate", "measured"])
def test_paper_scale_equals_normalized_twin(p_on, ladrc_continuous):
    k = WO_PAPER / WC_PAPER
    paper = margins(loops(ladrc_continuous(2, B0_PAPER, WO_PAPER, WC_PAPER, p_on),
                          ideal_plant(B0_PAPER, 2)))
    twin = margins(loops(ladrc_continuous(2, 1.0, k, 1.0, p_on), ideal_plant(1.0, 2)))
    np.testing.assert_allclose(_scale_free(paper, WC_PAPER, B0_PAPER), _scale_free(twin, 1.0, 1.0),
                               rtol=1e-6)


@pytest.mark.parametrize("wc,b0", [(1e3, 5.0), (7.0, 1e-4), (1e9, 1e15)])
def test_margins_depend_only_on_k(wc, b0, ladrc_continuous):
    k = 4.0
    ref = margins(loops(ladrc_continuous(2, 1.0, k, 1.0), ideal_plant(1.0, 2)))
    m = margins(loops(ladrc_continuous(2, b0, k * wc, wc), ideal_plant(b0, 2)))
    np.testing.assert_allclose(_scale_free(m, wc, b0), _scale_free(ref, 1.0, 1.0), rtol=1e-6)


def test_frequency_scale_choice_does_not_change_results(ladrc_continuous):
    K = ladrc_continuous(2, B0_PAPER, WO_PAPER, WC_PAPER)
    a = margins(loops(K, ideal_plant(B0_PAPER, 2)))
    b = margins(loops(K, ideal_plant(B0_PAPER, 2), frequency_scale=WC_PAPER))
    c = margins(loops(K, ideal_plant(B0_PAPER, 2), frequency_scale=1e3 * WO_PAPER))
    for m in (b, c):
        np.testing.assert_allclose(_scale_free(m, WC_PAPER, B0_PAPER),
                                   _scale_free(a, WC_PAPER, B0_PAPER), rtol=1e-6)


def test_agrees_with_python_control_on_the_twin(ladrc_continuous):
    lp = loops(ladrc_continuous(2, 1.0, 3.0, 1.0), ideal_plant(1.0, 2))
    m = margins(lp)
    gm, pm, _sm, wpc, wgc, _wms = control.stability_margins(lp.L)
    assert pm == pytest.approx(m.phase_margin_deg, rel=1e-6)
    assert wgc == pytest.approx(m.crossover_rad_s, rel=1e-6)
    # python-control reports one of the two gain margins; it must be one of ours
    assert min(abs(20 * np.log10(gm) - g.db) for g in m.gain_margins) < 1e-6
    assert min(abs(wpc - g.rad_s) for g in m.gain_margins) < 1e-6


# --- the plant-gain interval is where closed-loop poles cross the boundary ---------------
@pytest.mark.parametrize("p_on", ["estimate", "measured"])
def test_b_ratio_ends_put_poles_on_imaginary_axis(p_on, ladrc_continuous):
    wc = WC_PAPER
    lp = loops(ladrc_continuous(2, B0_PAPER, 3 * wc, wc, p_on), ideal_plant(B0_PAPER, 2))
    lo, hi = margins(lp).b_ratio_stable
    assert 0 < lo < 1 < hi < math.inf
    for rho in (lo, hi):
        p = lp.with_plant_gain(rho).closed_loop_poles() / wc
        assert abs(np.max(p.real)) < 1e-7
        assert lp.with_plant_gain(rho * (1 - 1e-4)).is_stable() == (rho == hi)
        assert lp.with_plant_gain(rho * (1 + 1e-4)).is_stable() == (rho == lo)


@pytest.mark.parametrize("h", [1e-8, 5e-8])
def test_b_ratio_ends_put_poles_on_unit_circle_discrete(h, ladrc_discrete):
    K, _ = ladrc_discrete(2, B0_PAPER, WO_PAPER, WC_PAPER, h)
    lp = loops(K, ideal_plant(B0_PAPER, 2))
    m = margins(lp)
    lo, hi = m.b_ratio_stable
    assert 0 < lo < 1 < hi < math.inf
    for rho in (lo, hi):
        z = lp.with_plant_gain(rho).closed_loop_poles()
        assert abs(np.max(np.abs(z)) - 1.0) < 1e-9
        assert lp.with_plant_gain(rho * (1 - 1e-4)).is_stable() == (rho == hi)
        assert lp.with_plant_gain(rho * (1 + 1e-4)).is_stable() == (rho == lo)


def test_unstable_design_is_reported(ladrc_continuous):
    # b = 10 b0 lies above the increase margin (+12.9 dB, factor 4.44) of k = 3
    K = ladrc_continuous(2, B0_PAPER, WO_PAPER, WC_PAPER)
    m = margins(loops(K, ideal_plant(10 * B0_PAPER, 2)))
    assert not m.closed_loop_stable
    assert np.max(m.closed_loop_poles.real) > 0
    assert m.delay_margin_s is None and m.b_ratio_stable is None
    # margins are still computed: the stable interval moved by the factor 10
    nominal = margins(loops(K, ideal_plant(B0_PAPER, 2))).b_ratio_stable
    (lo, hi), = m.b_ratio_stable_intervals
    np.testing.assert_allclose([lo, hi], np.array(nominal) / 10, rtol=1e-6)
    assert [g.kind for g in m.gain_margins] == ["decrease", "decrease"]
    d = m.to_dict()
    assert d["closed_loop_stable"] is False and d["b_ratio_stable"] is None
    json.dumps(d, allow_nan=False)


# --- discrete time ----------------------------------------------------------------------
@pytest.mark.parametrize("p_on", ["estimate", "measured"])
def test_discrete_converges_to_continuous(p_on, ladrc_continuous, ladrc_discrete):
    cont = margins(loops(ladrc_continuous(2, 1.0, 3.0, 1.0, p_on), ideal_plant(1.0, 2)))
    errs = []
    for h in (1e-1, 1e-2, 1e-3):
        K, _ = ladrc_discrete(2, 1.0, 3.0, 1.0, h, p_on)
        d = margins(loops(K, ideal_plant(1.0, 2)))
        assert d.closed_loop_stable
        assert [g.kind for g in d.gain_margins] == ["decrease", "increase"]
        e = _scale_free(d, 1.0, 1.0) - _scale_free(cont, 1.0, 1.0)
        idx = [0, 1, 2, 3, 7, 9]  # PM, crossover, both GMs, Ms, Mt
        errs.append(np.max(np.abs(e[idx] / _scale_free(cont, 1.0, 1.0)[idx])))
    assert errs[-1] < 2e-3
    assert errs[0] > errs[1] > errs[2]  # first order in h


def test_extra_delay_of_one_sample_rotates_phase_by_w_h(ladrc_discrete):
    h = 1e-8
    K, _ = ladrc_discrete(2, B0_PAPER, WO_PAPER, WC_PAPER, h)
    a = margins(loops(K, ideal_plant(B0_PAPER, 2)))
    b = margins(loops(K, ideal_plant(B0_PAPER, 2), extra_delay=1))
    # |L| unchanged, so the same crossover; the phase loses w h there
    assert b.crossover_rad_s == pytest.approx(a.crossover_rad_s, rel=1e-9)
    assert b.phase_margin_deg == pytest.approx(
        a.phase_margin_deg - math.degrees(a.crossover_rad_s * h), rel=1e-9)
    assert b.delay_margin_s == pytest.approx(a.delay_margin_s - h, rel=1e-9)


def test_discrete_paper_design_has_no_spurious_nyquist_margin(ladrc_discrete):
    # the ZOH of b/s^2 has a zero at z = -1: L(-1) = 0, which is not a phase crossover
    K, _ = ladrc_discrete(2, B0_PAPER, WO_PAPER, WC_PAPER, 1e-8)
    m = margins(loops(K, ideal_plant(B0_PAPER, 2)))
    assert [g.kind for g in m.gain_margins] == ["decrease", "increase"]
    assert all(g.rad_s < math.pi / 1e-8 for g in m.gain_margins)


# --- peaks and JSON ----------------------------------------------------------------------
def test_ms_is_inverse_distance_to_minus_one(ladrc_continuous):
    lp = loops(ladrc_continuous(2, B0_PAPER, 5 * WC_PAPER, WC_PAPER), ideal_plant(B0_PAPER, 2))
    m = margins(lp)
    w = np.geomspace(1e-2, 1e2, 400_001) * WC_PAPER
    dist = np.min(np.abs(1 + lp.frequency_response("L", w)))
    assert m.ms == pytest.approx(1 / dist, rel=1e-8)
    Tw = np.abs(lp.frequency_response("T", w))
    assert m.mt == pytest.approx(Tw.max(), rel=1e-8)


def test_resonant_plant_peak_not_missed(ladrc_continuous):
    # lightly damped plant: PS peaks at the resonance; the grid refinement must catch it
    wn, zeta = 50.0, 1e-4
    P = control.tf([wn**2], [1, 2 * zeta * wn, wn**2]) * control.tf([1], [1, 0, 0])
    K = ladrc_continuous(2, 1.0, 3.0, 1.0)
    m = margins(loops(K, P))
    lp = m.loops
    w = wn * (1 + np.linspace(-5 * zeta, 5 * zeta, 200_001))
    peak = np.abs(lp.frequency_response("CS", w)).max()
    assert m.noise_gain_peak >= peak * (1 - 1e-9)


def test_json_conventions(ladrc_continuous):
    lp = loops(ladrc_continuous(1, 1.0, 3.0, 1.0), ideal_plant(1.0, 1))
    m = margins(lp)
    d = m.to_dict()
    s = json.dumps(d, allow_nan=False)
    assert json.loads(s)["closed_loop_stable"] is True
    for key in ("phase_margin_deg", "crossover_rad_s", "delay_margin_s", "ms", "ms_rad_s", "mt",
                "noise_gain_peak", "b_ratio_stable", "gain_margins"):
        assert key in d
    # first-order LADRC on b/s: no phase crossover; the plant gain may grow without bound
    assert d["gain_margins"] == []
    assert d["b_ratio_stable"][1] == "inf" and float(d["b_ratio_stable"][1]) == math.inf


def test_bad_input(ladrc_continuous):
    with pytest.raises(TypeError, match="Loops"):
        margins("not a loop")
    lp = loops(ladrc_continuous(2, 1.0, 3.0, 1.0), ideal_plant(1.0, 2))
    with pytest.raises(ValueError, match="points_per_decade"):
        margins(lp, points_per_decade=5)


@pytest.mark.parametrize("zeta", [1e-3, 1e-6])
def test_lightly_damped_resonance_gives_genuine_crossings(zeta, ladrc_continuous):
    # plant with the paper's primary resonance 4e5/3 rad/s and an elastic zero/pole pair
    b, wr = B0_PAPER, 4e5 / 3
    wz, wp = 2.5e5, 3.5e5
    P = control.tf([b], [1, 2 * zeta * wr, wr**2]) * control.tf(
        [1 / wz**2, 2 * 0.01 / wz, 1], [1 / wp**2, 2 * 0.02 / wp, 1])
    lp = loops(ladrc_continuous(2, B0_PAPER, WO_PAPER, WC_PAPER), P)
    m = margins(lp)
    assert m.closed_loop_stable
    for g in m.gain_margins:  # every reported crossing is on the negative real axis
        v = lp.frequency_response("L", [g.rad_s])[0]
        assert v.real < 0 and abs(v.imag) < 1e-6 * abs(v)
        assert g.factor == pytest.approx(1 / abs(v), rel=1e-9)
    assert any(abs(g.rad_s / wr - 1) < 1e-2 for g in m.gain_margins)  # at the resonance
    lo, hi = m.b_ratio_stable
    for rho in (lo, hi):
        p = lp.with_plant_gain(rho).closed_loop_poles()
        assert abs(np.max(p.real)) < 1e-7 * WC_PAPER


# --- several gain crossovers: the headline is the smallest |PM| -------------------------
def _static_unity_controller():
    """u = r - y: a controller (r, y) -> u without states, so that L = P."""
    return control.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), [[1.0, -1.0]],
                      inputs=["r", "y"], outputs=["u"])


def test_headline_phase_margin_is_the_smallest_magnitude():
    # one of python-control's own margin test systems (a stable loop with three crossovers):
    # L = 8.75 (4 s^2 + 0.4 s + 1) / ((100 s + 1)(s^2 + 0.22 s + 1)(s^2/100 + 0.008 s + 1))
    num = 8.75 * np.array([4.0, 0.4, 1.0])
    den = np.polymul(np.polymul([100.0, 1.0], [1.0, 0.22, 1.0]), [0.01, 0.008, 1.0])
    P = control.tf(num, den)
    m = margins(loops(_static_unity_controller(), P))
    assert m.closed_loop_stable is True and m.reliable
    _gm, pm_all, _sm, _wpc, wgc_all, _wms = control.stability_margins(P, returnall=True)
    assert len(m.gain_crossovers) == len(wgc_all) == 3
    np.testing.assert_allclose([c.rad_s for c in m.gain_crossovers], wgc_all, rtol=1e-8)
    np.testing.assert_allclose([c.phase_margin_deg for c in m.gain_crossovers], pm_all,
                               rtol=1e-8)
    # signed margins 97.59, -157.78, 134.74 deg: the smallest |PM| is 97.59 deg (at 0.085
    # rad/s), not the most negative one; python-control's headline agrees
    pms = [c.phase_margin_deg for c in m.gain_crossovers]
    assert min(pms) < -150 and m.phase_margin_deg > 0
    assert m.phase_margin_deg == min(pms, key=abs)
    assert m.crossover_rad_s == m.gain_crossovers[0].rad_s
    assert m.phase_margin_deg == pytest.approx(control.stability_margins(P)[1], rel=1e-8)
    # the delay margin is the smallest over every crossover, not the headline's alone
    dm = min((math.radians(c.phase_margin_deg) % (2 * math.pi)) / c.rad_s
             for c in m.gain_crossovers)
    assert m.delay_margin_s == pytest.approx(dm, rel=1e-12)
    # the only phase crossover bounds the plant-gain factor above (closed loop stable below)
    (g,) = m.gain_margins
    assert g.kind == "increase" and g.factor == pytest.approx(_gm[0], rel=1e-8)
    assert m.b_ratio_stable[0] == 0.0 and m.b_ratio_stable[1] == pytest.approx(g.factor)
