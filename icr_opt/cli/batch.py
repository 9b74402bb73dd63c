"""``icr-opt batch`` and ``icr-opt certify --batch``: many grasps and jobs, resumably (:mod:`icr_opt.jobs`).

:mod:`icr_opt.cli` registers these parsers and handlers.  Exit status: 0 when every job ran (and, with ``--backend both``,
the backends agree), 1 when some job failed or the backends disagree, 2 for
bad input (nothing runs), 130 when interrupted (the results written so far
stay valid; run the same command again to resume).
"""

from __future__ import annotations

import argparse
import sys
from contextlib import contextmanager

from ..errors import InputError

__all__ = ["BATCH_EXIT_CODES", "add_batch_parser", "add_certify_batch_arguments", "certify_batch", "run_batch_command"]


def add_certify_batch_arguments(p: argparse.ArgumentParser) -> None:
    """``certify`` options for many grasps of one object."""
    p.add_argument("--batch", metavar="GRASPS.jsonl",
                   help="certify every grasp of this file (one grasp JSON per line, optional \"id\") instead of GRASP")
    p.add_argument("--out", metavar="RESULTS.jsonl",
                   help="with --batch: where the result lines go (.jsonl, or .parquet with pyarrow); "
                        "a rerun skips the ids already there")
    p.add_argument("--certificates", action="store_true", help="with --batch: add each grasp's certificate")
    p.add_argument("--retry-failed", action="store_true",
                   help="with --batch: run again the grasps whose line in --out records an error (their old lines "
                        "are removed first)")
    p.add_argument("--quiet", action="store_true", help="with --batch: no progress bar on stderr")


#: The exit statuses of ``icr-opt batch`` (its ``--help`` epilog).
BATCH_EXIT_CODES = """exit status:
  0    every job of the file has a result without error (with --backend both: the backends agree)
  1    some job failed (an "error" line, now or in an earlier run: --retry-failed runs those again) or the
       backends disagree
  2    bad input: the job file, --out or --scheduler is unusable; nothing runs (one line on stderr)
  130  interrupted (Ctrl-C): the lines written so far stay valid; rerun the same command to resume"""


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text}")
    return v


def _seconds(text: str) -> float:
    import math

    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds ≥ 0, got {text!r}") from None
    if not math.isfinite(v) or v < 0:
        raise argparse.ArgumentTypeError(f"expected a number of seconds ≥ 0, got {text}")
    return v


def add_batch_parser(sub, add_common, add_reach) -> None:
    """Register ``icr-opt batch``; ``add_common`` and ``add_reach`` add the options shared with ``certify``."""
    p = sub.add_parser("batch", help="run a file of certify and solve jobs (JSON lines), resumably",
                       description="Run the jobs of JOBS.jsonl and append one result line per job id to --out. "
                                   "A rerun with the same --out skips the ids already done. See docs/batch.md.",
                       epilog=BATCH_EXIT_CODES, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("jobs", metavar="JOBS.jsonl", help="one job per line: {\"id\", \"object\", \"grasp\" | \"solve\"}")
    p.add_argument("--out", metavar="RESULTS.jsonl", required=True,
                   help="results: .jsonl, or .parquet (needs pyarrow); appended, never rewritten")
    p.add_argument("--workers", type=_positive_int, default=1, metavar="N",
                   help="local worker processes (default 1: this process); with --scheduler local, Dask workers")
    p.add_argument("--scheduler", metavar="ADDRESS|local",
                   help="run on Dask: the address of a running scheduler (tcp://HOST:PORT) or 'local' for a "
                        "LocalCluster (needs dask[distributed])")
    p.add_argument("--chunk", type=_positive_int, default=None, metavar="K", help="jobs per task (default 32, and 2048 for certify jobs)")
    p.add_argument("--flush-seconds", type=_seconds, default=None, metavar="S",
                   help="with --workers 1: also write the results finished so far when S seconds have passed since "
                        "the last write (default 1; 0: a line per job as soon as it is done); results are always "
                        "written at the end of each chunk")
    p.add_argument("--blas-threads", type=_positive_int, default=1, metavar="N",
                   help="BLAS threads of each worker while it runs jobs (default 1: the products are small)")
    p.add_argument("--certificates", action="store_true", help="add each certify job's certificate")
    p.add_argument("--retry-failed", action="store_true",
                   help="run again the jobs whose line in --out records an error (e.g. a worker that died); their "
                        "old lines are removed first, so every id stays once. Without it a rerun skips every id "
                        "already in --out, failed or not")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary on stderr")
    add_reach(p)
    add_common(p, both=True)


def _say(args, msg: str) -> None:
    if not getattr(args, "quiet", False):
        print(msg, file=sys.stderr, flush=True)


def _defaults(args):
    from ..jobs import JobDefaults

    return JobDefaults(args.backend, args.basis, args.torque_length, args.mu, bool(getattr(args, "certificates", False)),
                       bool(getattr(args, "allow_unreachable", False)), int(getattr(args, "cone_edges", 8)))


def _progress_bar(args, total: int):
    if args.quiet or total == 0:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # the bar is a convenience; the run does not need it
        return None
    return tqdm(total=total, unit="job", file=sys.stderr, dynamic_ncols=True, smoothing=0.05, mininterval=0.5)


def _run(args, source: str, jobs, workers: int = 1, scheduler: str | None = None, pool=None) -> int:
    import os

    from ..jobs import DEFAULT_FLUSH_SECONDS, ResultLog, run_batch

    if os.path.realpath(source) == os.path.realpath(args.out):
        raise InputError("is both the input and --out; give another results file", args.out, "--out")
    log = ResultLog(args.out)
    notes = []  # printed once the run starts: a run refused as bad input (--scheduler) prints only its error
    retry = bool(getattr(args, "retry_failed", False))
    if retry:  # the failed jobs are scheduled again; --out is rewritten without them only once the run starts
        retried = log.forget_failed()
        if retried and not getattr(args, "quiet", False):
            notes.append(f"retrying {retried} failed job{'s' if retried != 1 else ''} recorded in {args.out}")
    if log.dropped_bytes:  # a warning: printed with --quiet too (--quiet silences the bar and the summary)
        notes.append(f"note: dropped a torn last line ({log.dropped_bytes} bytes) of {args.out}; that job runs again")
    bar = [None]

    def started(summary):
        if retry:  # the run starts (a scheduler was reached): drop the error lines before any new line is written
            log.retry_failed()
        for msg in notes:
            print(msg, file=sys.stderr, flush=True)
        if summary.skipped:
            _say(args, f"resuming: {summary.skipped} of {summary.total} jobs already in {args.out}")
        bar[0] = _progress_bar(args, summary.total - summary.skipped)

    def progress(n: int) -> None:
        if bar[0] is not None:
            bar[0].update(n)

    completed = False
    try:
        summary = run_batch(jobs, log, _defaults(args), workers=workers, scheduler=scheduler,
                            chunk=getattr(args, "chunk", None), progress=progress,
                            started=started, blas_threads=getattr(args, "blas_threads", 1), flush_seconds=_or(getattr(args, "flush_seconds", None),
                                                               DEFAULT_FLUSH_SECONDS), pool=pool)
        completed = True
    finally:
        if bar[0] is not None:
            bar[0].close()
        if completed:
            log.finish()
        else:
            log.close()
    rate = summary.ran / summary.seconds if summary.seconds > 0 else 0.0
    _say(args, f"{summary.ran} jobs ran in {summary.where} in {summary.seconds:.1f} s ({rate:.1f} jobs/s); "
               f"{summary.skipped} already done; {summary.failed} of {summary.total} failed"
               + (f" (first: {summary.failed_ids[0]!r})" if summary.failed_ids else "") + f"; results in {args.out}")
    return 1 if summary.failed else 0


def _or(value, default):
    return default if value is None else value


@contextmanager
def _frozen_heap():
    """The jobs and the modules live until the run ends: out of the garbage collector's walks while it runs.

    Without it every full collection during the run walks the whole job file's
    values again (a large share of a certify batch's time).  ``gc.freeze`` is
    the process's setting, which the command (not the library) may change; it
    is undone after the run (unless something had frozen objects before), so a
    process that calls the command in-process collects them as before.
    """
    import gc

    thaw = gc.get_freeze_count() == 0
    gc.freeze()
    try:
        yield
    finally:
        if thaw:
            gc.unfreeze()


def run_batch_command(args) -> int:
    """``icr-opt batch``."""
    from ..jobs import WORKER_MODULES, import_worker_modules, read_jobs, start_workers

    if args.scheduler is not None and args.scheduler != "local" and "://" not in args.scheduler:
        raise InputError("expected 'local' or an address like tcp://HOST:PORT", args.scheduler, "--scheduler")
    # a local pool starts (and its workers import the certification) while this process reads the job file
    pool = None
    if args.workers > 1 and args.scheduler is None:
        import multiprocessing

        multiprocessing.set_forkserver_preload(list(WORKER_MODULES))  # the CLI's process: imported once for all
        pool = start_workers(args.workers)
    try:
        jobs = read_jobs(args.jobs)
        if pool is None and args.scheduler is None:  # this process runs the jobs: their imports before the
            import_worker_modules()                     # clock starts, so the summary's jobs/s are the jobs'
        with _frozen_heap():
            return _run(args, args.jobs, jobs, workers=args.workers, scheduler=args.scheduler, pool=pool)
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)


def certify_batch(args) -> int:
    """``icr-opt certify OBJECT --batch GRASPS.jsonl --out RESULTS.jsonl``."""
    from ..io import load_object
    from ..jobs import jobs_from_grasps

    if not args.out:
        raise InputError("--batch needs --out RESULTS.jsonl", field="--out")
    load_object(args.object)  # a bad object is bad input for the whole run, not a failure of each grasp
    jobs = jobs_from_grasps(args.batch, args.object)
    with _frozen_heap():
        return _run(args, args.batch, jobs)
