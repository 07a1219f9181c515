"""The README's headline numbers, read from the README and recomputed.

Each figure the README quotes is parsed from its table and compared with a fresh computation at
the precision the README prints, so an edit of either side that breaks the other fails here.
Sources of the computations: the margins of the paper's tuning (paper section IV.A: b0 = 1.78e10,
wo = 4e7/3 rad/s, wc = wo/3) on the ideal plant b/s^2 (:func:`analysis.margins`, whose values
were re-derived independently to 1e-15), and the four error figures of the simulated paper scenario
(:mod:`sim.closed_loop` and :mod:`sim.metrics` on :mod:`adrc_design.paper`).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from adrc_design.paper import paper_actuator, paper_design, paper_hysteresis, paper_scenario
from analysis import ideal_plant, loops, margins
from sim.models import PiezoModel

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")


def _row(label: str) -> list[str]:
    """The cells of the README table row starting with ``label``."""
    for line in README.splitlines():
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]
        if cells and cells[0] == label:
            return cells[1:]
    raise AssertionError(f"README has no table row {label!r}")


def _numbers(cell: str) -> list[str]:
    """The numbers of a cell as printed (text keeps the precision)."""
    return re.findall(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?", cell.replace("−", "-"))


def _same(printed: str, value: float) -> bool:
    """``value`` rounds to the README's ``printed`` number at the precision printed."""
    mant, _, exp = printed.lower().partition("e")
    decimals = len(mant.split(".")[1]) if "." in mant else 0
    step = 10.0 ** ((int(exp) if exp else 0) - decimals)
    return abs(value - float(printed)) <= 0.5 * step * (1 + 1e-9)


@pytest.fixture(scope="module")
def paper_margins():
    plant = ideal_plant(1.78e10, 2)
    out = {}
    for key, h in (("continuous", None), ("discrete", 1e-8)):
        d = paper_design(h=h).replace(wc=None)  # the margins verb's wc = wo/3
        out[key] = margins(loops(d.controller_ss(), plant, frequency_scale=d.wc))
    return out


def test_margin_table(paper_margins):
    for col, key in ((0, "continuous"), (1, "discrete")):
        m = paper_margins[key]
        pm, wx = _numbers(_row("phase margin")[col])
        assert _same(pm, m.phase_margin_deg)
        assert _same(wx, min(c.rad_s for c in m.gain_crossovers))
        dec, inc = _numbers(_row("gain margins (the loop is conditionally stable)")[col])
        assert _same(dec, m.gain_margin_decrease_db) and _same(inc, m.gain_margin_increase_db)
        assert _same(_numbers(_row("delay margin")[col])[0], m.delay_margin_s * 1e9)
        ms, mt = _numbers(_row("Ms / Mt")[col])
        assert _same(ms, m.ms) and _same(mt, m.mt)
        assert _same(_numbers(_row(r"peak \|C S\| (sensor noise → u)")[col])[0], m.noise_gain_peak)
        lo, hi = _numbers(_row("stable b/b0")[col])
        assert _same(lo, m.b_ratio_stable[0]) and _same(hi, m.b_ratio_stable[1])


@pytest.mark.slow
def test_error_figures_of_the_paper_scenario():
    from adrc_design.studies.simulation import gap_spike_pct
    from sim.closed_loop import simulate
    from sim.controllers import DiscreteLADRC
    from sim.metrics import compute_metrics

    d = paper_design(h=1e-8)
    sc = paper_scenario()
    res = simulate(DiscreteLADRC.from_design(d), scenario=sc,
                   model=PiezoModel(paper_actuator(), paper_hysteresis()))
    m = compute_metrics(res, sc, d.wc, order=d.order)
    for fig in ("nominal", "disturbance", "noise"):
        assert _same(_numbers(_row(fig)[0])[0], getattr(m.errors_vs_ideal, fig)), fig
    assert _same(_numbers(_row("max (gap spike, vs r)")[0])[0], gap_spike_pct(res, sc))


@pytest.mark.slow
def test_feedforward_table():
    """The README's error-against-r table with exact and no feedforward, recomputed."""
    from sim.closed_loop import simulate
    from sim.controllers import DiscreteLADRC
    from sim.metrics import compute_metrics

    d = paper_design(h=1e-8)
    sc = paper_scenario()
    for label, source in (("no feedforward", None), ("exact (analytic derivatives)", "exact")):
        res = simulate(DiscreteLADRC.from_design(d, source), scenario=sc,
                       model=PiezoModel(paper_actuator(), paper_hysteresis()), ideal_wc=d.wc)
        m = compute_metrics(res, sc)
        cells = _row(label)
        for i, fig in enumerate(("nominal", "disturbance", "max", "noise")):
            assert _same(_numbers(cells[i])[0], getattr(m.errors_vs_reference, fig)), (label, fig)
        assert _same(_numbers(cells[4])[0], m.u_max), label
