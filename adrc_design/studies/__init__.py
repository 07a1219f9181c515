"""Generic studies of a :class:`~adrc_design.case.Case`: any plant, scenario and design.

* :mod:`~adrc_design.studies.simulation` - the case's controllers (its LADRC, its baselines)
  and the reference-gap spike every time-domain study reads;
* :mod:`~adrc_design.studies.tuning` - the tuning problem on the simulated scenario (cost,
  constraints, the casadi/IPOPT solver, the comparison of a tuned design with the reference);
* :mod:`~adrc_design.studies.robustness` - every controller on drifted plants, keeping its tuning;
* :mod:`~adrc_design.studies.population` - populations of sampled stages (local or Dask);
* :mod:`~adrc_design.studies.wordlength` - how many bits: the fixed-point word-length study on
  the case's closed loop, and that loop as the export's precision check;
* :mod:`~adrc_design.studies.figures` - time-domain figures of a run (reference, hysteresis
  loop, errors and control with the events, the controllers' error envelopes).

Each takes the case, or the parts of it it needs, explicitly: nothing here knows the paper's
case (:mod:`adrc_design.paper` builds it; only the application imports it). The simulations run
on the case's :mod:`sim.models` model, a diverging row recorded, never dropped. Importing this
package loads nothing; its modules import :mod:`sim` and :mod:`analysis`, and casadi and
matplotlib only when a tuning runs or a figure is drawn.
"""

__all__: list[str] = []
