"""Running a population: chunks of stages in process or on Dask, Parquet part files, resume.

Work is split into chunks of consecutive stages. :func:`simulate_stages` runs one chunk: it
draws the stages (:func:`~adrc_design.studies.population.spec.sample_stage`), groups those that
share an actuator (the resonance and harmonic factors) and simulates each group and
controller kind as one batch (:func:`sim.closed_loop.simulate_batch`), in sub-batches bounded
in memory (:data:`MAX_ROWS_BYTES`). A row that diverges is recorded (time, signal); the other
rows of its batch are kept (``on_divergence="record"``). Every row equals its one-by-one run,
so the table does not depend on the engine, the workers or the chunk size.

Engines (:func:`parse_engine`):

* :class:`LocalEngine` - in this process, chunk after chunk;
* :class:`DaskEngine` - ``distributed.LocalCluster(n_workers=W, threads_per_worker=1)`` (worker
  processes, started and closed here) or a running scheduler at ``tcp://host:port``. The
  workers compute; this process writes every finished chunk as it arrives, so the workers need
  no shared file system.

Output directory (``out``): ``manifest.json`` (the population and the fingerprint of the case)
and ``parts/part-<start>-<stop>.parquet``, one per chunk, each written under a temporary name and
renamed (atomic), so an interrupted run leaves only whole chunks. ``resume=True`` reads the
finished parts, checks the manifest's fingerprint and computes only the stages no part covers
(in chunks of the current size). Ctrl-C cancels the pending work and keeps every finished chunk.
"""

from __future__ import annotations

import functools
import itertools
import json
import math
import os
import re
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim.closed_loop import simulate_batch
from sim.controllers import DiscreteLADRC
from sim.metrics import WINDOW_NAMES, compute_metrics_batch, ideal_closed_loop

from .spec import FIGURES, PARAMETERS, PopulationCase, PopulationSpec, sample_stage
from .study import COLUMNS, PopulationResult, concat_columns

__all__ = [
    "DEFAULT_CHUNK",
    "MAX_ROWS_BYTES",
    "ROW_BYTES",
    "DaskEngine",
    "LocalEngine",
    "PopulationRun",
    "available_memory",
    "check_memory",
    "check_output",
    "memory_estimate",
    "parse_engine",
    "read_parts",
    "run_population",
    "simulate_stages",
]

#: stages per chunk by default
DEFAULT_CHUNK = 16
#: memory for the traces of one simulate_batch call (rows x steps x the arrays it holds)
MAX_ROWS_BYTES = 128 * 2**20
#: bytes per table row in memory (the numeric columns, the design and signal strings)
ROW_BYTES = 8 * (len(COLUMNS) - 3) + 1 + 2 * 64
#: float64 arrays per trajectory a simulate_batch call holds at its peak
_TRACE_ARRAYS = 9
_PART = re.compile(r"^part-(\d{12})-(\d{12})\.parquet$")
_FORMAT = "adrc-design population 1"


def _require(module: str):
    """Import an optional dependency of the population extra, or say how to install it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise ValueError(f"population runs need {module.split('.')[0]} (pip install "
                         f"'adrc-design[population]')") from None


# ----------------------------------------------------------------------------- one chunk
def _rows_per_call(n_steps: int) -> int:
    return max(1, min(64, MAX_ROWS_BYTES // (8 * _TRACE_ARRAYS * n_steps)))


def _record(stage, design, metrics=None, exc=None) -> dict:
    rec = {"stage": stage.stage, "design": design, **{p: getattr(stage, p) for p in PARAMETERS},
           "noise_seed": stage.noise_seed}
    if metrics is None:
        rec.update({f: math.nan for f in FIGURES})
        rec.update(diverged=True, diverged_time=float(exc.time), diverged_signal=str(exc.signal))
        return rec
    for w in WINDOW_NAMES:
        rec[f"{w}_vs_ideal_pct"] = float(getattr(metrics.errors_vs_ideal, w))
        rec[f"{w}_vs_reference_pct"] = float(getattr(metrics.errors_vs_reference, w))
    rec.update(u_max=metrics.u_max, u_rms=metrics.u_rms,
               saturated_fraction=metrics.saturated_fraction,
               diverged=False, diverged_time=math.nan, diverged_signal="")
    return rec


@functools.lru_cache(maxsize=16)
def _ideal(scenario, wc: float, order: int) -> np.ndarray:
    # the ideal loop depends on the scenario and wc only: computed once per process, not per
    # batch (it cost about a sixth of a chunk's time)
    y = ideal_closed_loop(scenario.reference_samples(), wc, scenario.h, order)
    y.setflags(write=False)
    return y


@dataclass(frozen=True)
class _Traces:
    """What :func:`sim.metrics.compute_metrics_batch` reads of a batch, with the cached ideal loop."""

    y: np.ndarray
    r: np.ndarray
    u: np.ndarray
    u_applied: np.ndarray
    y_ideal: np.ndarray
    ideal_wc: np.ndarray


def _run_rows(case: PopulationCase, model, rows: list, out: list) -> None:
    """Simulate ``rows`` [(stage, design)] on one model; a diverging row is recorded alone."""
    res = simulate_batch([case.controllers[d] for _, d in rows], scenario=case.scenario,
                         model=model, plants=[s.plant_variation() for s, _ in rows],
                         seeds=[s.noise_seed for s, _ in rows], chunk=len(rows),
                         on_divergence="record")
    wcs = np.array([case.ideal_wc[d] for _, d in rows])
    traces = _Traces(y=res.y, r=res.r, u=res.u, u_applied=res.u_applied, ideal_wc=wcs,
                     y_ideal=np.stack([_ideal(case.scenario, float(w), case.order) for w in wcs]))
    for (stage, design), m, exc in zip(rows, compute_metrics_batch(traces, case.scenario),
                                       res.divergence):
        out.append(_record(stage, design, exc=exc) if exc is not None
                   else _record(stage, design, metrics=m))


def simulate_stages(case: PopulationCase, start: int, stop: int, *,
                    threads: int | None = None) -> dict:
    """Simulate stages ``start .. stop-1`` with every design of the case.

    Parameters
    ----------
    case : PopulationCase
        The case (:func:`~adrc_design.studies.population.spec.population_case`).
    start, stop : int
        Stage range, ``0 <= start < stop <= case.spec.n``.
    threads : int, optional
        Numba threads of this process (the Dask engine passes 1: one core per worker).

    Returns
    -------
    dict of str to numpy.ndarray
        The chunk's table (:data:`~adrc_design.studies.population.study.COLUMNS`), rows sorted
        by stage, then design.
    """
    n = case.spec.n
    if not (isinstance(start, (int, np.integer)) and isinstance(stop, (int, np.integer))
            and 0 <= start < stop <= n):
        raise ValueError(f"need 0 <= start < stop <= {n}, got start = {start!r}, stop = {stop!r}")
    if threads is not None:
        import numba

        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    stages = [sample_stage(case.spec, i) for i in range(int(start), int(stop))]
    groups: dict = {}
    for s in stages:
        groups.setdefault(s.actuator_key(), []).append(s)
    ladrc = [d for d in case.spec.designs if isinstance(case.controllers[d], DiscreteLADRC)]
    pid = [d for d in case.spec.designs if d not in ladrc]
    per_call = _rows_per_call(case.scenario.n_steps)
    records: list = []
    for members in groups.values():
        model = members[0].model(case.model)
        for names in (ladrc, pid):
            rows = [(s, d) for s in members for d in names]
            for i in range(0, len(rows), per_call):
                _run_rows(case, model, rows[i:i + per_call], records)
    return concat_columns([_columns(records)], case.spec)


def _columns(records: list) -> dict:
    out = {}
    for name, kind in COLUMNS:
        vals = [r[name] for r in records]
        out[name] = np.array(vals, dtype=object if kind == "string" else kind)
    return out


# ----------------------------------------------------------------------------- memory bound
def available_memory() -> int:
    """Memory this process may use, in bytes (``MemAvailable`` on Linux, else physical).

    Returns
    -------
    int
    """
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - non-POSIX
        return 2**34


def memory_estimate(n: int, designs: int, n_steps: int) -> int:
    """Bytes a population of ``n`` stages needs at its peak in the process that collects it.

    The table (``n * designs`` rows of :data:`ROW_BYTES`, held for the statistics; twice, as
    the parts are concatenated) plus the traces of one ``simulate_batch`` call.

    Parameters
    ----------
    n : int
        Stages.
    designs : int
        Designs compared.
    n_steps : int
        Samples of the scenario.

    Returns
    -------
    int
    """
    rows = _rows_per_call(n_steps)
    return int(2 * n * designs * ROW_BYTES + rows * _TRACE_ARRAYS * 8 * n_steps)


def check_memory(spec: PopulationSpec, n_steps: int, limit: int | None = None) -> int:
    """Raise ValueError when the population's table does not fit in memory.

    Parameters
    ----------
    spec : PopulationSpec
        The population (its ``n`` and designs).
    n_steps : int
        Samples of the scenario.
    limit : int, optional
        Bytes available (default :func:`available_memory`).

    Returns
    -------
    int
        The bytes needed (:func:`memory_estimate`).

    Raises
    ------
    ValueError
        More is needed than ``limit``.
    """
    need = memory_estimate(spec.n, len(spec.designs), n_steps)
    limit = available_memory() if limit is None else int(limit)
    if need > limit:
        raise ValueError(f"--n {spec.n} needs about {need / 2**30:.3g} GiB for its table of "
                         f"{spec.n * len(spec.designs)} rows, more than the {limit / 2**30:.3g} "
                         f"GiB available: run fewer stages")
    return need


# ----------------------------------------------------------------------------- engines
@dataclass(frozen=True)
class LocalEngine:
    """Run the chunks in this process, one after the other.

    Parameters
    ----------
    threads : int or None
        Numba threads during the run (restored afterwards), >= 1; None keeps the process's
        setting. Default 1: a batch holds the 1-3 rows of one stage and controller kind, too
        few to share between threads (on the 2-core development machine one thread ran the
        paper population about 25 % faster than two); a population's parallelism is across
        chunks, on Dask workers.
    """

    threads: int | None = 1

    def __post_init__(self) -> None:
        if self.threads is not None and (isinstance(self.threads, bool) or not isinstance(
                self.threads, (int, np.integer)) or self.threads < 1):
            raise ValueError(f"threads must be None or an integer >= 1, got {self.threads!r}")

    def describe(self) -> str:
        """One line for the progress and the summary.

        Returns
        -------
        str
        """
        return "in process"

    def check(self) -> None:
        """Nothing to check in process."""

    def run(self, case: PopulationCase, chunks: Sequence[tuple[int, int]],
            done: Callable[[int, int, dict, float], None]) -> None:
        """Compute every chunk and hand it to ``done(start, stop, columns, seconds)``.

        Parameters
        ----------
        case : PopulationCase
            The case.
        chunks : sequence of (int, int)
            Stage ranges.
        done : callable
            Called after each chunk, in order.
        """
        import numba

        before = numba.get_num_threads()
        try:
            with _one_blas_thread():
                for start, stop in chunks:
                    t0 = time.perf_counter()
                    cols = simulate_stages(case, start, stop, threads=self.threads)
                    done(start, stop, cols, time.perf_counter() - t0)
        finally:
            numba.set_num_threads(before)


def _one_blas_thread():
    """One BLAS thread while chunks run (a context manager; a no-op without threadpoolctl).

    The chunks call BLAS only on tiny matrices (the actuator's matrix exponential), but idle
    OpenBLAS threads spinning beside the compiled loop cost a 2-core machine about 40 % of the
    in-process rate (measured; Dask's worker processes start with one BLAS thread already).
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - the population extra installs it
        import contextlib

        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def _timed_chunk(case, start, stop, threads):
    # runs on a worker: the compute time travels back with the chunk
    t0 = time.perf_counter()
    with _one_blas_thread():
        cols = simulate_stages(case, start, stop, threads=threads)
    return cols, time.perf_counter() - t0


@dataclass(frozen=True)
class DaskEngine:
    """Run the chunks on Dask: a local cluster of worker processes or a running scheduler.

    Parameters
    ----------
    address : str or None
        ``tcp://host:port`` of a running scheduler; ``None`` starts a
        ``distributed.LocalCluster`` on the loopback interface for the run.
    workers : int
        Worker processes of the local cluster (one thread each), >= 1.
    timeout : float
        Seconds to wait for the scheduler (and for the local cluster to start), > 0.
    """

    address: str | None = None
    workers: int = 1
    timeout: float = 10.0

    def __post_init__(self) -> None:
        if isinstance(self.workers, bool) or not isinstance(self.workers, (int, np.integer)) \
                or self.workers < 1:
            raise ValueError(f"workers must be an integer >= 1, got {self.workers!r}")
        if not (isinstance(self.timeout, (int, float)) and math.isfinite(self.timeout)
                and self.timeout > 0):
            raise ValueError(f"timeout must be finite and > 0 (s), got {self.timeout!r}")

    def describe(self) -> str:
        """One line for the progress and the summary.

        Returns
        -------
        str
        """
        if self.address is None:
            return f"dask local cluster, {self.workers} worker process(es)"
        return f"dask scheduler {self.address}"

    def connect(self):
        """Start the local cluster or connect to the scheduler.

        Returns
        -------
        client, cluster
            A ``distributed.Client`` and the cluster this engine started (or None).

        Raises
        ------
        ValueError
            No scheduler answered within :attr:`timeout`.
        """
        distributed = _require("distributed")

        if self.address is None:
            cluster = distributed.LocalCluster(
                n_workers=int(self.workers), threads_per_worker=1, processes=True,
                host="127.0.0.1", dashboard_address=None, silence_logs=40)
            try:
                client = distributed.Client(cluster, timeout=self.timeout)
            except BaseException:
                cluster.close()
                raise
            return client, cluster
        try:
            client = distributed.Client(self.address, timeout=self.timeout)
        except (OSError, TimeoutError) as exc:
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ValueError(f"--dask {self.address}: no scheduler answered within "
                             f"{self.timeout:g} s ({first})") from None
        return client, None

    def check(self) -> None:
        """Fail early when the scheduler does not answer (a local cluster is not started).

        Raises
        ------
        ValueError
            No scheduler answered within :attr:`timeout`.
        """
        _require("distributed")
        if self.address is not None:
            client, _ = self.connect()
            client.close()

    def run(self, case: PopulationCase, chunks: Sequence[tuple[int, int]],
            done: Callable[[int, int, dict, float], None]) -> None:
        """Submit every chunk and hand each to ``done`` as it finishes (any order).

        Parameters
        ----------
        case : PopulationCase
            The case (sent to the workers once).
        chunks : sequence of (int, int)
            Stage ranges.
        done : callable
            ``done(start, stop, columns, seconds)``, called in this process.

        Raises
        ------
        KeyboardInterrupt
            After cancelling the pending chunks (the finished ones were handed to ``done``).
        """
        distributed = _require("distributed")

        if not chunks:
            return
        client, cluster = self.connect()
        futures = []
        try:
            [case_f] = client.scatter([case], broadcast=True, hash=False)
            index = {}
            for start, stop in chunks:
                f = client.submit(_timed_chunk, case_f, int(start), int(stop), 1, pure=False,
                                  key=f"population-{case.fingerprint[:12]}-{start}-{stop}")
                index[f.key] = (start, stop)
                futures.append(f)
            for f in distributed.as_completed(futures):
                cols, seconds = f.result()
                start, stop = index[f.key]
                f.release()
                done(start, stop, cols, seconds)
        except BaseException:
            pending = [f for f in futures if not f.done()]
            if pending:
                client.cancel(pending)
            raise
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


_TCP = re.compile(r"^tcp://(\[[0-9A-Fa-f:]+\]|[A-Za-z0-9.\-]+):(\d{1,5})$")


def parse_engine(address: str | None, timeout: float = 10.0):
    """The engine of a ``--dask`` value.

    Parameters
    ----------
    address : str or None
        ``None`` (in process), ``"local"`` (a local cluster with one worker per core),
        ``"local:W"`` (``W >= 1`` workers) or ``"tcp://host:port"`` (a running scheduler).
    timeout : float
        Seconds to wait for the scheduler, > 0.

    Returns
    -------
    LocalEngine or DaskEngine

    Raises
    ------
    ValueError
        Any other address, ``W < 1`` or a port outside 1-65535.
    """
    if address is None:
        return LocalEngine()
    if not isinstance(address, str):
        raise TypeError(f"--dask must be a string, got {address!r}")
    if address == "local":
        return DaskEngine(workers=os.cpu_count() or 1, timeout=timeout)
    if address.startswith("local:"):
        w = address[len("local:"):]
        if not w.isdigit() or int(w) < 1:
            raise ValueError(f"--dask local:W needs a worker count W >= 1, got {address!r}")
        return DaskEngine(workers=int(w), timeout=timeout)
    m = _TCP.match(address)
    if m is None:
        raise ValueError(f"--dask must be 'local', 'local:W' or 'tcp://host:port', got {address!r}")
    port = int(m.group(2))
    if not 1 <= port <= 65535:
        raise ValueError(f"--dask port must be in 1-65535, got {port} in {address!r}")
    return DaskEngine(address=address, timeout=timeout)


# ----------------------------------------------------------------------------- files
def _part_name(start: int, stop: int) -> str:
    return f"part-{start:012d}-{stop:012d}.parquet"


def _schema():
    pa = _require("pyarrow")

    kinds = {"int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_(),
             "string": pa.string()}
    return pa.schema([(name, kinds[kind]) for name, kind in COLUMNS])


def _write_part(parts_dir: Path, start: int, stop: int, cols: dict) -> Path:
    pa = _require("pyarrow")
    pq = _require("pyarrow.parquet")

    table = pa.Table.from_pydict({k: list(v) if v.dtype == object else v for k, v in cols.items()},
                                 schema=_schema())
    final = parts_dir / _part_name(start, stop)
    tmp = parts_dir / f".{final.name}.{os.getpid()}.tmp"
    pq.write_table(table, tmp)
    os.replace(tmp, final)  # atomic: a part exists whole or not at all
    return final


def read_parts(out: str | Path, spec: PopulationSpec | None = None) -> tuple[list, list]:
    """The finished chunks of an output directory.

    Parameters
    ----------
    out : str or pathlib.Path
        The run's directory.
    spec : PopulationSpec, optional
        When given, each part's row count is checked against its stage range.

    Returns
    -------
    ranges : list of (int, int)
        Stage ranges of the parts, sorted.
    columns : list of dict
        Their tables, in the same order.

    Raises
    ------
    ValueError
        A part whose name or content does not fit the run.
    """
    pq = _require("pyarrow.parquet")

    parts_dir = Path(out) / "parts"
    ranges, tables = [], []
    if not parts_dir.is_dir():
        return ranges, tables
    for p in sorted(parts_dir.iterdir()):
        m = _PART.match(p.name)
        if m is None:
            continue  # temporary files of an interrupted write, anything else
        start, stop = int(m.group(1)), int(m.group(2))
        t = pq.read_table(p)
        if t.schema.names != [c for c, _ in COLUMNS]:
            raise ValueError(f"part file {p} does not have the population table's columns")
        if spec is not None and (stop > spec.n or t.num_rows != (stop - start) * len(spec.designs)):
            raise ValueError(f"part file {p} does not fit the run ({t.num_rows} rows for stages "
                             f"{start}-{stop} and {len(spec.designs)} designs)")
        cols = {}
        for name, kind in COLUMNS:
            arr = t.column(name).to_numpy(zero_copy_only=False)
            cols[name] = arr.astype(object) if kind == "string" else arr.astype(kind)
        ranges.append((start, stop))
        tables.append(cols)
    covered = sorted(ranges)
    for (a0, b0), (a1, b1) in itertools.pairwise(covered):
        if a1 < b0:
            raise ValueError(f"part files overlap: stages {a0}-{b0} and {a1}-{b1}")
    return ranges, tables


#: files the population writes into its folder after creating it (its marker lists them)
_LATER = ("summary.json", "parts/part-*.parquet", "parts/.part-*.tmp")


def check_output(out: str | Path, *, resume: bool, fingerprint: str | None = None,
                 force: bool = False) -> Path:
    """Check an output directory before any work (nothing is created).

    The toolkit's rules for output folders (:mod:`adrc_design.outputs`): a folder holding
    files the population did not write is refused unless ``force``. A folder holding a
    population run is refused without ``resume`` (it may be an interrupted run worth
    completing) unless ``force`` and the folder is exactly that run (then it is replaced).

    Parameters
    ----------
    out : str or pathlib.Path
        The directory.
    resume : bool
        Whether a run there is to be completed.
    fingerprint : str, optional
        The case's fingerprint, compared with the manifest when resuming.
    force : bool
        Start a new run in a folder that holds other files (kept) or the population's own
        previous run (replaced); excludes ``resume``.

    Returns
    -------
    pathlib.Path
        The directory, absolute, symbolic links resolved.

    Raises
    ------
    ValueError
        ``out`` is not a directory, cannot be written, holds files the population did not
        write (without ``force``), already holds a run (without ``resume``), holds none or
        another population's (with ``resume``).
    """
    from adrc_design.outputs import check_output_dir, output_state

    _require("pyarrow.parquet")
    if resume and force:
        raise ValueError("--force and --resume exclude each other (--resume completes the run "
                         "in --out, --force starts a new one)")
    if resume:  # the user's named run, completed in place: its other files do not matter
        p = output_state(out, "population", "--out").path
        if p.is_dir():
            probe = p / f".write-probe.{os.getpid()}"
            try:
                probe.write_bytes(b"")
                probe.unlink()
            except OSError as exc:
                raise ValueError(f"--out {str(out)!r} is not writable "
                                 f"({exc.strerror or exc})") from None
    else:
        p = check_output_dir(out, "--out", verb="population", force=force)
    manifest = p / "manifest.json"
    parts = p / "parts"
    try:
        has_parts = parts.is_dir() and any(_PART.match(q.name) for q in parts.iterdir())
    except OSError as exc:
        raise ValueError(f"--out {str(out)!r}: cannot read {parts} ({exc.strerror or exc})") from None
    if not resume:
        if manifest.exists() or has_parts:
            own = output_state(p, "population").kind == "own"
            if force and own:
                return p
            raise ValueError(f"--out {str(out)!r} already holds a population run: pass --resume "
                             f"to complete it{', --force to start over' if own else ''} or "
                             "choose another directory")
        return p
    if not manifest.exists():
        raise ValueError(f"--resume: {str(out)!r} holds no population run (no manifest.json)")
    try:
        doc = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ValueError(f"--resume: cannot read {manifest} ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != _FORMAT:
        raise ValueError(f"--resume: {manifest} is not a population manifest")
    if fingerprint is not None and doc.get("fingerprint") != fingerprint:
        raise ValueError(f"--resume: {str(out)!r} holds a run of another population (different "
                         f"n, seed, distributions, designs, plant or scenario)")
    return p


def _create_output(p: Path, case: PopulationCase, force: bool) -> bool:
    """Create the run's folder (manifest, empty ``parts/``, marker) whole; True when the folder
    was new or empty (so a run that fails before its first part may remove it again)."""
    from adrc_design.outputs import atomic_dir, output_state

    fresh = output_state(p, "population").kind in ("missing", "empty")
    with atomic_dir(p, "--out", verb="population", force=force, later=_LATER) as tmp:
        (tmp / "parts").mkdir()
        _write_manifest(tmp, case)
    return fresh


def _discard_output(p: Path, existed: bool) -> None:
    """Remove what :func:`_create_output` made in a new folder (nothing else)."""
    import contextlib

    from adrc_design.outputs import MARKER

    for name in ("manifest.json", MARKER):
        with contextlib.suppress(OSError):
            (p / name).unlink()
    with contextlib.suppress(OSError):
        (p / "parts").rmdir()
    if not existed:
        with contextlib.suppress(OSError):
            p.rmdir()


def _write_manifest(p: Path, case: PopulationCase) -> None:
    doc = {"format": _FORMAT, "fingerprint": case.fingerprint, "spec": case.spec.to_dict(),
           "design": case.design.to_dict(),
           "tuned": None if case.tuned is None else case.tuned.to_dict(),
           "scenario": {"h": case.scenario.h, "duration": case.scenario.duration,
                        "n_steps": case.scenario.n_steps}}
    tmp = p / f".manifest.json.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, p / "manifest.json")


# ----------------------------------------------------------------------------- the run
@dataclass(frozen=True)
class PopulationRun:
    """What :func:`run_population` did.

    Attributes
    ----------
    result : PopulationResult
        The whole table and its statistics.
    seconds : float
        Wall time of the run (without reading earlier parts).
    engine : str
        The engine's description.
    chunks : int
        Chunks of the population (finished before and now).
    computed : int
        Chunks computed by this run.
    reused : int
        Chunks read from an earlier run (``resume``).
    chunk_seconds : tuple of float
        Compute time of each chunk computed now, in the order they finished.
    out : pathlib.Path or None
        The output directory.
    """

    result: PopulationResult
    seconds: float
    engine: str
    chunks: int
    computed: int
    reused: int
    chunk_seconds: tuple = field(repr=False)
    out: Path | None = None


def _missing(n: int, covered: list, chunk: int) -> list:
    """Chunks of at most ``chunk`` stages covering ``0..n-1`` minus the ``covered`` ranges."""
    out, pos = [], 0
    for a, b in sorted(covered) + [(n, n)]:
        while pos < a:
            stop = min(a, pos + chunk)
            out.append((pos, stop))
            pos = stop
        pos = max(pos, b)
    return out


def run_population(case: PopulationCase, *, engine=None, out: str | Path | None = None,
                   resume: bool = False, chunk: int = DEFAULT_CHUNK,
                   progress: Callable[[str], None] | None = None,
                   on_chunk: Callable[[int, int], None] | None = None,
                   memory_limit: int | None = None, force: bool = False) -> PopulationRun:
    """Simulate the population of ``case`` and collect its table.

    Parameters
    ----------
    case : PopulationCase
        The case, with its controllers.
    engine : LocalEngine or DaskEngine, optional
        Default :class:`LocalEngine`.
    out : str or pathlib.Path, optional
        Output directory for the manifest and the Parquet parts (checked before any work);
        ``None`` keeps the table in memory only.
    resume : bool
        Complete the run in ``out`` (needs ``out``).
    chunk : int
        Stages per chunk, >= 1.
    progress : callable, optional
        ``progress(message)`` after each chunk (the CLI prints to stderr).
    on_chunk : callable, optional
        ``on_chunk(done, total)`` after each chunk is stored (a test may raise
        ``KeyboardInterrupt`` there to interrupt the run).
    memory_limit : int, optional
        Bytes the collected table may take (default :func:`available_memory`).
    force : bool
        Start a new run in an ``out`` that holds other files (kept) or its own previous run
        (replaced); see :func:`check_output`.

    Returns
    -------
    PopulationRun

    Raises
    ------
    ValueError
        A bad ``chunk``, ``resume`` without ``out``, an unusable ``out``, or a population
        whose table does not fit in memory (the bound is computed first).
    KeyboardInterrupt
        Interrupted; every finished chunk is in ``out``.
    """
    if not isinstance(case, PopulationCase):
        raise TypeError("case must be a PopulationCase (population_case(...))")
    if not case.controllers:
        raise ValueError("the case has no controllers (population_case(build_controllers=True))")
    if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
        raise ValueError(f"--chunk must be an integer >= 1, got {chunk!r}")
    if resume and out is None:
        raise ValueError("--resume needs --out DIR (the directory of the run to complete)")
    spec = case.spec
    check_memory(spec, case.scenario.n_steps, memory_limit)
    engine = LocalEngine() if engine is None else engine
    say = progress if progress is not None else (lambda msg: None)
    parts_dir = None
    ranges, tables = [], []
    fresh = existed = False
    if out is not None:
        p = check_output(out, resume=resume, fingerprint=case.fingerprint, force=force)
        parts_dir = p / "parts"
        if resume:
            parts_dir.mkdir(exist_ok=True)
            ranges, tables = read_parts(p, spec)
            for q in parts_dir.iterdir():  # leftovers of an interrupted write
                if q.name.startswith(".part-") and q.name.endswith(".tmp"):
                    q.unlink()
        else:
            existed = p.exists()
            fresh = _create_output(p, case, force)
    todo = _missing(spec.n, ranges, int(chunk))
    total = len(todo) + len(ranges)
    if ranges:
        say(f"resuming: {len(ranges)} chunk(s) finished, {len(todo)} to compute")
    new_tables, seconds = [], []
    t0 = time.perf_counter()
    state = {"done": 0, "stages": 0}
    n_todo_stages = sum(b - a for a, b in todo)

    def done(start, stop, cols, sec):
        if parts_dir is not None:
            _write_part(parts_dir, start, stop, cols)
        new_tables.append(cols)
        seconds.append(sec)
        state["done"] += 1
        state["stages"] += stop - start
        el = time.perf_counter() - t0
        left = el / state["stages"] * (n_todo_stages - state["stages"])
        say(f"chunk {state['done']}/{len(todo)} (stages {start}-{stop - 1}) done; "
            f"{state['stages']}/{n_todo_stages} stages in {el:.1f} s, ~{left:.0f} s left")
        if on_chunk is not None:
            on_chunk(state["done"] + len(ranges), total)

    say(f"{spec.n} stages x {len(spec.designs)} designs ({', '.join(spec.designs)}), "
        f"{case.scenario.n_steps} steps each, {len(todo)} chunk(s) of <= {chunk}, "
        f"{engine.describe()}")
    try:
        engine.run(case, todo, done)
    except Exception:
        if fresh and not state["done"]:  # nothing computed: leave no empty run behind
            _discard_output(p, existed)
        raise
    except KeyboardInterrupt:
        where = f"; {len(ranges) + state['done']}/{total} chunks are in {out} (--resume completes " \
                f"the run)" if out is not None else ""
        print(f"population: interrupted after {state['done']} new chunk(s){where}",
              file=sys.stderr, flush=True)
        raise
    elapsed = time.perf_counter() - t0
    result = PopulationResult(spec=spec, columns=concat_columns(tables + new_tables, spec))
    return PopulationRun(result=result, seconds=elapsed, engine=engine.describe(), chunks=total,
                         computed=len(todo), reused=len(ranges), chunk_seconds=tuple(seconds),
                         out=None if out is None else Path(out))
