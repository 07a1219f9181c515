"""The generic tuner (casadi/IPOPT multi-start, grid check, Pareto sweep) on analytic costs.

Every reference optimum here is a closed form derived in the test: for a cost
``w1 (a/q)^p + w2 (q/a)^p`` the minimum is at ``q = a (w1/w2)^(1/(2p))``.
"""

import math

import numpy as np
import pytest

from adrc_design.studies.tuning import (
    Box,
    Constraint,
    TuningProblem,
    grid_search,
    pareto_front,
    tune,
)

WO_REF, WC_REF, B0 = 1.0e6, 2.0e5, 1.0


def separable_terms(wo, wc, b0):
    # closed-form optimum: wc* = WC_REF (w_track / w_soft)^(1/4), wo* = WO_REF (w_slow / w_noise)^(1/2)
    return {
        "track": (WC_REF / wc) ** 2,
        "soft": (wc / WC_REF) ** 2,
        "slow": WO_REF / wo,
        "noise": wo / WO_REF,
    }


def make_problem(weights, constraints=(), box=None, terms=separable_terms):
    def cons(wo, wc, b0):
        return {"k_ratio": wo / wc, "wo": wo}

    return TuningProblem(
        terms=terms,
        weights=weights,
        box=box or Box(wo=(1e5, 1e8), wc=(1e4, 1e7)),
        reference=(WO_REF, WC_REF, B0),
        constraints=tuple(constraints),
        constraints_fn=cons if constraints else None,
    )


def test_finds_the_closed_form_optimum():
    w = {"track": 16.0, "soft": 1.0, "slow": 9.0, "noise": 1.0}
    res = tune(make_problem(w), grid=5, n_spread=1)
    assert res.success, res.solver_status
    assert res.wc == pytest.approx(WC_REF * (16.0 / 1.0) ** 0.25, rel=1e-3)
    assert res.wo == pytest.approx(WO_REF * (9.0 / 1.0) ** 0.5, rel=1e-3)
    # cost at the optimum: 2 sqrt(w1 w2) per pair, divided by the reference terms (all 1)
    assert res.cost == pytest.approx(2 * math.sqrt(16.0) + 2 * math.sqrt(9.0), rel=1e-6)
    assert res.improvement_ratio == pytest.approx(sum(w.values()) / res.cost)


def test_active_constraint_is_respected_and_reported():
    # unconstrained optimum wo* = 3 WO_REF; a ceiling at 2 WO_REF must be active
    w = {"track": 1.0, "soft": 1.0, "slow": 9.0, "noise": 1.0}
    res = tune(make_problem(w, [Constraint("wo", "max", 2.0 * WO_REF)]), grid=5, n_spread=1)
    assert res.success
    assert res.wo == pytest.approx(2.0 * WO_REF, rel=1e-4)
    (c,) = res.constraints
    assert c.name == "wo" and c.satisfied and c.value <= c.limit * (1 + 1e-6)
    assert res.active_constraints == ("wo",) and res.at_bounds == ()


def test_optimum_on_the_box_edge_is_reported():
    # unconstrained optimum wo* = 3 WO_REF lies outside a box ending at 2 WO_REF
    w = {"track": 1.0, "soft": 1.0, "slow": 9.0, "noise": 1.0}
    box = Box(wo=(1e5, 2.0 * WO_REF), wc=(1e4, 1e7))
    res = tune(make_problem(w, box=box), grid=None, n_spread=0)
    assert res.success
    assert res.wo == pytest.approx(2.0 * WO_REF, rel=1e-6)
    assert res.at_bounds == ("wo",) and res.to_dict()["at_bounds"] == ["wo"]


def test_infeasible_constraints_are_reported_as_failure():
    # k = wo/wc <= 1e8/1e4 = 1e4 everywhere in the box: k >= 1e5 cannot hold
    w = {"track": 1.0, "soft": 1.0}
    res = tune(make_problem(w, [Constraint("k_ratio", "min", 1e5)]), grid=4, n_spread=1)
    assert not res.success
    assert res.solver_status == "Infeasible_Problem_Detected"
    assert res.infeasible
    assert res.wo is None and res.wc is None and res.constraints == ()
    assert not res.grid.any_feasible
    assert res.to_dict()["wo"] is None


def rippled_terms(wo, wc, b0):
    # a bowl with ripples: several local minima along log(wc), so a single start can stall
    x = np.log(wc / WC_REF)
    y = np.log(wo / WO_REF)
    return {"bowl": 1.0 + (x - 1.3) ** 2 + 0.5 * y**2 + 0.6 * np.sin(4.0 * x) ** 2}


def test_optimizer_is_never_worse_than_the_grid_check():
    p = make_problem({"bowl": 1.0}, terms=rippled_terms)
    res = tune(p, grid=7, n_spread=2, seed=3)
    assert res.success
    assert res.beats_grid is True
    assert res.cost <= res.grid.best_cost


def test_grid_check_is_one_batch_and_matches_direct_evaluation():
    p = make_problem({"bowl": 1.0}, terms=rippled_terms)
    g = grid_search(p, (4, 3))
    WO, WC = np.meshgrid(g.wo, g.wc, indexing="ij")
    direct = rippled_terms(WO, WC, B0)["bowl"] / rippled_terms(WO_REF, WC_REF, B0)["bowl"]
    np.testing.assert_allclose(g.cost, direct, rtol=1e-12)
    assert g.best_cost == pytest.approx(direct.min())


def test_reproducible_for_a_fixed_seed():
    p = make_problem({"bowl": 1.0}, terms=rippled_terms)
    a = tune(p, grid=4, n_spread=2, seed=7)
    b = tune(p, grid=4, n_spread=2, seed=7)
    assert (a.wo, a.wc, a.cost, a.evaluations) == (b.wo, b.wc, b.cost, b.evaluations)


def test_pareto_front_is_monotone_in_the_swept_weight():
    # sweeping the weight of "soft" (penalty on large wc) trades it against "track"
    p = make_problem({"track": 1.0, "soft": 1.0, "slow": 1.0, "noise": 1.0})
    front = pareto_front(p, "track", "soft", [0.25, 1.0, 4.0])
    assert np.all(np.isfinite(front.x))
    # more weight on "soft" -> smaller soft term, larger track term (closed form: wc ∝ w^(-1/4))
    assert np.all(np.diff(front.y) < 0) and np.all(np.diff(front.x) > 0)
    np.testing.assert_allclose(front.wc, WC_REF * np.array([0.25, 1.0, 4.0]) ** -0.25, rtol=1e-3)


def test_interrupt_propagates_cleanly():
    calls = {"n": 0}

    def terms(wo, wc, b0):
        calls["n"] += 1
        if calls["n"] > 3:
            raise KeyboardInterrupt
        return separable_terms(wo, wc, b0)

    with pytest.raises(KeyboardInterrupt):
        tune(make_problem({"track": 1.0, "soft": 1.0}, terms=terms), grid=None, n_spread=0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(box=Box(wo=(1e5, 1e8), wc=(1e4, 1e7)), weights={"track": -1.0}), "weights"),
        (dict(box=Box(wo=(1e5, 1e8), wc=(1e4, 1e7)), weights={"track": 0.0}), "at least one"),
        (dict(box=Box(wo=(2e6, 1e8), wc=(1e4, 1e7)), weights={"track": 1.0}), "outside the box"),
    ],
)
def test_invalid_problems_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        TuningProblem(terms=separable_terms, reference=(WO_REF, WC_REF, B0), **kwargs)


@pytest.mark.parametrize("bounds", [(0.0, 1.0), (2.0, 1.0), (1.0, math.inf), (math.nan, 1.0)])
def test_invalid_box_raises(bounds):
    with pytest.raises(ValueError, match="Box.wo"):
        Box(wo=bounds, wc=(1.0, 2.0))


def test_weight_naming_an_unknown_term_raises():
    p = make_problem({"nope": 1.0})
    with pytest.raises(ValueError, match="nope"):
        p.reference_terms()


def test_the_result_does_not_depend_on_the_workers():
    """Starts and grid constraints in forked worker processes give the result of one process:
    each start is a function of its starting point alone."""

    w = {"track": 16.0, "soft": 1.0, "slow": 9.0, "noise": 1.0}
    cons = [Constraint("k_ratio", "min", 3.0)]
    one = tune(make_problem(w, cons), grid=4, n_spread=3, workers=1)
    two = tune(make_problem(w, cons), grid=4, n_spread=3, workers=2)
    assert (one.wo, one.wc, one.cost, one.solver_status) == (two.wo, two.wc, two.cost,
                                                               two.solver_status)
    assert [s.theta.tolist() for s in one.starts] == [s.theta.tolist() for s in two.starts]
    assert np.array_equal(one.path, two.path)
    assert np.array_equal(one.grid.feasible, two.grid.feasible) and not one.grid.feasible.all()
    assert one.evaluations == two.evaluations  # every start's designs counted, in any process
    with pytest.raises(ValueError, match="workers must be an integer >= 1"):
        tune(make_problem(w), grid=None, workers=0)
    import multiprocessing

    assert not multiprocessing.active_children()  # the workers are gone


def test_cli_progress_is_one_write_per_line(monkeypatch):
    """The starts report from forked processes sharing stderr: a line written in two pieces (the
    text, then the newline, as print does) interleaves with the other processes' lines."""
    import io
    import sys

    from adrc_design.cli.tune import _progress

    writes = []

    class Recorder(io.StringIO):
        def write(self, s):
            writes.append(s)
            return len(s)

    monkeypatch.setattr(sys, "stderr", Recorder())
    show = _progress(False)
    show("start 1/5 from θ = [0. 0.]")
    show("start 2/5")
    assert len(writes) == 2  # one write per line, the newline in it
    assert writes[0].startswith("[tune") and writes[0].endswith("] start 1/5 from θ = [0. 0.]\n")
    assert writes[1].endswith("] start 2/5\n")
    _progress(True)("quiet")
    assert len(writes) == 2


def test_no_start_is_run_twice():
    """Weights that put the optimum on the reference make the grid's best its centre, the
    heuristic start itself: one IPOPT run from there, not two (closed form: all weights 1 give
    wo* = WO_REF, wc* = WC_REF). The Pareto sweep's first point likewise starts once."""
    w = {"track": 1.0, "soft": 1.0, "slow": 1.0, "noise": 1.0}
    box = Box(wo=(WO_REF / 10, WO_REF * 10), wc=(WC_REF / 10, WC_REF * 10))  # centred
    res = tune(make_problem(w, box=box), grid=3, n_spread=0)
    assert res.grid.best_wo == pytest.approx(WO_REF, rel=1e-12)
    assert res.grid.best_wc == pytest.approx(WC_REF, rel=1e-12)
    assert len(res.starts) == 1
    assert res.wo == pytest.approx(WO_REF, rel=1e-6) and res.wc == pytest.approx(WC_REF, rel=1e-6)
    # the grid's best elsewhere: a start of its own
    off = tune(make_problem({**w, "track": 1e4}, box=box), grid=3, n_spread=0)
    assert len(off.starts) == 2
