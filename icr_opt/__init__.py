"""icr_opt: force-closure grasps and independent contact regions on 2D and 3D articulated objects.

One API for both: :func:`analyze_grasp` (certify a grasp), :func:`certify_many`
(many grasps at once), :func:`find_fc_grasp` (search an FC grasp),
:func:`compute_icrs` / :func:`verify_icrs` (independent contact regions) and
:func:`solve` (all of it) take ``(obj, grasp)`` — or ``(obj, contacts_per_link)``
for the searches, ``(obj, result)`` for verification — positionally and every
option by keyword, with the same names for an :class:`ArticulatedObject` (2D
contours) and an :class:`Object3D` (meshes, :mod:`icr_opt.object3d`).  Two
backends answer: ``"hull"`` (Qhull) and ``"conic"`` (LP/SOCP, Clarabel), by
name or as a :class:`~icr_opt.backends.base.Backend` object.  Every error
raised on purpose is an :class:`IcrError`.

Layout (model → wrench → backends → icr, with I/O, CLI and plots at the edge):

* :mod:`icr_opt.model` – links, contours, joints, kinematics; :mod:`icr_opt.mesh`, :mod:`icr_opt.object3d` – mesh
  links and 3D objects
* :mod:`icr_opt.wrench` – the wrench core of both (contact sets, cones, per-link tables) and the contours' Jacobian;
  :mod:`icr_opt.wrench3d` – the surfaces'; :mod:`icr_opt.contacts` – the contact set of a grasp on either
* :mod:`icr_opt.tolerance` – the one tolerance policy
* :mod:`icr_opt.backends` – ``hull`` (Qhull) and ``conic`` (LP/SOCP, Clarabel; exact circular cones on surfaces)
* :mod:`icr_opt.analysis` – certify a grasp (FC, Q, nearest facet)
* :mod:`icr_opt.batch` – certify many grasps at once (columnar results)
* :mod:`icr_opt.search` – find an FC grasp (paper Algorithm 1)
* :mod:`icr_opt.icr` – independent contact regions (paper Algorithm 2)
* :mod:`icr_opt.io` (schemas), :mod:`icr_opt.results_check`, :mod:`icr_opt.plotting`, :mod:`icr_opt.cli`
"""

from typing import TYPE_CHECKING

from .errors import (
    BackendNotFound,
    BelowThreshold,
    HullError,
    IcrError,
    InputError,
    NotForceClosure,
    QhullFailed,
    SearchFailed,
    SolverError,
)

#: Where each public name lives: imported on first use (module ``__getattr__``), so that ``import icr_opt``
#: and ``icr-opt --help`` load no solver, no scipy and no matplotlib; ``from icr_opt import X`` and
#: ``icr_opt.X`` work as if every name were imported here.
_LAZY = {
    "analysis": ("GraspAnalysis", "analyze_grasp"),
    "backends": ("Backend", "available_backends", "get_backend"),
    "batch": ("BatchCertification", "certify_many"),
    "grasp": ("Contact", "Grasp"),
    "icr": ("IcrResult", "Region", "VerifyResult", "compute_icrs", "verify_icrs"),
    "icr_mesh": ("IcrResult3D",),
    "io": ("builtin_examples", "load_grasp", "load_object"),
    "mesh": ("MeshLink", "mesh_from_file", "mesh_from_primitive", "mesh_link"),
    "model": ("ArticulatedObject", "Link", "LoopJoint", "link_from_ellipse", "link_from_points",
              "link_from_polygon", "serial_object", "tree_object"),
    "object3d": ("Joint3D", "Object3D"),
    "optimize": ("Solution", "solve"),
    "plotting": ("draw_grasp", "draw_object", "draw_regions", "figure_solution", "save_figure"),
    "search": ("SearchResult", "find_fc_grasp"),
    "tolerance": ("Tolerances",),
    "wrench": ("WrenchBasis",),
}
_HOME = {name: module for module, names in _LAZY.items() for name in names}
_RENAMED = {"DEFAULT_TOLERANCES": ("tolerance", "DEFAULT")}

if TYPE_CHECKING:  # what type checkers and IDEs see: the eager imports the names stand for
    from .analysis import GraspAnalysis, analyze_grasp
    from .backends import Backend, available_backends, get_backend
    from .batch import BatchCertification, certify_many
    from .grasp import Contact, Grasp
    from .icr import IcrResult, Region, VerifyResult, compute_icrs, verify_icrs
    from .icr_mesh import IcrResult3D
    from .io import builtin_examples, load_grasp, load_object
    from .mesh import MeshLink, mesh_from_file, mesh_from_primitive, mesh_link
    from .model import (
        ArticulatedObject,
        Link,
        LoopJoint,
        link_from_ellipse,
        link_from_points,
        link_from_polygon,
        serial_object,
        tree_object,
    )
    from .object3d import Joint3D, Object3D
    from .optimize import Solution, solve
    from .plotting import draw_grasp, draw_object, draw_regions, figure_solution, save_figure
    from .search import SearchResult, find_fc_grasp
    from .tolerance import DEFAULT as DEFAULT_TOLERANCES
    from .tolerance import Tolerances
    from .wrench import WrenchBasis


def __getattr__(name: str):
    """A public name of the package, imported from its module on first use (then cached here).

    A submodule (``icr_opt.io``, ``icr_opt.model``, ...) is imported on first access too, so that
    ``import icr_opt; icr_opt.io.load_object(...)`` works as when the package imported them all.
    """
    import importlib
    import importlib.util

    if name in _HOME:
        module, attr = _HOME[name], name
    elif name in _RENAMED:
        module, attr = _RENAMED[name]
    elif not name.startswith("__") and importlib.util.find_spec(f"{__name__}.{name}") is not None:
        return importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), attr)
    globals()[name] = value
    return value


def __dir__() -> list:
    return sorted(set(globals()) | set(__all__))


__version__ = "0.1.0"

__all__ = [
    # objects
    "ArticulatedObject",
    "Link",
    "LoopJoint",
    "link_from_ellipse",
    "link_from_points",
    "link_from_polygon",
    "serial_object",
    "tree_object",
    "Object3D",
    "Joint3D",
    "MeshLink",
    "mesh_link",
    "mesh_from_file",
    "mesh_from_primitive",
    # grasps and wrench coordinates
    "Contact",
    "Grasp",
    "WrenchBasis",
    # entry points and their results
    "analyze_grasp",
    "GraspAnalysis",
    "certify_many",
    "BatchCertification",
    "find_fc_grasp",
    "SearchResult",
    "compute_icrs",
    "IcrResult",
    "IcrResult3D",
    "Region",
    "verify_icrs",
    "VerifyResult",
    "solve",
    "Solution",
    # backends and tolerances
    "Backend",
    "available_backends",
    "get_backend",
    "DEFAULT_TOLERANCES",
    "Tolerances",
    # errors
    "IcrError",
    "InputError",
    "BackendNotFound",
    "SolverError",
    "QhullFailed",
    "HullError",
    "SearchFailed",
    "BelowThreshold",
    "NotForceClosure",
    # input, output and figures
    "builtin_examples",
    "load_grasp",
    "load_object",
    "draw_grasp",
    "draw_object",
    "draw_regions",
    "figure_solution",
    "save_figure",
]
