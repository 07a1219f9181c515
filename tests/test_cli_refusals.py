"""Inputs a new user tried that once ended in a traceback, a hang, a wrong message or a lost
result: each now gets exit 2 and one line naming what the user wrote, quickly, before any work.
(The design ranges are tested in test_limits.py, the output folders and Ctrl-C in
test_cli_reliability.py, the analysis verdicts in test_analysis_reliability.py.)"""

from __future__ import annotations

import json
import time

import pytest

from adrc_design.cli import main


def _refused(capsys, argv, *fragments, seconds=2.0):
    """exit 2 with one line holding ``fragments``; the refusal itself (timed on a second call,
    once the first has imported what the verb needs) within ``seconds``."""
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2, (argv, err)
    assert len(err) == 1, err
    for f in fragments:
        assert f in err[0], (f, err[0])
    t0 = time.perf_counter()
    assert main(argv) == 2
    elapsed = time.perf_counter() - t0
    assert capsys.readouterr().err.strip().splitlines() == err
    assert elapsed < seconds, f"{argv}: {elapsed:.1f} s"
    return err[0]


@pytest.mark.parametrize("argv, fragments", [
    (["gains", "--wo", "1e300"], ["--wo = 1e+300"]),
    (["gains", "--wc", "1e300"], ["--wc / --wo must be in"]),
    (["gains", "--h", "1e-300"], ["--wo * --h"]),
    (["gains", "--h", "1e300"], ["--wo * --h"]),
    (["gains", "--wo", "1e-300"], ["--wo = 1e-300"]),
    (["gains", "--b0", "1e300"], ["--b0 = 1e+300"]),
    (["gains", "--h", "1"], ["--wo * --h"]),
    (["gains", "--order", "60"], ["order must be an int in [1, 7]"]),
    (["gains", "--order", "8", "--h", "1e-8"], ["order must be an int in [1, 7]"]),
    (["margins", "--order", "30"], ["order must be an int in [1, 7]"]),
    (["margins", "--b", "1e300"], ["--b must be within 1e-6 ... 1e6 times b0"]),
    (["margins", "--extra-delay", "1000", "--h", "1e-8"], ["--extra-delay must be an integer in [0, 256]"]),
    (["margins", "--extra-delay", "255", "--h", "1e-8"], ["--extra-delay must be an int in [0, 251]"]),
    (["simulate", "--wo", "1e300"], ["--wo = 1e+300"]),
    (["simulate", "--b-mismatch", "1e300"], ["--b-mismatch must be in (-1, 99]"]),
    (["gains", "--wo", "-inf"], ["wo must be a finite float > 0"]),
])
def test_options_refused_with_their_names(capsys, argv, fragments):
    _refused(capsys, argv, *fragments)


@pytest.mark.parametrize("toml, fragments", [
    ("[design]\nwo = 1e300\n", ["[design]", "wo = 1e+300"]),
    ("[design]\nh = 1.0\n", ["[design]", "wo * h must be in"]),
    ("[design]\nh = 1e-6\n", ["[design]", "wo * h must be in"]),
    ("[design]\norder = 50\n", ["[design]", "order must be an int in [1, 7]"]),
    ("[tune]\ngrid = 1000000\n", ["tune.grid must be 0 (no grid check) or in [2, 33]"]),
    ("[tune]\nmax_iter = 100000000\n", ["tune.max_iter must be <="]),
])
def test_config_values_refused_with_their_keys(capsys, tmp_path, toml, fragments):
    cfg = tmp_path / "case.toml"
    cfg.write_text(toml)
    _refused(capsys, ["report", "--quiet", "--config", str(cfg), "--out", str(tmp_path / "o")],
             *fragments)
    assert not (tmp_path / "o").exists()


def test_a_zero_weight_beside_positive_defaults_is_accepted(tmp_path):
    """[tune.weights] tracking = 0 with the other weights at their positive defaults is a valid
    cost (it was refused as 'at least one weight must be > 0')."""
    from adrc_design.config import parse_config

    cfg = parse_config({"tune": {"weights": {"tracking": 0.0}}})
    assert cfg.table("tune").weights == {"tracking": 0.0}


def test_gains_notes_fast_sampling_like_margins(capsys):
    assert main(["gains", "--wo", "1.5e8", "--h", "1e-8", "--json"]) == 0
    notes = json.loads(capsys.readouterr().out)["notes"]
    assert any("wo*h = 1.5 > 1" in n for n in notes)
    assert main(["gains", "--h", "1e-8", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["notes"] == []


def test_ctrl_c_in_a_callback_and_the_error_it_leaves_end_in_one_line(capsys, monkeypatch):
    """A KeyboardInterrupt raised inside a weakref callback (where matplotlib's figure saving
    met a Ctrl-C) is not printed as 'Exception ignored ... Traceback'; the error the library
    raises after swallowing it ('Invalid bounding box') is not reported as invalid input: the
    run ends with 130 and the one line 'interrupted'."""
    import sys
    import weakref

    import adrc_design.cli.gains as gains

    class Thing:
        pass

    def run(args):
        def callback(_):
            raise KeyboardInterrupt  # as the SIGINT handler does inside the callback

        t = Thing()
        ref = weakref.ref(t, callback)  # noqa: F841 - the callback runs when t dies
        del t
        raise ValueError("Invalid bounding box")

    monkeypatch.setattr(gains, "run", run)
    hook = sys.unraisablehook
    assert main(["gains"]) == 130
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["adrc-design gains: interrupted"], err
    # the hook that dropped it stays for the process's shutdown; other unraisables still print
    assert sys.unraisablehook is not hook
    monkeypatch.setattr(sys, "unraisablehook", hook)


@pytest.mark.parametrize("argv, option", [
    (["gains", "--h", "0"], "--h"),
    (["gains", "--wo=-1"], "--wo"),
    (["margins", "--b0", "0"], "--b0"),
])
def test_a_library_refusal_names_the_option_typed(capsys, argv, option):
    """The design's own message names its parameter (``h must be ...``); the command line puts
    the option the user typed in front of it."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"adrc-design {argv[0]}: error: {option}: {option.lstrip('-')} must")


def test_a_parameter_the_user_did_not_type_gets_no_option():
    """A message about ``wc`` when only ``--wo`` was given (ω_c derived from it) is left as the
    library wrote it: the option would blame a value the user never wrote."""
    from types import SimpleNamespace

    from adrc_design.cli import _with_option

    args = SimpleNamespace(_named_options={"wc": "--wc", "wo": "--wo"})
    assert _with_option("wc must be < wo", args, ["gains", "--wo", "1"]) == "wc must be < wo"
    assert _with_option("wo must be > 0", args, ["gains", "--wo", "1"]) == "--wo: wo must be > 0"
    # a longer option sharing the prefix is not the option
    assert _with_option("wo must be > 0", args, ["gains", "--wo-scale", "1"]) == "wo must be > 0"


def test_an_unknown_option_is_refused_by_its_verb(capsys):
    """argparse reports leftovers from the top-level parser ("adrc-design: error: ..."); the
    user reads which verb refused it and where its options are listed."""
    assert main(["wordlength", "--u-min", "-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["adrc-design wordlength: error: unrecognized arguments: --u-min -1 "
                   "(adrc-design wordlength --help lists its options)"]
