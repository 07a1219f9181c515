"""Every verb against hostile input: extreme, non-finite, wrong-type and out-of-range values.

Hypothesis draws a verb, one or two of its options and hostile values for them (and TOML files with
hostile values for the config keys). Each run must end in exit 0 (a result), 1 (a stated failure,
e.g. divergence), 2 (invalid input, one line on stderr) or 130, never with a traceback, and a
refusal (2) must come within 2 s, before any work. The verbs run in-process; stdout and stderr are
captured.
"""

from __future__ import annotations

import contextlib
import io
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from adrc_design.cli import main

HOSTILE = ["nan", "-nan", "inf", "-inf", "0", "-1", "-0.0", "1e300", "-1e300", "1e-300", "1e400",
           "abc", "", "1,2", "9" * 30, "0x10", "True"]

#: verb -> options taking a value (the fast verbs; report and tune are fuzzed through TOML)
OPTIONS = {
    "gains": ["--order", "--b0", "--wo", "--wc", "--h"],
    "margins": ["--order", "--b0", "--wo", "--wc", "--h", "--extra-delay", "--b",
                "--tracking-frequency", "--unstable-plant-poles", "--plant-integrators"],
    "export": ["--order", "--b0", "--wo", "--wc", "--h", "--u-min", "--u-max", "--word-bits",
               "--prefix"],
    "wordlength": ["--tolerance-poles", "--tolerance-errors", "--headroom-bits",
                   "--word-bits-min", "--word-bits-max", "--duration"],
    "simulate": ["--wo", "--wc", "--b0", "--hysteresis-scale", "--b-mismatch", "--seed"],
    "identify": ["--order", "--window", "--delay"],
    "design": ["--phase-margin", "--ms", "--crossover", "--noise-gain", "--k", "--wo", "--wc",
               "--h", "--b0", "--order", "--extra-delay"],
    "population": ["--n", "--seed", "--duration", "--chunk", "--dask", "--dask-timeout"],
}
#: fixed arguments a verb needs to reach its options' checks
STAGE = Path(__file__).resolve().parents[1] / "examples" / "your-stage"
BASE = {"export": ["--lang", "c", "--h", "1e-8"],
        "wordlength": ["--duration", "2e-5", "--word-bits-min", "30", "--word-bits-max", "31"],
        "identify": ["--frd", str(STAGE / "frd.csv")],
        "design": ["--plant-tf", "1.78e10", "1,0,0", "--wc", "4e6"],
        "population": ["--n", "2", "--duration", "2e-5", "--quiet"]}

CONFIG_KEYS = {
    "design": ["order", "b0", "wo", "wc", "h"],
    "scenario": ["duration", "amplitude", "frequency", "noise_amplitude", "seed"],
    "analysis": ["extra_delay"],
    "tune": ["grid", "starts", "max_iter", "seed"],
}
TOML_HOSTILE = ["nan", "inf", "-inf", "0", "-1", "1e300", "-1e300", "1e-300", '"abc"', "true",
                "[1, 2]", "1000000000"]


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own exit (usage errors, --help)
            code = exc.code
    return code, err.getvalue(), time.perf_counter() - t0


def _check(argv, code, err, seconds):
    where = f"adrc-design {' '.join(argv)!s}"
    assert "Traceback" not in err, where + "\n" + err
    assert code in (0, 1, 2, 130), f"{where}: exit {code}\n{err}"
    if code == 2:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1, f"{where}: {lines}"
        assert seconds < 2.0, f"{where}: refused after {seconds:.1f} s"


@st.composite
def command(draw):
    verb = draw(st.sampled_from(sorted(OPTIONS)))
    opts = draw(st.lists(st.sampled_from(OPTIONS[verb]), min_size=1, max_size=2, unique=True))
    argv = [verb, *BASE.get(verb, [])]
    for o in opts:
        argv += [f"{o}={draw(st.sampled_from(HOSTILE))}"]
    if verb in ("gains", "margins", "export", "wordlength", "identify", "design", "population"):
        argv.append("--json")
    if verb == "simulate":
        argv.append("--quiet")
    return argv


@pytest.mark.slow
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(argv=command())
def test_verbs_answer_hostile_options(argv, tmp_path_factory):
    if argv[0] == "export":
        argv = [*argv, "--out", str(tmp_path_factory.mktemp("exp"))]
    code, err, seconds = _run(argv)
    _check(argv, code, err, seconds)


@st.composite
def config(draw):
    table = draw(st.sampled_from(sorted(CONFIG_KEYS)))
    key = draw(st.sampled_from(CONFIG_KEYS[table]))
    return table, key, draw(st.sampled_from(TOML_HOSTILE))


@pytest.mark.slow
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(entry=config())
def test_config_keys_answer_hostile_values(entry, tmp_path_factory):
    """A hostile value in any config key is refused by report (exit 2, one line naming the key)
    before any section runs, or accepted and then reported on."""
    table, key, value = entry
    d = tmp_path_factory.mktemp("cfg")
    cfg = d / "case.toml"
    # a short scenario without the robustness study keeps the accepted cases quick
    tables = {"scenario": {"duration": "2e-05", "robustness": "false"}}
    tables.setdefault(table, {})[key] = value
    cfg.write_text("".join(f"[{t}]\n" + "".join(f"{k} = {v}\n" for k, v in kv.items())
                           for t, kv in tables.items()))
    argv = ["report", "--quiet", "--config", str(cfg), "--out", str(d / "out")]
    code, err, seconds = _run(argv)
    _check(argv, code, err, seconds)
    if code == 2:
        assert f"{table}.{key}" in err or f"[{table}]" in err, err
