"""The project's exception family.

Every error raised on purpose by :mod:`icr_opt` derives from :class:`IcrError`,
so a caller (and the CLI) can catch one class.  Messages name the offending
file and field when the error comes from input.
"""

from __future__ import annotations

from contextlib import contextmanager

__all__ = [
    "IcrError",
    "InputError",
    "SolverError",
    "SearchFailed",
    "NotForceClosure",
    "BelowThreshold",
    "BackendNotFound",
    "HullError",
    "QhullFailed",
    "solver_context",
]


class IcrError(Exception):
    """Base class of every error raised by icr_opt."""


class InputError(IcrError, ValueError):
    """Bad input: a file, a field or an argument that cannot be used.

    Parameters
    ----------
    message
        Why the value is wrong.
    source
        The file (or ``"<argument>"``) the value came from, if known.
    field
        A JSON-pointer-like path to the value, e.g. ``links[1].normals[3]``.
    """

    def __init__(self, message: str, source: str | None = None, field: str | None = None):
        self.reason = message
        self.source = source
        self.field = field
        where = ""
        if source:
            where += f"{source}: "
        if field:
            where += f"{field}: "
        super().__init__(where + message)


class SolverError(IcrError, RuntimeError):
    """A convex solver did not return a usable answer; ``status`` is its status."""

    def __init__(self, message: str, status: str | None = None):
        self.status = status
        super().__init__(message if status is None else f"{message} (solver status: {status})")


class SearchFailed(IcrError, RuntimeError):
    """The force-closure grasp search stopped without finding an FC grasp."""


class NotForceClosure(IcrError, ValueError):
    """A grasp that must be force closure (to have regions) is not."""


class BelowThreshold(IcrError, ValueError):
    """A grasp proven force closure whose quality ``Q_0`` is below the asked absolute threshold ``min_quality``.

    ``quality`` and ``threshold`` are the two numbers (None when no single grasp is meant).
    """

    def __init__(self, message: str, quality: float | None = None, threshold: float | None = None):
        self.quality = quality
        self.threshold = threshold
        super().__init__(message)


class HullError(IcrError):
    """The incremental hull (:mod:`icr_opt.polytope`) met a numerically inconsistent configuration."""


class QhullFailed(SolverError):
    """Qhull gave no hull of a point set in any of the coordinates and options tried."""


class BackendNotFound(InputError, KeyError):
    """An unknown backend name, or a backend whose optional dependency is missing.

    An :class:`InputError` on field ``backend`` (``field``); its message is the reason alone.
    """

    def __init__(self, message: str, source: str | None = None, field: str | None = "backend"):
        self.reason = message
        self.source = source
        self.field = field
        Exception.__init__(self, message)

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


@contextmanager
def solver_context(what: str):
    """Name ``what`` (the grasp, say) in the message of a :class:`SolverError` raised inside.

    The error keeps its class and status; its message becomes ``"<what>: <message>"``.
    """
    try:
        yield
    except SolverError as exc:
        if exc.args and isinstance(exc.args[0], str) and not exc.args[0].startswith(what):
            exc.args = (f"{what}: {exc.args[0]}",) + exc.args[1:]
        raise
