"""Time-domain simulation: hysteresis, plant models (any LTI plant, the piezo actuator), scenarios and
closed-loop kernels.

Public names are loaded lazily (PEP 562), so ``import sim`` imports neither numba nor matplotlib
and compiles nothing; the first use of e.g. ``sim.PreisachModel`` imports :mod:`sim.hysteresis`
(numpy only: its numba kernels load on the first call that needs them).
"""

from importlib import import_module

# public name -> submodule that defines it
_LAZY = {
    "PreisachModel": "sim.hysteresis",
    "PreisachState": "sim.hysteresis",
    "PreisachKernelArrays": "sim.hysteresis",
    "HysteresisRecord": "sim.hysteresis",
    "LoopCharacteristics": "sim.hysteresis",
    "ForcData": "sim.hysteresis",
    "PrandtlIshlinskii": "sim.hysteresis",
    "play": "sim.hysteresis",
    "everett_table": "sim.hysteresis",
    "weights_from_everett": "sim.hysteresis",
    "everett_from_forc": "sim.hysteresis",
    "forc_inputs": "sim.hysteresis",
    "measure_forc": "sim.hysteresis",
    "loop_characteristics": "sim.hysteresis",
    "demagnetizing_history": "sim.hysteresis",
    "PiezoParameters": "sim.actuator",
    "linearize": "sim.actuator",
    "linearize_ss": "sim.actuator",
    "LTIModel": "sim.models",
    "PiezoModel": "sim.models",
    "Scenario": "sim.scenario",
    "SineReference": "sim.references",
    "TriangleReference": "sim.references",
    "StepsReference": "sim.references",
    "MultisineReference": "sim.references",
    "ChirpReference": "sim.references",
    "SampledReference": "sim.references",
    "sampled_events": "sim.references",
    "DiscreteLADRC": "sim.controllers",
    "ReferenceFeedforward": "sim.controllers",
    "DifferentiableReference": "sim.scenario",
    "Reference": "sim.scenario",
    "PIDController": "sim.controllers",
    "InverseFeedforwardPID": "sim.controllers",
    "PlantVariation": "sim.closed_loop",
    "SimulationResult": "sim.closed_loop",
    "BatchResult": "sim.closed_loop",
    "SimulationDivergedError": "sim.closed_loop",
    "simulate": "sim.closed_loop",
    "simulate_batch": "sim.closed_loop",
    "Metrics": "sim.metrics",
    "ErrorFigures": "sim.metrics",
    "compute_metrics": "sim.metrics",
    "compute_metrics_batch": "sim.metrics",
    "ideal_closed_loop": "sim.metrics",
    "time_unit": "sim.scenario",
    "format_time": "sim.scenario",
}

__all__ = sorted(_LAZY)


def __getattr__(name):
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'sim' has no attribute {name!r}")
    value = getattr(import_module(mod), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
