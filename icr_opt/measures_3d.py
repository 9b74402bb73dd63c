"""What :func:`icr_opt.analysis.analyze_grasp` calls for the measures other than ``l1`` and for soft fingers.

A backend without exact cones (``hull``: 2D edges, 3D pyramids or
soft-finger primitives) computes every measure from the primitives
(:func:`icr_opt.measures.polyhedral_measure`, ``method="facets"`` with
``cheap_facets``, else ``"lp"``); the exact 3D cones (``conic``) have
``linf`` by the support loop and ``task`` by an SOCP
(:func:`icr_opt.measures.cone_measure`), and for soft fingers their force
closure (:func:`icr_opt.soft_finger.soft_force_closure`) and ``l1`` Q (the
support loop over the exact soft sets, to ``rel_gap``).
"""

from __future__ import annotations

import numpy as np

from .backends.base import QualityResult
from .errors import InputError
from .measures import MeasureResult, cone_measure, polyhedral_measure
from .soft_finger import check_torsion, moment_maps, soft_contact_set, soft_force_closure
from .tolerance import DEFAULT, QUALITY_REL_GAP, Tolerances

__all__ = ["measure_of", "soft_quality", "soft_or_point"]


def soft_or_point(obj, pairs, cs, torsion, basis):
    """``cs`` as soft fingers when some γ of ``torsion`` (a number or one per contact) is positive; else ``cs``.

    ``torsion`` None, or a None entry of a per-contact list (a grasp file's contact without its own): the
    object's own (its links' ``torsion``, :class:`~icr_opt.object3d.Object3D`), else 0.
    InputError on field ``torsion`` for a positive γ on a 2D object.
    """
    per_link = getattr(obj, "torsion", None)
    if torsion is None:
        if per_link is None:
            return cs
        torsion = [None] * len(pairs)
    if isinstance(torsion, (list, tuple)) and any(t is None for t in torsion):
        torsion = [(per_link[link] if per_link else 0.0) if t is None else t for t, (link, _) in zip(torsion, pairs)]
    gam = check_torsion(torsion, cs.k)
    if not np.any(gam > 0):
        return cs
    if getattr(obj, "space_dim", 2) != 3:
        raise InputError("torsion (soft fingers) is defined for 3D objects only", field="torsion")
    return soft_contact_set(cs, moment_maps(obj, pairs, basis.torque_length), gam)


def soft_quality(cs, tol: Tolerances = DEFAULT, rel_gap: float = QUALITY_REL_GAP, fc=None) -> QualityResult:
    """The ``l1`` Q of exact soft fingers (the support loop over the exact sets, to ``rel_gap``); ``fc`` their
    force closure when already decided (:func:`~icr_opt.soft_finger.soft_force_closure`)."""
    fc = soft_force_closure(cs, tol) if fc is None else fc
    if not fc.force_closure:
        return QualityResult(0.0, 0.0, 0.0, fc.direction, 0.0, False, "conic", 0, dict(fc.timings))
    m = cone_measure(cs.G, cs.mu, cs.points, "l1", force_closure=True, tol=tol, Gm=cs.Gm, gamma=cs.torsion,
                     rel_gap=rel_gap)
    return QualityResult(m.quality, m.lower, m.upper, m.normal, m.upper, True, "conic", m.iterations,
                         dict(m.timings))


def measure_of(cs, measure: str, tol: Tolerances = DEFAULT, *, exact: bool, facets: bool, fc, task=None, F=None,
               rel_gap: float = QUALITY_REL_GAP) -> MeasureResult:
    """``measure`` (not ``l1``) of a contact set: from its primitives, or over its exact cones (``exact``)."""
    if not exact:
        return polyhedral_measure(cs.primitives, measure, method="facets" if facets else "lp",
                                  force_closure=bool(fc.force_closure), tol=tol, task=task, F=F)
    soft = hasattr(cs, "torsion")
    return cone_measure(cs.G, cs.mu, cs.points, measure, force_closure=bool(fc.force_closure), tol=tol, task=task,
                        Gm=cs.Gm if soft else None, gamma=cs.torsion if soft else None, rel_gap=rel_gap)
