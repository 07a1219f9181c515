"""Tests of sim.scenario: the paper reference, events, seeded noise and error windows."""

import math

import numpy as np
import pytest

from adrc_design.paper import paper_scenario

W = 2 * math.pi * 20e3


@pytest.fixture(scope="module")
def sc():
    return paper_scenario()


def test_paper_timing(sc):
    # paper: 500 us at h = 10 ns (100 MHz) -> 50,000 samples; segment gaps at 0, 50, 140, 190 us
    assert sc.n_steps == 50_000
    np.testing.assert_allclose(sc.boundaries, (0.0, 50e-6, 140e-6, 190e-6), rtol=1e-12)


def test_reference_range_amplitude_and_20khz_content(sc):
    r = sc.reference_samples()
    assert np.max(np.abs(r)) == pytest.approx(0.7, abs=1e-6)   # amplitude 0.7, within +-1
    kq = sc._index(190e-6)
    assert np.all(r[kq + 1:] == 0.0) and abs(r[kq]) < 1e-12      # quiescent (gap sample ~0)
    seg = r[: sc._index(190e-6)]
    spec = np.abs(np.fft.rfft(seg * np.hanning(seg.size)))
    f = np.fft.rfftfreq(seg.size, sc.h)
    assert abs(f[np.argmax(spec[1:]) + 1] - 20e3) < 3e3          # dominant content at 20 kHz


def test_reference_traces_nested_minor_loops(sc):
    """Segment B: alternating extrema of decreasing magnitude (concentric nested loops)."""
    t = sc.time()
    r = sc.reference_continuous(t)
    m = (t >= 50e-6) & (t < 140e-6)
    rb = r[m]
    d = np.sign(np.diff(rb))
    ext = np.nonzero(d[1:] != d[:-1])[0] + 1
    vals = rb[ext]
    assert len(vals) >= 3
    assert np.all(np.sign(vals[1:]) == -np.sign(vals[:-1]))
    assert np.all(np.abs(vals[1:]) < np.abs(vals[:-1]))


def test_reference_is_smooth_enough_for_the_actuator(sc):
    """The control the ideal plant needs, (r'' + wn^2 r)/b, stays below 0.5 (design rule)."""
    h = 1e-9
    t = np.arange(0, 190e-6, h)
    r = sc.reference_continuous(t)
    acc = np.diff(r, 2) / h**2
    u_ref = (acc + (4e5 / 3) ** 2 * r[1:-1]) / 1.78e10
    assert np.max(np.abs(u_ref)) < 0.5
    # continuity: no jump larger than the peak slope allows
    assert np.max(np.abs(np.diff(r))) <= 0.7 * W * h * (1 + 1e-6)


def test_reference_gaps_are_one_sample_holds(sc):
    r_gap = sc.reference_samples()
    r_clean = sc.replace(reference_gaps=False).reference_samples()
    diff = np.nonzero(r_gap != r_clean)[0]
    boundaries = [sc._index(t) for t in sc.boundaries]
    assert set(diff) <= set(boundaries)
    k = sc._index(50e-6)
    assert r_gap[k] == r_gap[k - 1]
    # at 50 us the reference moves at its peak slope: the hold is 0.7 w h = 8.8e-4 error
    assert abs(r_gap[k] - r_clean[k]) == pytest.approx(0.7 * W * sc.h, rel=1e-3)


def test_disturbance_levels(sc):
    d = sc.input_disturbance_signal()
    k = sc._index
    assert d[k(20e-6) - 1] == 0.0 and d[k(20e-6)] == 0.5
    assert d[k(40e-6) - 1] == 0.5 and d[k(40e-6)] == 0.0
    assert d[k(250e-6) - 1] == 0.0 and d[k(250e-6)] == -0.5 and d[-1] == -0.5
    assert np.all(sc.output_disturbance_signal() == 0.0)
    out = sc.replace(output_disturbance=((100e-6, 0.01),)).output_disturbance_signal()
    assert out[k(100e-6)] == 0.01 and out[k(100e-6) - 1] == 0.0


def test_noise_seeded_windows_and_independent(sc):
    n_ref, n_fb = sc.noise()
    n_ref2, n_fb2 = sc.noise()
    assert np.array_equal(n_ref, n_ref2) and np.array_equal(n_fb, n_fb2)   # same seed same noise
    n_ref3, _ = sc.noise(seed=1)
    assert not np.array_equal(n_ref, n_ref3)
    t = sc.time()
    on_ref = ((t >= 300e-6) & (t < 325e-6)) | ((t >= 400e-6) & (t < 425e-6))
    on_fb = ((t >= 350e-6) & (t < 375e-6)) | ((t >= 400e-6) & (t < 425e-6))
    assert np.all(n_ref[~on_ref] == 0) and np.all(n_fb[~on_fb] == 0)
    assert np.all(np.abs(n_ref) <= 1e-6) and np.all(np.abs(n_fb) <= 1e-6)
    # uniform on [-a, a]: std a / sqrt(3), zero mean (5000 samples per window pair: loose bounds)
    x = n_ref[on_ref]
    assert abs(np.mean(x)) < 5e-8 and np.std(x) == pytest.approx(1e-6 / math.sqrt(3), rel=0.05)
    both = (t >= 400e-6) & (t < 425e-6)
    assert abs(np.corrcoef(n_ref[both], n_fb[both])[0, 1]) < 0.1       # separate generators
    g_ref, _ = sc.replace(noise_distribution="gaussian").noise()
    assert np.std(g_ref[on_ref]) == pytest.approx(1e-6, rel=0.05)


def test_windows(sc):
    w = sc.windows()
    np.testing.assert_allclose(w["disturbance"], ((20e-6, 30e-6), (40e-6, 50e-6), (250e-6, 260e-6)),
                               rtol=1e-12)
    np.testing.assert_allclose(w["noise"], ((300e-6, 325e-6), (350e-6, 375e-6), (400e-6, 425e-6)),
                               rtol=1e-12)
    m = sc.window_masks()
    t = sc.time()
    nom = m["nominal"]
    assert not np.any(nom & m["disturbance"])
    assert not np.any(nom[t >= 190e-6])
    for tb in (0.0, 50e-6, 140e-6):
        assert not np.any(nom[(t >= tb) & (t < tb + 2e-6)])
    assert nom[(t >= 60e-6) & (t < 130e-6)].all()
    assert m["max"].all()
    assert not np.any(m["quiescent"] & (m["noise"] | m["disturbance"]))
    short = sc.replace(duration=100e-6).windows()
    assert short["noise"] == () and short["max"] == ((0.0, 100e-6),)


@pytest.mark.parametrize("changes,match", [
    ({"duration": 500.5e-8}, "whole number"),
    ({"h": -1e-8}, "h"),
    ({"amplitude": 1.5}, "amplitude"),
    ({"noise_amplitude": -1.0}, "noise_amplitude"),
    ({"noise_distribution": "pink"}, "noise_distribution"),
    ({"seed": -3}, "seed"),
    ({"input_disturbance": ((-1.0, 0.5),)}, "input_disturbance"),
    ({"reference_noise_windows": ((3e-4, 2e-4),)}, "reference_noise_windows"),
])
def test_bad_scenarios_raise(changes, match):
    with pytest.raises(ValueError, match=match):
        paper_scenario(**changes)


def test_bad_types_raise():
    with pytest.raises(TypeError):
        paper_scenario(input_disturbance=5)
    with pytest.raises(TypeError):
        paper_scenario().replace(bogus=1)
