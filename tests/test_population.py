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
    FIGURES,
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
from adrc_design.case import Case
from adrc_design.errors import ConfigError
from adrc_design.studies.population import default_parameters, inapplicable_parameters
from sim.closed_loop import simulate
from sim.metrics import compute_metrics
from sim.models import LTIModel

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
def _one_by_one(case, stage: int, design: str) -> dict:
    """The figures of one row from its own plain simulate() (no batch, no engine)."""
    st = sample_stage(case.spec, stage)
    res = simulate(case.controllers[design], scenario=case.scenario, model=st.model(case.model),
                   plant=st.plant_variation(), seed=st.noise_seed,
                   ideal_wc=case.ideal_wc[design], ideal_order=case.order)
    m = compute_metrics(res, case.scenario)
    out = {f"{w}_vs_{a}_pct": getattr(getattr(m, f"errors_vs_{a}"), w)
           for a in ("ideal", "reference") for w in ("nominal", "disturbance", "max", "noise")}
    out.update(u_max=m.u_max, u_rms=m.u_rms, saturated_fraction=m.saturated_fraction)
    return out


def _rows_are_one_by_one_runs(case, run) -> None:
    cols = run.result.columns
    assert len(cols["stage"]) == case.spec.n * len(case.spec.designs)
    for i, (stage, design) in enumerate(zip(cols["stage"], cols["design"])):
        alone = _one_by_one(case, int(stage), design)
        for f in FIGURES:  # bit for bit: the batch over stages is the stage's own run
            assert np.array_equal(cols[f][i], alone[f], equal_nan=True), (stage, design, f)


def test_rows_equal_one_by_one_runs():
    """Every row of a table, computed in batches over stages (each row its own actuator,
    hysteresis drift, b and noise; LADRC and PI-type rows; two chunks on two threads), is the
    plain simulate() of that stage alone, bit for bit."""
    spec = PopulationSpec(n=5, seed=11, duration=DURATION, designs=("ladrc", "pi", "inverse-pi"))
    case = population_case(CASE, spec=spec)
    run = run_population(case, chunk=3, engine=LocalEngine(threads=2))
    assert run.computed == 2
    _rows_are_one_by_one_runs(case, run)
    # the actuators held while their ids are compared (a freed object's id is reused)
    actuators = [sample_stage(spec, i).model(case.model).actuator for i in range(5)]
    assert len({a.wn for a in actuators}) == 5
    assert len({id(a) for a in actuators}) == 5  # every stage its own plant


def _lti_case(hysteresis=CASE.model.hysteresis) -> Case:
    """A stage modelled as a damped second-order transfer function with the paper's Preisach
    input hysteresis: a case whose model is a sim.models.LTIModel, built directly."""
    a = CASE.model.actuator
    model = LTIModel.from_tf([a.b], [1.0, 2 * 0.2 * a.wn, a.wn**2], hysteresis=hysteresis,
                             u_min=-a.u_max, u_max=a.u_max)
    return Case(design=CASE.design, scenario=CASE.scenario, model=model, name="lti stage")


def test_population_of_an_lti_case():
    """Any model kind: b and the hysteresis drift vary an LTI model; the resonance and the
    harmonic, which it does not have, are refused by name."""
    case = _lti_case()
    assert set(inapplicable_parameters(case.model)) == {"wn_scale", "harmonic_scale",
                                                        "harmonic_damping_scale"}
    spec = PopulationSpec(n=4, seed=2, duration=DURATION, designs=("ladrc",),
                          parameters=default_parameters(case.model))
    assert set(spec.varied()) == {"hysteresis_scale", "hysteresis_shift", "b_scale"}
    pc = population_case(case, spec=spec)
    _rows_are_one_by_one_runs(pc, run_population(pc, chunk=2))
    for name in ("wn_scale", "harmonic_scale", "harmonic_damping_scale"):
        varied = spec.replace(parameters={**spec.parameters,
                                          name: Distribution.uniform(0.9, 1.1)})
        with pytest.raises(ValueError, match=rf"{name} varies but the model \(LTIModel\) has no"):
            population_case(case, spec=varied, build_controllers=False)
    with pytest.raises(ValueError, match="hysteresis_scale varies but the plant has no hysteresis"):
        population_case(_lti_case(None), spec=spec, build_controllers=False)
    # the fingerprint follows the model: another hysteresis is another population
    other = _lti_case(CASE.model.hysteresis.__class__.uniform(n=20))
    assert population_case(other, spec=spec, build_controllers=False).fingerprint \
        != pc.fingerprint


#: a third-order tf stage simulated as its own LTI model with input Preisach hysteresis
_TF_CASE = {
    "design": {"order": 2, "b0": 2e7, "wo": 1.6e5, "wc": 4e4, "h": 1e-6},
    "plant": {"kind": "tf", "num": [2e7, 1e12], "den": [1, 4000, 9.03e8, 9e11],
              "simulation": {"u_min": -2.5, "u_max": 2.4,
                             "hysteresis": {"n": 20, "u_min": -2.0, "u_max": 2.0,
                                            "saturation": 3.0}}},
    "scenario": {"kind": "sine", "amplitude": 0.3, "frequency": 500.0, "duration": 2e-3,
                 "robustness": False},
}


def test_population_of_a_configured_tf_case():
    """`[plant] kind = "tf"` with `[plant.simulation]`: the population varies its LTI model (b,
    the hysteresis drift), not the paper's actuator; the resonance is refused by key path."""
    cfg = parse_config({**_TF_CASE, "population": {"n": 3, "designs": ["ladrc"]}})
    case = cfg.case
    assert isinstance(case.model, LTIModel)
    assert set(case.population.varied()) == {"hysteresis_scale", "hysteresis_shift", "b_scale"}
    pc = population_case(case)
    run = run_population(pc, chunk=2)
    _rows_are_one_by_one_runs(pc, run)
    assert len(set(run.result.columns["u_max"])) == 3  # every stage its own plant
    with pytest.raises(ConfigError, match=r"population.wn_scale does not apply: the model "
                                          r"\(LTIModel\) has no primary resonance"):
        parse_config({**_TF_CASE, "population": {"wn_scale": {"dist": "normal", "mean": 1.0,
                                                              "std": 0.01, "low": 0.9,
                                                              "high": 1.1}}})


def test_config_refuses_a_parameter_the_model_does_not_have():
    with pytest.raises(ConfigError, match="population.harmonic_scale does not apply: the "
                                          "actuator has no elastic harmonic"):
        parse_config({"plant": {"elastic_harmonic": False},
                      "population": {"harmonic_scale": {"dist": "uniform", "low": 0.9,
                                                        "high": 1.1}}})
    # fixed at the nominal value is no variation: accepted
    cfg = parse_config({"plant": {"elastic_harmonic": False},
                        "population": {"harmonic_scale": 1.0}})
    assert "harmonic_scale" not in cfg.case.population.varied()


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
    parts = sorted((out / "parts").glob("*/part-*.parquet"))
    assert len(parts) == 3
    parts[1].unlink()
    again = run_population(shared_case, out=out, chunk=2, resume=True)
    assert (again.computed, again.reused) == (1, 2)
    _equal_tables(again.result.columns, whole)
    ranges, _ = read_parts(out, shared_case.spec)
    assert sorted(ranges) == [(0, 2), (2, 4), (4, 6)]


def test_resume_reads_the_index_not_the_parts(tmp_path, shared_case, monkeypatch):
    """Resuming lists the finished parts from index.csv: a part there is not opened before the
    computation; one the index misses (a crash between its rename and its index line) is
    checked by its Parquet metadata and indexed."""
    import pyarrow.parquet as pq

    from adrc_design.studies.population import engine as E

    out = tmp_path / "run"
    run_population(shared_case, out=out, chunk=2)
    index = (out / "index.csv").read_text().splitlines()
    assert sorted(index) == ["0,2,4", "2,4,4", "4,6,4"]
    assert {p.parent.name for p in (out / "parts").glob("*/part-*.parquet")} == {"00000000"}
    # the lines are in the order the chunks finished, which the worker threads decide: the
    # line of stages 4-6 is replaced by one cut short wherever it was, the others reversed
    kept = [line for line in index if line != "4,6,4"]
    (out / "index.csv").write_text("\n".join(reversed(kept)) + "\n4,6")
    seen = []
    real = pq.read_metadata
    monkeypatch.setattr(pq, "read_metadata", lambda p, *a, **k: seen.append(p) or real(p, *a, **k))
    parts = E._Parts(out)
    finished = E._finished(out, shared_case.spec, parts)
    parts.close()
    assert sorted(finished) == [(0, 2), (2, 4), (4, 6)]
    assert [p.name for p in seen] == [E._part_name(4, 6)]  # only the unindexed part
    assert "4,6,4" in (out / "index.csv").read_text().splitlines()
    again = run_population(shared_case, out=out, chunk=2, resume=True)
    assert (again.reused, again.computed) == (3, 0)
    _equal_tables(again.result.columns, run_population(shared_case, chunk=6).result.columns)


def test_resume_extends_the_population(tmp_path, shared_case):
    """Stage i depends on (seed, i) only: a run of 4 stages is the start of a run of 6, so
    --resume with a larger n computes only the new stages."""
    small = population_case(CASE, spec=shared_case.spec.replace(n=4))
    out = tmp_path / "run"
    run_population(small, out=out, chunk=2)
    grown = run_population(shared_case, out=out, chunk=2, resume=True)
    assert (grown.reused, grown.computed) == (2, 1)
    _equal_tables(grown.result.columns, run_population(shared_case, chunk=6).result.columns)
    assert json.loads((out / "manifest.json").read_text())["spec"]["n"] == 6
    with pytest.raises(ValueError, match="--n 4 is smaller than the 6 stages of the run"):
        run_population(small, out=out, resume=True)


def test_a_failed_chunk_is_retried_once_then_reported(tmp_path, shared_case, monkeypatch):
    from adrc_design.studies.population import engine as E

    whole = run_population(shared_case, chunk=6).result.columns
    real = E.simulate_stages
    calls = []

    def flaky(case, start, stop, **kw):
        calls.append(start)
        if start == 2 and (always or calls.count(2) == 1):
            raise RuntimeError("worker lost\nsecond line")
        return real(case, start, stop, **kw)

    monkeypatch.setattr(E, "simulate_stages", flaky)
    always = False  # fails once: the retry completes the table
    for engine in (LocalEngine(threads=1), LocalEngine(threads=2)):
        calls.clear()
        run = run_population(shared_case, chunk=2, engine=engine)
        assert run.failed == () and calls.count(2) == 2
        _equal_tables(run.result.columns, whole)
    always = True  # fails twice: reported, the others kept, the run not ended
    calls.clear()
    out = tmp_path / "run"
    run = run_population(shared_case, chunk=2, out=out, engine=LocalEngine(threads=2))
    assert run.failed == ((2, 4, "RuntimeError: worker lost"),) and calls.count(2) == 2
    assert sorted(set(run.result.columns["stage"])) == [0, 1, 4, 5]
    monkeypatch.setattr(E, "simulate_stages", real)
    again = run_population(shared_case, chunk=2, out=out, resume=True)
    assert (again.reused, again.computed) == (2, 1)
    _equal_tables(again.result.columns, whole)


def test_interrupt_keeps_finished_chunks_and_resume_completes(tmp_path, shared_case):
    whole = run_population(shared_case, chunk=6).result.columns
    out = tmp_path / "run"

    def stop_after_two(done, total):
        if done == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_population(shared_case, out=out, chunk=1, on_chunk=stop_after_two)
    assert len(list((out / "parts").glob("*/part-*.parquet"))) == 2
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
    assert len(list((out / "parts").glob("*/part-*.parquet"))) == 2
    with pytest.raises(ValueError, match="output of 'adrc-design population'"):
        with atomic_dir(out, verb="simulate"):
            pass


def test_a_run_that_fails_before_its_first_part_leaves_nothing(tmp_path, shared_case):
    class Unreachable(LocalEngine):
        def run(self, case, chunks, done, failed):
            raise ValueError("--dask tcp://127.0.0.1:1: no scheduler answered")

    with pytest.raises(ValueError, match="no scheduler"):
        run_population(shared_case, engine=Unreachable(), out=tmp_path / "new")
    assert list(tmp_path.iterdir()) == []


def test_memory_bound_is_checked_first(shared_case):
    need = memory_estimate(shared_case.spec.n, 2, shared_case.scenario.n_steps)
    with pytest.raises(ValueError, match="GiB available"):
        run_population(shared_case, memory_limit=need - 1)


def test_memory_estimate_is_measured(shared_case):
    """The estimate's two constants, measured again with tracemalloc: the traces one
    simulate_batch call and its figures hold per sample and row, and the bytes a table row
    takes at the peak of collecting a run (the chunks' tables, their concatenation, the
    statistics). Each bounds the measurement without exceeding it by more than half."""
    import tracemalloc

    from adrc_design.studies.population import engine as E
    from adrc_design.studies.population.study import concat_columns

    spec = shared_case.spec.replace(n=200, designs=("ladrc", "pi", "inverse-pi"))
    case = population_case(CASE, spec=spec)
    E.simulate_stages(case, 0, 1)  # compiled, caches filled
    T = case.scenario.n_steps
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        chunk = E.simulate_stages(case, 0, 20)  # the largest call: 40 PI-type rows
        per_sample = (tracemalloc.get_traced_memory()[1] - base) / (40 * T)
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        parts = []
        for i in range(10):
            parts.append({k: v.copy() for k, v in chunk.items()})
            parts[-1]["stage"] = parts[-1]["stage"] + 20 * i
        res = PopulationResult(spec=spec, columns=concat_columns(parts, spec))
        del parts
        res.summary()
        per_row = (tracemalloc.get_traced_memory()[1] - base) / len(res)
    finally:
        tracemalloc.stop()
    assert per_sample <= E.TRACE_BYTES_PER_SAMPLE <= 1.5 * per_sample, per_sample
    assert per_row <= E.ROW_BYTES <= 1.5 * per_row, per_row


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
    (["--chunk", "0"], "--chunk must be an integer in [1, 1000000]"),
    (["--chunk", str(10**7)], "--chunk must be an integer in [1, 1000000]"),
    (["--dask", "cluster"], "--dask must be 'local', 'local:W', 'local:WxT' or 'tcp://host:port'"),
    (["--dask", "local:0"], "--dask local:W or local:WxT needs worker processes W >= 1"),
    (["--dask", "local:2x0"], "--dask local:W or local:WxT needs worker processes W >= 1"),
    (["--dask", "local:100x100"], "at most 4096 worker threads"),
    (["--dask-timeout", "1e9"], "--dask-timeout must be in (0, 600] s"),
    (["--dask-timeout", "nan"], "--dask-timeout must be in (0, 600] s"),
    (["--n", "4", "--duration", "1e3"], "--duration 1000.0 s gives 100,000,000,000 samples"),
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
    # extended to 5 stages, then resumed without --n: the run's own n (5), not the table's (3)
    rc = main(["population", "--config", str(f), "--out", str(out), "--resume", "--n", "5",
               "--json", "--quiet"])
    grown = json.loads(capsys.readouterr().out)
    assert rc == 0 and grown["run"]["reused"] == 2 and grown["yield"]["ladrc"]["stages"] == 5
    rc = main(["population", "--config", str(f), "--out", str(out), "--resume", "--json", "--quiet"])
    assert rc == 0 and json.loads(capsys.readouterr().out)["spec"]["n"] == 5
    _cli_error(capsys, ["population", "--config", str(f), "--out", str(out), "--resume", "--n",
                        "4"], "--n 4 is smaller than the 5 stages of the run")


def test_cli_failed_chunks_exit_1_in_one_line(capsys, tmp_path, monkeypatch):
    from adrc_design.studies.population import engine as E

    real = E.simulate_stages

    def broken(case, start, stop, **kw):
        if start == 2:
            raise MemoryError("no room")
        return real(case, start, stop, **kw)

    monkeypatch.setattr(E, "simulate_stages", broken)
    f = tmp_path / "c.toml"
    f.write_text('[population]\nn = 4\ndesigns = ["ladrc"]\nduration = 3e-5\nchunk = 2\n')
    rc = main(["population", "--config", str(f), "--quiet"])
    cap = capsys.readouterr()
    assert rc == 1
    assert cap.err.strip().splitlines() == [
        "adrc-design population: error: 1 chunk(s) failed twice (first: stages 2-3: "
        "MemoryError: no room); run with --out DIR to keep the finished chunks"]
    assert "INCOMPLETE: 1 chunk(s) failed twice, 2 stage(s) missing" in cap.out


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


def test_baselines_are_built_once_per_case():
    """The baselines' tuning (about a second) is done once per case, however many populations
    (and report sections) ask for it; another case tunes its own."""
    from adrc_design.paper.baselines import baseline_rule

    calls = []

    def rule(case):
        calls.append(case)
        return baseline_rule(case)

    case = CASE.replace(baselines=rule)
    spec = PopulationSpec(n=2, duration=DURATION)
    a = population_case(case, spec=spec)
    b = population_case(case, spec=spec.replace(seed=9))
    assert len(calls) == 1 and a.controllers["pi"] == b.controllers["pi"]
    population_case(case.replace(name="another"), spec=spec)
    assert len(calls) == 2
