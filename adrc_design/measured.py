"""Measured data of a plant from CSV files: frequency response, step response, FORCs, scenario.

The loaders read plain comma-separated text with numpy only (python-control is imported when
:meth:`MeasuredFRD.frd` builds its object, :mod:`sim.hysteresis` when :meth:`ForcMeasurement.forc_data`
builds its curves). Every file has one header row naming its columns (any order, extra columns
are ignored); lines starting with ``#`` and blank lines are skipped, so a file may carry its own
notes. Every cell that is read must be a finite number.

File formats
------------
Frequency response (FRD, :func:`load_frd`), one row per measured frequency, frequencies strictly
increasing and > 0:

* the frequency: ``freq_hz`` (Hz) or ``omega_rad_s`` (rad/s);
* the response ``u -> y``: ``re`` and ``im``, or a magnitude ``mag`` (linear) or ``mag_db``
  (``20 log10 |P|``) with ``phase_deg`` (degrees; unwrapped or not).

Step or impulse response (:func:`load_step`): ``t`` (s, strictly increasing), ``u`` (the applied
input) and ``y`` (the measured output). The plant is at rest before the input changes.

First-order reversal curves (FORCs, :func:`load_forc`) of the hysteresis operator, one row per
point: ``alpha`` (the reversal input of the curve), ``beta`` (the input at the point, ``beta <=
alpha``) and ``y`` (the output there). Each curve starts from negative saturation, rises to
``alpha`` and descends; the ``beta`` values of all curves must lie on one grid of inputs
``d_0 < d_1 < ... < d_N`` whose upper values are the reversal inputs (``alpha`` takes the values
``d_1 ... d_N``) and the curve reversing at ``d_i`` must have a point at every ``d_j``, ``j <= i``
(the reversal point itself, ``beta = alpha``, included). ``d_0`` lies below every relay
threshold (negative saturation). This is the layout of Mayergoyz's identification (Mayergoyz
1991) that :meth:`sim.hysteresis.PreisachModel.from_forc` implements; the thresholds are taken
halfway between consecutive grid inputs. For the piezo actuator of :mod:`sim.actuator`
(``x = (I + P)[v]``) the inputs are the internal elongation ``v`` and ``y`` is the hysteretic
part ``x - v``.

Scenario (reference) file (:func:`load_scenario_file`): ``t`` (s, uniformly spaced, no gaps),
``r`` (reference units) and optionally ``d_in`` (input disturbance, control units) and ``d_out``
(output disturbance, reference units).

Limits
------
Only a regular file is read (a FIFO, a device or a directory is refused at once), of at most
:data:`adrc_design.inputs.MAX_DATA_BYTES` (64 MiB), and its data rows are counted before any
cell is parsed: frequencies lie in :data:`adrc_design.limits.FREQUENCY_RANGE`; at most
:data:`analysis.reliability.MAX_FRD_POINTS` (100,000) rows of a
frequency response, :data:`MAX_STEP_POINTS` (1,000,000) of a step response,
:data:`MAX_FORC_POINTS` of FORCs (every curve on a grid of
:data:`adrc_design.limits.MAX_PREISACH_THRESHOLDS` thresholds, which also bounds the grid) and
:data:`MAX_SCENARIO_POINTS` of a scenario. A cell is a plain decimal number: ``1_000`` and
other Python literals are not.

Errors
------
A malformed file raises :class:`MeasuredDataError` (a ``ValueError``) whose one-line message
starts with the file's name and names the row (the line number in the file, counting from 1)
and the column: a file that is not a regular file or is too large, too many rows, a missing
column, a non-numeric, NaN or infinite cell, unsorted or duplicate frequencies or times, a
negative or zero frequency, a gap in a scenario's time column, or fewer rows than
:data:`MIN_FRD_POINTS` / :data:`MIN_STEP_POINTS` / :data:`MIN_SCENARIO_POINTS`.
"""

from __future__ import annotations

import io
import math
import os
import re
from dataclasses import dataclass, field

import numpy as np

from .errors import InvalidParameterError
from .inputs import MAX_DATA_BYTES, InputFileError, read_input_file
from .limits import FREQUENCY_RANGE, MAX_PREISACH_THRESHOLDS

__all__ = [
    "MeasuredDataError",
    "MeasuredFRD",
    "StepResponse",
    "ForcMeasurement",
    "ScenarioFile",
    "load_frd",
    "load_step",
    "load_forc",
    "load_scenario_file",
    "read_csv_columns",
    "MIN_FRD_POINTS",
    "MIN_STEP_POINTS",
    "MIN_SCENARIO_POINTS",
    "TIME_STEP_RTOL",
    "MAX_STEP_POINTS",
    "MAX_STEP_SPAN",
    "MAX_FORC_POINTS",
    "MAX_SCENARIO_POINTS",
]

#: fewest rows of a frequency-response file (the Nyquist closure needs 4 measured points)
MIN_FRD_POINTS = 4
#: fewest rows of a step-response file
MIN_STEP_POINTS = 8
#: fewest rows of a scenario file
MIN_SCENARIO_POINTS = 2
#: a step response's times span at most this (s, 30 years): the repeated integrals of the
#: input grow as the span to the power n + 2
MAX_STEP_SPAN = 1e9
#: most rows of a step-response file
MAX_STEP_POINTS = 1_000_000
#: most rows of a FORC file: every curve of the largest grid the toolkit identifies
#: (:data:`adrc_design.limits.MAX_PREISACH_THRESHOLDS` thresholds N: N (N + 3) / 2 points)
MAX_FORC_POINTS = MAX_PREISACH_THRESHOLDS * (MAX_PREISACH_THRESHOLDS + 3) // 2
#: most rows of a scenario file (the longest scenario the configuration takes, in samples)
MAX_SCENARIO_POINTS = 20_000_000
#: a scenario file's time steps may differ from their median by this fraction (print round-off);
#: a larger step is a gap
TIME_STEP_RTOL = 1e-3


class MeasuredDataError(InputFileError):
    """A measured-data file is malformed; the message names the file, row and column.

    Parameters
    ----------
    message : str
        One line, starting with the file's name (or the data's).
    path : str or os.PathLike, optional
        The file, when the data were read from one.
    reason : str, optional
        The message without the file's name, for a caller that says it its own way.
    """


#: a CSV number: ASCII decimal with an optional exponent, or inf / nan (refused as not finite)
_CSV_NUMBER = re.compile(r"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|inf(?:inity)?|nan)",
                         re.IGNORECASE | re.ASCII)


# --------------------------------------------------------------------------------------
def read_csv_columns(path, required, optional=(), *, alternatives=(), max_rows=None,
                     what="a data file"):
    """Read named numeric columns of a CSV file.

    The file is read by :func:`adrc_design.inputs.read_input_file` (a regular file of at most
    :data:`~adrc_design.inputs.MAX_DATA_BYTES`), and its data rows are counted against
    ``max_rows`` before any cell is parsed. A cell is a plain decimal number (``1.5``,
    ``-2e-3``; ``inf`` and ``nan`` are read and refused as not finite): Python's other
    literals (``1_000``, non-ASCII digits) are not CSV numbers.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.
    required : sequence of str
        Columns that must be present.
    optional : sequence of str, optional
        Columns read when present.
    alternatives : sequence of sequence of str, optional
        Groups of which exactly one column must be present (e.g. ``("freq_hz",
        "omega_rad_s")``); the first present one is read.
    max_rows : int, optional
        The most data rows the file may have (default: no count limit besides the size).
    what : str, optional
        What the file holds, for the row-limit message (``"a frequency response"``).

    Returns
    -------
    columns : dict
        Column name -> float array (only the columns read).
    lines : numpy.ndarray
        The line number in the file (from 1) of each data row.

    Raises
    ------
    MeasuredDataError
        The file cannot be read (not a regular file, too large), has no header, has more
        than ``max_rows`` data rows, lacks a column, or a cell that is read is empty, not a
        number, NaN or infinite (naming the file, line and column).
    """
    name = os.fspath(path)
    try:
        raw_bytes = read_input_file(name, max_bytes=MAX_DATA_BYTES, what="a data file")
    except InputFileError as exc:
        raise MeasuredDataError(str(exc), name) from None
    try:
        text = raw_bytes.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise MeasuredDataError(f"{name}: not a UTF-8 text file", name) from None
    del raw_bytes
    header = None
    rows, lines = [], []
    # lines one at a time (universal newlines): a file of many short rows is refused by the
    # count without a list of all its lines
    for lineno, raw in enumerate(io.StringIO(text, newline=None), start=1):
        s = raw.strip()
        if not s or s.startswith("#"):
            continue
        if header is None:
            header = [c.strip().strip('"').strip("'") for c in s.split(",")]
            header_line = lineno
            continue
        if max_rows is not None and len(rows) >= max_rows:
            raise MeasuredDataError(f"{name}: more than {max_rows:,} data rows (line {lineno}); "
                                    f"{what} has at most {max_rows:,}", name)
        rows.append(s)
        lines.append(lineno)
    del text
    if header is None:
        raise MeasuredDataError(f"{name}: no header row (expected column names such as "
                                f"{', '.join(required) or ', '.join(alternatives[0])})", name)
    index = {}
    for i, col in enumerate(header):
        if col in index:
            raise MeasuredDataError(f"{name}, line {header_line}: column {col!r} appears twice "
                                    "in the header", name)
        index[col] = i
    wanted = list(required)
    for group in alternatives:
        present = [c for c in group if c in index]
        if not present:
            raise MeasuredDataError(f"{name}, line {header_line}: missing column: one of "
                                    f"{', '.join(map(repr, group))} is needed (header: "
                                    f"{', '.join(header)})", name)
        if len(present) > 1:
            raise MeasuredDataError(f"{name}, line {header_line}: columns "
                                    f"{', '.join(map(repr, present))} are alternatives: give "
                                    "one of them", name)
        wanted.append(present[0])
    for col in required:
        if col not in index:
            raise MeasuredDataError(f"{name}, line {header_line}: missing column {col!r} "
                                    f"(header: {', '.join(header)})", name)
    wanted += [c for c in optional if c in index]
    out = {c: np.empty(len(rows)) for c in wanted}
    number = _CSV_NUMBER.fullmatch
    for r, (row, lineno) in enumerate(zip(rows, lines)):
        cells = row.split(",")
        for c in wanted:
            j = index[c]
            cell = cells[j].strip() if j < len(cells) else ""
            if cell == "":
                raise MeasuredDataError(f"{name}, line {lineno}, column {c!r}: empty cell", name)
            if number(cell) is None:
                why = (" (digit separators are not CSV numbers)" if "_" in cell else "")
                raise MeasuredDataError(f"{name}, line {lineno}, column {c!r}: not a number: "
                                        f"{cell!r}{why}", name)
            v = float(cell)
            if not math.isfinite(v):
                raise MeasuredDataError(f"{name}, line {lineno}, column {c!r}: {cell!r} is not "
                                        "finite", name)
            out[c][r] = v
    return out, np.asarray(lines, dtype=int)


def _check_rows(name: str, n: int, minimum: int, what: str) -> None:
    if n < minimum:
        raise MeasuredDataError(f"{name}: {n} data row(s), {what} needs at least {minimum}")


def _check_increasing(name: str, x, lines, col: str, what: str, unit: str) -> None:
    """``x`` (the column as written in the file, in ``unit``) strictly increasing."""
    d = np.diff(x)
    bad = np.nonzero(d <= 0)[0]
    if bad.size:
        i = int(bad[0]) + 1
        kind = "duplicate" if d[i - 1] == 0 else "unsorted"
        raise MeasuredDataError(f"{name}, line {lines[i]}, column {col!r}: {kind} {what} "
                                f"({x[i]:.9g} {unit} after {x[i - 1]:.9g} {unit}; they must be "
                                "strictly increasing)")


# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class MeasuredFRD:
    """A measured frequency response ``u -> y``.

    Attributes
    ----------
    omega : numpy.ndarray
        Frequencies in rad/s, strictly increasing, > 0 (read-only).
    response : numpy.ndarray of complex
        The response at ``omega`` (read-only).
    source : str or None
        The file it was read from.
    lines : numpy.ndarray
        The line number of each point in the file (empty when not read from a file).
    columns : tuple of str
        The columns it was read from.
    """

    omega: np.ndarray
    response: np.ndarray
    source: str | None = None
    lines: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int), repr=False)
    columns: tuple = ()

    def __post_init__(self) -> None:
        w = np.array(self.omega, dtype=float).ravel()
        P = np.array(self.response, dtype=complex).ravel()
        name = self.source or "frequency response"
        if w.shape != P.shape:
            raise InvalidParameterError(f"{name}: omega and response must have the same length, "
                                        f"got {w.size} and {P.size}")
        if w.size < MIN_FRD_POINTS:
            raise MeasuredDataError(f"{name}: {w.size} point(s), a frequency response needs at "
                                    f"least {MIN_FRD_POINTS}")
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(P))):
            raise MeasuredDataError(f"{name}: frequencies and values must be finite")
        if np.any(w <= 0):
            raise MeasuredDataError(f"{name}: frequencies must be > 0")
        if np.any(np.diff(w) <= 0):
            raise MeasuredDataError(f"{name}: frequencies must be strictly increasing")
        lo, hi = FREQUENCY_RANGE
        out = np.nonzero((w < lo) | (w > hi))[0]
        if out.size:
            i = int(out[0])
            lines = np.asarray(self.lines).ravel()
            at = f", line {int(lines[i])}" if lines.size == w.size else ""
            raise MeasuredDataError(f"{name}{at}: frequency {w[i]:.6g} rad/s outside "
                                    f"{lo:g} ... {hi:g} rad/s (the range of a measurement)")
        if np.any(P == 0):
            raise MeasuredDataError(f"{name}: the response must be non-zero (its logarithm is "
                                    "interpolated)")
        for a, v in (("omega", w), ("response", P)):
            v.flags.writeable = False
            object.__setattr__(self, a, v)
        lines = np.array(self.lines, dtype=int).ravel()
        lines.flags.writeable = False
        object.__setattr__(self, "lines", lines)
        object.__setattr__(self, "columns", tuple(self.columns))

    @property
    def rows(self) -> int:
        """Number of measured points."""
        return int(self.omega.size)

    @property
    def frequency_range_rad_s(self) -> tuple:
        """``(lowest, highest)`` measured frequency (rad/s)."""
        return float(self.omega[0]), float(self.omega[-1])

    def frd(self):
        """The response as a python-control ``FrequencyResponseData`` (continuous time).

        Returns
        -------
        control.FrequencyResponseData
        """
        import control

        return control.frd(np.array(self.response), np.array(self.omega), inputs="u",
                           outputs="y")

    def describe(self) -> str:
        """One line: the file, its rows and its frequency range.

        Returns
        -------
        str
        """
        lo, hi = self.frequency_range_rad_s
        where = f"{self.source}" if self.source else "measured frequency response"
        return (f"{where}: {self.rows} points, {lo:.4g} to {hi:.4g} rad/s "
                f"({lo / (2 * math.pi):.4g} to {hi / (2 * math.pi):.4g} Hz)")


def load_frd(path) -> MeasuredFRD:
    """Read a frequency-response CSV file (format in the module docstring).

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    MeasuredFRD

    Raises
    ------
    MeasuredDataError
        A missing column, a bad cell, frequencies not strictly increasing or not > 0, a zero
        response, or fewer than :data:`MIN_FRD_POINTS` rows; the message names the file, line
        and column.
    """
    from analysis.reliability import MAX_FRD_POINTS

    name = os.fspath(path)
    cols, lines = read_csv_columns(path, (), ("re", "im", "mag", "mag_db", "phase_deg"),
                                   alternatives=(("freq_hz", "omega_rad_s"),),
                                   max_rows=MAX_FRD_POINTS, what="a frequency response")
    _check_rows(name, lines.size, MIN_FRD_POINTS, "a frequency response")
    if "freq_hz" in cols:
        fcol, unit, w = "freq_hz", "Hz", 2 * math.pi * cols["freq_hz"]
    else:
        fcol, unit, w = "omega_rad_s", "rad/s", cols["omega_rad_s"]
    bad = np.nonzero(w <= 0)[0]
    if bad.size:
        i = int(bad[0])
        kind = "negative" if w[i] < 0 else "zero"
        raise MeasuredDataError(f"{name}, line {lines[i]}, column {fcol!r}: {kind} frequency "
                                f"{cols[fcol][i]:.9g} {unit} (frequencies must be > 0)")
    lo, hi = FREQUENCY_RANGE
    out = np.nonzero((w < lo) | (w > hi))[0]
    if out.size:  # in the file's own unit: a file in Hz is quoted in Hz
        i, k = int(out[0]), (2 * math.pi if unit == "Hz" else 1.0)
        raise MeasuredDataError(f"{name}, line {lines[i]}, column {fcol!r}: frequency "
                                f"{cols[fcol][i]:.6g} {unit} outside {lo / k:.3g} ... "
                                f"{hi / k:.3g} {unit} (the range of a measurement)", name)
    _check_increasing(name, cols[fcol], lines, fcol, "frequency", unit)
    if np.any(np.diff(w) <= 0):  # distinct in the file, equal after the conversion
        i = int(np.nonzero(np.diff(w) <= 0)[0][0]) + 1
        raise MeasuredDataError(f"{name}, line {lines[i]}, column {fcol!r}: frequency "
                                f"{cols[fcol][i]:.17g} {unit} equals the previous row's after "
                                "conversion to rad/s (they must be distinct)")
    has_reim = "re" in cols or "im" in cols
    has_polar = any(c in cols for c in ("mag", "mag_db", "phase_deg"))
    header_line = int(lines[0]) - 1
    if has_reim and has_polar:
        raise MeasuredDataError(f"{name}: give the response either as 're', 'im' or as 'mag' "
                                "(or 'mag_db'), 'phase_deg', not both")
    if has_reim:
        for c in ("re", "im"):
            if c not in cols:
                raise MeasuredDataError(f"{name}: missing column {c!r} (the response is given as "
                                        "'re', 'im')")
        P = cols["re"] + 1j * cols["im"]
        used = (fcol, "re", "im")
    elif has_polar:
        if "mag" in cols and "mag_db" in cols:
            raise MeasuredDataError(f"{name}: columns 'mag' and 'mag_db' are alternatives: give "
                                    "one of them")
        if "mag" not in cols and "mag_db" not in cols:
            raise MeasuredDataError(f"{name}: missing column: one of 'mag', 'mag_db' is needed "
                                    "with 'phase_deg'")
        if "phase_deg" not in cols:
            raise MeasuredDataError(f"{name}: missing column 'phase_deg' (needed with the "
                                    "magnitude)")
        if "mag" in cols:
            mag, mcol = cols["mag"], "mag"
            badm = np.nonzero(mag <= 0)[0]
            if badm.size:
                i = int(badm[0])
                raise MeasuredDataError(f"{name}, line {lines[i]}, column 'mag': the magnitude "
                                        f"must be > 0 (linear), got {mag[i]:.9g}")
        else:
            mag, mcol = 10.0 ** (cols["mag_db"] / 20.0), "mag_db"
        P = mag * np.exp(1j * np.deg2rad(cols["phase_deg"]))
        used = (fcol, mcol, "phase_deg")
    else:
        raise MeasuredDataError(f"{name}, line {max(header_line, 1)}: missing columns: the "
                                "response is needed as 're', 'im' or 'mag' (or 'mag_db') and "
                                "'phase_deg'")
    zero = np.nonzero(P == 0)[0]
    if zero.size:
        i = int(zero[0])
        raise MeasuredDataError(f"{name}, line {lines[i]}: the response is zero (its logarithm "
                                "is interpolated)")
    return MeasuredFRD(omega=w, response=P, source=name, lines=lines, columns=used)


# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class StepResponse:
    """A measured step (or impulse) response.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times (s), strictly increasing (read-only).
    u : numpy.ndarray
        The applied input (read-only).
    y : numpy.ndarray
        The measured output (read-only).
    source : str or None
        The file it was read from.
    lines : numpy.ndarray
        The line number of each sample in the file.
    """

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    source: str | None = None
    lines: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int), repr=False)

    def __post_init__(self) -> None:
        name = self.source or "step response"
        arrs = [np.array(getattr(self, a), dtype=float).ravel() for a in ("t", "u", "y")]
        if not (arrs[0].shape == arrs[1].shape == arrs[2].shape):
            raise InvalidParameterError(f"{name}: t, u and y must have the same length")
        if arrs[0].size < MIN_STEP_POINTS:
            raise MeasuredDataError(f"{name}: {arrs[0].size} sample(s), a step response needs at "
                                    f"least {MIN_STEP_POINTS}")
        if not all(np.all(np.isfinite(a)) for a in arrs):
            raise MeasuredDataError(f"{name}: t, u and y must be finite")
        if np.any(np.diff(arrs[0]) <= 0):
            raise MeasuredDataError(f"{name}: t must be strictly increasing")
        span = float(arrs[0][-1] - arrs[0][0])
        if not span <= MAX_STEP_SPAN:
            raise MeasuredDataError(f"{name}: the times span {span:.6g} s, more than "
                                    f"{MAX_STEP_SPAN:g} s")
        for a, v in zip(("t", "u", "y"), arrs):
            v.flags.writeable = False
            object.__setattr__(self, a, v)
        lines = np.array(self.lines, dtype=int).ravel()
        lines.flags.writeable = False
        object.__setattr__(self, "lines", lines)

    @property
    def rows(self) -> int:
        """Number of samples."""
        return int(self.t.size)


def load_step(path) -> StepResponse:
    """Read a step- or impulse-response CSV file (columns ``t``, ``u``, ``y``).

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    StepResponse

    Raises
    ------
    MeasuredDataError
        A missing column, a bad cell, times not strictly increasing, or fewer than
        :data:`MIN_STEP_POINTS` rows (naming the file, line and column).
    """
    name = os.fspath(path)
    cols, lines = read_csv_columns(path, ("t", "u", "y"), max_rows=MAX_STEP_POINTS,
                                   what="a step response")
    _check_rows(name, lines.size, MIN_STEP_POINTS, "a step response")
    _check_increasing(name, cols["t"], lines, "t", "time", "s")
    return StepResponse(t=cols["t"], u=cols["u"], y=cols["y"], source=name, lines=lines)


# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class ForcMeasurement:
    """First-order reversal curves on one grid of inputs (layout in the module docstring).

    Attributes
    ----------
    inputs : numpy.ndarray, shape (N + 1,)
        The grid ``d_0 < ... < d_N``; the reversal inputs are ``d_1 ... d_N``.
    outputs : numpy.ndarray, shape (N, N + 1)
        ``outputs[i, j]`` is the output at ``d_j`` on the curve reversing at ``d_{i+1}``
        (NaN for ``j > i + 1``).
    source : str or None
        The file it was read from.
    rows : int
        Number of data rows read.
    """

    inputs: np.ndarray
    outputs: np.ndarray
    source: str | None = None
    rows: int = 0

    def __post_init__(self) -> None:
        d = np.array(self.inputs, dtype=float).ravel()
        f = np.array(self.outputs, dtype=float)
        name = self.source or "FORC data"
        n = d.size - 1
        if n < 2:
            raise MeasuredDataError(f"{name}: FORCs need at least 2 reversal inputs, got {n}")
        if f.shape != (n, n + 1):
            raise InvalidParameterError(f"{name}: outputs must have shape (N, N + 1) = "
                                        f"({n}, {n + 1}), got {f.shape}")
        if not np.all(np.isfinite(d)) or np.any(np.diff(d) <= 0):
            raise MeasuredDataError(f"{name}: the input grid must be finite and strictly "
                                    "increasing")
        for a, v in (("inputs", d), ("outputs", f)):
            v.flags.writeable = False
            object.__setattr__(self, a, v)

    @property
    def thresholds(self) -> np.ndarray:
        """Relay thresholds halfway between consecutive grid inputs, shape (N,)."""
        return 0.5 * (self.inputs[:-1] + self.inputs[1:])

    def forc_data(self):
        """The curves as :class:`sim.hysteresis.ForcData` on :attr:`thresholds`.

        Each grid input ``d_j`` lies inside level ``j`` of those thresholds, where a discrete
        Preisach operator's output is that of the level's canonical input, so the
        identification of :func:`sim.hysteresis.everett_from_forc` applies unchanged.

        Returns
        -------
        sim.hysteresis.ForcData
        """
        from sim.hysteresis import ForcData

        return ForcData(thresholds=self.thresholds.copy(), reversal_inputs=self.inputs[1:].copy(),
                        descent_inputs=self.inputs.copy(), outputs=np.array(self.outputs))


def _grid_key(v: float, scale: float) -> int:
    # grid inputs printed with round-off compare equal to 1e-9 of the input range
    return int(round(v / (scale * 1e-9)))


def load_forc(path) -> ForcMeasurement:
    """Read a FORC CSV file (columns ``alpha``, ``beta``, ``y``; layout in the module docstring).

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    ForcMeasurement

    Raises
    ------
    MeasuredDataError
        A missing column or bad cell, ``beta > alpha``, a point repeated, a ``beta`` off the
        grid of inputs, a curve lacking a grid point below its reversal input, or fewer than
        two curves (naming the file and line, or the curve).
    """
    name = os.fspath(path)
    cols, lines = read_csv_columns(path, ("alpha", "beta", "y"), max_rows=MAX_FORC_POINTS,
                                   what=f"a FORC file (at most {MAX_PREISACH_THRESHOLDS} "
                                        "thresholds)")
    a, b, y = cols["alpha"], cols["beta"], cols["y"]
    if lines.size < 5:
        raise MeasuredDataError(f"{name}: {lines.size} data row(s); FORCs need at least two "
                                "curves (5 points)")
    scale = max(float(np.max(np.abs(np.concatenate([a, b])))), 1e-300)
    over = np.nonzero(b > a + 1e-9 * scale)[0]
    if over.size:
        i = int(over[0])
        raise MeasuredDataError(f"{name}, line {lines[i]}, column 'beta': beta = {b[i]:.9g} lies "
                                f"above the curve's reversal input alpha = {a[i]:.9g}")
    keys_b = {}
    for v in b:
        keys_b.setdefault(_grid_key(v, scale), float(v))
    grid = np.array(sorted(keys_b.values()))
    pos = {_grid_key(v, scale): j for j, v in enumerate(grid)}
    n = grid.size - 1
    if n < 2:
        raise MeasuredDataError(f"{name}: the beta column has {grid.size} distinct value(s); "
                                "FORCs need a grid of at least 3 inputs")
    if n > MAX_PREISACH_THRESHOLDS:  # before the (n, n + 1) table is allocated
        raise MeasuredDataError(f"{name}: the beta column has {grid.size:,} distinct values, a "
                                f"grid of {n:,} thresholds; at most {MAX_PREISACH_THRESHOLDS} "
                                "thresholds are identified (the largest Preisach operator the "
                                "simulation takes)")
    f = np.full((n, n + 1), np.nan)
    seen = {}
    for k in range(lines.size):
        ja = pos.get(_grid_key(a[k], scale))
        if ja is None or ja == 0:
            raise MeasuredDataError(
                f"{name}, line {lines[k]}, column 'alpha': reversal input {a[k]:.9g} is not on "
                "the grid of beta values above its lowest (every reversal input must also be a "
                "point of the curves below it)")
        jb = pos[_grid_key(b[k], scale)]
        key = (ja, jb)
        if key in seen:
            raise MeasuredDataError(f"{name}, line {lines[k]}: the point alpha = {a[k]:.9g}, "
                                    f"beta = {b[k]:.9g} repeats line {seen[key]}")
        seen[key] = int(lines[k])
        f[ja - 1, jb] = y[k]
    for i in range(n):
        missing = [j for j in range(i + 2) if np.isnan(f[i, j])]
        if missing:
            j = missing[0]
            raise MeasuredDataError(
                f"{name}: the curve reversing at alpha = {grid[i + 1]:.9g} has no point at "
                f"beta = {grid[j]:.9g} ({len(missing)} of its {i + 2} grid points missing); every "
                "curve needs every grid input from the lowest up to its reversal input")
    return ForcMeasurement(inputs=grid, outputs=f, source=name, rows=int(lines.size))


# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)  # holds arrays: identity equality
class ScenarioFile:
    """A sampled reference (and optional disturbances) read from a file.

    Attributes
    ----------
    t : numpy.ndarray
        Uniformly spaced sample times (s), read-only.
    r : numpy.ndarray
        Reference (reference units).
    d_in : numpy.ndarray or None
        Input disturbance (control units), when the file has it.
    d_out : numpy.ndarray or None
        Output disturbance (reference units), when the file has it.
    source : str or None
        The file it was read from.
    """

    t: np.ndarray
    r: np.ndarray
    d_in: np.ndarray | None = None
    d_out: np.ndarray | None = None
    source: str | None = None

    def __post_init__(self) -> None:
        for a in ("t", "r", "d_in", "d_out"):
            v = getattr(self, a)
            if v is None:
                continue
            v = np.array(v, dtype=float).ravel()
            v.flags.writeable = False
            object.__setattr__(self, a, v)

    @property
    def rows(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    @property
    def dt(self) -> float:
        """The file's sample spacing (s)."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))


def load_scenario_file(path) -> ScenarioFile:
    """Read a scenario CSV file (``t``, ``r``, optional ``d_in``, ``d_out``).

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    ScenarioFile

    Raises
    ------
    MeasuredDataError
        A missing column or bad cell, times not strictly increasing, a gap (a time step more
        than :data:`TIME_STEP_RTOL` away from the median step), or fewer than
        :data:`MIN_SCENARIO_POINTS` rows (naming the file, line and column).
    """
    name = os.fspath(path)
    cols, lines = read_csv_columns(path, ("t", "r"), ("d_in", "d_out"),
                                   max_rows=MAX_SCENARIO_POINTS, what="a scenario file")
    _check_rows(name, lines.size, MIN_SCENARIO_POINTS, "a scenario")
    t = cols["t"]
    _check_increasing(name, t, lines, "t", "time", "s")
    d = np.diff(t)
    med = float(np.median(d))
    bad = np.nonzero(np.abs(d - med) > TIME_STEP_RTOL * med)[0]
    if bad.size:
        i = int(bad[0]) + 1
        kind = "gap" if d[i - 1] > med else "uneven step"
        raise MeasuredDataError(f"{name}, line {lines[i]}, column 't': {kind} in the time column "
                                f"(step {d[i - 1]:.6g} s, the file's step is {med:.6g} s; a "
                                "scenario file must be uniformly sampled)")
    return ScenarioFile(t=t, r=cols["r"], d_in=cols.get("d_in"), d_out=cols.get("d_out"),
                        source=name)
