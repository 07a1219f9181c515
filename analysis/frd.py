"""Margins of a loop whose plant is known only as a measured frequency response (FRD).

The controller ``(r, y) -> u`` is a python-control LTI system (an LADRC design's
``controller_ss()``), evaluated exactly at any frequency; the plant is a
``control.FrequencyResponseData`` measured on a grid.  The loop ``L = C_y P`` is then known
exactly at the measured points and, between them, within the bound of
:mod:`analysis.resolution`.

Interpolation and its bound
---------------------------
``ln P = ln|P| + j∠P`` (phase unwrapped, ambiguous steps read from the magnitude) is
interpolated linearly in ``ln ω``; ``L`` takes its controller factor exactly.  Each measured
interval is sampled at :data:`SUBSAMPLES` points for the searches, and crossings and peaks
are refined on the interpolant.  On every interval the true ``ln P`` lies within ``δ_i`` of
the chord (:class:`analysis.resolution.Resolution`), so the true ``L`` lies in a tube of
radius ``δ_i`` around the interpolated curve in ``(ln|L|, ∠L)``; on a *flagged* interval
(the grid does not resolve the plant) it lies in a box: the phase between the measured
values, the magnitude unbounded above (below) where the interval may hold a peak (notch).
An interval whose plant phase step was read as a pole pair is an arc at infinity turning
clockwise by that step.

Every margin carries what the bound allows: the band where a crossover may lie and its
phase-margin range, the loop-gain range of each gain margin, lower and upper bounds of the
peaks, the bounds of the delay margin and of the stable plant-gain interval; crossings of
the interpolant closer together than the bound allows are one crossing
(:mod:`analysis._search`).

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
the plant-gain factor ``ρ = b/b0``.  **When the data decide it.**  The true curve lies, segment
by segment, in the tube or box above; where ``q`` lies outside every one of them, the straight
homotopy in ``(ln|L|, ∠L)`` between the true and the interpolated curve never passes through
``q`` (each box is convex in those coordinates, and ``q`` is none of its points), so both wind
the same number of times around ``q``.  Where ``q`` lies inside one, the data cannot decide:
``closed_loop_stable`` is None, the interval is named in ``Margins.undecided`` with the point
density it would need, and the ``ρ`` for which it happens form the undecided bands that
separate the stable plant-gain intervals (no interval is narrower than the bound allows).
Between bands ``Z(ρ)`` is constant and is counted at one probe.  Poles of the plant on the
imaginary axis (an undamped resonance) are indented to the right, i.e. counted as stable, the
limit of vanishing damping.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from analysis._results import (
    GainCrossover,
    GainMargin,
    Margins,
    NyquistCount,
    Peak,
    UndecidedInterval,
    delay_margin,
    headline,
    wrap_pi,
)
from analysis._scaling import NormalizedSISO, integrators, natural_frequencies
from analysis._search import (
    Sampled,
    gain_crossings,
    phase_crossings,
    refine_peak,
    sector_distance,
)
from analysis.loops import _controller_channels
from analysis.reliability import (
    MAX_FRD_POINTS,
    MAX_PLANT_INTEGRATORS,
    MAX_STATES,
    MAX_UNSTABLE_PLANT_POLES,
    RESPONSE_RTOL,
    SOLVE_CHUNK_BYTES,
    MeasuredRangeWarning,
    NumericallyUnreliableError,
    warn_unreliable,
)
from analysis.resolution import Resolution, resolution

__all__ = [
    "FRD_CHANNELS",
    "SUBSAMPLES",
    "TAIL_WARN",
    "FRDLoops",
    "frd_loops",
    "frd_margins",
]

#: search points per measured interval (the interpolant is sampled this finely)
SUBSAMPLES = 8
#: ``|L|`` at the highest measured frequency above which the closure is flagged
TAIL_WARN = 0.5
#: channels a measured loop can evaluate
FRD_CHANNELS = ("L", "S", "T", "CS", "PS", "ry", "ru")
#: points per decade of the analytic extension below the measured range
_EXT_PER_DECADE = 20
#: the extension goes down until ``|L|`` exceeds this (a pole at 0 dominates there)
_EXT_GAIN = 1e9


def _check_count(value, name, maximum):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an int in [0, {maximum}], got {value!r}")
    if not 0 <= value <= maximum:
        raise ValueError(f"{name} must be an int in [0, {maximum}], got {value}")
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
    resolution : analysis.resolution.Resolution
        The interpolation bound of ``plant_response`` (independent of ``plant_gain``).
    notes : tuple of str
        Cautions found while building (dropped points, unresolved stretches).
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
    resolution: Resolution = field(repr=False, default=None)
    notes: tuple = ()
    _cy: object = field(repr=False, default=None)
    _cr: object = field(repr=False, default=None)
    _discrete_frd: bool = field(repr=False, default=False)

    # --- basic properties ---------------------------------------------------------------
    @property
    def discrete(self) -> bool:
        """True for a sampled-data (discrete-time) loop."""
        return self.dt > 0

    @property
    def integrators(self) -> int:
        """Net poles of the loop ``L`` at ``s = 0`` (``z = 1``): the controller's and the
        plant's (as declared)."""
        return self.controller_integrators + self.plant_integrators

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
    def _log_plant(self):
        """``(ln ω, ln P)`` of the measured points, phase on the resolution's branches."""
        f = self.resolution.log_response + math.log(self.plant_gain)
        return np.log(self.omega), f

    def _plant_u(self, u) -> np.ndarray:
        """The plant at ``u = ln ω``: interpolated in range (linear in ``ln P``), extended
        below it."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        uu, f = self._log_plant
        if np.any(u > uu[-1] + 1e-12):
            raise ValueError("plant response requested above the measured range")
        inside = np.clip(u, uu[0], uu[-1])
        logmag = np.interp(inside, uu, f.real)
        phase = np.interp(inside, uu, f.imag)
        below = u < uu[0]
        if np.any(below):
            # flat below the data, or k_p integrators: |P| grows by 10^k_p per decade
            logmag = np.where(below, f[0].real + self.plant_integrators * (uu[0] - u), logmag)
            phase = np.where(below, f[0].imag, phase)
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
            ``decided`` is False when ``-1/rho`` lies within the interpolation bound of the
            curve (the counts are then those of the interpolated curve).

        Raises
        ------
        NumericallyUnreliableError
            ``-1/rho`` lies on the interpolated curve (the winding number is not an
            integer).
        """
        rho = float(rho)
        ct = self._contour
        N = ct.encirclements(np.array([-1.0 / rho]))[0]
        P = self.unstable_plant_poles + self.controller_unstable_poles
        return NyquistCount(encirclements=int(N), plant_unstable_poles=self.unstable_plant_poles,
                            controller_unstable_poles=self.controller_unstable_poles,
                            closed_loop_unstable_poles=int(N + P),
                            decided=ct.band_of(rho) is None)


def _channel(name, C, P, Cr=None):
    L = C * P
    S = 1.0 / (1.0 + L)
    return {"L": L, "S": S, "T": L * S, "CS": C * S, "PS": P * S,
            "ry": None if Cr is None else P * Cr * S,
            "ru": None if Cr is None else Cr * S}[name]


@dataclass
class _Band:
    """A band of plant-gain factors ``ρ`` whose count the data cannot decide."""

    lo: float
    hi: float
    clusters: list  # the phase-crossing clusters it comes from
    factors: list  # the interpolant's crossings inside (1/|L| at each)


class _Contour:
    """The sampled image of the positive half of the Nyquist contour, with its bound.

    Points: the analytic extension below the data, every measured interval at
    :data:`SUBSAMPLES` points (an interval read as a pole pair: one arc at infinity), the last
    measured point.  Per segment: a tube radius (resolved intervals), or a box (flagged
    intervals), in ``(ln|L|, ∠L)``; the extension is exact.
    """

    def __init__(self, lp: FRDLoops):
        self.lp = lp
        res = lp.resolution
        u_meas = np.log(lp.omega)
        n = u_meas.size
        k = lp.controller_integrators + lp.plant_integrators
        self.k = k
        u_ext = _extension(lp, k)
        arcs_at = {i for i, kind in enumerate(res.kind) if kind == "pole"}
        parts, owner = [u_ext], [np.full(u_ext.size, -1)]
        for i in range(n - 1):
            if i in arcs_at:
                seg = u_meas[i : i + 1]
            else:
                seg = u_meas[i] + (u_meas[i + 1] - u_meas[i]) * np.arange(SUBSAMPLES) / SUBSAMPLES
            parts.append(seg)
            owner.append(np.full(seg.size, i))
        parts.append(u_meas[-1:])
        owner.append(np.array([n - 1]))
        self.u = np.concatenate(parts)
        self.owner = np.concatenate(owner)  # measured interval of each point (-1 extension)
        self.kind = (self.owner >= 0).astype(int)  # 0 extension, 1 measured
        self.C = lp.controller_response(np.exp(self.u))
        self.P = lp._plant_u(self.u)
        self.L = self.C * self.P
        self.start = {int(i): int(j) for j, i in enumerate(self.owner)
                      if i >= 0 and (j == 0 or self.owner[j - 1] != i)}
        nseg = self.u.size - 1
        # arcs at infinity: the phase of L changes by the plant's step plus the controller's
        steps = np.angle(self.L[1:] / self.L[:-1])
        self.arcs = []
        arc_mask = np.zeros(nseg, dtype=bool)
        f = res.log_response
        for i in sorted(arcs_at):
            j = self.start[i]
            dp = float(f[i + 1].imag - f[i].imag)
            sweep = dp + wrap_pi(float(steps[j]) - dp)
            self.arcs.append((j, sweep))
            steps[j] = sweep
            arc_mask[j] = True
        self.phase = float(np.angle(self.L[0])) + np.concatenate([[0.0], np.cumsum(steps)])
        self._bound_segments(arc_mask)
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
        self.notes = []

    def _bound_segments(self, arc_mask):
        """Tube radii and boxes per segment (see the class docstring)."""
        lp, res = self.lp, self.lp.resolution
        nseg = self.u.size - 1
        lnC = np.log(np.abs(self.C))
        argC = np.unwrap(np.angle(self.C))
        # the controller's own curvature between sample points: the chord's deviation is
        # h^2/8 |(ln C)''| ~ |second difference| / 8, taken twice
        d2 = np.zeros(self.u.size)
        d2[1:-1] = np.abs(np.diff(lnC + 1j * argC, 2))
        slack = 0.25 * np.maximum(d2[:-1], d2[1:])
        seg_owner = self.owner[:-1]
        measured = seg_owner >= 0
        flagged = np.zeros(nseg, dtype=bool)
        flagged[measured] = res.flagged[seg_owner[measured]]
        region = np.zeros(nseg, dtype=bool)
        region[measured] = res.unbounded[seg_owner[measured]]
        radius = np.where(measured, res.bound[np.maximum(seg_owner, 0)], 0.0) + slack
        radius[~measured] = 0.0  # the extension is a model: exact
        a_lo = np.full(nseg, np.nan)
        a_hi, p_lo, p_hi = a_lo.copy(), a_lo.copy(), a_lo.copy()
        f = res.log_response + math.log(lp.plant_gain)
        for i in np.nonzero(res.unbounded)[0]:
            js = self.start[int(i)]
            je = self.start.get(int(i) + 1, self.u.size - 1)
            sl = slice(js, je + 1)
            d = float(res.bound[i]) + float(np.max(slack[js:je]))
            lo_m = -math.inf if res.notch[i] else min(f[i].real, f[i + 1].real) - d
            hi_m = math.inf if res.peak[i] else max(f[i].real, f[i + 1].real) + d
            offset = self.phase[js] - (argC[js] + f[i].imag)
            offset = 2 * math.pi * round(offset / (2 * math.pi))
            a_lo[js:je] = float(np.min(lnC[sl])) + lo_m
            a_hi[js:je] = float(np.max(lnC[sl])) + hi_m
            p_lo[js:je] = offset + float(np.min(argC[sl])) + min(f[i].imag, f[i + 1].imag) - d
            p_hi[js:je] = offset + float(np.max(argC[sl])) + max(f[i].imag, f[i + 1].imag) + d
        self.radius = radius
        self.flagged = flagged  # not resolved
        self.region = region  # not resolved, and bounded by a box only
        self.lnC, self.slack = lnC, slack
        self.sampled = Sampled(u=self.u, L=self.L, evaluate=self.lp._loop_u, to_rad_s=math.exp,
                               phase=self.phase, valid=~arc_mask, radius=radius,
                               region=region, box=(a_lo, a_hi, p_lo, p_hi), trusted=~flagged,
                               merge_gap=np.where(measured, res.spacing[np.maximum(seg_owner, 0)],
                                                  0.0))

    def boxes(self):
        """``(ln|L| low, high, ∠L low, high)`` per segment: the tube's hull or the box."""
        lm = np.log(np.abs(self.L))
        r = self.radius
        a_lo = np.minimum(lm[:-1], lm[1:]) - r
        a_hi = np.maximum(lm[:-1], lm[1:]) + r
        p_lo = np.minimum(self.phase[:-1], self.phase[1:]) - r
        p_hi = np.maximum(self.phase[:-1], self.phase[1:]) + r
        b = self.sampled.box
        reg = self.region
        return (np.where(reg, b[0], a_lo), np.where(reg, b[1], a_hi),
                np.where(reg, b[2], p_lo), np.where(reg, b[3], p_hi))

    @functools.cached_property
    def gain_clusters(self):
        return gain_crossings(self.sampled, self.notes)

    @functools.cached_property
    def phase_clusters(self):
        return phase_crossings(self.sampled, self.notes)

    @functools.cached_property
    def end_crossing(self):
        """``(ω, |L|, bound)`` of the phase crossover at π/h of a discrete FRD, or None."""
        lp = self.lp
        if lp.discrete and lp._discrete_frd and lp.omega[-1] >= math.pi / lp.dt * (1 - 1e-9):
            v = self.L[-1]  # L(-1) is real: a phase crossover at the Nyquist frequency
            if v.real < 0 and abs(v) > 1e-8 * abs(self.L[-2]):
                return math.pi / lp.dt, float(abs(v)), float(lp.resolution.bound[-1])
        return None

    @functools.cached_property
    def bands(self) -> list:
        """Merged undecided bands of ``ρ`` (sorted), from every phase-crossing cluster."""
        raw = []
        for c in self.phase_clusters:
            lo, hi = c.other_range  # ln|L| over the cluster
            factors = [1.0 / float(abs(self.lp._loop_u(np.array([ur]))[0])) for ur in c.roots]
            with np.errstate(over="ignore"):
                raw.append(_Band(float(np.exp(-hi)), float(np.exp(-lo)), [c], factors))
        e = self.end_crossing
        if e is not None:
            raw.append(_Band(math.exp(-e[2]) / e[1], math.exp(e[2]) / e[1], [], [1.0 / e[1]]))
        raw.sort(key=lambda b: b.lo)
        out = []
        for b in raw:
            if out and b.lo <= out[-1].hi:
                top = out[-1]
                top.hi = max(top.hi, b.hi)
                top.clusters += b.clusters
                top.factors += b.factors
            else:
                out.append(b)
        return out

    def band_of(self, rho: float):
        """The undecided band holding ``rho``, or None."""
        for b in self.bands:
            if b.lo <= rho <= b.hi:
                return b
        return None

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

    # --- what the data do not decide ----------------------------------------------------
    def intervals_in(self, u_lo: float, u_hi: float) -> list:
        """Measured intervals overlapping ``[u_lo, u_hi]`` (``ln ω``)."""
        om = np.log(self.lp.omega)
        lo = max(int(np.searchsorted(om, u_lo, side="right")) - 1, 0)
        hi = min(int(np.searchsorted(om, u_hi, side="left")), om.size - 1)
        return list(range(lo, max(hi, lo + 1))) if u_hi >= om[0] and u_lo <= om[-1] else []

    def undecided(self, what: str, u_lo: float, u_hi: float, distance: float, why: str):
        """An :class:`UndecidedInterval` over the measured intervals of ``[u_lo, u_hi]``."""
        res = self.lp.resolution
        idx = self.intervals_in(u_lo, u_hi)
        if not idx:
            return None
        w_lo, w_hi = float(self.lp.omega[idx[0]]), float(self.lp.omega[idx[-1] + 1])
        flagged = [i for i in idx if res.flagged[i]]
        need = []
        for i in idx:
            need.append(res.points_per_decade(i, distance=distance))
        needed = None if any(v is None for v in need) and not flagged else max(
            (v for v in need if v is not None), default=None)
        now = min(res.current_points_per_decade(i) for i in idx)
        if flagged:
            steps = max(abs(float(res.phase_step_deg[i])) for i in flagged)
            excess = max(abs(float(res.magnitude_excess[i])) for i in flagged)
            reason = (f"{why}; the grid does not resolve the plant there (plant phase steps up "
                      f"to {steps:.0f} deg, ln|P| changes up to {excess:.2f} beyond the local "
                      "slope between neighbouring points)")
        else:
            reason = (f"{why}, within the interpolation bound of the data there (up to "
                      f"{max(float(res.bound[i]) for i in idx):.3g} in ln L, of which "
                      f"{res.noise_bound:.3g} is the noise)")
        return UndecidedInterval(what, (w_lo, w_hi), reason, needed, now)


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
        A count is negative or above its maximum (``unstable_plant_poles`` at most
        :data:`~analysis.reliability.MAX_UNSTABLE_PLANT_POLES`, ``plant_integrators`` at most
        :data:`~analysis.reliability.MAX_PLANT_INTEGRATORS`, ``extra_delay`` at most
        :data:`~analysis.reliability.MAX_STATES`); the FRD is not SISO, has too few or too
        many points, repeated, non-positive or non-finite frequencies, zero or non-finite values, or a sample
        time that does not match the controller; ``extra_delay`` with a continuous
        controller; the controller has poles on the imaginary axis other than at
        ``s = 0`` (``z = 1``).
    """
    import control

    unstable_plant_poles = _check_count(unstable_plant_poles, "unstable_plant_poles",
                                        MAX_UNSTABLE_PLANT_POLES)
    plant_integrators = _check_count(plant_integrators, "plant_integrators",
                                     MAX_PLANT_INTEGRATORS)
    extra_delay = _check_count(extra_delay, "extra_delay", MAX_STATES)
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
    try:
        k_c = integrators(cy, float(cy.to_x(w[0])))
    except ValueError:
        raise ValueError("the controller's y -> u channel has no finite low-frequency "
                         "asymptote of whole integrators (check the controller)") from None
    n_unstable = _unstable_poles(cy)
    res = resolution(w, P)
    notes += _flagged_notes(res)
    lp = FRDLoops(
        dt=float(cdt), frequency_scale=scale, extra_delay=extra_delay, plant_gain=1.0,
        unstable_plant_poles=unstable_plant_poles, plant_integrators=plant_integrators,
        controller_integrators=k_c, controller_unstable_poles=n_unstable,
        controller=controller, plant=plant_frd, omega=w, plant_response=P,
        resolution=res, notes=tuple(notes), _cy=cy, _cr=cr, _discrete_frd=discrete_frd)
    return lp


def _flagged_notes(res: Resolution) -> list:
    """One caution per band of consecutive flagged intervals."""
    out = []
    idx = np.nonzero(res.flagged)[0]
    groups = np.split(idx, np.nonzero(np.diff(idx) > 1)[0] + 1) if idx.size else []
    for g in groups:
        lo, hi = float(res.omega[g[0]]), float(res.omega[g[-1] + 1])
        steps = float(np.max(np.abs(res.phase_step_deg[g])))
        excess = float(np.max(np.abs(res.magnitude_excess[g])))
        kinds = {res.kind[i] for i in g} - {""}
        assumed = ("; a phase step read as a lightly damped pole pair (the phase falls along "
                   "an arc at infinity)" if "pole" in kinds else "")
        assumed += ("; a phase step read as a lightly damped zero pair (the phase rises)"
                    if "zero" in kinds else "")
        out.append(f"the grid does not resolve the plant between {lo:.4g} and {hi:.4g} rad/s "
                   f"({len(g)} interval(s): plant phase steps up to {steps:.0f} deg, ln|P| "
                   f"changes up to {excess:.2f} beyond the local slope){assumed}: every "
                   "margin there is a bound that assumes at most one lightly damped pole or "
                   "zero pair per interval")
    return out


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
    """Every margin of a loop around a measured plant, with its bounds.

    Three parts, each sharing the search of :mod:`analysis._search` with the model path:
    the crossovers (:func:`_frd_crossovers`: gain crossovers and gain margins, each a band
    with its range), the Nyquist count (:func:`_frd_nyquist`: the verdict, decided only where
    the data decide it, and the stable plant-gain intervals between undecided bands) and the
    peaks (:func:`_frd_peaks`: lower and upper bounds).

    Parameters
    ----------
    lp : FRDLoops
        From :func:`frd_loops`.

    Returns
    -------
    Margins
        ``source = "measured"``, stability from the Nyquist criterion (``nyquist``), the
        measured range and point count, ``range_warnings`` (each also emitted as a
        :class:`~analysis.reliability.MeasuredRangeWarning`), every ``*_range`` and the
        ``undecided`` bands.

    Raises
    ------
    TypeError
        ``lp`` is not an :class:`FRDLoops`.
    """
    if not isinstance(lp, FRDLoops):
        raise TypeError(f"frd_margins() needs an FRDLoops object, got {type(lp).__name__}")
    ct = lp._contour
    warn = list(lp.notes)
    notes = []
    # controller evaluation error (dual realization), the only computed part
    cerr = _controller_error(lp, np.exp(ct.u))
    if cerr > RESPONSE_RTOL:
        notes.append(f"the controller response is uncertain by up to {cerr:.2g} (relative)")
    asymptote = _asymptote_warnings(lp, ct, warn)
    crossings, gms, undecided = _frd_crossovers(lp, ct, warn)
    ny = _frd_nyquist(lp, ct, notes, warn, asymptote)
    undecided = ny.undecided + undecided
    dm, dm_range = None, None
    if ny.stable is True:
        dm = delay_margin(crossings, True)
        dm_range = _delay_margin_range(crossings)
    peaks, unresolved = _frd_peaks(lp, ct, warn)
    if ny.nominal is not None and not ny.nominal_resolved:
        unresolved.append("b_ratio_stable")
    notes += [u.text() for u in ny.undecided]
    notes = list(dict.fromkeys(notes + ct.notes))
    warn = list(dict.fromkeys(warn))  # each caution once, in order
    for text in warn:
        warnings.warn(text, MeasuredRangeWarning, stacklevel=2)
    warn_unreliable(notes)
    top = headline(crossings)
    ms, mt, cs, ps = peaks
    C_end, L_end = ct.C[-1], ct.L[-1]
    return Margins(
        closed_loop_stable=ny.stable,
        closed_loop_poles=np.zeros(0, dtype=complex),
        dt=lp.dt,
        phase_margin_deg=None if top is None else top.phase_margin_deg,
        crossover_rad_s=None if top is None else top.rad_s,
        gain_crossovers=tuple(crossings),
        gain_margins=tuple(gms),
        delay_margin_s=dm,
        ms=ms.value, ms_rad_s=ms.rad_s, mt=mt.value, mt_rad_s=mt.rad_s,
        noise_gain_peak=cs.value, noise_gain_peak_rad_s=cs.rad_s,
        noise_gain_hf=float(abs(C_end / (1.0 + L_end))), noise_gain_rolloff_db_dec=None,
        noise_gain_hf_coeff=None,
        ps_peak=ps.value, ps_peak_rad_s=ps.rad_s,
        b_ratio_stable=ny.nominal,
        b_ratio_stable_intervals=ny.intervals,
        frequency_scale=lp.frequency_scale,
        loops=lp,
        reliable=not notes,
        reliability_notes=tuple(notes),
        stability_method="Nyquist criterion",
        stability_uncertainty=None,
        nyquist=ny.count,
        source="measured",
        frequency_range_rad_s=lp.frequency_range_rad_s,
        frequency_points=lp.frequency_points,
        range_warnings=tuple(warn),
        response_error=float(cerr),
        delay_margin_range_s=dm_range,
        ms_range=ms.range, mt_range=mt.range, noise_gain_peak_range=cs.range,
        ps_peak_range=ps.range,
        b_ratio_stable_range=ny.nominal_range,
        b_ratio_stable_bounds=ny.bounds,
        undecided=tuple(undecided),
        unresolved=tuple(unresolved),
        resolution=lp.resolution,
    )


def _asymptote_warnings(lp: FRDLoops, ct: _Contour, warn: list) -> str:
    """Cautions about the closure below the data (the plant's low-frequency asymptote).

    Returns a reason when the data contradict the declared asymptote (the magnitude slope
    over the lowest measured decade differs from ``plant_integrators`` by more than half an
    integrator): the Nyquist count then rests on an extension the data do not support.
    """
    lo_w = lp.frequency_range_rad_s[0]
    f = lp.resolution.log_response
    phase0 = float(f[0].imag)
    off = wrap_pi(phase0 + lp.plant_integrators * math.pi / 2)
    off = min(abs(off), math.pi - abs(off))  # distance to a real (positive or negative) gain
    if off > math.radians(20):
        warn.append(f"the plant's phase at the lowest measured frequency {lo_w:.4g} rad/s is "
                    f"{math.degrees(phase0):.0f} deg, not that of a low-frequency "
                    f"asymptote with {lp.plant_integrators} integrator(s): the Nyquist count "
                    "extends the plant below the data as if it were")
    if ct.indent_mismatch > math.radians(30):
        warn.append(f"the phase of L at {math.exp(ct.u[0]):.4g} rad/s is "
                    f"{math.degrees(np.angle(ct.L[0])):.0f} deg, not that of "
                    f"{ct.k} integrator(s): the plant below the measured range is not "
                    "flat (check plant_integrators)")
    u = np.log(lp.omega)
    low = u <= u[0] + math.log(10.0)
    if np.count_nonzero(low) < 3:
        low = np.arange(u.size) < 3
    slope = float(np.polyfit(u[low], f.real[low], 1)[0])
    if abs(slope + lp.plant_integrators) > 0.5:
        return (f"the plant's magnitude changes by {20 * slope:+.0f} dB/decade over the lowest "
                f"measured decade, not like {lp.plant_integrators} integrator(s) "
                f"({-20 * lp.plant_integrators:+d} dB/decade) as declared: the Nyquist count "
                "extends the plant below the data with the declared integrators, which the "
                "data contradict (declare plant_integrators, or measure lower)")
    return ""


def _below(lp: FRDLoops, u: float) -> bool:
    return u < math.log(lp.frequency_range_rad_s[0]) - 1e-12


def _frd_crossovers(lp: FRDLoops, ct: _Contour, warn: list):
    """Gain crossovers and gain margins, each with its band and range; the possible ones
    the data leave undecided."""
    undecided = []
    crossings = []
    for c in ct.gain_clusters:
        w_range = (math.exp(c.u_range[0]), math.exp(c.u_range[1]))
        if c.roots:
            ur = c.roots[(len(c.roots) - 1) // 2]  # the middle one
            v = lp._loop_u(np.array([ur]))[0]
            pm = math.degrees(wrap_pi(float(np.angle(v)) + math.pi))
            phi = float(np.interp(ur, ct.u, ct.phase))
            pm_range = (pm + math.degrees(c.other_range[0] - phi),
                        pm + math.degrees(c.other_range[1] - phi))
            crossings.append(GainCrossover(math.exp(ur), pm, w_range, pm_range, c.resolved))
            where = ur
        elif c.certain:
            # crossed for sure, but along an arc at infinity: only the range is known
            mid = 0.5 * (c.other_range[0] + c.other_range[1])
            pm_mid = math.degrees(wrap_pi(mid + math.pi))
            half = math.degrees(0.5 * (c.other_range[1] - c.other_range[0]))
            pm_range = (pm_mid - half, pm_mid + half)
            pm = min(pm_range, key=abs) if pm_range[0] * pm_range[1] > 0 else 0.0
            where = 0.5 * (c.u_range[0] + c.u_range[1])
            crossings.append(GainCrossover(math.exp(where), pm, w_range, pm_range, False))
        else:
            u_mid = 0.5 * (c.u_range[0] + c.u_range[1])
            item = ct.undecided("gain crossover", *c.u_range, distance=_gap(ct, c, 0.0),
                                why="|L| may reach 1 there (the interpolated loop does not)")
            if item is not None:
                undecided.append(item)
            where = u_mid
        if _below(lp, where):
            warn.append(f"gain crossover at {math.exp(where):.4g} rad/s lies below the measured "
                        "range (from the controller model and the extrapolated plant)")
    if abs(ct.L[-1]) >= 1.0:
        warn.append(f"|L| = {abs(ct.L[-1]):.3g} at the highest measured frequency "
                    f"{lp.frequency_range_rad_s[1]:.4g} rad/s: gain crossovers above it are "
                    "not measured")
    gms = []
    for c in ct.phase_clusters:
        w_range = (math.exp(c.u_range[0]), math.exp(c.u_range[1]))
        with np.errstate(over="ignore"):
            f_range = (float(np.exp(-c.other_range[1])), float(np.exp(-c.other_range[0])))
        if c.roots:
            ur = c.roots[(len(c.roots) - 1) // 2]
            mag = float(abs(lp._loop_u(np.array([ur]))[0]))
            gms.append(_gain_margin(math.exp(ur), mag, f_range, w_range, c.resolved))
            where = ur
        elif c.certain:
            # crossed for sure (an arc at infinity): the factor nearest 1 is the safe value
            f = min(f_range, key=lambda v: abs(math.log(v)) if 0 < v < math.inf else math.inf)
            where = 0.5 * (c.u_range[0] + c.u_range[1])
            if 0 < f < math.inf:
                gms.append(_gain_margin(math.exp(where), 1.0 / f, f_range, w_range, False))
        else:
            item = ct.undecided("phase crossover", *c.u_range,
                                distance=_gap(ct, c, c.level, phase=True),
                                why="the phase of L may reach -180 deg there (the "
                                    "interpolated loop does not)")
            if item is not None:
                undecided.append(item)
            where = 0.5 * (c.u_range[0] + c.u_range[1])
        if _below(lp, where) and (c.roots or c.certain):
            warn.append(f"phase crossover at {math.exp(where):.4g} rad/s lies below the measured "
                        "range (from the controller model and the extrapolated plant)")
    e = ct.end_crossing
    if e is not None:
        w, mag, d = e
        gms.append(_gain_margin(w, mag, (math.exp(-d) / mag, math.exp(d) / mag), (w, w), True))
    gms.sort(key=lambda g: g.rad_s)
    return crossings, gms, undecided


def _gain_margin(w, mag, f_range, w_range, resolved) -> GainMargin:
    return GainMargin(db=float(-20 * np.log10(mag)), factor=float(1.0 / mag), rad_s=float(w),
                      kind="decrease" if mag > 1 else "increase", factor_range=f_range,
                      rad_s_range=w_range, resolved=bool(resolved))


def _gap(ct: _Contour, c, level: float, *, phase: bool = False) -> float:
    """Smallest distance (``ln`` units) of the interpolated curve from the level over a
    cluster: ``|ln|L||`` for gain crossings, ``|∠L - level|`` for phase crossings."""
    sel = (ct.u >= c.u_range[0]) & (ct.u <= c.u_range[1])
    if not np.any(sel):
        sel = np.abs(ct.u - 0.5 * (c.u_range[0] + c.u_range[1])) == np.min(
            np.abs(ct.u - 0.5 * (c.u_range[0] + c.u_range[1])))
    if phase:
        return float(np.min(np.abs(ct.phase[sel] - level)))
    return float(np.min(np.abs(np.log(np.abs(ct.L[sel])))))


def _delay_margin_range(crossings) -> tuple:
    """Bounds of the delay margin from each crossover's band and phase-margin range."""
    lo, hi = math.inf, math.inf
    for c in crossings:
        a, b = c.phase_margin_range_deg
        w_lo, w_hi = c.rad_s_range
        if not math.isfinite(w_hi):
            return (0.0, 0.0)
        k = math.floor(a / 360.0)
        if b >= 360.0 * (k + 1):  # the range holds a whole turn: -1 within reach
            lo = 0.0
            continue
        m_lo, m_hi = math.radians(a - 360.0 * k), math.radians(b - 360.0 * k)
        lo = min(lo, m_lo / w_hi)
        hi = min(hi, m_hi / w_lo if w_lo > 0 else math.inf)
    return (lo, hi)


@dataclass
class _NyquistResult:
    stable: bool | None
    count: NyquistCount | None
    intervals: tuple
    bounds: tuple
    nominal: tuple | None
    nominal_range: tuple | None
    nominal_resolved: bool
    undecided: list


def _frd_nyquist(lp: FRDLoops, ct: _Contour, notes: list, warn: list,
                 asymptote: str = "") -> _NyquistResult:
    """The verdict and the stable plant-gain intervals (module docstring); ``asymptote``:
    why the extension below the data is not supported (then no verdict)."""
    hi_w = lp.frequency_range_rad_s[1]
    P = lp.unstable_plant_poles + lp.controller_unstable_poles
    bands = ct.bands
    # gaps between the undecided bands: Z is constant on each
    edges = [(0.0, None)]
    for b in bands:
        edges.append((b.lo, b))
        edges.append((b.hi, b))
    edges.append((math.inf, None))
    gaps = []
    for (lo, b_lo), (hi, b_hi) in zip(edges[::2], edges[1::2]):
        if hi > lo:
            gaps.append((lo, hi, b_lo, b_hi))
    probes = []
    for lo, hi, _, _ in gaps:
        if lo <= 1.0 <= hi:
            probes.append(1.0)
        elif lo == 0.0:
            probes.append(hi / 2.0)
        elif hi == math.inf:
            probes.append(lo * 2.0)
        else:
            probes.append(math.sqrt(lo * hi))
    try:
        N = ct.encirclements(-1.0 / np.array(probes)) if probes else np.zeros(0, dtype=int)
    except NumericallyUnreliableError as exc:  # pragma: no cover - probes lie off the curve
        notes.append(f"the stable plant-gain intervals are unknown: {exc}")
        N = None
    intervals, bounds = [], []
    nominal = nominal_range = None
    nominal_resolved = True
    z1 = None
    if N is not None:
        for (lo, hi, b_lo, b_hi), n, probe in zip(gaps, N, probes):
            if probe == 1.0:
                z1 = int(n) + P
            if n + P != 0:
                continue
            est_lo = 0.0 if b_lo is None else max(b_lo.factors, default=b_lo.hi)
            est_hi = math.inf if b_hi is None else min(b_hi.factors, default=b_hi.lo)
            bnd = ((0.0, 0.0) if b_lo is None else (b_lo.lo, b_lo.hi),
                   (math.inf, math.inf) if b_hi is None else (b_hi.lo, b_hi.hi))
            intervals.append((float(est_lo), float(est_hi)))
            bounds.append(bnd)
            if lo < 1.0 < hi:
                nominal, nominal_range = intervals[-1], bnd
                nominal_resolved = all(c.resolved for b in (b_lo, b_hi) if b is not None
                                       for c in b.clusters)
    # the verdict at rho = 1
    undecided = []
    band1 = ct.band_of(1.0)
    count = None
    if band1 is not None:
        for c in band1.clusters:
            if not (c.other_range[0] <= 0.0 <= c.other_range[1]):
                continue  # merged into the band, but does not itself reach rho = 1
            item = ct.undecided("stability", *c.u_range, distance=_gap(ct, c, c.level,
                                                                       phase=True),
                                why="the -1 point lies within the bound of L")
            if item is not None:
                undecided.append(item)
        if not undecided:  # the crossing at the Nyquist frequency of a discrete FRD
            n = lp.resolution.intervals - 1
            undecided.append(UndecidedInterval(
                "stability", (float(lp.omega[n]), float(lp.omega[n + 1])),
                "the -1 point lies within the bound of L at the Nyquist frequency", None,
                lp.resolution.current_points_per_decade(n)))
        undecided = _merge_undecided(undecided)
        try:
            count = lp.nyquist()
        except NumericallyUnreliableError:
            count = None
    elif z1 is not None:
        count = NyquistCount(encirclements=z1 - P,
                             plant_unstable_poles=lp.unstable_plant_poles,
                             controller_unstable_poles=lp.controller_unstable_poles,
                             closed_loop_unstable_poles=z1, decided=True)
    closes = lp.discrete and lp._discrete_frd and hi_w >= math.pi / lp.dt * (1 - 1e-9)
    L_end = ct.L[-1]
    if undecided:
        stable = None
    elif asymptote:
        notes.append(asymptote)
        stable = None
    elif count is not None and count.closed_loop_unstable_poles < 0:
        notes.append(f"Z = N + P = {count.closed_loop_unstable_poles} < 0: the given "
                     "unstable_plant_poles or plant_integrators are inconsistent with the "
                     "curve, or the data do not reach the plant's low-frequency asymptote")
        stable = None
    elif not closes and abs(L_end) >= 1.0:
        notes.append(f"the measured range ends before the loop gain falls below 1 (|L| = "
                     f"{abs(L_end):.3g} at {hi_w:.4g} rad/s): the Nyquist count needs the "
                     "response beyond it, so stability is not decided")
        stable = None
    else:
        stable = None if count is None else count.closed_loop_unstable_poles == 0
    if stable is not True:
        nominal = nominal_range = None
        nominal_resolved = True
    if nominal is not None:
        valid_hi = 1.0 / abs(L_end)  # factors above it reach -1 beyond the measured range
        if nominal[1] > valid_hi:
            warn.append(f"the stable b/b0 interval reaches beyond 1/|L(w_max)| = "
                        f"{valid_hi:.4g}: larger plant gains are not covered by the measured "
                        "range")
    if not closes and abs(L_end) > TAIL_WARN:
        warn.append(f"|L| = {abs(L_end):.3g} at the highest measured frequency: the Nyquist "
                    "count assumes |L| decays to 0 beyond it")
    return _NyquistResult(stable, count, tuple(intervals), tuple(bounds), nominal,
                          nominal_range, nominal_resolved, undecided)


def _merge_undecided(items: list) -> list:
    """Undecided bands of the same kind that touch, as one (the widest need kept)."""
    items = sorted(items, key=lambda u: u.rad_s_range[0])
    out = []
    for it in items:
        if out and out[-1].what == it.what and it.rad_s_range[0] <= out[-1].rad_s_range[1]:
            top = out[-1]
            need = [v for v in (top.points_per_decade, it.points_per_decade) if v is not None]
            merged_need = (None if (top.points_per_decade is None
                                    or it.points_per_decade is None) and not need
                           else max(need) if need else None)
            reason = top.reason if top.reason == it.reason else f"{top.reason}; {it.reason}"
            out[-1] = UndecidedInterval(
                top.what, (top.rad_s_range[0], max(top.rad_s_range[1], it.rad_s_range[1])),
                reason, merged_need, min(top.points_per_decade_now, it.points_per_decade_now))
        else:
            out.append(it)
    return out


def _frd_peaks(lp: FRDLoops, ct: _Contour, warn: list):
    """Ms, Mt, peak |C S| and peak |P S|: value, bounds and whether the data resolve them."""
    u, C, P = ct.u, ct.C, ct.P
    L = ct.L
    u_hi = math.log(lp.frequency_range_rad_s[1])
    first_measured = int(np.argmax(ct.kind == 1))
    # per point: the largest radius of its segments (the tube at the measured points)
    r_seg = np.where(ct.region, 0.0, ct.radius)
    r_pt = np.concatenate([[r_seg[0]], np.maximum(r_seg[:-1], r_seg[1:]), [r_seg[-1]]])
    growth = np.expm1(r_pt)
    absL, absC = np.abs(L), np.abs(C)
    dist = np.abs(1.0 + L)
    S_lo = 1.0 / (dist + absL * growth)
    T_lo = absL * np.exp(-r_pt) * S_lo
    lower = {"S": S_lo, "T": T_lo, "CS": absC * S_lo, "PS": T_lo / absC}
    # per segment, the largest value the bound allows: on a tube, from |1 + L e^e| >=
    # |1 + L| - |L| (e^r - 1) at its two ends and its middle; on a box, from the distance
    # of -1 (of -1 for 1/L) to the annular sector
    mid_u = 0.5 * (u[:-1] + u[1:])
    C_mid = lp.controller_response(np.exp(mid_u))
    L_mid = C_mid * lp._plant_u(mid_u)
    r = np.where(ct.region, 0.0, ct.radius)
    g = np.expm1(r)
    room = np.minimum.reduce([dist[:-1] - absL[:-1] * g, dist[1:] - absL[1:] * g,
                              np.abs(1.0 + L_mid) - np.abs(L_mid) * g])
    top_L = np.maximum.reduce([absL[:-1], absL[1:], np.abs(L_mid)]) * np.exp(r)
    top_C = np.maximum.reduce([absC[:-1], absC[1:], np.abs(C_mid)])
    low_C = np.minimum.reduce([absC[:-1], absC[1:], np.abs(C_mid)])
    with np.errstate(divide="ignore"):
        S_up = np.where(room > 0, 1.0 / np.maximum(room, 1e-300), np.inf)
        a_lo, a_hi, p_lo, p_hi = ct.boxes()
        S_box = 1.0 / sector_distance(a_lo, a_hi, p_lo, p_hi)
        T_box = 1.0 / sector_distance(-a_hi, -a_lo, -p_hi, -p_lo)
    # |T| = 1/|1 + 1/L|: the same bound on 1/L, sharper where |L| is large
    inv = np.minimum.reduce([np.abs(1.0 + 1.0 / L[:-1]) - g / absL[:-1],
                             np.abs(1.0 + 1.0 / L[1:]) - g / absL[1:],
                             np.abs(1.0 + 1.0 / L_mid) - g / np.abs(L_mid)])
    with np.errstate(divide="ignore"):
        T_inv = np.where(inv > 0, 1.0 / np.maximum(inv, 1e-300), np.inf)
    T_up = np.where(ct.region, T_box, np.minimum(top_L * S_up, T_inv))
    S_up = np.where(ct.region, S_box, S_up)
    upper = {"S": S_up, "T": T_up, "CS": top_C * np.exp(ct.slack) * S_up,
             "PS": T_up / (low_C * np.exp(-ct.slack))}
    out, unresolved = [], []
    for name, label, key in (("S", "|S|", "ms"), ("T", "|T|", "mt"),
                             ("CS", "|C S|", "noise_gain_peak"), ("PS", "|P S|", "ps_peak")):
        vals = np.abs(_channel(name, C, P))

        def f(uu, name=name):
            return float(abs(_channel(name, lp.controller_response(np.exp([uu])),
                                      lp._plant_u([uu]))[0]))

        j, best_u, best = refine_peak(u, vals, f, hi=u_hi)
        wp = math.exp(best_u)
        lo = max(best * 0.0 + float(np.max(lower[name])), 0.0)
        lo = min(lo, best)
        up = upper[name]
        hi = max(float(np.max(up)), best)
        reg_up = float(np.max(up[ct.flagged])) if np.any(ct.flagged) else 0.0
        resolved = math.isfinite(hi) and reg_up <= lo
        if not resolved:
            unresolved.append(key)
        out.append(Peak(best, wp, (lo, hi), resolved))
        if _below(lp, best_u):
            warn.append(f"peak of {label} at {wp:.4g} rad/s lies below the measured range")
        elif j >= u.size - 1 or best_u >= u_hi - 1e-9 or j <= first_measured:
            warn.append(f"peak of {label} at {wp:.4g} rad/s lies at the edge of the measured "
                        "range: the supremum may lie outside it")
    return out, unresolved


def _controller_error(lp: FRDLoops, w) -> float:
    a = lp._cy(w)
    b = lp._cy.transposed()(w)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return math.inf
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(a), 1e-300)))
