"""The paper's reported figures and how a simulated run compares with them.

The paper (Section IV.B, Fig. 5) reports, with errors divided by the amplitude 0.7:

=============  ==========================  =========
figure         paper's text                value [%]
=============  ==========================  =========
nominal        ~3e-4 / 0.7                 0.043
disturbance    < 2e-4 / 0.7                0.029
max            ~8e-4 / 0.7, one sample at  0.11
               the reference gaps
noise          ~2e-5 / 0.7                 0.003
=============  ==========================  =========

and ``|u| < 1`` except at the discontinuities (``< 4``).

Which of our figures compares with which (see :mod:`sim.metrics`): the nominal, disturbance
and noise figures are of the size of the COMPENSATION error ``y_ideal - y`` (the error against
the reference ``r - y`` is dominated by the designed tracking lag ``2 w / wc`` of the ideal
loop at 20 kHz, ~5.6 %, which no controller of this bandwidth removes), so they are compared with
``errors_vs_ideal``. The paper's max is "for only a sample period" at the one-sample reference
gaps: a spike in ``r - y`` that neither the ideal loop nor the plant follows; it is compared
with :func:`adrc_design.studies.simulation.gap_spike_pct`, the height of that one-sample spike
above its neighbours.

With reference feedforward (``u0 = sum_i k_i (r^(i-1) - z_i) + r^(n)``, exact or previewed
derivatives) the ideal loop is the reference itself: the designed lag is gone and the figures
against ``r`` are the ones to compare (:data:`FIGURE_SOURCES_FEEDFORWARD`). Its max is then the
one-sample gap itself: the derivatives are those of the gap-free trajectory, the P term sees the
held sample, and the loop follows the trajectory, not the hold, so ``r - y`` jumps by
``a w h`` (0.126 % of 0.7) for that sample: the paper's "0.11 % for only a sample period".
"""

from __future__ import annotations

from .constants import PAPER_VALUES

__all__ = ["PAPER_VALUES", "paper_comparison", "FIGURE_SOURCES", "FIGURE_SOURCES_FEEDFORWARD"]

#: which of our figures each paper figure is compared with
FIGURE_SOURCES = {
    "nominal": "errors_vs_ideal_pct.nominal",
    "disturbance": "errors_vs_ideal_pct.disturbance",
    "noise": "errors_vs_ideal_pct.noise",
    "max": "reference_gap_spike_pct",
}

#: which of our figures each paper figure is compared with, for a loop with reference feedforward
FIGURE_SOURCES_FEEDFORWARD = {
    "nominal": "errors_vs_reference_pct.nominal",
    "disturbance": "errors_vs_reference_pct.disturbance",
    "noise": "errors_vs_reference_pct.noise",
    "max": "errors_vs_reference_pct.max",
}


def paper_comparison(metrics, spike_pct: float, feedforward: bool = False) -> dict:
    """Our figures beside the paper's, with the ratio ours / paper.

    Parameters
    ----------
    metrics : sim.metrics.Metrics
        Figures of the run.
    spike_pct : float
        :func:`adrc_design.studies.simulation.gap_spike_pct` of the run.
    feedforward : bool, optional
        The run used reference feedforward: compare the figures against ``r``
        (:data:`FIGURE_SOURCES_FEEDFORWARD`) instead of the compensation error and the gap
        spike (:data:`FIGURE_SOURCES`). Default ``False``.

    Returns
    -------
    dict
        ``{figure: {"ours": ..., "paper": ..., "ratio": ..., "source": ...}}``.
    """
    if feedforward:
        e = metrics.errors_vs_reference
        ours = {"nominal": e.nominal, "disturbance": e.disturbance, "noise": e.noise, "max": e.max}
        sources = FIGURE_SOURCES_FEEDFORWARD
    else:
        ours = {
            "nominal": metrics.errors_vs_ideal.nominal,
            "disturbance": metrics.errors_vs_ideal.disturbance,
            "noise": metrics.errors_vs_ideal.noise,
            "max": float(spike_pct),
        }
        sources = FIGURE_SOURCES
    out = {}
    for k, paper in PAPER_VALUES["errors_pct"].items():
        v = float(ours[k])
        out[k] = {"ours": v, "paper": paper, "ratio": v / paper, "source": sources[k]}
    return out
