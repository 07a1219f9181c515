"""Margins of a loop whose plant is known only as a measured frequency response (FRD).

The controller ``(r, y) -> u`` is a python-control LTI system (an LADRC design's
``controller_ss()``), evaluated exactly at any frequency; the plant is a
``control.FrequencyResponseData`` measured on a grid.  The loop ``L = C_y P`` is then known
exactly up to the plant's interpolation between measured points.

Interpolation
-------------
``log|P|`` and the unwrapped phase of ``P`` are interpolated in ``log ω`` (modified Akima
splines: local, no overshoot at steps); ``L`` takes its controller factor exactly, so
``log|L|`` and ``∠L`` are interpolated through their measured part only.  Each measured
interval is sampled at :data:`SUBSAMPLES` points for the searches, and crossings and peaks
are refined on the interpolant.  Where the plant's phase changes by more than
:data:`UNRESOLVED_PHASE_DEG` between two points the grid does not resolve the response: at a
magnitude peak the step is taken as a lightly damped (or undamped) pole pair, the phase
falling by about 180° along an arc at infinity; at a notch as a zero pair, the phase rising;
both are reported (``Margins.range_warnings``).

Sampled-data loops
------------------
With a discrete controller (sample time ``h``) the plant is its zero-order-hold equivalent.
A discrete FRD (``dt = h``) is that already.  A continuous FRD is converted with the first
term of the aliasing sum, ``P_h(e^{jωh}) ≈ P(jω) (1 - e^{-jωh}) / (jωh)``, exact when ``P``
has no response above ``π/h``; points above ``π/h`` are dropped.

Stability: the Nyquist criterion
--------------------------------
``Z = N + P``: ``N`` is the number of clockwise encirclements of -1 by ``L`` over the full
contour, ``P`` the number of unstable open-loop poles (``unstable_plant_poles``, given by the
user, plus the controller's, from its model), and ``Z`` the number of unstable closed-loop
poles; stability needs ``Z = 0``.  The contour's image is closed as follows:

* the negative frequencies mirror the measured half (``L(-jω) = conj L(jω)``);
* below the measured range, ``L = C_y(jω) P(jω_min) (ω_min/ω)^k_p`` with ``k_p =
  plant_integrators`` (the plant taken flat, or as ``k_p`` integrators, below the data);
* the indentation around the ``k = k_c + k_p`` poles of ``L`` at ``s = 0`` (``z = 1``) is an
  arc at infinity turning clockwise by ``k·180°``, with ``k_c`` read off the controller's
  model;
* above the measured range ``L`` is taken to decay to 0 (a warning says so when
  ``|L(ω_max)| >`` :data:`TAIL_WARN`).

The winding number about ``q = -1/ρ`` is summed exactly over the polygon of sampled points
(the angle each chord subtends at ``q``), so the same polygon gives the stable intervals of
the plant-gain factor ``ρ = b/b0``: between consecutive phase-crossover factors ``Z(ρ)`` is
constant and is counted at one probe.  Poles of the plant on the imaginary axis (an undamped
resonance) are indented to the right, i.e. counted as stable, the limit of vanishing damping.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from scipy.interpolate import Akima1DInterpolator
from scipy.optimize import brentq, minimize_scalar

from analysis._results import (
    GainCrossover,
    Margins,
    NyquistCount,
    delay_margin,
    gain_margin,
    headline,
    sign_changes,
    wrap_pi,
)
from analysis._scaling import NormalizedSISO, natural_frequencies
from analysis.loops import _controller_channels
from analysis.reliability import (
    MAX_FRD_POINTS,
    RESPONSE_RTOL,
    SOLVE_CHUNK_BYTES,
    MeasuredRangeWarning,
    NumericallyUnreliableError,
    warn_unreliable,
)

__all__ = [
    "FRD_CHANNELS",
    "SUBSAMPLES",
    "TAIL_WARN",
    "UNRESOLVED_PHASE_DEG",
    "FRDLoops",
    "frd_loops",
    "frd_margins",
]

#: search points per measured interval (the interpolant is sampled this finely)
SUBSAMPLES = 8
#: a plant phase step larger than this (degrees) between two points is "not resolved"
UNRESOLVED_PHASE_DEG = 120.0
#: ``|L|`` at the highest measured frequency above which the closure is flagged
TAIL_WARN = 0.5
#: channels a measured loop can evaluate
FRD_CHANNELS = ("L", "S", "T", "CS", "PS", "ry", "ru")
#: points per decade of the analytic extension below the measured range
_EXT_PER_DECADE = 20
#: the extension goes down until ``|L|`` exceeds this (a pole at 0 dominates there)
_EXT_GAIN = 1e9


def _check_count(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an int >= 0, got {value!r}")
    if value < 0:
        raise ValueError(f"{name} must be an int >= 0, got {value}")
    return int(value)


@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class FRDLoops:
    """A feedback loop around a measured plant (see the module docstring).

    Build it with :func:`frd_loops`; pass it to :func:`analysis.margins` or
    :func:`frd_margins`.

    Attributes
    ----------
    dt : float
        0 for a continuous controller, else its sample time (s).
    frequency_scale : float
        Geometric mean of the measured range (rad/s), the normalization of the controller.
    extra_delay : int
        Samples of computation delay at the controller output (applied as ``e^{-jωh m}``).
    plant_gain : float
        Factor applied to the plant (``b/b0`` mismatch studies), 1 nominally.
    unstable_plant_poles : int
        Unstable plant poles, as given.
    plant_integrators : int
        Plant poles at ``s = 0`` (``z = 1``), as given.
    controller_integrators : int
        Net poles of the controller's ``y -> u`` channel at ``s = 0`` (``z = 1``).
    controller_unstable_poles : int
        Unstable poles of that channel.
    controller : control.StateSpace or control.TransferFunction
        The controller as given.
    plant : control.FrequencyResponseData
        The measured plant as given.
    omega : ndarray
        The measured frequencies used (rad/s, increasing).
    plant_response : ndarray of complex
        The plant at ``omega`` as used: zero-order-hold equivalent for a discrete loop,
        times ``plant_gain``.
    notes : tuple of str
        Cautions found while building (dropped points, unresolved steps).
    """

    dt: float
    frequency_scale: float
    extra_delay: int
    plant_gain: float
    unstable_plant_poles: int
    plant_integrators: int
    controller_integrators: int
    controller_unstable_poles: int
    controller: object = field(repr=False)
    plant: object = field(repr=False)
    omega: np.ndarray = field(repr=False)
    plant_response: np.ndarray = field(repr=False)
    notes: tuple = ()
    _cy: object = field(repr=False, default=None)
    _cr: object = field(repr=False, default=None)
    _phase: np.ndarray = field(repr=False, default=None)
    _unresolved: tuple = field(repr=False, default=())
    _discrete_frd: bool = field(repr=False, default=False)

    # --- basic properties ---------------------------------------------------------------
    @property
    def discrete(self) -> bool:
        """True for a sampled-data (discrete-time) loop."""
        return self.dt > 0

    @property
    def nyquist_rad_s(self) -> float:
        """Nyquist frequency ``π/dt`` (rad/s); ``inf`` for continuous time."""
        return math.pi / self.dt if self.dt > 0 else math.inf

    @property
    def frequency_range_rad_s(self) -> tuple:
        """``(lowest, highest)`` measured frequency used (rad/s)."""
        return float(self.omega[0]), float(self.omega[-1])

    @property
    def frequency_points(self) -> int:
        """Number of measured points used."""
        return int(self.omega.size)

    def frequency_grid(self, points_per_decade: int | None = None) -> np.ndarray:
        """The measured frequencies (rad/s), for plots.

        Parameters
        ----------
        points_per_decade : int, optional
            Accepted for symmetry with :meth:`analysis.loops.Loops.frequency_grid` and
            ignored: a measured loop is shown on its measured points.

        Returns
        -------
        ndarray
            A copy of ``omega``.
        """
        return self.omega.copy()

    # --- evaluation ---------------------------------------------------------------------
    def controller_response(self, w) -> np.ndarray:
        """``C_y`` (minus the controller's ``y -> u`` channel, delay included) at ``w``.

        Parameters
        ----------
        w : array_like
            Frequencies (rad/s, >= 0).

        Returns
        -------
        ndarray of complex
        """
        w = np.atleast_1d(np.asarray(w, dtype=float))
        c = self._cy(w)
        if self.extra_delay:
            c = c * np.exp(-1j * w * self.dt * self.extra_delay)
        return c

    def reference_response(self, w) -> np.ndarray:
        """``C_r`` (the controller's ``r -> u`` channel, delay included) at ``w``.

        Parameters
        ----------
        w : array_like
            Frequencies (rad/s, >= 0).

        Returns
        -------
        ndarray of complex
        """
        w = np.atleast_1d(np.asarray(w, dtype=float))
        c = self._cr(w)
        if self.extra_delay:
            c = c * np.exp(-1j * w * self.dt * self.extra_delay)
        return c

    @functools.cached_property
    def _interp(self):
        u = np.log(self.omega)
        return (Akima1DInterpolator(u, np.log(np.abs(self.plant_response)), method="makima"),
                Akima1DInterpolator(u, self._phase, method="makima"))

    def _plant_u(self, u) -> np.ndarray:
        """The plant at ``u = log ω``: interpolated in range, extended below it."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        u0, un = math.log(self.omega[0]), math.log(self.omega[-1])
        if np.any(u > un + 1e-12):
            raise ValueError("plant response requested above the measured range")
        lm, ph = self._interp
        inside = np.clip(u, u0, un)
        logmag = lm(inside)
        phase = ph(inside)
        below = u < u0
        if np.any(below):
            # flat below the data, or k_p integrators: |P| grows by 10^k_p per decade
            logmag = np.where(below, math.log(abs(self.plant_response[0]))
                              + self.plant_integrators * (u0 - u), logmag)
            phase = np.where(below, self._phase[0], phase)
        return np.exp(logmag + 1j * phase)

    def _loop_u(self, u) -> np.ndarray:
        u = np.atleast_1d(np.asarray(u, dtype=float))
        return self.controller_response(np.exp(u)) * self._plant_u(u)

    def frequency_response(self, name: str, w) -> np.ndarray:
        """Channel ``name`` at ``w``, interpolated between (and exact at) measured points.

        Parameters
        ----------
        name : str
            One of ``FRD_CHANNELS`` (as for :class:`analysis.loops.Loops`).
        w : array_like
            Frequencies (rad/s) within the measured range.

        Returns
        -------
        ndarray of complex

        Raises
        ------
        ValueError
            Unknown channel, or a frequency outside the measured range.
        """
        if name not in FRD_CHANNELS:
            raise ValueError(f"channel must be one of {FRD_CHANNELS}, got {name!r}")
        w = np.atleast_1d(np.asarray(w, dtype=float))
        lo, hi = self.frequency_range_rad_s
        if np.any(w < lo * (1 - 1e-12)) or np.any(w > hi * (1 + 1e-12)):
            raise ValueError(f"w must lie in the measured range [{lo:.6g}, {hi:.6g}] rad/s")
        u = np.log(np.clip(w, lo, hi))
        return _channel(name, self.controller_response(w), self._plant_u(u),
                        self.reference_response(w) if name in ("ry", "ru") else None)

    def with_plant_gain(self, rho: float) -> FRDLoops:
        """The same loop with the measured plant multiplied by ``rho``.

        Parameters
        ----------
        rho : float
            Factor relative to the plant originally given (not cumulative), finite and > 0.

        Returns
        -------
        FRDLoops

        Raises
        ------
        ValueError
            ``rho`` is not finite and > 0.
        """
        rho = float(rho)
        if not np.isfinite(rho) or rho <= 0:
            raise ValueError(f"plant gain factor rho must be finite and > 0, got {rho}")
        return dataclasses.replace(self, plant_gain=rho,
                                   plant_response=self.plant_response * (rho / self.plant_gain))

    # --- the Nyquist criterion ----------------------------------------------------------
    @functools.cached_property
    def _contour(self):
        return _Contour(self)

    def nyquist(self, rho: float = 1.0) -> NyquistCount:
        """The Nyquist count ``Z = N + P`` of the loop with the plant scaled by ``rho``.

        Parameters
        ----------
        rho : float, optional
            Plant-gain factor relative to this loop's plant (default 1).

        Returns
        -------
        NyquistCount

        Raises
        ------
        NumericallyUnreliableError
            ``-1/rho`` lies on the loop's curve (the winding number is not an integer).
        """
        N = self._contour.encirclements(np.array([-1.0 / float(rho)]))[0]
        P = self.unstable_plant_poles + self.controller_unstable_poles
        return NyquistCount(encirclements=int(N), plant_unstable_poles=self.unstable_plant_poles,
                            controller_unstable_poles=self.controller_unstable_poles,
                            closed_loop_unstable_poles=int(N + P))


def _channel(name, C, P, Cr=None):
    L = C * P
    S = 1.0 / (1.0 + L)
    return {"L": L, "S": S, "T": L * S, "CS": C * S, "PS": P * S,
            "ry": None if Cr is None else P * Cr * S,
            "ru": None if Cr is None else Cr * S}[name]


class _Contour:
    """The sampled image of the positive half of the Nyquist contour, with its arcs."""

    def __init__(self, lp: FRDLoops):
        self.lp = lp
        u_meas = np.log(lp.omega)
        k = lp.controller_integrators + lp.plant_integrators
        self.k = k
        # analytic extension below the measured range
        u_ext = _extension(lp, k)
        # measured intervals, subsampled (an unresolved pole step becomes an arc)
        arcs_at = {i for i, kind in lp._unresolved if kind == "pole"}
        parts, kinds = [u_ext], [np.full(u_ext.size, 0)]
        arc_index = []
        for i in range(u_meas.size - 1):
            if i in arcs_at:
                seg = u_meas[i : i + 1]
            else:
                seg = u_meas[i] + (u_meas[i + 1] - u_meas[i]) * np.arange(SUBSAMPLES) / SUBSAMPLES
            parts.append(seg)
            kinds.append(np.full(seg.size, 1))
        parts.append(u_meas[-1:])
        kinds.append(np.array([1]))
        self.u = np.concatenate(parts)
        self.kind = np.concatenate(kinds)  # 0 extension, 1 measured
        self.L = lp._loop_u(self.u)
        # indices of arcs at infinity: between point j and j + 1
        pos = {float(u_meas[i]): i for i in arcs_at}
        for j, uu in enumerate(self.u[:-1]):
            i = pos.get(float(uu))
            if i is not None and self.kind[j] == 1:
                # the phase of L changes by the unwrapped plant step plus the controller's
                dphi = (lp._phase[i + 1] - lp._phase[i]) + wrap_pi(
                    float(np.angle(self.L[j + 1] / self.L[j])) - (lp._phase[i + 1]
                                                                  - lp._phase[i]))
                arc_index.append((j, dphi))
        self.arcs = arc_index
        # closure above the measured range: to the real end value
        end = 0.0
        if lp.discrete and lp.omega[-1] >= math.pi / lp.dt * (1 - 1e-9) and lp._discrete_frd:
            end = float(self.L[-1].real)
        self.pts = np.concatenate([self.L, [end + 0j]])
        # the indentation at s = 0 (z = 1): an arc at infinity of k half-turns, clockwise
        if k >= 1:
            raw = 2.0 * float(np.angle(self.pts[0]))
            target = -k * math.pi
            self.indent = raw + 2 * math.pi * round((target - raw) / (2 * math.pi))
            self.indent_mismatch = abs(self.indent - target)
        else:
            self.indent = None
            self.indent_mismatch = 0.0

    def winding(self, q) -> np.ndarray:
        """Counterclockwise winding numbers of the closed image about real points ``q``."""
        q = np.atleast_1d(np.asarray(q, dtype=float)).ravel()
        # bounded memory: (points of q) x (segments) angles per chunk
        chunk = max(1, int(SOLVE_CHUNK_BYTES // (16 * self.pts.size)))
        return np.concatenate([self._winding(q[i : i + chunk])
                               for i in range(0, q.size, chunk)])

    def _winding(self, q) -> np.ndarray:
        q = q[:, None]
        a, b = self.pts[:-1][None, :], self.pts[1:][None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            ang = np.angle((b - q) / (a - q))
        for j, sweep in self.arcs:
            ang[:, j] = sweep + np.vectorize(wrap_pi)(ang[:, j] - sweep)
        total = 2.0 * np.sum(ang, axis=1)
        p0 = self.pts[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            chord = np.angle((p0 - q[:, 0]) / (np.conj(p0) - q[:, 0]))
        if self.indent is not None:
            chord = self.indent + np.vectorize(wrap_pi)(chord - self.indent)
        return (total + chord) / (2 * math.pi)

    def encirclements(self, q) -> np.ndarray:
        """Clockwise encirclements ``N`` about real points ``q`` (integers)."""
        w = self.winding(q)
        if not np.all(np.isfinite(w)) or np.any(np.abs(w - np.round(w)) > 1e-3):
            raise NumericallyUnreliableError(
                "the Nyquist winding number is not an integer: the loop's curve passes "
                f"through (or too close to) the point(s) {np.asarray(q).ravel()}")
        return -np.round(w).astype(int)


def _extension(lp: FRDLoops, k: int) -> np.ndarray:
    """log-frequencies below the measured range, down to where a pole at 0 dominates."""
    u0 = math.log(lp.omega[0])
    roots = np.concatenate([lp._cy.poles(), lp._cy.zeros()])
    mag, _ = natural_frequencies(roots, lp.dt)
    if lp.dt == 0:
        mag = mag * lp._cy.scale
    else:
        mag = mag / lp.dt
    lowest = float(mag.min()) if mag.size else lp.omega[0]
    top = min(u0, math.log(lowest) - math.log(100.0))
    # at least two decades below both the data and the controller's slowest root
    u_lo = min(top, u0 - math.log(100.0))
    if k >= 1:
        for _ in range(40):  # each step one decade; |L| grows by 10^k per decade
            if abs(lp._loop_u(np.array([u_lo]))[0]) >= _EXT_GAIN:
                break
            u_lo -= math.log(10.0)
    count = math.ceil((u0 - u_lo) / math.log(10.0) * _EXT_PER_DECADE)
    return np.linspace(u_lo, u0, count + 1)[:-1]


# --------------------------------------------------------------------------------------
def frd_loops(controller, plant_frd, *, unstable_plant_poles: int = 0,
              plant_integrators: int = 0, extra_delay: int = 0) -> FRDLoops:
    """Build the loop of a controller ``(r, y) -> u`` around a measured plant.

    Parameters
    ----------
    controller : control.StateSpace or control.TransferFunction
        Two inputs ``(r, y)`` (by label, else by position), one output; continuous or
        discrete (``dt = h``).
    plant_frd : control.FrequencyResponseData
        SISO measured response ``u -> y``: at least 4 distinct positive frequencies (at
        most :data:`analysis.reliability.MAX_FRD_POINTS`), finite and non-zero.
        Continuous, or discrete with ``dt = h`` of a discrete controller.
    unstable_plant_poles : int, optional
        Plant poles in the open right half-plane (outside the unit circle), ``P`` of the
        Nyquist criterion; default 0.
    plant_integrators : int, optional
        Plant poles at ``s = 0`` (``z = 1``), closed analytically below the measured range
        like the controller's; default 0.
    extra_delay : int, optional
        Samples of computation delay (discrete controllers only; applied analytically,
        no states).  Default 0.

    Returns
    -------
    FRDLoops

    Raises
    ------
    TypeError
        ``plant_frd`` is not a ``FrequencyResponseData``, the controller is not an LTI
        system, or a count is not an int.
    ValueError
        A count is negative; the FRD is not SISO, has too few or too many points, repeated,
        non-positive or non-finite frequencies, zero or non-finite values, or a sample
        time that does not match the controller; ``extra_delay`` with a continuous
        controller; the controller has poles on the imaginary axis other than at
        ``s = 0`` (``z = 1``).
    """
    import control

    unstable_plant_poles = _check_count(unstable_plant_poles, "unstable_plant_poles")
    plant_integrators = _check_count(plant_integrators, "plant_integrators")
    extra_delay = _check_count(extra_delay, "extra_delay")
    if not isinstance(plant_frd, control.FrequencyResponseData):
        raise TypeError("plant_frd must be a control.FrequencyResponseData, got "
                        f"{type(plant_frd).__name__}")
    if plant_frd.ninputs != 1 or plant_frd.noutputs != 1:
        raise ValueError(f"plant_frd must be SISO, got {plant_frd.noutputs} outputs x "
                         f"{plant_frd.ninputs} inputs")
    Ac, Br, By, Cc, Dr, Dy, cdt = _controller_channels(controller)
    if extra_delay and cdt == 0:
        raise ValueError("extra_delay is in samples and needs a discrete controller (dt = h > "
                         "0); got a continuous controller")
    w = np.asarray(plant_frd.omega, dtype=float).ravel()
    P = np.asarray(plant_frd.frdata, dtype=complex).reshape(-1)
    if w.size > MAX_FRD_POINTS:
        raise ValueError(f"plant_frd must have at most {MAX_FRD_POINTS} points, got {w.size}")
    pdt = plant_frd.dt
    pdt = 0.0 if pdt in (None, False, 0) else (math.nan if pdt is True else float(pdt))
    if not (np.all(np.isfinite(w)) and np.all(w > 0)):
        raise ValueError("plant_frd frequencies must be finite and > 0 rad/s")
    order = np.argsort(w)
    w, P = w[order], P[order]
    if np.any(np.diff(np.log(w)) <= 0):
        raise ValueError("plant_frd frequencies must be distinct (to more than round-off)")
    if not np.all(np.isfinite(P)) or np.any(P == 0):
        raise ValueError("plant_frd values must be finite and non-zero")
    notes = []
    discrete_frd = False
    if cdt == 0:
        if pdt != 0:
            raise ValueError("a continuous controller needs a continuous plant_frd (dt = 0)")
    else:
        if pdt != 0:
            if not (np.isfinite(pdt) and np.isclose(pdt, cdt, rtol=1e-12, atol=0)):
                raise ValueError(f"plant_frd dt = {plant_frd.dt} differs from the controller "
                                 f"dt = {cdt}")
            discrete_frd = True
            if np.any(w > math.pi / cdt * (1 + 1e-12)):
                raise ValueError("a discrete plant_frd must not exceed the Nyquist frequency "
                                 f"pi/h = {math.pi / cdt:.6g} rad/s")
        else:
            keep = w <= math.pi / cdt
            if not np.all(keep):
                notes.append(f"{int(np.sum(~keep))} measured points above the Nyquist "
                             f"frequency pi/h = {math.pi / cdt:.4g} rad/s were dropped")
                w, P = w[keep], P[keep]
            wh = w * cdt
            # first term of the aliasing sum of the zero-order-hold equivalent
            P = P * (1.0 - np.exp(-1j * wh)) / (1j * wh)
    if w.size < 4:
        raise ValueError(f"plant_frd needs at least 4 points (within the loop's frequency "
                         f"range), got {w.size}")
    scale = float(np.exp(np.mean(np.log([w[0], w[-1]]))))
    cy = NormalizedSISO(Ac, By, -Cc, -Dy, cdt, scale)
    cr = NormalizedSISO(Ac, Br, Cc, Dr, cdt, scale)
    k_c = _integrators(cy, w[0])
    n_unstable = _unstable_poles(cy)
    phase, unresolved = _unwrap(P)
    for i, kind in unresolved:
        step = math.degrees(phase[i + 1] - phase[i])
        what = ("a lightly damped pole pair (the phase falls along an arc at infinity)"
                if kind == "pole" else "a lightly damped zero pair" if kind == "zero"
                else "the shorter phase step")
        notes.append(f"the grid does not resolve the plant between {w[i]:.4g} and "
                     f"{w[i + 1]:.4g} rad/s (phase step {step:+.0f} deg): assumed {what}")
    lp = FRDLoops(
        dt=float(cdt), frequency_scale=scale, extra_delay=extra_delay, plant_gain=1.0,
        unstable_plant_poles=unstable_plant_poles, plant_integrators=plant_integrators,
        controller_integrators=k_c, controller_unstable_poles=n_unstable,
        controller=controller, plant=plant_frd, omega=w, plant_response=P,
        notes=tuple(notes), _cy=cy, _cr=cr, _phase=phase, _unresolved=tuple(unresolved),
        _discrete_frd=discrete_frd)
    return lp


def _unwrap(P):
    """Unwrapped phase of measured points and the unresolved intervals ``(i, kind)``."""
    ph = np.angle(P)
    d = np.array([wrap_pi(float(v)) for v in np.diff(ph)])
    logm = np.log(np.abs(P))
    big = math.radians(UNRESOLVED_PHASE_DEG)
    unresolved = []
    n = P.size
    for i in np.nonzero(np.abs(d) > big)[0]:
        inner = logm[i] + logm[i + 1]
        outer = logm[max(i - 1, 0)] + logm[min(i + 2, n - 1)]
        if inner > outer:  # a magnitude peak: a pole pair, the phase falls
            kind = "pole"
            if d[i] > 0:
                d[i] -= 2 * math.pi
        elif inner < outer:  # a notch: a zero pair, the phase rises
            kind = "zero"
            if d[i] < 0:
                d[i] += 2 * math.pi
        else:
            kind = "step"
        unresolved.append((int(i), kind))
    return np.concatenate([[ph[0]], ph[0] + np.cumsum(d)]), unresolved


def _integrators(cy: NormalizedSISO, w_low: float) -> int:
    """Net number of poles at s = 0 (z = 1) of the controller channel, from its slope."""
    mag, _ = natural_frequencies(np.concatenate([cy.poles(), cy.zeros()]), cy.dt)
    lowest = float(mag.min()) if mag.size else 1.0
    x = min(lowest, float(cy.to_x(w_low))) * 1e-4
    v = np.abs(cy.eval_x(np.array([x, x / 10.0])))
    if not np.all(np.isfinite(v)) or np.any(v == 0):
        raise ValueError("the controller's y -> u channel has no finite low-frequency "
                         "asymptote (check the controller)")
    slope = math.log10(v[1] / v[0])
    k = round(slope)
    if abs(slope - k) > 0.05:  # pragma: no cover - a root far below every other one
        raise ValueError("the controller's low-frequency slope is not a whole number of "
                         "integrators")
    return k


def _unstable_poles(cy: NormalizedSISO) -> int:
    """Controllable and observable poles of the channel outside the stability region."""
    n = cy.n
    if n == 0:
        return 0
    lam = cy.poles()
    scale = max(1.0, float(np.max(np.abs(lam))))
    count = 0
    for v in lam:
        if cy.dt > 0:
            outside, on = abs(v) > 1 + 1e-10, abs(abs(v) - 1) <= 1e-10
            at_one = abs(v - 1) <= 1e-7
        else:
            outside, on = v.real > 1e-9 * scale, abs(v.real) <= 1e-9 * scale
            at_one = abs(v) <= 1e-7 * scale
        if not (outside or on) or at_one:
            continue
        M = v * np.eye(n) - cy.A
        ctrb = scipy.linalg.svdvals(np.hstack([M, cy.B]))[-1]
        obsv = scipy.linalg.svdvals(np.vstack([M, cy.C]))[-1]
        tol = 1e-9 * max(1.0, np.linalg.norm(cy.A), np.linalg.norm(cy.B), np.linalg.norm(cy.C))
        if ctrb <= tol or obsv <= tol:
            continue  # not a pole of the channel
        if on:
            where = f"z = {v:.6g}" if cy.dt > 0 else f"s = {cy.to_rad_s(1.0) * v:.6g} rad/s"
            raise ValueError("the controller's y -> u channel has a pole on the stability "
                             f"boundary at {where}; the Nyquist closure handles poles at "
                             "s = 0 (z = 1) only")
        count += 1
    return count


# --------------------------------------------------------------------------------------
def frd_margins(lp: FRDLoops) -> Margins:
    """Every margin of a loop around a measured plant (the fields of the model path).

    Parameters
    ----------
    lp : FRDLoops
        From :func:`frd_loops`.

    Returns
    -------
    Margins
        ``source = "measured"``, stability from the Nyquist criterion (``nyquist``), the
        measured range and point count, and ``range_warnings`` (each also emitted as a
        :class:`~analysis.reliability.MeasuredRangeWarning`).

    Raises
    ------
    TypeError
        ``lp`` is not an :class:`FRDLoops`.
    NumericallyUnreliableError
        The loop's curve passes through -1 (stability undefined).
    """
    if not isinstance(lp, FRDLoops):
        raise TypeError(f"frd_margins() needs an FRDLoops object, got {type(lp).__name__}")
    ct = lp._contour
    warn = list(lp.notes)
    notes = []
    u, Lp, kind = ct.u, ct.L, ct.kind
    lo_w, hi_w = lp.frequency_range_rad_s
    u_lo, u_hi = float(u[0]), math.log(hi_w)
    arc_at = {j for j, _ in ct.arcs}

    def in_range(uu):
        return uu >= math.log(lo_w) - 1e-12

    # controller evaluation error (dual realization), the only computed part
    cerr = _controller_error(lp, np.exp(u))
    if cerr > RESPONSE_RTOL:
        notes.append(f"the controller response is uncertain by up to {cerr:.2g} (relative)")
    off = wrap_pi(float(lp._phase[0]) + lp.plant_integrators * math.pi / 2)
    off = min(abs(off), math.pi - abs(off))  # distance to a real (positive or negative) gain
    if off > math.radians(20):
        warn.append(f"the plant's phase at the lowest measured frequency {lo_w:.4g} rad/s is "
                    f"{math.degrees(lp._phase[0]):.0f} deg, not that of a low-frequency "
                    f"asymptote with {lp.plant_integrators} integrator(s): the Nyquist count "
                    "extends the plant below the data as if it were")
    if ct.indent_mismatch > math.radians(30):
        warn.append(f"the phase of L at {math.exp(u_lo):.4g} rad/s is "
                    f"{math.degrees(np.angle(Lp[0])):.0f} deg, not that of "
                    f"{ct.k} integrator(s): the plant below the measured range is not "
                    "flat (check plant_integrators)")

    def f_mag(uu):
        return float(np.log(np.abs(lp._loop_u(np.array([uu]))[0])))

    def f_sin(uu):
        v = lp._loop_u(np.array([uu]))[0]
        return float(v.imag / abs(v))

    # --- gain crossovers ----------------------------------------------------------------
    logmag = np.log(np.abs(Lp))
    crossings = []
    for j in sign_changes(logmag):
        ur = u[j] if logmag[j] == 0 else brentq(f_mag, u[j], u[j + 1], xtol=1e-14, rtol=1e-15)
        wr = math.exp(ur)
        pm = math.degrees(wrap_pi(float(np.angle(lp._loop_u(np.array([ur]))[0])) + math.pi))
        crossings.append(GainCrossover(rad_s=wr, phase_margin_deg=pm))
        if not in_range(ur):
            warn.append(f"gain crossover at {wr:.4g} rad/s lies below the measured range "
                        "(from the controller model and the extrapolated plant)")
        elif j in arc_at:
            warn.append(f"gain crossover at {wr:.4g} rad/s lies in an unresolved stretch")
    if abs(Lp[-1]) >= 1.0:
        warn.append(f"|L| = {abs(Lp[-1]):.3g} at the highest measured frequency "
                    f"{hi_w:.4g} rad/s: gain crossovers above it are not measured")
    top = headline(crossings)
    pm_deg, wgc = (None, None) if top is None else (top.phase_margin_deg, top.rad_s)

    # --- phase crossovers -> gain margins ----------------------------------------------
    sinphi = Lp.imag / np.abs(Lp)
    gms_raw = []
    for j in sign_changes(sinphi):
        if j in arc_at or not (Lp.real[j] < 0 and Lp.real[j + 1] < 0):
            continue
        ur = u[j] if sinphi[j] == 0 else brentq(f_sin, u[j], u[j + 1], xtol=1e-14, rtol=1e-15)
        v = lp._loop_u(np.array([ur]))[0]
        if not (v.real < 0 and abs(v.imag) <= 1e-6 * abs(v)):
            continue
        gms_raw.append((math.exp(ur), abs(v)))
        if not in_range(ur):
            warn.append(f"phase crossover at {math.exp(ur):.4g} rad/s lies below the measured "
                        "range (from the controller model and the extrapolated plant)")
    if lp.discrete and lp._discrete_frd and hi_w >= math.pi / lp.dt * (1 - 1e-9):
        v = Lp[-1]  # L(-1) is real: a phase crossover at the Nyquist frequency
        if v.real < 0 and abs(v) > 1e-8 * abs(Lp[-2]):
            gms_raw.append((math.pi / lp.dt, abs(v)))
    gms = tuple(gain_margin(w, mag) for w, mag in sorted(gms_raw))

    # --- Nyquist: stability and the plant-gain intervals --------------------------------
    try:
        ny = lp.nyquist()
    except NumericallyUnreliableError as exc:
        ny = None
        notes.append(str(exc))
    closes = lp.discrete and lp._discrete_frd and hi_w >= math.pi / lp.dt * (1 - 1e-9)
    if ny is not None and ny.closed_loop_unstable_poles < 0:
        notes.append(f"Z = N + P = {ny.closed_loop_unstable_poles} < 0: the given "
                     "unstable_plant_poles or plant_integrators are inconsistent with the "
                     "curve, or the data do not reach the plant's low-frequency asymptote")
        stable = None
    elif not closes and abs(Lp[-1]) >= 1.0:
        notes.append(f"the measured range ends before the loop gain falls below 1 (|L| = "
                     f"{abs(Lp[-1]):.3g} at {hi_w:.4g} rad/s): the Nyquist count needs the "
                     "response beyond it, so stability is not decided")
        stable = None
    else:
        stable = None if ny is None else ny.closed_loop_unstable_poles == 0
    valid_hi = 1.0 / abs(Lp[-1])  # factors above it reach -1 beyond the measured range
    intervals, nominal = _frd_intervals(lp, [g.factor for g in gms], stable, notes)
    if nominal is not None and nominal[1] > valid_hi:
        warn.append(f"the stable b/b0 interval reaches beyond 1/|L(w_max)| = {valid_hi:.4g}: "
                    "larger plant gains are not covered by the measured range")
    dm = delay_margin(crossings, stable)

    # --- peaks --------------------------------------------------------------------------
    C = lp.controller_response(np.exp(u))
    P = lp._plant_u(u)

    def peak(name, label):
        vals = np.abs(_channel(name, C, P))
        j = int(np.argmax(vals))
        best_u, best = float(u[j]), float(vals[j])
        if 0 < j < u.size - 1:
            res = minimize_scalar(
                lambda uu: -abs(_channel(name, lp.controller_response(np.exp([uu])),
                                         lp._plant_u([uu]))[0]),
                bounds=(u[j - 1], min(u[j + 1], u_hi)), method="bounded",
                options={"xatol": 1e-12})
            if -res.fun > best:
                best, best_u = float(-res.fun), float(res.x)
        wp = math.exp(best_u)
        if not in_range(best_u):
            warn.append(f"peak of {label} at {wp:.4g} rad/s lies below the measured range")
        elif j >= u.size - 1 or best_u >= u_hi - 1e-9 or j <= int(np.argmax(kind == 1)):
            warn.append(f"peak of {label} at {wp:.4g} rad/s lies at the edge of the measured "
                        "range: the supremum may lie outside it")
        return best, wp

    ms, ms_w = peak("S", "|S|")
    mt, mt_w = peak("T", "|T|")
    cs, cs_w = peak("CS", "|C S|")
    ps, ps_w = peak("PS", "|P S|")
    cs_hf = float(abs(C[-1] / (1.0 + Lp[-1])))
    if not closes and abs(Lp[-1]) > TAIL_WARN:
        warn.append(f"|L| = {abs(Lp[-1]):.3g} at the highest measured frequency: the Nyquist "
                    "count assumes |L| decays to 0 beyond it")

    warn = list(dict.fromkeys(warn))  # each caution once, in order
    for text in warn:
        warnings.warn(text, MeasuredRangeWarning, stacklevel=2)
    warn_unreliable(notes)
    return Margins(
        closed_loop_stable=stable,
        closed_loop_poles=np.zeros(0, dtype=complex),
        dt=lp.dt,
        phase_margin_deg=pm_deg,
        crossover_rad_s=wgc,
        gain_crossovers=tuple(crossings),
        gain_margins=gms,
        delay_margin_s=dm,
        ms=ms, ms_rad_s=ms_w, mt=mt, mt_rad_s=mt_w,
        noise_gain_peak=cs, noise_gain_peak_rad_s=cs_w,
        noise_gain_hf=cs_hf, noise_gain_rolloff_db_dec=None, noise_gain_hf_coeff=None,
        ps_peak=ps, ps_peak_rad_s=ps_w,
        b_ratio_stable=nominal,
        b_ratio_stable_intervals=intervals,
        frequency_scale=lp.frequency_scale,
        loops=lp,
        reliable=not notes,
        reliability_notes=tuple(notes),
        stability_method="Nyquist criterion",
        stability_uncertainty=None,
        nyquist=ny,
        source="measured",
        frequency_range_rad_s=lp.frequency_range_rad_s,
        frequency_points=lp.frequency_points,
        range_warnings=tuple(warn),
        response_error=float(cerr),
    )


def _controller_error(lp: FRDLoops, w) -> float:
    a = lp._cy(w)
    b = lp._cy.transposed()(w)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return math.inf
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(a), 1e-300)))


def _frd_intervals(lp: FRDLoops, factors, stable, notes):
    """Stable plant-gain intervals from Z(ρ) = N(-1/ρ) + P, and the one containing 1."""
    cands = sorted({float(f) for f in factors if np.isfinite(f) and f > 0})
    edges = [0.0, *cands, math.inf]
    probes = []
    for lo, hi in itertools.pairwise(edges):
        if lo == 0.0 and hi == math.inf:
            probes.append(1.0)
        elif lo == 0.0:
            probes.append(hi / 2.0)
        elif hi == math.inf:
            probes.append(lo * 2.0)
        else:
            probes.append(math.sqrt(lo * hi))
    P = lp.unstable_plant_poles + lp.controller_unstable_poles
    try:
        N = lp._contour.encirclements(-1.0 / np.array(probes))
    except NumericallyUnreliableError as exc:
        notes.append(f"the stable plant-gain intervals are unknown: {exc}")
        return (), None
    intervals = []
    for (lo, hi), n in zip(itertools.pairwise(edges), N):
        if n + P == 0:
            if intervals and intervals[-1][1] == lo:
                intervals[-1] = (intervals[-1][0], hi)
            else:
                intervals.append((lo, hi))
    nominal = None
    if stable:
        for lo, hi in intervals:
            if lo < 1.0 < hi:
                nominal = (lo, hi)
    return tuple(intervals), nominal
