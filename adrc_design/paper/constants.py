"""Every number the paper fixes, and every choice we made where it is silent: written once here.

The paper "An active disturbance rejection control solution for hysteresis
compensation" demonstrates LADRC on a quasilinear piezo actuator with a
Preisach operator. Everything else in :mod:`adrc_design.paper` builds the case from these
constants; the generic code (:mod:`adrc_design` core and studies, :mod:`sim`, :mod:`analysis`)
has no paper number as a default.

Sources: "paper" = a value stated in the paper (section in brackets); "ours" = our documented
choice where the paper is silent (its actuator coefficients are in a thesis we do not have).
"""

from __future__ import annotations

from adrc_design._validation import WC_RULE_RATIO  # without numpy: every verb's --help reads these

__all__ = [
    "ORDER", "B", "WN", "WO", "K_RATIO", "WC", "H", "P_ON",
    "HARMONIC_ZERO", "HARMONIC_ZERO_DAMPING", "HARMONIC_POLE", "HARMONIC_POLE_DAMPING", "U_MAX",
    "HYSTERESIS",
    "AMPLITUDE", "FREQUENCY", "DURATION", "REFERENCE_GAPS",
    "INPUT_DISTURBANCE", "NOISE_AMPLITUDE", "NOISE_DISTRIBUTION", "REFERENCE_NOISE_WINDOWS",
    "FEEDBACK_NOISE_WINDOWS", "DISTURBANCE_WINDOW", "BOUNDARY_GUARD",
    "ROBUSTNESS_SWEEPS", "REPORT_SWEEPS",
    "PAPER_VALUES",
]

# ---------------------------------------------------------------- design [paper IV.A]
#: plant order of the LADRC (double integrator after compensation) [paper III]
ORDER = 2
#: b = K/m, the data-sheet gain programmed into the controller as b0 [paper IV.A]
B = 1.78e10
#: primary resonance sqrt(k/m) in rad/s [paper IV.A]; note WN**2 == B: unit static gain u -> v
WN = 4e5 / 3
#: observer bandwidth, 100x the primary resonance (two decades) [paper IV.A, first heuristic rule]
WO = 4e7 / 3
#: the second heuristic rule wc = wo / K_RATIO [paper IV.A]; the core's default rule is the same
K_RATIO = WC_RULE_RATIO
#: controller bandwidth as the paper states it [paper IV.A: 4e7/9 rad/s] (= WO / K_RATIO up to
#: the last bit: 4e7/9 is the correctly rounded value)
WC = 4e7 / 9
#: controller sample time in s: 100 MHz, two decades above wo (ours; "sample at minimum one decade
#: greater ... preferably 2 or more" [paper IV.A])
H = 10e-9
#: P term on the estimate z1 [paper eq. 14 with x replaced by its estimate]
P_ON = "estimate"

# ---------------------------------------------------------------- actuator [paper II, Fig. 1]
#: elastic harmonic in series: anti-resonance (3 wn) and resonance (3.3 wn) in rad/s, both with
#: damping ratio 0.01, i.e. Q = 50 ("high Q factor devices") (ours)
HARMONIC_ZERO = 4e5
HARMONIC_ZERO_DAMPING = 0.01
HARMONIC_POLE = 4.4e5
HARMONIC_POLE_DAMPING = 0.01
#: amplifier saturation in control units [paper IV]
U_MAX = 1.0
#: Preisach density of the actuator (ours): a Gaussian in (r, s) on 100 thresholds over v in
#: [-1, 1], relays wider than the library default (the identity in I + P dilutes the loop), total
#: weight 0.65: the x-versus-v loop traced at +-0.7 is 17 % wide (paper: "at times 20 % or more")
HYSTERESIS = {"n": 100, "u_min": -1.0, "u_max": 1.0, "r_center": 0.0, "r_width": 0.3,
              "s_center": 0.0, "s_width": 0.45, "saturation": 0.65}

# ---------------------------------------------------------------- scenario [paper IV, Fig. 3, 5]
#: reference amplitude in reference units (the error figures are divided by it) [paper IV.B]
AMPLITUDE = 0.7
#: reference frequency in Hz [paper IV]
FREQUENCY = 20e3
#: simulated time in s [paper Fig. 5]
DURATION = 500e-6
#: one-sample holds at the segment boundaries ("single computation period gaps") [paper IV.B]
REFERENCE_GAPS = True
#: input-disturbance levels (time s, control units): steps of +-0.5 at 20, 40 and 250 us
#: [paper IV.B]
INPUT_DISTURBANCE = ((20e-6, 0.5), (40e-6, 0.0), (250e-6, -0.5))
#: noise amplitude in reference units ("+-1e-6") [paper IV.B]; uniform on [-a, a] (ours)
NOISE_AMPLITUDE = 1e-6
NOISE_DISTRIBUTION = "uniform"
#: ~25 us of noise on the reference from ~300 us, on the feedback from ~350 us, both from ~400 us
#: [paper IV.B]
REFERENCE_NOISE_WINDOWS = ((300e-6, 325e-6), (400e-6, 425e-6))
FEEDBACK_NOISE_WINDOWS = ((350e-6, 375e-6), (400e-6, 425e-6))
#: error windows (ours): 10 us after each disturbance step; 2 us (about 9 / wc) excluded after
#: every segment boundary from the nominal window
DISTURBANCE_WINDOW = 10e-6
BOUNDARY_GUARD = 2e-6

# ---------------------------------------------------------------- drift grids (ours)
#: the full robustness study grid (the nominal point is included)
ROBUSTNESS_SWEEPS = {
    "hysteresis_scale": (0.8, 0.9, 1.0, 1.1, 1.2),
    "hysteresis_shift": (-0.1, -0.05, 0.0, 0.05, 0.1),
    "b_scale": (0.7, 0.85, 1.0, 1.15, 1.3),
}
#: the report's modest grid (the nominal point is added to each sweep)
REPORT_SWEEPS = {
    "hysteresis_scale": (0.8, 1.2),
    "hysteresis_shift": (-0.05, 0.05),
    "b_scale": (0.7, 1.3),
}

# ---------------------------------------------------------------- the paper's results [paper IV.B]
#: error figures the paper reports, % of the amplitude (errors / 0.7)
PAPER_VALUES = {
    "errors_pct": {"nominal": 0.043, "disturbance": 0.029, "max": 0.11, "noise": 0.003},
    "u_max_bound": 4.0,
    "note": ("nominal ~3e-4/0.7, disturbance < 2e-4/0.7, max ~8e-4/0.7 (one sample at the "
             "reference discontinuities), noise ~2e-5/0.7; |u| < 1 except at the "
             "discontinuities (< 4)"),
}
