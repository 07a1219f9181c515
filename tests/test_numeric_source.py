"""The kept numeric functions (adrc_design._numeric) are sympy's own, and spare the import."""

from __future__ import annotations

import subprocess
import sys

import pytest

from adrc_design import _numeric


def test_every_kept_source_is_what_sympy_generates_now():
    """A derivation changed in symbolic.py (or a sympy that prints otherwise) shows here:
    regenerate with ``python -m adrc_design._numeric``."""
    from adrc_design._numeric_source import SOURCES

    assert set(SOURCES) == set(_numeric.KEPT)
    stale = [key for key in _numeric.KEPT if SOURCES[key] != _numeric.generated_source(*key)]
    assert stale == []


def test_kept_and_derived_functions_agree_to_the_bit():
    from adrc_design import symbolic

    args = (0.7, 0.3, 1e-8)  # d, beta, h (any floats: the functions are arithmetic)
    for name, n in (("current_gains_func", 2), ("predictive_gains_func", 3)):
        assert _numeric.numeric(name, n)(*args) == getattr(symbolic, name)(n)(*args)
    # an order that is not kept is derived by sympy
    assert _numeric.numeric("eso_gains_func", 5) is symbolic.eso_gains_func(5)
    with pytest.raises(ValueError):
        _numeric.numeric("eso_gains_func", 0)  # symbolic's own refusal


def test_a_simulated_design_imports_no_sympy():
    """The paper's discrete controller and its state space (what tune and population build for
    every design they simulate) come from kept functions: sympy stays unimported."""
    code = ("import sys\n"
            "from adrc_design.paper import paper_design\n"
            "from sim.controllers import DiscreteLADRC\n"
            "d = paper_design(h=1e-8)\n"
            "DiscreteLADRC.from_design(d)\n"
            "d.discrete_matrices(), d.beta_current, d.controller_matrices(), d.controller_ss()\n"
            "print('sympy' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120, check=True)
    assert out.stdout.strip() == "False", out.stderr
