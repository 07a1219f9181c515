"""Design to a specification: the fastest LADRC that meets a target and every constraint.

Given a plant (a model, or a measured frequency response), the gain estimate ``b0`` and the
order, and either the ratio ``k = wo/wc`` (default 3, Gao's rule of thumb) or one of the
bandwidths fixed, :func:`design_to_spec` solves for the free bandwidth at which a TARGET holds:

* ``phase_margin``: the headline phase margin (deg; the gain crossover with the smallest
  ``|PM|``, i.e. the worst one);
* ``ms``: the sensitivity peak ``Ms = max |S|``;
* ``crossover``: the headline gain-crossover frequency (rad/s);
* ``noise_gain``: the peak noise gain ``max |C S|`` (sensor noise to control);

subject to CONSTRAINTS that always apply (:class:`DesignConstraints`; the defaults are the
tuner's): a closed loop whose stability is decided and stable, ``Ms <= 2``, a phase margin of at
least 30 deg at EVERY gain crossover (``|PM_i| >= 30``), every gain margin beyond ±6 dB, ``wo h``
within the documented range (discrete designs) and, on a measured plant, every crossover and the
Ms peak inside the measured range and resolved by the data: each margin is judged over the bounds
the data's resolution allows it (:mod:`analysis.resolution`), and a crossing the data may hide
must clear the limits too (:func:`unresolved_margins`).

Method
------
1. The free bandwidth (``wc`` with ``wo = k wc`` or ``wo`` fixed; ``wo`` with ``wc`` fixed) may
   range only where every design number is valid (:func:`free_bandwidth_range`, from
   :mod:`adrc_design.limits`: ``wc/wo``, the gains, ``wo h <= max_wo_h``). The scan range is that
   range, or within it the given ``search_range``, or by default a range derived from the plant
   (a measured plant: a decade below its lowest frequency to its highest).
2. It is scanned on a logarithmic grid (:data:`SCAN_PER_DECADE` points a decade); where the
   loop's structure changes between neighbours (the stability verdict, the number of gain or
   phase crossovers) the interval is bisected :data:`REFINE_LEVELS` times, so that roots that
   appear in pairs where a resonance starts to cross 0 dB are bracketed too; and where the
   scan comes near the target (:data:`EXTREMUM_REACH`) at a local extremum without reaching
   it, the extremum is located, so that a pair of roots between two scan points (a dip
   through the target) is bracketed as well.
3. EVERY sign change of ``target - value`` between neighbours is refined by
   :func:`scipy.optimize.brentq`; a root counts when the target holds there to
   :data:`TARGET_TOLERANCE` (a jump of the headline crossover brackets a sign change without a
   root: it is dropped).
4. Every constraint is evaluated at every root (:func:`check_constraints`).

Rule: of the roots that meet every constraint, the design with the LARGEST free bandwidth is
returned (the fastest design the specification allows: the largest ``wc``, or with ``wc`` fixed
the largest ``wo``); every other root is listed in ``alternatives`` with its margins and the
constraints it breaks. When no root meets every constraint, :class:`SpecificationNotMetError`
names the constraint the fastest root breaks (or, without a root, why) and the best achievable:
of the scanned designs that meet every constraint, the one whose target value is nearest to the
target (in degrees for the phase margin, on a log scale otherwise; ties to the larger
bandwidth). A design on measured data whose stability the data cannot decide is never met: the
message then says "the data cannot decide".

Scope: roots closer together than the finest scan step, with no change of the loop's structure
between them, can be missed; give a narrower ``search_range`` or more ``scan_points`` to look
closer.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, fields

import numpy as np

from ._validation import check_choice, check_int, check_nonzero
from .design import P_ON_VARIANTS, LADRCDesign
from .errors import AdrcDesignError, InvalidParameterError
from .limits import (
    GAIN_EXPONENT_LIMIT,
    MAX_WC_OVER_WO,
    MAX_WO_H,
    MIN_WC_OVER_WO,
    MIN_WO_H,
)
from .measured import MeasuredFRD

__all__ = [
    "TARGETS",
    "CONSTRAINTS",
    "SCAN_PER_DECADE",
    "REFINE_LEVELS",
    "EXTREMUM_REACH",
    "TARGET_TOLERANCE",
    "SELECTION_RULE",
    "DesignConstraints",
    "Violation",
    "Candidate",
    "SpecDesignResult",
    "SpecificationNotMetError",
    "design_to_spec",
    "check_constraints",
    "free_bandwidth_range",
    "unresolved_margins",
    "plant_margins",
    "high_frequency_gain",
    "is_frd",
]

#: target name -> (Margins attribute, unit, description)
TARGETS = {
    "phase_margin": ("phase_margin_deg", "deg", "phase margin"),
    "ms": ("ms", "", "sensitivity peak Ms"),
    "crossover": ("crossover_rad_s", "rad/s", "gain crossover"),
    "noise_gain": ("noise_gain_peak", "", "peak noise gain max |C S|"),
}
#: target name -> the Margins attribute of its bounds (measured plant: the data's resolution)
_TARGET_RANGES = {"phase_margin": "phase_margin_range_deg", "ms": "ms_range",
                  "crossover": "crossover_range_rad_s", "noise_gain": "noise_gain_peak_range"}
#: constraint name -> what it requires (the names of :attr:`Violation.name`)
CONSTRAINTS = {
    "decided": "the closed-loop stability is decided (by the poles, or by the data)",
    "stable": "the closed loop is stable",
    "ms": "Ms <= max_ms",
    "phase_margin": "|PM| >= min_phase_margin_deg at every gain crossover",
    "gain_margin": "every gain margin beyond +-min_gain_margin_db",
    "noise_gain": "max |C S| <= max_noise_gain",
    "measured": "measured plant: every crossover and the Ms peak inside the measured range",
    "resolved": "measured plant: the data resolve every margin the design is judged on",
}
#: points a decade of the scan of the free bandwidth
SCAN_PER_DECADE = 6
#: bisections of an interval of the scan where the loop's structure changes
REFINE_LEVELS = 2
#: how near to the target a local extremum of the scan must come to be searched for a dip
#: through it: degrees for the phase margin, the absolute natural log of the ratio otherwise
EXTREMUM_REACH = {"phase_margin": 10.0, "ms": 0.2, "crossover": 0.2, "noise_gain": 0.2}
#: a root must meet its target to this: degrees for the phase margin, relative otherwise
TARGET_TOLERANCE = {"phase_margin": 0.05, "ms": 1e-3, "crossover": 1e-3, "noise_gain": 1e-3}
#: the selection rule, as stated in the help and the JSON
SELECTION_RULE = ("of the roots of the target that meet every constraint, the largest free "
                  "bandwidth (the fastest design)")
#: golden-section steps of the search for a dip through the target
_DIP_STEPS = 14
#: fewest and most points of the initial scan
_MIN_SCAN, _MAX_SCAN = 12, 160


# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DesignConstraints:
    """Constraints every design to a specification must meet (defaults: the tuner's).

    Parameters
    ----------
    max_ms : float, optional
        Ceiling of the sensitivity peak ``Ms`` (> 1; ``inf`` lifts it). Default 2.
    min_phase_margin_deg : float, optional
        Smallest ``|PM|`` allowed at any gain crossover, degrees in [0, 180). Default 30.
    min_gain_margin_db : float, optional
        Every phase crossover must have ``|L|`` at least this far from 0 dB (both the decrease
        and the increase margin beyond it), dB >= 0. Default 6.
    max_noise_gain : float, optional
        Ceiling of the noise-gain peak ``max |C S|`` (> 0). Default ``inf`` (none).
    max_wo_h : float, optional
        Ceiling of ``wo h`` for a discrete design, in (1e-15, 2] (the documented range).
        Default 2. The scan never goes beyond it.
    require_measured : bool, optional
        Measured plant: every gain and phase crossover and the Ms peak inside the measured
        range, and ``|L| < 1`` at its highest frequency (no crossover above it). Default True.
    require_resolved : bool, optional
        Measured plant: the data resolve every crossover, gain margin, the Ms peak and the
        target (:func:`unresolved_margins`). Default True. The stability verdict must be
        decided whatever this says.

    Raises
    ------
    InvalidParameterError, TypeError
        A value out of its range or of the wrong type (the message names the field).
    """

    max_ms: float = 2.0
    min_phase_margin_deg: float = 30.0
    min_gain_margin_db: float = 6.0
    max_noise_gain: float = math.inf
    max_wo_h: float = MAX_WO_H
    require_measured: bool = True
    require_resolved: bool = True

    def __post_init__(self):
        _check_constraint_fields({f.name: getattr(self, f.name) for f in fields(self)}, {})

    @classmethod
    def from_options(cls, names: dict | None = None, **values) -> DesignConstraints:
        """Constraints whose errors name the caller's options.

        Parameters
        ----------
        names : dict, optional
            Field -> the name to use in errors (``{"max_ms": "--max-ms"}``).
        **values
            Fields; None leaves a field at its default.

        Returns
        -------
        DesignConstraints
        """
        given = {k: v for k, v in values.items() if v is not None}
        unknown = set(given) - {f.name for f in fields(cls)}
        if unknown:
            raise TypeError(f"unknown constraint(s): {', '.join(sorted(unknown))}")
        defaults = {f.name: f.default for f in fields(cls)}
        _check_constraint_fields({**defaults, **given}, names or {})
        return cls(**given)

    def describe(self, measured: bool = True, discrete: bool = True) -> str:
        """The constraints in one line (for reports and the command line).

        Parameters
        ----------
        measured : bool, optional
            Include the measured-plant constraints.
        discrete : bool, optional
            Include the ``wo h`` ceiling.

        Returns
        -------
        str
        """
        parts = ["stable (decided)"]
        if math.isfinite(self.max_ms):
            parts.append(f"Ms <= {self.max_ms:g}")
        if self.min_phase_margin_deg > 0:
            parts.append(f"|PM| >= {self.min_phase_margin_deg:g} deg at every crossover")
        if self.min_gain_margin_db > 0:
            parts.append(f"gain margins beyond +-{self.min_gain_margin_db:g} dB")
        if math.isfinite(self.max_noise_gain):
            parts.append(f"max |C S| <= {self.max_noise_gain:g}")
        if discrete:
            parts.append(f"wo h <= {self.max_wo_h:g}")
        if measured and self.require_measured:
            parts.append("every crossover inside the measured range")
        if measured and self.require_resolved:
            parts.append("resolved by the data")
        return ", ".join(parts)

    def to_dict(self) -> dict:
        """JSON-safe fields (``inf`` as ``"inf"``).

        Returns
        -------
        dict
        """
        return {f.name: (getattr(self, f.name) if not isinstance(getattr(self, f.name), float)
                         or math.isfinite(getattr(self, f.name)) else "inf")
                for f in fields(self)}


def _check_constraint_fields(v: dict, names: dict) -> None:
    def name(key):
        return names.get(key, key)

    def number(key):
        x = v[key]
        if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)):
            raise TypeError(f"{name(key)} must be a number, got {type(x).__name__} {x!r}")
        x = float(x)
        if math.isnan(x):
            raise InvalidParameterError(f"{name(key)} must be a number, got nan")
        return x

    ms = number("max_ms")
    if not ms > 1:
        raise InvalidParameterError(f"{name('max_ms')} must be > 1 (Ms = max |S| >= 1 for a "
                                    f"loop that rolls off; inf lifts it), got {ms:g}")
    pm = number("min_phase_margin_deg")
    if not 0 <= pm < 180:
        raise InvalidParameterError(f"{name('min_phase_margin_deg')} must be in [0, 180) deg, "
                                    f"got {pm:g}")
    gm = number("min_gain_margin_db")
    if not (math.isfinite(gm) and gm >= 0):
        raise InvalidParameterError(f"{name('min_gain_margin_db')} must be finite and >= 0 dB, "
                                    f"got {gm:g}")
    ng = number("max_noise_gain")
    if not ng > 0:
        raise InvalidParameterError(f"{name('max_noise_gain')} must be > 0 (inf lifts it), got "
                                    f"{ng:g}")
    wh = number("max_wo_h")
    if not MIN_WO_H < wh <= MAX_WO_H:
        raise InvalidParameterError(f"{name('max_wo_h')} must be in ({MIN_WO_H:g}, "
                                    f"{MAX_WO_H:g}] (the documented range of wo h), got {wh:g}")
    for key in ("require_measured", "require_resolved"):
        if not isinstance(v[key], (bool, np.bool_)):
            raise TypeError(f"{name(key)} must be True or False, got {v[key]!r}")


@dataclass(frozen=True)
class Violation:
    """A constraint a design breaks.

    Attributes
    ----------
    name : str
        A key of :data:`CONSTRAINTS`.
    text : str
        What is broken, with the numbers (``"Ms = 3.14 > 2"``).
    """

    name: str
    text: str


@dataclass(frozen=True)
class Candidate:
    """One root of the target, with its margins and the constraints it breaks.

    Attributes
    ----------
    x : float
        The free bandwidth (rad/s).
    design : LADRCDesign
        The design there.
    margins : analysis.Margins
        Its margins on the plant.
    achieved : float
        The target quantity of the design.
    achieved_range : tuple of float
        Its bounds (measured plant: from the data's resolution; ``(achieved, achieved)``
        otherwise).
    violations : tuple of Violation
        The constraints it breaks (empty: it meets every one).
    """

    x: float
    design: LADRCDesign = field(repr=False)
    margins: object = field(repr=False)
    achieved: float
    achieved_range: tuple
    violations: tuple = ()

    @property
    def meets(self) -> bool:
        """True when the design meets every constraint."""
        return not self.violations

    @property
    def broken(self) -> tuple:
        """Names of the constraints it breaks."""
        return tuple(v.name for v in self.violations)

    def to_dict(self) -> dict:
        """JSON-safe: the bandwidths, the target value, the constraints broken and every margin.

        Returns
        -------
        dict
        """
        from analysis import json_safe

        return json_safe({
            "wo": float(self.design.wo), "wc": float(self.design.wc),
            "k_ratio": float(self.design.wo / self.design.wc),
            "achieved": self.achieved, "achieved_range": list(self.achieved_range),
            "meets_constraints": self.meets,
            "broken": [{"name": v.name, "text": v.text} for v in self.violations],
            "margins": self.margins.to_dict(),
        })


@dataclass(frozen=True)
class SpecDesignResult:
    """A design meeting a target and every constraint, with all its margins.

    Attributes
    ----------
    design : LADRCDesign
        The design.
    margins : analysis.Margins
        Its margins on the plant.
    target : str
        The target's name (a key of :data:`TARGETS`).
    value : float
        The target value.
    achieved : float
        The target quantity of the design.
    free : str
        The bandwidth solved for: ``"wc"`` or ``"wo"``.
    roots : tuple of float
        Every root of the target found (rad/s of the free bandwidth), whether it meets the
        constraints or not.
    scan : dict
        The scan: ``{"x": ..., "value": ..., "stable": ..., "meets": ...}`` lists over every
        evaluated design (``meets``: every constraint holds there, the target aside).
    constraints : DesignConstraints
        The constraints applied.
    alternatives : tuple of Candidate
        The other roots, each with its margins and the constraints it breaks.
    search_range : tuple of float
        The scanned range of the free bandwidth (rad/s).
    achieved_range : tuple of float
        Bounds of ``achieved`` (see :attr:`Candidate.achieved_range`).
    """

    design: LADRCDesign
    margins: object = field(repr=False)
    target: str
    value: float
    achieved: float
    free: str
    roots: tuple = ()
    scan: dict = field(default_factory=dict, repr=False, compare=False, hash=False)
    constraints: DesignConstraints = field(default_factory=DesignConstraints)
    alternatives: tuple = field(default=(), repr=False)
    search_range: tuple = ()
    achieved_range: tuple = ()

    def to_dict(self) -> dict:
        """JSON-safe: the margins' fields plus ``order``, ``b0``, ``wo``, ``wc``, ``h``,
        ``k_ratio``, the target, the constraints, the rule and the ``alternatives``.

        Returns
        -------
        dict
        """
        from analysis import json_safe

        d = dict(self.margins.to_dict())
        d.update(order=int(self.design.order), b0=float(self.design.b0),
                 wo=float(self.design.wo), wc=float(self.design.wc),
                 h=None if self.design.h is None else float(self.design.h),
                 k_ratio=float(self.design.wo / self.design.wc))
        d["target"] = {"name": self.target, "value": self.value, "achieved": self.achieved,
                       "achieved_range": list(self.achieved_range or (self.achieved,) * 2),
                       "free": self.free, "roots_rad_s": list(self.roots),
                       "search_range_rad_s": list(self.search_range),
                       "scan_points": len(self.scan.get("x", ())), "rule": SELECTION_RULE}
        d["constraints"] = self.constraints.to_dict()
        d["alternatives"] = [c.to_dict() for c in self.alternatives]
        return json_safe(d)


class SpecificationNotMetError(AdrcDesignError):
    """No design in the range meets the target and every constraint.

    Parameters
    ----------
    message : str
        The one-line explanation: the broken constraint(s) and the best achievable.
    target : str
        The target's name.
    value : float
        The target value.
    best_value : float or None
        The target quantity of the best achievable design (None when no scanned design meets
        every constraint).
    best_at : float or None
        The free bandwidth of that design (rad/s).
    free : str
        ``"wc"`` or ``"wo"``.
    best : SpecDesignResult or None
        That design and its margins.
    candidates : tuple of Candidate, optional
        Every root of the target, each with the constraints it breaks.
    violations : tuple of Violation, optional
        The constraints the fastest root breaks (without a root: those of the scanned design
        nearest to the target).
    undecided : bool, optional
        True when the data cannot decide: the reported design's stability is not decided, or
        its root breaks nothing but what the data leave open (the message says so).
    search_range : tuple of float, optional
        The scanned range (rad/s).
    constraints : DesignConstraints, optional
        The constraints applied.

    Notes
    -----
    Each parameter but ``message`` is kept as an attribute of the same name.
    """

    def __init__(self, message, *, target, value, best_value, best_at, free, best=None,
                 candidates=(), violations=(), undecided=False, search_range=(),
                 constraints=None):
        super().__init__(message)
        self.target = target
        self.value = value
        self.best_value = best_value
        self.best_at = best_at
        self.free = free
        self.best = best
        self.candidates = tuple(candidates)
        self.violations = tuple(violations)
        self.undecided = bool(undecided)
        self.search_range = tuple(search_range)
        self.constraints = constraints

    def to_dict(self) -> dict:
        """JSON-safe account of the failure (``"met": false``).

        Returns
        -------
        dict
        """
        from analysis import json_safe

        return json_safe({
            "met": False, "undecided": self.undecided, "message": str(self),
            "target": {"name": self.target, "value": self.value, "best_value": self.best_value,
                       "best_at_rad_s": self.best_at, "free": self.free,
                       "search_range_rad_s": list(self.search_range), "rule": SELECTION_RULE},
            "broken": [{"name": v.name, "text": v.text} for v in self.violations],
            "constraints": None if self.constraints is None else self.constraints.to_dict(),
            "alternatives": [c.to_dict() for c in self.candidates],
            "best": None if self.best is None else self.best.to_dict(),
        })


# --------------------------------------------------------------------------------------------
def is_frd(plant) -> bool:
    """True for a measured plant (``MeasuredFRD`` or ``control.FrequencyResponseData``).

    Parameters
    ----------
    plant : object
        The plant.

    Returns
    -------
    bool
    """
    if isinstance(plant, MeasuredFRD):
        return True
    import control

    return isinstance(plant, control.FrequencyResponseData)


def _as_control_frd(plant):
    return plant.frd() if isinstance(plant, MeasuredFRD) else plant


def plant_margins(design, plant, *, extra_delay: int = 0, unstable_plant_poles: int = 0,
                  plant_integrators: int = 0):
    """Every margin of an LADRC design on a plant model or a measured response.

    A model goes through :func:`analysis.loops` (normalized by ``design.wc``), a measured
    response through :func:`analysis.frd_loops` (Nyquist criterion).

    Parameters
    ----------
    design : LADRCDesign
        Continuous or discrete.
    plant : control.LTI, control.FrequencyResponseData or MeasuredFRD
        The plant ``u -> y`` (continuous; discretized or converted for a discrete design).
    extra_delay : int, optional
        Samples of computation delay (discrete designs).
    unstable_plant_poles : int, optional
        Unstable poles of a measured plant (the Nyquist criterion's ``P``); ignored for a
        model, whose poles are known.
    plant_integrators : int, optional
        Integrators of a measured plant (closed analytically below the data).

    Returns
    -------
    analysis.Margins

    Raises
    ------
    TypeError, ValueError
        As :func:`analysis.loops` / :func:`analysis.frd_loops` raise for the inputs.
    """
    from analysis import frd_loops, loops, margins

    if is_frd(plant):
        lp = frd_loops(design.controller_ss(), _as_control_frd(plant),
                       unstable_plant_poles=unstable_plant_poles,
                       plant_integrators=plant_integrators, extra_delay=extra_delay)
    else:
        lp = loops(design.controller_ss(), plant, extra_delay=extra_delay,
                   frequency_scale=float(design.wc))
    return margins(lp)


def high_frequency_gain(plant, order: int) -> float:
    """``b = lim s^order P(s)`` of a model whose relative degree is ``order``.

    Parameters
    ----------
    plant : control.LTI
        Continuous SISO model.
    order : int
        The expected relative degree (>= 1).

    Returns
    -------
    float
        The first non-zero Markov parameter ``C A^(order-1) B``.

    Raises
    ------
    ValueError
        The relative degree is not ``order`` (then ``b`` of order ``order`` is not defined).
    """
    import control

    order = check_int("order", order, minimum=1)
    ss = control.ss(plant)
    A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    scale = max(1.0, float(np.max(np.abs(A))) if A.size else 1.0)
    markov = [float(D[0, 0])]
    v = B
    for _ in range(A.shape[0]):
        markov.append(float((C @ v)[0, 0]))
        v = A @ v
    # the relative degree: the first Markov parameter that is not round-off
    ref = max(abs(m) / scale ** k for k, m in enumerate(markov)) or 1.0
    rel = next((k for k, m in enumerate(markov) if abs(m) / scale ** k > 1e-9 * ref), None)
    if rel != order:
        raise InvalidParameterError(f"the plant's relative degree is {rel}, not the order "
                                    f"{order}: its high-frequency gain of order {order} is not "
                                    "defined (give b0)")
    return markov[rel]


# --------------------------------------------------------------------------------------------
def free_bandwidth_range(order: int, b0: float, *, k: float | None = None,
                         wo: float | None = None, wc: float | None = None,
                         h: float | None = None, max_wo_h: float = MAX_WO_H,
                         names: dict | None = None) -> tuple:
    """The range of the free bandwidth in which every design number is valid.

    With ``wc`` free (``k`` or ``wo`` given, or neither: ``k = 3``) or ``wo`` free (``wc``
    given), the range where ``wc/wo``, ``wo^(n+1)``, ``wc^n``, ``wc^n/|b0|`` and ``wo h`` lie
    in their documented ranges (:mod:`adrc_design.limits`), ``wo h`` at most ``max_wo_h``.

    Parameters
    ----------
    order : int
        LADRC order.
    b0 : float
        Gain estimate (non-zero).
    k, wo, wc : float, optional
        At most one: the ratio ``wo/wc`` held, or the fixed bandwidth.
    h : float, optional
        Sample time (s) of a discrete design.
    max_wo_h : float, optional
        Ceiling of ``wo h`` (default the documented 2).
    names : dict, optional
        How the caller names ``k``, ``wo``, ``wc``, ``h``, ``b0``, ``max_wo_h`` in errors.

    Returns
    -------
    (float, float)
        ``(low, high)`` in rad/s (inclusive, a hair inside the limits).

    Raises
    ------
    InvalidParameterError
        ``k`` outside [0.1, 1000], a fixed bandwidth that no free one can pair with, or an
        empty range (the message names the options).
    """
    names = {} if names is None else names

    def nm(key):
        return names.get(key, key)

    n = int(order)
    lim = GAIN_EXPONENT_LIMIT
    lo, hi = 0.0, math.inf
    free = "wo" if wc is not None else "wc"

    def cap(a, b):
        nonlocal lo, hi
        lo, hi = max(lo, a), min(hi, b)

    def gain(what, key, log10):
        # a gain of the fixed bandwidth alone: the message names the user's option
        if not -lim <= log10 <= lim:
            raise InvalidParameterError(
                f"{nm(key)} makes the gain {what} = 1e{log10:.0f}, outside 1e-{lim:.0f} ... "
                f"1e{lim:.0f} (every gain must be a finite double)")

    kk = 3.0 if (k is None and wo is None and wc is None) else k
    if free == "wc" and wo is None:
        kk = float(kk)
        k_lo, k_hi = 1.0 / MAX_WC_OVER_WO, 1.0 / MIN_WC_OVER_WO
        if not (math.isfinite(kk) and k_lo <= kk <= k_hi):
            raise InvalidParameterError(
                f"{nm('k')} must be in [{k_lo:g}, {k_hi:g}] (wo = k wc; the documented range "
                f"of wc/wo is [{MIN_WC_OVER_WO:g}, {MAX_WC_OVER_WO:g}]), got {kk:g}")
        cap(10 ** (-lim / (n + 1)) / kk, 10 ** (lim / (n + 1)) / kk)  # wo^(n+1)
        if h is not None:
            cap(MIN_WO_H / (kk * h), max_wo_h / (kk * h))
    if free == "wc":
        cap(10 ** (-lim / n), 10 ** (lim / n))  # wc^n
        cap((abs(b0) * 10 ** -lim) ** (1 / n), (abs(b0) * 10 ** lim) ** (1 / n))  # wc^n/|b0|
        if wo is not None:
            gain(f"wo^{n + 1}", "wo", (n + 1) * math.log10(wo))
            if h is not None and not MIN_WO_H <= wo * h <= max_wo_h:
                raise InvalidParameterError(
                    f"{nm('wo')} * {nm('h')} must be in [{MIN_WO_H:g}, {max_wo_h:g}]"
                    + (f" ({nm('max_wo_h')})" if max_wo_h != MAX_WO_H else "")
                    + f", got {wo * h:.3g} (wo = {wo:.6g} rad/s, h = {h:.6g} s)")
            cap(MIN_WC_OVER_WO * wo, MAX_WC_OVER_WO * wo)
    else:
        gain(f"wc^{n}", "wc", n * math.log10(wc))
        gain(f"wc^{n} / |b0|", "wc", n * math.log10(wc) - math.log10(abs(b0)))
        cap(10 ** (-lim / (n + 1)), 10 ** (lim / (n + 1)))  # wo^(n+1)
        cap(wc / MAX_WC_OVER_WO, wc / MIN_WC_OVER_WO)
        if h is not None:
            cap(MIN_WO_H / h, max_wo_h / h)
    if not lo <= hi:
        given = ", ".join(f"{nm(a)} = {v:.6g}" for a, v in (("k", k), ("wo", wo), ("wc", wc),
                                                              ("h", h)) if v is not None)
        raise InvalidParameterError(
            f"no {free} gives a valid design with {given or 'these options'}: wc/wo must be in "
            f"[{MIN_WC_OVER_WO:g}, {MAX_WC_OVER_WO:g}], wo h in [{MIN_WO_H:g}, {max_wo_h:g}] "
            "and every gain a finite double")
    return lo * (1 + 1e-12), hi * (1 - 1e-12)


def _default_range(plant, free, order, b0, wc_fixed, wo_fixed, k):
    """A scan range (rad/s) for the free bandwidth, from the plant."""
    if free == "wo":
        return wc_fixed / MAX_WC_OVER_WO, wc_fixed / MIN_WC_OVER_WO
    if wo_fixed is not None:
        return wo_fixed * MIN_WC_OVER_WO, wo_fixed * MAX_WC_OVER_WO
    if is_frd(plant):
        w = np.asarray(_as_control_frd(plant).omega, dtype=float)
        # the loop crosses over near wc: a decade below the data (to list designs whose
        # crossover falls below them) up to the highest measured frequency
        return float(w.min()) / 10.0, float(w.max())
    import control

    roots = np.concatenate([np.atleast_1d(control.poles(plant)),
                            np.atleast_1d(control.zeros(plant))])
    mags = np.abs(roots[np.isfinite(roots) & (np.abs(roots) > 0)])
    base = abs(b0) ** (1.0 / order)
    if mags.size:
        return float(mags.min()) / 30.0, max(float(mags.max()), base) * 1000.0
    return base * 1e-3, base * 1e3


# --------------------------------------------------------------------------------------------
def _pair(m, attr, value):
    """``(lo, hi)`` bounds of a margin (the analysis's; a model's are the value itself)."""
    r = getattr(m, attr)
    if r is None:
        return (value, value)
    lo, hi = r
    return (float(lo), float(hi))


def _min_abs(lo, hi):
    return 0.0 if lo <= 0 <= hi else min(abs(lo), abs(hi))


def unresolved_margins(margins, constraints: DesignConstraints | None = None) -> tuple:
    """Why the data cannot confirm a measured loop's constraints (empty: they can).

    From the analysis's resolution bounds (``Margins.resolution``, ``Margins.undecided``):
    every band where the data leave a crossing open (``|L|`` may reach 1, or ``∠L`` -180°,
    where the interpolated loop does not) counts unless the crossing cannot break a
    constraint there: a hidden gain crossover where the phase of ``L`` stays, within the
    data's bound, at least ``min_phase_margin_deg`` from -180°, a hidden phase crossover where
    ``|L|`` stays at least ``min_gain_margin_db`` from 0 dB. The margins the data do show are
    judged over their bounds by :func:`check_constraints`, the stability verdict by its own
    constraint.

    Parameters
    ----------
    margins : analysis.Margins
        Margins of a loop (a model's are always resolved).
    constraints : DesignConstraints, optional
        The limits a hidden crossing is measured against (default: the defaults).

    Returns
    -------
    tuple of str
        One sentence per band or margin the data leave open.
    """
    if margins.source != "measured":
        return ()
    c = DesignConstraints() if constraints is None else constraints
    res = margins.resolution
    out = []
    for u in margins.undecided:
        if u.what == "gain crossover":
            pm = _hidden_crossing_clearance(margins, res, u.rad_s_range, phase=True)
            if pm < c.min_phase_margin_deg:
                out.append(u.text() + (f" (a crossover there could have |PM| down to "
                                       f"{max(pm, 0.0):.3g} deg)"))
        elif u.what == "phase crossover":
            gm = _hidden_crossing_clearance(margins, res, u.rad_s_range, phase=False)
            if gm < c.min_gain_margin_db:
                out.append(u.text() + (" (|L| there is not bounded away from 0 dB)"
                                       if not math.isfinite(gm) or gm <= 0 else
                                       f" (a gain margin there could be as small as "
                                       f"{gm:.3g} dB)"))
    return tuple(dict.fromkeys(out))


def _hidden_crossing_clearance(m, res, band, *, phase: bool) -> float:
    """Least distance, over a band and within the data's bound, of ``∠L`` from -180° (deg;
    ``phase``) or of ``|L|`` from 0 dB (dB)."""
    lp = m.loops
    w = np.asarray(lp.omega, dtype=float)
    lo, hi = band
    i0 = max(int(np.searchsorted(w, lo, side="right")) - 1, 0)
    i1 = min(int(np.searchsorted(w, hi, side="left")), w.size - 1)
    worst = math.inf
    for i in range(i0, max(i1, i0 + 1)):
        if i + 1 >= w.size:
            break
        pts = np.geomspace(w[i], w[i + 1], 9)
        L = lp.frequency_response("L", pts)
        b = float(res.bound[i])
        if phase:
            # the phase is bounded even where the magnitude is not: it moves monotonically
            # between the measured values there
            pb = (abs(math.radians(float(res.phase_step_deg[i])))
                  if bool(res.unbounded[i]) or not math.isfinite(b) else b)
            d = float(np.min(math.pi - np.abs(np.angle(L)))) - pb
            worst = min(worst, math.degrees(d))
        else:
            if bool(res.unbounded[i]) or not math.isfinite(b):
                return -math.inf
            d = float(np.min(np.abs(np.log(np.abs(L))))) - b
            worst = min(worst, 20.0 * d / math.log(10.0))
    return worst


def check_constraints(margins, constraints: DesignConstraints | None = None) -> tuple:
    """The constraints a design's margins break (see :class:`DesignConstraints`).

    On a measured plant with ``require_resolved`` every margin is judged over the bounds the
    analysis gives it (the data's resolution): a constraint holds only when it holds over the
    whole range the data allow, and a crossing the data may hide counts too
    (:func:`unresolved_margins`). Without ``require_resolved`` the interpolated values are
    judged. The closed-loop stability must be decided either way.

    Parameters
    ----------
    margins : analysis.Margins
        The design's margins on the plant.
    constraints : DesignConstraints, optional
        Default: the defaults.

    Returns
    -------
    tuple of Violation
        Empty when every constraint holds.
    """
    c = DesignConstraints() if constraints is None else constraints
    m = margins
    out = []
    measured = m.source == "measured"
    bounds = not measured or c.require_resolved

    def rng(obj, attr, value):
        return _pair(obj, attr, value) if bounds else (value, value)

    if m.closed_loop_stable is None:
        why = next((u for u in m.undecided if u.what == "stability"), None)
        why = why.text() if why is not None else (m.reliability_notes[0] if m.reliability_notes
                                                  else "no reason given")
        out.append(Violation("decided", ("the data cannot decide the closed-loop stability: "
                                         if measured else "the closed-loop stability is "
                                         "numerically unreliable: ") + why))
    elif m.closed_loop_stable is False:
        ny = m.nyquist
        extra = (f" (Z = N + P = {ny.closed_loop_unstable_poles})" if ny is not None else "")
        out.append(Violation("stable", "the closed loop is unstable" + extra))
    # the phase margin at every crossover
    worst = None
    for g in m.gain_crossovers:
        lo, hi = rng(g, "phase_margin_range_deg", g.phase_margin_deg)
        pm = min(_min_abs(lo, hi), abs(g.phase_margin_deg))
        if pm < c.min_phase_margin_deg and (worst is None or pm < worst[0]):
            worst = (pm, g)
    if worst is not None:
        pm, g = worst
        within = ("" if _same(pm, abs(g.phase_margin_deg)) else
                  f" (down to {pm:.3g} deg within the data's bound)")
        out.append(Violation("phase_margin", f"|PM| = {abs(g.phase_margin_deg):.3g} deg"
                             f"{within} at {g.rad_s:.4g} rad/s < {c.min_phase_margin_deg:g} deg"))
    # every gain margin beyond +-min_gain_margin_db
    gm_worst = None
    for g in m.gain_margins:
        db_lo, db_hi = g.db_range if bounds else (g.db, g.db)
        gap = min(_min_abs(db_lo, db_hi), abs(g.db))
        if gap < c.min_gain_margin_db and (gm_worst is None or gap < gm_worst[0]):
            gm_worst = (gap, g)
    if gm_worst is not None:
        gap, g = gm_worst
        within = ("" if _same(gap, abs(g.db)) else " (the data's bound reaches 0 dB)" if gap == 0
                  else f" (within the data's bound, {gap:.3g} dB from 0 dB)")
        out.append(Violation("gain_margin", f"gain margin {g.db:+.3g} dB{within} at "
                             f"{g.rad_s:.4g} rad/s is inside +-{c.min_gain_margin_db:g} dB"))
    ms_hi = max(rng(m, "ms_range", m.ms)[1], m.ms)
    if ms_hi > c.max_ms:
        within = "" if _same(ms_hi, m.ms) else f" (up to {ms_hi:.4g} within the data's bound)"
        out.append(Violation("ms", f"Ms = {m.ms:.4g}{within} > {c.max_ms:g}"))
    cs_hi = max(rng(m, "noise_gain_peak_range", m.noise_gain_peak)[1], m.noise_gain_peak)
    if cs_hi > c.max_noise_gain:
        within = ("" if _same(cs_hi, m.noise_gain_peak) else
                  f" (up to {cs_hi:.4g} within the data's bound)")
        out.append(Violation("noise_gain", f"max |C S| = {m.noise_gain_peak:.4g}{within} > "
                             f"{c.max_noise_gain:g}"))
    if measured and c.require_measured:
        text = _outside_measured(m)
        if text:
            out.append(Violation("measured", text))
    if measured and c.require_resolved:
        texts = unresolved_margins(m, c)
        if texts:
            more = f" (and {len(texts) - 1} more)" if len(texts) > 1 else ""
            out.append(Violation("resolved", texts[0] + more))
    return tuple(out)


def _same(a, b) -> bool:
    """Equal but for round-off (a bound that is the value itself)."""
    return abs(a - b) <= 1e-9 * max(1.0, abs(b))


def _outside_measured(m) -> str:
    lo, hi = m.frequency_range_rad_s
    tol = 1e-9
    for what, w in ([("gain crossover", c.rad_s) for c in m.gain_crossovers]
                    + [("phase crossover", g.rad_s) for g in m.gain_margins]):
        if not lo * (1 - tol) <= w <= hi * (1 + tol):
            side = "below" if w < lo else "above"
            return (f"the {what} at {w:.4g} rad/s lies {side} the measured range "
                    f"{lo:.4g} to {hi:.4g} rad/s")
    try:
        top = float(np.abs(m.loops.frequency_response("L", [hi])[0]))
    except (AttributeError, ValueError):  # pragma: no cover - a loop without a response
        top = 0.0
    if top >= 1.0:
        return (f"|L| = {top:.3g} at the highest measured frequency {hi:.4g} rad/s: gain "
                "crossovers above the measured range are not excluded")
    if not lo * (1 + tol) < m.ms_rad_s < hi * (1 - tol):
        return (f"the Ms peak lies at the edge of the measured range ({m.ms_rad_s:.4g} rad/s): "
                "the supremum may lie outside it")
    return ""


# --------------------------------------------------------------------------------------------
def _target_value(m, target):
    v = getattr(m, TARGETS[target][0])
    if v is None or not math.isfinite(v):
        return None
    return float(v)


def _distance(target, a, value):
    """How far a target quantity is from the target (degrees, or the absolute natural log of the ratio)."""
    if target == "phase_margin":
        return abs(a - value)
    if a <= 0:
        return math.inf
    return abs(math.log(a / value))


def _dips(xs, evaluate, target, value):
    """Free bandwidths where the target quantity dips through the target between scan points.

    A local extremum of the scan that comes within :data:`EXTREMUM_REACH` of the target
    without reaching it may hide two roots between its neighbours (a tangency): the extremum
    is searched (golden sections in ``ln x``, stopping as soon as the target is passed) and
    the point past the target returned.
    """
    vals = [evaluate(x)[2] for x in xs]
    out = []
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    for i in range(1, len(xs) - 1):
        a, v, b = vals[i - 1], vals[i], vals[i + 1]
        if a is None or v is None or b is None:
            continue
        side = math.copysign(1.0, v - value)
        # the scan comes nearest to the target at i, from one side, both neighbours farther by
        # more than the target's tolerance (a plateau, flat to round-off, is no extremum)
        tol = TARGET_TOLERANCE[target] * (1.0 if target == "phase_margin" else abs(value))
        if not (side * (a - v) > tol and side * (b - v) > tol and side * (v - value) > 0):
            continue
        if _distance(target, v, value) > EXTREMUM_REACH[target]:
            continue

        def f(u):
            w = evaluate(math.exp(u))[2]
            return math.inf if w is None else side * (w - value)

        lo, mid, hi = math.log(xs[i - 1]), math.log(xs[i]), math.log(xs[i + 1])
        fm = side * (v - value)
        for _ in range(_DIP_STEPS):
            # probe the larger side of the bracket (lo, mid, hi) around the best point mid
            left = mid - lo > hi - mid
            u = mid - (1 - ratio) * (mid - lo) if left else mid + (1 - ratio) * (hi - mid)
            fu = f(u)
            if fu < 0:
                out.append(float(math.exp(u)))
                break
            if fu < fm:
                lo, hi = (lo, mid) if left else (mid, hi)
                mid, fm = u, fu
            elif left:
                lo = u
            else:
                hi = u
    return out


def _structure(m):
    if m is None:
        return None
    return (m.closed_loop_stable, len(m.gain_crossovers), len(m.gain_margins))


def design_to_spec(plant, *, b0: float, order: int = 2, target: str, value: float,
                   k: float | None = None, wo: float | None = None, wc: float | None = None,
                   h: float | None = None, p_on: str = "estimate", extra_delay: int = 0,
                   unstable_plant_poles: int = 0, plant_integrators: int = 0,
                   search_range=None, scan_points: int | None = None,
                   constraints: DesignConstraints | None = None,
                   names: dict | None = None) -> SpecDesignResult:
    """The fastest LADRC design that meets a target and every constraint (module docstring).

    Rule: of the roots of the target that meet every constraint, the one with the largest
    free bandwidth; the other roots are returned in ``alternatives``.

    Parameters
    ----------
    plant : control.LTI, control.FrequencyResponseData or MeasuredFRD
        The plant ``u -> y`` (continuous time).
    b0 : float
        Gain estimate (non-zero).
    order : int, optional
        LADRC order ``n`` (default 2).
    target : {'phase_margin', 'ms', 'crossover', 'noise_gain'}
        The quantity to meet.
    value : float
        Its value (deg for the phase margin, rad/s for the crossover); > 0 (``ms`` > 1). It
        must be compatible with the constraints (a phase margin at least their minimum, Ms
        and noise gain at most their maximum).
    k : float, optional
        ``wo/wc`` held while ``wc`` is solved for, in [0.1, 1000]; default 3 when neither
        bandwidth is fixed.
    wo : float, optional
        Fixed observer bandwidth (rad/s): ``wc`` is solved for.
    wc : float, optional
        Fixed controller bandwidth (rad/s): ``wo`` is solved for.
    h : float, optional
        Sample time (s) of a discrete design; default continuous.
    p_on : {'estimate', 'measured'}, optional
        Where the P term acts.
    extra_delay : int, optional
        Samples of computation delay (discrete designs).
    unstable_plant_poles : int, optional
        Unstable poles of a measured plant.
    plant_integrators : int, optional
        Integrators of a measured plant.
    search_range : (float, float), optional
        Scan range of the free bandwidth (rad/s), within :func:`free_bandwidth_range`;
        default from the plant (a measured plant: a decade below its lowest frequency to
        its highest; a model: from its poles and zeros; a fixed bandwidth: the valid ratio
        range), cut to the valid range.
    scan_points : int, optional
        Points of the initial scan (4 ... 400); default :data:`SCAN_PER_DECADE` a decade.
    constraints : DesignConstraints, optional
        Default: the tuner's (:class:`DesignConstraints`).
    names : dict, optional
        How the caller names the parameters in errors (``{"k": "--k", "search_range":
        "--range"}``).

    Returns
    -------
    SpecDesignResult

    Raises
    ------
    SpecificationNotMetError
        No root meets every constraint (the broken constraint and the best achievable are
        named), or the data cannot decide.
    ValueError
        Bad target or value, a target that contradicts a constraint, more than one of ``k``,
        ``wo``, ``wc``, a range outside the valid one, or a design parameter out of range.
    TypeError
        Parameters of the wrong type.
    """
    names = {} if names is None else dict(names)

    def nm(key):
        return names.get(key, key)

    if target not in TARGETS:
        raise InvalidParameterError(f"target must be one of {', '.join(TARGETS)}, got "
                                    f"{target!r}")
    cons = DesignConstraints() if constraints is None else constraints
    if not isinstance(cons, DesignConstraints):
        raise TypeError(f"constraints must be a DesignConstraints, got {type(cons).__name__}")
    label, unit = TARGETS[target][2], TARGETS[target][1]
    tname = nm(target)
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise InvalidParameterError(f"the {label} target {tname} must be finite and > 0, got "
                                    f"{value!r}")
    if target == "ms" and value <= 1:
        raise InvalidParameterError(f"Ms = max |S| is at least 1 for any loop that rolls off: "
                                    f"{tname} must be > 1, got {value!r}")
    if target == "phase_margin" and value >= 180:
        raise InvalidParameterError(f"{tname} must be in (0, 180) deg, got {value!r}")
    for tgt, limit, sense, key in (("phase_margin", cons.min_phase_margin_deg, "below",
                                    "min_phase_margin_deg"),
                                   ("ms", cons.max_ms, "above", "max_ms"),
                                   ("noise_gain", cons.max_noise_gain, "above",
                                    "max_noise_gain")):
        if target == tgt and (value < limit if sense == "below" else value > limit):
            raise InvalidParameterError(
                f"{tname} = {value:g} is {sense} the constraint {nm(key)} = {limit:g}, which "
                f"every design must meet: {'lower' if sense == 'below' else 'raise'} "
                f"{nm(key)} to design for it")
    order = check_int(nm("order"), order, minimum=1)
    if scan_points is not None:
        scan_points = check_int(nm("scan_points"), scan_points, minimum=4, maximum=400)
    given = [n for n, v in (("k", k), ("wo", wo), ("wc", wc)) if v is not None]
    if len(given) > 1:
        raise InvalidParameterError(f"give at most one of {nm('k')}, {nm('wo')}, {nm('wc')} "
                                    f"(the other bandwidth is solved for), got "
                                    f"{', '.join(nm(g) for g in given)}")
    for key, v in (("k", k), ("wo", wo), ("wc", wc)):
        if v is not None and not (isinstance(v, (int, float, np.floating, np.integer))
                                  and not isinstance(v, bool) and math.isfinite(v) and v > 0):
            raise InvalidParameterError(f"{nm(key)} must be finite and > 0, got {v!r}")
    free = "wo" if wc is not None else "wc"
    kk = 3.0 if (k is None and wo is None and wc is None) else (None if k is None else float(k))
    # the fixed parameters on their own (the gains' range with b0 is the scan range's, below)
    b0 = check_nonzero(nm("b0"), b0)
    check_choice("p_on", p_on, P_ON_VARIANTS)
    if h is not None and not (isinstance(h, (int, float, np.floating)) and math.isfinite(h)
                              and h > 0):
        raise InvalidParameterError(f"{nm('h')} must be finite and > 0 s, got {h!r}")
    valid = free_bandwidth_range(order, b0, k=kk, wo=wo, wc=wc, h=h, max_wo_h=cons.max_wo_h,
                                 names=names)

    def make(x):
        if free == "wo":
            return LADRCDesign(order=order, b0=b0, wo=x, wc=wc, h=h, p_on=p_on)
        if wo is not None:
            return LADRCDesign(order=order, b0=b0, wo=wo, wc=x, h=h, p_on=p_on)
        return LADRCDesign(order=order, b0=b0, wo=kk * x, wc=x, h=h, p_on=p_on)

    if search_range is None:
        p_lo, p_hi = _default_range(plant, free, order, b0, wc, wo, kk or 3.0)
        lo, hi = max(p_lo, valid[0]), min(p_hi, valid[1])
        if not lo < hi:
            raise InvalidParameterError(
                f"the plant's range of {free} ({p_lo:.4g} to {p_hi:.4g} rad/s) lies outside "
                f"the valid range {valid[0]:.4g} to {valid[1]:.4g} rad/s for these options: "
                f"give {nm('search_range')}")
    else:
        try:
            lo, hi = (float(v) for v in search_range)
        except (TypeError, ValueError):
            raise TypeError(f"{nm('search_range')} must be two numbers (rad/s), got "
                            f"{search_range!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
            raise InvalidParameterError(f"{nm('search_range')} must satisfy 0 < lo < hi "
                                        f"(rad/s), got ({lo!r}, {hi!r})")
        if lo < valid[0] * (1 - 1e-9) or hi > valid[1] * (1 + 1e-9):
            raise InvalidParameterError(
                f"{nm('search_range')} must lie within {valid[0]:.6g} to {valid[1]:.6g} rad/s "
                f"(where every number of a design with these options is valid: wc/wo, the "
                f"gains, wo h), got {lo:g} {hi:g}")
        lo, hi = max(lo, valid[0]), min(hi, valid[1])

    cache = {}

    def evaluate(x):
        x = float(x)
        if x in cache:
            return cache[x]
        d = make(x)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                m = plant_margins(d, plant, extra_delay=extra_delay,
                                  unstable_plant_poles=unstable_plant_poles,
                                  plant_integrators=plant_integrators)
            except (ArithmeticError, ValueError):
                # a design the analysis cannot evaluate is no candidate
                m = None
        cache[x] = (d, m, None if m is None else _target_value(m, target))
        return cache[x]

    decades = math.log10(hi / lo)
    n0 = scan_points or min(_MAX_SCAN, max(_MIN_SCAN, math.ceil(decades * SCAN_PER_DECADE) + 1))
    xs = list(np.geomspace(lo, hi, n0))
    for _ in range(REFINE_LEVELS):
        # bisect where the loop's structure changes: roots come in pairs there
        new = [math.sqrt(a * b) for a, b in zip(xs[:-1], xs[1:])
               if _structure(evaluate(a)[1]) != _structure(evaluate(b)[1])]
        if not new:
            break
        xs = sorted(xs + new)
    for x in xs:
        evaluate(x)
    xs = sorted(xs + _dips(xs, evaluate, target, value))
    tol = TARGET_TOLERANCE[target]

    def g(x):
        v = evaluate(x)[2]
        if v is None:
            # the target is undefined inside the bracket: no root there
            raise ValueError("undefined")
        return v - value

    from scipy.optimize import brentq

    roots = []
    for a, b in zip(xs[:-1], xs[1:]):
        va, vb = evaluate(a)[2], evaluate(b)[2]
        if va is None or vb is None or (va - value) * (vb - value) > 0:
            continue
        if va == value:
            roots.append(a)
            continue
        if vb == value:
            continue  # the next interval starts there
        try:
            r = brentq(g, a, b, xtol=1e-8 * a, rtol=1e-8, maxiter=60)
        except (ValueError, RuntimeError):
            continue
        v = evaluate(r)[2]
        if v is not None and (abs(v - value) if target == "phase_margin"
                              else abs(v - value) / value) <= tol:
            roots.append(float(r))
    if evaluate(xs[-1])[2] == value:
        roots.append(float(xs[-1]))
    roots = sorted(set(roots))

    def candidate(x):
        d, m, v = evaluate(x)
        return Candidate(x=float(x), design=d, margins=m, achieved=v,
                         achieved_range=_pair(m, _TARGET_RANGES[target], v),
                         violations=check_constraints(m, cons))

    cands = [candidate(r) for r in roots if evaluate(r)[1] is not None]
    scan_x = sorted(cache)
    scan = {"x": scan_x, "value": [cache[x][2] for x in scan_x],
            "stable": [cache[x][1] is not None and cache[x][1].closed_loop_stable is True
                       for x in scan_x],
            # every constraint holds (the target aside)
            "meets": [cache[x][1] is not None and cache[x][2] is not None
                      and not check_constraints(cache[x][1], cons)
                      for x in scan_x]}
    ok = [c for c in cands if c.meets]
    if ok:
        best = max(ok, key=lambda c: c.x)
        return SpecDesignResult(design=best.design, margins=best.margins, target=target,
                                value=value, achieved=best.achieved, free=free,
                                roots=tuple(c.x for c in cands), scan=scan, constraints=cons,
                                alternatives=tuple(c for c in cands if c is not best),
                                search_range=(lo, hi), achieved_range=best.achieved_range)
    _not_met(target, value, free, kk, lo, hi, cands, cache, cons, scan)


def _violations_text(violations) -> str:
    """The first broken constraint in full, the others by name."""
    if not violations:
        return "every constraint holds"
    first, rest = violations[0], violations[1:]
    return first.text + (f"; it also breaks {', '.join(v.name for v in rest)}" if rest else "")


def _not_met(target, value, free, kk, lo, hi, cands, cache, cons, scan):
    """Raise SpecificationNotMetError: what is broken, and the best achievable."""
    label, unit = TARGETS[target][2], TARGETS[target][1]
    u = f" {unit}" if unit else ""
    where = (f"{free} in {lo:.4g} to {hi:.4g} rad/s"
             + (f" with k = wo/wc = {kk:g}" if kk and free == "wc" else ""))
    # the best achievable: nearest to the target among the evaluated designs meeting every
    # constraint; ties to the larger bandwidth
    feasible = [(_distance(target, cache[x][2], value), x, *cache[x])
                for x, ok in zip(scan["x"], scan["meets"]) if ok]
    best = best_x = best_v = None
    if feasible:
        # ties (to the target's tolerance: a plateau flat to round-off) to the larger bandwidth
        near = min(f[0] for f in feasible) + TARGET_TOLERANCE[target]
        _, best_x, d, m, best_v = max((f for f in feasible if f[0] <= near),
                                      key=lambda f: f[1])
        best = SpecDesignResult(design=d, margins=m, target=target, value=value,
                                achieved=best_v, free=free, roots=tuple(c.x for c in cands),
                                scan=scan, constraints=cons, search_range=(lo, hi),
                                achieved_range=_pair(m, _TARGET_RANGES[target], best_v))
    if best is not None:
        edge = " (an end of the range)" if best_x in (min(cache), max(cache)) else ""
        achievable = (f"the best achievable meeting every constraint is {best_v:.4g}{u} at "
                      f"{free} = {best_x:.4g} rad/s{edge}")
    else:
        achievable = "no design in the range meets every constraint"
    undecided = False
    if cands:
        fastest = max(cands, key=lambda c: c.x)
        only_data = [c for c in cands if set(c.broken) <= {"decided", "resolved"}]
        if only_data:
            pick = max(only_data, key=lambda c: c.x)
            undecided = True
            head = (f"the data cannot decide whether the {label} target {value:g}{u} is met: "
                    f"at its root {free} = {pick.x:.4g} rad/s "
                    + _violations_text(pick.violations))
            violations = pick.violations
        else:
            roots = ", ".join(f"{c.x:.4g}" for c in sorted(cands, key=lambda c: c.x))
            head = (f"the {label} target {value:g}{u} is reached at {free} = {roots} rad/s "
                    f"but no root meets every constraint: at {free} = {fastest.x:.4g} rad/s "
                    + _violations_text(fastest.violations))
            violations = fastest.violations
            undecided = "decided" in fastest.broken
        msg = f"{head}; {achievable}"
    else:
        # no root: say why with the scanned design nearest to the target
        near = [(_distance(target, v, value), -x, x, m) for x, (d, m, v) in cache.items()
                if m is not None and v is not None]
        if not near:
            raise SpecificationNotMetError(
                f"the {label} is not defined for any {where} (no design could be evaluated, "
                "or no loop crosses over)", target=target, value=value, best_value=None,
                best_at=None, free=free, search_range=(lo, hi), constraints=cons)
        _, _, xn, mn = min(near)
        # no design reaches the target: the constraints are the reason only when none holds
        violations = () if best is not None else check_constraints(mn, cons)
        msg = f"the {label} target {value:g}{u} cannot be met for {where}: {achievable}"
        if violations:
            msg += (f" (nearest to the target, {free} = {xn:.4g} rad/s: "
                    + _violations_text(violations) + ")")
        vals = [v for v in scan["value"] if v is not None]
        spread = (max(vals) - min(vals)) if target == "phase_margin" else math.log(
            max(vals) / min(vals)) if vals and min(vals) > 0 else math.inf
        if free == "wc" and kk is not None and spread <= 10 * TARGET_TOLERANCE[target]:
            msg += (f"; the {label} does not change with wc here (on b/s^n it depends on "
                    "k = wo/wc only): change k, or fix wc and solve for wo")
        undecided = "decided" in {v.name for v in violations}
    raise SpecificationNotMetError(
        msg, target=target, value=value, best_value=best_v, best_at=best_x, free=free,
        best=best, candidates=tuple(sorted(cands, key=lambda c: c.x)), violations=violations,
        undecided=undecided, search_range=(lo, hi), constraints=cons)
