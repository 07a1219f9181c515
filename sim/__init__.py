"""Time-domain simulation: Preisach hysteresis, the piezo actuator, the paper scenario and closed-loop kernels.

Public names are loaded lazily (PEP 562), so ``import sim`` imports neither numba nor matplotlib
and compiles nothing; the first use of e.g. ``sim.PreisachModel`` imports :mod:`sim.preisach`.
"""

from importlib import import_module

# public name -> submodule that defines it
_LAZY = {
    "PreisachModel": "sim.preisach",
    "PreisachState": "sim.preisach",
    "PreisachKernelArrays": "sim.preisach",
    "HysteresisRecord": "sim.preisach",
    "LoopCharacteristics": "sim.preisach",
    "ForcData": "sim.preisach",
    "PrandtlIshlinskii": "sim.preisach",
    "play": "sim.preisach",
    "everett_table": "sim.preisach",
    "forc_inputs": "sim.preisach",
    "measure_forc": "sim.preisach",
    "loop_characteristics": "sim.preisach",
    "demagnetizing_history": "sim.preisach",
    "PiezoParameters": "sim.actuator",
    "linearize": "sim.actuator",
    "linearize_ss": "sim.actuator",
    "paper_hysteresis": "sim.actuator",
    "Scenario": "sim.scenario",
    "DiscreteLADRC": "sim.controllers",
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
