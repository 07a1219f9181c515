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

    [plant]                  # the plant the loop is analysed on, and simulated on
    kind = "piezo"           # default: the piezo actuator's small-signal model
                             # (sim.actuator.linearize_ss); keys b, wn, hysteresis_slope,
                             # elastic_harmonic, harmonic_zero[_damping], harmonic_pole[_damping],
                             # u_max (amplifier limit, control units; inf: none); simulated as
                             # the quasilinear actuator with [plant.hysteresis]
    # kind = "ideal"         # b / s^order: keys b (default b0), order (default design.order)
    # kind = "tf"            # keys num, den: coefficients, highest power first
    # kind = "ss"            # keys A (n rows), B (n numbers), C (n numbers), D (default 0)
    # kind = "frd"           # a measured frequency response: file (CSV), unstable_plant_poles,
                             # plant_integrators (Nyquist criterion), order and band of the
                             # identification shown beside it

    [plant.hysteresis]       # the piezo's Preisach operator (time domain); default the
    density = "gaussian"     # built-in case's: keys n, u_min, u_max, r_center, r_width, s_center,
                             # s_width, saturation (sim.hysteresis.PreisachModel.gaussian);
                             # "uniform" (n, u_min, u_max, saturation) or "none"
    # forc_file = "forc.csv" # or identified from FORCs (adrc_design.identify.identify_forc)

Every case simulates its own plant, never a substitute. The ``ideal``, ``tf`` and ``ss`` kinds
are simulated as themselves (:class:`sim.models.LTIModel`, exact zero-order hold, 1 to 8
states; a larger plant has no time-domain model and the time-domain parts say so), with the
optional (:func:`parse_lti_simulation`)::

    [plant.simulation]
    delay = 0                # input delay, samples of design.h, integer in [0, 1048576]
    u_min = -1.0             # amplifier limits, control units, u_min < u_max; default
    u_max = 1.0              # none (-inf, inf); asymmetric allowed

    [plant.simulation.hysteresis]   # input hysteresis v = H[u] ahead of the plant
    operator = "preisach"    # the keys of [plant.hysteresis] (defaults: those of
                             # PreisachModel.gaussian, input range [-1, 1]), or forc_file;
    # operator = "prandtl-ishlinskii"   # radii (1 to 400, increasing, >= 0), weights (as many),
                             # a0 (> 0, default 1): v = a0 u + sum_i w_i p_ri[u]

A measured plant (``kind = "frd"``) has no time-domain model of its own: without
``[plant.simulation]`` nothing is simulated (the report and ``simulate`` say what to add).
With it (:func:`parse_plant_frd`): ``model = "piezo"`` (default), a piezo model of the stage
with the user's numbers (``b``, ``wn``, the harmonic's four unless ``elastic_harmonic =
false``, ``u_max``; ``[plant.simulation.hysteresis]``), or ``model = "identified"`` with
``damping`` (in (0, 1], every mode's) and the keys above: the identification's ``b / s^n``
with its resonances and antiresonances.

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

import numpy as np

from analysis import ideal_plant
from analysis.reliability import MAX_STATES as MAX_ANALYSIS_STATES
from sim.actuator import PiezoParameters, linearize_ss
from sim.hysteresis import PrandtlIshlinskii, PreisachModel
from sim.models import MAX_DELAY, MAX_STATES, LTIModel, PiezoModel

from adrc_design.design import LADRCDesign
from adrc_design.errors import ConfigError
from adrc_design.identify import identify_forc, identify_frd
from adrc_design.inputs import MAX_CONFIG_BYTES, InputFileError, file_kind, read_input_file
from adrc_design.limits import (
    MAX_ORDER,
    MAX_PREISACH_THRESHOLDS,
    MAX_SS_STATES,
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
    "parse_plant_ss",
    "parse_plant_piezo",
    "parse_plant_frd",
    "parse_hysteresis",
    "parse_input_hysteresis",
    "parse_lti_simulation",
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
    simulation : sim.models.PiezoModel, sim.models.LTIModel or None
        The time-domain model of the plant: the piezo kind's, the plant itself for the
        ``tf``, ``ss`` and ``ideal`` kinds (with ``[plant.simulation]``'s hysteresis, delay
        and limits), a measured plant's ``[plant.simulation]``; None when it has none.
    simulation_missing : str
        When ``simulation`` is None: why, and what to add to the file (one sentence).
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
    simulation: Any = field(default=None, repr=False, compare=False)
    extras: dict = field(default_factory=dict, repr=False, compare=False, hash=False)
    simulation_missing: str = field(default="", repr=False, compare=False)

    def actuator(self):
        """The time-domain piezo actuator (:class:`sim.actuator.PiezoParameters`), or None.

        Returns
        -------
        sim.actuator.PiezoParameters or None
            None when the time-domain model is not a piezo (or there is none).
        """
        return getattr(self.simulation, "actuator", None)

    def hysteresis(self):
        """The time-domain hysteresis operator, or None (none configured, or no model).

        Returns
        -------
        sim.hysteresis.PreisachModel, sim.hysteresis.PrandtlIshlinskii or None
        """
        hyst = getattr(self.simulation, "hysteresis", None)
        return hyst[0] if isinstance(hyst, tuple) else hyst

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
        ``[plant]``, its time-domain model the plant's own (:attr:`PlantConfig.simulation`;
        None for measured data without ``[plant.simulation]``, with
        :attr:`~adrc_design.case.Case.model_missing` and a note saying what to add), its
        baselines the rule that fits that model (the piezo rule of
        :mod:`adrc_design.paper.baselines` for a piezo, :func:`adrc_design.baselines.lti_baseline_rule`
        for an LTI model), its tuning spec ``[tune]`` and its population ``[population]``. It
        is the paper's case (``is_paper``) when the file has none of ``[design]``,
        ``[plant]``, ``[scenario]``.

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
    """``kind = "ideal"``: ``b / s^order``; b defaults to design.b0, order to design.order.

    The time-domain model is the same chain of integrators (:meth:`sim.models.LTIModel.ideal`),
    with the options of ``[plant.simulation]`` (:func:`parse_lti_simulation`).
    """
    check_keys(table, ("kind", "b", "order", "simulation"), path)
    design = parsed["design"]
    b = get_number(table, "b", path, float(design.b0), nonzero=True)
    order = get_number(table, "order", path, int(design.order), integer=True, minimum=1)
    params = {"b": b, "order": order}
    sim = _lti_plant_model(table, path, params, order,
                           lambda **o: LTIModel.ideal(b, order, **o))
    return PlantConfig(
        kind="ideal",
        params=params,
        builder=_build_ideal,
        description=f"ideal plant b/s^{order}, b = {b:.6g} (b/b0 = {b / design.b0:.6g})"
                    + sim["description"],
        **sim["fields"],
    )


def parse_plant_tf(table: Mapping, path: str, parsed: dict) -> PlantConfig:
    """``kind = "tf"``: ``num``, ``den`` coefficient lists (highest power first), proper.

    The time-domain model is the transfer function itself (:meth:`sim.models.LTIModel.from_tf`,
    exact ZOH; 1 to :data:`sim.models.MAX_STATES` poles), with the options of
    ``[plant.simulation]`` (:func:`parse_lti_simulation`).
    """
    check_keys(table, ("kind", "num", "den", "simulation"), path)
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
    params = {"num": list(num), "den": list(den)}
    sim = _lti_plant_model(table, path, params, len(den) - 1,
                           lambda **o: LTIModel.from_tf(num, den, **o))
    return PlantConfig(
        kind="tf",
        params=params,
        builder=_build_tf,
        description=f"transfer function num = {list(num)}, den = {list(den)}" + sim["description"],
        **sim["fields"],
    )


def _matrix(table: Mapping, key: str, path: str) -> list:
    """A list of lists of finite numbers (rows of equal length) as a list of row lists."""
    name = f"{path}.{key}"
    if key not in table:
        raise ConfigError(f"missing key {name!r}")
    v = table[key]
    if not isinstance(v, list) or not v or not all(isinstance(r, list) and r for r in v):
        raise ConfigError(f"{name} must be a non-empty list of rows (lists of numbers), got {v!r}")
    rows = [list(get_number_list({f"{key}[{i}]": r}, f"{key}[{i}]", path))
            for i, r in enumerate(v)]
    if any(len(r) != len(rows[0]) for r in rows):
        raise ConfigError(f"{name}: every row must have the same length, got "
                          f"{[len(r) for r in rows]}")
    return rows


def parse_plant_ss(table: Mapping, path: str, parsed: dict) -> PlantConfig:
    """``kind = "ss"``: a continuous state space ``x' = A x + B u``, ``y = C x + D u``.

    Keys ``A`` (n rows of n numbers), ``B`` (n numbers, or n rows of one), ``C`` (n numbers,
    or one row of n), ``D`` (a number, default 0); ``1 <= n <=``
    :data:`adrc_design.limits.MAX_SS_STATES` (64: the analysis' cost grows as n cubed). The
    time-domain model is the same system (:class:`sim.models.LTIModel`, exact ZOH; at most
    :data:`sim.models.MAX_STATES` states) with the options of ``[plant.simulation]``
    (:func:`parse_lti_simulation`).
    """
    check_keys(table, ("kind", "A", "B", "C", "D", "simulation"), path)
    A = _matrix(table, "A", path)
    n = len(A)
    if len(A[0]) != n:
        raise ConfigError(f"{path}.A must be square (n rows of n numbers), got {n} rows of "
                          f"{len(A[0])}")
    if n > MAX_SS_STATES:
        raise ConfigError(f"{path}.A must have at most {MAX_SS_STATES} states (the analysis' cost "
                          f"grows as their cube; reduce the model or give it as a measured "
                          f"response), got {n}")

    def vector(key):
        v = table.get(key)
        if isinstance(v, list) and v and all(isinstance(x, list) for x in v):
            m = _matrix(table, key, path)
            flat = [x for r in m for x in r]
            ok = (len(m) == n and len(m[0]) == 1) if key == "B" else (len(m) == 1 and len(m[0]) == n)
        else:
            flat = list(get_number_list(table, key, path))
            ok = len(flat) == n
        if not ok:
            raise ConfigError(f"{path}.{key} must have {n} entries to match {path}.A "
                              f"({'a column' if key == 'B' else 'a row'}), got {v!r}")
        return flat

    B, C = vector("B"), vector("C")
    D = get_number(table, "D", path, 0.0)
    if not any(B) or not any(C):
        raise ConfigError(f"{path}: B and C must not be all zeros (the plant would have no "
                          "input or no output)")
    params = {"A": A, "B": B, "C": C, "D": D}
    sim = _lti_plant_model(table, path, params, n, lambda **o: LTIModel(A, B, C, D, **o))
    return PlantConfig(
        kind="ss",
        params=params,
        builder=_build_ss,
        description=f"state space of {n} state{'s' if n > 1 else ''}" + sim["description"],
        **sim["fields"],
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


def parse_hysteresis(table: Mapping, path: str, *, defaults: Mapping | None = None,
                     extra_allowed=()):
    """``[plant.hysteresis]``: the Preisach operator of a piezo plant's time-domain model.

    Parameters
    ----------
    table : mapping
        The decoded table (absent: the built-in case's Gaussian density).
    path : str
        Its key path (``"plant.hysteresis"``).
    defaults : mapping, optional
        The values of absent Gaussian / uniform keys (default: the built-in piezo's density,
        :data:`adrc_design.paper.constants.HYSTERESIS`).
    extra_allowed : tuple of str
        Further keys the caller reads itself (e.g. ``operator``).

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
        check_keys(table, ("forc_file", *extra_allowed), path)
        f = resolve_path(table, "forc_file", path)
        try:
            ident = identify_forc(load_forc(f))
        except ValueError as exc:
            raise ConfigError(f"{path}.forc_file: {exc}") from None
        if not ident.trusted:
            raise ConfigError(f"{path}.forc_file: {ident.what} cannot be trusted: "
                              f"{'; '.join(ident.reasons)}")
        return ident.model, {"forc_file": str(f), **ident.to_dict()}, ident
    check_keys(table, ("density", *_GAUSSIAN_KEYS, *extra_allowed), path)
    density = get_str(table, "density", path, "gaussian", choices=("gaussian", "uniform", "none"))
    if density == "none":
        if len(set(table) - set(extra_allowed)) > 1:
            raise ConfigError(f"{path}: density = \"none\" takes no other keys")
        return None, {"density": "none"}, None
    d = paper_constants.HYSTERESIS if defaults is None else defaults
    allowed = _GAUSSIAN_KEYS if density == "gaussian" else ("n", "u_min", "u_max", "saturation")
    check_keys(table, ("density", *allowed, *extra_allowed), path)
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


def _piezo_numbers(table: Mapping, path: str, extra_allowed=(), *,
                   measured: bool = False) -> tuple[dict, str]:
    """The linear parameters of a piezo table (shared by kind = "piezo" and a measured plant's
    [plant.simulation]).

    ``measured``: a measured stage's table, whose numbers are the user's: ``b`` and ``wn``
    required, the four harmonic numbers required unless ``elastic_harmonic = false``, no
    amplifier limit unless ``u_max`` is given (the piezo kind defaults every number to the
    built-in actuator's)."""
    check_keys(table, (*extra_allowed, *_PIEZO_NUMBERS, "elastic_harmonic", "hysteresis_slope",
                       "u_max", "hysteresis"), path)
    defaults = paper_actuator()
    eh = table.get("elastic_harmonic", True)
    if not isinstance(eh, bool):
        raise ConfigError(f"{path}.elastic_harmonic must be true or false, got {eh!r}")
    # the keys given are checked first, then the missing ones named
    params = {k: get_number(table, k, path, float(getattr(defaults, k)), positive=True)
              for k in _PIEZO_NUMBERS if k in table or not measured}
    if measured:
        need = _PIEZO_NUMBERS if eh else ("b", "wn")
        missing = [k for k in need if k not in table]
        if missing:
            raise ConfigError(f"missing key{'s' if len(missing) > 1 else ''} "
                              f"{', '.join(repr(f'{path}.{k}') for k in missing)} (a measured "
                              "stage's piezo model takes its numbers from the file"
                              + (", or elastic_harmonic = false" if eh and "b" not in missing
                                 and "wn" not in missing else "") + ")")
        # no harmonic: its numbers are not used (the actuator's defaults fill the fields)
        params.update({k: float(getattr(defaults, k)) for k in _PIEZO_NUMBERS if k not in params})
    for k in ("harmonic_zero_damping", "harmonic_pole_damping"):
        if params[k] > 1:
            raise ConfigError(f"{path}.{k} must be in (0, 1], got {params[k]!r}")
    params = {k: params[k] for k in _PIEZO_NUMBERS}
    params["elastic_harmonic"] = eh
    slope = get_number(table, "hysteresis_slope", path, 0.0)
    if slope <= -1:
        raise ConfigError(f"{path}.hysteresis_slope must be > -1, got {slope!r}")
    params["hysteresis_slope"] = slope
    um_default = math.inf if measured else float(defaults.u_max)
    um = table.get("u_max", um_default)
    if isinstance(um, float) and um == math.inf:
        params["u_max"] = math.inf
    else:
        params["u_max"] = get_number(table, "u_max", path, um_default, positive=True)
    harm = (f"elastic harmonic zero {params['harmonic_zero']:.4g} / pole "
            f"{params['harmonic_pole']:.4g} rad/s" if eh else "no elastic harmonic")
    amp = ("no amplifier limit" if params["u_max"] == math.inf
           else f"amplifier limit +-{params['u_max']:g}")
    return params, (f"primary resonance {params['wn']:.6g} rad/s, {harm}, {amp}")


def _piezo_simulation(table: Mapping, path: str, params: dict, *, measured: bool = False):
    """``(PiezoModel, hysteresis params, FORC identification or None)`` of a piezo table."""
    if measured and "hysteresis" not in table:
        model, hparams, ident = None, {"density": "none"}, None
    else:
        model, hparams, ident = parse_hysteresis(table.get("hysteresis", {}),
                                                 f"{path}.hysteresis")
    try:
        act = piezo_parameters(params)
    except ValueError as exc:
        raise ConfigError(f"[{path}]: {exc}") from None
    return PiezoModel(act, model), hparams, ident


# --- the time-domain model of an LTI plant: [plant.simulation] -------------------------------
#: keys of [plant.simulation] for an LTI model (the tf, ss and ideal kinds; a measured plant's
#: model = "identified" adds "model" and "damping")
LTI_SIMULATION_KEYS = ("delay", "u_min", "u_max", "hysteresis")
#: input-hysteresis operators of [plant.simulation.hysteresis]
HYSTERESIS_OPERATORS = ("preisach", "prandtl-ishlinskii")
#: the most plays of a Prandtl-Ishlinskii input hysteresis (the bound of the Preisach grid)
MAX_PLAYS = 400


def _limit(table: Mapping, key: str, path: str, default: float) -> float:
    """An amplifier limit: a finite number, or inf / -inf for none."""
    v = table.get(key, default)
    if isinstance(v, float) and math.isinf(v):
        return v
    return get_number(table, key, path, default)


def _library_gaussian_defaults() -> dict:
    """The defaults of :meth:`sim.hysteresis.PreisachModel.gaussian` (an LTI plant's density)."""
    import inspect

    return {k: p.default for k, p in
            inspect.signature(PreisachModel.gaussian).parameters.items()
            if p.default is not inspect.Parameter.empty}


def parse_input_hysteresis(table: Mapping, path: str):
    """``[plant.simulation.hysteresis]``: the input hysteresis ``v = H[u]`` of an LTI model.

    ``operator = "preisach"`` (default): the keys of :func:`parse_hysteresis` (``density``
    gaussian / uniform / none with its numbers, defaults those of
    :meth:`sim.hysteresis.PreisachModel.gaussian` / ``uniform``: input range [-1, 1], output
    within +-saturation; or ``forc_file``), the operator alone: ``v = P[u]``, started
    demagnetized. ``operator = "prandtl-ishlinskii"``: ``radii`` (1 to :data:`MAX_PLAYS`
    strictly increasing numbers >= 0, input units), ``weights`` (as many, the loading curve
    strictly increasing) and ``a0`` (> 0, default 1): ``v = a0 u + sum_i w_i p_{r_i}[u]``,
    started virgin (:class:`sim.hysteresis.PrandtlIshlinskii`).

    Returns
    -------
    operator : PreisachModel, PrandtlIshlinskii or None
    params : dict
        JSON-safe description.
    identification : ForcIdentification or None

    Raises
    ------
    ConfigError
        Unknown keys or bad values, naming the key path.
    """
    if not isinstance(table, Mapping):
        raise ConfigError(f"{path} must be a table ([{path}])")
    op = get_str(table, "operator", path, "preisach", choices=HYSTERESIS_OPERATORS)
    if op == "preisach":
        model, params, ident = parse_hysteresis(table, path, defaults=_library_gaussian_defaults(),
                                                extra_allowed=("operator",))
        return model, ({"operator": op, **params} if model is not None else params), ident
    check_keys(table, ("operator", "radii", "weights", "a0"), path)
    radii = get_number_list(table, "radii", path)
    weights = get_number_list(table, "weights", path)
    if len(radii) > MAX_PLAYS:
        raise ConfigError(f"{path}.radii must have at most {MAX_PLAYS} plays, got {len(radii)}")
    if len(weights) != len(radii):
        raise ConfigError(f"{path}.weights must have one weight per radius ({len(radii)}), got "
                          f"{len(weights)}")
    a0 = get_number(table, "a0", path, 1.0, positive=True)
    try:
        model = PrandtlIshlinskii(radii, weights, a0)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"[{path}]: {exc}") from None
    return model, {"operator": op, "radii": list(radii), "weights": list(weights), "a0": a0}, None


def parse_lti_simulation(table: Mapping, path: str, extra_allowed=()) -> tuple:
    """``[plant.simulation]`` of an LTI plant: what the simulation adds to the linear part.

    Keys (all optional): ``delay`` (input delay in samples of the design's ``h``, an integer
    in [0, :data:`sim.models.MAX_DELAY`]), ``u_min`` and ``u_max`` (the amplifier's limits in
    control units, ``u_min < u_max``, either may be -inf / inf; default none: -inf, inf) and
    the sub-table ``[plant.simulation.hysteresis]`` (:func:`parse_input_hysteresis`; default
    none). The chain of one sample: ``u_a = clip(u, u_min, u_max)``, delayed, plus the
    scenario's input disturbance, through the hysteresis, into the linear part (exact ZOH;
    :class:`sim.models.LTIModel`).

    Returns
    -------
    options : dict
        Keyword options of :class:`sim.models.LTIModel`.
    params : dict
        JSON-safe description.
    description : str
        What the options add ("" when none).
    identification : ForcIdentification or None
    """
    if not isinstance(table, Mapping):
        raise ConfigError(f"{path} must be a table ([{path}])")
    check_keys(table, (*extra_allowed, *LTI_SIMULATION_KEYS), path)
    delay = get_number(table, "delay", path, 0, integer=True, minimum=0)
    if delay > MAX_DELAY:
        raise ConfigError(f"{path}.delay must be an integer in [0, {MAX_DELAY}] samples, got "
                          f"{delay}")
    lo = _limit(table, "u_min", path, -math.inf)
    hi = _limit(table, "u_max", path, math.inf)
    if not lo < hi:
        raise ConfigError(f"{path}.u_min must be < {path}.u_max (control units; -inf / inf for "
                          f"none), got u_min = {lo!r}, u_max = {hi!r}")
    hyst, hparams, ident = (parse_input_hysteresis(table["hysteresis"], f"{path}.hysteresis")
                            if "hysteresis" in table else (None, {"density": "none"}, None))
    options = {"delay": delay, "u_min": lo, "u_max": hi, "hysteresis": hyst}
    params = {"delay": delay, "u_min": lo, "u_max": hi, "hysteresis": hparams}
    parts = []
    if hyst is not None:
        what = ("Prandtl-Ishlinskii" if isinstance(hyst, PrandtlIshlinskii) else
                "Preisach (identified from " + hparams["forc_file"] + ")" if "forc_file" in hparams
                else f"{hparams['density']} Preisach")
        parts.append(f"{what} input hysteresis")
    if delay:
        parts.append(f"input delay {delay} sample{'s' if delay > 1 else ''}")
    if math.isfinite(lo) or math.isfinite(hi):
        parts.append(f"amplifier limits [{lo:g}, {hi:g}]")
    return options, params, ", ".join(parts), ident


def _lti_plant_model(table: Mapping, path: str, params: dict, n_states: int, make) -> dict:
    """The time-domain model of a tf / ss / ideal plant: the plant with [plant.simulation].

    Returns ``{"fields": PlantConfig keyword fields, "description": " ; time domain: ..."}`` and
    writes ``params["simulation"]`` when the table is given.
    """
    given = "simulation" in table
    spath = f"{path}.simulation"
    options, sparams, sdesc, ident = parse_lti_simulation(table.get("simulation", {}), spath)
    if not 1 <= n_states <= MAX_STATES:
        why = ("a static plant (no poles) has no dynamics to simulate" if n_states < 1 else
               f"the plant has {n_states} states; the time-domain model takes 1 to {MAX_STATES} "
               f"(give a reduced model of at most {MAX_STATES} states as kind = \"ss\" or "
               "\"tf\" to simulate it)")
        if given:
            raise ConfigError(f"{spath}: {why}")
        return {"fields": {"simulation_missing": why},
                "description": "; no time-domain model"}
    try:
        model = make(**options)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"[{path}]: {exc}") from None
    if given:
        params["simulation"] = sparams
    extras = {} if ident is None else {"forc": ident}
    return {"fields": {"simulation": model, "extras": extras},
            "description": f"; time domain: {sdesc}" if sdesc else ""}


def _identified_model(ident, table: Mapping, path: str, options: dict):
    """The identified ``b / s^n`` with its modes, as an LTI model (model = "identified").

    ``P(s) = b prod_a (s^2 + 2 z w_a s + w_a^2) / (s^k prod_r (s^2 + 2 z w_r s + w_r^2))``
    over the identification's antiresonances ``w_a`` and resonances ``w_r``, one damping ratio
    ``z`` (``damping``: the data's grid does not resolve it), ``k = n - 2 (R - A)`` integrators:
    high-frequency asymptote ``b / s^n``. Realized as a chain of sections (each section's
    resonance paired with an antiresonance when there is one), not a companion form.
    """
    if not ident.trusted or ident.b is None:
        raise ConfigError(f"{path}.model = \"identified\": {ident.what} cannot be used: "
                          + "; ".join(ident.reasons))
    z = get_number(table, "damping", path, positive=True)
    if z > 1:
        raise ConfigError(f"{path}.damping must be in (0, 1], got {z!r}")
    res = sorted(float(w) for w in ident.resonances_rad_s)
    anti = sorted(float(w) for w in ident.antiresonances_rad_s)
    n = int(ident.order)
    k = n - 2 * (len(res) - len(anti))
    if k < 0:
        raise ConfigError(f"{path}.model = \"identified\": {len(res)} resonances and "
                          f"{len(anti)} antiresonances cannot make a plant of relative degree "
                          f"{n} (the identified order)")
    states = k + 2 * len(res)
    if states > MAX_STATES:
        raise ConfigError(f"{path}.model = \"identified\": the identified plant has {states} "
                          f"states; the time-domain model takes at most {MAX_STATES}")
    sections = []  # (A, B, C, D) of each factor, in series
    for i, wr in enumerate(res):
        A = np.array([[0.0, 1.0], [-wr * wr, -2 * z * wr]])
        if i < len(anti):
            wa = anti[i]
            # (s^2 + 2 z wa s + wa^2) / (s^2 + 2 z wr s + wr^2) = 1 + (c1 s + c0) / (...)
            sections.append((A, np.array([0.0, 1.0]),
                             np.array([wa * wa - wr * wr, 2 * z * (wa - wr)]), 1.0))
        else:
            sections.append((A, np.array([0.0, 1.0]), np.array([1.0, 0.0]), 0.0))
    sections += [(np.zeros((1, 1)), np.ones(1), np.ones(1), 0.0)] * k
    A, B, C, D = sections[0]
    for A2, B2, C2, D2 in sections[1:]:
        # u -> (A, B, C, D) -> (A2, B2, C2, D2)
        n1 = A.shape[0]
        An = np.zeros((n1 + A2.shape[0],) * 2)
        An[:n1, :n1], An[n1:, n1:], An[n1:, :n1] = A, A2, np.outer(B2, C)
        B = np.concatenate([B, B2 * D])
        C = np.concatenate([C * D2, C2])
        A, D = An, D * D2
    try:
        model = LTIModel(A, ident.b * B, C, ident.b * D, **options)
    except (ValueError, TypeError) as exc:
        raise ConfigError(f"[{path}]: {exc}") from None
    modes = ", ".join(f"{w:.4g}" for w in res) or "none"
    zeros = ", ".join(f"{w:.4g}" for w in anti) or "none"
    desc = (f"the identified b/s^{n} (b = {ident.b:.6g}) with its resonances {modes} and "
            f"antiresonances {zeros} rad/s, damping ratio {z:g} (assumed)")
    return model, desc, z


def parse_plant_piezo(table: Mapping, path: str, parsed: dict) -> PlantConfig:
    """``kind = "piezo"``: the piezo actuator's small-signal model (the default plant).

    :func:`sim.actuator.linearize_ss` of :class:`sim.actuator.PiezoParameters` (defaults: the
    built-in case's actuator, :func:`adrc_design.paper.plant.paper_actuator`, whose ``b`` is
    independent of ``design.b0``). Keys: those numbers, ``elastic_harmonic``
    (bool), ``hysteresis_slope`` (local slope ``dP/dv > -1`` of the Preisach operator; 0 is
    the exact infinitesimal-amplitude plant), ``u_max`` (the amplifier limit, time domain only)
    and the sub-table ``[plant.hysteresis]`` (:func:`parse_hysteresis`; time domain only).
    The time-domain model is the quasilinear actuator itself (:class:`sim.models.PiezoModel`).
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


#: what a measured plant's [plant.simulation] can be
MEASURED_MODELS = ("piezo", "identified")


def parse_plant_frd(table: Mapping, path: str, parsed: dict) -> PlantConfig:
    """``kind = "frd"``: a measured frequency response (CSV, :func:`adrc_design.measured.load_frd`).

    Keys: ``file`` (relative to the TOML file's folder), ``unstable_plant_poles`` and
    ``plant_integrators`` (for the Nyquist criterion, default 0), ``order`` and ``band`` (a
    list ``[lo, hi]`` in rad/s) of the identification shown beside the data
    (:func:`adrc_design.identify.identify_frd`).

    Measured data have no time-domain model of their own: the time-domain parts (simulation,
    baselines, robustness, tuning) need the sub-table ``[plant.simulation]``, with
    ``model =``

    * ``"piezo"`` (the default): a quasilinear piezo model of the stage, the keys of
      ``kind = "piezo"`` with the user's numbers (``b``, ``wn`` required, the four harmonic
      numbers unless ``elastic_harmonic = false``, ``u_max`` default none) and its own
      ``[plant.simulation.hysteresis]`` (default none);
    * ``"identified"``: the identification's ``b / s^n`` with its resonances and
      antiresonances, each mode of damping ratio ``damping`` (required, in (0, 1]: the data's
      grid does not resolve it), with the LTI options ``delay``, ``u_min``, ``u_max`` and
      ``[plant.simulation.hysteresis]`` (:func:`parse_lti_simulation`). Only when asked for:
      the identification is a fit, not the stage.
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
    sim_desc, missing = "", ""
    spath = f"{path}.simulation"
    if "simulation" in table:
        st = table["simulation"]
        if not isinstance(st, Mapping):
            raise ConfigError(f"{spath} must be a table ([{spath}])")
        kind = get_str(st, "model", spath, "piezo", choices=MEASURED_MODELS)
        if kind == "piezo":
            sp, sdesc = _piezo_numbers(st, spath, ("model",), measured=True)
            sim_model, hparams, fident = _piezo_simulation(st, spath, sp, measured=True)
            sp["hysteresis"] = hparams
            sim_desc = f"; time domain: piezo model b = {sp['b']:.6g}, {sdesc}"
        else:
            check_keys(st, ("model", "damping", *LTI_SIMULATION_KEYS), spath)
            options, sp, odesc, fident = parse_lti_simulation(
                {k: v for k, v in st.items() if k not in ("model", "damping")}, spath)
            sim_model, idesc, z = _identified_model(ident, st, spath, options)
            sp = {"damping": z, **sp}
            sim_desc = f"; time domain: {idesc}" + (f", {odesc}" if odesc else "")
        params["simulation"] = {"model": kind, **sp}
        if fident is not None:
            extras["forc"] = fident
    else:
        missing = ("its plant is measured data (kind = \"frd\"), which has no time-domain "
                   f"model: add [{spath}], a piezo model of the stage (model = \"piezo\" with "
                   "b, wn, ...) or model = \"identified\" with damping = ... (the "
                   "identification's b/s^n with its modes)")
    idtxt = (f"identified n = {ident.order}, b = {ident.b:.6g}" if ident.trusted
             else "identification not trusted: " + "; ".join(ident.reasons))
    return PlantConfig(
        kind="frd", params=params, builder=_build_frd,
        description=f"measured frequency response {data.describe()} ({idtxt}){sim_desc}",
        simulation=sim_model, extras=extras, simulation_missing=missing)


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


def _build_ss(params, design):
    import control

    n = len(params["A"])
    return control.ss(params["A"], np.reshape(params["B"], (n, 1)),
                      np.reshape(params["C"], (1, n)), [[params["D"]]], inputs="u",
                      outputs="y")


def parse_analysis(table: Mapping, path: str, parsed: dict) -> AnalysisConfig:
    """``[analysis]``: extra_delay (samples, integer >= 0; discrete designs only)."""
    check_keys(table, ("extra_delay",), path)
    delay = get_number(table, "extra_delay", path, 0, integer=True, minimum=0)
    # each delay sample is one state of the analysed loop (analysis bounds the states)
    if delay > MAX_ANALYSIS_STATES:
        raise ConfigError(f"{path}.extra_delay must be an int in [0, {MAX_ANALYSIS_STATES}] samples, "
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
        why = exc.reason.replace("cannot read the file", "cannot read config file", 1)
        why = why if why.startswith("cannot") else f"cannot read config file: it {why}"
        raise ConfigError(f"{name}: {why}") from None
    try:
        data = tomllib.loads(text.decode("utf-8"), parse_float=_toml_float)
    except UnicodeDecodeError:
        raise ConfigError(f"{name} is not valid TOML (not UTF-8 text)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{name} is not valid TOML ({exc})") from None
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
    "ss": parse_plant_ss,
    "piezo": parse_plant_piezo,
    "frd": parse_plant_frd,
}
