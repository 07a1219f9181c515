"""The controllers of a case and what every time-domain study reads of a run.

* :data:`CONTROLLER_NAMES`, :func:`make_controller` - the LADRC of a design, or one of the
  case's baselines;
* :func:`gap_spike_pct` - the one-sample spike of ``r - y`` at the reference gaps;
* :func:`model_traits` - what a time-domain model has (hysteresis, delay, limits, kind), the
  facts the prose, the labels and the drift grids of a case are computed from.

The studies simulate with :func:`sim.closed_loop.simulate_batch` on the case's time-domain model
(``model=case.model``, any :mod:`sim.models` kind), recording a diverging row
(``on_divergence="record"``) instead of losing the others.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.controllers import DiscreteLADRC
from sim.hysteresis import PrandtlIshlinskii
from sim.models import LTIModel, PiezoModel
from sim.scenario import time_unit

from adrc_design.baselines import BASELINE_NAMES, Baselines

__all__ = ["CONTROLLER_NAMES", "ModelTraits", "gap_spike_pct", "hysteresis_input", "make_controller",
           "model_traits"]

#: every controller a case can simulate, in table order: its LADRC and the baselines
CONTROLLER_NAMES = ("ladrc",) + BASELINE_NAMES


def make_controller(name: str, design, baselines: Baselines | None = None):
    """The simulation controller ``name`` (one of :data:`CONTROLLER_NAMES`) for a design.

    Parameters
    ----------
    name : str
        ``"ladrc"`` or a baseline name.
    design : LADRCDesign
        Discrete design (``h`` set).
    baselines : Baselines, optional
        The case's baselines (needed for every name but ``"ladrc"``).

    Returns
    -------
    sim controller

    Raises
    ------
    ValueError
        Unknown name, a continuous design, or a baseline asked for without ``baselines``.
    """
    if name not in CONTROLLER_NAMES:
        raise ValueError(f"controller must be one of {CONTROLLER_NAMES}, got {name!r}")
    if design.h is None:
        raise ValueError("the time-domain simulation needs a discrete design (design.h > 0)")
    if name == "ladrc":
        return DiscreteLADRC.from_design(design)
    if baselines is None:
        raise ValueError(f"controller {name!r} is a baseline: pass the case's baselines")
    return baselines.controller(name)


def gap_spike_pct(result, scenario) -> float:
    """Height of the one-sample spike of ``r - y`` at the reference gaps, in % of the error scale.

    Parameters
    ----------
    result : sim.closed_loop.SimulationResult
        The run.
    scenario : sim.scenario.Scenario
        Its scenario (boundaries, ``h``, ``error_scale``).

    Returns
    -------
    float
        The spike in % of ``scenario.error_scale``.

    At every segment boundary ``k`` (``k > 0``) with ``reference_gaps`` on, the spike is
    ``|e(k) - (e(k-1) + e(k+1)) / 2|`` with ``e = r - y``: the one-sample departure from the
    smooth error. Where the reference moves at slope ``r'`` the hold makes it ``|r'| h``. NaN
    when the scenario has no gaps inside the run.
    """
    if not scenario.reference_gaps:
        return math.nan
    e = np.asarray(result.r) - np.asarray(result.y)
    best = math.nan
    for tb in scenario.boundaries:
        k = int(round(tb / scenario.h))
        if 0 < k < e.size - 1:
            s = abs(e[k] - 0.5 * (e[k - 1] + e[k + 1]))
            best = s if math.isnan(best) else max(best, s)
    return 100.0 * best / scenario.error_scale


@dataclass(frozen=True)
class ModelTraits:
    """What a time-domain model has, for the sentences, labels and studies that describe it.

    Attributes
    ----------
    kind : {"piezo", "lti"}
        :class:`sim.models.PiezoModel` or :class:`sim.models.LTIModel`.
    order : int
        States of the linear part.
    hysteresis : object or None
        The hysteresis operator (without its initial state), None without one.
    hysteresis_name : str
        ``"Preisach"`` or ``"Prandtl-Ishlinskii"`` ("" without hysteresis).
    delay : int
        Input delay in samples (0 for the piezo).
    u_min, u_max : float
        Amplifier limits (``-inf`` / ``inf``: none).
    elastic_harmonic : bool
        A piezo's elastic harmonic in series (False for an LTI model).
    """

    kind: str
    order: int
    hysteresis: Any
    hysteresis_name: str
    delay: int
    u_min: float
    u_max: float
    elastic_harmonic: bool = False

    @property
    def limited(self) -> bool:
        """Whether the amplifier limits the control."""
        return math.isfinite(self.u_min) or math.isfinite(self.u_max)

    def limits_text(self) -> str:
        """The limits as the report writes them (``±1``, ``[0, 10]``, ``none``)."""
        if not self.limited:
            return "none"
        if self.u_min == -self.u_max:
            return f"±{self.u_max:g}"
        return f"[{self.u_min:g}, {self.u_max:g}]"

    def drift_parameters(self) -> tuple:
        """The :class:`sim.closed_loop.PlantVariation` fields this model can drift in: the
        hysteresis' scale and shift only with a hysteresis, ``b_scale`` always."""
        return (("hysteresis_scale", "hysteresis_shift") if self.hysteresis is not None
                else ()) + ("b_scale",)

    def describe(self, h: float | None = None) -> str:
        """One phrase naming the model and what it has (for the report's prose).

        Parameters
        ----------
        h : float, optional
            Sample time, to state the delay in seconds too.

        Returns
        -------
        str
        """
        if self.kind == "piezo":
            harm = "elastic harmonic in series, " if self.elastic_harmonic else ""
            hyst = "Preisach " if self.hysteresis is not None else "hysteresis-free "
            return (f"the quasilinear {hyst}piezo actuator (m x'' + k v = F, x = (I + P)[v]; "
                    f"{harm}amplifier saturation {self.limits_text()})")
        parts = [f"an LTI plant of {self.order} state{'s' if self.order > 1 else ''} "
                 "(exact zero-order hold between samples)"]
        if self.hysteresis is not None:
            parts.append(f"{self.hysteresis_name} input hysteresis v = H[u] ahead of it "
                         "(Hammerstein)")
        if self.delay:
            if h:
                unit, factor = time_unit(self.delay * h)
                t = f" ({self.delay * h * factor:g} {unit})"
            else:
                t = ""
            parts.append(f"an input delay of {self.delay} sample{'s' if self.delay > 1 else ''}{t}")
        parts.append(f"amplifier limits {self.limits_text()}" if self.limited
                     else "no amplifier limit")
        return ", ".join(parts)


def model_traits(model) -> ModelTraits:
    """The :class:`ModelTraits` of a :mod:`sim.models` model.

    Parameters
    ----------
    model : sim.models.PiezoModel or sim.models.LTIModel

    Returns
    -------
    ModelTraits

    Raises
    ------
    TypeError
        Another kind of model.
    """
    hyst = getattr(model, "hysteresis", None)
    op = hyst[0] if isinstance(hyst, tuple) else hyst
    name = ("" if op is None else "Prandtl-Ishlinskii" if isinstance(op, PrandtlIshlinskii)
            else "Preisach")
    if isinstance(model, PiezoModel):
        act = model.actuator
        return ModelTraits("piezo", 4, op, name, 0, -act.u_max, act.u_max,
                           bool(act.elastic_harmonic))
    if isinstance(model, LTIModel):
        return ModelTraits("lti", model.order, op, name, int(model.delay), float(model.u_min),
                           float(model.u_max))
    raise TypeError(f"model must be a sim.models PiezoModel or LTIModel, got "
                    f"{type(model).__name__}")


def hysteresis_input(result, scenario) -> np.ndarray:
    """The input of an LTI model's input hysteresis at every sample of a run.

    ``u_in(k) = u_a(k - delay) + d_in(k)`` (zero before the delay has passed): what
    :class:`sim.models.LTIModel` feeds its hysteresis (the chain of :mod:`sim.models`).

    Parameters
    ----------
    result : sim.closed_loop.SimulationResult
        A run on an :class:`sim.models.LTIModel` (``result.model``).
    scenario : sim.scenario.Scenario
        Its scenario (the input disturbance).

    Returns
    -------
    numpy.ndarray
        Shape of ``result.t``.
    """
    ua = np.asarray(result.u_applied, dtype=float)
    d = int(getattr(result.model, "delay", 0))
    ud = np.concatenate([np.zeros(min(d, ua.size)), ua[:ua.size - d]]) if d else ua
    return ud + scenario.input_disturbance_signal()
