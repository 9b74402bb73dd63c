"""Soft fingers in :func:`icr_opt.analysis.analyze_grasp`: the contact set of a grasp, and the exact sets' Q.

:func:`soft_or_point` builds the soft-finger contact set where some torsion
is positive; :func:`soft_quality` is the ``conic`` backend's ``l1`` Q over
the exact soft sets (the support loop of :func:`icr_opt.measures.cone_measure`,
to ``rel_gap``).  The other measures are the backends' ``measure`` methods.
"""

from __future__ import annotations

import numpy as np

from .backends.base import QualityResult
from .errors import InputError
from .measures import cone_measure
from .soft_finger import check_torsion, moment_maps, soft_contact_set, soft_force_closure
from .tolerance import DEFAULT, QUALITY_REL_GAP, Tolerances

__all__ = ["soft_quality", "soft_or_point"]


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
