"""Job files: one job per line (see :mod:`icr_opt.jobs`), the options of a run, the ids."""

from __future__ import annotations

import gc
import json
import os
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

from ..backends import backend_names
from ..choices import BOTH  # the backend value that is no backend (defined there for the CLI's parser)
from ..errors import InputError
from ..io.fields import shown

__all__ = ["BOTH", "BOTH_BACKENDS", "backend_choices", "DEFAULT_CERTIFY_CHUNK", "DEFAULT_JOB_CHUNK", "Job", "JobDefaults", "id_key", "read_jobs", "jobs_from_grasps", "pack_jobs",
           "unpack_jobs", "gc_paused"]


#: The backends :data:`BOTH` runs: the first certifies (and, for a solve job, searches), the second checks it.
BOTH_BACKENDS = ("hull", "conic")


def backend_choices() -> tuple:
    """``backend`` values a job (or a run) may ask for: every registered backend's name, and :data:`BOTH`."""
    return backend_names() + (BOTH,)


#: Jobs sent to a worker at a time.
DEFAULT_JOB_CHUNK = 32

#: Certify jobs sent to a worker at a time when ``chunk`` is not given: one certify_many call labels
#: them together (its rate grows with the batch), and their results are written together.
DEFAULT_CERTIFY_CHUNK = 2048

_JOB_KEYS = {"id", "object", "grasp", "solve", "backend", "basis", "torque_length", "mu", "allow_unreachable",
             "measure", "task"}
_SOLVE_KEYS = {"seed", "fraction", "rule", "contacts", "max_iter", "improve", "grasp", "optimize", "budget",
               "max_evaluations", "min_quality", "objective", "gap"}
_OPTIMIZE_KEYS = ("optimize", "budget", "max_evaluations", "min_quality", "objective", "gap")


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
    text : str or None
        The line of the job file that ``data`` was parsed from (set by :func:`read_jobs`, not an argument:
        a copy with other ``data`` has none); a worker gets this text rather than the pickled ``data``
        (:func:`pack_jobs`).
    """

    id: Any
    line: int
    data: dict
    source: str = ""
    object_path: Any = None
    text: str | None = field(default=None, init=False, repr=False, compare=False)

    @cached_property
    def key(self) -> str:
        """The id as JSON text (``1`` and ``"1"`` are different ids; worked out once per job)."""
        return id_key(self.id)


def id_key(value: Any) -> str:
    if type(value) is int:  # the JSON text of an int (the common id), without the encoder
        return str(value)
    return json.dumps(value)


def _valid_id(value: Any) -> bool:
    return (isinstance(value, str) and value != "") or (isinstance(value, int) and not isinstance(value, bool))


@contextmanager
def gc_paused(pause: bool = True):
    """A block in which the cyclic garbage collector pauses (``pause``); it resumes after the block.

    For blocks that build many objects and no garbage cycles: parsed JSON
    (the job file, a worker's chunk) and a chunk of certify jobs.  Paused, the
    collector does not walk the growing heap again and again (several times
    the parse itself on a large job file, a tenth of a certify chunk); a
    block that did make cyclic garbage has it collected once the block ends.
    Only a collector that was running is resumed (the setting is the
    process's, as :func:`icr_opt.threads.blas_threads`'s BLAS limit is).
    """
    running = pause and gc.isenabled()
    if running:
        gc.disable()
    try:
        yield
    finally:
        if running:
            gc.enable()


def _json_lines(path: str | os.PathLike, what: str) -> list:
    """``(line number, parsed value, text)`` for every non-blank line; errors name the file and line.

    A line is parsed as the object, grasp and result files are
    (:func:`icr_opt.io.parse_json`): an object with a duplicate key, where
    ``json`` would keep the last value (the last ``id`` would win), is bad
    input.  A file without a non-blank line is bad input too (``what``, e.g.
    ``"job"``, names what a line holds): nothing would run, and an empty
    file is more likely a mistake than a batch of nothing.
    """
    from ..io.files import _DuplicateKey, parse_json, read_user_file

    src = str(path)
    raw = read_user_file(path, "JSON-lines file", max_bytes=None)
    lines = raw.replace("\r\n", "\n").replace("\r", "\n").split("\n")  # the lines text-mode reading gives
    out = []
    with gc_paused():
        for n, text in enumerate(lines, start=1):
            if not text.strip():
                continue
            try:
                value = parse_json(text)
            except _DuplicateKey as exc:
                raise InputError(f"duplicate key {exc.args[0]!r} in one JSON object", src, f"line {n}") from None
            except (ValueError, RecursionError) as exc:
                raise InputError(f"not a JSON line ({exc})", src, f"line {n}") from None
            out.append((n, value, text))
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
    with gc_paused():  # the lines' values and their jobs: no cycles
        return _unique(_jobs_of_lines(_json_lines(path, "job"), src), src)


def _line_job(jid, line: int, value: dict, src: str, where, text: str) -> Job:
    """The :class:`Job` of a job file's line ``text`` (parsed as ``value``), the text kept on it."""
    job = Job(jid, line, value, src, where)
    object.__setattr__(job, "text", text)  # frozen: the field is set once, here
    return job


def _jobs_of_lines(lines: list, src: str) -> list:
    jobs = []
    resolved: dict = {}  # object spec -> its resolved path: one stat per object, not per job
    for n, value, text in lines:
        if not isinstance(value, dict):
            raise InputError(f"a job must be a JSON object, got {type(value).__name__}", src, f"line {n}")
        jid = value.get("id", n)
        if not _valid_id(jid):
            raise InputError(f"id must be a non-empty string or an integer, got {shown(jid)}", src,
                             f"line {n}.id")
        spec = value.get("object")
        if isinstance(spec, str):
            if spec not in resolved:
                resolved[spec] = _resolve_object(spec)
            where = resolved[spec]
        else:
            where = _resolve_object(spec)
        jobs.append(_line_job(jid, n, value, src, where, text))
    return jobs


def jobs_from_grasps(path: str | os.PathLike, obj_spec: str) -> list[Job]:
    """Certify jobs for the grasps of a grasp file, one grasp JSON per line, on one object.

    A line's optional ``id`` names its result (default: the line number).
    """
    src = str(path)
    jobs = []
    resolved = _resolve_object(obj_spec)
    for n, value, _ in _json_lines(path, "grasp"):
        if not isinstance(value, dict):
            raise InputError(f"a grasp must be a JSON object, got {type(value).__name__}", src, f"line {n}")
        grasp = dict(value)
        jid = grasp.pop("id", n)
        if not _valid_id(jid):
            raise InputError(f"id must be a non-empty string or an integer, got {shown(jid)}", src,
                             f"line {n}.id")
        jobs.append(Job(jid, n, {"id": jid, "object": obj_spec, "grasp": grasp}, src, resolved))
    return _unique(jobs, src)


def pack_jobs(jobs: list) -> Any:
    """``jobs`` as they travel to a worker (:func:`unpack_jobs` gives them back, equal).

    Jobs read from one file (:func:`read_jobs`) travel as their lines of text with their ids, line numbers
    and object paths: a few strings and numbers per job, where a pickled ``data`` is a dozen objects to write
    in the process that hands out the work and to rebuild in the worker.  Other jobs travel as they are.
    """
    if not jobs or any(j.text is None for j in jobs) or any(j.source != jobs[0].source for j in jobs):
        return list(jobs)
    return (jobs[0].source, [j.id for j in jobs], [j.line for j in jobs], [j.object_path for j in jobs],
            [j.text for j in jobs])


def unpack_jobs(packed: Any) -> list:
    """The jobs of :func:`pack_jobs`: the lines are parsed again, at once (each was checked by :func:`read_jobs`)."""
    if isinstance(packed, list):
        return packed
    source, ids, lines, paths, texts = packed
    with gc_paused():
        data = json.loads("[" + ",".join(texts) + "]")  # valid lines, each one value: one array of them
        if len(data) != len(ids):
            raise InputError("a packed chunk of jobs does not match its lines", source)
        return [_line_job(jid, line, value, source, where, text)
                for jid, line, value, where, text in zip(ids, lines, data, paths, texts)]
