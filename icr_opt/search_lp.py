"""The FC search in high wrench dimensions: Algorithm 1 guided by the margin LP instead of hull facets.

The paper's search (:func:`icr_opt.search.find_fc_grasp`) builds the hull of
the grasp's primitive wrenches at every step; its cost grows quickly with the
dimension ``d = n + 2`` of an ``n``-link chain (docs/concepts.md §9 and
``docs/many_links.md``).  From :func:`lp_search_dim` on, ``strategy="auto"``
runs this variant, which needs no hull:

1. force closure is the verdict of the margin LP, through the Backend
   protocol: the backend's own ``force_closure`` when it has the capability
   ``certificates`` (its "not FC" carries a separating direction: ``conic``),
   else the registered ``conic`` backend's (a backend whose FC test is a hull
   would need Qhull in ``R^d``);
2. a grasp that is not FC comes with the LP's separating direction ``u``
   (``u · w_i ≤ 0`` for every primitive, ``ForceClosureResult.direction``):
   the one critical hyperplane.  The candidates of every contact are the
   reachable samples of its link, held by no contact of the link, whose
   mean primitive wrench lies on the origin's far side, ``u · w̄ > 0`` (the
   3D search's rule, :mod:`icr_opt.search_mesh`);
3. as in the paper, the replacement that brings the centroid of the
   primitives closest to the origin is taken, never revisiting a grasp; a
   restart (seeded) when none is left or after ``patience`` steps without a
   new smallest centroid distance.

A solver failure of the LP raises (:class:`~icr_opt.errors.SolverError`),
never reads as "not FC".  ``Q`` of the grasp found is computed only when
asked (``compute_quality=True``): in these dimensions the hull behind it
costs far more than the search (``docs/many_links.md``).
"""

from __future__ import annotations

import time

import numpy as np

from .backends import get_backend
from .errors import InputError
from .grasp import Grasp
from .search_common import SearchResult, Walk, _improve

__all__ = ["STRATEGIES", "FACET_SEARCH_MAX_DIM", "ENUMERATED_SEARCH_MAX_DIM", "lp_search_dim", "search_strategy",
           "lp_guided_search"]

#: Values of the search option ``strategy``.
STRATEGIES = ("auto", "facets", "lp")

#: ``strategy="auto"``: the paper's facet search up to this wrench dimension with a backend whose facets are
#: cheap (``cheap_facets``: ``hull``, Qhull): a 10-link chain (d = 12) keeps the paper's search; from 11 links, LP.
FACET_SEARCH_MAX_DIM = 12

#: The same for a backend whose facets are an expensive enumeration (``conic``'s Qhull-free one, which met
#: degenerate new facets at 10 links): the paper's search up to a 9-link chain (d = 11).
ENUMERATED_SEARCH_MAX_DIM = 11


def lp_search_dim(be) -> int:
    """The smallest wrench dimension where ``strategy="auto"`` runs the LP-guided search with backend ``be``."""
    return (FACET_SEARCH_MAX_DIM if bool(getattr(be, "cheap_facets", False)) else ENUMERATED_SEARCH_MAX_DIM) + 1


def search_strategy(strategy, dim: int, be) -> str:
    """``"facets"`` (the paper's search) or ``"lp"`` for the option ``strategy`` in dimension ``dim``."""
    if strategy not in STRATEGIES:
        raise InputError(f"strategy must be one of {', '.join(STRATEGIES)}, got {strategy!r}", field="strategy")
    if strategy == "auto":
        return "lp" if dim >= lp_search_dim(be) else "facets"
    return strategy


def lp_guided_search(be, contacts, tables, links: np.ndarray, idx: np.ndarray, *, key_of, random_grasp,
                     centroid_distances, by_distance, layout_check, max_iter: int, patience: int, progress, tol,
                     compute_quality, improve: int, improve_candidates: int, seed: int, counts, t0: float
                     ) -> SearchResult:
    """Run the LP-guided search from grasp ``idx`` (module docstring); the pieces come from the paper's search.

    ``contacts`` (:class:`icr_opt.search._ContactSets`) builds contact sets and
    keys, ``tables`` (:class:`icr_opt.search._SearchTables`) holds the link
    tables and the candidate scan; ``key_of``, ``random_grasp`` (seeded),
    ``centroid_distances`` and ``by_distance`` are the paper search's own
    (one candidate order, one centroid rule); ``layout_check()`` raises when
    the contact layout can never span the wrench space.  ``compute_quality``
    None or False: ``quality`` and ``quality_at_fc`` are NaN.
    """
    if improve and not compute_quality:
        raise InputError("improve needs Q, which the LP-guided search computes only with compute_quality=True",
                         field="improve")
    lp = be if bool(getattr(be, "certificates", False)) else get_backend("conic")  # directions: conic's LP
    k = links.size
    scan = tables.scan
    every = np.ones((1, k), dtype=bool)  # the one critical hyperplane touches every contact
    initial = Grasp(list(zip(links.tolist(), idx.tolist())))
    walk = Walk(max_iter, patience, progress, ", LP-guided search")
    path: list = []
    how, layout_ok = "start", False
    while True:
        walk.visited.add(key_of(idx))
        path.append((how, tuple(idx.tolist())))
        cs = contacts(idx)
        fc = lp.force_closure(cs, tol)
        if not layout_ok:
            if fc.rank < cs.dim:
                layout_check()
            layout_ok = True
        W = cs.points
        P = W.sum(axis=0) / W.shape[0]
        walk.measured(float(np.sqrt(P.dot(P))))
        if fc.force_closure:
            break
        walk.next_step()
        nxt, how = None, "step"
        u = fc.direction
        if u is not None and walk.hopeful:
            cur = scan.row_of(idx)
            cc, rows = scan(np.asarray(u, dtype=float)[None, :], every, cur)
            if cc.size:
                dd = centroid_distances(P, tables.sums_cat, tables.sums_t, rows, cur, cc, k)
                for pos in by_distance(dd):
                    c = int(cc[pos])
                    trial = idx.copy()
                    trial[c] = int(rows[pos]) - scan.offset_of[c]
                    if key_of(trial) not in walk.visited:
                        nxt = trial
                        break
        if nxt is None:
            how = "restart"
            nxt = walk.restart(random_grasp, key_of)
        idx = nxt
    q_fc = q = float("nan")
    rounds = 0
    if compute_quality:
        q_fc = float(be.quality(cs, tol).quality)
        idx, q, rounds = _improve(be, contacts, idx, links, tables.prims, q_fc, improve, improve_candidates, tol,
                                  tables.reach)
    return SearchResult(Grasp(list(zip(links.tolist(), idx.tolist()))), initial, q, q_fc, walk.it, walk.restarts,
                        rounds, time.perf_counter() - t0, walk.distances, seed, counts, tuple(path))
