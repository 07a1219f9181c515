"""The ``[population]`` configuration table: a population of stages for ``adrc-design population``.

::

    [population]
    n = 100                       # stages, >= 1
    seed = 0                      # root seed of numpy.random.SeedSequence, >= 0
    designs = ["ladrc", "pi", "inverse-pi"]   # also "pid", "inverse-pid", "tuned"; ["ladrc"]
                                  # by default for a design of order other than 2
    noise_seed = "per-stage"      # or an integer >= 0: every stage the same noise
    duration = 500e-6             # s (default: [scenario] duration, the paper's 500 us)
    chunk = 100                   # stages per chunk (a unit of work and of a Parquet part;
                                  # default: about 0.5 s of simulation each)

    [population.hysteresis_scale] # one table per parameter, or a number: a fixed value
    dist = "lognormal"            # "normal" (mean, std), "uniform" (low, high),
    median = 1.0                  # "lognormal" (median, sigma), "fixed" (value)
    sigma = 0.1
    low = 0.7                     # optional bounds of normal / lognormal: truncated by
    high = 1.4                    # resampling (draws outside are drawn again)

    # the other parameters: hysteresis_shift, b_scale, and for a piezo plant wn_scale,
    # harmonic_scale, harmonic_damping_scale (adrc_design.studies.population.spec.PARAMETERS)

    [population.spec]             # the specification of the yield (upper limits)
    nominal_max_pct = 0.05        # keys: adrc_design.studies.population.spec.LIMIT_KEYS

    [population.tuned]            # the "tuned" design (e.g. from adrc-design tune)
    wo = 1.2e7                    # rad/s
    wc = 4.0e6                    # rad/s (default wo / 3)
    b0 = 1.78e10                  # default [design] b0

Absent parameters take the defaults of :func:`adrc_design.studies.population.spec.default_parameters`
for the case's time-domain model: the spread of
:data:`~adrc_design.studies.population.spec.DEFAULT_PARAMETERS` for the parameters that apply to
it, the nominal value for the others (the resonance and harmonic ones apply to a piezo model
only, the harmonic ones to one with an elastic harmonic, the hysteresis ones to a model with
hysteresis). A given parameter that does not apply to the model is refused, naming its key path.
The plant's time-domain model is ``[plant]``'s (the piezo kind, or a plant's
``[plant.simulation]``), else the built-in case's. Bad values raise :class:`ConfigError` naming
the key path, e.g. ``population.b_scale.std``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from adrc_design.case import Case
from adrc_design.errors import ConfigError
from adrc_design.studies.population.spec import (
    DEFAULT_DESIGNS,
    DEFAULT_N,
    DESIGN_NAMES,
    LIMIT_KEYS,
    MAX_N,
    PARAMETERS,
    Distribution,
    PopulationSpec,
    default_parameters,
    inapplicable_parameters,
    population_case,
)

from ._case import baseline_rule_for, case_design, time_domain_model
from ._fields import check_keys, get_number

__all__ = ["PopulationConfig", "parse_population"]

_KEYS = ("n", "seed", "designs", "noise_seed", "duration", "chunk", "spec", "tuned", *PARAMETERS)
#: the largest chunk (stages; a unit of work held in memory while it runs)
MAX_CHUNK = 10**6


@dataclass(frozen=True)
class PopulationConfig:
    """Validated ``[population]`` table.

    Attributes
    ----------
    spec : PopulationSpec
        The population.
    chunk : int or None
        Stages per chunk (None: sized by work,
        :func:`adrc_design.studies.population.engine.default_chunk`).
    tuned : LADRCDesign or None
        The ``"tuned"`` design.
    """

    spec: PopulationSpec
    chunk: int | None = None
    tuned: Any = None

    def to_dict(self) -> dict:
        """JSON-ready."""
        return {**self.spec.to_dict(), "chunk": self.chunk,
                "tuned": None if self.tuned is None else self.tuned.to_dict()}


def _distribution(value, path: str) -> Distribution:
    if isinstance(value, bool):
        raise ConfigError(f"{path} must be a number (fixed) or a table with dist = ..., got {value!r}")
    if isinstance(value, (int, float)):
        try:
            return Distribution.fixed(value)
        except (ValueError, TypeError) as exc:
            raise ConfigError(f"{path}: {exc}") from None
    if not isinstance(value, Mapping):
        raise ConfigError(f"{path} must be a number (fixed) or a table with dist = ..., got {value!r}")
    try:
        return Distribution.from_dict(value)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"{path}: {exc}") from None


def parse_population(table: Mapping, path: str, parsed: dict) -> PopulationConfig:
    """``[population]``: validate (key paths in messages) and build a :class:`PopulationConfig`.

    Parameters
    ----------
    table : mapping
        The decoded table.
    path : str
        Its key path (``"population"``).
    parsed : dict
        Tables parsed before it (``design``, ``plant``, ``scenario``).

    Returns
    -------
    PopulationConfig
    """
    check_keys(table, _KEYS, path)
    n = get_number(table, "n", path, DEFAULT_N, integer=True, minimum=1)
    if n > MAX_N:
        raise ConfigError(f"{path}.n must be <= {MAX_N}, got {n}")
    seed = get_number(table, "seed", path, 0, integer=True, minimum=0)
    chunk = get_number(table, "chunk", path, None, integer=True, minimum=1)
    if chunk is not None and chunk > MAX_CHUNK:
        raise ConfigError(f"{path}.chunk must be <= {MAX_CHUNK}, got {chunk}")
    # the baselines are built for the second-order actuator: a design of another order
    # compares its LADRC alone unless the table asks for more
    default_designs = list(DEFAULT_DESIGNS) if parsed["design"].order == 2 else ["ladrc"]
    designs = table.get("designs", default_designs)
    if not isinstance(designs, list) or not designs or not all(isinstance(d, str) for d in designs):
        raise ConfigError(f"{path}.designs must be a non-empty list of names, got {designs!r}")
    for d in designs:
        if d not in DESIGN_NAMES:
            raise ConfigError(f"{path}.designs: {d!r} is not one of {', '.join(DESIGN_NAMES)}")
    if len(set(designs)) != len(designs):
        raise ConfigError(f"{path}.designs must not repeat, got {designs!r}")
    noise = table.get("noise_seed", "per-stage")
    if isinstance(noise, str):
        if noise != "per-stage":
            raise ConfigError(f"{path}.noise_seed must be \"per-stage\" or an integer >= 0, got {noise!r}")
    else:
        noise = get_number(table, "noise_seed", path, integer=True, minimum=0)
    duration = get_number(table, "duration", path, None, positive=True)

    # an absent table is checked against the plant and the scenario when a population runs,
    # so that it never makes an otherwise valid case fail
    given = bool(table)
    design = case_design(parsed)
    model, _ = time_domain_model(parsed)
    # the model may be a piezo, an LTI model or None (no time-domain model: a population of
    # it is refused when it runs, naming why); nothing is varied that the model does not have
    skip = {} if model is None else inapplicable_parameters(model)
    params = {} if model is None else default_parameters(model)
    for name in PARAMETERS:
        if name in table:
            params[name] = _distribution(table[name], f"{path}.{name}")
            d, nominal = params[name], PARAMETERS[name].nominal
            if name in skip and not (d.kind == "fixed" and d.loc == nominal):
                raise ConfigError(f"{path}.{name} does not apply: {skip[name]} (leave it out or "
                                  f"set {name} = {nominal:g})")
    spec_t = table.get("spec", {"nominal_max_pct": 0.05})
    check_keys(spec_t, tuple(LIMIT_KEYS), f"{path}.spec")
    limits = {k: get_number(spec_t, k, f"{path}.spec", positive=True) for k in spec_t}

    tuned = None
    if "tuned" in table:
        t = table["tuned"]
        check_keys(t, ("wo", "wc", "b0"), f"{path}.tuned")
        wo = get_number(t, "wo", f"{path}.tuned", positive=True)
        wc = get_number(t, "wc", f"{path}.tuned", None, positive=True)
        b0 = get_number(t, "b0", f"{path}.tuned", float(design.b0), nonzero=True)
        try:
            tuned = design.replace(wo=wo, wc=wc, b0=b0)
        except (ValueError, TypeError) as exc:
            raise ConfigError(f"[{path}.tuned]: {exc}") from None
    elif "tuned" in designs:
        raise ConfigError(f"{path}.designs has \"tuned\" but there is no [{path}.tuned] table "
                          "(wo, wc, b0 of the tuned design)")

    try:
        spec = PopulationSpec(n=n, seed=seed, parameters=params, designs=tuple(designs),
                              noise_seed=noise, duration=duration, limits=limits)
        if given:  # the checks that need the plant and the scenario (damping <= 1, samples)
            case = Case(design=design, scenario=parsed["scenario"].scenario(), model=model,
                        baselines=baseline_rule_for(model))
            population_case(case, spec=spec, tuned=tuned, build_controllers=False)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"[{path}]: {exc}") from None
    return PopulationConfig(spec=spec, chunk=chunk, tuned=tuned)
