"""Reliability of the command line: output folders, Ctrl-C, version, option parsing.

Each test drives ``adrc_design.cli.main`` (or the installed console script in a subprocess for
signals) with an input a new user could type and checks the one answer the README promises:
exit 0 with a result, 1 with a stated failure, 2 with one line naming the option, 130 on Ctrl-C.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from adrc_design.cli import main
from adrc_design.errors import InvalidParameterError
from adrc_design.outputs import MARKER, atomic_dir, check_output_dir


def _one_line_error(capsys, option):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and option in err[0], err
    return err[0]


@pytest.mark.parametrize("out", ["/proc/adrc-x", "FILE/sub", "FILE", ""])
def test_report_out_is_checked_before_any_work(out, tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    out = out.replace("FILE", str(f))
    t0 = time.perf_counter()
    assert main(["report", "--quiet", "--out", out]) == 2
    assert time.perf_counter() - t0 < 2.0  # refused before the report's first section
    _one_line_error(capsys, "--out")


def test_atomic_dir_replaces_whole_and_keeps_the_old_on_error(tmp_path):
    target = tmp_path / "rep"
    with atomic_dir(target, verb="report") as tmp:
        (tmp / "stale.png").write_text("old figure")
    with pytest.raises(RuntimeError):
        with atomic_dir(target, verb="report") as tmp:
            (tmp / "index.html").write_text("half")
            raise RuntimeError("interrupted")
    assert sorted(p.name for p in target.iterdir()) == [MARKER, "stale.png"]
    with atomic_dir(target, verb="report") as tmp:
        (tmp / "index.html").write_text("new")
    assert sorted(p.name for p in target.iterdir()) == [MARKER, "index.html"]
    # no temporary folder is left beside it
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_check_output_dir_names_the_option(tmp_path):
    with pytest.raises(InvalidParameterError, match=r"^\[tune\] out "):
        check_output_dir(tmp_path / "f" / "x" if (tmp_path / "f").write_text("") is None else "",
                         "[tune] out", verb="tune")
    with pytest.raises(TypeError, match="--out must be a folder path"):
        check_output_dir(3, "--out", verb="tune")
    assert check_output_dir(tmp_path / "new" / "deeper", verb="tune") == \
        (tmp_path / "new" / "deeper").resolve()
    assert not (tmp_path / "new").exists()  # checking creates nothing


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("adrc-design ") and out.strip() != "adrc-design"


@pytest.mark.parametrize("value", ["-inf", "-Infinity", "-nan", "-1e300"])
def test_negative_specials_reach_the_range_check(value, capsys):
    assert main(["gains", "--wo", value]) == 2
    line = _one_line_error(capsys, "wo")
    assert "expected one argument" not in line


def _console():
    exe = Path(sys.executable).with_name("adrc-design")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "adrc_design.cli"]


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.3, 1.5, 3.0])
def test_ctrl_c_always_exits_130(delay, tmp_path):
    """SIGINT at different moments of a simulation (imports, numba cache load, the run) ends the
    process with 130 and no traceback; nothing is written to the --out folder."""
    out = tmp_path / "sim"
    proc = subprocess.Popen(_console() + ["simulate", "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "MPLBACKEND": "Agg"})
    time.sleep(delay)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:  # finished before the signal: nothing to check at this delay
        pytest.skip("the run ended before the signal")
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())
