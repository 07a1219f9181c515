"""Population studies: "continued operation without recalibration", asked of a production run in
which every stage differs.

A *population* is ``n`` actuator stages drawn from distributions of the plant parameters
(Preisach density scale and loop shift, ``b`` mismatch, primary resonance, elastic-harmonic
frequency and damping) plus a noise seed per stage. Every design of the comparison (the case's
LADRC, the case's baselines, optionally a tuned LADRC) keeps its
tuning and model and is simulated on every stage; the per-trajectory figures form a table whose
percentiles and yield against a specification answer the manufacturer's question.

* :mod:`~adrc_design.studies.population.spec` - distributions, the population specification,
  per-stage sampling (``numpy.random.SeedSequence(seed).spawn(n)[i]``) and the case;
* :mod:`~adrc_design.studies.population.engine` - chunked execution in process or on Dask, Parquet
  part files, resume;
* :mod:`~adrc_design.studies.population.study` - the result table, statistics, yield, ECDF plots.

Results do not depend on the engine, the number of workers or the chunking: stage ``i`` is a
function of ``(seed, i)`` only and batch rows equal one-by-one runs.
"""

from .engine import (
    DaskEngine,
    LocalEngine,
    PopulationRun,
    memory_estimate,
    parse_engine,
    run_population,
    simulate_stages,
)
from .spec import (
    DESIGN_NAMES,
    PARAMETERS,
    Distribution,
    PopulationCase,
    PopulationSpec,
    StageParameters,
    population_case,
    sample_stage,
)
from .study import COLUMNS, FIGURES, LIMIT_KEYS, PopulationResult

__all__ = [
    "COLUMNS",
    "DESIGN_NAMES",
    "FIGURES",
    "LIMIT_KEYS",
    "PARAMETERS",
    "DaskEngine",
    "Distribution",
    "LocalEngine",
    "PopulationCase",
    "PopulationResult",
    "PopulationRun",
    "PopulationSpec",
    "StageParameters",
    "memory_estimate",
    "parse_engine",
    "population_case",
    "run_population",
    "sample_stage",
    "simulate_stages",
]
