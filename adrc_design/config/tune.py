"""The ``[tune]`` table of a configuration file (registered in :mod:`adrc_design.config`).

::

    [tune]
    robust = false            # average the cost over plant variations (hysteresis drift, b mismatch)
    aggregate = "mean"        # or "max" (worst case over the robust ensemble)
    tune_b0 = false           # make b0 a decision variable too
    seed = 0                  # noise seed of the cost (robust: seed .. seed + 7)
    grid = 9                  # grid-check points per axis (0: no grid check)
    starts = 3                # spread starting points besides the heuristic and best grid point
    max_iter = 60             # IPOPT iterations per start
    pareto = [0.03, 0.1, 0.3, 1.0, 3.0, 10.0]   # noise weights of the report's Pareto sweep
    feedforward = "none"      # reference feedforward of every design: none, exact, preview, td
                              # (with feedforward the default weights tune for the error
                              # against r: compensation 0)
    td_bandwidth = 4.0e7      # rad/s, feedforward = "td" only (default 3 wo of [design])
    lookahead = 1             # samples, feedforward = "preview" only (default ceil(n/2))

    [tune.weights]            # cost-term weights (adrc_design.studies.tuning.DEFAULT_WEIGHTS)
    tracking = 1.0
    compensation = 1.0
    noise = 0.2
    effort = 0.0

    [tune.limits]             # constraint limits (adrc_design.studies.tuning.RobustnessLimits)
    phase_margin_deg = 30.0
    gain_margin_db = 6.0
    ms = 2.0
    control_noise = 0.05
    wo_h = 0.25
    u_max = 4.0               # peak |u| of the controller output over the scenario
    saturated_fraction = 0.01 # fraction of samples with the amplifier saturated (0 .. 1)

    [tune.box]                # search box, rad/s (default: a factor 3 around [design])
    wo = [4.4e6, 4.0e7]
    wc = [1.5e6, 1.3e7]
    b0 = [1.2e10, 2.3e10]     # only with tune_b0 = true

The table is the case's :class:`~adrc_design.studies.tuning.TuningSpec`.
"""

from __future__ import annotations

from collections.abc import Mapping

from adrc_design.errors import ConfigError
from adrc_design.studies.tuning.cost import (
    DEFAULT_WEIGHTS,
    FEEDFORWARD_CHOICES,
    FEEDFORWARD_WEIGHTS,
    RobustnessLimits,
    TuningSpec,
)

from ._fields import DEFAULT_H, check_keys, get_bool, get_number, get_number_list, get_str

#: largest grid-check size per axis: 33^2 = 1,089 simulated designs (about 10 s nominal)
MAX_GRID = 33
#: largest number of spread starts and of IPOPT iterations
MAX_STARTS, MAX_ITER = 32, 10_000

__all__ = ["parse_tune"]

_WEIGHT_KEYS = ("tracking", "compensation", "noise", "effort")
_LIMIT_KEYS = ("phase_margin_deg", "gain_margin_db", "ms", "control_noise", "wo_h", "u_max",
               "saturated_fraction")


def parse_tune(table: Mapping, path: str, parsed: dict) -> TuneConfig:
    """``[tune]``: see the module docstring.

    Parameters
    ----------
    table : mapping
        The decoded table.
    path : str
        Its key path (``"tune"``).
    parsed : dict
        Tables parsed before it (``design``: the sample time a ``td_bandwidth`` is checked at).

    Returns
    -------
    adrc_design.studies.tuning.TuningSpec

    Raises
    ------
    ConfigError
        An unknown key or a bad value, naming its key path.
    """
    check_keys(table, ("robust", "aggregate", "tune_b0", "seed", "grid", "starts", "max_iter",
                       "pareto", "feedforward", "td_bandwidth", "lookahead", "weights", "limits",
                       "box"), path)
    pareto = get_number_list(table, "pareto", path, TuningSpec.pareto, min_len=2)
    if any(w <= 0 for w in pareto):
        raise ConfigError(f"{path}.pareto weights must be > 0, got {list(pareto)}")
    weights_t = table.get("weights", {})
    check_keys(weights_t, _WEIGHT_KEYS, f"{path}.weights")
    weights = {k: get_number(weights_t, k, f"{path}.weights", minimum=0.0) for k in weights_t}
    limits_t = table.get("limits", {})
    check_keys(limits_t, _LIMIT_KEYS, f"{path}.limits")
    limits = {k: (get_number(limits_t, k, f"{path}.limits", minimum=0.0) if k == "saturated_fraction"
                  else get_number(limits_t, k, f"{path}.limits", positive=True)) for k in limits_t}
    box_t = table.get("box", {})
    check_keys(box_t, ("wo", "wc", "b0"), f"{path}.box")
    box = {}
    for k in box_t:
        lo_hi = get_number_list(box_t, k, f"{path}.box", min_len=2)
        if len(lo_hi) != 2 or not 0 < lo_hi[0] < lo_hi[1]:
            raise ConfigError(f"{path}.box.{k} must be [low, high] with 0 < low < high, got {list(lo_hi)}")
        box[k] = lo_hi
    tune_b0 = get_bool(table, "tune_b0", path, False)
    if "b0" in box and not tune_b0:
        raise ConfigError(f"{path}.box.b0 needs {path}.tune_b0 = true")
    feedforward = get_str(table, "feedforward", path, "none", choices=FEEDFORWARD_CHOICES)
    td_bandwidth = (get_number(table, "td_bandwidth", path, None, positive=True)
                    if "td_bandwidth" in table else None)
    if td_bandwidth is not None and feedforward != "td":
        raise ConfigError(f"{path}.td_bandwidth needs {path}.feedforward = \"td\"")
    if td_bandwidth is not None:
        from adrc_design.limits import MAX_WO_H, MIN_WO_H, shown

        # the sample time of the case's time domain: the design's (its default when continuous)
        h = parsed["design"].h
        h = DEFAULT_H if h is None else h
        if not MIN_WO_H <= td_bandwidth * h <= MAX_WO_H:
            raise ConfigError(f"{path}.td_bandwidth * design.h must be in [{MIN_WO_H:g}, "
                              f"{MAX_WO_H:g}], got {shown(td_bandwidth * h, MIN_WO_H, MAX_WO_H)}")
    from adrc_design.limits import MAX_LOOKAHEAD

    lookahead = (get_number(table, "lookahead", path, None, integer=True, minimum=1,
                            maximum=MAX_LOOKAHEAD) if "lookahead" in table else None)
    if lookahead is not None and feedforward != "preview":
        raise ConfigError(f"{path}.lookahead needs {path}.feedforward = \"preview\"")
    grid = get_number(table, "grid", path, 9, integer=True, minimum=0)
    # grid^2 designs are simulated on the whole scenario (times the ensemble): bound the work
    if grid == 1 or grid > MAX_GRID:
        raise ConfigError(f"{path}.grid must be 0 (no grid check) or in [2, {MAX_GRID}] (grid^2 "
                          f"simulated designs), got {grid}")
    # validate the limits and weights first, so a bad value is reported with its key path
    try:
        RobustnessLimits(**limits)
    except ValueError as exc:
        raise ConfigError(f"{path}.limits: {exc}") from None
    base = DEFAULT_WEIGHTS if feedforward == "none" else FEEDFORWARD_WEIGHTS
    if weights and not any(v > 0 for v in {**base, **weights}.values()):
        raise ConfigError(f"{path}.weights: at least one weight must be > 0")
    return TuningSpec(
        robust=get_bool(table, "robust", path, False),
        aggregate=get_str(table, "aggregate", path, "mean", choices=("mean", "max")),
        tune_b0=tune_b0,
        seed=get_number(table, "seed", path, 0, integer=True, minimum=0),
        grid=grid,
        starts=_at_most(get_number(table, "starts", path, 3, integer=True, minimum=0),
                        MAX_STARTS, f"{path}.starts"),
        max_iter=_at_most(get_number(table, "max_iter", path, 60, integer=True, minimum=1),
                          MAX_ITER, f"{path}.max_iter"),
        pareto=tuple(pareto), feedforward=feedforward, td_bandwidth=td_bandwidth,
        lookahead=lookahead, weights=weights, limits=limits, box=box)


def _at_most(value: int, limit: int, name: str) -> int:
    if value > limit:
        raise ConfigError(f"{name} must be <= {limit}, got {value}")
    return value
