"""``adrc-design gains``: JSON and table output, defaults, and one-line usage errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from adrc_design import LADRCDesign
from adrc_design.cli import main
from adrc_design.paper import paper_design


def run_json(capsys, *args):
    rc = main(["gains", "--json", *args])
    out = capsys.readouterr()
    assert rc == 0, out.err
    return json.loads(out.out)


def test_defaults_are_the_paper_tuning(capsys):
    g = run_json(capsys)
    wo = 4e7 / 3
    wc = 4e7 / 9  # paper section IV.A
    assert (g["order"], g["b0"], g["p_on"]) == (2, 1.78e10, "estimate")
    assert g["wo"] == pytest.approx(wo, rel=1e-15) and g["wc"] == pytest.approx(wc, rel=1e-15)
    # paper eqs. 11 and 15
    assert g["beta"] == pytest.approx([3 * wo, 3 * wo**2, wo**3], rel=1e-14)
    assert g["k"] == pytest.approx([wc**2, 2 * wc], rel=1e-14)
    assert "h" not in g and "beta_current" not in g
    assert LADRCDesign(**{k: g[k] for k in ("order", "b0", "wo", "wc", "p_on")}) == paper_design()


def test_discrete_keys_with_h(capsys):
    h = 10e-9
    g = run_json(capsys, "--h", str(h))
    b = math.exp(-g["wo"] * h)
    assert g["h"] == h
    # closed form of Miklosovic, Radke & Gao 2006 for n = 2 (wo h = 0.133: no cancellation problem here)
    ref = [1 - b**3, 1.5 / h * (1 - b) ** 2 * (1 + b), (1 - b) ** 3 / h**2]
    assert g["beta_current"] == pytest.approx(ref, rel=1e-12)
    assert g["observer_poles_z"] == pytest.approx([b] * 3, rel=1e-15)
    d = paper_design(h=h)
    assert g["beta_predictive"] == pytest.approx(d.beta_predictive.tolist(), rel=1e-15)
    assert len(g["controller_poles_z"]) == 2


def test_options_are_used(capsys):
    g = run_json(capsys, "--order", "3", "--wo", "200", "--wc", "50", "--b0", "-4", "--h", "1e-3",
                 "--p-on", "measured")
    assert (g["order"], g["wo"], g["wc"], g["b0"], g["p_on"], g["h"]) == (3, 200.0, 50.0, -4.0, "measured", 1e-3)
    assert g["beta"] == pytest.approx([4 * 200.0, 6 * 200.0**2, 4 * 200.0**3, 200.0**4])
    assert g["k"] == pytest.approx([50.0**3, 3 * 50.0**2, 3 * 50.0])
    assert len(g["beta_current"]) == len(g["beta_predictive"]) == len(g["observer_poles_z"]) == 4
    # wc defaults to wo/3 (the paper's heuristic) when only wo is given
    assert run_json(capsys, "--wo", "300")["wc"] == pytest.approx(100.0, rel=1e-15)


def test_table_without_json(capsys):
    assert main(["gains", "--h", "1e-8"]) == 0
    out = capsys.readouterr().out
    assert "beta_current_i" in out and "k_i (control)" in out
    assert "4e+07" in out  # beta_1 = 3 wo
    assert "0.875173319" in out  # exp(-wo h)
    with pytest.raises(json.JSONDecodeError):
        json.loads(out)


@pytest.mark.parametrize(
    "args,name",
    [
        (["--wo", "0"], "wo"),
        (["--wo", "-5"], "wo"),
        (["--wo", "nan"], "wo"),
        (["--wc", "0"], "wc"),
        (["--wc", "nan"], "wc"),
        (["--b0", "0"], "b0"),
        (["--b0", "inf"], "b0"),
        (["--order", "0"], "order"),
        (["--order", "1.5"], "--order"),
        (["--h", "0"], "h"),
        (["--h=-1e-8"], "h"),  # "=": argparse reads a bare -1e-8 as an option
        (["--h", "nan"], "h"),
        (["--p-on", "z1"], "--p-on"),
    ],
)
def test_bad_input_exits_2_with_one_line(capsys, args, name):
    try:
        rc = main(["gains", *args])
    except SystemExit as exc:  # argparse type/choice errors
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert name in lines[0]
    assert ("must be" in lines[0]) or ("invalid" in lines[0])


def test_installed_console_script():
    exe = Path(sys.executable).parent / "adrc-design"
    if not exe.exists():
        pytest.skip("console script not installed next to this interpreter")
    res = subprocess.run([str(exe), "gains", "--json", "--h", "1e-8"], capture_output=True, text=True,
                         timeout=120, check=False)
    assert res.returncode == 0, res.stderr
    g = json.loads(res.stdout)
    assert g["beta_current"] == pytest.approx(paper_design(h=1e-8).beta_current.tolist(), rel=1e-15)
    bad = subprocess.run([str(exe), "gains", "--wo", "-1"], capture_output=True, text=True, timeout=120,
                         check=False)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "wo" in bad.stderr


def test_negative_numbers_in_scientific_notation_are_values(capsys):
    # argparse alone reads "-1.78e10" as an option flag; the dispatcher's parser takes it
    assert main(["gains", "--b0", "-1.78e10", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["b0"] == -1.78e10
    assert main(["gains", "--wo", "-1e7"]) == 2
    err = capsys.readouterr().err
    assert "wo" in err and "> 0" in err and len(err.strip().splitlines()) == 1


def test_discrete_controller_tuning(capsys):
    """--controller-tuning discrete: every controller pole within 1e-9 of exp(-wc h), the gains
    of the closed form Kp = (1 - gamma)^2 / h^2, Kd = (1 - gamma)(3 + gamma) / (2 h)."""
    h = 1e-8
    g = run_json(capsys, "--h", str(h), "--controller-tuning", "discrete")
    assert g["controller_tuning"] == "discrete"
    gamma = math.exp(-g["wc"] * h)
    assert g["controller_pole_z_target"] == pytest.approx(gamma, rel=1e-15)
    poles = [complex(*p) if isinstance(p, list) else complex(p) for p in g["controller_poles_z"]]
    assert len(poles) == 2 and max(abs(p - gamma) for p in poles) < 1e-9
    assert g["k"] == pytest.approx([(1 - gamma) ** 2 / h**2, (1 - gamma) * (3 + gamma) / (2 * h)],
                                   rel=1e-12)
    assert g["feedforward_gains"] == pytest.approx(g["k"] + [1.0], rel=1e-15)
    # the continuous gains' poles are not at gamma (split by ~0.71 (wc h)^1.5 = 6.6e-3)
    c = run_json(capsys, "--h", str(h))
    assert c["controller_tuning"] == "continuous"
    assert max(abs(p - gamma) for p in c["controller_poles_z"]) > 1e-3
    rc = main(["gains", "--controller-tuning", "discrete"])
    err = capsys.readouterr().err
    assert rc == 2 and "--controller-tuning discrete needs --h" in err and err.count("\n") == 1
