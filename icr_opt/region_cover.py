"""Region sets certified by a cover: zone-rule sub-boxes plus direct certification of the rest (issue 23).

A set of regions is a *box* of contact positions: one arc per contact
(docs/optimal_regions.md).  The zone rule proves a box valid from one grasp's
hull — a sufficient condition, so the largest box of valid grasps is often
larger than every grasp's zone-rule regions.  :class:`BoxCover` proves a box
valid by a **cover**: every grasp of the box either lies in the zone-rule box
of some grasp evaluated on the way (the guarantee of docs/concepts.md §7), or
is certified directly by :func:`icr_opt.batch.certify_many` (force closure
with ``Q ≥ q``).  A solver failure, or a grasp whose quality lies within
rounding of ``q``, leaves the box *not* certified; it is never a verdict.

Two uses, both in :func:`icr_opt.optimize.solve` with ``cover=True``:

* :meth:`BoxCover.grow` extends a certified box one sample at a time on one
  side (the smallest arc first); only the new *slab* of grasps (the new sample
  times the other arcs) needs a proof, which is what makes it cheap;
* :meth:`BoxCover.certify_box` tries a whole box, the one the upper bound
  comes from (:class:`~icr_opt.region_bound.ObstacleLattice` witnesses): when
  it is valid the bound is met.

Every grasp proven invalid on the way is an obstacle of the bound.  Arcs of
contacts on one link may overlap; then the grasps with two contacts on one
sample are certified too (``verify`` draws them), so a cover proves a little
more than the benchmark's definition of a valid box asks.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from .errors import IcrError
from .grasp import Grasp
from .icr_regions import make_region
from .optimize_bound import _judge, is_obstacle
from .region_bound import box_arcs

__all__ = ["BoxCover", "COVER_CHUNK", "COVER_MAX_DIRECT", "COVER_MAX_GRID", "COVER_ZONE_TRIES", "CERTIFIED_BY"]

#: Grasps per :func:`~icr_opt.batch.certify_many` call of a direct certification (one call proves a chunk or
#: stops at its first invalid grasp).
COVER_CHUNK = 1024

#: Most grasps one slab or box may leave to direct certification (else it is not certified: too costly).
COVER_MAX_DIRECT = 20_000

#: Most grasps of a slab or box that are listed at all (a larger one is not tried).
COVER_MAX_GRID = 400_000

#: Grasps of a slab or box whose zone-rule boxes are added to the cover before what is left is certified
#: directly (each try costs one ``compute_icrs``; it is made only while more than ``COVER_CHUNK`` grasps are left).
COVER_ZONE_TRIES = 6

#: Witness boxes of the bound tried per round of :meth:`BoxCover.step` (the bound is brought up to date between
#: two tries, within :data:`COVER_VISITS_PER_STEP`).
COVER_WITNESS_TRIES = 8

#: Work allowed to the cover's bound updates per move of the climb: lattice cells read (times the contacts), as
#: ``OPTIMIZE_VISITS_PER_STEP`` for the probes (a count, so a run is the same on every machine).
COVER_VISITS_PER_STEP = 2_000_000

#: The ``certified_by`` values of a result: the zone rule of its own grasp alone, or a cover.
CERTIFIED_BY = ("zones", "zones+enumeration")


class BoxCover:
    """Zone-rule boxes seen so far and the direct certifications that complete them into larger valid boxes.

    Parameters
    ----------
    obj : ArticulatedObject
        A 2D object (contours).
    links : sequence of int, shape (k,)
        The link of each contact; boxes and grasps use this contact order.
    q : float
        The threshold every grasp of a certified box meets.
    judge_kw : dict
        ``backend``, ``basis``, ``mu``, ``tol``, ``cone_edges`` for :func:`~icr_opt.batch.certify_many`.
    zones : callable
        ``zones(pairs) -> IcrResult`` at threshold ``q`` (raises :class:`~icr_opt.errors.IcrError` when the grasp
        has none): the zone rule of one grasp.
    tracker : BoundTracker, optional
        Receives every proven verdict (obstacles of the bound).
    perms : list of list of int
        Column orders that give the same grasp (contacts of one link swapped), identity included.
    """

    def __init__(self, obj, links, q: float, judge_kw: dict, zones, tracker=None, perms=None):
        self.obj = obj
        self.links = np.asarray(links, dtype=int)
        self.k = self.links.size
        self.n = [obj.links[int(link)].size for link in self.links]
        self.reach = [np.asarray(obj.reachable(int(link)), dtype=bool) for link in self.links]
        self.q = float(q)
        self.judge_kw = judge_kw
        self.zones = zones
        self.tracker = tracker
        self.perms = perms or [list(range(self.k))]
        self.boxes = []  # zone-rule boxes: one bool mask per contact, shape (n_c,)
        self.direct = 0  # grasps certified directly so far (every call)
        self.zone_tries = 0
        self._certified = {}  # id(result) -> (result, grasps certified directly for its box)
        self._grown = {}  # id(result) -> result: boxes already grown as far as they go
        self._tried = set()  # witness boxes already tried
        self.visits = 0  # lattice cells read by the cover's own bound updates (times the contacts)

    # -- zone-rule boxes ---------------------------------------------------------------------------------------

    def aligned(self, res):
        """The contact order of ``res`` mapped to this cover's: ``p`` with ``res`` contact ``p[c]`` on link ``links[c]``
        (None when the layouts differ)."""
        own = [int(r.link) for r in res.regions]
        p, used = [], set()
        for link in self.links.tolist():
            j = next((j for j, l in enumerate(own) if l == link and j not in used), None)
            if j is None:
                return None
            used.add(j)
            p.append(j)
        return p if len(p) == len(own) else None

    def add_result(self, res) -> None:
        """Add the zone-rule box of one evaluated grasp's regions (empty regions add nothing)."""
        p = self.aligned(res)
        if p is None or any(res.regions[j].size == 0 for j in p):
            return
        masks = []
        for c, j in enumerate(p):
            m = np.zeros(self.n[c], dtype=bool)
            m[res.regions[j].indices] = True
            masks.append(m)
        self.boxes.append(masks)

    def covered(self, G: np.ndarray, boxes=None) -> np.ndarray:
        """``(B,)`` bool: grasp ``G[b]`` (contacts in this cover's order) lies in some zone-rule box."""
        out = np.zeros(G.shape[0], dtype=bool)
        for masks in self.boxes if boxes is None else boxes:
            for order in self.perms:
                rest = ~out
                if not rest.any():
                    return out
                inside = np.ones(int(rest.sum()), dtype=bool)
                for c in range(self.k):
                    inside &= masks[c][G[rest, order[c]]]
                out[np.flatnonzero(rest)[inside]] = True
        return out

    # -- certification -----------------------------------------------------------------------------------------

    def certify(self, G: np.ndarray, rng, deadline: float) -> int | None:
        """Prove every grasp of ``G`` (shape (B, k), this cover's order) FC with ``Q ≥ q``.

        Returns
        -------
        int or None
            Grasps certified directly when all are proven valid; None when some grasp is proven invalid (it is
            recorded as an obstacle), undecided, too many are left, or the deadline passed.
        """
        if G.shape[0] == 0:
            return 0
        boxes = [m for m in self.boxes if all(m[c][np.unique(G[:, c])].any() for c in range(self.k))]
        left = G[~self.covered(G, boxes)]
        tries = 0
        while left.shape[0] > COVER_CHUNK and tries < COVER_ZONE_TRIES and time.perf_counter() < deadline:
            tries += 1
            self.zone_tries += 1
            row = left[rng.integers(left.shape[0])]
            try:
                res = self.zones(list(zip(self.links.tolist(), row.tolist())))
            except IcrError as exc:
                if self.tracker is not None:
                    self.tracker.record(list(zip(self.links.tolist(), row.tolist())), is_obstacle(exc))
                if is_obstacle(exc):
                    return None
                break  # no zones from this grasp: certify what is left directly
            before = len(self.boxes)
            self.add_result(res)
            if len(self.boxes) > before:
                left = left[~self.covered(left, self.boxes[before:])]
        if left.shape[0] > COVER_MAX_DIRECT:
            return None
        left = left[rng.permutation(left.shape[0])]  # an invalid grasp is found early, wherever it is
        for i in range(0, left.shape[0], COVER_CHUNK):
            if time.perf_counter() >= deadline:
                return None
            chunk = left[i:i + COVER_CHUNK]
            pairs = np.stack([np.broadcast_to(self.links, chunk.shape), chunk], axis=-1)
            verdict = _judge(self.obj, pairs, self.q, self.judge_kw)
            if verdict is None:  # a solver failure: no verdict, the box is simply not certified
                return None
            valid, invalid, _ = verdict
            self.direct += chunk.shape[0]
            if self.tracker is not None:
                self.tracker.lattice.add(chunk, invalid)
            if not valid.all():
                return None
        return int(left.shape[0])

    def _grid(self, box, fixed=None):
        """Every grasp of ``box`` (``(start, size)`` per contact), contact ``fixed[0]`` at sample ``fixed[1]``
        when given; None when there are more than :data:`COVER_MAX_GRID`."""
        axes = [(start + np.arange(size)) % n for (start, size), n in zip(box, self.n)]
        if fixed is not None:
            axes[fixed[0]] = np.array([fixed[1]])
        if np.prod([float(a.size) for a in axes]) > COVER_MAX_GRID:
            return None
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, self.k)

    def _fits(self, box, c: int, j: int) -> bool:
        """May arc ``c`` of ``box`` take sample ``j``: reachable, and the arc is not the whole contour yet."""
        return box[c][1] < self.n[c] - 1 and bool(self.reach[c][j])

    def reachable(self, box) -> bool:
        """Every sample of ``box`` is reachable."""
        return all(self.reach[c][(start + np.arange(size)) % self.n[c]].all() for c, (start, size) in enumerate(box))

    def grow(self, box, rng, deadline: float) -> tuple:
        """Extend a certified ``box`` one sample at a time, the shortest arc first, while the new slab is proven.

        Returns
        -------
        (box, direct)
            The largest box reached and the grasps certified directly for it.
        """
        box = [tuple(side) for side in box]
        frozen = set()
        direct = 0
        while time.perf_counter() < deadline:
            arcs = box_arcs(self.obj, self.links, box)
            open_ = [c for c in np.argsort(arcs, kind="stable").tolist()
                     if (c, 1) not in frozen or (c, -1) not in frozen]
            if not open_:
                break
            c = open_[0]
            for d in (1, -1):
                if (c, d) in frozen:
                    continue
                start, size = box[c]
                j = (start + size) % self.n[c] if d == 1 else (start - 1) % self.n[c]
                slab = self._grid(box, (c, j)) if self._fits(box, c, j) else None
                got = None if slab is None else self.certify(slab, rng, deadline)
                if got is None:
                    frozen.add((c, d))
                    continue
                direct += got
                box[c] = (start, size + 1) if d == 1 else (j, size + 1)
                break
        return tuple(box), direct

    def certify_box(self, box, rng, deadline: float) -> int | None:
        """Prove every grasp of ``box`` valid (:meth:`certify`); None when not proven."""
        if not self.reachable(box):
            return None
        G = self._grid(box)
        return None if G is None else self.certify(G, rng, deadline)

    def step(self, best, floor: float, objective: str, rng, deadline: float, moves: int = 0) -> list:
        """One round of the optimizer: grow the box of ``best`` (once per result), then try the bound's witness
        boxes whose value beats ``floor`` (the objective's first measure of ``best``), up to
        :data:`COVER_WITNESS_TRIES` of them, the bound brought up to date between two tries while the cover's
        work is within ``moves`` times :data:`COVER_VISITS_PER_STEP`.

        Returns
        -------
        list of IcrResult
            New certified region sets (:meth:`result`), possibly empty.
        """
        out = []
        if id(best) not in self._grown:
            self._grown[id(best)] = best
            box = self.box_of(best)
            if box is not None and self.reachable(box):
                grown, direct = self.grow(box, rng, deadline)
                if grown != box:
                    res = self.result(best, grown, self.certified_by(best)[1] + direct)
                    self._grown[id(res)] = res
                    out.append(res)
        tries = 0
        while self.tracker is not None and tries < COVER_WITNESS_TRIES and time.perf_counter() < deadline:
            lattice = self.tracker.lattice
            if self.visits <= COVER_VISITS_PER_STEP * moves:
                before = lattice.visits
                self.tracker.bound(refresh=True)
                self.visits += lattice.visits - before
            fresh = [wb for wb in lattice.witnesses if wb and tuple(wb) not in self._tried]
            if not fresh:
                break
            wb = fresh[0]
            self._tried.add(tuple(wb))
            arcs = box_arcs(self.obj, self.links, wb)
            if (sum(arcs) if objective == "total" else min(arcs)) <= floor:
                continue
            tries += 1
            got = self.certify_box(wb, rng, deadline)
            if got is None:
                continue
            centre = [(int(link), int((start + (size - 1) // 2) % n))
                      for link, (start, size), n in zip(self.links, wb, self.n)]
            try:
                base = self.zones(centre)
            except IcrError:  # proven valid above; a solver failure here just skips the box
                continue
            grown, direct = self.grow(wb, rng, deadline)
            res = self.result(base, grown, got + direct)
            self._grown[id(res)] = res
            out.append(res)
            break
        return out

    # -- results -----------------------------------------------------------------------------------------------

    def result(self, base, box, direct: int):
        """``base`` (an IcrResult whose grasp lies in ``box``) with ``box`` as its regions, contacts in this cover's
        order; remembered with ``direct`` (see :meth:`certified_by`)."""
        p = self.aligned(base)
        pairs = [base.grasp.pairs()[j] for j in p]
        regions = []
        for c, (start, size) in enumerate(box):
            idx = (start + np.arange(size)) % self.n[c]
            regions.append(make_region(self.obj, int(self.links[c]), int(pairs[c][1]), np.sort(idx), int(start),
                                       int(idx[-1])))
        zones = [base.n_zones[j] for j in p] if len(base.n_zones) == len(p) else list(base.n_zones)
        out = replace(base, grasp=Grasp(pairs), regions=tuple(regions), n_zones=zones)
        self._certified[id(out)] = (out, int(direct))
        return out

    def box_of(self, res) -> tuple | None:
        """The regions of ``res`` as a box in this cover's order (None for an empty region or another layout)."""
        p = self.aligned(res)
        if p is None or any(res.regions[j].size == 0 for j in p):
            return None
        return tuple((int(res.regions[j].start), int(res.regions[j].size)) for j in p)

    def certified_by(self, res) -> tuple:
        """``(how, direct)``: ``"zones"`` for a result of the zone rule alone, ``"zones+enumeration"`` with the
        grasps certified directly for a result of :meth:`result` (:data:`CERTIFIED_BY`)."""
        entry = self._certified.get(id(res))
        if entry is None or entry[0] is not res:
            return CERTIFIED_BY[0], 0
        return CERTIFIED_BY[1], entry[1]
