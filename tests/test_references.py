"""Generic reference kinds (sim.references): values against closed forms and scipy.signal, the
Reference protocol, the scenario's sampling of them, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal

import sim
from sim.references import (
    ChirpReference,
    MultisineReference,
    SampledReference,
    SineReference,
    StepsReference,
    TriangleReference,
    sampled_events,
    schroeder_phases,
    smoothstep,
)
from sim.scenario import Reference, Scenario

KINDS = [
    SineReference(0.4, 2e3, offset=0.1, phase_deg=30.0),
    TriangleReference(0.5, 1e3, rounding=0.2),
    StepsReference((0.0, 1e-3), (0.5, -0.2), rise_time=1e-4),
    MultisineReference((1e3, 2e3, 3e3), (0.1, 0.2, 0.1)),
    ChirpReference(0.3, 100.0, 5e3, 2e-3, ramp=1e-4),
    SampledReference(np.linspace(0, 3e-3, 31), np.sin(np.linspace(0, 3, 31))),
]


@pytest.mark.parametrize("ref", KINDS, ids=lambda r: type(r).__name__)
def test_protocol_hash_and_scenario(ref):
    assert isinstance(ref, Reference)
    assert hash(ref) == hash(ref) and ref == ref
    s = Scenario(h=1e-6, duration=3e-3, reference=ref, boundary_guard=1e-5)
    r = s.reference_samples()
    assert r.shape == (3000,) and np.all(np.isfinite(r))
    np.testing.assert_array_equal(r, ref(np.arange(3000) * 1e-6))
    assert s.amplitude == ref.amplitude > 0


def test_lazy_exports():
    assert sim.TriangleReference is TriangleReference
    assert sim.sampled_events is sampled_events


def test_sine_closed_form_and_envelope():
    r = SineReference(0.4, 2e3, offset=0.1, phase_deg=30.0)
    t = np.linspace(0, 1e-3, 101)
    np.testing.assert_allclose(r(t), 0.1 + 0.4 * np.sin(2 * np.pi * 2e3 * t + np.pi / 6),
                               rtol=0, atol=1e-15)
    assert r.peak_rate == pytest.approx(2 * np.pi * 2e3 * 0.4)
    e = SineReference(0.4, 2e3, ramp=5e-4, stop=2e-3)
    assert e.boundaries == (0.0, 5e-4, 2e-3) and e.tracking_end == 2e-3
    # the smooth start: value, slope and curvature vanish at t = 0 (C2 start from rest)
    dt = 1e-9
    v = e(np.array([0.0, dt, 2 * dt]))
    assert abs(v[0]) < 1e-15 and abs((v[2] - 2 * v[1] + v[0]) / dt**2) < 1e-3 * 0.4 * (4e3 * np.pi)**2
    # from stop on, the offset
    np.testing.assert_array_equal(e(np.array([2e-3, 3e-3])), [0.0, 0.0])
    # full amplitude between the ramps
    tm = np.linspace(5e-4, 1.5e-3, 1001)
    np.testing.assert_allclose(e(tm), 0.4 * np.sin(2 * np.pi * 2e3 * tm), atol=1e-15)


def test_triangle_sharp_matches_scipy_sawtooth():
    r = TriangleReference(0.5, 1e3)
    t = np.linspace(0, 3e-3, 3001)
    # scipy's symmetric sawtooth rises from -1 at phase 0: shift by a quarter period
    ref = 0.5 * scipy.signal.sawtooth(2 * np.pi * 1e3 * t + np.pi / 2, width=0.5)
    np.testing.assert_allclose(r(t), ref, atol=1e-12)
    assert r.peak_rate == pytest.approx(4 * 0.5 * 1e3)
    assert r.boundaries[:4] == pytest.approx((0.0, 2.5e-4, 7.5e-4, 1.25e-3))


def test_triangle_rounded_peaks_speed_and_c1():
    a, f, rho = 0.5, 1e3, 0.2
    r = TriangleReference(a, f, rounding=rho)
    T, tau = 1 / f, rho / (2 * f)
    t = np.linspace(0, 2e-3, 400001)
    x = r(t)
    assert x.max() == pytest.approx(a, abs=1e-12) and x.min() == pytest.approx(-a, abs=1e-12)
    v = np.diff(x) / np.diff(t)
    # stroke speed 4a / (T - tau): the peak stays at a although the corners are rounded
    assert np.max(np.abs(v)) == pytest.approx(4 * a / (T - tau), rel=1e-6)
    # C1: no jump in the slope anywhere after the start (finite acceleration 2V/tau)
    acc = np.abs(np.diff(v[1:])) / np.diff(t)[1:-1]
    assert np.max(acc) <= 2 * r.peak_rate / tau * 1.01
    # the turnaround takes tau: the speed is below V only within tau/2 of each corner
    slow = np.abs(v) < 0.999 * r.peak_rate
    tc = t[1:][slow]
    d = np.min(np.abs(tc[:, None] - (T / 4 + np.arange(4)[None, :] * T / 2)), axis=1)
    assert np.max(d) <= tau / 2 * 1.01


def test_steps_levels_and_smooth_transitions():
    r = StepsReference((1e-4, 1e-3), (0.5, -0.2))
    np.testing.assert_array_equal(r(np.array([0.0, 1e-4, 5e-4, 1e-3, 2e-3])),
                                  [0.0, 0.5, 0.5, -0.2, -0.2])
    assert r.peak_rate == math.inf and r.amplitude == 0.5
    assert r.boundaries == (0.0, 1e-4, 1e-3)
    s = StepsReference((1e-4, 1e-3), (0.5, -0.2), rise_time=1e-4)
    t = np.linspace(0, 2e-3, 200001)
    x = s(t)
    assert x[t < 1e-4].max() == 0 and x[(t >= 2e-4) & (t < 1e-3)] == pytest.approx(0.5)
    slope = np.max(np.abs(np.diff(x) / np.diff(t)))
    assert slope == pytest.approx(s.peak_rate, rel=1e-4)  # 15/8 * 0.7 / 1e-4


def test_multisine_schroeder_and_sum():
    assert schroeder_phases(3) == pytest.approx((0.0, -2 * np.pi / 3, -2 * np.pi))
    f, a = (1e3, 2e3, 3e3), (0.1, 0.2, 0.1)
    r = MultisineReference(f, a, offset=0.05)
    t = np.linspace(0, 1e-3, 501)
    ph = [-np.pi * k * (k - 1) / 3 for k in (1, 2, 3)]
    ref = 0.05 + sum(ai * np.sin(2 * np.pi * fi * t + p) for fi, ai, p in zip(f, a, ph))
    np.testing.assert_allclose(r(t), ref, atol=1e-13)
    assert np.max(np.abs(r(np.linspace(0, 1e-2, 100001)) - 0.05)) <= r.amplitude
    # Schroeder's phases lower the crest factor of equal tones against zero phases
    n = 16
    fr = tuple(1e3 * (k + 1) for k in range(n))
    tt = np.linspace(0, 1e-3, 20001)
    crest_s = np.max(np.abs(MultisineReference(fr, (1.0,) * n)(tt)))
    crest_0 = np.max(np.abs(MultisineReference(fr, (1.0,) * n, phases_deg=(0.0,) * n)(tt)))
    assert crest_s < 0.5 * crest_0


@pytest.mark.parametrize("method", ["linear", "logarithmic"])
def test_chirp_matches_scipy(method):
    r = ChirpReference(0.3, 100.0, 5e3, 2e-3, method=method)
    t = np.linspace(0, 2e-3, 2001, endpoint=False)
    # scipy.signal.chirp is a cosine: phi = -90 deg makes it our sine
    ref = 0.3 * scipy.signal.chirp(t, 100.0, 2e-3, 5e3, method=method, phi=-90)
    np.testing.assert_allclose(r(t), ref, atol=1e-9)
    assert r(np.array([2e-3, 3e-3])) == pytest.approx([0.0, 0.0])
    assert r.tracking_end == 2e-3
    # the instantaneous frequency is the phase's derivative / 2 pi
    tm = np.array([5e-4, 1e-3, 1.5e-3])
    assert r.instantaneous_frequency(tm) == pytest.approx(
        100.0 + (5e3 - 100.0) * tm / 2e-3 if method == "linear"
        else 100.0 * 50.0 ** (tm / 2e-3))


def test_sampled_linear_hold_and_identity():
    t = np.array([0.0, 1e-3, 2e-3, 3e-3])
    r = np.array([0.0, 1.0, -1.0, 0.5])
    lin = SampledReference(t, r)
    tq = np.array([-1.0, 5e-4, 1.5e-3, 2.9e-3, 1.0])
    # 2.9 ms: 0.1 of the way back from 0.5 towards -1 (the last segment runs -1 -> 0.5)
    np.testing.assert_allclose(lin(tq), [0.0, 0.5, 0.0, 0.5 - 0.1 * 1.5, 0.5], atol=1e-12)
    hold = SampledReference(t, r, interpolation="hold")
    np.testing.assert_array_equal(hold(tq), [0.0, 0.0, 1.0, -1.0, 0.5])
    assert lin.amplitude == 1.0 and lin.peak_rate == pytest.approx(2e3)
    assert lin == SampledReference(t.copy(), r.copy()) and hash(lin) == hash(SampledReference(t, r))
    assert lin != SampledReference(t, r * 2)
    # resampled to h by the scenario: a 10x finer grid sees the linear interpolant
    s = Scenario(h=1e-4, duration=3e-3, reference=lin)
    np.testing.assert_allclose(s.reference_samples(), np.interp(s.time(), t, r), atol=1e-15)


def test_sampled_events_reproduce_the_held_signal():
    t = np.linspace(0, 1e-3, 11)
    d = np.where(t >= 3e-4, 0.5, 0.0) - np.where(t >= 7e-4, 0.8, 0.0)
    h = 1e-5
    ev = sampled_events(t, d, h, 1e-3)
    assert ev == ((pytest.approx(3e-4), 0.5), (pytest.approx(7e-4), pytest.approx(-0.3)))
    s = Scenario(h=h, duration=1e-3, reference=SineReference(1.0, 1e3), input_disturbance=ev)
    held = SampledReference(t, d, interpolation="hold", amplitude=1.0)(s.time())
    np.testing.assert_allclose(s.input_disturbance_signal(), held, atol=1e-15)


@pytest.mark.parametrize("make, match", [
    (lambda: SineReference(0.0, 1e3), "amplitude"),
    (lambda: SineReference(1.0, -1.0), "frequency"),
    (lambda: SineReference(1.0, 1e3, ramp=1e-3, stop=1.5e-3), "stop"),
    (lambda: TriangleReference(1.0, 1e3, rounding=1.5), "rounding"),
    (lambda: StepsReference((1e-3, 0.5e-3), (1.0, 2.0)), "increasing"),
    (lambda: StepsReference((0.0,), (0.0,)), "zero"),
    (lambda: StepsReference((0.0, 1e-4), (1.0, 0.0), rise_time=2e-4), "rise_time"),
    (lambda: MultisineReference((1.0, 2.0), (1.0,)), "same length"),
    (lambda: ChirpReference(1.0, 10.0, 10.0, 1.0, method="logarithmic"), "f0 != f1"),
    (lambda: ChirpReference(1.0, 10.0, 20.0, 1.0, method="cubic"), "method"),
    (lambda: SampledReference([0.0, 0.0], [1.0, 2.0]), "increasing"),
    (lambda: SampledReference([0.0, 1.0], [0.0, 0.0]), "amplitude"),
    (lambda: SampledReference([0.0, 1.0], [0.0, np.nan]), "finite"),
])
def test_bad_input(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_type_errors():
    with pytest.raises(TypeError, match="amplitude"):
        SineReference("1", 1e3)
    with pytest.raises(TypeError, match="times"):
        StepsReference(("a",), (1.0,))


def test_smoothstep_ends():
    x = np.array([-1.0, 0.0, 0.5, 1.0, 2.0])
    np.testing.assert_allclose(smoothstep(x), [0.0, 0.0, 0.5, 1.0, 1.0])
