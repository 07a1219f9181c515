"""The honest tuning cost: one fixed yardstick, time-domain constraints, what a run reports.

References: the metrics recomputed here from the simulated traces (sim.closed_loop.simulate
and sim.metrics.ideal_closed_loop, independent of ScenarioCost's bookkeeping), and tuning
results whose starts are laid out by hand.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from adrc_design.cli.tune import _failure, _table
from adrc_design.paper import (
    paper_actuator,
    paper_case,
    paper_design,
    paper_hysteresis,
    paper_scenario,
)
from adrc_design.studies.tuning import (
    RobustnessLimits,
    ScenarioCost,
    TunedPoint,
    TuningSpec,
    compare_designs,
    reported_point,
    tune,
    tuning_problem,
)
from sim.closed_loop import PlantVariation, simulate
from sim.controllers import DiscreteLADRC
from sim.metrics import ideal_closed_loop
from sim.models import PiezoModel

PAPER = paper_design(h=1e-8)


@pytest.fixture(scope="module")
def short():
    return paper_scenario(duration=100e-6, reference_noise_windows=((60e-6, 70e-6),),
                          feedback_noise_windows=((80e-6, 90e-6),))


def _case(short, **tuning):
    """The paper's case on the short scenario (with a tuning spec of these fields)."""
    case = paper_case().replace(scenario=short)
    return case.replace(tuning=TuningSpec(**tuning)) if tuning else case


def test_compensation_is_measured_against_one_fixed_ideal_loop(short):
    cost = ScenarioCost(case=_case(short))
    assert cost.ideal_wc == PAPER.wc  # the reference design's, for every design
    wcs = np.array([PAPER.wc, 1.5 * PAPER.wc])
    t = cost(np.full(2, PAPER.wo), wcs, np.full(2, PAPER.b0))
    y_ref = ideal_closed_loop(short.reference_samples(), PAPER.wc, short.h, 2)
    mask = short.window_masks()["nominal"] | short.window_masks()["disturbance"]
    for i, wc in enumerate(wcs):
        res = simulate(DiscreteLADRC.from_design(PAPER.replace(wc=float(wc))), scenario=short,
                       model=PiezoModel(paper_actuator(), paper_hysteresis()))
        want = np.mean((y_ref - res.y)[mask] ** 2) / 0.7**2
        assert t["compensation"][i] == pytest.approx(want, rel=1e-12)
        # the time-domain values: peak |u| and the saturated fraction of the same run
        assert t["u_peak"][i] == pytest.approx(np.max(np.abs(res.u)), rel=1e-15)
        assert t["saturated_fraction"][i] == pytest.approx(np.mean(res.u != res.u_applied))
    np.testing.assert_array_equal(cost.yardstick(), y_ref)


def test_time_domain_values_take_the_worst_member_and_reuse_the_simulation(short):
    plants = (PlantVariation(), PlantVariation(b_scale=0.7))
    cost = ScenarioCost(case=_case(short), plants=plants, seeds=(0, 1))
    t = cost(np.array([PAPER.wo]), np.array([PAPER.wc]), np.array([PAPER.b0]))
    peaks = []
    for p, seed in zip(plants, (0, 1)):
        res = simulate(DiscreteLADRC.from_design(PAPER), scenario=short,
                       model=PiezoModel(paper_actuator(), paper_hysteresis()), plant=p, seed=seed)
        peaks.append(np.max(np.abs(res.u)))
    assert t["u_peak"][0] == pytest.approx(max(peaks), rel=1e-15)
    vals = cost.time_domain_values(PAPER.wo, PAPER.wc, PAPER.b0)
    assert vals["u_peak"] == t["u_peak"][0]
    # an unseen design is simulated on demand
    other = cost.time_domain_values(PAPER.wo, 1.2 * PAPER.wc, PAPER.b0)
    assert math.isfinite(other["u_peak"]) and other["u_peak"] != vals["u_peak"]


def test_peak_u_and_saturation_are_constraints(short):
    problem = tuning_problem(_case(short, limits={"u_max": 0.5}))
    names = [c.name for c in problem.constraints]
    assert names[-2:] == ["u_peak", "saturated_fraction"]
    cv = {c.name: c for c in problem.evaluate_constraints(*problem.reference)}
    # the heuristic's controller output peaks near 1 on this scenario: above the 0.5 asked
    assert cv["u_peak"].value > 0.5 and not cv["u_peak"].satisfied
    assert cv["saturated_fraction"].satisfied and cv["saturated_fraction"].limit == 0.01
    with pytest.raises(ValueError, match="saturated_fraction must be in"):
        RobustnessLimits(saturated_fraction=1.5)
    with pytest.raises(ValueError, match="u_max must be > 0"):
        RobustnessLimits(u_max=-1.0)


def test_feedforward_problem_tunes_for_the_error_against_r(short):
    problem = tuning_problem(_case(short), feedforward="exact")
    assert problem.weights["compensation"] == 0.0 and problem.weights["tracking"] == 1.0
    t = problem.reference_terms()
    # with exact derivatives the designed lag is gone: the error against r is of the size of
    # the compensation error, far below the lag of the loop without feedforward
    lag = tuning_problem(_case(short)).reference_terms()["tracking"]
    assert t["tracking"] < 1e-4 * lag and t["compensation"] < 1e-4 * lag
    assert "feedforward exact" in problem.description


def _stub(success, starts):
    return SimpleNamespace(success=success, starts=starts, wo=None, wc=None, b0=None,
                           cost=math.inf, improvement_ratio=math.nan, solver_status="x")


def test_reported_point_of_a_run_stopped_early(short):
    problem = tuning_problem(_case(short))
    ref = problem.reference_cost
    th = np.array([0.1, -0.05])
    starts = [SimpleNamespace(theta=np.zeros(2), cost=ref * 1.1, feasible=True,
                              status="Maximum_Iterations_Exceeded"),
              SimpleNamespace(theta=th, cost=ref / 2, feasible=True,
                              status="Maximum_Iterations_Exceeded"),
              SimpleNamespace(theta=-th, cost=ref / 4, feasible=False,
                              status="Maximum_Iterations_Exceeded")]
    pt = reported_point(problem, _stub(False, starts))
    assert isinstance(pt, TunedPoint) and not pt.converged
    assert pt.cost == ref / 2 and pt.improvement_ratio == pytest.approx(2.0)
    assert pt.wo == pytest.approx(PAPER.wo * math.exp(0.1)) and pt.b0 == PAPER.b0
    # nothing feasible and better: nothing to report
    assert reported_point(problem, _stub(False, starts[:1] + starts[2:])) is None


def test_a_failed_tune_says_what_failed(short):
    problem = tuning_problem(_case(short, limits={"phase_margin_deg": 89.0}))
    res = tune(problem, grid=2, n_spread=0, max_iter=3)
    assert not res.success and reported_point(problem, res) is None
    out = {**res.to_dict(), "converged": False}
    text = _table(out, _case(short))
    assert text == _failure(out)
    assert text.startswith("tuning failed: no start converged to a feasible design")
    assert "phase_margin_deg" in text  # the heuristic's violated constraint is named
    assert "inf" not in text and "nan" not in text


def test_compare_designs_lists_every_figure_against_one_yardstick(short):
    problem = tuning_problem(_case(short))
    pt = TunedPoint(PAPER.wo * 1.5, PAPER.wc, PAPER.b0, 1.0, 2.2, True, "Solve_Succeeded")
    cmp = compare_designs(problem, pt)
    d = cmp.to_dict()
    for who in ("heuristic", "tuned"):
        for block in ("errors_vs_reference_pct", "errors_vs_ideal_pct"):
            assert set(d[who][block]) == {"nominal", "disturbance", "max", "noise"}
        assert d[who]["ms"] > 1 and d[who]["b_ratio_stable"][0] < 1 < d[who]["b_ratio_stable"][1]
    # both measured against the heuristic's ideal loop: recompute the tuned nominal figure
    res = simulate(DiscreteLADRC.from_design(PAPER.replace(wo=pt.wo)), scenario=short,
                   model=PiezoModel(paper_actuator(), paper_hysteresis()))
    y_ref = ideal_closed_loop(short.reference_samples(), PAPER.wc, short.h, 2)
    nominal = short.window_masks()["nominal"]
    want = 100 * np.max(np.abs(y_ref - res.y)[nominal]) / 0.7
    assert d["tuned"]["errors_vs_ideal_pct"]["nominal"] == pytest.approx(want, rel=1e-12)
    f = cmp.figure_factors["errors_vs_ideal_pct"]["nominal"]
    assert f == pytest.approx(d["heuristic"]["errors_vs_ideal_pct"]["nominal"] / want, rel=1e-12)
    assert "the same for every design" in cmp.yardstick


@pytest.mark.slow
def test_cli_reports_the_best_point_of_a_run_stopped_early(tmp_path, capsys):
    """max_iter = 2 from the heuristic: IPOPT stops early; the CLI reports its feasible, better
    point, flagged as not converged, with every figure of both designs (exit 0)."""
    import json

    from adrc_design.cli import main

    cfg = tmp_path / "q.toml"
    cfg.write_text("[tune]\ngrid = 0\nstarts = 0\nmax_iter = 2\n")
    assert main(["tune", "--config", str(cfg), "--json", "--quiet"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["success"] is False and res["converged"] is False
    assert res["solver_status"] == "Maximum_Iterations_Exceeded"
    assert res["cost"] < res["heuristic_cost"] and res["improvement_ratio"] > 1.0
    assert all(c["satisfied"] for c in res["constraints"]) and res["u_max"] <= 4.0
    assert res["comparison"]["tuned"]["wo"] == res["wo"]
    assert main(["tune", "--config", str(cfg), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "NOT CONVERGED" in text and "vs fixed ideal, nominal" in text and "nan" not in text
    # the exact discrete gains: their yardstick sees the held reference (ZOH)
    assert main(["tune", "--config", str(cfg), "--json", "--quiet",
                 "--controller-tuning", "discrete"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert "exact discrete controller gains" in res["problem"]
    assert "ZOH of the samples" in res["comparison"]["yardstick"]


@pytest.mark.parametrize("wo, wc", [(2.4e7, 4.4e6), (1e8, 4e6), (2.5e7, 1.3e7)])
def test_constraint_margins_are_the_full_margins(wo, wc):
    """The tuner's constraints come from margins(extras=False): the values it reads are those
    of the full analysis (computed by the same code, the extras left out)."""
    from analysis import loops, margins

    from adrc_design.studies.tuning import margin_constraints

    case = paper_case()
    d = case.design.replace(wo=wo, wc=wc)
    full = margins(loops(d.controller_ss(), case.plant, frequency_scale=wc), points_per_decade=100)
    lean = margins(loops(d.controller_ss(), case.plant, frequency_scale=wc), points_per_decade=100,
                   extras=False)
    for k in ("closed_loop_stable", "phase_margin_deg", "gain_margin_decrease_db",
              "gain_margin_increase_db", "ms", "noise_gain_peak", "reliable"):
        assert getattr(lean, k) == getattr(full, k), k
    assert math.isnan(lean.mt) and lean.b_ratio_stable is None and full.b_ratio_stable
    values = margin_constraints(case.plant, order=2, h=d.h)(wo, wc, d.b0)
    assert values["ms"] == full.ms and values["phase_margin_deg"] == full.phase_margin_deg
