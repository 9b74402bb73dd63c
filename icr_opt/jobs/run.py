"""Running jobs: :func:`run_chunk`, the work of every executor (so the results are the same everywhere)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from operator import itemgetter
from typing import Any

import numpy as np

from ..errors import IcrError, InputError
from ..io.fields import shown
from .files import (
    _JOB_KEYS,
    _OPTIMIZE_KEYS,
    _SOLVE_KEYS,
    BOTH,
    BOTH_BACKENDS,
    Job,
    JobDefaults,
    backend_choices,
)
from .lines import certify_lines, dump_text, line_entry, result_failed

__all__ = ["ObjectCache", "run_chunk", "result_failed"]

class ObjectCache:
    """Objects loaded by this process, by spec (a load error is remembered too)."""

    def __init__(self, size: int = 64):
        self.size = size
        self._items: dict = {}

    def get(self, spec: Any):
        if not isinstance(spec, str) or not spec:
            raise InputError(f"object must be a file name or a built-in example name, got {shown(spec)}",
                             field="object")
        if spec not in self._items:
            if len(self._items) >= self.size:
                self._items.pop(next(iter(self._items)))
            from ..io import load_object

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
    measures: tuple = ()  # the measures besides l1 (each a result field "quality_<name>")
    task: tuple | None = None  # the task wrench set's vertices (measure "task")


def _measures(d: dict) -> tuple:
    """The job's ``measure`` (a name or a list of names, :data:`icr_opt.measures.MEASURES`) without ``l1``."""
    from ..measures import check_measure

    m = d.get("measure", "l1")
    names = [m] if isinstance(m, str) else m
    if not isinstance(names, list) or not names:
        raise InputError("measure must be a measure name or a non-empty list of them", field="measure")
    return tuple(dict.fromkeys(check_measure(x) for x in names if x != "l1"))


def _options(job: Job, defaults: JobDefaults) -> _Options:
    from ..wrench import WrenchBasis

    d = job.data
    extra = sorted(set(d) - _JOB_KEYS)
    if extra:
        raise InputError(f"unknown field {extra[0]!r} (allowed: {', '.join(sorted(_JOB_KEYS))})", field=extra[0])
    if ("grasp" in d) == ("solve" in d):
        raise InputError("give exactly one of 'grasp' (certify) and 'solve' (search + ICRs)")
    backend = d.get("backend", defaults.backend)
    choices = backend_choices()  # the registry's names (read now: a backend registered later counts) and BOTH
    if backend not in choices:
        raise InputError(f"backend must be one of {', '.join(choices)}, got {shown(backend)}",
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
    measures = _measures(d)
    task = d.get("task")
    if task is not None:
        if not isinstance(task, list) or not all(isinstance(t, list) for t in task):
            raise InputError("task must be a list of wrench vectors (the task set's vertices)", field="task")
        task = tuple(tuple(float(x) for x in t) for t in task)
    return _Options(backend, basis, mu, defaults.certificates, allow, defaults.cone_edges, measures, task)


#: The fields of a job that are not options (a job with only these has the run's defaults).
_NO_OPTIONS = frozenset(("id", "object", "grasp"))


def _cached_options(job: Job, defaults: JobDefaults, memo: dict) -> _Options:
    """:func:`_options`, shared by the jobs of a chunk that set the same option fields to the same values."""
    d = job.data
    try:
        key = () if d.keys() <= _NO_OPTIONS else tuple((k, type(d[k]), d[k]) for k in d if k not in _NO_OPTIONS)
        hash(key)
    except TypeError:  # an unhashable value: read this job's options alone
        return _options(job, defaults)
    if key not in memo:
        memo[key] = _options(job, defaults)
    return memo[key]


def _nonnegative(value: Any, name: str) -> float:
    """A finite number ≥ 0 (0: frictionless contacts, as ``--mu 0``)."""
    if (isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
            or value < 0):
        raise InputError(f"{name} must be a finite number ≥ 0 (0: frictionless), got {shown(value)}",
                         field=name)
    return float(value)


def _grasp(data: Any, job: Job, obj, opts: _Options):
    """The job's grasp, resolved on ``obj`` and (unless allowed) reachable."""
    from ..grasp import Grasp, check_reachable
    from ..io import grasp_from_dict, result_grasp_rows

    if isinstance(data, dict) and "grasp" in data and "contacts" not in data:
        data = result_grasp_rows(data["grasp"])
    g: Grasp = grasp_from_dict(data, f"job {job.id!r} grasp").resolve(obj)
    if not opts.allow_unreachable:
        check_reachable(obj, g)
    return g


def _contact_tables(obj, opts: _Options) -> tuple:
    """Per link of ``obj``: its number of samples, and (unless unreachable contacts are allowed) its burial table."""
    sizes = tuple(L.size for L in obj.links)
    buried = None if opts.allow_unreachable else tuple(obj.buried_in(i) for i in range(obj.n_links))
    return sizes, buried


def _contact_rows(data: Any) -> list | None:
    """The contacts of a grasp written ``{"contacts": [...]}`` (a non-empty list), else None."""
    if type(data) is dict and len(data) == 1:
        rows = data.get("contacts")
        if type(rows) is list and rows:
            return rows
    return None


def _bulk_pairs(grasps: list, tables: tuple) -> tuple | None:
    """:func:`_plain_pairs` of many grasps at once (``grasps``: their contact lists), or None when any is not plain.

    Returns the pairs of each grasp and, when all have the same number of contacts, all of them as one int
    array ``(B, k, 2)``.  The checks are those of :func:`_plain_pairs`, made on every contact together.
    """
    rows = [row for contacts in grasps for row in contacts]
    if set(map(type, rows)) != {dict} or set(map(len, rows)) != {2}:
        return None
    try:
        links = list(map(itemgetter("link"), rows))
        index = list(map(itemgetter("index"), rows))
    except KeyError:
        return None
    if set(map(type, links)) != {int} or set(map(type, index)) != {int}:
        return None
    sizes, buried = tables
    try:
        link_array, index_array = np.array(links, dtype=np.int64), np.array(index, dtype=np.int64)
    except OverflowError:
        return None
    if link_array.min() < 0 or link_array.max() >= len(sizes) or index_array.min() < 0:
        return None
    if np.any(index_array >= np.array(sizes)[link_array]):
        return None
    if buried is not None:
        offsets = np.concatenate(([0], np.cumsum(sizes)[:-1]))
        if np.any(np.concatenate(buried)[offsets[link_array] + index_array] >= 0):
            return None
    pairs = list(zip(links, index))
    counts = [len(contacts) for contacts in grasps]
    out, start = [], 0
    for k in counts:
        out.append(pairs[start:start + k])
        start += k
    stacked = None
    if len(set(counts)) == 1:
        stacked = np.stack((link_array, index_array), axis=1).reshape(len(grasps), counts[0], 2)
    return out, stacked


def _read_members(members: list, tables: tuple, jobs: list, opts: _Options, done: Callable) -> tuple:
    """The members ``(i, pairs, obj)`` of a certify group, their plain-looking grasps read, and ``stacked``.

    Members ``(i, None, obj, rows)`` are read together (:func:`_bulk_pairs`); when some grasp among them is
    not plain, each one alone (:func:`_plain_pairs`, else :func:`_grasp`, whose error is the job's result).
    ``stacked``: every member's pairs as one array, when all were read together with the same size.
    """
    waiting = [m[3] for m in members if m[1] is None]
    bulk = _bulk_pairs(waiting, tables) if waiting else None
    read = iter(bulk[0]) if bulk is not None else None
    out = []
    for i, g, obj, _ in members:
        if g is None and read is not None:
            g = next(read)
        elif g is None:
            job = jobs[i]
            try:
                g = _plain_pairs(job.data["grasp"], tables) or _grasp(job.data["grasp"], job, obj, opts).pairs()
            except Exception as exc:  # noqa: BLE001 - the job's result
                done(i, _error(job, exc))
                continue
        out.append((i, g, obj))
    stacked = bulk[1] if bulk is not None and len(waiting) == len(members) else None
    return out, stacked


def _plain_pairs(data: Any, tables: tuple) -> list | None:
    """The ``(link, index)`` pairs of a grasp written ``{"contacts": [{"link": L, "index": I}, ...]}``.

    Only for contacts that plainly exist on the object (``tables``:
    :func:`_contact_tables`) and, unless allowed, are reachable: the common
    case of a large batch, read without building
    :class:`~icr_opt.grasp.Grasp` objects.  Anything else is ``None``, and
    :func:`_grasp` reads it (and words its error), so the results are the same.
    """
    rows = _contact_rows(data)
    if rows is None:
        return None
    sizes, buried = tables
    n = len(sizes)
    pairs = []
    for row in rows:
        if type(row) is not dict or len(row) != 2:
            return None
        link, index = row.get("link"), row.get("index")
        if type(link) is not int or type(index) is not int or not 0 <= link < n or not 0 <= index < sizes[link]:
            return None
        if buried is not None and buried[link][index] >= 0:
            return None
        pairs.append((link, index))
    return pairs


def _certify_run(obj, grasps: list, opts: _Options, name: str):
    """The certification of ``grasps`` on ``obj`` by backend ``name`` with the job's options (measure l1)."""
    from ..batch import certify_many

    return certify_many(obj, grasps, backend=name, basis=opts.basis, mu=opts.mu, certificates=opts.certificates,
                        cone_edges=opts.cone_edges)


def _certify_rows(obj, grasps: list, opts: _Options) -> list:
    """Result fields for resolved grasps on one object (one certify_many call per backend)."""
    from ..batch import certify_many, compare_certifications

    names = BOTH_BACKENDS if opts.backend == BOTH else (opts.backend,)
    runs = {n: _certify_run(obj, grasps, opts, n) for n in names}
    for m in opts.measures:  # one field per requested measure
        for n in names:
            extra = certify_many(obj, grasps, backend=n, basis=opts.basis, mu=opts.mu, cone_edges=opts.cone_edges,
                                 measure=m, task=None if opts.task is None else np.array(opts.task))
            runs[n] = _with_measure(runs[n], m, extra.quality)
    if opts.backend != BOTH:
        return runs[opts.backend].rows()
    first, second = BOTH_BACKENDS
    cmp = compare_certifications(runs[first], runs[second], inscribed=getattr(obj, "space_dim", 2) == 3)
    rows = []
    for i in range(len(grasps)):
        h, c = runs[first].row(i), runs[second].row(i)
        rows.append({
            "force_closure": h["force_closure"], "quality": h["quality"], "margin": h["margin"],
            "backend": BOTH, first: h, second: c, **{k: v for k, v in h.items() if k.startswith("quality_")},
            "comparison": {"fc_agree": bool(cmp.fc_agree[i]), "quality_difference": _finite(cmp.quality_difference[i]),
                           "quality_agree": bool(cmp.quality_agree[i]), "agree": bool(cmp.agree[i]),
                           "rule": cmp.rule},
        })
    return rows


class _MeasureRows:
    """A BatchCertification's rows with one ``quality_<measure>`` field per extra measure."""

    def __init__(self, base, fields: dict):
        self.base, self.fields = base, fields

    def __getattr__(self, name):
        return getattr(self.base, name)

    def __len__(self) -> int:
        return len(self.base)

    def row(self, i: int) -> dict:
        out = self.base.row(i)
        for name, values in self.fields.items():
            out[name] = _finite(values[i])
        return out

    def rows(self) -> list:
        return [self.row(i) for i in range(len(self.base))]


def _with_measure(run, measure: str, values) -> _MeasureRows:
    fields = dict(run.fields) if isinstance(run, _MeasureRows) else {}
    fields[f"quality_{measure}"] = values
    return _MeasureRows(run.base if isinstance(run, _MeasureRows) else run, fields)


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _int_option(s: dict, name: str, default: int, low: int) -> int:
    v = s.get(name, default)
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise InputError(f"{name} must be an integer ≥ {low}, got {shown(v)}", field=f"solve.{name}")
    return v


def _solve(job: Job, obj, opts: _Options) -> dict:
    """A solve job: :func:`icr_opt.optimize.solve`, the function ``icr-opt solve`` and the Python API call.

    The job's backend (hull for ``both``, which then certifies the grasp on both) decides the grasp
    search and the regions alike, as in ``icr-opt solve --backend``.
    """
    from ..optimize import solve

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
            raise InputError(f"fraction must be a number in (0, 1], got {shown(fraction)}",
                             field="solve.fraction")
        kw.update(fraction=float(fraction), rule=s.get("rule", "primitive"))
    grasp = _grasp(s["grasp"], job, obj, opts) if "grasp" in s else None
    backend = BOTH_BACKENDS[0] if opts.backend == BOTH else opts.backend
    sol = solve(obj, s.get("contacts"), grasp=grasp, backend=backend, basis=opts.basis, mu=opts.mu,
                allow_unreachable=opts.allow_unreachable, cone_edges=opts.cone_edges,
                redundant=True, **kw)  # as icr-opt solve: every region's flag checked
    out = sol.to_dict(obj)
    search = None if optimized else out.pop("search", None)
    out["object_name"] = obj.name
    if search is not None:  # the field order of a solve line: the result, object_name, search
        out["search"] = search
    if opts.backend == BOTH:
        both = _certify_rows(obj, [sol.icrs.grasp], opts)[0]
        out["certification"] = {k: both[k] for k in (*BOTH_BACKENDS, "comparison")}
    return out


class _Results:
    """Where :func:`run_chunk` puts each job's result: the dict, or (``encoded``) its line and ``(id key, failed)``."""

    def __init__(self, n: int, emit: Callable | None, encoded: bool):
        self.items: list = [None] * n
        self.emit, self.encoded = emit, encoded

    def done(self, i: int, result: dict) -> None:
        if not self.encoded:
            self.items[i] = result
            if self.emit is not None:
                self.emit(result)
            return
        text, entry = dump_text(result), line_entry(result)
        self.items[i] = (text, entry)
        if self.emit is not None:
            self.emit((text.encode("utf-8"), [entry]))

    def lines(self, indices: list, texts: list, jobs: list) -> None:
        """The lines of plain certify results (:func:`~icr_opt.jobs.lines.certify_lines`): none failed."""
        entries = [(jobs[i].key, False) for i in indices]
        for i, text, entry in zip(indices, texts, entries):
            self.items[i] = (text, entry)
        if self.emit is not None:
            self.emit(("".join(texts).encode("utf-8"), entries))

    def value(self):
        if not self.encoded:
            return self.items
        return "".join(t for t, _ in self.items).encode("utf-8"), [e for _, e in self.items]


def _group_rows(obj, grasps: list, opts: _Options, jobs: list | None = None, stacked=None) -> tuple:
    """``(lines, rows)`` of certify jobs on one object with the same options (one certify_many call per backend).

    With ``jobs`` (the encoded form of :func:`run_chunk`), a plain certification's lines
    (:func:`~icr_opt.jobs.lines.certify_lines`) and no rows; else no lines and one row per grasp (an exception
    for a grasp that fails alone: the failing job is isolated).  ``stacked``: the same grasps as one
    ``(B, k, 2)`` array, when known (what certify_many would make of the lists).
    """
    try:
        if jobs is not None and opts.backend != BOTH and not opts.measures:
            run = _certify_run(obj, grasps if stacked is None else stacked, opts, opts.backend)
            texts = certify_lines(run, jobs, grasps)
            return (texts, None) if texts is not None else (None, run.rows())
        return None, _certify_rows(obj, grasps, opts)
    except Exception:  # noqa: BLE001 - isolate the job that fails
        rows = []
        for g in grasps:
            try:
                rows.append(_certify_rows(obj, [g], opts)[0])
            except Exception as exc:  # noqa: BLE001
                rows.append(exc)
        return None, rows


def run_chunk(jobs: list, defaults: JobDefaults = JobDefaults(), cache: ObjectCache | None = None,
              emit: Callable | None = None, *, encoded: bool = False):
    """Run ``jobs`` and return one result dict per job (``"error"`` for a failed job), in job order.

    Certify jobs on the same object with the same options go through one
    :func:`~icr_opt.batch.certify_many` call.  Objects come from ``cache``
    (by default this process's own, so a worker loads each object once).
    ``emit``, when given, is called with each result as soon as it is final
    (in completion order), so that a caller can record it before the rest
    of the chunk has run.

    ``encoded=True`` returns the results as the results file holds them: ``(bytes, [(id key, failed), ...])``
    (:func:`~icr_opt.jobs.log.encode_results` of the dicts, the same bytes; plain certify results are written
    from the arrays, :func:`~icr_opt.jobs.lines.certify_lines`), and ``emit`` gets such pairs (a job's, or
    a certify group's).
    """
    cache = _worker_cache() if cache is None else cache
    out = _Results(len(jobs), emit, encoded)
    done = out.done
    groups: dict = {}
    tables: dict = {}
    options: dict = {}

    for i, job in enumerate(jobs):
        try:
            opts = _cached_options(job, defaults, options)
            obj = cache.get(job.object_path)
            if "solve" in job.data:
                body = _solve(job, obj, opts)
                done(i, {"id": job.id, "kind": "solve", "object": job.data.get("object"), **body})
                continue
            key = (job.object_path, opts)
            if key not in tables:
                tables[key] = _contact_tables(obj, opts)
            data = job.data["grasp"]
            contacts = _contact_rows(data)  # plain-looking contacts: read with the group's (_read_members)
            g = None if contacts is not None else _grasp(data, job, obj, opts).pairs()
            groups.setdefault(key, []).append((i, g, obj, contacts))
        except Exception as exc:  # noqa: BLE001 - every failure of a job is that job's result
            done(i, _error(job, exc))
    for key, members in groups.items():
        opts = key[1]
        members, stacked = _read_members(members, tables[key], jobs, opts, done)
        if not members:
            continue
        obj = members[0][2]
        grasps = [g for _, g, _ in members]
        texts, rows = _group_rows(obj, grasps, opts, [jobs[i] for i, _, _ in members] if encoded else None,
                                  stacked)
        if texts is not None:
            out.lines([i for i, _, _ in members], texts, jobs)
            continue
        for (i, g, _), row in zip(members, rows):
            job = jobs[i]
            if isinstance(row, BaseException):
                done(i, _error(job, row))
            else:
                done(i, {"id": job.id, "kind": "certify", "object": job.data.get("object"), **row,
                         "grasp": {"contacts": [{"link": a, "index": b} for a, b in g]}})
    return out.value()
