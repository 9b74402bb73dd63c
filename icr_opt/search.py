"""Find a force-closure grasp: the paper's Algorithm 1 (docs/concepts.md §4).

Start from a seeded random grasp with ``contacts_per_link[i]`` contacts on
link ``i``.  While it is not force closure:

1. the *critical facets* are the facets of ``CH(W_c)`` that leave the origin
   on their outer side (or on them) while the centroid ``P`` of the
   primitive wrenches is on the inner side;
2. the contacts whose primitive wrenches lie on a critical facet may be
   replaced; the *candidates* for a contact are the points of its link
   whose mean primitive wrench lies on ``P``'s side of the hyperplane
   through the origin parallel to one of its critical facets (option
   ``candidate_side="origin"``: on the far side instead);
3. among all (contact, candidate) replacements, take the one that brings the
   centroid closest to the origin, skipping grasps already visited.

When every replacement leads to a visited grasp, the hull is degenerate,
or the centroid distance has not reached a new low for ``patience`` steps,
the search restarts from a new random grasp (seeded too).  Everything is
vectorized over the candidate points.  Only reachable boundary samples
(:meth:`~icr_opt.model.ArticulatedObject.reachable`) are ever used: random
grasps, candidates and improvement moves all skip samples buried inside
another link.  No grasp the search evaluates has two contacts on one
boundary sample (a random draw that has one is redrawn, such candidates are
skipped): two fingers on one point are one contact.

``improve > 0`` keeps going after force closure: up to ``improve`` rounds of
replacing a contact on the nearest facet by the candidate (among the
``improve_candidates`` that push furthest beyond that facet) that raises Q
the most; it stops at the first round without gain.
"""

from __future__ import annotations

import itertools
import time
from typing import Callable, Sequence

import numpy as np

from .backends import get_backend
from .backends.base import facet_margins
from .errors import InputError
from .grasp import Grasp
from .model import ArticulatedObject
from .search_common import MAX_CONTACTS as MAX_CONTACTS
from .search_common import SearchResult as SearchResult
from .search_common import Walk, check_counts, check_search_options
from .search_common import _improve as _improve
from .search_common import _improve_once as _improve_once
from .search_lp import lp_guided_search, search_strategy
from .tolerance import DEFAULT, Tolerances, column_scales, numerical_rank, numerical_span
from .wrench import (
    PAPER_BASIS,
    ContactSet,
    WrenchBasis,
    as_basis,
    distinct_primitives,
    friction_of,
    link_tables,
    link_wrench_maps,
    with_torque_length,
)

__all__ = ["SearchResult", "default_contacts_per_link", "find_fc_grasp", "MAX_CONTACTS"]

def default_contacts_per_link(obj: ArticulatedObject, mu: float | None = None) -> tuple:
    """The object's ``default_contacts``, else a count per link from the kinematic tree.

    With friction: 2 on the root and on every leaf link, 1 on the others
    (``[2, 1, …, 1, 2]`` for a chain, ``[3]`` for one link).  Frictionless
    (``mu``, else the object's friction, is 0): one more on every link
    (``[4]`` for one link), since each contact then gives one primitive and
    force closure in ``R^d`` needs at least ``d + 1``.
    """
    if obj.default_contacts is not None:
        return tuple(obj.default_contacts)
    n = obj.n_links
    mu = obj.friction if mu is None else mu
    if n == 1:
        counts = [3]
    else:
        has_child = np.zeros(n, dtype=bool)
        has_child[obj.parents[1:]] = True
        counts = [2 if (i == 0 or not has_child[i]) else 1 for i in range(n)]
    if mu == 0:
        counts = [c + 1 for c in counts]
    return tuple(counts)


def _check_counts(obj: ArticulatedObject, counts, mu: float) -> tuple:
    counts = check_counts(obj, counts)
    k, d = sum(counts), obj.dim
    n_prim = distinct_primitives(k, mu)
    if n_prim < d + 1:
        need = -(-(d + 1) // (1 if mu == 0 else 2))
        raise InputError(f"{k} contacts give {n_prim} {'frictionless ' if mu == 0 else ''}primitive wrenches; force"
                         f" closure in R^{d} needs at least {d + 1} (at least {need} contacts)", field="contacts_per_link")
    return counts


def find_fc_grasp(obj: ArticulatedObject, contacts_per_link: Sequence[int] | None = None, *, seed: int = 0,
                  max_iter: int = 2000, basis: WrenchBasis = PAPER_BASIS, mu: float | None = None,
                  tol: Tolerances = DEFAULT, patience: int = 25, improve: int = 0, improve_candidates: int = 16,
                  candidate_side: str | None = None,
                  progress: Callable[[int, float], None] | None = None, backend="hull",
                  cone_edges: int = 8, torque_length: float | None = None, strategy: str = "auto",
                  compute_quality: bool | None = None) -> SearchResult:
    """Search a force-closure grasp with the paper's Algorithm 1.

    Parameters
    ----------
    obj : ArticulatedObject
    contacts_per_link : sequence of int, optional
        Contacts on each link (0 allowed); default
        :func:`default_contacts_per_link`.
    seed : int
        Seeds the random initial grasp and restarts (reproducible).
    max_iter : int
        Cap on replacement steps; :class:`~icr_opt.errors.SearchFailed` past it.
    basis, mu, tol
        Wrench basis, friction override, tolerance policy.
    patience : int
        Restart after this many steps without a new smallest centroid distance.
    candidate_side : ``"centroid"``, ``"origin"`` or None (default)
        Which side of the hyperplane through the origin parallel to a critical
        facet a candidate's mean primitive wrench must lie on: the centroid
        ``P``'s side (the paper's wording) or the origin's far
        side (points that push the hull across the origin).  Both reach FC;
        on the built-in examples ``"origin"`` takes somewhat fewer iterations.
        None: ``"centroid"`` with friction (the paper), ``"origin"`` for
        frictionless contacts, where the centroid side needs about 100 times
        more iterations (docs/kinematics.md, measured there).
    improve : int
        Extra rounds that try to raise Q after force closure (0 = off).
    improve_candidates : int
        Candidates per contact evaluated exactly in each improvement round.
    progress : callable, optional
        Called as ``progress(iteration, centroid_distance)`` each step.
    backend : backend name or :class:`~icr_opt.backends.base.Backend`
        Decides facets, force closure and Q at every step (default ``"hull"``).

    cone_edges : int
        3D objects only: edges of the friction pyramid (``docs/three_d.md``).
    torque_length : float, optional
        Divides the rotational wrench coordinates; None: the basis's own.
    strategy : ``"auto"`` (default), ``"facets"`` or ``"lp"``
        ``"facets"``: the paper's search above (hull facets at every step);
        ``"lp"``: the same steps guided by the margin LP's separating
        direction, no hull (:mod:`icr_opt.search_lp`, ``docs/many_links.md``);
        ``"auto"``: ``"facets"`` below the wrench dimension
        :func:`~icr_opt.search_lp.lp_search_dim` (13 with ``hull``: up to 10
        links; 12 with ``conic``), ``"lp"`` from it.  3D objects: the 3D
        search is LP-guided already (``"facets"`` is an InputError there).
    compute_quality : bool, optional
        Compute ``quality`` / ``quality_at_fc`` of the grasp found (a hull, or
        the conic backend's Q).  None (default): True for the paper's search,
        False for the LP-guided one (NaN: its hull is what it avoids).

    Every option is keyword-only, with the names of :func:`~icr_opt.search_mesh.find_fc_grasp_3d`.

    Returns
    -------
    SearchResult
    """
    basis = with_torque_length(basis, torque_length)
    if getattr(obj, "space_dim", 2) == 3:  # 3D objects: docs/three_d.md
        from .search_mesh import find_fc_grasp_3d

        return find_fc_grasp_3d(obj, contacts_per_link, seed=seed, max_iter=max_iter, basis=basis, mu=mu, tol=tol,
                                patience=patience, improve=improve, improve_candidates=improve_candidates,
                                candidate_side=candidate_side, progress=progress, backend=backend,
                                cone_edges=cone_edges, strategy=strategy, compute_quality=compute_quality)
    t0 = time.perf_counter()
    basis = as_basis(basis, obj)
    mu = friction_of(obj, mu)
    counts = _check_counts(obj, default_contacts_per_link(obj, mu) if contacts_per_link is None else contacts_per_link,
                           mu)
    check_search_options(seed=seed, max_iter=max_iter, patience=patience, improve=improve,
                         improve_candidates=improve_candidates, compute_quality=compute_quality)
    asked_side = candidate_side
    if candidate_side is None:
        candidate_side = "centroid" if mu > 0 else "origin"
    if candidate_side not in ("centroid", "origin"):
        raise InputError(f"candidate_side must be 'centroid' or 'origin', got {candidate_side!r}", field="candidate_side")
    side = -1.0 if candidate_side == "centroid" else 1.0  # candidates have side * (a · w̄) > 0
    be = get_backend(backend)
    mode = search_strategy(strategy, obj.dim, be)  # "facets" (the paper's) or "lp" (icr_opt.search_lp)
    if mode == "lp" and asked_side == "centroid":
        raise InputError("the LP-guided search takes candidates on the origin's far side only", field="candidate_side")
    rng = np.random.Generator(np.random.PCG64(seed))  # = np.random.default_rng(seed), without its checks
    cache = getattr(obj, "_cache", None)
    if not isinstance(cache, dict):
        cache = None
    tables = _cached_tables(cache, ("search_tables", counts, basis, float(mu)),
                            lambda: _SearchTables(obj, basis, mu, counts))
    reach, prims, pool, n_pool = tables.reach, tables.prims, tables.pool, tables.n_pool
    for i, c in enumerate(counts):
        if c and not n_pool[i]:
            raise InputError(f"link {i} has no reachable boundary sample (it lies inside link"
                             f" {int(obj.buried_in(i)[0])}), so it cannot carry a contact", field="contacts_per_link")
        if c > n_pool[i]:
            raise InputError(f"{c} contacts on link {i}, which has only {pool[i].size} reachable boundary"
                             " samples: two contacts would share a point", field="contacts_per_link")
    layout_key = ("layout_rank_ok", counts, basis, float(mu))
    layout_ok = cache is not None and layout_key in cache  # the check below is deterministic: cached

    def layout_spans() -> None:
        _check_layout_rank(prims, reach, counts, mu)  # raises when no grasp of this layout can span
        if cache is not None:
            cache[layout_key] = True
    links = np.repeat(np.arange(obj.n_links), counts)  # link of each contact, shape (k,)
    k = links.size
    contacts = _cached_tables(cache, ("search_contacts", counts, basis, float(mu)),
                              lambda: _ContactSets(obj, counts, basis, mu, prims))
    sums_cat, scan = tables.sums_cat, tables.scan
    high = n_pool[links]  # (k,): reachable samples of each contact's link
    start = tables.pool_start[links]  # (k,): where each contact's link's pool starts in pool_cat

    def random_grasp() -> np.ndarray:
        while True:  # redrawn while two contacts of a link share a point (rare; a draw without one is unchanged)
            draw = rng.integers(0, high)
            listed = draw.tolist()
            if all(len(set(listed[a:b])) == b - a for _, a, b in contacts.blocks):
                return tables.pool_cat[start + draw]  # = [pool[l][r] for l, r in zip(links, draw)]

    def key_of(idx: np.ndarray) -> tuple:
        return contacts.key(idx)

    idx = random_grasp()
    if mode == "lp":  # high dimensions: the margin LP decides and guides, no hull (icr_opt.search_lp)
        return lp_guided_search(be, contacts, tables, links, idx, key_of=key_of, random_grasp=random_grasp,
                                centroid_distances=_candidate_distances, by_distance=_by_distance,
                                layout_check=layout_spans, max_iter=max_iter, patience=patience, progress=progress,
                                tol=tol, compute_quality=compute_quality, improve=improve,
                                improve_candidates=improve_candidates, seed=seed, counts=counts, t0=t0)
    initial = Grasp(list(zip(links.tolist(), idx.tolist())))
    walk = Walk(max_iter, patience, progress)
    path: list = []
    how = "start"
    cs, step, trial_key = None, None, None  # step: (contact, index) replaced since the last grasp; None after a start
    while True:
        key = key_of(idx) if step is None else trial_key
        walk.visited.add(key)
        path.append((how, tuple(idx.tolist())))
        cs = contacts(idx) if step is None else contacts.replaced(cs, *step)
        W = cs.points
        F = be.facets(cs, tol)
        if not layout_ok:
            # A grasp of full rank proves the layout can span the wrench space; otherwise check the layout
            # (_check_layout_rank) before searching on.
            if F.rank is None or F.rank < cs.dim:
                layout_spans()
            layout_ok = True
        P = W.sum(axis=0) / W.shape[0]  # = W.mean(axis=0), without its overhead
        walk.measured(float(np.sqrt(P.dot(P))))  # = np.linalg.norm(P)
        if be.is_force_closure(cs, tol, F):
            break
        walk.next_step()
        best, step = None, None
        if F.n_facets and walk.hopeful:
            margins = F.margins if F.margins is not None else facet_margins(W, F)
            critical = margins <= tol.margin  # origin not strictly inside
            crit_normals = side * F.normals[critical]  # candidates have crit_normals · w̄ > 0 (sign flip: exact)
            crit_inc = F.incidence[critical]  # (r, 2k)
            touching = crit_inc[:, 0::2] | crit_inc[:, 1::2]  # (r, k): critical facets at each contact
            cur_rows = scan.row_of(idx)
            cc, rows = scan(crit_normals, touching, cur_rows)
            if cc.size:
                dd = _candidate_distances(P, sums_cat, tables.sums_t, rows, cur_rows, cc, k)
                for pos in _by_distance(dd):
                    c = int(cc[pos])
                    j = int(rows[pos]) - scan.offset_of[c]
                    trial_key = contacts.replaced_key(key, idx, c, j)
                    if trial_key not in walk.visited:
                        best, step = idx.copy(), (c, j)
                        best[c] = j
                        break
        how = "step"
        if best is None:
            how = "restart"
            best = walk.restart(random_grasp, key_of)
        idx = best

    if compute_quality is False:  # asked not to: NaN (improve is 0, checked above)
        return SearchResult(Grasp(list(zip(links.tolist(), idx.tolist()))), initial, np.nan, np.nan, walk.it, walk.restarts, 0,
                            time.perf_counter() - t0, walk.distances, seed, counts, tuple(path))
    q_fc = float(be.quality(cs, tol, F).quality)
    idx, q, rounds = _improve(be, contacts, idx, links, prims, q_fc, improve, improve_candidates, tol, reach)
    grasp = Grasp(list(zip(links.tolist(), idx.tolist())))
    return SearchResult(grasp, initial, q, q_fc, walk.it, walk.restarts, rounds, time.perf_counter() - t0,
                        walk.distances, seed, counts, tuple(path))


def _by_distance(dd: np.ndarray):
    """The indices of ``dd`` in ``np.argsort(dd, kind="stable")`` order, the first one without sorting.

    The first is ``dd.argmin()`` (the first smallest) unless ``dd`` holds a
    NaN, which ``argmin`` returns and the sort puts last; the sort is made
    only when the caller asks for a second index.
    """
    first = int(dd.argmin())
    if dd[first] == dd[first]:  # not NaN, so no NaN in dd: the stable order starts with the first smallest
        yield first
        yield from np.argsort(dd, kind="stable")[1:].tolist()
    else:
        yield from np.argsort(dd, kind="stable").tolist()


#: Largest dimension whose row sums numpy adds one after the other, as it adds rows (:func:`_candidate_distances`).
SEQUENTIAL_SUM_MAX = 7


def _candidate_distances(P, sums_cat, sums_t, rows, cur_rows, cc, k: int) -> np.ndarray:
    """``‖newP‖`` ``(n,)`` of each candidate: ``newP = P + (sums_cat[rows] - sums_cat[cur_rows[cc]]) / (2k)``.

    The numbers of ``np.linalg.norm(newP, axis=1)`` (the sum of squares by
    ``np.add.reduce(newP * newP, axis=1)``, then its square root).  Up to
    :data:`SEQUENTIAL_SUM_MAX` coordinates numpy adds a row's ``d`` squares
    left to right, the order in which it adds the rows of the transposed
    ``(d, n)`` array, which is laid out with the candidates along rows
    (``sums_t`` is ``sums_cat.T``, contiguous): there every operation runs
    over ``n`` numbers at a time instead of ``d``.  Wider rows are summed
    pairwise: the ``(n, d)`` layout is kept.
    """
    d = P.shape[0]
    if d <= SEQUENTIAL_SUM_MAX:
        D = sums_t.take(rows, axis=1)  # (d, n)
        D -= sums_t.take(cur_rows, axis=1).take(cc, axis=1)
        D /= 2 * k
        D += P[:, None]
        D *= D
        dd = np.add.reduce(D, axis=0)
    else:
        D = sums_cat.take(rows, axis=0)  # (n, d)
        D -= sums_cat.take(cur_rows, axis=0).take(cc, axis=0)
        D /= 2 * k
        D += P
        D *= D
        dd = np.add.reduce(D, axis=1)
    return np.sqrt(dd, out=dd)


def _check_layout_rank(prims, reach, counts, mu: float) -> None:
    """Refuse a contact layout whose wrenches can never span the wrench space.

    The wrenches of contacts on link ``i`` lie in the span ``V_i`` of all of
    that link's primitive wrenches (dimension ≤ 3), and ``c_i`` contacts give
    at most ``2 c_i`` of its directions (``c_i`` when frictionless).  Stacking ``min(2 c_i, dim V_i)``
    generic directions of each ``V_i`` gives the largest rank any grasp with
    this layout can reach; below ``d`` no grasp can be force closure.
    """
    d = next(p for p in prims if p is not None).shape[2]
    gen = np.random.default_rng(12345)
    used = [prims[i][reach[i]].reshape(-1, d) for i, c in enumerate(counts) if c]
    scales = column_scales(np.concatenate(used))  # rank is invariant under this diagonal map
    rows = []
    for i, c in enumerate(counts):
        if c == 0:
            continue
        P = prims[i][reach[i]].reshape(-1, d) / scales
        r, V = numerical_span(P, DEFAULT.rank_rtol)
        take = min(distinct_primitives(c, mu), r)
        if take:
            rows.append(gen.normal(size=(take, r)) @ V[:, :r].T)
    if not rows:
        rank = 0
    else:
        M = np.concatenate(rows)
        M = M / np.linalg.norm(M, axis=1, keepdims=True)
        rank = numerical_rank(M, DEFAULT.rank_rtol)
    if rank < d:
        raise InputError(f"the contact layout {list(counts)} can never be force closure: their primitive wrenches span"
                         f" at most {rank} of the {d} dimensions of the wrench space (put contacts on more links)",
                         field="contacts_per_link")


def _cached_tables(cache: dict | None, key: tuple, build):
    """``cache[key]``, built by ``build()`` the first time (every time without a cache)."""
    if cache is None:
        return build()
    tables = cache.get(key)
    if tables is None:
        tables = cache[key] = build()
    return tables


class _SearchTables:
    """What every search with one layout on one object, basis and friction reads, computed once (read-only).

    For each link ``i`` that carries contacts (``counts[i] > 0``; None for
    the others, which a search never reads): ``reach[i]`` ``(m_i,)`` bool
    and ``pool[i]`` (its indices), ``prims[i]`` ``(m_i, 2, d)``, ``sums[i]``
    and ``means[i]`` ``(m_i, d)`` (sum and mean of each point's two
    primitives); ``n_pool`` ``(n,)`` (0 for links without contacts);
    ``sums_cat`` stacks the ``sums``, link ``i`` from row ``offsets[i]``;
    ``sums_t`` is ``sums_cat.T`` ``(d, M)`` (contiguous); ``pool_cat``
    stacks the ``pool``, link ``i``'s from ``pool_start[i]``;
    ``scan`` the layout's :class:`_CandidateScan`.
    """

    def __init__(self, obj, basis, mu, counts):
        used = [i for i, c in enumerate(counts) if c]
        n = obj.n_links
        self.reach, self.prims, self.sums, self.means, self.pool = ([None] * n for _ in range(5))
        offsets, pool_start, n_pool = [0] * n, [0] * n, [0] * n
        _, prims, stacked = link_tables(obj, used, basis, mu)  # (all used links at once on a new object)
        if stacked is not None:  # = p[:, 0] + p[:, 1] of each link's p (a sum of two is exact in either order)
            self.sums_cat = stacked[:, 0] + stacked[:, 1]
        else:
            self.sums_cat = np.concatenate([p[:, 0] + p[:, 1] for p in prims])
        rows = 0
        for i, p in zip(used, prims):
            self.reach[i] = r = obj.reachable(i)
            self.prims[i] = p
            self.sums[i] = s = self.sums_cat[rows:rows + r.size]  # = p.sum(axis=1)
            self.means[i] = 0.5 * s  # (a new array per link: the candidate products read it)
            self.pool[i] = q = np.flatnonzero(r)
            offsets[i], pool_start[i], n_pool[i] = rows, sum(n_pool), q.size
            rows += r.size
        self.n_pool = np.array(n_pool)
        self.offsets = np.array(offsets)
        self.pool_start = np.array(pool_start)
        self.pool_cat = np.concatenate([self.pool[i] for i in used])
        self.sums_t = np.ascontiguousarray(self.sums_cat.T)  # (d, M)
        for a in (*self.reach, *self.sums, *self.means, *self.pool, self.n_pool, self.offsets, self.pool_start,
                  self.sums_cat, self.pool_cat, self.sums_t):
            if a is not None:
                a.setflags(write=False)
        self.scan = _CandidateScan(self, counts)


class _CandidateScan:
    """The candidates of a search step (step 2 of the paper's rule), gathered for every contact at once.

    ``scan(crit_normals, touching, cur_rows)`` with the critical facets'
    normals ``(r, d)`` (sign already chosen: a candidate has ``a · w̄ > 0``),
    which of them touch each contact, ``touching`` ``(r, k)``, and the
    stacked rows of the grasp's contacts ``cur_rows`` ``(k,)``
    (:meth:`row_of`) returns ``(cc, rows)``: contact ``cc[i]`` may move to
    the sample in row ``rows[i]`` of the stacked link tables (``sums_cat``;
    contact ``c``'s link starts at row ``offset_of[c]``).  A candidate of
    contact ``c`` on link ``l`` is a reachable sample of ``l`` that no
    contact of ``l`` holds, whose mean primitive wrench ``w̄`` has
    ``a_f · w̄ > 0`` for a critical facet ``f`` touching ``c``.  Order:
    contact by contact, then by boundary index (that of a scan one contact
    at a time).  The products are made one contact at a time (their rounding
    depends on the product's shape, see ``__call__``); the masks (reachable,
    held) and the gathering, for all contacts at once.
    """

    def __init__(self, tables: _SearchTables, counts):
        self.means = tables.means
        self.links = [i for i, c in enumerate(counts) for _ in range(c)]
        self.offset_of = [int(tables.offsets[i]) for i in self.links]  # first stacked row of each contact's link
        self.offsets_k = np.array(self.offset_of)
        self.sizes = [tables.means[i].shape[0] for i in self.links]
        k, M = len(self.links), tables.sums_cat.shape[0]
        self.allowed = np.zeros((k, M), dtype=bool)  # (k, M): the reachable samples of each contact's link
        for c, l in enumerate(self.links):
            o = self.offset_of[c]
            self.allowed[c, o:o + self.sizes[c]] = tables.reach[l]
        pairs = [(a, b) for a in range(k) for b in range(k) if self.links[a] == self.links[b]]  # contacts on one link
        self.held_by = np.array([a for a, _ in pairs], dtype=np.intp)
        self.held_for = np.array([b for _, b in pairs], dtype=np.intp)
        for a in (self.offsets_k, self.allowed, self.held_by, self.held_for):
            a.setflags(write=False)

    def row_of(self, idx: np.ndarray) -> np.ndarray:
        """Stacked rows ``(k,)`` of the grasp's contacts."""
        return self.offsets_k + idx

    def __call__(self, crit_normals: np.ndarray, touching: np.ndarray, cur_rows: np.ndarray) -> tuple:
        sel = np.zeros(self.allowed.shape, dtype=bool)
        done: dict = {}  # (link, its contact's critical facets) -> (contact, row) already scanned
        cols = touching.T  # (k, r)
        for c in cols.any(axis=1).nonzero()[0].tolist():
            o, m = self.offset_of[c], self.sizes[c]
            mine = cols[c]
            key = (self.links[c], mine.tobytes())
            if key in done:  # another contact of this link with the same facets: the same product, the same row
                sel[c, o:o + m] = sel[done[key], o:o + m]
                continue
            done[key] = c
            # One product per contact with its own facets, as in a scan one contact at a time: a mean wrench on a
            # hyperplane through the origin (a facet normal with only rounding noise on the coordinates this
            # link's wrenches use) gives ±1e-17 or 0 depending on the product's shape, so the shapes, hence the
            # candidates, stay those of the paper's scan.
            beyond = self.means[key[0]] @ crit_normals[mine].T > 0  # (m_l, r_c)
            sel[c, o:o + m] = beyond.any(axis=1) if beyond.shape[1] > 1 else beyond[:, 0]
        sel &= self.allowed
        sel[self.held_for, cur_rows[self.held_by]] = False  # never two contacts on one point (nor the contact's own)
        return sel.nonzero()


class _ContactSets:
    """Contact sets of grasps ``idx`` (one boundary index per contact, contacts grouped by link).

    Slices the per-link force maps and primitive wrenches (computed once per
    object, see :func:`icr_opt.wrench.link_wrench_maps`) instead of
    recomputing them at every step.
    """

    def __init__(self, obj, counts, basis, mu, prims):
        self.maps = [link_wrench_maps(obj, i, basis) if c else None for i, c in enumerate(counts)]
        self.prims = prims
        counts = [int(c) for c in counts]
        ends = list(itertools.accumulate(counts))
        self.blocks = [(i, e - c, e) for i, (c, e) in enumerate(zip(counts, ends)) if c]
        self.mu = np.full(ends[-1] if ends else 0, float(mu))
        self.link_of = [i for i, c in enumerate(counts) for _ in range(c)]
        # which block (position in the key) each contact is in
        self.block_of = [pos for pos, (_, a, b) in enumerate(self.blocks) for _ in range(b - a)]

    def __call__(self, idx: np.ndarray) -> ContactSet:
        G = np.concatenate([self.maps[i][idx[a:b]] for i, a, b in self.blocks], axis=0)  # (k, d, 2)
        P = np.concatenate([self.prims[i][idx[a:b]] for i, a, b in self.blocks], axis=0)  # (k, 2, d)
        return ContactSet.with_primitives(G, self.mu, P)

    def replaced(self, cs: ContactSet, c: int, j: int) -> ContactSet:
        """``cs`` (of a grasp) with contact ``c`` moved to index ``j`` of its link: the arrays ``__call__`` builds."""
        i = self.link_of[c]
        G, P = cs.G.copy(), cs.primitives.copy()
        G[c] = self.maps[i][j]
        P[c] = self.prims[i][j]
        return ContactSet.with_primitives(G, self.mu, P)

    def key(self, idx: np.ndarray) -> tuple:
        """A grasp's identity regardless of the order of contacts on one link."""
        return tuple(tuple(sorted(idx[a:b].tolist())) for _, a, b in self.blocks)

    def replaced_key(self, key: tuple, idx: np.ndarray, c: int, j: int) -> tuple:
        """:meth:`key` of ``idx`` with contact ``c`` moved to ``j``, from the key of ``idx`` (one block re-sorted)."""
        pos = self.block_of[c]
        _, a, b = self.blocks[pos]
        block = idx[a:b].tolist()
        block[c - a] = j
        return key[:pos] + (tuple(sorted(block)),) + key[pos + 1:]
