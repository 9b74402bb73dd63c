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
from collections import deque
from dataclasses import replace

import numpy as np

from .errors import IcrError
from .grasp import Grasp
from .icr_regions import make_region
from .optimize_bound import _judge, is_obstacle
from .region_bound import box_arcs, box_centre

__all__ = ["BoxCover", "COVER_CHUNK", "COVER_MAX_DIRECT", "COVER_MAX_GRID", "COVER_ZONE_TRIES", "COVER_GROW_PER_ROUND",
           "CERTIFIED_BY"]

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

#: Grasps certified directly per round while growing a box (checked between slabs): the growth of a large box
#: goes on over several rounds, so the climb keeps its share of the budget.
COVER_GROW_PER_ROUND = 2048

#: Work allowed to growing per move of the climb, in grasps certified directly (a zone try counts
#: :data:`COVER_ZONE_TRY_WORK`): measured, one grasp's ``compute_icrs`` costs about as much as 25 grasps certified
#: by ``certify_many`` (paper_ex4), so growth and climb share the budget about equally where each move evaluates a
#: grasp.  A count, so a run is the same on every machine.
COVER_GROW_PER_STEP = 25
COVER_ZONE_TRY_WORK = 25

#: Sideways moves of a box walk (:meth:`BoxCover.perturb`) per round once every side of its box is frozen.
COVER_WALK_MOVES = 8

#: Work allowed to a box walk's sideways moves per move of the climb, in the unit of :data:`COVER_GROW_PER_STEP`: once
#: every side of its box is frozen the walk goes on only while the growth's work so far is within this (smaller)
#: allowance, so the bound's witness boxes and the climb keep most of the budget.
COVER_WALK_PER_STEP = 12

#: Sideways moves of a box walk without a gain before it starts again: every other time from the box of the best
#: region set, else from the zone-rule box of one of the last :data:`COVER_WALK_SEEDS` grasps evaluated.
COVER_WALK_RESET = 24
COVER_WALK_SEEDS = 32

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
        self.recent = deque(maxlen=COVER_WALK_SEEDS)  # the last zone-rule boxes, as (start, size) per contact
        self.direct = 0  # grasps certified directly so far (every call)
        self.zone_tries = 0
        self._certified = {}  # id(result) -> (result, grasps certified directly for its box)
        self._growing = None  # (result, its box, frozen sides, grasps certified directly): the growth under way
        self._tried = set()  # witness boxes already tried
        self.visits = 0  # lattice cells read by the cover's own bound updates (times the contacts)
        self.grow_work = 0  # grasps certified directly while growing, plus COVER_ZONE_TRY_WORK per zone try
        self.best_valid = None  # the valid grasp of highest Q of the last direct certification (pairs)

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
        self.recent.append(tuple((int(res.regions[j].start), int(res.regions[j].size)) for j in p))

    def covered(self, axes, boxes=None) -> np.ndarray:
        """Which grasps of the grid ``axes`` lie in some zone-rule box.

        Parameters
        ----------
        axes : list of ndarray of int
            Sample indices of each contact (this cover's order): the grid is their product.
        boxes : list, optional
            Zone-rule boxes to use (default: all).

        Returns
        -------
        ndarray of bool, shape ``tuple(a.size for a in axes)``
        """
        shape = tuple(a.size for a in axes)
        out = np.zeros(shape, dtype=bool)
        for masks in self.boxes if boxes is None else boxes:
            for order in self.perms:  # grasp g lies in the box when g[order[c]] is in arc c for every c
                inside = [None] * self.k
                for c in range(self.k):
                    inside[order[c]] = masks[c][axes[order[c]]]
                if not all(m.any() for m in inside):
                    continue
                part = inside[0].reshape((-1,) + (1,) * (self.k - 1))
                for d in range(1, self.k):
                    part = part & inside[d].reshape((1,) * d + (-1,) + (1,) * (self.k - d - 1))
                out |= part
        return out

    # -- certification -----------------------------------------------------------------------------------------

    def uncovered(self, axes, rng, deadline: float, probe_first: bool = False):
        """The grasps of the grid ``axes`` (one array of sample indices per contact, this cover's order) that no
        zone-rule box covers and are still to be certified, in random order (an invalid grasp is then found early,
        wherever it is).

        With ``probe_first`` (whole boxes, which are often far from valid), when more than :data:`COVER_CHUNK` are
        uncovered a random chunk of them is certified first (a box far from valid fails there, with all its invalid
        grasps as obstacles); then up to :data:`COVER_ZONE_TRIES` grasps of the rest add their own zone-rule boxes
        (a growth's slab, next to a valid box, is mostly covered that way).

        Returns
        -------
        (ndarray of int, shape (B, k), int) or None
            The grasps left and the grasps certified directly here; None when a grasp was proven invalid (it is
            recorded as an obstacle), the grid has more than :data:`COVER_MAX_GRID` grasps, or more than
            :data:`COVER_MAX_DIRECT` are left.
        """
        axes = [np.asarray(a, dtype=np.int64) for a in axes]
        if np.prod([float(a.size) for a in axes]) > COVER_MAX_GRID:
            return None
        cov = self.covered(axes)

        def left_over():
            idx = np.flatnonzero(~cov.ravel())
            return np.stack([a[i] for a, i in zip(axes, np.unravel_index(idx, cov.shape))], axis=-1)

        left = left_over()
        done = 0
        if probe_first and left.shape[0] > COVER_CHUNK:
            first = rng.choice(left.shape[0], size=COVER_CHUNK, replace=False)
            if not self.check(left[first]):
                return None
            done = COVER_CHUNK
            cov[np.unravel_index(np.flatnonzero(~cov.ravel())[first], cov.shape)] = True  # proven: as covered
            left = left_over()
        tries = 0
        while left.shape[0] > COVER_CHUNK and tries < COVER_ZONE_TRIES and time.perf_counter() < deadline:
            tries += 1
            self.zone_tries += 1
            pairs = list(zip(self.links.tolist(), left[rng.integers(left.shape[0])].tolist()))
            try:
                res = self.zones(pairs)
            except IcrError as exc:
                if self.tracker is not None:
                    self.tracker.record(pairs, is_obstacle(exc))
                if is_obstacle(exc):
                    return None
                break  # no zones from this grasp: certify what is left directly
            before = len(self.boxes)
            self.add_result(res)
            if len(self.boxes) > before:
                cov |= self.covered(axes, self.boxes[before:])
                left = left_over()
        if left.shape[0] > COVER_MAX_DIRECT:
            return None
        return left[rng.permutation(left.shape[0])], done

    def check(self, grasps: np.ndarray) -> bool:
        """Certify ``grasps`` (shape (B, k), this cover's order) in one :func:`~icr_opt.batch.certify_many` call:
        True when every one is proven FC with ``Q ≥ q``; the proven invalid ones become obstacles.  False also
        when a solver failed (no verdict)."""
        pairs = np.stack([np.broadcast_to(self.links, grasps.shape), grasps], axis=-1)
        verdict = _judge(self.obj, pairs, self.q, self.judge_kw)
        if verdict is None:
            return False
        valid, invalid, Q = verdict
        self.direct += grasps.shape[0]
        self.best_valid = None
        if valid.any():
            row = grasps[np.flatnonzero(valid)[np.argmax(Q[valid])]]
            self.best_valid = list(zip(self.links.tolist(), row.tolist()))
        if self.tracker is not None:
            self.tracker.lattice.add(grasps, invalid)
        return bool(valid.all())

    def certify(self, axes, rng, deadline: float, probe_first: bool = False) -> int | None:
        """Prove every grasp of the grid ``axes`` FC with ``Q ≥ q`` (:meth:`uncovered`, then :meth:`check` in chunks
        of :data:`COVER_CHUNK`).

        Returns
        -------
        int or None
            Grasps certified directly when all are proven valid; None when some grasp is proven invalid, undecided,
            too many are left, or the deadline passed.
        """
        got = self.uncovered(axes, rng, deadline, probe_first)
        if got is None:
            return None
        left, done = got
        for i in range(0, left.shape[0], COVER_CHUNK):
            if time.perf_counter() >= deadline or not self.check(left[i:i + COVER_CHUNK]):
                return None
        return int(left.shape[0]) + done

    def _axes(self, box, fixed=None) -> list:
        """The sample indices of each arc of ``box`` (``(start, size)`` per contact), contact ``fixed[0]`` at the
        single sample ``fixed[1]`` when given: the grid of the box's grasps, or of one slab."""
        axes = [(start + np.arange(size)) % n for (start, size), n in zip(box, self.n)]
        if fixed is not None:
            axes[fixed[0]] = np.array([fixed[1]])
        return axes

    def _fits(self, box, c: int, j: int) -> bool:
        """May arc ``c`` of ``box`` take sample ``j``: reachable, and the arc is not the whole contour yet."""
        return box[c][1] < self.n[c] - 1 and bool(self.reach[c][j])

    def reachable(self, box) -> bool:
        """Every sample of ``box`` is reachable."""
        return all(self.reach[c][(start + np.arange(size)) % self.n[c]].all() for c, (start, size) in enumerate(box))

    def grow(self, box, rng, deadline: float, state=None, allowance: int | None = None) -> tuple:
        """Extend a certified ``box`` one sample at a time, the shortest arc first, while the new slab is proven.

        Parameters
        ----------
        state : dict, optional
            ``{"frozen": set of (contact, direction), "pending": None or (contact, direction, sample, grasps left)}``,
            updated in place, so that a growth stopped by ``allowance`` goes on where it stopped.  A side whose slab
            failed never grows again (a larger box's slab contains the smaller one's).
        allowance : int, optional
            Stop once this many grasps were certified directly (checked between chunks of :data:`COVER_CHUNK`);
            None: no limit.

        Returns
        -------
        (box, direct, done)
            The largest box reached, the grasps certified directly for it, and whether every side is frozen.
        """
        box = [tuple(side) for side in box]
        state = {"frozen": set(), "pending": None} if state is None else state
        frozen = state["frozen"]
        direct = 0
        while time.perf_counter() < deadline and (allowance is None or direct < allowance):
            if state["pending"] is None:
                arcs = box_arcs(self.obj, self.links, box)
                open_ = [(c, d) for c in np.argsort(arcs, kind="stable").tolist() for d in (1, -1)
                         if (c, d) not in frozen]
                if not open_:
                    return tuple(box), direct, True
                c, d = open_[0]
                start, size = box[c]
                j = (start + size) % self.n[c] if d == 1 else (start - 1) % self.n[c]
                got = self.uncovered(self._axes(box, (c, j)), rng, deadline) if self._fits(box, c, j) else None
                if got is None:
                    frozen.add((c, d))
                    continue
                left, done = got
                direct += done
                state["pending"] = (c, d, j, left)
            c, d, j, left = state["pending"]
            if left.shape[0]:
                if not self.check(left[:COVER_CHUNK]):
                    frozen.add((c, d))
                    state["pending"] = None
                    continue
                direct += min(COVER_CHUNK, left.shape[0])
                left = left[COVER_CHUNK:]
                state["pending"] = (c, d, j, left)
            if left.shape[0] == 0:  # the whole slab is proven: the side grows by one sample
                start, size = box[c]
                box[c] = (start, size + 1) if d == 1 else (j, size + 1)
                state["pending"] = None
        return tuple(box), direct, False

    def certify_box(self, box, rng, deadline: float) -> int | None:
        """Prove every grasp of ``box`` valid (:meth:`certify`); None when not proven.

        On a coarse lattice (stride > 1) the box's lattice grasps are certified first: only those can be obstacles
        of the bound, so a box that fails there moves the bound."""
        if not self.reachable(box):
            return None
        axes = self._axes(box)
        stride = 1 if self.tracker is None else self.tracker.lattice.stride
        if stride > 1:
            lattice = [a[a % stride == 0] for a in axes]
            if all(a.size for a in lattice):
                first = self.certify(lattice, rng, deadline, True)
                if first is None:
                    return None
                return None if (rest := self.certify(axes, rng, deadline, True)) is None else rest + first
        return self.certify(axes, rng, deadline, True)

    def step(self, best, floor: float, objective: str, rng, deadline: float, moves: int = 0) -> list:
        """One round of the optimizer: grow the box of ``best`` (by up to :data:`COVER_GROW_PER_ROUND` grasps
        certified directly, within ``moves`` times :data:`COVER_GROW_PER_STEP`; the growth goes on in the next
        round while the grown box stays the best), then try the bound's witness boxes whose value beats ``floor`` (the objective's first measure of ``best``), up to
        :data:`COVER_WITNESS_TRIES` of them, the bound brought up to date between two tries while the cover's
        work is within ``moves`` times :data:`COVER_VISITS_PER_STEP`.

        Returns
        -------
        list of IcrResult
            New certified region sets (:meth:`result`), possibly empty.
        """
        out = []
        if self._growing is None or self._growing[0] is not best:  # a new best: grow it from here
            box = self.box_of(best)
            ok = box is not None and self.reachable(box)
            self._growing = (best, box, {"frozen": set(), "pending": None}, self.certified_by(best)[1]) if ok else None
        if self._growing is not None and self.grow_work <= COVER_GROW_PER_STEP * moves:
            work = self.direct + COVER_ZONE_TRY_WORK * self.zone_tries
            res = self._walk(objective, rng, deadline, self.grow_work <= COVER_WALK_PER_STEP * moves)
            if res is not None:
                out.append(res)
            self.grow_work += self.direct + COVER_ZONE_TRY_WORK * self.zone_tries - work
        tries, seeded = 0, False
        while self.tracker is not None and tries < COVER_WITNESS_TRIES and time.perf_counter() < deadline:
            lattice = self.tracker.lattice
            small = [wb for wb in lattice.witnesses if wb and np.prod([float(z) for _, z in wb]) <= COVER_MAX_GRID]
            if (tries or small) and self.visits <= COVER_VISITS_PER_STEP * moves:  # witness boxes that can be tried:
                before = lattice.visits  # those of the bound brought up to date
                self.tracker.bound(refresh=True)
                self.visits += lattice.visits - before
                small = [wb for wb in lattice.witnesses
                         if wb and np.prod([float(z) for _, z in wb]) <= COVER_MAX_GRID]
            fresh = [wb for wb in small if tuple(wb) not in self._tried]
            if not fresh:
                break
            wb = fresh[0]
            self._tried.add(tuple(wb))
            arcs = box_arcs(self.obj, self.links, wb)
            if (sum(arcs) if objective == "total" else min(arcs)) <= floor:
                continue
            tries += 1
            got = self.certify_box(wb, rng, deadline)
            centre = box_centre(self.obj, self.links, wb)
            if got is None:
                if not seeded and self.best_valid is not None:  # the box is not valid: grow the zone-rule regions
                    seeded = True  # of the best valid grasp its certification met instead
                    out.extend(self._seed(self.best_valid, floor, objective, rng, deadline))
                continue
            try:
                base = self.zones(centre)
            except IcrError:  # proven valid above; a solver failure here just skips the box
                continue
            out.append(self.result(base, wb, got))  # grown in the next rounds if it becomes the best
            break
        return out

    def _walk(self, objective: str, rng, deadline: float, wander: bool = True):
        """One round of the box walk under way (``self._growing``): grow its box (:meth:`grow`); once every side is
        frozen, move sideways (:meth:`perturb`) and grow again, up to :data:`COVER_WALK_MOVES` sideways moves (none
        unless ``wander``).

        Returns
        -------
        IcrResult or None
            The box walked to, as a region set (:meth:`result`), when it beats the box the walk started from.
        """
        base, box, state, direct = self._growing
        state.setdefault("idle", 0)
        state.setdefault("resets", 0)
        home = self.box_of(base)
        out, spent, sideways = None, 0, 0
        while spent < COVER_GROW_PER_ROUND and time.perf_counter() < deadline:
            grown, more, done = self.grow(box, rng, deadline, state, COVER_GROW_PER_ROUND - spent)
            spent += more
            direct += more
            if _value(self.obj, self.links, grown, objective) > _value(self.obj, self.links, home, objective):
                res = self._as_result(base, grown, direct)
                if res is not None:  # the walk goes on from the new box (the optimizer's best when it wins)
                    base, home, out = res, grown, res
                    state["idle"] = state["resets"] = 0
            box = grown
            if not done:
                break
            if sideways >= COVER_WALK_MOVES or not wander:
                break
            sideways += 1
            state["idle"] += 1
            if state["idle"] > COVER_WALK_RESET:  # no gain for a while: start again, from the best or a recent grasp
                state["idle"], state["resets"] = 0, state["resets"] + 1
                box = home
                if state["resets"] % 2 and self.recent:
                    seed = self.recent[int(rng.integers(len(self.recent)))]
                    box = seed if self.reachable(seed) else home
                state["frozen"], state["pending"] = set(), None
                continue
            moved = self.perturb(box, rng, deadline)
            if moved is not None:
                box, extra = moved
                spent += extra
                direct += extra
                state["frozen"], state["pending"] = set(), None
        self._growing = (base, box, state, direct)
        return out

    def perturb(self, box, rng, deadline: float):
        """A box next to the certified ``box`` with the same smallest arc: one arc shifted by one sample (the slab it
        gains certified, :meth:`certify`) or, half the time when one can, one arc longer than the smallest shortened
        by an end sample (a sub-box of a valid box is valid).  Either opens sides for :meth:`grow` again.

        Returns
        -------
        (box, grasps certified directly) or None
            None when the move drawn is not possible or its slab is not proven.
        """
        box = [tuple(side) for side in box]
        arcs = box_arcs(self.obj, self.links, box)
        floor = min(arcs)
        shrink = []
        for c, (start, size) in enumerate(box):
            if size > 1:
                for trial in ((start + 1) % self.n[c], size - 1), (start, size - 1):
                    if _arc(self.obj, self.links[c], trial) >= floor and arcs[c] > floor:
                        shrink.append((c, trial))
        if shrink and rng.random() < 0.5:
            c, trial = shrink[int(rng.integers(len(shrink)))]
            box[c] = trial
            return tuple(box), 0
        c = int(rng.integers(self.k))
        d = 1 if rng.random() < 0.5 else -1
        start, size = box[c]
        j = (start + size) % self.n[c] if d == 1 else (start - 1) % self.n[c]
        if not self._fits(box, c, j):
            return None
        got = self.certify(self._axes(box, (c, j)), rng, deadline)
        if got is None:
            return None
        box[c] = ((start + 1) % self.n[c], size) if d == 1 else (j, size)
        return tuple(box), got

    def _as_result(self, base, box, direct: int):
        """:meth:`result` of ``box`` with ``base``'s grasp when it lies in the box, else with the zone rule of the
        box's middle grasp (proven valid with the box); None when that grasp's regions fail (no verdict)."""
        p = self.aligned(base)
        pairs = [base.grasp.pairs()[j] for j in p]
        inside = all((int(idx) - start) % n < size for (_, idx), (start, size), n in zip(pairs, box, self.n))
        if not inside:
            centre = box_centre(self.obj, self.links, box)
            try:
                base = self.zones(centre)
            except IcrError:
                return None
        return self.result(base, box, direct)

    def _seed(self, pairs, floor: float, objective: str, rng, deadline: float) -> list:
        """The zone-rule regions of the grasp ``pairs``, grown within one round's allowance: ``[result]`` when its
        value beats ``floor``, else ``[]`` (also when the grasp is not valid, then an obstacle)."""
        try:
            base = self.zones(pairs)
        except IcrError as exc:
            if self.tracker is not None:
                self.tracker.record(pairs, is_obstacle(exc))
            return []
        self.add_result(base)
        box = self.box_of(base)
        if box is None or not self.reachable(box):
            return []
        grown, direct, _ = self.grow(box, rng, deadline, allowance=COVER_GROW_PER_ROUND)
        arcs = box_arcs(self.obj, self.links, grown)
        if (sum(arcs) if objective == "total" else min(arcs)) <= floor:
            return []
        return [self.result(base, grown, direct)]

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


def _arc(obj, link: int, side) -> float:
    """Arc length of one side ``(start, size)`` on ``link``."""
    return box_arcs(obj, [int(link)], [side])[0]


def _value(obj, links, box, objective: str) -> tuple:
    """The objective's comparison key of ``box``: ``(smallest, total)`` arc, or ``(total, smallest)``."""
    arcs = box_arcs(obj, links, box)
    return (sum(arcs), min(arcs)) if objective == "total" else (min(arcs), sum(arcs))
