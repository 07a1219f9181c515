"""Problem description of an LADRC tuning run: box, cost terms, weights and constraints.

The tuner works on a vector θ of logarithms of the tuned quantities relative to a
reference design (the case's design), θ = log(q / q_ref), so that all
decision variables are O(1) whatever the scale of ω_o (1e7 rad/s for a nanopositioner).

A cost is a weighted sum of *terms* (tracking error, compensation error, control
effort, noise-induced control activity, ...), each divided by its value at the
reference design. The reference therefore costs exactly ``sum(weights)`` and the
improvement ratio of a design is ``reference_cost / cost``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "Box",
    "Constraint",
    "ConstraintValue",
    "TermsFunction",
    "ConstraintsFunction",
    "TuningProblem",
]

#: Batch evaluation of cost terms: arrays ``wo, wc, b0`` of shape (m,) in, a mapping
#: term name -> array (m,) out. Non-finite values mark a failed (diverged) design.
TermsFunction = Callable[[np.ndarray, np.ndarray, np.ndarray], Mapping[str, np.ndarray]]

#: Constraint values of one design: ``(wo, wc, b0) -> {name: value}``.
ConstraintsFunction = Callable[[float, float, float], Mapping[str, float]]

_TUNABLE = ("wo", "wc", "b0")


def _positive_interval(name: str, value) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a pair (low, high) of floats, got {value!r}") from exc
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
        raise ValueError(f"{name} must satisfy 0 < low < high (finite), got ({lo!r}, {hi!r})")
    return lo, hi


@dataclass(frozen=True)
class Box:
    """Search box of the tuned quantities (rad/s for bandwidths, b0 in plant units).

    Parameters
    ----------
    wo, wc : (float, float)
        Bounds ``(low, high)`` of the observer and controller bandwidths, 0 < low < high.
    b0 : (float, float) or None
        Bounds of the gain estimate b0 when it is tuned; ``None`` keeps b0 fixed at the
        reference value.
    """

    wo: tuple[float, float]
    wc: tuple[float, float]
    b0: tuple[float, float] | None = None

    def __post_init__(self):
        object.__setattr__(self, "wo", _positive_interval("Box.wo", self.wo))
        object.__setattr__(self, "wc", _positive_interval("Box.wc", self.wc))
        if self.b0 is not None:
            object.__setattr__(self, "b0", _positive_interval("Box.b0", self.b0))

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the decision variables, in order."""
        return ("wo", "wc") if self.b0 is None else _TUNABLE

    def bounds(self, name: str) -> tuple[float, float]:
        """Bounds of one tuned quantity.

        Parameters
        ----------
        name : {"wo", "wc", "b0"}
            The tuned quantity (one of :attr:`names`).

        Returns
        -------
        (float, float)
            ``(low, high)``, or ``None`` for ``"b0"`` when b0 is not tuned.
        """
        return getattr(self, name)


@dataclass(frozen=True)
class Constraint:
    """One inequality a tuned design must satisfy.

    Parameters
    ----------
    name : str
        Key of the value in the constraints function's output.
    kind : {"min", "max"}
        ``"min"``: value >= limit; ``"max"``: value <= limit.
    limit : float
        The limit, in the value's own unit (documented by the constraints function).
    """

    name: str
    kind: str
    limit: float

    def __post_init__(self):
        if self.kind not in ("min", "max"):
            raise ValueError(f"Constraint.kind must be 'min' or 'max', got {self.kind!r}")
        if not math.isfinite(float(self.limit)):
            raise ValueError(f"Constraint {self.name!r}: limit must be finite, got {self.limit!r}")
        object.__setattr__(self, "limit", float(self.limit))

    def slack(self, value: float) -> float:
        """Signed distance to the limit; >= 0 when satisfied (-inf for a NaN value).

        Parameters
        ----------
        value : float
            The constrained value of a design, in the unit of :attr:`limit`. ``+inf`` on a
            ``"min"`` constraint or ``-inf`` on a ``"max"`` constraint (no such margin at
            all) satisfies it with infinite slack.

        Returns
        -------
        float
            ``value - limit`` for ``"min"``, ``limit - value`` for ``"max"``; ``-inf`` for
            NaN or an infinite value on the wrong side.
        """
        if not math.isfinite(value):
            # +inf margin on a "min" constraint is fine (e.g. no gain crossing at all)
            if value == math.inf and self.kind == "min":
                return math.inf
            if value == -math.inf and self.kind == "max":
                return math.inf
            return -math.inf
        return value - self.limit if self.kind == "min" else self.limit - value


@dataclass(frozen=True)
class ConstraintValue:
    """A constraint evaluated at a design (reported by the tuner).

    Attributes
    ----------
    name : str
        Key of the constrained value (as in :class:`Constraint`).
    kind : {"min", "max"}
        ``"min"``: value >= limit; ``"max"``: value <= limit.
    value : float
        The value at the design, possibly infinite (a margin that does not exist) or NaN.
    limit : float
        The limit, in the value's own unit.
    satisfied : bool
        Whether :meth:`Constraint.slack` is >= 0.
    """

    name: str
    kind: str
    value: float
    limit: float
    satisfied: bool

    def to_dict(self) -> dict:
        """JSON-friendly form (infinite values become the strings "inf"/"-inf")."""
        v = self.value if math.isfinite(self.value) else ("inf" if self.value > 0 else "-inf")
        return {"name": self.name, "kind": self.kind, "value": v, "limit": self.limit,
                "satisfied": self.satisfied}


@dataclass(frozen=True)
class TuningProblem:
    """Everything the tuner needs, independent of where the cost comes from.

    Parameters
    ----------
    terms : TermsFunction
        Batch evaluation of the cost terms (one vectorized simulation per call).
    weights : mapping of str to float
        Weight of each term (>= 0, at least one > 0). Terms not named here are
        computed and reported but do not enter the cost.
    box : Box
        Search box.
    reference : (float, float, float)
        Reference design ``(wo, wc, b0)``: the normalization point of θ and of every
        term (the case's design for a case's problem). Must lie in the box.
    constraints : sequence of Constraint
        Inequalities on the values returned by ``constraints_fn``.
    constraints_fn : ConstraintsFunction or None
        Evaluates the constraint values of one design; required if ``constraints``.
    description : str
        One line for reports.
    """

    terms: TermsFunction
    weights: Mapping[str, float]
    box: Box
    reference: tuple[float, float, float]
    constraints: tuple[Constraint, ...] = ()
    constraints_fn: ConstraintsFunction | None = None
    description: str = ""
    _reference_terms: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self):
        w = {str(k): float(v) for k, v in dict(self.weights).items()}
        bad = [k for k, v in w.items() if not (math.isfinite(v) and v >= 0.0)]
        if bad:
            raise ValueError(f"weights must be finite and >= 0; invalid: {', '.join(bad)}")
        if not any(v > 0 for v in w.values()):
            raise ValueError("weights: at least one weight must be > 0")
        object.__setattr__(self, "weights", w)
        ref = tuple(float(v) for v in self.reference)
        if len(ref) != 3 or not all(math.isfinite(v) and v > 0 for v in ref):
            raise ValueError(f"reference must be (wo, wc, b0), all finite and > 0, got {self.reference!r}")
        object.__setattr__(self, "reference", ref)
        for name, value in zip(_TUNABLE, ref):
            if name in self.box.names:
                lo, hi = self.box.bounds(name)
                if not lo <= value <= hi:
                    raise ValueError(f"reference {name}={value:g} lies outside the box [{lo:g}, {hi:g}]")
        object.__setattr__(self, "constraints", tuple(self.constraints))
        if self.constraints and self.constraints_fn is None:
            raise ValueError("constraints given without constraints_fn to evaluate them")

    # -- coordinates -----------------------------------------------------------------
    @property
    def n_vars(self) -> int:
        """Number of decision variables."""
        return len(self.box.names)

    def theta_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of θ = log(q / q_ref)."""
        ref = dict(zip(_TUNABLE, self.reference))
        lo = [math.log(self.box.bounds(n)[0] / ref[n]) for n in self.box.names]
        hi = [math.log(self.box.bounds(n)[1] / ref[n]) for n in self.box.names]
        return np.array(lo), np.array(hi)

    def designs(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Map rows of θ (shape (m, n_vars) or (n_vars,)) to arrays wo, wc, b0 of shape (m,).

        Parameters
        ----------
        theta : array_like, shape (m, n_vars) or (n_vars,)
            Rows of ``log(q / q_ref)`` in the order of :attr:`Box.names`.

        Returns
        -------
        wo, wc, b0 : numpy.ndarray
            The designs, shape (m,) each; b0 is the reference value when it is not tuned.

        Raises
        ------
        ValueError
            ``theta`` does not have ``n_vars`` columns.
        """
        th = np.atleast_2d(np.asarray(theta, dtype=float))
        if th.shape[1] != self.n_vars:
            raise ValueError(f"theta must have {self.n_vars} columns, got shape {th.shape}")
        cols = dict(zip(self.box.names, th.T))
        out = []
        for name, ref in zip(_TUNABLE, self.reference):
            out.append(ref * np.exp(cols[name]) if name in cols else np.full(th.shape[0], ref))
        return out[0], out[1], out[2]

    def theta_of(self, wo: float, wc: float, b0: float) -> np.ndarray:
        """θ of a design (inverse of :meth:`designs`).

        Parameters
        ----------
        wo : float
            Observer bandwidth in rad/s, > 0.
        wc : float
            Controller bandwidth in rad/s, > 0.
        b0 : float
            High-frequency gain estimate, in plant units (> 0 in the tuner's box).

        Returns
        -------
        numpy.ndarray
            ``log(q / q_ref)`` of the tuned quantities, shape (n_vars,); b0 is left out
            when it is not tuned.
        """
        vals = dict(zip(_TUNABLE, (wo, wc, b0)))
        ref = dict(zip(_TUNABLE, self.reference))
        return np.array([math.log(vals[n] / ref[n]) for n in self.box.names])

    # -- cost ------------------------------------------------------------------------
    def reference_terms(self) -> dict[str, float]:
        """Cost terms of the reference design (computed once, then cached)."""
        if not self._reference_terms:
            raw = self.terms(*(np.array([v]) for v in self.reference))
            vals = {k: float(np.asarray(v, dtype=float).ravel()[0]) for k, v in raw.items()}
            missing = [k for k in self.weights if k not in vals]
            if missing:
                raise ValueError(f"weights name terms the cost does not compute: {', '.join(missing)}")
            bad = [k for k in self.weights if self.weights[k] > 0 and not (math.isfinite(vals[k]) and vals[k] > 0)]
            if bad:
                raise ValueError(
                    "the reference design's cost terms must be finite and > 0 to normalize by; "
                    f"got {', '.join(f'{k}={vals[k]!r}' for k in bad)}")
            self._reference_terms.update(vals)
        return dict(self._reference_terms)

    def combine(self, terms: Mapping[str, np.ndarray]) -> np.ndarray:
        """Weighted, reference-normalized cost of each row; +inf where a term is not finite.

        ``cost = sum_k w_k t_k / t_k(reference)`` over the terms of nonzero weight.

        Parameters
        ----------
        terms : mapping of str to array_like
            Term values of m designs, shape (m,) each, as returned by :attr:`terms`; must
            contain every term of nonzero weight.

        Returns
        -------
        numpy.ndarray
            The cost of each design, shape (m,); the reference design costs
            :attr:`reference_cost`.

        Raises
        ------
        KeyError
            A weighted term is missing from ``terms``.
        ValueError
            The reference design's weighted terms are not finite and > 0.
        """
        ref = self.reference_terms()
        cost = None
        for name, w in self.weights.items():
            if w == 0.0:
                continue
            part = w * np.asarray(terms[name], dtype=float) / ref[name]
            cost = part if cost is None else cost + part
        return np.where(np.isfinite(cost), cost, np.inf)

    @property
    def reference_cost(self) -> float:
        """Cost of the reference design: the sum of the weights, by construction."""
        return float(sum(self.weights.values()))

    # -- constraints -----------------------------------------------------------------
    def evaluate_constraints(self, wo: float, wc: float, b0: float) -> tuple[ConstraintValue, ...]:
        """Evaluate every constraint at one design.

        Parameters
        ----------
        wo : float
            Observer bandwidth in rad/s, > 0.
        wc : float
            Controller bandwidth in rad/s, > 0.
        b0 : float
            High-frequency gain estimate, in plant units (> 0 in the tuner's box).

        Returns
        -------
        tuple of ConstraintValue
            One per constraint, in the order of :attr:`constraints` (empty without
            constraints).

        Raises
        ------
        ValueError
            ``constraints_fn`` does not return a constrained value.
        """
        if not self.constraints:
            return ()
        vals = self.constraints_fn(float(wo), float(wc), float(b0))
        out = []
        for c in self.constraints:
            if c.name not in vals:
                raise ValueError(f"constraints_fn does not return the constrained value {c.name!r}")
            v = float(vals[c.name])
            out.append(ConstraintValue(c.name, c.kind, v, c.limit, bool(c.slack(v) >= 0.0)))
        return tuple(out)

    def slacks(self, wo: float, wc: float, b0: float) -> np.ndarray:
        """Relative constraint slacks (>= 0 satisfied) of one design, in a finite range.

        Infinite slack (e.g. a margin that does not exist) is reported as a large finite
        number so that gradient-based solvers see a smooth, satisfied constraint.

        Parameters
        ----------
        wo : float
            Observer bandwidth in rad/s, > 0.
        wc : float
            Controller bandwidth in rad/s, > 0.
        b0 : float
            High-frequency gain estimate, in plant units (> 0 in the tuner's box).

        Returns
        -------
        numpy.ndarray
            ``slack / |limit|`` (``slack`` itself for a zero limit) of each constraint,
            clipped to [-1e3, 1e3]; NaN becomes -1e3.
        """
        vals = self.evaluate_constraints(wo, wc, b0)
        # relative to the limit, so that degrees, dB and gains weigh alike in the solver
        s = np.array([c.slack(v.value) / (abs(c.limit) or 1.0)
                      for c, v in zip(self.constraints, vals)], dtype=float)
        return np.clip(np.nan_to_num(s, nan=-1e3, posinf=1e3, neginf=-1e3), -1e3, 1e3)
