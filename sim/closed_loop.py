"""Closed-loop simulation of a plant model with a discrete controller (one run or a batch).

Public API
----------
:func:`simulate` runs one trajectory, :func:`simulate_batch` many, in parallel over the rows on
every core (numba ``prange``; chunked in Python so a long batch shows progress and can be
interrupted; the compiled kernel releases the GIL, so threads run batches side by side).
A batch combines, row by row (each argument of length 1 or ``B``): controllers (all LADRC or
all PID-type), plant models (:class:`sim.models.LTIModel` and :class:`sim.models.PiezoModel`,
each row its own), plant variations (:class:`PlantVariation`) and noise seeds. Every row is
computed in the same order as alone: a row of a batch equals the same run alone bit for bit.
Results are frozen dataclasses, time first (:class:`SimulationResult`, :class:`BatchResult`).

Loop, per controller sample ``k`` (time ``k h``; :mod:`sim.scenario` for the signals)::

    y(k)   = x(k) + d_out(k)                  true output (the error figures use it)
    y_m(k) = y(k) + n_fb(k)                   measurement
    r_c(k) = r(k) + n_ref(k)                  reference seen by the controller
    u(k)   = controller(r_c, y_m, applied u(k-1))
    u_a(k) = clip(u(k), u_min, u_max)         amplifier limits
    plant over [kh, (k+1)h) driven by u_a(k) and d_in(k)   (sim.models: where each enters)

The noise is generated beforehand in numpy from seeded generators (:meth:`Scenario.noise`), so a
run depends only on its inputs: same seed, same result. A run whose output or control becomes
non-finite or exceeds the bounds raises :class:`SimulationDivergedError` naming the row, the
time and the signal, or with ``on_divergence="record"`` is recorded in the result (every other
row runs to the end).
"""

from __future__ import annotations

import functools
import math
import sys
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import scipy.linalg

from .controllers import DiscreteLADRC, InverseFeedforwardPID, PIDController
from .hysteresis import PreisachModel
from .metrics import ideal_closed_loop
from .models import (
    LTIModel,
    PiezoModel,
    _hysteresis_width,
    _n_inputs,
    _plant_records,
    _preisach_parts,
    _single_blas_thread,
    _Tables,
)
from .scenario import Scenario, format_time, time_unit

__all__ = [
    "PlantVariation",
    "SimulationResult",
    "BatchResult",
    "SimulationDivergedError",
    "simulate",
    "simulate_batch",
]

#: ``on_divergence`` values
DIVERGENCE_MODES = ("raise", "record")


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
        # the time in the unit that reads best (ms for a 48 ms divergence), ASCII "us"
        super().__init__(
            f"simulation diverged (batch row {row}): {signal} = {value:.6g} at t = "
            f"{format_time(time, '.6g', ascii=True)} (non-finite or |.| > {bound:.3g}); the "
            f"controller does not stabilize this plant")


    def summary(self) -> str:
        """When and why, for a table or a sentence: ``"diverged at t = 12.5 ms (|position y|
        exceeded the simulation's bound 1e+03)"`` (the time in the unit that reads best).

        Returns
        -------
        str
        """
        what = (f"{self.signal} became non-finite" if not math.isfinite(self.value) else
                f"|{self.signal}| exceeded the simulation's bound {self.bound:.3g}")
        return f"diverged at t = {format_time(self.time)} ({what})"

@dataclass(frozen=True)
class PlantVariation:
    """Per-trajectory deviation of the true plant from its model.

    Parameters
    ----------
    hysteresis_scale : float
        Multiplies the hysteresis: the Preisach density (loop height), or a Prandtl-Ishlinskii
        operator's play weights (its linear part kept); 1 nominal, > 0. ``1.2`` is a
        hysteresis drift of +20 %.
    hysteresis_shift : float
        Shift ``c`` of the loop along its input: ``P_c[v] = P[v - c]``.
    b_scale : float
        Multiplies the plant's input gain (piezo: ``b = K/m``; LTI: ``B`` and ``D``); ``b0``
        of the controller unchanged. > 0.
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


# ----------------------------------------------------------------------------- results
_TRACE_NAMES = ("t", "y", "u", "u_applied", "r", "x", "v", "aux")

_FIELDS_DOC = """
    Attributes
    ----------
    t : ndarray, shape (T,)
        Sample times (s), shared by all rows.
    y : ndarray, shape {S}
        True output ``x + d_out`` at the samples.
    u : ndarray, shape {S}
        Controller output (before the amplifier limits).
    u_applied : ndarray, shape {S}
        Applied control (clipped; before the delay and the input disturbance).
    r : ndarray, shape (T,)
        Commanded reference (no noise), shared by all rows.
    x : ndarray, shape {S}
        Plant output: the piezo's position, an LTI model's ``C xi + D v(k-1)``.
    v : ndarray, shape {S}
        The plant's internal input: the piezo's elongation ``v`` (``x = (I + P)[v]``), an LTI
        model's linear-part input held over the sample (its hysteresis output).
    aux : ndarray, shape {S}
        LADRC: the total-disturbance estimate ``z_{{n+1}}``; PID: the feedforward ``u_ff``.
    controller : str
        'ladrc', 'pid', 'inverse-pid' or 'pid-mixed' (PID rows with and without
        feedforward).
    u_min, u_max : {F}
        Amplifier limits.
    seed : {I}
        Noise seed.
    plant : {P}
        The deviation of the true plant from its model.
    model : {M}
        The plant model (:class:`sim.models.LTIModel` or :class:`sim.models.PiezoModel`).
    diverged : {D}
        Whether the run diverged (only with ``on_divergence="record"``; the traces are then NaN
        from the first sample each signal did not reach).
    divergence : {E}
        The :class:`SimulationDivergedError` describing the divergence (row, time, signal,
        value, bound), or None.
    y_ideal : ndarray, shape {S}, or None
        The ideal closed loop the run is measured against (when the simulation was given
        ``ideal_wc``).
    ideal_wc : {W} or None
        Its bandwidth ``wc`` (rad/s).
"""


@dataclass(frozen=True, eq=False)
class _Traces:
    # the fields of both result kinds, defined once (their docstrings: _FIELDS_DOC)
    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    u_applied: np.ndarray
    r: np.ndarray
    x: np.ndarray
    v: np.ndarray
    aux: np.ndarray
    controller: str
    u_min: Any
    u_max: Any
    seed: Any
    plant: Any
    model: Any
    diverged: Any
    divergence: Any
    y_ideal: np.ndarray | None = None
    ideal_wc: Any = None

    def arrays(self) -> dict[str, np.ndarray]:
        """The traces as a dict of arrays (e.g. for ``numpy.savez``), time first.

        Returns
        -------
        dict
            ``t, y, u, u_applied, r, x, v, aux`` and ``y_ideal`` when the result carries it.
        """
        out = {name: getattr(self, name) for name in _TRACE_NAMES}
        if self.y_ideal is not None:
            out["y_ideal"] = self.y_ideal
        return out

    def plot(self, ax=None):
        """Plot ``r`` and ``y`` (top) and ``u`` (bottom), every row of a batch; returns the figure.

        Parameters
        ----------
        ax : sequence of two matplotlib.axes.Axes, optional
            Axes for the output (reference units) and the control (control units), both
            against time in the unit that suits the run's length (µs for 500 µs, ms for
            100 ms: :func:`sim.scenario.time_unit`); ``None`` (default) creates a new figure
            with two rows.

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
        # the run's span: its last sample time plus one sample (the scenario's duration)
        t = np.asarray(self.t, dtype=float)
        span = float(t[-1] + (t[1] - t[0])) if t.size > 1 else 1.0
        unit, factor = time_unit(span)
        t_us = t * factor
        y, u, ua = (np.atleast_2d(a) for a in (self.y, self.u, self.u_applied))
        one = y.shape[0] == 1
        axes[0].plot(t_us, self.r, label="r", lw=0.8)
        for i in range(y.shape[0]):
            axes[0].plot(t_us, y[i], label="y" if one else f"y[{i}]", lw=0.8, ls="--")
            axes[1].plot(t_us, u[i], lw=0.6, label="u" if one else f"u[{i}]")
            axes[1].plot(t_us, ua[i], lw=0.6, label="u applied" if one else f"u applied[{i}]")
        axes[0].set_ylabel("output (ref. units)")
        axes[0].legend(loc="upper right")
        axes[1].set_ylabel("control (units)")
        axes[1].set_xlabel(f"t [{unit}]")
        axes[1].legend(loc="upper right")
        return fig


@dataclass(frozen=True, eq=False)
class SimulationResult(_Traces):
    __doc__ = ("One closed-loop trajectory (arrays of length ``T``; time first).\n"
               + _FIELDS_DOC.format(S="(T,)", F="float", I="int", P="PlantVariation",
                                    M="model", D="bool", E="SimulationDivergedError or None",
                                    W="float"))


@dataclass(frozen=True, eq=False)
class BatchResult(_Traces):
    __doc__ = ("A batch of ``B`` closed-loop trajectories: the fields of "
               ":class:`SimulationResult` with a leading batch axis.\n\n"
               "    ``len(batch)`` is ``B``; :meth:`trajectory` extracts one row.\n"
               + _FIELDS_DOC.format(S="(B, T)", F="ndarray, shape (B,)", I="tuple of int",
                                    P="tuple of PlantVariation", M="tuple of models",
                                    D="ndarray of bool, shape (B,)",
                                    E="tuple of SimulationDivergedError or None",
                                    W="ndarray, shape (B,),"))

    def __len__(self) -> int:
        return int(self.y.shape[0])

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
            u_min=float(self.u_min[i]), u_max=float(self.u_max[i]), seed=int(self.seed[i]),
            plant=self.plant[i], model=self.model[i], diverged=bool(self.diverged[i]),
            divergence=self.divergence[i],
            y_ideal=None if self.y_ideal is None else self.y_ideal[i],
            ideal_wc=None if self.ideal_wc is None else float(self.ideal_wc[i]))


# ----------------------------------------------------------------------------- helpers
def _as_list(name: str, value: Any, kinds: tuple) -> list:
    if isinstance(value, kinds):
        return [value]
    try:
        out = list(value)
    except TypeError:
        raise TypeError(f"{name} must be a {' or '.join(k.__name__ for k in kinds)} or a sequence "
                        f"of them, got {type(value).__name__}") from None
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
def _signals(scenario: Scenario) -> np.ndarray:
    # reference and disturbances (3, T) depend on the (frozen, hashable) scenario only: cached
    out = np.stack([scenario.reference_samples(), scenario.input_disturbance_signal(),
                    scenario.output_disturbance_signal()])
    out.setflags(write=False)
    return out


@functools.lru_cache(maxsize=16)
def _time(scenario: Scenario) -> np.ndarray:
    t = scenario.time()
    t.setflags(write=False)
    return t


@functools.lru_cache(maxsize=4096)
def _noise_cached(scenario: Scenario, seed: int) -> tuple:
    # the noise inside its windows only (small): cached per (scenario, seed)
    out = scenario.noise_samples(seed)
    for idx, values in out:
        idx.setflags(write=False)
        values.setflags(write=False)
    return out


@functools.lru_cache(maxsize=16)
def _noise_positions(scenario: Scenario) -> np.ndarray:
    """``(2, T)`` position of each sample in its noise source's window values, 0 outside.

    The windows are the scenario's, the same for every seed: the kernel reads
    ``values[pos[k]]`` with ``values[0] = 0`` (read-only, cached per scenario).
    """
    pos = np.zeros((2, scenario.n_steps), dtype=np.int32)
    for j, (idx, _) in enumerate(_noise_cached(scenario, scenario.seed)):
        pos[j, idx] = np.arange(1, idx.size + 1, dtype=np.int32)
    pos.setflags(write=False)
    return pos


def _noise_rows(scenario: Scenario, seeds: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """The window values ``(S, 2, 1 + W)`` of the distinct seeds (``[..., 0] = 0``) and each
    row's index into them (:func:`_noise_positions` places them in time)."""
    uniq = sorted(set(seeds))
    pos = {s: i for i, s in enumerate(uniq)}
    parts = [_noise_cached(scenario, s) for s in uniq]
    width = 1 + max(idx.size for idx, _ in parts[0])
    noise = np.zeros((len(uniq), 2, width))
    for i, part in enumerate(parts):
        for j, (idx, values) in enumerate(part):
            noise[i, j, 1:1 + idx.size] = values
    return noise, np.array([pos[s] for s in seeds], dtype=np.int64)


def _ideal_key(controller) -> tuple:
    """(feedforward source, td bandwidth) of a row's ideal loop; (None, None) without feedforward."""
    ff = getattr(controller, "feedforward", None)
    if ff is None:
        return (None, None)
    return (ff.source, ff.td_bandwidth if ff.source == "td" else None)


@functools.lru_cache(maxsize=1024)
def _ladrc_row(c: DiscreteLADRC) -> np.ndarray:
    """One LADRC record (read-only, cached per controller; the table index is set per call)."""
    from ._closed_loop_kernels import ladrc_dtype

    rec = np.zeros(1, ladrc_dtype(c.order + 1))
    r = rec[0]
    r["Phi"], r["Gamma"], r["H"], r["Lc"], r["K"], r["Cff"] = c.Phi, c.Gamma, c.H, c.L_c, c.k, c.c_ff
    r["b0"], r["p_meas"] = c.b0, c.p_on == "measured"
    ff = c.feedforward
    if ff is not None and ff.source == "td":
        r["ff_mode"] = 2
        r["TdPhi"], r["TdGp"], r["TdGc"] = ff.td_Phi, ff.td_G_prev, ff.td_G_curr
    elif ff is not None:
        r["ff_mode"] = 1
    rec.setflags(write=False)
    return rec


def _ladrc_records(ctrl: list, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """LADRC rows of one order as records, and their reference-derivative tables ``(Q, T, n)``."""
    rows = [_ladrc_row(c) for c in ctrl]
    rec = np.empty(len(rows), rows[0].dtype)
    for i, row in enumerate(rows):
        rec[i] = row[0]
    tables: list[np.ndarray] = []
    index: dict = {}
    for i, c in enumerate(ctrl):
        ff = c.feedforward
        if ff is None or ff.source == "td":
            continue
        key = (ff.source, None if ff.stencil is None else ff.stencil.tobytes())
        if key not in index:
            index[key] = len(tables)
            tables.append(ff.derivative_table(scenario))
        rec["rd_idx"][i] = index[key]
    # a dummy table when no row reads one (never indexed)
    m = rec.dtype["Phi"].shape[0]
    rd = np.stack(tables) if tables else np.zeros((1, 1, m - 1))
    return rec, rd


@functools.lru_cache(maxsize=1024)
def _pid_row(c, h: float) -> np.ndarray:
    """One PID-type record (read-only, cached; the feedforward's hysteresis is added per call)."""
    from ._closed_loop_kernels import pid_dtype

    rec = np.zeros(1, pid_dtype())
    r = rec[0]
    p = c.pid if isinstance(c, InverseFeedforwardPID) else c
    r["kp"], r["ki"], r["kd"], r["tf"], r["h"] = p.kp, p.ki, p.kd, p.tf, h
    r["Dg"] = 1.0
    wf = c.prefilter_bandwidth
    if wf is not None:
        r["pf_on"] = 1
        r["Af"], r["Bf"] = _zoh2(wf, h)
    if isinstance(c, InverseFeedforwardPID):
        r["ff_on"] = 1
        r["b_nom"], r["wn2"] = c.b_nom, c.wn_nom**2
        if c.harmonic is not None:
            r["Ag"], r["Bg"], r["Cg"], r["Dg"] = _inverse_harmonic(c.harmonic, h)
    rec.setflags(write=False)
    return rec


def _pid_records(ctrl: list, h: float, tables: _Tables, istate: np.ndarray,
                 fstate: np.ndarray) -> np.ndarray:
    """PID-type rows as records; the feedforward's nominal Preisach memory goes to slot 1."""
    rows = [_pid_row(c, h) for c in ctrl]
    rec = np.empty(len(rows), rows[0].dtype)
    for i, row in enumerate(rows):
        rec[i] = row[0]
    for i, c in enumerate(ctrl):
        hyst = getattr(c, "hysteresis", None)
        if hyst is None:
            continue
        if not (isinstance(hyst, PreisachModel)
                or (isinstance(hyst, tuple) and isinstance(hyst[0], PreisachModel))):
            raise TypeError("InverseFeedforwardPID.hysteresis must be a PreisachModel (or one "
                            f"with its state) for the simulation, got {type(hyst).__name__}")
        model, ist0, fst0 = _preisach_parts(hyst)
        r = rec[i]
        r["ff_hyst"], r["ff_n"] = 1, model.n
        r["ff_thr_off"] = tables.add(("thr", id(model)), model, lambda: model.thresholds)
        r["ff_ev_off"] = tables.add(("ev", id(model), 1.0), model, lambda: model.everett)
        istate[i, 1, :model.n + 2] = ist0
        fstate[i, 1, :model.n + 1] = fst0
    return rec


def _ff_width(c) -> int:
    hyst = getattr(c, "hysteresis", None)
    if hyst is None:
        return 0
    return (hyst[0] if isinstance(hyst, tuple) else hyst).n + 2


def _divergence(status_row, out, row: int, h: float, x_bound: float, u_bound: float):
    from ._closed_loop_kernels import STATUS_SIGNALS

    code, k = int(status_row[0]), int(status_row[1])
    value = {1: out[0, row, k], 2: out[2, row, k]}.get(code, math.nan)
    bound = x_bound if code == 1 else u_bound
    return SimulationDivergedError(row, k * h, STATUS_SIGNALS[code], float(value), bound)


def _blank_after(out, row: int, code: int, k: int) -> None:
    # a diverged row: the traces end at sample k (x, y, and u when it was the offender, written)
    out[:2, row, k + 1:] = np.nan
    if code == 1:
        out[1, row, k] = np.nan  # y = x + d_out was not written for an offending x
    first = 3 if code == 2 else 2
    out[first:, row, k:] = np.nan
    if code == 2:
        out[2, row, k + 1:] = np.nan


def _pack(ctrl: list, mlist: list, plist: list, is_ladrc: list, noise_idx: np.ndarray,
          scenario: Scenario, K) -> tuple[list, np.ndarray]:
    """The kernel calls of a batch: rows grouped by compiled specialization, packed as records."""
    h = scenario.h
    tables = _Tables()
    # rows that share the compiled specialization: controller order, plant states and kind
    groups: dict[tuple, list[int]] = {}
    for i, (c, mdl) in enumerate(zip(ctrl, mlist)):
        key = (c.order if is_ladrc[i] else 0, mdl.order, _n_inputs(mdl))
        groups.setdefault(key, []).append(i)
    calls = []
    for (order, ns, n_in), rows in groups.items():
        G = len(rows)
        W = max(1, max(_hysteresis_width(mlist[i]) for i in rows),
                max((_ff_width(ctrl[i]) for i in rows), default=0))
        istate = np.zeros((G, 2, W), dtype=np.int64)
        fstate = np.zeros((G, 2, W))
        plant = _plant_records([mlist[i] for i in rows], h, [plist[i] for i in rows], tables,
                               istate, fstate, K.plant_dtype(ns, n_in))
        dbuf = np.zeros((G, max(1, int(plant["delay"].max()))))
        sub = [ctrl[i] for i in rows]
        if order:
            lad, rd = _ladrc_records(sub, scenario)
            pid = np.zeros(1, K.pid_dtype())
            pid["h"] = 1.0
        else:
            lad, rd = np.zeros(1, K.ladrc_dtype(1)), np.zeros((1, 1, 1))
            pid = _pid_records(sub, h, tables, istate, fstate)
        rowinfo = np.stack([np.asarray(rows, dtype=np.int64), noise_idx[rows]], axis=1)
        calls.append((rows, order, lad, pid, plant, rowinfo, istate, fstate, dbuf, rd))
    return calls, tables.array()


# ----------------------------------------------------------------------------- public API
def simulate(controller, *, scenario: Scenario, model: LTIModel | PiezoModel,
             plant: PlantVariation | None = None, seed: int | None = None,
             x_bound: float = 1e3, u_bound: float = 1e9, ideal_wc: float | None = None,
             ideal_order: int = 2, ideal_hold: str = "foh",
             on_divergence: str = "raise") -> SimulationResult:
    """Simulate one closed-loop trajectory.

    Parameters
    ----------
    controller : DiscreteLADRC, PIDController or InverseFeedforwardPID
        Its sample time must equal ``scenario.h``.
    scenario : Scenario
        Reference, events and noise.
    model : LTIModel or PiezoModel
        The true plant (:mod:`sim.models`).
    plant : PlantVariation, optional
        Deviation of the true plant from its model (hysteresis drift, gain mismatch).
    seed : int, optional
        Noise seed (default ``scenario.seed``).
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
    on_divergence : {'raise', 'record'}
        ``'raise'`` (default): a divergence raises :class:`SimulationDivergedError`.
        ``'record'``: the result says so (``diverged``, ``divergence``; NaN traces after it).

    Returns
    -------
    SimulationResult

    Raises
    ------
    TypeError, ValueError
        Bad arguments (see :func:`simulate_batch`).
    SimulationDivergedError
        If the output or control become non-finite or exceed the bounds (``'raise'``).
    """
    if isinstance(model, (list, tuple)):
        raise TypeError("simulate takes one model (simulate_batch takes one per row)")
    res = simulate_batch([controller], scenario=scenario, model=model,
                         plants=None if plant is None else [plant],
                         seeds=None if seed is None else [seed], x_bound=x_bound,
                         u_bound=u_bound, ideal_wc=ideal_wc, ideal_order=ideal_order,
                         ideal_hold=ideal_hold, on_divergence=on_divergence)
    return res.trajectory(0)


def simulate_batch(controllers, *, scenario: Scenario, model,
                   plants: Sequence[PlantVariation] | PlantVariation | None = None,
                   seeds: Sequence[int] | int | None = None, x_bound: float = 1e3,
                   u_bound: float = 1e9, chunk: int | None = None, progress: bool = False,
                   ideal_wc=None, ideal_order: int = 2, ideal_hold: str = "foh",
                   on_divergence: str = "raise") -> BatchResult:
    """Simulate a batch of closed-loop trajectories in parallel.

    Parameters
    ----------
    controllers : controller or sequence of controllers
        All :class:`DiscreteLADRC` or all PID-type (:class:`PIDController` /
        :class:`InverseFeedforwardPID`, may be mixed). Length 1 or ``B``; every sample time
        must equal ``scenario.h``.
    scenario : Scenario
        Reference, events and noise, shared by all rows.
    model : LTIModel, PiezoModel or sequence of them
        The true plant of every row (length 1 or ``B``; kinds and orders may differ).
    plants : PlantVariation or sequence, optional
        Deviation of each row's plant from its model, length 1 or ``B`` (default: none).
    seeds : int or sequence of int, optional
        Noise seeds (>= 0), length 1 or ``B`` (default ``scenario.seed``).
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
    on_divergence : {'raise', 'record'}
        ``'raise'`` (default): the first diverging row raises :class:`SimulationDivergedError`
        (naming it). ``'record'``: every row runs; the result's ``diverged`` and
        ``divergence`` say which rows diverged, when and why, their traces NaN after it.

    Returns
    -------
    BatchResult

    Raises
    ------
    TypeError
        Wrong argument types, or LADRC and PID-type controllers in one batch.
    ValueError
        Out-of-range arguments, lengths other than 1 or ``B``, or a controller sample time
        other than ``scenario.h``.
    SimulationDivergedError
        With ``on_divergence='raise'``, if a row's output or control becomes non-finite or
        exceeds the bounds (the error names the row).
    """
    if not isinstance(scenario, Scenario):
        raise TypeError("scenario must be a sim.scenario.Scenario")
    for name, val in (("x_bound", x_bound), ("u_bound", u_bound)):
        if not (isinstance(val, (int, float)) and not isinstance(val, bool) and val > 0
                and not math.isnan(val)):
            raise ValueError(f"{name} must be > 0, got {val!r}")
    if ideal_hold not in ("foh", "zoh"):
        raise ValueError(f"ideal_hold must be 'foh' or 'zoh', got {ideal_hold!r}")
    if on_divergence not in DIVERGENCE_MODES:
        raise ValueError(f"on_divergence must be 'raise' or 'record', got {on_divergence!r}")
    if chunk is None:
        chunk = 64
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ValueError(f"chunk must be an integer >= 1, got {chunk!r}")

    ctrl = _as_list("controllers", controllers, (DiscreteLADRC, PIDController, InverseFeedforwardPID))
    mlist = _as_list("model", model, (LTIModel, PiezoModel))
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
    B = _broadcast({"controllers": ctrl, "model": mlist, "plants": plist, "seeds": slist})
    ctrl = ctrl * B if len(ctrl) == 1 else ctrl
    mlist = mlist * B if len(mlist) == 1 else mlist
    plist = plist * B if len(plist) == 1 else plist
    slist = [int(s) for s in (slist * B if len(slist) == 1 else slist)]

    is_ladrc = [isinstance(c, DiscreteLADRC) for c in ctrl]
    if any(is_ladrc) and not all(is_ladrc):
        raise TypeError("a batch must hold only DiscreteLADRC or only PID-type controllers")
    h = scenario.h
    for c in ctrl:
        # exactly: the controller's matrices are built for its h, and one owner of the sample
        # time (the design) hands the same float to the scenario; a "near" h is a second owner
        if c.h != h:
            raise ValueError(f"controller sample time h = {c.h!r} differs from scenario.h = {h!r}")
    if is_ladrc[0]:
        kind = "ladrc"
    else:
        kinds = {"inverse-pid" if isinstance(c, InverseFeedforwardPID) else "pid" for c in ctrl}
        kind = kinds.pop() if len(kinds) == 1 else "pid-mixed"

    from . import _closed_loop_kernels as K

    T = scenario.n_steps
    sig = _signals(scenario)
    noise, noise_idx = _noise_rows(scenario, slist)
    npos = _noise_positions(scenario)
    bounds = np.array([float(x_bound), float(u_bound)])
    # every entry is written by the kernel up to a divergence (then NaN after it)
    out = np.empty((6, B, T))
    status = np.zeros((B, 2), dtype=np.int64)

    with _single_blas_thread():
        calls, htab = _pack(ctrl, mlist, plist, is_ladrc, noise_idx, scenario, K)


    from numba import get_num_threads, parallel_chunksize

    done = 0
    for rows, order, lad, pid, plant, rowinfo, istate, fstate, dbuf, rd in calls:
        for start in range(0, len(rows), chunk):
            sl = slice(start, min(len(rows), start + chunk))
            n_rows = sl.stop - sl.start
            args = (lad[sl] if order else lad, pid if order else pid[sl], plant[sl], rowinfo[sl],
                    htab, istate[sl], fstate[sl], dbuf[sl], sig, noise, npos, rd, bounds, out,
                    status)
            if n_rows == 1 or get_num_threads() == 1:
                # one row, or one thread allowed (numba's setting of this thread): no pool
                K.closed_loop_serial(*args)
            else:
                # rows handed out one at a time: a thread the machine slows takes fewer
                with parallel_chunksize(1):
                    K.closed_loop_batch(*args)
            done += n_rows
            if progress:
                print(f"simulate_batch: {done}/{B} trajectories", file=sys.stderr, flush=True)
            if on_divergence == "raise":
                bad = [i for i in rows[sl] if status[i, 0]]
                if bad:
                    raise _divergence(status[bad[0]], out, bad[0], h, x_bound, u_bound)

    diverged = status[:, 0] != 0
    divergence = [None] * B
    for i in np.flatnonzero(diverged):
        divergence[i] = _divergence(status[i], out, int(i), h, x_bound, u_bound)
        _blank_after(out, int(i), int(status[i, 0]), int(status[i, 1]))

    t = _time(scenario)
    r = sig[0]  # read-only, shared by every result of the scenario
    y = out[1]
    y_ideal = wcs = None
    if ideal_wc is not None:
        wcs = np.broadcast_to(np.asarray(ideal_wc, dtype=float).ravel(), (B,)).copy()
        y_ideal = np.empty_like(y)
        # the ideal loop of each row: with the row's feedforward source, if any
        keys = [(float(wcs[i]),) + _ideal_key(c) for i, c in enumerate(ctrl)]
        smooth = None
        with _single_blas_thread():
            for key in sorted(set(keys), key=repr):
                rws = [i for i, kk in enumerate(keys) if kk == key]
                wc_, src, wd = key
                if src in ("exact", "preview") and smooth is None:
                    smooth = scenario.reference_continuous(t)
                y_ideal[rws] = ideal_closed_loop(r, wc_, h, ideal_order, ideal_hold,
                                                 feedforward=src, smooth=smooth,
                                                 td_bandwidth=wd)[None, :]
    limits = np.array([(-m.actuator.u_max, m.actuator.u_max) if isinstance(m, PiezoModel)
                       else (m.u_min, m.u_max) for m in mlist], dtype=float).reshape(B, 2)
    return BatchResult(t=t, y=y, u=out[2], u_applied=out[3], r=r, x=out[0], v=out[4], aux=out[5],
                       controller=kind, u_min=limits[:, 0], u_max=limits[:, 1], seed=tuple(slist),
                       plant=tuple(plist), model=tuple(mlist), diverged=diverged,
                       divergence=tuple(divergence), y_ideal=y_ideal, ideal_wc=wcs)
