"""The 3D side of the quality measures and soft fingers: what :func:`icr_opt.three_d.analysis.analyze_grasp_3d` calls.

The ``hull`` backend (pyramids, or soft-finger primitives) computes every
measure from its primitives as in 2D (:func:`icr_opt.measures.polyhedral_measure`);
the ``conic`` backend (exact cones) has ``linf`` by the support loop and
``task`` by an SOCP (:func:`icr_opt.measures.cone_measure`), and for soft
fingers its force closure (:func:`icr_opt.soft_finger.soft_force_closure`)
and ``l1`` Q (the support loop over the exact soft sets, to ``rel_gap``).
"""

from __future__ import annotations

import numpy as np

from .backends.base import QualityResult
from .measures import MeasureResult, check_measure, cone_measure, polyhedral_measure
from .soft_finger import check_torsion, moment_maps, soft_contact_set, soft_force_closure
from .tolerance import DEFAULT, QUALITY_REL_GAP, Tolerances

__all__ = ["soft_or_point", "three_d_measure"]


def soft_or_point(obj, grasp, cs, torsion, measure: str, torque_length: float):
    """``(contact set, measure)``: ``cs`` turned into soft fingers when some γ of ``torsion`` is positive (None: 0)."""
    measure = check_measure(measure)
    gam = check_torsion(0.0 if torsion is None else torsion, cs.k)
    if not np.any(gam > 0):
        return cs, measure
    return soft_contact_set(cs, moment_maps(obj, grasp.pairs(), torque_length), gam), measure


def three_d_measure(cs, measure: str, tol: Tolerances = DEFAULT, *, rel_gap: float = QUALITY_REL_GAP, fc=None,
                    task=None, F=None, exact: bool = True):
    """``measure`` of a 3D contact set; ``measure="soft"``: ``(fc, q)`` of exact soft fingers (l1)."""
    soft = hasattr(cs, "torsion")
    Gm, gamma = (cs.Gm, cs.torsion) if soft else (None, None)
    if measure == "soft":
        fc = soft_force_closure(cs, tol)
        if not fc.force_closure:
            u = fc.direction
            return fc, QualityResult(0.0, 0.0, 0.0, u, 0.0, False, "conic", 0, dict(fc.timings))
        m = cone_measure(cs.G, cs.mu, cs.points, "l1", force_closure=True, tol=tol, Gm=Gm, gamma=gamma,
                         rel_gap=rel_gap)
        return fc, QualityResult(m.quality, m.lower, m.upper, m.normal, m.upper, True, "conic", m.iterations,
                                 dict(m.timings))
    fcb = bool(fc.force_closure)
    if not exact:
        return polyhedral_measure(cs.primitives, measure, method="facets", force_closure=fcb, tol=tol, task=task,
                                  F=F)
    res: MeasureResult = cone_measure(cs.G, cs.mu, cs.points, measure, force_closure=fcb, tol=tol, task=task,
                                      Gm=Gm, gamma=gamma, rel_gap=rel_gap)
    return res
