"""JSON text in and out, and files written atomically (every failure an InputError naming the file)."""

from __future__ import annotations

import json
import os
import secrets
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError

__all__ = ["MAX_JSON_BYTES", "parse_json", "read_user_file", "read_json", "dumps", "check_output_path",
           "check_output_paths", "atomic_path", "atomic_paths", "write_text", "write_outputs", "write_atomic"]

#: Largest JSON file read (bytes): a larger one is refused before it is parsed.
MAX_JSON_BYTES = 64 * 1024 * 1024


class _DuplicateKey(ValueError):
    pass


def _no_duplicate_keys(pairs: list) -> dict:
    out = dict(pairs)
    if len(out) < len(pairs):  # a key repeats: name the first one that does
        seen: set = set()
        for key, _ in pairs:
            if key in seen:
                raise _DuplicateKey(key)
            seen.add(key)
    return out


#: One decoder for every :func:`parse_json` call (``json.loads`` with a hook builds a new one per call).
_DECODER = json.JSONDecoder(object_pairs_hook=_no_duplicate_keys)


def parse_json(text: str) -> Any:
    """``json.loads`` that refuses duplicate keys (raises ``ValueError`` naming the key)."""
    if not isinstance(text, str) or text.startswith("\ufeff"):  # bytes, or a BOM: json.loads's own handling
        return json.loads(text, object_pairs_hook=_no_duplicate_keys)
    return _DECODER.decode(text)


def read_user_file(path: str | os.PathLike, kind: str = "JSON file", max_bytes: int | None = None) -> str:
    """The UTF-8 text of a file the user gave; every failure is an InputError naming the file and why.

    Parameters
    ----------
    path
        The file.
    kind
        What the file should be, for the messages (``"JSON file"``, ``"JSON-lines file"``).
    max_bytes
        Larger files are refused before they are read (None: no limit; :func:`read_json` uses
        :data:`MAX_JSON_BYTES`).

    Returns
    -------
    str
    """
    src = str(path)
    try:
        with open(path, "rb") as fh:
            if max_bytes is None:
                raw = fh.read()
            else:
                size = os.fstat(fh.fileno()).st_size
                if size > max_bytes:
                    raise InputError(f"file of {size} bytes is above the limit of {max_bytes} bytes", src)
                raw = fh.read(max_bytes + 1)  # also bounds what a pipe or device can feed
                if len(raw) > max_bytes:
                    raise InputError(f"more than {max_bytes} bytes, the limit for a {kind}", src)
        return raw.decode("utf-8")
    except FileNotFoundError:
        raise InputError("no such file", src) from None
    except IsADirectoryError:
        raise InputError(f"is a directory, not a {kind}", src) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read: {exc}", src) from None


def read_json(path: str | os.PathLike) -> Any:
    """Parse a JSON file; errors name the file (and line/column of a syntax error).

    Files above :data:`MAX_JSON_BYTES` and objects with a duplicate key (where
    ``json`` would silently keep the last value) are refused.
    """
    src = str(path)
    text = read_user_file(path, "JSON file", MAX_JSON_BYTES)
    try:
        # NaN/Infinity literals parse to floats here; the field checks reject them by name.
        return parse_json(text)
    except _DuplicateKey as exc:
        raise InputError(f"duplicate key {exc.args[0]!r} in one JSON object", src) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"malformed JSON: {exc.msg} at line {exc.lineno} column {exc.colno}", src) from None
    except (ValueError, RecursionError) as exc:
        raise InputError(f"malformed JSON: {exc}", src) from None


class _NumpyEncoder(json.JSONEncoder):
    def default(self, o):
        if isinstance(o, np.ndarray):
            return o.tolist()
        if isinstance(o, np.generic):
            return o.item()
        return super().default(o)


def dumps(data: Any) -> str:
    """JSON text (arrays and numpy scalars allowed; NaN refused)."""
    return json.dumps(data, cls=_NumpyEncoder, indent=2, allow_nan=False) + "\n"


def _create_beside(directory: Path, name: str) -> str:
    """Create a new empty file with a random name in ``directory``; return its path.

    Opened with mode ``0o666`` so that the kernel applies the process umask,
    exactly as for a file created by ``open(path, "w")`` (the process umask is
    never read or changed).
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    for _ in range(100):
        tmp = directory / f".{name}.{secrets.token_hex(6)}.tmp{Path(name).suffix}"
        try:
            fd = os.open(tmp, flags, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return str(tmp)
    raise FileExistsError(f"no free temporary name beside {name}")  # pragma: no cover


def check_output_path(path: str | os.PathLike) -> Path:
    """Refuse an output path that cannot be written (before any work is done); returns it as a Path.

    The directory must exist and be writable, and the target must not be a directory.
    """
    target = Path(path)
    directory = target.parent if str(target.parent) else Path(".")
    if not directory.is_dir():
        raise InputError("directory does not exist", str(directory))
    if target.is_dir():
        raise InputError("is a directory; give a file name", str(target))
    if not os.access(directory, os.W_OK | os.X_OK):
        raise InputError("cannot write here: permission denied", str(target))
    return target


def check_output_paths(paths) -> list:
    """:func:`check_output_path` of every path; two outputs to one file are refused too."""
    seen: dict = {}
    out = []
    for p in paths:
        target = check_output_path(p)
        key = os.path.realpath(target)
        if key in seen:
            raise InputError(f"is given as two outputs ({seen[key]} and {p})", str(p))
        seen[key] = str(p)
        out.append(target)
    return out


@contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path beside ``path``; on success it replaces ``path`` atomically.

    On any exception (including KeyboardInterrupt) the temporary file is
    removed and ``path`` is left as it was.  The new file gets the mode a
    plain ``open(path, "w")`` would give it (``0o666`` less the umask).
    """
    target = check_output_path(path)
    directory = target.parent if str(target.parent) else Path(".")
    try:
        tmp = _create_beside(directory, target.name)
    except OSError as exc:
        raise InputError(f"cannot write here: {exc.strerror or exc}", str(target)) from None
    try:
        yield tmp
        try:
            os.replace(tmp, target)
        except OSError as exc:
            raise InputError(f"cannot write: {exc.strerror}", str(target)) from None
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


@contextmanager
def atomic_paths(paths):
    """:func:`atomic_path` for several outputs at once: yields one temporary path per output.

    No output is replaced unless the whole ``with`` body succeeded (every
    temporary file written); on any exception every temporary is removed and
    every target is left as it was.
    """
    with ExitStack() as stack:
        yield [stack.enter_context(atomic_path(p)) for p in check_output_paths(paths)]


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` and flush it to disk (not atomic: for a temporary path of :func:`atomic_paths`)."""
    try:
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
    except OSError as exc:
        raise InputError(f"cannot write: {exc.strerror}", str(path)) from None


def write_outputs(writers) -> None:
    """Write several outputs all together or not at all.

    Parameters
    ----------
    writers : sequence of (path, write)
        ``write(tmp)`` renders one output to the temporary path it is given.

    Each output is rendered to a temporary file beside its target; only when
    every one succeeded do they replace their targets.  A failure is an
    InputError naming the output's path; no target is then touched.
    """
    writers = list(writers)
    if not writers:
        return
    with atomic_paths([p for p, _ in writers]) as tmps:
        for (path, write), tmp in zip(writers, tmps):
            try:
                write(tmp)
            except InputError as exc:
                raise InputError(exc.reason, str(path)) from None
            except OSError as exc:
                raise InputError(f"cannot write: {exc.strerror or exc}", str(path)) from None


def write_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old file or the whole new one."""
    with atomic_path(path) as tmp:
        try:
            write_text(tmp, text)
        except InputError as exc:
            raise InputError(exc.reason, str(path)) from None
