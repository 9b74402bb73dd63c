"""Backend registry.

A backend is an object satisfying :class:`~icr_opt.backends.base.Backend`:
``name``, capability flags, ``facets(cs, tol)``, ``force_closure(cs, tol,
F=None)``, ``quality(cs, tol, F=None, fc=None)`` and ``cone_zone_hits(...)``
(see :mod:`.base` for the result types).  :func:`get_backend` returns it;
analysis, the grasp search and the ICR growth dispatch through it and never
branch on a backend's name.  Modules are imported on first use, so a missing
optional dependency (cvxpy for ``conic``) is a
:class:`~icr_opt.errors.BackendNotFound` with an install hint, not an
``ImportError`` deep inside a call.

A new backend is one module defining a :class:`~icr_opt.backends.base.Backend`
object plus one registry line: an entry of :data:`BACKENDS` (name -> its
module, loaded on first use), or :func:`register_backend` of the object
itself (e.g. a plugin or a test backend; :func:`unregister_backend` undoes it).
Every caller (analysis, ``certify_many``, the ICRs, the jobs and the CLI's
``--backend``) then accepts its name.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from ..errors import BackendNotFound
from .base import Backend

__all__ = ["available_backends", "backend_names", "get_backend", "register_backend", "unregister_backend", "BACKENDS",
           "Backend"]

#: name -> (module defining ``BACKEND``, pip requirement that provides its dependencies)
BACKENDS: dict[str, tuple[str, str]] = {
    "hull": ("icr_opt.backends.hull", "scipy"),
    "conic": ("icr_opt.backends.conic", "cvxpy clarabel"),
}

_BUILTIN = frozenset(BACKENDS)
_loaded: dict[str, Backend] = {}


def backend_names() -> tuple:
    """Every registered backend name (whether or not its dependencies are installed)."""
    return tuple(BACKENDS)


def get_backend(name) -> Backend:
    """The backend called ``name`` (``"hull"`` or ``"conic"``); a backend object is returned as it is."""
    if not isinstance(name, str):
        for be in _loaded.values():  # a registered backend object: no Protocol check (slow) needed
            if name is be:
                return be
        if isinstance(name, ModuleType) and hasattr(name, "BACKEND"):
            return name.BACKEND
        if isinstance(name, Backend):
            return name
        raise BackendNotFound(f"a backend is a name ({', '.join(BACKENDS)}) or a Backend object, got {name!r}")
    if name in _loaded:
        return _loaded[name]
    if name not in BACKENDS:
        raise BackendNotFound(f"unknown backend {name!r}; choose one of: {', '.join(BACKENDS)}")
    module, requirement = BACKENDS[name]
    try:
        mod = importlib.import_module(module)
    except ImportError as exc:
        raise BackendNotFound(
            f"backend {name!r} needs {requirement} ({exc}); install with: pip install {requirement}"
        ) from exc
    be = mod.BACKEND
    _loaded[name] = be
    return be


def register_backend(backend: Backend) -> Backend:
    """Register the backend object ``backend`` under its ``name``; returns it.

    Afterwards :func:`get_backend` returns it for that name and
    :func:`backend_names` lists it (so the CLI's ``--backend`` and the jobs
    accept it).  A name already registered is refused
    (:class:`~icr_opt.errors.BackendNotFound`, an InputError on field
    ``backend``) unless it is this very object.
    """
    if not isinstance(backend, Backend):
        raise BackendNotFound(f"register_backend needs a Backend object (icr_opt.backends.base.Backend), got {backend!r}")
    name = backend.name
    if not isinstance(name, str) or not name or name == "both":
        raise BackendNotFound(f"a backend's name is a non-empty string other than 'both', got {name!r}")
    if name in BACKENDS and _loaded.get(name) is not backend:
        raise BackendNotFound(f"a backend called {name!r} is already registered")
    BACKENDS[name] = (type(backend).__module__, getattr(backend, "requirement", ""))
    _loaded[name] = backend
    return backend


def unregister_backend(name: str) -> None:
    """Remove the backend ``name`` registered by :func:`register_backend` (a built-in one is kept)."""
    if name in _BUILTIN:
        raise BackendNotFound(f"the built-in backend {name!r} cannot be unregistered")
    BACKENDS.pop(name, None)
    _loaded.pop(name, None)


def available_backends() -> list[str]:
    """Names of the backends whose dependencies import."""
    names = []
    for name in BACKENDS:
        try:
            get_backend(name)
        except BackendNotFound:
            continue
        names.append(name)
    return names
