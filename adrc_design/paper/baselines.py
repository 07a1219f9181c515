"""The piezo actuator's baseline rule (the paper's): PI and pole-placed PID, with and without
inverse feedforward.

The comparison asks for baselines that see the same noise, saturation and disturbances as the
LADRC (:class:`adrc_design.baselines.Baselines`):

(a) ``"pi"``: PI feedback with no hysteresis model, "tuned as well as the linear plant allows"
    (:func:`adrc_design.baselines.tune_pi` on the actuator's small-signal model);
(b) ``"inverse-pi"``: the model-based paradigm the paper argues against: inverse-hysteresis
    feedforward from the NOMINAL Preisach model plus the same PI.

``"pid"`` and ``"inverse-pid"`` are stronger linear rows: a 2-DOF PID placed at ``(s + wc)^3``
(:func:`adrc_design.baselines.pole_placed_pid`), alone and with the same inverse feedforward.
The rule applies to a second-order design; the inverse rows need a hysteresis to invert.
"""

from __future__ import annotations

import functools

from sim.actuator import PiezoParameters, linearize_ss

from adrc_design.baselines import (
    BASELINE_NAMES,
    Baselines,
    PIDTuning,
    PITuning,
    pole_placed_pid,
    tune_pi,
)

__all__ = ["piezo_baselines", "baseline_rule"]


@functools.lru_cache(maxsize=8)
def _pi_cached(params: PiezoParameters, h: float) -> PITuning:
    return tune_pi(linearize_ss(params), h=h)


def piezo_baselines(design, *, actuator: PiezoParameters, hysteresis) -> Baselines:
    """The baselines for a discrete LADRC design on a piezo actuator.

    Parameters
    ----------
    design : LADRCDesign
        Discrete design; its ``h`` and ``wc`` are used.
    actuator : sim.actuator.PiezoParameters
        The nominal actuator: the PI is tuned on its small-signal model, the PID placed on its
        ``b``, ``wn`` and the feedforward inverts it.
    hysteresis : sim.hysteresis.PreisachModel or None
        The nominal hysteresis model the inverse feedforward inverts (None: no inverse rows).

    Returns
    -------
    Baselines
        Every row for a second-order design (the inverse rows only with a hysteresis); none
        for a design of another order (the rows are in ``absent``, with the reason).

    Raises
    ------
    TypeError
        ``actuator`` is not a :class:`sim.actuator.PiezoParameters`.
    ValueError
        A continuous design.
    """
    if not isinstance(actuator, PiezoParameters):
        raise TypeError("actuator must be a sim.actuator.PiezoParameters")
    if design.h is None:
        raise ValueError("the baselines are sampled controllers: the design needs h > 0")
    h = float(design.h)
    if int(design.order) != 2:
        why = ("the piezo baselines are built for a second-order design (the actuator's "
               f"b/(s² + ω_n²)); this design has order {design.order}")
        return Baselines(pi=None, pid=None, wc=float(design.wc),
                         absent={n: why for n in BASELINE_NAMES})
    pi = _pi_cached(actuator, h)
    pid: PIDTuning = pole_placed_pid(float(design.wc), b=actuator.b, wn=actuator.wn, h=h,
                                     plant=linearize_ss(actuator))
    harmonic = ((actuator.harmonic_zero, actuator.harmonic_zero_damping, actuator.harmonic_pole,
                 actuator.harmonic_pole_damping) if actuator.elastic_harmonic else None)
    absent = ({} if hysteresis is not None else
              {n: "the model has no hysteresis to invert" for n in ("inverse-pi", "inverse-pid")})
    return Baselines(pi=pi, pid=pid, wc=float(design.wc), hysteresis=hysteresis,
                     b_nom=actuator.b, wn_nom=actuator.wn, harmonic=harmonic, absent=absent)


def baseline_rule(case) -> Baselines:
    """The rule of a case built on a piezo model: :func:`piezo_baselines` of its design and model.

    Parameters
    ----------
    case : adrc_design.case.Case
        A case whose time-domain model is an
        :class:`sim.models.PiezoModel`.

    Returns
    -------
    Baselines
    """
    model = case.require_model()
    return piezo_baselines(case.design, actuator=model.actuator, hysteresis=model.hysteresis)
