"""TOML configuration shared by ``report``, ``simulate`` and ``tune``: loading and validation.

A configuration file has one table per concern; every table is optional::

    [design]                 # the LADRC design (defaults: the paper's tuning at h = 10 ns)
    order = 2
    b0 = 1.78e10
    wo = 1.3333333e7         # rad/s
    wc = 4.4444444e6         # rad/s (default wo / 3, the paper's heuristic)
    h = 1e-8                 # s, or "continuous"
    p_on = "estimate"        # or "measured"

    [plant]                  # the plant the loop is analysed on
    kind = "piezo"           # default: the piezo actuator's small-signal model
                             # (sim.actuator.linearize_ss); keys b, wn, hysteresis_slope,
                             # elastic_harmonic, harmonic_zero[_damping], harmonic_pole[_damping]
    # kind = "ideal"         # b / s^order: keys b (default b0), order (default design.order)
    # kind = "tf"            # keys num, den: coefficients, highest power first

    [analysis]
    extra_delay = 0          # samples of computation delay (discrete designs)

Unknown tables, unknown keys and bad values raise :class:`ConfigError` (a ``ValueError``)
naming the key path, e.g. ``design.wo``.

Extending
---------
Other modules add a table with **one line** in ``_TABLES`` (name -> ``"module:function"``),
the function being ``parse(table: dict, path: str, parsed: dict) -> object`` (``parsed``
holds the tables parsed before it, in registry order; absent tables are parsed from ``{}`` so
the parser supplies defaults), and a plant kind with one line in ``_PLANT_KINDS``
(kind -> ``"module:function"`` with the same signature, returning a :class:`PlantConfig`).
The helpers :func:`check_keys`, :func:`get_number`, :func:`get_str` and
:func:`get_number_list` give uniform messages.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

try:  # Python >= 3.11
    import tomllib
except ImportError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = [
    "ConfigError",
    "Config",
    "PlantConfig",
    "AnalysisConfig",
    "load_config",
    "parse_config",
    "default_config",
    "parse_design",
    "parse_plant",
    "parse_plant_ideal",
    "parse_plant_tf",
    "parse_plant_piezo",
    "parse_analysis",
    "check_keys",
    "get_number",
    "get_str",
    "get_bool",
    "get_number_list",
    "known_tables",
    "known_plant_kinds",
    "piezo_parameters",
    "DEFAULT_H",
    "DEFAULT_PLANT_KIND",
]

#: table name -> "module:parser"; parsed in this order (design first: others default from it)
_TABLES: dict[str, str] = {
    "design": "adrc_design.config:parse_design",
    "plant": "adrc_design.config:parse_plant",
    "analysis": "adrc_design.config:parse_analysis",
    "tune": "adrc_design.tuning._config:parse_tune",
    "scenario": "adrc_design.scenario:parse_scenario",
}

#: plant kind -> "module:parser" returning a PlantConfig
_PLANT_KINDS: dict[str, str] = {
    "ideal": "adrc_design.config:parse_plant_ideal",
    "tf": "adrc_design.config:parse_plant_tf",
    "piezo": "adrc_design.config:parse_plant_piezo",
}

#: the paper's sample time (100 MHz), default of [design] h
DEFAULT_H = 1e-8
#: plant used when [plant] is absent or has no ``kind``: the paper's actuator, linearized
DEFAULT_PLANT_KIND = "piezo"


class ConfigError(ValueError):
    """Invalid configuration; the message names the key path and the allowed values."""


def _resolve(target: str):
    mod, _, fn = target.partition(":")
    return getattr(importlib.import_module(mod), fn)


def known_tables() -> tuple[str, ...]:
    """Names of the registered top-level tables."""
    return tuple(_TABLES)


def known_plant_kinds() -> tuple[str, ...]:
    """Names of the registered plant kinds."""
    return tuple(_PLANT_KINDS)


# --- validation helpers -------------------------------------------------------------------
def _key(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def check_keys(table: Mapping, allowed, path: str) -> None:
    """Raise ConfigError for any key of ``table`` not in ``allowed``."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"{path} must be a table, got {type(table).__name__}")
    allowed = tuple(allowed)
    for k in table:
        if k not in allowed:
            raise ConfigError(
                f"unknown key {_key(path, k)!r} (allowed in [{path}]: {', '.join(allowed)})"
            )


_MISSING = object()


def _absent(name: str, default):
    """The default of an absent key, or the error naming it when it has none."""
    if default is _MISSING:
        raise ConfigError(f"missing key {name!r}")
    return default


def get_number(table: Mapping, key: str, path: str, default=_MISSING, *, integer: bool = False,
               positive: bool = False, minimum: float | None = None, nonzero: bool = False):
    """Read a finite number (or integer) with range checks; ``default`` if absent.

    Raises
    ------
    ConfigError
        Absent without default, wrong type, non-finite or out of range; names the key path.
    """
    name = _key(path, key)
    if key not in table:
        return _absent(name, default)
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        kind = "an integer" if integer else "a number"
        raise ConfigError(f"{name} must be {kind}, got {v!r}")
    if integer and not isinstance(v, int):
        raise ConfigError(f"{name} must be an integer, got {v!r}")
    if not math.isfinite(v):
        raise ConfigError(f"{name} must be finite, got {v!r}")
    if positive and not v > 0:
        raise ConfigError(f"{name} must be > 0, got {v!r}")
    if minimum is not None and v < minimum:
        raise ConfigError(f"{name} must be >= {minimum}, got {v!r}")
    if nonzero and v == 0:
        raise ConfigError(f"{name} must be non-zero, got {v!r}")
    return int(v) if integer else float(v)


def get_str(table: Mapping, key: str, path: str, default=_MISSING, *, choices=None) -> str:
    """Read a string, optionally one of ``choices``; ``default`` if absent."""
    name = _key(path, key)
    if key not in table:
        return _absent(name, default)
    v = table[key]
    if not isinstance(v, str):
        raise ConfigError(f"{name} must be a string, got {v!r}")
    if choices is not None and v not in choices:
        raise ConfigError(f"{name} must be one of {', '.join(map(repr, choices))}, got {v!r}")
    return v


def get_bool(table: Mapping, key: str, path: str, default=_MISSING) -> bool:
    """Read a TOML boolean (``true``/``false``); ``default`` if absent."""
    name = _key(path, key)
    if key not in table:
        return _absent(name, default)
    v = table[key]
    if not isinstance(v, bool):
        raise ConfigError(f"{name} must be true or false, got {v!r}")
    return v


def get_number_list(table: Mapping, key: str, path: str, default=_MISSING, *,
                    min_len: int = 1) -> tuple[float, ...]:
    """Read a list of finite numbers (at least ``min_len``)."""
    name = _key(path, key)
    if key not in table:
        return _absent(name, default)
    v = table[key]
    if not isinstance(v, list) or len(v) < min_len:
        raise ConfigError(f"{name} must be a list of at least {min_len} numbers, got {v!r}")
    out = []
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise ConfigError(f"{name}[{i}] must be a finite number, got {x!r}")
        out.append(float(x))
    return tuple(out)


# --- parsed tables ------------------------------------------------------------------------
@dataclass(frozen=True)
class PlantConfig:
    """A validated plant description; :meth:`lti` builds the python-control system.

    Attributes
    ----------
    kind : str
        Registered plant kind (``"ideal"``, ``"tf"``, ...).
    params : dict
        Validated parameters (JSON-safe values).
    builder : str
        ``"module:function"``, called as ``function(params, design) -> LTI``.
    description : str
        One line for reports.
    """

    kind: str
    params: dict = field(hash=False)
    builder: str
    description: str

    def lti(self, design):
        """The plant as a python-control LTI system (input ``u``, output ``y``)."""
        return _resolve(self.builder)(self.params, design)

    def to_dict(self) -> dict:
        return {"kind": self.kind, **self.params}


@dataclass(frozen=True)
class AnalysisConfig:
    """Options of the frequency-domain analysis (``[analysis]``)."""

    extra_delay: int = 0

    def to_dict(self) -> dict:
        return {"extra_delay": self.extra_delay}


@dataclass(frozen=True)
class Config:
    """A complete, validated configuration.

    Attributes
    ----------
    design : LADRCDesign
    plant : PlantConfig
    analysis : AnalysisConfig
    tables : dict
        Every parsed table by name (including tables registered by other modules).
    source : str or None
        The file it was read from.
    """

    design: Any
    plant: PlantConfig
    analysis: AnalysisConfig
    tables: dict = field(hash=False, repr=False)
    source: str | None = None

    def table(self, name: str):
        """The parsed object of table ``name`` (defaults when the file did not have it)."""
        if name not in self.tables:
            raise KeyError(f"no table {name!r}; registered: {', '.join(self.tables)}")
        return self.tables[name]

    def to_dict(self) -> dict:
        """JSON-safe description (for summary.json)."""
        out = {"source": self.source}
        for name, obj in self.tables.items():
            if name == "design":
                out[name] = _design_dict(obj)
            elif hasattr(obj, "to_dict"):
                out[name] = obj.to_dict()
            else:
                out[name] = repr(obj)
        return out


def _design_dict(d) -> dict:
    return {
        "order": int(d.order),
        "b0": float(d.b0),
        "wo": float(d.wo),
        "wc": float(d.wc),
        "h": None if d.h is None else float(d.h),
        "p_on": str(d.p_on),
        "k_ratio": float(d.wo / d.wc),
    }


# --- the built-in tables ------------------------------------------------------------------
def parse_design(table: Mapping, path: str, parsed: dict):
    """``[design]``: order, b0, wo, wc, h, p_on (defaults: the paper's tuning, h = 10 ns)."""
    from adrc_design import LADRCDesign

    check_keys(table, ("order", "b0", "wo", "wc", "h", "p_on"), path)
    paper = LADRCDesign.paper()
    order = get_number(table, "order", path, int(paper.order), integer=True, minimum=1)
    b0 = get_number(table, "b0", path, float(paper.b0), nonzero=True)
    wo = get_number(table, "wo", path, float(paper.wo), positive=True)
    # the paper's second heuristic rule: wc = wo / 3
    wc = get_number(table, "wc", path, float(paper.wc) if "wo" not in table else wo / 3.0,
                    positive=True)
    if table.get("h") == "continuous":
        h = None
    elif isinstance(table.get("h"), str):
        raise ConfigError(f"{path}.h must be a number > 0 (s) or \"continuous\", "
                          f"got {table['h']!r}")
    else:
        h = get_number(table, "h", path, DEFAULT_H, positive=True)
    p_on = get_str(table, "p_on", path, str(paper.p_on), choices=("estimate", "measured"))
    try:
        return LADRCDesign(order=order, b0=b0, wo=wo, wc=wc, h=h, p_on=p_on)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"[{path}]: {exc}") from None


def parse_plant(table: Mapping, path: str, parsed: dict) -> PlantConfig:
    """``[plant]``: dispatch on ``kind`` to the registered plant parser."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"{path} must be a table")
    kind = get_str(table, "kind", path, DEFAULT_PLANT_KIND, choices=tuple(_PLANT_KINDS))
    return _resolve(_PLANT_KINDS[kind])(table, path, parsed)


def parse_plant_ideal(table: Mapping, path: str, parsed: dict) -> PlantConfig:
    """``kind = "ideal"``: ``b / s^order``; b defaults to design.b0, order to design.order."""
    check_keys(table, ("kind", "b", "order"), path)
    design = parsed["design"]
    b = get_number(table, "b", path, float(design.b0), nonzero=True)
    order = get_number(table, "order", path, int(design.order), integer=True, minimum=1)
    return PlantConfig(
        kind="ideal",
        params={"b": b, "order": order},
        builder="adrc_design.config:_build_ideal",
        description=f"ideal plant b/s^{order}, b = {b:.6g} (b/b0 = {b / design.b0:.6g})",
    )


def parse_plant_tf(table: Mapping, path: str, parsed: dict) -> PlantConfig:
    """``kind = "tf"``: ``num``, ``den`` coefficient lists (highest power first), proper."""
    check_keys(table, ("kind", "num", "den"), path)
    num = get_number_list(table, "num", path)
    den = get_number_list(table, "den", path)
    if den[0] == 0:
        raise ConfigError(f"{path}.den[0] (leading coefficient) must be non-zero")
    if all(c == 0 for c in num):
        raise ConfigError(f"{path}.num must not be all zeros")
    nn = len(num) - next(i for i, c in enumerate(num) if c != 0)
    if nn > len(den):
        raise ConfigError(
            f"{path}: the plant must be proper (len(num) without leading zeros = {nn} > "
            f"len(den) = {len(den)})"
        )
    return PlantConfig(
        kind="tf",
        params={"num": list(num), "den": list(den)},
        builder="adrc_design.config:_build_tf",
        description=f"transfer function num = {list(num)}, den = {list(den)}",
    )


_PIEZO_NUMBERS = ("b", "wn", "harmonic_zero", "harmonic_zero_damping", "harmonic_pole",
                  "harmonic_pole_damping")


def parse_plant_piezo(table: Mapping, path: str, parsed: dict) -> PlantConfig:
    """``kind = "piezo"``: the piezo actuator's small-signal model (the default plant).

    :func:`sim.actuator.linearize_ss` of :class:`sim.actuator.PiezoParameters` (defaults: the
    paper's actuator, ``b = 1.78e10`` independent of ``design.b0``, ``wn = 4e5/3``, the elastic
    harmonic 4e5 / 4.4e5 rad/s with damping 0.01). Keys: those numbers, ``elastic_harmonic``
    (bool) and ``hysteresis_slope`` (local slope ``dP/dv > -1`` of the Preisach operator; 0 is
    the exact infinitesimal-amplitude plant).
    """
    from sim.actuator import PiezoParameters

    check_keys(table, ("kind", *_PIEZO_NUMBERS, "elastic_harmonic", "hysteresis_slope"), path)
    defaults = PiezoParameters()
    params = {k: get_number(table, k, path, float(getattr(defaults, k)), positive=True)
              for k in _PIEZO_NUMBERS}
    for k in ("harmonic_zero_damping", "harmonic_pole_damping"):
        if params[k] > 1:
            raise ConfigError(f"{path}.{k} must be in (0, 1], got {params[k]!r}")
    eh = table.get("elastic_harmonic", True)
    if not isinstance(eh, bool):
        raise ConfigError(f"{path}.elastic_harmonic must be true or false, got {eh!r}")
    params["elastic_harmonic"] = eh
    slope = get_number(table, "hysteresis_slope", path, 0.0)
    if slope <= -1:
        raise ConfigError(f"{path}.hysteresis_slope must be > -1, got {slope!r}")
    params["hysteresis_slope"] = slope
    design = parsed["design"]
    harm = (f"elastic harmonic zero {params['harmonic_zero']:.4g} / pole "
            f"{params['harmonic_pole']:.4g} rad/s" if eh else "no elastic harmonic")
    return PlantConfig(
        kind="piezo",
        params=params,
        builder="adrc_design.config:_build_piezo",
        description=(f"piezo actuator, small-signal model (sim.actuator.linearize_ss): "
                     f"b = {params['b']:.6g} (b/b0 = {params['b'] / design.b0:.6g}), primary "
                     f"resonance {params['wn']:.6g} rad/s, {harm}, hysteresis slope {slope:g}"),
    )


def piezo_parameters(params: Mapping):
    """The :class:`sim.actuator.PiezoParameters` of a ``kind = "piezo"`` plant's params."""
    from sim.actuator import PiezoParameters

    return PiezoParameters(**{k: params[k] for k in _PIEZO_NUMBERS},
                           elastic_harmonic=params["elastic_harmonic"])


def _build_piezo(params, design):
    from sim.actuator import linearize_ss

    return linearize_ss(piezo_parameters(params), params["hysteresis_slope"])


def _build_ideal(params, design):
    from analysis import ideal_plant

    return ideal_plant(params["b"], params["order"])


def _build_tf(params, design):
    import control

    return control.tf(params["num"], params["den"], inputs="u", outputs="y")


def parse_analysis(table: Mapping, path: str, parsed: dict) -> AnalysisConfig:
    """``[analysis]``: extra_delay (samples, integer >= 0; discrete designs only)."""
    check_keys(table, ("extra_delay",), path)
    delay = get_number(table, "extra_delay", path, 0, integer=True, minimum=0)
    if delay and parsed["design"].h is None:
        raise ConfigError(f"{path}.extra_delay needs a discrete design (design.h > 0)")
    return AnalysisConfig(extra_delay=delay)


# --- entry points -------------------------------------------------------------------------
def parse_config(data: Mapping, source: str | None = None) -> Config:
    """Validate a decoded TOML document.

    Parameters
    ----------
    data : mapping
        The document (top-level tables only).
    source : str, optional
        File name, for messages and the summary.

    Raises
    ------
    ConfigError
        Unknown tables/keys or bad values, naming them.
    """
    where = f" in {source}" if source else ""
    if not isinstance(data, Mapping):
        raise ConfigError(f"configuration must be a table of tables{where}")
    for name, val in data.items():
        if name not in _TABLES:
            raise ConfigError(
                f"unknown table [{name}]{where} (known: {', '.join(f'[{t}]' for t in _TABLES)})"
            )
        if not isinstance(val, Mapping):
            raise ConfigError(f"{name} must be a table ([{name}]){where}, got {val!r}")
    parsed: dict = {}
    for name, target in _TABLES.items():
        try:
            parsed[name] = _resolve(target)(dict(data.get(name, {})), name, parsed)
        except ConfigError as exc:
            raise ConfigError(f"{exc}{where}") from None
    return Config(design=parsed["design"], plant=parsed["plant"], analysis=parsed["analysis"],
                  tables=parsed, source=source)


def load_config(path) -> Config:
    """Read and validate a TOML configuration file.

    Raises
    ------
    ConfigError
        Missing or unreadable file, TOML syntax error, or invalid content.
    """
    p = Path(path)
    try:
        text = p.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read config file {str(p)!r}: {exc.strerror}") from None
    try:
        data = tomllib.loads(text.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"config file {str(p)!r} is not valid TOML: {exc}") from None
    return parse_config(data, source=str(p))


def default_config() -> Config:
    """The configuration used without a file: the paper's design and default plant."""
    return parse_config({})
