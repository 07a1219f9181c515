"""Population studies: "continued operation without recalibration", asked of a production run in
which every stage differs.

A *population* is ``n`` stages drawn from distributions of the plant parameters (hysteresis
density scale and loop shift, ``b`` mismatch; for a piezo model also the primary resonance and
the elastic harmonic's frequency and damping) plus a noise seed per stage, on the case's
time-domain model, whatever its kind. Every design of the comparison (the case's
LADRC, the case's baselines, optionally a tuned LADRC) keeps its
tuning and model and is simulated on every stage; the per-trajectory figures form a table whose
percentiles and yield against a specification answer the manufacturer's question.

* :mod:`~adrc_design.studies.population.spec` - distributions, the population specification,
  per-stage sampling (``numpy.random.SeedSequence(seed).spawn(n)[i]``) and the case;
* :mod:`~adrc_design.studies.population.engine` - chunked execution in process (every core) or
  on Dask, Parquet part files with an index, resume (which may extend ``n``);
* :mod:`~adrc_design.studies.population.study` - the result table, statistics, yield, ECDF plots.

Results do not depend on the engine, the number of workers or the chunking: stage ``i`` is a
function of ``(seed, i)`` only and batch rows equal one-by-one runs.
"""

from .engine import (
    DaskEngine,
    LocalEngine,
    PopulationRun,
    default_chunk,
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
    default_parameters,
    inapplicable_parameters,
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
    "default_chunk",
    "default_parameters",
    "inapplicable_parameters",
    "memory_estimate",
    "parse_engine",
    "population_case",
    "run_population",
    "sample_stage",
    "simulate_stages",
]
