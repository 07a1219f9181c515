"""The Case: one object per positioning problem, the design the one owner of the sample time,
the paper's case and a configuration's case built alike, and no study falling back to the paper."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

from adrc_design.case import Case
from adrc_design.config import DEFAULT_H, parse_config
from adrc_design.paper import paper_case, paper_design, paper_scenario


@pytest.fixture(scope="module")
def paper():
    return paper_case()


def test_the_design_owns_the_sample_time(paper):
    d, sc = paper.design, paper.scenario
    assert paper.h == d.h == sc.h == 1e-8
    with pytest.raises(ValueError, match="design must be discrete"):
        Case(design=paper_design(), scenario=sc)
    # one ulp apart is another sample time: refused, not reconciled with a tolerance
    with pytest.raises(ValueError, match="differs from design.h"):
        Case(design=d, scenario=sc.replace(h=math.nextafter(d.h, 1.0)))
    with pytest.raises(TypeError, match="scenario must be a sim.scenario.Scenario"):
        Case(design=d, scenario="paper")
    with pytest.raises(TypeError, match="design must be an LADRCDesign"):
        Case(design=d.to_dict(), scenario=sc)
    # a new design of another h carries the scenario with it
    other = paper.with_design(d.replace(h=2e-8))
    assert other.scenario.h == other.design.h == 2e-8
    assert other.scenario.n_steps == sc.n_steps // 2 and other.scenario.duration == sc.duration
    assert paper.with_design(d.replace(wo=1e7)).scenario is sc
    with pytest.raises(ValueError, match="must be discrete"):
        paper.with_design(paper_design())


def test_what_a_case_lacks_is_named(paper):
    bare = Case(design=paper.design, scenario=paper.scenario, name="bare")
    with pytest.raises(ValueError, match="'bare' has no time-domain model"):
        bare.require_model()
    with pytest.raises(ValueError, match="'bare' has no baselines"):
        bare.build_baselines()
    with pytest.raises(TypeError, match="baselines must be a callable"):
        bare.replace(baselines="pi")
    with pytest.raises(ValueError, match="name must not be empty"):
        bare.replace(name="")
    with pytest.raises(TypeError, match="is_paper must be a bool"):
        bare.replace(is_paper=1)
    assert bare.is_paper is False and bare.notes == ()


def test_paper_case(paper):
    assert paper.name == "paper" and paper.is_paper
    assert paper.design.to_dict() == paper_design(h=1e-8).to_dict()
    assert repr(paper.scenario) == repr(paper_scenario())
    assert paper.model.hysteresis is not None and paper.model.actuator.u_max == 1.0
    bl = paper.build_baselines()
    # the rule builds the baselines for the case's design and model
    assert bl.wc == paper.design.wc and bl.hysteresis is paper.model.hysteresis
    assert bl.b_nom == paper.model.actuator.b
    assert paper_case(h=2e-8).scenario.h == 2e-8
    d = paper.to_dict()
    assert d["name"] == "paper" and d["is_paper"] is True and d["h"] == 1e-8
    assert d["design"] == paper.design.to_dict() and d["notes"] == []


def _response(plant, w):
    import control

    return np.asarray(control.frequency_response(plant, w).complex).ravel()


def test_the_default_configuration_is_the_paper_case(paper):
    """Config.case of an empty file and paper_case() are the same case, built the same way."""
    case = parse_config({}).case
    assert case.is_paper and case.name == "paper"
    assert case.design.to_dict() == paper.design.to_dict()
    assert repr(case.scenario) == repr(paper.scenario)
    assert case.model.actuator == paper.model.actuator
    ka, kb = case.model.hysteresis.kernel_arrays(), paper.model.hysteresis.kernel_arrays()
    assert np.array_equal(ka.everett, kb.everett)
    w = np.geomspace(1e4, 1e8, 7)
    np.testing.assert_allclose(_response(case.plant, w), _response(paper.plant, w), rtol=1e-12)
    assert case.tuning == paper.tuning
    assert case.population.to_dict() == paper.population.to_dict()


def test_a_configured_case_is_its_own(tmp_path):
    f = tmp_path / "stage.toml"
    f.write_text('[design]\nh = "continuous"\n\n[plant]\nkind = "tf"\nnum = [1.78e10]\n'
                 'den = [1, 0, 1.78e10]\n')
    from adrc_design.config import load_config

    case = load_config(f).case
    assert case.name == "stage" and not case.is_paper
    # a continuous design runs its discrete implementation at the default sample time
    assert case.design.h == case.scenario.h == DEFAULT_H
    # a tf plant simulates its own transfer function (not the paper's actuator), and its
    # baselines are the generic rule's on it
    from adrc_design.baselines import lti_baseline_rule
    from sim.models import LTIModel

    assert isinstance(case.model, LTIModel) and case.notes == () and case.model_missing == ""
    assert case.baselines is lti_baseline_rule
    m = case.model
    for w in (1e4, 1.3e5, 1e6):
        s = 1j * w
        g = complex(m.C @ np.linalg.solve(s * np.eye(m.order) - m.A, m.B)) + m.D
        assert g == pytest.approx(1.78e10 / (s * s + 1.78e10), rel=1e-12)
    assert parse_config({"scenario": {"seed": 3}}).case.is_paper is False


def test_a_measured_case_without_a_model_says_what_to_add(tmp_path):
    """Measured data have no time-domain model: no substitute, one sentence naming the table."""
    import shutil
    from pathlib import Path

    shutil.copy(Path(__file__).resolve().parents[1] / "examples" / "your-stage" / "frd.csv",
                tmp_path / "frd.csv")
    case = parse_config({"plant": {"kind": "frd", "file": "frd.csv"}}, base_dir=tmp_path).case
    assert case.model is None and case.baselines is None
    assert "[plant.simulation]" in case.model_missing and 'model = "identified"' in \
        case.model_missing
    assert len(case.notes) == 1 and case.notes[0].startswith("No time-domain model")
    with pytest.raises(ValueError, match=r"has no time-domain model of its plant: its plant is "
                                         r"measured data .*add \[plant\.simulation\]"):
        case.require_model()


def test_no_generic_entry_point_has_a_default_case():
    """Every study takes the case (or its parts) explicitly: no default to fall back on."""
    from adrc_design.studies import figures, robustness, simulation
    from adrc_design.studies.population import engine, spec
    from adrc_design.studies.tuning import cost

    entry = [(robustness.robustness_study, "case"), (robustness.run_controllers, "scenario"),
             (robustness.run_controllers, "model"), (cost.tuning_problem, "case"),
             (cost.ScenarioCost, "case"), (spec.population_case, "case"),
             (engine.simulate_stages, "case"), (engine.run_population, "case"),
             (simulation.make_controller, "design"), (figures.plot_reference, "scenario"),
             (figures.plot_error_and_control, "order"), (figures.plot_error_comparison, "order")]
    for fn, name in entry:
        p = inspect.signature(fn).parameters[name]
        assert p.default is inspect.Parameter.empty, (fn.__qualname__, name)
