"""LADRCDesign's python-control systems give the margins of the closed-form references."""

import numpy as np
import pytest

from adrc_design import LADRCDesign
from adrc_design.paper import paper_design
from adrc_design.report.frequency import design_margins
from analysis import ideal_plant, loops, margins


def _vec(m):
    return np.array([m.phase_margin_deg, m.crossover_rad_s, *[g.db for g in m.gain_margins],
                     m.ms, m.mt, m.noise_gain_peak, *m.b_ratio_stable])


@pytest.mark.parametrize("h", [None, 1e-8])
@pytest.mark.parametrize("p_on", ["estimate", "measured"])
def test_design_matches_reference(h, p_on, ladrc_continuous, ladrc_discrete):
    d = paper_design(h=h).replace(p_on=p_on)
    P = ideal_plant(d.b0, 2)
    if h is None:
        K = ladrc_continuous(2, d.b0, d.wo, d.wc, p_on)
    else:
        K, _ = ladrc_discrete(2, d.b0, d.wo, d.wc, h, p_on)
    ref = margins(loops(K, P))
    got = design_margins(d, P)
    assert got.closed_loop_stable and ref.closed_loop_stable
    assert [g.kind for g in got.gain_margins] == [g.kind for g in ref.gain_margins]
    np.testing.assert_allclose(_vec(got), _vec(ref), rtol=1e-7)


@pytest.mark.parametrize("order", [1, 3])
def test_other_orders_match_reference(order, ladrc_continuous):
    d = LADRCDesign(order=order, b0=2.0, wo=30.0, wc=10.0)
    P = ideal_plant(2.0, order)
    ref = margins(loops(ladrc_continuous(order, 2.0, 30.0, 10.0), P))
    got = design_margins(d, P)
    assert got.closed_loop_stable == ref.closed_loop_stable
    np.testing.assert_allclose(got.phase_margin_deg, ref.phase_margin_deg, rtol=1e-7)
    np.testing.assert_allclose(got.ms, ref.ms, rtol=1e-7)
    assert [g.kind for g in got.gain_margins] == [g.kind for g in ref.gain_margins]
