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
"""

from __future__ import annotations

import importlib
import inspect
from types import ModuleType

from ..errors import BackendNotFound
from .base import Backend

__all__ = ["available_backends", "backend_names", "get_backend", "BACKENDS", "Backend"]

#: name -> (module defining ``BACKEND``, pip requirement that provides its dependencies)
BACKENDS: dict[str, tuple[str, str]] = {
    "hull": ("icr_opt.backends.hull", "scipy"),
    "conic": ("icr_opt.backends.conic", "cvxpy clarabel"),
}

_loaded: dict[str, Backend] = {}


class _ModuleBackend:
    """A :class:`Backend` over a backend module's functions (for a module without ``BACKEND``).

    Other attributes are read from the module, so callers of the module-style
    interface (``get_backend("conic").cone_zone_margins``) keep working.
    """

    numerical_solver = True

    def __init__(self, module: ModuleType, name: str, requirement: str):
        self._module = module
        self.name = name
        self.requirement = requirement
        self.certificates = True
        self.exact_circular = True
        self.cheap_facets = False
        self._quality_takes_fc = "fc" in inspect.signature(module.quality).parameters

    def facets(self, cs, tol=None):
        return self._module.facets(cs) if tol is None else self._module.facets(cs, tol)

    def force_closure(self, cs, tol=None, F=None):
        args = (cs,) if tol is None else (cs, tol)
        return self._module.force_closure(*args, F=F)

    def is_force_closure(self, cs, tol=None, F=None) -> bool:
        return bool(self.force_closure(cs, tol, F).force_closure)

    def quality(self, cs, tol=None, F=None, fc=None):
        args = (cs,) if tol is None else (cs, tol)
        if self._quality_takes_fc:
            return self._module.quality(*args, F=F, fc=fc)
        return self._module.quality(*args, F=F)  # a quality() that decides FC itself

    def cone_zone_hits(self, G, mu, zones, threshold, scale, tol=None, primitives=None):
        from ..tolerance import DEFAULT, zone_slack

        tol = DEFAULT if tol is None else tol
        margins = self._module.cone_zone_margins(G, mu, zones, threshold, tol=tol)
        return margins >= -zone_slack(scale, tol, solver=True)

    def __getattr__(self, attr):
        return getattr(self._module, attr)

    def __repr__(self) -> str:
        return f"<backend {self.name!r}>"


def backend_names() -> tuple:
    """Every registered backend name (whether or not its dependencies are installed)."""
    return tuple(BACKENDS)


def get_backend(name) -> Backend:
    """The backend called ``name`` (``"hull"`` or ``"conic"``); a backend object is returned as it is."""
    if not isinstance(name, str):
        if isinstance(name, ModuleType):
            if hasattr(name, "BACKEND"):
                return name.BACKEND
            if getattr(name, "NAME", None) in BACKENDS:
                return get_backend(name.NAME)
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
    be = getattr(mod, "BACKEND", None)
    if be is None:
        be = _ModuleBackend(mod, name, requirement)
    _loaded[name] = be
    return be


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
