"""Running a population: chunks of stages in process or on Dask, Parquet part files, resume.

Work is split into chunks of consecutive stages, sized by work (:func:`default_chunk`: about
:data:`CHUNK_SECONDS` of simulation each, and at least one chunk per worker thread).
:func:`simulate_stages` runs one chunk: it draws the stages
(:func:`~adrc_design.studies.population.spec.sample_stage`), builds each stage's model and
simulates the rows (stage x design) of each controller kind in as few
:func:`sim.closed_loop.simulate_batch` calls as memory allows (:data:`MAX_ROWS_BYTES`), every
row with its own model, plant variation and noise. A row that diverges is recorded (time,
signal); the other rows of its batch are kept (``on_divergence="record"``). Every row equals
its one-by-one run, so the table does not depend on the engine, the workers or the chunk size.

Engines (:func:`parse_engine`):

* :class:`LocalEngine` - in this process: one worker thread per core (``threads``), each
  computing whole chunks on one core; the compiled loop releases the GIL, so the threads run
  side by side;
* :class:`DaskEngine` - ``distributed.LocalCluster(n_workers=W, threads_per_worker=T)`` (worker
  processes, started and closed here) or a running scheduler at ``tcp://host:port``. A few
  chunks per worker thread are in flight at a time, gathered as they complete, in batches; this
  process writes every finished chunk, so the workers need no shared file system.

A chunk that raises is computed once more; when it fails again it is reported
(:attr:`PopulationRun.failed`) and the run goes on with the others.

Output directory (``out``): ``manifest.json`` (the population and the fingerprint of the case),
``parts/<shard>/part-<start>-<stop>.parquet``, one per chunk, each written under a temporary
name and renamed (atomic), with ``<shard>`` the first 8 of the 12 digits of ``start`` (at most
:data:`SHARD_STAGES` stages per folder; ``pyarrow.parquet.read_table(DIR / "parts")`` reads
the whole table), and ``index.csv``, one line ``start,stop,rows`` per finished part, in the
order the parts finished (which the workers decide). ``resume=True`` reads the index (not the
parts: one listed there is trusted,
one the index misses, e.g. after a crash between the rename and the index line, is checked by
its Parquet metadata), checks the manifest's fingerprint and computes only the stages no part
covers, in chunks of the current size; ``n`` may grow on resume (stage ``i`` depends on
``(seed, i)`` only, so the first stages of a larger population are the smaller one's). The
finished parts are read for the statistics after the computation. Ctrl-C cancels the pending
work and keeps every finished chunk.
"""

from __future__ import annotations

import collections
import itertools
import json
import math
import os
import re
import secrets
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
    "CHUNK_SECONDS",
    "MAX_ROWS_BYTES",
    "ROW_BYTES",
    "SHARD_STAGES",
    "TRACE_BYTES_PER_SAMPLE",
    "DaskEngine",
    "LocalEngine",
    "PopulationRun",
    "available_memory",
    "check_memory",
    "check_output",
    "dask_setup",
    "default_chunk",
    "memory_estimate",
    "parse_engine",
    "read_parts",
    "run_population",
    "simulate_stages",
]

#: simulated time a chunk is sized for by default (s): long beside the per-chunk cost of an
#: engine (a Dask round trip, a part file), short enough for progress and for Ctrl-C
CHUNK_SECONDS = 0.5
#: the compiled loop's cost per sample assumed when sizing chunks (s; a fast core's: on slower
#: machines a chunk takes longer than CHUNK_SECONDS, never much shorter)
_STEP_SECONDS = 30e-9
#: per-trajectory setup and figures assumed when sizing chunks (s)
_ROW_SECONDS = 0.2e-3
#: memory for the traces of one simulate_batch call (rows x steps x the arrays it holds)
MAX_ROWS_BYTES = 128 * 2**20
#: bytes one table row takes at the peak of collecting a run (measured: the chunks' tables and
#: the concatenated, sorted table side by side; tests/test_population.py measures it again)
ROW_BYTES = 512
#: bytes per sample and trajectory a simulate_batch call and its figures hold at their peak
#: (measured with tracemalloc: the kernel's six traces, the ideal loop, the errors and masks)
TRACE_BYTES_PER_SAMPLE = 96
#: stages per shard folder of the part files
SHARD_STAGES = 10**4
_PART = re.compile(r"^part-(\d{12})-(\d{12})\.parquet$")
_SHARD = re.compile(r"^\d{8}$")
_FORMAT = "adrc-design population 2"
#: chunks in flight per worker thread of a Dask cluster
_AHEAD = 2
#: attempts per chunk (a failed chunk is computed once more, then reported)
_ATTEMPTS = 2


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
    return max(1, min(64, MAX_ROWS_BYTES // (TRACE_BYTES_PER_SAMPLE * n_steps)))


def default_chunk(n: int, designs: int, n_steps: int, workers: int = 1) -> int:
    """Stages per chunk by default: at most about :data:`CHUNK_SECONDS` of work, and a number
    of chunks that is a multiple of the workers (every worker busy to the end).

    Parameters
    ----------
    n : int
        Stages of the population (or still to compute).
    designs : int
        Designs simulated on every stage.
    n_steps : int
        Samples of a trajectory.
    workers : int
        Chunks computed at a time (worker threads); a population of few stages is split so
        that each gets one.

    Returns
    -------
    int
        ``>= 1``.
    """
    per_stage = designs * (n_steps * _STEP_SECONDS + _ROW_SECONDS)
    by_work = max(1, math.ceil(CHUNK_SECONDS / per_stage))
    workers = max(1, int(workers))
    # as many chunks as the work needs, rounded up to a multiple of the workers (so that the
    # last round keeps every worker busy), then of equal size
    chunks = math.ceil(max(1, int(n)) / by_work)
    chunks = math.ceil(chunks / workers) * workers
    return int(max(1, math.ceil(n / chunks)))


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


_IDEAL: dict = {}


def _ideal(scenario, wc: float, order: int) -> np.ndarray:
    # the ideal loop depends on the scenario and wc only: computed once per process, not per
    # batch (it cost about a sixth of a chunk's time); a dict, not an lru_cache, so that the
    # worker threads share one lookup without a lock (a race computes it twice, harmlessly)
    key = (scenario, float(wc), int(order))
    y = _IDEAL.get(key)
    if y is None:
        y = ideal_closed_loop(scenario.reference_samples(), wc, scenario.h, order)
        y.setflags(write=False)
        if len(_IDEAL) >= 16:
            _IDEAL.clear()
        _IDEAL[key] = y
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


def _run_rows(case: PopulationCase, stages: list, models: list, rows: list, out: list) -> None:
    """Simulate ``rows`` [(stage index, design)], each on its stage's model, as one batch."""
    res = simulate_batch([case.controllers[d] for _, d in rows], scenario=case.scenario,
                         model=[models[k] for k, _ in rows],
                         plants=[stages[k].plant_variation() for k, _ in rows],
                         seeds=[stages[k].noise_seed for k, _ in rows], chunk=len(rows),
                         on_divergence="record")
    wcs = np.array([case.ideal_wc[d] for _, d in rows])
    if np.all(wcs == wcs[0]):  # one ideal loop for every row: a view, not a copy per row
        y_ideal = np.broadcast_to(_ideal(case.scenario, float(wcs[0]), case.order), res.y.shape)
    else:
        y_ideal = np.stack([_ideal(case.scenario, float(w), case.order) for w in wcs])
    traces = _Traces(y=res.y, r=res.r, u=res.u, u_applied=res.u_applied, ideal_wc=wcs,
                     y_ideal=y_ideal)
    for (k, design), m, exc in zip(rows, compute_metrics_batch(traces, case.scenario),
                                   res.divergence):
        out.append(_record(stages[k], design, exc=exc) if exc is not None
                   else _record(stages[k], design, metrics=m))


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
        Numba threads of the calling thread (the engines pass 1: the chunk runs on one core,
        the engines run several chunks at a time); None keeps the setting.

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
    models = [s.model(case.model) for s in stages]
    ladrc = [d for d in case.spec.designs if isinstance(case.controllers[d], DiscreteLADRC)]
    pid = [d for d in case.spec.designs if d not in ladrc]
    per_call = _rows_per_call(case.scenario.n_steps)
    records: list = []
    for names in (ladrc, pid):  # one controller kind per compiled call
        rows = [(k, d) for k in range(len(stages)) for d in names]
        for i in range(0, len(rows), per_call):
            _run_rows(case, stages, models, rows[i:i + per_call], records)
    return concat_columns([_columns(records)], case.spec)


def _columns(records: list) -> dict:
    out = {}
    for name, kind in COLUMNS:
        vals = [r[name] for r in records]
        out[name] = np.array(vals, dtype=object if kind == "string" else kind)
    return out


def _timed_chunk(case, start, stop, threads=1):
    # runs on an engine's worker thread: the compute time travels back with the chunk
    t0 = time.perf_counter()
    cols = simulate_stages(case, start, stop, threads=threads)
    return cols, time.perf_counter() - t0


def _failure(exc: BaseException) -> str:
    """One line naming what a chunk raised."""
    msg = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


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


def _trace_bytes(n_steps: int, threads: int) -> int:
    """Peak bytes of the simulations running at a time (one simulate_batch call per thread)."""
    return int(threads) * _rows_per_call(n_steps) * TRACE_BYTES_PER_SAMPLE * int(n_steps)


def memory_estimate(n: int, designs: int, n_steps: int, threads: int = 1) -> int:
    """Bytes a population of ``n`` stages needs at its peak in the process that collects it.

    The table (``n * designs`` rows of :data:`ROW_BYTES`, the bytes a row takes at the peak of
    collecting the table) plus the traces of the simulations running in this process at a time
    (``threads`` calls of :func:`sim.closed_loop.simulate_batch`, each
    :data:`TRACE_BYTES_PER_SAMPLE` per sample and row). Both constants are measured
    (``tests/test_population.py`` measures them again with ``tracemalloc``).

    Parameters
    ----------
    n : int
        Stages.
    designs : int
        Designs compared.
    n_steps : int
        Samples of the scenario.
    threads : int
        Chunks simulated in this process at a time (0 when the workers are elsewhere).

    Returns
    -------
    int
    """
    return int(n * designs * ROW_BYTES + _trace_bytes(n_steps, threads))


def check_memory(spec: PopulationSpec, n_steps: int, limit: int | None = None,
                 threads: int = 1, *, duration_option: str = "--duration",
                 n_option: str = "--n") -> int:
    """Raise ValueError when the population does not fit in memory, naming the cause.

    Parameters
    ----------
    spec : PopulationSpec
        The population (its ``n`` and designs).
    n_steps : int
        Samples of the scenario.
    limit : int, optional
        Bytes available (default :func:`available_memory`).
    threads : int
        Chunks simulated in this process at a time.
    duration_option, n_option : str
        How the message names the trajectory's duration and the number of stages.

    Returns
    -------
    int
        The bytes needed (:func:`memory_estimate`).

    Raises
    ------
    ValueError
        More is needed than ``limit``: the traces of the trajectories simulated at a time
        (too long a trajectory: ``duration_option`` named) or the table (too many stages:
        ``n_option`` named).
    """
    limit = available_memory() if limit is None else int(limit)
    table = spec.n * len(spec.designs) * ROW_BYTES
    traces = _trace_bytes(n_steps, max(1, threads))
    need = table + traces
    if need <= limit:
        return need
    gib = 2**30
    if traces >= table:
        raise ValueError(f"{duration_option} {spec.duration if spec.duration is not None else ''}"
                         f"{' s' if spec.duration is not None else ''} gives {n_steps:,} samples a "
                         f"trajectory, whose traces need about {traces / gib:.3g} GiB in the "
                         f"{max(1, threads)} simulation(s) run at a time, more than the "
                         f"{limit / gib:.3g} GiB available: shorten the duration".replace("  ", " "))
    raise ValueError(f"{n_option} {spec.n} needs about {need / gib:.3g} GiB for its table of "
                     f"{spec.n * len(spec.designs)} rows, more than the {limit / gib:.3g} "
                     f"GiB available: run fewer stages")


# ----------------------------------------------------------------------------- engines
def _cores() -> int:
    import numba

    return max(1, int(numba.config.NUMBA_NUM_THREADS))


@dataclass(frozen=True)
class LocalEngine:
    """Run the chunks in this process, several at a time.

    Parameters
    ----------
    threads : int or None
        Worker threads, each computing whole chunks on one core (the compiled loop releases
        the GIL); ``None`` (default): one per core numba may use. With 1 the chunks run in the
        calling thread, one after the other.
    """

    threads: int | None = None

    def __post_init__(self) -> None:
        if self.threads is not None and (isinstance(self.threads, bool) or not isinstance(
                self.threads, (int, np.integer)) or self.threads < 1):
            raise ValueError(f"threads must be None or an integer >= 1, got {self.threads!r}")

    @property
    def parallelism(self) -> int:
        """Chunks computed at a time (the worker threads)."""
        return _cores() if self.threads is None else int(self.threads)

    @property
    def local_threads(self) -> int:
        """Worker threads on this machine (the memory bound counts their traces)."""
        return self.parallelism

    def describe(self) -> str:
        """One line for the progress and the summary.

        Returns
        -------
        str
        """
        return f"in process, {self.parallelism} thread(s)"

    def check(self) -> None:
        """Nothing to check in process."""

    def run(self, case: PopulationCase, chunks: Sequence[tuple[int, int]],
            done: Callable[[int, int, dict, float], None],
            failed: Callable[[int, int, str], None]) -> None:
        """Compute every chunk; hand each to ``done(start, stop, columns, seconds)`` as it
        finishes, or to ``failed(start, stop, message)`` after its second failure.

        Parameters
        ----------
        case : PopulationCase
            The case.
        chunks : sequence of (int, int)
            Stage ranges.
        done, failed : callable
            Called in this thread.
        """
        import numba

        before = numba.get_num_threads()
        try:
            with _one_blas_thread():
                self._threads(case, chunks, done, failed)
        finally:
            numba.set_num_threads(before)

    def _threads(self, case, chunks, done, failed) -> None:
        from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

        n = max(1, min(self.parallelism, len(chunks)))
        pool = ThreadPoolExecutor(max_workers=n, thread_name_prefix="population")
        pending = collections.deque((int(a), int(b), 0) for a, b in chunks)
        running: dict = {}
        try:
            while pending or running:
                while pending and len(running) < _AHEAD * n:
                    start, stop, attempt = pending.popleft()
                    running[pool.submit(_timed_chunk, case, start, stop)] = (start, stop, attempt)
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for f in sorted(finished, key=lambda f: running[f]):
                    start, stop, attempt = running.pop(f)
                    exc = f.exception()
                    if exc is None:
                        done(start, stop, *f.result())
                    elif attempt + 1 < _ATTEMPTS:
                        pending.appendleft((start, stop, attempt + 1))
                    else:
                        failed(start, stop, _failure(exc))
        finally:
            # an interrupt: the chunks not started are dropped; the running ones end on their
            # own (a compiled loop cannot be stopped) and are not stored
            pool.shutdown(wait=False, cancel_futures=True)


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


#: a process in our process group that reports a Ctrl-C while we ignore it (exit 0), or ends
#: when we close its stdin (exit 1)
_SENTINEL = ("import os, signal, sys\n"
             "signal.signal(signal.SIGINT, lambda *a: os._exit(0))\n"
             "sys.stdout.write('r'); sys.stdout.flush()\n"
             "sys.stdin.read(); os._exit(1)\n")


def _local_cluster(distributed, workers: int, threads: int):
    """A ``distributed.LocalCluster`` whose worker processes ignore Ctrl-C.

    Ctrl-C at the terminal reaches the whole process group; the interrupt is this process's to
    handle (in one line), not the workers' to print tracebacks for. The workers are started
    with SIGINT ignored, which they inherit for life (Python leaves an ignored SIGINT
    ignored); a worker the cluster starts again later ignores it from :func:`dask_setup` on.
    Meanwhile a sentinel process of the same group notices a Ctrl-C, which is raised here as
    KeyboardInterrupt once the cluster is up (and closed): a Ctrl-C is never lost.
    """
    import signal
    import subprocess
    import threading

    def start():
        return distributed.LocalCluster(
            n_workers=workers, threads_per_worker=threads, processes=True, host="127.0.0.1",
            dashboard_address=None, silence_logs=50, preload=[__name__])

    if threading.current_thread() is not threading.main_thread():
        return start()  # no signal handling off the main thread
    watch = subprocess.Popen([sys.executable, "-I", "-S", "-c", _SENTINEL], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    try:
        watch.stdout.read(1)  # its handler is in place
        old = signal.signal(signal.SIGINT, signal.SIG_IGN)
        try:
            cluster = start()
        finally:
            signal.signal(signal.SIGINT, old)
        if watch.poll() == 0:  # Ctrl-C while the cluster started
            cluster.close()
            raise KeyboardInterrupt
        return cluster
    finally:
        watch.stdin.close()
        watch.wait()


def dask_setup(worker) -> None:
    """Run by each worker process of a local cluster when it starts (Dask's preload hook).

    Ctrl-C at the terminal reaches the whole process group: the workers ignore it and leave it
    to this process, which cancels the run, closes the cluster and says so in one line,
    instead of each worker printing its tracebacks.

    Parameters
    ----------
    worker : distributed.Worker
        The starting worker (unused).
    """
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


#: the longest wait for a scheduler (s): a population needs one that answers
MAX_TIMEOUT = 600.0


@dataclass(frozen=True)
class DaskEngine:
    """Run the chunks on Dask: a local cluster of worker processes or a running scheduler.

    Parameters
    ----------
    address : str or None
        ``tcp://host:port`` of a running scheduler; ``None`` starts a
        ``distributed.LocalCluster`` on the loopback interface for the run.
    workers : int
        Worker processes of the local cluster, >= 1.
    threads : int
        Threads of each worker process of the local cluster, >= 1 (each computes whole
        chunks on one core: the compiled loop releases the GIL).
    timeout : float
        Seconds to wait for the scheduler (and for the local cluster to start), in
        ``(0, MAX_TIMEOUT]``.
    """

    address: str | None = None
    workers: int = 1
    threads: int = 1
    timeout: float = 10.0

    def __post_init__(self) -> None:
        for name in ("workers", "threads"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {v!r}")
        if not (isinstance(self.timeout, (int, float)) and not isinstance(self.timeout, bool)
                and math.isfinite(self.timeout) and 0 < self.timeout <= MAX_TIMEOUT):
            raise ValueError(f"--dask-timeout must be in (0, {MAX_TIMEOUT:g}] s, got "
                             f"{self.timeout!r}")

    @property
    def local_threads(self) -> int:
        """Worker threads on this machine (a local cluster's; 0 for a running scheduler)."""
        return self.workers * self.threads if self.address is None else 0

    @property
    def parallelism(self) -> int:
        """Chunks computed at a time, as far as known before connecting."""
        return self.workers * self.threads if self.address is None else 1

    def describe(self) -> str:
        """One line for the progress and the summary.

        Returns
        -------
        str
        """
        if self.address is None:
            return (f"dask local cluster, {self.workers} worker process(es) x {self.threads} "
                    "thread(s)")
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
            cluster = _local_cluster(distributed, int(self.workers), int(self.threads))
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
            done: Callable[[int, int, dict, float], None],
            failed: Callable[[int, int, str], None]) -> None:
        """Submit the chunks, a few per worker thread ahead, and hand each to ``done`` as it
        finishes (any order), or to ``failed`` after its second failure.

        Parameters
        ----------
        case : PopulationCase
            The case (sent to the workers once).
        chunks : sequence of (int, int)
            Stage ranges.
        done : callable
            ``done(start, stop, columns, seconds)``, called in this process.
        failed : callable
            ``failed(start, stop, message)``, called in this process.

        Raises
        ------
        KeyboardInterrupt
            After cancelling the pending chunks (the finished ones were handed to ``done``).
        """
        distributed = _require("distributed")

        if not chunks:
            return
        client, cluster = self.connect()
        run = secrets.token_hex(4)  # keys of this run only, on a scheduler shared with others
        futures: dict = {}
        try:
            [case_f] = client.scatter([case], broadcast=True, hash=False)
            ahead = _AHEAD * max(1, sum(client.nthreads().values()))
            pending = collections.deque((int(a), int(b), 0) for a, b in chunks)

            def submit():
                start, stop, attempt = pending.popleft()
                f = client.submit(_timed_chunk, case_f, start, stop, 1, pure=False,
                                  key=f"population-{run}-{start}-{stop}-{attempt}")
                futures[f.key] = (f, start, stop, attempt)
                return f

            ac = distributed.as_completed([submit() for _ in range(min(ahead, len(pending)))],
                                          with_results=True, raise_errors=False)
            for batch in ac.batches():
                for f, result in sorted(batch, key=lambda fr: futures[fr[0].key][1:]):
                    _, start, stop, attempt = futures.pop(f.key)
                    ok = f.status == "finished"
                    f.release()
                    if ok:
                        done(start, stop, *result)
                    elif attempt + 1 < _ATTEMPTS:
                        pending.appendleft((start, stop, attempt + 1))
                    else:
                        failed(start, stop, _failure(result))
                while pending and ac.count() < ahead:
                    ac.add(submit())
        except BaseException:
            if futures:
                client.cancel([f for f, *_ in futures.values()])
            raise
        finally:
            client.close()
            if cluster is not None:
                cluster.close()


_TCP = re.compile(r"^tcp://(\[[0-9A-Fa-f:]+\]|[A-Za-z0-9.\-]+):(\d{1,5})$")
_LOCAL = re.compile(r"^local:(\d+)(?:x(\d+))?$")


def parse_engine(address: str | None, timeout: float = 10.0):
    """The engine of a ``--dask`` value.

    Parameters
    ----------
    address : str or None
        ``None`` (in process), ``"local"`` (a local cluster with one single-threaded worker
        process per core), ``"local:W"`` (``W >= 1`` worker processes of one thread),
        ``"local:WxT"`` (``W`` processes of ``T`` threads) or ``"tcp://host:port"`` (a
        running scheduler).
    timeout : float
        Seconds to wait for the scheduler, in ``(0, MAX_TIMEOUT]``.

    Returns
    -------
    LocalEngine or DaskEngine

    Raises
    ------
    ValueError
        Any other address, ``W`` or ``T`` < 1, a port outside 1-65535 or a timeout out of
        range.
    """
    if address is None:
        return LocalEngine()
    if not isinstance(address, str):
        raise TypeError(f"--dask must be a string, got {address!r}")
    if address == "local":
        return DaskEngine(workers=os.cpu_count() or 1, timeout=timeout)
    if address.startswith("local:"):
        m = _LOCAL.match(address)
        if m is None or int(m.group(1)) < 1 or (m.group(2) is not None and int(m.group(2)) < 1):
            raise ValueError(f"--dask local:W or local:WxT needs worker processes W >= 1 (and "
                             f"threads T >= 1), got {address!r}")
        w, t = int(m.group(1)), int(m.group(2) or 1)
        if w * t > 4096:
            raise ValueError(f"--dask {address}: at most 4096 worker threads on one machine, "
                             f"got {w * t}")
        return DaskEngine(workers=w, threads=t, timeout=timeout)
    m = _TCP.match(address)
    if m is None:
        raise ValueError(f"--dask must be 'local', 'local:W', 'local:WxT' or 'tcp://host:port', "
                         f"got {address!r}")
    port = int(m.group(2))
    if not 1 <= port <= 65535:
        raise ValueError(f"--dask port must be in 1-65535, got {port} in {address!r}")
    return DaskEngine(address=address, timeout=timeout)


# ----------------------------------------------------------------------------- files
def _part_name(start: int, stop: int) -> str:
    return f"part-{start:012d}-{stop:012d}.parquet"


def _part_path(parts_dir: Path, start: int, stop: int) -> Path:
    """``parts/<first 8 of the 12 digits of start>/part-<start>-<stop>.parquet``."""
    return parts_dir / f"{start // SHARD_STAGES:08d}" / _part_name(start, stop)


def _schema():
    pa = _require("pyarrow")

    kinds = {"int64": pa.int64(), "float64": pa.float64(), "bool": pa.bool_(),
             "string": pa.string()}
    return pa.schema([(name, kinds[kind]) for name, kind in COLUMNS])


class _Parts:
    """The part files of a run's ``parts/`` folder and their index (written in this process)."""

    def __init__(self, root: Path):
        self.dir = root / "parts"
        self.index = root / "index.csv"
        self._shards: set = set()
        self._log = None

    def write(self, start: int, stop: int, cols: dict) -> Path:
        """Write one chunk's table (atomically) and list it in the index."""
        pa = _require("pyarrow")
        pq = _require("pyarrow.parquet")

        table = pa.Table.from_pydict({k: list(v) if v.dtype == object else v
                                      for k, v in cols.items()}, schema=_schema())
        final = _part_path(self.dir, start, stop)
        if final.parent not in self._shards:
            final.parent.mkdir(exist_ok=True)
            self._shards.add(final.parent)
        tmp = final.parent / f".{final.name}.{os.getpid()}.tmp"
        pq.write_table(table, tmp)
        os.replace(tmp, final)  # atomic: a part exists whole or not at all
        self.add(start, stop, table.num_rows)
        return final

    def add(self, start: int, stop: int, rows: int) -> None:
        """Append one finished part to the index (a line lost in a crash is found again by
        :func:`_finished`: the part's file is there)."""
        if self._log is None:
            self._log = open(self.index, "a+", encoding="ascii")  # noqa: SIM115 - kept open
            if self._log.tell() > 0:  # a line cut short by a crash ends before ours
                self._log.seek(self._log.tell() - 1)
                if self._log.read(1) != "\n":
                    self._log.write("\n")
        self._log.write(f"{start},{stop},{rows}\n")
        self._log.flush()

    def close(self) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None


def _on_disk(parts_dir: Path) -> dict:
    """``{(start, stop): path}`` of the part files under ``parts/`` (names only, no reading);
    temporary files of an interrupted write are removed."""
    found = {}
    if not parts_dir.is_dir():
        return found
    with os.scandir(parts_dir) as shards:
        folders = [e.path for e in shards if e.is_dir(follow_symlinks=False)
                   and _SHARD.match(e.name)]
    for folder in folders:
        with os.scandir(folder) as it:
            for e in it:
                m = _PART.match(e.name)
                if m is not None:
                    found[(int(m.group(1)), int(m.group(2)))] = Path(e.path)
                elif e.name.startswith(".part-") and e.name.endswith(".tmp"):
                    os.unlink(e.path)  # an interrupted write
    return found


def _index(root: Path) -> dict:
    """``{(start, stop): rows}`` from ``index.csv`` (a line cut short is skipped)."""
    out = {}
    try:
        text = (root / "index.csv").read_text(encoding="ascii", errors="replace")
    except FileNotFoundError:
        return out
    for line in text.splitlines():
        f = line.split(",")
        if len(f) == 3 and all(x.isdigit() for x in f):
            out[(int(f[0]), int(f[1]))] = int(f[2])
    return out


def _finished(p: Path, spec: PopulationSpec, parts: _Parts | None = None) -> dict:
    """``{(start, stop): path}`` of the finished parts of the run in ``p``.

    From the index and the part files' names; a part the index does not list is checked by its
    Parquet metadata (and added to the index when ``parts`` is given).

    Raises
    ------
    ValueError
        A part whose rows or columns do not fit the run, or parts that overlap.
    """
    pq = _require("pyarrow.parquet")

    indexed = _index(p)
    found = _on_disk(p / "parts")
    per_stage = len(spec.designs)
    for (a, b), path in sorted(found.items()):
        rows = indexed.get((a, b))
        if rows is None:
            try:
                meta = pq.read_metadata(path)
            except (OSError, ValueError) as exc:
                raise ValueError(f"part file {path} cannot be read ({exc})") from None
            if meta.schema.names != [c for c, _ in COLUMNS]:
                raise ValueError(f"part file {path} does not have the population table's columns")
            rows = meta.num_rows
            if parts is not None and rows == (b - a) * per_stage:
                parts.add(a, b, rows)
        if not (a < b <= spec.n) or rows != (b - a) * per_stage:
            raise ValueError(f"part file {path} does not fit the run ({rows} rows for stages "
                             f"{a}-{b} and {per_stage} designs, n = {spec.n})")
    for (a0, b0), (a1, b1) in itertools.pairwise(sorted(found)):
        if a1 < b0:
            raise ValueError(f"part files overlap: stages {a0}-{b0} and {a1}-{b1}")
    return found


def _read_table(path: Path, rows: int, designs: tuple) -> dict:
    """One part's columns; the strings shared (a design name is one object, not one a row)."""
    pq = _require("pyarrow.parquet")

    t = pq.read_table(path)
    if t.schema.names != [c for c, _ in COLUMNS] or t.num_rows != rows:
        raise ValueError(f"part file {path} does not fit the run ({t.num_rows} rows, "
                         f"{rows} expected)")
    canon = {d: d for d in designs} | {"": ""}
    cols = {}
    for name, kind in COLUMNS:
        col = t.column(name)
        if kind == "string":
            enc = col.combine_chunks().dictionary_encode()
            words = np.array([canon.get(w, w) for w in enc.dictionary.to_pylist()] or [""],
                             dtype=object)
            cols[name] = words[np.asarray(enc.indices.to_numpy(zero_copy_only=False), dtype=np.int64)]
        else:
            cols[name] = col.to_numpy().astype(kind, copy=False)
    return cols


def read_parts(out: str | Path, spec: PopulationSpec) -> tuple[list, list]:
    """The finished chunks of an output directory, read.

    Parameters
    ----------
    out : str or pathlib.Path
        The run's directory.
    spec : PopulationSpec
        The population (each part's row count is checked against its stage range).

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
    found = _finished(Path(out), spec)
    ranges = sorted(found)
    return ranges, [_read_table(found[r], (r[1] - r[0]) * len(spec.designs), spec.designs)
                    for r in ranges]


#: files the population writes into its folder after creating it (its marker lists them)
_LATER = ("summary.json", "index.csv", "parts/*/part-*.parquet", "parts/*/.part-*.tmp")


def _manifest(p: Path, option: str) -> dict:
    manifest = p / "manifest.json"
    if not manifest.exists():
        raise ValueError(f"{option}: {str(p)!r} holds no population run (no manifest.json)")
    try:
        doc = json.loads(manifest.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ValueError(f"{option}: cannot read {manifest} ({exc})") from None
    if isinstance(doc, dict) and doc.get("format") == "adrc-design population 1":
        raise ValueError(f"{option}: {str(p)!r} holds a run of an earlier version of "
                         "adrc-design (one folder of parts, no index), which cannot be resumed: "
                         "--force starts it over")
    if not isinstance(doc, dict) or doc.get("format") != _FORMAT:
        raise ValueError(f"{option}: {manifest} is not a population manifest")
    return doc


def run_size(out: str | Path) -> int | None:
    """The number of stages of the run in ``out`` (its manifest's), or None without one.

    Parameters
    ----------
    out : str or pathlib.Path
        A run's directory.

    Returns
    -------
    int or None
    """
    try:
        doc = _manifest(Path(out), "--resume")
    except ValueError:
        return None
    n = doc.get("spec", {}).get("n")
    return n if isinstance(n, int) and not isinstance(n, bool) and n >= 1 else None


def check_output(out: str | Path, *, resume: bool, fingerprint: str | None = None,
                 force: bool = False, n: int | None = None) -> Path:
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
        Whether a run there is to be completed (or extended).
    fingerprint : str, optional
        The case's fingerprint, compared with the manifest when resuming.
    force : bool
        Start a new run in a folder that holds other files (kept) or the population's own
        previous run (replaced); excludes ``resume``.
    n : int, optional
        The stages of the resumed run: at least the run's (a resumed run may grow).

    Returns
    -------
    pathlib.Path
        The directory, absolute, symbolic links resolved.

    Raises
    ------
    ValueError
        ``out`` is not a directory, cannot be written, holds files the population did not
        write (without ``force``), already holds a run (without ``resume``), holds none,
        another population's or a larger one (with ``resume``).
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
        has_parts = parts.is_dir() and any(True for _ in parts.iterdir())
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
    doc = _manifest(p, "--resume")
    if fingerprint is not None and doc.get("fingerprint") != fingerprint:
        raise ValueError(f"--resume: {str(out)!r} holds a run of another population (different "
                         f"seed, distributions, designs, plant or scenario)")
    had = doc.get("spec", {}).get("n")
    if n is not None and isinstance(had, int) and n < had:
        raise ValueError(f"--n {n} is smaller than the {had} stages of the run in {str(out)!r}: "
                         "--resume completes or extends a run (give --n >= "
                         f"{had}, or leave --n out)")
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

    for name in ("manifest.json", MARKER, "index.csv"):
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
        The table and its statistics (without the stages of failed chunks).
    seconds : float
        Wall time of the computation (without reading earlier parts).
    engine : str
        The engine's description.
    chunks : int
        Chunks of the population (finished before, now, and failed).
    computed : int
        Chunks computed by this run.
    reused : int
        Chunks read from an earlier run (``resume``).
    chunk : int
        Stages per chunk of this run.
    failed : tuple of (int, int, str)
        Chunks that failed twice: ``(start, stop, message)``; their stages are not in the
        table (``resume`` computes them again).
    chunk_seconds : tuple of float
        Compute time of each chunk computed now, in the order they finished.
    read_seconds : float
        Time spent reading the earlier parts.
    out : pathlib.Path or None
        The output directory.
    """

    result: PopulationResult
    seconds: float
    engine: str
    chunks: int
    computed: int
    reused: int
    chunk: int = 0
    failed: tuple = ()
    chunk_seconds: tuple = field(default=(), repr=False)
    read_seconds: float = 0.0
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


class _Progress:
    """The progress lines of a run: every chunk while they are few, about every second else."""

    def __init__(self, say, todo: list, reused: int):
        self.say, self.total, self.reused = say, len(todo), reused
        self.stages_total = sum(b - a for a, b in todo)
        self.done = self.stages = self.failed = 0
        self.t0 = time.perf_counter()
        self.last = -math.inf

    def chunk(self, start: int, stop: int, ok: bool) -> None:
        self.done += 1
        self.stages += (stop - start) if ok else 0
        self.failed += 0 if ok else 1
        now = time.perf_counter()
        if self.total > 100 and now - self.last < 1.0 and self.done < self.total:
            return
        self.last = now
        el = now - self.t0
        left = el / max(1, self.done) * (self.total - self.done)
        fail = f", {self.failed} failed" if self.failed else ""
        self.say(f"chunk {self.done}/{self.total} (stages {start}-{stop - 1}) "
                 f"{'done' if ok else 'FAILED'}{fail}; {self.stages}/{self.stages_total} "
                 f"stages in {el:.1f} s, ~{left:.0f} s left")


def run_population(case: PopulationCase, *, engine=None, out: str | Path | None = None,
                   resume: bool = False, chunk: int | None = None,
                   progress: Callable[[str], None] | None = None,
                   on_chunk: Callable[[int, int], None] | None = None,
                   memory_limit: int | None = None, force: bool = False) -> PopulationRun:
    """Simulate the population of ``case`` and collect its table.

    Parameters
    ----------
    case : PopulationCase
        The case, with its controllers.
    engine : LocalEngine or DaskEngine, optional
        Default :class:`LocalEngine` (every core of this machine).
    out : str or pathlib.Path, optional
        Output directory for the manifest, the index and the Parquet parts (checked before
        any work); ``None`` keeps the table in memory only.
    resume : bool
        Complete the run in ``out`` (needs ``out``); ``case.spec.n`` may exceed the run's.
    chunk : int, optional
        Stages per chunk, >= 1 (default :func:`default_chunk`: about :data:`CHUNK_SECONDS` of
        work, one chunk per worker at least).
    progress : callable, optional
        ``progress(message)`` after chunks (every chunk of a run of up to 100, about one a
        second beyond; the CLI prints to stderr).
    on_chunk : callable, optional
        ``on_chunk(done, total)`` after each chunk is stored (a test may raise
        ``KeyboardInterrupt`` there to interrupt the run).
    memory_limit : int, optional
        Bytes the run may take in this process (default :func:`available_memory`).
    force : bool
        Start a new run in an ``out`` that holds other files (kept) or its own previous run
        (replaced); see :func:`check_output`.

    Returns
    -------
    PopulationRun
        With the failed chunks, if any (:attr:`PopulationRun.failed`): a chunk that raises
        twice does not end the run.

    Raises
    ------
    ValueError
        A bad ``chunk``, ``resume`` without ``out``, an unusable ``out``, or a population
        that does not fit in memory (the bound is computed first).
    KeyboardInterrupt
        Interrupted; every finished chunk is in ``out``.
    """
    if not isinstance(case, PopulationCase):
        raise TypeError("case must be a PopulationCase (population_case(...))")
    if not case.controllers:
        raise ValueError("the case has no controllers (population_case(build_controllers=True))")
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer))
                              or chunk < 1):
        raise ValueError(f"--chunk must be an integer >= 1, got {chunk!r}")
    if resume and out is None:
        raise ValueError("--resume needs --out DIR (the directory of the run to complete)")
    spec = case.spec
    engine = LocalEngine() if engine is None else engine
    n_steps = case.scenario.n_steps
    check_memory(spec, n_steps, memory_limit, engine.local_threads)
    say = progress if progress is not None else (lambda msg: None)
    parts = None
    finished: dict = {}
    fresh = existed = False
    if out is not None:
        p = check_output(out, resume=resume, fingerprint=case.fingerprint, force=force, n=spec.n)
        parts = _Parts(p)
        if resume:
            parts.dir.mkdir(exist_ok=True)
            finished = _finished(p, spec, parts)
            _write_manifest(p, case)  # the run's n, grown or not
        else:
            existed = p.exists()
            fresh = _create_output(p, case, force)
    left = spec.n - sum(b - a for a, b in finished)
    size = (default_chunk(left, len(spec.designs), n_steps, engine.parallelism)
            if chunk is None else int(chunk))
    todo = _missing(spec.n, list(finished), size)
    total = len(todo) + len(finished)
    if finished:
        say(f"resuming: {len(finished)} chunk(s) finished, {len(todo)} to compute")
    new_tables, seconds, failures = [], [], []
    shown = _Progress(say, todo, len(finished))
    stored = {"n": 0}

    def done(start, stop, cols, sec):
        if parts is not None:
            parts.write(start, stop, cols)
        new_tables.append(cols)
        seconds.append(sec)
        stored["n"] += 1
        shown.chunk(start, stop, True)
        if on_chunk is not None:
            on_chunk(stored["n"] + len(finished), total)

    def failed(start, stop, message):
        failures.append((int(start), int(stop), message))
        say(f"stages {start}-{stop - 1} failed twice ({message}); the run goes on without them")
        shown.chunk(start, stop, False)

    say(f"{spec.n} stages x {len(spec.designs)} designs ({', '.join(spec.designs)}), "
        f"{n_steps} steps each, {len(todo)} chunk(s) of <= {size}, {engine.describe()}")
    t0 = time.perf_counter()
    try:
        engine.run(case, todo, done, failed)
    except Exception:
        if fresh and not stored["n"]:  # nothing computed: leave no empty run behind
            if parts is not None:
                parts.close()
            _discard_output(p, existed)
        raise
    except KeyboardInterrupt:
        if out is not None:  # what is kept, and how to go on (without --out nothing is kept)
            print(f"population: interrupted; {len(finished) + stored['n']}/{total} chunks are "
                  f"in {out} (--resume completes the run)", file=sys.stderr, flush=True)
        raise
    finally:
        if parts is not None:
            parts.close()
    elapsed = time.perf_counter() - t0
    t1 = time.perf_counter()
    old = [_read_table(path, (b - a) * len(spec.designs), spec.designs)
           for (a, b), path in sorted(finished.items())]
    read_s = time.perf_counter() - t1
    result = PopulationResult(spec=spec, columns=concat_columns(old + new_tables, spec))
    return PopulationRun(result=result, seconds=elapsed, engine=engine.describe(), chunks=total,
                         computed=stored["n"], reused=len(finished), chunk=size,
                         failed=tuple(sorted(failures)), chunk_seconds=tuple(seconds),
                         read_seconds=read_s, out=None if out is None else Path(out))
