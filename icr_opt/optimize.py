"""One call from an object to regions, optionally looking for a grasp with larger regions.

:func:`solve` runs the paper's pipeline — Algorithm 1 (:func:`~icr_opt.search.find_fc_grasp`)
then Algorithm 2 (:func:`~icr_opt.icr.compute_icrs`) — and returns a :class:`Solution`.
With ``optimize=None`` (default) that is all: the first FC grasp and its regions.

With ``optimize="regions"`` the first FC grasp is only a start.  For
``budget`` seconds the search explores other FC grasps with the same number
of contacts per link and keeps the one whose regions are largest, compared
exactly (no rounding) by the ``objective``:

* ``"smallest"`` (default): the arc length of the smallest region (larger is
  better; arc lengths, so links sampled at different spacings compare
  fairly), then the total arc length of all regions;
* ``"total"``: the total, then the smallest,

every grasp's regions computed with the same ``rule`` and the same
threshold ``q``: the first grasp's (``fraction · Q_0`` of the first FC
grasp, or the absolute ``min_quality``).  So the optimized regions carry
exactly the guarantee of the paper's regions, and a candidate grasp must
have ``Q ≥ q``.  Moves, always on reachable samples only (a candidate with
two contacts on one sample is skipped, as in the search):

* **re-centre**: move one contact to the middle sample of its own region
  (the grasp stays FC with Q ≥ q by the region guarantee);
* **slide**: move one contact a few samples along its contour (1, 2, 3, 5,
  8, … samples either way);
* **raise Q**: one round of the ``--improve`` move (replace a contact on the
  nearest facet by the candidate that raises Q most);
* **restart**: after a run of moves without gain, a new Algorithm 1 search
  from a fresh seed.

A move is kept when it makes the comparison above larger (hill climbing from
the current start); the best grasp seen over all starts is returned, and the
moves do not depend on the budget, so more budget (or a larger
``max_evaluations``) never returns less.

On 2D objects every grasp judged on the way that is proven invalid (not FC,
or ``Q < q``) is an obstacle of :class:`~icr_opt.region_bound.ObstacleLattice`,
whose largest obstacle-free box bounds every valid region set: the solution
reports that ``upper_bound`` and ``best / upper_bound``, every few moves a
batch of grasps inside the box the bound comes from is certified
(:mod:`icr_opt.optimize_bound`), and ``gap`` stops the search once the ratio
reaches ``1 - gap``.  With an absolute ``min_quality`` above the first FC
grasp's ``Q_0`` the optimizer first looks for a grasp with ``Q ≥ q`` itself
(:func:`~icr_opt.optimize_bound.threshold_first`).  docs/optimal_regions.md
states the objective, the bound and its proof.  Every
region of the result is still a region of its own grasp, so the guarantee of
docs/concepts.md §7 holds unchanged.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np

from . import icr as _icr
from . import search as _search
from .analysis import as_grasp
from .backends import get_backend
from .errors import BelowThreshold, IcrError, InputError
from .grasp import Grasp
from .icr import IcrResult
from .model import ArticulatedObject, positive_number
from .optimize_bound import BoundTracker, is_obstacle, threshold_first
from .region_cover import BoxCover
from .search import SearchResult, _improve_once
from .tolerance import DEFAULT, QUANTUM_ROUNDING, TINY, Tolerances
from .wrench import PAPER_BASIS, WrenchBasis, friction_of, link_primitive_wrenches, with_torque_length

__all__ = ["OPTIMIZE_MODES", "OBJECTIVES", "Solution", "solve", "region_score", "sample_spacing"]

OPTIMIZE_MODES = ("regions",)

#: What ``optimize="regions"`` maximizes first: the smallest region's arc length, or the total.
OBJECTIVES = ("smallest", "total")

# The optimizer's search parameters: they steer where it looks and how it ranks regions, not how a number is
# compared with zero, so they live here and not in :mod:`icr_opt.tolerance`.

#: Local moves without gain before the optimizer restarts from a new Algorithm 1 grasp (times the contacts).
OPTIMIZE_STALE_PER_CONTACT = 10

#: Fresh Algorithm 1 starts screened before hill climbing: a count, not a share of the budget, so that the
#: moves do not depend on the budget.
OPTIMIZE_SCREEN_STARTS = 4

#: Moves between two probe rounds of the bound's witness box (2D objects).
OPTIMIZE_PROBE_EVERY = 4

#: Work allowed to the bound per move of the climb: lattice cells read (times the contacts) by its decisions.  A
#: probe round brings the bound up to date only while the work so far is within this allowance (a count, so a
#: run is the same on every machine); so is the final bound (else the last one is reported: sound, looser).
OPTIMIZE_VISITS_PER_STEP = 250_000


def region_score(result: IcrResult, quantum: float = 0.0) -> tuple:
    """What ``optimize="regions"`` maximizes: ``(smallest region arc length, total arc length)``.

    Parameters
    ----------
    quantum : float
        When > 0, the smallest arc length is counted in whole ``quantum``
        steps (the optimizer uses the object's median sample spacing), so two
        grasps whose smallest regions differ by less than one sample count as
        tied and the total decides.

    Returns
    -------
    tuple of float
        Compared lexicographically.
    """
    return _score(result, quantum, result.arc_lengths)


def sample_spacing(obj: ArticulatedObject) -> float:
    """Median distance between consecutive boundary samples over all links."""
    steps = np.concatenate([np.linalg.norm(np.roll(L.points, -1, axis=0) - L.points, axis=1) for L in obj.links])
    return float(np.median(steps))


@dataclass(frozen=True, eq=False)
class Solution:
    """What :func:`solve` found.

    Attributes
    ----------
    icrs : IcrResult
        The returned grasp and its regions.
    first : IcrResult
        The first FC grasp (Algorithm 1, or the given grasp) and its regions;
        the same object as ``icrs`` without optimization.
    search : SearchResult or None
        The Algorithm 1 search of the first grasp (None when a grasp was given).
    optimize : str or None
        ``"regions"`` or None.
    evaluations : int
        FC grasps whose regions were computed (1 without optimization).
    restarts : int
        Fresh Algorithm 1 starts during optimization.
    seconds : float
        Wall time of the whole call.
    budget : float or None
        Seconds allowed for the optimization.
    moves : dict
        Accepted moves per kind.
    objective : str
        ``"smallest"`` or ``"total"`` (:data:`OBJECTIVES`).
    upper_bound : float or None
        Proven upper bound on the objective's first measure over every valid
        region set of the layout (docs/optimal_regions.md); None on 3D
        objects and without optimization.
    probes : int
        Grasps certified in the bound's witness boxes (not counted in ``evaluations``).
    certified_by : str
        How the returned regions are proven: ``"zones"`` (the zone rule of the returned grasp, as the paper) or
        ``"zones+enumeration"`` (a cover, :mod:`icr_opt.region_cover`: zone-rule boxes of several grasps plus
        grasps certified one by one).
    enumerated : int
        Grasps of the returned regions certified one by one (0 for ``"zones"``).
    """

    icrs: IcrResult
    first: IcrResult
    search: SearchResult | None
    optimize: str | None = None
    evaluations: int = 1
    restarts: int = 0
    seconds: float = 0.0
    budget: float | None = None
    moves: dict = field(default_factory=dict)

    objective: str = "smallest"
    upper_bound: float | None = None
    probes: int = 0
    certified_by: str = "zones"
    enumerated: int = 0

    @property
    def best_value(self) -> float:
        """The returned regions' value of the objective's first measure (smallest or total arc length)."""
        arcs = self.icrs.arc_lengths
        if not arcs:
            return 0.0
        return float(sum(arcs)) if self.objective == "total" else float(min(arcs))

    @property
    def bound_ratio(self) -> float | None:
        """``best_value / upper_bound`` (≤ 1), or None without a bound."""
        if self.upper_bound is None:
            return None
        return 1.0 if self.upper_bound <= 0 else min(1.0, self.best_value / self.upper_bound)

    @property
    def grasp(self) -> Grasp:
        """The returned FC grasp."""
        return self.icrs.grasp

    @property
    def initial_grasp(self) -> Grasp | None:
        """The random grasp Algorithm 1 started from (None when a grasp was given)."""
        return None if self.search is None else self.search.initial_grasp

    def __repr__(self) -> str:
        opt = f", optimize={self.optimize!r}, {self.evaluations} grasps evaluated" if self.optimize else ""
        return f"Solution({self.icrs!r}{opt})"

    def summary(self) -> dict:
        """Q and region sizes of the first FC grasp against the returned one.

        Returns
        -------
        dict
            ``quality_before``/``quality_after``, ``sizes_before``/``sizes_after``
            (samples per region), ``smallest_arc_before``/``after`` and
            ``total_arc_before``/``after``.
        """
        (a0, t0), (a1, t1) = region_score(self.first), region_score(self.icrs)
        return {"quality_before": float(self.first.quality), "quality_after": float(self.icrs.quality),
                "sizes_before": self.first.sizes, "sizes_after": self.icrs.sizes,
                "smallest_arc_before": a0, "smallest_arc_after": a1, "total_arc_before": t0, "total_arc_after": t1}

    def to_dict(self, obj: ArticulatedObject | None = None) -> dict:
        """The regions' JSON (:meth:`IcrResult.to_dict`) plus ``search`` and, when optimized, ``optimization``
        (:func:`icr_opt.io.solution_to_dict`; :func:`icr_opt.io.solution_from_dict` reads it back)."""
        from .io import solution_to_dict

        return solution_to_dict(self, obj)


def solve(obj: ArticulatedObject, contacts_per_link: Sequence[int] | None = None, *, grasp=None, seed: int = 0,
          fraction: float = 0.5, min_quality: float | None = None, rule: str = "primitive", backend="hull",
          basis: WrenchBasis = PAPER_BASIS, mu: float | None = None, tol: Tolerances = DEFAULT, max_iter: int = 2000,
          improve: int = 0, optimize: str | None = None, budget: float = 2.0, max_evaluations: int | None = None,
          allow_unreachable: bool = False, progress: Callable[[str], None] | None = None,
          cone_edges: int = 8, redundant: bool = False, torque_length: float | None = None,
          objective: str = "smallest", gap: float | None = None, cover: bool = True) -> Solution:
    """An FC grasp and its independent contact regions; optionally the grasp with the largest regions.

    Parameters
    ----------
    obj : ArticulatedObject
    contacts_per_link : sequence of int, optional
        For the grasp search (default :func:`~icr_opt.search.default_contacts_per_link`).
    grasp : Grasp or list of (link, index), optional
        Start from this FC grasp instead of searching.
    seed, max_iter, improve
        As in :func:`~icr_opt.search.find_fc_grasp`.
    fraction, min_quality, rule, backend, basis, mu, tol, allow_unreachable
        As in :func:`~icr_opt.icr.compute_icrs`; ``backend`` also decides the
        grasp search (facets, force closure and Q at every step, as in
        :func:`~icr_opt.search.find_fc_grasp`).  With ``optimize`` the
        explorer's extra starts are proposed on ``hull`` and judged by ``backend``.
    optimize : None or ``"regions"``
        None: the paper's algorithm (first FC grasp).  ``"regions"``: explore
        FC grasps for ``budget`` seconds and return the one whose regions are
        largest by ``objective``, see the module docstring.  With an absolute
        ``min_quality`` above the first grasp's ``Q_0``, the search for a grasp
        with ``Q ≥ q`` is part of the budget (refused only when none is found).
    objective : ``"smallest"`` (default) or ``"total"``
        What ``optimize`` maximizes first: the smallest region's arc length
        (then the total), or the total (then the smallest).
    gap : float in [0, 1), optional
        Stop optimizing once ``best / upper_bound ≥ 1 - gap`` (2D objects).
    cover : bool
        With ``optimize`` on 2D objects (default True): also return region sets proven by a cover
        (:mod:`icr_opt.region_cover`), larger than any one grasp's zone-rule regions; False: zone-rule regions only.
    budget : float
        Seconds of exploration after the first FC grasp (``optimize`` only).
    max_evaluations : int, optional
        Also stop after this many grasps evaluated (makes a run reproducible
        regardless of the machine's speed).
    progress : callable, optional
        Called with a short text now and then (the CLI prints it on stderr).
    cone_edges : int
        3D objects only: edges of the friction pyramid (``docs/three_d.md``).
    redundant : bool
        Mark the returned regions' redundant contacts, as in
        :func:`~icr_opt.icr.compute_icrs` (never while exploring).
    torque_length : float, optional
        Divides the rotational wrench coordinates; None: the basis's own.

    3D objects (``docs/three_d.md``) take the same path: region sizes are
    surface areas instead of arc lengths, "re-centre" moves a contact to
    the region vertex nearest the region's centroid, and "slide" walks
    along mesh edges.

    Returns
    -------
    Solution
    """
    t0 = time.perf_counter()
    if optimize is not None and optimize not in OPTIMIZE_MODES:
        raise InputError(f"unknown optimize mode {optimize!r} (choose one of {', '.join(OPTIMIZE_MODES)})",
                         field="optimize")
    budget = positive_number(budget, "budget")
    if max_evaluations is not None and (isinstance(max_evaluations, bool) or not isinstance(max_evaluations, int)
                                        or max_evaluations < 1):
        raise InputError(f"max_evaluations must be a positive integer, got {max_evaluations!r}", field="max_evaluations")
    if objective not in OBJECTIVES:
        raise InputError(f"unknown objective {objective!r} (choose one of {', '.join(OBJECTIVES)})",
                         field="objective")
    if gap is not None and (isinstance(gap, bool) or not isinstance(gap, (int, float, np.floating))
                            or not 0 <= gap < 1):
        raise InputError(f"gap must be a number in [0, 1), got {gap!r}", field="gap")
    basis = with_torque_length(basis, torque_length)
    icr_kw = dict(fraction=fraction, min_quality=min_quality, rule=rule, backend=backend, basis=basis, mu=mu, tol=tol,
                  cone_edges=cone_edges, redundant=redundant)
    search = None
    if grasp is None:
        last = [time.perf_counter()]

        def report(it, dist):  # at most one line a second during a long search
            now = time.perf_counter()
            if progress is not None and now - last[0] > 1.0:
                last[0] = now
                progress(f"  searching: iteration {it}, centroid distance {dist:.4g}")

        search = _search.find_fc_grasp(obj, contacts_per_link, seed=seed, max_iter=max_iter, basis=basis, mu=mu,
                                       tol=tol, improve=improve, progress=report, backend=backend,
                                       cone_edges=cone_edges, compute_quality=True)  # Q is written with the result
        grasp = search.grasp
    judged = []  # grasps proven invalid before the exploration, for the bound
    try:
        first = _icr.compute_icrs(obj, grasp, allow_unreachable=allow_unreachable, **icr_kw)
    except BelowThreshold as exc:  # threshold first: with optimize, look for a grasp with Q >= q in the budget
        if optimize is None or min_quality is None or exc.quality is None:
            raise
        g0 = as_grasp(grasp).resolve(obj)
        judged.append((g0.pairs(), is_obstacle(exc)))
        counts = tuple(int(np.sum(g0.links() == i)) for i in range(obj.n_links))
        deadline = time.perf_counter() + budget
        first, tries, more = threshold_first(
            obj, counts, float(min_quality), seed=seed, deadline=deadline,
            max_tries=max_evaluations, compute=lambda g: _icr.compute_icrs(obj, g, **icr_kw),
            search_kw=dict(max_iter=max_iter, basis=basis, mu=mu, tol=tol, backend=backend, cone_edges=cone_edges),
            judge_kw=dict(backend=backend, basis=basis, mu=mu, tol=tol, cone_edges=cone_edges))
        judged.extend(more)
        budget_left = max(0.0, deadline - time.perf_counter())
    else:
        budget_left = budget
    if progress is not None and search is not None:
        # reported once the first regions exist: a threshold the grasp cannot meet (min_quality above its Q0)
        # is then the caller's only news, not a line after a report of success
        progress(f"  first FC grasp after {search.iterations} iteration{'' if search.iterations == 1 else 's'}"
                 f" ({search.restarts} restart{'' if search.restarts == 1 else 's'})"
                 f" in {1e3 * search.seconds:.1f} ms")
    if optimize is None:
        return Solution(first, first, search, None, 1, 0, time.perf_counter() - t0, None)
    if progress is not None:
        progress(f"optimizing regions for {budget:g} s (seed {seed}) ...")
    best, evals, restarts, moves, bound = _explore(obj, first, seed, max_iter, basis, mu, tol, budget_left,
                                                   max_evaluations, icr_kw, progress, objective, gap, judged, cover)
    upper, probes, how, enumerated = bound
    if best is not first and redundant:  # the returned grasp also gets its redundancy flags (skipped while exploring)
        flagged = _icr.compute_icrs(obj, best.grasp, allow_unreachable=allow_unreachable,
                                    **dict(icr_kw, min_quality=first.quality_threshold))
        best = flagged if how == "zones" else replace(  # a cover's regions keep their box, with the grasp's flags
            best, regions=tuple(replace(r, redundant=f.redundant) for r, f in zip(best.regions, flagged.regions)))
    return Solution(best, first, search, optimize, evals, restarts, time.perf_counter() - t0, budget, moves,
                    objective, upper, probes, how, enumerated)


def _explore(obj, first, seed, max_iter, basis, mu, tol, budget, max_evaluations, icr_kw, progress, objective="smallest",
             gap=None, judged=(), cover=True):
    """Hill climbing with restarts and bound probes (and cover rounds, ``cover``).

    Returns
    -------
    (best IcrResult, evaluations, restarts, accepted moves per kind,
     (upper bound or None, probes, certified_by, grasps enumerated))
    """
    deadline = time.perf_counter() + budget
    rng = np.random.default_rng([int(seed), 7919])
    probe_rng = np.random.default_rng([int(seed), 6271])  # its own stream: probes never shift the moves' draws
    links = first.grasp.links()
    k = links.size
    counts = tuple(int(np.sum(links == i)) for i in range(obj.n_links))
    reach = [obj.reachable(i) for i in range(obj.n_links)]
    surface = _surface(obj, counts, basis, mu, icr_kw["cone_edges"])
    order = np.argsort(links, kind="stable")  # the raise-Q move works on contacts grouped by link
    q = first.quality_threshold
    fast_kw = dict(icr_kw, redundant=False, min_quality=q)  # one q for every candidate
    search_kw = dict(max_iter=max_iter, basis=basis, mu=mu, tol=tol, cone_edges=icr_kw["cone_edges"])
    tracker = None
    if surface.bounded:
        tracker = BoundTracker(obj, links, q, dict(backend=icr_kw["backend"], basis=basis, mu=mu, tol=tol,
                                                    cone_edges=icr_kw["cone_edges"]))
        for pairs, invalid in judged:
            tracker.record(pairs, invalid)
        tracker.record(first.grasp.pairs(), False)
    boxes = None
    if tracker is not None and cover:
        boxes = BoxCover(obj, links, q, tracker.judge_kw, lambda g: _icr.compute_icrs(obj, g, **fast_kw), tracker,
                         tracker.lattice.perms)
        boxes.add_result(first)
    cover_rng = np.random.default_rng([int(seed), 3571])  # its own stream, as the probes'

    def bound_visits() -> int:  # the probes' share of the bound's work (the cover has its own allowance)
        return tracker.lattice.visits - (0 if boxes is None else boxes.visits)
    seen = {_key(first.grasp)}
    evals, restarts = 1, 0
    moves = {"recentre": 0, "recentre_all": 0, "slide": 0, "jump": 0, "raise_q": 0, "restart": 0, "probe": 0,
             "cover": 0}

    def region_score(res):  # exact: smallest region (areas in 3D) then the total, or the reverse
        smallest, total = _score(res, 0.0, surface.measures(res))
        return (total, smallest) if objective == "total" else (smallest, total)

    best = current = first
    best_score = cur_score = region_score(first)
    stale = 0
    next_seed = int(seed) + 1

    def evaluate(pairs):
        nonlocal evals
        if len({(int(a), int(b)) for a, b in pairs}) < len(pairs):  # two fingers on one point: not a candidate
            return None
        g = Grasp(pairs)
        key = _key(g)
        if key in seen:
            return None
        seen.add(key)
        evals += 1
        try:
            res = _icr.compute_icrs(obj, g, **fast_kw)
        except IcrError as exc:  # not FC, or Q below q: not a candidate (an obstacle only when proven)
            if tracker is not None:
                tracker.record(pairs, is_obstacle(exc))
            return None
        if tracker is not None:
            tracker.record(pairs, False)
        if boxes is not None:
            boxes.add_result(res)
        return res

    def gap_reached() -> bool:
        if tracker is None or gap is None:
            return False
        upper = _upper(tracker, objective, best_score[0], final=False)  # the last bound: no new work
        return best_score[0] >= (1.0 - gap) * upper

    def offer(cand, kind):  # a new best?  (the caller decides what becomes current)
        nonlocal best, best_score
        if cand is not None and region_score(cand) > best_score:
            best, best_score = cand, region_score(cand)
            moves[kind] += 1
            if progress is not None:
                word = surface.word
                progress(f"  optimizing: smallest region {word} {min(surface.measures(best), default=0.0):.4g},"
                         f" total {word} {sum(surface.measures(best)):.4g}, after {evals} grasps")
            return True
        return False

    def fresh_start():
        nonlocal next_seed
        try:
            found = _search.find_fc_grasp(obj, counts, seed=next_seed, **search_kw)
        except IcrError:
            found = None
        next_seed += 1
        return None if found is None else evaluate(found.grasp.pairs())

    def more() -> bool:
        return time.perf_counter() < deadline and (max_evaluations is None or evals < max_evaluations)

    # Phase 1: a fixed number of Algorithm 1 starts, keep the best as the climb's start.
    for _ in range(OPTIMIZE_SCREEN_STARTS):
        if not more():
            break
        restarts += 1
        offer(fresh_start(), "restart")
    current, cur_score = best, best_score
    # Phase 2: hill climbing from the best start, with kicks and fresh starts when stuck, and bound probes.
    step = 0
    while more():
        step += 1
        if tracker is not None and step % OPTIMIZE_PROBE_EVERY == 0:
            valid = tracker.probe(probe_rng, refresh=bound_visits() <= OPTIMIZE_VISITS_PER_STEP * step)
            centre = tracker.centre()  # the middle of the bound's box, then its best-Q valid grasp
            for pairs in ([centre] if centre else []) + valid[:1]:
                if offer(evaluate(pairs), "probe"):
                    current, cur_score, stale = best, best_score, 0
            grown = [] if boxes is None else boxes.step(best, best_score[0], objective, cover_rng, deadline, step)
            for cand in grown:
                if offer(cand, "cover"):
                    current, cur_score, stale = best, best_score, 0
            if gap_reached():
                break
            continue
        if stale >= OPTIMIZE_STALE_PER_CONTACT * k:
            restarts += 1
            stale = 0
            if restarts % 2:  # kick: move two contacts of the best grasp to random reachable samples
                trial = list(best.grasp.pairs())
                for c in rng.choice(k, size=min(2, k), replace=False):
                    l = trial[c][0]
                    pool = np.flatnonzero(reach[l])
                    trial[c] = (l, int(pool[rng.integers(pool.size)]))
                cand = evaluate(trial)
            else:  # a fresh Algorithm 1 grasp
                cand = fresh_start()
            if cand is not None:
                current, cur_score = cand, region_score(cand)
                offer(cand, "restart")
            continue
        pairs = current.grasp.pairs()
        arcs = surface.measures(current)
        c = int(np.argmin(arcs)) if rng.random() < 0.5 else int(rng.integers(k))
        link, index = pairs[c]
        kind = str(rng.choice(["recentre", "recentre_all", "slide", "jump", "raise_q"], p=[0.2, 0.05, 0.4, 0.15, 0.2]))
        trial = list(pairs)
        if kind == "recentre_all":
            for cc, r in enumerate(current.regions):
                trial[cc] = (pairs[cc][0], surface.middle(r))
        if kind == "jump":
            pool = np.flatnonzero(reach[link])
            trial[c] = (link, int(pool[rng.integers(pool.size)]))
        if kind == "recentre":
            mid = surface.middle(current.regions[c])
            if mid == index:
                kind = "slide"
            else:
                trial[c] = (link, mid)
        if kind == "slide":
            j = surface.slide(link, index, int(rng.choice([1, 2, 3, 5, 8, 13, 21])) * int(rng.choice([-1, 1])), rng)
            if not reach[link][j]:
                stale += 1
                continue
            trial[c] = (link, j)
        if kind == "raise_q":
            idx = np.array([j for _, j in pairs])[order]
            gained = _improve_once(surface.hull, surface.contacts, idx, links[order], surface.prims, current.quality, 4,
                                   tol, reach)
            if gained is None:
                stale += 1
                continue
            moved = np.empty_like(idx)
            moved[order] = gained[0]
            trial = list(zip(links.tolist(), moved.tolist()))
        cand = evaluate(trial)
        if cand is not None and region_score(cand) >= cur_score:  # sideways moves cross plateaus
            gain = region_score(cand) > cur_score
            current, cur_score = cand, region_score(cand)
            stale = 0 if gain else stale + 1
            offer(cand, kind)
        else:
            stale += 1
    upper = None if tracker is None else _upper(tracker, objective, best_score[0],
                                                final=bound_visits() <= OPTIMIZE_VISITS_PER_STEP * step)
    if upper is not None and not np.isfinite(upper):
        upper = None
    how, enumerated = ("zones", 0) if boxes is None else boxes.certified_by(best)
    return best, evals, restarts, moves, (upper, 0 if tracker is None else tracker.probes, how, enumerated)


def _upper(tracker, objective: str, best: float, final: bool) -> float:
    """The tracker's bound on the objective's first measure, never below the certified ``best``.

    ``final``: bring it up to date.  The total's bound costs a bisection per contact, so it is computed only
    then (else: infinite)."""
    if objective == "total":
        value = tracker.total_bound() if final else float("inf")
    else:
        value = tracker.bound(refresh=final)[0]
    return max(float(value), float(best))


def _score(result: IcrResult, quantum: float, measures: list) -> tuple:
    """:func:`region_score` of the region sizes ``measures`` (arc lengths in 2D, areas in 3D)."""
    if not measures:
        return (0.0, 0.0)
    smallest = min(measures)
    if quantum > 0:
        smallest = float(np.floor(smallest / quantum + QUANTUM_ROUNDING))
    return (smallest, float(sum(measures)))


class _Contours:
    """What the optimizer's moves need on 2D objects: arc lengths, the middle of a run, steps along a contour."""

    word = "arc"
    bounded = True  # regions are arcs: the obstacle lattice of region_bound.py bounds them

    def __init__(self, obj, counts, basis, mu, cone_edges):
        self.obj = obj
        mu_used = friction_of(obj, mu)
        self.prims = [link_primitive_wrenches(obj, i, basis, mu_used) for i in range(obj.n_links)]
        self.contacts = _search._ContactSets(obj, counts, basis, mu_used, self.prims)
        self.hull = get_backend("hull")  # proposes raise-Q moves; the chosen backend judges every candidate
        self.spacing = sample_spacing(obj)

    @staticmethod
    def measures(res) -> list:
        return res.arc_lengths

    @staticmethod
    def middle(r) -> int:
        return int((r.start + (r.size - 1) // 2) % r.link_size)

    def slide(self, link, index, step, rng) -> int:
        return (index + step) % self.obj.links[link].size


class _Meshes:
    """The same on 3D objects: region areas, the vertex nearest a region's centroid, walks along mesh edges."""

    word = "area"
    bounded = False  # regions are vertex sets of a mesh graph: no box, no bound

    def __init__(self, obj, counts, basis, mu, cone_edges):
        from .search_mesh import PyramidContacts
        from .wrench3d import basis_3d, link_force_maps

        self.obj = obj
        mu_used = friction_of(obj, mu)
        tl = basis_3d(basis)
        links = np.repeat(np.arange(obj.n_links), counts)
        self.contacts = PyramidContacts([link_force_maps(obj, i, tl) for i in range(obj.n_links)], links, mu_used,
                                        cone_edges)
        self.prims = self.contacts.link_primitives()
        self.hull = get_backend("hull")  # the pyramids (a 3D contact set's degenerate_hull: unmerged facets first)
        # the area quantum: the median vertex area (a sample spacing squared, roughly)
        self.spacing = float(np.median(np.concatenate([L.vertex_areas for L in obj.links])))

    def measures(self, res) -> list:
        return res.areas(self.obj)

    def middle(self, r) -> int:
        if r.size == 0:
            return int(r.contact_index)
        L = self.obj.links[r.link]
        P, w = L.vertices[r.indices], L.vertex_areas[r.indices]
        centre = (w[:, None] * P).sum(axis=0) / max(float(w.sum()), TINY)
        return int(r.indices[np.argmin(np.linalg.norm(P - centre, axis=1))])

    def slide(self, link, index, step, rng) -> int:
        L = self.obj.links[link]
        j = int(index)
        for _ in range(abs(int(step))):
            nb = L.neighbours(j)
            j = int(nb[rng.integers(nb.size)])
        return j


def _surface(obj, counts, basis, mu, cone_edges):
    return (_Meshes if getattr(obj, "space_dim", 2) == 3 else _Contours)(obj, counts, basis, mu, cone_edges)


def _key(g: Grasp) -> tuple:
    return tuple(sorted(g.pairs()))
