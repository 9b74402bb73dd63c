"""A proven upper bound on the largest set of independent contact regions (docs/optimal_regions.md).

A set of regions for a grasp of ``k`` contacts is a *box* in the grid of
contact positions: one cyclic run of samples (an arc) per contact, on that
contact's link.  It is *valid* when every grasp with one (distinct) sample
per arc is force closure with ``Q ≥ q``.  A grasp proven invalid (not FC, or
FC with ``Q < q``) is an *obstacle*: no valid box contains it.  So the
largest box that contains no obstacle found so far and lies on reachable
samples bounds every valid box, in particular every certified region set.

:class:`ObstacleLattice` keeps the obstacles in a dense boolean array over a
*lattice* of sample indices (every ``g``-th sample of each link, ``g = 1``
when the whole grid fits in :data:`MAX_LATTICE_CELLS` cells) and answers
"is there an obstacle-free box whose every arc is at least ``s`` long?" with
one cyclic window sum per axis (:meth:`ObstacleLattice.decide`); the bound on
the smallest region is the largest ``s`` with a yes, found by bisection over
the arc lengths that occur, and only re-checked as obstacles arrive (it never
rises).  On a coarse lattice only lattice obstacles count and each arc must
hold the lattice points that every arc of length ``s`` starting there holds:
weaker, still sound.  The bound on the total (:meth:`ObstacleLattice.total_bound`)
is the sum over contacts of the longest obstacle-free arc with the other
contacts at single lattice points.
"""

from __future__ import annotations

import itertools

import numpy as np

from .icr_regions import _segment_lengths
from .tolerance import BOUND_ARC_RTOL

__all__ = ["MAX_LATTICE_CELLS", "ObstacleLattice", "box_arcs", "box_centre"]

#: Largest number of lattice cells (grasps) the obstacle array may have by default; a larger grid is thinned to
#: every g-th sample of each link.  A memory and speed switch (one decision reads every cell once per contact):
#: the bound stays sound, only coarser.
MAX_LATTICE_CELLS = 1_000_000

_NONE = np.iinfo(np.int64).max  # "no arc starts here" in window counts

#: Obstacle-free boxes kept from a successful decision (spread over the lattice), where probes look next.
WITNESSES = 8


def box_arcs(obj, links, box) -> list:
    """Arc length of each side of ``box`` (one ``(start, size)`` per contact, sizes in samples), as a region's."""
    out = []
    for link, (start, size) in zip(links, box):
        seg = _segment_lengths(obj, link)
        n = seg.size
        out.append(float(seg.sum()) if size >= n else float(seg[(start + np.arange(size - 1)) % n].sum()))
    return out


def box_centre(obj, links, box) -> list:
    """The grasp at the middle of ``box`` (one ``(start, size)`` per contact): ``(link, index)`` pairs, the middle
    sample of each side (the lower of the two middle ones of an even side), as a region's middle."""
    return [(int(link), int((start + (size - 1) // 2) % obj.links[int(link)].size))
            for link, (start, size) in zip(links, box)]


def _window_any(A: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """``R[b] = A[b] | A[b+1] | … | A[b+counts[b]-1]`` along axis 0, cyclically; True where ``counts[b]`` is
    ``_NONE`` (no window: blocked).  Doubling tables: ``T_j[i]`` is the OR of ``2^j`` rows from ``i``, and a
    window of ``p`` rows is ``T_j[b] | T_j[b + p - 2^j]`` with ``2^j ≤ p < 2^(j+1)``."""
    P = A.shape[0]
    ok = counts != _NONE
    p = np.where(ok, np.minimum(counts, P), 1)
    level = np.floor(np.log2(p)).astype(np.int64)
    T = np.concatenate([A, A], axis=0)
    out = np.ones_like(A)
    for j in range(int(level.max()) + 1):
        if j:
            h = 1 << (j - 1)
            T = T[:-h] | T[h:]
        sel = np.flatnonzero(ok & (level == j))
        if sel.size:
            out[sel] = T[sel] | T[sel + p[sel] - (1 << j)]
    return out


class ObstacleLattice:
    """Invalid grasps of one contact layout and the largest box that avoids them.

    Parameters
    ----------
    obj : ArticulatedObject
        A 2D object (contours).
    links : sequence of int, shape (k,)
        The link of each contact, in the order grasps are given to :meth:`add`.
    max_cells : int
        Lattice size limit (:data:`MAX_LATTICE_CELLS`).
    """

    def __init__(self, obj, links, *, max_cells: int = MAX_LATTICE_CELLS):
        self.links = [int(link) for link in links]
        self.k = len(self.links)
        self.n = [obj.links[link].size for link in self.links]
        g = 1
        while np.prod([float(-(-n // g)) for n in self.n]) > max_cells:
            g += 1
        self.stride = g
        self.pos = [np.arange(0, n, g) for n in self.n]  # lattice sample indices per contact
        self.shape = tuple(p.size for p in self.pos)
        self.obstacles = np.zeros(self.shape, dtype=bool)
        self.tested = np.zeros(self.shape, dtype=bool)  # lattice grasps judged (valid or not)
        self.seg = [_segment_lengths(obj, link) for link in self.links]
        self.reach = [np.asarray(obj.reachable(link), dtype=bool) for link in self.links]
        groups = {}
        for c, link in enumerate(self.links):
            groups.setdefault(link, []).append(c)
        self.groups = list(groups.values())
        perms = [list(itertools.permutations(grp)) for grp in self.groups]
        self.perms = []  # column orders equal to the identity up to swapping contacts of one link
        for choice in itertools.product(*perms):
            order = list(range(self.k))
            for grp, p in zip(self.groups, choice):
                for c, d in zip(grp, p):
                    order[c] = d
            self.perms.append(order)
        self.values = [self._arc_values(c) for c in range(self.k)]
        self._all_values = np.unique(np.concatenate(self.values))
        self._hi = self._all_values.size - 1  # index of the last value found feasible (the bound never rises)
        self._dirty = True
        self._empty = True  # no obstacle yet
        self.last_witnesses = []  # free boxes of the last successful decision, spread over the lattice
        self.witnesses = []  # those of the current bound
        self.visits = 0  # cells read by decisions so far, times the contacts (a measure of the work, not time)
        self._bound = None
        self._witness = None

    @property
    def exact(self) -> bool:
        """Every sample is a lattice point (the bound uses every obstacle found)."""
        return self.stride == 1

    def _arc_values(self, c: int) -> np.ndarray:
        seg = self.seg[c]
        n = seg.size
        S = np.concatenate([[0.0], np.cumsum(np.concatenate([seg, seg]))])
        a = np.arange(n)
        m = np.arange(1, n)  # partial arcs of m samples: m - 1 segments
        vals = S[a[:, None] + m[None, :] - 1] - S[a[:, None]]
        return np.unique(np.concatenate([vals.ravel(), [float(seg.sum())]]))

    # -- obstacles ---------------------------------------------------------------------------------------------

    def add(self, grasps, invalid, repeated: bool = False) -> int:
        """Record judged grasps; those with ``invalid`` True become obstacles.

        Parameters
        ----------
        grasps : array of int, shape (B, k)
            Sample index of each contact, contacts in this lattice's order (any order within one link).
        invalid : array of bool, shape (B,)
            True only for grasps *proven* not FC or FC with ``Q < q`` (never for an undecided one).
        repeated : bool
            Also record grasps with two contacts on one sample (skipped by default: the bound is over boxes of
            grasps of distinct samples; the benchmark uses this for boxes whose every grasp, repeated samples
            too, is judged, as ``verify`` draws them).

        Returns
        -------
        int
            New obstacles recorded (grasps off the lattice, or with two contacts on one sample, are skipped).
        """
        G = np.asarray(grasps, dtype=np.int64).reshape(-1, self.k)
        bad = np.asarray(invalid, dtype=bool).reshape(-1)
        keep = np.all(G % self.stride == 0, axis=1)
        for grp in [] if repeated else self.groups:
            for c, d in itertools.combinations(grp, 2):
                keep &= G[:, c] != G[:, d]
        G, bad = G[keep] // self.stride, bad[keep]
        new = 0
        for order in self.perms:
            idx = tuple(G[:, order].T)
            self.tested[idx] = True
            if bad.any():
                sub = tuple(G[bad][:, order].T)
                new += int(np.count_nonzero(~self.obstacles[sub]))
                self.obstacles[sub] = True
        if new:
            self._dirty = True
            self._empty = False
        return new

    def add_pairs(self, pairs, invalid: bool) -> int:
        """:meth:`add` of one grasp given as ``(link, index)`` pairs in any contact order."""
        row = [0] * self.k
        free = {tuple(grp): list(grp) for grp in self.groups}
        by_link = {self.links[grp[0]]: free[tuple(grp)] for grp in self.groups}
        for link, index in pairs:
            slots = by_link.get(int(link))
            if not slots:
                return 0
            row[slots.pop(0)] = int(index)
        return self.add([row], [invalid])

    # -- the decision ------------------------------------------------------------------------------------------

    def _windows(self, c: int, s: float):
        """Lattice windows of contact ``c`` for arcs of length ≥ ``s``.

        Returns
        -------
        counts : ndarray of int64, shape (P,)
            For lattice index ``b``, the fewest lattice points of a reachable arc of length ≥ ``s`` whose first
            lattice point is ``b`` (``_NONE``: no such arc).
        vacuous : bool
            Some such arc holds no lattice point (the contact then constrains nothing).
        """
        seg, reach, pos = self.seg[c], self.reach[c], self.pos[c]
        n, P = seg.size, pos.size
        S = np.concatenate([[0.0], np.cumsum(np.concatenate([seg, seg]))])
        a = np.arange(n)
        need = s - BOUND_ARC_RTOL * max(abs(s), float(seg.sum()))  # rounding never makes a window longer
        if need <= 0:
            m = np.ones(n, dtype=np.int64)
        else:
            j = np.searchsorted(S, S[a] + need, side="left")  # first j with S[j] - S[a] >= need: m = j - a + 1
            m = (j - a + 1).astype(np.int64)
            ring = m > n - 1  # a partial arc is too short: only the whole contour (n segments) can do
            m[ring] = np.where(float(seg.sum()) >= need, n, n + 1)
        ok = m <= n
        U = np.concatenate([[0], np.cumsum(np.concatenate([~reach, ~reach]))])
        mm = np.minimum(m, n)
        ok &= (U[a + mm] - U[a]) == 0
        pos2 = np.concatenate([pos, pos + n])
        first = np.searchsorted(pos2, a, side="left")
        count = np.searchsorted(pos2, a + mm - 1, side="right") - first
        counts = np.full(P, _NONE, dtype=np.int64)
        np.minimum.at(counts, first[ok] % P, np.minimum(count[ok], P))
        return counts, bool(np.any(count[ok] == 0))

    def decide(self, s):
        """Is there an obstacle-free reachable box whose side ``c`` is an arc of length ≥ ``s[c]``?

        Parameters
        ----------
        s : float or sequence of float, shape (k,)

        Returns
        -------
        None, or the witness box as one ``(start, size)`` per contact (sample indices; ``()`` when the lattice
        is too coarse to constrain some contact)
        """
        s = np.broadcast_to(np.asarray(s, dtype=float), (self.k,))
        wins = [self._windows(c, float(s[c])) for c in range(self.k)]
        if any(v for _, v in wins):
            return ()
        if not all((counts != _NONE).any() for counts, _ in wins):
            return None
        if self._empty:  # no obstacle: the first feasible corner of each contact
            corner = [int(np.flatnonzero(counts != _NONE)[0]) for counts, _ in wins]
            self.last_witnesses = [self._box(corner, wins)]
            return self.last_witnesses[0]
        A = self.obstacles
        self.visits += A.size * self.k
        for c, (counts, _) in enumerate(wins):
            A = np.moveaxis(_window_any(np.moveaxis(A, c, 0), counts), 0, c)
        free = np.flatnonzero(~A.ravel())
        if free.size == 0:
            return None
        spread = free[np.unique(np.linspace(0, free.size - 1, WITNESSES).astype(np.int64))]
        self.last_witnesses = [self._box(np.unravel_index(f, self.shape), wins) for f in spread]
        return self.last_witnesses[0]

    def _box(self, corner, wins) -> tuple:
        box = []
        for c, (counts, _) in enumerate(wins):
            b, p = int(corner[c]), int(counts[corner[c]])
            pos, n = self.pos[c], self.n[c]
            start = int(pos[b])
            last = int(pos[(b + p - 1) % pos.size])
            box.append((start, int((last - start) % n + 1)))
        return tuple(box)

    # -- bounds ------------------------------------------------------------------------------------------------

    def bound(self, refresh: bool = True):
        """``(upper bound on the smallest region's arc length, witness box or None)``.

        ``refresh=False`` returns the last bound (sound, possibly looser) without new work, once there is one.

        ``-inf`` with no witness when even single grasps are all obstacles (no valid grasp on the lattice).
        """
        if not self._dirty or (self._bound is not None and not refresh):
            return self._bound, self._witness
        V = self._all_values
        if self._bound is None:  # first call: bisect without obstacles (cheap), then gallop from there
            empty, self._empty = self._empty, True
            lo, top = -1, V.size
            while top - lo > 1:
                mid = (lo + top) // 2
                lo, top = (mid, top) if self.decide(V[mid]) is not None else (lo, mid)
            self._empty = empty
            self._hi = max(lo, 0)
        hi = self._hi
        box = self.decide(V[hi])
        if box is None:
            lo, top, step = hi - 1, hi, 1  # galloping down: the bound usually drops by a little
            while lo >= 0:
                trial = self.decide(V[lo])
                if trial is not None:
                    box = trial
                    break
                top, lo, step = lo, lo - step, 2 * step
            lo = max(lo, -1)  # V[lo] feasible (lo = -1: none known), V[top] infeasible
            while top - lo > 1:
                mid = (lo + top) // 2
                trial = self.decide(V[mid])
                if trial is None:
                    top = mid
                else:
                    lo, box = mid, trial
            hi = lo
        self._hi = max(hi, 0)
        self._bound = float(V[hi]) if hi >= 0 else float("-inf")
        self._witness = box if hi >= 0 else None
        self.witnesses = list(self.last_witnesses) if box else []
        self._dirty = False
        return self._bound, self._witness

    def total_bound(self) -> float:
        """Upper bound on the total arc length of a valid box: Σ over contacts of its longest obstacle-free arc
        with every other contact on one lattice point (each side of a valid box is such an arc)."""
        total = 0.0
        for c in range(self.k):
            V = self.values[c]
            lo, top = -1, V.size
            while top - lo > 1:
                mid = (lo + top) // 2
                s = np.zeros(self.k)
                s[c] = V[mid]
                if self.decide(s) is None:
                    top = mid
                else:
                    lo = mid
            if lo < 0:
                return float("-inf")
            total += float(V[lo])
        return total

    def probes(self, box, rng, count: int) -> np.ndarray:
        """Up to ``count`` untested lattice grasps inside ``box`` (``(start, size)`` per contact), shape (B, k)."""
        if not box:
            return np.zeros((0, self.k), dtype=np.int64)
        axes = []
        for c, (start, size) in enumerate(box):
            idx = (start + np.arange(size)) % self.n[c]
            axes.append(idx[idx % self.stride == 0] // self.stride)
        cells = int(np.prod([a.size for a in axes]))
        if cells <= 4 * count:
            grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, self.k)
        else:
            grid = np.stack([a[rng.integers(a.size, size=4 * count)] for a in axes], axis=1)
        grid = grid[~self.tested[tuple(grid.T)]]
        for grp in self.groups:
            for c, d in itertools.combinations(grp, 2):
                grid = grid[grid[:, c] != grid[:, d]]
        grid = np.unique(grid, axis=0)
        if grid.shape[0] > count:
            grid = grid[rng.choice(grid.shape[0], size=count, replace=False)]
        return grid * self.stride
