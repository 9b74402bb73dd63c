"""icr_opt: independent contact regions on 2D articulated objects.

Layout (model → wrench → backends → icr, with I/O, CLI and plots at the edge):

* :mod:`icr_opt.model` – links, contours, joints, kinematics
* :mod:`icr_opt.wrench` – generalized and primitive wrenches
* :mod:`icr_opt.tolerance` – the one tolerance policy
* :mod:`icr_opt.backends` – ``hull`` (Qhull) and ``conic`` (LP/SOCP, Clarabel)
* :mod:`icr_opt.analysis` – certify a grasp (FC, Q, nearest facet)
* :mod:`icr_opt.batch` – certify many grasps at once (columnar results)
* :mod:`icr_opt.search` – find an FC grasp (paper Algorithm 1)
* :mod:`icr_opt.icr` – independent contact regions (paper Algorithm 2)
* :mod:`icr_opt.io` (schemas), :mod:`icr_opt.results_check`, :mod:`icr_opt.plotting`, :mod:`icr_opt.cli`
"""

from .analysis import GraspAnalysis, analyze_grasp
from .batch import BatchCertification, certify_many
from .errors import BackendNotFound, IcrError, InputError, NotForceClosure, SearchFailed, SolverError
from .grasp import Contact, Grasp
from .icr import IcrResult, Region, VerifyResult, compute_icrs, verify_icrs
from .io import builtin_examples, load_grasp, load_object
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
from .optimize import Solution, solve
from .plotting import draw_grasp, draw_object, draw_regions, figure_solution, save_figure
from .search import SearchResult, find_fc_grasp
from .tolerance import DEFAULT as DEFAULT_TOLERANCES
from .tolerance import Tolerances
from .wrench import WrenchBasis

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_TOLERANCES",
    "ArticulatedObject",
    "BackendNotFound",
    "BatchCertification",
    "Contact",
    "Grasp",
    "GraspAnalysis",
    "IcrError",
    "InputError",
    "Link",
    "SearchFailed",
    "NotForceClosure",
    "SolverError",
    "Tolerances",
    "WrenchBasis",
    "analyze_grasp",
    "builtin_examples",
    "certify_many",
    "link_from_ellipse",
    "link_from_points",
    "link_from_polygon",
    "load_grasp",
    "load_object",
    "serial_object",
    "tree_object",
    "LoopJoint",
    "SearchResult",
    "find_fc_grasp",
    "IcrResult",
    "Region",
    "VerifyResult",
    "compute_icrs",
    "verify_icrs",
    "Solution",
    "solve",
    "draw_grasp",
    "draw_object",
    "draw_regions",
    "figure_solution",
    "save_figure",
]
