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
  None otherwise ("numerically unreliable" for a model, "not decided" for measured data),
  and ``reliability_notes`` says why.
* **Bounds.**  Every margin carries its bounds (``*_range``) and whether the data resolve it
  (``resolved``): exact (to round-off) for a model; from the interpolation bound of the data
  (:mod:`analysis.resolution`) for a measured plant, where crossings closer together than
  the bound allows are one crossing reported with its band.
* **JSON.**  ``+inf`` is written as the string ``"inf"``, absent quantities as null, never NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["GainCrossover", "GainMargin", "Margins", "NyquistCount", "Peak", "UndecidedInterval",
           "json_safe"]


def _pair(v, default):
    """A ``(lo, hi)`` tuple of floats (``default`` twice when None)."""
    if v is None:
        return (float(default), float(default))
    lo, hi = v
    return (float(lo), float(hi))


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
    factor_range : tuple of float, optional
        ``(low, high)`` bounds of ``factor`` (measured plant: from the interpolation bound;
        ``0`` / ``inf`` where the data do not bound it); ``(factor, factor)`` by default.
    rad_s_range : tuple of float, optional
        ``(low, high)``: where the phase crossover may lie; ``(rad_s, rad_s)`` by default.
    resolved : bool, optional
        False when the data do not resolve the crossing (a flagged interval of the measured
        grid, or crossings within the bound of each other taken as one); True by default.
    """

    db: float
    factor: float
    rad_s: float
    kind: str
    factor_range: tuple | None = None
    rad_s_range: tuple | None = None
    resolved: bool = True

    def __post_init__(self):
        object.__setattr__(self, "factor_range", _pair(self.factor_range, self.factor))
        object.__setattr__(self, "rad_s_range", _pair(self.rad_s_range, self.rad_s))

    @property
    def db_range(self) -> tuple:
        """``(low, high)`` bounds of ``db`` (``-inf`` / ``inf`` where unbounded)."""
        with np.errstate(divide="ignore"):
            lo, hi = (float(20 * np.log10(f)) for f in self.factor_range)
        return (lo, hi)

    def to_dict(self) -> dict:
        """JSON-ready fields (``inf`` as ``"inf"``).

        Returns
        -------
        dict
        """
        return json_safe({"db": self.db, "factor": self.factor, "rad_s": self.rad_s,
                          "kind": self.kind, "db_range": list(self.db_range),
                          "factor_range": list(self.factor_range),
                          "rad_s_range": list(self.rad_s_range), "resolved": self.resolved})


@dataclass(frozen=True)
class GainCrossover:
    """One gain crossover ``|L(jω)| = 1``.

    Attributes
    ----------
    rad_s : float
        Crossover frequency (rad/s).
    phase_margin_deg : float
        Signed phase margin ``∠L + 180°`` wrapped to ``(-180°, 180°]``.
    rad_s_range : tuple of float, optional
        ``(low, high)``: where the crossover may lie (measured plant: the band where the
        interpolation bound allows ``|L| = 1``); ``(rad_s, rad_s)`` by default.
    phase_margin_range_deg : tuple of float, optional
        ``(low, high)`` bounds of the phase margin over that band; ``(pm, pm)`` by default.
    resolved : bool, optional
        False when the data do not resolve the crossover (it lies on a flagged interval, or
        the interpolant crosses ``|L| = 1`` an even number of times within the bound, so that
        the true loop may not cross there at all); True by default.
    """

    rad_s: float
    phase_margin_deg: float
    rad_s_range: tuple | None = None
    phase_margin_range_deg: tuple | None = None
    resolved: bool = True

    def __post_init__(self):
        object.__setattr__(self, "rad_s_range", _pair(self.rad_s_range, self.rad_s))
        object.__setattr__(self, "phase_margin_range_deg",
                           _pair(self.phase_margin_range_deg, self.phase_margin_deg))

    def to_dict(self) -> dict:
        """JSON-ready fields (``inf`` as ``"inf"``).

        Returns
        -------
        dict
        """
        return json_safe({"rad_s": self.rad_s, "phase_margin_deg": self.phase_margin_deg,
                          "rad_s_range": list(self.rad_s_range),
                          "phase_margin_range_deg": list(self.phase_margin_range_deg),
                          "resolved": self.resolved})


@dataclass(frozen=True)
class UndecidedInterval:
    """A band of a measured response where the data cannot decide a quantity.

    Attributes
    ----------
    what : str
        What is not decided there: ``"stability"`` (the -1 point lies within the bound of
        ``L``), ``"gain crossover"`` (``|L|`` may reach 1 where the interpolant does not),
        ``"phase crossover"`` (the same for ``∠L = -180°``).
    rad_s_range : tuple of float
        ``(low, high)``: the measured interval(s) concerned (rad/s).
    reason : str
        Why the data cannot decide there.
    points_per_decade : float or None
        The density the band would need at least (None: the noise limits it, not the
        density).
    points_per_decade_now : float
        The data's density there.
    """

    what: str
    rad_s_range: tuple
    reason: str
    points_per_decade: float | None
    points_per_decade_now: float

    def text(self) -> str:
        """One sentence naming the band (rad/s and Hz) and the density it would need.

        Returns
        -------
        str
        """
        lo, hi = self.rad_s_range
        need = (f"resolving it needs at least {self.points_per_decade:.0f} points per decade "
                f"there (the data have {self.points_per_decade_now:.0f})"
                if self.points_per_decade is not None else
                "more points would not help: the noise of the data is the limit (average "
                "more periods or repeat the measurement)")
        return (f"{self.what} not decided by the data between {lo:.4g} and {hi:.4g} rad/s "
                f"({lo / (2 * math.pi):.4g} to {hi / (2 * math.pi):.4g} Hz): {self.reason}; "
                f"{need}")

    def to_dict(self) -> dict:
        """JSON-ready fields.

        Returns
        -------
        dict
        """
        lo, hi = self.rad_s_range
        return json_safe({"what": self.what, "rad_s_range": [lo, hi],
                          "hz_range": [lo / (2 * math.pi), hi / (2 * math.pi)],
                          "reason": self.reason, "points_per_decade": self.points_per_decade,
                          "points_per_decade_now": self.points_per_decade_now,
                          "text": self.text()})


@dataclass(frozen=True)
class Peak:
    """Supremum of a magnitude over frequency.

    Attributes
    ----------
    value : float
        The supremum.
    rad_s : float
        Where it is reached (rad/s; ``inf`` for the limit ω → ∞).
    range : tuple of float, optional
        ``(low, high)`` bounds of the supremum (measured plant: ``high`` is ``inf`` where the
        data do not bound it); ``(value, value)`` by default.
    resolved : bool, optional
        False when the supremum may lie where the data do not resolve the response.
    """

    value: float
    rad_s: float
    range: tuple | None = None
    resolved: bool = True

    def __post_init__(self):
        object.__setattr__(self, "range", _pair(self.range, self.value))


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
    decided : bool, optional
        False when the -1 point lies within the interpolation bound of the measured curve:
        the counts above are those of the interpolated curve, which the data do not confirm.
    """

    encirclements: int
    plant_unstable_poles: int
    controller_unstable_poles: int
    closed_loop_unstable_poles: int
    decided: bool = True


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
        Estimated relative error of the evaluated loop response on the grid (model; for a
        measured plant that of the controller's response, the data's own error being in
        the ranges below).
    delay_margin_range_s : tuple of float or None
        ``(low, high)`` bounds of ``delay_margin_s`` (None when it is None).
    ms_range, mt_range, noise_gain_peak_range, ps_peak_range : tuple of float
        ``(low, high)`` bounds of the four peaks (``high = inf`` where the data do not bound
        the peak); ``(value, value)`` for a model.
    b_ratio_stable_range : tuple or None
        ``((low_min, low_max), (high_min, high_max))``: where the ends of ``b_ratio_stable``
        may lie; None when it is None.
    b_ratio_stable_bounds : tuple
        The same for every interval of ``b_ratio_stable_intervals``.
    undecided : tuple of UndecidedInterval
        Measured plant: the bands where the data cannot decide a quantity (the stability
        verdict, a possible crossover), each with the density it would need.
    unresolved : tuple of str
        Names among ``"ms"``, ``"mt"``, ``"noise_gain_peak"``, ``"ps_peak"`` and
        ``"b_ratio_stable"`` whose value the data do not resolve (see
        :attr:`resolved_margins`).
    resolution : analysis.resolution.Resolution or None
        Measured plant: the interpolation bound of the data; None for a model.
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
    delay_margin_range_s: tuple | None = None
    ms_range: tuple | None = None
    mt_range: tuple | None = None
    noise_gain_peak_range: tuple | None = None
    ps_peak_range: tuple | None = None
    b_ratio_stable_range: tuple | None = None
    b_ratio_stable_bounds: tuple | None = None
    undecided: tuple = ()
    unresolved: tuple = ()
    resolution: object = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        for name in ("ms", "mt", "noise_gain_peak", "ps_peak"):
            object.__setattr__(self, f"{name}_range",
                               _pair(getattr(self, f"{name}_range"), getattr(self, name)))
        dm = self.delay_margin_s
        object.__setattr__(self, "delay_margin_range_s",
                           None if dm is None else _pair(self.delay_margin_range_s, dm))
        nominal = self.b_ratio_stable
        if nominal is None:
            object.__setattr__(self, "b_ratio_stable_range", None)
        elif self.b_ratio_stable_range is None:
            object.__setattr__(self, "b_ratio_stable_range",
                               ((nominal[0], nominal[0]), (nominal[1], nominal[1])))
        if self.b_ratio_stable_bounds is None:
            object.__setattr__(self, "b_ratio_stable_bounds", tuple(
                ((lo, lo), (hi, hi)) for lo, hi in self.b_ratio_stable_intervals))

    @property
    def headline_crossover(self) -> GainCrossover | None:
        """The gain crossover of the headline phase margin (None without crossover)."""
        for c in self.gain_crossovers:
            if c.rad_s == self.crossover_rad_s:
                return c
        return None

    @property
    def phase_margin_range_deg(self) -> tuple | None:
        """``(low, high)`` bounds of the headline phase margin (None without crossover)."""
        c = self.headline_crossover
        return None if c is None else c.phase_margin_range_deg

    @property
    def crossover_range_rad_s(self) -> tuple | None:
        """``(low, high)``: where the headline crossover may lie (None without one)."""
        c = self.headline_crossover
        return None if c is None else c.rad_s_range

    @property
    def decided(self) -> bool:
        """True when the closed-loop stability is decided (``closed_loop_stable`` not None)."""
        return self.closed_loop_stable is not None

    @property
    def verdict(self) -> str:
        """``"stable"``, ``"unstable"`` or ``"undecided"``."""
        if self.closed_loop_stable is None:
            return "undecided"
        return "stable" if self.closed_loop_stable else "unstable"

    @property
    def resolved_margins(self) -> dict:
        """Whether the data resolve each margin: name -> bool.

        Keys ``closed_loop_stable``, ``phase_margin`` (the headline crossover),
        ``gain_crossovers`` (every one, and no possible crossover left undecided),
        ``gain_margins`` (likewise), ``delay_margin``, ``ms``, ``mt``, ``noise_gain_peak``,
        ``ps_peak`` and ``b_ratio_stable``.  Always all True for a model.

        Returns
        -------
        dict
        """
        whats = {u.what for u in self.undecided}
        top = self.headline_crossover
        crossings = (all(c.resolved for c in self.gain_crossovers)
                     and "gain crossover" not in whats)
        out = {
            "closed_loop_stable": self.decided,
            "phase_margin": (top.resolved if top is not None else True)
            and "gain crossover" not in whats,
            "gain_crossovers": crossings,
            "gain_margins": (all(g.resolved for g in self.gain_margins)
                             and "phase crossover" not in whats),
            "delay_margin": self.decided and (self.delay_margin_s is None or crossings),
        }
        for name in ("ms", "mt", "noise_gain_peak", "ps_peak", "b_ratio_stable"):
            out[name] = name not in self.unresolved
        return out

    @property
    def resolved(self) -> bool:
        """True when the data resolve every margin (see :attr:`resolved_margins`)."""
        return all(self.resolved_margins.values())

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
        """``"stable"``, ``"UNSTABLE"``, ``"numerically unreliable"`` (model) or ``"not
        decided"`` (measured plant) (for reports)."""
        if self.closed_loop_stable is None:
            return "not decided" if self.source == "measured" else "numerically unreliable"
        return "stable" if self.closed_loop_stable else "UNSTABLE"

    def to_dict(self) -> dict:
        """A JSON-safe dict of the margins.

        Conventions: ``+inf`` is written as the string ``"inf"`` (``float("inf")`` reads it
        back); quantities that do not exist or are not meaningful are ``None`` (JSON null);
        no NaN is ever written.  ``closed_loop_stable`` is null when not decided (``verdict``
        ``"undecided"``); ``resolved`` says per margin whether the data resolve it, every
        ``*_range`` gives its bounds.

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
            "phase_margin_range_deg": _list(self.phase_margin_range_deg),
            "crossover_range_rad_s": _list(self.crossover_range_rad_s),
            "gain_crossovers": [c.to_dict() for c in self.gain_crossovers],
            "gain_margins": [g.to_dict() for g in self.gain_margins],
            "gain_margin_decrease_db": self.gain_margin_decrease_db,
            "gain_margin_increase_db": self.gain_margin_increase_db,
            "delay_margin_s": self.delay_margin_s,
            "delay_margin_range_s": _list(self.delay_margin_range_s),
            "ms": self.ms,
            "ms_range": list(self.ms_range),
            "ms_rad_s": self.ms_rad_s,
            "mt": self.mt,
            "mt_rad_s": self.mt_rad_s,
            "mt_range": list(self.mt_range),
            "noise_gain_peak": self.noise_gain_peak,
            "noise_gain_peak_range": list(self.noise_gain_peak_range),
            "noise_gain_peak_rad_s": self.noise_gain_peak_rad_s,
            "noise_gain_hf": self.noise_gain_hf,
            "noise_gain_rolloff_db_dec": self.noise_gain_rolloff_db_dec,
            "ps_peak": self.ps_peak,
            "ps_peak_rad_s": self.ps_peak_rad_s,
            "ps_peak_range": list(self.ps_peak_range),
            "b_ratio_stable": list(self.b_ratio_stable) if self.b_ratio_stable else None,
            "b_ratio_stable_range": (None if self.b_ratio_stable_range is None else
                                     [list(e) for e in self.b_ratio_stable_range]),
            "b_ratio_stable_intervals": [list(iv) for iv in self.b_ratio_stable_intervals],
            "b_ratio_stable_bounds": [[list(e) for e in b] for b in self.b_ratio_stable_bounds],
            "closed_loop_poles": _poles_json(self.closed_loop_poles),
            "nyquist": None if ny is None else {
                "encirclements": ny.encirclements,
                "plant_unstable_poles": ny.plant_unstable_poles,
                "controller_unstable_poles": ny.controller_unstable_poles,
                "closed_loop_unstable_poles": ny.closed_loop_unstable_poles,
                "decided": ny.decided,
            },
            "verdict": self.verdict,
            "resolved": self.resolved_margins,
            "undecided": [u.to_dict() for u in self.undecided],
            "resolution": _resolution_json(self.resolution),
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


def _list(v):
    return None if v is None else list(v)


def _resolution_json(r):
    """Summary of a measured response's resolution: noise and the flagged bands."""
    if r is None:
        return None
    bands = []
    for i in np.nonzero(r.flagged)[0]:
        lo, hi = float(r.omega[i]), float(r.omega[i + 1])
        if bands and bands[-1][1] == lo:
            bands[-1][1] = hi
        else:
            bands.append([lo, hi])
    ok = ~r.flagged
    return {"noise_sigma": r.noise_sigma, "noise_bound": r.noise_bound,
            "largest_bound": float(np.max(r.bound[ok])) if np.any(ok) else None,
            "flagged_rad_s": bands}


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
