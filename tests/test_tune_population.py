"""Robust tuning over a sampled population: the ensemble is the population's stages (their drift,
actuator and noise seed, drawn by sample_stage), and each row runs on its own actuator."""

from __future__ import annotations

import numpy as np
import pytest

from adrc_design.cli import main
from adrc_design.config import parse_config
from adrc_design.studies.population.spec import sample_stage
from adrc_design.studies.tuning import tuning_problem
from sim.closed_loop import simulate
from sim.models import PiezoModel


def test_population_ensemble_is_the_sampled_stages():
    cfg = parse_config({"scenario": {"duration": 2e-5, "robustness": False},
                        "population": {"wn_scale": {"dist": "uniform", "low": 0.8,
                                                    "high": 1.2}}})
    spec = cfg.case.population.replace(n=3)
    problem = tuning_problem(cfg.case, robust=True, population=spec)
    cost = problem.terms
    stages = [sample_stage(spec, i) for i in range(3)]
    assert cost.plants == tuple(s.plant_variation() for s in stages)
    assert cost.seeds == tuple(s.noise_seed for s in stages)
    assert len({m.actuator.wn for m in cost.models}) == 3  # every stage its own resonance
    assert "population (3 sampled stages" in problem.description
    # the cost's tracking term of the reference design equals an independent simulation of
    # each stage on its own actuator, averaged (aggregate "mean")
    wo, wc, b0 = problem.reference
    terms = cost(np.array([wo]), np.array([wc]), np.array([b0]))
    sc = cost.scenario
    mask = sc.window_masks()["nominal"]
    ctrl = cost.controller(cost.design(wo, wc, b0))
    vals = []
    nominal = cfg.case.model
    for st, m in zip(stages, cost.models):
        assert m.actuator == st.actuator(nominal.actuator) and m.hysteresis is nominal.hysteresis
        res = simulate(ctrl, scenario=sc,
                       model=PiezoModel(st.actuator(nominal.actuator), nominal.hysteresis),
                       plant=st.plant_variation(), seed=st.noise_seed)
        vals.append(np.mean((res.r - res.y)[mask] ** 2) / sc.amplitude ** 2)
    assert terms["tracking"][0] == pytest.approx(np.mean(vals), rel=1e-12)


@pytest.mark.parametrize("argv, fragment", [
    (["tune", "--population", "8"], "--population N needs --robust"),
    (["tune", "--robust", "--population", "0"], "--population must be an int in [1, 256]"),
    (["tune", "--robust", "--population", "100000"], "--population must be an int in [1, 256]"),
])
def test_population_option_bad_input(capsys, argv, fragment):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0]


@pytest.mark.parametrize("n", [1, 2])
def test_population_tune_holds_out_the_next_stages(n):
    """A population tune of any size re-evaluates on the population's next stages (the cost
    saw stages 0..n-1; the held-out check gets stages n..n+5, each on its own model)."""
    from adrc_design.studies.tuning import HELD_OUT_ENSEMBLE, TunedPoint, held_out_check

    # a short run holds no noise window: the noise term is weighted 0
    cfg = parse_config({"scenario": {"duration": 2e-5, "robustness": False},
                        "tune": {"weights": {"noise": 0.0}}})
    spec = cfg.case.population.replace(n=n)
    problem = tuning_problem(cfg.case, robust=True, population=spec)
    wo, wc, b0 = problem.reference
    point = TunedPoint(wo * 1.1, wc, b0, 1.0, 1.0, True, "test")
    check = held_out_check(problem, point)
    k = len(HELD_OUT_ENSEMBLE)
    nxt = [sample_stage(spec.replace(n=n + k), i) for i in range(n, n + k)]
    assert check.plants == tuple(s.plant_variation() for s in nxt)
    assert check.seeds == tuple(s.noise_seed for s in nxt)
    assert not set(check.seeds) & set(problem.terms.seeds)
    assert check.reference_cost == pytest.approx(sum(problem.weights.values()))
    assert np.isfinite(check.cost) and check.cost != check.reference_cost


def test_cli_population_tune_of_one_stage(capsys, tmp_path):
    import json

    f = tmp_path / "t.toml"
    f.write_text("[scenario]\nduration = 2e-5\nrobustness = false\n"
                 "[tune]\ngrid = 0\nstarts = 0\nmax_iter = 3\n[tune.weights]\nnoise = 0.0\n")
    rc = main(["tune", "--config", str(f), "--robust", "--population", "1", "--json", "--quiet"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    doc = json.loads(cap.out)
    assert "population (1 sampled stages" in doc["problem"]
    assert len(doc["held_out"]["variations"]) == 6
