"""Error figures of a closed-loop run, in the paper's form (errors divided by 0.7, in %).

Two error signals, both on the TRUE output ``y = x + d_out`` (not the noisy measurement):

* against the reference: ``e_r = r - y`` with ``r`` the commanded reference (gaps included, no
  noise). At 20 kHz this is dominated by the designed tracking lag of the loop, about
  ``2 w / wc`` of the amplitude (0.7 * 2 * 1.26e5 / 4.44e6 = 0.040, i.e. 5.7 %), which no
  compensator of this bandwidth removes;
* against the ideal closed loop: ``e_i = y_ideal - y`` with ``y_ideal`` the response of
  ``wc^n / (s + wc)^n`` (``n`` the LADRC order, 2 in the paper) to the reference samples, from
  the exact discretization of that continuous system for a first-order (triangle) hold of the
  samples (``hold='foh'``, default) or a zero-order hold (``hold='zoh'``). This is the
  COMPENSATION error: how far the hysteretic, resonant plant under control is from the ideal loop
  the design promises. Why FOH by default: the discrete LADRC (current estimator, direct
  feedthrough) reproduces the continuous ideal loop driven by the interpolated reference; on its
  own nominal double-integrator plant it matches the FOH ideal within 1e-4 % in the nominal
  window, while the ZOH ideal lags it by half a sample, which at 20 kHz and h = 10 ns is
  ``0.7 w h / 2 = 4.4e-4`` (0.063 %) of pure timing offset (tests/test_metrics.py). The paper's
  figures (nominal 0.043 %, disturbance 0.029 %, noise 0.003 %) are of this size, not of the size
  of ``e_r``, so this is the figure to compare with them; the paper's max error (0.11 %, "for only
  a sample period" at the reference gaps) is an ``e_r`` figure (a one-sample hold of the
  reference is followed by neither loop).

Each figure is ``100 * max |e| / error_scale`` over a window of :meth:`Scenario.windows`:
``nominal``, ``disturbance``, ``noise`` and ``max`` (whole run). Control figures: ``u_max`` and
``u_rms`` of the controller output (before saturation: the paper's "< 4 control units at the
discontinuities" exceeds the +-1 amplifier limit, so it plots the controller output),
``saturated_fraction`` and ``saturated_time`` (samples where the amplifier clips).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from .scenario import Scenario

__all__ = ["ErrorFigures", "Metrics", "ideal_closed_loop", "compute_metrics", "compute_metrics_batch",
           "WINDOW_NAMES"]

WINDOW_NAMES = ("nominal", "disturbance", "max", "noise")


@dataclass(frozen=True)
class ErrorFigures:
    """Peak errors in % of ``error_scale`` (the paper's /0.7) over the four windows.

    Each figure is ``100 * max |e| / error_scale`` over a window of :meth:`Scenario.windows`;
    NaN when the window holds no sample.

    Attributes
    ----------
    nominal : float
        Tracking window, away from the disturbance steps and the segment boundaries.
    disturbance : float
        The windows after the disturbance steps.
    max : float
        The whole run.
    noise : float
        The reference- and feedback-noise windows.
    """

    nominal: float
    disturbance: float
    max: float
    noise: float

    def to_dict(self) -> dict[str, float]:
        """Plain dict (JSON-ready)."""
        return asdict(self)


@dataclass(frozen=True)
class Metrics:
    """Error and control figures of one trajectory.

    Attributes
    ----------
    errors_vs_reference : ErrorFigures
        From ``e_r = r - y`` (%).
    errors_vs_ideal : ErrorFigures
        From ``e_i = y_ideal - y`` (%), the compensation error.
    u_max : float
        ``max |u|`` of the controller output (control units).
    u_rms : float
        RMS of the controller output over the run.
    saturated_fraction : float
        Fraction of samples in which the amplifier saturates.
    saturated_time : float
        Time in saturation (s).
    wc : float
        Bandwidth of the ideal closed loop used (rad/s).
    """

    errors_vs_reference: ErrorFigures
    errors_vs_ideal: ErrorFigures
    u_max: float
    u_rms: float
    saturated_fraction: float
    saturated_time: float
    wc: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict with the CLI's keys (``errors_vs_ideal_pct``, ...)."""
        return {
            "errors_vs_ideal_pct": self.errors_vs_ideal.to_dict(),
            "errors_vs_reference_pct": self.errors_vs_reference.to_dict(),
            "u_max": self.u_max,
            "u_rms": self.u_rms,
            "saturated_fraction": self.saturated_fraction,
            "saturated_time": self.saturated_time,
            "wc": self.wc,
        }


def ideal_closed_loop(r: np.ndarray, wc: float, h: float, order: int = 2,
                      hold: str = "foh", *, feedforward: str | None = None,
                      smooth: np.ndarray | None = None,
                      td_bandwidth: float | None = None) -> np.ndarray:
    """Response of the ideal closed loop to the samples ``r`` (exact discretization), from rest.

    Without feedforward the ideal loop is ``wc^n / (s + wc)^n``. With the reference
    feedforward ``u0 = sum_i k_i (r^(i-1) - y^(i-1)) + r^(n)`` on the chain of n integrators
    (``s^n + k_n s^(n-1) + ... + k_1 = (s + wc)^n``) it is:

    * ``feedforward='exact'`` or ``'preview'`` (derivatives of the gap-free trajectory
      ``smooth``, the P term on the commanded samples ``r``):
      ``y = smooth + wc^n / (s + wc)^n (r - smooth)``: the trajectory itself, up to the
      response to the one-sample gaps;
    * ``feedforward='td'`` (every derivative from a tracking differentiator
      ``G = wd^(n+1) / (s + wd)^(n+1)`` on ``r``):
      ``y = (k_1 + sum_{i>=2} k_i s^(i-1) G + s^n G) / (s + wc)^n r``.

    Parameters
    ----------
    r : array_like, shape (T,) or (B, T)
        Reference samples.
    wc : float
        Bandwidth (rad/s), > 0.
    h : float
        Sample time (s), > 0.
    order : int
        ``n >= 1``.
    hold : {'foh', 'zoh'}
        How the continuous system sees the samples: linear interpolation (default; see the module
        docstring) or held constant over each sample.
    feedforward : {None, 'exact', 'preview', 'td'}
        The feedforward of the loop (None: without).
    smooth : array_like, optional
        ``'exact'``/``'preview'``: the gap-free trajectory at the samples, same shape as ``r``
        (default ``r``).
    td_bandwidth : float, optional
        ``'td'``: ``wd`` in rad/s (> 0, required).

    Returns
    -------
    ndarray
        ``y_ideal[k]``, the continuous response at ``k h``.

    Raises
    ------
    ValueError
        A bad bandwidth, sample time, order, hold or feedforward, ``'td'`` without
        ``td_bandwidth``, or ``smooth`` of another shape than ``r``.
    """
    import scipy.signal

    for name, val in (("wc", wc), ("h", h)):
        if isinstance(val, bool) or not (isinstance(val, (int, float, np.floating))
                                         and math.isfinite(val) and val > 0):
            raise ValueError(f"{name} must be finite and > 0, got {val!r}")
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 1:
        raise ValueError(f"order must be an integer >= 1, got {order!r}")
    if hold not in ("foh", "zoh"):
        raise ValueError(f"hold must be 'foh' or 'zoh', got {hold!r}")
    if feedforward not in (None, "exact", "preview", "td"):
        raise ValueError(f"feedforward must be None, 'exact', 'preview' or 'td', got {feedforward!r}")
    r = np.asarray(r, dtype=float)
    n = int(order)
    if feedforward in ("exact", "preview"):
        sm = r if smooth is None else np.asarray(smooth, dtype=float)
        if sm.shape != r.shape:
            raise ValueError(f"smooth must have the shape of r {r.shape}, got {sm.shape}")
        return sm + ideal_closed_loop(r - sm, wc, h, order, hold)
    if feedforward == "td":
        if td_bandwidth is None or not (math.isfinite(td_bandwidth) and td_bandwidth > 0):
            raise ValueError(f"td_bandwidth must be finite and > 0 (rad/s), got {td_bandwidth!r}")
        A, B, C = _td_ideal_loop(n, float(wc), float(td_bandwidth))
    else:
        # chain of n first-order lags wc/(s+wc), discretized exactly (matrix exponential)
        A = -wc * np.eye(n) + wc * np.eye(n, k=-1)
        B = np.zeros((n, 1))
        B[0, 0] = wc
        C = np.zeros((1, n))
        C[0, -1] = 1.0
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((A, B, C, np.zeros((1, 1))), h, method=hold)
    if feedforward == "td":
        # a state recursion (the polynomial form of this stiff loop loses digits)
        return _run_ss(Ad, Bd, Cd, Dd, r)
    num, den = scipy.signal.ss2tf(Ad, Bd, Cd, Dd)
    return scipy.signal.lfilter(num[0], den, r, axis=-1)


def _td_ideal_loop(n: int, wc: float, wd: float):
    """Continuous ``(A, B, C)`` of the ideal loop fed by a tracking differentiator, in scaled states.

    States ``[x_1 .. x_{n+1}]`` of the differentiator (``x_j = r_f^(j-1) / wd^(j-1)``) and
    ``[y, y', ..., y^(n-1)]`` scaled by ``wc^-(i-1)``; input ``r``, output ``y``.
    """
    from math import comb

    k = [comb(n, i - 1) * wc ** (n - i + 1) for i in range(1, n + 1)]   # (s + wc)^n
    g = [comb(n + 1, j) * wd ** (n + 1 - j) for j in range(n + 1)]        # (s + wd)^(n+1)
    m = n + 1
    A = np.zeros((m + n, m + n))
    B = np.zeros((m + n, 1))
    # differentiator: x_j' = wd x_{j+1}; x_{m}' = (g_0 (r - x_1 wd^0) - sum g_j wd^j x_{j+1}) / wd^n
    for j in range(m - 1):
        A[j, j + 1] = wd
    for j in range(m):
        A[m - 1, j] = -g[j] * wd**j / wd**n
    B[m - 1, 0] = g[0] / wd**n
    # loop: y^(n) = k1 (r - y) + sum_{i>=2} k_i (r_f^(i-1) - y^(i-1)) + r_f^(n), y_i scaled by wc^(i-1)
    for i in range(n - 1):
        A[m + i, m + i + 1] = wc
    last = m + n - 1
    scale = wc ** (n - 1)
    B[last, 0] = k[0] / scale
    for i in range(n):
        A[last, m + i] = -k[i] * wc**i / scale
    for i in range(1, n):
        A[last, i] += k[i] * wd**i / scale
    A[last, n] += wd**n / scale
    C = np.zeros((1, m + n))
    C[0, m] = 1.0
    return A, B, C


def _run_ss(Ad, Bd, Cd, Dd, r):
    """Discrete state recursion along the last axis of ``r`` (from rest)."""
    import scipy.signal

    rr = np.atleast_2d(r)
    out = np.empty_like(rr)
    for i, row in enumerate(rr):
        _, y, _ = scipy.signal.dlsim((Ad, Bd, Cd, Dd, 1.0), row)
        out[i] = y[:, 0]
    return out.reshape(np.shape(r))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """The ``[start, stop)`` sample ranges where ``mask`` is True."""
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.view(np.int8), [0]))))
    return list(zip(edges[0::2].tolist(), edges[1::2].tolist()))


def _figures(e: np.ndarray, runs: dict[str, list], scale: float) -> np.ndarray:
    # (B, 4) peak |e| per window in %, NaN for an empty window. |e| once, then the maximum over
    # each window's sample ranges (views, no copies): the same elements, so the same maxima
    a = np.abs(e, out=e)  # e is the caller's temporary
    out = np.full((e.shape[0], len(WINDOW_NAMES)), np.nan)
    for j, name in enumerate(WINDOW_NAMES):
        ranges = runs[name]
        if ranges:
            peak = np.max(a[:, ranges[0][0]:ranges[0][1]], axis=1)
            for lo, hi in ranges[1:]:  # np.maximum propagates NaN as np.max does
                np.maximum(peak, np.max(a[:, lo:hi], axis=1), out=peak)
            out[:, j] = 100.0 * peak / scale
    return out


#: rows whose errors are computed together (their temporaries stay in the cache)
_ROW_BLOCK = 4


def compute_metrics_batch(result: Any, scenario: Scenario, wc: float | np.ndarray | None = None,
                          order: int = 2, hold: str = "foh") -> tuple[Metrics, ...]:
    """Metrics of every row of a :class:`sim.closed_loop.BatchResult`.

    Parameters
    ----------
    result : BatchResult
        The simulated batch (``y``, ``r``, ``u``, ``u_applied`` and, when ``wc`` is None,
        ``y_ideal`` and ``ideal_wc``).
    scenario : Scenario
        The scenario the batch ran (for the windows and ``error_scale``).
    wc : float or array of shape (B,), optional
        Ideal closed-loop bandwidth per row (the LADRC's ``wc``; use the same value for baselines
        to compare them against the same ideal). ``None`` (default) uses the ideal loop the
        result carries (``y_ideal``, from a simulation given ``ideal_wc``).
    order : int
        Order of the ideal closed loop (the LADRC order).
    hold : {'foh', 'zoh'}
        Discretization of the ideal loop (:func:`ideal_closed_loop`).

    Returns
    -------
    tuple of Metrics
        One per row, in row order.

    Raises
    ------
    ValueError
        The result's length differs from ``scenario.n_steps``, or ``wc`` is None and the
        result carries no ideal loop.
    """
    y = np.atleast_2d(result.y)
    B, T = y.shape
    if T != scenario.n_steps:
        raise ValueError(f"result has {T} samples but the scenario {scenario.n_steps}")
    runs = {name: _runs(m) for name, m in scenario.window_masks().items()}
    scale = scenario.error_scale
    r = np.asarray(result.r)
    carried = getattr(result, "y_ideal", None)
    if wc is None:
        if carried is None:
            raise ValueError("wc is needed: the result carries no ideal loop (simulate with ideal_wc)")
        wcs = np.broadcast_to(np.asarray(result.ideal_wc, dtype=float), (B,))
        y_id = np.atleast_2d(carried)
    else:
        wcs = np.broadcast_to(np.asarray(wc, dtype=float), (B,))
        y_id = np.empty_like(y)
        for val in np.unique(wcs):
            y_id[wcs == val] = ideal_closed_loop(r, float(val), scenario.h, order, hold)[None, :]
    if y_id.shape[0] != B:
        y_id = np.broadcast_to(y_id, (B, T))
    u = np.atleast_2d(result.u)
    ua = np.atleast_2d(result.u_applied)
    out = []
    for b in range(0, B, _ROW_BLOCK):
        rows = slice(b, b + _ROW_BLOCK)
        fig_r = _figures(r[None, :] - y[rows], runs, scale)
        fig_i = _figures(y_id[rows] - y[rows], runs, scale)
        ub = u[rows]
        u_max = np.max(np.abs(ub), axis=1)  # a maximum is exact: row by row or together
        sq = ub * ub
        sat = ub != ua[rows]
        for j in range(ub.shape[0]):
            i = b + j
            out.append(Metrics(
                errors_vs_reference=ErrorFigures(*(float(v) for v in fig_r[j])),
                errors_vs_ideal=ErrorFigures(*(float(v) for v in fig_i[j])),
                u_max=float(u_max[j]),
                # one row's contiguous mean, as np.mean(u[i] ** 2) sums it
                u_rms=float(np.sqrt(np.mean(sq[j]))),
                saturated_fraction=float(np.mean(sat[j])),
                saturated_time=float(np.sum(sat[j]) * scenario.h),
                wc=float(wcs[i])))
    return tuple(out)


def compute_metrics(result: Any, scenario: Scenario, wc: float | None = None, order: int = 2,
                    hold: str = "foh") -> Metrics:
    """Metrics of one :class:`sim.closed_loop.SimulationResult` (see :func:`compute_metrics_batch`).

    Parameters
    ----------
    result : SimulationResult
        One simulated trajectory (1-D arrays).
    scenario : Scenario
        The scenario it ran (for the windows and ``error_scale``).
    wc : float, optional
        Bandwidth (rad/s) of the ideal closed loop ``wc^n / (s + wc)^n r``; ``None``
        (default) uses the ideal loop the result carries (``y_ideal``).
    order : int
        Order ``n`` of the ideal closed loop (the LADRC order), default 2.
    hold : {'foh', 'zoh'}
        Discretization of the ideal loop (:func:`ideal_closed_loop`).

    Returns
    -------
    Metrics

    Raises
    ------
    ValueError
        ``result`` holds a batch, its length differs from the scenario's, or ``wc`` is None
        and the result carries no ideal loop.
    """
    if np.ndim(result.y) != 1:
        raise ValueError("compute_metrics takes one trajectory; use compute_metrics_batch for a batch")
    return compute_metrics_batch(result, scenario, wc, order, hold)[0]
