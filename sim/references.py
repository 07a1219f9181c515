"""Generic reference signals for :class:`sim.scenario.Scenario`.

Each kind is a frozen (hashable) dataclass following the :class:`sim.scenario.Reference`
protocol: a callable ``r(t)``, its ``amplitude`` (the default divisor of the error figures),
the ``boundaries`` where its shape changes (the scenario places its one-sample gaps and the
nominal window's guards there) and the ``tracking_end`` where a quiescent period starts.
Each also gives ``peak_rate``, the largest ``|dr/dt|`` (a bound for the multisine): a
one-sample hold of the reference costs about ``peak_rate * h``.

Kinds
-----
:class:`SineReference`
    ``offset + a sin(2 pi f t + phase)``.
:class:`TriangleReference`
    The raster scan of scanning-probe microscopy: constant-speed strokes between
    ``offset - a`` and ``offset + a``, optionally with rounded turnarounds (constant
    acceleration over a fraction of each stroke), starting at ``offset`` upwards.
:class:`StepsReference`
    Piecewise-constant levels, each change either ideal or a quintic-smoothstep transition.
:class:`MultisineReference`
    A sum of sines (Schroeder phases by default, for a low crest factor; Schroeder 1970,
    "Synthesis of low-peak-factor signals and binary sequences with low autocorrelation").
:class:`ChirpReference`
    A sine sweep from ``f0`` to ``f1`` over ``sweep_time`` (linear or logarithmic), then
    quiescent.
:class:`SampledReference`
    A sampled signal (a file), evaluated at the controller samples by linear interpolation
    or a zero-order hold; :func:`sampled_events` turns a sampled disturbance into the
    scenario's ``(time, level)`` events.

The periodic kinds (sine, triangle, multisine) take an optional smooth start and stop: with
``ramp > 0`` the signal about ``offset`` is multiplied by an envelope rising from 0 to 1 over
``[0, ramp)`` (the quintic smoothstep ``6x^5 - 15x^4 + 10x^3``, C2 at both ends) and, with a
``stop`` time, falling back to 0 over ``[stop - ramp, stop)``; from ``stop`` on the reference
is ``offset`` and the quiescent period begins. A reference that starts away from rest (a sine
at full amplitude, the triangle's stroke) asks the plant for a step in velocity at ``t = 0``.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "SineReference",
    "TriangleReference",
    "StepsReference",
    "MultisineReference",
    "ChirpReference",
    "SampledReference",
    "sampled_events",
    "smoothstep",
    "schroeder_phases",
]


# --- validation (sim imports nothing of the toolkit) ------------------------------------
def _real(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def _positive(name, value):
    v = _real(name, value)
    if not v > 0:
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return v


def _nonneg(name, value):
    v = _real(name, value)
    if not v >= 0:
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    return v


def _reals(name, values, *, min_len=1):
    try:
        out = tuple(_real(f"{name}[{i}]", v) for i, v in enumerate(values))
    except TypeError as exc:
        if "must be a real number" in str(exc):
            raise
        raise TypeError(f"{name} must be a sequence of real numbers") from None
    if len(out) < min_len:
        raise ValueError(f"{name} must have at least {min_len} value(s), got {len(out)}")
    return out


def _set(obj, name, value):
    object.__setattr__(obj, name, value)


def smoothstep(x) -> np.ndarray:
    """Quintic smoothstep ``6x^5 - 15x^4 + 10x^3`` on ``[0, 1]``, 0 below and 1 above.

    Parameters
    ----------
    x : array_like
        Argument.

    Returns
    -------
    numpy.ndarray
        Values in ``[0, 1]``; first and second derivatives vanish at both ends.
    """
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    return x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)


def schroeder_phases(count: int) -> tuple:
    """Schroeder's phases ``-pi k (k - 1) / count`` (rad) for ``count`` equal-amplitude tones.

    Parameters
    ----------
    count : int
        Number of tones (>= 1).

    Returns
    -------
    tuple of float
        One phase per tone, in rad (Schroeder 1970).
    """
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise ValueError(f"count must be an integer >= 1, got {count!r}")
    return tuple(-math.pi * k * (k - 1) / count for k in range(1, count + 1))


class _Envelope:
    """Smooth start/stop shared by the periodic kinds (fields ``ramp`` and ``stop``)."""

    def _check_envelope(self):
        _set(self, "ramp", _nonneg("ramp", self.ramp))
        if self.stop is not None:
            _set(self, "stop", _positive("stop", self.stop))
            if self.ramp > 0 and 2 * self.ramp > self.stop:
                raise ValueError(f"stop must be >= 2 ramp (fade in, then out), got stop = "
                                 f"{self.stop!r}, ramp = {self.ramp!r}")

    def _envelope(self, t):
        e = np.ones_like(t)
        if self.ramp > 0:
            e = smoothstep(t / self.ramp)
            if self.stop is not None:
                e = e * smoothstep((self.stop - t) / self.ramp)
        if self.stop is not None:
            e = np.where(t >= self.stop, 0.0, e)
        return np.where(t < 0, 0.0, e)

    @property
    def tracking_end(self):
        """Start of the quiescent period (``stop``), or None (s)."""
        return self.stop

    def _edges(self, extra=()):
        pts = {0.0, *extra}
        if self.stop is not None:
            pts.add(float(self.stop))
            pts = {p for p in pts if p <= self.stop}
        return tuple(sorted(pts))


# --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SineReference(_Envelope):
    """``offset + a sin(2 pi f t + phase)`` with an optional smooth start and stop.

    Parameters
    ----------
    amplitude : float
        ``a`` in reference units, > 0.
    frequency : float
        ``f`` in Hz, > 0.
    offset : float
        Centre of the oscillation (reference units).
    phase_deg : float
        Phase at ``t = 0`` in degrees.
    ramp : float
        Length of the smooth start (and stop) in s, >= 0 (0: none).
    stop : float or None
        End of the tracking period (s); the reference is ``offset`` from then on.
    """

    amplitude: float
    frequency: float
    offset: float = 0.0
    phase_deg: float = 0.0
    ramp: float = 0.0
    stop: float | None = None

    def __post_init__(self) -> None:
        _set(self, "amplitude", _positive("amplitude", self.amplitude))
        _set(self, "frequency", _positive("frequency", self.frequency))
        _set(self, "offset", _real("offset", self.offset))
        _set(self, "phase_deg", _real("phase_deg", self.phase_deg))
        self._check_envelope()

    @property
    def boundaries(self) -> tuple:
        """Shape changes (s): the start, the end of the ramp and the stop."""
        return self._edges((self.ramp,) if self.ramp > 0 else ())

    @property
    def peak_rate(self) -> float:
        """Largest ``|dr/dt|`` of the steady oscillation, ``2 pi f a`` (units/s)."""
        return 2 * math.pi * self.frequency * self.amplitude

    def __call__(self, t) -> np.ndarray:
        """The reference at times ``t`` (s).

        Parameters
        ----------
        t : array_like
            Times in s.

        Returns
        -------
        numpy.ndarray
        """
        t = np.asarray(t, dtype=float)
        w = 2 * math.pi * self.frequency
        return self.offset + self.amplitude * self._envelope(t) * np.sin(
            w * t + math.radians(self.phase_deg))


@dataclass(frozen=True)
class TriangleReference(_Envelope):
    """Raster-scan triangle: constant-speed strokes between ``offset - a`` and ``offset + a``.

    It starts at ``offset`` moving up; the turnarounds are at ``T/4 + k T/2`` (``T = 1/f``).
    With ``rounding = rho > 0`` each turnaround takes ``tau = rho T/2`` at constant
    acceleration (the velocity ramps linearly from ``+V`` to ``-V``), so the reference is C1;
    the stroke speed is ``V = 4 a / (T - tau)`` so that the peaks stay at ``offset +- a``.

    Parameters
    ----------
    amplitude : float
        ``a`` in reference units, > 0.
    frequency : float
        Line frequency ``f`` in Hz (one up and one down stroke per period), > 0.
    offset : float
        Centre of the scan (reference units).
    rounding : float
        Fraction of each stroke spent turning around, in ``[0, 1]`` (0: sharp corners).
    ramp : float
        Length of the smooth start (and stop) in s, >= 0 (0: none).
    stop : float or None
        End of the tracking period (s); the reference is ``offset`` from then on.
    """

    amplitude: float
    frequency: float
    offset: float = 0.0
    rounding: float = 0.0
    ramp: float = 0.0
    stop: float | None = None

    def __post_init__(self) -> None:
        _set(self, "amplitude", _positive("amplitude", self.amplitude))
        _set(self, "frequency", _positive("frequency", self.frequency))
        _set(self, "offset", _real("offset", self.offset))
        rho = _nonneg("rounding", self.rounding)
        if rho > 1:
            raise ValueError(f"rounding must be in [0, 1], got {self.rounding!r}")
        _set(self, "rounding", rho)
        self._check_envelope()

    @property
    def period(self) -> float:
        """``T = 1 / frequency`` (s)."""
        return 1.0 / self.frequency

    @property
    def peak_rate(self) -> float:
        """The stroke speed ``V = 4 a / (T - tau)`` (units/s)."""
        T = self.period
        return 4.0 * self.amplitude / (T - self.rounding * T / 2)

    @property
    def boundaries(self) -> tuple:
        """The start and every turnaround (s), up to ``stop`` (or 1000 periods)."""
        T = self.period
        end = self.stop if self.stop is not None else 1000 * T
        turns = np.arange(T / 4, end, T / 2)
        return self._edges(tuple(float(v) for v in turns))

    def __call__(self, t) -> np.ndarray:
        """The reference at times ``t`` (s).

        Parameters
        ----------
        t : array_like
            Times in s.

        Returns
        -------
        numpy.ndarray
        """
        t = np.asarray(t, dtype=float)
        T = self.period
        tau = self.rounding * T / 2
        a = self.amplitude
        V = self.peak_rate
        p = np.mod(t + T / 4, T)  # phase from the bottom turnaround
        upper = p >= T / 2
        q = np.where(upper, p - T / 2, p)  # position along one stroke
        x = np.empty_like(q)
        if tau > 0:
            acc = q < tau / 2
            dec = q > T / 2 - tau / 2
            mid = ~(acc | dec)
            x[acc] = -a + V * q[acc] ** 2 / tau
            x[dec] = a - V * (T / 2 - q[dec]) ** 2 / tau
            x[mid] = -a + V * tau / 4 + V * (q[mid] - tau / 2)
        else:
            x = -a + V * q
        x = np.where(upper, -x, x)
        return self.offset + self._envelope(t) * x


@dataclass(frozen=True)
class StepsReference:
    """Piecewise-constant levels: ``levels[i]`` from ``times[i]`` on (0 before the first).

    Parameters
    ----------
    times : sequence of float
        Times of the changes (s), >= 0 and strictly increasing.
    levels : sequence of float
        The level from each time on (reference units), one per time; not all zero.
    rise_time : float
        Length of each transition (s), >= 0; 0 gives ideal steps, > 0 a quintic-smoothstep
        move (C2) over ``[times[i], times[i] + rise_time)``, shorter than the gap to the next
        change.
    tracking_end : float or None
        Start of the quiescent period (s), or None.
    """

    times: tuple
    levels: tuple
    rise_time: float = 0.0
    tracking_end: float | None = None

    def __post_init__(self) -> None:
        times = _reals("times", self.times)
        levels = _reals("levels", self.levels)
        if len(times) != len(levels):
            raise ValueError(f"times and levels must have the same length, got {len(times)} "
                             f"and {len(levels)}")
        if any(v < 0 for v in times) or any(b <= a for a, b in zip(times, times[1:])):
            raise ValueError(f"times must be >= 0 and strictly increasing, got {list(times)}")
        if not any(levels):
            raise ValueError("levels must not all be zero (the amplitude would be 0)")
        rise = _nonneg("rise_time", self.rise_time)
        gaps = [b - a for a, b in zip(times, times[1:])]
        if rise > 0 and gaps and rise > min(gaps):
            raise ValueError(f"rise_time must not exceed the shortest interval between changes "
                             f"({min(gaps)!r} s), got {rise!r}")
        _set(self, "times", times)
        _set(self, "levels", levels)
        _set(self, "rise_time", rise)
        if self.tracking_end is not None:
            _set(self, "tracking_end", _positive("tracking_end", self.tracking_end))

    @property
    def amplitude(self) -> float:
        """The largest ``|level|`` (reference units)."""
        return float(max(abs(v) for v in self.levels))

    @property
    def boundaries(self) -> tuple:
        """The start and every change (s)."""
        return tuple(sorted({0.0, *self.times}))

    @property
    def peak_rate(self) -> float:
        """Largest ``|dr/dt|``: ``inf`` for ideal steps, else ``15/8`` of the largest change
        over the rise time (the smoothstep's peak slope)."""
        prev = (0.0, *self.levels[:-1])
        jump = max(abs(b - a) for a, b in zip(prev, self.levels))
        return math.inf if self.rise_time == 0 else 15.0 / 8.0 * jump / self.rise_time

    def __call__(self, t) -> np.ndarray:
        """The reference at times ``t`` (s).

        Parameters
        ----------
        t : array_like
            Times in s.

        Returns
        -------
        numpy.ndarray
        """
        t = np.asarray(t, dtype=float)
        levels = np.array((0.0, *self.levels))
        # index of the change in force at t (0: before the first); transitions never overlap
        k = np.searchsorted(np.array(self.times), t, side="right")
        r = levels[k]
        if self.rise_time > 0:
            moving = k > 0
            start = np.array(self.times)[np.maximum(k - 1, 0)]
            x = (t - start) / self.rise_time
            moving &= x < 1.0
            lo, hi = levels[np.maximum(k - 1, 0)], levels[k]
            r = np.where(moving, lo + (hi - lo) * smoothstep(x), r)
        return r


@dataclass(frozen=True)
class MultisineReference(_Envelope):
    """``offset + sum_i a_i sin(2 pi f_i t + phi_i)`` with an optional smooth start and stop.

    Parameters
    ----------
    frequencies : sequence of float
        Tone frequencies ``f_i`` in Hz, > 0.
    amplitudes : sequence of float
        Tone amplitudes ``a_i`` (reference units), > 0, one per tone.
    phases_deg : sequence of float or None
        Tone phases in degrees; None gives Schroeder's phases (:func:`schroeder_phases`).
    offset : float
        Mean value (reference units).
    ramp : float
        Length of the smooth start (and stop) in s, >= 0.
    stop : float or None
        End of the tracking period (s).
    """

    frequencies: tuple
    amplitudes: tuple
    phases_deg: tuple | None = None
    offset: float = 0.0
    ramp: float = 0.0
    stop: float | None = None

    def __post_init__(self) -> None:
        f = _reals("frequencies", self.frequencies)
        a = _reals("amplitudes", self.amplitudes)
        if len(f) != len(a):
            raise ValueError(f"frequencies and amplitudes must have the same length, got "
                             f"{len(f)} and {len(a)}")
        if any(v <= 0 for v in f) or any(v <= 0 for v in a):
            raise ValueError("frequencies and amplitudes must all be > 0")
        if self.phases_deg is None:
            ph = tuple(math.degrees(p) for p in schroeder_phases(len(f)))
        else:
            ph = _reals("phases_deg", self.phases_deg)
            if len(ph) != len(f):
                raise ValueError(f"phases_deg must have one value per tone ({len(f)}), got "
                                 f"{len(ph)}")
        _set(self, "frequencies", f)
        _set(self, "amplitudes", a)
        _set(self, "phases_deg", ph)
        _set(self, "offset", _real("offset", self.offset))
        self._check_envelope()

    @property
    def amplitude(self) -> float:
        """``sum_i a_i``, a bound on ``|r - offset|`` (reference units)."""
        return float(sum(self.amplitudes))

    @property
    def peak_rate(self) -> float:
        """``sum_i 2 pi f_i a_i``, a bound on ``|dr/dt|`` (units/s)."""
        return float(sum(2 * math.pi * f * a for f, a in zip(self.frequencies, self.amplitudes)))

    @property
    def boundaries(self) -> tuple:
        """The start, the end of the ramp and the stop (s)."""
        return self._edges((self.ramp,) if self.ramp > 0 else ())

    def __call__(self, t) -> np.ndarray:
        """The reference at times ``t`` (s).

        Parameters
        ----------
        t : array_like
            Times in s.

        Returns
        -------
        numpy.ndarray
        """
        t = np.asarray(t, dtype=float)
        s = np.zeros_like(t)
        for f, a, p in zip(self.frequencies, self.amplitudes, self.phases_deg):
            s = s + a * np.sin(2 * math.pi * f * t + math.radians(p))
        return self.offset + self._envelope(t) * s


@dataclass(frozen=True)
class ChirpReference:
    """A sine sweep ``offset + a E(t) sin(phi(t))`` from ``f0`` to ``f1`` over ``sweep_time``.

    ``phi(t) = 2 pi (f0 t + (f1 - f0) t^2 / (2 T))`` for the linear sweep and
    ``2 pi f0 T (K^(t/T) - 1) / ln K`` with ``K = f1/f0`` for the logarithmic one; ``E`` is the
    smooth start and stop of ``ramp`` (1 when ``ramp = 0``). From ``sweep_time`` on the
    reference is ``offset`` (the quiescent period).

    Parameters
    ----------
    amplitude : float
        ``a`` in reference units, > 0.
    f0 : float
        Start frequency in Hz, > 0.
    f1 : float
        End frequency in Hz, > 0.
    sweep_time : float
        Sweep length ``T`` in s, > 0.
    method : {'linear', 'logarithmic'}
        Frequency law.
    offset : float
        Centre (reference units).
    ramp : float
        Length of the smooth start and stop in s, >= 0, at most ``sweep_time / 2``.
    """

    amplitude: float
    f0: float
    f1: float
    sweep_time: float
    method: str = "linear"
    offset: float = 0.0
    ramp: float = 0.0

    def __post_init__(self) -> None:
        for name in ("amplitude", "f0", "f1", "sweep_time"):
            _set(self, name, _positive(name, getattr(self, name)))
        if self.method not in ("linear", "logarithmic"):
            raise ValueError(f"method must be 'linear' or 'logarithmic', got {self.method!r}")
        if self.method == "logarithmic" and self.f0 == self.f1:
            raise ValueError("a logarithmic sweep needs f0 != f1")
        _set(self, "offset", _real("offset", self.offset))
        ramp = _nonneg("ramp", self.ramp)
        if 2 * ramp > self.sweep_time:
            raise ValueError(f"ramp must be <= sweep_time / 2, got {ramp!r}")
        _set(self, "ramp", ramp)

    @property
    def tracking_end(self) -> float:
        """The end of the sweep (s)."""
        return self.sweep_time

    @property
    def boundaries(self) -> tuple:
        """The start, the end of the ramp and the end of the sweep (s)."""
        pts = {0.0, self.sweep_time}
        if self.ramp > 0:
            pts.add(self.ramp)
        return tuple(sorted(pts))

    @property
    def peak_rate(self) -> float:
        """``2 pi a max(f0, f1)`` (units/s)."""
        return 2 * math.pi * self.amplitude * max(self.f0, self.f1)

    def instantaneous_frequency(self, t) -> np.ndarray:
        """The sweep's frequency at ``t`` (Hz), ``f1`` after the sweep.

        Parameters
        ----------
        t : array_like
            Times in s.

        Returns
        -------
        numpy.ndarray
        """
        x = np.clip(np.asarray(t, dtype=float) / self.sweep_time, 0.0, 1.0)
        if self.method == "linear":
            return self.f0 + (self.f1 - self.f0) * x
        return self.f0 * (self.f1 / self.f0) ** x

    def __call__(self, t) -> np.ndarray:
        """The reference at times ``t`` (s).

        Parameters
        ----------
        t : array_like
            Times in s.

        Returns
        -------
        numpy.ndarray
        """
        t = np.asarray(t, dtype=float)
        T = self.sweep_time
        if self.method == "linear":
            phi = 2 * math.pi * (self.f0 * t + (self.f1 - self.f0) * t * t / (2 * T))
        else:
            k = self.f1 / self.f0
            phi = 2 * math.pi * self.f0 * T * (np.power(k, t / T) - 1.0) / math.log(k)
        env = np.ones_like(t)
        if self.ramp > 0:
            env = smoothstep(t / self.ramp) * smoothstep((T - t) / self.ramp)
        on = (t >= 0) & (t < T)
        return self.offset + np.where(on, self.amplitude * env * np.sin(phi), 0.0)


# --------------------------------------------------------------------------------------
def _digest(*arrays) -> str:
    h = hashlib.sha1()
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype=float).tobytes())
    return h.hexdigest()


@dataclass(frozen=True)
class SampledReference:
    """A sampled reference (e.g. read from a file), evaluated at any time.

    Between samples the value is interpolated linearly (``interpolation = "linear"``) or held
    (``"hold"``: the last sample at or before ``t``, to within 1e-9 of the sample spacing);
    before the first sample it is the first
    value and after the last the last value. A scenario evaluates it at its samples ``k h``:
    that is the resampling to the controller's sample time (a file sampled faster than ``h``
    is decimated, without filtering).

    Parameters
    ----------
    t : array_like
        Sample times (s), finite and strictly increasing (at least 2).
    r : array_like
        Values (reference units), finite, not all zero unless ``amplitude`` is given.
    interpolation : {'linear', 'hold'}
        Between samples.
    amplitude : float or None
        Divisor of the error figures; default ``max |r|``.
    boundaries : sequence of float
        Times where the shape changes (s); default ``(0.0,)``.
    tracking_end : float or None
        Start of the quiescent period (s), or None.

    Notes
    -----
    Equality and the hash use a digest of the samples (the arrays are read-only copies).
    """

    t: np.ndarray = field(compare=False, repr=False)
    r: np.ndarray = field(compare=False, repr=False)
    interpolation: str = "linear"
    amplitude: float | None = None
    boundaries: tuple = (0.0,)
    tracking_end: float | None = None
    digest: str = field(init=False, default="")

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=float).ravel()
        r = np.array(self.r, dtype=float).ravel()
        if t.shape != r.shape or t.size < 2:
            raise ValueError(f"t and r must be 1-D of the same length >= 2, got {t.size} and "
                             f"{r.size}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(r))):
            raise ValueError("t and r must be finite")
        if np.any(np.diff(t) <= 0):
            raise ValueError("t must be strictly increasing")
        if self.interpolation not in ("linear", "hold"):
            raise ValueError(f"interpolation must be 'linear' or 'hold', got "
                             f"{self.interpolation!r}")
        amp = float(np.max(np.abs(r))) if self.amplitude is None else _positive(
            "amplitude", self.amplitude)
        if not amp > 0:
            raise ValueError("r is zero everywhere: give amplitude (the error figures' divisor)")
        for a, v in (("t", t), ("r", r)):
            v.flags.writeable = False
            _set(self, a, v)
        _set(self, "amplitude", amp)
        _set(self, "boundaries", tuple(sorted(_reals("boundaries", self.boundaries))))
        if self.tracking_end is not None:
            _set(self, "tracking_end", _positive("tracking_end", self.tracking_end))
        _set(self, "digest", _digest(t, r))

    @property
    def peak_rate(self) -> float:
        """Largest ``|dr/dt|`` between samples (units/s; ``inf`` for a held signal that
        changes)."""
        d = np.abs(np.diff(self.r))
        if self.interpolation == "hold":
            return math.inf if np.any(d > 0) else 0.0
        return float(np.max(d / np.diff(self.t)))

    def __call__(self, t) -> np.ndarray:
        """The reference at times ``t`` (s).

        Parameters
        ----------
        t : array_like
            Times in s.

        Returns
        -------
        numpy.ndarray
        """
        t = np.asarray(t, dtype=float)
        if self.interpolation == "linear":
            return np.interp(t, self.t, self.r)
        # a time within round-off of a sample counts as that sample (k h against file times)
        tol = 1e-9 * float(np.min(np.diff(self.t)))
        i = np.clip(np.searchsorted(self.t, t + tol, side="right") - 1, 0, self.t.size - 1)
        return self.r[i]


def sampled_events(t, values, h: float, duration: float, *, interpolation: str = "hold") -> tuple:
    """A sampled signal as the piecewise-constant ``(time, level)`` events of a scenario.

    The signal is evaluated at the controller samples ``k h`` (held or linearly interpolated
    as in :class:`SampledReference`) and one event is emitted where the level changes (and at
    ``t = 0`` when it starts non-zero).

    Parameters
    ----------
    t : array_like
        Sample times (s), strictly increasing.
    values : array_like
        The signal at ``t``.
    h : float
        Controller sample time (s), > 0.
    duration : float
        Scenario length (s), > 0.
    interpolation : {'hold', 'linear'}
        How the signal is read between its samples.

    Returns
    -------
    tuple of (float, float)
        ``(k h, level)`` pairs for :class:`sim.scenario.Scenario` (``input_disturbance`` or
        ``output_disturbance``).
    """
    h = _positive("h", h)
    duration = _positive("duration", duration)
    ref = SampledReference(t, values, interpolation=interpolation,
                           amplitude=1.0)  # amplitude unused here
    n = int(round(duration / h))
    tk = np.arange(n) * h
    v = ref(tk)
    change = np.nonzero(np.diff(v) != 0)[0] + 1
    idx = ([0] if v[0] != 0 else []) + change.tolist()
    return tuple((float(tk[i]), float(v[i])) for i in idx)
