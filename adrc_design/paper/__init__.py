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
report, command line) imports this package. Importing it loads :mod:`.constants` only (a verb's
``--help`` reads its defaults there); the other names load on first use (PEP 562).
"""

from importlib import import_module

from . import constants

__all__ = ["constants", "paper_case", "paper_design", "paper_actuator", "paper_hysteresis",
           "PaperReference", "paper_scenario"]

#: name -> the submodule that defines it, imported on first use
_LAZY = {"paper_case": "case", "paper_design": "design", "paper_actuator": "plant",
         "paper_hysteresis": "plant", "PaperReference": "scenario", "paper_scenario": "scenario"}


def __getattr__(name):
    if name in _LAZY:
        value = getattr(import_module(f"{__name__}.{_LAZY[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
