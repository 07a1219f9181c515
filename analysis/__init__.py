"""Frequency-domain analysis of LADRC loops on python-control LTI objects.

Loops, margins, noise gains and figures.

Works on any controller with inputs ``(r, y)`` and output ``u`` and any SISO plant; it does not
import :mod:`adrc_design` or :mod:`sim`.

>>> from analysis import loops, margins, ideal_plant          # doctest: +SKIP
>>> m = margins(loops(design.controller_ss(), ideal_plant(b0, 2), frequency_scale=wc))
>>> m.phase_margin_deg, [g.kind for g in m.gain_margins], m.b_ratio_stable
"""

from analysis.loops import CHANNELS, Loops, discretize_zoh, ideal_plant, loops
from analysis.margins import GainCrossover, GainMargin, Margins, Peak, json_safe, margins
from analysis.plots import bode_margins, nyquist_plot, sensitivity_plot
from analysis.studies import MarginStudy, study_b_ratio, study_k, study_sample_time, sweep

__all__ = [
    "CHANNELS",
    "Loops",
    "loops",
    "ideal_plant",
    "discretize_zoh",
    "GainCrossover",
    "GainMargin",
    "Margins",
    "Peak",
    "margins",
    "json_safe",
    "bode_margins",
    "sensitivity_plot",
    "nyquist_plot",
    "MarginStudy",
    "sweep",
    "study_k",
    "study_b_ratio",
    "study_sample_time",
]
