"""How many bits? The word-length study of a fixed-point LADRC on a case's scenario.

For every word length W (16 ... 64 by default) the design is quantized with
:func:`~adrc_design.export.fixed.fixed_point_plan` (Q formats from the signal ranges of the
case's closed loop, with headroom) and judged three ways:

1. **Poles.** The eigenvalues of the implemented update equations with the quantized
   coefficients, in closed loop with the ZOH chain of n integrators of gain ``b0`` (the model the
   design assumes; plant and controller state, ``2n + 1`` poles): the characteristic
   polynomial exactly from the coefficient words (rational arithmetic), its roots at 40 digits
   or more (``mpmath``), so that no double rounding blurs the observer's multiple pole.
   Designed: ``exp(-wo h)`` (n+1 times) and the sampled ideal loop's ``n`` poles
   (``LADRCDesign.controller_poles_z``). The deviation is the largest
   ``|ln z_q - ln z_d| / (wc h)`` over the poles, matched one to one by least total distance:
   the s-plane distance ``|s_q - s_d|`` of a pole in units of the **controller** bandwidth
   (measured against ``wo`` instead it would be ``wo / wc`` times smaller); the 1 % tolerance
   is on this number. The pole that moves most is the observer's (each row names it,
   :func:`worst_pole`): with ``wo h = 0.13`` its triple pole sits at 0.875 and a coefficient
   error ``delta`` moves it by about ``delta**(1/3)``: that is why the observer needs many bits.
2. **Stability.** Every quantized pole inside the unit circle.
3. **Error figures.** The case's error figures against the ideal loop (nominal, disturbance,
   max, noise; % of the amplitude). The compiled closed loop (:mod:`sim`) runs the controller
   with the *quantized coefficients* in double arithmetic; it cannot run the integer update, so
   the *state quantization* (rounding of every product, saturation) is evaluated with the
   bit-exact integer model in an open-loop replay of the recorded controller inputs: the
   difference ``du`` between the integer and the double update (same quantized coefficients, same
   inputs) acts in a linear loop exactly as an input disturbance, so its effect on the output is
   ``du`` filtered by the loop's input sensitivity ``P S`` (design model, no saturation). The
   figure of a window is bounded by the sum of both parts (triangle inequality), which is
   compared with the double controller's figure.

``min_word_bits`` is the smallest W from which on every word length studied has its poles
within ``tolerance_poles`` (1 %), a stable loop and every error figure within
``tolerance_errors`` (2x) of double. "From which on": the pole deviation is not monotonic in W
(each W rounds the coefficients differently), and a word that passes by rounding luck below one
that fails is no safe choice; such words are named in a note.

Layering: this module is core code; it imports :mod:`sim` inside functions only, and it does not
import the paper case: the caller hands the case's scenario, actuator and hysteresis in (the
command line passes the paper's).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from fractions import Fraction
from typing import TYPE_CHECKING, Any, Callable, Sequence

import numpy as np

from .._validation import check_int, check_real
from ..errors import InvalidParameterError
from .fixed import (
    DEFAULT_HEADROOM_BITS,
    WORD_BITS_MAX,
    WORD_BITS_MIN,
    FixedPointPlan,
    SignalRanges,
    _structure,
    check_word_bits,
    fixed_point_plan,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..design import LADRCDesign

__all__ = [
    "RecordedLoop",
    "WordLengthRow",
    "WordLengthStudy",
    "record_closed_loop",
    "signal_ranges",
    "closed_loop_poles",
    "quantized_closed_loop_poles",
    "designed_poles",
    "pole_deviation",
    "matched_pole_deviations",
    "worst_pole",
    "input_sensitivity_filter",
    "wordlength_study",
    "ERROR_WINDOWS",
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


def record_closed_loop(design: "LADRCDesign", *, scenario, actuator, hysteresis) -> RecordedLoop:
    """Run the compiled closed loop with the (double) design and record its controller's inputs.

    Parameters
    ----------
    design : LADRCDesign
        Discrete, with ``h == scenario.h``.
    scenario : sim.scenario.Scenario
    actuator : sim.actuator.PiezoParameters
    hysteresis : PreisachModel or None

    Returns
    -------
    RecordedLoop

    Raises
    ------
    sim.closed_loop.SimulationDivergedError
        The design does not stabilize the case's plant.
    """
    from sim.closed_loop import simulate
    from sim.controllers import DiscreteLADRC

    res = simulate(DiscreteLADRC.from_design(design), scenario=scenario, actuator=actuator,
                   hysteresis=hysteresis)
    n_ref, n_fb = scenario.noise(scenario.seed)
    return RecordedLoop(t=res.t, r=np.asarray(res.r) + n_ref, y=np.asarray(res.y) + n_fb,
                        u=np.asarray(res.u_applied), result=res, scenario=scenario)


def _replay_float(plan: FixedPointPlan, r, y, coefficient_values: str):
    from . import _kernels as K

    enc = K.encode(plan, coefficient_values)
    r = np.ascontiguousarray(r, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    u = np.empty(r.shape[0])
    mx = np.zeros(enc["n_slots"])
    K.replay_float(enc["op_target"], enc["op_kind"], enc["op_start"], enc["op_end"],
                   enc["t_src"], enc["t_kind"], enc["t_sign"], enc["t_val"], enc["n_slots"],
                   enc["slot_r"], enc["slot_y"], enc["slot_u"], enc["has_lo"], enc["has_hi"],
                   enc["lo_f"], enc["hi_f"], r, y, u, mx)
    return u, dict(zip(plan.signals(), mx.tolist()))


def _replay_fixed(plan: FixedPointPlan, r, y) -> np.ndarray:
    from . import _kernels as K

    enc = K.encode(plan)
    r = np.ascontiguousarray(r, dtype=float)
    y = np.ascontiguousarray(y, dtype=float)
    uq = np.empty(r.shape[0], dtype=np.int64)
    K.replay_fixed(enc["op_target"], enc["op_kind"], enc["op_start"], enc["op_end"],
                   enc["t_src"], enc["t_kind"], enc["t_sign"], enc["t_q"], enc["t_shift"],
                   enc["n_slots"], enc["slot_r"], enc["slot_y"], enc["slot_u"], enc["wmax"],
                   enc["frac_in"], enc["has_lo"], enc["has_hi"], enc["lo_q"], enc["hi_q"],
                   r, y, uq)
    return uq


def signal_ranges(design: "LADRCDesign", r, y, *, u_min: float | None = None,
                  u_max: float | None = None, source: str = "recorded") -> SignalRanges:
    """Largest magnitudes of the controller's signals on recorded inputs ``r``, ``y``.

    The update (the operation list of :func:`fixed_point_plan`, designed coefficients, double
    arithmetic) runs from zero state on the inputs; the position range covers ``r``, ``y``,
    ``e``, ``d`` and ``z1``/``x1``, each state range ``z_i``/``x_i``, the ``u`` range the control
    before the limits; each range also covers the terms and partial sums of the sums computed
    into that format (in the control law, ``k2 z2 / b0`` is far larger than ``u``).

    Parameters
    ----------
    design : LADRCDesign
    r, y : array_like
        Reference and measurement as the controller sees them.
    u_min, u_max : float, optional
        The controller's limits.
    source : str
        Description kept in the result.

    Returns
    -------
    SignalRanges

    Raises
    ------
    ValueError
        ``r`` and ``y`` differ in length, are empty or not finite, or the replay is not finite.
    """
    r = np.asarray(r, dtype=float)
    y = np.asarray(y, dtype=float)
    if r.ndim != 1 or r.shape != y.shape or r.size == 0:
        raise ValueError(f"r and y must be 1-D of one nonzero length, got {r.shape} and {y.shape}")
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(y))):
        raise ValueError("r and y must be finite")
    n = design.order
    probe = fixed_point_plan(design, WORD_BITS_MAX, SignalRanges(1.0, (1.0,) * n, 1.0),
                             u_min=u_min, u_max=u_max, headroom_bits=0, check=False)
    _, mx = _replay_float(probe, r, y, "designed")
    if not all(math.isfinite(v) for v in mx.values()):
        raise ValueError("the controller's signals are not finite on these inputs")
    N = n + 1
    pos = max(mx[s] for s in ("r", "y", "e", "d", "x1", "z1"))
    states = tuple(max(mx[f"x{i}"], mx[f"z{i}"]) for i in range(2, N + 1))
    tiny = 1e-300
    return SignalRanges(max(pos, tiny), tuple(max(v, tiny) for v in states),
                        max(mx["v"], mx["u"], tiny), source=source)


# ----------------------------------------------------------------------------- poles
def _closed_loop_matrix(design, coef: dict) -> list[list[Fraction]]:
    """Closed loop (plant chain + implemented controller), exact: every entry a Fraction."""
    n = design.order
    N = n + 1
    dm = design.discrete_matrices()
    phi_s, gam_s = _structure(n)
    F = Fraction
    Phi = [[F(float(dm.Phi[i, j])) for j in range(N)] for i in range(N)]
    Gam = [F(float(dm.Gamma[i, 0])) for i in range(N)]
    L = [F(coef[f"L{i + 1}"]) for i in range(N)]
    KV = [F(coef[f"KV{i + 1}"]) for i in range(N)]
    Phiq = [[(F(phi_s[i][j]) if phi_s[i][j] is not None else
              F(coef[f"PHI{i + 1}{j + 1}" if N < 10 else f"PHI{i + 1}_{j + 1}"]))
             for j in range(N)] for i in range(N)]
    Gq = [F(0) if gam_s[i] is not None else F(coef[f"G{i + 1}"]) for i in range(N)]
    # z = M x + L y,  M = I - L e1^T;  u = Kz z + Ky y (reference 0)
    M = [[F(int(i == j)) - (L[i] if j == 0 else 0) for j in range(N)] for i in range(N)]
    if design.p_on == "measured":
        Kz = [F(0)] + KV[1:]
        Ky = -KV[0]
    else:
        Kz = [-KV[0]] + KV[1:]
        Ky = F(0)
    Ux = [sum(Kz[i] * M[i][j] for i in range(N)) for j in range(N)]  # u = Ux x + Uy y
    Uy = sum(Kz[i] * L[i] for i in range(N)) + Ky
    dim = n + N
    T = [[F(0)] * dim for _ in range(dim)]
    # plant p (n states, y = p1): p+ = Phi_p p + Gamma_p u
    for i in range(n):
        for j in range(n):
            T[i][j] = Phi[i][j]
        T[i][0] += Gam[i] * Uy
        for j in range(N):
            T[i][n + j] += Gam[i] * Ux[j]
    # controller prediction: x+ = Phiq z + Gq u
    for i in range(N):
        for j in range(N):
            T[n + i][n + j] = sum(Phiq[i][a] * M[a][j] for a in range(N)) + Gq[i] * Ux[j]
        T[n + i][0] = sum(Phiq[i][a] * L[a] for a in range(N)) + Gq[i] * Uy
    return T


def _charpoly(T: list[list[Fraction]]) -> list[Fraction]:
    """Characteristic polynomial (highest power first), exact (sympy's DomainMatrix over QQ)."""
    from sympy import QQ
    from sympy.polys.matrices import DomainMatrix

    n = len(T)
    M = DomainMatrix([[QQ(v.numerator, v.denominator) for v in row] for row in T], (n, n), QQ)
    return [Fraction(int(c.numerator), int(c.denominator)) for c in M.charpoly()]


def closed_loop_poles(design: "LADRCDesign", coefficients: dict, dps: int | None = None) -> np.ndarray:
    """Poles of the implemented update with the given coefficient values, in closed loop with the
    ZOH chain model (``b = b0``).

    The closed-loop matrix is formed exactly from the coefficients (rational arithmetic), its
    characteristic polynomial exactly, and its roots with ``mpmath.polyroots`` at ``dps``
    digits: no double rounding blurs the observer's ``n + 1``-fold pole.

    Parameters
    ----------
    design : LADRCDesign
        Discrete design (its ZOH model is the plant).
    coefficients : dict of str to Fraction
        ``L1..``, ``KV1..`` (the law's ``k_i / b0`` with signs as in
        :func:`~adrc_design.export.fixed.fixed_point_plan`), ``PHIij`` (the non-structural
        entries) and ``G1..G{n}``: the implemented values, exact.
    dps : int, optional
        Decimal digits of the root finding (default ``max(40, 8 (n + 1))``: a k-fold root
        is found to about ``10^(-dps/k)``).

    Returns
    -------
    ndarray of complex, shape (2n + 1,)
    """
    import mpmath

    if dps is None:
        dps = max(40, 8 * (design.order + 1))
    c = _charpoly(_closed_loop_matrix(design, coefficients))
    with mpmath.workdps(dps):
        roots = mpmath.polyroots([mpmath.mpf(x.numerator) / x.denominator for x in c],
                                 maxsteps=400, extraprec=4 * dps)
        return np.array([complex(r) for r in roots])


def quantized_closed_loop_poles(design: "LADRCDesign", plan: FixedPointPlan | None = None,
                                dps: int | None = None) -> np.ndarray:
    """Poles of the implemented update in closed loop with the ZOH chain model (``b = b0``).

    :func:`closed_loop_poles` with the coefficient words of ``plan``.

    Parameters
    ----------
    design : LADRCDesign
        Discrete design.
    plan : FixedPointPlan, optional
        Quantized coefficients; ``None`` uses the designed (double) coefficients.
    dps : int, optional
        Decimal digits of the root finding.

    Returns
    -------
    ndarray of complex, shape (2n + 1,)
    """
    if plan is None:
        plan = fixed_point_plan(design, WORD_BITS_MAX, SignalRanges(1.0, (1.0,) * design.order, 1.0),
                                check=False)
        coef = {k: Fraction(c.value) for k, c in plan.coefficients.items()}
    else:
        coef = {k: c.exact for k, c in plan.coefficients.items()}
    return closed_loop_poles(design, coef, dps)


def designed_poles(design: "LADRCDesign") -> np.ndarray:
    """Designed closed-loop poles: ``exp(-wo h)`` (n+1 times) and ``controller_poles_z``.

    Parameters
    ----------
    design : LADRCDesign
        Discrete design.

    Returns
    -------
    ndarray of complex, shape (2n + 1,)
    """
    return np.concatenate([np.asarray(design.observer_poles_z, dtype=complex),
                           np.asarray(design.controller_poles_z, dtype=complex)])


def matched_pole_deviations(poles_q, poles_d, wc: float, h: float) -> np.ndarray:
    """``|ln z_q - ln z_d| / (wc h)`` per designed pole, the poles matched one to one by least
    total distance (in the order of ``poles_d``; ``inf`` everywhere when a logarithm is not
    finite).

    Parameters
    ----------
    poles_q, poles_d : array_like of complex
        Implemented and designed z-plane poles (same count).
    wc, h : float
        Controller bandwidth and sample time.

    Returns
    -------
    ndarray of float
    """
    from scipy.optimize import linear_sum_assignment

    zq = np.asarray(poles_q, dtype=complex)
    zd = np.asarray(poles_d, dtype=complex)
    if zq.shape != zd.shape:
        raise ValueError(f"pole counts differ: {zq.shape} and {zd.shape}")
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.log(zq)
        sd = np.log(zd)
    cost = np.abs(sq[:, None] - sd[None, :])
    if not np.all(np.isfinite(cost)):
        return np.full(zd.shape, math.inf)
    i, j = linear_sum_assignment(cost)
    out = np.empty(zd.shape)
    out[j] = cost[i, j] / (wc * h)
    return out


def pole_deviation(poles_q, poles_d, wc: float, h: float) -> float:
    """Largest ``|ln z_q - ln z_d| / (wc h)`` over poles matched one to one (least total distance).

    Parameters
    ----------
    poles_q, poles_d : array_like of complex
        Implemented and designed z-plane poles (same count).
    wc, h : float
        Controller bandwidth and sample time.

    Returns
    -------
    float
        ``inf`` if a pole is at 0 or on the negative real axis' branch cut with no match.
    """
    return float(np.max(matched_pole_deviations(poles_q, poles_d, wc, h)))


def worst_pole(poles_q, design: "LADRCDesign") -> tuple[float, str]:
    """The largest deviation from :func:`designed_poles` and whose pole it is.

    Parameters
    ----------
    poles_q : array_like of complex
        Implemented poles (``2n + 1``).
    design : LADRCDesign

    Returns
    -------
    (float, str)
        The deviation and ``"observer"`` (one of the ``n + 1`` poles at ``exp(-wo h)``) or
        ``"controller"``.
    """
    dev = matched_pole_deviations(poles_q, designed_poles(design), design.wc, design.h)
    i = int(np.argmax(dev))
    return float(dev[i]), ("observer" if i <= design.order else "controller")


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


def _json_safe(x):
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")
    return x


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

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (``min_word_bits`` an int or null, beside ``min_word_bits_reason``)."""
        return _json_safe({
            "min_word_bits": self.min_word_bits,
            "min_word_bits_reason": self.min_word_bits_reason,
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
            f"word length study: order {self.design['order']}, b0 {self.design['b0']:.6g}, "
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
    "distance in units of the controller bandwidth. Error figures: the compiled closed loop runs the "
    "controller with the quantized coefficients in double arithmetic (it cannot run the integer "
    "update); the state quantization is evaluated with the bit-exact integer model in an "
    "open-loop replay of the recorded controller inputs, its control difference du filtered by "
    "the linear loop's input sensitivity P S (design model, no saturation) and added to the "
    "figures (a bound by the triangle inequality).")


def wordlength_study(design: "LADRCDesign", *, scenario, actuator, hysteresis,
                     word_bits: Sequence[int] = tuple(range(WORD_BITS_MIN, WORD_BITS_MAX + 1)),
                     u_min: float | None = None, u_max: float | None = None,
                     headroom_bits: int = DEFAULT_HEADROOM_BITS,
                     tolerance_poles: float = 0.01, tolerance_errors: float = 2.0,
                     progress: Callable[[str], None] | None = None) -> WordLengthStudy:
    """Quantized poles, stability and error figures for each word length; the smallest W that meets all.

    Parameters
    ----------
    design : LADRCDesign
        Discrete design with ``h == scenario.h``.
    scenario, actuator, hysteresis
        The case (:func:`sim.closed_loop.simulate`'s arguments).
    word_bits : sequence of int
        Word lengths in ``[16, 64]`` (default all), increasing.
    u_min, u_max : float, optional
        The controller's limits (default ``-actuator.u_max``, ``actuator.u_max``).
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
        Invalid tolerances, word lengths or headroom; the double design diverges on the case.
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
    if design.h is None or abs(design.h - scenario.h) > 1e-12 * scenario.h:
        raise InvalidParameterError(f"design.h = {design.h!r} must equal the scenario's h = "
                                    f"{scenario.h!r}")
    if u_min is None and u_max is None:
        u_min, u_max = -float(actuator.u_max), float(actuator.u_max)

    from sim.closed_loop import SimulationDivergedError, simulate_batch
    from sim.controllers import DiscreteLADRC
    from sim.metrics import compute_metrics, compute_metrics_batch

    from . import _kernels as K

    say(f"closed loop with the double controller ({scenario.n_steps} steps)")
    try:
        rec = record_closed_loop(design, scenario=scenario, actuator=actuator, hysteresis=hysteresis)
    except SimulationDivergedError as exc:
        raise InvalidParameterError(f"the double design does not stabilize the case: {exc}") from None
    m0 = compute_metrics(rec.result, scenario, float(design.wc), order=design.order)
    double = {k: getattr(m0.errors_vs_ideal, k) for k in ERROR_WINDOWS}
    ranges = signal_ranges(design, rec.r, rec.y, u_min=u_min, u_max=u_max,
                           source=f"closed loop of the case, {scenario.duration * 1e6:g} us")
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

    say(f"compiled closed loop with quantized coefficients ({len(Ws)} controllers)")
    ctrls = {W: _quantized_controller(design, plans[W], DiscreteLADRC) for W in Ws}
    errors: dict[int, dict | None] = {}
    diverged: dict[int, str] = {}
    todo = list(Ws)
    while todo:
        try:
            batch = simulate_batch([ctrls[W] for W in todo], scenario=scenario, actuator=actuator,
                                   hysteresis=hysteresis)
        except SimulationDivergedError as exc:
            W = todo.pop(exc.row)
            diverged[W] = str(exc)
            errors[W] = None
            continue
        for W, m in zip(todo, compute_metrics_batch(batch, scenario, float(design.wc),
                                                    order=design.order)):
            errors[W] = {k: getattr(m.errors_vs_ideal, k) for k in ERROR_WINDOWS}
        break

    say("state quantization: bit-exact integer replay of the recorded inputs")
    A, B, C = input_sensitivity_filter(design)
    masks = scenario.window_masks()
    scale = scenario.error_scale
    rows = []
    for W in Ws:
        plan = plans[W]
        uq = _replay_fixed(plan, rec.r, rec.y)
        u_int = uq.astype(float) * 2.0 ** (-plan.formats["u"].frac)
        u_dbl, _ = _replay_float(plan, rec.r, rec.y, "quantized")
        du = u_int - u_dbl
        dy = np.empty_like(du)
        K.lti_filter(A, B, C, np.ascontiguousarray(du), dy)
        sq = {}
        for k in ERROR_WINDOWS:
            m = masks[k]
            sq[k] = float(100.0 * np.max(np.abs(dy[m])) / scale) if m.any() else math.nan
        dev, zmax, who = poles[W]
        err = errors[W]
        comb = None if err is None else {k: err[k] + sq[k] for k in ERROR_WINDOWS}
        ratio = math.inf
        if comb is not None:
            ratios = [comb[k] / double[k] for k in ERROR_WINDOWS
                      if math.isfinite(double[k]) and double[k] > 0 and math.isfinite(comb[k])]
            bad = [k for k in ERROR_WINDOWS if math.isfinite(double[k]) and not math.isfinite(comb[k])]
            ratio = max(ratios) if ratios and not bad else math.inf
        failed = []
        if not dev <= tol_p:
            failed.append(f"pole deviation {100 * dev:.3g} % > {100 * tol_p:g} %")
        if not zmax < 1.0:
            failed.append(f"unstable (|z| = {zmax:.6f})")
        if W in diverged:
            failed.append("the compiled loop diverged")
        elif not ratio <= tol_e:
            failed.append(f"error figures {ratio:.3g}x double > {tol_e:g}x")
        if not np.all(np.isfinite(du)):
            failed.append("the integer replay is not finite")
        rows.append(WordLengthRow(
            word_bits=W, pole_deviation=dev, max_pole_modulus=zmax, stable=zmax < 1.0,
            errors_pct=err, state_quantization_pct=sq, combined_pct=comb, error_ratio=ratio,
            du_max=float(np.max(np.abs(du))), meets=not failed, failed=tuple(failed),
            diverged=diverged.get(W), worst_pole=who))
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
        runtime_s=time.perf_counter() - t0, notes=notes)


def _quantized_controller(design, plan: FixedPointPlan, DiscreteLADRC):
    """The quantized coefficients as a double DiscreteLADRC (``u = KV . [d, z2, ...]``)."""
    n = design.order
    N = n + 1
    c = plan.coefficients
    phi_s, gam_s = _structure(n)
    Phi = np.zeros((N, N))
    Gam = np.zeros(N)
    for i in range(N):
        for j in range(N):
            s = phi_s[i][j]
            Phi[i, j] = float(s) if s is not None else \
                c[f"PHI{i + 1}{j + 1}" if N < 10 else f"PHI{i + 1}_{j + 1}"].quantized
        Gam[i] = 0.0 if gam_s[i] is not None else c[f"G{i + 1}"].quantized
    b0 = -1.0 / c[f"KV{N}"].quantized
    k = [c["KV1"].quantized * b0] + [-c[f"KV{i}"].quantized * b0 for i in range(2, N)]
    H = np.zeros(N)
    H[0] = 1.0
    L = [c[f"L{i + 1}"].quantized for i in range(N)]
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
