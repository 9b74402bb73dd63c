"""Batches of jobs: certify grasps or solve objects, many at a time, resumably.

A job file has one JSON object per non-blank line (``docs/batch.md``)::

    {"id": "a1", "object": "paper_ex1", "grasp": {"contacts": [{"link": 0, "index": 17}, ...]}}
    {"id": "b7", "object": "objects/hand.json", "solve": {"seed": 0, "fraction": 0.5}}

``id`` (a string or an integer; default: the line number, 1-based) names the
job's result; ``object`` is an object file or a built-in example name
(relative paths are relative to the current directory); exactly one of
``grasp`` (certify that grasp) and ``solve`` (grasp search + ICRs, options
``seed``, ``fraction``, ``rule``, ``contacts``, ``max_iter``, ``improve``,
``grasp`` to skip the search; ``optimize``, ``budget``, ``max_evaluations``,
``min_quality``, ``objective`` and ``gap`` for the optimizer) says what to do; a solve job runs
:func:`icr_opt.optimize.solve`, as ``icr-opt solve`` does (the job's backend
also searches).  Optional
``backend`` (``hull``, ``conic``, ``both``), ``basis``, ``torque_length``
and ``mu`` override the run's defaults for that job.

A line that is not a JSON object (also one with a duplicate key), an ``id``
of the wrong type, a repeated ``id`` and a file without a job line make the
whole file bad input (:class:`~icr_opt.errors.InputError`, nothing runs).
Everything else that is wrong with a job — a missing object, a contact that
does not exist, a search that fails — is that job's result: a line with
``"error"``; the batch goes on.

Results (:class:`ResultLog`) are appended as complete, fsync'd JSON lines, one
write per chunk (in this process also after ``flush_seconds``);
on reopening, a torn last line (a crash in the middle of a write) is
dropped and the ids already present are skipped, so an interrupted run
resumes without loss or duplicates; :meth:`ResultLog.retry_failed` removes
the error lines first, so that those jobs run again.  A pool worker that
dies costs only the job that killed it an error line (:func:`_run_pool`).  ``.parquet`` output keeps the same
journal beside the file (``OUT.parquet.journal.jsonl``) and writes the
Parquet file atomically when a run completes.

:func:`run_batch` runs the jobs in this process, in a local process pool,
or on a Dask cluster; in every case the work is :func:`run_chunk`, so the
results are the same.  Library code: nothing here prints; progress goes to
a hook.  Modules: :mod:`~icr_opt.jobs.files` (job files, ids, options, the
jobs as they travel to a worker), :mod:`~icr_opt.jobs.run` (:func:`run_chunk`),
:mod:`~icr_opt.jobs.lines` (the result lines, plain certify ones written from
the arrays), :mod:`~icr_opt.jobs.log` (:class:`ResultLog`); the runners are here.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from ..errors import IcrError, InputError
from .files import (
    BOTH,
    BOTH_BACKENDS,
    DEFAULT_CERTIFY_CHUNK,
    DEFAULT_JOB_CHUNK,
    Job,
    JobDefaults,
    backend_choices,
    gc_paused,
    id_key,
    jobs_from_grasps,
    pack_jobs,
    read_jobs,
    unpack_jobs,
)
from .log import ResultLog
from .run import ObjectCache, _error, result_failed, run_chunk

__all__ = [
    "BOTH",
    "BOTH_BACKENDS",
    "backend_choices",
    "DEFAULT_CERTIFY_CHUNK",
    "DEFAULT_FLUSH_SECONDS",
    "DEFAULT_JOB_CHUNK",
    "BatchSummary",
    "Job",
    "JobDefaults",
    "ResultLog",
    "jobs_from_grasps",
    "read_jobs",
    "run_batch",
    "run_chunk",
    "start_workers",
    "import_worker_modules",
    "WORKER_MODULES",
    "id_key",
    "result_failed",
]

# --------------------------------------------------------------------------
# executors
# --------------------------------------------------------------------------

@dataclass
class BatchSummary:
    """What a run did.  ``failed`` counts jobs of the job file whose result (new or old) failed."""

    total: int
    skipped: int
    ran: int = 0
    failed: int = 0
    workers: int = 1
    where: str = "this process"
    seconds: float = 0.0
    failed_ids: list = field(default_factory=list)


def _certify_job(job: Job) -> bool:
    return "grasp" in job.data and "solve" not in job.data


def _only_certify(jobs: list) -> bool:
    """A chunk of certify jobs only: short work that makes no garbage cycles, run with the collector paused
    (:func:`~icr_opt.jobs.files.gc_paused`; a solve job's search runs with it)."""
    return all(_certify_job(j) for j in jobs)


def _certify_chunk(jobs: list, workers: int) -> int:
    """Certify jobs per chunk by default: :data:`DEFAULT_CERTIFY_CHUNK`, smaller when that would leave workers idle."""
    if workers <= 1:
        return DEFAULT_CERTIFY_CHUNK
    n = sum(1 for j in jobs if _certify_job(j))
    return max(DEFAULT_JOB_CHUNK, min(DEFAULT_CERTIFY_CHUNK, -(-n // (4 * workers))))


#: Pieces each of the last chunks of a parallel run is cut in (:func:`_chunks`).
TAPER = 4


def _chunks(jobs: list, size: int, certify_size: int | None = None, workers: int = 1) -> list:
    """Jobs grouped by object (so a worker sees each object in few chunks), ``size`` per chunk.

    With ``certify_size``, the certify jobs (``grasp``, no ``solve``) go in chunks of that size
    after the chunks of the other jobs.  Within each kind the jobs are in the order of their object
    paths (as text), then in their own order.  With ``workers > 1`` the jobs of the last ``workers``
    certify chunks are cut again in pieces of a :data:`TAPER`-th of ``certify_size`` (but not below
    :data:`DEFAULT_JOB_CHUNK` jobs; the last piece holds what is left), so that the workers finish
    together: without it one worker waits, idle, for the other's last whole chunk.
    """
    if certify_size is not None:
        certify, other = [], []
        for j in jobs:
            (certify if _certify_job(j) else other).append(j)
        if certify:
            tail = _chunks(certify, certify_size)
            if workers > 1:
                cut = max(DEFAULT_JOB_CHUNK, -(-certify_size // TAPER))
                ends = [j for c in tail[-workers:] for j in c]
                tail = tail[:-workers] + [ends[s:s + cut] for s in range(0, len(ends), cut)]
            return _chunks(other, size) + tail
    by_object: dict = {}
    for j in jobs:  # a stable sort by object path: one bucket per object
        by_object.setdefault(str(j.object_path), []).append(j)
    order = [j for key in sorted(by_object) for j in by_object[key]]
    return [order[s:s + size] for s in range(0, len(order), size)]


def _watch_parent(parent: int) -> None:
    """Exit once this worker's parent process changes (it died: the worker was re-parented).

    ``parent`` is the parent at the worker's start: the runner's process (spawn start) or the fork
    server's (forkserver start; the server exits when the runner dies).
    """
    import time

    while True:
        time.sleep(0.5)
        if os.getppid() != parent:
            os._exit(1)


def _pool_worker_init(parent: int) -> None:
    """Runs in each pool worker process: Ctrl-C is the parent's business; exit when the parent dies.

    The worker also imports what a chunk needs (the batched certification, the hull backend, the object
    loader) now, at its start: a pool started early (:func:`start_workers`) does it while the parent still
    reads the job file, and a chunk's time is then its jobs'.  Those modules live as long as the worker:
    they are frozen out of the garbage collector's walks (``gc.freeze``, in this process of the pool's own),
    which would otherwise go over them again and again while the chunks run.
    """
    import gc
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _release_fork_server()
    threading.Thread(target=_watch_parent, args=(os.getppid(),), daemon=True).start()
    import_worker_modules()  # already imported when a fork server preloaded them
    gc.freeze()


def _release_fork_server() -> None:
    """In a worker forked by a fork server: close the worker's copy of the server's "runner alive" pipe.

    multiprocessing hands every forked child that pipe's write end; while a
    worker holds it the server cannot see the runner die, so it would never
    exit and the worker never lose its parent (:func:`_watch_parent`).
    Closed, a killed runner takes the server with it, and then the workers.
    """
    import multiprocessing.forkserver as forkserver

    server = getattr(forkserver, "_forkserver", None)
    fd = getattr(server, "_forkserver_alive_fd", None)
    if isinstance(fd, int):  # None in a spawned worker (a fresh interpreter)
        try:
            os.close(fd)
        except OSError:
            pass
        server._forkserver_alive_fd = None


#: What a worker imports at its start (:func:`_pool_worker_init`); a caller that may set process-wide state
#: (the CLI) lets the fork server import them once for all workers (``multiprocessing.set_forkserver_preload``).
WORKER_MODULES = ("icr_opt.batch", "icr_opt.backends.hull", "icr_opt.io", "icr_opt.jobs", "icr_opt.threads", "shapely",
                  "threadpoolctl")


def import_worker_modules() -> None:
    """Import :data:`WORKER_MODULES` (an optional one that is missing, threadpoolctl, is skipped: a chunk does
    without it)."""
    import importlib

    for module in WORKER_MODULES:
        try:
            importlib.import_module(module)
        except ImportError:
            pass


def _ready() -> bool:
    return True


def start_workers(workers: int):
    """A local process pool of ``workers`` processes, started now (for :func:`run_batch`'s ``pool``).

    Each process starts and imports the certification modules in the
    background (:func:`_new_pool`, :func:`_pool_worker_init`), so that a caller who
    starts the pool before reading its job file overlaps the two.  The pool
    is the caller's to shut down (``pool.shutdown()``; :func:`run_batch`
    shuts it down too once its chunks are done).
    """
    ex = _new_pool(workers)

    def start() -> None:  # a submit waits for the new process (for a fork server: until it has preloaded)
        try:
            for _ in range(workers):  # each submit starts one more process while none is idle
                ex.submit(_ready)
        except RuntimeError:  # the caller shut the pool down first: nothing to start
            pass

    threading.Thread(target=start, daemon=True).start()
    return ex


def _run_bounded(submit: Callable, wait_some: Callable, chunks: list, in_flight: int, on_done: Callable) -> None:
    """Keep ``in_flight`` chunks submitted; hand each finished one to ``on_done(chunk, future)``."""
    it = iter(chunks)
    pending: dict = {}

    def fill():
        while len(pending) < in_flight:
            chunk = next(it, None)
            if chunk is None:
                return
            pending[submit(chunk)] = chunk

    fill()
    while pending:
        for fut in wait_some(list(pending)):
            on_done(pending.pop(fut), fut)
        fill()


class _Pending:
    """Results of this process not yet written, as lines (:func:`run_chunk` ``encoded``): ``record`` gets them
    joined, ``(bytes, [(id key, failed), ...])``, once per flush.

    :meth:`add` writes at once when ``seconds`` have passed since the last
    write (0: every result at once, as a line per job); the runner flushes at
    the end of every chunk, so a crash loses at most the chunk in progress.
    """

    def __init__(self, record: Callable[[tuple], None], seconds: float):
        import time

        self._clock = time.monotonic
        self._record = record
        self._seconds = float(seconds)
        self._results: list = []
        self._last = self._clock()

    def add(self, encoded: tuple) -> None:
        data, index = encoded
        if self._seconds <= 0 and len(index) > 1:  # a line per job: the lines of a group one write each
            for line, entry in zip(data.splitlines(keepends=True), index):
                self._results.append((line, [entry]))
                self.flush()
            return
        self._results.append(encoded)
        if self._clock() - self._last >= self._seconds:
            self.flush()

    def flush(self) -> None:
        results, self._results = self._results, []
        if results:
            self._record((b"".join(data for data, _ in results), [e for _, index in results for e in index]))
        self._last = self._clock()


#: Seconds after which the single-process runner writes the finished results of a chunk before its end.
DEFAULT_FLUSH_SECONDS = 1


def run_batch(jobs: list, log: ResultLog, defaults: JobDefaults = JobDefaults(), workers: int = 1,
              scheduler: str | None = None, chunk: int | None = None,
              progress: Callable[[int], None] | None = None, started: Callable[[BatchSummary], None] | None = None,
              flush_seconds: float = DEFAULT_FLUSH_SECONDS, blas_threads: int | None = 1,
              pool=None) -> BatchSummary:
    """Run the jobs not yet in ``log`` and append their results to it.

    Parameters
    ----------
    jobs : list of Job
    log : ResultLog
    defaults : JobDefaults
    workers : int
        1: this process; more: a local process pool of that size (or the
        number of LocalCluster workers with ``scheduler="local"``).
    scheduler : str, optional
        ``"local"`` (a Dask ``LocalCluster`` on 127.0.0.1) or the address of a
        running Dask scheduler, e.g. ``tcp://10.0.0.5:8786``.
    chunk : int, optional
        Jobs per task (default :data:`DEFAULT_JOB_CHUNK`, and
        :data:`DEFAULT_CERTIFY_CHUNK` for certify jobs).  Results are written (one write, one ``fsync``) per
        chunk, so a crash loses at most the chunks in progress.
    progress : callable, optional
        Called with the number of jobs whose results were just written.
    started : callable, optional
        Called with the summary once the work is known (before it starts; with ``scheduler``, once the
        cluster is reached, so that an unreachable scheduler fails before anything is reported).
    flush_seconds : float
        In this process (``workers=1``, no scheduler): also write the
        results finished so far once this many seconds have passed since the
        last write, so that slow jobs (searches) reach the file before their
        chunk ends; 0 writes each result as soon as its job is done.
    blas_threads : int or None
        BLAS threads of each worker (and of this process) while it runs a
        chunk (:func:`icr_opt.threads.blas_threads`; default 1: the products
        are small, and workers share the cores); None leaves them as they are.
    pool : optional
        With ``workers > 1`` and no ``scheduler``: a pool from :func:`start_workers` (of ``workers``
        processes, already warming up) to run the chunks on, even a single one; it is shut down at the end.

    Returns
    -------
    BatchSummary
    """
    import time

    t0 = time.perf_counter()
    todo = [j for j in jobs if j.key not in log.done]
    summary = BatchSummary(len(jobs), len(jobs) - len(todo), workers=workers)
    parallel = workers if scheduler is not None or workers > 1 else 1
    chunks = (_chunks(todo, DEFAULT_JOB_CHUNK, _certify_chunk(todo, parallel), parallel) if chunk is None
              else _chunks(todo, max(1, int(chunk))))

    def record(results: list) -> None:
        log.append(results)
        summary.ran += len(results)
        if progress is not None:
            progress(len(results))

    def record_encoded(encoded: tuple) -> None:  # a worker's chunk, encoded there (_worker_chunk)
        n = log.append_encoded(encoded)
        summary.ran += n
        if progress is not None:
            progress(n)

    def failed_chunk(chunk_jobs: list, exc: BaseException) -> None:
        record([_error(j, exc) for j in chunk_jobs])

    if scheduler is not None:
        summary.where = "a Dask LocalCluster" if scheduler == "local" else f"the Dask scheduler at {scheduler}"
        # ``started`` once the cluster answers: an unreachable scheduler is bad input, reported before any progress
        _run_dask(chunks, (defaults, blas_threads), scheduler, workers, record_encoded, failed_chunk,
                  lambda: started(summary) if started else None)
    elif workers > 1 and (len(chunks) > 1 or (pool is not None and chunks)):
        summary.where = f"a pool of {workers} processes"
        if started:
            started(summary)
        _run_pool(chunks, (defaults, blas_threads), workers, (record_encoded, record), failed_chunk, pool)
    else:
        summary.workers = 1
        if started:
            started(summary)
        cache = ObjectCache()
        pending = _Pending(record_encoded, flush_seconds)
        try:
            for c in chunks:  # one write (and fsync) per chunk, or sooner when flush_seconds have passed
                with _blas(blas_threads), gc_paused(_only_certify(c)):
                    run_chunk(c, defaults, cache, emit=pending.add, encoded=True)
                pending.flush()
        except BaseException:
            pending.flush()  # Ctrl-C or an error of the runner: the finished jobs' results are kept
            raise
    summary.seconds = time.perf_counter() - t0
    for j in jobs:
        if log.done.get(j.key):
            summary.failed += 1
            summary.failed_ids.append(j.id)
    return summary


def _blas(threads: int | None):
    from ..threads import blas_threads

    return blas_threads(threads)


def _worker_chunk(packed, defaults: JobDefaults, blas_threads: int | None) -> tuple:
    """:func:`run_chunk` in a worker (its own object cache), its BLAS limited to ``blas_threads`` threads.

    ``packed``: the jobs as :func:`~icr_opt.jobs.files.pack_jobs` sends them.  Returns the results encoded
    as lines (``run_chunk(..., encoded=True)``, the bytes of :func:`~icr_opt.jobs.log.encode_results`): the
    encoding runs in the workers, and the process that writes the file only writes bytes.
    """
    jobs = unpack_jobs(packed)
    with _blas(blas_threads), gc_paused(_only_certify(jobs)):
        return run_chunk(jobs, defaults, encoded=True)


def _new_pool(workers: int):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    # forkserver where there is one: a fresh server process (as safe as spawn, no state of this process is
    # inherited) whose forks start in milliseconds and share the modules it preloaded; else spawn
    method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
    return ProcessPoolExecutor(workers, mp_context=mp.get_context(method), initializer=_pool_worker_init,
                               initargs=(os.getpid(),))


def _run_pool(chunks, work: tuple, workers, records: tuple, failed_chunk, pool=None) -> None:
    """Run the chunks on a local process pool, ``2 · workers`` in flight (``work``: the arguments of
    :func:`_worker_chunk` after the jobs; ``records``: where an encoded chunk and result dicts go).

    A worker process that dies (killed, out of memory, a crash in native
    code) breaks the whole pool and takes every chunk in flight with it.
    Those chunks' jobs are then run again one at a time in a fresh
    one-process pool (:func:`_isolate`), so that only the job that kills its
    worker gets an error line; the other chunks go on in a new pool.  ``pool``, when given, is the first
    round's pool (started early by :func:`start_workers`).
    """
    from collections import deque
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    queue = deque(chunks)
    while queue:
        ex, pool = (pool if pool is not None else _new_pool(workers)), None
        pending: dict = {}
        suspects: list = []
        broken = False
        try:
            while queue or pending:
                while not broken and queue and len(pending) < 2 * workers:
                    c = queue.popleft()
                    try:
                        pending[ex.submit(_worker_chunk, pack_jobs(c), *work)] = c
                    except BrokenProcessPool:
                        queue.appendleft(c)
                        broken = True
                if not pending:
                    break
                for fut in wait(list(pending), return_when=FIRST_COMPLETED)[0]:
                    c = pending.pop(fut)
                    try:
                        records[0](fut.result())
                    except BrokenProcessPool:
                        broken = True
                        suspects.extend(c)
                    except Exception as exc:  # noqa: BLE001
                        failed_chunk(c, exc)
        finally:
            ex.shutdown(wait=True, cancel_futures=True)
        if suspects:
            _isolate(suspects, work, records)


def _isolate(jobs: list, work: tuple, records: tuple) -> None:
    """Run ``jobs`` one by one in a one-process pool; a job whose worker dies gets an error line.

    ``records``: where an encoded chunk goes, and where result dicts go.
    """
    record_encoded, record = records
    from concurrent.futures.process import BrokenProcessPool

    ex = _new_pool(1)
    try:
        for job in jobs:
            try:
                record_encoded(ex.submit(_worker_chunk, pack_jobs([job]), *work).result())
            except BrokenProcessPool:
                record([_error(job, IcrError("the worker process running this job died (killed, out of memory,"
                                             " or a crash in native code); rerun with --retry-failed to try"
                                             " it again"))])
                ex.shutdown(wait=True)
                ex = _new_pool(1)
            except Exception as exc:  # noqa: BLE001 - as in _run_pool: the job's error line
                record([_error(job, exc)])
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


def _run_dask(chunks, work: tuple, scheduler, workers, record, failed_chunk, connected: Callable[[], None]) -> None:
    """Run the chunks on Dask; ``connected()`` is called once the client is connected, before any chunk."""
    try:
        from dask.distributed import Client, LocalCluster, wait
    except ImportError:
        raise InputError("--scheduler needs dask.distributed; install with: pip install 'icr_opt[distributed]'",
                         field="--scheduler") from None
    cluster = None
    try:
        if scheduler == "local":
            cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1, processes=True,
                                   host="127.0.0.1", dashboard_address=None)
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError(f"cannot reach the Dask scheduler: {exc}", scheduler, "--scheduler") from None
        n = max(1, len(client.scheduler_info().get("workers", {})) or workers)

        def on_done(chunk_jobs, fut):
            try:
                record(fut.result())
            except Exception as exc:  # noqa: BLE001
                failed_chunk(chunk_jobs, exc)

        try:
            connected()
            _run_bounded(lambda c: client.submit(_worker_chunk, pack_jobs(c), *work, pure=False),
                         lambda fs: wait(fs, return_when="FIRST_COMPLETED").done, chunks, 2 * n, on_done)
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()


def strip_timings(value: Any) -> Any:
    """A result with every ``timings`` and ``seconds`` entry removed (for comparing runs)."""
    if isinstance(value, dict):
        return {k: strip_timings(v) for k, v in value.items() if k not in ("timings", "seconds")}
    if isinstance(value, list):
        return [strip_timings(v) for v in value]
    return value


def iter_results(path: str | os.PathLike) -> Iterable[dict]:
    """The results recorded in ``path`` (JSON lines or Parquet), first occurrence of each id."""
    return ResultLog(path).read_all()
