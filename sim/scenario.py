"""Time-domain scenarios: a reference, disturbance and noise events, and the error windows.

Everything is sampled at the controller sample time ``h``: sample ``k`` is time ``k h``; the
controller reads the reference and the measurement at ``k h`` and its output (and the input
disturbance) is held over ``[k h, (k+1) h)``.

A :class:`Scenario` holds a *reference* object (anything with the :class:`Reference` interface:
a callable ``r(t)``, its ``amplitude``, the ``boundaries`` where its shape changes and the
``tracking_end`` where a quiescent period starts) and the events around it. The toolkit's
built-in case, the paper's demonstration, builds one in :mod:`adrc_design.paper.scenario`;
this module has no case of its own.

Events:

* input disturbance (added to the applied control at the actuator input, control units) and
  output disturbance (added to the position, reference units), each a piecewise-constant level
  given as ``(time, level)`` pairs: the level holds from each time on;
* noise of amplitude ``noise_amplitude``, zero mean, uniform on ``[-a, a]`` (or Gaussian with
  standard deviation ``a``), on the reference and on the feedback, each inside its own windows.
  The two sources use separate generators spawned from ``seed`` (``numpy.random.SeedSequence``),
  and only the samples inside the windows are drawn, in time order.

Reference gaps: with ``reference_gaps=True`` the sample at each reference boundary repeats the
previous sample (a one-sample hold; ``r[-1] = 0``), as a sampled reference generator that skips
one computation period does.

Error windows (:meth:`Scenario.windows`, all half-open ``[start, end)``):

* ``nominal``: the tracking period ``[0, tracking_end)`` minus the disturbance windows and minus
  a guard of ``boundary_guard`` after every reference boundary (including t = 0: the start from
  rest);
* ``disturbance``: ``[t_d, t_d + disturbance_window)`` after every disturbance event;
* ``noise``: the union of the noise windows;
* ``quiescent``: ``[tracking_end, end)`` minus disturbance and noise windows;
* ``max``: the whole run.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields, replace
from typing import Any, Protocol, runtime_checkable

import numpy as np

#: range of the error scale (and so of a reference amplitude used as one), reference units
MIN_SCALE, MAX_SCALE = 1e-12, 1e12

__all__ = ["Reference", "DifferentiableReference", "Scenario", "ScenarioSignals", "time_unit",
           "format_time"]

#: units of a time axis, largest first: (name, factor from seconds)
_TIME_UNITS = (("s", 1.0), ("ms", 1e3), ("µs", 1e6), ("ns", 1e9))


def time_unit(span: float) -> tuple[str, float]:
    """The unit in which a time axis of ``span`` seconds reads best: ``(unit, factor)``.

    The largest of s, ms, µs and ns in which ``span`` is at least 1 (ns for anything shorter
    than 1 µs), so that a 500 µs run is drawn in µs and a 100 ms run in ms; a time ``t`` in s
    reads ``t * factor`` in that unit.

    Parameters
    ----------
    span : float
        The length of the axis (a run's duration), s; finite and > 0.

    Returns
    -------
    unit : str
        ``"s"``, ``"ms"``, ``"µs"`` or ``"ns"``.
    factor : float
        ``1``, ``1e3``, ``1e6`` or ``1e9``.

    Raises
    ------
    ValueError
        ``span`` not finite or ``<= 0``.
    """
    if isinstance(span, bool) or not isinstance(span, (int, float, np.integer, np.floating)):
        raise TypeError(f"span must be a real number of seconds, got {type(span).__name__}")
    if not (math.isfinite(span) and span > 0):
        raise ValueError(f"span must be finite and > 0 (s), got {span!r}")
    for unit, factor in _TIME_UNITS:
        if span * factor >= 1.0 - 1e-12:  # 1e-6 * 1e6 may round below 1
            return unit, factor
    return _TIME_UNITS[-1]


def format_time(seconds: float, spec: str = "g", *, ascii: bool = False) -> str:
    """A time in the unit that reads best (:func:`time_unit`): ``"48.459 ms"``.

    Parameters
    ----------
    seconds : float
        The time, s; finite (0 reads ``"0 s"``).
    spec : str, optional
        Format of the number (default ``"g"``).
    ascii : bool, optional
        ``"us"`` for microseconds (a terminal's line) instead of ``"µs"``.

    Returns
    -------
    str
    """
    if seconds == 0:
        return f"{0.0:{spec}} s"
    unit, factor = time_unit(abs(float(seconds)))
    if ascii and unit == "µs":
        unit = "us"
    return f"{seconds * factor:{spec}} {unit}"


@runtime_checkable
class Reference(Protocol):
    """What a :class:`Scenario` needs of its reference signal.

    A reference must be hashable (a frozen dataclass is): sampled signals are cached per
    scenario.

    Attributes
    ----------
    amplitude : float
        Its amplitude in reference units; the default divisor of the error figures.
    boundaries : tuple of float
        Times (s) where its shape changes (segment starts): one-sample gaps and the nominal
        window's guards are placed there.
    tracking_end : float or None
        Start of a quiescent period (s), ``None`` when it tracks to the end of the run.
    """

    amplitude: float
    boundaries: tuple
    tracking_end: float | None

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """The gap-free reference at times ``t`` (s)."""
        ...  # pragma: no cover - protocol


@runtime_checkable
class DifferentiableReference(Reference, Protocol):
    """A :class:`Reference` that also knows its time derivatives analytically.

    The reference feedforward of a controller (``u0 = ... + r^(n)``) with ``exact``
    derivatives reads them here (:meth:`Scenario.reference_derivatives`); a reference without
    this method can still be differentiated from its samples (preview) or by a tracking
    differentiator.
    """

    def derivatives(self, t: np.ndarray, order: int) -> np.ndarray:
        """``[r, r', ..., r^(order)]`` of the gap-free reference at times ``t``.

        Parameters
        ----------
        t : array_like
            Times in s.
        order : int
            Highest derivative, >= 0.

        Returns
        -------
        ndarray
            Shape ``(order + 1,) + shape(t)``; row ``j`` is ``r^(j)(t)`` (one-sided from the
            right at segment boundaries).
        """
        ...  # pragma: no cover - protocol


def _check_events(name: str, events: Any) -> tuple[tuple[float, float], ...]:
    try:
        out = tuple((float(t), float(v)) for t, v in events)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a sequence of (time, level) pairs") from None
    for t, v in out:
        if not (math.isfinite(t) and t >= 0 and math.isfinite(v)):
            raise ValueError(f"{name}: times must be finite and >= 0 and levels finite, got {(t, v)}")
    if any(b[0] < a[0] for a, b in zip(out, out[1:])):
        raise ValueError(f"{name}: event times must be non-decreasing")
    return out


def _check_windows(name: str, windows: Any) -> tuple[tuple[float, float], ...]:
    try:
        out = tuple((float(a), float(b)) for a, b in windows)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a sequence of (start, end) pairs") from None
    for a, b in out:
        if not (math.isfinite(a) and math.isfinite(b) and 0 <= a < b):
            raise ValueError(f"{name}: each window needs 0 <= start < end, got {(a, b)}")
    return out


@dataclass(frozen=True)
class ScenarioSignals:
    """Sampled scenario signals (all length ``n_steps``; time first).

    Attributes
    ----------
    t : ndarray
        Sample times ``k h`` in s.
    r : ndarray
        Commanded reference (gaps included if enabled, no noise).
    d_in : ndarray
        Input disturbance in control units, held over each sample.
    d_out : ndarray
        Output disturbance in reference units (added to the position).
    n_ref : ndarray
        Reference noise (added to ``r`` seen by the controller).
    n_fb : ndarray
        Feedback noise (added to the measured output).
    """

    t: np.ndarray
    r: np.ndarray
    d_in: np.ndarray
    d_out: np.ndarray
    n_ref: np.ndarray
    n_fb: np.ndarray


@dataclass(frozen=True)
class Scenario:
    """A sampled test scenario: reference, events, noise and error windows.

    Parameters
    ----------
    h : float
        Controller sample time in s. > 0.
    duration : float
        Simulated time in s. Must be a whole number (>= 2) of samples.
    reference : Reference
        The reference signal (see :class:`Reference`).
    reference_gaps : bool
        One-sample hold at every reference boundary (default False).
    input_disturbance : sequence of (time, level)
        Input-disturbance level (control units) from each time on.
    output_disturbance : sequence of (time, level)
        Output-disturbance level (reference units) from each time on.
    noise_amplitude : float
        Noise amplitude in reference units. >= 0 (default 0: no noise).
    noise_distribution : {'uniform', 'gaussian'}
        Uniform on ``[-a, a]`` or Gaussian with standard deviation ``a``.
    reference_noise_windows : sequence of (start, end)
        Where the reference noise is on.
    feedback_noise_windows : sequence of (start, end)
        Where the feedback noise is on.
    seed : int
        Seed of the noise generators (>= 0).
    disturbance_window : float
        Length of each disturbance error window (s). > 0.
    boundary_guard : float
        Guard after each reference boundary excluded from the nominal window (s). >= 0.
    error_scale : float or None
        Divisor of the error figures; ``None`` uses ``reference.amplitude``.
    """

    h: float
    duration: float
    reference: Reference
    reference_gaps: bool = False
    input_disturbance: tuple = ()
    output_disturbance: tuple = ()
    noise_amplitude: float = 0.0
    noise_distribution: str = "uniform"
    reference_noise_windows: tuple = ()
    feedback_noise_windows: tuple = ()
    seed: int = 0
    disturbance_window: float = 1e-5
    boundary_guard: float = 0.0
    error_scale: float | None = None

    def __post_init__(self) -> None:
        for name in ("h", "duration", "disturbance_window"):
            _check_positive_real(name, getattr(self, name))
        if not isinstance(self.reference, Reference):
            raise TypeError("reference must be callable with attributes amplitude, boundaries and "
                            f"tracking_end, got {type(self.reference).__name__}")
        _check_positive_real("reference.amplitude", self.reference.amplitude)
        n = self.duration / self.h
        if abs(n - round(n)) > 1e-6 * max(1.0, n) or round(n) < 2:
            raise ValueError(
                f"duration must be a whole number (>= 2) of samples h; duration/h = {n!r}")
        _check_nonneg_real("boundary_guard", self.boundary_guard)
        _check_nonneg_real("noise_amplitude", self.noise_amplitude)
        if self.error_scale is None:
            object.__setattr__(self, "error_scale", float(self.reference.amplitude))
        _check_positive_real("error_scale", self.error_scale)
        # figures are errors / error_scale in %: a scale near the underflow makes them overflow
        if not MIN_SCALE <= self.error_scale <= MAX_SCALE:
            raise ValueError(f"error_scale (default the reference amplitude) must be in "
                             f"[{MIN_SCALE:g}, {MAX_SCALE:g}] reference units, got "
                             f"{self.error_scale!r}")
        if self.noise_distribution not in ("uniform", "gaussian"):
            raise ValueError("noise_distribution must be 'uniform' or 'gaussian', "
                             f"got {self.noise_distribution!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {self.seed!r}")
        if not isinstance(self.reference_gaps, (bool, np.bool_)):
            raise TypeError("reference_gaps must be a bool")
        object.__setattr__(self, "input_disturbance", _check_events("input_disturbance", self.input_disturbance))
        object.__setattr__(self, "output_disturbance", _check_events("output_disturbance", self.output_disturbance))
        object.__setattr__(self, "reference_noise_windows",
                           _check_windows("reference_noise_windows", self.reference_noise_windows))
        object.__setattr__(self, "feedback_noise_windows",
                           _check_windows("feedback_noise_windows", self.feedback_noise_windows))

    # ------------------------------------------------------------------ basics
    def replace(self, **changes: Any) -> "Scenario":
        """Copy with ``changes`` (validated).

        Parameters
        ----------
        **changes
            New values of :class:`Scenario` fields.

        Returns
        -------
        Scenario
        """
        names = {f.name for f in fields(self)}
        unknown = set(changes) - names
        if unknown:
            raise TypeError(f"unknown Scenario field(s): {sorted(unknown)}")
        return replace(self, **changes)

    @property
    def n_steps(self) -> int:
        """Number of controller samples."""
        return int(round(self.duration / self.h))

    @property
    def amplitude(self) -> float:
        """The reference's amplitude (reference units)."""
        return float(self.reference.amplitude)

    @property
    def boundaries(self) -> tuple:
        """The reference's boundaries (s): where gaps and nominal-window guards are placed."""
        return tuple(float(t) for t in self.reference.boundaries)

    @property
    def tracking_end(self) -> float:
        """End of the tracking period, start of the quiescent one (s; the run's end if none)."""
        te = self.reference.tracking_end
        return self.duration if te is None else min(float(te), self.duration)

    def time(self) -> np.ndarray:
        """Sample times ``k h``.

        Returns
        -------
        ndarray
            Shape ``(n_steps,)``, in s.
        """
        return np.arange(self.n_steps) * self.h

    def _index(self, t: float) -> int:
        # first sample at or after t (tolerant to float round-off in t / h)
        return int(min(self.n_steps, max(0, math.ceil(t / self.h - 1e-9))))

    # -------------------------------------------------------------- signals
    def reference_continuous(self, t: np.ndarray) -> np.ndarray:
        """The gap-free reference evaluated at arbitrary times.

        Parameters
        ----------
        t : array_like
            Times in s.

        Returns
        -------
        ndarray
            ``reference(t)``, same shape as ``t``.
        """
        return np.asarray(self.reference(np.asarray(t, dtype=float)), dtype=float)

    def reference_derivatives(self, order: int) -> np.ndarray:
        """The gap-free reference and its derivatives up to ``order`` at the samples.

        Parameters
        ----------
        order : int
            Highest derivative, >= 0.

        Returns
        -------
        ndarray
            Shape ``(order + 1, n_steps)``: row ``j`` is ``r^(j)(k h)`` (no one-sample gaps:
            a gap is a glitch of the sampled reference, not of the trajectory).

        Raises
        ------
        TypeError
            The reference has no analytic derivatives (:class:`DifferentiableReference`).
        ValueError
            ``order`` is not an integer >= 0.
        """
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 0:
            raise ValueError(f"order must be an integer >= 0, got {order!r}")
        if not isinstance(self.reference, DifferentiableReference):
            raise TypeError(f"the reference {type(self.reference).__name__} has no analytic "
                            "derivatives (a derivatives(t, order) method); differentiate its "
                            "samples instead (preview) or use a tracking differentiator")
        out = np.asarray(self.reference.derivatives(self.time(), int(order)), dtype=float)
        if out.shape != (order + 1, self.n_steps):
            raise ValueError(f"reference.derivatives returned shape {out.shape}, expected "
                             f"{(order + 1, self.n_steps)}")
        return out

    def reference_samples(self) -> np.ndarray:
        """The commanded reference at the samples (with the one-sample gaps if enabled).

        Returns
        -------
        ndarray
            Shape ``(n_steps,)``.
        """
        t = self.time()
        r = self.reference_continuous(t).copy()
        if self.reference_gaps:
            for tb in self.boundaries:
                k = self._index(tb)
                if k < self.n_steps:
                    r[k] = r[k - 1] if k > 0 else 0.0
        return r

    def _levels(self, events: tuple) -> np.ndarray:
        d = np.zeros(self.n_steps)
        for t, level in events:
            d[self._index(t):] = level
        return d

    def input_disturbance_signal(self) -> np.ndarray:
        """Input disturbance (control units) per sample, shape ``(n_steps,)``."""
        return self._levels(self.input_disturbance)

    def output_disturbance_signal(self) -> np.ndarray:
        """Output disturbance (reference units) per sample, shape ``(n_steps,)``."""
        return self._levels(self.output_disturbance)

    def _mask(self, windows: tuple) -> np.ndarray:
        m = np.zeros(self.n_steps, dtype=bool)
        for a, b in windows:
            m[self._index(a):self._index(b)] = True
        return m

    def noise(self, seed: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Reference and feedback noise per sample, ``(n_ref, n_fb)``.

        Parameters
        ----------
        seed : int, optional
            Overrides :attr:`seed`. The two sources come from separate generators spawned from
            it, so the same seed always gives the same noise.

        Returns
        -------
        tuple of ndarray
            ``(n_ref, n_fb)``, each of shape ``(n_steps,)``.
        """
        out = []
        for idx, values in self.noise_samples(seed):
            x = np.zeros(self.n_steps)
            x[idx] = values
            out.append(x)
        return out[0], out[1]

    def noise_samples(self, seed: int | None = None) -> tuple:
        """The noise where it is on: ``((idx_ref, n_ref[idx_ref]), (idx_fb, n_fb[idx_fb]))``.

        The values of :meth:`noise` inside the noise windows (zero elsewhere), in time order,
        without the full-length arrays.

        Parameters
        ----------
        seed : int, optional
            Overrides :attr:`seed`.

        Returns
        -------
        tuple
            Two pairs ``(indices, values)`` of 1-D arrays: reference noise, feedback noise.
        """
        seed = self.seed if seed is None else seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        g_ref, g_fb = (np.random.default_rng(s) for s in np.random.SeedSequence(int(seed)).spawn(2))
        a = self.noise_amplitude
        out = []
        for g, idx in zip((g_ref, g_fb), _noise_indices(self)):
            # draw only the samples inside the windows (in time order)
            if self.noise_distribution == "uniform":
                values = g.uniform(-a, a, idx.size)
            else:
                values = a * g.standard_normal(idx.size)
            out.append((idx, values))
        return out[0], out[1]

    def signals(self, seed: int | None = None) -> ScenarioSignals:
        """All sampled signals of the scenario.

        Parameters
        ----------
        seed : int, optional
            Noise seed (default :attr:`seed`).

        Returns
        -------
        ScenarioSignals
        """
        n_ref, n_fb = self.noise(seed)
        return ScenarioSignals(
            t=self.time(), r=self.reference_samples(), d_in=self.input_disturbance_signal(),
            d_out=self.output_disturbance_signal(), n_ref=n_ref, n_fb=n_fb)

    # -------------------------------------------------------------- windows
    def windows(self) -> dict[str, tuple[tuple[float, float], ...]]:
        """The error-figure windows (s), clipped to the run; see the module docstring.

        Returns
        -------
        dict
            ``{"nominal", "disturbance", "noise", "quiescent", "max"}`` -> tuple of
            ``(start, end)`` pairs.
        """
        end = self.duration
        events = sorted({t for t, _ in self.input_disturbance + self.output_disturbance})
        dist = tuple((t, min(end, t + self.disturbance_window)) for t in events if t < end)
        guards = tuple((tb, min(end, tb + self.boundary_guard)) for tb in self.boundaries
                       if tb < end and self.boundary_guard > 0)
        noise = tuple(sorted(set(self.reference_noise_windows + self.feedback_noise_windows)))
        noise = tuple((a, min(b, end)) for a, b in noise if a < end)
        te = self.tracking_end
        nominal = _subtract(((0.0, te),), dist + guards)
        quiet = _subtract(((te, end),), dist + noise) if te < end else ()
        return {"nominal": nominal, "disturbance": dist, "noise": noise, "quiescent": quiet,
                "max": ((0.0, end),)}

    def window_masks(self) -> dict[str, np.ndarray]:
        """Boolean sample masks of :meth:`windows`.

        Returns
        -------
        dict
            Window name -> boolean array of shape ``(n_steps,)``.
        """
        return {name: self._mask(w) for name, w in self.windows().items()}


def _check_positive_real(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")


def _check_nonneg_real(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    if not (math.isfinite(value) and value >= 0):
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")


def _subtract(base: tuple, holes: tuple) -> tuple[tuple[float, float], ...]:
    """Intervals of ``base`` minus the union of ``holes`` (all half-open)."""
    out = list(base)
    for ha, hb in holes:
        nxt = []
        for a, b in out:
            if hb <= a or ha >= b:
                nxt.append((a, b))
                continue
            if a < ha:
                nxt.append((a, ha))
            if hb < b:
                nxt.append((hb, b))
        out = nxt
    return tuple(out)


@functools.lru_cache(maxsize=64)
def _noise_indices(scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    # the samples of the reference and feedback noise windows (read-only, cached per scenario)
    out = tuple(np.flatnonzero(scenario._mask(w)) for w in (scenario.reference_noise_windows,
                                                             scenario.feedback_noise_windows))
    for a in out:
        a.setflags(write=False)
    return out
