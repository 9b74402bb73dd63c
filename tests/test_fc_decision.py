"""The one force-closure decision, at its edges (issue 10: defect 5 and the FC test gaps).

* The origin exactly on a facet is not force closure, in both backends, and
  the decision is strict: a margin equal to ``tol.margin`` is not FC.
* A margin tolerance below the solver's accuracy is refused.
* Huge friction (μ = 1e6) thins the hull only in column-normalized
  coordinates: the hull margin is taken where it does not shrink with μ, so
  hull and conic agree on every grasp outside the band.
"""

from __future__ import annotations

import numpy as np
import pytest

from icr_opt import load_object
from icr_opt.analysis import analyze_grasp
from icr_opt.backends import get_backend
from icr_opt.errors import InputError
from icr_opt.tolerance import DEFAULT, Tolerances, force_closure_verdict
from icr_opt.wrench import ContactSet


def on_facet_grasp() -> ContactSet:
    """Two contacts in R^2 with primitives (±1, 0) and (±1, 1): the origin lies on the hull's bottom edge."""
    G = np.array([[[0.0, 1.0], [0.0, 0.0]],    # n = (0, 0), t = (1, 0)
                  [[0.0, 1.0], [1.0, 0.0]]])   # n = (0, 1), t = (1, 0)
    cs = ContactSet.from_arrays(G, 1.0)
    np.testing.assert_array_equal(cs.points, [[1, 0], [-1, 0], [1, 1], [-1, 1]])
    return cs


@pytest.mark.parametrize("backend", ["hull", "conic"])
def test_origin_exactly_on_a_facet_is_not_force_closure(backend):
    be = get_backend(backend)
    cs = on_facet_grasp()
    fc = be.force_closure(cs, DEFAULT)
    assert fc.rank == 2 and not fc.force_closure
    assert abs(fc.margin) <= DEFAULT.margin  # on the boundary, up to the solver's rounding
    assert be.quality(cs, DEFAULT).quality == 0.0
    # lifting the bottom primitives a little below the origin makes it interior, and FC
    G = np.array([[[-0.05, 1.0], [0.0, 0.0]], [[0.0, 1.0], [1.0, 0.0]]])
    G[0, 1, 0] = -0.05
    assert be.force_closure(ContactSet.from_arrays(G, 1.0), DEFAULT).force_closure


def test_the_decision_is_strict_and_needs_full_rank():
    tol = DEFAULT
    assert not force_closure_verdict(3, 3, tol.margin, tol)          # equal: not FC
    assert force_closure_verdict(3, 3, np.nextafter(tol.margin, 1), tol)
    assert not force_closure_verdict(2, 3, 0.5, tol)                 # rank-deficient: never FC
    assert not force_closure_verdict(3, 3, 0.0, tol)


@pytest.mark.parametrize("margin", [0.0, 1e-12, 0.5 * DEFAULT.solver])
def test_margin_tolerance_below_the_solver_accuracy_is_refused(margin):
    with pytest.raises(InputError, match="margin"):
        Tolerances(margin=margin)
    Tolerances(margin=DEFAULT.solver)  # at the solver's accuracy: accepted
    with pytest.raises(InputError, match="margin"):
        Tolerances(margin=1e-7, solver=1e-6)


def _random_grasps(obj, n, seed):
    rng = np.random.default_rng(seed)
    sizes = [L.size for L in obj.links]
    for _ in range(n):
        yield [(0, int(rng.integers(sizes[0]))), (0, int(rng.integers(sizes[0]))),
               (1, int(rng.integers(sizes[1]))), (1, int(rng.integers(sizes[1])))]


def test_hull_and_conic_agree_at_huge_friction():
    """Issue repro: paper_ex1 with μ = 1e6; 5 of 30 grasps were FC by conic (margins 0.03–0.12) but not by hull."""
    obj = load_object("paper_ex1")
    band = DEFAULT.margin_band
    fc_count = 0
    for g in _random_grasps(obj, 30, seed=0):
        h = analyze_grasp(obj, g, backend="hull", mu=1e6)
        c = analyze_grasp(obj, g, backend="conic", mu=1e6)
        if abs(c.fc.margin) > band and abs(h.fc.margin) > band:
            assert h.force_closure == c.force_closure, g
        fc_count += c.force_closure
        if c.force_closure and c.fc.margin > 1e-3:
            # the hull margin lives where the band does not scale with μ: same order as the LP's t*
            assert h.force_closure and h.fc.margin > 0.1 * c.fc.margin, (g, h.fc.margin, c.fc.margin)
    assert fc_count >= 5


@pytest.mark.parametrize("mu", [1e3, 1e6])
def test_hull_margin_does_not_shrink_with_friction(mu):
    """FC is monotone in μ: a grasp FC at μ = 1 stays FC, and its hull margin does not fall like 1/μ."""
    obj = load_object("paper_ex1")
    checked = 0
    for g in _random_grasps(obj, 200, seed=3):
        base = analyze_grasp(obj, g, mu=1.0)
        if not base.force_closure or base.fc.margin < 1e-3:
            continue
        wide = analyze_grasp(obj, g, mu=mu)
        assert wide.force_closure and wide.fc.margin > 1e-3, (g, base.fc.margin, wide.fc.margin)
        checked += 1
        if checked == 10:
            break
    assert checked >= 5
