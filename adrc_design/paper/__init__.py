"""The paper as one case: its constants, design, actuator, scenario, baselines and results.

"An active disturbance rejection control solution for hysteresis compensation": nanometre
positioning with a hysteretic piezo actuator, hysteresis treated as a disturbance estimated by a
linear extended state observer. Every number the paper fixes (and every choice we made where it
is silent) is in :mod:`adrc_design.paper.constants`, once; the rest of this package builds the
case from them:

* :mod:`~adrc_design.paper.design` - the paper's tuning (:func:`paper_design`);
* :mod:`~adrc_design.paper.plant` - the actuator and its Preisach hysteresis;
* :mod:`~adrc_design.paper.scenario` - the reference of Fig. 3, events, noise, error windows;
* :mod:`~adrc_design.paper.baselines` - the rule of the PI and PID baselines;
* :mod:`~adrc_design.paper.results` - the paper's reported figures and the comparison with ours;
* :mod:`~adrc_design.paper.case` - all of it as one :class:`~adrc_design.case.Case`
  (:func:`paper_case`), what every study takes.

The studies themselves are generic (:mod:`adrc_design.studies`). Only the application (config,
report, command line) imports this package. Importing it loads the design, actuator and scenario
modules; :func:`paper_case` loads on first use.
"""

from importlib import import_module

from . import constants
from .design import paper_design
from .plant import paper_actuator, paper_hysteresis
from .scenario import PaperReference, paper_scenario

__all__ = ["constants", "paper_case", "paper_design", "paper_actuator", "paper_hysteresis",
           "PaperReference", "paper_scenario"]


def __getattr__(name):
    # paper_case imports the studies (the simulation, the tuner's spec): loaded on first use
    if name == "paper_case":
        value = import_module(f"{__name__}.case").paper_case
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
