"""What a population is: parameter distributions, per-stage sampling and the simulated case.

Parameters of a stage (:data:`PARAMETERS`; every one a factor on the nominal value except the
loop shift, an offset), and the models they apply to (:func:`inapplicable_parameters`):

``hysteresis_scale``
    Hysteresis density scale (loop height: the Preisach density, or the Prandtl-Ishlinskii
    play weights), :class:`sim.closed_loop.PlantVariation`; any model with hysteresis.
``hysteresis_shift``
    Loop shift along the input (reference units), ``P_c[v] = P[v - c]``; any model with
    hysteresis.
``b_scale``
    ``b / b_nominal``, the plant's input gain (the controller keeps ``b0``); every model.
``wn_scale``
    Primary resonance ``wn / wn_nominal``; the piezo model only.
``harmonic_scale``
    Elastic harmonic frequencies: the anti-resonance and the resonance scaled together; a
    piezo model with an elastic harmonic only.
``harmonic_damping_scale``
    Both damping ratios of the elastic harmonic scaled together (they must stay <= 1); a
    piezo model with an elastic harmonic only.

A parameter that does not apply to the case's model is fixed at its nominal value (1, the
shift 0): a distribution that varies it is refused, naming it.

Distributions (:class:`Distribution`): ``fixed``, ``normal(mean, std)``, ``uniform(low,
high)`` and ``lognormal(median, sigma)`` (``median * exp(sigma * N(0, 1))``), the normal and
lognormal with optional bounds ``low``/``high``: *truncated by resampling* (a draw outside the
bounds is discarded and drawn again, so the result follows the distribution conditioned on
the bounds; nothing is clamped). Bounds that hold less than :data:`MIN_MASS` of the
probability are refused (resampling would be slow and the population would not be the one
described).

Sampling: stage ``i`` uses the seed sequence ``numpy.random.SeedSequence(seed).spawn(n)[i]``
(built directly as ``SeedSequence(seed, spawn_key=(i,))``, the same object), spawned once
more into a generator for the parameters (drawn in the order of :data:`PARAMETERS`) and the
stage's noise seed. Stage ``i`` is therefore a function of ``(seed, i)`` only: independent of
``n``, of the chunking and of the machine that draws it.

The default distributions (:data:`DEFAULT_PARAMETERS`) are our choice for a production spread:
density ``+-10 %`` (lognormal, within 0.7-1.4), loop shift ``N(0, 0.03)`` within ``+-0.1``,
``b`` ``+-10 %`` within 0.7-1.3, resonance and harmonic frequencies ``N(1, 0.03)`` within
0.9-1.1, harmonic damping ``+-30 %`` (lognormal, within 0.5-2).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sim.actuator import PiezoParameters
from sim.closed_loop import PlantVariation
from sim.controllers import DiscreteLADRC
from sim.hysteresis import PrandtlIshlinskii, PreisachModel
from sim.models import LTIModel, PiezoModel
from sim.scenario import Scenario

from adrc_design.baselines import BASELINE_NAMES
from adrc_design.case import Case
from adrc_design.design import LADRCDesign

__all__ = [
    "DEFAULT_DESIGNS",
    "DEFAULT_N",
    "DEFAULT_PARAMETERS",
    "DESIGN_NAMES",
    "DISTRIBUTION_KINDS",
    "ERROR_FIGURES",
    "FIGURES",
    "LIMIT_KEYS",
    "MAX_FACTOR",
    "MAX_N",
    "MAX_SHIFT",
    "MIN_MASS",
    "PARAMETERS",
    "Distribution",
    "Parameter",
    "PopulationCase",
    "PopulationSpec",
    "StageParameters",
    "check_limits",
    "default_parameters",
    "inapplicable_parameters",
    "population_case",
    "sample_stage",
    "stage_seed_sequence",
]

DISTRIBUTION_KINDS = ("fixed", "normal", "uniform", "lognormal")
#: the least probability the bounds of a truncated distribution must hold
MIN_MASS = 1e-3
#: draws tried before a truncated draw gives up (at MIN_MASS the chance of that is e^-100)
_MAX_DRAWS = 100_000
#: every design a population can compare
DESIGN_NAMES = ("ladrc",) + BASELINE_NAMES + ("tuned",)
#: the comparison by default: the case's LADRC and the two PI baselines
DEFAULT_DESIGNS = ("ladrc", "pi", "inverse-pi")
#: stages by default
DEFAULT_N = 100
#: the largest population accepted at all (stage indices are int64)
MAX_N = 2**62
#: the largest factor on a nominal value a stage may have (a population of one product)
MAX_FACTOR = 100.0
#: the largest loop shift (reference units; the Preisach grid spans about +-1)
MAX_SHIFT = 10.0

#: error figures (% of the error scale), against the ideal loop and against r
ERROR_FIGURES = tuple(f"{w}_vs_{a}_pct" for a in ("ideal", "reference")
                      for w in ("nominal", "disturbance", "max", "noise"))
#: every figure of a trajectory
FIGURES = ERROR_FIGURES + ("u_max", "u_rms", "saturated_fraction")
#: specification key -> the figure it bounds from above
LIMIT_KEYS = {
    "nominal_max_pct": "nominal_vs_ideal_pct",
    "disturbance_max_pct": "disturbance_vs_ideal_pct",
    "max_max_pct": "max_vs_ideal_pct",
    "noise_max_pct": "noise_vs_ideal_pct",
    "nominal_vs_reference_max_pct": "nominal_vs_reference_pct",
    "disturbance_vs_reference_max_pct": "disturbance_vs_reference_pct",
    "max_vs_reference_max_pct": "max_vs_reference_pct",
    "noise_vs_reference_max_pct": "noise_vs_reference_pct",
    "u_max_max": "u_max",
    "saturated_fraction_max": "saturated_fraction",
}


def check_limits(limits: Mapping) -> dict:
    """Validate a specification ``{key: upper limit}`` (keys of :data:`LIMIT_KEYS`).

    Parameters
    ----------
    limits : mapping
        Limits, each finite and > 0.

    Returns
    -------
    dict
        The limits as floats.

    Raises
    ------
    ValueError, TypeError
        An unknown key or a value that is not a finite number > 0, naming it.
    """
    if not isinstance(limits, Mapping):
        raise TypeError("limits must be a mapping {key: upper limit}")
    out = {}
    for k, v in limits.items():
        if k not in LIMIT_KEYS:
            raise ValueError(f"unknown limit {k!r} (known: {', '.join(LIMIT_KEYS)})")
        v = _real(k, v)
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"limit {k} must be finite and > 0, got {v!r}")
        out[k] = v
    return out


def _real(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {value!r}")
    v = float(value)
    if math.isnan(v):
        raise ValueError(f"{name} must not be NaN")
    return v


def _phi(x: float) -> float:
    """Standard normal CDF."""
    if x == math.inf:
        return 1.0
    if x == -math.inf:
        return 0.0
    return 0.5 * math.erfc(-x / math.sqrt(2.0))


@dataclass(frozen=True)
class Distribution:
    """A scalar distribution, optionally truncated to ``[low, high]`` by resampling.

    Build one with :meth:`fixed`, :meth:`normal`, :meth:`uniform` or :meth:`lognormal`.

    Parameters
    ----------
    kind : {"fixed", "normal", "uniform", "lognormal"}
        The family.
    loc : float
        ``fixed``: the value; ``normal``: the mean; ``uniform``: the lower end;
        ``lognormal``: the median (> 0).
    scale : float
        ``normal``: the standard deviation (> 0); ``uniform``: the upper end (> ``loc``);
        ``lognormal``: ``sigma`` of the logarithm (> 0); ``fixed``: 0.
    low, high : float
        Truncation bounds of ``normal`` and ``lognormal`` (default unbounded); must hold at
        least :data:`MIN_MASS` of the probability. ``uniform`` and ``fixed`` keep the
        defaults (their own range is their support).

    Raises
    ------
    ValueError
        Unknown kind, a parameter out of range, ``low >= high`` or bounds holding less than
        :data:`MIN_MASS`.
    """

    kind: str
    loc: float
    scale: float = 0.0
    low: float = -math.inf
    high: float = math.inf

    def __post_init__(self) -> None:
        if self.kind not in DISTRIBUTION_KINDS:
            raise ValueError(f"dist must be one of {', '.join(DISTRIBUTION_KINDS)}, got {self.kind!r}")
        for name in ("loc", "scale", "low", "high"):
            object.__setattr__(self, name, _real(name, getattr(self, name)))
        names = {"fixed": ("value", None), "normal": ("mean", "std"),
                 "uniform": ("low", "high"), "lognormal": ("median", "sigma")}[self.kind]
        if not math.isfinite(self.loc):
            raise ValueError(f"{names[0]} must be finite, got {self.loc!r}")
        if self.kind == "fixed":
            if self.scale != 0 or self.low != -math.inf or self.high != math.inf:
                raise ValueError("a fixed value takes no spread or bounds")
            return
        if not math.isfinite(self.scale):
            raise ValueError(f"{names[1]} must be finite, got {self.scale!r}")
        if self.kind == "uniform":
            if not self.scale > self.loc:
                raise ValueError(f"uniform needs low < high, got low = {self.loc!r}, "
                                 f"high = {self.scale!r}")
            if self.low != -math.inf or self.high != math.inf:
                raise ValueError("uniform takes no extra bounds (low and high are its range)")
            return
        if not self.scale > 0:
            raise ValueError(f"{names[1]} must be > 0, got {self.scale!r}")
        if self.kind == "lognormal" and not self.loc > 0:
            raise ValueError(f"median must be > 0, got {self.loc!r}")
        if not self.low < self.high:
            raise ValueError(f"low must be < high, got low = {self.low!r}, high = {self.high!r}")
        m = self.mass()
        if m < MIN_MASS:
            raise ValueError(f"the bounds [{self.low!r}, {self.high!r}] hold {m:.3g} of the "
                             f"probability (at least {MIN_MASS:g} needed): widen them or move "
                             f"the distribution")

    # ------------------------------------------------------------------ constructors
    @classmethod
    def fixed(cls, value: float) -> Distribution:
        """A constant.

        Parameters
        ----------
        value : float
            The value every stage gets.

        Returns
        -------
        Distribution
        """
        return cls("fixed", value)

    @classmethod
    def normal(cls, mean: float, std: float, low: float | None = None,
               high: float | None = None) -> Distribution:
        """Normal ``N(mean, std^2)``, optionally truncated to ``[low, high]``.

        Parameters
        ----------
        mean : float
            Mean.
        std : float
            Standard deviation, > 0.
        low, high : float, optional
            Truncation bounds (resampling).

        Returns
        -------
        Distribution
        """
        return cls("normal", mean, std, -math.inf if low is None else low,
                   math.inf if high is None else high)

    @classmethod
    def uniform(cls, low: float, high: float) -> Distribution:
        """Uniform on ``[low, high)``.

        Parameters
        ----------
        low, high : float
            The range, ``low < high``.

        Returns
        -------
        Distribution
        """
        return cls("uniform", low, high)

    @classmethod
    def lognormal(cls, median: float, sigma: float, low: float | None = None,
                  high: float | None = None) -> Distribution:
        """Lognormal ``median * exp(sigma * N(0, 1))``, optionally truncated.

        Parameters
        ----------
        median : float
            Median, > 0.
        sigma : float
            Standard deviation of the logarithm, > 0 (0.1 is about +-10 %).
        low, high : float, optional
            Truncation bounds (resampling).

        Returns
        -------
        Distribution
        """
        return cls("lognormal", median, sigma, -math.inf if low is None else low,
                   math.inf if high is None else high)

    # ------------------------------------------------------------------ queries
    def mass(self) -> float:
        """Probability the untruncated distribution gives to ``[low, high]``.

        Returns
        -------
        float
            1 for ``fixed`` and ``uniform``.
        """
        if self.kind in ("fixed", "uniform"):
            return 1.0
        if self.kind == "normal":
            return _phi((self.high - self.loc) / self.scale) - _phi((self.low - self.loc) / self.scale)

        def z(x):
            if x <= 0:
                return -math.inf
            if x == math.inf:
                return math.inf
            return (math.log(x) - math.log(self.loc)) / self.scale

        return _phi(z(self.high)) - _phi(z(self.low))

    def support(self) -> tuple[float, float]:
        """The smallest and largest value a draw can take.

        Returns
        -------
        tuple of float
            ``(lo, hi)``; a lognormal's ``lo`` is at least 0 (excluded).
        """
        if self.kind == "fixed":
            return (self.loc, self.loc)
        if self.kind == "uniform":
            return (self.loc, self.scale)
        lo = max(self.low, 0.0) if self.kind == "lognormal" else self.low
        return (lo, self.high)

    def sample(self, rng: np.random.Generator) -> float:
        """One draw (``fixed`` draws nothing from ``rng``).

        Parameters
        ----------
        rng : numpy.random.Generator
            The stage's generator.

        Returns
        -------
        float
        """
        if self.kind == "fixed":
            return self.loc
        if self.kind == "uniform":
            return float(rng.uniform(self.loc, self.scale))
        for _ in range(_MAX_DRAWS):
            if self.kind == "normal":
                x = float(rng.normal(self.loc, self.scale))
            else:
                x = float(self.loc * math.exp(self.scale * rng.standard_normal()))
            if self.low <= x <= self.high:
                return x
        raise ValueError(f"no draw inside [{self.low!r}, {self.high!r}] in {_MAX_DRAWS} tries")

    def to_dict(self) -> dict:
        """The TOML form: ``{"dist": kind, <its parameters>, ["low", "high"]}``.

        Returns
        -------
        dict
            JSON-ready (unbounded ends left out).
        """
        if self.kind == "fixed":
            return {"dist": "fixed", "value": self.loc}
        if self.kind == "uniform":
            return {"dist": "uniform", "low": self.loc, "high": self.scale}
        a, b = ("mean", "std") if self.kind == "normal" else ("median", "sigma")
        out = {"dist": self.kind, a: self.loc, b: self.scale}
        if self.low != -math.inf:
            out["low"] = self.low
        if self.high != math.inf:
            out["high"] = self.high
        return out

    @classmethod
    def from_dict(cls, data: Mapping) -> Distribution:
        """Inverse of :meth:`to_dict` (the TOML table of a parameter).

        Parameters
        ----------
        data : mapping
            ``dist`` and the keys of that family: ``value`` (fixed), ``mean, std``
            (normal), ``low, high`` (uniform), ``median, sigma`` (lognormal), plus optional
            ``low, high`` bounds (normal, lognormal).

        Returns
        -------
        Distribution

        Raises
        ------
        ValueError
            Unknown or missing keys, or values :class:`Distribution` refuses.
        TypeError
            A value is not a number.
        """
        if not isinstance(data, Mapping):
            raise TypeError(f"a distribution must be a table, got {data!r}")
        kind = data.get("dist")
        keys = {"fixed": ("value",), "normal": ("mean", "std"), "uniform": ("low", "high"),
                "lognormal": ("median", "sigma")}
        if kind not in keys:
            raise ValueError(f"dist must be one of {', '.join(DISTRIBUTION_KINDS)}, got {kind!r}")
        required = keys[kind]
        optional = ("low", "high") if kind in ("normal", "lognormal") else ()
        for k in data:
            if k != "dist" and k not in required + optional:
                raise ValueError(f"unknown key {k!r} for dist = {kind!r} (allowed: "
                                 f"{', '.join(required + optional)})")
        for k in required:
            if k not in data:
                raise ValueError(f"dist = {kind!r} needs {k!r}")
        vals = [_real(k, data[k]) for k in required]
        if kind == "fixed":
            return cls.fixed(vals[0])
        if kind == "uniform":
            return cls.uniform(*vals)
        low = _real("low", data["low"]) if "low" in data else None
        high = _real("high", data["high"]) if "high" in data else None
        return (cls.normal if kind == "normal" else cls.lognormal)(*vals, low=low, high=high)

    def describe(self) -> str:
        """One line, e.g. ``lognormal(median 1, sigma 0.1) in [0.7, 1.4]``.

        Returns
        -------
        str
        """
        if self.kind == "fixed":
            return f"{self.loc:g}"
        if self.kind == "uniform":
            return f"uniform({self.loc:g}, {self.scale:g})"
        a, b = ("mean", "std") if self.kind == "normal" else ("median", "sigma")
        s = f"{self.kind}({a} {self.loc:g}, {b} {self.scale:g})"
        if self.low != -math.inf or self.high != math.inf:
            s += f" in [{self.low:g}, {self.high:g}]"
        return s


@dataclass(frozen=True)
class Parameter:
    """A stage parameter of the population.

    Parameters
    ----------
    name : str
        Key (TOML, table column).
    label : str
        Axis label.
    positive : bool
        Whether every value must be > 0 (the factors; the loop shift is an offset).
        A factor must also stay <= :data:`MAX_FACTOR`, an offset within
        ``+-`` :data:`MAX_SHIFT`.
    default : Distribution
        The default spread.
    needs : {"any", "hysteresis", "piezo", "harmonic"}
        What the model must have for the parameter to apply: nothing, a hysteresis, to be a
        :class:`sim.models.PiezoModel`, a piezo actuator with an elastic harmonic.
    """

    name: str
    label: str
    positive: bool
    default: Distribution
    needs: str = "any"

    @property
    def nominal(self) -> float:
        """The value that leaves the model unchanged (1 for a factor, 0 for the shift)."""
        return 1.0 if self.positive else 0.0

    def check(self, dist: Distribution) -> None:
        """Raise ValueError when ``dist`` can draw a value outside the parameter's domain.

        Parameters
        ----------
        dist : Distribution
            The candidate distribution.

        Raises
        ------
        ValueError
            A factor whose distribution can reach 0 or below (give ``low > 0`` or use a
            lognormal) or above :data:`MAX_FACTOR`, or an offset that can leave
            ``[-MAX_SHIFT, MAX_SHIFT]`` (give bounds).
        """
        lo, hi = dist.support()
        if self.positive:
            if not (lo > 0 or (dist.kind == "lognormal" and lo >= 0)):
                raise ValueError(f"{self.name} must stay > 0, but {dist.describe()} can reach "
                                 f"{lo:g}: give low > 0 or use a lognormal")
            if hi > MAX_FACTOR:
                raise ValueError(f"{self.name} must stay <= {MAX_FACTOR:g} (a factor on the "
                                 f"nominal value), but {dist.describe()} can reach {hi:g}: "
                                 f"give high <= {MAX_FACTOR:g}")
        elif not (-MAX_SHIFT <= lo and hi <= MAX_SHIFT):
            raise ValueError(f"{self.name} must stay within +-{MAX_SHIFT:g}, but "
                             f"{dist.describe()} can reach [{lo:g}, {hi:g}]: give low and high")


#: the stage parameters, in the order they are drawn
PARAMETERS: dict[str, Parameter] = {p.name: p for p in (
    Parameter("hysteresis_scale", "hysteresis density scale", True,
              Distribution.lognormal(1.0, 0.1, low=0.7, high=1.4), "hysteresis"),
    Parameter("hysteresis_shift", "hysteresis shift (ref. units)", False,
              Distribution.normal(0.0, 0.03, low=-0.1, high=0.1), "hysteresis"),
    Parameter("b_scale", "b / b_nominal", True,
              Distribution.lognormal(1.0, 0.1, low=0.7, high=1.3)),
    Parameter("wn_scale", "primary resonance / nominal", True,
              Distribution.normal(1.0, 0.03, low=0.9, high=1.1), "piezo"),
    Parameter("harmonic_scale", "harmonic frequencies / nominal", True,
              Distribution.normal(1.0, 0.03, low=0.9, high=1.1), "harmonic"),
    Parameter("harmonic_damping_scale", "harmonic damping / nominal", True,
              Distribution.lognormal(1.0, 0.3, low=0.5, high=2.0), "harmonic"),
)}
#: the default spread of every parameter (ours, see the module docstring)
DEFAULT_PARAMETERS = {name: p.default for name, p in PARAMETERS.items()}


def inapplicable_parameters(model) -> dict[str, str]:
    """The parameters that do not apply to a time-domain model, each with the reason.

    Parameters
    ----------
    model : sim.models.PiezoModel or sim.models.LTIModel
        The case's model.

    Returns
    -------
    dict of str to str
        ``{name: why}`` (e.g. ``"the model (LTIModel) has no primary resonance"``); the
        others apply.

    Raises
    ------
    TypeError
        ``model`` is not a :mod:`sim.models` model.
    """
    if not isinstance(model, (PiezoModel, LTIModel)):
        raise TypeError("a population varies a sim.models model (PiezoModel or LTIModel), got "
                        f"{type(model).__name__}")
    kind = type(model).__name__
    piezo = isinstance(model, PiezoModel)
    out = {}
    for name, p in PARAMETERS.items():
        if p.needs == "hysteresis" and model.hysteresis is None:
            out[name] = "the plant has no hysteresis"
        elif p.needs == "piezo" and not piezo:
            out[name] = f"the model ({kind}) has no primary resonance (a piezo model's)"
        elif p.needs == "harmonic" and not piezo:
            out[name] = f"the model ({kind}) has no elastic harmonic (a piezo model's)"
        elif p.needs == "harmonic" and not model.actuator.elastic_harmonic:
            out[name] = "the actuator has no elastic harmonic"
    return out


def default_parameters(model) -> dict[str, Distribution]:
    """The default distributions for a model: :data:`DEFAULT_PARAMETERS` for the parameters
    that apply to it, the nominal value fixed for the others.

    Parameters
    ----------
    model : sim.models.PiezoModel or sim.models.LTIModel
        The case's model.

    Returns
    -------
    dict of str to Distribution
    """
    skip = inapplicable_parameters(model)
    return {name: Distribution.fixed(p.nominal) if name in skip else p.default
            for name, p in PARAMETERS.items()}


def _check_int(name: str, value: Any, minimum: int, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < minimum or (maximum is not None and value > maximum):
        hi = "" if maximum is None else f" and <= {maximum}"
        raise ValueError(f"{name} must be >= {minimum}{hi}, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class PopulationSpec:
    """A population: its size, seed, parameter distributions, designs and specification.

    Parameters
    ----------
    n : int
        Number of stages, ``1 <= n <= MAX_N``.
    seed : int
        Root seed (>= 0) of ``numpy.random.SeedSequence``.
    parameters : mapping of str to Distribution or float, optional
        Distribution per parameter of :data:`PARAMETERS` (a number is a fixed value); absent
        ones take :data:`DEFAULT_PARAMETERS`.
    designs : sequence of str
        Designs to compare, from :data:`DESIGN_NAMES` (``"tuned"`` needs a tuned design in
        the case).
    noise_seed : "per-stage" or int
        ``"per-stage"`` (default): every stage its own noise seed, drawn from its seed
        sequence; an integer >= 0: every stage the same noise (isolates the plant spread).
    duration : float, optional
        Simulated time in s (default: the scenario's).
    limits : mapping of str to float, optional
        The specification for the yield (:data:`LIMIT_KEYS`),
        default ``{"nominal_max_pct": 0.05}``.

    Raises
    ------
    ValueError, TypeError
        A value out of range, naming it.
    """

    n: int = DEFAULT_N
    seed: int = 0
    parameters: Mapping = field(default_factory=dict)
    designs: tuple = DEFAULT_DESIGNS
    noise_seed: Any = "per-stage"
    duration: float | None = None
    limits: Mapping = field(default_factory=lambda: {"nominal_max_pct": 0.05})

    def __post_init__(self) -> None:
        object.__setattr__(self, "n", _check_int("n", self.n, 1, MAX_N))
        object.__setattr__(self, "seed", _check_int("seed", self.seed, 0))
        if not isinstance(self.parameters, Mapping):
            raise TypeError("parameters must be a mapping {name: Distribution or number}")
        params = {}
        for name in self.parameters:
            if name not in PARAMETERS:
                raise ValueError(f"unknown parameter {name!r} (known: {', '.join(PARAMETERS)})")
        for name, p in PARAMETERS.items():
            d = self.parameters.get(name, p.default)
            if not isinstance(d, Distribution):
                d = Distribution.fixed(_real(name, d))
            p.check(d)
            params[name] = d
        object.__setattr__(self, "parameters", params)
        designs = (self.designs,) if isinstance(self.designs, str) else tuple(self.designs)
        if not designs:
            raise ValueError("designs must not be empty")
        for d in designs:
            if d not in DESIGN_NAMES:
                raise ValueError(f"designs must be from {', '.join(DESIGN_NAMES)}, got {d!r}")
        if len(set(designs)) != len(designs):
            raise ValueError(f"designs must not repeat, got {list(designs)}")
        object.__setattr__(self, "designs", designs)
        if self.noise_seed != "per-stage":
            if isinstance(self.noise_seed, str):
                raise ValueError(f"noise_seed must be 'per-stage' or an integer >= 0, "
                                 f"got {self.noise_seed!r}")
            object.__setattr__(self, "noise_seed", _check_int("noise_seed", self.noise_seed, 0))
        if self.duration is not None:
            v = _real("duration", self.duration)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"duration must be finite and > 0 (s), got {self.duration!r}")
            object.__setattr__(self, "duration", v)
        object.__setattr__(self, "limits", check_limits(self.limits))

    def replace(self, **changes: Any) -> PopulationSpec:
        """A copy with ``changes`` (validated).

        Parameters
        ----------
        **changes
            New field values.

        Returns
        -------
        PopulationSpec
        """
        fields_ = {"n": self.n, "seed": self.seed, "parameters": self.parameters,
                       "designs": self.designs, "noise_seed": self.noise_seed,
                       "duration": self.duration, "limits": self.limits}
        unknown = set(changes) - set(fields_)
        if unknown:
            raise TypeError(f"unknown PopulationSpec field(s): {sorted(unknown)}")
        fields_.update(changes)
        return PopulationSpec(**fields_)

    def varied(self) -> tuple[str, ...]:
        """Names of the parameters that are not fixed.

        Returns
        -------
        tuple of str
        """
        return tuple(k for k, d in self.parameters.items() if d.kind != "fixed")

    def to_dict(self) -> dict:
        """JSON-ready description (the TOML keys).

        Returns
        -------
        dict
        """
        return {"n": self.n, "seed": self.seed,
                "parameters": {k: d.to_dict() for k, d in self.parameters.items()},
                "designs": list(self.designs), "noise_seed": self.noise_seed,
                "duration": self.duration, "limits": dict(self.limits)}


@dataclass(frozen=True)
class StageParameters:
    """The drawn parameters of one stage.

    Parameters
    ----------
    stage : int
        Its index ``i`` in ``0..n-1``.
    hysteresis_scale, hysteresis_shift, b_scale, wn_scale, harmonic_scale, harmonic_damping_scale : float
        See :data:`PARAMETERS`.
    noise_seed : int
        Seed of the scenario's noise for this stage.
    """

    stage: int
    hysteresis_scale: float
    hysteresis_shift: float
    b_scale: float
    wn_scale: float
    harmonic_scale: float
    harmonic_damping_scale: float
    noise_seed: int

    def plant_variation(self) -> PlantVariation:
        """The part :class:`sim.closed_loop.PlantVariation` carries (hysteresis, ``b``).

        Returns
        -------
        sim.closed_loop.PlantVariation
        """
        return PlantVariation(hysteresis_scale=self.hysteresis_scale,
                              hysteresis_shift=self.hysteresis_shift, b_scale=self.b_scale)

    def actuator(self, nominal: PiezoParameters) -> PiezoParameters:
        """The stage's actuator: ``nominal`` with the resonance and the harmonic scaled.

        ``b`` stays nominal here (``b_scale`` acts through :meth:`plant_variation`).

        Parameters
        ----------
        nominal : sim.actuator.PiezoParameters
            The nominal actuator.

        Returns
        -------
        sim.actuator.PiezoParameters
        """
        changes = {"wn": nominal.wn * self.wn_scale}
        if nominal.elastic_harmonic:
            changes.update(
                harmonic_zero=nominal.harmonic_zero * self.harmonic_scale,
                harmonic_pole=nominal.harmonic_pole * self.harmonic_scale,
                harmonic_zero_damping=nominal.harmonic_zero_damping * self.harmonic_damping_scale,
                harmonic_pole_damping=nominal.harmonic_pole_damping * self.harmonic_damping_scale)
        return nominal.replace(**changes)

    def model(self, nominal):
        """The stage's time-domain model (the hysteresis drift and ``b`` act through
        :meth:`plant_variation`).

        Parameters
        ----------
        nominal : sim.models.PiezoModel or sim.models.LTIModel
            The case's model.

        Returns
        -------
        PiezoModel or LTIModel
            A piezo model on the stage's :meth:`actuator`; an LTI model is ``nominal`` itself
            (nothing of it varies beyond :meth:`plant_variation`).
        """
        if isinstance(nominal, PiezoModel):
            return nominal.replace(actuator=self.actuator(nominal.actuator))
        return nominal

    def to_dict(self) -> dict:
        """Plain dict of the fields.

        Returns
        -------
        dict
        """
        return {k: getattr(self, k) for k in ("stage", *PARAMETERS, "noise_seed")}


def stage_seed_sequence(seed: int, i: int) -> np.random.SeedSequence:
    """``numpy.random.SeedSequence(seed).spawn(n)[i]``, built without spawning the others.

    Parameters
    ----------
    seed : int
        Root seed, >= 0.
    i : int
        Stage index, >= 0.

    Returns
    -------
    numpy.random.SeedSequence
    """
    return np.random.SeedSequence(int(seed), spawn_key=(int(i),))


def sample_stage(spec: PopulationSpec, i: int) -> StageParameters:
    """Draw stage ``i`` of a population (a function of ``spec.seed`` and ``i`` only).

    Parameters
    ----------
    spec : PopulationSpec
        The population.
    i : int
        Stage index, ``0 <= i < spec.n``.

    Returns
    -------
    StageParameters

    Raises
    ------
    ValueError
        ``i`` out of range.
    """
    if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < spec.n:
        raise ValueError(f"stage index must be an integer in [0, {spec.n}), got {i!r}")
    params_ss, noise_ss = stage_seed_sequence(spec.seed, i).spawn(2)
    rng = np.random.default_rng(params_ss)
    values = {name: spec.parameters[name].sample(rng) for name in PARAMETERS}
    if spec.noise_seed == "per-stage":
        noise = int(noise_ss.generate_state(1, np.uint64)[0] >> np.uint64(1))  # 63 bits, >= 0
    else:
        noise = int(spec.noise_seed)
    return StageParameters(stage=int(i), noise_seed=noise, **values)


# ----------------------------------------------------------------------------- the case
@dataclass(frozen=True, eq=False)
class PopulationCase:
    """Everything a chunk of stages needs (picklable: it travels to the Dask workers).

    Build it with :func:`population_case`.

    Attributes
    ----------
    spec : PopulationSpec
        The population.
    design : LADRCDesign
        The case's discrete LADRC design (row ``"ladrc"``; the baselines are built for it).
    tuned : LADRCDesign or None
        The tuned design (row ``"tuned"``).
    model : sim.models.PiezoModel or sim.models.LTIModel
        The nominal time-domain model (the stages vary it, :meth:`StageParameters.model` and
        :meth:`StageParameters.plant_variation`; the inverse feedforward keeps it).
    scenario : sim.scenario.Scenario
        The scenario, with the population's duration.
    controllers : dict
        Simulation controller per design name.
    ideal_wc : dict
        Bandwidth of the ideal loop each design's error is measured against: the case
        design's ``wc`` (the baselines are built for it), the tuned design's own ``wc``.
    order : int
        LADRC order (of the ideal loop).
    fingerprint : str
        Hash of what the trajectories depend on (spec without ``n`` and limits, designs,
        model, scenario): a resumed run must match it (stage ``i`` does not depend on ``n``,
        so a resumed run may extend ``n``).
    """

    spec: PopulationSpec
    design: Any
    tuned: Any
    model: Any = field(repr=False)
    scenario: Scenario
    controllers: dict = field(repr=False)
    ideal_wc: dict
    order: int
    fingerprint: str

    @property
    def actuator(self) -> PiezoParameters:
        """The nominal actuator of a piezo model (AttributeError for another kind)."""
        if not isinstance(self.model, PiezoModel):
            raise AttributeError(f"the case's model ({type(self.model).__name__}) has no "
                                 "piezo actuator")
        return self.model.actuator

    @property
    def hysteresis(self):
        """The nominal hysteresis (the model's; None: none)."""
        return self.model.hysteresis


def _digest(h, value) -> None:
    """Feed what a model's trajectories depend on into the hash ``h`` (arrays by their bytes)."""
    if value is None or isinstance(value, (bool, int, float, str)):
        h.update(repr(value).encode())
    elif isinstance(value, np.ndarray):
        h.update(str(value.dtype).encode() + repr(value.shape).encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, PreisachModel):
        ka = value.kernel_arrays()
        _digest(h, np.asarray(ka.thresholds))
        _digest(h, np.asarray(ka.everett))
    elif isinstance(value, PrandtlIshlinskii):
        for a in (value.radii, value.weights, value.a0):
            _digest(h, np.asarray(a, dtype=float))
    elif isinstance(value, tuple):
        for v in value:
            _digest(h, v)
    elif isinstance(value, PiezoParameters):
        h.update(repr(value).encode())
    elif hasattr(value, "__dataclass_fields__"):
        h.update(type(value).__name__.encode())
        for name in value.__dataclass_fields__:
            _digest(h, getattr(value, name))
    else:  # a hysteresis state and the like: its arrays
        for name in sorted(vars(value)):
            v = getattr(value, name)
            if isinstance(v, np.ndarray):
                _digest(h, v)


def _fingerprint(spec, design, tuned, model, scenario) -> str:
    d = spec.to_dict()
    d.pop("limits")  # the specification changes the yield, not the trajectories
    d.pop("n")  # stage i is a function of (seed, i): a resumed run may extend n
    h = hashlib.sha256()
    _digest(h, model)
    doc = {"spec": d, "design": design.to_dict(),
           "tuned": None if tuned is None else tuned.to_dict(),
           "model": h.hexdigest(), "scenario": repr(scenario)}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


def population_case(case: Case, *, spec: PopulationSpec | None = None,
                    tuned: LADRCDesign | None = None,
                    build_controllers: bool = True) -> PopulationCase:
    """Assemble and check what a population of a case runs on.

    Parameters
    ----------
    case : adrc_design.case.Case
        Its discrete design (row ``"ladrc"``; the baselines are built for it by the case's
        rule), time-domain model (the stages vary it: any :mod:`sim.models` model) and
        scenario.
    spec : PopulationSpec, optional
        The population (default the case's, ``case.population``).
    tuned : LADRCDesign, optional
        A tuned design (needed when ``spec.designs`` has ``"tuned"``); same ``h`` and order.
    build_controllers : bool
        Build the controllers (tuning the baselines takes about a second, once per case:
        :meth:`adrc_design.case.Case.build_baselines` caches them); ``False`` only checks the
        inputs and computes the fingerprint.

    Returns
    -------
    PopulationCase

    Raises
    ------
    ValueError
        No population spec, a case without a time-domain model, a tuned design missing or of
        another ``h``/order, baselines for a design of order other than 2 or for a case
        without a baseline rule, a duration that is not a whole number of samples, a
        parameter varied that does not apply to the model (:func:`inapplicable_parameters`:
        hysteresis spread without hysteresis, resonance or harmonic spread on a model that is
        not a piezo or has no harmonic), or a damping spread that can push a damping ratio
        above 1.
    """
    if not isinstance(case, Case):
        raise TypeError(f"case must be an adrc_design.case.Case, got {type(case).__name__}")
    spec = case.population if spec is None else spec
    if spec is None:
        raise ValueError(f"the case {case.name!r} defines no population: pass spec")
    if not isinstance(spec, PopulationSpec):
        raise TypeError("spec must be a PopulationSpec")
    design, scenario = case.design, case.scenario
    model = case.require_model()
    skip = inapplicable_parameters(model)
    if "tuned" in spec.designs and tuned is None:
        raise ValueError("designs has 'tuned' but no tuned design was given")
    if tuned is not None:
        # the case's design owns h: the tuned design is a design of the same case
        if tuned.h != design.h:
            raise ValueError(f"the tuned design must have h = {design.h!r}, got {tuned.h!r}")
        if tuned.order != design.order:
            raise ValueError(f"the tuned design must have order {design.order}, got {tuned.order}")
    baseline_rows = [d for d in spec.designs if d in BASELINE_NAMES]
    if baseline_rows and design.order != 2:
        raise ValueError(f"the baselines ({', '.join(baseline_rows)}) are built for the "
                         f"second-order actuator; the design has order {design.order}")
    if baseline_rows and case.baselines is None:
        raise ValueError(f"the case {case.name!r} has no baselines for the rows "
                         f"{', '.join(baseline_rows)}")
    for name, why in skip.items():
        d, nominal = spec.parameters[name], PARAMETERS[name].nominal
        if not (d.kind == "fixed" and d.loc == nominal):
            raise ValueError(f"{name} varies but {why}: set {name} = {nominal:g}")
    if spec.duration is not None:
        try:
            scenario = scenario.replace(duration=spec.duration)
        except ValueError:
            raise ValueError(f"duration must be a whole number (>= 2) of samples h = "
                             f"{scenario.h:g} s, got {spec.duration!r}") from None
    if "harmonic_damping_scale" not in skip:
        actuator = model.actuator
        hi = spec.parameters["harmonic_damping_scale"].support()[1]
        zmax = max(actuator.harmonic_zero_damping, actuator.harmonic_pole_damping)
        if hi * zmax > 1:
            raise ValueError(f"harmonic_damping_scale can reach {hi:g}, which pushes the "
                             f"damping ratio {zmax:g} above 1: bound it by high <= {1 / zmax:g}")
    fp = _fingerprint(spec, design, tuned, model, scenario)
    ctrls, wcs = {}, {}
    if build_controllers:
        bl = case.build_baselines() if baseline_rows else None
        for name in spec.designs:
            if name == "ladrc":
                ctrls[name] = DiscreteLADRC.from_design(design)
            elif name == "tuned":
                ctrls[name] = DiscreteLADRC.from_design(tuned)
            else:
                ctrls[name] = bl.controller(name)
    for name in spec.designs:
        wcs[name] = float(tuned.wc if name == "tuned" else design.wc)
    return PopulationCase(spec=spec, design=design, tuned=tuned, model=model,
                          scenario=scenario, controllers=ctrls, ideal_wc=wcs,
                          order=int(design.order), fingerprint=fp)
