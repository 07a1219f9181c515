"""Generic linear baseline design rules (PI and pole-placed PID) on any LTI plant.

These are the rules the toolkit uses to tune the linear controllers LADRC is compared with; a
case's baseline rule applies them to its actuator and returns the comparison's controllers as
one :class:`Baselines` (PI and PID, alone and behind the inverse-hysteresis feedforward).

Tuning rule of the PI (:func:`tune_pi`), on a continuous SISO plant (for the piezo actuator its
small-signal model :func:`sim.actuator.linearize_ss`) sampled at the controller's ``h``:

1. candidates on a log grid of ``kp`` (plus ``kp = 0``) and ``ki``;
2. closed-loop stability from the eigenvalues of the exact discrete loop (the kernel's update
   equations on the zero-order-hold plant);
3. for every stable candidate, all margins by :func:`analysis.margins`; the rule is **the
   largest bandwidth (lowest gain-crossover frequency) with phase margin >= 45 deg**, refined
   on a finer grid around the best candidate;
4. if no stable PI reaches the phase margin (the case of an undamped actuator, see below), the
   rule falls back to the most damped stable PI: the gains that maximize the decay rate of the
   slowest closed-loop pole (grid, then Nelder-Mead in ``(log kp, log ki)``), and the result
   says so (``feasible = False``, with the best phase margin any stable grid PI reached).

Why a PI cannot reach a useful loop on the quasilinear piezo actuator: it has no viscous damping
(paper eq. 2), so on ``b / (s^2 + wn^2)`` a PI gives the characteristic polynomial
``s^3 + 0 s^2 + (wn^2 + b kp) s + b ki`` - no ``s^2`` term, never asymptotically stable
(Routh). Only a lightly damped elastic harmonic can help; on the paper's actuator the best PI
raises the stiffness with ``kp ~ 10`` until the primary resonance ``wn sqrt(1 + kp)`` borrows
that damping, and still has a phase margin below 1 deg and a slowest pole of ~ -1.7e3 1/s,
slower than the 500 us run (numbers in :class:`PITuning`).

A stronger linear baseline (:func:`pole_placed_pid`): a 2-DOF PID with a derivative filter
placed at ``(s + wc)^3`` on the nominal plant ``b / (s^2 + wn^2)``
(``b kd = 3 wc``, ``wn^2 + b kp = 3 wc^2``, ``b ki = wc^3``), derivative filter time constant
``1 / (10 wc)`` and the reference prefilter ``wc^2 / (s + wc)^2`` (the LADRC's ideal loop): a
linear controller at the LADRC's bandwidth that knows the plant model.

Which rows a case has depends on its time-domain model (:class:`Baselines` lists the others
in ``absent`` with the reason): on any LTI plant (:func:`lti_baselines`,
:func:`lti_baseline_rule`) the PI by :func:`tune_pi` on the plant and the PID placed on the
plant when it is ``b / (s^2 + a1 s + a0)``, else on the LADRC's own model ``b0 / s^2``; no
inverse-feedforward rows (the toolkit's inverse feedforward inverts the quasilinear piezo). The
piezo actuator's rule, with the inverse rows, is the paper's (:mod:`adrc_design.paper.baselines`).

The core imports :mod:`analysis` and :mod:`sim` only inside these functions, so that
``import adrc_design`` stays light.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from adrc_design._validation import check_positive, check_real

__all__ = [
    "BASELINE_NAMES",
    "PI_BASELINES",
    "Baselines",
    "PITuning",
    "PIDTuning",
    "tune_pi",
    "pole_placed_pid",
    "pid_controller_ss",
    "lti_baselines",
    "lti_baseline_rule",
    "KP_GRID",
    "KI_GRID",
]

#: every baseline controller name, in table order
BASELINE_NAMES = ("pi", "inverse-pi", "pid", "inverse-pid")
#: the two PI baselines: PI alone and PI with the nominal inverse feedforward
PI_BASELINES = ("pi", "inverse-pi")

#: default PI search grid (kp in control units per reference unit, ki in 1/s)
KP_GRID = np.concatenate([[0.0], np.logspace(-2, 3, 41)])
KI_GRID = np.logspace(0, 9, 46)


# ----------------------------------------------------------------------------- controller ss
def _zoh2(w: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH of the prefilter ``w^2/(s+w)^2`` (states ``[r_d, r_d']``) over ``h``."""
    import scipy.linalg

    M = np.zeros((3, 3))
    M[:2, :2] = np.array([[0.0, 1.0], [-w * w, -2.0 * w]]) * h
    M[1, 2] = w * w * h
    E = scipy.linalg.expm(M)
    return E[:2, :2], E[:2, 2]


def pid_controller_ss(kp: float, ki: float, h: float, kd: float = 0.0, tf: float = 0.0,
                      prefilter_bandwidth: float | None = None):
    """The discrete PI(D) of :class:`sim.controllers.PIDController` as a python-control system.

    The same update equations as the simulation kernel (no saturation):
    ``u(k) = kp e(k) + I(k) + D(k)``, ``I(k+1) = I(k) + ki h e(k)``,
    ``D(k) = a D(k-1) + kd (1 - a) (d(k) - d(k-1)) / h`` with ``a = tf / (tf + h)``;
    without a prefilter ``e = r - y``, ``d = -y``; with one, ``e = d = r_d - y`` where ``r_d``
    is the exact-ZOH prefilter driven by ``1.5 r(k) - 0.5 r(k-1)``.

    Parameters
    ----------
    kp : float
        Proportional gain (control units per reference unit), finite.
    ki : float
        Integral gain (control units per reference unit and s), finite.
    h : float
        Sample time in s, > 0.
    kd : float, optional
        Derivative gain (control units s per reference unit), finite; 0 (default) gives a PI
        and drops the derivative states when there is no prefilter.
    tf : float, optional
        Time constant of the first-order derivative filter in s, finite; 0 (default) is an
        unfiltered backward difference.
    prefilter_bandwidth : float or None, optional
        Bandwidth ``wf`` (rad/s, > 0) of the reference prefilter ``wf^2 / (s + wf)^2``, or
        ``None`` (default) for none.

    Returns
    -------
    control.StateSpace
        Inputs ``['r', 'y']``, output ``['u']``, ``dt = h``; 1 state for a PI, 3 with a
        derivative term, 6 with the prefilter.

    Raises
    ------
    TypeError
        A parameter is not a real number.
    ValueError
        ``h`` or ``prefilter_bandwidth`` not finite and > 0, or a gain not finite.
    """
    import control

    h = check_positive("h", h)
    kp, ki, kd, tf = (check_real(n, v) for n, v in (("kp", kp), ("ki", ki), ("kd", kd), ("tf", tf)))
    a = tf / (tf + h)
    c = kd * (1.0 - a) / h
    if prefilter_bandwidth is None:
        # states [I, D(k-1), d(k-1)] (derivative states dropped for a PI)
        if kd == 0.0:
            A = np.array([[1.0]])
            B = np.array([[ki * h, -ki * h]])
            C = np.array([[1.0]])
            D = np.array([[kp, -kp]])
        else:
            A = np.array([[1.0, 0.0, 0.0], [0.0, a, -c], [0.0, 0.0, 0.0]])
            B = np.array([[ki * h, -ki * h], [0.0, -c], [0.0, -1.0]])
            C = np.array([[1.0, a, -c]])
            D = np.array([[kp, -kp - c]])
    else:
        Af, Bf = _zoh2(check_positive("prefilter_bandwidth", prefilter_bandwidth), h)
        # states [r_d, r_d', r(k-1), I, D(k-1), d(k-1)];  e = r_d - y
        A = np.zeros((6, 6))
        B = np.zeros((6, 2))
        A[:2, :2] = Af
        A[:2, 2] = -0.5 * Bf
        B[:2, 0] = 1.5 * Bf
        B[2, 0] = 1.0
        A[3, 0], A[3, 3], B[3, 1] = ki * h, 1.0, -ki * h
        A[4, 0], A[4, 4], A[4, 5], B[4, 1] = c, a, -c, -c
        A[5, 0], B[5, 1] = 1.0, -1.0
        C = np.array([[kp + c, 0.0, 0.0, 1.0, a, -c]])
        D = np.array([[0.0, -kp - c]])
    return control.ss(A, B, C, D, h, inputs=["r", "y"], outputs=["u"])


# ----------------------------------------------------------------------------- results
def _margin_fields(m) -> dict:
    return {
        "closed_loop_stable": bool(m.closed_loop_stable),
        "phase_margin_deg": m.phase_margin_deg,
        "crossover_rad_s": (min(c.rad_s for c in m.gain_crossovers) if m.gain_crossovers
                            else None),
        "gain_margin_decrease_db": m.gain_margin_decrease_db,
        "gain_margin_increase_db": m.gain_margin_increase_db,
        "ms": m.ms,
    }


@dataclass(frozen=True)
class PITuning:
    """The PI baseline and how it was chosen (:func:`tune_pi`).

    Attributes
    ----------
    kp, ki : float
        Gains (control units per reference unit; 1/s).
    h : float
        Sample time (s).
    rule : str
        ``"bandwidth"`` (largest bandwidth at the phase-margin target) or ``"decay"``
        (fallback: the most damped stable PI).
    feasible : bool
        Whether any stable PI reached the phase-margin target.
    phase_margin_target_deg : float
    phase_margin_deg : float or None
        Smallest phase margin over all gain crossovers of the chosen PI.
    crossover_rad_s : float or None
        Lowest gain-crossover frequency (the bandwidth of the rule).
    gain_margin_decrease_db, gain_margin_increase_db : float or None
    ms : float
        Peak of ``|S|``.
    decay_rate : float
        ``-ln max|z| / h`` of the discrete closed loop (1/s): the slowest pole's decay rate.
    best_stable_phase_margin_deg : float or None
        The largest phase margin of any stable PI on the grid (None: none stable).
    n_candidates, n_stable : int
        Grid size and number of stable grid PIs.
    margins : analysis.Margins
        Of the chosen PI.
    """

    kp: float
    ki: float
    h: float
    rule: str
    feasible: bool
    phase_margin_target_deg: float
    phase_margin_deg: float | None
    crossover_rad_s: float | None
    gain_margin_decrease_db: float | None
    gain_margin_increase_db: float | None
    ms: float
    decay_rate: float
    best_stable_phase_margin_deg: float | None
    n_candidates: int
    n_stable: int
    margins: Any = field(repr=False, compare=False, default=None)

    def controller(self):
        """The :class:`sim.controllers.PIDController` (kd = 0)."""
        from sim.controllers import PIDController

        return PIDController(kp=self.kp, ki=self.ki, h=self.h)

    def to_dict(self) -> dict:
        """JSON-ready summary (no margins object)."""
        return {k: getattr(self, k) for k in (
            "kp", "ki", "h", "rule", "feasible", "phase_margin_target_deg", "phase_margin_deg",
            "crossover_rad_s", "gain_margin_decrease_db", "gain_margin_increase_db", "ms",
            "decay_rate", "best_stable_phase_margin_deg", "n_candidates", "n_stable")}

    def describe(self) -> str:
        """One sentence on the rule's outcome."""
        pm = "—" if self.phase_margin_deg is None else f"{self.phase_margin_deg:.3g}°"
        if self.feasible:
            return (f"PI kp = {self.kp:.4g}, ki = {self.ki:.4g} 1/s: the largest bandwidth "
                    f"({self.crossover_rad_s:.4g} rad/s) with phase margin >= "
                    f"{self.phase_margin_target_deg:g}° (PM {pm}).")
        best = ("none is stable" if self.best_stable_phase_margin_deg is None else
                f"the best stable PI on the grid reaches {self.best_stable_phase_margin_deg:.3g}°")
        return (f"No PI reaches a phase margin of {self.phase_margin_target_deg:g}° on this plant "
                f"({self.n_stable} of {self.n_candidates} grid PIs are stable; {best}); "
                f"fallback: the most damped stable PI, kp = {self.kp:.4g}, ki = {self.ki:.4g} 1/s "
                f"(slowest pole decays at {self.decay_rate:.3g} 1/s, PM {pm}, Ms = {self.ms:.3g}).")


@dataclass(frozen=True)
class PIDTuning:
    """The pole-placed 2-DOF PID baseline (:func:`pole_placed_pid`) and its margins.

    Attributes
    ----------
    kp, ki, kd, tf : float
        Gains and derivative-filter time constant.
    h : float
    pole : float
        The triple closed-loop pole ``-pole`` on the nominal plant (rad/s).
    prefilter_bandwidth : float or None
    closed_loop_stable : bool
        On the analysed plant (the actuator's small-signal model by default).
    phase_margin_deg, crossover_rad_s, gain_margin_decrease_db, gain_margin_increase_db, ms
        As in :class:`PITuning`.
    margins : analysis.Margins
    """

    kp: float
    ki: float
    kd: float
    tf: float
    h: float
    pole: float
    prefilter_bandwidth: float | None
    closed_loop_stable: bool
    phase_margin_deg: float | None
    crossover_rad_s: float | None
    gain_margin_decrease_db: float | None
    gain_margin_increase_db: float | None
    ms: float
    margins: Any = field(repr=False, compare=False, default=None)

    def controller(self):
        """The :class:`sim.controllers.PIDController`."""
        from sim.controllers import PIDController

        return PIDController(kp=self.kp, ki=self.ki, kd=self.kd, tf=self.tf, h=self.h,
                             prefilter_bandwidth=self.prefilter_bandwidth)

    def to_dict(self) -> dict:
        """JSON-ready summary."""
        return {k: getattr(self, k) for k in (
            "kp", "ki", "kd", "tf", "h", "pole", "prefilter_bandwidth", "closed_loop_stable",
            "phase_margin_deg", "crossover_rad_s", "gain_margin_decrease_db",
            "gain_margin_increase_db", "ms")}


# ----------------------------------------------------------------------------- PI rule
def _pi_decay(Ad, Bd, Cd, h, kp, ki):
    """Decay rates (1/s) of the discrete PI loops for arrays kp, ki (any shape)."""
    n = Ad.shape[0]
    kp = np.asarray(kp, dtype=float)
    ki = np.asarray(ki, dtype=float)
    shape = np.broadcast(kp, ki).shape
    kpf = np.broadcast_to(kp, shape).ravel()
    kif = np.broadcast_to(ki, shape).ravel()
    A = np.zeros((kpf.size, n + 1, n + 1))
    # x' = Ad x + Bd (I - kp C x);  I' = I - ki h C x   (r = 0)
    A[:, :n, :n] = Ad[None] - kpf[:, None, None] * (Bd @ Cd)[None]
    A[:, :n, n] = Bd[:, 0][None]
    A[:, n, :n] = -(kif * h)[:, None] * Cd[0][None]
    A[:, n, n] = 1.0
    rho = np.max(np.abs(np.linalg.eigvals(A)), axis=1)
    with np.errstate(divide="ignore"):
        out = -np.log(rho) / h
    return out.reshape(shape)


def _screen_pm(Pw, zm1, w, h, kp, ki):
    """Smallest phase margin and lowest crossover of ``(kp + ki h/(z-1)) P`` on a grid."""
    L = (kp + ki * h / zm1) * Pw
    lm = np.log(np.abs(L))
    idx = np.nonzero(np.sign(lm[:-1]) * np.sign(lm[1:]) < 0)[0]
    if idx.size == 0:
        return None, None
    f = lm[idx] / (lm[idx] - lm[idx + 1])
    ph0 = np.angle(L[idx])
    dph = np.angle(L[idx + 1] / L[idx])
    pm = np.angle(np.exp(1j * (ph0 + f * dph + np.pi)))
    wx = w[idx] + f * (w[idx + 1] - w[idx])
    return float(np.degrees(pm.min())), float(wx.min())


def tune_pi(plant, *, h: float, phase_margin_deg: float = 45.0,
            kp_grid=None, ki_grid=None, refine: bool = True) -> PITuning:
    """The PI baseline by the rule of the module docstring.

    Parameters
    ----------
    plant : python-control LTI
        Continuous SISO plant ``u -> y``.
    h : float
        Controller sample time (s), > 0.
    phase_margin_deg : float
        Phase-margin target in (0, 90) degrees.
    kp_grid, ki_grid : array_like, optional
        Candidate gains (``kp >= 0``, ``ki > 0``); defaults :data:`KP_GRID`, :data:`KI_GRID`.
    refine : bool
        Refine the grid optimum (finer grid, or Nelder-Mead for the decay fallback).

    Returns
    -------
    PITuning

    Raises
    ------
    ValueError
        Bad arguments, or no PI on the grid stabilizes the plant.
    """
    from analysis import discretize_zoh, loops, margins
    from analysis._scaling import ss_arrays

    h = check_positive("h", h)
    pm_target = check_real("phase_margin_deg", phase_margin_deg)
    if not 0 < pm_target < 90:
        raise ValueError(f"phase_margin_deg must be in (0, 90), got {pm_target}")
    kp_grid = KP_GRID if kp_grid is None else np.asarray(kp_grid, dtype=float).ravel()
    ki_grid = KI_GRID if ki_grid is None else np.asarray(ki_grid, dtype=float).ravel()
    if kp_grid.size == 0 or not np.all(np.isfinite(kp_grid)) or np.any(kp_grid < 0):
        raise ValueError("kp_grid must be a non-empty array of finite gains >= 0")
    if ki_grid.size == 0 or not np.all(np.isfinite(ki_grid)) or np.any(ki_grid <= 0):
        raise ValueError("ki_grid must be a non-empty array of finite gains > 0")
    Ad, Bd, Cd, Dd, _ = ss_arrays(discretize_zoh(plant, h))
    if np.any(Dd != 0):
        raise ValueError("tune_pi needs a strictly proper plant")

    KP, KI = np.meshgrid(kp_grid, ki_grid, indexing="ij")
    decay = _pi_decay(Ad, Bd, Cd, h, KP, KI)
    stable = decay > 0
    n_stable = int(stable.sum())
    if n_stable == 0:
        raise ValueError(f"no PI among the {KP.size} candidate gains (kp in "
                         f"[{kp_grid.min():g}, {kp_grid.max():g}], ki in [{ki_grid.min():g}, "
                         f"{ki_grid.max():g}] 1/s) stabilizes the plant (closed-loop poles of "
                         "the discrete loop)")

    def pm_of(kp, ki):
        return margins(loops(pid_controller_ss(kp, ki, h), plant))

    # screen every stable candidate on one frequency grid (the plant's, refined around its
    # lightly damped roots by analysis): L = (kp + ki h / (z - 1)) P(z); the final choice is
    # re-checked with analysis.margins
    lp0 = loops(pid_controller_ss(1.0, 0.0, h), plant)
    w = lp0.frequency_grid()
    # down to well below the slowest integral gain (low crossovers of small-ki PIs)
    w = np.concatenate([np.geomspace(min(float(ki_grid.min()), w[0]) * 1e-2, w[0], 400)[:-1], w])
    Pw = lp0.frequency_response("L", w)
    zm1 = np.exp(1j * w * h) - 1.0
    best_pm = -math.inf
    feasible = []
    for i, j in zip(*np.nonzero(stable)):
        pm, wx = _screen_pm(Pw, zm1, w, h, KP[i, j], KI[i, j])
        if pm is None:
            continue
        best_pm = max(best_pm, pm)
        if pm >= pm_target:
            feasible.append((wx, KP[i, j], KI[i, j]))
    # the exact margins of the best candidates (screen -> analysis)
    feasible.sort(reverse=True)
    checked = []
    for wx, kp_, ki_ in feasible[:5]:
        m = pm_of(kp_, ki_)
        if m.closed_loop_stable and m.phase_margin_deg is not None \
                and m.phase_margin_deg >= pm_target:
            checked.append((_margin_fields(m)["crossover_rad_s"], kp_, ki_))
    feasible = checked

    if feasible:
        rule = "bandwidth"
        wbest, kp, ki = max(feasible)
        if refine:
            # a finer grid (factor 1.25 steps) around the optimum
            f = np.geomspace(0.5, 2.0, 7)
            kps = kp * f if kp > 0 else np.array([0.0])
            kis = ki * f
            for kp_ in kps:
                for ki_ in kis:
                    m = pm_of(kp_, ki_)
                    if not m.closed_loop_stable or m.phase_margin_deg is None:
                        continue
                    w_ = _margin_fields(m)["crossover_rad_s"]
                    if m.phase_margin_deg >= pm_target and w_ is not None and w_ > wbest:
                        wbest, kp, ki = w_, float(kp_), float(ki_)
    else:
        rule = "decay"
        i, j = np.unravel_index(int(np.argmax(np.where(stable, decay, -np.inf))), decay.shape)
        kp, ki = float(KP[i, j]), float(KI[i, j])
        if refine and kp > 0:
            from scipy.optimize import minimize

            def neg(p):
                return -float(_pi_decay(Ad, Bd, Cd, h, math.exp(p[0]), math.exp(p[1])))

            res = minimize(neg, [math.log(kp), math.log(ki)], method="Nelder-Mead",
                           options={"xatol": 1e-4, "fatol": 1e-3, "maxiter": 400})
            if -res.fun > _pi_decay(Ad, Bd, Cd, h, kp, ki):
                kp, ki = float(math.exp(res.x[0])), float(math.exp(res.x[1]))
    m = pm_of(kp, ki)
    mf = _margin_fields(m)
    return PITuning(
        kp=float(kp), ki=float(ki), h=h, rule=rule, feasible=bool(feasible),
        phase_margin_target_deg=pm_target, phase_margin_deg=mf["phase_margin_deg"],
        crossover_rad_s=mf["crossover_rad_s"],
        gain_margin_decrease_db=mf["gain_margin_decrease_db"],
        gain_margin_increase_db=mf["gain_margin_increase_db"], ms=float(m.ms),
        decay_rate=float(_pi_decay(Ad, Bd, Cd, h, kp, ki)),
        best_stable_phase_margin_deg=None if best_pm == -math.inf else float(best_pm),
        n_candidates=int(KP.size), n_stable=n_stable, margins=m)


# ----------------------------------------------------------------------------- PID rule
def pole_placed_pid(pole: float, *, b: float, wn: float, h: float, a1: float = 0.0,
                    filter_ratio: float = 10.0, prefilter_bandwidth: float | None = "pole",
                    plant=None) -> PIDTuning:
    """A 2-DOF PID placing the nominal closed loop at ``(s + pole)^3`` (module docstring).

    On the nominal plant ``b / (s^2 + a1 s + wn^2)`` the PID's characteristic polynomial is
    ``s^3 + (a1 + b kd) s^2 + (wn^2 + b kp) s + b ki``; matching ``(s + pole)^3`` gives
    ``kd = (3 pole - a1) / b``, ``kp = (3 pole^2 - wn^2) / b``, ``ki = pole^3 / b`` (the
    derivative filter and the sampling move the poles slightly; the margins are computed on
    ``plant``).

    Parameters
    ----------
    pole : float
        Triple pole location (rad/s), > 0; the comparison uses the LADRC's ``wc``.
    b : float
        High-frequency gain of the nominal plant, > 0.
    wn : float
        Undamped natural frequency of the nominal plant (rad/s), >= 0 (0: ``b / s^2`` when
        ``a1 = 0``); for the piezo the data-sheet primary resonance.
    h : float
        Sample time (s).
    a1 : float, optional
        Damping coefficient of the nominal plant (1/s), >= 0 (default 0: undamped).
    filter_ratio : float
        Derivative-filter time constant ``tf = 1 / (filter_ratio * pole)``, > 0.
    prefilter_bandwidth : float, None or "pole"
        Reference prefilter ``wf^2/(s+wf)^2``: ``"pole"`` (default) uses ``wf = pole``; None:
        no prefilter (1-DOF, derivative on the measurement).
    plant : python-control LTI, optional
        Plant for the margins (default the nominal ``b / (s^2 + a1 s + wn^2)``).

    Raises
    ------
    ValueError
        Non-positive ``pole``, ``b``, ``h`` or ``filter_ratio``, negative ``wn`` or ``a1``, or
        a pole so slow that ``kp`` or ``kd`` would be negative (``3 pole^2 < wn^2`` or
        ``3 pole < a1``).
    """
    from analysis import loops, margins

    pole = check_positive("pole", pole)
    b = check_positive("b", b)
    wn = check_real("wn", wn)
    a1 = check_real("a1", a1)
    if wn < 0 or a1 < 0:
        raise ValueError(f"wn and a1 must be >= 0, got wn = {wn!r}, a1 = {a1!r}")
    h = check_positive("h", h)
    filter_ratio = check_positive("filter_ratio", filter_ratio)
    if isinstance(prefilter_bandwidth, str):
        if prefilter_bandwidth != "pole":
            raise ValueError(f"prefilter_bandwidth must be a number > 0, None or 'pole', "
                             f"got {prefilter_bandwidth!r}")
        prefilter_bandwidth = pole
    elif prefilter_bandwidth is not None:
        prefilter_bandwidth = check_positive("prefilter_bandwidth", prefilter_bandwidth)
    kp = (3.0 * pole**2 - wn**2) / b
    if kp < 0:
        raise ValueError(f"pole must be >= wn/sqrt(3) = {wn / math.sqrt(3):.6g} rad/s so that "
                         f"kp >= 0, got {pole:.6g}")
    kd = (3.0 * pole - a1) / b
    if kd < 0:
        raise ValueError(f"pole must be >= a1/3 = {a1 / 3:.6g} rad/s so that kd >= 0, got "
                         f"{pole:.6g}")
    ki = pole**3 / b
    tf = 1.0 / (filter_ratio * pole)
    if plant is None:
        import control

        plant = control.tf([b], [1.0, a1, wn**2])
    m = margins(loops(pid_controller_ss(kp, ki, h, kd, tf, prefilter_bandwidth), plant))
    mf = _margin_fields(m)
    mf["ms"] = float(mf["ms"])
    return PIDTuning(kp=float(kp), ki=float(ki), kd=float(kd), tf=float(tf), h=h, pole=pole,
                     prefilter_bandwidth=prefilter_bandwidth, margins=m, **mf)


@dataclass(frozen=True)
class Baselines:
    """The baseline controllers of a comparison, built for one LADRC design on one case.

    Rows (:data:`BASELINE_NAMES`): ``"pi"``, PI feedback with no hysteresis model;
    ``"inverse-pi"``, the model-based paradigm LADRC is compared with: inverse-hysteresis
    feedforward from the NOMINAL hysteresis model (:class:`sim.controllers.InverseFeedforwardPID`)
    plus the same PI; ``"pid"`` and ``"inverse-pid"``, the same with the pole-placed PID. A
    case has the rows its rule could build (:attr:`names`); the others are in :attr:`absent`
    with the reason.

    Attributes
    ----------
    pi : PITuning or None
        The PI (rows ``"pi"``, ``"inverse-pi"``); None when the rule found none.
    pid : PIDTuning or None
        The PID (rows ``"pid"``, ``"inverse-pid"``); None when the rule could not place one.
    wc : float
        The LADRC's controller bandwidth (PID poles, prefilters, ideal loop).
    hysteresis : sim.hysteresis.PreisachModel or None
        The NOMINAL model the inverse feedforward inverts.
    b_nom, wn_nom : float or None
        The nominal linear model the feedforward inverts (None: no inverse feedforward).
    harmonic : tuple or None
        The nominal elastic harmonic ``(wz, zz, wp, zp)`` the feedforward inverts.
    absent : dict
        ``{name: reason}`` for the rows of :data:`BASELINE_NAMES` this case does not have.
    basis : str
        What the rules were tuned on (one phrase for reports; empty: not stated).
    pid_model : str
        The nominal model the PID was placed on (one phrase; empty: not stated).
    """

    pi: PITuning | None
    pid: PIDTuning | None
    wc: float
    hysteresis: Any = field(default=None, repr=False, compare=False)
    b_nom: float | None = None
    wn_nom: float | None = None
    harmonic: tuple | None = None
    absent: dict = field(default_factory=dict, compare=False)
    basis: str = ""
    pid_model: str = ""

    def __post_init__(self) -> None:
        absent = {n: str(r) for n, r in dict(self.absent).items()}
        for n in absent:
            if n not in BASELINE_NAMES:
                raise ValueError(f"absent names must be from {BASELINE_NAMES}, got {n!r}")
        # a row its parts cannot build is absent, with a reason
        for n in BASELINE_NAMES:
            if n in absent:
                continue
            fb = self.pi if n.endswith("pi") else self.pid
            if fb is None:
                absent[n] = f"no {'PI' if n.endswith('pi') else 'PID'} for this case"
            elif n.startswith("inverse-") and self.b_nom is None:
                absent[n] = "no nominal model for an inverse feedforward"
        object.__setattr__(self, "absent", absent)

    @property
    def names(self) -> tuple:
        """The rows this case has, in the order of :data:`BASELINE_NAMES`."""
        return tuple(n for n in BASELINE_NAMES if n not in self.absent)

    def controller(self, name: str):
        """The simulation controller of baseline ``name`` (one of :attr:`names`).

        Parameters
        ----------
        name : {"pi", "inverse-pi", "pid", "inverse-pid"}
            The baseline: PI or PID feedback, alone or behind the inverse feedforward from
            the nominal hysteresis and linear model.

        Returns
        -------
        sim.controllers.PIDController or sim.controllers.InverseFeedforwardPID
            A controller for :func:`sim.closed_loop.simulate`; the inverse-feedforward rows
            use the prefilter bandwidth ``wc``.

        Raises
        ------
        ValueError
            ``name`` is not one of :data:`BASELINE_NAMES`, or this case does not have it
            (the message gives the reason).
        """
        if name not in BASELINE_NAMES:
            raise ValueError(f"baseline must be one of {BASELINE_NAMES}, got {name!r}")
        if name in self.absent:
            raise ValueError(f"baseline {name!r} does not exist for this case: "
                             f"{self.absent[name]}")
        fb = self.pi.controller() if name.endswith("pi") else self.pid.controller()
        if not name.startswith("inverse-"):
            return fb
        from sim.controllers import InverseFeedforwardPID

        return InverseFeedforwardPID(fb, b_nom=self.b_nom, wn_nom=self.wn_nom,
                                     prefilter_bandwidth=self.wc, hysteresis=self.hysteresis,
                                     harmonic=self.harmonic)

    def controllers(self, names=None) -> dict:
        """``{name: controller}`` for ``names``, each built by :meth:`controller`.

        Parameters
        ----------
        names : iterable of str, optional
            Baseline names among :attr:`names` (default: all of them, in table order).

        Returns
        -------
        dict
            Controller per name, in the order of ``names``.

        Raises
        ------
        ValueError
            A name is not one of :data:`BASELINE_NAMES` or not a row of this case.
        """
        return {n: self.controller(n) for n in (self.names if names is None else names)}

    def to_dict(self) -> dict:
        """JSON-ready summary of both tunings (``absent``, ``basis``, ``pid_model`` only when
        set)."""
        out = {"pi": None if self.pi is None else self.pi.to_dict(),
               "pid": None if self.pid is None else self.pid.to_dict(), "wc": self.wc,
               "pi_baselines": list(PI_BASELINES)}
        for k in ("absent", "basis", "pid_model"):
            if getattr(self, k):
                out[k] = getattr(self, k)
        return out


# ----------------------------------------------------------------------------- LTI rule
def _second_order(A, B, C, D, wc: float):
    """``(b, a1, a0)`` when ``C (sI - A)^-1 B + D`` is ``b / (s^2 + a1 s + a0)``, else None."""
    if A.shape != (2, 2) or D != 0:
        return None
    cb, cab = float(C @ B), float(C @ A @ B)
    # a zero beyond 1e9 wc is no zero at the loop's frequencies
    if cab == 0 or abs(cb) * wc > 1e-9 * abs(cab):
        return None
    return cab, float(-np.trace(A)) + 0.0, float(np.linalg.det(A)) + 0.0


_PI_CACHE: dict = {}


def _pi_on(plant_key, plant, h):
    key = (plant_key, h)
    if key not in _PI_CACHE:
        if len(_PI_CACHE) > 16:
            _PI_CACHE.clear()
        try:
            _PI_CACHE[key] = tune_pi(plant, h=h)
        except ValueError as exc:
            _PI_CACHE[key] = exc
    return _PI_CACHE[key]


def lti_baselines(design, *, A, B, C, D=0.0, hysteresis=None) -> Baselines:
    """The baselines of an LADRC design on an LTI plant ``(A, B, C, D)`` (no inverse rows).

    * ``"pi"``: :func:`tune_pi` on the plant (absent when no candidate PI stabilizes it, or
      the plant is not strictly proper);
    * ``"pid"``: :func:`pole_placed_pid` at ``(s + wc)^3``, on the plant itself when it is
      ``b / (s^2 + a1 s + a0)`` (``a1, a0 >= 0``), else on the design's own model
      ``b0 / s^2`` (a second-order design: the LADRC's knowledge of the plant); absent for a
      design of another order on another plant, and when the placed PID does not stabilize
      the plant (margins on the plant itself);
    * ``"inverse-pi"``, ``"inverse-pid"``: absent. The toolkit's inverse feedforward
      (:class:`sim.controllers.InverseFeedforwardPID`) inverts the quasilinear piezo model
      ``x = (I + P)[v]``; an LTI plant has none (or, with an input hysteresis ``v = H[u]``, one
      it does not invert).

    Parameters
    ----------
    design : LADRCDesign
        Discrete design (``h``, ``wc``, ``b0``, ``order``).
    A, B, C : array_like
        The plant's continuous state space (``B`` a column, ``C`` a row).
    D : float, optional
        Direct feedthrough.
    hysteresis : object, optional
        The plant's input hysteresis, if any (only named in the reason of the inverse rows).

    Returns
    -------
    Baselines

    Raises
    ------
    ValueError
        A continuous design.
    """
    import control

    if design.h is None:
        raise ValueError("the baselines are sampled controllers: the design needs h > 0")
    h, wc = float(design.h), float(design.wc)
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(-1)
    C = np.asarray(C, dtype=float).reshape(-1)
    D = float(D)
    plant = control.ss(A, B[:, None], C[None, :], [[D]], inputs="u", outputs="y")
    absent = {}
    so = _second_order(A, B, C, D, wc)
    if so is not None and so[0] > 0 and so[1] <= 0:
        # Routh on s^3 + a1 s^2 + (a0 + b kp) s + b ki: no PI stabilizes an undamped b/(s^2 + a0)
        absent["pi"] = absent["inverse-pi"] = (
            "no PI stabilizes this plant: on b/(s² + a0) without damping the closed loop "
            "s³ + (a0 + b kp) s + b ki has no s² term (Routh)")
        pi = None
    else:
        pi = _pi_on((A.tobytes(), B.tobytes(), C.tobytes(), D), plant, h)
        if isinstance(pi, Exception):
            absent["pi"] = absent["inverse-pi"] = str(pi)
            pi = None
    pid, pid_model = None, ""
    if so is not None and so[0] > 0 and so[1] >= 0 and so[2] >= 0:
        b, a1, a0 = so
        place = dict(b=b, wn=math.sqrt(a0), a1=a1)
        pid_model = ("the plant itself (" + (f"b/s², b = {b:.4g}" if a1 == 0 and a0 == 0 else
                                             f"b/(s² + a1 s + a0), b = {b:.4g}, a1 = {a1:.4g} "
                                             f"1/s, a0 = {a0:.4g} 1/s²") + ")")
    elif int(design.order) == 2 and float(design.b0) > 0:
        place = dict(b=float(design.b0), wn=0.0)
        pid_model = (f"the LADRC's own model b0/s² (b0 = {float(design.b0):.4g}; the plant is "
                     "not of the form b/(s² + a1 s + a0))")
    else:
        place = None
        why = ("the design's b0 is negative" if int(design.order) == 2 else
               f"the plant is not b/(s² + a1 s + a0) and the design's model b0/s^{design.order} "
               "is not of order 2")
        absent["pid"] = absent["inverse-pid"] = ("the pole-placed PID needs a second-order "
                                                 f"model to place (s + ω_c)³ on: {why}")
    if place is not None:
        try:
            pid = pole_placed_pid(wc, h=h, plant=plant, **place)
        except ValueError as exc:
            absent["pid"] = absent["inverse-pid"] = f"the pole-placed PID cannot be placed: {exc}"
        else:
            if not pid.closed_loop_stable:
                absent["pid"] = absent["inverse-pid"] = (
                    f"the PID placed at (s + ω_c)³ on {pid_model} does not stabilize the plant "
                    "(closed-loop poles of the sampled loop)")
                pid = None
    inv = ("the model has no hysteresis to invert" if hysteresis is None else
           "the toolkit's inverse-hysteresis feedforward inverts the piezo's quasilinear model "
           "x = (I + P)[v]; it has no inverse of this model's input hysteresis v = H[u]")
    for n in ("inverse-pi", "inverse-pid"):
        absent.setdefault(n, inv)
    return Baselines(pi=pi, pid=pid, wc=wc, absent=absent,
                     basis="the plant's linear model (its state space, sampled at the design's h)",
                     pid_model=pid_model)


def lti_baseline_rule(case) -> Baselines:
    """The baseline rule of a case whose time-domain model is a :class:`sim.models.LTIModel`.

    :func:`lti_baselines` of the case's design on the model's linear part (its hysteresis,
    delay and limits are what the baselines meet in the simulation, not what they are tuned
    on).

    Parameters
    ----------
    case : adrc_design.case.Case

    Returns
    -------
    Baselines

    Raises
    ------
    ValueError
        The case has no time-domain model.
    TypeError
        Its model is not an LTI model.
    """
    model = case.require_model()
    if not all(hasattr(model, k) for k in ("A", "B", "C", "D")):
        raise TypeError(f"lti_baseline_rule needs an LTI model, got {type(model).__name__}")
    hyst = model.hysteresis
    return lti_baselines(case.design, A=model.A, B=model.B, C=model.C, D=model.D,
                         hysteresis=hyst[0] if isinstance(hyst, tuple) else hyst)
