"""Frequency-domain analysis of LADRC loops on python-control LTI and FRD objects.

Loops, margins, noise gains and figures, for a plant given as a model (:func:`loops`) or as
a measured frequency response (:func:`frd_loops`, stability by the Nyquist criterion); both
give the same :class:`Margins`.

Works on any controller with inputs ``(r, y)`` and output ``u`` and any SISO plant; it does not
import :mod:`adrc_design` or :mod:`sim`.

Measured data (:mod:`analysis.resolution`): between its points a measured response is known
within a bound estimated from the data (curvature and noise); every margin of a measured loop
carries its range and says whether the data resolve it, and the Nyquist verdict is None ("the
data cannot decide") where the -1 point lies within that bound (``Margins.undecided`` names
the band and the point density it would need).

Limits and reliability (:mod:`analysis.reliability`): a loop has at most ``MAX_STATES`` (256)
states, computation delay included; grids are bounded before they are allocated.  Results
never carry a guessed verdict: ``Margins.closed_loop_stable`` is None and ``Margins.reliable``
False ("numerically unreliable") when the closed-loop eigenvalues do not decide stability,
and :class:`NumericallyUnreliableError` is raised when the loop response itself cannot be
evaluated.  Measured on LADRC at ``k = ω_o/ω_c = 3`` on ``b0/s^n`` (paper scale): continuous
verdicts are decided up to ``n = 7``, discrete ones (``h = 10 ns``) up to ``n = 8``; the
margins are evaluated to better than 1e-6 up to ``n = 11`` (continuous) and ``n = 7``
(discrete), and not at all from ``n = 20``.

>>> from analysis import frd_loops, ideal_plant, loops, margins  # doctest: +SKIP
>>> m = margins(loops(design.controller_ss(), ideal_plant(b0, 2)))  # doctest: +SKIP
>>> m.phase_margin_deg, m.gain_margins, m.b_ratio_stable  # doctest: +SKIP
>>> f = margins(frd_loops(design.controller_ss(), measured_frd))  # doctest: +SKIP
>>> f.closed_loop_stable, f.nyquist, f.frequency_range_rad_s  # doctest: +SKIP
"""

from analysis.frd import FRDLoops, frd_loops, frd_margins
from analysis.loops import CHANNELS, Loops, discretize_zoh, ideal_plant, loops
from analysis.margins import (
    GainCrossover,
    GainMargin,
    Margins,
    NyquistCount,
    Peak,
    UndecidedInterval,
    json_safe,
    margins,
)
from analysis.plots import bode_margins, nyquist_plot, sensitivity_plot
from analysis.reliability import (
    MeasuredRangeWarning,
    NumericallyUnreliableError,
    NumericallyUnreliableWarning,
    StabilityVerdict,
)
from analysis.resolution import Resolution, resolution
from analysis.studies import (
    MarginStudy,
    study_b_ratio,
    study_k,
    study_sample_time,
    sweep,
)

__all__ = [
    "CHANNELS",
    "FRDLoops",
    "GainCrossover",
    "GainMargin",
    "Loops",
    "MarginStudy",
    "Margins",
    "MeasuredRangeWarning",
    "NumericallyUnreliableError",
    "NumericallyUnreliableWarning",
    "NyquistCount",
    "Peak",
    "Resolution",
    "StabilityVerdict",
    "UndecidedInterval",
    "bode_margins",
    "discretize_zoh",
    "frd_loops",
    "frd_margins",
    "ideal_plant",
    "json_safe",
    "loops",
    "margins",
    "nyquist_plot",
    "resolution",
    "sensitivity_plot",
    "study_b_ratio",
    "study_k",
    "study_sample_time",
    "sweep",
]
