"""The contact set of a grasp on any object: the object's kind chooses its wrench map.

One call for the algorithms that work in both dimensions (certify, search,
regions, verify), and the one table by an object's ``space_dim``: a
contour object (2) gives a :class:`~icr_opt.wrench.ContactSet` with two
primitive wrenches per contact in its resolved basis; a mesh object (3) the
same class with its pyramid of ``cone_edges`` edges in the relative
(Jacobian) basis (:mod:`icr_opt.wrench3d`, imported on first use: a 2D run
loads none).
"""

from __future__ import annotations

from .choices import DEFAULT_CONE_EDGES
from .kinematics import WrenchBasis, as_basis
from .wrench import ContactSet, contact_set

__all__ = ["grasp_contacts"]


def _contour_contacts(obj, pairs, basis, mu, cone_edges) -> tuple:
    """(ContactSet, resolved basis) on a 2D object; ``cone_edges`` has no meaning there (two edges per cone)."""
    basis = as_basis(basis, obj)
    return contact_set(obj, pairs, basis, mu), basis


def _surface_contacts(obj, pairs, basis, mu, cone_edges) -> tuple:
    """(ContactSet, the basis used) on a 3D object: its one basis is the Jacobian's (``auto`` or ``relative``)."""
    from .wrench3d import basis_3d, check_cone_edges, contact_set_3d

    basis = WrenchBasis("relative", basis_3d(basis))
    return contact_set_3d(obj, pairs, mu, basis.torque_length, check_cone_edges(cone_edges)), basis


#: The wrench map of each kind of object, by its ``space_dim``.
_BY_KIND = {2: _contour_contacts, 3: _surface_contacts}


def grasp_contacts(obj, pairs, *, basis: WrenchBasis | str = "auto", mu: float | None = None,
                   cone_edges: int = DEFAULT_CONE_EDGES, torsion=None) -> tuple[ContactSet, WrenchBasis]:
    """(contact set, basis used) of ``pairs`` ``(link, index)`` on ``obj``, in grasp order.

    ``mu`` overrides the object's friction; ``cone_edges`` is the pyramid of a
    3D object's contacts (checked there, ignored on a contour); ``torsion``
    (a number or one per contact) makes them soft fingers, and without it an
    object's own ``torsion`` (its links' γ) does
    (:func:`icr_opt.measures_3d.soft_or_point`; soft fingers are 3D only).
    """
    cs, basis = _BY_KIND[getattr(obj, "space_dim", 2)](obj, pairs, basis, mu, cone_edges)
    if torsion is not None or getattr(obj, "torsion", None) is not None:
        from .measures_3d import soft_or_point

        cs = soft_or_point(obj, [tuple(p) for p in pairs], cs, torsion, basis)
    return cs, basis
