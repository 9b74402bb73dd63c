"""Certify a given grasp: force closure, quality and the nearest facet.

``analyze_grasp`` is the one entry point; it resolves the grasp against the
object, builds the contact set in the chosen wrench basis and asks the
chosen backend.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .backends import get_backend
from .backends.base import Facets, ForceClosureResult, QualityResult
from .choices import DEFAULT_CONE_EDGES
from .contacts import grasp_contacts
from .errors import solver_context
from .grasp import Grasp
from .measures import check_measure
from .measures import require as require_measure
from .model import ArticulatedObject
from .tolerance import DEFAULT, QUALITY_REL_GAP, Tolerances, wrench_scale
from .wrench import PAPER_BASIS, ContactSet, WrenchBasis, with_torque_length

__all__ = ["GraspAnalysis", "analyze_grasp", "as_grasp"]


def as_grasp(grasp) -> Grasp:
    """Accept a :class:`Grasp` or a list of ``(link, index)`` pairs."""
    return grasp if isinstance(grasp, Grasp) else Grasp(grasp)


@dataclass(frozen=True, eq=False)
class GraspAnalysis:
    """What a backend says about one grasp.

    Attributes
    ----------
    grasp : Grasp
        Resolved (every contact has an index).
    force_closure : bool
    quality : float
        Q, 0 when not force closure.
    fc : ForceClosureResult
        Margin, rank and certificate.
    q : QualityResult
        Q with bounds and the attaining hyperplane.
    nearest_facet_contacts : list of int
        Contacts (positions in the grasp) with a primitive wrench on the
        nearest facet hyperplane.
    contact_set : ContactSet
    facets : Facets or None
        All facets (backends with ``cheap_facets`` only, e.g. ``hull``).
    basis : WrenchBasis
    backend : str
    cone_edges : int or None
        3D objects: the pyramid's edges (the contact set's); None on a contour.
    exact_cones : bool
        Decided on exact circular cones (3D, a backend with ``exact_circular``: ``conic``), not on the
        pyramid of ``cone_edges`` edges; for ``conic`` the FC certificate is then the contact forces
        ``[f_n, f₁, f₂]`` (soft fingers: ``[f_n, f₁, f₂, τ_n]``).
    measure : str
        The quality measure ``quality`` holds (:data:`icr_opt.measures.MEASURES`; ``l1``: Q, ``q``'s).
    measure_result : MeasureResult or None
        Its bounds and method (:class:`icr_opt.measures.MeasureResult`); None for ``l1``.

    ``margin`` is ``fc.margin``, the dimensionless force-closure margin.
    """

    grasp: Grasp
    force_closure: bool
    quality: float
    fc: ForceClosureResult
    q: QualityResult
    nearest_facet_contacts: list
    contact_set: ContactSet
    facets: Facets | None
    basis: WrenchBasis = field(default=PAPER_BASIS)
    backend: str = "hull"
    cone_edges: int | None = None
    exact_cones: bool = False
    measure: str = "l1"
    measure_result: object = None

    @property
    def margin(self) -> float:
        """The dimensionless force-closure margin, ``fc.margin`` (:class:`~icr_opt.backends.base.ForceClosureResult`)."""
        return self.fc.margin

    def __repr__(self) -> str:
        return (f"GraspAnalysis({self.grasp!r}, force_closure={self.force_closure}, Q={self.quality:.6g},"
                f" backend={self.backend!r})")

    def to_dict(self, obj: ArticulatedObject | None = None) -> dict:
        """JSON form: at least ``force_closure`` and ``quality`` (:func:`icr_opt.io.analysis_to_dict`)."""
        from .io import analysis_to_dict

        return analysis_to_dict(self, obj)

    def to_json(self, obj: ArticulatedObject | None = None) -> str:
        """:meth:`to_dict` as JSON text."""
        from .io import dumps

        return dumps(self.to_dict(obj))


def analyze_grasp(obj: ArticulatedObject, grasp, *, backend="hull", basis: WrenchBasis = PAPER_BASIS,
                  mu: float | None = None, tol: Tolerances = DEFAULT, cone_edges: int = DEFAULT_CONE_EDGES,
                  rel_gap: float = QUALITY_REL_GAP, torque_length: float | None = None, measure: str = "l1",
                  task=None, torsion=None) -> GraspAnalysis:
    """Force closure and quality of ``grasp`` on ``obj`` (2D or 3D).

    Parameters
    ----------
    obj : ArticulatedObject or Object3D
    grasp : Grasp or list of (link, index)
    backend : backend name (``"hull"``: Qhull, ``"conic"``: LP/SOCP with Clarabel) or a
        :class:`~icr_opt.backends.base.Backend` object
    basis : wrench coordinates (default ``auto``: the paper's absolute-angle basis where defined; a 3D
        object has the relative one only)
    mu : friction coefficient overriding the object's
    tol : tolerance policy
    cone_edges : edges of the friction pyramid of a 3D object's contacts (a backend without
        ``exact_circular``, e.g. ``hull``, decides the pyramid; ``conic`` the exact circular cones)
    rel_gap : relative gap of the exact circular cones' quality bounds (3D, ``conic``; not reached:
        SolverError naming the grasp)
    torque_length : divides the rotational wrench coordinates; None: the basis's own
    measure : ``"l1"`` (Q, the default), ``"linf"``, ``"volume"`` or ``"task"``
        (:mod:`icr_opt.measures`): what ``quality`` holds; FC and ``q`` (the l1 Q) are computed either way
    task : vertices ``(n, d)`` of the task wrench set (``measure="task"``)
    torsion : soft-finger torsion γ (a length; 3D objects only), a number or one per contact
        (:mod:`icr_opt.soft_finger`); None or 0: point contacts

    Every option is keyword-only.

    Returns
    -------
    GraspAnalysis
        FC verdict with its certificate, Q with the attaining hyperplane, and
        the contacts on the nearest facet.
    """
    basis = with_torque_length(basis, torque_length)
    measure = check_measure(measure)
    g = as_grasp(grasp).resolve(obj)
    if torsion is None and any(c.torsion is not None for c in g.contacts):  # a grasp file's soft fingers (the
        torsion = [c.torsion for c in g.contacts]                          # others: the object's, soft_or_point)
    be = get_backend(backend)
    if measure != "l1":
        require_measure(be, measure)
    # soft fingers (3D) when some torsion, given or the object's, is positive
    cs, basis = grasp_contacts(obj, g.pairs(), basis=basis, mu=mu, cone_edges=cone_edges, torsion=torsion)
    exact = bool(be.exact_circular and cs.tangent_dim == 2)  # a surface's circular cones, not the pyramid
    soft = hasattr(cs, "torsion")
    with solver_context(f"grasp {g.pairs()} ({be.name} backend)"):  # a solver failure names the grasp
        F = be.facets(cs, tol) if be.cheap_facets else None  # an expensive enumeration is not worth it here
        fc = be.force_closure(cs, tol, F)  # exact soft-finger sets too, with exact_circular (icr_opt.soft_finger)
        q = be.quality(cs, tol, F, fc=fc, rel_gap=rel_gap) if exact else be.quality(cs, tol, F, fc=fc)  # FC once
        m = None if measure == "l1" else be.measure(cs, measure, tol, fc=fc, task=task, F=F, rel_gap=rel_gap)
    on_facet: list = []
    if q.normal is not None and cs.k:
        scale = wrench_scale(cs.points)
        if exact:  # the caps' exact supports reach the plane within the bounds' gap
            sup = cs.cap_support(q.normal[None, :])[0]  # (k,)
            if soft:
                sup = sup + cs.torsion * np.abs(cs.Gm @ q.normal)
            near = sup >= q.offset - max(rel_gap * abs(q.offset), tol.incidence * scale)
        else:
            gap = np.abs(cs.primitives @ q.normal - q.offset)  # (k, E)
            near = np.any(gap <= tol.incidence * scale, axis=1)
        on_facet = np.flatnonzero(near).tolist()
    edges = cs.cone_edges if cs.tangent_dim == 2 else None  # a contour's set carries the default, unused
    quality = float(q.quality) if m is None else float(m.quality)
    return GraspAnalysis(g, bool(fc.force_closure), quality, fc, q, on_facet, cs, F, basis, be.name,
                         None if edges is None else int(edges), exact, measure, m)


def pyramid_certificate(cs: ContactSet, tol: Tolerances = DEFAULT) -> tuple:
    """(facets, ForceClosureResult, QualityResult) of the contact set's primitive wrenches by Qhull.

    The friction pyramid's answer, whatever backend the caller chose: the 3D
    search zones and the pyramid guarantee of the regions (rules
    ``primitive`` and ``paper``) are stated on it.  Through the ``hull``
    backend of the registry, so a Qhull failure is retried there or raises
    :class:`~icr_opt.errors.SolverError`.
    """
    be = get_backend("hull")
    F = be.facets(cs, tol)
    fc = be.force_closure(cs, tol, F)
    return F, fc, be.quality(cs, tol, F, fc=fc)
