"""Batches of jobs: certify grasps or solve objects, many at a time, resumably.

A job file has one JSON object per non-blank line (``docs/batch.md``)::

    {"id": "a1", "object": "paper_ex1", "grasp": {"contacts": [{"link": 0, "index": 17}, ...]}}
    {"id": "b7", "object": "objects/hand.json", "solve": {"seed": 0, "fraction": 0.5}}

``id`` (a string or an integer; default: the line number, 1-based) names the
job's result; ``object`` is an object file or a built-in example name
(relative paths are relative to the current directory); exactly one of
``grasp`` (certify that grasp) and ``solve`` (grasp search + ICRs, options
``seed``, ``fraction``, ``rule``, ``contacts``, ``max_iter``, ``improve``,
``grasp`` to skip the search; ``optimize``, ``budget``, ``max_evaluations``
and ``min_quality`` go to :func:`icr_opt.optimize.solve`) says what to do.  Optional
``backend`` (``hull``, ``conic``, ``both``), ``basis``, ``torque_length``
and ``mu`` override the run's defaults for that job.

A line that is not a JSON object (also one with a duplicate key), an ``id``
of the wrong type, a repeated ``id`` and a file without a job line make the
whole file bad input (:class:`~icr_opt.errors.InputError`, nothing runs).
Everything else that is wrong with a job — a missing object, a contact that
does not exist, a search that fails — is that job's result: a line with
``"error"``; the batch goes on.

Results (:class:`ResultLog`) are appended as complete, fsync'd JSON lines;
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
a hook.
"""

from __future__ import annotations

import json
import math
import os
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import IcrError, InputError

__all__ = [
    "BACKEND_CHOICES",
    "DEFAULT_JOB_CHUNK",
    "BatchSummary",
    "Job",
    "JobDefaults",
    "ResultLog",
    "jobs_from_grasps",
    "read_jobs",
    "run_batch",
    "run_chunk",
]

#: ``backend`` values a job (or a run) may ask for; ``both`` runs hull and conic and compares them.
BACKEND_CHOICES = ("hull", "conic", "both")

#: Jobs sent to a worker at a time.
DEFAULT_JOB_CHUNK = 32

_JOB_KEYS = {"id", "object", "grasp", "solve", "backend", "basis", "torque_length", "mu", "allow_unreachable"}
_SOLVE_KEYS = {"seed", "fraction", "rule", "contacts", "max_iter", "improve", "grasp", "optimize", "budget",
               "max_evaluations", "min_quality"}
_OPTIMIZE_KEYS = ("optimize", "budget", "max_evaluations", "min_quality")


@dataclass(frozen=True)
class JobDefaults:
    """Options of a run, applied to every job that does not set its own."""

    backend: str = "hull"
    basis: str = "auto"
    torque_length: float = 1.0
    mu: float | None = None
    certificates: bool = False
    allow_unreachable: bool = False
    cone_edges: int = 8


@dataclass(frozen=True)
class Job:
    """One line of a job file.

    Attributes
    ----------
    id : str or int
    line : int
        1-based line number in ``source``.
    data : dict
        The parsed line (checked only for ``id``; the rest is checked when
        the job runs, so that its problems become its result).
    source : str
    object_path : str or None
        ``data["object"]`` made absolute when it names an existing file
        (workers may run elsewhere), else as given.
    """

    id: Any
    line: int
    data: dict
    source: str = ""
    object_path: Any = None

    @property
    def key(self) -> str:
        """The id as JSON text (``1`` and ``"1"`` are different ids)."""
        return id_key(self.id)


def id_key(value: Any) -> str:
    return json.dumps(value)


def _valid_id(value: Any) -> bool:
    return (isinstance(value, str) and value != "") or (isinstance(value, int) and not isinstance(value, bool))


def _json_lines(path: str | os.PathLike, what: str) -> list:
    """``(line number, parsed value)`` for every non-blank line; errors name the file and line.

    A line is parsed as the object, grasp and result files are
    (:func:`icr_opt.io.parse_json`): an object with a duplicate key, where
    ``json`` would keep the last value (the last ``id`` would win), is bad
    input.  A file without a non-blank line is bad input too (``what``, e.g.
    ``"job"``, names what a line holds): nothing would run, and an empty
    file is more likely a mistake than a batch of nothing.
    """
    from .io.files import _DuplicateKey, parse_json, read_user_file

    src = str(path)
    raw = read_user_file(path, "JSON-lines file", max_bytes=None)
    lines = raw.replace("\r\n", "\n").replace("\r", "\n").split("\n")  # the lines text-mode reading gives
    out = []
    for n, text in enumerate(lines, start=1):
        if not text.strip():
            continue
        try:
            value = parse_json(text)
        except _DuplicateKey as exc:
            raise InputError(f"duplicate key {exc.args[0]!r} in one JSON object", src, f"line {n}") from None
        except (ValueError, RecursionError) as exc:
            raise InputError(f"not a JSON line ({exc})", src, f"line {n}") from None
        out.append((n, value))
    if not out:
        raise InputError(f"no {what}: the file is empty or has only blank lines (one {what} per line, as JSON)", src)
    return out


def _resolve_object(spec: Any) -> Any:
    if isinstance(spec, str) and spec:
        try:
            p = Path(spec)
            if p.is_file():
                return str(p.resolve())
        except (OSError, ValueError):
            pass
    return spec


def _unique(jobs: list, src: str) -> list:
    seen: dict = {}
    for job in jobs:
        if job.key in seen:
            raise InputError(f"id {job.id!r} repeats the id of line {seen[job.key]}", src, f"line {job.line}.id")
        seen[job.key] = job.line
    return jobs


def read_jobs(path: str | os.PathLike) -> list[Job]:
    """The jobs of a job file (see the module docstring)."""
    src = str(path)
    jobs = []
    for n, value in _json_lines(path, "job"):
        if not isinstance(value, dict):
            raise InputError(f"a job must be a JSON object, got {type(value).__name__}", src, f"line {n}")
        jid = value.get("id", n)
        if not _valid_id(jid):
            raise InputError(f"id must be a non-empty string or an integer, got {json.dumps(jid)[:40]}", src,
                             f"line {n}.id")
        jobs.append(Job(jid, n, value, src, _resolve_object(value.get("object"))))
    return _unique(jobs, src)


def jobs_from_grasps(path: str | os.PathLike, obj_spec: str) -> list[Job]:
    """Certify jobs for the grasps of a grasp file, one grasp JSON per line, on one object.

    A line's optional ``id`` names its result (default: the line number).
    """
    src = str(path)
    jobs = []
    resolved = _resolve_object(obj_spec)
    for n, value in _json_lines(path, "grasp"):
        if not isinstance(value, dict):
            raise InputError(f"a grasp must be a JSON object, got {type(value).__name__}", src, f"line {n}")
        grasp = dict(value)
        jid = grasp.pop("id", n)
        if not _valid_id(jid):
            raise InputError(f"id must be a non-empty string or an integer, got {json.dumps(jid)[:40]}", src,
                             f"line {n}.id")
        jobs.append(Job(jid, n, {"id": jid, "object": obj_spec, "grasp": grasp}, src, resolved))
    return _unique(jobs, src)


# --------------------------------------------------------------------------
# running jobs
# --------------------------------------------------------------------------

class ObjectCache:
    """Objects loaded by this process, by spec (a load error is remembered too)."""

    def __init__(self, size: int = 64):
        self.size = size
        self._items: dict = {}

    def get(self, spec: Any):
        from .io import load_object

        if not isinstance(spec, str) or not spec:
            raise InputError(f"object must be a file name or a built-in example name, got {json.dumps(spec)[:40]}",
                             field="object")
        if spec not in self._items:
            if len(self._items) >= self.size:
                self._items.pop(next(iter(self._items)))
            try:
                self._items[spec] = load_object(spec)
            except IcrError as exc:
                self._items[spec] = exc
        item = self._items[spec]
        if isinstance(item, IcrError):
            raise item
        return item


_WORKER_CACHE: ObjectCache | None = None


def _worker_cache() -> ObjectCache:
    global _WORKER_CACHE
    if _WORKER_CACHE is None:
        _WORKER_CACHE = ObjectCache()
    return _WORKER_CACHE


def _error(job: Job, exc: BaseException) -> dict:
    return {"id": job.id, "kind": _kind(job.data), "object": job.data.get("object"),
            "error": {"type": type(exc).__name__, "message": str(exc) or repr(exc)}}


def _kind(data: dict) -> str | None:
    return "certify" if "grasp" in data else "solve" if "solve" in data else None


@dataclass(frozen=True)
class _Options:
    backend: str
    basis: Any
    mu: float | None
    certificates: bool
    allow_unreachable: bool
    cone_edges: int


def _options(job: Job, defaults: JobDefaults) -> _Options:
    from .wrench import WrenchBasis

    d = job.data
    extra = sorted(set(d) - _JOB_KEYS)
    if extra:
        raise InputError(f"unknown field {extra[0]!r} (allowed: {', '.join(sorted(_JOB_KEYS))})", field=extra[0])
    if ("grasp" in d) == ("solve" in d):
        raise InputError("give exactly one of 'grasp' (certify) and 'solve' (search + ICRs)")
    backend = d.get("backend", defaults.backend)
    if backend not in BACKEND_CHOICES:
        raise InputError(f"backend must be one of {', '.join(BACKEND_CHOICES)}, got {json.dumps(backend)[:40]}",
                         field="backend")
    kind = d.get("basis", defaults.basis)
    length = d.get("torque_length", defaults.torque_length)
    basis = WrenchBasis(kind, length) if isinstance(kind, str) else None
    if basis is None:
        raise InputError("basis must be 'auto', 'absolute' or 'relative'", field="basis")
    mu = d.get("mu", defaults.mu)
    if mu is not None:
        mu = _nonnegative(mu, "mu")
    allow = d.get("allow_unreachable", defaults.allow_unreachable)
    if not isinstance(allow, bool):
        raise InputError("allow_unreachable must be true or false", field="allow_unreachable")
    return _Options(backend, basis, mu, defaults.certificates, allow, defaults.cone_edges)


def _nonnegative(value: Any, name: str) -> float:
    """A finite number ≥ 0 (0: frictionless contacts, as ``--mu 0``)."""
    if (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
            or value < 0):
        raise InputError(f"{name} must be a finite number ≥ 0 (0: frictionless), got {json.dumps(value)[:40]}",
                         field=name)
    return float(value)


def _grasp(data: Any, job: Job, obj, opts: _Options):
    """The job's grasp, resolved on ``obj`` and (unless allowed) reachable."""
    from .grasp import Grasp, check_reachable
    from .io import grasp_from_dict, result_grasp_rows

    if isinstance(data, dict) and "grasp" in data and "contacts" not in data:
        data = result_grasp_rows(data["grasp"])
    g: Grasp = grasp_from_dict(data, f"job {job.id!r} grasp").resolve(obj)
    if not opts.allow_unreachable:
        check_reachable(obj, g)
    return g


def _certify_rows(obj, grasps: list, opts: _Options) -> list:
    """Result fields for resolved grasps on one object (one certify_many call per backend)."""
    from .batch import certify_many, compare_certifications

    names = ("hull", "conic") if opts.backend == "both" else (opts.backend,)
    runs = {n: certify_many(obj, grasps, backend=n, basis=opts.basis, mu=opts.mu, certificates=opts.certificates,
                            cone_edges=opts.cone_edges) for n in names}
    if opts.backend != "both":
        return runs[opts.backend].rows()
    cmp = compare_certifications(runs["hull"], runs["conic"], inscribed=getattr(obj, "space_dim", 2) == 3)
    rows = []
    for i in range(len(grasps)):
        h, c = runs["hull"].row(i), runs["conic"].row(i)
        rows.append({
            "force_closure": h["force_closure"], "quality": h["quality"], "margin": h["margin"],
            "backend": "both", "hull": h, "conic": c,
            "comparison": {"fc_agree": bool(cmp.fc_agree[i]), "quality_difference": _finite(cmp.quality_difference[i]),
                           "quality_agree": bool(cmp.quality_agree[i]), "agree": bool(cmp.agree[i]),
                           "rule": cmp.rule},
        })
    return rows


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _int_option(s: dict, name: str, default: int, low: int) -> int:
    v = s.get(name, default)
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise InputError(f"{name} must be an integer ≥ {low}, got {json.dumps(v)[:40]}", field=f"solve.{name}")
    return v


def _solve(job: Job, obj, opts: _Options) -> dict:
    """A solve job: :func:`icr_opt.optimize.solve`, the function ``icr-opt solve`` and the Python API call.

    The job's backend (hull for ``both``, which then certifies the grasp on both) decides the grasp
    search and the regions alike, as in ``icr-opt solve --backend``.
    """
    from .optimize import solve

    s = job.data["solve"]
    if not isinstance(s, dict):
        raise InputError("solve must be a JSON object of options", field="solve")
    extra = sorted(set(s) - _SOLVE_KEYS)
    if extra:
        raise InputError(f"unknown option {extra[0]!r} (allowed: {', '.join(sorted(_SOLVE_KEYS))})",
                         field=f"solve.{extra[0]}")
    optimized = any(key in s for key in _OPTIMIZE_KEYS)
    if optimized:  # the options go to solve as given (it checks them)
        kw = {k: s[k] for k in ("seed", "fraction", "rule", "max_iter", "improve") + _OPTIMIZE_KEYS if k in s}
    else:
        kw = dict(seed=_int_option(s, "seed", 0, 0), max_iter=_int_option(s, "max_iter", 2000, 1),
                  improve=_int_option(s, "improve", 0, 0))
        fraction = s.get("fraction", 0.5)
        if isinstance(fraction, bool) or not isinstance(fraction, (int, float)) or not 0 < fraction <= 1:
            raise InputError(f"fraction must be a number in (0, 1], got {json.dumps(fraction)[:40]}",
                             field="solve.fraction")
        kw.update(fraction=float(fraction), rule=s.get("rule", "primitive"))
    grasp = _grasp(s["grasp"], job, obj, opts) if "grasp" in s else None
    backend = "hull" if opts.backend == "both" else opts.backend
    sol = solve(obj, s.get("contacts"), grasp=grasp, backend=backend, basis=opts.basis, mu=opts.mu,
                allow_unreachable=opts.allow_unreachable, cone_edges=opts.cone_edges,
                redundant=True, **kw)  # as icr-opt solve: every region's flag checked
    out = sol.to_dict(obj)
    search = None if optimized else out.pop("search", None)
    out["object_name"] = obj.name
    if search is not None:  # the field order of a solve line: the result, object_name, search
        out["search"] = search
    if opts.backend == "both":
        both = _certify_rows(obj, [sol.icrs.grasp], opts)[0]
        out["certification"] = {k: both[k] for k in ("hull", "conic", "comparison")}
    return out


def run_chunk(jobs: list, defaults: JobDefaults = JobDefaults(), cache: ObjectCache | None = None,
              emit: Callable[[dict], None] | None = None) -> list:
    """Run ``jobs`` and return one result dict per job (``"error"`` for a failed job), in job order.

    Certify jobs on the same object with the same options go through one
    :func:`~icr_opt.batch.certify_many` call.  Objects come from ``cache``
    (by default this process's own, so a worker loads each object once).
    ``emit``, when given, is called with each result as soon as it is final
    (in completion order), so that a caller can record it before the rest
    of the chunk has run.
    """
    cache = _worker_cache() if cache is None else cache
    results: list = [None] * len(jobs)
    groups: dict = {}

    def done(i: int, result: dict) -> None:
        results[i] = result
        if emit is not None:
            emit(result)

    for i, job in enumerate(jobs):
        try:
            opts = _options(job, defaults)
            obj = cache.get(job.object_path)
            if "solve" in job.data:
                body = _solve(job, obj, opts)
                done(i, {"id": job.id, "kind": "solve", "object": job.data.get("object"), **body})
                continue
            g = _grasp(job.data["grasp"], job, obj, opts)
            groups.setdefault((job.object_path, opts), []).append((i, g, obj))
        except Exception as exc:  # noqa: BLE001 - every failure of a job is that job's result
            done(i, _error(job, exc))
    for (_, opts), members in groups.items():
        obj = members[0][2]
        try:
            rows = _certify_rows(obj, [g for _, g, _ in members], opts)
        except Exception:  # noqa: BLE001 - isolate the job that fails
            rows = []
            for _, g, _ in members:
                try:
                    rows.append(_certify_rows(obj, [g], opts)[0])
                except Exception as exc:  # noqa: BLE001
                    rows.append(exc)
        for (i, g, _), row in zip(members, rows):
            job = jobs[i]
            if isinstance(row, BaseException):
                done(i, _error(job, row))
            else:
                done(i, {"id": job.id, "kind": "certify", "object": job.data.get("object"), **row,
                         "grasp": {"contacts": [{"link": a, "index": b} for a, b in g.pairs()]}})
    return results


def result_failed(result: dict) -> bool:
    """True when a result line records an error or a backend disagreement."""
    if "error" in result:
        return True
    cmp = result.get("comparison") or (result.get("certification") or {}).get("comparison")
    return isinstance(cmp, dict) and cmp.get("agree") is False


# --------------------------------------------------------------------------
# the results file
# --------------------------------------------------------------------------

def _dump_line(result: dict) -> bytes:
    from .io import dumps

    # io.dumps handles numpy values and refuses NaN; one compact line
    return (json.dumps(json.loads(dumps(result)), separators=(",", ":"), allow_nan=False) + "\n").encode("utf-8")


class _JsonLines:
    """Append-only JSON-lines file with torn-tail recovery."""

    def __init__(self, path: Path):
        self.path = path
        self.dropped = 0
        self.records: list = []
        self._fd: int | None = None
        if path.exists():
            self._recover()

    def _recover(self) -> None:
        src = str(self.path)
        try:
            data = self.path.read_bytes()
        except OSError as exc:
            raise InputError(f"cannot read: {exc.strerror}", src) from None
        end = data.rfind(b"\n") + 1
        if end < len(data):  # a torn last line: a crash in the middle of a write
            self.dropped = len(data) - end
            try:
                with open(self.path, "r+b") as fh:
                    fh.truncate(end)
                    fh.flush()
                    os.fsync(fh.fileno())
            except OSError as exc:
                raise InputError(f"cannot repair the torn last line: {exc.strerror}", src) from None
        for n, text in enumerate(data[:end].split(b"\n")[:-1], start=1):
            if not text.strip():
                continue
            try:
                rec = json.loads(text)
            except (ValueError, UnicodeDecodeError):
                raise InputError("not a results file (line is not JSON); give another --out", src,
                                 f"line {n}") from None
            if not isinstance(rec, dict) or not _valid_id(rec.get("id")):
                raise InputError("not a results file (line without an id); give another --out", src, f"line {n}")
            self.records.append(rec)

    def append(self, results: list) -> None:
        if not results:
            return
        if self._fd is None:
            try:
                self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
            except OSError as exc:
                raise InputError(f"cannot write: {exc.strerror}", str(self.path)) from None
        buf = b"".join(_dump_line(r) for r in results)
        view = memoryview(buf)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def rewrite(self, records: list) -> None:
        """Replace the file's lines by ``records``, atomically (the old file stays whole until the rename)."""
        from .io import atomic_path

        self.close()
        with atomic_path(self.path) as tmp:
            with open(tmp, "wb") as fh:
                fh.write(b"".join(_dump_line(r) for r in records))
                fh.flush()
                os.fsync(fh.fileno())
        self.records = list(records)


_PARQUET_COLUMNS = ("id", "kind", "object", "error", "force_closure", "quality", "margin", "result")


def _parquet_module():
    try:
        import pyarrow
        import pyarrow.parquet as pq
    except ImportError:
        raise InputError("Parquet output needs pyarrow; install with: pip install 'icr_opt[parquet]' "
                         "(or write .jsonl)", field="--out") from None
    return pyarrow, pq


class ResultLog:
    """The results of a batch: what is already done, and where new results go.

    ``path`` ending in ``.parquet`` gives Parquet output (columns ``id``,
    ``kind``, ``object``, ``error``, ``force_closure``, ``quality``,
    ``margin`` and ``result``, the whole result as JSON text); anything else
    is JSON lines.  Opening checks the path and recovers from a crash (see
    the module docstring); :attr:`dropped_bytes` tells how much of a torn
    last line was dropped.
    """

    def __init__(self, path: str | os.PathLike):
        from .io import check_output_path

        self.path = check_output_path(path)
        src = str(self.path)
        self.parquet = self.path.suffix.lower() == ".parquet"
        self._old: list = []
        if self.parquet:
            _, pq = _parquet_module()
            if self.path.exists():
                try:
                    table = pq.read_table(self.path, columns=["result"])
                except Exception as exc:  # noqa: BLE001 - pyarrow raises several types
                    raise InputError(f"not a results Parquet file ({exc})", src) from None
                self._old = [json.loads(t) for t in table.column("result").to_pylist()]
            self._lines = _JsonLines(self.path.with_name(self.path.name + ".journal.jsonl"))
        else:
            self._lines = _JsonLines(self.path)
        self.done: dict = {}
        for rec in self._old + self._lines.records:
            self.done.setdefault(id_key(rec["id"]), result_failed(rec))

    @property
    def dropped_bytes(self) -> int:
        return self._lines.dropped

    def append(self, results: list) -> None:
        """Append complete result lines (one write, then fsync)."""
        self._lines.append(results)
        for r in results:
            self.done.setdefault(id_key(r["id"]), result_failed(r))

    def close(self) -> None:
        self._lines.close()

    def retry_failed(self) -> int:
        """Drop the recorded results with an ``"error"``, so that their jobs run again; returns how many.

        The file (for Parquet, the file and its journal) is rewritten
        atomically without those lines before anything runs, so every id
        still appears at most once.  Backend disagreements are answers, not
        errors: they stay.
        """
        def keep(records):
            return [r for r in records if "error" not in r]

        old, lines = keep(self._old), keep(self._lines.records)
        dropped = len(self._old) + len(self._lines.records) - len(old) - len(lines)
        if not dropped:
            return 0
        if self.parquet and len(old) != len(self._old):
            self._write_parquet(old)
        self._old = old
        if len(lines) != len(self._lines.records):
            self._lines.rewrite(lines)
        self.done = {}
        for rec in self._old + self._lines.records:
            self.done.setdefault(id_key(rec["id"]), result_failed(rec))
        return dropped

    def finish(self) -> None:
        """Close; for Parquet, write the file (atomically) from the journal and drop the journal."""
        self.close()
        if not self.parquet:
            return
        journal = self._lines.path
        self._write_parquet(self._old + (_JsonLines(journal).records if journal.exists() else []))
        if journal.exists():
            journal.unlink()

    def _write_parquet(self, records: list) -> None:
        """Write ``records`` (first occurrence of each id) as the Parquet file, atomically."""
        from .io import atomic_path

        pa, pq = _parquet_module()
        seen, rows = set(), []
        for rec in records:
            k = id_key(rec["id"])
            if k not in seen:
                seen.add(k)
                rows.append(rec)
        columns = {name: [] for name in _PARQUET_COLUMNS}
        for rec in rows:
            err = rec.get("error")
            columns["id"].append(str(rec["id"]))
            columns["kind"].append(rec.get("kind"))
            columns["object"].append(rec.get("object") if isinstance(rec.get("object"), str) else None)
            columns["error"].append(None if err is None else (err.get("message") if isinstance(err, dict) else str(err)))
            columns["force_closure"].append(rec.get("force_closure"))
            columns["quality"].append(rec.get("quality"))
            columns["margin"].append(rec.get("margin"))
            columns["result"].append(_dump_line(rec).decode("utf-8").rstrip("\n"))
        schema = pa.schema([("id", pa.string()), ("kind", pa.string()), ("object", pa.string()),
                            ("error", pa.string()), ("force_closure", pa.bool_()), ("quality", pa.float64()),
                            ("margin", pa.float64()), ("result", pa.string())])
        table = pa.table(columns, schema=schema)
        with atomic_path(self.path) as tmp:
            pq.write_table(table, tmp)

    def read_all(self) -> list:
        """Every result recorded so far (first occurrence of each id)."""
        journal = self._lines.path
        seen, out = set(), []
        for rec in self._old + (_JsonLines(journal).records if journal.exists() else []):
            k = id_key(rec["id"])
            if k not in seen:
                seen.add(k)
                out.append(rec)
        return out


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


def _chunks(jobs: list, size: int) -> list:
    """Jobs grouped by object (so a worker sees each object in few chunks), ``size`` per chunk."""
    order = sorted(range(len(jobs)), key=lambda i: (str(jobs[i].object_path), i))
    return [[jobs[i] for i in order[s:s + size]] for s in range(0, len(order), size)]


def _watch_parent(parent: int) -> None:
    import time

    while True:
        time.sleep(0.5)
        if os.getppid() != parent:
            os._exit(1)


def _pool_worker_init(parent: int) -> None:
    """Runs in each pool worker process: Ctrl-C is the parent's business; exit when the parent dies."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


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


def run_batch(jobs: list, log: ResultLog, defaults: JobDefaults = JobDefaults(), workers: int = 1,
              scheduler: str | None = None, chunk: int = DEFAULT_JOB_CHUNK,
              progress: Callable[[int], None] | None = None, started: Callable[[BatchSummary], None] | None = None
              ) -> BatchSummary:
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
    chunk : int
        Jobs per task.
    progress : callable, optional
        Called with the number of jobs just finished.
    started : callable, optional
        Called with the summary once the work is known (before it starts; with ``scheduler``, once the
        cluster is reached, so that an unreachable scheduler fails before anything is reported).

    Returns
    -------
    BatchSummary
    """
    import time

    t0 = time.perf_counter()
    todo = [j for j in jobs if j.key not in log.done]
    summary = BatchSummary(len(jobs), len(jobs) - len(todo), workers=workers)
    chunks = _chunks(todo, max(1, int(chunk)))

    def record(results: list) -> None:
        log.append(results)
        summary.ran += len(results)
        if progress is not None:
            progress(len(results))

    def failed_chunk(chunk_jobs: list, exc: BaseException) -> None:
        record([_error(j, exc) for j in chunk_jobs])

    if scheduler is not None:
        summary.where = "a Dask LocalCluster" if scheduler == "local" else f"the Dask scheduler at {scheduler}"
        # ``started`` once the cluster answers: an unreachable scheduler is bad input, reported before any progress
        _run_dask(chunks, defaults, scheduler, workers, record, failed_chunk,
                  lambda: started(summary) if started else None)
    elif workers > 1 and len(chunks) > 1:
        summary.where = f"a pool of {workers} processes"
        if started:
            started(summary)
        _run_pool(chunks, defaults, workers, record, failed_chunk)
    else:
        summary.workers = 1
        if started:
            started(summary)
        cache = ObjectCache()
        for c in chunks:  # each result is written (and counted) as soon as its job is done
            run_chunk(c, defaults, cache, emit=lambda r: record([r]))
    summary.seconds = time.perf_counter() - t0
    for j in jobs:
        if log.done.get(j.key):
            summary.failed += 1
            summary.failed_ids.append(j.id)
    return summary


def _new_pool(workers: int):
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    return ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn"), initializer=_pool_worker_init,
                               initargs=(os.getpid(),))


def _run_pool(chunks, defaults, workers, record, failed_chunk) -> None:
    """Run the chunks on a local process pool, ``2 · workers`` in flight.

    A worker process that dies (killed, out of memory, a crash in native
    code) breaks the whole pool and takes every chunk in flight with it.
    Those chunks' jobs are then run again one at a time in a fresh
    one-process pool (:func:`_isolate`), so that only the job that kills its
    worker gets an error line; the other chunks go on in a new pool.
    """
    from collections import deque
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    queue = deque(chunks)
    while queue:
        ex = _new_pool(workers)
        pending: dict = {}
        suspects: list = []
        broken = False
        try:
            while queue or pending:
                while not broken and queue and len(pending) < 2 * workers:
                    c = queue.popleft()
                    try:
                        pending[ex.submit(run_chunk, c, defaults)] = c
                    except BrokenProcessPool:
                        queue.appendleft(c)
                        broken = True
                if not pending:
                    break
                for fut in wait(list(pending), return_when=FIRST_COMPLETED)[0]:
                    c = pending.pop(fut)
                    try:
                        record(fut.result())
                    except BrokenProcessPool:
                        broken = True
                        suspects.extend(c)
                    except Exception as exc:  # noqa: BLE001
                        failed_chunk(c, exc)
        finally:
            ex.shutdown(wait=True, cancel_futures=True)
        if suspects:
            _isolate(suspects, defaults, record)


def _isolate(jobs: list, defaults: JobDefaults, record) -> None:
    """Run ``jobs`` one by one in a one-process pool; a job whose worker dies gets an error line."""
    from concurrent.futures.process import BrokenProcessPool

    ex = _new_pool(1)
    try:
        for job in jobs:
            try:
                record(ex.submit(run_chunk, [job], defaults).result())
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


def _run_dask(chunks, defaults, scheduler, workers, record, failed_chunk, connected: Callable[[], None]) -> None:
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
            _run_bounded(lambda c: client.submit(run_chunk, c, defaults, pure=False),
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

