"""Every verb against hostile input: extreme, non-finite, wrong-type and out-of-range values,
files of odd kinds and sizes, huge integers, deep nesting and a stdout that fails.

Hypothesis draws a verb, one or two of its options and hostile values for them (and TOML files
with hostile values for the config keys); the other classes are fixed lists. Each run must end
in exit 0 (a result), 1 (a stated failure, e.g. divergence), 2 (invalid input, one line on
stderr) or 130, never with a traceback, and a refusal (2) must come within 2 s, before any work.
The verbs run in-process, stdout and stderr captured; a refusal is timed on a second call, once
the first has imported what the verb needs, so the bound measures the refusal and not the
imports (which a loaded machine can stretch past any bound).
"""

from __future__ import annotations

import contextlib
import io
import os
import time
import warnings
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
                "[1, 2]", "1000000000", "1e400", "1e-400", "9" * 400]

#: a refusal's bound (s), timed once the verb's imports are done
REFUSAL_SECONDS = 2.0


def _run(argv):
    """``(code, stderr, seconds)``; the warnings the run raised are appended to stderr as
    the command line would print them (``file:line: Category: message``)."""
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught, contextlib.redirect_stdout(out), \
            contextlib.redirect_stderr(err):
        warnings.simplefilter("default")
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own exit (usage errors, --help)
            code = exc.code
    seconds = time.perf_counter() - t0
    shown = "".join(f"{w.filename}:{w.lineno}: {w.category.__name__}: {w.message}\n"
                    for w in caught)
    return code, shown + err.getvalue(), seconds


def _answer(argv):
    """``(code, stderr, seconds)``; a refusal's seconds are those of a second, warm call."""
    code, err, seconds = _run(argv)
    if code == 2:
        code2, err2, seconds = _run(argv)
        assert (code2, err2) == (code, err), f"{argv}: a second call answered otherwise"
    return code, err, seconds


def _check(argv, code, err, seconds):
    where = f"adrc-design {' '.join(argv)!s}"
    assert "Traceback" not in err, where + "\n" + err
    assert code in (0, 1, 2, 130), f"{where}: exit {code}\n{err}"
    if code in (1, 2):  # one line, and no warning before it
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1, f"{where}: {lines}"
    if code == 2:
        assert seconds < REFUSAL_SECONDS, f"{where}: refused after {seconds:.1f} s"


def _refused(argv, *names):
    """Exit 2, one line naming every one of ``names``, within the bound; the line."""
    code, err, seconds = _answer(argv)
    _check(argv, code, err, seconds)
    assert code == 2, f"{argv}: exit {code}\n{err}"
    for name in names:
        assert name in err, (name, err)
    return err.strip()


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


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(argv=command())
def test_verbs_answer_hostile_options(argv, tmp_path_factory):
    if argv[0] == "export":
        argv = [*argv, "--out", str(tmp_path_factory.mktemp("exp"))]
    _check(argv, *_answer(argv))


@st.composite
def config(draw):
    table = draw(st.sampled_from(sorted(CONFIG_KEYS)))
    key = draw(st.sampled_from(CONFIG_KEYS[table]))
    return table, key, draw(st.sampled_from(TOML_HOSTILE))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(entry=config())
def test_config_keys_answer_hostile_values(entry, tmp_path_factory):
    """A hostile value in any config key is refused (a ConfigError naming the key, and from
    report exit 2 in one line, before any section runs), or accepted into a case that builds
    (its design, plant, scenario and specs: what every section starts from)."""
    from adrc_design.config import ConfigError, load_config

    table, key, value = entry
    d = tmp_path_factory.mktemp("cfg")
    cfg = d / "case.toml"
    tables = {"scenario": {"duration": "2e-05", "robustness": "false"}}
    tables.setdefault(table, {})[key] = value
    cfg.write_text("".join(f"[{t}]\n" + "".join(f"{k} = {v}\n" for k, v in kv.items())
                           for t, kv in tables.items()))
    try:
        case = load_config(cfg).case
    except ConfigError as exc:
        assert f"{table}.{key}" in str(exc) or f"[{table}]" in str(exc), str(exc)
        argv = ["report", "--quiet", "--config", str(cfg), "--out", str(d / "out")]
        line = _refused(argv)
        assert f"{table}.{key}" in line or f"[{table}]" in line, line
        assert not (d / "out").exists()
    else:
        case.scenario.n_steps  # noqa: B018 - the sampled scenario exists


# --- files of odd kinds and sizes --------------------------------------------------------------
#: every option that reads a file: (argv with FILE in the file's place)
FILE_OPTIONS = [
    ["margins", "--plant-frd", "FILE"],
    ["design", "--plant-frd", "FILE", "--phase-margin", "40"],
    ["design", "--config", "FILE", "--phase-margin", "40"],
    ["identify", "--frd", "FILE"],
    ["identify", "--step", "FILE"],
    ["identify", "--forc", "FILE"],
    ["report", "--config", "FILE", "--quiet", "--out", "OUT"],
    ["tune", "--config", "FILE"],
    ["population", "--config", "FILE", "--n", "2", "--quiet"],
    ["simulate", "--config", "FILE", "--quiet"],
]


@pytest.fixture(scope="module")
def odd_files(tmp_path_factory):
    """kind -> (path, words of the refusal): a FIFO, a device, a folder and a file larger than
    any input may be (sparse: it takes no disk)."""
    d = tmp_path_factory.mktemp("odd")
    fifo = d / "fifo"
    os.mkfifo(fifo)
    huge = d / "huge.csv"
    with open(huge, "wb") as f:
        f.truncate(65 * 2**20)
    return {"fifo": (fifo, "is a FIFO"), "device": (Path("/dev/zero"), "is a character device"),
            "folder": (d, "is a directory"), "huge": (huge, "more than the")}


@pytest.fixture
def watchdog():
    """Fail (instead of hanging on a FIFO or reading /dev/zero on) after a few seconds."""
    import signal

    def expired(signum, frame):
        raise TimeoutError("the verb did not answer within 5 s")

    old = signal.signal(signal.SIGALRM, expired)
    signal.setitimer(signal.ITIMER_REAL, 5.0)
    yield
    signal.setitimer(signal.ITIMER_REAL, 0.0)
    signal.signal(signal.SIGALRM, old)


@pytest.mark.parametrize("kind", ["fifo", "device", "folder", "huge"])
@pytest.mark.parametrize("argv", FILE_OPTIONS, ids=lambda a: f"{a[0]}{a[1]}")
def test_files_of_odd_kinds_refused_at_once(argv, kind, odd_files, tmp_path, watchdog):
    """A FIFO would block, /dev/zero would fill the memory, a folder is not data, a file over
    the size limit is not read: each refused at once, naming the option and what the file is."""
    path, words = odd_files[kind]
    argv = [str(path) if a == "FILE" else str(tmp_path / "o") if a == "OUT" else a for a in argv]
    line = _refused(argv, f"{argv[argv.index(str(path)) - 1]} {path}", words)
    assert "regular file" in line or "more than the" in line


@pytest.mark.parametrize("toml, key", [
    ('[plant]\nkind = "frd"\nfile = "{f}"\n', "plant.file"),
    ('[scenario]\nkind = "file"\nfile = "{f}"\n', "scenario.file"),
    ('[plant.hysteresis]\nforc_file = "{f}"\n', "plant.hysteresis.forc_file"),
])
@pytest.mark.parametrize("kind", ["fifo", "device", "folder"])
def test_files_a_case_names_refused_at_once(toml, key, kind, odd_files, tmp_path, watchdog):
    path, words = odd_files[kind]
    cfg = tmp_path / "case.toml"
    cfg.write_text(toml.format(f=path))
    _refused(["report", "--quiet", "--config", str(cfg), "--out", str(tmp_path / "o")], key,
             words, "not a regular file")


def test_row_limits_checked_before_parsing(tmp_path, monkeypatch):
    """More rows than a kind of file may have: refused from the count, naming the option, the
    limit and the line where it was passed; cells beyond the limit are never parsed."""
    import adrc_design.measured as measured
    from analysis.reliability import MAX_FRD_POINTS

    frd = tmp_path / "frd.csv"
    # the row past the limit is garbage: it is counted, not parsed
    frd.write_text("omega_rad_s,re,im\n" + "".join(f"{i + 1},1,1\n" for i in range(MAX_FRD_POINTS))
                   + "x,y,z\n")
    line = _refused(["margins", "--plant-frd", str(frd)], "--plant-frd", f"{MAX_FRD_POINTS:,}")
    assert f"line {MAX_FRD_POINTS + 2}" in line
    monkeypatch.setattr(measured, "MAX_STEP_POINTS", 20)
    step = tmp_path / "step.csv"
    step.write_text("t,u,y\n" + "".join(f"{i},1,{i * i}\n" for i in range(21)))
    _refused(["identify", "--step", str(step)], "--step", "more than 20 data rows")
    forc = tmp_path / "forc.csv"  # 3 curves, but 501 distinct betas: a grid beyond the limit
    forc.write_text("alpha,beta,y\n" + "".join(f"1,{-1 + k / 250},0\n" for k in range(501)))
    _refused(["identify", "--forc", str(forc)], "--forc", "at most 400 thresholds")


def test_csv_cells_are_plain_numbers(tmp_path):
    frd = tmp_path / "u.csv"
    frd.write_text("freq_hz,re,im\n1,1_000,0\n2,1,1\n3,1,1\n4,1,1\n")
    _refused(["identify", "--frd", str(frd)], "--frd", "line 2, column 're'", "'1_000'")


# --- huge integers and deep nesting --------------------------------------------------------------
BIG = "9" * 400


@pytest.mark.parametrize("table, key", [
    ("design", "b0"), ("design", "order"), ("population", "n"), ("analysis", "extra_delay"),
    ("scenario", "seed"), ("plant.hysteresis", "n"), ("tune", "grid"),
])
def test_toml_integers_beyond_64_bits(tmp_path, table, key):
    cfg = tmp_path / "case.toml"
    cfg.write_text(f"[{table}]\n{key} = {BIG}\n")
    _refused(["report", "--quiet", "--config", str(cfg), "--out", str(tmp_path / "o")],
             f"{table}.{key} = 999999999999... (400 digits)", "64-bit")


@pytest.mark.parametrize("text, where", [
    ("[design]\nwo = " + "[" * 5000 + "]" * 5000 + "\n", "nested deeper than 16"),
    ("[scenario]\nx = " + "{a = " * 5000 + "1" + "}" * 5000 + "\n", "nested deeper than 16"),
    ("[" + ".".join(["a"] * 5000) + "]\nx = 1\n", "nested deeper than 16"),
    ("[design]\nwo = 1e400\n", "design.wo = 1e400 overflows a double"),
    ("[scenario]\nduration = 1e-400\n", "scenario.duration = 1e-400 underflows"),
])
def test_deep_nesting_and_unrepresentable_numbers(tmp_path, text, where):
    cfg = tmp_path / "case.toml"
    cfg.write_text(text)
    _refused(["report", "--quiet", "--config", str(cfg), "--out", str(tmp_path / "o")], where)


@pytest.mark.parametrize("argv, name", [
    (["simulate", "--feedforward", "preview", "--lookahead", "1" + "0" * 30, "--quiet"],
     "--lookahead"),
    (["margins", "--unstable-plant-poles", "1" + "0" * 30, "--plant-frd", str(STAGE / "frd.csv")],
     "--unstable-plant-poles"),
    (["margins", "--plant-integrators", "1" + "0" * 30, "--plant-frd", str(STAGE / "frd.csv")],
     "--plant-integrators"),
    (["margins", "--extra-delay", "1" + "0" * 30, "--h", "1e-8"], "--extra-delay"),
    (["gains", "--order", "1" + "0" * 30], "--order"),
    (["identify", "--frd", str(STAGE / "frd.csv"), "--order", "1" + "0" * 30], "--order"),
    (["design", "--plant-tf", "1.78e10", "1,0,0", "--phase-margin", "40", "--scan-points",
      "1" + "0" * 30], "--scan-points"),
    (["margins", "--plant-tf", "1", ",".join(["1"] * 201)], "--plant-tf DEN"),
    (["margins", "--plant-tf", "1e300", "1e-300,0,0"], "--plant-tf NUM"),
])
def test_huge_counts_and_sizes_in_options(argv, name):
    _refused(argv, name, "got" if "--plant-tf" not in argv else name)


# --- a stdout that fails ----------------------------------------------------------------------
@pytest.mark.parametrize("argv", [["gains"], ["gains", "--json"], ["margins"],
                                  ["identify", "--frd", str(STAGE / "frd.csv")]])
def test_a_stdout_that_fails_ends_in_one_line(argv):
    """Writing the result to a full disk (/dev/full) is a stated failure: exit 1, one line."""
    err = io.StringIO()
    with open("/dev/full", "w") as full, contextlib.redirect_stdout(full), \
            contextlib.redirect_stderr(err):
        code = main(argv)
    lines = [ln for ln in err.getvalue().splitlines() if ln.strip()]
    assert code == 1 and len(lines) == 1, lines
    assert "cannot write the output to stdout (No space left on device)" in lines[0]
