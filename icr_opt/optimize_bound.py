"""The region optimizer's proven bound and its threshold-first start (docs/optimal_regions.md).

:class:`BoundTracker` turns every grasp the optimizer judges into lattice
data for :class:`~icr_opt.region_bound.ObstacleLattice`: a grasp *proven*
not FC, or FC with ``Q < q``, is an obstacle; a grasp dropped because a
solver gave no usable answer is not (it is simply forgotten).  Its probe
rounds certify batches of grasps inside the box the bound currently comes
from (:func:`icr_opt.batch.certify_many`), so the budget goes where the
bound is loose.

:func:`threshold_first` finds a first grasp with ``Q ≥ q`` for an absolute
threshold: Algorithm 1 with ``--improve`` rounds from fresh seeds, and
batches of random reachable grasps, until the budget ends.
"""

from __future__ import annotations

import time

import numpy as np

from .errors import BelowThreshold, IcrError, NotForceClosure
from .region_bound import ObstacleLattice, box_centre
from .tolerance import BOUND_QUALITY_RTOL

__all__ = ["BoundTracker", "threshold_first", "is_obstacle", "OPTIMIZE_PROBES", "OPTIMIZE_THRESHOLD_IMPROVE"]

#: Grasps certified per probe round of the bound's witness box.
OPTIMIZE_PROBES = 32

#: ``--improve`` rounds of each Algorithm 1 search of the threshold-first start.
OPTIMIZE_THRESHOLD_IMPROVE = 20

#: Random reachable grasps certified per batch of the threshold-first start.
OPTIMIZE_THRESHOLD_BATCH = 256


def is_obstacle(exc: Exception) -> bool:
    """True when ``exc`` (raised by ``compute_icrs`` at threshold ``q``) proves the grasp invalid: not force
    closure, or ``Q`` below ``q`` by more than rounding.  A solver failure never is."""
    if isinstance(exc, NotForceClosure):
        return True
    if isinstance(exc, BelowThreshold) and exc.quality is not None and exc.threshold is not None:
        return exc.quality < exc.threshold * (1.0 - BOUND_QUALITY_RTOL)
    return False


def _judge(obj, pairs: np.ndarray, q: float, judge_kw: dict):
    """``(valid, invalid, Q)`` arrays of the grasps ``pairs`` (B, k, 2), or None when a solver failed
    (no verdict is then used); a grasp near the threshold is neither."""
    from .batch import certify_many

    try:
        cert = certify_many(obj, pairs, margins=False, **judge_kw)
    except IcrError:
        return None
    fc, Q = np.asarray(cert.force_closure, dtype=bool), np.asarray(cert.quality, dtype=float)
    return fc & (Q >= q), ~fc | (Q < q * (1.0 - BOUND_QUALITY_RTOL)), np.where(fc, Q, 0.0)


class BoundTracker:
    """Obstacles found while optimizing and the upper bound they prove (2D objects).

    Parameters
    ----------
    obj : ArticulatedObject
    links : sequence of int
        The link of each contact of the optimized grasps.
    q : float
        The threshold every region set must guarantee.
    judge_kw : dict
        ``backend``, ``basis``, ``mu``, ``tol`` for :func:`~icr_opt.batch.certify_many`.
    """

    def __init__(self, obj, links, q: float, judge_kw: dict):
        self.obj = obj
        self.lattice = ObstacleLattice(obj, links)
        self.links = np.asarray(links, dtype=int)
        self.q = float(q)
        self.judge_kw = judge_kw
        self.probes = 0

    def record(self, pairs, invalid: bool) -> None:
        """One judged grasp, ``(link, index)`` pairs; ``invalid`` only when proven."""
        self.lattice.add_pairs(pairs, bool(invalid))

    def bound(self, refresh: bool = True):
        """``(upper bound on the smallest region's arc length, witness box or None)``."""
        return self.lattice.bound(refresh)

    def total_bound(self) -> float:
        """Upper bound on the total arc length."""
        return self.lattice.total_bound()

    def centre(self):
        """The grasp at the middle of the current witness box, as ``(link, index)`` pairs (None without one)."""
        box = self.lattice.witnesses[0] if self.lattice.witnesses else None
        if not box:
            return None
        return box_centre(self.obj, self.links, box)

    def probe(self, rng, count: int = OPTIMIZE_PROBES, refresh: bool = True) -> list:
        """Certify up to ``count`` untested grasps in the witness box (brought up to date first when
        ``refresh``); returns the valid ones as pair lists, highest Q first."""
        _, box = self.lattice.bound(refresh)
        if not box:
            return []
        boxes = self.lattice.witnesses or [box]
        each = max(1, count // len(boxes))
        G = np.concatenate([self.lattice.probes(b, rng, each) for b in boxes], axis=0)
        if G.shape[0] == 0:
            return []
        pairs = np.stack([np.broadcast_to(self.links, G.shape), G], axis=-1)
        verdict = _judge(self.obj, pairs, self.q, self.judge_kw)
        self.probes += G.shape[0]
        if verdict is None:
            return []
        valid, invalid, Q = verdict
        self.lattice.add(G, invalid)
        self.lattice.add(G[valid], np.zeros(int(valid.sum()), dtype=bool))
        order = np.argsort(-Q[valid], kind="stable")
        return [list(zip(self.links.tolist(), row.tolist())) for row in G[valid][order]]


def threshold_first(obj, counts, q: float, *, seed: int, deadline: float, max_tries: int | None, search_kw: dict,
                    judge_kw: dict, compute):
    """A first grasp whose regions guarantee the absolute threshold ``q``.

    Parameters
    ----------
    counts : tuple of int
        Contacts per link.
    deadline : float
        ``time.perf_counter()`` value at which to give up.
    max_tries : int, optional
        Also give up after this many tries (one try: an Algorithm 1 search, or one random batch).
    search_kw : dict
        Options of :func:`~icr_opt.search.find_fc_grasp`.
    compute : callable
        ``compute(grasp) -> IcrResult`` at threshold ``q`` (raises ``IcrError`` when the grasp cannot have one).

    Returns
    -------
    (IcrResult, tries, judged)
        ``judged``: ``(pairs, invalid)`` of every grasp proven one way or the other, for the bound.

    Raises
    ------
    BelowThreshold
        No grasp with ``Q ≥ q`` found before the deadline; the message says how many were tried and the best Q.
    """
    from . import search as _search

    rng = np.random.default_rng([int(seed), 104729])
    reach = [np.flatnonzero(obj.reachable(i)) for i in range(obj.n_links)]
    links = np.repeat(np.arange(obj.n_links), counts)
    best_q, tries, judged, grasps = 0.0, 0, [], 0
    while time.perf_counter() < deadline and (max_tries is None or tries < max_tries):
        tries += 1
        if tries % 2:
            try:
                found = _search.find_fc_grasp(obj, counts, seed=int(seed) + 1000 + tries,
                                              improve=OPTIMIZE_THRESHOLD_IMPROVE, compute_quality=True, **search_kw)
            except IcrError:
                continue
            grasps += 1
            best_q = max(best_q, float(found.quality))
            candidates = [found.grasp.pairs()] if found.quality >= q else []
        else:
            G = np.stack([reach[l][rng.integers(reach[l].size, size=OPTIMIZE_THRESHOLD_BATCH)] for l in links], axis=1)
            pairs = np.stack([np.broadcast_to(links, G.shape), G], axis=-1)
            verdict = _judge(obj, pairs, q, judge_kw)
            grasps += G.shape[0]
            if verdict is None:
                continue
            valid, invalid, Q = verdict
            best_q = max(best_q, float(Q.max(initial=0.0)))
            judged.extend((p.tolist(), True) for p in pairs[invalid])
            candidates = [list(map(tuple, p.tolist())) for p in pairs[valid]]
        for pairs_ in candidates:
            if len({tuple(p) for p in pairs_}) < len(pairs_):
                continue
            try:
                return compute(pairs_), tries, judged
            except IcrError as exc:
                if is_obstacle(exc):
                    judged.append((pairs_, True))
                if isinstance(exc, BelowThreshold) and exc.quality is not None:
                    best_q = max(best_q, exc.quality)
    raise BelowThreshold(f"min_quality {q:.6g}: no FC grasp with Q >= q found in {grasps} grasps tried within the"
                         f" budget (best Q found {best_q:.6g})", quality=None, threshold=q)
