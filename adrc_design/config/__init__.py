"""A *case* from TOML: the design, the plant, the scenario, the tuning and population specs.

A case (:class:`adrc_design.case.Case`, :attr:`Config.case`) is what the application
(``report``, ``simulate``, ``tune``, ``population``) works on. The toolkit's built-in case is the
paper's (:func:`adrc_design.paper.paper_case`): :func:`default_config` describes it, and a TOML
file describes another. The file has one table per concern; every table is optional and
an absent one takes the built-in case's values::

    [design]                 # the LADRC design (defaults: the paper's tuning at h = 10 ns)
    order = 2
    b0 = 1.78e10
    wo = 1.3333333e7         # rad/s
    wc = 4.4444444e6         # rad/s (default wo / 3, the paper's heuristic)
    h = 1e-8                 # s, or "continuous"
    p_on = "estimate"        # or "measured"
    controller_tuning = "continuous"   # or "discrete": every sampled controller pole at exp(-wc h)

    [plant]                  # the plant the loop is analysed on
    kind = "piezo"           # default: the piezo actuator's small-signal model
                             # (sim.actuator.linearize_ss); keys b, wn, hysteresis_slope,
                             # elastic_harmonic, harmonic_zero[_damping], harmonic_pole[_damping],
                             # u_max (amplifier limit, control units; inf: none)
    # kind = "ideal"         # b / s^order: keys b (default b0), order (default design.order)
    # kind = "tf"            # keys num, den: coefficients, highest power first
    # kind = "frd"           # a measured frequency response: file (CSV), unstable_plant_poles,
                             # plant_integrators (Nyquist criterion), order and band of the
                             # identification shown beside it; [plant.simulation] optional
                             # (a piezo table: the time-domain model of the measured stage)

    [plant.hysteresis]       # the piezo's Preisach operator (time domain); default the
    density = "gaussian"     # built-in case's: keys n, u_min, u_max, r_center, r_width, s_center,
                             # s_width, saturation (sim.hysteresis.PreisachModel.gaussian);
                             # "uniform" (n, u_min, u_max, saturation) or "none"
    # forc_file = "forc.csv" # or identified from FORCs (adrc_design.identify.identify_forc)

File names are read relative to the folder of the TOML file (of the working directory for a
table parsed without a file).

    [analysis]
    extra_delay = 0          # samples of computation delay (discrete designs)

Unknown tables, unknown keys and bad values raise :class:`ConfigError` (a ``ValueError``)
naming the key path, e.g. ``design.wo``.

Extending
---------
A table is one entry in ``TABLES`` (name -> parser), the parser being
``parse(table: dict, path: str, parsed: dict) -> object`` (``parsed`` holds the tables parsed
before it, in registry order; absent tables are parsed from ``{}`` so the parser supplies
defaults); a plant kind is one entry in ``PLANT_KINDS`` (kind -> parser with the same signature,
returning a :class:`PlantConfig`). The readers of :mod:`adrc_design.config._fields`
(:func:`check_keys`, :func:`get_number`, :func:`get_str`, :func:`get_bool`,
:func:`get_number_list`) give uniform messages.
"""

from __future__ import annotations

import contextvars
import functools
import math
import os
import stat
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

try:  # Python >= 3.11
    import tomllib
except ImportError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from analysis import ideal_plant
from analysis.reliability import MAX_STATES
from sim.actuator import PiezoParameters, linearize_ss
from sim.hysteresis import PreisachModel

from adrc_design.design import LADRCDesign
from adrc_design.errors import ConfigError
from adrc_design.identify import identify_forc, identify_frd
from adrc_design.inputs import MAX_CONFIG_BYTES, InputFileError, file_kind, read_input_file
from adrc_design.limits import (
    MAX_ORDER,
    MAX_PREISACH_THRESHOLDS,
    MAX_TF_DEGREE,
    check_tf_coefficients,
    check_tf_degree,
)
from adrc_design.measured import load_forc, load_frd
from adrc_design.paper import constants as paper_constants
from adrc_design.paper.design import paper_design
from adrc_design.paper.plant import paper_actuator

from ._case import build_case
from ._fields import (
    DEFAULT_H,
    check_integer_size,
    check_keys,
    get_bool,
    get_number,
    get_number_list,
    get_str,
)
from .population import parse_population
from .scenario import parse_scenario
from .tune import parse_tune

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
    "parse_plant_frd",
    "parse_hysteresis",
    "resolve_path",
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
    "TABLES",
    "PLANT_KINDS",
]

#: plant used when [plant] is absent or has no ``kind``: the built-in actuator, linearized
DEFAULT_PLANT_KIND = "piezo"


def known_tables() -> tuple[str, ...]:
    """Names of the registered top-level tables.

    Returns
    -------
    tuple of str
    """
    return tuple(TABLES)


def known_plant_kinds() -> tuple[str, ...]:
    """Names of the registered plant kinds.

    Returns
    -------
    tuple of str
    """
    return tuple(PLANT_KINDS)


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
    builder : callable
        Called as ``builder(params, design) -> LTI``.
    description : str
        One line for reports.
    simulation : tuple or None
        ``(PiezoParameters, PreisachModel or None)``: the time-domain model of the plant (the
        piezo kind, or a measured plant's ``[plant.simulation]``); None when it has none.
    extras : dict
        Objects behind ``params`` (e.g. ``"measured"``: the
        :class:`~adrc_design.measured.MeasuredFRD`, ``"identification"``: its
        :class:`~adrc_design.identify.FrdIdentification`, ``"forc"``: a
        :class:`~adrc_design.identify.ForcIdentification`).
    """

    kind: str
    params: dict = field(hash=False)
    builder: Callable = field(repr=False, compare=False)
    description: str
    simulation: tuple | None = field(default=None, repr=False, compare=False)
    extras: dict = field(default_factory=dict, repr=False, compare=False, hash=False)

    def actuator(self):
        """The time-domain actuator (:class:`sim.actuator.PiezoParameters`), or None.

        Returns
        -------
        sim.actuator.PiezoParameters or None
        """
        return None if self.simulation is None else self.simulation[0]

    def hysteresis(self):
        """The time-domain Preisach operator, or None (none configured, or no model).

        Returns
        -------
        sim.hysteresis.PreisachModel or None
        """
        return None if self.simulation is None else self.simulation[1]

    def lti(self, design):
        """The plant as a python-control LTI system (input ``u``, output ``y``).

        Parameters
        ----------
        design : LADRCDesign
            The case's design (some kinds default their parameters from it).

        Returns
        -------
        control.LTI
        """
        return self.builder(self.params, design)

    def to_dict(self) -> dict:
        """JSON-ready: ``kind`` and the parameters."""
        return {"kind": self.kind, **self.params}


@dataclass(frozen=True)
class AnalysisConfig:
    """Options of the frequency-domain analysis (``[analysis]``)."""

    extra_delay: int = 0

    def to_dict(self) -> dict:
        """JSON-ready."""
        return {"extra_delay": self.extra_delay}


@dataclass(frozen=True)
class Config:
    """A complete, validated case description.

    Attributes
    ----------
    design : LADRCDesign
    plant : PlantConfig
    analysis : AnalysisConfig
    tables : dict
        Every parsed table by name (including tables registered by other modules).
    source : str or None
        The file it was read from.
    given : tuple of str
        The tables the file has (the others take the built-in case's values).
    """

    design: Any
    plant: PlantConfig
    analysis: AnalysisConfig
    tables: dict = field(hash=False, repr=False)
    source: str | None = None
    given: tuple = ()

    @functools.cached_property
    def case(self):
        """The case this configuration describes (built once).

        Its design is ``[design]`` (a continuous one sampled at :data:`DEFAULT_H`: the case
        owns one sample time), its scenario ``[scenario]`` at that ``h``, its analysis plant
        ``[plant]``, its time-domain model the plant's (``kind = "piezo"`` or a measured
        plant's ``[plant.simulation]``; otherwise the built-in actuator, with a note saying
        so), its baselines the PI/PID rule on that model, its tuning spec ``[tune]`` and its
        population ``[population]``. It is the paper's case (``is_paper``) when the file has
        none of ``[design]``, ``[plant]``, ``[scenario]``.

        Returns
        -------
        adrc_design.case.Case
        """
        return build_case(self.tables, source=self.source, given=self.given)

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
                out[name] = {**obj.to_dict(), "k_ratio": obj.k_ratio}
            elif hasattr(obj, "to_dict"):
                out[name] = obj.to_dict()
            else:
                out[name] = repr(obj)
        return out


# --- the built-in tables ------------------------------------------------------------------
def parse_design(table: Mapping, path: str, parsed: dict) -> LADRCDesign:
    """``[design]``: order, b0, wo, wc, h, p_on (defaults: the built-in case's tuning).

    ``wc`` defaults to ``wo / 3`` (the rule of :class:`LADRCDesign`) when ``wo`` is given, to
    the built-in case's ``wc`` otherwise; ``h = "continuous"`` makes a continuous design.

    Parameters
    ----------
    table : mapping
        The decoded table.
    path : str
        Its key path (``"design"``).
    parsed : dict
        Tables parsed before it (unused).

    Returns
    -------
    LADRCDesign
    """
    check_keys(table, ("order", "b0", "wo", "wc", "h", "p_on", "controller_tuning"), path)
    paper = paper_design()
    order = get_number(table, "order", path, int(paper.order), integer=True, minimum=1)
    b0 = get_number(table, "b0", path, float(paper.b0), nonzero=True)
    wo = get_number(table, "wo", path, float(paper.wo), positive=True)
    wc = get_number(table, "wc", path, float(paper.wc) if "wo" not in table else None,
                    positive=True)
    if table.get("h") == "continuous":
        h = None
    elif isinstance(table.get("h"), str):
        raise ConfigError(f"{path}.h must be a number > 0 (s) or \"continuous\", "
                          f"got {table['h']!r}")
    else:
        h = get_number(table, "h", path, DEFAULT_H, positive=True)
    p_on = get_str(table, "p_on", path, str(paper.p_on), choices=("estimate", "measured"))
    tuning = get_str(table, "controller_tuning", path, "continuous",
                     choices=("continuous", "discrete"))
    try:
        return LADRCDesign(order=order, b0=b0, wo=wo, wc=wc, h=h, p_on=p_on,
                           controller_tuning=tuning)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"[{path}]: {exc}") from None


def parse_plant(table: Mapping, path: str, parsed: dict) -> PlantConfig:
    """``[plant]``: dispatch on ``kind`` to the registered plant parser."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"{path} must be a table")
    kind = get_str(table, "kind", path, DEFAULT_PLANT_KIND, choices=tuple(PLANT_KINDS))
    return PLANT_KINDS[kind](table, path, parsed)


def parse_plant_ideal(table: Mapping, path: str, parsed: dict) -> PlantConfig:
    """``kind = "ideal"``: ``b / s^order``; b defaults to design.b0, order to design.order."""
    check_keys(table, ("kind", "b", "order"), path)
    design = parsed["design"]
    b = get_number(table, "b", path, float(design.b0), nonzero=True)
    order = get_number(table, "order", path, int(design.order), integer=True, minimum=1)
    return PlantConfig(
        kind="ideal",
        params={"b": b, "order": order},
        builder=_build_ideal,
        description=f"ideal plant b/s^{order}, b = {b:.6g} (b/b0 = {b / design.b0:.6g})",
    )


def parse_plant_tf(table: Mapping, path: str, parsed: dict) -> PlantConfig:
    """``kind = "tf"``: ``num``, ``den`` coefficient lists (highest power first), proper."""
    check_keys(table, ("kind", "num", "den"), path)
    try:  # the degree before any entry is read
        check_tf_degree(*(len(v) if isinstance(v := table.get(k), list) else 1
                          for k in ("num", "den")), f"{path}.num", f"{path}.den")
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    num = get_number_list(table, "num", path, max_len=MAX_TF_DEGREE + 1)
    den = get_number_list(table, "den", path, max_len=MAX_TF_DEGREE + 1)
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
    try:
        check_tf_coefficients(num[len(num) - nn:], den, f"{path}.num", f"{path}.den")
    except ValueError as exc:
        raise ConfigError(str(exc)) from None
    return PlantConfig(
        kind="tf",
        params={"num": list(num), "den": list(den)},
        builder=_build_tf,
        description=f"transfer function num = {list(num)}, den = {list(den)}",
    )


_PIEZO_NUMBERS = ("b", "wn", "harmonic_zero", "harmonic_zero_damping", "harmonic_pole",
                  "harmonic_pole_damping")
_GAUSSIAN_KEYS = ("n", "u_min", "u_max", "r_center", "r_width", "s_center", "s_width",
                  "saturation")

#: the base folder of relative file names while a file is parsed
_BASE_DIR: contextvars.ContextVar = contextvars.ContextVar("config_base_dir", default=None)


def resolve_path(table: Mapping, key: str, path: str) -> Path:
    """Read a file name and resolve it against the TOML file's folder.

    Parameters
    ----------
    table : mapping
        The table holding the key.
    key : str
        The key (a string value).
    path : str
        The table's key path, for messages.

    Returns
    -------
    pathlib.Path
        Absolute paths unchanged; relative ones joined to the folder of the file being parsed
        (the working directory when there is none).

    Raises
    ------
    ConfigError
        Missing key, not a string, no such file, or not a regular file (a FIFO, a device, a
        directory).
    """
    name = get_str(table, key, path)
    p = Path(name).expanduser()
    if not p.is_absolute():
        base = _BASE_DIR.get()
        p = (Path(base) if base is not None else Path.cwd()) / p
    try:
        mode = os.stat(p).st_mode
    except OSError:
        raise ConfigError(f"{path}.{key}: no such file {str(p)!r}") from None
    if not stat.S_ISREG(mode):  # a FIFO would block, a device never end
        raise ConfigError(f"{path}.{key}: {str(p)!r} is {file_kind(mode)}, not a regular file")
    return p


def parse_hysteresis(table: Mapping, path: str):
    """``[plant.hysteresis]``: the Preisach operator of a piezo plant's time-domain model.

    Parameters
    ----------
    table : mapping
        The decoded table (absent: the built-in case's Gaussian density).
    path : str
        Its key path (``"plant.hysteresis"``).

    Returns
    -------
    model : sim.hysteresis.PreisachModel or None
        None for ``density = "none"``.
    params : dict
        JSON-safe description.
    identification : adrc_design.identify.ForcIdentification or None
        The FORC identification, when ``forc_file`` is given.

    Raises
    ------
    ConfigError
        Unknown keys, bad values, a malformed FORC file, or FORCs whose identification cannot
        be trusted.
    """
    if not isinstance(table, Mapping):
        raise ConfigError(f"{path} must be a table ([{path}])")
    if "forc_file" in table:
        check_keys(table, ("forc_file",), path)
        f = resolve_path(table, "forc_file", path)
        try:
            ident = identify_forc(load_forc(f))
        except ValueError as exc:
            raise ConfigError(f"{path}.forc_file: {exc}") from None
        if not ident.trusted:
            raise ConfigError(f"{path}.forc_file: {ident.what} cannot be trusted: "
                              f"{'; '.join(ident.reasons)}")
        return ident.model, {"forc_file": str(f), **ident.to_dict()}, ident
    check_keys(table, ("density", *_GAUSSIAN_KEYS), path)
    density = get_str(table, "density", path, "gaussian", choices=("gaussian", "uniform", "none"))
    if density == "none":
        if len(table) > 1:
            raise ConfigError(f"{path}: density = \"none\" takes no other keys")
        return None, {"density": "none"}, None
    d = paper_constants.HYSTERESIS
    allowed = _GAUSSIAN_KEYS if density == "gaussian" else ("n", "u_min", "u_max", "saturation")
    check_keys(table, ("density", *allowed), path)
    vals = {}
    for k in allowed:
        if k == "n":
            vals[k] = get_number(table, k, path, int(d["n"]), integer=True, minimum=1)
            if vals[k] > MAX_PREISACH_THRESHOLDS:
                raise ConfigError(f"{path}.n must be at most {MAX_PREISACH_THRESHOLDS} "
                                  f"thresholds, got {vals[k]}")
        else:
            vals[k] = get_number(table, k, path, float(d[k]))
    try:
        model = (PreisachModel.gaussian(**vals) if density == "gaussian"
                 else PreisachModel.uniform(**vals))
    except ValueError as exc:
        raise ConfigError(f"[{path}]: {exc}") from None
    return model, {"density": density, **vals}, None


def _piezo_numbers(table: Mapping, path: str, extra_allowed=()) -> tuple[dict, str]:
    """The linear parameters of a piezo table (shared by kind = "piezo" and
    [plant.simulation])."""
    check_keys(table, (*extra_allowed, *_PIEZO_NUMBERS, "elastic_harmonic", "hysteresis_slope",
                       "u_max", "hysteresis"), path)
    defaults = paper_actuator()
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
    um = table.get("u_max", float(defaults.u_max))
    if isinstance(um, float) and um == math.inf:
        params["u_max"] = math.inf
    else:
        params["u_max"] = get_number(table, "u_max", path, float(defaults.u_max), positive=True)
    harm = (f"elastic harmonic zero {params['harmonic_zero']:.4g} / pole "
            f"{params['harmonic_pole']:.4g} rad/s" if eh else "no elastic harmonic")
    amp = ("no amplifier limit" if params["u_max"] == math.inf
           else f"amplifier limit +-{params['u_max']:g}")
    return params, (f"primary resonance {params['wn']:.6g} rad/s, {harm}, {amp}")


def _piezo_simulation(table: Mapping, path: str, params: dict):
    model, hparams, ident = parse_hysteresis(table.get("hysteresis", {}), f"{path}.hysteresis")
    try:
        act = piezo_parameters(params)
    except ValueError as exc:
        raise ConfigError(f"[{path}]: {exc}") from None
    return (act, model), hparams, ident


def parse_plant_piezo(table: Mapping, path: str, parsed: dict) -> PlantConfig:
    """``kind = "piezo"``: the piezo actuator's small-signal model (the default plant).

    :func:`sim.actuator.linearize_ss` of :class:`sim.actuator.PiezoParameters` (defaults: the
    built-in case's actuator, :func:`adrc_design.paper.plant.paper_actuator`, whose ``b`` is
    independent of ``design.b0``). Keys: those numbers, ``elastic_harmonic``
    (bool), ``hysteresis_slope`` (local slope ``dP/dv > -1`` of the Preisach operator; 0 is
    the exact infinitesimal-amplitude plant), ``u_max`` (the amplifier limit, time domain only)
    and the sub-table ``[plant.hysteresis]`` (:func:`parse_hysteresis`; time domain only).
    """
    params, desc = _piezo_numbers(table, path, ("kind",))
    sim_model, hparams, ident = _piezo_simulation(table, path, params)
    params["hysteresis"] = hparams
    design = parsed["design"]
    hyst = ("hysteresis identified from " + hparams["forc_file"] if "forc_file" in hparams
            else f"{hparams['density']} Preisach density")
    return PlantConfig(
        kind="piezo",
        params=params,
        builder=_build_piezo,
        description=(f"piezo actuator, small-signal model (sim.actuator.linearize_ss): "
                     f"b = {params['b']:.6g} (b/b0 = {params['b'] / design.b0:.6g}), {desc}, "
                     f"hysteresis slope {params['hysteresis_slope']:g}; time domain: {hyst}"),
        simulation=sim_model,
        extras={} if ident is None else {"forc": ident},
    )


def parse_plant_frd(table: Mapping, path: str, parsed: dict) -> PlantConfig:
    """``kind = "frd"``: a measured frequency response (CSV, :func:`adrc_design.measured.load_frd`).

    Keys: ``file`` (relative to the TOML file's folder), ``unstable_plant_poles`` and
    ``plant_integrators`` (for the Nyquist criterion, default 0), ``order`` and ``band`` (a
    list ``[lo, hi]`` in rad/s) of the identification shown beside the data
    (:func:`adrc_design.identify.identify_frd`), and the optional sub-table
    ``[plant.simulation]``: a piezo table (the keys of ``kind = "piezo"``, with its own
    ``[plant.simulation.hysteresis]``) giving the time-domain model of the measured stage.
    """
    check_keys(table, ("kind", "file", "unstable_plant_poles", "plant_integrators", "order",
                       "band", "simulation"), path)
    f = resolve_path(table, "file", path)
    try:
        data = load_frd(f)
    except ValueError as exc:
        raise ConfigError(f"{path}.file: {exc}") from None
    upp = get_number(table, "unstable_plant_poles", path, 0, integer=True, minimum=0)
    pint = get_number(table, "plant_integrators", path, 0, integer=True, minimum=0)
    order = get_number(table, "order", path, None, integer=True, minimum=1)
    if order is not None and order > MAX_ORDER:
        raise ConfigError(f"{path}.order must be in [1, {MAX_ORDER}], got {order}")
    band = get_number_list(table, "band", path, None, min_len=2)
    if band is not None and (len(band) != 2 or not 0 < band[0] < band[1]):
        raise ConfigError(f"{path}.band must be [lo, hi] with 0 < lo < hi (rad/s), got "
                          f"{list(band)}")
    ident = identify_frd(data, order=order, band=None if band is None else tuple(band))
    params = {"file": str(f), "rows": data.rows,
              "frequency_range_rad_s": list(data.frequency_range_rad_s),
              "unstable_plant_poles": upp, "plant_integrators": pint,
              "identification": ident.to_dict()}
    sim_model, extras = None, {"measured": data, "identification": ident}
    sim_desc = ""
    if "simulation" in table:
        st = table["simulation"]
        if not isinstance(st, Mapping):
            raise ConfigError(f"{path}.simulation must be a table ([{path}.simulation])")
        sp, sdesc = _piezo_numbers(st, f"{path}.simulation")
        sim_model, hparams, fident = _piezo_simulation(st, f"{path}.simulation", sp)
        sp["hysteresis"] = hparams
        params["simulation"] = sp
        if fident is not None:
            extras["forc"] = fident
        sim_desc = f"; time domain: piezo model b = {sp['b']:.6g}, {sdesc}"
    idtxt = (f"identified n = {ident.order}, b = {ident.b:.6g}" if ident.trusted
             else "identification not trusted: " + "; ".join(ident.reasons))
    return PlantConfig(
        kind="frd", params=params, builder=_build_frd,
        description=f"measured frequency response {data.describe()} ({idtxt}){sim_desc}",
        simulation=sim_model, extras=extras)


def piezo_parameters(params: Mapping) -> PiezoParameters:
    """The actuator of a ``kind = "piezo"`` plant's params.

    Parameters
    ----------
    params : mapping
        ``PlantConfig.params`` of a piezo plant (or of a measured plant's simulation table);
        ``u_max`` defaults to the built-in case's amplifier limit.

    Returns
    -------
    sim.actuator.PiezoParameters
    """
    return paper_actuator(**{k: params[k] for k in _PIEZO_NUMBERS},
                          elastic_harmonic=params["elastic_harmonic"],
                          u_max=params.get("u_max", paper_constants.U_MAX))


def _build_piezo(params, design):
    return linearize_ss(piezo_parameters(params), params["hysteresis_slope"])


def _build_frd(params, design):
    return load_frd(params["file"]).frd()


def _build_ideal(params, design):
    return ideal_plant(params["b"], params["order"])


def _build_tf(params, design):
    import control

    return control.tf(params["num"], params["den"], inputs="u", outputs="y")


def parse_analysis(table: Mapping, path: str, parsed: dict) -> AnalysisConfig:
    """``[analysis]``: extra_delay (samples, integer >= 0; discrete designs only)."""
    check_keys(table, ("extra_delay",), path)
    delay = get_number(table, "extra_delay", path, 0, integer=True, minimum=0)
    # each delay sample is one state of the analysed loop (analysis bounds the states)
    if delay > MAX_STATES:
        raise ConfigError(f"{path}.extra_delay must be an int in [0, {MAX_STATES}] samples, "
                          f"got {delay}")
    if delay and parsed["design"].h is None:
        raise ConfigError(f"{path}.extra_delay needs a discrete design (design.h > 0)")
    return AnalysisConfig(extra_delay=delay)


# --- entry points -------------------------------------------------------------------------
def parse_config(data: Mapping, source: str | None = None, *, base_dir=None) -> Config:
    """Validate a decoded TOML document.

    Parameters
    ----------
    data : mapping
        The document (top-level tables only).
    source : str, optional
        File name, for messages and the summary.
    base_dir : str or pathlib.Path, optional
        Folder that relative file names are read from (default: that of ``source``, else the
        working directory).

    Raises
    ------
    ConfigError
        Unknown tables/keys or bad values, naming them.
    """
    where = f" in {source}" if source else ""
    if not isinstance(data, Mapping):
        raise ConfigError(f"configuration must be a table of tables{where}")
    _check_document(data, where)
    for name, val in data.items():
        if name not in TABLES:
            raise ConfigError(
                f"unknown table [{name}]{where} (known: {', '.join(f'[{t}]' for t in TABLES)})"
            )
        if not isinstance(val, Mapping):
            raise ConfigError(f"{name} must be a table ([{name}]){where}, got {val!r}")
    parsed: dict = {}
    if base_dir is None and source is not None:
        base_dir = Path(source).resolve().parent
    token = _BASE_DIR.set(None if base_dir is None else Path(base_dir))
    try:
        for name, parser in TABLES.items():
            try:
                parsed[name] = parser(dict(data.get(name, {})), name, parsed)
            except ConfigError as exc:
                raise ConfigError(f"{exc}{where}") from None
    finally:
        _BASE_DIR.reset(token)
    return Config(design=parsed["design"], plant=parsed["plant"], analysis=parsed["analysis"],
                  tables=parsed, source=source, given=tuple(data))


def load_config(path) -> Config:
    """Read and validate a TOML configuration file.

    The file is read by :func:`adrc_design.inputs.read_input_file`: a regular file of at most
    :data:`~adrc_design.inputs.MAX_CONFIG_BYTES` (a FIFO, a device or a directory is refused
    at once). A number the file writes but a double cannot hold (``1e400``, ``1e-400``), an
    integer beyond 64 bits and tables or arrays nested deeper than :data:`MAX_NESTING` are
    refused naming their key path, before any table is parsed.

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    Config

    Raises
    ------
    ConfigError
        Missing, unreadable, oversized or not a regular file (the message starts with the
        file's name), TOML syntax error, or invalid content.
    """
    name = os.fspath(path)
    try:
        text = read_input_file(name, max_bytes=MAX_CONFIG_BYTES, what="a case file")
    except InputFileError as exc:
        raise ConfigError(str(exc)) from None
    try:
        data = tomllib.loads(text.decode("utf-8"), parse_float=_toml_float)
    except UnicodeDecodeError:
        raise ConfigError(f"{name}: not valid TOML (not UTF-8 text)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{name}: not valid TOML ({exc})") from None
    except RecursionError:
        # the parser recurses per level: far deeper than MAX_NESTING, refused the same way
        raise ConfigError(f"{name}: arrays or tables nested deeper than {MAX_NESTING} levels"
                          ) from None
    return parse_config(data, source=name)


#: deepest nesting of tables and arrays in a case file (the format's own deepest values, the
#: pairs of [scenario] events and [plant.simulation.hysteresis] keys, lie 3 levels down)
MAX_NESTING = 16


@dataclass(frozen=True)
class _Unrepresentable:
    """A TOML float literal a double cannot hold; refused with its key path."""

    text: str
    what: str


def _toml_float(text: str):
    v = float(text)
    digits = text.lower().split("e")[0]
    if math.isinf(v) and "inf" not in text:
        return _Unrepresentable(text, "overflows a double (the largest is 1.8e308)")
    if v == 0 and any(c in "123456789" for c in digits):
        return _Unrepresentable(text, "underflows a double to 0 (the smallest is 4.9e-324)")
    return v


def _check_document(obj, where: str, path: str = "", depth: int = 0) -> None:
    """Refuse what no table parser could hold, naming the key path: nesting deeper than
    :data:`MAX_NESTING`, integers beyond 64 bits, floats a double cannot hold (in the
    document's order; the recursion stops at :data:`MAX_NESTING`)."""
    if depth > MAX_NESTING:
        raise ConfigError(f"{path}: arrays or tables nested deeper than {MAX_NESTING} levels"
                          f"{where}")
    table = isinstance(obj, Mapping)
    for k, v in (obj.items() if table else enumerate(obj)):
        sub = (f"{path}.{k}" if path else str(k)) if table else f"{path}[{k}]"
        if isinstance(v, (Mapping, list)):
            _check_document(v, where, sub, depth + 1)
        elif isinstance(v, _Unrepresentable):
            raise ConfigError(f"{sub} = {v.text} {v.what}{where}")
        elif isinstance(v, int) and not isinstance(v, bool):
            try:
                check_integer_size(sub, v)
            except ConfigError as exc:
                raise ConfigError(f"{exc}{where}") from None


def default_config() -> Config:
    """The built-in case (the paper's), used without a file.

    Returns
    -------
    Config
    """
    return parse_config({})


#: table name -> parser; parsed in this order (design first: others default from it)
TABLES: dict[str, Callable] = {
    "design": parse_design,
    "plant": parse_plant,
    "analysis": parse_analysis,
    "tune": parse_tune,
    "scenario": parse_scenario,
    "population": parse_population,
}

#: plant kind -> parser returning a PlantConfig
PLANT_KINDS: dict[str, Callable] = {
    "ideal": parse_plant_ideal,
    "tf": parse_plant_tf,
    "piezo": parse_plant_piezo,
    "frd": parse_plant_frd,
}
