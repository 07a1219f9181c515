"""The :class:`~adrc_design.case.Case` of parsed tables (shared by the config and its tables)."""

from __future__ import annotations

from pathlib import Path

from sim.models import LTIModel, PiezoModel

from adrc_design.baselines import lti_baseline_rule
from adrc_design.case import Case
from adrc_design.paper.baselines import baseline_rule as piezo_baseline_rule

from ._fields import DEFAULT_H

__all__ = ["case_design", "time_domain_model", "baseline_rule_for", "build_case"]

#: the tables that describe the stage, its design and its scenario: without any of them in the
#: file, the case is the paper's
STAGE_TABLES = ("design", "plant", "scenario")


def case_design(parsed: dict):
    """The case's discrete design: ``[design]``, sampled at :data:`DEFAULT_H` if continuous."""
    design = parsed["design"]
    return design if design.h is not None else design.replace(h=DEFAULT_H)


def time_domain_model(parsed: dict) -> tuple:
    """``(model, notes)``: the plant's own time-domain model (None when it has none).

    The model of ``[plant]`` (:attr:`adrc_design.config.PlantConfig.simulation`: the piezo
    kind's actuator, the tf / ss / ideal plant itself with ``[plant.simulation]``, a measured
    plant's ``[plant.simulation]``). Without one, ``notes`` holds the sentence that says why
    and what to add; nothing is substituted.
    """
    plant = parsed.get("plant")
    model = getattr(plant, "simulation", None)
    if model is not None:
        return model, ()
    why = getattr(plant, "simulation_missing", "") or "the plant has no time-domain model"
    return None, (f"No time-domain model: {why}.",)


def baseline_rule_for(model):
    """The baseline rule that fits a time-domain model (None: no model, no baselines).

    A :class:`sim.models.PiezoModel`: the piezo rule (PI, pole-placed PID and the inverse
    feedforward of the nominal actuator, :mod:`adrc_design.paper.baselines`); an
    :class:`sim.models.LTIModel`: the generic rule on its linear part
    (:func:`adrc_design.baselines.lti_baseline_rule`).
    """
    if isinstance(model, PiezoModel):
        return piezo_baseline_rule
    if isinstance(model, LTIModel):
        return lti_baseline_rule
    return None


def build_case(parsed: dict, *, source: str | None = None, given=()) -> Case:
    """The case of the parsed tables.

    Parameters
    ----------
    parsed : dict
        The parsed tables (``design``, ``plant``, ``scenario``, ``tune``, ``population``).
    source : str, optional
        The file the tables come from (names the case).
    given : iterable of str
        The tables the file has (none of :data:`STAGE_TABLES`: the paper's case).

    Returns
    -------
    Case
    """
    design = case_design(parsed)
    model, notes = time_domain_model(parsed)
    plant_cfg = parsed["plant"]
    scenario = parsed["scenario"].scenario()
    is_paper = not any(t in given for t in STAGE_TABLES)
    population = parsed["population"].spec if "population" in parsed else None
    options = {k: plant_cfg.params[k] for k in ("unstable_plant_poles", "plant_integrators")
               if k in plant_cfg.params}
    name = Path(source).stem if source else ("paper" if is_paper else "case")
    sim = plant_cfg.params.get("simulation") if isinstance(plant_cfg.params, dict) else None
    if isinstance(sim, dict) and sim.get("model") == "identified":
        # a fit, not the stage: the reader must know what the time domain runs on
        notes = notes + (f"The time domain runs the identification's model of the measured "
                         f"data (b/s^n with the modes found in it, damping ratio "
                         f"{sim['damping']:g} assumed), not the stage itself.",)
    missing = "" if model is not None else (plant_cfg.simulation_missing
                                            or "the plant has no time-domain model")
    return Case(design=design, scenario=scenario, plant=plant_cfg.lti(design), model=model,
                baselines=baseline_rule_for(model), tuning=parsed.get("tune"),
                population=population,
                name=name, description=f"{plant_cfg.description}; {parsed['scenario'].kind} "
                                       "scenario",
                is_paper=is_paper, plant_options=options, notes=notes, model_missing=missing)
