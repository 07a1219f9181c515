"""The documented design ranges (adrc_design.limits): each boundary accepted, each side refused
with the caller's parameter name, and the values that used to overflow or hang refused at once."""

from __future__ import annotations

import math
import time

import pytest

from adrc_design.errors import InvalidParameterError
from adrc_design.limits import (MAX_ORDER, MAX_WC_OVER_WO, MAX_WO_H, MIN_WC_OVER_WO, MIN_WO_H,
                                check_design_numbers)

PAPER = {"order": 2, "b0": 1.78e10, "wo": 4e7 / 3, "wc": 4e7 / 9, "h": 1e-8}
CLI = {"order": "--order", "b0": "--b0", "wo": "--wo", "wc": "--wc", "h": "--h"}


def test_paper_design_is_inside():
    check_design_numbers(**PAPER)
    check_design_numbers(**{**PAPER, "h": None})


@pytest.mark.parametrize("changes, fragment", [
    ({"order": MAX_ORDER + 1}, "--order must be an int in [1, 7]"),
    ({"order": 60}, "--order"),
    ({"wo": 1e300, "wc": 1e299}, "--wo = 1e+300 make the gain wo^3 = 1e900"),
    ({"wc": 1e300, "wo": 1e300}, "gain wo^3"),
    ({"wo": 1e-300, "wc": 1e-300, "h": None}, "--wo = 1e-300 make the gain wo^3 = 1e-900"),
    ({"b0": 1e300, "h": None}, "--b0 = 1e+300 make the gain wc^2 / |b0|"),
    ({"h": 1.0}, "--wo * --h must be in [1e-15, 2]"),
    ({"h": 1e-300}, "--wo * --h"),
    ({"wc": 4e7 / 3 * 20}, "--wc / --wo must be in"),
    ({"wc": 4e7 / 3 * 1e-4}, "--wc / --wo must be in"),
])
def test_out_of_range_is_refused_quickly_and_named(changes, fragment):
    t0 = time.perf_counter()
    with pytest.raises(InvalidParameterError) as exc:
        check_design_numbers(**{**PAPER, **changes}, names=CLI)
    assert time.perf_counter() - t0 < 0.1
    assert fragment in str(exc.value)


def test_boundaries_are_inclusive():
    wo = PAPER["wo"]
    check_design_numbers(**{**PAPER, "h": MIN_WO_H / wo * (1 + 1e-12)})
    check_design_numbers(**{**PAPER, "h": MAX_WO_H / wo})
    check_design_numbers(**{**PAPER, "wc": MAX_WC_OVER_WO * wo})
    check_design_numbers(**{**PAPER, "wc": MIN_WC_OVER_WO * wo * (1 + 1e-12)})
    check_design_numbers(**{**PAPER, "order": MAX_ORDER, "h": None})
    assert math.isclose(MAX_WO_H, 2.0)
