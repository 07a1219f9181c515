"""The :class:`~adrc_design.case.Case` of parsed tables (shared by the config and its tables)."""

from __future__ import annotations

from pathlib import Path

from sim.models import PiezoModel

from adrc_design.case import Case
from adrc_design.paper.baselines import baseline_rule
from adrc_design.paper.plant import paper_actuator, paper_hysteresis

from ._fields import DEFAULT_H

__all__ = ["case_design", "time_domain_model", "build_case"]

#: the tables that describe the stage, its design and its scenario: without any of them in the
#: file, the case is the paper's
STAGE_TABLES = ("design", "plant", "scenario")


def case_design(parsed: dict):
    """The case's discrete design: ``[design]``, sampled at :data:`DEFAULT_H` if continuous."""
    design = parsed["design"]
    return design if design.h is not None else design.replace(h=DEFAULT_H)


def time_domain_model(parsed: dict) -> tuple:
    """``(model, notes)``: the plant's own time-domain model, or the paper's actuator.

    The plant's model when it has one (``kind = "piezo"``, or a measured plant's
    ``[plant.simulation]``; its hysteresis may be None); else the built-in case's actuator and
    Preisach density, with a note that says so.
    """
    plant = parsed.get("plant")
    sim_model = getattr(plant, "simulation", None)
    if sim_model is not None:
        return PiezoModel(*sim_model), ()
    note = (f"The configured plant ({plant.description}) has no time-domain model (give one in "
            "[plant.simulation]); the simulation runs the paper's Preisach piezo actuator.")
    return PiezoModel(paper_actuator(), paper_hysteresis()), (note,)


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
    return Case(design=design, scenario=scenario, plant=plant_cfg.lti(design), model=model,
                baselines=baseline_rule, tuning=parsed.get("tune"), population=population,
                name=name, description=f"{plant_cfg.description}; {parsed['scenario'].kind} "
                                       "scenario",
                is_paper=is_paper, plant_options=options, notes=notes)
