"""Conic facets on thin hulls (μ ≲ 1e-5): checked, retried, and a HullError when nothing is consistent.

A review found ``facets`` of the conic backend raising HullError on 7-19 %
of random grasps at μ 1e-9..1e-8 (each contact's two primitives within μ of
each other: sliver facets whose visibility tests are inconsistent in
floating point), and, measured here, the incremental hull also returned
silently broken hulls (a point 1e-7 beyond a facet, a ridge not shared by
two facets) on about 5 % more.  Now every hull is checked and the ways of
``HULL_ATTEMPTS`` are tried in turn; what remains is a HullError, never
unchecked facets (the measured rate is in docs/concepts.md §4: 6.8 % of
random grasps of the built-ins at μ 1e-9..1e-6, nearly all on
palm_two_fingers, where most grasps still fail).
"""

from __future__ import annotations

import numpy as np
import pytest

from icr_opt import load_object
from icr_opt.backends import get_backend
from icr_opt.polytope import HullError
from icr_opt.search import default_contacts_per_link
from icr_opt.tolerance import DEFAULT, wrench_scale
from icr_opt.wrench import contact_set

CONIC = get_backend("conic")


def _random_reachable(obj, n, rng):
    links = np.repeat(np.arange(obj.n_links), default_contacts_per_link(obj))
    pools = [np.flatnonzero(obj.reachable(i)) for i in range(obj.n_links)]
    return [[(int(l), int(pools[l][rng.integers(pools[l].size)])) for l in links] for _ in range(n)]


def _check_facets(points, F):
    """Every point beneath every facet within the incidence tolerance; each facet holds d points."""
    d = points.shape[1]
    above = points @ F.normals.T - F.offsets                  # (N, F), original coordinates
    scale = wrench_scale(points)
    # the tolerance is applied in normalized coordinates: allow its size here, mapped generously
    assert np.all(above <= 1e-6 * scale), float(above.max() / scale)
    assert np.all(F.incidence.sum(axis=1) >= d)


def _sweep(names, mus, n, seed):
    rng = np.random.default_rng(seed)
    done = failed = 0
    for name in names:
        obj = load_object(name)
        for mu in mus:
            for g in _random_reachable(obj, n, rng):
                cs = contact_set(obj, g, mu=mu)
                try:
                    F = CONIC.facets(cs, DEFAULT)
                except HullError as e:
                    assert "ways tried" in str(e)
                    failed += 1
                    continue
                done += 1
                if F.n_facets:
                    _check_facets(cs.points, F)
    return done, failed


def test_thin_hull_facets_are_checked_or_refused():
    done, failed = _sweep(["slider", "paper_ex3", "four_bar"], [1e-9, 1e-8], 15, 2)
    assert done + failed == 90 and failed <= 9
    # palm_two_fingers (d = 7, eight contacts) holds nearly all the remaining failures (docs/concepts.md §4)
    done, failed = _sweep(["palm_two_fingers"], [1e-9], 15, 3)
    assert done + failed == 15 and done >= 1


@pytest.mark.slow
def test_thin_hull_failure_rate_over_every_builtin():
    import icr_opt

    done, failed = _sweep(sorted(icr_opt.builtin_examples()), [1e-9, 1e-8, 1e-6], 50, 9)
    assert failed <= 0.10 * (done + failed)
