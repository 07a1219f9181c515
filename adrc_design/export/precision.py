"""Is a precision enough for this design? The check the export runs before it writes code.

The exported controller computes in ``double``, ``float`` or a ``W``-bit fixed point. Two things
can go wrong when the arithmetic is coarser than the design needs, and the check measures both:

1. **Poles.** The coefficients rounded to the precision move the closed-loop poles. The measure
   is :func:`pole_deviation`, the word-length study's too: the
   largest ``|ln z_q - ln z_d| / (wc h)`` over the poles of the implemented update in closed loop
   with the design's own model (the ZOH chain of n integrators of gain ``b0``), computed from
   the exact rational value of every rounded coefficient (the observer's ``n + 1``-fold pole at
   ``exp(-wo h)`` moves most: a relative coefficient error ``delta`` moves it by about
   ``delta^(1/(n+1))``).
2. **Error figures.** The rounding of every operation (the state's too) changes what the loop
   does. The quantized controller, bit-exact (:class:`Float32Controller` for ``float``,
   :class:`~adrc_design.export.fixed.FixedPointController` for fixed point), runs a closed loop
   beside the ``double`` runtime, and their error figures are compared.

The loop is an argument (:class:`PrecisionLoop`): :class:`ChainLoop` is the design's own model
with a persistent excitation (a reference sine and an input disturbance with a sine and a step)
scaled to the signal ranges of the fixed-point formats and to the output limits. Another loop
plugs in through the same two members: :class:`adrc_design.studies.wordlength.CaseLoop` is a
case's own closed loop (its plant model and scenario).

A precision is adequate when the pole deviation is within ``tolerance_poles`` (1 %, the
word-length study's default) and every error figure is within ``tolerance_errors`` (2x) of the
double controller's; :func:`check_precision` also names the smallest adequate word length or
precision. The export refuses an inadequate one with the toolkit's
:class:`~adrc_design.errors.NumericallyUnreliableError` (the command line's exit 1): the code
would not compute what the design says.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING, Any, Callable, Protocol

import numpy as np

from ..errors import InvalidParameterError
from ..runtime import LADRCController
from .fixed import (
    WORD_BITS_MAX,
    FixedPointController,
    FixedPointPlan,
    SignalRanges,
    _structure,
    fixed_point_plan,
    signal_ranges,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..design import LADRCDesign

__all__ = [
    "Float32Controller",
    "implemented_coefficients",
    "closed_loop_poles",
    "quantized_closed_loop_poles",
    "designed_poles",
    "matched_pole_deviations",
    "pole_deviation",
    "worst_pole",
    "PrecisionLoop",
    "ChainLoop",
    "PrecisionFinding",
    "check_precision",
]

#: the largest float32 and the magnitude from which a double rounds to infinity in float32
_FLT_MAX = float(np.finfo(np.float32).max)
_FLT_OVERFLOW = 2.0**128 - 2.0**103


def _f32(x) -> np.float32:
    """``(float)x`` as C converts a double (round to nearest); NaN for what is not a finite
    float (the C then holds the sample, as it does for infinity: one path, and numpy raises no
    floating-point warning on NaN arithmetic)."""
    x = float(x)
    if not abs(x) < _FLT_OVERFLOW:
        return np.float32(math.nan)
    return np.float32(x)


class Float32Controller(LADRCController):
    """Bit-exact model of the exported ``float`` C (the runtime's update in IEEE binary32).

    The runtime's generated update runs on ``numpy.float32`` state and inputs: every operation
    of the same text, in the same order, rounds to binary32 as the C does (coefficients and
    inputs converted as C converts a double to float). The generated C and this model agree bit
    for bit on every input (the tests compile the C and compare); the outputs are doubles, as
    the C API returns them.

    Parameters
    ----------
    design : LADRCDesign
    u_min, u_max : float, optional
    rate_limit : float, optional
        As :class:`~adrc_design.runtime.LADRCController`.

    Examples
    --------
    >>> from adrc_design import LADRCDesign
    >>> d = LADRCDesign(order=2, b0=2.0, wo=300.0, wc=100.0, h=1e-3)
    >>> ctl = Float32Controller(d)
    >>> u = ctl.step(1.0, 0.0)
    >>> u == float(__import__("numpy").float32(u)) and abs(u - d.runtime().step(1.0, 0.0)) < 1e-3
    True
    """

    _real = np.float32

    def _install(self, x, z, u, r, y, d, o=0.0, st=0) -> None:
        super()._install(x, z, u, r, y, d, o, st)
        raw_step, raw_applied = self.step, self.step_applied

        def step(r, y, r_derivatives=None):
            dd = None if r_derivatives is None else tuple(_f32(v) for v in r_derivatives)
            return float(raw_step(_f32(r), _f32(y), dd))

        def step_applied(r, y, u_applied, r_derivatives=None):
            dd = None if r_derivatives is None else tuple(_f32(v) for v in r_derivatives)
            return float(raw_applied(_f32(r), _f32(y), _f32(u_applied), dd))

        self.step, self.step_applied = step, step_applied

    def retune(self, wo=None, wc=None, b0=None, *, tau=None) -> None:
        """As :meth:`LADRCController.retune`, refused when ``exp(-h / tau)`` rounds to 1 in float.

        Parameters
        ----------
        wo, wc, b0 : float, optional
            New observer / controller bandwidth and gain estimate (default: unchanged).
        tau : float, optional
            Decay time of the offset in s (default ``1 / wc``).
        """
        new_wc = self._design.wc if wc is None else wc
        t = (1.0 / new_wc) if tau is None else tau
        if isinstance(t, (int, float)) and t > 0 and not _f32(math.exp(-self._design.h / t)) < 1:
            raise ValueError(f"tau = {t!r} s: exp(-h / tau) rounds to 1 in float")
        super().retune(wo, wc, b0, tau=tau)

    @property
    def u(self) -> float:
        """Last applied control (a double, as the C API returns it)."""
        return float(self._get()[2])


# ----------------------------------------------------------------------------- coefficients
def implemented_coefficients(design: "LADRCDesign", precision: str,
                             plan: "FixedPointPlan | None" = None) -> dict:
    """The coefficients each precision implements, as exact fractions (for the poles).

    ``double`` and ``float``: ``L``, ``Phi`` and ``Gamma`` rounded to the type; the law divides
    by the rounded ``b0``, so its row is ``k_i / b0`` of the rounded values, exactly (the
    division's own rounding is an operation's, not a coefficient's). ``fixed``: the plan's words.

    Parameters
    ----------
    design : LADRCDesign
    precision : {"double", "float", "fixed"}
    plan : FixedPointPlan, optional
        Required for ``"fixed"``.

    Returns
    -------
    dict of str to Fraction
        Keys as :func:`closed_loop_poles` takes them.
    """
    if precision == "fixed":
        return {k: c.exact for k, c in plan.coefficients.items()}

    def q(v):
        return Fraction(float(_f32(v))) if precision == "float" else Fraction(float(v))

    n = design.order
    N = n + 1
    dm = design.discrete_matrices()
    L, k = design.beta_current, design.k
    b0 = q(design.b0)
    out = {f"L{i + 1}": q(L[i]) for i in range(N)}
    out["KV1"] = q(k[0]) / b0
    out.update({f"KV{i + 1}": -q(k[i]) / b0 for i in range(1, n)})
    out[f"KV{N}"] = -1 / b0
    phi_s, gam_s = _structure(n)
    for i in range(N):
        for j in range(N):
            if phi_s[i][j] is None:
                out[f"PHI{i + 1}{j + 1}" if N < 10 else f"PHI{i + 1}_{j + 1}"] = q(dm.Phi[i, j])
        if gam_s[i] is None:
            out[f"G{i + 1}"] = q(dm.Gamma[i, 0])
    return out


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
    poles_q, poles_d, wc, h
        As :func:`matched_pole_deviations`.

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


# ----------------------------------------------------------------------------- the loop
class PrecisionLoop(Protocol):
    """A closed loop on which a controller's error figures are measured.

    ``run(controller)`` steps a fresh controller (``controller.step(r, y) -> u``, floats) through
    the loop and returns its error figures, one per window (``inf`` when the loop diverged);
    ``description`` says what the loop is (shown in the verdict).
    """

    description: str

    def run(self, controller) -> dict:  # pragma: no cover - a protocol
        """Error figures of a fresh ``controller`` in this loop.

        Parameters
        ----------
        controller
            Has ``step(r, y) -> u``.

        Returns
        -------
        dict of str to float
            One figure per window (``inf`` when the loop diverged).
        """


def _check_stable(design) -> None:
    """Refuse a design whose sampled ideal loop is unstable on its own model (large wc h)."""
    zmax = float(np.max(np.abs(design.controller_poles_z)))
    if not zmax < 1.0:
        raise InvalidParameterError(
            f"the design does not stabilize its own model: the sampled ideal loop's poles reach "
            f"|z| = {zmax:.4g} (wc h = {design.wc * design.h:.3g} is too large for its gains)")


class ChainLoop:
    """The design's own model in closed loop: the ZOH chain of n integrators of gain ``b0``.

    Excitation (stated in :attr:`description`): a reference ``A sin(wc t / 10)`` throughout and
    an input disturbance ``D (sin(wc t / 4) + step(t >= T/2)) / 2`` (with a constant part that
    puts the rest point of ``u`` at the middle of one-sided limits). A persistent disturbance
    makes the double controller's own error persistent (the observer lags it), so the figures
    compare a quantized controller with a nonzero floor. ``A`` and ``D`` are scaled so that, in
    the double loop (by superposition: each part alone uses at most half), every signal of the
    controller stays within ``ranges`` (the fixed-point formats' basis: position, the states and
    the law's terms) and the applied control within 90 % of the room the limits leave.

    Error figures: the largest ``|y - y_ideal| / A`` in the windows ``tracking`` (from ``T/4``
    to ``T/2``) and ``disturbance`` (from ``T/2``), ``y_ideal`` the sampled ideal loop (the
    design's gains on the exact state, the disturbance known).

    Parameters
    ----------
    design : LADRCDesign
        Discrete design.
    u_min, u_max : float, optional
        The controller's limits.
    ranges : SignalRanges, optional
        Signal ranges to fit (fixed point).
    max_samples : int
        Longest run; the loop lasts ``80 / wc`` (at least 2000 samples) up to this.
    """

    def __init__(self, design: "LADRCDesign", *, u_min: float | None = None,
                 u_max: float | None = None, ranges=None, max_samples: int = 40_000):
        self.design = design
        self.u_min, self.u_max = u_min, u_max
        n = design.order
        _check_stable(design)
        h = design.h
        N = int(min(max(2000, math.ceil(80.0 / (design.wc * h))), max_samples))
        self.n_samples = N
        t = np.arange(N) * h
        wr, wd = design.wc / 10.0, design.wc / 4.0
        dm = design.discrete_matrices()
        self._Phi = np.array(dm.Phi)[:n, :n].tolist()
        self._Gam = np.array(dm.Gamma)[:n, 0].tolist()
        shape_r = np.sin(wr * t)
        shape_d = 0.5 * np.sin(wd * t) + 0.5 * (np.arange(N) >= N // 2)
        # the rest point of u: 0 when the limits allow it, else the middle of the room
        lo, hi = u_min, u_max
        if (lo is None or lo < 0) and (hi is None or hi > 0):
            uc = 0.0
            room = min([abs(v) for v in (lo, hi) if v is not None] or [math.inf])
        elif lo is not None and hi is not None:
            uc, room = 0.5 * (lo + hi), 0.5 * (hi - lo)
        else:
            lim = lo if lo is not None else hi
            uc, room = 2.0 * lim, abs(lim)
        free = design.runtime()
        peaks = {}
        for key, r, d in (("r", shape_r, 0.0 * shape_r), ("d", 0.0 * shape_r, shape_d)):
            y, u = self._simulate(free, r, d)
            if not np.all(np.isfinite(y)):  # the observer's poles are stable by design
                from ..errors import NumericallyUnreliableError

                raise NumericallyUnreliableError("the double controller does not hold its own "
                                                 "model in closed loop: no error figures")
            rg = signal_ranges(design, r, y)
            peaks[key] = ([rg.position, *rg.states, rg.u], float(np.max(np.abs(u))))
            free.reset()
        want = None if ranges is None else [ranges.position, *ranges.states, ranges.u]
        scale = {}
        for key, (sig, upk) in peaks.items():
            cands = []
            if want is not None:
                cands += [w / (2.0 * p) for w, p in zip(want, sig) if p > 0]
            if math.isfinite(room) and upk > 0:
                cands.append(0.45 * room / upk)
            scale[key] = min(cands) if cands else None
        if scale["r"] is None:  # no ranges, no limits: unit reference, equal shares of u
            scale["r"] = 1.0
            scale["d"] = peaks["r"][1] / peaks["d"][1] if peaks["d"][1] > 0 else 1.0
        self.amplitude, self.disturbance, self.u_rest = scale["r"], scale["d"], uc
        self.r = (scale["r"] * shape_r).tolist()
        self.d = (-uc + scale["d"] * shape_d).tolist()
        self.y_ideal = self._ideal(self.r)
        k = np.arange(N)
        self.windows = {"tracking": (k >= N // 4) & (k < N // 2), "disturbance": k >= N // 2}
        self.description = (
            f"the design's model (b0/s^{n} at h) in closed loop, {N} samples: reference "
            f"{self.amplitude:.3g} sin(wc t/10), input disturbance {self.disturbance:.3g} "
            "(sin(wc t/4) + a step at half time)/2" + (f" about {-uc:.3g}" if uc else "")
            + "; figures max |y - y_ideal| / amplitude in the second quarter and the second half")

    def _simulate(self, controller, r, d):
        Phi, Gam = self._Phi, self._Gam
        n = len(Gam)
        x = [0.0] * n
        ys, us = [], []
        for rk, dk in zip(list(r), list(d)):
            y = x[0]
            ys.append(y)
            if not math.isfinite(y):  # diverged (a bounded divergence shows in the figures)
                ys += [math.inf] * (len(r) - len(ys))
                us += [math.inf] * (len(r) - len(us))
                break
            u = controller.step(rk, y)
            us.append(u)
            v = u + dk
            x = [sum(Phi[i][j] * x[j] for j in range(i, n)) + Gam[i] * v for i in range(n)]
        return np.array(ys), np.array(us)

    def _ideal(self, r) -> np.ndarray:
        d = self.design
        k = d.k.tolist()
        Phi, Gam = self._Phi, self._Gam
        n = len(Gam)
        x = [0.0] * n
        out = []
        for rk in r:
            out.append(x[0])
            u0 = k[0] * (rk - x[0]) - sum(k[i] * x[i] for i in range(1, n))
            v = u0 / d.b0
            x = [sum(Phi[i][j] * x[j] for j in range(i, n)) + Gam[i] * v for i in range(n)]
        return np.array(out)

    def run(self, controller) -> dict:
        """Error figures of ``controller`` (fresh) in this loop (``inf`` when it diverged).

        Parameters
        ----------
        controller
            Has ``step(r, y) -> u``.

        Returns
        -------
        dict of str to float
        """
        y, _ = self._simulate(controller, self.r, self.d)
        e = np.abs(y - self.y_ideal) / self.amplitude
        return {name: (float(np.max(e[m])) if np.all(np.isfinite(e[m])) else math.inf)
                for name, m in self.windows.items()}


# ----------------------------------------------------------------------------- the verdict
def _json_safe(x):
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")
    return x


@dataclass(frozen=True)
class PrecisionFinding:
    """What :func:`check_precision` found for one precision.

    Attributes
    ----------
    precision : {"double", "float", "fixed"}
    word_bits : int or None
        W for ``"fixed"``.
    pole_deviation : float
        Largest ``|ln z_q - ln z_d| / (wc h)`` (a fraction; 0.01 = 1 %).
    worst_pole : {"observer", "controller"}
        Whose pole moved most.
    double_pole_deviation : float
        The same for the double coefficients (the floor of the measure).
    errors, double_errors : dict of str to float
        Error figures of the quantized and of the double controller in the loop.
    error_ratio : float
        Largest quantized / double figure (1 for ``"double"``).
    tolerance_poles, tolerance_errors : float
    adequate : bool
    failed : tuple of str
        The criteria not met.
    smallest_adequate : tuple or None
        ``("fixed", W)``, ``("double", None)``, ... : the smallest adequate word length (fixed
        point, searched upward from ``word_bits``) or precision (float: double); ``None`` when
        the precision is adequate or nothing is.
    loop : str
        What the error figures were measured on.
    """

    precision: str
    word_bits: int | None
    pole_deviation: float
    worst_pole: str
    double_pole_deviation: float
    errors: dict
    double_errors: dict
    error_ratio: float
    tolerance_poles: float
    tolerance_errors: float
    adequate: bool
    failed: tuple = ()
    smallest_adequate: tuple | None = None
    loop: str = ""

    @property
    def label(self) -> str:
        """``"double"``, ``"float"`` or ``"32-bit fixed point"``."""
        return self.precision if self.word_bits is None else f"{self.word_bits}-bit fixed point"

    def summary(self) -> str:
        """One sentence: the numbers against the tolerances, and the verdict."""
        txt = (f"{self.label}: poles within {100 * self.pole_deviation:.3g} % "
               f"(|ln zq - ln zd| / (wc h), worst: the {self.worst_pole}'s; tolerance "
               f"{100 * self.tolerance_poles:g} %), error figures {self.error_ratio:.3g}x double's "
               f"(tolerance {self.tolerance_errors:g}x)")
        if self.adequate:
            return txt + ": adequate"
        txt += ": NOT adequate (" + "; ".join(self.failed) + ")"
        if self.smallest_adequate is not None:
            kind, W = self.smallest_adequate
            txt += "; the smallest adequate " + (f"word length is {W} bits" if kind == "fixed"
                                                 else f"precision is {kind}")
        else:
            txt += "; no word length or precision of the exporter is adequate"
        return txt

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (non-finite numbers as the strings ``"inf"``/``"nan"``)."""
        return _json_safe({
            "precision": self.precision, "word_bits": self.word_bits,
            "pole_deviation": self.pole_deviation, "worst_pole": self.worst_pole,
            "double_pole_deviation": self.double_pole_deviation, "errors": self.errors,
            "double_errors": self.double_errors, "error_ratio": self.error_ratio,
            "tolerance_poles": self.tolerance_poles, "tolerance_errors": self.tolerance_errors,
            "adequate": self.adequate, "failed": list(self.failed),
            "smallest_adequate": None if self.smallest_adequate is None else list(self.smallest_adequate),
            "loop": self.loop,
        })


def _judge(design, precision, plan, loop, double_errors, dev0, tol_p, tol_e, u_min, u_max):
    dev, who = worst_pole(closed_loop_poles(design, implemented_coefficients(design, precision, plan)),
                          design)
    if precision == "double":
        errors, ratio = dict(double_errors), 1.0
    else:
        ctl = (Float32Controller(design, u_min=u_min, u_max=u_max) if precision == "float"
               else FixedPointController(plan))
        errors = loop.run(ctl)
        ratios = [errors[k] / v for k, v in double_errors.items() if math.isfinite(v) and v > 0]
        ratio = max(ratios) if ratios and all(math.isfinite(v) for v in errors.values()) else math.inf
    failed = []
    if not dev <= tol_p:
        failed.append(f"poles moved {100 * dev:.3g} % > {100 * tol_p:g} %")
    if not ratio <= tol_e:
        failed.append("the loop diverged" if not math.isfinite(ratio) else
                      f"error figures {ratio:.3g}x > {tol_e:g}x double's")
    return PrecisionFinding(
        precision=precision, word_bits=None if plan is None else plan.word_bits,
        pole_deviation=dev, worst_pole=who, double_pole_deviation=dev0, errors=errors,
        double_errors=dict(double_errors), error_ratio=ratio, tolerance_poles=tol_p,
        tolerance_errors=tol_e, adequate=not failed, failed=tuple(failed), loop=loop.description)


class _Reference:
    """No loop: double is the reference the figures are compared with."""

    description = "no loop (double is the reference of the error figures)"


def _smallest_word(design, plan, args, say):
    """The smallest W above the plan's from which on every word up to 64 has its poles within
    the tolerance (the deviation is not monotonic in W: a word that passes by rounding luck below
    one that fails is no safe choice), then the first from there whose figures pass too."""
    _, _, _, tol_p, _, u_min, u_max = args
    plans, ok = {}, {}
    for W in range(WORD_BITS_MAX, plan.word_bits, -1):
        plans[W] = fixed_point_plan(design, W, plan.ranges, u_min=u_min, u_max=u_max,
                                    headroom_bits=plan.headroom_bits)
        dev, _ = worst_pole(closed_loop_poles(
            design, implemented_coefficients(design, "fixed", plans[W])), design)
        ok[W] = dev <= tol_p
        if not ok[W]:
            break
    start = min(W for W in ok if all(ok[V] for V in ok if V >= W)) if ok.get(WORD_BITS_MAX) else None
    if start is None:
        return None
    for W in range(start, WORD_BITS_MAX + 1):
        f = _judge(design, "fixed", plans[W], *args)
        say(f"  W = {W}: " + ("adequate" if f.adequate else "; ".join(f.failed)))
        if f.adequate:
            return ("fixed", W)
    return None


def check_precision(design: "LADRCDesign", precision: str, *, plan: "FixedPointPlan | None" = None,
                    u_min: float | None = None, u_max: float | None = None,
                    loop: PrecisionLoop | Callable | None = None, tolerance_poles: float = 0.01,
                    tolerance_errors: float = 2.0, search: bool = True,
                    progress: Callable[[str], None] | None = None) -> PrecisionFinding:
    """Can ``precision`` hold ``design``? Poles and error figures of the quantized controller.

    Parameters
    ----------
    design : LADRCDesign
        Discrete design.
    precision : {"double", "float", "fixed"}
    plan : FixedPointPlan, optional
        The fixed-point implementation (required for ``"fixed"``; its limits are used).
    u_min, u_max : float, optional
        Output limits (double and float).
    loop : PrecisionLoop or callable, optional
        The closed loop of the error figures, or ``loop(design, u_min, u_max, ranges)`` making
        one; default :class:`ChainLoop` (the design's own model, scaled to the plan's ranges).
    tolerance_poles : float
        Largest pole deviation, a fraction (> 0; the word-length study's default 1 %).
    tolerance_errors : float
        Largest ratio of an error figure to double's (>= 1).
    search : bool
        When not adequate, look for the smallest adequate word length (fixed point: longer
        words with the same ranges and headroom; the smallest from which on every longer word
        has its poles within the tolerance, and its figures pass) or precision (float: double).
    progress : callable, optional
        Called with one line per stage.

    Returns
    -------
    PrecisionFinding

    Raises
    ------
    ValueError
        An unknown precision, a missing or foreign plan, a tolerance out of range, or a design
        that does not stabilize its own model (nothing to implement).
    """
    from .._validation import check_choice, check_real

    say = progress or (lambda msg: None)
    precision = check_choice("precision", precision, ("double", "float", "fixed"))
    tol_p = check_real("tolerance_poles", tolerance_poles, what="a finite float > 0")
    tol_e = check_real("tolerance_errors", tolerance_errors, what="a finite float >= 1")
    if not tol_p > 0 or not tol_e >= 1:
        raise InvalidParameterError(f"tolerance_poles must be > 0 and tolerance_errors >= 1, got "
                                    f"{tol_p} and {tol_e}")
    _check_stable(design)
    ranges = None
    if precision == "fixed":
        if not isinstance(plan, FixedPointPlan) or plan.design != design.to_dict():
            raise InvalidParameterError("precision 'fixed' needs the design's FixedPointPlan")
        u_min, u_max = plan.u_limits_float
        ranges = plan.ranges
    if precision == "double":
        pass
    elif loop is None:
        loop = ChainLoop(design, u_min=u_min, u_max=u_max, ranges=ranges)
    elif not hasattr(loop, "run"):
        loop = loop(design, u_min, u_max, ranges)
    if precision == "double":  # the reference itself: only its poles can fail
        loop = _Reference()
        double = {}
    else:
        say(f"precision check: {loop.description}")
        double = loop.run(design.runtime(u_min=u_min, u_max=u_max))

    dev0, _ = worst_pole(closed_loop_poles(design, implemented_coefficients(design, "double")),
                         design)
    args = (loop, double, dev0, tol_p, tol_e, u_min, u_max)
    found = _judge(design, precision, plan, *args)
    if found.adequate or not search:
        say(found.summary())
        return found
    say(f"{found.label}: " + "; ".join(found.failed) + "; looking for an adequate one")
    better = None
    if precision == "fixed":
        better = _smallest_word(design, plan, args, say)
    if better is None and precision in ("fixed", "float"):
        cand = ["float", "double"] if precision == "fixed" else ["double"]
        for prec in cand:
            if _judge(design, prec, None, *args).adequate:
                better = (prec, None)
                break
    found = dataclasses.replace(found, smallest_adequate=better)
    say(found.summary())
    return found
