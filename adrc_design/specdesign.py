"""Design to a specification: the LADRC bandwidth that meets one frequency-domain target.

Given a plant (a model, or a measured frequency response), the gain estimate ``b0`` and the
order, and either the ratio ``k = wo/wc`` (default 3, Gao's rule of thumb) or one of the
bandwidths fixed, :func:`design_to_spec` finds the free bandwidth at which ONE target holds:

* ``phase_margin``: the headline phase margin (deg; the gain crossover with the smallest
  ``|PM|``);
* ``ms``: the sensitivity peak ``Ms = max |S|``;
* ``crossover``: the headline gain-crossover frequency (rad/s);
* ``noise_gain``: the peak noise gain ``max |C S|`` (sensor noise to control).

Method: the free bandwidth (``wc`` with ``wo = k wc`` or ``wo`` fixed; ``wo`` with ``wc``
fixed) is scanned on a logarithmic grid (:data:`SCAN_POINTS` points over a range derived from
the plant, or given); between neighbouring points whose closed loops are both stable and
whose target values bracket the target, :func:`scipy.optimize.brentq` finds the root on the
loop's margins (:func:`plant_margins`). A root is accepted when its closed loop is stable and
the target holds there to :data:`TARGET_TOLERANCE` (a jump of the headline crossover, where
a resonance starts or stops crossing 0 dB, brackets a sign change without a root: it is
skipped). Of several roots the fastest design is taken when ``wc`` is free (the largest
``wc``) and the least noisy one when ``wo`` is free (the smallest ``wo``). When no root exists
:class:`SpecificationNotMetError` says the best achievable value and where it was found.

Margins on a measured plant come from the Nyquist criterion (:func:`analysis.frd_margins`);
cautions about the measured range are in ``Margins.range_warnings`` (the scan silences the
corresponding warnings, the returned margins keep them).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from ._validation import check_int
from .design import LADRCDesign
from .errors import AdrcDesignError, InvalidParameterError
from .measured import MeasuredFRD

__all__ = [
    "TARGETS",
    "SCAN_POINTS",
    "TARGET_TOLERANCE",
    "SpecDesignResult",
    "SpecificationNotMetError",
    "design_to_spec",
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
#: points of the logarithmic scan of the free bandwidth
SCAN_POINTS = 36
#: a root must meet its target to this: degrees for the phase margin, relative otherwise
TARGET_TOLERANCE = {"phase_margin": 0.05, "ms": 1e-3, "crossover": 1e-3, "noise_gain": 1e-3}


class SpecificationNotMetError(AdrcDesignError):
    """No bandwidth in the range meets the target; says the best achievable value and where.

    Parameters
    ----------
    message : str
        The one-line explanation.
    target : str
        The target's name.
    value : float
        The target value.
    best_value : float or None
        The value closest to the target found on a stable closed loop (None when none was
        stable).
    best_at : float or None
        The free bandwidth where it was found (rad/s).
    free : str
        ``"wc"`` or ``"wo"``.
    best : SpecDesignResult or None
        That design and its margins.

    Notes
    -----
    Each parameter but ``message`` is kept as an attribute of the same name.
    """

    def __init__(self, message, *, target, value, best_value, best_at, free, best=None):
        super().__init__(message)
        self.target = target
        self.value = value
        self.best_value = best_value
        self.best_at = best_at
        self.free = free
        self.best = best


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


@dataclass(frozen=True)
class SpecDesignResult:
    """A design meeting a target, with all its margins.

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
        Every accepted root (rad/s of the free bandwidth).
    scan : dict
        The scan: ``{"x": ..., "value": ..., "stable": ...}`` lists.
    """

    design: LADRCDesign
    margins: object = field(repr=False)
    target: str
    value: float
    achieved: float
    free: str
    roots: tuple = ()
    scan: dict = field(default_factory=dict, repr=False, compare=False, hash=False)

    def to_dict(self) -> dict:
        """JSON-safe: the margins' fields plus ``order``, ``b0``, ``wo``, ``wc``, ``h``,
        ``k_ratio`` and the target.

        Returns
        -------
        dict
        """
        d = dict(self.margins.to_dict())
        d.update(order=int(self.design.order), b0=float(self.design.b0),
                 wo=float(self.design.wo), wc=float(self.design.wc),
                 h=None if self.design.h is None else float(self.design.h),
                 k_ratio=float(self.design.wo / self.design.wc))
        d["target"] = {"name": self.target, "value": self.value, "achieved": self.achieved,
                       "free": self.free, "roots_rad_s": list(self.roots)}
        return d


def _metric(m, target):
    if m.closed_loop_stable is not True:
        return None
    v = getattr(m, TARGETS[target][0])
    if v is None or not math.isfinite(v):
        return None
    return float(v)


def _default_range(plant, free, order, b0, wc_fixed, wo_fixed, k):
    """A scan range (rad/s) for the free bandwidth."""
    if free == "wo":
        return 1.5 * wc_fixed, 50.0 * wc_fixed
    if wo_fixed is not None:
        return wo_fixed / 50.0, wo_fixed / 1.5
    if is_frd(plant):
        p = _as_control_frd(plant)
        w = np.asarray(p.omega, dtype=float)
        # the loop's crossover lies near 2 wc and its observer at k wc: keep both measured
        return max(float(w[0]) * 2.0, 1e-300), float(w[-1]) / (2.0 * k)
    import control

    roots = np.concatenate([np.atleast_1d(control.poles(plant)), np.atleast_1d(control.zeros(plant))])
    mags = np.abs(roots[np.abs(roots) > 0])
    base = abs(b0) ** (1.0 / order)
    if mags.size:
        return float(mags.min()) / 30.0, max(float(mags.max()), base) * 1000.0
    return base * 1e-3, base * 1e3


def design_to_spec(plant, *, b0: float, order: int = 2, target: str, value: float,
                   k: float | None = None, wo: float | None = None, wc: float | None = None,
                   h: float | None = None, p_on: str = "estimate", extra_delay: int = 0,
                   unstable_plant_poles: int = 0, plant_integrators: int = 0,
                   search_range=None, scan_points: int = SCAN_POINTS) -> SpecDesignResult:
    """The LADRC design meeting one target (see the module docstring).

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
        Its value (deg for the phase margin, rad/s for the crossover); > 0 (``ms`` > 1).
    k : float, optional
        ``wo/wc`` held while ``wc`` is solved for; default 3 when neither bandwidth is fixed.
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
        Scan range of the free bandwidth (rad/s); default from the plant (the measured range,
        or its poles and zeros) or, for a free ``wo``, ``1.5 ... 50`` times ``wc``.
    scan_points : int, optional
        Points of the scan (>= 4).

    Returns
    -------
    SpecDesignResult

    Raises
    ------
    SpecificationNotMetError
        No stable design in the range meets the target (the best value and where are given).
    ValueError
        Bad target or value, more than one of ``k``, ``wo``, ``wc`` given, a bad range, or
        a design parameter out of range.
    TypeError
        Parameters of the wrong type.
    """
    if target not in TARGETS:
        raise InvalidParameterError(f"target must be one of {', '.join(TARGETS)}, got "
                                    f"{target!r}")
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise InvalidParameterError(f"the {TARGETS[target][2]} target must be finite and > 0, "
                                    f"got {value!r}")
    if target == "ms" and value <= 1:
        raise InvalidParameterError(f"Ms = max |S| is at least 1 for any loop that rolls off: "
                                    f"the target must be > 1, got {value!r}")
    if target == "phase_margin" and value >= 180:
        raise InvalidParameterError(f"the phase margin target must be in (0, 180) deg, got "
                                    f"{value!r}")
    order = check_int("order", order, minimum=1)
    scan_points = check_int("scan_points", scan_points, minimum=4, maximum=400)
    given = [n for n, v in (("k", k), ("wo", wo), ("wc", wc)) if v is not None]
    if len(given) > 1:
        raise InvalidParameterError(f"give at most one of k, wo, wc (the other bandwidth is "
                                    f"solved for), got {', '.join(given)}")
    for name, v in (("k", k), ("wo", wo), ("wc", wc)):
        if v is not None and not (isinstance(v, (int, float, np.floating, np.integer))
                                  and math.isfinite(v) and v > 0):
            raise InvalidParameterError(f"{name} must be finite and > 0, got {v!r}")
    free = "wo" if wc is not None else "wc"
    kk = 3.0 if (k is None and wo is None and wc is None) else (None if k is None else float(k))
    # validate the fixed parameters once (b0, h, p_on) on a dummy design
    LADRCDesign(order=order, b0=b0, wo=1.0, wc=1.0 / 3.0, h=h, p_on=p_on)

    def make(x):
        if free == "wo":
            return LADRCDesign(order=order, b0=b0, wo=x, wc=wc, h=h, p_on=p_on)
        if wo is not None:
            return LADRCDesign(order=order, b0=b0, wo=wo, wc=x, h=h, p_on=p_on)
        return LADRCDesign(order=order, b0=b0, wo=kk * x, wc=x, h=h, p_on=p_on)

    if search_range is None:
        lo, hi = _default_range(plant, free, order, b0, wc, wo, kk or 3.0)
        if h is not None:  # keep the observer below the Nyquist frequency
            if free == "wo":
                hi = min(hi, math.pi / h)
            elif kk is not None:
                hi = min(hi, math.pi / h / kk)
    else:
        try:
            lo, hi = (float(v) for v in search_range)
        except (TypeError, ValueError):
            raise TypeError(f"search_range must be two numbers (rad/s), got "
                            f"{search_range!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise InvalidParameterError(f"the search range must satisfy 0 < lo < hi (rad/s), got "
                                    f"({lo!r}, {hi!r})")

    def evaluate(x):
        d = make(float(x))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                m = plant_margins(d, plant, extra_delay=extra_delay,
                                  unstable_plant_poles=unstable_plant_poles,
                                  plant_integrators=plant_integrators)
            except (ArithmeticError, ValueError):
                # a design the analysis cannot evaluate is no candidate
                return d, None, None
        return d, m, _metric(m, target)

    xs = np.geomspace(lo, hi, scan_points)
    evals = [evaluate(x) for x in xs]
    vals = [e[2] for e in evals]
    scan = {"x": [float(x) for x in xs], "value": vals,
            "stable": [e[1] is not None and e[1].closed_loop_stable is True for e in evals]}
    tol = TARGET_TOLERANCE[target]

    def f(x):
        v = evaluate(x)[2]
        return math.nan if v is None else v - value

    roots = []
    for i in range(len(xs) - 1):
        a, b = vals[i], vals[i + 1]
        if a is None or b is None or (a - value) * (b - value) > 0:
            continue
        if a == value:
            roots.append(float(xs[i]))
            continue
        try:
            from scipy.optimize import brentq

            r = brentq(lambda x: _finite(f(x)), xs[i], xs[i + 1], xtol=1e-10 * xs[i],
                       rtol=1e-12, maxiter=100)
        except (ValueError, RuntimeError):
            continue
        v = evaluate(r)[2]
        err = math.inf if v is None else (abs(v - value) if target == "phase_margin"
                                          else abs(v - value) / value)
        if err <= tol:
            roots.append(float(r))
    if vals[-1] is not None and vals[-1] == value:
        roots.append(float(xs[-1]))
    label, unit = TARGETS[target][2], TARGETS[target][1]
    if not roots:
        ok = [(abs(v - value), x, v, e) for x, v, e in zip(xs, vals, evals) if v is not None]
        if not ok:
            raise SpecificationNotMetError(
                f"no {free} in {lo:.4g} to {hi:.4g} rad/s gives a stable closed loop, so no "
                f"{label} can be met", target=target, value=value, best_value=None,
                best_at=None, free=free)
        _, x, v, e = min(ok, key=lambda t: t[0])
        edge = " (an end of the range)" if x in (xs[0], xs[-1]) else ""
        hint = ""
        if target in ("phase_margin", "ms") and free == "wc" and kk is not None:
            hint = ("; on b/s^n the phase margin and Ms depend on k = wo/wc only: change k, or "
                    "fix wc and solve for wo")
        best = SpecDesignResult(design=e[0], margins=e[1], target=target, value=value,
                                achieved=v, free=free, roots=(), scan=scan)
        raise SpecificationNotMetError(
            f"the {label} target {value:g} {unit} cannot be met for {free} in {lo:.4g} to "
            f"{hi:.4g} rad/s: the best achievable is {v:.4g} {unit} at {free} = {x:.4g} rad/s"
            f"{edge}" + (f" with k = wo/wc = {kk:g}" if kk and free == "wc" else "") + hint,
            target=target, value=value, best_value=v, best_at=float(x), free=free, best=best)
    x = max(roots) if free == "wc" else min(roots)
    d, m, v = evaluate(x)
    # the returned margins keep their cautions (the scan silenced them)
    m = plant_margins(d, plant, extra_delay=extra_delay, unstable_plant_poles=unstable_plant_poles,
                      plant_integrators=plant_integrators)
    return SpecDesignResult(design=d, margins=m, target=target, value=value, achieved=float(v),
                            free=free, roots=tuple(sorted(roots)), scan=scan)


def _finite(v):
    if not math.isfinite(v):
        # an unstable or unevaluable point inside a bracket: no root there
        raise ValueError("the target is undefined inside the bracket")
    return v
