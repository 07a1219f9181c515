"""Time-domain figures of a case's run (the paper's Fig. 3, 4 and 5 for any case) and of the
controller comparison.

Every function takes ``ax=None`` (then it makes a new :class:`matplotlib.figure.Figure`, never
pyplot state) and returns the figure; nothing calls ``plt.show()``. matplotlib is imported
inside the functions only.

* :func:`plot_reference` - Fig. 3, the test reference (segments and one-sample gaps marked);
* :func:`plot_hysteresis_compensation` - Fig. 4: (a) the hysteresis loop along the closed-loop
  run (the piezo's internal ``v -> x``, or a plant's input hysteresis ``u_in -> v``), (b) the
  nearly linear closed-loop map ``r -> y``;
* :func:`plot_error_and_control` - Fig. 5: error and control effort over time with the events
  marked (input disturbances, noise windows, reference gaps);
* :func:`plot_error_comparison` - the compensation error of several controllers over time.
"""

from __future__ import annotations

import math

import numpy as np

from sim.metrics import ideal_closed_loop
from sim.scenario import time_unit

__all__ = [
    "plot_reference",
    "plot_hysteresis_compensation",
    "plot_error_and_control",
    "plot_error_comparison",
    "mark_events",
    "lag_verdict",
]


def _new(nrows=1, ncols=1, figsize=(8.0, 3.5), **kw):
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    return fig, axes


def _axes(ax, n: int, **new_kw):
    """``n`` axes: the given ones (one Axes or a sequence) or a new figure's."""
    if ax is None:
        fig, axes = _new(**new_kw)
        return fig, list(axes.ravel())
    axes = list(np.ravel(np.asarray(ax, dtype=object)))
    if len(axes) != n:
        raise ValueError(f"ax must hold {n} axes, got {len(axes)}")
    return axes[0].figure, axes


def _run_boundaries(scenario) -> tuple:
    """The reference's boundaries inside the run (a periodic reference lists more)."""
    return tuple(t for t in scenario.boundaries if t <= scenario.duration)


def _time_axis(scenario) -> tuple[str, float]:
    """The unit of a figure's time axis, from the run's duration (µs for 500 µs, ms for 100 ms)."""
    return time_unit(scenario.duration)


def _span_text(seconds: float) -> str:
    """A duration in its own unit: "0.5 µs", "100 µs", "2 ms"."""
    unit, factor = time_unit(seconds)
    return f"{seconds * factor:g} {unit}"


def mark_events(ax, scenario, *, label: bool = True, factor: float | None = None) -> None:
    """Mark a scenario's events on a time axis.

    Input-disturbance steps (red dashed lines), output-disturbance steps (red dash-dot
    lines), reference-noise windows (blue shading),
    feedback-noise windows (orange shading; both sources where they overlap) and the segment
    boundaries with the one-sample reference gaps (grey dotted lines).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes to draw on; its time axis is in s times ``factor``.
    scenario : sim.scenario.Scenario
        The scenario whose disturbance times, noise windows and segment boundaries (in s)
        are drawn. Noise windows are drawn only when ``scenario.noise_amplitude > 0``.
    label : bool, optional
        Give the first mark of each kind a legend label (default ``True``); ``False`` for
        further axes of the same figure.
    factor : float, optional
        Seconds to the axis unit (``1e6`` for µs); default the unit this module's figures
        choose from the run's duration (:func:`sim.scenario.time_unit` of
        ``scenario.duration``).

    Returns
    -------
    None
        The marks are added to ``ax`` in place.
    """
    us = _time_axis(scenario)[1] if factor is None else float(factor)
    first = {"d": True, "do": True, "gap": True, "nr": True, "nf": True}

    def lab(key, text):
        if label and first[key]:
            first[key] = False
            return text
        return None

    for t, level in scenario.input_disturbance:
        ax.axvline(t * us, color="tab:red", ls="--", lw=0.8,
                   label=lab("d", "input disturbance step"))
    for t, level in scenario.output_disturbance:
        ax.axvline(t * us, color="tab:red", ls="-.", lw=0.8,
                   label=lab("do", "output disturbance step"))
    bounds = _run_boundaries(scenario)
    # a boundary at t = 0 alone (a sine's start from rest) sits on the axis: no legend entry
    first["gap"] = first["gap"] and any(t > 0 for t in bounds)
    for t in bounds:
        ax.axvline(t * us, color="0.5", ls=":", lw=0.8,
                   label=lab("gap", "segment boundary / reference gap" if scenario.reference_gaps
                             else "segment boundary"))
    if scenario.noise_amplitude > 0:
        for a, b in scenario.reference_noise_windows:
            ax.axvspan(a * us, b * us, color="tab:blue", alpha=0.12, lw=0,
                       label=lab("nr", "reference noise"))
        for a, b in scenario.feedback_noise_windows:
            ax.axvspan(a * us, b * us, color="tab:orange", alpha=0.12, lw=0,
                       label=lab("nf", "feedback noise"))


def _noise_overlaps(scenario):
    """Intervals (s) where reference and feedback noise are both on."""
    if scenario.noise_amplitude <= 0:
        return []
    out = []
    for a, b in scenario.reference_noise_windows:
        for c, d in scenario.feedback_noise_windows:
            lo, hi = max(a, c), min(b, d)
            if hi > lo:
                out.append((lo, hi))
    return out


def _event_handles(ax, scenario):
    """Legend handles/labels of ``ax`` plus one entry for the windows with both noises on.

    The overlap is drawn as the two shadings stacked (no extra artist, so the axes keep one
    patch per window); its legend key is the same stack of two patches, so it looks the
    same as in the plot.
    """
    from matplotlib.patches import Patch

    handles, labels = ax.get_legend_handles_labels()
    if _noise_overlaps(scenario):
        handles.append((Patch(color="tab:blue", alpha=0.12, lw=0),
                        Patch(color="tab:orange", alpha=0.12, lw=0)))
        labels.append("reference + feedback noise")
    return handles, labels


def lag_verdict(lag_pct: float, compensation_pct: float) -> str:
    """Which part of the tracking error ``r - y`` is larger, from the two parts' figures.

    ``r - y = (r - y_ideal) + (y_ideal - y)``: the designed lag of the ideal loop plus the
    compensation error. One dominates when its figure is at least twice the other's; the
    phrase always quotes both.

    Parameters
    ----------
    lag_pct : float
        A figure (peak ``|r - y_ideal|``, % of the error scale) of the designed lag.
    compensation_pct : float
        The same figure of the compensation error ``y_ideal - y`` over the same samples.

    Returns
    -------
    str
        E.g. ``"the designed lag r − y_ideal dominates: peak 5.5 % against 0.07 %"``; for
        non-finite figures, ``"designed lag r − y_ideal: peak nan %, compensation error
        y_ideal − y: peak 0.1 %"``.
    """
    lag, comp = float(lag_pct), float(compensation_pct)
    both = f"peak {lag:.3g} % against {comp:.3g} %"
    if math.isfinite(lag) and math.isfinite(comp):
        if lag >= 2 * comp:
            return f"the designed lag r − y_ideal dominates: {both}"
        if comp >= 2 * lag:
            return (f"the compensation error y_ideal − y dominates: peak {comp:.3g} % against "
                    f"{lag:.3g} % of the designed lag")
        return (f"designed lag r − y_ideal and compensation error alike: peak {lag:.3g} % and "
                f"{comp:.3g} %")
    return (f"designed lag r − y_ideal: peak {lag:.3g} %, compensation error y_ideal − y: peak "
            f"{comp:.3g} %")


_SUPERSCRIPT = str.maketrans("0123456789", "⁰¹²³⁴⁵⁶⁷⁸⁹")


def _ideal_loop(order: int) -> str:
    """``ω_cⁿ/(s+ω_c)ⁿ`` with the order as a superscript."""
    n = str(int(order)).translate(_SUPERSCRIPT)
    return f"ω_c{n}/(s+ω_c){n}"


def plot_reference(scenario, ax=None):
    """Fig. 3: the test reference of a scenario, its segment boundaries dotted.

    Segments are named when the reference names them (a ``segment_names`` attribute, one name
    per boundary); the title gives the amplitude, the frequency of a periodic reference and
    whether the boundaries hold one-sample gaps. Time in the unit the duration reads best in
    (:func:`sim.scenario.time_unit`: µs for 500 µs, ms for 100 ms).

    Parameters
    ----------
    scenario : sim.scenario.Scenario
        The scenario whose reference samples are drawn.
    ax : Axes, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    sc = scenario
    fig, (a,) = _axes(ax, 1, figsize=(8.0, 3.2))
    unit, us = _time_axis(sc)
    t = sc.time() * us
    r = sc.reference_samples()
    a.plot(t, r, lw=0.9, color="k")
    for tb in _run_boundaries(sc):
        a.axvline(tb * us, color="0.5", ls=":", lw=0.8)
    names = tuple(getattr(sc.reference, "segment_names", ()))
    bounds = list(_run_boundaries(sc)) + [sc.duration]
    for name, lo, hi in zip(names, bounds[:-1], bounds[1:]):
        a.text(0.5 * (lo + hi) * us, 0.95, name, ha="center", va="top", fontsize="small",
               transform=a.get_xaxis_transform())
    peak = float(np.max(np.abs(r))) if r.size else 0.0
    a.set_ylim(*((-1.05, 1.05) if peak <= 1.0 else (-1.05 * peak, 1.05 * peak)))
    a.set_xlim(0, sc.duration * us)
    a.set_xlabel(f"t [{unit}]")
    a.set_ylabel("reference r [ref. units]")
    freq = getattr(sc.reference, "frequency", None)
    what = f"amplitude {sc.amplitude:g}" + (f", {freq / 1e3:g} kHz" if freq is not None else "")
    gaps = " (one-sample gaps)" if sc.reference_gaps else ""
    a.set_title(f"reference: {what}; dotted: segment boundaries{gaps}", fontsize="medium")
    a.grid(True, alpha=0.3)
    return fig


def plot_hysteresis_compensation(result, ax=None, *, until=None, hysteresis_input=None):
    """Fig. 4: (a) the plant's hysteresis loop along the run; (b) ``y`` against ``r``.

    Panel (a) is the piezo's internal loop, position ``x`` against its elongation ``v``
    (``x = (I + P)[v]``), or, given ``hysteresis_input``, an input hysteresis ``v = H[u_in]``:
    the hysteresis output ``v`` against its input (a Hammerstein model's, see
    :func:`adrc_design.studies.simulation.hysteresis_input`).

    Parameters
    ----------
    result : sim.closed_loop.SimulationResult
        A closed-loop run (``v`` and ``x`` recorded by the simulation).
    ax : pair of Axes, optional
    until : float, optional
        Plot only ``t < until`` (s); default the whole run.
    hysteresis_input : array_like, optional
        The input of an input hysteresis at every sample (shape of ``result.t``); default
        None: the piezo's loop ``x`` against ``v``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig, (a, b) = _axes(ax, 2, ncols=2, figsize=(9.0, 4.0))
    m = slice(None) if until is None else result.t < until
    r, y = result.r[m], result.y[m]
    if hysteresis_input is None:
        xa, ya = result.v[m], result.x[m]
        guide, xlabel, ylabel = "x = v (no hysteresis)", "internal elongation v", \
            "position x = (I + P)[v]"
        title = "(a) hysteresis inside the actuator"
    else:
        xa, ya = np.asarray(hysteresis_input, dtype=float)[m], result.v[m]
        guide, xlabel, ylabel = "v = u_in", "hysteresis input u_in (applied control, delayed, " \
            "+ input disturbance)", "hysteresis output v = H[u_in]"
        title = "(a) input hysteresis of the plant"
    a.plot(xa, ya, lw=0.7, color="tab:blue")
    # the guide spans the loop in both directions (x exceeds v where the hysteresis adds)
    lim = 1.05 * max(np.max(np.abs(xa)), np.max(np.abs(ya)), 1e-12)
    a.plot([-lim, lim], [-lim, lim], ls=":", color="0.5", lw=0.8, label=guide)
    a.set_xlabel(xlabel)
    a.set_ylabel(ylabel)
    a.set_title(title, fontsize="medium")
    a.legend(fontsize="small", loc="upper left")
    a.grid(True, alpha=0.3)
    b.plot(r, y, lw=0.7, color="tab:green")
    lim = 1.05 * max(np.max(np.abs(r)), 1e-12)
    b.plot([-lim, lim], [-lim, lim], ls=":", color="0.5", lw=0.8, label="y = r")
    b.set_xlabel("reference r")
    b.set_ylabel("output y")
    b.set_title(f"(b) closed loop r → y ({result.controller})", fontsize="medium")
    b.legend(fontsize="small", loc="upper left")
    b.grid(True, alpha=0.3)
    for ax_ in (a, b):
        ax_.set_aspect("equal", adjustable="datalim")
    return fig


def _applied_label(result) -> str:
    """The legend of the applied control: the amplifier limits of the run."""
    lo = float(np.min(getattr(result, "u_min", -np.inf)))
    hi = float(np.max(getattr(result, "u_max", np.inf)))
    if not (math.isfinite(lo) or math.isfinite(hi)):
        return "applied (no amplifier limit)"
    return "applied (±u_max)" if lo == -hi else f"applied (limits [{lo:g}, {hi:g}])"


def plot_error_and_control(result, scenario, wc: float, ax=None, *, order: int,
                           u_limits="auto"):
    """Fig. 5: errors and control effort over time, events marked.

    Three panels: the compensation error ``y_ideal - y`` and the tracking error ``r - y``
    (both in % of the scenario's ``error_scale``; the second's title names the larger of its
    two parts, the designed lag ``r - y_ideal`` or the compensation error, from this run's
    peaks: :func:`lag_verdict`) and the controller output ``u`` with the applied (saturated)
    control, against time in the unit the run's duration reads best in
    (:func:`sim.scenario.time_unit`).

    Parameters
    ----------
    result : sim.closed_loop.SimulationResult
    scenario : sim.scenario.Scenario
        The scenario of the run (events, windows, error scale).
    wc : float
        Bandwidth of the ideal loop ``wc^n/(s+wc)^n``.
    ax : three Axes, optional
    order : int
        Order ``n`` of the ideal loop.
    u_limits : "auto", pair of float or None
        y-limits of the control panel: ``"auto"`` (default) 1.6 times the largest applied
        control (the amplifier's range when it saturates, so that the spikes of ``u`` beyond
        it are cut), a pair, or None (matplotlib's).

    Returns
    -------
    matplotlib.figure.Figure
    """

    fig, (a, b, c) = _axes(ax, 3, nrows=3, figsize=(9.0, 7.2), sharex=True)
    unit, us = _time_axis(scenario)
    t = result.t * us
    scale = 100.0 / scenario.error_scale
    y_id = (result.y_ideal if getattr(result, "y_ideal", None) is not None
            else ideal_closed_loop(result.r, wc, scenario.h, order))
    a.plot(t, scale * (y_id - result.y), lw=0.5, color="tab:blue")
    es = f"{scenario.error_scale:g}"
    a.set_ylabel(f"(y_ideal − y) / {es} [%]")
    a.set_title(f"compensation error against the ideal loop {_ideal_loop(order)} r "
                f"({result.controller})", fontsize="medium")
    b.plot(t, scale * (result.r - result.y), lw=0.5, color="tab:purple")
    b.set_ylabel(f"(r − y) / {es} [%]")
    # which part of r - y this run shows, from its own peaks (not assumed)
    finite = np.isfinite(y_id) & np.isfinite(result.y)
    peak = (lambda e: float(np.max(np.abs(e[finite]))) * scale if finite.any() else math.nan)
    verdict = lag_verdict(peak(result.r - y_id), peak(y_id - result.y))
    b.set_title(f"tracking error against the reference ({verdict})", fontsize="medium")
    c.plot(t, result.u, lw=0.5, color="k", label="controller output u")
    c.plot(t, result.u_applied, lw=0.5, color="tab:green", alpha=0.8,
           label=_applied_label(result))
    c.set_ylabel("control [units]")
    c.set_xlabel(f"t [{unit}]")
    if isinstance(u_limits, str) and u_limits == "auto":
        peak = float(np.max(np.abs(result.u_applied))) if np.size(result.u_applied) else 0.0
        u_limits = (-1.6 * peak, 1.6 * peak) if math.isfinite(peak) and peak > 0 else None
    if u_limits is not None:
        c.set_ylim(*u_limits)
    for ax_ in (a, b, c):
        mark_events(ax_, scenario, label=ax_ is c, factor=us)
        ax_.grid(True, alpha=0.3)
        ax_.set_xlim(t[0], t[-1])
    handles, labels = _event_handles(c, scenario)
    if ax is None:
        # four columns fit the 9-inch width (six overflowed both edges); constrained layout
        # makes room for the rows below the axes
        fig.legend(handles, labels, loc="outside lower center", ncol=4, fontsize="x-small")
    else:
        c.legend(handles, labels, fontsize="x-small", loc="lower right", ncol=3)
    return fig


def plot_error_comparison(results, scenario, wc: float, ax=None, *, order: int,
                          block: float = 0.5e-6):
    """Envelope of ``|y_ideal - y|`` (% of the error scale, log scale) over time for several
    controllers.

    The envelope is the peak over consecutive blocks of ``block`` seconds (the error of the
    baselines oscillates at the loop's resonance; its peaks are what the figures report),
    against time in the unit of the run's duration (:func:`sim.scenario.time_unit`).

    Parameters
    ----------
    results : dict
        ``{name: SimulationResult}``.
    scenario : sim.scenario.Scenario
    wc : float
        Ideal-loop bandwidth (the same for every controller).
    ax : Axes, optional
    order : int
    block : float
        Envelope block length in s (>= one sample).

    Returns
    -------
    matplotlib.figure.Figure
    """

    nb = max(1, int(round(block / scenario.h)))
    if not results:
        raise ValueError("results must not be empty")
    fig, (a,) = _axes(ax, 1, figsize=(9.0, 4.4))
    unit, us = _time_axis(scenario)
    first = next(iter(results.values()))
    y_id = (first.y_ideal if getattr(first, "y_ideal", None) is not None
            else ideal_closed_loop(first.r, wc, scenario.h, order))
    scale = 100.0 / scenario.error_scale
    for name, res in results.items():
        e = np.abs(scale * (y_id - res.y))
        n = (e.size // nb) * nb
        env = e[:n].reshape(-1, nb).max(axis=1)
        tb = res.t[:n].reshape(-1, nb)[:, 0]
        a.step(tb * us, np.maximum(env, 1e-8), where="post", lw=0.8, label=name)
    a.set_yscale("log")
    a.set_ylim(1e-6, None)
    n_ctrl = len(results)
    mark_events(a, scenario, label=True, factor=us)
    a.set_xlabel(f"t [{unit}]")
    a.set_ylabel(f"|y_ideal − y| / {scenario.error_scale:g} [%]")
    a.set_xlim(0, scenario.duration * us)
    handles, labels = _event_handles(a, scenario)
    # below the axes: inside, the key hid the low-error curves; the events are keyed too
    # (controllers on the first row, events after)
    ncol = max(n_ctrl, 4)
    if ax is None:
        fig.legend(handles, labels, loc="outside lower center", ncol=ncol, fontsize="x-small")
    else:
        a.legend(handles, labels, fontsize="x-small", loc="upper center",
                 bbox_to_anchor=(0.5, -0.2), ncol=ncol)
    a.grid(True, which="both", alpha=0.3)
    a.set_title(f"compensation error of each controller, peak per {_span_text(nb * scenario.h)} "
                "(same scenario, noise and ideal loop)", fontsize="medium")
    return fig
