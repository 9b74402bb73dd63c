"""What the grasp searches of both dimensions share: their result type, their walk's bookkeeping, the improvement of Q.

:class:`Walk` keeps the visited grasps, the centroid distances, the patience
counter, the step budget and the restarts of the FC search's walk.
:func:`_improve` raises Q of an FC grasp by replacing one contact of the
nearest facet at a time; it needs only a contact-set builder and a backend,
so the contour search (:mod:`icr_opt.search`) and the mesh search
(:mod:`icr_opt.search_mesh`) both call it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import InputError, SearchFailed
from .grasp import Grasp
from .tolerance import IMPROVE_RTOL

__all__ = ["MAX_CONTACTS", "SearchResult", "Walk", "check_counts", "check_search_options"]

#: Largest total number of contacts a search accepts.
MAX_CONTACTS = 1000

#: The integer options of both searches and their smallest values.
_SMALLEST = {"seed": 0, "max_iter": 1, "patience": 1, "improve": 0, "improve_candidates": 1}


def check_search_options(*, compute_quality, **integers) -> None:
    """The searches' integer options (``seed``, ``max_iter``, ...) at least their :data:`_SMALLEST`, and
    ``compute_quality`` None, True or False, not False with ``improve``; an InputError naming the option otherwise."""
    for name, v in integers.items():
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < _SMALLEST[name]:
            raise InputError(f"{name} must be an integer ≥ {_SMALLEST[name]}, got {v!r}", field=name)
    if compute_quality is not None and not isinstance(compute_quality, (bool, np.bool_)):
        raise InputError(f"compute_quality must be True, False or None, got {compute_quality!r}",
                         field="compute_quality")
    if integers.get("improve") and compute_quality is False:
        raise InputError("improve needs Q: compute_quality=False leaves it out", field="improve")


def check_counts(obj, counts) -> tuple:
    """``contacts_per_link`` as a tuple of ints, checked against the object (both dimensions).

    One non-negative integer per link, at most :data:`MAX_CONTACTS` in all,
    and (on an object without closed loops) a contact on every link or on a
    link it carries: a joint whose subtree holds no contact has a coordinate
    that is never loaded.  What each dimension needs beyond this (enough
    primitives, three contacts in 3D) its search checks.
    """
    n = obj.n_links
    try:
        counts = tuple(counts)
    except TypeError:
        raise InputError("contacts_per_link must be a list of integers", field="contacts_per_link") from None
    if len(counts) != n:
        raise InputError(f"{len(counts)} entries for {n} links", field="contacts_per_link")
    if any(isinstance(c, bool) or not isinstance(c, (int, np.integer)) or c < 0 for c in counts):
        raise InputError(f"contacts_per_link must be non-negative integers, got {list(counts)}", field="contacts_per_link")
    counts = tuple(int(c) for c in counts)
    if sum(counts) > MAX_CONTACTS:
        raise InputError(f"{sum(counts)} contacts in all; the search handles at most {MAX_CONTACTS}",
                         field="contacts_per_link")
    if not getattr(obj, "loops", None):  # (with loops, the 2D search's layout rank check decides)
        below = np.array(counts)
        for i in range(n - 1, 0, -1):
            below[obj.parents[i]] += below[i]
        empty = np.flatnonzero(below == 0)
        if empty.size and sum(counts):
            raise InputError(f"no contact on link {int(empty[0])} or any link it carries: its joint coordinate is always"
                             " 0, so no grasp can be force closure", field="contacts_per_link")
    return counts


@dataclass(frozen=True, eq=False)
class SearchResult:
    """Outcome of :func:`find_fc_grasp`.

    Attributes
    ----------
    grasp : Grasp
        The force-closure grasp found.
    initial_grasp : Grasp
        The random grasp the search started from (usually not FC).
    quality : float
        Q of ``grasp`` (after improvement, if asked).
    quality_at_fc : float
        Q of the first FC grasp reached.
    iterations : int
        Replacement steps until force closure (restarts included).
    restarts : int
    improve_rounds : int
        Rounds of the optional improvement that raised Q.
    seconds : float
        Wall time of the whole search.
    centroid_distances : list of float
        ‖P‖ at each iteration.
    path : tuple of (str, tuple)
        Every grasp the search evaluated, in order, as ``(how, indices)``:
        ``how`` is ``"start"``, ``"step"`` (one contact replaced by a
        candidate of the grasp before) or ``"restart"``; ``indices`` are the
        boundary indices in contact order (links as in ``grasp``).
    seed : int
    contacts_per_link : tuple of int
    """

    grasp: Grasp
    initial_grasp: Grasp
    quality: float
    quality_at_fc: float
    iterations: int
    restarts: int
    improve_rounds: int
    seconds: float
    centroid_distances: list = field(default_factory=list)
    seed: int = 0
    contacts_per_link: tuple = ()
    path: tuple = ()

    def __repr__(self) -> str:
        return (f"SearchResult({self.grasp!r}, Q={self.quality:.4g}, {self.iterations} iterations,"
                f" {self.restarts} restarts, {1e3 * self.seconds:.1f} ms)")

    def to_dict(self) -> dict:
        """JSON form (the initial grasp, iterations, timings; the FC grasp is the result's ``grasp``;
        :func:`icr_opt.io.search_to_dict`)."""
        from .io import search_to_dict

        return search_to_dict(self)


class Walk:
    """The bookkeeping of an FC search's walk (the contour and the mesh search share it)."""

    def __init__(self, max_iter: int, patience: int, progress=None, what: str = ""):
        self.max_iter, self.patience, self.progress, self.what = int(max_iter), int(patience), progress, what
        self.visited: set = set()
        self.distances: list = []
        self.it = self.restarts = 0
        self.best_dist, self.since_best = np.inf, 0

    def measured(self, distance: float) -> None:
        """The current grasp's centroid distance: recorded, reported, and the patience counter updated."""
        self.distances.append(distance)
        if self.progress is not None:
            self.progress(self.it, distance)
        if distance < self.best_dist:
            self.best_dist, self.since_best = distance, 0
        else:
            self.since_best += 1

    @property
    def hopeful(self) -> bool:
        """Fewer than ``patience`` steps since the distance last improved: keep stepping, not restarting."""
        return self.since_best < self.patience

    def next_step(self) -> None:
        """Count a step after a grasp that is not FC; SearchFailed past ``max_iter``."""
        if self.it >= self.max_iter:
            raise SearchFailed(f"no force-closure grasp after {self.max_iter} iterations ({self.restarts} restarts"
                               f"{self.what}); try another seed, more contacts or a larger max_iter")
        self.it += 1

    def restart(self, random_grasp, key_of):
        """A fresh random grasp, never one already visited when one can be found in 100 draws."""
        self.restarts += 1
        for _ in range(100):
            grasp = random_grasp()
            if key_of(grasp) not in self.visited:
                break
        self.best_dist, self.since_best = np.inf, 0
        return grasp


def _improve(be, contacts, idx, links, prims, q, rounds, n_cand, tol, reach):
    """Up to ``rounds`` rounds of :func:`_improve_once`; returns ``(idx, Q, rounds that raised Q)``."""
    done = 0
    for _ in range(int(rounds)):
        gained = _improve_once(be, contacts, idx, links, prims, q, n_cand, tol, reach)
        if gained is None:
            break
        idx, q = gained
        done += 1
    return idx, q, done


def _improve_once(be, contacts, idx, links, prims, q, n_cand, tol, reach):
    """One improvement round: (new idx, new Q) if some replacement raises Q, else None.

    Dimension-generic (3D uses it too): ``contacts(idx)`` builds the contact
    set, ``prims[l]`` ``(m, P, d)`` holds the ``P`` primitives of every
    point of link ``l`` (contact-major rows of the facets' incidence), and
    ``be`` answers ``facets``, ``is_force_closure`` and ``quality``.
    """
    cs = contacts(idx)
    F = be.facets(cs, tol)
    f = F.nearest()
    a = F.normals[f]
    best = None
    for c in np.flatnonzero(F.incidence[f].reshape(idx.size, -1).any(axis=1)):  # contacts on facet f
        push = np.where(reach[links[c]], (prims[links[c]] @ a).max(axis=1), -np.inf)  # (m,) reach beyond the facet
        taken = set(idx[(links == links[c]) & (np.arange(idx.size) != c)].tolist())  # the link's other contacts
        for j in np.argsort(-push)[:n_cand]:
            if not np.isfinite(push[j]):
                break
            if j in taken:  # never two contacts on one point (the other candidates are the same as without it)
                continue
            trial = idx.copy()
            trial[c] = j
            cst = contacts(trial)
            Ft = be.facets(cst, tol)
            if not be.is_force_closure(cst, tol, Ft):
                continue
            qt = float(be.quality(cst, tol, Ft).quality)
            if qt > q * (1 + IMPROVE_RTOL) and (best is None or qt > best[1]):
                best = (trial, qt)
    return best
