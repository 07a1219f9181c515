"""The paper case's baselines: PI and pole-placed PID, with and without inverse feedforward.

The comparison asks for baselines that see the same noise, saturation and disturbances as the
LADRC. The two PI baselines (:data:`PI_BASELINES`):

(a) ``"pi"``: PI feedback with no hysteresis model, "tuned as well as the linear plant allows"
    (:func:`adrc_design.baselines.tune_pi` on the actuator's small-signal model);
(b) ``"inverse-pi"``: the model-based paradigm the paper argues against: inverse-hysteresis
    feedforward from the NOMINAL Preisach model (:class:`sim.controllers.InverseFeedforwardPID`)
    plus the same PI.

``"pid"`` and ``"inverse-pid"`` are stronger linear rows: a 2-DOF PID placed at ``(s + wc)^3``
(:func:`adrc_design.baselines.pole_placed_pid`), alone and with the same inverse feedforward.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

from sim.actuator import PiezoParameters, linearize_ss
from sim.controllers import InverseFeedforwardPID

from adrc_design.baselines import PIDTuning, PITuning, pole_placed_pid, tune_pi

from . import constants as C
from .design import paper_design
from .plant import paper_actuator, paper_hysteresis

__all__ = ["BASELINE_NAMES", "PI_BASELINES", "Baselines", "paper_baselines"]

#: every baseline controller name, in table order
BASELINE_NAMES = ("pi", "inverse-pi", "pid", "inverse-pid")
#: the two PI baselines: PI alone and PI with the nominal inverse feedforward
PI_BASELINES = ("pi", "inverse-pi")


@dataclass(frozen=True)
class Baselines:
    """The baseline controllers of the comparison, built for one LADRC design.

    Attributes
    ----------
    pi : PITuning
        The PI tuned on the actuator's small-signal model (rows ``"pi"``, ``"inverse-pi"``).
    pid : PIDTuning
        The PID with all poles at ``-wc`` (rows ``"pid"``, ``"inverse-pid"``).
    wc : float
        The LADRC's controller bandwidth (PID poles, prefilters, ideal loop).
    hysteresis : sim.hysteresis.PreisachModel
        The NOMINAL model the inverse feedforward inverts.
    b_nom, wn_nom : float
        The nominal linear model the feedforward inverts.
    harmonic : tuple or None
        The nominal elastic harmonic ``(wz, zz, wp, zp)`` the feedforward inverts.
    """

    pi: PITuning
    pid: PIDTuning
    wc: float
    hysteresis: Any = field(repr=False, compare=False)
    b_nom: float
    wn_nom: float
    harmonic: tuple | None

    def controller(self, name: str):
        """The simulation controller of baseline ``name`` (one of :data:`BASELINE_NAMES`).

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
            ``name`` is not one of :data:`BASELINE_NAMES`.
        """
        if name not in BASELINE_NAMES:
            raise ValueError(f"baseline must be one of {BASELINE_NAMES}, got {name!r}")
        fb = self.pi.controller() if name.endswith("pi") else self.pid.controller()
        if not name.startswith("inverse-"):
            return fb
        return InverseFeedforwardPID(fb, b_nom=self.b_nom, wn_nom=self.wn_nom,
                                     prefilter_bandwidth=self.wc, hysteresis=self.hysteresis,
                                     harmonic=self.harmonic)

    def controllers(self, names=BASELINE_NAMES) -> dict:
        """``{name: controller}`` for ``names``, each built by :meth:`controller`.

        Parameters
        ----------
        names : iterable of str, optional
            Baseline names among :data:`BASELINE_NAMES` (default: all four, in table order).

        Returns
        -------
        dict
            Controller per name, in the order of ``names``.

        Raises
        ------
        ValueError
            A name is not one of :data:`BASELINE_NAMES`.
        """
        return {n: self.controller(n) for n in names}

    def to_dict(self) -> dict:
        """JSON-ready summary of both tunings."""
        return {"pi": self.pi.to_dict(), "pid": self.pid.to_dict(), "wc": self.wc,
                "pi_baselines": list(PI_BASELINES)}


@functools.lru_cache(maxsize=8)
def _pi_cached(params, h: float) -> PITuning:
    return tune_pi(linearize_ss(params), h=h)


def paper_baselines(design=None, *, actuator=None, hysteresis=None) -> Baselines:
    """The baselines for an LADRC design on the piezo actuator (default: the paper's).

    Parameters
    ----------
    design : LADRCDesign, optional
        Discrete design (default :func:`adrc_design.paper.paper_design`); its ``h`` and ``wc``
        are used (continuous designs use the paper's ``h``).
    actuator : sim.actuator.PiezoParameters, optional
        The nominal actuator (the PI is tuned on its small-signal model, the PID placed on its
        ``b``, ``wn`` and the feedforward inverts it). Default: the paper's.
    hysteresis : sim.hysteresis.PreisachModel, optional
        Nominal hysteresis model for the inverse feedforward (default
        :func:`adrc_design.paper.plant.paper_hysteresis`).

    Returns
    -------
    Baselines
    """
    design = paper_design(h=C.H) if design is None else design
    actuator = paper_actuator() if actuator is None else actuator
    if not isinstance(actuator, PiezoParameters):
        raise TypeError("actuator must be a sim.actuator.PiezoParameters")
    h = float(design.h) if design.h is not None else C.H
    pi = _pi_cached(actuator, h)
    pid = pole_placed_pid(float(design.wc), b=actuator.b, wn=actuator.wn, h=h,
                          plant=linearize_ss(actuator))
    harmonic = ((actuator.harmonic_zero, actuator.harmonic_zero_damping, actuator.harmonic_pole,
                 actuator.harmonic_pole_damping) if actuator.elastic_harmonic else None)
    return Baselines(pi=pi, pid=pid, wc=float(design.wc),
                     hysteresis=paper_hysteresis() if hysteresis is None else hysteresis,
                     b_nom=actuator.b, wn_nom=actuator.wn, harmonic=harmonic)
