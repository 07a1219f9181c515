"""The paper-scenario tuning problem: cost terms, constraints, the tuner on simulations, the CLI."""

import json

import numpy as np
import pytest

from adrc_design.cli import main
from adrc_design.paper import paper_case, paper_design, paper_scenario
from adrc_design.studies.tuning import (
    Box,
    ScenarioCost,
    TuningSpec,
    held_out_check,
    margin_constraints,
    tune,
    tuning_problem,
)

PAPER = paper_design(h=1e-8)


@pytest.fixture(scope="module")
def short_scenario():
    # 100 us: the first transient segments and disturbance events, noise windows moved inside
    return paper_scenario(duration=100e-6, reference_noise_windows=((60e-6, 70e-6),),
                          feedback_noise_windows=((80e-6, 90e-6),))


@pytest.fixture(scope="module")
def short_case(short_scenario):
    return paper_case().replace(scenario=short_scenario)


def test_cost_terms_follow_the_closed_form_tracking_lag(short_case):
    # tracking error of the ideal loop wc^2/(s+wc)^2 at 20 kHz is ~ 2 w / wc of the amplitude
    # (first-order lag expansion), so its mean square scales as 1/wc^2: doubling wc quarters it.
    cost = ScenarioCost(case=short_case)
    t = cost(np.array([PAPER.wo, 2 * PAPER.wo]), np.array([PAPER.wc, 2 * PAPER.wc]),
             np.array([PAPER.b0, PAPER.b0]))
    assert t["tracking"][1] / t["tracking"][0] == pytest.approx(0.25, rel=0.1)
    # the reference design's compensation error is orders of magnitude below its tracking
    # error (the paper's point)
    assert t["compensation"][0] < 1e-3 * t["tracking"][0]
    # the yardstick is fixed (the reference design's ideal loop): the faster design differs
    # from it by about the difference of the two lags, (2 w/wc - 2 w/(2 wc)) = half the lag,
    # i.e. a quarter of the reference's tracking term
    assert t["compensation"][1] == pytest.approx(0.25 * t["tracking"][0], rel=0.2)


def test_diverging_designs_get_infinite_cost_instead_of_aborting(short_case):
    # b0 of the wrong sign: b/b0 = -1 lies outside every stable interval. The amplifier
    # saturation keeps x bounded, but the controller output runs to ~4e3 control units, far
    # beyond the bound set here (the paper's design stays below 4, paper section IV.B).
    cost = ScenarioCost(case=short_case, u_bound=100.0)
    t = cost(np.array([PAPER.wo, PAPER.wo]), np.array([PAPER.wc, PAPER.wc]),
             np.array([PAPER.b0, -PAPER.b0]))
    assert np.isfinite(t["tracking"][0])
    assert not np.isfinite(t["tracking"][1])


def test_constraints_come_from_the_margins_of_the_discrete_design():
    from analysis import ideal_plant, loops, margins

    plant = ideal_plant(PAPER.b0, 2)
    vals = margin_constraints(plant, order=2, h=1e-8)(PAPER.wo, PAPER.wc, PAPER.b0)
    m = margins(loops(PAPER.controller_ss(), plant, frequency_scale=PAPER.wc))
    assert vals["phase_margin_deg"] == pytest.approx(m.phase_margin_deg, rel=1e-6)
    assert vals["ms"] == pytest.approx(m.ms, rel=1e-6)
    assert vals["wo_h"] == pytest.approx(PAPER.wo * 1e-8)


@pytest.mark.slow
def test_linear_plant_tuner_matches_an_independent_grid(short_case):
    """Hysteresis off: the tuner's optimum is at least as good as a fine grid evaluated here."""
    linear = short_case.replace(model=short_case.model.replace(hysteresis=None))
    cost = ScenarioCost(case=linear)
    ref = (PAPER.wo, PAPER.wc, PAPER.b0)
    box = Box(wo=(ref[0] / 2, ref[0] * 2), wc=(ref[1] / 2, ref[1] * 2))
    from analysis import ideal_plant

    spec = TuningSpec(box={"wo": box.wo, "wc": box.wc},
                      weights={"tracking": 1.0, "compensation": 1.0, "noise": 0.0, "effort": 0.0})
    problem = tuning_problem(short_case.replace(plant=ideal_plant(PAPER.b0, 2), tuning=spec))
    freq = margin_constraints(ideal_plant(PAPER.b0, 2), order=2, h=1e-8)

    def values(wo, wc, b0):  # the margins and this cost's own time-domain values
        return {**freq(wo, wc, b0), **cost.time_domain_values(wo, wc, b0)}

    problem = type(problem)(terms=cost, weights=problem.weights, box=box, reference=ref,
                            constraints=problem.constraints, constraints_fn=values)
    res = tune(problem, grid=None, n_spread=1)
    assert res.success, res.solver_status
    # independent fine grid (11 x 11) of the same cost and constraints
    wo = np.geomspace(*box.wo, 11)
    wc = np.geomspace(*box.wc, 11)
    WO, WC = (a.ravel() for a in np.meshgrid(wo, wc, indexing="ij"))
    terms = cost(WO, WC, np.full(WO.size, ref[2]))
    j = problem.combine(terms)
    feas = np.array([all(c.satisfied for c in problem.evaluate_constraints(a, b, ref[2]))
                     for a, b in zip(WO, WC)])
    best = np.argmin(np.where(feas, j, np.inf))
    assert res.cost <= j[best] * (1 + 1e-6)
    # and it lies near the grid's best point (within two grid steps in log space)
    step = np.log(wo[1] / wo[0])
    assert abs(np.log(res.wo / WO[best])) <= 2 * step
    assert abs(np.log(res.wc / WC[best])) <= 2 * step


def test_infeasible_limits_are_reported_as_failure(short_case):
    problem = tuning_problem(short_case.replace(tuning=TuningSpec(limits={"phase_margin_deg": 89.0})))
    res = tune(problem, grid=3, n_spread=0, max_iter=10)
    assert not res.success
    assert res.wo is None and res.constraints == ()
    # no start and no grid point met the constraints (IPOPT itself may stop at max_iter first)
    assert res.infeasible and res.to_dict()["infeasible"] is True


def test_reproducible_for_a_fixed_seed(short_case):
    kw = dict(grid=None, n_spread=0, seed=1, max_iter=3)
    seeded = short_case.replace(tuning=TuningSpec(seed=3))
    a = tune(tuning_problem(seeded), **kw)
    b = tune(tuning_problem(seeded), **kw)
    sa, sb = a.starts[0], b.starts[0]
    assert sa.status == sb.status and np.array_equal(sa.theta, sb.theta) and sa.cost == sb.cost
    assert (a.wo, a.wc, a.cost) == (b.wo, b.wc, b.cost) or not (a.success or b.success)


def test_held_out_ensemble_must_not_repeat_the_cost_ensemble(short_case):
    problem = tuning_problem(short_case, robust=True)
    res = tune(problem, grid=None, n_spread=0, max_iter=3)
    plants, seeds = problem.terms.plants[:2], problem.terms.seeds[:2]
    if res.success:
        with pytest.raises(ValueError, match="repeats"):
            held_out_check(problem, res, plants=plants, seeds=seeds)


@pytest.mark.slow
def test_cli_tune_meets_its_targets_on_the_paper_scenario(capsys, tmp_path):
    """Targets of the honest cost (one fixed yardstick): a converged improvement, every default
    constraint satisfied (u_max <= 4 among them), never worse than the grid, the compensation
    figures against the fixed ideal loop better, and the held-out variations confirming it."""
    rc = main(["tune", "--json", "--quiet", "--out", str(tmp_path)])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    for key in ("wo", "wc", "b0", "cost", "heuristic_cost", "improvement_ratio", "constraints",
                "solver_status", "evaluations", "seconds", "u_max", "figure_factors",
                "comparison", "improvement_ratio_note", "converged"):
        assert key in res
    assert res["converged"] is True
    assert res["solver_status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert res["improvement_ratio"] >= 1.3
    assert res["heuristic_cost"] / res["cost"] == pytest.approx(res["improvement_ratio"])
    assert all(c["satisfied"] for c in res["constraints"])
    assert {"u_peak", "saturated_fraction"} <= {c["name"] for c in res["constraints"]}
    assert res["u_max"] <= 4.0
    f = res["figure_factors"]
    assert f["errors_vs_ideal_pct"]["nominal"] > 1.5 and f["errors_vs_ideal_pct"]["disturbance"] > 1.5
    # the factors are heuristic / tuned of the reported figures
    cmp = res["comparison"]
    assert f["errors_vs_reference_pct"]["nominal"] == pytest.approx(
        cmp["heuristic"]["errors_vs_reference_pct"]["nominal"]
        / cmp["tuned"]["errors_vs_reference_pct"]["nominal"])
    assert res["grid"]["optimizer_beats_grid"] is True
    assert res["held_out"]["improvement_ratio"] >= 1.3
    assert (tmp_path / "result.json").exists() and (tmp_path / "landscape.png").exists()


def test_cli_tune_rejects_a_bad_config(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[tune.limits]\nms = 0.5\n")
    assert main(["tune", "--config", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "tune.limits" in err and "ms" in err
    cfg.write_text("[tune]\nweightz = 1\n")
    assert main(["tune", "--config", str(cfg)]) == 2
    assert "tune.weightz" in capsys.readouterr().err
