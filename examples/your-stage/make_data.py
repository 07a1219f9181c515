"""Make a "measured" data set of a positioning stage unlike the paper's, identify it and design
its LADRC: the path from your own data to a design, end to end.

The stage (its true values are known here only to make the data; everything downstream uses the
files): a quasilinear piezo stage (:mod:`sim.actuator`) with

* primary resonance 7 kHz (the paper's: 21.2 kHz), b = 5e9 (paper: 1.78e10), so a unit control
  holds v = b / wn^2 = 2.6;
* a second mode: an elastic harmonic with its anti-resonance at 25 kHz (damping 0.02) below its
  resonance at 29 kHz (damping 0.015) (paper: 63.7 / 70 kHz, 0.01 both);
* an asymmetric Preisach density: a Gaussian centred off the diagonal (``s_center = 0.15``) with
  total weight 0.5 (the paper's is symmetric).

It writes, next to this script:

* ``frd.csv``: the small-signal frequency response, 100 Hz to 2 MHz, 500 points, 1 % complex
  measurement noise (``freq_hz``, ``mag_db``, ``phase_deg``);
* ``step.csv``: a small step (0.02 control units) sampled at 10 MHz with sensor noise
  (``t``, ``u``, ``y``);
* ``forc.csv``: 30 first-order reversal curves of the hysteresis operator (``alpha``, ``beta``,
  ``y``; 0.1 % noise);
* ``stage.toml``: the case built from those files only: ``b0`` identified from ``frd.csv``
  (checked against ``step.csv``), the bandwidths designed to a 45 deg phase margin at
  ``wc = 1e6`` rad/s on the measured response (``adrc-design design``), the measured plant for the
  frequency-domain analysis, a model of it for the time domain (its resonances read off the
  data, the hysteresis identified from ``forc.csv``) and a raster-scan scenario.

Run it from anywhere: ``python examples/your-stage/make_data.py`` (about 20 s), then
``adrc-design report --config examples/your-stage/stage.toml``.
"""

from __future__ import annotations

import math
import sys
import time
import warnings
from pathlib import Path

import control
import numpy as np

from adrc_design.identify import identify_forc, identify_frd, identify_step
from adrc_design.measured import load_forc, load_frd, load_step
from adrc_design.specdesign import design_to_spec
from sim.actuator import PiezoParameters, linearize_ss
from sim.hysteresis import PreisachModel

HERE = Path(__file__).resolve().parent

#: the true stage (used to make the data, never read back)
TRUE_STAGE = PiezoParameters(b=5e9, wn=2 * math.pi * 7e3, harmonic_zero=2 * math.pi * 25e3,
                             harmonic_zero_damping=0.02, harmonic_pole=2 * math.pi * 29e3,
                             harmonic_pole_damping=0.015, u_max=1.0, elastic_harmonic=True)
#: its Preisach density (asymmetric: centred off the diagonal)
TRUE_HYSTERESIS = dict(n=100, u_min=-1.0, u_max=1.0, r_width=0.25, s_center=0.15,
                       s_width=0.4, saturation=0.5)
#: the design's fixed controller bandwidth (rad/s), its sample time (s) and the target PM (deg)
WC, H, TARGET_PM = 1e6, 2e-8, 45.0


def write_frd(path: Path, seed: int = 1) -> None:
    """The small-signal response with 1 % complex noise, as freq_hz, mag_db, phase_deg."""
    f = np.geomspace(100.0, 2e6, 500)
    w = 2 * math.pi * f
    P = np.asarray(linearize_ss(TRUE_STAGE).frequency_response(w).complex).ravel()
    g = np.random.default_rng(seed)
    P = P * (1 + 0.01 * (g.standard_normal(f.size) + 1j * g.standard_normal(f.size)) / math.sqrt(2))
    with path.open("w", encoding="utf-8") as fh:
        fh.write("# synthetic measurement of the example stage: 1 % complex noise\n")
        fh.write("freq_hz,mag_db,phase_deg\n")
        for fi, z in zip(f, P):
            fh.write(f"{fi:.9g},{20 * math.log10(abs(z)):.9g},{math.degrees(np.angle(z)):.9g}\n")


def write_step(path: Path, seed: int = 2) -> None:
    """A 0.02 step at 10 us, sampled at 10 MHz for 100 us, sensor noise 2e-7 (1e-4 of the
    largest excursion)."""
    dt = 1e-7
    t = np.arange(0.0, 1e-4, dt)
    u = np.where(t >= 1e-5 - 1e-15, 0.02, 0.0)
    sysd = control.c2d(control.ss(linearize_ss(TRUE_STAGE)), dt, "zoh")
    y = np.asarray(control.forced_response(sysd, T=t, U=u).outputs).ravel()
    y = y + 2e-7 * np.random.default_rng(seed).standard_normal(t.size)
    with path.open("w", encoding="utf-8") as fh:
        fh.write("# synthetic step response of the example stage (small signal)\n")
        fh.write("t,u,y\n")
        for a, b, c in zip(t, u, y):
            fh.write(f"{a:.9g},{b:.9g},{c:.9g}\n")


def write_forc(path: Path, levels: int = 30, seed: int = 3) -> None:
    """FORCs of the true operator at ``levels + 1`` grid inputs over [-1, 1], 0.1 % noise."""
    model = PreisachModel.gaussian(**TRUE_HYSTERESIS)
    d = np.linspace(-1.0, 1.0, levels + 1)
    g = np.random.default_rng(seed)
    with path.open("w", encoding="utf-8") as fh:
        fh.write("# synthetic FORCs of the example stage's hysteresis (input v, output x - v)\n")
        fh.write("alpha,beta,y\n")
        for i in range(levels):
            # from negative saturation up to the reversal input, then down the grid
            path_in = np.concatenate([[-2.0, d[i + 1]], d[i + 1::-1]])
            y = model.apply(path_in, model.new_state())[2:]
            y = y + 1e-3 * g.standard_normal(y.size)
            for j, yj in zip(range(i + 1, -1, -1), y):
                fh.write(f"{d[i + 1]:.9g},{d[j]:.9g},{yj:.9g}\n")


def main() -> int:
    t0 = time.perf_counter()
    write_frd(HERE / "frd.csv")
    write_step(HERE / "step.csv")
    write_forc(HERE / "forc.csv")

    # --- identification, from the files only
    frd = identify_frd(load_frd(HERE / "frd.csv")).require_trusted()
    step = identify_step(load_step(HERE / "step.csv")).require_trusted()
    forc = identify_forc(load_forc(HERE / "forc.csv")).require_trusted()
    print(f"FRD:  n = {frd.order}, b = {frd.b:.5g} (band {frd.band_rad_s[0]:.4g} to "
          f"{frd.band_rad_s[1]:.4g} rad/s, residual {frd.residual:.3g})")
    print(f"step: n = {step.order}, b = {step.b:.5g} (window {step.window_s[0]:.3g} to "
          f"{step.window_s[1]:.3g} s, +-{100 * step.b_uncertainty:.2g} %)")
    print(f"FORC: {forc.thresholds} thresholds, residual {forc.residual:.3g} ({forc.method})")
    if abs(step.b / frd.b - 1) > 0.05:
        print("the step and the frequency response disagree on b by more than 5 %",
              file=sys.stderr)
        return 1
    res_peaks, notches = frd.resonances_rad_s, frd.antiresonances_rad_s
    if len(res_peaks) != 2 or len(notches) != 1:
        print(f"expected two resonances and one anti-resonance, found {res_peaks}, {notches}",
              file=sys.stderr)
        return 1

    # --- design to the specification on the measured response
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        spec = design_to_spec(load_frd(HERE / "frd.csv"), b0=frd.b, order=frd.order,
                              target="phase_margin", value=TARGET_PM, wc=WC, h=H)
    d = spec.design
    print(f"design: wo = {d.wo:.5g}, wc = {d.wc:.5g} rad/s (k = {d.wo / d.wc:.3g}), h = {H:g} s, "
          f"phase margin {spec.margins.phase_margin_deg:.2f} deg")

    # --- the time-domain model of the stage from what the data show: the primary resonance
    # and the harmonic's resonance / anti-resonance read off the FRD; b of the model is the
    # low-frequency gain, b_hf (wz / wp)^2 (the unit-DC-gain harmonic lifts it by (wp/wz)^2)
    wn, wp = res_peaks
    wz = notches[0]
    b_model = frd.b * (wz / wp) ** 2
    toml = f"""# The example stage's case, made by make_data.py from the files next to it only.
# b0: identified from frd.csv (n = {frd.order}, band {frd.band_rad_s[0]:.4g} to
#     {frd.band_rad_s[1]:.4g} rad/s, residual {frd.residual:.3g}); step.csv gives {step.b:.5g}.
# wo: designed to a {TARGET_PM:g} deg phase margin at wc = {WC:g} rad/s on frd.csv:
#     adrc-design design --plant-frd frd.csv --phase-margin {TARGET_PM:g} --wc {WC:g} --h {H:g}

[design]
order = {frd.order}
b0 = {frd.b:.6g}
wo = {d.wo:.6g}
wc = {WC:.6g}
h = {H:g}

[plant]
kind = "frd"
file = "frd.csv"

# the stage's model for the time domain: resonances read off frd.csv by the identification
# (dampings: not resolved by the data's grid, assumed), b = b0 (wz / wp)^2
[plant.simulation]
b = {b_model:.6g}
wn = {wn:.6g}
harmonic_zero = {wz:.6g}
harmonic_zero_damping = 0.02
harmonic_pole = {wp:.6g}
harmonic_pole_damping = 0.02
u_max = 1.0

[plant.simulation.hysteresis]
forc_file = "forc.csv"

# a raster scan: +-0.5 at 2 kHz with rounded turnarounds, an input disturbance step, then
# sensor noise; the nominal error leaves out 20 us after every turnaround
[scenario]
kind = "triangle"
amplitude = 0.5
frequency = 2e3
rounding = 0.1
duration = 1e-3
boundary_guard = 2e-5
input_disturbance = [[6e-4, 0.05]]
disturbance_window = 5e-5
noise_amplitude = 1e-6
feedback_noise_windows = [[8e-4, 9e-4]]
robustness = false
"""
    (HERE / "stage.toml").write_text(toml, encoding="utf-8")
    print(f"wrote frd.csv, step.csv, forc.csv and stage.toml in {HERE} "
          f"({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
