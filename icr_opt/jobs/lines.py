"""Result lines: one compact JSON line per result, as the results file holds them.

:func:`dump_text` encodes any result (the C encoder, numpy values allowed,
NaN refused).  :func:`certify_lines` writes the lines of plain certify results
straight from a :class:`~icr_opt.batch.BatchCertification`'s arrays, one
string format per line instead of a dict per row and a pass of the encoder;
it writes the very characters :func:`dump_text` would write for the dicts of
:func:`icr_opt.jobs.run_chunk` (``tests/test_batch_lines.py`` compares them),
and declines (``None``) any certification whose rows hold more than the plain
fields.
"""

from __future__ import annotations

from itertools import chain
from typing import Any

import numpy as np

__all__ = ["certify_lines", "dump_text", "line_entry", "result_failed"]

_ENCODER: list = []


def _encoder():
    if not _ENCODER:
        from ..io.files import _NumpyEncoder

        # numpy values as io.dumps writes them, NaN refused; one compact line (one pass of the C encoder)
        _ENCODER.append(_NumpyEncoder(separators=(",", ":"), allow_nan=False))
    return _ENCODER[0]


def dump_text(result: dict) -> str:
    """The line of ``result`` (with its newline)."""
    return _encoder().encode(result) + "\n"


def result_failed(result: dict) -> bool:
    """True when a result line records an error or a backend disagreement."""
    if "error" in result:
        return True
    cmp = result.get("comparison") or (result.get("certification") or {}).get("comparison")
    return isinstance(cmp, dict) and cmp.get("agree") is False


def line_entry(result: dict) -> tuple:
    """What the results file's index keeps of a result line: ``(id key, failed)``."""
    from .files import id_key

    return id_key(result["id"]), result_failed(result)


def _numbers(values: np.ndarray) -> list:
    """JSON text of each float (``null`` where not finite, as :meth:`BatchCertification.row` gives None)."""
    out = [float.__repr__(x) for x in values.tolist()]
    for i in np.flatnonzero(~np.isfinite(values)).tolist():
        out[i] = "null"
    return out


def _plain(run: Any) -> bool:
    """Whether ``run``'s rows are :meth:`BatchCertification.row` with the plain fields only."""
    from ..batch import BatchCertification

    return (type(run) is BatchCertification and run.measure == "l1" and run.certificates is None
            and run.force_closure.dtype == bool and run.rank.dtype.kind in "iu"
            and run.quality.dtype.kind == "f" and type(run.backend) is str)


def certify_lines(run: Any, jobs: list, pairs: list) -> list | None:
    """The result lines of certify ``jobs`` whose grasps ``pairs`` (lists of ``(link, index)`` ints) ``run`` certified.

    Each line is that of ``{"id", "kind": "certify", "object", **run.row(i), "grasp": {"contacts": [...]}}``
    (:func:`icr_opt.jobs.run_chunk`); ``None`` when ``run`` is not a plain certification (certificates, another
    measure), whose rows then go the general way.
    """
    if not _plain(run):
        return None
    enc = _encoder().encode
    margin = run.margin  # computes the pending margins, as row() does
    head = ',"dim":%d,"backend":%s,"grasp":{"contacts":[' % (int(run.dim), enc(run.backend))
    objects: dict = {}
    contacts: dict = {}
    flags = ("false", "true")
    out = []
    for job, fc, q, m, rank, g in zip(jobs, run.force_closure.tolist(), _numbers(run.quality), _numbers(margin),
                                      run.rank.tolist(), pairs):
        jid = job.id
        ident = job.key if type(jid) is int or type(jid) is str else enc(jid)  # the key is the id's JSON text
        spec = job.data.get("object")
        obj = objects.get(spec) if type(spec) is str else None
        if obj is None:
            obj = enc(spec)
            if type(spec) is str:
                objects[spec] = obj
        k = len(g)
        form = contacts.get(k)
        if form is None:
            form = contacts[k] = ",".join(['{"link":%d,"index":%d}'] * k) + "]}}\n"
        out.append('{"id":%s,"kind":"certify","object":%s,"force_closure":%s,"quality":%s,"margin":%s,"rank":%d%s'
                   % (ident, obj, flags[fc], q, m, rank, head) + form % tuple(chain.from_iterable(g)))
    return out

