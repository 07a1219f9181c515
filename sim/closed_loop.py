"""Closed-loop simulation of the piezo actuator with a discrete controller (one run or a batch).

Public API
----------
:func:`simulate` runs one trajectory, :func:`simulate_batch` many in parallel (numba ``prange``
over the batch; chunked in Python so a long batch shows progress and can be interrupted).
A batch combines, row by row (each argument of length 1 or ``B``): controllers (all of one kind),
plant variations (:class:`PlantVariation`: hysteresis density scale and input shift, ``b``
mismatch) and noise seeds. Results are frozen dataclasses, time first.

Loop, per controller sample ``k`` (time ``k h``; :mod:`sim.scenario` for the signals)::

    y(k)   = x(kh) + d_out(k)                 true output (the error figures use it)
    y_m(k) = y(k) + n_fb(k)                   measurement
    r_c(k) = r(k) + n_ref(k)                  reference seen by the controller
    u(k)   = controller(r_c, y_m, applied u(k-1))
    u_a(k) = clip(u(k), -u_max, u_max)        amplifier saturation
    plant over [kh, (k+1)h) with input u_a(k) + d_in(k)   (see sim._closed_loop_kernels)

The noise is generated beforehand in numpy from seeded generators (:meth:`Scenario.noise`), so a
run depends only on its inputs: same seed, same result; batch rows equal one-by-one runs.
A run whose position or control becomes non-finite or exceeds the bounds raises
:class:`SimulationDivergedError` naming the signal, the time and the batch row.
"""

from __future__ import annotations

import functools
import math
import sys
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import scipy.linalg

from .actuator import PiezoParameters, discretize
from .controllers import DiscreteLADRC, InverseFeedforwardPID, PIDController
from .hysteresis import PreisachModel, PreisachState
from .metrics import ideal_closed_loop
from .scenario import Scenario

__all__ = [
    "PlantVariation",
    "SimulationResult",
    "BatchResult",
    "SimulationDivergedError",
    "simulate",
    "simulate_batch",
    "hysteresis_arrays",
]


class SimulationDivergedError(RuntimeError):
    """A simulated trajectory diverged (non-finite or beyond the bound).

    The arguments are kept as attributes of the same names; the message states them all.

    Parameters
    ----------
    row : int
        Batch row (0 for :func:`simulate`).
    time : float
        Time (s) of the first offending sample.
    signal : str
        Which signal ('position y', 'control u' or 'controller state').
    value : float
        Its value at that sample (may be infinite or NaN).
    bound : float
        The bound it exceeded (``x_bound`` or ``u_bound`` of the run).
    """

    def __init__(self, row: int, time: float, signal: str, value: float, bound: float):
        self.row, self.time, self.signal, self.value, self.bound = row, time, signal, value, bound
        super().__init__(
            f"simulation diverged (batch row {row}): {signal} = {value:.6g} at t = {time * 1e6:.4f} us "
            f"(non-finite or |.| > {bound:.3g}); the controller does not stabilize this plant")


@dataclass(frozen=True)
class PlantVariation:
    """Per-trajectory deviation of the true plant from the nominal one.

    Parameters
    ----------
    hysteresis_scale : float
        Multiplies the Preisach density (loop height); 1 nominal, > 0. ``1.2`` is a
        hysteresis drift of +20 %.
    hysteresis_shift : float
        Shift ``c`` of the loop along the input: ``P_c[v] = P[v - c]`` (reference units).
    b_scale : float
        Multiplies the actuator gain ``b = K/m`` (b mismatch; ``b0`` of the controller unchanged),
        > 0.
    """

    hysteresis_scale: float = 1.0
    hysteresis_shift: float = 0.0
    b_scale: float = 1.0

    def __post_init__(self) -> None:
        for name in ("hysteresis_scale", "hysteresis_shift", "b_scale"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
                raise TypeError(f"{name} must be a real number")
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
        if self.hysteresis_scale <= 0:
            raise ValueError(f"hysteresis_scale must be > 0, got {self.hysteresis_scale!r}")
        if self.b_scale <= 0:
            raise ValueError(f"b_scale must be > 0, got {self.b_scale!r}")


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """One closed-loop trajectory (arrays of length ``T``; time first).

    Attributes
    ----------
    t : ndarray
        Sample times (s).
    y : ndarray
        True output ``x + d_out`` at the samples.
    u : ndarray
        Controller output (before saturation).
    u_applied : ndarray
        Applied control (after saturation, without the input disturbance).
    r : ndarray
        Commanded reference (no noise).
    x : ndarray
        Actuator position.
    v : ndarray
        Internal elongation ``v`` with ``x = (I + P)[v]``.
    aux : ndarray
        LADRC: the total-disturbance estimate ``z_{n+1}``; PID: the feedforward ``u_ff``.
    controller : str
        'ladrc', 'pid' or 'inverse-pid'.
    u_max : float
        Amplifier saturation used.
    seed : int
        Noise seed.
    plant : PlantVariation
        The deviation of the true plant.
    y_ideal : ndarray or None
        The ideal closed loop ``wc^n / (s + wc)^n r`` the run is measured against (when the
        simulation was given ``ideal_wc``).
    ideal_wc : float or None
        Its bandwidth ``wc``.
    """

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    u_applied: np.ndarray
    r: np.ndarray
    x: np.ndarray
    v: np.ndarray
    aux: np.ndarray
    controller: str
    u_max: float
    seed: int
    plant: PlantVariation
    y_ideal: np.ndarray | None = None
    ideal_wc: float | None = None

    def arrays(self) -> dict[str, np.ndarray]:
        """The traces as a dict of arrays (e.g. for ``numpy.savez``), time first.

        Returns
        -------
        dict
            ``t, y, u, u_applied, r, x, v, aux`` and ``y_ideal`` when the run carries it.
        """
        return _arrays(self)

    def plot(self, ax=None):
        """Plot ``r`` and ``y`` (top) and ``u`` (bottom); returns the figure.

        Parameters
        ----------
        ax : sequence of two matplotlib.axes.Axes, optional
            Axes for the position (reference units) and the control (control units), both
            against time in µs; ``None`` (default) creates a new figure with two rows.

        Returns
        -------
        matplotlib.figure.Figure
            The figure holding the axes.
        """
        if ax is None:
            from matplotlib.figure import Figure

            fig = Figure(figsize=(8, 5))
            axes = fig.subplots(2, 1, sharex=True)
        else:
            axes = ax
            fig = axes[0].figure
        t_us = self.t * 1e6
        axes[0].plot(t_us, self.r, label="r", lw=0.8)
        axes[0].plot(t_us, self.y, label="y", lw=0.8, ls="--")
        axes[0].set_ylabel("position (ref. units)")
        axes[0].legend(loc="upper right")
        axes[1].plot(t_us, self.u, lw=0.6, label="u")
        axes[1].plot(t_us, self.u_applied, lw=0.6, label="u applied")
        axes[1].set_ylabel("control (units)")
        axes[1].set_xlabel("t (us)")
        axes[1].legend(loc="upper right")
        return fig


@dataclass(frozen=True, eq=False)
class BatchResult:
    """A batch of trajectories: the fields of :class:`SimulationResult` with shape ``(B, T)``.

    ``len(batch)`` is ``B``; :meth:`trajectory` extracts one row.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Sample times (s), shared by all rows.
    y : ndarray, shape (B, T)
        True output ``x + d_out`` at the samples.
    u : ndarray, shape (B, T)
        Controller output (before saturation).
    u_applied : ndarray, shape (B, T)
        Applied control (after saturation, without the input disturbance).
    r : ndarray, shape (T,)
        Commanded reference (no noise), shared by all rows.
    x : ndarray, shape (B, T)
        Actuator position.
    v : ndarray, shape (B, T)
        Internal elongation ``v`` with ``x = (I + P)[v]``.
    aux : ndarray, shape (B, T)
        LADRC: the total-disturbance estimate ``z_{n+1}``; PID: the feedforward ``u_ff``.
    controller : str
        'ladrc', 'pid', 'inverse-pid' or 'pid-mixed' (PID rows with and without
        feedforward).
    u_max : ndarray, shape (B,)
        Amplifier saturation of each row.
    seeds : tuple of int
        Noise seed of each row.
    plants : tuple of PlantVariation
        Deviation of the true plant of each row.
    y_ideal : ndarray, shape (B, T), or None
        The ideal closed loop of each row (when the simulation was given ``ideal_wc``).
    ideal_wc : ndarray, shape (B,), or None
        Its bandwidth per row (rad/s).
    """

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    u_applied: np.ndarray
    r: np.ndarray
    x: np.ndarray
    v: np.ndarray
    aux: np.ndarray
    controller: str
    u_max: np.ndarray
    seeds: tuple
    plants: tuple
    y_ideal: np.ndarray | None = None
    ideal_wc: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.y.shape[0])

    def arrays(self) -> dict[str, np.ndarray]:
        """The traces as a dict of arrays (e.g. for ``numpy.savez``), time first.

        Returns
        -------
        dict
            ``t, y, u, u_applied, r, x, v, aux`` and ``y_ideal`` when the batch carries it.
        """
        return _arrays(self)

    def trajectory(self, i: int) -> SimulationResult:
        """Row ``i`` as a :class:`SimulationResult`.

        Parameters
        ----------
        i : int
            Row index, ``-B <= i < B`` (negative counts from the end).

        Returns
        -------
        SimulationResult
            Views of the row's arrays (``t`` and ``r`` shared with the batch).

        Raises
        ------
        IndexError
            ``i`` is out of range.
        """
        if not (-len(self) <= i < len(self)):
            raise IndexError(f"row {i} out of range for a batch of {len(self)}")
        return SimulationResult(
            t=self.t, y=self.y[i], u=self.u[i], u_applied=self.u_applied[i], r=self.r,
            x=self.x[i], v=self.v[i], aux=self.aux[i], controller=self.controller,
            u_max=float(self.u_max[i]), seed=int(self.seeds[i]), plant=self.plants[i],
            y_ideal=None if self.y_ideal is None else self.y_ideal[i],
            ideal_wc=None if self.ideal_wc is None else float(self.ideal_wc[i]))


def _arrays(res) -> dict[str, np.ndarray]:
    names = ("t", "y", "u", "u_applied", "r", "x", "v", "aux")
    out = {name: getattr(res, name) for name in names}
    if res.y_ideal is not None:
        out["y_ideal"] = res.y_ideal
    return out


# ----------------------------------------------------------------------------- hysteresis input
def hysteresis_arrays(hysteresis: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Kernel arrays ``(thresholds, everett, istate0, fstate0)`` of a hysteresis model.

    Parameters
    ----------
    hysteresis : PreisachModel, (PreisachModel, PreisachState) or 4-tuple of arrays
        A :class:`sim.hysteresis.PreisachModel` (started demagnetized), a model with an initial
        single-trajectory state, or the raw tuple ``(thresholds, everett, istate0, fstate0)`` in
        the layout of :mod:`sim.hysteresis._kernels`.
    """
    if isinstance(hysteresis, PreisachModel):
        hysteresis = (hysteresis, hysteresis.new_state("demagnetized"))
    if (isinstance(hysteresis, tuple) and len(hysteresis) == 2
            and isinstance(hysteresis[0], PreisachModel) and isinstance(hysteresis[1], PreisachState)):
        model, state = hysteresis
        if state.istate.shape != (1, model.n + 2) or state.fstate.shape != (1, model.n + 1):
            raise ValueError("the initial PreisachState must be a single trajectory of that model")
        ka = model.kernel_arrays()
        thr, ev, ist, fst = ka.thresholds, ka.everett, state.istate[0], state.fstate[0]
    elif isinstance(hysteresis, tuple) and len(hysteresis) == 4:
        thr, ev, ist, fst = hysteresis
    else:
        raise TypeError(
            "hysteresis must be None, a PreisachModel, (PreisachModel, PreisachState) "
            f"or a tuple (thresholds, everett, istate0, fstate0); got {type(hysteresis).__name__}")
    thr = np.array(thr, dtype=np.float64)
    ev = np.array(ev, dtype=np.float64)
    ist = np.array(ist, dtype=np.int64)
    fst = np.array(fst, dtype=np.float64)
    n = thr.shape[0]
    if thr.ndim != 1 or n < 1 or not np.all(np.isfinite(thr)) or np.any(np.diff(thr) <= 0):
        raise ValueError("hysteresis thresholds must be a finite, strictly increasing 1-D array")
    if ev.shape != (n + 1, n + 1) or not np.all(np.isfinite(ev)):
        raise ValueError(f"hysteresis everett table must be finite with shape ({n + 1}, {n + 1})")
    if ist.shape != (n + 2,) or fst.shape != (n + 1,):
        raise ValueError(f"hysteresis initial state must have shapes ({n + 2},) and ({n + 1},)")
    return thr, ev, ist, fst


# ----------------------------------------------------------------------------- helpers
def _as_list(name: str, value: Any, kinds: tuple) -> list:
    if isinstance(value, kinds):
        return [value]
    try:
        out = list(value)
    except TypeError:
        raise TypeError(f"{name} must be a {kinds[0].__name__} or a sequence of them") from None
    if not out:
        raise ValueError(f"{name} must not be empty")
    for item in out:
        if not isinstance(item, kinds):
            raise TypeError(f"{name} entries must be {' or '.join(k.__name__ for k in kinds)}, "
                            f"got {type(item).__name__}")
    return out


def _broadcast(lists: dict[str, list]) -> int:
    sizes = {len(v) for v in lists.values()} - {1}
    if len(sizes) > 1:
        detail = ", ".join(f"{k}: {len(v)}" for k, v in lists.items())
        raise ValueError(f"batch arguments must have length 1 or a common length B ({detail})")
    return sizes.pop() if sizes else 1


@functools.lru_cache(maxsize=256)
def _discretize_cached(params: PiezoParameters, dt: float):
    return discretize(params, dt)


def _zoh2(w: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH of ``w^2/(s+w)^2`` in states ``[y, y']`` over ``h``."""
    A = np.array([[0.0, 1.0], [-w * w, -2.0 * w]])
    M = np.zeros((3, 3))
    M[:2, :2] = A * h
    M[1, 2] = w * w * h
    E = scipy.linalg.expm(M)
    return E[:2, :2].copy(), E[:2, 2].copy()


def _inverse_harmonic(harmonic: tuple, h: float):
    """ZOH discretization of ``G_e^-1`` (``harmonic = (wz, zz, wp, zp)``): (A, B, C, D)."""
    wz, zz, wp, zp = harmonic
    # G_e^-1 = (wz/wp)^2 (s^2 + 2 zp wp s + wp^2) / (s^2 + 2 zz wz s + wz^2)
    gi = (wz / wp) ** 2
    A = np.array([[0.0, 1.0], [-wz * wz, -2.0 * zz * wz]])
    Bc = np.array([0.0, 1.0])
    C = gi * np.array([wp * wp - wz * wz, 2.0 * zp * wp - 2.0 * zz * wz])
    M = np.zeros((3, 3))
    M[:2, :2] = A * h
    M[:2, 2] = Bc * h
    E = scipy.linalg.expm(M)
    return E[:2, :2].copy(), E[:2, 2].copy(), C, gi


@functools.lru_cache(maxsize=16)
def _deterministic_signals(scenario: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # reference and disturbances depend on the (frozen, hashable) scenario only: cached, read-only
    out = (scenario.reference_samples(), scenario.input_disturbance_signal(), scenario.output_disturbance_signal())
    for a in out:
        a.setflags(write=False)
    return out


@functools.lru_cache(maxsize=64)
def _noise_cached(scenario: Scenario, seed: int) -> tuple[np.ndarray, np.ndarray]:
    out = scenario.noise(seed)
    for a in out:
        a.setflags(write=False)
    return out


def _noise_rows(scenario: Scenario, seeds: list[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    uniq = sorted(set(seeds))
    pos = {s: i for i, s in enumerate(uniq)}
    T = scenario.n_steps
    n_ref = np.empty((len(uniq), T))
    n_fb = np.empty((len(uniq), T))
    for s, i in pos.items():
        n_ref[i], n_fb[i] = _noise_cached(scenario, s)
    return n_ref, n_fb, np.array([pos[s] for s in seeds], dtype=np.int64)


def _ideal_key(controller) -> tuple:
    """(feedforward source, td bandwidth) of a row's ideal loop; (None, None) without feedforward."""
    ff = getattr(controller, "feedforward", None)
    if ff is None:
        return (None, None)
    return (ff.source, ff.td_bandwidth if ff.source == "td" else None)


def _feedforward_arrays(ctrl: list, scenario: Scenario) -> tuple:
    """Kernel arrays of the LADRC rows' reference feedforward (see the kernel's docstring)."""
    B = len(ctrl)
    m = ctrl[0].order + 1
    mode = np.zeros(B, dtype=np.int64)
    cff = np.stack([c.c_ff for c in ctrl])
    rd_idx = np.zeros(B, dtype=np.int64)
    tphi = np.zeros((B, m, m))
    tgp = np.zeros((B, m))
    tgc = np.zeros((B, m))
    tables: list[np.ndarray] = []
    index: dict = {}
    for i, c in enumerate(ctrl):
        ff = c.feedforward
        if ff is None:
            continue
        if ff.source == "td":
            mode[i] = 2
            tphi[i], tgp[i], tgc[i] = ff.td_Phi, ff.td_G_prev, ff.td_G_curr
            continue
        mode[i] = 1
        key = (ff.source, None if ff.stencil is None else ff.stencil.tobytes())
        if key not in index:
            index[key] = len(tables)
            tables.append(ff.derivative_table(scenario))
        rd_idx[i] = index[key]
    # a dummy table when no row reads one (never indexed)
    rd_tab = np.stack(tables) if tables else np.zeros((1, 1, m - 1))
    return mode, cff, rd_tab, rd_idx, tphi, tgp, tgc


# ----------------------------------------------------------------------------- public API
def simulate(controller, *, scenario: Scenario, actuator: PiezoParameters,
             hysteresis: Any, plant: PlantVariation | None = None, seed: int | None = None,
             substeps: int = 1, x_bound: float = 1e3, u_bound: float = 1e9,
             ideal_wc: float | None = None, ideal_order: int = 2,
             ideal_hold: str = "foh") -> SimulationResult:
    """Simulate one closed-loop trajectory.

    Parameters
    ----------
    controller : DiscreteLADRC, PIDController or InverseFeedforwardPID
        Its sample time must equal ``scenario.h``.
    scenario : Scenario
        Reference, events and noise.
    actuator : PiezoParameters
        The true actuator.
    hysteresis : PreisachModel, (PreisachModel, PreisachState), tuple or None
        The true plant's Preisach operator (see :func:`hysteresis_arrays`); ``None`` switches
        the hysteresis off (``x = v``).
    plant : PlantVariation, optional
        Deviation of the true plant (hysteresis drift, b mismatch).
    seed : int, optional
        Noise seed (default ``scenario.seed``).
    substeps : int, default 1
        Plant substeps per controller sample (``>= 1``).
    x_bound, u_bound : float
        Divergence bounds on ``|x|`` (reference units) and ``|u|`` (control units).
    ideal_wc : float, optional
        Bandwidth of the ideal closed loop ``wc^n / (s + wc)^n r`` the result carries as
        ``y_ideal`` (what the compensation error is measured against); for an LADRC with
        reference feedforward, the ideal loop with that feedforward
        (:func:`sim.metrics.ideal_closed_loop`: the trajectory itself for exact or previewed
        derivatives).
    ideal_order : int
        Its order ``n`` (the LADRC order).
    ideal_hold : {'foh', 'zoh'}
        How the ideal loop sees the reference samples (:func:`sim.metrics.ideal_closed_loop`):
        ``'foh'`` (default) is what a sampled LADRC with the continuous gains reproduces,
        ``'zoh'`` what one with the exact discrete gains (poles at ``exp(-wc h)``) does.

    Returns
    -------
    SimulationResult

    Raises
    ------
    SimulationDivergedError
        If the position or control become non-finite or exceed the bounds.
    """
    res = simulate_batch([controller], scenario=scenario, actuator=actuator, hysteresis=hysteresis,
                         plants=None if plant is None else [plant],
                         seeds=None if seed is None else [seed], substeps=substeps,
                         x_bound=x_bound, u_bound=u_bound, ideal_wc=ideal_wc,
                         ideal_order=ideal_order, ideal_hold=ideal_hold)
    return res.trajectory(0)


def simulate_batch(controllers, *, scenario: Scenario, actuator: PiezoParameters, hysteresis: Any,
                   plants: Sequence[PlantVariation] | PlantVariation | None = None,
                   seeds: Sequence[int] | int | None = None, substeps: int = 1,
                   x_bound: float = 1e3, u_bound: float = 1e9, chunk: int | None = None,
                   progress: bool = False, ideal_wc=None, ideal_order: int = 2,
                   ideal_hold: str = "foh") -> BatchResult:
    """Simulate a batch of closed-loop trajectories in parallel.

    Parameters
    ----------
    controllers : controller or sequence of controllers
        All :class:`DiscreteLADRC` (of one order) or all PID-type (:class:`PIDController` /
        :class:`InverseFeedforwardPID`, may be mixed). Length 1 or ``B``; every sample time
        must equal ``scenario.h``.
    scenario : Scenario
        Reference, events and noise, shared by all rows.
    actuator : PiezoParameters
        The true actuator, shared by all rows.
    hysteresis : PreisachModel, (PreisachModel, PreisachState), tuple or None
        The true plant's Preisach operator, as in :func:`simulate`; ``None`` switches the
        hysteresis off.
    plants : PlantVariation or sequence, optional
        Length 1 or ``B`` (default: nominal plant).
    seeds : int or sequence of int, optional
        Noise seeds (>= 0), length 1 or ``B`` (default ``scenario.seed``).
    substeps : int, default 1
        Plant substeps per controller sample (``>= 1``).
    x_bound, u_bound : float
        Divergence bounds (> 0) on ``|x|`` (reference units) and ``|u|`` (control units).
    chunk : int, optional
        Rows per compiled call (default 64); between chunks the run can be interrupted
        (KeyboardInterrupt) and ``progress`` reports on stderr.
    progress : bool
        Print progress to stderr.
    ideal_wc : float or sequence of float, optional
        Ideal-loop bandwidth per row (length 1 or ``B``); the result carries ``y_ideal``
        (with each LADRC row's feedforward source, as in :func:`simulate`).
    ideal_order : int
        Order ``n`` of the ideal loop ``wc^n / (s + wc)^n`` (the LADRC order).
    ideal_hold : {'foh', 'zoh'}
        Discretization of the ideal loop (as in :func:`simulate`).

    Returns
    -------
    BatchResult

    Raises
    ------
    TypeError
        Wrong argument types, or LADRC and PID-type controllers in one batch.
    ValueError
        Out-of-range arguments, lengths other than 1 or ``B``, a controller sample time
        other than ``scenario.h``, LADRC rows of different orders, or feedforward rows with
        different nominal hysteresis models.
    SimulationDivergedError
        If a row's position or control becomes non-finite or exceeds the bounds (the error
        names the row).
    """
    if not isinstance(scenario, Scenario):
        raise TypeError("scenario must be a sim.scenario.Scenario")
    if not isinstance(actuator, PiezoParameters):
        raise TypeError("actuator must be a sim.actuator.PiezoParameters")
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps!r}")
    for name, val in (("x_bound", x_bound), ("u_bound", u_bound)):
        if not (isinstance(val, (int, float)) and val > 0 and not math.isnan(val)):
            raise ValueError(f"{name} must be > 0, got {val!r}")
    if ideal_hold not in ("foh", "zoh"):
        raise ValueError(f"ideal_hold must be 'foh' or 'zoh', got {ideal_hold!r}")
    if chunk is None:
        chunk = 64
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ValueError(f"chunk must be an integer >= 1, got {chunk!r}")

    ctrl = _as_list("controllers", controllers, (DiscreteLADRC, PIDController, InverseFeedforwardPID))
    plist = [PlantVariation()] if plants is None else _as_list("plants", plants, (PlantVariation,))
    if seeds is None:
        slist = [scenario.seed]
    elif isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        slist = [int(seeds)]
    else:
        slist = list(seeds)
    for s in slist:
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
            raise ValueError(f"seeds must be integers >= 0, got {s!r}")
    B = _broadcast({"controllers": ctrl, "plants": plist, "seeds": slist})
    ctrl = ctrl * B if len(ctrl) == 1 else ctrl
    plist = plist * B if len(plist) == 1 else plist
    slist = [int(s) for s in (slist * B if len(slist) == 1 else slist)]

    is_ladrc = [isinstance(c, DiscreteLADRC) for c in ctrl]
    if any(is_ladrc) and not all(is_ladrc):
        raise TypeError("a batch must hold only DiscreteLADRC or only PID-type controllers")
    kind = "ladrc" if is_ladrc[0] else None
    h = scenario.h
    for c in ctrl:
        if abs(c.h - h) > 1e-12 * h:
            raise ValueError(f"controller sample time h = {c.h!r} differs from scenario.h = {h!r}")
    if kind == "ladrc":
        orders = {c.order for c in ctrl}
        if len(orders) > 1:
            raise ValueError(f"all LADRC controllers of a batch must have the same order, got {sorted(orders)}")
    else:
        kinds = {"inverse-pid" if isinstance(c, InverseFeedforwardPID) else "pid" for c in ctrl}
        kind = kinds.pop() if len(kinds) == 1 else "pid-mixed"

    # hysteresis arrays (a dummy 1-level table when off: the kernel never reads it)
    hyst_on = hysteresis is not None
    if hyst_on:
        thr, ev, ist0, fst0 = hysteresis_arrays(hysteresis)
    else:
        thr, ev = np.zeros(1), np.zeros((2, 2))
        ist0, fst0 = np.zeros(3, dtype=np.int64), np.zeros(2)
    # the inverse-PID feedforward's nominal model
    ff_models = {id(c.hysteresis): c.hysteresis for c in ctrl
                 if isinstance(c, InverseFeedforwardPID) and c.hysteresis is not None}
    if len(ff_models) > 1:
        raise ValueError("all InverseFeedforwardPID controllers of a batch must share one nominal hysteresis model")
    if ff_models:
        fthr, fev, fist0, ffst0 = hysteresis_arrays(next(iter(ff_models.values())))
        if hyst_on and (fthr.shape != thr.shape or not np.array_equal(fthr, thr)):
            raise ValueError("the feedforward's nominal hysteresis must use the plant model's thresholds")
        if not hyst_on:
            thr = fthr
            ev, ist0, fst0 = np.zeros((thr.shape[0] + 1,) * 2), np.zeros(thr.shape[0] + 2, np.int64), np.zeros(thr.shape[0] + 1)
        ff_hyst = True
    else:
        fev, fist0, ffst0 = ev, ist0, fst0
        ff_hyst = False

    r, d_in, d_out = _deterministic_signals(scenario)
    n_ref, n_fb, noise_idx = _noise_rows(scenario, slist)
    T = scenario.n_steps

    # plant rows: one discretization per distinct b_scale
    disc = {}
    for p in plist:
        if p.b_scale not in disc:
            disc[p.b_scale] = _discretize_cached(actuator.replace(b=actuator.b * p.b_scale), h / substeps)
    Ad = np.stack([disc[p.b_scale].Ad for p in plist])
    Bd = np.stack([disc[p.b_scale].Bd for p in plist])
    u_max = np.full(B, actuator.u_max)
    scale = np.array([p.hysteresis_scale for p in plist])
    shift = np.array([p.hysteresis_shift for p in plist])
    ist_rows = np.tile(ist0, (B, 1))
    fst_rows = np.tile(fst0, (B, 1)) * scale[:, None]

    from . import _closed_loop_kernels as K

    # every entry is written by the kernel (up to a divergence, which raises)
    out = {name: np.empty((B, T)) for name in ("x", "u", "ua", "v", "aux")}
    status = np.zeros(B, dtype=np.int64)
    status_k = np.zeros(B, dtype=np.int64)

    if kind == "ladrc":
        Phi = np.stack([c.Phi for c in ctrl])
        Gam = np.stack([c.Gamma for c in ctrl])
        Hm = np.stack([c.H for c in ctrl])
        Lc = np.stack([c.L_c for c in ctrl])
        Kg = np.stack([c.k for c in ctrl])
        b0 = np.array([c.b0 for c in ctrl])
        pm = np.array([c.p_on == "measured" for c in ctrl])
        ff_args = _feedforward_arrays(ctrl, scenario)
    else:
        pids = [c.pid if isinstance(c, InverseFeedforwardPID) else c for c in ctrl]
        kp = np.array([p.kp for p in pids])
        ki = np.array([p.ki for p in pids])
        kd = np.array([p.kd for p in pids])
        tf = np.array([p.tf for p in pids])
        ff_on = np.array([isinstance(c, InverseFeedforwardPID) for c in ctrl])
        Af = np.zeros((B, 2, 2))
        Bf = np.zeros((B, 2))
        pf_on = np.zeros(B, dtype=bool)
        bn = np.ones(B)
        wn2 = np.zeros(B)
        Ag = np.zeros((B, 2, 2))
        Bg = np.zeros((B, 2))
        Cg = np.zeros((B, 2))
        Dg = np.ones(B)
        for i, c in enumerate(ctrl):
            wf = c.prefilter_bandwidth
            if wf is not None:
                pf_on[i] = True
                Af[i], Bf[i] = _zoh2(wf, h)
            if isinstance(c, InverseFeedforwardPID):
                bn[i], wn2[i] = c.b_nom, c.wn_nom**2
                if c.harmonic is not None:
                    Ag[i], Bg[i], Cg[i], Dg[i] = _inverse_harmonic(c.harmonic, h)
        # an InverseFeedforwardPID without hysteresis inverts the linear part only
        ff_hyst_rows = [isinstance(c, InverseFeedforwardPID) and c.hysteresis is not None for c in ctrl]
        if ff_hyst and not all(fh for fh, on in zip(ff_hyst_rows, ff_on) if on):
            raise ValueError("InverseFeedforwardPID rows of one batch must all have, or all lack, a hysteresis model")

    # one scaled Everett table per distinct density scale, indexed per row
    uniq_scale = sorted(set(scale.tolist()))
    ev_tables = np.stack([ev * sc_ for sc_ in uniq_scale])
    ev_idx = np.array([uniq_scale.index(sc_) for sc_ in scale.tolist()], dtype=np.int64)
    for start in range(0, B, chunk):
        stop = min(B, start + chunk)
        sl = slice(start, stop)
        args_plant = (Ad[sl], Bd[sl], u_max[sl], int(substeps), hyst_on, thr, ev_tables, ev_idx[sl],
                      shift[sl], ist_rows[sl].copy(), fst_rows[sl].copy())
        args_sc = (r, d_in, d_out, n_ref, n_fb, noise_idx[sl], float(x_bound), float(u_bound))
        outs = tuple(out[nm][sl] for nm in ("x", "u", "ua", "v", "aux"))
        st, sk = status[sl], status_k[sl]
        serial = (stop - start) == 1  # one row: skip the thread pool
        if kind == "ladrc":
            mode, cff, rd_tab, rd_idx, tphi, tgp, tgc = ff_args
            (K.ladrc_serial if serial else K.ladrc_batch)(
                Phi[sl], Gam[sl], Hm[sl], Lc[sl], Kg[sl], b0[sl], pm[sl], mode[sl], cff[sl], rd_tab,
                rd_idx[sl], tphi[sl], tgp[sl], tgc[sl], *args_plant, *args_sc, *outs, st, sk)
        else:
            (K.pid_serial if serial else K.pid_batch)(kp[sl], ki[sl], kd[sl], tf[sl], float(h), pf_on[sl], ff_on[sl], Af[sl], Bf[sl],
                        Ag[sl], Bg[sl], Cg[sl], Dg[sl], bn[sl], wn2[sl], ff_hyst, fev, fist0.copy(), ffst0.copy(), *args_plant,
                        *args_sc, *outs, st, sk)
        # kernel outputs were written into views of `out`
        if progress:
            print(f"simulate_batch: {stop}/{B} trajectories", file=sys.stderr, flush=True)
        bad = np.nonzero(st)[0]
        if bad.size:
            i = int(bad[0])
            code, k = int(st[i]), int(sk[i])
            value = {1: out["x"][start + i, k], 2: out["u"][start + i, k]}.get(code, math.nan)
            bound = x_bound if code == 1 else u_bound
            raise SimulationDivergedError(start + i, k * h, K.STATUS_SIGNALS[code], float(value), bound)

    t = scenario.time()
    y = out["x"] + d_out[None, :]
    y_ideal = wcs = None
    if ideal_wc is not None:
        wcs = np.broadcast_to(np.asarray(ideal_wc, dtype=float).ravel(), (B,)).copy()
        y_ideal = np.empty_like(y)
        # the ideal loop of each row: with the row's feedforward source, if any
        keys = [(float(wcs[i]),) + _ideal_key(c) for i, c in enumerate(ctrl)]
        smooth = None
        for key in sorted(set(keys), key=repr):
            rows = [i for i, kk in enumerate(keys) if kk == key]
            wc_, src, wd = key
            if src in ("exact", "preview") and smooth is None:
                smooth = scenario.reference_continuous(scenario.time())
            y_ideal[rows] = ideal_closed_loop(r, wc_, h, ideal_order, ideal_hold, feedforward=src,
                                              smooth=smooth, td_bandwidth=wd)[None, :]
    return BatchResult(t=t, y=y, u=out["u"], u_applied=out["ua"], r=r.copy(), x=out["x"], v=out["v"],
                       aux=out["aux"], controller=kind, u_max=u_max, seeds=tuple(slist),
                       plants=tuple(plist), y_ideal=y_ideal, ideal_wc=wcs)
