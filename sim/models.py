"""Time-domain plant models for the closed loop: any LTI plant (Hammerstein input hysteresis,
delay, limits) and the quasilinear piezo actuator.

Two kinds, frozen dataclasses that :func:`sim.closed_loop.simulate` / ``simulate_batch`` take
as ``model`` (one for every row, or one per row):

:class:`LTIModel`
    Any proper continuous SISO LTI plant of 1 to :data:`MAX_STATES` states, from ``(A, B, C, D)``,
    from a transfer function (:meth:`LTIModel.from_tf`) or the ideal ``b / s^n``
    (:meth:`LTIModel.ideal`), simulated exactly between the samples: the held input's zero-order
    hold ``Phi, Gamma`` comes from one matrix exponential ``expm([[A, B], [0, 0]] h)``. Optional
    input hysteresis in Hammerstein form, an input delay of whole samples and asymmetric
    amplifier limits.
:class:`PiezoModel`
    The quasilinear piezo of :mod:`sim.actuator` (``m x'' + k v = F``, ``x = (I + P)[v]``) with
    its Preisach operator, solved exactly each substep by ``(I + P)^{-1}``. Not a Hammerstein
    model: the hysteresis sits inside the mechanics.

The signal chain of one sample ``k`` (time ``k h``) for an :class:`LTIModel`::

    u_a(k)  = clip(u(k), u_min, u_max)        applied control (the controller's observer sees it)
    u_d(k)  = u_a(k - delay)                  input delay (u_a = 0 before the start)
    u_in(k) = u_d(k) + d_in(k)                the input disturbance enters at the actuator input
    v(k)    = H[u_in](k)                      input hysteresis (identity without one)
    xi((k+1) h) = Phi xi(k h) + Gamma v(k)    v held over [k h, (k+1) h): exact ZOH
    x(k)    = C xi(k h) + D v(k-1)            output sampled before the new input is applied

and for the :class:`PiezoModel` the chain of :mod:`sim.actuator` with
``u_in = u_a + d_in`` (no delay). The per-row deviation :class:`sim.closed_loop.PlantVariation`
applies to both: ``hysteresis_scale`` ``s`` and ``hysteresis_shift`` ``c`` turn the operator into
``s P[. - c]`` (a Prandtl-Ishlinskii operator: ``a0 (. - c) + s sum_i w_i p_i[. - c]``, the loop
scaled, its linear part kept), ``b_scale`` multiplies the input gain (LTI: ``B`` and ``D``, applied
to ``Gamma`` and ``D`` of the exact ZOH; piezo: ``b = K/m``).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from .actuator import PiezoParameters, discretize
from .hysteresis import PrandtlIshlinskii, PreisachModel, PreisachState

__all__ = ["LTIModel", "PiezoModel", "MAX_STATES", "MAX_DELAY"]

#: states an :class:`LTIModel` may have (its order)
MAX_STATES = 8
#: largest input delay in samples
MAX_DELAY = 1 << 20


def _finite_array(name: str, value: Any) -> np.ndarray:
    if isinstance(value, (str, bytes)):
        raise TypeError(f"{name} must be an array of real numbers, got {type(value).__name__}")
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an array of real numbers, got {type(value).__name__}") from None
    if np.iscomplexobj(np.asarray(value)):
        raise TypeError(f"{name} must be real, got complex entries")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (no inf or NaN)")
    return a


def _real(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    return float(value)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a


def _check_options(obj) -> None:
    """Validate the hysteresis, delay and limits of an :class:`LTIModel`."""
    hyst = obj.hysteresis
    ok = (hyst is None or isinstance(hyst, (PreisachModel, PrandtlIshlinskii))
          or (isinstance(hyst, tuple) and len(hyst) == 2
              and ((isinstance(hyst[0], PreisachModel) and isinstance(hyst[1], PreisachState))
                   or (isinstance(hyst[0], PrandtlIshlinskii) and isinstance(hyst[1], np.ndarray)))))
    if not ok:
        raise TypeError("hysteresis must be None, a PreisachModel, a PrandtlIshlinskii, or one of "
                        "them with its initial state ((PreisachModel, PreisachState) or "
                        f"(PrandtlIshlinskii, play-state array)); got {type(hyst).__name__}")
    if isinstance(hyst, tuple):
        op, state = hyst
        if isinstance(op, PreisachModel):
            op._check_state(state)
            if state.istate.shape[0] != 1 or state.batch is not None:
                raise ValueError("the hysteresis' initial PreisachState must be of one trajectory "
                                 "(model.new_state(...) without batch)")
        elif state.shape != op.radii.shape or not np.all(np.isfinite(state)):
            raise ValueError(f"the Prandtl-Ishlinskii initial state must be finite, shape "
                             f"{op.radii.shape}, got shape {state.shape}")
    d = obj.delay
    if isinstance(d, bool) or not isinstance(d, (int, np.integer)):
        raise TypeError(f"delay must be an integer number of samples, got {type(d).__name__}")
    if not 0 <= d <= MAX_DELAY:
        raise ValueError(f"delay must be in [0, {MAX_DELAY}] samples, got {d!r}")
    object.__setattr__(obj, "delay", int(d))
    lo, hi = _real("u_min", obj.u_min), _real("u_max", obj.u_max)
    if math.isnan(lo) or math.isnan(hi):
        raise ValueError("u_min and u_max must not be NaN (use -inf / inf for no limit)")
    if not lo < hi:
        raise ValueError(f"u_min must be < u_max (-inf / inf allowed), got u_min = {lo!r}, "
                         f"u_max = {hi!r}")
    object.__setattr__(obj, "u_min", lo)
    object.__setattr__(obj, "u_max", hi)


@dataclass(frozen=True, eq=False)
class LTIModel:
    """A proper continuous SISO LTI plant, simulated exactly between samples (ZOH of the held input).

    ``xi' = A xi + B v``, ``x = C xi + D v``, with ``v`` the linear part's input: the actuator
    input after the optional delay and input hysteresis (the module docstring gives the chain).

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix, ``1 <= n <= MAX_STATES`` (8), finite.
    B : array_like, shape (n,) or (n, 1)
        Input vector, finite.
    C : array_like, shape (n,) or (1, n)
        Output row, finite.
    D : float, default 0
        Direct feedthrough, finite. The output is sampled just before the new input is
        applied, so it sees ``D v(k-1)``.
    hysteresis : PreisachModel, PrandtlIshlinskii, tuple or None
        Input hysteresis in Hammerstein form, ``v = H[u_in]``, held over each sample.
        A :class:`~sim.hysteresis.PreisachModel` starts demagnetized, a
        :class:`~sim.hysteresis.PrandtlIshlinskii` from the virgin state (plays at 0);
        ``(model, state)`` gives another start (a one-trajectory ``PreisachState``, or the play
        states, shape ``(R,)``). None (default): ``v = u_in``.
    delay : int, default 0
        Input delay in samples, ``0 <= delay <= MAX_DELAY``: ``u_d(k) = u_a(k - delay)``, zero
        before the start.
    u_min, u_max : float
        Amplifier limits on the applied control (control units), ``u_min < u_max``; ``-inf`` /
        ``inf`` (the defaults) for none.

    Attributes
    ----------
    order : int
        Number of states ``n``.

    Raises
    ------
    TypeError
        Non-numeric matrices or options, a hysteresis of another type.
    ValueError
        Shapes that do not match, more than ``MAX_STATES`` states, non-finite entries, a delay
        out of range, ``u_min >= u_max``.

    Notes
    -----
    What the simulation's result fields mean for this kind: ``x`` the plant output
    ``C xi + D v(k-1)`` at ``k h``, ``y = x + d_out``, ``u_applied`` the clipped control
    ``u_a(k)`` (before the delay and the input disturbance), ``v`` the linear part's input
    ``v(k)`` held over ``[k h, (k+1) h)`` (the hysteresis output; ``u_in`` without
    hysteresis).

    The ZOH is computed on a diagonally balanced copy of ``(A, B, C)`` (a similarity by powers
    of two: the same input-output map, better conditioned for the matrix exponential when the
    coefficients span many decades, e.g. a companion form).

    Examples
    --------
    >>> from sim.models import LTIModel
    >>> plant = LTIModel.from_tf([2e9, 1e14], [1, 4000, 9.03e8, 9e11], u_min=-1, u_max=1)
    >>> plant.order
    3
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: float = 0.0
    hysteresis: Any = None
    delay: int = 0
    u_min: float = -math.inf
    u_max: float = math.inf

    def __post_init__(self) -> None:
        A = _finite_array("A", self.A)
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise ValueError(f"A must be a square matrix (n, n), got shape {A.shape}")
        n = A.shape[0]
        if not 1 <= n <= MAX_STATES:
            raise ValueError(f"the model must have 1 to {MAX_STATES} states, got {n}")
        B = _finite_array("B", self.B)
        if B.shape not in ((n,), (n, 1)):
            raise ValueError(f"B must have shape ({n},) or ({n}, 1) to match A, got {B.shape}")
        C = _finite_array("C", self.C)
        if C.shape not in ((n,), (1, n)):
            raise ValueError(f"C must have shape ({n},) or (1, {n}) to match A, got {C.shape}")
        D = _finite_array("D", self.D)
        if D.size != 1:
            raise ValueError(f"D must be a scalar (one input, one output), got shape {D.shape}")
        object.__setattr__(self, "A", _readonly(A))
        object.__setattr__(self, "B", _readonly(B.ravel()))
        object.__setattr__(self, "C", _readonly(C.ravel()))
        object.__setattr__(self, "D", float(D.ravel()[0]))
        _check_options(self)

    @classmethod
    def from_tf(cls, num, den, **options) -> "LTIModel":
        """From a transfer function ``num(s) / den(s)``, coefficients highest power first.

        Parameters
        ----------
        num, den : array_like of float
            Finite real coefficients; ``den[0] != 0``, ``1 <= deg den <= MAX_STATES`` and
            ``deg num <= deg den`` (proper; leading zeros of ``num`` do not count).
        **options
            ``hysteresis``, ``delay``, ``u_min``, ``u_max`` as in the class.

        Returns
        -------
        LTIModel
            The controllable canonical realization (``D`` the high-frequency gain when
            biproper).

        Raises
        ------
        TypeError, ValueError
            Non-numeric or non-finite coefficients, ``den[0] == 0``, a degree out of range, an
            improper transfer function, or bad options.
        """
        num = _finite_array("num", num)
        den = _finite_array("den", den)
        if num.ndim != 1 or den.ndim != 1 or num.size == 0 or den.size == 0:
            raise ValueError("num and den must be non-empty 1-D coefficient sequences "
                             "(highest power first)")
        if den[0] == 0:
            raise ValueError("den[0] (the highest-power coefficient) must be non-zero")
        n = den.size - 1
        if not 1 <= n <= MAX_STATES:
            raise ValueError(f"den must have degree 1 to {MAX_STATES} (the model's states), "
                             f"got degree {n}")
        nz = np.flatnonzero(num)
        num = num[nz[0]:] if nz.size else np.zeros(1)
        if num.size - 1 > n:
            raise ValueError(f"the transfer function must be proper: deg num = {num.size - 1} > "
                             f"deg den = {n}")
        a = den[1:] / den[0]
        bn = np.zeros(n + 1)
        bn[n + 1 - num.size:] = num / den[0]
        # x_i' = x_{i+1}, x_n' = -a_n x_1 - ... - a_1 x_n + v; y = sum (b_i - a_i b_0) x + b_0 v
        A = np.eye(n, k=1)
        A[-1, :] = -a[::-1]
        B = np.zeros(n)
        B[-1] = 1.0
        C = (bn[1:] - a * bn[0])[::-1]
        return cls(A, B, C, float(bn[0]), **options)

    @classmethod
    def ideal(cls, b: float, order: int, **options) -> "LTIModel":
        """The ideal plant ``b / s^n`` (a chain of ``n`` integrators), states ``y, y', ..., y^(n-1)``.

        Parameters
        ----------
        b : float
            High-frequency gain, finite and non-zero.
        order : int
            ``n``, 1 to ``MAX_STATES``.
        **options
            ``hysteresis``, ``delay``, ``u_min``, ``u_max`` as in the class.

        Returns
        -------
        LTIModel

        Raises
        ------
        TypeError, ValueError
            ``b`` not a finite non-zero real, ``order`` not an integer in range, bad options.
        """
        b = _real("b", b)
        if not math.isfinite(b) or b == 0:
            raise ValueError(f"b must be finite and non-zero, got {b!r}")
        if isinstance(order, bool) or not isinstance(order, (int, np.integer)):
            raise TypeError(f"order must be an integer, got {type(order).__name__}")
        if not 1 <= order <= MAX_STATES:
            raise ValueError(f"order must be in [1, {MAX_STATES}], got {order!r}")
        n = int(order)
        B = np.zeros(n)
        B[-1] = b
        return cls(np.eye(n, k=1), B, np.eye(n)[0], 0.0, **options)

    @property
    def order(self) -> int:
        """Number of states ``n``."""
        return int(self.A.shape[0])

    def replace(self, **changes: Any) -> "LTIModel":
        """A copy with ``changes`` applied (validated like the constructor)."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise TypeError(f"unknown LTIModel field(s): {sorted(unknown)}")
        return replace(self, **changes)

    def zoh(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """Exact zero-order hold over ``h`` on the balanced realization: ``(Phi, Gamma)``.

        Parameters
        ----------
        h : float
            Sample time in s, finite and > 0.

        Returns
        -------
        tuple of ndarray
            ``Phi = exp(A h)`` (n, n) and ``Gamma = int_0^h exp(A t) dt B`` (n,), top-left and
            top-right blocks of one ``expm([[A, B], [0, 0]] h)``; in the balanced state
            coordinates that :meth:`output_row` also uses (read-only, cached per ``h``).
        """
        h = _real("h", h)
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"h must be finite and > 0, got {h!r}")
        return _lti_zoh(self, h)[:2]

    def output_row(self) -> np.ndarray:
        """``C`` in the balanced state coordinates of :meth:`zoh`."""
        return _balanced(self)[2]


def _balanced(model: LTIModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # diagonal similarity by powers of two (exact): better conditioned expm, same I/O map
    import scipy.linalg

    _, (d, _) = scipy.linalg.matrix_balance(model.A, permute=False, separate=True)
    A = model.A / d[:, None] * d[None, :]
    return A, model.B / d, model.C * d


@functools.lru_cache(maxsize=512)
def _lti_zoh(model: LTIModel, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    import scipy.linalg

    A, B, C = _balanced(model)
    n = A.shape[0]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A * h
    M[:n, n] = B * h
    E = scipy.linalg.expm(M)
    return _readonly(E[:n, :n]), _readonly(E[:n, n]), _readonly(C)


@dataclass(frozen=True, eq=False)
class PiezoModel:
    """The quasilinear piezo actuator (:mod:`sim.actuator`) with its Preisach operator.

    ``x'' = b F - wn^2 v``, ``x = (I + P)[v]``, ``F = G_e(s) (u_a + d_in)``: the linear part is
    stepped by its exact ZOH over ``substeps`` substeps per sample with the hysteresis input
    ``w = x - v = P[v]`` held over each, updated after it by the exact solve
    ``v = (I + P)^{-1}[x]`` on the Preisach memory (the only approximation: holding ``w``).

    Parameters
    ----------
    actuator : PiezoParameters
        The actuator; its ``u_max`` is the symmetric amplifier limit.
    hysteresis : PreisachModel, (PreisachModel, PreisachState) or None
        The Preisach operator ``P`` (started demagnetized), or one with its one-trajectory
        initial state; None switches it off (``x = v``).
    substeps : int, default 1
        Plant substeps per controller sample, ``>= 1``.

    Raises
    ------
    TypeError
        ``actuator`` not a :class:`~sim.actuator.PiezoParameters`, ``hysteresis`` of another
        type, ``substeps`` not an integer.
    ValueError
        ``substeps < 1``, or an initial state of another model or of several trajectories.

    Notes
    -----
    Result fields for this kind: ``x`` the position at ``k h``, ``y = x + d_out``, ``v`` the
    internal elongation ``v`` at ``k h`` (``x = (I + P)[v]``), ``u_applied`` the clipped
    control (the input disturbance is added after it).
    """

    actuator: PiezoParameters
    hysteresis: Any
    substeps: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.actuator, PiezoParameters):
            raise TypeError(f"actuator must be a sim.actuator.PiezoParameters, got "
                            f"{type(self.actuator).__name__}")
        s = self.substeps
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 1:
            raise ValueError(f"substeps must be an integer >= 1, got {s!r}")
        object.__setattr__(self, "substeps", int(s))
        hyst = self.hysteresis
        if isinstance(hyst, tuple) and len(hyst) == 2 and isinstance(hyst[0], PreisachModel) \
                and isinstance(hyst[1], PreisachState):
            model, state = hyst
            model._check_state(state)
            if state.istate.shape != (1, model.n + 2) or state.batch is not None:
                raise ValueError("the initial PreisachState must be a single trajectory of that model")
        elif not (hyst is None or isinstance(hyst, PreisachModel)):
            raise TypeError("hysteresis must be None, a PreisachModel or (PreisachModel, "
                            f"PreisachState); got {type(hyst).__name__}")

    def replace(self, **changes: Any) -> "PiezoModel":
        """A copy with ``changes`` applied (validated like the constructor)."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise TypeError(f"unknown PiezoModel field(s): {sorted(unknown)}")
        return replace(self, **changes)

    @property
    def order(self) -> int:
        """Number of states of the linear part (4: the elastic harmonic's two, ``x``, ``x'``)."""
        return 4


# ----------------------------------------------------------------------------- kernel packing
# The small interface the closed loop dispatches on: `_n_states` and `_n_inputs` select the
# compiled specialization, `_hysteresis_width` sizes the memory rows, `_pack` fills one plant
# record (sim._closed_loop_kernels.plant_dtype) and the row's hysteresis memory.

@functools.lru_cache(maxsize=64)
def _preisach_start(model: PreisachModel) -> tuple[np.ndarray, np.ndarray]:
    # the demagnetized start of a model: the same for every row of it (cached, read-only)
    state = model.new_state("demagnetized")
    ist, fst = state.istate[0].copy(), state.fstate[0].copy()
    ist.setflags(write=False)
    fst.setflags(write=False)
    return ist, fst


def _preisach_parts(hyst) -> tuple[PreisachModel, np.ndarray, np.ndarray]:
    if isinstance(hyst, PreisachModel):
        return (hyst, *_preisach_start(hyst))
    model, state = hyst
    return model, state.istate[0], state.fstate[0]


@functools.lru_cache(maxsize=256)
def _piezo_zoh(params: PiezoParameters, dt: float):
    return discretize(params, dt)


class _Tables:
    """The rows' hysteresis tables in one flat array (``htab``), each table stored once per key."""

    def __init__(self) -> None:
        self.parts: list[np.ndarray] = [np.zeros(1)]  # offset 0: a dummy for rows without one
        self.size = 1
        self.index: dict = {}
        self.keep: list = []  # objects whose id() is part of a key stay alive for the call

    def add(self, key: tuple, obj: Any, make) -> int:
        if key not in self.index:
            arr = np.ascontiguousarray(make(), dtype=float).ravel()
            self.index[key] = self.size
            self.parts.append(arr)
            self.size += arr.size
            self.keep.append(obj)
        return self.index[key]

    def array(self) -> np.ndarray:
        return np.concatenate(self.parts)


def _hysteresis_width(model) -> int:
    """Memory row width a model's hysteresis needs (0 without one)."""
    hyst = model.hysteresis
    if hyst is None:
        return 0
    op = hyst[0] if isinstance(hyst, tuple) else hyst
    return op.n + 2 if isinstance(op, PreisachModel) else int(op.radii.shape[0])


def _pack_preisach(rec, tables: _Tables, hyst, scale: float, ist, fst) -> None:
    from ._closed_loop_kernels import HYST_PREISACH

    model, ist0, fst0 = _preisach_parts(hyst)
    n = model.n
    rec["hyst"] = HYST_PREISACH
    rec["n_hyst"] = n
    rec["thr_off"] = tables.add(("thr", id(model)), model, lambda: model.thresholds)
    rec["ev_off"] = tables.add(("ev", id(model), scale), model, lambda: model.everett * scale)
    ist[:n + 2] = ist0
    fst[:n + 1] = fst0 * scale


def _pack_model(model, rec, h: float, variation, tables: _Tables, ist, fst) -> None:
    """Fill one plant record and the row's hysteresis memory (``ist``, ``fst``: slot 0)."""
    from ._closed_loop_kernels import HYST_NONE, HYST_PI

    scale, shift = variation.hysteresis_scale, variation.hysteresis_shift
    rec["shift"] = shift
    rec["hyst"] = HYST_NONE
    if isinstance(model, PiezoModel):
        act = model.actuator
        d = _piezo_zoh(act.replace(b=act.b * variation.b_scale), h / model.substeps)
        rec["Ad"], rec["Bd"] = d.Ad, d.Bd
        rec["n_sub"] = model.substeps
        rec["u_lo"], rec["u_hi"] = -act.u_max, act.u_max
        if model.hysteresis is not None:
            _pack_preisach(rec, tables, model.hysteresis, scale, ist, fst)
        return
    Phi, Gamma, C = _lti_zoh(model, h)
    rec["Ad"] = Phi
    rec["Bd"][:, 0] = Gamma * variation.b_scale
    rec["C"] = C
    rec["D"] = model.D * variation.b_scale
    rec["n_sub"] = 1
    rec["delay"] = model.delay
    rec["u_lo"], rec["u_hi"] = model.u_min, model.u_max
    hyst = model.hysteresis
    op = hyst[0] if isinstance(hyst, tuple) else hyst
    if isinstance(op, PreisachModel):
        _pack_preisach(rec, tables, hyst, scale, ist, fst)
    elif isinstance(op, PrandtlIshlinskii):
        R = op.radii.shape[0]
        rec["hyst"] = HYST_PI
        rec["n_hyst"] = R
        rec["a0"] = op.a0
        rec["thr_off"] = tables.add(("radii", id(op)), op, lambda: op.radii)
        rec["ev_off"] = tables.add(("weights", id(op), scale), op, lambda: op.weights * scale)
        fst[:R] = hyst[1] if isinstance(hyst, tuple) else 0.0


def _n_inputs(model) -> int:
    """Inputs of the linear part: 2 for the piezo (control, hysteresis input), 1 for an LTI model."""
    return 2 if isinstance(model, PiezoModel) else 1
