"""Field checks shared by the readers: each failure is an InputError naming the file and the field."""

from __future__ import annotations

import json
import math
from itertools import chain
from typing import Any

import numpy as np

from ..errors import InputError
from ..model import MAX_MAGNITUDE

__all__ = ["is_finite_number", "shown"]


def shown(v: Any) -> str:
    """``v`` as an error message shows it: its JSON text (what the file said), else its repr, at most 40 characters."""
    try:
        text = json.dumps(v)
    except (TypeError, ValueError):  # a value built in Python (numpy scalar, set, ...) rather than read from JSON
        text = repr(v)
    return text[:40]

def _check_keys(d: Any, allowed: set, required: set, src: str | None, where: str) -> None:
    if not isinstance(d, dict):
        raise InputError(f"must be a JSON object, got {type(d).__name__}", src, where or None)
    missing = sorted(required - d.keys())
    if missing:
        raise InputError(f"missing field {missing[0]!r}", src, where or None)
    extra = sorted(set(d.keys()) - allowed)
    if extra:
        raise InputError(f"unknown field {extra[0]!r} (allowed: {', '.join(sorted(allowed))})", src, where or None)


def _scalar(v: Any, src: str | None, where: str, what: str = "") -> float:
    what = f"{what} " if what else ""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise InputError(f"{what}must be a number, got {shown(v)}", src, where)
    try:
        x = float(v)
    except OverflowError:
        raise InputError(f"{what}is too large", src, where) from None
    if not math.isfinite(x):
        raise InputError(f"{what}must be finite", src, where)
    if abs(x) > MAX_MAGNITUDE:
        raise InputError(f"{what}must be at most {MAX_MAGNITUDE:g} in magnitude, got {x:g}", src, where)
    return x


def _vector(v: Any, n: int, src: str | None, where: str, what: str = "") -> list:
    """A list of ``n`` numbers ([x, y] or [x, y, z]), each checked by :func:`_scalar`."""
    if not isinstance(v, list) or len(v) != n:
        form = "a pair [x, y]" if n == 2 else "a list [x, y, z]"
        raise InputError(f"{what + ' ' if what else ''}must be {form}, got {shown(v)}", src, where)
    return [_scalar(x, src, f"{where}[{i}]", what) for i, x in enumerate(v)]


def _pair(v: Any, src: str | None, where: str, what: str) -> list:
    return _vector(v, 2, src, where, what)


def _pairs(v: Any, src: str | None, where: str, what: str) -> np.ndarray:
    """A list of [x, y] pairs as an (N, 2) array; every element checked.

    Checked as a whole (the types of all rows and entries, then the array's
    values); only a list that fails is walked element by element, so that
    the error names its first bad entry as :func:`_pair` words it.
    """
    if not isinstance(v, list) or not v:
        raise InputError(f"{what} must be a non-empty list of [x, y] pairs", src, where)
    a = _number_rows(v, 2)
    if a is not None:
        return a
    return np.array([_pair(p, src, f"{where}[{i}]", what) for i, p in enumerate(v)], dtype=float).reshape(-1, 2)


_NUMBER_TYPES = frozenset({int, float})


def _number_rows(v: list, width: int) -> np.ndarray | None:
    """``v`` as a float array (N, width) when every row is a list of ``width`` JSON numbers (no bools), each finite
    and at most MAX_MAGNITUDE in magnitude; None when any entry is not (the caller then words the error)."""
    if set(map(type, v)) != {list} or set(map(len, v)) != {width}:
        return None
    if not set(map(type, chain.from_iterable(v))) <= _NUMBER_TYPES:
        return None
    try:
        a = np.array(v, dtype=float)
    except (OverflowError, ValueError, TypeError):
        return None
    if not np.isfinite(a).all() or np.abs(a).max() > MAX_MAGNITUDE:
        return None
    return a


def _relabel(exc: InputError, src: str | None) -> InputError:
    return InputError(exc.reason, src, exc.field)


def _coordinates(p: Any, src: str | None, where: str, what: str) -> tuple:
    """A point of a 2D ([x, y]) or 3D ([x, y, z]) object."""
    if isinstance(p, list) and len(p) == 3:
        return tuple(_scalar(x, src, f"{where}[{i}]", what) for i, x in enumerate(p))
    return tuple(_pair(p, src, where, what))


def _need(d: Any, key: str, src: str | None, where: str) -> Any:
    if not isinstance(d, dict) or key not in d:
        raise InputError(f"missing field {key!r}", src, where or key)
    return d[key]


_REQUIRED = object()


def is_finite_number(v: Any) -> bool:
    """Whether ``v`` is an int or float (not a bool) with a finite value; huge JSON integers give False."""
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def _number(d: dict, key: str, src: str | None, where: str, low: float = 0.0, strict: bool = False,
            default: Any = _REQUIRED) -> Any:
    """``d[key]`` as a finite float ≥ ``low`` (> ``low`` when ``strict``).

    Without ``default`` the field is required; with it, an absent or null field gives ``default``.
    """
    if default is _REQUIRED:
        v = _need(d, key, src, where)
    else:
        v = d.get(key) if isinstance(d, dict) else None
        if v is None:
            return default
    field_name = f"{where}.{key}" if where else key
    ok = isinstance(v, (int, float)) and is_finite_number(v) and (float(v) > low if strict else float(v) >= low)
    if not ok:
        raise InputError(f"must be a finite number {'>' if strict else '≥'} {low:g}, got {shown(v)}", src,
                         field_name)
    return float(v)


def _integer(v: Any, src: str | None, where: str, low: int = 0) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < low:
        raise InputError(f"must be an integer ≥ {low}, got {shown(v)}", src, where)
    return v
