"""How many bits? The word-length study of a fixed-point LADRC on a case.

For every word length W (16 ... 64 by default) the case's design is quantized with
:func:`~adrc_design.export.fixed.fixed_point_plan` (Q formats from the signal ranges of the
case's closed loop, with headroom; output limits: the amplifier limits of the case's model) and
judged three ways:

1. **Poles.** The eigenvalues of the implemented update equations with the quantized
   coefficients, in closed loop with the ZOH chain of n integrators of gain ``b0`` (the model the
   design assumes; plant and controller state, ``2n + 1`` poles): the characteristic
   polynomial exactly from the coefficient words (rational arithmetic), its roots at 40 digits
   or more (``mpmath``), so that no double rounding blurs the observer's multiple pole
   (:func:`adrc_design.export.precision.closed_loop_poles`).
   Designed: ``exp(-wo h)`` (n+1 times) and the sampled ideal loop's ``n`` poles
   (``LADRCDesign.controller_poles_z``). The deviation is the largest
   ``|ln z_q - ln z_d| / (wc h)`` over the poles, matched one to one by least total distance:
   the s-plane distance ``|s_q - s_d|`` of a pole in units of the **controller** bandwidth
   (measured against ``wo`` instead it would be ``wo / wc`` times smaller); the 1 % tolerance
   is on this number. The pole that moves most is usually the observer's (each row names it,
   :func:`~adrc_design.export.precision.worst_pole`): with ``wo h = 0.13`` its triple pole sits
   at 0.875 and a coefficient error ``delta`` moves it by about ``delta**(1/3)``: that is why
   the observer needs many bits.
2. **Stability.** Every quantized pole inside the unit circle.
3. **Error figures.** The case's error figures against the ideal loop (nominal, disturbance,
   max, noise; % of the scenario's error scale) on the case's own closed loop
   (:class:`CaseLoop`: its time-domain model and scenario). The compiled closed loop
   (:mod:`sim`) runs the controller with the *quantized coefficients* in double arithmetic; it
   cannot run the integer update, so the *state quantization* (rounding of every product,
   saturation) is evaluated with the bit-exact integer model in an open-loop replay of the
   recorded controller inputs: the difference ``du`` between the integer and the double update
   (same quantized coefficients, same inputs) acts in a linear loop exactly as an input
   disturbance, so its effect on the output is ``du`` filtered by the loop's input sensitivity
   ``P S`` (design model, no saturation). The figure of a window is bounded by the sum of both
   parts (triangle inequality), which is compared with the double controller's figure.

``min_word_bits`` is the smallest W from which on every word length studied has its poles
within ``tolerance_poles`` (1 %), a stable loop and every error figure within
``tolerance_errors`` (2x) of double. "From which on": the pole deviation is not monotonic in W
(each W rounds the coefficients differently), and a word that passes by rounding luck below one
that fails is no safe choice; such words are named in a note.

:class:`CaseLoop` is also the loop the export's precision check
(:func:`adrc_design.export.precision.check_precision`) can run on: the same figures for one
``float`` or fixed-point controller. The pole measure and the signal ranges are the core's
(:mod:`adrc_design.export`); this module adds the case.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

from sim.closed_loop import SimulationDivergedError, simulate, simulate_batch
from sim.controllers import DiscreteLADRC
from sim.metrics import compute_metrics, compute_metrics_batch
from sim.models import LTIModel, PiezoModel
from sim.scenario import format_time

from adrc_design._validation import check_int, check_real
from adrc_design.errors import InvalidParameterError
from adrc_design.limits import shown
from adrc_design.export.fixed import (
    DEFAULT_HEADROOM_BITS,
    WORD_BITS_MAX,
    WORD_BITS_MIN,
    FixedPointController,
    FixedPointPlan,
    SignalRanges,
    _structure,
    check_word_bits,
    fixed_point_plan,
    replay_double,
    replay_fixed,
    signal_ranges,
)
from adrc_design.export.precision import (
    Float32Controller,
    _json_safe,
    designed_poles,
    implemented_coefficients,
    pole_deviation,
    quantized_closed_loop_poles,
    worst_pole,
)
from adrc_design.runtime import LADRCController

if TYPE_CHECKING:  # pragma: no cover
    from adrc_design.case import Case
    from adrc_design.design import LADRCDesign

__all__ = [
    "ERROR_WINDOWS",
    "RecordedLoop",
    "record_closed_loop",
    "amplifier_limits",
    "input_sensitivity_filter",
    "CaseLoop",
    "WordLengthRow",
    "WordLengthStudy",
    "wordlength_study",
]

#: the error windows compared (figures against the ideal loop)
ERROR_WINDOWS = ("nominal", "disturbance", "max", "noise")


@dataclass(frozen=True, eq=False)
class RecordedLoop:
    """A closed-loop run of the double controller and what its controller saw (time first).

    Attributes
    ----------
    t : ndarray
        Sample times (s).
    r : ndarray
        Reference seen by the controller (with the reference noise).
    y : ndarray
        Measurement seen by the controller (with the feedback noise).
    u : ndarray
        Applied control.
    result : sim.closed_loop.SimulationResult
    scenario : sim.scenario.Scenario
    """

    t: np.ndarray
    r: np.ndarray
    y: np.ndarray
    u: np.ndarray
    result: Any
    scenario: Any


def amplifier_limits(model) -> tuple[float | None, float | None]:
    """The limits a time-domain model puts on the applied control (``None``: none that side).

    Parameters
    ----------
    model : sim.models.LTIModel or sim.models.PiezoModel

    Returns
    -------
    (float or None, float or None)
    """
    if isinstance(model, PiezoModel):
        lo, hi = -float(model.actuator.u_max), float(model.actuator.u_max)
    elif isinstance(model, LTIModel):
        lo, hi = float(model.u_min), float(model.u_max)
    else:
        raise TypeError(f"model must be a sim.models LTIModel or PiezoModel, got "
                        f"{type(model).__name__}")
    return (lo if math.isfinite(lo) else None), (hi if math.isfinite(hi) else None)


def record_closed_loop(case: "Case") -> RecordedLoop:
    """Run the case's compiled closed loop with its (double) design; record the controller's inputs.

    Parameters
    ----------
    case : Case
        Its design, scenario and time-domain model.

    Returns
    -------
    RecordedLoop

    Raises
    ------
    ValueError
        The case has no time-domain model.
    sim.closed_loop.SimulationDivergedError
        The design does not stabilize the case's model.
    """
    scenario = case.scenario
    res = simulate(DiscreteLADRC.from_design(case.design), scenario=scenario,
                   model=case.require_model())
    n_ref, n_fb = scenario.noise(scenario.seed)
    return RecordedLoop(t=res.t, r=np.asarray(res.r) + n_ref, y=np.asarray(res.y) + n_fb,
                        u=np.asarray(res.u_applied), result=res, scenario=scenario)


# ----------------------------------------------------------------------------- error figures
def input_sensitivity_filter(design: "LADRCDesign"):
    """State space ``(A, B, C)`` from an input disturbance to the output of the linear loop.

    Plant: ZOH chain of n integrators of gain ``b0``; controller: the design's discrete
    controller (``controller_matrices()``, reference 0), fed its own output. ``y(k)`` is read
    before the sample's update, as in the compiled loop.

    Parameters
    ----------
    design : LADRCDesign
        Discrete design.

    Returns
    -------
    A : ndarray, shape (2n+1, 2n+1)
    B, C : ndarray, shape (2n+1,)
    """
    n = design.order
    dm = design.discrete_matrices()
    Phi_p = np.array(dm.Phi)[:n, :n]
    Gam_p = np.array(dm.Gamma)[:n, 0]
    A, B, C, D = (np.array(M, dtype=float) for M in design.controller_matrices())
    By, Dy = B[:, 1], float(D[0, 1])
    N = n + 1
    T = np.zeros((n + N, n + N))
    T[:n, :n] = Phi_p
    T[:n, 0] += Gam_p * Dy
    T[:n, n:] += np.outer(Gam_p, C[0])
    T[n:, n:] = A
    T[n:, 0] += By
    Bd = np.zeros(n + N)
    Bd[:n] = Gam_p
    Cy = np.zeros(n + N)
    Cy[0] = 1.0
    return T, Bd, Cy


@dataclass(frozen=True)
class WordLengthRow:
    """One word length of the study.

    Attributes
    ----------
    word_bits : int
    pole_deviation : float
        Largest ``|ln z_q - ln z_d| / (wc h)`` (a fraction; 0.01 = 1 %).
    max_pole_modulus : float
        Largest ``|z_q|``.
    stable : bool
    errors_pct : dict or None
        Error figures (vs the ideal loop, %) of the compiled loop with the quantized
        coefficients; ``None`` when it diverged.
    state_quantization_pct : dict
        Linear estimate of the state quantization's contribution to each figure (%).
    combined_pct : dict or None
        ``errors_pct + state_quantization_pct`` (a bound on the integer controller's figure).
    error_ratio : float
        Largest ``combined / double`` over the windows.
    du_max : float
        Largest ``|u_integer - u_double|`` in the open-loop replay (control units).
    meets : bool
        All criteria met.
    failed : tuple of str
        The criteria not met.
    diverged : str or None
        The compiled loop's divergence message.
    worst_pole : {"observer", "controller"}
        Whose pole deviates most (:func:`worst_pole`).
    """

    word_bits: int
    pole_deviation: float
    max_pole_modulus: float
    stable: bool
    errors_pct: dict | None
    state_quantization_pct: dict
    combined_pct: dict | None
    error_ratio: float
    du_max: float
    meets: bool
    failed: tuple = ()
    diverged: str | None = None
    worst_pole: str = "observer"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (non-finite numbers as strings ``"inf"``/``"nan"``)."""
        return _json_safe({
            "word_bits": self.word_bits, "pole_deviation": self.pole_deviation,
            "worst_pole": self.worst_pole,
            "max_pole_modulus": self.max_pole_modulus, "stable": self.stable,
            "errors_pct": self.errors_pct, "state_quantization_pct": self.state_quantization_pct,
            "combined_pct": self.combined_pct, "error_ratio": self.error_ratio,
            "du_max": self.du_max, "meets": self.meets, "failed": list(self.failed),
            "diverged": self.diverged,
        })


@dataclass(frozen=True)
class WordLengthStudy:
    """The study's result; :meth:`to_dict` is the command's JSON.

    Attributes
    ----------
    design : dict
    u_limits : tuple
    word_bits : tuple of int
    rows : tuple of WordLengthRow
    double_errors_pct : dict
        The double controller's figures (vs the ideal loop, %).
    double_pole_deviation : float
        The pole deviation of the double coefficients (the floor of the measure).
    tolerance_poles, tolerance_errors : float
    headroom_bits : int
    ranges : SignalRanges
    min_word_bits : int or None
    min_word_bits_reason : str
    method : str
    scenario : dict
    runtime_s : float
    notes : tuple of str
    case : str
        The case's name.
    """

    design: dict
    u_limits: tuple
    word_bits: tuple
    rows: tuple
    double_errors_pct: dict
    double_pole_deviation: float
    tolerance_poles: float
    tolerance_errors: float
    headroom_bits: int
    ranges: SignalRanges
    min_word_bits: int | None
    min_word_bits_reason: str
    method: str
    scenario: dict
    runtime_s: float
    notes: tuple = field(default=())
    case: str = "case"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (``min_word_bits`` an int or null, beside ``min_word_bits_reason``)."""
        return _json_safe({
            "min_word_bits": self.min_word_bits,
            "min_word_bits_reason": self.min_word_bits_reason, "case": self.case,
            "design": self.design, "u_limits": list(self.u_limits),
            "tolerance_poles": self.tolerance_poles, "tolerance_errors": self.tolerance_errors,
            "headroom_bits": self.headroom_bits, "ranges": self.ranges.to_dict(),
            "scenario": self.scenario, "double_errors_pct": self.double_errors_pct,
            "double_pole_deviation": self.double_pole_deviation,
            "rows": [r.to_dict() for r in self.rows], "method": self.method,
            "notes": list(self.notes), "runtime_s": self.runtime_s,
        })

    def table(self) -> str:
        """Plain-text table of the rows and the verdict."""
        lines = [
            f"word length study of the case {self.case!r}: order {self.design['order']}, b0 {self.design['b0']:.6g}, "
            f"wo {self.design['wo']:.6g}, wc {self.design['wc']:.6g}, h {self.design['h']:.3g} s; "
            f"headroom {self.headroom_bits} bits",
            f"double controller: errors vs ideal loop [%] " + ", ".join(
                f"{k} {v:.4g}" for k, v in self.double_errors_pct.items()),
            f"criteria: poles within {100 * self.tolerance_poles:g} % (|ln zq - ln zd| / (wc h)), "
            f"stable, error figures within {self.tolerance_errors:g}x of double",
            "",
            f"{'W':>3}  {'pole dev %':>10}  {'|z|max':>9}  {'nominal':>9}  {'disturb.':>9}  "
            f"{'max':>9}  {'noise':>9}  {'ratio':>8}  {'du max':>9}  ok",
        ]
        for r in self.rows:
            c = r.combined_pct or {}

            def f(k):
                v = c.get(k, math.nan)
                return f"{v:9.3g}" if v is not None else f"{'-':>9}"

            lines.append(
                f"{r.word_bits:>3}  {100 * r.pole_deviation:>10.3g}  {r.max_pole_modulus:>9.6f}  "
                f"{f('nominal')}  {f('disturbance')}  {f('max')}  {f('noise')}  "
                f"{r.error_ratio:>8.3g}  {r.du_max:>9.2g}  {'yes' if r.meets else 'no'}")
        lines += ["", f"min_word_bits = {self.min_word_bits}: {self.min_word_bits_reason}", "",
                  "method: " + self.method]
        lines += [f"note: {n}" for n in self.notes]
        lines.append(f"runtime {self.runtime_s:.2f} s")
        return "\n".join(lines)


_METHOD = (
    "poles: roots (40 digits or more) of the exact characteristic polynomial of the implemented "
    "update with the quantized coefficient words in closed loop with the ZOH chain model "
    "(b = b0), matched to the designed poles; deviation max |ln zq - ln zd| / (wc h), the s-plane "
    "distance in units of the controller bandwidth. Error figures: the compiled closed loop of the "
    "case (its model and scenario) runs the controller with the quantized coefficients in double "
    "arithmetic (it cannot run the integer update); the state quantization is evaluated with the "
    "bit-exact integer model in an open-loop replay of the recorded controller inputs, its "
    "control difference du filtered by the linear loop's input sensitivity P S (design model, no "
    "saturation) and added to the figures (a bound by the triangle inequality).")


@dataclass(frozen=True)
class _Figures:
    """The error figures of one implementation on the case's loop (%, every window)."""

    errors: dict | None          # compiled loop, implemented coefficients; None: it diverged
    state_quantization: dict     # the arithmetic's rounding through P S
    combined: dict | None        # their sum (a bound)
    du_max: float
    diverged: str | None


class CaseLoop:
    """A case's own closed loop, on which quantized controllers are judged.

    The loop of the word-length study's error figures, and a
    :class:`~adrc_design.export.precision.PrecisionLoop` for the export's check: the case's
    time-domain model and scenario, the figures its error windows give against the ideal loop.
    The double design's run is recorded once (the signal ranges of the Q formats come from it).
    For a quantized controller the compiled loop (:mod:`sim`) runs its *implemented
    coefficients* in double arithmetic, and the rounding of its arithmetic is bounded by a
    bit-exact open-loop replay of the recorded inputs (:class:`Float32Controller`, or the
    integer update of a :class:`FixedPointController`'s plan) against the same update in double
    with the same coefficients, the difference filtered by the loop's input sensitivity ``P S``
    and added to each figure (triangle inequality).

    Parameters
    ----------
    case : Case
        Design (discrete), scenario and time-domain model.
    u_limits : (float or None, float or None), optional
        The controller's output limits (``None``: no limit on that side); default: the
        amplifier limits of the case's model.

    Raises
    ------
    ValueError
        The case has no time-domain model; the double design does not stabilize it; or the
        given limits clip the double loop's control where the amplifier does not, or not where
        it does (the compiled loop feeds the observer what the amplifier applied, so it shows a
        controller whose own limits act as the amplifier's on that run, or never act).
    """

    def __init__(self, case: "Case", *, u_limits: tuple | None = None):
        self.case = case
        design, scenario = case.design, case.scenario
        amp = amplifier_limits(case.require_model())
        try:
            rec = record_closed_loop(case)
        except SimulationDivergedError as exc:
            raise InvalidParameterError(f"the double design does not stabilize the case "
                                        f"{case.name!r}: {exc}") from None
        u_min, u_max = amp if u_limits is None else u_limits
        lo = -math.inf if u_min is None else float(u_min)
        hi = math.inf if u_max is None else float(u_max)
        own = np.clip(np.asarray(rec.result.u), lo, hi)
        differ = np.flatnonzero(own != np.asarray(rec.result.u_applied))
        if differ.size:
            k = int(differ[0])
            raise InvalidParameterError(
                f"u_limits {u_min}, {u_max} limit the control otherwise than the amplifier "
                f"of the case {case.name!r} (limits {amp[0]}, {amp[1]}): at t = {rec.t[k]:.6g} s "
                f"the double loop's control {float(rec.result.u[k]):.6g} is applied as "
                f"{float(rec.result.u_applied[k]):.6g}, those limits would apply "
                f"{float(own[k]):.6g}; the case's closed loop shows a controller whose limits act "
                "as the amplifier's (give those, or limits it never reaches)")
        self.recorded = rec
        self.u_min, self.u_max = u_min, u_max
        m0 = compute_metrics(rec.result, scenario, float(design.wc), order=design.order)
        #: the double controller's figures in every window (NaN where the scenario has none)
        self.double_errors = {k: getattr(m0.errors_vs_ideal, k) for k in ERROR_WINDOWS}
        masks = scenario.window_masks()
        #: the windows the scenario has
        self.windows = tuple(k for k in ERROR_WINDOWS if masks[k].any())
        self._masks = masks
        self._filter = input_sensitivity_filter(design)
        self.description = (
            f"the closed loop of the case {case.name!r} ({scenario.n_steps} samples of its "
            "scenario on its time-domain model): the implemented coefficients in the compiled "
            "loop, the arithmetic's rounding from a bit-exact replay through the loop's input "
            "sensitivity; figures max |y - y_ideal| in % of the error scale, windows "
            + ", ".join(self.windows))

    def ranges(self, source: str | None = None) -> SignalRanges:
        """The signal ranges of the double loop (the Q formats' basis).

        Parameters
        ----------
        source : str, optional
            Description kept in the result (default: the case and the scenario's duration).

        Returns
        -------
        SignalRanges
        """
        rec = self.recorded
        if source is None:
            source = (f"closed loop of the case {self.case.name!r}, "
                      f"{format_time(self.case.scenario.duration, ascii=True)}")
        return signal_ranges(self.case.design, rec.r, rec.y, u_min=self.u_min, u_max=self.u_max,
                             source=source)

    def fixed_point_figures(self, plans: Sequence[FixedPointPlan]) -> list[_Figures]:
        """The figures of fixed-point implementations of the case's design (one compiled batch).

        Parameters
        ----------
        plans : sequence of FixedPointPlan

        Returns
        -------
        list
            Per plan: the compiled loop's figures with its coefficients (``None`` when it
            diverged), the state quantization's, their sum, the largest control difference of
            the replay and the divergence message (or ``None``), every window.
        """
        rec = self.recorded
        du = []
        for plan in plans:
            u_int = replay_fixed(plan, rec.r, rec.y).astype(float) * 2.0 ** (-plan.formats["u"].frac)
            du.append(u_int - replay_double(plan, rec.r, rec.y, "quantized")[0])
        return self._figures([{k: c.quantized for k, c in plan.coefficients.items()}
                              for plan in plans], du)

    def _figures(self, coefficients: Sequence[Mapping], du: Sequence[np.ndarray]) -> list[_Figures]:
        from adrc_design.export import _kernels as K

        design, scenario = self.case.design, self.case.scenario
        ctrls = [_coefficient_controller(design, c) for c in coefficients]
        batch = simulate_batch(ctrls, scenario=scenario, model=self.case.model,
                               on_divergence="record")
        metrics = compute_metrics_batch(batch, scenario, float(design.wc), order=design.order)
        A, B, C = self._filter
        scale = scenario.error_scale
        out = []
        for j, (m, d) in enumerate(zip(metrics, du)):
            dy = np.empty_like(d)
            K.lti_filter(A, B, C, np.ascontiguousarray(d), dy)
            sq = {k: (float(100.0 * np.max(np.abs(dy[self._masks[k]])) / scale)
                      if self._masks[k].any() else math.nan) for k in ERROR_WINDOWS}
            if batch.diverged[j]:
                err = comb = None
            else:
                err = {k: getattr(m.errors_vs_ideal, k) for k in ERROR_WINDOWS}
                comb = {k: err[k] + sq[k] for k in ERROR_WINDOWS}
            out.append(_Figures(errors=err, state_quantization=sq, combined=comb,
                                du_max=float(np.max(np.abs(d))),
                                diverged=None if not batch.diverged[j] else str(batch.divergence[j])))
        return out

    def run(self, controller) -> dict:
        """Error figures of a controller of the case's design on this loop (``inf``: diverged).

        Parameters
        ----------
        controller : LADRCController, Float32Controller or FixedPointController
            The double runtime (its figures are the recorded loop's), the bit-exact float model
            or the bit-exact fixed-point model (replayed by its plan's compiled twin, word for
            word the same), for the case's design.

        Returns
        -------
        dict of str to float
            One figure per window of the scenario (:attr:`windows`).

        Raises
        ------
        TypeError
            Another kind of controller.
        ValueError
            A controller of another design.
        """
        design = self.case.design
        if isinstance(controller, FixedPointController):
            plan = controller.plan
            if plan.design != design.to_dict():
                raise InvalidParameterError("the controller's plan is of another design than the case's")
            fig = self.fixed_point_figures([plan])[0]
        elif isinstance(controller, (Float32Controller, LADRCController)):
            if controller.design.to_dict() != design.to_dict():
                raise InvalidParameterError("the controller is of another design than the case's")
            if not isinstance(controller, Float32Controller):
                return {k: self.double_errors[k] for k in self.windows}
            fig = self._float_figures(controller)
        else:
            raise TypeError(f"controller must be an LADRCController, Float32Controller or "
                            f"FixedPointController, got {type(controller).__name__}")
        if fig.combined is None:
            return {k: math.inf for k in self.windows}
        return {k: fig.combined[k] for k in self.windows}

    def _float_figures(self, controller: Float32Controller) -> _Figures:
        """The float controller: its implemented coefficients in the compiled loop; the float
        arithmetic's rounding from the bit-exact model against the update in double with the
        same (float) coefficients."""
        rec = self.recorded
        design = self.case.design
        values = {k: float(v) for k, v in implemented_coefficients(design, "float").items()}
        # the double twin: the update's operation list (any ranges: no word is used)
        twin = fixed_point_plan(design, WORD_BITS_MAX, self.ranges(), u_min=controller.u_min,
                                u_max=controller.u_max, check=False)
        controller.reset()
        u_float = np.array([controller.step(r, y) for r, y in zip(rec.r.tolist(), rec.y.tolist())])
        du = u_float - replay_double(twin, rec.r, rec.y, values)[0]
        return self._figures([values], [du])[0]


def wordlength_study(case: "Case", *,
                     word_bits: Sequence[int] = tuple(range(WORD_BITS_MIN, WORD_BITS_MAX + 1)),
                     headroom_bits: int = DEFAULT_HEADROOM_BITS,
                     tolerance_poles: float = 0.01, tolerance_errors: float = 2.0,
                     progress: Callable[[str], None] | None = None) -> WordLengthStudy:
    """Quantized poles, stability and error figures for each word length; the smallest W that meets all.

    Parameters
    ----------
    case : Case
        Its design (discrete), scenario and time-domain model; the controller's output limits
        are the model's amplifier limits.
    word_bits : sequence of int
        Word lengths in ``[16, 64]`` (default all), increasing.
    headroom_bits : int
        Headroom of the Q formats above the recorded ranges.
    tolerance_poles : float
        Largest pole deviation (fraction, > 0).
    tolerance_errors : float
        Largest ratio of an error figure to double's (>= 1).
    progress : callable, optional
        Called with one line per stage (e.g. print to stderr).

    Returns
    -------
    WordLengthStudy

    Raises
    ------
    ValueError
        Invalid tolerances, word lengths or headroom; the case has no time-domain model, or
        the double design diverges on it.
    """
    t0 = time.perf_counter()
    say = progress or (lambda msg: None)
    tol_p = check_real("tolerance_poles", tolerance_poles, what="a finite float > 0")
    if not tol_p > 0:
        raise InvalidParameterError(f"tolerance_poles must be a finite float > 0, got {tol_p}")
    tol_e = check_real("tolerance_errors", tolerance_errors, what="a finite float >= 1")
    if not tol_e >= 1:
        raise InvalidParameterError(f"tolerance_errors must be a finite float >= 1, got {tol_e}")
    hb = check_int("headroom_bits", headroom_bits, minimum=0, maximum=16)
    Ws = [check_word_bits(w, "word_bits") for w in word_bits]
    if not Ws or any(b <= a for a, b in zip(Ws, Ws[1:])):
        raise InvalidParameterError("word_bits must be a non-empty increasing sequence")
    design, scenario = case.design, case.scenario

    say(f"closed loop with the double controller ({scenario.n_steps} steps)")
    loop = CaseLoop(case)
    u_min, u_max = loop.u_min, loop.u_max
    double = loop.double_errors
    ranges = loop.ranges(source=f"closed loop of the case, {format_time(scenario.duration, ascii=True)}")
    plans = {W: fixed_point_plan(design, W, ranges, u_min=u_min, u_max=u_max, headroom_bits=hb)
             for W in Ws}

    say("quantized closed-loop poles")
    zd = designed_poles(design)
    wch = design.wc * design.h
    dev0 = pole_deviation(quantized_closed_loop_poles(design), zd, design.wc, design.h)
    poles = {}
    for W in Ws:
        zq = quantized_closed_loop_poles(design, plans[W])
        dev, who = worst_pole(zq, design)
        poles[W] = (dev, float(np.max(np.abs(zq))), who)

    say(f"compiled closed loop with quantized coefficients ({len(Ws)} controllers); state "
        "quantization: bit-exact integer replay of the recorded inputs")
    figures = dict(zip(Ws, loop.fixed_point_figures([plans[W] for W in Ws])))

    rows = []
    for W in Ws:
        fig = figures[W]
        dev, zmax, who = poles[W]
        comb = fig.combined
        ratio = math.inf
        if comb is not None:
            ratios = [comb[k] / double[k] for k in ERROR_WINDOWS
                      if math.isfinite(double[k]) and double[k] > 0 and math.isfinite(comb[k])]
            bad = [k for k in ERROR_WINDOWS if math.isfinite(double[k]) and not math.isfinite(comb[k])]
            ratio = max(ratios) if ratios and not bad else math.inf
        failed = []
        if not dev <= tol_p:
            failed.append(f"pole deviation {shown(100 * dev, 100 * tol_p)} % > {100 * tol_p:g} %")
        if not zmax < 1.0:
            failed.append(f"unstable (|z| = {zmax:.6f})")
        if fig.diverged is not None:
            failed.append("the compiled loop diverged")
        elif not ratio <= tol_e:
            failed.append(f"error figures {shown(ratio, tol_e)}x double > {tol_e:g}x")
        if not math.isfinite(fig.du_max):
            failed.append("the integer replay is not finite")
        rows.append(WordLengthRow(
            word_bits=W, pole_deviation=dev, max_pole_modulus=zmax, stable=zmax < 1.0,
            errors_pct=fig.errors, state_quantization_pct=fig.state_quantization,
            combined_pct=comb, error_ratio=ratio, du_max=fig.du_max, meets=not failed,
            failed=tuple(failed), diverged=fig.diverged, worst_pole=who))
        say(f"W = {W}: pole deviation {100 * dev:.3g} %, error ratio {ratio:.3g}"
            + ("" if not failed else " (" + "; ".join(failed) + ")"))

    min_w, reason, notes = _verdict(rows, tol_p, tol_e)
    if wch > 0:
        notes = notes + (f"wo*h = {design.wo * design.h:.3g}: the observer's {design.order + 1} "
                         f"poles sit at exp(-wo h) = {math.exp(-design.wo * design.h):.4g}; the "
                         f"double coefficients already deviate by {100 * dev0:.2g} % (the floor "
                         "of the measure)",)
    return WordLengthStudy(
        design=design.to_dict(), u_limits=(u_min, u_max), word_bits=tuple(Ws), rows=tuple(rows),
        double_errors_pct=double, double_pole_deviation=dev0, tolerance_poles=tol_p,
        tolerance_errors=tol_e, headroom_bits=hb, ranges=ranges, min_word_bits=min_w,
        min_word_bits_reason=reason, method=_METHOD,
        scenario={"h": scenario.h, "duration": scenario.duration, "n_steps": scenario.n_steps},
        runtime_s=time.perf_counter() - t0, notes=notes, case=case.name)


def _coefficient_controller(design, values: Mapping) -> DiscreteLADRC:
    """Implemented coefficient values (plan names) as a double DiscreteLADRC
    (``u = KV . [d, z2, ...]``)."""
    n = design.order
    N = n + 1
    phi_s, gam_s = _structure(n)
    Phi = np.zeros((N, N))
    Gam = np.zeros(N)
    for i in range(N):
        for j in range(N):
            s = phi_s[i][j]
            Phi[i, j] = float(s) if s is not None else \
                values[f"PHI{i + 1}{j + 1}" if N < 10 else f"PHI{i + 1}_{j + 1}"]
        Gam[i] = 0.0 if gam_s[i] is not None else values[f"G{i + 1}"]
    b0 = -1.0 / values[f"KV{N}"]
    k = [values["KV1"] * b0] + [-values[f"KV{i}"] * b0 for i in range(2, N)]
    H = np.zeros(N)
    H[0] = 1.0
    L = [values[f"L{i + 1}"] for i in range(N)]
    return DiscreteLADRC(Phi=Phi, Gamma=Gam, H=H, L_c=L, k=k, b0=b0, h=design.h, p_on=design.p_on)


def _verdict(rows, tol_p, tol_e):
    """The smallest W from which every longer word studied meets the criteria.

    Not merely the smallest W that meets them: the pole deviation is not monotonic in W (each
    word length rounds the coefficients differently), and a word that passes by rounding luck
    below one that fails is no safe choice for hardware. Such words are named in a note.
    """
    notes = ()
    i = len(rows)
    while i > 0 and rows[i - 1].meets:
        i -= 1
    if i == len(rows):
        last = rows[-1]
        return None, (f"no word length up to {last.word_bits} meets the criteria; at "
                      f"W = {last.word_bits}: " + "; ".join(last.failed)), notes
    best = rows[i]
    suffix = rows[i:]
    worst_dev = max(r.pole_deviation for r in suffix)
    worst_ratio = max(r.error_ratio for r in suffix)
    reason = (f"W = {best.word_bits}: poles within {100 * best.pole_deviation:.3g} % of the design "
              f"(|ln zq - ln zd| / (wc h) <= {100 * tol_p:g} %; worst: the {best.worst_pole}'s), stable (|z| <= {best.max_pole_modulus:.6f}), error figures "
              f"within {best.error_ratio:.3g}x of double (<= {tol_e:g}x), and so is every longer "
              f"word (worst {100 * worst_dev:.3g} %, {worst_ratio:.3g}x)")
    if i > 0:
        prev = rows[i - 1]
        reason += f"; W = {prev.word_bits} fails: " + "; ".join(prev.failed)
        lucky = [r.word_bits for r in rows[:i - 1] if r.meets]
        if lucky:
            notes = (f"shorter words {lucky} meet the criteria too, by rounding luck: "
                     f"W = {prev.word_bits} does not",)
    else:
        reason += " (the shortest word studied)"
    return best.word_bits, reason, notes
