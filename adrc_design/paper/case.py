"""The paper's case as one :class:`~adrc_design.case.Case`."""

from __future__ import annotations

from sim.actuator import linearize_ss
from sim.models import PiezoModel

from adrc_design.case import Case
from adrc_design.studies.population.spec import DEFAULT_DESIGNS, DEFAULT_N, PopulationSpec
from adrc_design.studies.tuning.cost import TuningSpec

from . import constants as C
from .baselines import baseline_rule
from .design import paper_design
from .plant import paper_actuator, paper_hysteresis
from .scenario import paper_scenario

__all__ = ["PAPER_CASE_NAME", "paper_case"]

#: the name of the paper's case
PAPER_CASE_NAME = "paper"

#: the population of the paper's case: our production spread (the default distributions) and
#: the specification "nominal compensation error <= 0.05 % of the amplitude"
_POPULATION = dict(n=DEFAULT_N, seed=0, designs=DEFAULT_DESIGNS,
                   limits={"nominal_max_pct": 0.05})


def paper_case(h: float = C.H) -> Case:
    """The paper's case: its tuning, its piezo stage, its Fig. 3 scenario and its baselines.

    Parameters
    ----------
    h : float, optional
        Sample time in s (default :data:`constants.H`, 10 ns); the design owns it and the
        scenario is sampled at it.

    Returns
    -------
    adrc_design.case.Case
        ``design`` :func:`paper_design`; ``plant`` the actuator's small-signal model
        (:func:`sim.actuator.linearize_ss`); ``model`` the actuator with its Preisach
        hysteresis; ``scenario`` :func:`paper_scenario`; ``baselines`` the PI/PID rule of
        :mod:`adrc_design.paper.baselines`; the tuner's defaults; the default population.

    Examples
    --------
    >>> from adrc_design.paper import paper_case
    >>> case = paper_case()
    >>> case.name, case.is_paper, case.scenario.h == case.design.h
    ('paper', True, True)
    """
    design = paper_design(h=h)
    actuator = paper_actuator()
    return Case(
        design=design,
        scenario=paper_scenario(h=design.h),
        plant=linearize_ss(actuator),
        model=PiezoModel(actuator, paper_hysteresis()),
        baselines=baseline_rule,
        tuning=TuningSpec(),
        population=PopulationSpec(**_POPULATION),
        name=PAPER_CASE_NAME,
        description=(f"the paper's stage: quasilinear piezo actuator (b = {C.B:.4g}, primary "
                     f"resonance {C.WN:.4g} rad/s, elastic harmonic) with Preisach hysteresis, "
                     f"amplifier limit ±{C.U_MAX:g}; its Fig. 3 scenario at h = {design.h:g} s"),
        is_paper=True,
    )
