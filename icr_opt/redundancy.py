"""Redundant contacts: which contacts of a grasp may be removed with quality still at least ``q``.

:func:`redundant_contacts_plain` tests every grasp with one contact removed;
:func:`redundant_contacts` gets the same answer with less work, refuting most
contacts from the whole grasp's hull first (:func:`redundancy_refuted`).
Contours and surfaces alike: a contact owns ``E`` consecutive rows of the
grasp's primitive wrenches (2 on a contour, a friction pyramid's edges on a
surface, twice as many for soft fingers).
"""

from __future__ import annotations

import numpy as np

from .backends import get_backend
from .backends.base import Facets
from .contacts import grasp_contacts
from .grasp import Grasp
from .model import ArticulatedObject
from .tolerance import DEFAULT, Tolerances, wrench_scale, zone_slack
from .wrench import DEFAULT_CONE_EDGES, PAPER_BASIS, ContactSet, WrenchBasis

__all__ = ["redundant_contacts", "redundant_contacts_plain", "redundancy_refuted"]


def redundant_contacts(obj: ArticulatedObject, grasp: Grasp, q: float, *, backend="hull",
                       basis: WrenchBasis = PAPER_BASIS, mu: float | None = None, tol: Tolerances = DEFAULT,
                       shortcuts: bool = True, cs: ContactSet | None = None, facets: Facets | None = None,
                       cone_edges: int | None = None) -> list:
    """Which contacts may be removed: the grasp without contact ``c`` is FC with quality ≥ ``q``.

    The answer is that of :func:`redundant_contacts_plain` (the backend's Q of
    every grasp with one contact removed, within the zone tolerance of
    :func:`icr_opt.tolerance.zone_slack`).  With ``shortcuts`` (the default)
    it gets there with less work:

    1. most contacts are proven not redundant from the whole grasp's hull
       alone (:func:`redundancy_refuted`: a direction in which the remaining
       wrenches reach clearly less than ``q``);
    2. for the others, a backend that offers ``subset_qualities`` (``hull``:
       one Qhull run per contact in the whole grasp's margin coordinates,
       none of the plain test's rank and margin work) estimates ``Q`` of the
       remaining wrenches; an estimate farther than ``tol.incidence · s``
       from the bar decides (``s`` the remaining wrenches' scale); skipped
       on a contact set with a ``degenerate_hull`` (friction pyramids);
    3. only what is still open gets the plain test.

    Parameters
    ----------
    grasp : Grasp
        Resolved.
    q : float
        Quality the remaining contacts must still reach.
    shortcuts : bool
        False: the plain test for every contact.
    cs, facets : ContactSet and Facets of the whole grasp, when the caller has them.
    cone_edges : int, optional
        Surfaces: edges of the friction pyramids the sets are built with
        (default: ``cs``'s when given, else 8); contours ignore it.

    Returns
    -------
    list of bool
        One entry per contact, in grasp order.
    """
    be = get_backend(backend) if isinstance(backend, str) else backend
    pairs = grasp.pairs()
    k = len(pairs)
    if cone_edges is None:
        cone_edges = DEFAULT_CONE_EDGES if cs is None else cs.cone_edges
    if not shortcuts:
        return redundant_contacts_plain(obj, grasp, q, backend=be, basis=basis, mu=mu, tol=tol, cone_edges=cone_edges)
    cs = grasp_contacts(obj, pairs, basis=basis, mu=mu, cone_edges=cone_edges)[0] if cs is None else cs
    W = cs.points
    N, d = W.shape
    E = N // max(k, 1)  # primitive rows per contact: 2 on a contour, a pyramid's edges (twice for soft fingers)
    if E * (k - 1) < d + 1:  # too few primitives left to span the wrench space
        return [False] * k
    F = be.facets(cs, tol) if facets is None else facets
    owner = np.arange(N) // E
    rest = owner != np.arange(k)[:, None]                                 # (k, N): the rows left without contact c
    s = _rest_scales(W, rest)
    bar = q - zone_slack(1.0, tol, solver=True) * s                         # the plain test's bar, per contact
    band = tol.incidence * s
    refuted = _refuted(W, F, q, tol, rest, s, E) if F.n_facets else np.zeros(k, dtype=bool)
    open_ = np.flatnonzero(~refuted)
    decided = np.where(refuted, 0, -1)
    # a cheap estimate of Q (hull: Qhull, no verdict); not for a degenerate hull (pyramids), where the plain
    # test's unmerged Qhull run is the cheaper one
    estimate = None if cs.degenerate_hull else getattr(be, "subset_qualities", None)
    if open_.size and estimate is not None:
        big = q >= 4.0 * (N - 2) * d * max(tol.margin, tol.rank_rtol) * s  # a ball of radius q / 2 proves FC
        for c, Q in zip(open_, estimate(W, [np.flatnonzero(rest[c]) for c in open_], tol, F)):
            if Q < bar[c] - band[c]:  # the exact Q is below the bar too
                decided[c] = 0
            elif Q >= bar[c] + band[c] and big[c]:  # see redundancy_refuted for why FC follows
                decided[c] = 1
    out = []
    for c in range(k):
        if decided[c] >= 0:
            out.append(bool(decided[c]))
            continue
        keep = np.arange(k) != c
        rest_cs = ContactSet.with_primitives(cs.G[keep], cs.mu[keep], cs.primitives[keep], cs.cone_edges)
        out.append(_keeps_quality(be, rest_cs, q, tol))
    return out


def _rest_scales(W: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """:func:`~icr_opt.tolerance.wrench_scale` of the rows ``rest[c]`` of ``W``, for each ``c``; shape (k,)."""
    s = np.sqrt(np.where(rest, np.add.reduce(W * W, axis=1), 0.0).max(axis=1))
    s[~((s > 0) & np.isfinite(s))] = 1.0
    return s


def redundant_contacts_plain(obj: ArticulatedObject, grasp: Grasp, q: float, *, backend="hull",
                             basis: WrenchBasis = PAPER_BASIS, mu: float | None = None,
                             tol: Tolerances = DEFAULT, cone_edges: int = DEFAULT_CONE_EDGES) -> list:
    """:func:`redundant_contacts` by one quality computation per contact (the reference; slower).

    Contact ``c`` is redundant when the grasp without it is FC with quality
    ``Q ≥ q - zone_slack(scale, solver=True)`` (``scale`` of the remaining
    primitive wrenches).

    Returns
    -------
    list of bool
    """
    be = get_backend(backend) if isinstance(backend, str) else backend
    pairs = grasp.pairs()
    out = []
    for c in range(len(pairs)):
        rest = pairs[:c] + pairs[c + 1:]
        cs = grasp_contacts(obj, rest, basis=basis, mu=mu, cone_edges=cone_edges)[0] if rest else None
        # too few primitives left to span the wrench space: not FC
        out.append(cs is not None and cs.points.shape[0] >= cs.dim + 1 and _keeps_quality(be, cs, q, tol))
    return out


def _keeps_quality(be, cs: ContactSet, q: float, tol: Tolerances) -> bool:
    Q = be.quality(cs, tol).quality
    return bool(Q > 0 and Q >= q - zone_slack(wrench_scale(cs.points), tol, solver=True))


def _planes_through(Y: np.ndarray, scale: float, tol: Tolerances = DEFAULT) -> np.ndarray:
    """Normals ``n`` ``(M, d)`` of the hyperplanes ``n · w = 1`` through the ``d`` rows of each ``Y[i]`` ``(M, d, d)``.

    Solved with ``Y + tol.rank_rtol · scale · I``, so a (nearly) singular
    ``Y[i]``, whose rows lie in a hyperplane through the origin, gives a long
    ``n`` along that hyperplane's normal instead of an error.  Empty when
    even that fails.
    """
    d = Y.shape[-1]
    try:
        return np.linalg.solve(Y + tol.rank_rtol * scale * np.eye(d), np.ones(Y.shape[:2] + (1,)))[..., 0]
    except np.linalg.LinAlgError:
        return np.zeros((0, d))


def redundancy_refuted(W: np.ndarray, F: Facets, q: float, tol: Tolerances = DEFAULT, per_contact: int = 2) -> np.ndarray:
    """Contacts the hull of a whole grasp proves *not* redundant, without a hull per contact; shape (k,).

    ``W`` ``(E k, d)`` are the grasp's primitive wrenches (rows ``E c`` to
    ``E c + E - 1`` of contact ``c``, ``E = per_contact``) and ``F`` their facets; ``R_c`` are the rows without
    contact ``c``, ``s_c`` their :func:`~icr_opt.tolerance.wrench_scale` and
    ``h_c(u) = max_{w ∈ R_c} u · w`` their support function.  Contact ``c`` is
    refuted when some unit direction ``u`` has

        h_c(u) < q - 2 zone_slack(s_c, solver=True) - tol.incidence · s_c:

    ``Q(R_c) ≤ h_c(u)`` (or ``R_c`` is not FC), which lies below the bar
    ``q - zone_slack(s_c, solver=True)`` of :func:`redundant_contacts_plain`
    by more than any backend's error on Q, so the plain test says "not
    redundant" too.  Any direction gives a valid bound, so the candidates
    need no accuracy: the coordinate axes (both signs; in the paper's basis
    a link's torque is reached only by contacts on it and the links after
    it), at each primitive the sum ``a`` of its incident facet normals (the
    middle of its normal cone, where removing it lowers the support most),
    and the hyperplane through the ``d`` wrenches of ``R_c`` highest along
    that ``a`` (where a facet of ``CH(R_c)`` replacing the removed ones
    usually lies), both of its normals.

    The converse is not tried here: :func:`redundant_contacts` decides the
    contacts left by the hull of ``R_c``.  (Were the hull's answer ``Q ≥ q``,
    then ``q ≥ 4 N d max(tol.margin, tol.rank_rtol) s_c``, with ``N`` rows
    in ``R_c``, also proves the plain test's force-closure verdict for both
    backends: a ball of radius ``r ≥ q / 2`` inside ``CH(R_c)`` gives
    column-normalized singular values ``≥ r / s_c``, a hull margin in
    whitened coordinates ``≥ r / (s_c √(N d))`` and the conic LP's ``t* ≥
    r / (2 N s_c)``.)
    """
    W = np.asarray(W, dtype=float)
    N, E = W.shape[0], int(per_contact)
    rest = np.arange(N) // E != np.arange(N // E)[:, None]                # (k, N): the rows of R_c
    return _refuted(W, F, q, tol, rest, _rest_scales(W, rest), E)


#: ``[I; -I]`` per dimension ``d``: the coordinate axes, both signs (directions of :func:`redundancy_refuted`).
_AXES: dict = {}


def _refuted(W: np.ndarray, F: Facets, q: float, tol: Tolerances, rest: np.ndarray, s: np.ndarray,
             E: int) -> np.ndarray:
    """:func:`redundancy_refuted` given ``rest`` ``(k, N)`` (the rows of each ``R_c``) and their scales ``s``."""
    N, d = W.shape
    bar = q - (2.0 * zone_slack(1.0, tol, solver=True) + tol.incidence) * s
    mid = F.incidence.T.astype(float) @ F.normals                         # (N, d): sum of incident facet normals
    axes = _AXES.get(d)
    if axes is None:
        axes = _AXES.setdefault(d, np.concatenate([np.eye(d), -np.eye(d)]))
    if d <= N - E:
        # the d rows of R_c (c = owner of row p) highest along mid[p]
        owner = np.arange(N) // E
        along = mid @ W.T
        np.putmask(along, owner[:, None] == owner, -np.inf)
        n = _planes_through(W[np.argpartition(along, N - d, axis=1)[:, N - d:]], float(s.max()), tol)
        U = np.concatenate([axes, mid, n, -n])
    else:
        U = np.concatenate([axes, mid])
    # h_c(u) for every direction (k, M), compared with bar_c |u| (zero directions never refute: 0 < 0 is false)
    h = np.where(rest[:, None, :], U @ W.T, -np.inf).max(axis=2)
    return np.logical_or.reduce(h < bar[:, None] * np.sqrt(np.add.reduce(U * U, axis=1)), axis=1)
