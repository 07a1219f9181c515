"""The documented design ranges (adrc_design.limits): each boundary accepted, each side refused
with the caller's parameter name, and the values that used to overflow or hang refused at once."""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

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


# --- one place: the README, limits.py and every verb agree ---------------------------------
README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")


def _readme_api_lines():
    """The README's first Python block, up to its to_dict() line."""
    block = README.split("```python\n", 1)[1].split("```", 1)[0]
    return block.splitlines()


def test_readme_api_example_holds():
    lines = _readme_api_lines()
    k = next(k for k, ln in enumerate(lines) if ln.startswith("design = "))
    ns = {}
    exec("\n".join(lines[:k + 1]), ns)  # the imports and `design = LADRCDesign(...)`
    design = ns["design"]
    assert lines[k + 1].startswith("design == paper_design(")
    assert eval(lines[k + 1].split("#")[0], ns) is True
    # the keys the README's to_dict() comment lists, in order (a comment may continue a line)
    i = next(k for k, ln in enumerate(lines) if ln.startswith("design.to_dict()"))
    comment = " ".join(ln.split("#", 1)[1] for ln in lines[i:i + 2] if "#" in ln)
    keys = re.findall(r"'(\w+)':", comment)
    assert keys == list(design.to_dict()), (keys, list(design.to_dict()))
    # the omitted-wc line: the value it quotes is the rule's
    wline = next(ln for ln in lines if ln.startswith("design.replace(wc=None).wc"))
    quoted = float(re.search(r"= (\d+\.\d+)", wline).group(1))
    assert design.replace(wc=None).wc == quoted != design.wc


def test_readme_quotes_the_limits():
    from adrc_design.limits import (FREQUENCY_RANGE, MAX_LOOKAHEAD, MAX_PREISACH_THRESHOLDS,
                                    MAX_TF_DEGREE)

    text = " ".join(README.split())
    assert f"order ≤ {MAX_ORDER}," in text
    assert f"degree ≤ {MAX_TF_DEGREE} " in text
    assert f"a preview of ≤ {MAX_LOOKAHEAD} samples, ≤ {MAX_PREISACH_THRESHOLDS} Preisach" in text
    lo, hi = FREQUENCY_RANGE
    assert f"{lo:g} … {hi:g} rad/s".replace("+", "") in text


@pytest.mark.parametrize("argv", [
    ["gains", "--order", str(MAX_ORDER + 1)],
    ["margins", "--order", str(MAX_ORDER + 1)],
    ["identify", "--frd", "x.csv", "--order", str(MAX_ORDER + 1)],
    ["design", "--plant-tf", "1", "1,0,0", "--phase-margin", "40", "--order", str(MAX_ORDER + 1)],
    ["export", "--lang", "c", "--h", "1e-8", "--order", str(MAX_ORDER + 1), "--out", "o"],
])
def test_every_verb_refuses_the_same_order(capsys, argv):
    from adrc_design.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "--order must be an int" in err and f"in [1, {MAX_ORDER}]" in err, err


def test_every_config_order_has_the_same_limit(tmp_path):
    from adrc_design.config import ConfigError, parse_config

    frd = tmp_path / "frd.csv"
    frd.write_text("omega_rad_s,re,im\n" + "".join(f"{w},{-1.0 / w**2},0\n" for w in range(1, 9)))
    for tables in ({"design": {"order": MAX_ORDER + 1}},
                   {"plant": {"kind": "frd", "file": str(frd), "order": MAX_ORDER + 1}}):
        with pytest.raises(ConfigError, match=rf"order must be .*in \[1, {MAX_ORDER}\]"):
            parse_config(tables)


@pytest.mark.parametrize("changes, limit, fragment", [
    # the user's value, not the limit it breaks: 'in [1e-15, 2] ... got 1e-15' was the bug
    ({"h": 0.99999 * MIN_WO_H / PAPER["wo"]}, "[1e-15, 2]", "got 9.9999e-16"),
    ({"h": 2.0004 / PAPER["wo"]}, "[1e-15, 2]", "got 2.0004"),
    ({"wc": PAPER["wo"] * 10.0002}, "[0.001, 10]", "got 10.0002"),
    ({"order": 10**40}, "[1, 7]", "got 100000000000... (41 digits)"),
])
def test_refusals_show_the_value_not_the_limit(changes, limit, fragment):
    with pytest.raises(InvalidParameterError) as exc:
        check_design_numbers(**{**PAPER, **changes}, names=CLI)
    assert limit in str(exc.value) and fragment in str(exc.value), str(exc.value)


def test_shown_digits():
    from adrc_design.limits import shown

    assert shown(1.0000001, 1.0) == "1.0000001" and shown(1.5, 1.0) == "1.5"
    assert shown(1.0, 1.0) == "1"  # the value is the limit: nothing to tell apart
    assert shown(-0.0, 0.0) == "-0"
    assert shown(2**70) == "1180591620717411303424"[:12] + "... (22 digits)"


@pytest.mark.parametrize("num, den, fragment", [
    ([1.0] * 22, [1.0] * 22, "DEN has 22 coefficients (degree 21)"),
    ([1.0], [1.0] * 22, "DEN has 22 coefficients"),
])
def test_tf_degree_is_bounded(num, den, fragment):
    from adrc_design.limits import check_tf_degree

    with pytest.raises(InvalidParameterError, match=re.escape(fragment)):
        check_tf_degree(len(num), len(den), "NUM", "DEN")
    check_tf_degree(21, 21, "NUM", "DEN")  # degree 20 is inside


@pytest.mark.parametrize("num, den, fragment", [
    ([1e300], [1e-300, 0, 0], "NUM: coefficient 1e+300 over the leading"),
    ([1.0], [1.0, 1e-300, 0.0], "DEN has a root at 1e-300 rad/s"),
    ([1e-20, 1.78e10], [1.0, 0.0, 0.0], "NUM has a root at 1.78e+30 rad/s"),
])
def test_tf_coefficients_the_analysis_cannot_normalize(num, den, fragment):
    from adrc_design.limits import check_tf_coefficients

    with pytest.raises(InvalidParameterError, match=re.escape(fragment)):
        check_tf_coefficients(num, den, "NUM", "DEN")
    check_tf_coefficients([1.78e10], [1.0, 2e3, 0.0], "NUM", "DEN")  # an integrator is fine
