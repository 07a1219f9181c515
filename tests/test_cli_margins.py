"""``adrc-design margins`` and ``adrc-design report`` through the dispatcher."""

import json

import pytest

from adrc_design.cli import main
from adrc_design.paper import paper_design

FIELDS = ("closed_loop_stable", "phase_margin_deg", "crossover_rad_s", "gain_margins",
          "delay_margin_s", "ms", "ms_rad_s", "mt", "noise_gain_peak", "b_ratio_stable")


def _json(capsys, *argv):
    assert main(["margins", "--json", *argv]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_fields_and_paper_values(capsys):
    from analysis import ideal_plant, loops, margins


    d = _json(capsys)
    for k in FIELDS:
        assert k in d
    assert d["closed_loop_stable"] is True
    assert [g["kind"] for g in d["gain_margins"]] == ["decrease", "increase"]
    assert all(set(g) >= {"db", "rad_s", "kind"} for g in d["gain_margins"])
    lo, hi = d["b_ratio_stable"]
    assert 0 < lo < 1 < hi
    # the same numbers as the library on the paper design (continuous by default)
    ref = margins(loops(paper_design().controller_ss(), ideal_plant(1.78e10, 2)))
    assert d["phase_margin_deg"] == pytest.approx(ref.phase_margin_deg, rel=1e-9)
    assert d["ms"] == pytest.approx(ref.ms, rel=1e-9)


def test_plant_tf_equals_default_ideal_plant(capsys):
    a = _json(capsys)
    b = _json(capsys, "--plant-tf", "1.78e10", "1,0,0")
    for k in ("phase_margin_deg", "ms", "noise_gain_peak", "delay_margin_s"):
        assert b[k] == pytest.approx(a[k], rel=1e-8)


def test_discrete_and_unstable(capsys):
    d = _json(capsys, "--h", "1e-8")
    assert d["discrete"] is True and d["closed_loop_stable"] is True
    # b = 10 b0 is beyond the increase margin: reported, not an error
    u = _json(capsys, "--b", "1.78e11")
    assert u["closed_loop_stable"] is False and u["b_ratio_stable"] is None
    assert u["delay_margin_s"] is None


def test_text_output(capsys):
    assert main(["margins", "--wo", "3", "--b0", "1"]) == 0
    out = capsys.readouterr().out
    assert "phase margin" in out and "gain margin (decrease)" in out and "stable b/b0" in out


@pytest.mark.parametrize("argv, match", [
    (["--plant-tf", "1,a", "1,0"], "--plant-tf NUM"),
    (["--plant-tf", "1,2,3", "1,0"], "proper"),
    (["--b", "0"], "--b"),
    (["--extra-delay", "1"], "--extra-delay"),
    (["--wo", "-1"], "wo"),
])
def test_bad_input_exits_2(capsys, argv, match):
    assert main(["margins", *argv]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1


def test_report_verb_bad_config(tmp_path, capsys):
    bad = tmp_path / "c.toml"
    bad.write_text("[design]\nwo = -3\n")
    assert main(["report", "--config", str(bad), "--out", str(tmp_path / "r")]) == 2
    assert "design.wo must be > 0" in capsys.readouterr().err


def test_notes_warn_about_unstable_loops_fast_sampling_and_order_mismatch(capsys):
    assert _json(capsys)["notes"] == []
    # wo*h = 10 is outside the documented range (adrc_design.limits): refused, named
    assert main(["margins", "--wo", "1e9", "--h", "1e-8"]) == 2
    assert "--wo * --h must be in [1e-15, 2]" in capsys.readouterr().err
    # b = 56 b0, far beyond the stable b/b0 interval (0.216 ... 4.35): unstable, noted
    d = _json(capsys, "--b", "1e12", "--h", "1e-8")
    assert d["closed_loop_stable"] is False and any("UNSTABLE" in n for n in d["notes"])
    # wo*h = 1.5, inside the range but above 1: the note says so
    d = _json(capsys, "--wo", "1.5e8", "--h", "1e-8")
    assert any("wo*h" in n for n in d["notes"])
    # a first-order plant under a second-order LADRC
    d = _json(capsys, "--plant-tf", "1.78e10", "1,0")
    assert any("relative degree 1" in n for n in d["notes"])
