"""The paper as one case study: its constants, design, actuator and scenario.

"An active disturbance rejection control solution for hysteresis compensation": nanometre
positioning with a hysteretic piezo actuator, hysteresis treated as a disturbance estimated by a
linear extended state observer. Every number the paper fixes (and every choice we made where it
is silent) is in :mod:`adrc_design.paper.constants`, once; the rest of this package builds the
case from them:

* :mod:`~adrc_design.paper.design` - the paper's tuning (:func:`paper_design`);
* :mod:`~adrc_design.paper.plant` - the actuator and its Preisach hysteresis;
* :mod:`~adrc_design.paper.scenario` - the reference of Fig. 3, events, noise, error windows;
* :mod:`~adrc_design.paper.baselines` - PI and PID baselines with and without inverse feedforward;
* :mod:`~adrc_design.paper.robustness` - the drift study;
* :mod:`~adrc_design.paper.figures` - Fig. 3-5 and the comparison figure;
* :mod:`~adrc_design.paper.results` - the paper's reported figures and the comparison with ours;
* :mod:`~adrc_design.paper.tuning` - the tuning problem on the simulated scenario;
* :mod:`~adrc_design.paper.population` - population studies over sampled stages (local or Dask).

Importing this package loads the design, actuator and scenario modules only.
"""

from . import constants
from .design import paper_design
from .plant import paper_actuator, paper_hysteresis
from .scenario import PaperReference, paper_scenario

__all__ = ["constants", "paper_design", "paper_actuator", "paper_hysteresis", "PaperReference",
           "paper_scenario"]
