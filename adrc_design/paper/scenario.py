"""The paper's demonstration scenario: its reference (Fig. 3), events, noise and error windows.

Built from :mod:`adrc_design.paper.constants` on the generic :class:`sim.scenario.Scenario`.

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

Error windows: those of :class:`sim.scenario.Scenario`, with the reference's boundaries at 0, T,
2.8 T and 3.8 T, the tracking period ending at 3.8 T, a 2 us guard after every boundary (about
9 / wc of the paper tuning) and 10 us after every disturbance step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.scenario import Scenario

from . import constants as C

__all__ = ["PaperReference", "paper_scenario"]


@dataclass(frozen=True)
class PaperReference:
    """The paper's Fig. 3 reference as we reproduce it (see the module docstring).

    Parameters
    ----------
    amplitude : float
        Peak value in reference units, in (0, 1] (paper: 0.7).
    frequency : float
        Oscillation frequency in Hz (paper: 20 kHz); sets the segment lengths. > 0.
    """

    amplitude: float = C.AMPLITUDE
    frequency: float = C.FREQUENCY

    #: names of the segments starting at :attr:`boundaries` (figures label them)
    segment_names = ("A", "B", "C", "quiescent")

    def __post_init__(self) -> None:
        for name in ("amplitude", "frequency"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
                raise TypeError(f"{name} must be a real number, got {type(v).__name__}")
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        if self.amplitude > 1:
            raise ValueError(f"amplitude must be in (0, 1], got {self.amplitude!r}")
        object.__setattr__(self, "amplitude", float(self.amplitude))
        object.__setattr__(self, "frequency", float(self.frequency))

    @property
    def period(self) -> float:
        """Reference period ``1 / frequency`` in s."""
        return 1.0 / self.frequency

    @property
    def boundaries(self) -> tuple[float, float, float, float]:
        """Segment boundaries (A, B, C start; quiescent start) in s: 0, T, 2.8 T, 3.8 T."""
        T = self.period
        return (0.0, T, 2.8 * T, 3.8 * T)

    @property
    def tracking_end(self) -> float:
        """Start of the quiescent period, 3.8 T (s)."""
        return self.boundaries[3]

    def __call__(self, t: np.ndarray) -> np.ndarray:
        """The gap-free reference at times ``t``.

        Parameters
        ----------
        t : array_like
            Times in s.

        Returns
        -------
        ndarray
            Same shape as ``t``.
        """
        t = np.asarray(t, dtype=float)
        a, w = self.amplitude, 2 * math.pi * self.frequency
        t0, t1, t2, t3 = self.boundaries
        r = np.zeros_like(t)
        m = (t >= t0) & (t < t1)
        r[m] = a * _ramp((t[m] - t0) / (t1 - t0)) * np.sin(w * (t[m] - t0))
        m = (t >= t1) & (t < t2)
        tau = t[m] - t1
        r[m] = a * (1.0 - _smoothstep(tau / (t2 - t1))) * np.sin(w * tau)
        m = (t >= t2) & (t < t3)
        r[m] = a * np.sin(0.5 * w * (t[m] - t2)) ** 4
        return r

    def derivatives(self, t: np.ndarray, order: int) -> np.ndarray:
        """``[r, r', ..., r^(order)]`` at times ``t``, analytically (no finite differences).

        Each segment is a polynomial envelope times a sinusoid (segment C:
        ``sin^4(x / 2) = (3 - 4 cos x + cos 2x) / 8``), differentiated with the Leibniz rule;
        the envelopes (ramp ``E``, smoothstep ``S``) are piecewise polynomials differentiated
        exactly. At a boundary the derivative is the right-hand one (the segment starting
        there); ``r``, ``r'`` and ``r''`` are continuous at every boundary.

        Parameters
        ----------
        t : array_like
            Times in s.
        order : int
            Highest derivative, >= 0.

        Returns
        -------
        ndarray
            Shape ``(order + 1,) + shape(t)``; row 0 equals :meth:`__call__`.

        Raises
        ------
        ValueError
            ``order`` is not an integer >= 0.
        """
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 0:
            raise ValueError(f"order must be an integer >= 0, got {order!r}")
        t = np.asarray(t, dtype=float)
        a, w = self.amplitude, 2 * math.pi * self.frequency
        t0, t1, t2, t3 = self.boundaries
        out = np.zeros((order + 1,) + t.shape)
        # segment A: a E(tau / T) sin(w tau)
        m = (t >= t0) & (t < t1)
        out[:, m] = a * _envelope_times_sine(t[m] - t0, t1 - t0, _RAMP_PIECES, w, order)
        # segment B: a (1 - S(tau / L)) sin(w tau)
        m = (t >= t1) & (t < t2)
        out[:, m] = a * _envelope_times_sine(t[m] - t1, t2 - t1, _DECAY_PIECES, w, order)
        # segment C: a sin^4(w tau / 2) = a (3 - 4 cos(w tau) + cos(2 w tau)) / 8
        m = (t >= t2) & (t < t3)
        tau = t[m] - t2
        for j in range(order + 1):
            val = (-4.0 * w**j * np.cos(w * tau + j * math.pi / 2)
                   + (2 * w) ** j * np.cos(2 * w * tau + j * math.pi / 2)) / 8.0
            out[j, m] = a * (val + (3.0 / 8.0 if j == 0 else 0.0))
        return out


def paper_scenario(*, amplitude: float = C.AMPLITUDE, frequency: float = C.FREQUENCY,
                   **changes: Any) -> Scenario:
    """The paper's scenario, optionally with some settings changed.

    Parameters
    ----------
    amplitude : float
        Reference amplitude (paper: 0.7); also the divisor of the error figures.
    frequency : float
        Reference frequency in Hz (paper: 20 kHz).
    **changes
        Other :class:`sim.scenario.Scenario` fields (``h``, ``duration``, ``reference_gaps``,
        ``noise_amplitude``, ``seed``, ...).

    Returns
    -------
    sim.scenario.Scenario
    """
    fields = dict(h=C.H, duration=C.DURATION, reference_gaps=C.REFERENCE_GAPS,
                  input_disturbance=C.INPUT_DISTURBANCE, noise_amplitude=C.NOISE_AMPLITUDE,
                  noise_distribution=C.NOISE_DISTRIBUTION,
                  reference_noise_windows=C.REFERENCE_NOISE_WINDOWS,
                  feedback_noise_windows=C.FEEDBACK_NOISE_WINDOWS,
                  disturbance_window=C.DISTURBANCE_WINDOW, boundary_guard=C.BOUNDARY_GUARD)
    if "reference" in changes:
        raise TypeError("paper_scenario() builds its own reference: pass amplitude and frequency")
    fields.update(changes)
    return Scenario(reference=PaperReference(amplitude=amplitude, frequency=frequency), **fields)


def _envelope_times_sine(tau, length, pieces, w, order):
    """Derivatives 0..order of ``E(tau / length) sin(w tau)`` (Leibniz rule).

    ``pieces`` is a list of ``(x_start, x_end, Polynomial)`` in ``x = tau / length``.
    """
    from math import comb

    x = tau / length
    env = np.zeros((order + 1,) + x.shape)
    for lo, hi, poly in pieces:
        sel = (x >= lo) & (x < hi) if hi < 1.0 else (x >= lo)
        for j in range(order + 1):
            env[j, sel] = poly.deriv(j)(x[sel]) / length**j if j else poly(x[sel])
    sines = [w**j * np.sin(w * tau + j * math.pi / 2) for j in range(order + 1)]
    return np.array([sum(comb(m, j) * env[j] * sines[m - j] for j in range(m + 1))
                     for m in range(order + 1)])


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


def _envelope_pieces():
    """The ramp ``E`` and the decay ``1 - S`` as piecewise polynomials in ``x`` (for derivatives)."""
    from numpy.polynomial import Polynomial as Poly

    c = _RAMP_C
    integ = Poly([0.0, 0.0, 0.0, 0.0, 2.5, -3.0, 1.0])  # y^6 - 3 y^5 + 2.5 y^4
    rising = c * integ(Poly([0.0, 1.0 / c])) / (1.0 - c)
    middle = Poly([0.5 * c - c, 1.0]) / (1.0 - c)
    falling = ((1.0 - c) - c * integ(Poly([1.0 / c, -1.0 / c]))) / (1.0 - c)
    ramp = [(0.0, c, rising), (c, 1.0 - c, middle), (1.0 - c, 1.0, falling)]
    smooth = Poly([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])
    decay = [(0.0, 1.0, 1.0 - smooth)]
    return ramp, decay


_RAMP_PIECES, _DECAY_PIECES = _envelope_pieces()
