"""A *case*: one positioning problem, whole: the design, the plant, the scenario and the specs.

Every study (:mod:`adrc_design.studies`) takes a :class:`Case` (or exactly the parts it needs)
and nothing else about the problem: no study has a built-in default plant, scenario or design.
The paper's case is built by :func:`adrc_design.paper.paper_case`; a TOML file describes another
(:meth:`adrc_design.config.Config.case`).

The sample time has one owner, the design: the scenario is sampled at ``design.h`` and every
simulated controller (the LADRC, the baselines, a tuned design) is built for it. :class:`Case`
refuses a scenario of another ``h``; :meth:`Case.with_design` resamples the scenario when the
design's ``h`` changes.

This module imports nothing outside the core at import time.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from adrc_design.design import LADRCDesign

__all__ = ["Case"]


@dataclass(frozen=True, eq=False)
class Case:
    """Everything a study needs about one positioning problem.

    Parameters
    ----------
    design : LADRCDesign
        The case's LADRC design, discrete (``h > 0``): the one owner of the sample time.
    scenario : sim.scenario.Scenario
        Reference, events, noise and error windows; ``scenario.h`` must equal ``design.h``.
    plant : control.LTI or control.FrequencyResponseData, optional
        The plant the loop is analysed on (margins, the tuner's frequency-domain constraints);
        None: the case has no frequency-domain model.
    model : sim.models.LTIModel or sim.models.PiezoModel, optional
        The time-domain model of the plant the simulations run on; None: the case has none, and
        every simulation of it says so.
    baselines : callable, optional
        The rule that builds the comparison's baseline controllers: ``baselines(case)`` returns
        an :class:`adrc_design.baselines.Baselines` for ``case.design`` on ``case.model``.
        None: the case has no baselines.
    tuning : adrc_design.studies.tuning.TuningSpec, optional
        What the tuner optimizes and under which limits (None: the tuner's defaults).
    population : adrc_design.studies.population.PopulationSpec, optional
        The production spread of the stage (None: the case defines no population).
    name : str
        Short name (``"paper"``, a configuration file's stem, ...).
    description : str
        One line for reports.
    is_paper : bool
        Whether this is the paper's case. The paper's reported figures describe that case only;
        prose about any other case must not borrow them.
    plant_options : mapping
        Options of the frequency-domain analysis of ``plant`` (for a measured plant the Nyquist
        counts ``unstable_plant_poles`` and ``plant_integrators``).
    notes : tuple of str
        What the application must tell a reader about the case (e.g. where its time-domain
        model comes from).
    model_missing : str
        When ``model`` is None: why the case has none and what would give it one (one
        sentence; :meth:`require_model` says it).

    Raises
    ------
    TypeError
        ``design`` is not an :class:`LADRCDesign`, a text field is not a string, ``baselines``
        is not callable.
    ValueError
        A continuous design, or a scenario sampled at another ``h`` than the design.
    """

    design: LADRCDesign
    scenario: Any
    plant: Any = field(default=None, repr=False)
    model: Any = field(default=None, repr=False)
    baselines: Callable[[Case], Any] | None = field(default=None, repr=False)
    tuning: Any = None
    population: Any = None
    name: str = "case"
    description: str = ""
    is_paper: bool = False
    plant_options: Mapping = field(default_factory=dict)
    notes: tuple = ()
    model_missing: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.design, LADRCDesign):
            raise TypeError(f"design must be an LADRCDesign, got {type(self.design).__name__}")
        if self.design.h is None:
            raise ValueError("a case's design must be discrete (design.h > 0): it owns the sample "
                             "time of the scenario and of every controller (sample a continuous "
                             "design with design.replace(h=...))")
        h = getattr(self.scenario, "h", None)
        if h is None or not callable(getattr(self.scenario, "window_masks", None)):
            raise TypeError(f"scenario must be a sim.scenario.Scenario, got "
                            f"{type(self.scenario).__name__}")
        # the one place the design and the scenario meet: exactly the same h
        if h != self.design.h:
            raise ValueError(f"scenario.h = {h!r} differs from design.h = {self.design.h!r}: the "
                             "design owns the sample time (use Case.with_design, or build the "
                             "scenario at design.h)")
        if self.baselines is not None and not callable(self.baselines):
            raise TypeError("baselines must be a callable rule baselines(case) -> Baselines")
        for name in ("name", "description", "model_missing"):
            if not isinstance(getattr(self, name), str):
                raise TypeError(f"{name} must be a string, got {getattr(self, name)!r}")
        if not self.name:
            raise ValueError("name must not be empty")
        if not isinstance(self.is_paper, bool):
            raise TypeError(f"is_paper must be a bool, got {self.is_paper!r}")
        if not isinstance(self.plant_options, Mapping):
            raise TypeError("plant_options must be a mapping")
        object.__setattr__(self, "plant_options", dict(self.plant_options))
        notes = (self.notes,) if isinstance(self.notes, str) else tuple(self.notes)
        if not all(isinstance(n, str) for n in notes):
            raise TypeError("notes must be strings")
        object.__setattr__(self, "notes", notes)

    @property
    def h(self) -> float:
        """The sample time in s (the design's)."""
        return float(self.design.h)

    def replace(self, **changes: Any) -> Case:
        """A copy with some fields changed (validated like a new case).

        Parameters
        ----------
        **changes
            Field values; a new ``design`` of another ``h`` needs a ``scenario`` at that ``h``
            too (or use :meth:`with_design`).

        Returns
        -------
        Case
        """
        return dataclasses.replace(self, **changes)

    def with_design(self, design: LADRCDesign) -> Case:
        """The case with another design; the scenario follows the design's sample time.

        Parameters
        ----------
        design : LADRCDesign
            A discrete design.

        Returns
        -------
        Case

        Raises
        ------
        ValueError
            A continuous design, or a scenario whose duration is not a whole number of the
            new sample times.
        """
        if not isinstance(design, LADRCDesign):
            raise TypeError(f"design must be an LADRCDesign, got {type(design).__name__}")
        if design.h is None:
            raise ValueError("a case's design must be discrete (design.h > 0)")
        scenario = self.scenario
        if scenario.h != design.h:
            scenario = scenario.replace(h=design.h)
        return dataclasses.replace(self, design=design, scenario=scenario)

    def build_baselines(self):
        """The baselines of this case, built by its rule for :attr:`design` (once per case:
        the rule tunes them, which takes about a second; a changed case is a new one).

        Returns
        -------
        adrc_design.baselines.Baselines

        Raises
        ------
        ValueError
            The case has no baseline rule.
        """
        if self.baselines is None:
            raise ValueError(f"the case {self.name!r} has no baselines")
        built = self.__dict__.get("_built_baselines")
        if built is None:
            built = self.baselines(self)
            object.__setattr__(self, "_built_baselines", built)
        return built

    def require_model(self):
        """The time-domain model, or a clear error when the case has none.

        Returns
        -------
        object
            :attr:`model`.

        Raises
        ------
        ValueError
            The case has no time-domain model.
        """
        if self.model is None:
            raise ValueError(f"the case {self.name!r} has no time-domain model of its plant: "
                             + (self.model_missing or "nothing to simulate"))
        return self.model

    def to_dict(self) -> dict:
        """JSON-ready description (name, description, design, scenario, notes).

        Returns
        -------
        dict
        """
        return {"name": self.name, "description": self.description, "is_paper": self.is_paper,
                "design": self.design.to_dict(), "h": self.h,
                "scenario": repr(self.scenario), "notes": list(self.notes)}
