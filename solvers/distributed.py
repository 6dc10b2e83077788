"""Chunked, resumable execution of a study's tasks in-process or on Dask (dask.distributed).

A study cuts its work into a fixed list of chunks (a batch of designs, a batch of trips): the cut depends on
the inputs only, never on the engine or the number of workers, and a chunk is evaluated by one call of a
module-level function ``fn(shared, payload) -> pandas.DataFrame`` whatever runs it. So the serial engine, a
:class:`distributed.LocalCluster` and an external scheduler give bit-identical tables.

:class:`Engine` starts (or connects to) the engine; :func:`run_chunks` evaluates the chunks on it with a
progress bar, retries a failed chunk (each failure is logged and reported in :class:`RunReport`; a chunk that
keeps failing stops the run with :class:`ChunkFailure` after the other chunks are done, never silently
dropped) and stores every finished chunk in a :class:`ChunkStore` (Parquet files in the out folder), so an
interrupted run resumes from the chunks already written. The caller removes the store once its final table
is written whole.

Memory: at most ``2 × n_workers`` chunks are in flight at a time, and a worker holds the shared object (sent
once to each worker) plus one chunk's arrays; each chunk reports the peak resident memory of the process
that ran it (:attr:`RunReport.peak_rss_mb`).
"""

from __future__ import annotations

import importlib
import logging
import os
import sys
import time
import traceback
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import dask
import pandas as pd
from distributed import Client, LocalCluster, as_completed
from tqdm.auto import tqdm

from formulations.errors import InputError
from solvers.chunk_store import ChunkFailure, ChunkStore, RunReport

try:  # peak resident memory of a worker (POSIX); absent on Windows
    import resource
except ImportError:  # pragma: no cover - not POSIX
    resource = None

SERIAL = "serial"
DASK = "dask.distributed"
MODES = ("serial", "local", "scheduler")
DEFAULT_RETRIES = 2
# Dask's nanny sets MALLOC_TRIM_THRESHOLD_=65536 in its workers, which also freezes glibc's mmap threshold: every
# array above 128 kB is then mmapped and page-faulted afresh, and a chunk of the simulator costs ~2.5x the CPU
# time it costs in-process. The LocalCluster is started without it; external workers are reported (describe()).
MALLOC_TRIM = "MALLOC_TRIM_THRESHOLD_"


def default_workers() -> int:
    """Count the cores this process may use (the default size of a LocalCluster).

    Returns
    -------
    int
        ``len(os.sched_getaffinity(0))`` where available, else ``os.cpu_count()``, at least 1.
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class EngineSpec:
    """Which engine runs the chunks.

    Attributes
    ----------
    mode : {"serial", "local", "scheduler"}
        In-process; a LocalCluster started for the run; or an existing Dask scheduler at ``address``.
    n_workers : int, optional
        Workers of the LocalCluster (default :func:`default_workers`).
    address : str, optional
        Scheduler address of mode ``"scheduler"``, e.g. ``tcp://10.0.0.5:8786``.
    memory_limit : str
        Memory limit per LocalCluster worker (Dask syntax: ``"auto"`` shares the machine's memory, ``"4GiB"``).
    """

    mode: str = "local"
    n_workers: int | None = None
    address: str | None = None
    memory_limit: str = "auto"

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise InputError(f"engine: mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if self.n_workers is not None and self.n_workers < 1:
            raise InputError(f"--workers must be ≥ 1, got {self.n_workers}")
        if self.mode == "scheduler" and not self.address:
            raise InputError("engine: a scheduler address is needed, e.g. --scheduler tcp://HOST:8786")


class Engine:
    """A running engine (context manager): nothing for ``serial``, a Dask client otherwise.

    Parameters
    ----------
    spec : EngineSpec
        The engine to start or connect to.
    connect_timeout_s : float
        How long to wait for an external scheduler, s.

    Attributes
    ----------
    name : str
        ``"serial"`` or ``"dask.distributed"`` (as recorded in the studies' JSON).
    client : distributed.Client or None
        The Dask client while the engine runs.
    """

    def __init__(self, spec: EngineSpec, connect_timeout_s: float = 20.0):
        self.spec = spec
        self.connect_timeout_s = connect_timeout_s
        self.name = SERIAL if spec.mode == "serial" else DASK
        self.client: Client | None = None
        self._cluster: LocalCluster | None = None
        self.startup_s = 0.0

    def __enter__(self) -> Engine:
        started = time.perf_counter()
        self._start()
        self.startup_s = time.perf_counter() - started
        return self

    def _start(self) -> None:
        if self.spec.mode == "local":
            n = self.spec.n_workers or default_workers()
            with dask.config.set({f"distributed.nanny.pre-spawn-environ.{MALLOC_TRIM}": None}):
                self._cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                             dashboard_address=None, memory_limit=self.spec.memory_limit,
                                             silence_logs=logging.ERROR)
            self.client = Client(self._cluster)
            self.client.wait_for_workers(n)
        elif self.spec.mode == "scheduler":
            try:
                self.client = Client(self.spec.address, timeout=self.connect_timeout_s)
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError(f"cannot reach the Dask scheduler at {self.spec.address}: {_one_line(exc)}") from exc
            try:
                self.client.wait_for_workers(1, timeout=self.connect_timeout_s)
            except TimeoutError as exc:
                self.client.close()
                raise InputError(f"the Dask scheduler at {self.spec.address} has no workers") from exc

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Close the client and stop a LocalCluster this engine started."""
        if self.client is not None:
            self.client.close()
            self.client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    @property
    def n_workers(self) -> int:
        """Workers that run chunks (1 for the serial engine)."""
        if self.client is None:
            return 1
        return max(1, len(self.client.scheduler_info(n_workers=-1).get("workers", {})))

    def describe(self) -> dict:
        """The engine as recorded in a study's JSON.

        Returns
        -------
        dict
            ``engine`` (``"serial"`` or ``"dask.distributed"``), ``n_workers``, ``scheduler`` (the address of an
            external scheduler, else None), ``cluster`` (``"serial"``, ``"LocalCluster"`` or ``"external"``),
            ``worker_memory_limit_mb`` (per worker, None when unlimited or serial), ``engine_start_s`` (time
            to start or reach the cluster, s) and ``worker_malloc_trim_threshold`` (the workers'
            ``MALLOC_TRIM_THRESHOLD_`` where set, which slows the simulator down; see README).
        """
        limit, trim = None, None
        if self.client is not None:
            limits = [w.get("memory_limit") for w in self.client.scheduler_info(n_workers=-1)["workers"].values()]
            limits = [m for m in limits if m]
            limit = round(min(limits) / 2**20, 1) if limits else None
            trim = sorted({v for v in self.client.run(_getenv, MALLOC_TRIM).values() if v is not None}) or None
        cluster = {"serial": "serial", "local": "LocalCluster", "scheduler": "external"}[self.spec.mode]
        return {"engine": self.name, "n_workers": self.n_workers, "cluster": cluster,
                "scheduler": self.spec.address if self.spec.mode == "scheduler" else None,
                "worker_memory_limit_mb": limit, "engine_start_s": self.startup_s,
                "worker_malloc_trim_threshold": trim}


def call_chunk(fn: Callable[[Any, Any], pd.DataFrame], shared: Any, payload: Any) -> tuple[pd.DataFrame, float | None]:
    """Evaluate one chunk (what a worker runs).

    Parameters
    ----------
    fn : callable
        Module-level ``fn(shared, payload) -> pandas.DataFrame``.
    shared : object
        The object every chunk shares (e.g. the objective).
    payload : object
        The chunk.

    Returns
    -------
    frame : pandas.DataFrame
        ``fn``'s table.
    peak_rss_mb : float or None
        Peak resident memory of this process so far, MiB.
    """
    frame = fn(shared, payload)
    if not isinstance(frame, pd.DataFrame):
        raise TypeError(f"chunk function {fn.__name__} returned {type(frame).__name__}, not a DataFrame")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0 if resource is not None else None
    return frame, rss


def run_chunks(
    fn: Callable[[Any, Any], pd.DataFrame],
    shared: Any,
    payloads: Sequence[Any],
    store: ChunkStore,
    engine: Engine,
    sizes: Sequence[int] | None = None,
    retries: int = DEFAULT_RETRIES,
    progress: bool = True,
    desc: str = "chunks",
    unit: str = "item",
    log: Callable[[str], None] | None = None,
) -> tuple[list[pd.DataFrame], RunReport]:
    """Evaluate every chunk on the engine (resuming from the store) and return the tables in chunk order.

    Parameters
    ----------
    fn : callable
        Module-level ``fn(shared, payload) -> pandas.DataFrame`` (importable by the workers).
    shared : object
        Picklable object passed to every chunk (sent once to each worker).
    payloads : sequence
        One payload per chunk; ``payloads[i]`` is read only when chunk i is submitted.
    store : ChunkStore
        Where finished chunks go (and come back from on a resumed run).
    engine : Engine
        A running engine.
    sizes : sequence of int, optional
        Items per chunk for the progress bar (default 1 each).
    retries : int
        Further attempts of a chunk that raised (≥ 0).
    progress : bool
        Show a tqdm bar on stderr.
    desc, unit : str
        Label and unit of the progress bar and of the log lines.
    log : callable, optional
        Where failures and retries are reported (default: stderr, above the bar).

    Returns
    -------
    frames : list of pandas.DataFrame
        One table per chunk, in chunk order.
    report : RunReport
        Counts of computed, resumed, retried and failed chunks, wall time and peak memory.

    Raises
    ------
    ChunkFailure
        If a chunk failed ``retries + 1`` times (raised after every other chunk is done and stored).
    InputError
        If the workers cannot import ``fn``'s module (the package is not installed on them).
    """
    n = len(payloads)
    if store.n_chunks != n:
        raise ValueError(f"{desc}: the store expects {store.n_chunks} chunks, got {n}")
    sizes = [1] * n if sizes is None else [int(s) for s in sizes]
    start = time.perf_counter()
    report = RunReport(n_chunks=n)
    frames: list[pd.DataFrame | None] = [None] * n
    for i in store.done():
        frames[i] = store.load(i)
    report.resumed = sum(f is not None for f in frames)
    todo = [i for i in range(n) if frames[i] is None]
    bar = tqdm(total=sum(sizes), initial=sum(sizes[i] for i in range(n) if frames[i] is not None), desc=desc,
               unit=unit, disable=not progress, file=sys.stderr, leave=False, dynamic_ncols=True)
    say = log or (lambda s: bar.write(s, file=sys.stderr))
    if report.resumed:
        say(f"{desc}: resuming, {report.resumed} of {n} chunks already in {store.directory}")
    peak: list[float] = []

    def finished(i: int, frame: pd.DataFrame, rss: float | None) -> None:
        store.save(i, frame)
        frames[i] = frame
        report.computed += 1
        report.computed_items += sizes[i]
        if rss is not None:
            peak.append(rss)
        bar.update(sizes[i])

    def failed(i: int, attempt: int, error: str) -> bool:
        """Record a failed attempt; True when the chunk is to be tried again."""
        if attempt <= retries:
            report.retried.append({"chunk": i, "attempt": attempt, "error": error})
            say(f"{desc}: chunk {i} failed (attempt {attempt} of {retries + 1}): {error}; retrying")
            return True
        report.failed.append({"chunk": i, "attempts": attempt, "error": error})
        say(f"{desc}: chunk {i} failed {attempt} time(s), giving up: {error}")
        return False

    try:
        if engine.client is None:
            for i in todo:
                attempt = 1
                while True:
                    try:
                        finished(i, *call_chunk(fn, shared, payloads[i]))
                        break
                    except Exception as exc:  # a failed chunk is retried and reported, never dropped
                        if not failed(i, attempt, _error_line(exc)):
                            break
                        attempt += 1
        elif todo:
            report.warmup_s = _warm_up(engine, fn)
            _run_dask(engine, fn, shared, payloads, todo, finished, failed)
    finally:
        bar.close()
    report.wall_s = time.perf_counter() - start
    report.peak_rss_mb = round(max(peak), 1) if peak else None
    if report.failed:
        raise ChunkFailure(desc, report, store.directory)
    return list(frames), report


def _getenv(name: str) -> str | None:
    """An environment variable of a worker process."""
    return os.environ.get(name)


def _import(module: str) -> None:
    """Import a module in a worker process (the result, a module, does not travel back)."""
    importlib.import_module(module)


def _warm_up(engine: Engine, fn) -> float:
    """Import ``fn``'s module on every worker (once per worker process); returns the time taken, s."""
    started = time.perf_counter()
    try:
        engine.client.run(_import, fn.__module__)
    except ImportError as exc:
        raise InputError(f"the Dask workers cannot import {fn.__module__} ({_one_line(exc)}): install this package "
                         "on every worker") from exc
    return time.perf_counter() - started


def _run_dask(engine: Engine, fn, shared, payloads, todo, finished, failed) -> None:
    """Submit the chunks to the Dask client, at most 2 per worker in flight, and collect them as they finish."""
    client = engine.client
    shared_future = client.scatter(shared, broadcast=True, hash=False)
    window = max(2, 2 * engine.n_workers)
    queue = list(todo)[::-1]
    running = as_completed()
    meta: dict[str, tuple[int, int]] = {}
    token = uuid.uuid4().hex[:8]

    def submit(i: int, attempt: int) -> None:
        key = f"chunk-{i}-try{attempt}-{token}"
        future = client.submit(call_chunk, fn, shared_future, payloads[i], key=key, pure=False, retries=0)
        meta[future.key] = (i, attempt)
        running.add(future)

    while queue and len(meta) < window:
        submit(queue.pop(), 1)
    for future in running:
        i, attempt = meta.pop(future.key)
        if future.status == "finished":
            finished(i, *future.result())
        else:
            try:
                exc = future.exception()
                error = _error_line(exc)
            except Exception as lost:  # the future itself was lost (scheduler gone, cancelled)
                error = _error_line(lost)
            if failed(i, attempt, error):
                submit(i, attempt + 1)
        future.release()
        while queue and len(meta) < window:
            submit(queue.pop(), 1)


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _error_line(exc: BaseException) -> str:
    """``Type: message (file:line)`` of the innermost frame, on one line."""
    where = ""
    tb = traceback.extract_tb(exc.__traceback__) if exc.__traceback__ is not None else []
    if tb:
        where = f" ({Path(tb[-1].filename).name}:{tb[-1].lineno})"
    return f"{type(exc).__name__}: {_one_line(exc)}{where}"


