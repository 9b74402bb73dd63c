"""The one tolerance policy shared by every backend.

All decisions that compare a computed number with zero go through the values
here, so that the ``hull`` and ``conic`` backends agree by construction.

Scale
    Wrench-space tolerances are *relative*: they are multiplied by
    :func:`wrench_scale`, the largest Euclidean norm among the primitive
    wrenches of the grasp (so a grasp in millimetres and one in metres are
    judged alike).

Rank
    The primitive wrenches span ``R^d`` when the smallest of the ``d``
    singular values of the ``(2k, d)`` matrix, columns normalized as below,
    exceeds ``rank_rtol`` times the largest.  Rank-deficient grasps are never force closure and have ``Q = 0``.

Force closure margin
    Each backend reports a dimensionless margin:

    * ``hull``: the signed distance from the origin to the nearest facet
      hyperplane after each coordinate is divided by its largest absolute
      value over the primitives (an invertible diagonal map: it changes
      neither FC nor facet incidences, and makes the verdict independent of
      the object's size and of ``torque_length``), divided by the scale of
      the normalized points;
    * ``conic``: the optimal ``t`` of the LP ``max t  s.t.  Σ λ_i w_i = 0,
      Σ λ_i = 1, λ_i ≥ t`` (docs/concepts.md §4).

    A grasp is force closure when it has full rank and its margin exceeds
    ``margin``.  Grasps whose margin lies in ``[-margin_band, margin_band]``
    are *undecided*: the two backends may legitimately differ there.

Zones
    A wrench ``w`` is in a search zone when ``a_k · w ≥ q - zone · scale`` for
    every facet normal ``a_k`` of the zone.  A facet is incident to a wrench
    when the wrench lies within ``incidence · scale`` of its hyperplane.

    The cone rule decided by LPs adds the solver's accuracy to that slack
    (:func:`zone_slack` with ``solver=True``).

Backend agreement
    Two backends agree on a grasp (``icr-opt certify --backend both``,
    :func:`icr_opt.batch.compare_certifications`) when their FC verdicts are
    equal or either margin is within ``±margin_band``, and their ``Q`` differ
    by at most ``BACKEND_Q_RTOL`` times the grasp's :func:`wrench_scale`.

Reachability
    A boundary sample of one link is unreachable when it lies inside another
    link's closed contour and farther than ``REACH_RTOL`` times the object's
    bounding-box diagonal from that contour (docs/concepts.md §8).

Solver
    Clarabel's gap and feasibility tolerances (``solver``); the conic
    backend's answers are trusted to ``SOLVER_SLACK · solver`` (relative).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Tolerances", "DEFAULT", "SOLVER_SLACK", "BACKEND_Q_RTOL", "REACH_RTOL", "column_scales", "wrench_scale",
           "zone_slack"]

#: Answers computed by Clarabel are trusted to ``SOLVER_SLACK * tol.solver`` (relative to the scale).
SOLVER_SLACK = 100.0

#: Two backends' ``Q`` agree when they differ by at most this times the grasp's wrench scale.
BACKEND_Q_RTOL = 1e-6

#: A sample inside another link counts as unreachable only when it is farther than
#: ``REACH_RTOL`` times the object's bounding-box diagonal from that link's contour.
REACH_RTOL = 1e-6


@dataclass(frozen=True)
class Tolerances:
    """Numerical tolerances (all relative to :func:`wrench_scale` where they are lengths)."""

    rank_rtol: float = 1e-9
    margin: float = 1e-7
    margin_band: float = 1e-6
    zone: float = 1e-9
    incidence: float = 1e-7
    solver: float = 1e-10

    def __post_init__(self) -> None:
        for name in ("rank_rtol", "margin", "margin_band", "zone", "incidence", "solver"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (np.isfinite(value) and value >= 0):
                from .errors import InputError

                raise InputError(f"tolerance {name} must be a finite non-negative number, got {value!r}", field=name)


DEFAULT = Tolerances()


def wrench_scale(points: np.ndarray) -> float:
    """Largest row norm of ``points`` (shape ``(N, d)``); 1.0 for an empty array.

    Never returns 0, so it can always divide.
    """
    points = np.asarray(points, dtype=float)
    if points.size == 0:
        return 1.0
    s = float(np.max(np.linalg.norm(points.reshape(-1, points.shape[-1]), axis=1)))
    return s if s > 0 and np.isfinite(s) else 1.0


def zone_slack(scale: float, tol: Tolerances = DEFAULT, solver: bool = False) -> float:
    """Absolute slack of zone tests: ``w`` is in a zone when ``a · w ≥ q - zone_slack``.

    ``tol.zone · scale`` for exact (numpy) tests; with ``solver=True`` also
    ``SOLVER_SLACK · tol.solver · scale`` for margins computed by Clarabel.
    """
    return float((tol.zone + (SOLVER_SLACK * tol.solver if solver else 0.0)) * scale)


def column_scales(points: np.ndarray) -> np.ndarray:
    """Largest absolute value of each coordinate over ``points`` ``(N, d)``; 1 where a column is 0.

    Dividing the coordinates by these is an invertible diagonal map: it
    changes neither force closure nor which points lie on which facet, and it
    makes rank and margin decisions independent of the units of each
    coordinate (object size, ``torque_length``).  Both backends take their
    rank and force-closure decisions in these normalized coordinates; the
    hull backend also runs Qhull and its incidence test there.
    """
    points = np.asarray(points, dtype=float)
    s = np.max(np.abs(points), axis=0) if points.shape[0] else np.ones(points.shape[-1])
    return np.where(s > 0, s, 1.0)
