"""TOML configuration: defaults, validation messages naming the key path, extensibility."""

import math

import pytest

from adrc_design import LADRCDesign
from adrc_design import config as cfg
from adrc_design.config import ConfigError, default_config, load_config, parse_config


def test_defaults_are_the_paper_design_at_10ns():
    c = default_config()
    assert isinstance(c.design, LADRCDesign)
    assert (c.design.order, c.design.b0, c.design.wo, c.design.h) == (2, 1.78e10, 4e7 / 3, 1e-8)
    assert c.design.wc == pytest.approx(4e7 / 9)
    # the report's default plant: the piezo actuator's small-signal model with the paper's
    # numbers (b = 1.78e10, wn = 4e5/3; the elastic harmonic chosen in sim.actuator)
    assert c.plant.kind == "piezo"
    assert (c.plant.params["b"], c.plant.params["wn"]) == (1.78e10, 4e5 / 3)
    assert c.plant.params["elastic_harmonic"] is True and c.plant.params["hysteresis_slope"] == 0
    assert c.analysis.extra_delay == 0
    assert set(c.to_dict()) >= {"design", "plant", "analysis", "source"}


def test_full_file(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text(
        '[design]\norder = 2\nb0 = 2.0\nwo = 30.0\nwc = 5.0\nh = "continuous"\np_on = "measured"\n'
        '[plant]\nkind = "tf"\nnum = [4.0]\nden = [1, 0.1, 0]\n'
    )
    c = load_config(p)
    assert (c.design.b0, c.design.wo, c.design.wc, c.design.h, c.design.p_on) == (
        2.0, 30.0, 5.0, None, "measured")
    assert c.plant.kind == "tf" and c.plant.params["den"] == [1.0, 0.1, 0.0]
    P = c.plant.lti(c.design)
    assert P.ninputs == 1 and P.noutputs == 1
    assert c.source == str(p)


def test_wc_defaults_to_wo_over_3():
    c = parse_config({"design": {"wo": 300.0}})
    assert c.design.wc == pytest.approx(100.0)


def test_ideal_plant_defaults_follow_design():
    c = parse_config({"design": {"b0": 5.0, "order": 1, "wo": 3.0},
                      "plant": {"kind": "ideal", "b": 7.5}})
    assert c.plant.params == {"b": 7.5, "order": 1}
    P = c.plant.lti(c.design)
    assert P.nstates == 1
    c = parse_config({"design": {"b0": 5.0}, "plant": {"kind": "ideal"}})
    assert c.plant.params == {"b": 5.0, "order": 2}


@pytest.mark.parametrize(
    "data, match",
    [
        ({"desing": {}}, r"unknown table \[desing\]"),
        ({"design": {"w0": 1.0}}, r"unknown key 'design\.w0'"),
        ({"design": {"wo": -1.0}}, r"design\.wo must be > 0"),
        ({"design": {"wo": "fast"}}, r"design\.wo must be a number"),
        ({"design": {"order": 2.5}}, r"design\.order must be an integer"),
        ({"design": {"order": 0}}, r"design\.order must be >= 1"),
        ({"design": {"b0": 0.0}}, r"design\.b0 must be non-zero"),
        ({"design": {"h": "fast"}}, r"design\.h must be a number"),
        ({"design": {"h": 0.0}}, r"design\.h must be > 0"),
        ({"design": {"p_on": "both"}}, r"design\.p_on must be one of"),
        ({"design": {"wc": math.inf}}, r"design\.wc must be finite"),
        ({"plant": {"kind": "piezo-x"}}, r"plant\.kind must be one of"),
        ({"plant": {"kind": "ideal", "num": [1]}}, r"unknown key 'plant\.num'"),
        ({"plant": {"kind": "tf", "num": [1]}}, r"missing key 'plant\.den'"),
        ({"plant": {"kind": "tf", "num": [1], "den": [0, 1]}}, r"plant\.den\[0\]"),
        ({"plant": {"kind": "tf", "num": [1, 2, 3], "den": [1, 1]}}, r"proper"),
        ({"plant": {"kind": "tf", "num": ["a"], "den": [1, 1]}}, r"plant\.num\[0\]"),
        ({"analysis": {"extra_delay": 1}, "design": {"h": "continuous"}},
         r"analysis\.extra_delay needs a discrete design"),
        ({"analysis": {"extra_delay": -1}}, r"analysis\.extra_delay must be >= 0"),
        ({"design": 3}, r"design must be a table"),
    ],
)
def test_errors_name_the_key(data, match):
    with pytest.raises(ConfigError, match=match):
        parse_config(data)


def test_file_errors(tmp_path):
    with pytest.raises(ConfigError, match="cannot read config file"):
        load_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[design\nwo = 1")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)
    unk = tmp_path / "u.toml"
    unk.write_text("[design]\nfoo = 1\n")
    with pytest.raises(ConfigError, match=r"design\.foo.*u\.toml"):
        load_config(unk)
    assert issubclass(ConfigError, ValueError)


def test_registry_extension(monkeypatch):
    # another module registers a table with one line; unknown tables stay errors
    def parse_scenario(table, path, parsed):
        cfg.check_keys(table, ("t_end",), path)
        return {"t_end": cfg.get_number(table, "t_end", path, 5e-4, positive=True),
                "h": parsed["design"].h}

    monkeypatch.setitem(cfg.TABLES, "scenario", parse_scenario)
    c = parse_config({"scenario": {"t_end": 1e-3}})
    assert c.table("scenario") == {"t_end": 1e-3, "h": 1e-8}
    assert parse_config({}).table("scenario")["t_end"] == 5e-4  # defaults when absent
    with pytest.raises(ConfigError, match=r"scenario\.dt"):
        parse_config({"scenario": {"dt": 1}})
    with pytest.raises(ConfigError, match=r"unknown table \[no_such_table\]"):
        parse_config({"no_such_table": {}})
    assert "scenario" in cfg.known_tables()
