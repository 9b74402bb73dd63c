"""The results file of a batch: append-only JSON lines (or Parquet beside a journal), resumable."""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..errors import InputError
from .files import _valid_id, id_key
from .lines import dump_text, line_entry

__all__ = ["ResultLog", "encode_results"]


def _dump_line(result: dict) -> bytes:
    return dump_text(result).encode("utf-8")


def encode_results(results: list) -> tuple:
    """Result lines as :meth:`ResultLog.append` writes them, and each one's ``(id key, failed)``.

    A worker encodes its chunk, so the process that writes the file only
    writes bytes: ``(bytes, [(key, failed), ...])``.
    """
    return b"".join(_dump_line(r) for r in results), [line_entry(r) for r in results]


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
        if results:
            self.append_bytes(b"".join(_dump_line(r) for r in results))

    def append_bytes(self, buf: bytes) -> None:
        """Append complete lines (``buf`` ends with a newline): one write, then fsync."""
        if not buf:
            return
        if self._fd is None:
            try:
                self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
            except OSError as exc:
                raise InputError(f"cannot write: {exc.strerror}", str(self.path)) from None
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
        from ..io import atomic_path

        self.close()
        with atomic_path(self.path) as tmp:
            with open(tmp, "wb") as fh:
                fh.write(b"".join(_dump_line(r) for r in records))
                fh.flush()
                os.fsync(fh.fileno())
        self.records = list(records)


_PARQUET_COLUMNS = ("id", "kind", "object", "error", "force_closure", "quality", "margin", "result")

#: One Parquet column per quality measure besides l1 (null where a job did not ask for it).
_MEASURE_COLUMNS = ("quality_linf", "quality_volume", "quality_task")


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
        from ..io import check_output_path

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
            self.done.setdefault(*line_entry(rec))

    @property
    def dropped_bytes(self) -> int:
        return self._lines.dropped

    def append(self, results: list) -> None:
        """Append complete result lines (one write, then fsync)."""
        self._lines.append(results)
        for r in results:
            self.done.setdefault(*line_entry(r))

    def append_encoded(self, encoded: tuple) -> int:
        """Append results encoded by :func:`encode_results` (in a worker); returns how many."""
        data, index = encoded
        self._lines.append_bytes(data)
        for key, failed in index:
            self.done.setdefault(key, failed)
        return len(index)

    def close(self) -> None:
        self._lines.close()

    def forget_failed(self) -> int:
        """Count the recorded results with an ``"error"`` as not done, in memory only; returns how many.

        Their jobs are then scheduled again, and nothing on disk has changed
        yet: call :meth:`retry_failed` (which rewrites the file) before the
        first new result is appended, i.e. once the run is known to start.
        """
        kept = [r for r in self._old + self._lines.records if "error" not in r]
        self.done = {}
        for rec in kept:  # as retry_failed leaves them: the first line of each id without an error
            self.done.setdefault(*line_entry(rec))
        return len(self._old) + len(self._lines.records) - len(kept)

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
            self.done.setdefault(*line_entry(rec))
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
        from ..io import atomic_path

        pa, pq = _parquet_module()
        seen, rows = set(), []
        for rec in records:
            k = id_key(rec["id"])
            if k not in seen:
                seen.add(k)
                rows.append(rec)
        columns = {name: [] for name in _PARQUET_COLUMNS + _MEASURE_COLUMNS}
        for rec in rows:
            err = rec.get("error")
            columns["id"].append(str(rec["id"]))
            columns["kind"].append(rec.get("kind"))
            columns["object"].append(rec.get("object") if isinstance(rec.get("object"), str) else None)
            columns["error"].append(None if err is None else (err.get("message") if isinstance(err, dict) else str(err)))
            columns["force_closure"].append(rec.get("force_closure"))
            columns["quality"].append(rec.get("quality"))
            columns["margin"].append(rec.get("margin"))
            columns["result"].append(dump_text(rec).rstrip("\n"))
            for name in _MEASURE_COLUMNS:
                columns[name].append(rec.get(name))
        schema = pa.schema([("id", pa.string()), ("kind", pa.string()), ("object", pa.string()),
                            ("error", pa.string()), ("force_closure", pa.bool_()), ("quality", pa.float64()),
                            ("margin", pa.float64()), ("result", pa.string())]
                           + [(name, pa.float64()) for name in _MEASURE_COLUMNS])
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
