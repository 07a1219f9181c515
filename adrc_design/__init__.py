"""adrc-design: design, analysis and automatic tuning of Linear ADRC.

The public core is :class:`LADRCDesign` (gains, matrices and python-control systems derived
symbolically for any plant order) and :class:`LADRCController` (a per-sample runtime
controller). Importing this package is light: its names load on first use (numpy with the
first design), sympy when a design first needs numbers and python-control when a system is
requested.

Layers: the core (:mod:`~adrc_design.symbolic`, :mod:`~adrc_design.design`,
:mod:`~adrc_design.runtime`, :mod:`~adrc_design.baselines`, :mod:`~adrc_design.errors`,
:mod:`~adrc_design.case`); the generic studies of a case (:mod:`adrc_design.studies`: tuning,
robustness, populations, figures); the paper as one case (:mod:`adrc_design.paper`, which only
the application imports); the application (:mod:`adrc_design.config`,
:mod:`adrc_design.report`, :mod:`adrc_design.cli`).
"""

from importlib import import_module

# public name -> submodule defining it; loaded on first use (PEP 562) so that the command line
# starts (and installs its Ctrl-C handling) before numpy is imported
_LAZY = {
    "P_ON_VARIANTS": "design", "WC_RULE_RATIO": "design", "ConditioningWarning": "design",
    "ControllerMatrices": "design", "DiscreteESOMatrices": "design", "ESOMatrices": "design",
    "FilteredPID": "design", "LADRCDesign": "design", "TwoDOF": "design",
    "AdrcDesignError": "errors", "ConfigError": "errors", "InvalidParameterError": "errors",
    "NumericallyUnreliableError": "errors", "LADRCController": "runtime",
    "CONTROLLER_TUNINGS": "design", "FEEDFORWARD_SOURCES": "design",
    "TrackingDifferentiator": "design", "ReferenceMaps": "design", "reference_maps": "design",
}

__all__ = [
    "P_ON_VARIANTS",
    "WC_RULE_RATIO",
    "AdrcDesignError",
    "InvalidParameterError",
    "ConfigError",
    "NumericallyUnreliableError",
    "LADRCDesign",
    "LADRCController",
    "ESOMatrices",
    "DiscreteESOMatrices",
    "ControllerMatrices",
    "ConditioningWarning",
    "TwoDOF",
    "FilteredPID",
    "CONTROLLER_TUNINGS",
    "FEEDFORWARD_SOURCES",
    "TrackingDifferentiator",
    "ReferenceMaps",
    "reference_maps",
]


def __getattr__(name):
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'adrc_design' has no attribute {name!r}")
    value = getattr(import_module(f"{__name__}.{mod}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
