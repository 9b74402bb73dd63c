"""The conic FC LP solved by a kept Clarabel solver (data updates) equals a fresh solve."""

from __future__ import annotations

import functools
import sys

import numpy as np

from icr_opt.backends import conic
from icr_opt.backends.conic import problems, solver
from icr_opt.tolerance import DEFAULT, column_scales
from icr_opt.wrench import ContactSet


def _sets(rng, n):
    """Random contact sets of a few shapes (FC and not FC mixed), k contacts in R^d."""
    shapes = [(3, 2), (3, 3), (4, 3), (5, 4), (6, 5)]
    return [ContactSet.from_arrays(rng.normal(size=(k, d, 2)) * rng.uniform(0.1, 10.0, size=(1, d, 1)),
                                   rng.uniform(0.2, 1.0, size=k)) for d, k in (shapes[i % len(shapes)] for i in range(n))]


def _fresh(cs):
    """t* and λ of the same LP from a new DefaultSolver with the default settings (presolve, equilibration on)."""
    X = cs.points / column_scales(cs.points)
    data = problems.fc_polyhedral(X.T)
    res = solver.clarabel.DefaultSolver(data.P, data.q, data.A.copy(), data.b, data.cones,
                                        solver.settings(DEFAULT)).solve()
    x = np.asarray(res.x)
    return x[-1], x[:-1]


def _in_two_orders(fn, items, rng):
    """``fn`` on every item from fresh caches, then again in a random order: (first list, second dict, order)."""
    solver.clear_cache()
    first = [fn(x) for x in items]
    solver.clear_cache()
    order = rng.permutation(len(items))
    return first, {int(i): fn(items[i]) for i in order}, order


def test_kept_solver_answers_equal_fresh_solves_in_any_order():
    rng = np.random.default_rng(3)
    sets = _sets(rng, 60)
    full = [cs for cs in sets if np.linalg.matrix_rank(cs.points) == cs.points.shape[1]]
    assert len(full) >= 50
    first, second, order = _in_two_orders(conic.force_closure, full, rng)
    n_fc = 0
    for i, cs in enumerate(full):
        a, b = first[i], second[i]
        if not np.isfinite(a.margin):   # decided in numpy (origin outside the affine hull): no LP
            continue
        t, lam = _fresh(cs)
        # the same numbers whichever problem the kept solver saw before
        assert a.margin == b.margin
        # and those of a fresh solver with Clarabel's default presolve and equilibration
        assert abs(a.margin - t) <= 1e-13
        if a.force_closure:
            n_fc += 1
            assert np.max(np.abs(a.multipliers - lam)) <= 1e-12
            assert np.array_equal(a.multipliers, b.multipliers)
        else:
            assert np.array_equal(a.direction, b.direction)
    assert n_fc >= 5
    # one kept solver per shape, not one per call
    assert solver.cache_info()["fc_polyhedral"]["solves"] == len(order) - sum(not np.isfinite(r.margin) for r in first)
    assert len(solver._kept()) <= 5


def test_threads_get_the_answers_of_one_thread():
    """Templates and kept solvers are per thread: concurrent calls on same-shaped LPs give the serial answers."""
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(9)
    sets = [ContactSet.from_arrays(rng.normal(size=(5, 4, 2)), rng.uniform(0.2, 1.0, size=5)) for _ in range(40)]
    serial = [conic.force_closure(cs).margin for cs in sets]

    def run(offset):
        out = []
        for r in range(15):
            i = (offset + 7 * r) % len(sets)
            out.append((i, conic.force_closure(sets[i]).margin))
        return out

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads between almost every bytecode: races would show
    try:
        with ThreadPoolExecutor(4) as pool:
            results = [x for part in pool.map(run, range(40)) for x in part]
    finally:
        sys.setswitchinterval(old)
    assert len(results) == 600
    assert all(m == serial[i] or (np.isinf(m) and np.isinf(serial[i])) for i, m in results)


def test_kept_support_solver_answers_equal_fresh_solves():
    """Conic Q's support LP on a kept solver (one per number of primitives, cost updated) = a fresh solve."""
    rng = np.random.default_rng(11)
    solver.clear_cache()
    cases = []
    for i in range(300):
        N = int(rng.integers(3, 40))
        v = rng.normal(size=N) * rng.uniform(1e-3, 1.0, size=N)
        cases.append(v / np.max(np.abs(v)))  # unit largest |cost|, as conic quality scales it
    kept = [solver.solve(problems.support_polyhedral(v), DEFAULT, reuse=True, accept=("Solved",)) for v in cases]
    for v, sol in zip(cases, kept):
        data = problems.support_polyhedral(v)
        fresh = solver.clarabel.DefaultSolver(data.P, data.q, data.A, data.b, data.cones,
                                              solver.settings(DEFAULT)).solve()
        assert str(fresh.status) == "Solved"
        assert abs(sol.objective - fresh.obj_val) <= 1e-13
        assert np.max(np.abs(sol.values["lam"] - np.asarray(fresh.x))) <= 1e-12
        assert abs(-sol.objective - np.max(v)) <= 1e-9   # the support value is the largest cost
    # one kept solver per N, not one per call
    assert sum(1 for key in solver._kept() if key[0][0] == "support_polyhedral") == len({v.size for v in cases})


def test_conic_quality_support_lp_reuse_does_not_change_q():
    """Q and its bounds from conic quality are the same whichever support LPs the kept solvers saw before."""
    rng = np.random.default_rng(5)
    sets = [cs for cs in _sets(rng, 160) if hull_fc(cs)]
    assert len(sets) >= 20
    first, second, _ = _in_two_orders(functools.partial(conic.quality, support_lp=True), sets, rng)
    for i, a in enumerate(first):
        b = second[i]
        assert (a.quality, a.lower, a.upper) == (b.quality, b.lower, b.upper)
        assert np.array_equal(a.normal, b.normal)


def hull_fc(cs) -> bool:
    from icr_opt.backends import hull

    fc = hull.force_closure(cs)
    return fc.force_closure and not fc.undecided
