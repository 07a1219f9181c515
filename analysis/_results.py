"""Result types shared by the model (LTI) and measured (FRD) margin computations.

Conventions (both paths)
------------------------
* **Phase margin headline.**  Every gain crossover ``|L| = 1`` is kept in
  ``Margins.gain_crossovers`` with its signed phase margin ``PM_i = ∠L + 180°`` wrapped to
  ``(-180°, 180°]``.  The headline ``phase_margin_deg`` is the crossover with the smallest
  ``|PM_i|`` (the crossover nearest to -1 in phase), reported with its sign; ties go to the
  lower frequency.  python-control's ``stability_margins`` uses the same rule.
* **Gain margins.**  One per phase crossover (``L`` real and negative), with its kind:
  ``"decrease"`` when ``|L| > 1`` there (the loop gain may drop by ``factor``), else
  ``"increase"``.
* **Stability.**  ``closed_loop_stable`` is True/False only when the method that decides it
  (closed-loop poles for a model, the Nyquist criterion for measured data) is reliable; it is
  None ("numerically unreliable") otherwise, and ``reliability_notes`` says why.
* **JSON.**  ``+inf`` is written as the string ``"inf"``, absent quantities as null, never NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["GainCrossover", "GainMargin", "Margins", "NyquistCount", "Peak", "json_safe"]


@dataclass(frozen=True)
class GainMargin:
    """One gain margin at a phase crossover (``L`` real and negative).

    Attributes
    ----------
    db : float
        ``-20 log10 |L(jω)|``: positive for an increase margin, negative for a decrease one.
    factor : float
        ``1/|L(jω)|``, the loop-gain factor that puts the Nyquist curve on -1.
    rad_s : float
        Phase-crossover frequency in rad/s (``0``, ``π/h`` or ``inf`` at end points).
    kind : str
        ``"decrease"`` (``|L| > 1``: the gain may drop by ``factor``) or ``"increase"``.
    """

    db: float
    factor: float
    rad_s: float
    kind: str


@dataclass(frozen=True)
class GainCrossover:
    """One gain crossover ``|L(jω)| = 1``.

    Attributes
    ----------
    rad_s : float
        Crossover frequency (rad/s).
    phase_margin_deg : float
        Signed phase margin ``∠L + 180°`` wrapped to ``(-180°, 180°]``.
    """

    rad_s: float
    phase_margin_deg: float


@dataclass(frozen=True)
class Peak:
    """Supremum of a magnitude over frequency.

    Attributes
    ----------
    value : float
        The supremum.
    rad_s : float
        Where it is reached (rad/s; ``inf`` for the limit ω → ∞).
    """

    value: float
    rad_s: float


@dataclass(frozen=True)
class NyquistCount:
    """The Nyquist criterion ``Z = N + P`` for one loop.

    Attributes
    ----------
    encirclements : int
        ``N``, clockwise encirclements of -1 by ``L`` over the full contour.
    plant_unstable_poles : int
        Unstable plant poles given by the user (open right half-plane / outside the unit
        circle).
    controller_unstable_poles : int
        Unstable poles of the controller's ``y -> u`` channel, from its model.
    closed_loop_unstable_poles : int
        ``Z = N + P`` with ``P`` the sum of the two counts above; stability needs ``Z = 0``.
    """

    encirclements: int
    plant_unstable_poles: int
    controller_unstable_poles: int
    closed_loop_unstable_poles: int


@dataclass(frozen=True)
class Margins:
    """All margins of one loop (conventions in :mod:`analysis._results`).

    Attributes
    ----------
    closed_loop_stable : bool or None
        Closed-loop stability; None when it cannot be decided reliably (see
        ``reliability_notes``).
    closed_loop_poles : ndarray
        rad/s (continuous) or z-plane (discrete); empty for a measured plant.
    dt : float
        0 (continuous) or the sample time (s).
    phase_margin_deg, crossover_rad_s : float or None
        Headline phase margin (the crossover with the smallest ``|PM|``, signed) and its
        frequency; None without crossover.
    gain_crossovers : tuple of GainCrossover
        All gain crossovers, by frequency.
    gain_margins : tuple of GainMargin
        All phase crossovers, by frequency.
    delay_margin_s : float or None
        Smallest destabilizing added delay (``inf`` without crossover); None unless the
        closed loop is reliably stable.
    ms, ms_rad_s, mt, mt_rad_s : float
        Peaks of ``|S|`` and ``|T|`` and their frequencies.
    noise_gain_peak, noise_gain_peak_rad_s : float
        Peak of ``|C S|`` (sensor noise to control, control units per output unit).
    noise_gain_hf : float
        High-frequency value of ``|C S|``: its limit as ω → ∞ (continuous model), its value
        at the Nyquist frequency (discrete) or at the highest measured frequency (measured
        plant, continuous).
    noise_gain_rolloff_db_dec : float or None
        Continuous model only: high-frequency slope of ``|C S|`` in dB/decade (``-20`` ×
        relative degree).
    noise_gain_hf_coeff : float or None
        Continuous model only: ``c`` with ``|C S| ≈ c / ω^m`` at high frequency.
    ps_peak, ps_peak_rad_s : float
        Peak of ``|P S|`` (input disturbance to output).
    b_ratio_stable : tuple of float or None
        ``(low, high)`` interval of plant-gain factors ``b/b0`` containing 1 with a stable
        closed loop (``0``/``inf`` when unbounded); None if the nominal loop is not reliably
        stable.
    b_ratio_stable_intervals : tuple of tuple
        Every interval of plant-gain factors with a stable closed loop.
    frequency_scale : float
        Normalization used (rad/s).
    loops : Loops or FRDLoops
        The analysed loop (for plotting).
    reliable : bool
        False when any number above may be wrong beyond its printed precision.
    reliability_notes : tuple of str
        The reasons when ``reliable`` is False (empty otherwise).
    stability_method : str
        ``"closed-loop poles"`` (model) or ``"Nyquist criterion"`` (measured plant).
    stability_uncertainty : float or None
        Model: numerical uncertainty of the poles' largest real part (rad/s) or largest
        modulus (discrete); None for a measured plant.
    nyquist : NyquistCount or None
        The Nyquist count (measured plant); None for a model.
    source : str
        ``"model"`` or ``"measured"`` (the plant).
    frequency_range_rad_s : tuple of float
        ``(low, high)`` frequencies the result rests on: the search grid (model) or the
        measured range.
    frequency_points : int
        Number of points of that grid (measured points for a measured plant).
    range_warnings : tuple of str
        Measured plant: crossings or peaks at or beyond the measured range, unresolved
        stretches of the grid (each also emitted as a ``MeasuredRangeWarning``).
    response_error : float
        Estimated relative error of the evaluated loop response on the grid (model; 0 for a
        measured plant, whose data are taken as exact).
    """

    closed_loop_stable: bool | None
    closed_loop_poles: np.ndarray = field(repr=False, compare=False)
    dt: float
    phase_margin_deg: float | None
    crossover_rad_s: float | None
    gain_crossovers: tuple
    gain_margins: tuple
    delay_margin_s: float | None
    ms: float
    ms_rad_s: float
    mt: float
    mt_rad_s: float
    noise_gain_peak: float
    noise_gain_peak_rad_s: float
    noise_gain_hf: float
    noise_gain_rolloff_db_dec: float | None
    noise_gain_hf_coeff: float | None
    ps_peak: float
    ps_peak_rad_s: float
    b_ratio_stable: tuple | None
    b_ratio_stable_intervals: tuple
    frequency_scale: float
    loops: object = field(repr=False, compare=False)
    reliable: bool = True
    reliability_notes: tuple = ()
    stability_method: str = "closed-loop poles"
    stability_uncertainty: float | None = None
    nyquist: NyquistCount | None = None
    source: str = "model"
    frequency_range_rad_s: tuple = (0.0, math.inf)
    frequency_points: int = 0
    range_warnings: tuple = ()
    response_error: float = 0.0

    @property
    def gain_margin_decrease_db(self) -> float | None:
        """The decrease margin nearest to 0 dB (the one bounding ``b_ratio_stable`` below)."""
        dec = [g.db for g in self.gain_margins if g.kind == "decrease"]
        return max(dec) if dec else None

    @property
    def gain_margin_increase_db(self) -> float | None:
        """The increase margin nearest to 0 dB (bounding ``b_ratio_stable`` above)."""
        inc = [g.db for g in self.gain_margins if g.kind == "increase"]
        return min(inc) if inc else None

    @property
    def stability_text(self) -> str:
        """``"stable"``, ``"UNSTABLE"`` or ``"numerically unreliable"`` (for reports)."""
        if self.closed_loop_stable is None:
            return "numerically unreliable"
        return "stable" if self.closed_loop_stable else "UNSTABLE"

    def to_dict(self) -> dict:
        """A JSON-safe dict of the margins.

        Conventions: ``+inf`` is written as the string ``"inf"`` (``float("inf")`` reads it
        back); quantities that do not exist or are not meaningful are ``None`` (JSON null);
        no NaN is ever written.  ``closed_loop_stable`` is null when numerically unreliable.

        Returns
        -------
        dict
            Every field except ``loops``, plus the two nearest-to-0-dB gain margins.
        """
        ny = self.nyquist
        d = {
            "closed_loop_stable": (None if self.closed_loop_stable is None
                                   else bool(self.closed_loop_stable)),
            "reliable": bool(self.reliable),
            "reliability_notes": list(self.reliability_notes),
            "stability_method": self.stability_method,
            "stability_uncertainty": self.stability_uncertainty,
            "source": self.source,
            "frequency_range_rad_s": list(self.frequency_range_rad_s),
            "frequency_points": int(self.frequency_points),
            "range_warnings": list(self.range_warnings),
            "response_error": self.response_error,
            "discrete": self.dt > 0,
            "dt_s": self.dt if self.dt > 0 else None,
            "phase_margin_deg": self.phase_margin_deg,
            "crossover_rad_s": self.crossover_rad_s,
            "gain_crossovers": [
                {"rad_s": c.rad_s, "phase_margin_deg": c.phase_margin_deg}
                for c in self.gain_crossovers
            ],
            "gain_margins": [
                {"db": g.db, "factor": g.factor, "rad_s": g.rad_s, "kind": g.kind}
                for g in self.gain_margins
            ],
            "gain_margin_decrease_db": self.gain_margin_decrease_db,
            "gain_margin_increase_db": self.gain_margin_increase_db,
            "delay_margin_s": self.delay_margin_s,
            "ms": self.ms,
            "ms_rad_s": self.ms_rad_s,
            "mt": self.mt,
            "mt_rad_s": self.mt_rad_s,
            "noise_gain_peak": self.noise_gain_peak,
            "noise_gain_peak_rad_s": self.noise_gain_peak_rad_s,
            "noise_gain_hf": self.noise_gain_hf,
            "noise_gain_rolloff_db_dec": self.noise_gain_rolloff_db_dec,
            "ps_peak": self.ps_peak,
            "ps_peak_rad_s": self.ps_peak_rad_s,
            "b_ratio_stable": list(self.b_ratio_stable) if self.b_ratio_stable else None,
            "b_ratio_stable_intervals": [list(iv) for iv in self.b_ratio_stable_intervals],
            "closed_loop_poles": _poles_json(self.closed_loop_poles),
            "nyquist": None if ny is None else {
                "encirclements": ny.encirclements,
                "plant_unstable_poles": ny.plant_unstable_poles,
                "controller_unstable_poles": ny.controller_unstable_poles,
                "closed_loop_unstable_poles": ny.closed_loop_unstable_poles,
            },
        }
        return json_safe(d)

    def plot(self, ax=None):
        """Bode diagram of ``L`` with the margins marked.

        Parameters
        ----------
        ax : pair of matplotlib Axes, optional
            (magnitude, phase) axes; a new figure when None.

        Returns
        -------
        matplotlib.figure.Figure
            From :func:`analysis.plots.bode_margins`.
        """
        from analysis.plots import bode_margins

        return bode_margins(self, ax=ax)


def _poles_json(p):
    p = np.asarray(p, dtype=complex)
    order = np.lexsort((p.imag, p.real))
    return [[float(v.real), float(v.imag)] for v in p[order]]


def json_safe(obj):
    """Recursively convert to JSON-safe Python: ``inf`` -> ``"inf"``/``"-inf"``, NaN -> None.

    Parameters
    ----------
    obj : object
        Dicts, lists, tuples, numpy arrays and scalars are converted; anything else is
        returned as is.

    Returns
    -------
    object
        Plain Python containers of ``bool``, ``int``, ``float``, ``str`` and ``None``.
    """
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if math.isnan(v):
            return None
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    return obj


def wrap_pi(a: float) -> float:
    """Wrap an angle to ``(-π, π]``.

    Parameters
    ----------
    a : float
        Angle in radians.

    Returns
    -------
    float
    """
    a = math.remainder(a, 2 * math.pi)
    return math.pi if a == -math.pi else a


def sign_changes(v) -> np.ndarray:
    """Indices ``i`` with a sign change (or an exact zero at ``i``) between ``v[i]``, ``v[i+1]``.

    Parameters
    ----------
    v : array_like
        Real values.

    Returns
    -------
    ndarray of int
    """
    v = np.asarray(v)
    s = np.sign(v)
    return np.nonzero((s[:-1] * s[1:] < 0) | ((s[:-1] == 0) & (s[1:] != 0)))[0]


def headline(crossings):
    """The headline crossover: smallest ``|PM|``, ties to the lower frequency.

    Parameters
    ----------
    crossings : sequence of GainCrossover
        Sorted by frequency.

    Returns
    -------
    GainCrossover or None
    """
    if not crossings:
        return None
    return min(crossings, key=lambda c: abs(c.phase_margin_deg))  # min keeps the first tie


def delay_margin(crossings, stable, feedthrough_at_least_one=False):
    """Smallest added delay that puts a gain crossover on -1.

    Parameters
    ----------
    crossings : sequence of GainCrossover
        All gain crossovers.
    stable : bool or None
        Closed-loop stability; the delay margin exists only for True.
    feedthrough_at_least_one : bool, optional
        ``|L(j∞)| >= 1`` (continuous model): any delay destabilizes.

    Returns
    -------
    float or None
        Seconds; ``inf`` without crossover; None unless ``stable`` is True.
    """
    if stable is not True:
        return None
    if feedthrough_at_least_one:
        return 0.0
    if not crossings:
        return math.inf
    cand = []
    for c in crossings:
        if not math.isfinite(c.rad_s):
            cand.append(0.0)
            continue
        cand.append((math.radians(c.phase_margin_deg) % (2 * math.pi)) / c.rad_s)
    return float(min(cand))


def gain_margin(w: float, mag: float) -> GainMargin:
    """A :class:`GainMargin` from a phase crossover at ``w`` where ``|L| = mag``.

    Parameters
    ----------
    w : float
        Frequency (rad/s).
    mag : float
        ``|L|`` there, > 0.

    Returns
    -------
    GainMargin
    """
    return GainMargin(db=float(-20 * np.log10(mag)), factor=float(1.0 / mag), rad_s=float(w),
                      kind="decrease" if mag > 1 else "increase")
