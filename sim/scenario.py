"""The paper's test scenario: reference (Fig. 3), disturbance and noise events, error windows.

Everything is sampled at the controller sample time ``h``: sample ``k`` is time ``k h``; the
controller reads the reference and the measurement at ``k h`` and its output (and the input
disturbance) is held over ``[k h, (k+1) h)``.

Reference (our design reproducing the paper's description of Fig. 3: within +-1, amplitude 0.7,
20 kHz content, transient segments that trace nested minor loops, then quiescent). With
``T = 1 / frequency`` (50 us at 20 kHz) and ``a = amplitude``:

* segment A, ``[0, T)``: ``a E(t / T) sin(w t)``: the oscillation builds up from rest (and from
  the demagnetized hysteresis state) to the full amplitude. ``E`` is a ramp from 0 to 1 with
  rounded ends (slope profile ``min(S(x/c), S((1-x)/c))``, ``S`` the quintic smoothstep
  ``6x^5 - 15x^4 + 10x^3``, ``c = 0.2``), so the reference is C2 at the start: the actuator
  force it needs is continuous.
* segment B, ``[T, 2.8 T)``: ``a (1 - S(tau / 1.8 T)) sin(w tau)``: the amplitude decays smoothly
  to zero; successive extrema +0.69, -0.46, +0.12, -0.0003 (at a = 0.7): concentric nested minor
  loops closing onto the demagnetized state.
* segment C, ``[2.8 T, 3.8 T)``: ``a sin^4(w tau / 2)``: a positive excursion 0 -> a -> 0, an
  asymmetric minor loop (first-order reversal curve from the demagnetized state).
* quiescent ``r = 0`` from ``3.8 T`` (190 us) to the end (500 us).

Why this shape: the plant needs the control ``u_ref = (r'' + wn^2 v) / b``, about
``(1 - w^2/wn^2) r = 0.11 r`` for a 20 kHz sine (just below the 21.2 kHz resonance) but the full
``r`` for slow offsets and large values for fast envelope changes; with the paper's +-0.5 input
disturbance and +-1 saturation, ``|u_ref|`` must stay below ~0.5. The design keeps ``|u_ref|``
(hysteresis-free) below 0.28 in A, 0.21 in B and 0.49 in C, and is C2 except at the one-sample
gaps. (A 20 kHz sine switched on at full amplitude from rest would ask ~8 control units of the
paper-tuned loop.)

Segment boundaries are at 0, 50, 140 and 190 us, where the paper reports "single computation
period gaps in the reference signal simulation" (its Fig. 5 impulses). With
``reference_gaps=True`` (the default, so that the paper's max error can be reproduced) the sample
at each boundary repeats the previous sample (a one-sample hold; ``r[-1] = 0``). At 50 us the
reference moves at its peak slope ``a w``, so that hold is a one-sample error of
``a w h = 8.8e-4`` (paper: max error ~8e-4); at 0, 140 and 190 us our reference is flat, so those
holds change nothing. Set ``reference_gaps=False`` for a clean reference.

Events (paper Section IV; times in us):

* input disturbance (added to the applied control at the actuator input, control units): level
  +0.5 from 20, back to 0 at 40, -0.5 from 250 to the end (steps of +-0.5, "50 % power");
* output disturbance: none by default (``output_disturbance`` takes the same (time, level) form);
* noise, amplitude 1e-6 reference units, zero mean, uniform on [-1e-6, 1e-6] by default ("+-1e-6";
  ``noise_distribution='gaussian'`` uses that as the standard deviation): on the reference during
  [300, 325) and [400, 425), on the feedback during [350, 375) and [400, 425). The two sources use
  separate generators spawned from ``seed`` (``numpy.random.SeedSequence``).

Error windows (:meth:`Scenario.windows`, all half-open ``[start, end)``):

* ``nominal``: the tracking period [0, 190) minus the disturbance windows and minus a guard of
  ``boundary_guard`` (2 us, about 9 / wc of the paper tuning) after every segment boundary
  (including t = 0: the start from rest);
* ``disturbance``: ``[t_d, t_d + disturbance_window)`` (10 us) after every disturbance event;
* ``noise``: the union of the noise windows;
* ``quiescent``: [190, end) minus disturbance and noise windows;
* ``max``: the whole run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

__all__ = ["Scenario", "ScenarioSignals"]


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
    """The paper's demonstration scenario (defaults) or a variant of it.

    Parameters
    ----------
    h : float
        Controller sample time in s (paper: 10 ns). > 0.
    duration : float
        Simulated time in s (paper: 500 us). Must be a whole number of samples.
    amplitude : float
        Reference amplitude (paper: 0.7). In (0, 1].
    frequency : float
        Reference frequency in Hz (paper: 20 kHz); sets the segment lengths (see module doc).
    reference_gaps : bool
        One-sample hold at every segment boundary, as in the paper's reference (default True).
    input_disturbance : sequence of (time, level)
        Input-disturbance level (control units) from each time on.
    output_disturbance : sequence of (time, level)
        Output-disturbance level (reference units) from each time on.
    noise_amplitude : float
        Noise amplitude (paper: 1e-6 reference units). >= 0.
    noise_distribution : {'uniform', 'gaussian'}
        Uniform on ``[-a, a]`` or Gaussian with standard deviation ``a``.
    reference_noise_windows, feedback_noise_windows : sequence of (start, end)
        Where each noise source is on.
    seed : int
        Seed of the noise generators (>= 0).
    disturbance_window : float
        Length of each disturbance error window (s).
    boundary_guard : float
        Guard after each segment boundary excluded from the nominal window (s).
    error_scale : float
        Divisor of the error figures (paper: 0.7, the amplitude).
    """

    h: float = 1e-8
    duration: float = 500e-6
    amplitude: float = 0.7
    frequency: float = 20e3
    reference_gaps: bool = True
    input_disturbance: tuple = ((20e-6, 0.5), (40e-6, 0.0), (250e-6, -0.5))
    output_disturbance: tuple = ()
    noise_amplitude: float = 1e-6
    noise_distribution: str = "uniform"
    reference_noise_windows: tuple = ((300e-6, 325e-6), (400e-6, 425e-6))
    feedback_noise_windows: tuple = ((350e-6, 375e-6), (400e-6, 425e-6))
    seed: int = 0
    disturbance_window: float = 10e-6
    boundary_guard: float = 2e-6
    error_scale: float = 0.7

    def __post_init__(self) -> None:
        for name in ("h", "duration", "frequency", "disturbance_window", "boundary_guard", "error_scale"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise TypeError(f"{name} must be a real number")
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if not (math.isfinite(self.amplitude) and 0 < self.amplitude <= 1):
            raise ValueError(f"amplitude must be in (0, 1], got {self.amplitude!r}")
        n = self.duration / self.h
        if abs(n - round(n)) > 1e-6 * max(1.0, n) or round(n) < 2:
            raise ValueError(
                f"duration must be a whole number (>= 2) of samples h; duration/h = {n!r}")
        if not (math.isfinite(self.noise_amplitude) and self.noise_amplitude >= 0):
            raise ValueError(f"noise_amplitude must be finite and >= 0, got {self.noise_amplitude!r}")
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
    @classmethod
    def paper(cls, **changes: Any) -> "Scenario":
        """The paper's scenario (the defaults), optionally with ``changes``."""
        return cls(**changes)

    def replace(self, **changes: Any) -> "Scenario":
        """Copy with ``changes`` (validated)."""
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
    def period(self) -> float:
        """Reference period ``1 / frequency`` in s."""
        return 1.0 / self.frequency

    @property
    def segment_times(self) -> tuple[float, float, float, float]:
        """Segment boundaries (A, B, C start; quiescent start) in s: 0, T, 2.8 T, 3.8 T."""
        T = self.period
        return (0.0, T, 2.8 * T, 3.8 * T)

    @property
    def tracking_end(self) -> float:
        """End of the transient (tracking) period, start of the quiescent one (s)."""
        return self.segment_times[3]

    def time(self) -> np.ndarray:
        """Sample times ``k h``."""
        return np.arange(self.n_steps) * self.h

    def _index(self, t: float) -> int:
        # first sample at or after t (tolerant to float round-off in t / h)
        return int(min(self.n_steps, max(0, math.ceil(t / self.h - 1e-9))))

    # -------------------------------------------------------------- signals
    def reference_continuous(self, t: np.ndarray) -> np.ndarray:
        """The gap-free reference evaluated at arbitrary times ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        a, w, T = self.amplitude, 2 * math.pi * self.frequency, self.period
        t0, t1, t2, t3 = self.segment_times
        r = np.zeros_like(t)
        m = (t >= t0) & (t < t1)
        r[m] = a * _ramp((t[m] - t0) / (t1 - t0)) * np.sin(w * (t[m] - t0))
        m = (t >= t1) & (t < t2)
        tau = t[m] - t1
        r[m] = a * (1.0 - _smoothstep(tau / (t2 - t1))) * np.sin(w * tau)
        m = (t >= t2) & (t < t3)
        r[m] = a * np.sin(0.5 * w * (t[m] - t2)) ** 4
        return r

    def reference(self) -> np.ndarray:
        """The commanded reference at the samples (with the one-sample gaps if enabled)."""
        t = self.time()
        r = self.reference_continuous(t)
        if self.reference_gaps:
            for tb in self.segment_times:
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
        """Input disturbance (control units) per sample."""
        return self._levels(self.input_disturbance)

    def output_disturbance_signal(self) -> np.ndarray:
        """Output disturbance (reference units) per sample."""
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
        """
        seed = self.seed if seed is None else seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
        g_ref, g_fb = (np.random.default_rng(s) for s in np.random.SeedSequence(int(seed)).spawn(2))
        a, n = self.noise_amplitude, self.n_steps
        out = []
        for g, windows in ((g_ref, self.reference_noise_windows), (g_fb, self.feedback_noise_windows)):
            on = self._mask(windows)
            x = np.zeros(n)
            # draw only the samples inside the windows (in time order)
            if self.noise_distribution == "uniform":
                x[on] = g.uniform(-a, a, int(on.sum()))
            else:
                x[on] = a * g.standard_normal(int(on.sum()))
            out.append(x)
        return out[0], out[1]

    def signals(self, seed: int | None = None) -> ScenarioSignals:
        """All sampled signals of the scenario (see :class:`ScenarioSignals`)."""
        n_ref, n_fb = self.noise(seed)
        return ScenarioSignals(
            t=self.time(), r=self.reference(), d_in=self.input_disturbance_signal(),
            d_out=self.output_disturbance_signal(), n_ref=n_ref, n_fb=n_fb)

    # -------------------------------------------------------------- windows
    def windows(self) -> dict[str, tuple[tuple[float, float], ...]]:
        """The error-figure windows (s), clipped to the run; see the module docstring."""
        end = self.duration
        events = sorted({t for t, _ in self.input_disturbance + self.output_disturbance})
        dist = tuple((t, min(end, t + self.disturbance_window)) for t in events if t < end)
        guards = tuple((tb, min(end, tb + self.boundary_guard)) for tb in self.segment_times if tb < end)
        noise = tuple(sorted(set(self.reference_noise_windows + self.feedback_noise_windows)))
        noise = tuple((a, min(b, end)) for a, b in noise if a < end)
        nominal = _subtract(((0.0, min(self.tracking_end, end)),), dist + guards)
        quiet = _subtract(((self.tracking_end, end),), dist + noise) if self.tracking_end < end else ()
        return {"nominal": nominal, "disturbance": dist, "noise": noise, "quiescent": quiet,
                "max": ((0.0, end),)}

    def window_masks(self) -> dict[str, np.ndarray]:
        """Boolean sample masks of :meth:`windows`."""
        return {name: self._mask(w) for name, w in self.windows().items()}


def _smoothstep(x: np.ndarray) -> np.ndarray:
    """Quintic smoothstep ``6x^5 - 15x^4 + 10x^3`` on [0, 1] (C2 at both ends)."""
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)


_RAMP_C = 0.2


def _ramp(x: np.ndarray) -> np.ndarray:
    """Ramp 0 -> 1 on [0, 1] whose slope rises and falls as the smoothstep over ``c = 0.2``."""
    c = _RAMP_C
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)

    def integral(y):  # integral of the smoothstep from 0 to y
        return y**6 - 3.0 * y**5 + 2.5 * y**4

    g = np.where(x < c, c * integral(x / c),
                 np.where(x > 1.0 - c, (1.0 - c) - c * integral((1.0 - x) / c), 0.5 * c + (x - c)))
    return g / (1.0 - c)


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
