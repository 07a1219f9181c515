"""Population studies: sampling, truncation, statistics, the engine's invariance, files, CLI errors.

Short scenarios (30 us, 3,000 samples) keep every test here fast; the Dask engines are in
tests/test_population_dask.py (slow).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from adrc_design.cli import main
from adrc_design.config import parse_config
from adrc_design.paper import paper_case, paper_design
from adrc_design.studies.population import (
    COLUMNS,
    Distribution,
    PopulationResult,
    PopulationSpec,
    memory_estimate,
    parse_engine,
    population_case,
    run_population,
    sample_stage,
)
from adrc_design.studies.population.engine import (
    DaskEngine,
    LocalEngine,
    check_output,
    read_parts,
)
from adrc_design.studies.population.spec import stage_seed_sequence
from adrc_design.studies.population.study import wilson_interval
from sim.closed_loop import simulate
from sim.controllers import DiscreteLADRC
from sim.metrics import compute_metrics
from sim.models import PiezoModel

DURATION = 30e-6
#: the paper's case every population here varies
CASE = paper_case()


def _with_actuator(actuator, hysteresis=CASE.model.hysteresis):
    """The paper's case on another actuator (and hysteresis)."""
    return CASE.replace(model=CASE.model.replace(actuator=actuator, hysteresis=hysteresis))


def _equal_tables(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k, col in a.items():
        x, y = np.asarray(col), np.asarray(b[k])
        if x.dtype == object:
            assert list(x) == list(y), k
        else:
            assert np.array_equal(x, y, equal_nan=True), k


@pytest.fixture(scope="module")
def shared_case():
    """Stages that share one actuator (resonance and harmonic fixed): chunking changes the
    batches the rows are simulated in, which must not change the rows."""
    spec = PopulationSpec(n=6, seed=3, duration=DURATION, designs=("ladrc", "pi"),
                          parameters={"wn_scale": 1.0, "harmonic_scale": 1.0,
                                      "harmonic_damping_scale": 1.0})
    return population_case(CASE, spec=spec)


@pytest.fixture(scope="module")
def varied_case():
    spec = PopulationSpec(n=6, seed=11, duration=DURATION, designs=("ladrc",))
    return population_case(CASE, spec=spec)


# ----------------------------------------------------------------------------- sampling
def test_stage_seed_is_the_spawned_child():
    root = np.random.SeedSequence(42)
    children = root.spawn(50)
    for i in (0, 7, 49):
        a = stage_seed_sequence(42, i).generate_state(8)
        assert np.array_equal(a, children[i].generate_state(8))


def test_stage_depends_on_seed_and_index_only():
    small, big = PopulationSpec(n=5, seed=9), PopulationSpec(n=5000, seed=9)
    assert sample_stage(small, 3) == sample_stage(big, 3)
    assert sample_stage(small, 3) != sample_stage(small, 4)
    assert sample_stage(small, 3) != sample_stage(PopulationSpec(n=5, seed=10), 3)
    s = sample_stage(small, 2)
    for name, d in small.parameters.items():
        lo, hi = d.support()
        assert lo <= getattr(s, name) <= hi
    # a fixed noise seed is every stage's; per-stage seeds differ
    fixed = PopulationSpec(n=3, noise_seed=17)
    assert {sample_stage(fixed, i).noise_seed for i in range(3)} == {17}
    assert len({sample_stage(small, i).noise_seed for i in range(5)}) == 5


def test_truncation_resamples_instead_of_clamping():
    """Mean of N(0, 1) truncated to [0.5, 1.5]: mu + sigma (phi(a) - phi(b)) / (Phi(b) - Phi(a))
    (closed form of the truncated normal); clamping would put mass on the bounds instead."""
    d = Distribution.normal(0.0, 1.0, low=0.5, high=1.5)
    rng = np.random.default_rng(0)
    x = np.array([d.sample(rng) for _ in range(4000)])
    assert x.min() >= 0.5 and x.max() <= 1.5
    assert np.count_nonzero((x == 0.5) | (x == 1.5)) == 0
    phi = lambda z: math.exp(-z * z / 2) / math.sqrt(2 * math.pi)
    Phi = lambda z: 0.5 * math.erfc(-z / math.sqrt(2))
    mean = (phi(0.5) - phi(1.5)) / (Phi(1.5) - Phi(0.5))
    assert abs(x.mean() - mean) < 4 * x.std() / math.sqrt(x.size)
    assert d.mass() == pytest.approx(Phi(1.5) - Phi(0.5), rel=1e-12)


def test_lognormal_median_and_bounds():
    d = Distribution.lognormal(2.0, 0.3, high=3.0)
    rng = np.random.default_rng(1)
    x = np.array([d.sample(rng) for _ in range(3000)])
    assert x.max() <= 3.0 and x.min() > 0
    # P(X <= 2) of the truncated law: Phi(0) / Phi(ln(3/2) / 0.3)
    p = 0.5 / (0.5 * math.erfc(-math.log(1.5) / 0.3 / math.sqrt(2)))
    assert abs(np.mean(x <= 2.0) - p) < 4 * math.sqrt(p * (1 - p) / x.size)


@pytest.mark.parametrize("kwargs, match", [
    ({"kind": "normal", "loc": 0.0, "scale": 0.0}, "std must be > 0"),
    ({"kind": "normal", "loc": 0.0, "scale": 1.0, "low": 5.0, "high": 6.0}, "hold"),
    ({"kind": "uniform", "loc": 1.0, "scale": 1.0}, "low < high"),
    ({"kind": "lognormal", "loc": -1.0, "scale": 0.1}, "median must be > 0"),
    ({"kind": "gamma", "loc": 1.0}, "dist must be one of"),
])
def test_bad_distributions(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Distribution(**kwargs)


def test_positive_parameter_needs_a_positive_support():
    with pytest.raises(ValueError, match="b_scale must stay > 0"):
        PopulationSpec(parameters={"b_scale": Distribution.normal(1.0, 0.1)})
    PopulationSpec(parameters={"b_scale": Distribution.normal(1.0, 0.1, low=0.5, high=2.0)})
    with pytest.raises(ValueError, match="wn_scale must stay <= 100"):
        PopulationSpec(parameters={"wn_scale": 1e300})  # wn^2 would overflow
    with pytest.raises(ValueError, match="b_scale must stay <= 100"):
        PopulationSpec(parameters={"b_scale": Distribution.lognormal(1.0, 0.1)})  # unbounded
    with pytest.raises(ValueError, match="hysteresis_shift must stay within"):
        PopulationSpec(parameters={"hysteresis_shift": Distribution.normal(0.0, 0.1)})
    with pytest.raises(ValueError, match="unknown parameter"):
        PopulationSpec(parameters={"mass": 1.0})
    with pytest.raises(ValueError, match="n must be >= 1"):
        PopulationSpec(n=0)


def test_damping_spread_must_keep_the_ratio_below_one():
    from adrc_design.paper import paper_actuator

    spec = PopulationSpec(parameters={"harmonic_damping_scale": Distribution.uniform(0.5, 3.0)})
    with pytest.raises(ValueError, match="harmonic_damping_scale can reach 3"):
        population_case(_with_actuator(paper_actuator(harmonic_pole_damping=0.5)), spec=spec,
                        build_controllers=False)
    population_case(CASE, spec=spec, build_controllers=False)  # the paper's 0.01 stays <= 1


# ----------------------------------------------------------------------------- statistics
def _synthetic(values, diverged=()):
    n = len(values)
    cols = {name: np.zeros(n, dtype=object if kind == "string" else kind) for name, kind in COLUMNS}
    cols["stage"] = np.arange(n)
    cols["design"] = np.array(["ladrc"] * n, dtype=object)
    cols["diverged_signal"] = np.array([""] * n, dtype=object)
    cols["nominal_vs_ideal_pct"] = np.asarray(values, dtype=float)
    for i in diverged:
        cols["diverged"][i] = True
        cols["nominal_vs_ideal_pct"][i] = np.nan
    spec = PopulationSpec(n=n, designs=("ladrc",), limits={"nominal_max_pct": 50.5})
    return PopulationResult(spec=spec, columns=cols)


def test_percentiles_are_the_inverted_empirical_cdf():
    res = _synthetic(np.arange(1.0, 101.0))
    s = res.statistics()["ladrc"]["nominal_vs_ideal_pct"]
    assert (s["p50"], s["p95"], s["p99"], s["max"]) == (50.0, 95.0, 99.0, 100.0)
    y = res.yield_()["ladrc"]
    assert y["passed"] == 50 and y["yield"] == 0.5


def test_diverged_stages_count_as_worst():
    res = _synthetic(np.arange(1.0, 101.0), diverged=(0,))
    st = res.statistics()["ladrc"]
    assert st["diverged"] == 1 and st["nominal_vs_ideal_pct"]["max"] == math.inf
    assert st["nominal_vs_ideal_pct"]["p50"] == 51.0  # stage 0 (value 1) moved to the top
    assert res.yield_()["ladrc"]["passed"] == 49
    assert res.worst("ladrc", k=1)[0]["stage"] == 0
    x, p = res.ecdf("ladrc", "nominal_vs_ideal_pct")
    assert x.size == 99 and p[-1] == pytest.approx(0.99)


def test_wilson_interval_closed_forms():
    z = 1.959963984540054
    lo, hi = wilson_interval(8, 8)  # p = 1: low = n / (n + z^2), high = 1
    assert lo == pytest.approx(8 / (8 + z * z), rel=1e-12) and hi == 1.0
    lo, hi = wilson_interval(50, 100)  # symmetric about 1/2
    assert lo + hi == pytest.approx(1.0, abs=1e-12) and 0.40 < lo < 0.41


def test_plots_take_axes_and_return_the_figure():
    from matplotlib.figure import Figure

    res = _synthetic(np.arange(1.0, 11.0), diverged=(3,))
    fig = res.plot_ecdf(figures=("nominal_vs_ideal_pct",))
    assert isinstance(fig, Figure)
    other = Figure()
    ax = other.subplots()
    assert res.plot_ecdf(figures=("nominal_vs_ideal_pct",), ax=[ax]) is other
    assert isinstance(res.plot_parameters("ladrc"), Figure)


# ----------------------------------------------------------------------------- the engine
def test_rows_equal_one_by_one_runs(varied_case):
    """A table row is the plain simulate() of the stage's plant, actuator and noise seed."""
    run = run_population(varied_case, chunk=4)
    st = sample_stage(varied_case.spec, 4)
    design = varied_case.design
    res = simulate(DiscreteLADRC.from_design(design), scenario=varied_case.scenario,
                   model=PiezoModel(st.actuator(varied_case.actuator), varied_case.hysteresis),
                   plant=st.plant_variation(), seed=st.noise_seed, ideal_wc=float(design.wc))
    m = compute_metrics(res, varied_case.scenario)
    row = int(np.nonzero(run.result.columns["stage"] == 4)[0][0])
    assert run.result.columns["nominal_vs_ideal_pct"][row] == m.errors_vs_ideal.nominal
    assert run.result.columns["max_vs_reference_pct"][row] == m.errors_vs_reference.max
    assert run.result.columns["u_max"][row] == m.u_max
    nominal = simulate(DiscreteLADRC.from_design(design), scenario=varied_case.scenario,
                       model=PiezoModel(varied_case.actuator, varied_case.hysteresis),
                       seed=st.noise_seed, ideal_wc=float(design.wc))
    assert compute_metrics(nominal, varied_case.scenario).u_max != m.u_max  # the stage differs


def test_chunk_size_does_not_change_the_table(shared_case):
    a = run_population(shared_case, chunk=1).result.columns
    b = run_population(shared_case, chunk=6).result.columns
    assert len(a["stage"]) == 12
    _equal_tables(a, b)


def test_resume_after_a_lost_part(tmp_path, shared_case):
    whole = run_population(shared_case, chunk=6).result.columns
    out = tmp_path / "run"
    first = run_population(shared_case, out=out, chunk=2)
    assert first.computed == 3
    parts = sorted((out / "parts").glob("part-*.parquet"))
    assert len(parts) == 3
    parts[1].unlink()
    again = run_population(shared_case, out=out, chunk=2, resume=True)
    assert (again.computed, again.reused) == (1, 2)
    _equal_tables(again.result.columns, whole)
    ranges, _ = read_parts(out, shared_case.spec)
    assert sorted(ranges) == [(0, 2), (2, 4), (4, 6)]


def test_interrupt_keeps_finished_chunks_and_resume_completes(tmp_path, shared_case):
    whole = run_population(shared_case, chunk=6).result.columns
    out = tmp_path / "run"

    def stop_after_two(done, total):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_population(shared_case, out=out, chunk=1, on_chunk=stop_after_two)
    assert len(list((out / "parts").glob("part-*.parquet"))) == 2
    # the rest, in chunks of another size
    again = run_population(shared_case, out=out, chunk=3, resume=True)
    assert (again.reused, again.computed) == (2, 2)
    _equal_tables(again.result.columns, whole)


def test_output_checks(tmp_path, shared_case):
    out = tmp_path / "run"
    run_population(shared_case, out=out, chunk=6)
    with pytest.raises(ValueError, match="already holds a population run"):
        check_output(out, resume=False)
    other = population_case(CASE, spec=shared_case.spec.replace(seed=4), build_controllers=False)
    with pytest.raises(ValueError, match="another population"):
        check_output(out, resume=True, fingerprint=other.fingerprint)
    with pytest.raises(ValueError, match="holds no population run"):
        check_output(tmp_path / "empty", resume=True)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ValueError, match="exists and is not a folder"):
        check_output(blocker, resume=False)
    with pytest.raises(ValueError, match="lies below .*, which is a file"):
        check_output(blocker / "sub", resume=False)
    with pytest.raises(ValueError, match="--resume needs --out"):
        run_population(shared_case, resume=True)


def test_output_folder_rules(tmp_path, shared_case):
    """The population folder is the population's own: foreign files need force (and stay), its
    own previous run needs resume or force (then it is replaced), another verb's is refused."""
    from adrc_design.outputs import MARKER, atomic_dir, output_state

    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(ValueError, match="'notes.txt'.*--force"):
        check_output(out, resume=False)
    first = run_population(shared_case, out=out, chunk=6, force=True)
    assert (out / "notes.txt").read_text() == "mine" and (out / MARKER).exists()
    (out / "notes.txt").unlink()
    (out / "summary.json").write_text("{}")  # as the command line writes it
    assert output_state(out, "population").kind == "own"  # parts and summary are its own
    with pytest.raises(ValueError, match="--resume to complete it, --force to start over"):
        check_output(out, resume=False)
    with pytest.raises(ValueError, match="exclude each other"):
        check_output(out, resume=True, force=True)
    again = run_population(shared_case, out=out, chunk=3, force=True)  # started over, whole
    assert again.computed == 2 and not (out / "summary.json").exists()
    _equal_tables(again.result.columns, first.result.columns)
    assert len(list((out / "parts").glob("part-*.parquet"))) == 2
    with pytest.raises(ValueError, match="output of 'adrc-design population'"):
        with atomic_dir(out, verb="simulate"):
            pass


def test_a_run_that_fails_before_its_first_part_leaves_nothing(tmp_path, shared_case):
    class Unreachable(LocalEngine):
        def run(self, case, chunks, done):
            raise ValueError("--dask tcp://127.0.0.1:1: no scheduler answered")

    with pytest.raises(ValueError, match="no scheduler"):
        run_population(shared_case, engine=Unreachable(), out=tmp_path / "new")
    assert list(tmp_path.iterdir()) == []


def test_memory_bound_is_checked_first(shared_case):
    need = memory_estimate(shared_case.spec.n, 2, shared_case.scenario.n_steps)
    with pytest.raises(ValueError, match="GiB available"):
        run_population(shared_case, memory_limit=need - 1)


@pytest.mark.parametrize("address, expected", [
    (None, LocalEngine()), ("local:3", DaskEngine(workers=3)),
    ("tcp://127.0.0.1:8786", DaskEngine(address="tcp://127.0.0.1:8786")),
])
def test_parse_engine(address, expected):
    assert parse_engine(address) == expected


# ----------------------------------------------------------------------------- configuration
def test_population_table_defaults_and_tuned():
    cfg = parse_config({})
    pc = cfg.table("population")
    assert pc.spec.designs == ("ladrc", "pi", "inverse-pi") and pc.spec.n == 100
    assert pc.spec.limits == {"nominal_max_pct": 0.05}
    cfg = parse_config({"population": {"designs": ["ladrc", "tuned"], "tuned": {"wo": 2e7},
                                       "b_scale": 1.1, "n": 5}})
    pc = cfg.table("population")
    assert pc.tuned.wo == 2e7 and pc.tuned.wc == pytest.approx(2e7 / 3)
    assert pc.spec.parameters["b_scale"] == Distribution.fixed(1.1)
    # a first-order design: the second-order baselines are not in the default comparison
    assert parse_config({"design": {"order": 1}}).table("population").spec.designs == ("ladrc",)
    # no elastic harmonic in [plant]: the harmonic factors are fixed, not drawn
    cfg = parse_config({"plant": {"elastic_harmonic": False}})
    assert "harmonic_scale" not in cfg.table("population").spec.varied()


def test_population_uses_the_configured_plant():
    cfg = parse_config({"plant": {"wn": 1.2e5, "hysteresis": {"density": "none"}},
                        "population": {"n": 2, "designs": ["ladrc"], "duration": DURATION}})
    case = cfg.case
    assert case.model.hysteresis is None and case.model.actuator.wn == 1.2e5
    assert set(case.population.varied()) == {"b_scale", "wn_scale", "harmonic_scale",
                                             "harmonic_damping_scale"}
    res = run_population(population_case(case)).result
    assert len(res) == 2 and not res.columns["diverged"].any()
    with pytest.raises(ValueError, match="hysteresis_scale varies but the plant has no hysteresis"):
        population_case(case, spec=case.population.replace(parameters={}),
                        build_controllers=False)


# ----------------------------------------------------------------------------- command line
def _cli_error(capsys, argv, match):
    rc = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2, err
    assert len(err) == 1 and match in err[0], err


@pytest.mark.parametrize("argv, match", [
    (["--n", "0"], "--n must be an integer in [1,"),
    (["--n", "-5"], "--n must be an integer in [1,"),
    (["--chunk", "0"], "--chunk must be an integer >= 1"),
    (["--dask", "cluster"], "--dask must be 'local', 'local:W' or 'tcp://host:port'"),
    (["--dask", "local:0"], "--dask local:W needs a worker count W >= 1"),
    (["--dask", "tcp://127.0.0.1:70000"], "port must be in 1-65535"),
    (["--resume"], "--resume needs --out"),
    (["--duration", "-1e-6"], "--duration must be finite and > 0"),
    (["--duration", "1.5e-8"], "whole number"),
    (["--n", str(10**15)], "GiB available"),
])
def test_cli_bad_options(capsys, argv, match):
    _cli_error(capsys, ["population", *argv], match)


def test_cli_unreachable_scheduler(capsys):
    import socket

    with socket.socket() as s:  # a loopback port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    _cli_error(capsys, ["population", "--dask", f"tcp://127.0.0.1:{port}", "--dask-timeout", "0.5"],
               "no scheduler answered within 0.5 s")


def test_cli_unwritable_out(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    _cli_error(capsys, ["population", "--out", str(blocker / "run")], "which is a file")


@pytest.mark.parametrize("table, match", [
    ('[population.b_scale]\ndist = "normal"\nmean = 1.0\nstd = -0.1\nlow = 0.5\n',
     "population.b_scale: std must be > 0"),
    ('[population.hysteresis_shift]\ndist = "gamma"\n', "population.hysteresis_shift: dist must be one of"),
    ('[population.wn_scale]\ndist = "normal"\nmean = 1.0\nstd = 0.01\nlow = 2.0\nhigh = 3.0\n',
     "population.wn_scale: the bounds"),
    ('[population.b_scale]\ndist = "normal"\nmean = 1.0\nstd = 0.1\n', "b_scale must stay > 0"),
    ('[population.b_scale]\ndist = "uniform"\nlow = 0.9\nhigh = 1.1\nmean = 1\n',
     "population.b_scale: unknown key 'mean'"),
    ('[population]\nwn_scale = "high"\n', "population.wn_scale must be a number"),
    ('[population.harmonic_damping_scale]\ndist = "lognormal"\nmedian = 1.0\nsigma = 0.2\n',
     "harmonic_damping_scale must stay <= 100"),
    (('[plant]\nharmonic_pole_damping = 0.5\n[population.harmonic_damping_scale]\n'
     'dist = "uniform"\nlow = 0.5\nhigh = 3.0\n'), "harmonic_damping_scale can reach 3"),
    ('[population]\nn = 0\n', "population.n must be >= 1"),
    ('[population]\ndesigns = ["ladrc", "fuzzy"]\n', "population.designs: 'fuzzy'"),
    ('[population]\ndesigns = ["tuned"]\n', "no [population.tuned] table"),
    ('[population.spec]\nyield_min = 0.9\n', "unknown key 'population.spec.yield_min'"),
])
def test_cli_bad_toml_names_the_key(capsys, tmp_path, table, match):
    f = tmp_path / "c.toml"
    f.write_text(table)
    _cli_error(capsys, ["population", "--config", str(f)], match)


def test_cli_runs_and_writes_the_table(capsys, tmp_path):
    import pyarrow.parquet as pq

    f = tmp_path / "c.toml"
    f.write_text('[population]\nn = 3\ndesigns = ["ladrc"]\nduration = 3e-5\nchunk = 2\n'
                 '[population.spec]\nnominal_max_pct = 1.0\n')
    out = tmp_path / "run"
    rc = main(["population", "--config", str(f), "--out", str(out), "--json", "--quiet"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    doc = json.loads(cap.out)
    assert doc["yield"]["ladrc"]["stages"] == 3 and doc["run"]["computed"] == 2
    table = pq.read_table(out / "parts")
    assert table.num_rows == 3 and table.schema.names == [c for c, _ in COLUMNS]
    assert json.loads((out / "summary.json").read_text())["statistics"] == doc["statistics"]
    # the same directory again: refused without --resume; with it nothing is recomputed
    _cli_error(capsys, ["population", "--config", str(f), "--out", str(out)], "already holds")
    rc = main(["population", "--config", str(f), "--out", str(out), "--resume", "--json", "--quiet"])
    again = json.loads(capsys.readouterr().out)
    assert rc == 0 and again["run"]["computed"] == 0 and again["statistics"] == doc["statistics"]


def test_report_section_is_optional_and_builds(tmp_path):
    from adrc_design.report import OPTIONAL_SECTIONS, SECTIONS, build_report

    assert "population" in SECTIONS and "population" in OPTIONAL_SECTIONS
    cfg = parse_config({"population": {"n": 3, "designs": ["ladrc"], "duration": 3e-5}})
    rep = build_report(cfg, tmp_path / "rep", sections=["population"], quiet=True)
    assert rep.summary["population"]["yield"]["ladrc"]["stages"] == 3
    assert {p.name for p in rep.figure_files} == {"population-ecdf.png", "population-parameters.png"}
    assert "Population" in rep.index_html.read_text(encoding="utf-8")


def test_design_mismatch_refused():
    spec = PopulationSpec(n=2, designs=("ladrc", "tuned"))
    with pytest.raises(ValueError, match="no tuned design"):
        population_case(CASE, spec=spec, build_controllers=False)
    with pytest.raises(ValueError, match="the tuned design must have h"):
        population_case(CASE, spec=spec, tuned=paper_design(h=2e-8), build_controllers=False)


def test_diverging_rows_are_recorded_and_the_others_kept(shared_case):
    """b0 ten times too small on an actuator without amplifier limit: the loop gain is far
    beyond the LADRC's upper gain margin and the position grows without bound within a few us
    (the closed-loop tests' divergence case). The diverging rows share batches with the stable
    ones, which must come out unchanged."""
    design = shared_case.design
    spec = shared_case.spec.replace(designs=("ladrc", "tuned"))
    act = shared_case.actuator.replace(u_max=math.inf)
    case = population_case(_with_actuator(act), spec=spec, tuned=design.replace(b0=design.b0 / 10))
    res = run_population(case, chunk=6).result
    cols = res.columns
    tuned = cols["design"] == "tuned"
    assert cols["diverged"][tuned].all() and not cols["diverged"][~tuned].any()
    assert set(cols["diverged_signal"][tuned]) <= {"position y", "control u", "controller state"}
    assert np.all((cols["diverged_time"][tuned] > 0) & (cols["diverged_time"][tuned] < DURATION))
    assert np.isnan(cols["nominal_vs_ideal_pct"][tuned]).all()
    alone = run_population(population_case(_with_actuator(act), spec=spec.replace(designs=("ladrc",))),
                           chunk=6).result
    assert np.array_equal(cols["nominal_vs_ideal_pct"][~tuned], alone.columns["nominal_vs_ideal_pct"])
    st = res.statistics()["tuned"]
    assert st["diverged"] == 6 and st["nominal_vs_ideal_pct"]["p50"] == math.inf
    assert res.yield_()["tuned"]["passed"] == 0
