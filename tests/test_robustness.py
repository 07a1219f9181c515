"""Robustness study and the comparison: LADRC against the baselines of
adrc_design.baselines on the paper scenario, nominal and drifted (controllers keep their tuning
and the inverse feedforward its nominal model). Figures: compensation error vs the ideal loop,
% of 0.7 (sim.metrics)."""

import json
import math

import numpy as np
import pytest

from adrc_design.case import Case
from adrc_design.paper import paper_actuator, paper_case, paper_design, paper_scenario
from adrc_design.paper.constants import ROBUSTNESS_SWEEPS
from adrc_design.studies.robustness import RobustnessStudy, robustness_study
from adrc_design.studies.simulation import CONTROLLER_NAMES, make_controller

FIGS = ("nominal", "disturbance", "max", "noise")


@pytest.fixture(scope="module")
def study():
    return robustness_study(paper_case(), controllers=("ladrc", "pi", "inverse-pi", "inverse-pid"),
                            sweeps={"hysteresis_scale": (1.2,), "b_scale": (0.7, 1.3)})


def test_ladrc_beats_both_baselines(study):
    """The two PI baselines (PI by the documented rule; nominal inverse + the same PI) are
    beaten on every figure by more than a factor 10 on the paper scenario."""
    for name in ("pi", "inverse-pi"):
        for fig in FIGS:
            lad = study.run("ladrc", "hysteresis_scale", 1.0).figure(fig)
            other = study.run(name, "hysteresis_scale", 1.0).figure(fig)
            assert lad < 0.1 * other, (name, fig, lad, other)


def test_drift_degrades_the_model_based_baseline_more(study):
    """Under +20 % hysteresis drift the inverse-feedforward baseline's nominal error grows while
    LADRC's does not (relative degradation). LADRC keeps its tuning and moves < 5 %.
    With the PI's resonant loop dominating the inverse-PI error (~8 %), its growth is small
    (~1 %); with the calibrated pole-placed PID the same inversion degrades by > 2x."""
    lad = study.curve("ladrc", "hysteresis_scale", "nominal")[1]
    # values are sorted: [1.0, 1.2]
    assert abs(lad[1] - lad[0]) < 0.05 * lad[0]
    # relative degradation (an absolute comparison of errors 3000x apart could not fail): the
    # model-based baseline gets worse with the drift, LADRC does not. What the model shows: the
    # inverse-PI's growth is small (~1.4 %, its PI's resonant loop dominates); with a calibrated
    # pole-placed PID the same inversion degrades by > 2x.
    assert study.degradation("inverse-pi", "hysteresis_scale", 1.2) > 1.0
    assert study.degradation("ladrc", "hysteresis_scale", 1.2) <= 1.0
    assert study.degradation("inverse-pid", "hysteresis_scale", 1.2) > 2.0
    assert abs(study.degradation("ladrc", "hysteresis_scale", 1.2) - 1) < 0.05
    # disturbance rejection of LADRC is untouched by the drift
    assert study.degradation("ladrc", "hysteresis_scale", 1.2, "disturbance") == \
        pytest.approx(1.0, abs=0.01)


def test_b_mismatch(study):
    """±30 % b mismatch: LADRC stays below the 0.1 % mark in the nominal window (the comparison's
    bound for the paper tuning); its disturbance error scales roughly like 1/b (less control
    authority per unit of estimate)."""
    x, y = study.curve("ladrc", "b_scale", "nominal")
    assert list(x) == [0.7, 1.0, 1.3]
    assert np.all(y < 0.1)
    _, yd = study.curve("ladrc", "b_scale", "disturbance")
    assert yd[0] > yd[1] > yd[2]


def test_table_dict_and_plot(study):
    header, rows = study.table("nominal")
    assert header == ["parameter", "value", "ladrc", "pi", "inverse-pi", "inverse-pid"]
    assert len(rows) == 2 + 3  # hysteresis_scale (1.0, 1.2), b_scale (0.7, 1.0, 1.3)
    assert rows[0][:2] == ["hysteresis_scale", "1"]
    assert float(rows[0][2]) == pytest.approx(study.run("ladrc", "hysteresis_scale", 1.0)
                                              .figure("nominal"), rel=1e-3)
    md = study.markdown("nominal").splitlines()
    assert md[0] == "| " + " | ".join(header) + " |" and len(md) == 2 + len(rows)
    d = json.loads(json.dumps(study.to_dict(), allow_nan=False))
    assert d["sweeps"]["b_scale"]["values"] == [0.7, 1.0, 1.3]
    assert len(d["sweeps"]["b_scale"]["ladrc"]["nominal"]) == 3
    assert d["baselines"]["pi"]["rule"] == "decay"
    fig = study.plot(metrics=("nominal", "u_rms"))
    axes = fig.axes
    assert len(axes) == 2 * 2
    assert axes[0].get_yscale() == "log" and axes[1].get_yscale() == "linear"
    assert len(axes[0].lines) >= 4


def test_divergence_is_recorded_not_fatal():
    """b/b0 = 10 lies beyond the paper design's stable interval (0.216 ... 4.35 at h = 10 ns):
    without the amplifier limit that row diverges, the nominal one does not; the study records
    the time and signal of the diverging row and keeps the others."""
    case = paper_case()
    case = case.replace(scenario=paper_scenario(duration=30e-6),
                        model=case.model.replace(actuator=paper_actuator(u_max=math.inf)))
    st = robustness_study(case, controllers=("ladrc",), sweeps={"b_scale": (10.0,)})
    bad = st.run("ladrc", "b_scale", 10.0)
    good = st.run("ladrc", "b_scale", 1.0)
    assert bad.metrics is None and "diverged" in bad.diverged and " µs" in bad.diverged
    # when: the time of the same run's own divergence error, in µs (a 30 µs run)
    from sim.closed_loop import SimulationDivergedError, simulate

    with pytest.raises(SimulationDivergedError) as exc:
        simulate(make_controller("ladrc", case.design), scenario=case.scenario, model=case.model,
                 plant=bad.plant, ideal_wc=float(case.design.wc))
    assert bad.diverged == exc.value.summary()
    assert f"at t = {exc.value.time * 1e6:g} µs (" in bad.diverged and exc.value.signal in bad.diverged
    assert good.metrics is not None and math.isfinite(good.figure("nominal"))
    assert math.isnan(bad.figure("nominal"))
    assert st.table()[1][1][1:] == ["10", "diverged"]
    assert isinstance(st, RobustnessStudy)


def test_bad_input():
    case = paper_case()
    with pytest.raises(ValueError, match="controllers must be from"):
        robustness_study(case, controllers=("lqr",), sweeps=ROBUSTNESS_SWEEPS)
    with pytest.raises(ValueError, match="sweep parameter"):
        robustness_study(case, controllers=("ladrc",), sweeps={"temperature": (1.0,)})
    with pytest.raises(ValueError, match="hysteresis_scale must be > 0"):
        robustness_study(case, controllers=("ladrc",), sweeps={"hysteresis_scale": (0.0,)})
    with pytest.raises(ValueError, match="sweeps must not be empty"):
        robustness_study(case, controllers=("ladrc",), sweeps={})
    with pytest.raises(TypeError, match="case must be an adrc_design.case.Case"):
        robustness_study(paper_design(h=1e-8), controllers=("ladrc",), sweeps=ROBUSTNESS_SWEEPS)
    with pytest.raises(ValueError, match="controller must be one of"):
        make_controller("lqr", paper_design(h=1e-8))
    with pytest.raises(ValueError, match="is a baseline: pass the case's baselines"):
        make_controller("pi", paper_design(h=1e-8))
    assert CONTROLLER_NAMES[0] == "ladrc"


def test_the_study_needs_what_it_simulates():
    """No fallback to the paper's objects: a case without a time-domain model or without a
    baseline rule is refused, naming what is missing."""
    case = paper_case()
    bare = Case(design=case.design, scenario=case.scenario, name="bare")
    with pytest.raises(ValueError, match="'bare' has no time-domain model"):
        robustness_study(bare, controllers=("ladrc",), sweeps={"b_scale": (1.1,)})
    no_rule = bare.replace(model=case.model)
    with pytest.raises(ValueError, match="'bare' has no baselines"):
        robustness_study(no_rule, controllers=("ladrc", "pi"), sweeps={"b_scale": (1.1,)})
