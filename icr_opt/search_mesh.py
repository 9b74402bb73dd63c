"""Find a force-closure grasp on a 3D object: Algorithm 1 in the higher-dimensional wrench space.

Hull enumeration costs explode with the dimension (6 + joints), so the
search decides force closure with a margin LP (``hull`` backend: the
pyramid's primitive wrenches; ``conic`` backend: the exact-cone SOCP of
:func:`icr_opt.backends.conic.circular.force_closure`) and uses the optimal dual
direction ``u`` as the critical hyperplane: every primitive has
``u · w ≤ t* ≤ 0``, so the origin lies on the far side of the hyperplane
``u · w = 0`` that the current wrenches cannot cross.  Each step:

1. the candidates of every contact are the reachable vertices of its link
   whose mean primitive wrench (the normal force's wrench ``G n``, the mean of
   a symmetric pyramid's edges) lies on the origin's far side, ``u · G n > 0``;
2. among all (contact, candidate) replacements, take the one that brings the
   centroid ``P`` of the mean wrenches closest to the origin, skipping grasps
   already visited;
3. restart from a seeded random grasp when no replacement is left or the
   centroid distance has not reached a new low for ``patience`` steps.

With the ``hull`` backend the grasp found is confirmed by Qhull (the FC
verdict of :func:`icr_opt.analysis.pyramid_certificate`) before it is
returned.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from .analysis import pyramid_certificate
from .backends import get_backend
from .errors import InputError
from .grasp import Grasp
from .model import nonnegative_friction
from .object3d import Object3D
from .search_common import SearchResult, Walk, check_counts, check_search_options
from .tolerance import DEFAULT, Tolerances
from .wrench import with_torque_length
from .wrench3d import DEFAULT_CONE_EDGES, ContactSet3D, basis_3d, check_cone_edges, link_force_maps, pyramid_primitives

__all__ = ["default_contacts_3d", "find_fc_grasp_3d", "pyramid_fc_lp"]


def default_contacts_3d(obj: Object3D, mu: float | None = None) -> tuple:
    """The object's ``default_contacts``, else 4 on a rigid object, 3 on the root and 2 on every other link.

    Frictionless (``mu``, else the object's friction, is 0): one more on
    every link, then more on the root until there are ``d + 1`` contacts
    (each gives one primitive; force closure in ``R^d`` needs ``d + 1``):
    7 on a rigid object.  The object's ``default_contacts`` are used unless
    they are too few for frictionless contacts.
    """
    frictionless = (obj.friction if mu is None else mu) == 0
    if obj.default_contacts is not None and (not frictionless or sum(obj.default_contacts) > obj.dim):
        return tuple(obj.default_contacts)
    counts = [4] if obj.n_links == 1 else [3] + [2] * (obj.n_links - 1)
    if frictionless:
        counts = [c + 1 for c in counts]
        counts[0] += max(0, obj.dim + 1 - sum(counts))
    return tuple(counts)


def pyramid_fc_lp(X: np.ndarray, tol: Tolerances = DEFAULT) -> tuple[bool, float, np.ndarray]:
    """Force closure of the points ``X`` ``(N, d)`` by the FC LP alone, no facets: ``(fc, t*, u)``.

    The conic backend's :func:`icr_opt.backends.conic.fc.points_fc_lp` (the
    one FC LP of :mod:`icr_opt.backends.conic.problems`); see there.
    """
    return get_backend("conic").points_fc_lp(X, tol)


def find_fc_grasp_3d(obj: Object3D, contacts_per_link: Sequence[int] | None = None, *, seed: int = 0,
                     max_iter: int = 2000, basis="auto", mu: float | None = None, tol: Tolerances = DEFAULT,
                     patience: int = 25, improve: int = 0, improve_candidates: int = 16,
                     candidate_side: str | None = None, progress=None, backend="hull",
                     cone_edges: int = DEFAULT_CONE_EDGES, torque_length: float | None = None, strategy: str = "auto",
                     compute_quality: bool | None = None) -> SearchResult:
    """Search a force-closure grasp on a 3D object (module docstring).

    Parameters
    ----------
    obj : Object3D
    contacts_per_link : contacts per link (default :func:`default_contacts_3d`)
    seed : seeds the random initial grasp and the restarts
    max_iter : cap on replacement steps (:class:`~icr_opt.errors.SearchFailed` past it)
    basis, mu, tol : wrench basis (``"auto"`` or ``"relative"``), friction override, tolerances
    candidate_side : None or ``"origin"``: the candidates lie on the origin's far side of the
        critical hyperplane (the 3D search's one rule; ``"centroid"`` is 2D only, an InputError here)
    backend : ``"hull"`` (pyramids of ``cone_edges`` edges) or ``"conic"`` (exact cones), or that Backend object
    progress : called as ``progress(iteration, centroid_distance)``
    improve, improve_candidates : as in :func:`icr_opt.search.find_fc_grasp`:
        rounds after force closure that replace a contact on the pyramid
        hull's nearest facet by the candidate (of the ``improve_candidates``
        reaching farthest beyond that facet) raising the pyramid Q most
        (:func:`icr_opt.search._improve_once`, shared with 2D).  Each
        candidate costs one pyramid hull.
    torque_length : divides the rotational wrench components; None: the basis's (default 1)
    strategy : ``"auto"`` or ``"lp"`` (this search is LP-guided; ``"facets"``, the 2D paper's, is an InputError)
    compute_quality : None or True (default): Q of the grasp found; False: ``quality`` NaN (no final hull)

    The options are keyword-only and those of :func:`icr_opt.search.find_fc_grasp`, in its order.

    Returns
    -------
    SearchResult
        ``quality`` is Q of the grasp found (the pyramid's for ``hull``, the
        proven lower bound on the exact cones for ``conic``).
    """
    t0 = time.perf_counter()
    be = get_backend(backend)
    if strategy not in ("auto", "lp"):  # icr_opt.search_lp.STRATEGIES: this search is the LP-guided one
        raise InputError(f"strategy must be 'auto' or 'lp' for a 3D object (its search is LP-guided), got {strategy!r}",
                         field="strategy")
    exact = bool(be.exact_circular)  # exact cones (conic) or friction pyramids (hull)
    torque_length = basis_3d(with_torque_length(basis, torque_length))
    if candidate_side not in (None, "origin"):
        why = " (the 3D search takes candidates on the origin's side only)" if candidate_side == "centroid" else ""
        raise InputError(f"candidate_side must be 'origin' or None for a 3D object, got {candidate_side!r}{why}",
                         field="candidate_side")
    cone_edges = check_cone_edges(cone_edges)
    mu = obj.friction if mu is None else nonnegative_friction(mu, "friction")
    counts = default_contacts_3d(obj, mu) if contacts_per_link is None else contacts_per_link
    counts = check_counts(obj, counts)
    n = obj.n_links
    if sum(counts) < 3:
        raise InputError("a 3D grasp needs at least 3 contacts (two point contacts never resist rotation about the"
                         " line through them)", field="contacts_per_link")
    if mu == 0 and sum(counts) < obj.dim + 1:
        raise InputError(f"{sum(counts)} frictionless contacts give {sum(counts)} primitive wrenches; force closure in"
                         f" R^{obj.dim} needs at least {obj.dim + 1} contacts", field="contacts_per_link")
    check_search_options(seed=seed, max_iter=max_iter, patience=patience, improve=improve,
                         improve_candidates=improve_candidates, compute_quality=compute_quality)
    rng = np.random.default_rng(seed)
    Gs = [link_force_maps(obj, i, torque_length) for i in range(n)]            # (V_i, d, 3)
    means = [G[:, :, 0] for G in Gs]                                           # (V_i, d): mean primitive
    pool = [np.flatnonzero(obj.reachable(i)) for i in range(n)]
    for i in range(n):
        if counts[i] and pool[i].size == 0:
            raise InputError(f"link {i} has no reachable vertex", field="contacts_per_link")
        if counts[i] > pool[i].size:
            raise InputError(f"{counts[i]} contacts on link {i}, which has only {pool[i].size} reachable vertices: two"
                             " contacts would share a vertex", field="contacts_per_link")
    links = np.repeat(np.arange(n), counts)
    k = links.size

    def random_grasp():
        while True:  # redrawn while two contacts of a link share a vertex (a draw without one is unchanged)
            idx = np.array([pool[l][rng.integers(pool[l].size)] for l in links])
            if len(set(zip(links.tolist(), idx.tolist()))) == k:
                return idx

    def key_of(idx):
        return tuple(sorted(zip(links.tolist(), idx.tolist())))

    def fc_test(idx):
        G = np.stack([Gs[l][j] for l, j in zip(links, idx)])
        cs = ContactSet3D(G, np.full(k, mu), cone_edges)
        if not exact:
            ok, _, u = pyramid_fc_lp(cs.points, tol)
            if ok:
                ok = pyramid_certificate(cs, tol)[1].force_closure
        else:
            fc = be.force_closure(cs, tol)
            ok, u = fc.force_closure, fc.direction
        return ok, u

    idx = random_grasp()
    initial = Grasp(list(zip(links.tolist(), idx.tolist())))
    walk = Walk(max_iter, patience, progress)
    while True:
        walk.visited.add(key_of(idx))
        P = np.mean([means[l][j] for l, j in zip(links, idx)], axis=0)
        walk.measured(float(np.linalg.norm(P)))
        ok, u = fc_test(idx)
        if ok:
            break
        walk.next_step()
        best = None
        if u is not None and walk.hopeful:
            cand_c, cand_j, cand_d = [], [], []
            for c in range(k):
                l = links[c]
                js = pool[l][means[l][pool[l]] @ u > 0]
                if js.size == 0:
                    continue
                newP = P + (means[l][js] - means[l][idx[c]]) / k
                cand_c.append(np.full(js.size, c))
                cand_j.append(js)
                cand_d.append(np.linalg.norm(newP, axis=1))
            if cand_c:
                cc, jj, dd = (np.concatenate(a) for a in (cand_c, cand_j, cand_d))
                for pos in np.argsort(dd, kind="stable")[:256]:
                    trial = idx.copy()
                    trial[cc[pos]] = jj[pos]
                    if jj[pos] in idx[links == links[cc[pos]]]:  # never two contacts on one vertex
                        continue
                    if key_of(trial) not in walk.visited:
                        best = trial
                        break
        if best is None:
            best = walk.restart(random_grasp, key_of)
        idx = best
    G = np.stack([Gs[l][j] for l, j in zip(links, idx)])
    cs = ContactSet3D(G, np.full(k, mu), cone_edges)
    if compute_quality is False:  # (the hull backend's verdict was confirmed by Qhull in fc_test)
        return SearchResult(Grasp(list(zip(links.tolist(), idx.tolist()))), initial, np.nan, np.nan, walk.it, walk.restarts, 0,
                            time.perf_counter() - t0, walk.distances, seed, counts)
    q_fc = be.quality(cs, tol).quality if exact else pyramid_certificate(cs, tol)[2].quality
    rounds = 0
    if improve:
        from .search_common import _improve

        contacts = PyramidContacts(Gs, links, mu, cone_edges)
        idx, _, rounds = _improve(get_backend("hull"), contacts, idx, links, contacts.link_primitives(),
                                  pyramid_certificate(cs, tol)[2].quality, improve, improve_candidates, tol,
                                  [obj.reachable(i) for i in range(n)])
    q = q_fc
    if rounds:
        cs = ContactSet3D(np.stack([Gs[l][j] for l, j in zip(links, idx)]), np.full(k, mu), cone_edges)
        q = be.quality(cs, tol).quality if exact else pyramid_certificate(cs, tol)[2].quality
    grasp = Grasp(list(zip(links.tolist(), idx.tolist())))
    return SearchResult(grasp, initial, q, q_fc, walk.it, walk.restarts, rounds, time.perf_counter() - t0,
                        walk.distances, seed, counts)


class PyramidContacts:
    """Contact sets ``ContactSet3D`` of grasps ``idx`` (one vertex per contact), sliced from per-link force maps.

    ``Gs[l]`` ``(V_l, d, 3)``; ``links`` ``(k,)`` the link of each contact.
    """

    def __init__(self, Gs, links, mu: float, cone_edges: int):
        self.Gs, self.links, self.mu, self.cone_edges = Gs, np.asarray(links), float(mu), int(cone_edges)

    def __call__(self, idx) -> ContactSet3D:
        G = np.stack([self.Gs[l][j] for l, j in zip(self.links, idx)])
        return ContactSet3D(G, np.full(len(self.links), self.mu), self.cone_edges)

    def link_primitives(self) -> list:
        """Per link, the pyramid primitives of every vertex ``(V_l, E, d)``."""
        return [pyramid_primitives(G, self.mu, self.cone_edges) for G in self.Gs]


