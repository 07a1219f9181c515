"""The toolkit's exception classes, in one place.

Every error the toolkit raises on purpose derives from :class:`AdrcDesignError`, so a caller can
catch the toolkit's errors apart from bugs. Invalid input is also a ``ValueError`` (the Python
convention), configuration errors name their key path, and a result that numerics cannot decide
is reported, not guessed. The command line maps these classes to exit codes in one table
(:mod:`adrc_design.cli`).

The leaf packages :mod:`sim` and :mod:`analysis` do not import this module (they import nothing of
``adrc_design``); their divergence error, :class:`sim.closed_loop.SimulationDivergedError`, is a
``RuntimeError`` and never a ``ValueError``. There is one :class:`NumericallyUnreliableError`: the
class of :mod:`analysis.reliability`, where it is raised, exposed here as the same object (loaded
on first use, so that ``import adrc_design`` stays light): ``except NumericallyUnreliableError``
catches it whichever module it is imported from. Being the leaf's class, it is the one error of
the toolkit that is not an :class:`AdrcDesignError`; it is an ``ArithmeticError`` and a
``ValueError``.
"""

from __future__ import annotations

__all__ = [
    "AdrcDesignError",
    "InvalidParameterError",
    "ConfigError",
    "NumericallyUnreliableError",
]


class AdrcDesignError(Exception):
    """Base class of the errors the toolkit raises on purpose."""


class InvalidParameterError(AdrcDesignError, ValueError):
    """A parameter is out of its documented range; the message names it and the range."""


class ConfigError(InvalidParameterError):
    """Invalid configuration; the message names the key path (e.g. ``design.wo``) and the range."""


def __getattr__(name):
    # the one NumericallyUnreliableError is analysis's (the core imports analysis lazily)
    if name == "NumericallyUnreliableError":
        from analysis.reliability import NumericallyUnreliableError

        return NumericallyUnreliableError
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
