"""Benchmark of ``--optimize regions`` against the exact optimum, and of its proven upper bound (issue 23).

Six small objects built here (a rigid pentagon with 3 contacts, a rigid
ellipse with 4, two 2-link chains with 4 and 3 contacts; 30–60 samples per
link; and, added with the cover of :mod:`icr_opt.region_cover` and never
used while its constants were chosen, a rigid triangle with 4 contacts and a
3-link chain with 2+1+1; and one more, a 2-link quadrilateral and ellipse
with 2+1 contacts, added after the cover's constants were fixed and never
run before the benchmark of the report).  For each, every grasp of the layout is certified
(:func:`icr_opt.batch.certify_many`, distinct samples, contacts of one link
unordered), and for thresholds ``q`` = 0.2, 0.4, 0.6 of the best Q found the
exact optimum is computed: the largest box (one arc per contact) holding no
invalid grasp (not FC, or ``Q < q``), by smallest region arc length, found by
:class:`icr_opt.region_bound.ObstacleLattice` with every invalid grasp as an
obstacle on the full grid (the test suite checks that construction against a
box-by-box brute force).  Then ``solve(min_quality=q)`` in paper mode and
with ``optimize="regions"`` at each budget, seed 0: the smallest region as a
fraction of the optimum, the total against the optimum box's total, the
reported ``upper_bound`` against the optimum (it must never be below), and
``verify_icrs`` of every returned region set, and how it is proven
(``certified_by``: the zone rule alone, or a cover).  ``--zones`` also runs
the largest budget with ``cover=False`` (zone-rule regions only), for
comparison.  Last, paper_ex4 (too large to enumerate) at 2 and 10 s, with and
without the cover: smallest region, total and the bound's ratio.

Five more instances, held out (:data:`HELD_OUT`: a rigid hexagon with 3 contacts, a 2-link triangle and
ellipse with 2+2, a 3-link chain of polygons with 1+1+1, a rigid kite with 4, a 2-link ellipse and pentagon with
1+2), were written before the box walk's benchmark; the first three were run once during its development by
mistake, the last two (:data:`UNSEEN`) only by the benchmark.  Six more (:data:`FRESH`: a rigid L-shape and a
rigid ellipse with 3 contacts, a rigid irregular pentagon with 4, a 2-link pentagon and triangle with 2+1, two
3-link chains with 1+1+1 and 1+2+1) were written after the optimizer's last change and are run only by the
benchmark of the report (:func:`fresh_instances`).  The optimum judges every grasp of a box, two contacts on one sample too (``verify_icrs`` draws
them); the optimum over grasps of distinct samples only is reported beside it where it differs.

Run: ``python benchmarks/bench_optimal.py [--quick] [--json] [--zones]``; ``--plot FILE.png`` also draws the mean
fraction of the optimum against the budget.
"""

from __future__ import annotations

import itertools
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from icr_opt.batch import certify_many  # noqa: E402
from icr_opt.errors import IcrError  # noqa: E402
from icr_opt.icr import verify_icrs  # noqa: E402
from icr_opt.model import link_from_ellipse, link_from_polygon, serial_object  # noqa: E402
from icr_opt.optimize import solve  # noqa: E402
from icr_opt.region_bound import ObstacleLattice, box_arcs  # noqa: E402
from icr_opt.wrench import PAPER_BASIS  # noqa: E402

BUDGETS = (1.0, 2.0, 10.0)
QUICK_BUDGETS = (0.5, 1.0)

#: Instances added with the cover (issue 23): the first two were run while its constants were chosen, the last
#: one only by the benchmark of the report.
NEW_INSTANCES = ("rigid triangle, 4 contacts", "3-link ellipses, 2+1+1 contacts", "2-link quad+ellipse, 2+1 contacts")
#: Held-out instances of the box walk of :mod:`icr_opt.region_cover`, written before the benchmark of the report.
#: The first three were run once while the walk was developed (a name filter matched them by mistake; no setting
#: was chosen on them); the last two only by the benchmark of the report.
HELD_OUT = ("rigid hexagon, 3 contacts", "2-link triangle+ellipse, 2+2 contacts", "3-link polygon chain, 1+1+1 contacts",
            "rigid kite, 4 contacts", "2-link ellipse+pentagon, 1+2 contacts")
UNSEEN = HELD_OUT[3:]
#: Held out: written after the optimizer's last change, run only by the benchmark of the report
#: (:func:`fresh_instances`); no setting of the optimizer was chosen with them.
FRESH = ("rigid L-shape, 3 contacts", "rigid ellipse, 3 contacts", "rigid irregular pentagon, 4 contacts",
         "2-link pentagon+triangle, 2+1 contacts", "3-link ellipse+quad+ellipse, 1+1+1 contacts",
         "3-link quad+ellipse+triangle, 1+2+1 contacts")
FRACTIONS = (0.2, 0.4, 0.6)


def instances() -> list:
    """``(name, object, contacts per link)`` of the benchmark's own objects."""
    pent = link_from_polygon([[0, 0], [2.2, 0.1], [2.6, 1.3], [1.2, 2.0], [-0.2, 1.1]], 0.16)
    ell = link_from_ellipse([0, 0], [1.5, 0.8], 0.3, samples=30)
    a0 = link_from_ellipse([0, 0], [1.0, 0.45], 0.0, samples=30)
    a1 = link_from_ellipse([1.7, 0.2], [0.9, 0.4], 0.2, samples=30)
    b0 = link_from_polygon([[-1, -0.4], [1, -0.4], [1, 0.4], [-1, 0.4]], 0.16)
    b1 = link_from_ellipse([1.6, 0.5], [0.8, 0.5], 0.6, samples=40)
    tri = link_from_polygon([[0, 0], [2.4, 0.2], [1.0, 1.9]], 0.16)
    d0 = link_from_polygon([[-1, -0.5], [0.9, -0.4], [1.1, 0.5], [-0.8, 0.6]], 0.15)
    d1 = link_from_ellipse([1.9, 0.4], [0.7, 0.5], 0.9, samples=40)
    c0 = link_from_ellipse([0, 0], [0.9, 0.4], 0.1, samples=30)
    c1 = link_from_ellipse([1.5, 0.3], [0.8, 0.35], -0.3, samples=30)
    c2 = link_from_ellipse([2.8, -0.2], [0.7, 0.45], 0.4, samples=30)
    hexa = link_from_polygon([[0, 0], [1.8, -0.3], [2.9, 0.6], [2.5, 1.7], [0.9, 2.1], [-0.3, 1.0]], 0.2)
    e0 = link_from_polygon([[-0.9, -0.5], [0.8, -0.6], [0.3, 0.7]], 0.13)
    e1 = link_from_ellipse([1.5, 0.4], [0.7, 0.35], 0.5, samples=34)
    f0 = link_from_polygon([[-0.8, -0.4], [0.7, -0.5], [0.6, 0.5], [-0.7, 0.4]], 0.12)
    f1 = link_from_polygon([[1.0, -0.3], [2.2, -0.1], [1.7, 0.8]], 0.1)
    f2 = link_from_polygon([[2.5, 0.0], [3.6, -0.4], [3.9, 0.5], [3.0, 0.9]], 0.11)
    kite = link_from_polygon([[0, 0], [1.6, -0.6], [2.6, 0.4], [1.2, 1.5]], 0.18)
    g0 = link_from_ellipse([0, 0], [0.8, 0.5], -0.2, samples=36)
    g1 = link_from_polygon([[1.2, -0.5], [2.3, -0.6], [2.7, 0.3], [2.0, 0.9], [1.1, 0.5]], 0.13)
    return [
        ("rigid pentagon, 3 contacts", serial_object([pent], None, 0.5, name="pentagon"), (3,)),
        ("rigid ellipse, 4 contacts", serial_object([ell], None, 0.3, name="ellipse4"), (4,)),
        ("2-link ellipses, 2+2 contacts", serial_object([a0, a1], [[-0.6, 0], [0.85, 0.1], [2.5, 0.5]], 0.5,
                                                        name="two_ellipses"), (2, 2)),
        ("2-link box+ellipse, 1+2 contacts", serial_object([b0, b1], [[-0.5, 0], [0.95, 0.3], [2.2, 0.9]], 0.6,
                                                           name="box_ellipse"), (1, 2)),
        # added with the cover (issue 23), never seen while its constants were chosen
        ("rigid triangle, 4 contacts", serial_object([tri], None, 0.4, name="triangle4"), (4,)),
        ("3-link ellipses, 2+1+1 contacts", serial_object([c0, c1, c2], [[-0.6, 0], [0.8, 0.2], [2.2, 0.1],
                                                                          [3.4, -0.3]], 0.6, name="three_ellipses"),
         (2, 1, 1)),
        # added after the cover's constants were fixed: never run before the benchmark of the report
        ("2-link quad+ellipse, 2+1 contacts", serial_object([d0, d1], [[-0.4, 0], [1.0, 0.2], [2.5, 0.7]], 0.55,
                                                            name="quad_ellipse"), (2, 1)),
        # held out (HELD_OUT): run only by the benchmark of the report
        ("rigid hexagon, 3 contacts", serial_object([hexa], None, 0.45, name="hexagon3"), (3,)),
        ("2-link triangle+ellipse, 2+2 contacts", serial_object([e0, e1], [[-0.5, 0], [0.85, 0.25], [2.2, 0.7]], 0.6,
                                                                name="triangle_ellipse"), (2, 2)),
        ("3-link polygon chain, 1+1+1 contacts", serial_object([f0, f1, f2], [[-0.5, 0], [0.85, -0.2], [2.35, 0.3],
                                                                               [3.8, 0.2]], 0.7, name="polygon_chain"),
         (1, 1, 1)),
        ("rigid kite, 4 contacts", serial_object([kite], None, 0.5, name="kite4"), (4,)),
        ("2-link ellipse+pentagon, 1+2 contacts", serial_object([g0, g1], [[-0.4, 0.1], [0.9, -0.1], [2.4, 0.2]], 0.55,
                                                                name="ellipse_pentagon"), (1, 2)),
    ]


def fresh_instances() -> list:
    """The :data:`FRESH` instances (held out), as :func:`instances`."""
    ell = serial_object([link_from_polygon([[0, 0], [2.0, 0], [2.0, 0.7], [0.7, 0.7], [0.7, 1.8], [0, 1.8]], 0.2)],
                        None, 0.5, name="l_shape3")
    oval = serial_object([link_from_ellipse([0, 0], [1.2, 0.7], -0.4, samples=40)], None, 0.4, name="ellipse3")
    pent = serial_object([link_from_polygon([[0, 0], [1.9, -0.2], [2.3, 0.9], [1.0, 1.7], [-0.4, 0.8]], 0.2)],
                         None, 0.45, name="pentagon4")
    h0 = link_from_polygon([[-1.0, -0.3], [0.2, -0.6], [0.9, 0.1], [0.3, 0.8], [-0.8, 0.5]], 0.13)
    h1 = link_from_polygon([[1.3, -0.4], [2.4, 0.0], [1.5, 0.7]], 0.1)
    two = serial_object([h0, h1], [[-0.5, 0.1], [1.05, 0.05], [2.2, 0.2]], 0.55, name="pentagon_triangle")
    k0 = link_from_ellipse([0, 0], [0.8, 0.45], 0.3, samples=32)
    k1 = link_from_polygon([[1.0, -0.5], [2.2, -0.4], [2.1, 0.5], [1.1, 0.4]], 0.12)
    k2 = link_from_ellipse([3.1, 0.1], [0.75, 0.4], -0.2, samples=32)
    three = serial_object([k0, k1, k2], [[-0.5, 0], [0.9, 0.0], [2.25, 0.05], [3.6, 0.1]], 0.6,
                          name="ellipse_quad_ellipse")
    m0 = link_from_polygon([[-0.9, -0.4], [0.7, -0.5], [0.8, 0.4], [-0.8, 0.5]], 0.14)
    m1 = link_from_ellipse([1.7, 0.1], [0.75, 0.45], 0.4, samples=30)
    m2 = link_from_polygon([[2.7, -0.4], [3.8, -0.1], [3.0, 0.7]], 0.12)
    chain = serial_object([m0, m1, m2], [[-0.5, 0], [0.95, 0.0], [2.45, 0.15], [3.5, 0.1]], 0.6,
                          name="quad_ellipse_triangle")
    return list(zip(FRESH, (ell, oval, pent, two, three, chain), ((3,), (3,), (4,), (2, 1), (1, 1, 1), (1, 2, 1))))


def enumerate_grasps(obj, counts):
    """Every grasp with distinct reachable samples, contacts of one link in increasing order: ``(G, Q, fc)``."""
    per_link = []
    for link, c in enumerate(counts):
        pool = np.flatnonzero(obj.reachable(link))
        per_link.append([(link, combo) for combo in itertools.combinations(pool.tolist(), c)])
    rows = [sum((list(idx) for _, idx in choice), []) for choice in itertools.product(*per_link)]
    G = np.array(rows, dtype=np.int64)
    links = np.repeat(np.arange(len(counts)), counts)
    pairs = np.stack([np.broadcast_to(links, G.shape), G], axis=-1)
    cert = certify_many(obj, pairs, basis=PAPER_BASIS, margins=False)
    return G, links, np.asarray(cert.quality), np.asarray(cert.force_closure)


def enumerate_repeated(obj, counts):
    """Every grasp with two contacts of one link on one sample (reachable samples, contacts of one link in
    non-decreasing order): ``(G, Q, fc)``; empty when no link has two contacts."""
    per_link = []
    for link, c in enumerate(counts):
        pool = np.flatnonzero(obj.reachable(link))
        per_link.append([list(combo) for combo in itertools.combinations_with_replacement(pool.tolist(), c)])
    rows = [sum(choice, []) for choice in itertools.product(*per_link)
            if any(len(set(idx)) < len(idx) for idx in choice)]
    links = np.repeat(np.arange(len(counts)), counts)
    if not rows:
        return np.zeros((0, links.size), dtype=np.int64), np.zeros(0), np.zeros(0, dtype=bool)
    G = np.array(rows, dtype=np.int64)
    pairs = np.stack([np.broadcast_to(links, G.shape), G], axis=-1)
    cert = certify_many(obj, pairs, basis=PAPER_BASIS, margins=False)
    return G, np.asarray(cert.quality), np.asarray(cert.force_closure)


def exact_optimum(obj, links, G, invalid, repeated=None) -> tuple:
    """``(smallest arc, total arc of that box)`` of the largest box free of the ``invalid`` grasps.

    ``repeated``: ``(grasps, invalid)`` of the grasps with two contacts on one sample, also obstacles when invalid
    (the box's every grasp judged, as ``verify_icrs`` draws them); without it, such grasps are not judged, and a box
    of arcs of one link that overlap so much that it holds no grasp of distinct samples counts as valid."""
    lattice = ObstacleLattice(obj, links, max_cells=int(np.prod([obj.links[i].size for i in links])))
    assert lattice.exact
    lattice.add(G[invalid], np.ones(int(invalid.sum()), dtype=bool))
    if repeated is not None and repeated[1].any():
        lattice.add(repeated[0][repeated[1]], np.ones(int(repeated[1].sum()), dtype=bool), repeated=True)
    value, box = lattice.bound()
    return float(value), float(sum(box_arcs(obj, links, box))) if box else float("nan")


def zone_rule_best(obj, links, valid, q, sample: int = 400, seed: int = 0) -> float:
    """Largest smallest region the zone rule certifies from ``sample`` random valid grasps (a lower estimate of
    the best any grasp's regions reach at threshold ``q``)."""
    from icr_opt.icr import compute_icrs

    rng = np.random.default_rng(seed)
    rows = valid if valid.shape[0] <= sample else valid[rng.choice(valid.shape[0], sample, replace=False)]
    best = 0.0
    for row in rows:
        try:
            res = compute_icrs(obj, list(zip(links.tolist(), row.tolist())), min_quality=q)
        except IcrError:
            continue
        best = max(best, float(min(res.arc_lengths)))
    return best


def unsound_grasps(obj, regions, G, links, invalid) -> int:
    """Invalid grasps of the enumeration (rows of ``G``, contacts of one link in increasing order) that the region
    set ``regions`` (``(link, indices)`` per contact) contains, in any order of the contacts of one link."""
    bad = G[invalid]
    cols = {int(l): np.flatnonzero(links == l).tolist() for l in np.unique(links)}
    slots = {}
    for c, (link, _) in enumerate(regions):
        slots.setdefault(int(link), []).append(c)
    masks = []
    for link, idx in regions:
        m = np.zeros(obj.links[link].size, dtype=bool)
        m[np.asarray(idx, dtype=int)] = True
        masks.append(m)
    hit = np.zeros(bad.shape[0], dtype=bool)
    for choice in itertools.product(*[itertools.permutations(cols[l]) for l in slots]):
        inside = np.ones(bad.shape[0], dtype=bool)
        for l, perm in zip(slots, choice):
            for c, col in zip(slots[l], perm):
                inside &= masks[c][bad[:, col]]
        hit |= inside
    return int(hit.sum())


def _one(obj, counts, q, budget, seed=0, cover=True, truth=None):
    kw = dict(seed=seed, min_quality=q)
    try:
        sol = (solve(obj, counts, optimize="regions", budget=budget, cover=cover, **kw) if budget
               else solve(obj, counts, **kw))
    except IcrError as exc:
        return {"refused": str(exc).splitlines()[0]}
    arcs = sol.icrs.arc_lengths
    return {"smallest": float(min(arcs)), "total": float(sum(arcs)), "upper_bound": sol.upper_bound,
            "evaluations": sol.evaluations, "probes": sol.probes, "certified_by": sol.certified_by,
            "enumerated": sol.enumerated, "seconds": sol.seconds,
            "verify_ok": bool(verify_icrs(obj, sol.icrs, samples=300, seed=seed).ok),
            "unsound": None if truth is None else unsound_grasps(obj, [(r.link, r.indices) for r in sol.icrs.regions],
                                                                 *truth)}


def paper_ex4(budgets=(2.0, 10.0), seed=0) -> list:
    """paper_ex4 (5 contacts, 668 samples: not enumerable) with and without the cover at each budget."""
    from icr_opt.io import load_object

    obj = load_object(str(Path(__file__).resolve().parent.parent / "icr_opt" / "examples" / "paper_ex4.json"))
    rows = []
    for cover in (True, False):
        for b in budgets:
            sol = solve(obj, seed=seed, optimize="regions", budget=b, cover=cover)
            arcs = sol.icrs.arc_lengths
            rows.append({"cover": cover, "budget": b, "smallest": float(min(arcs)), "total": float(sum(arcs)),
                         "upper_bound": sol.upper_bound, "bound_ratio": sol.bound_ratio,
                         "certified_by": sol.certified_by, "enumerated": sol.enumerated,
                         "evaluations": sol.evaluations,
                         "verify_ok": bool(verify_icrs(obj, sol.icrs, samples=300, seed=seed).ok)})
    return rows


def run(quick: bool = False, zones: bool = False) -> dict:
    budgets = QUICK_BUDGETS if quick else BUDGETS
    rows = []
    for name, obj, counts in (instances()[:2] if quick else instances() + fresh_instances()):
        t0 = time.perf_counter()
        G, links, Q, fc = enumerate_grasps(obj, counts)
        R, QR, fcR = enumerate_repeated(obj, counts)
        t_enum = time.perf_counter() - t0
        qmax = float(Q[fc].max())
        for frac in FRACTIONS[:2] if quick else FRACTIONS:
            q = frac * qmax
            invalid = ~fc | (Q < q)
            distinct, _ = exact_optimum(obj, links, G, invalid)
            opt_small, opt_total = exact_optimum(obj, links, G, invalid, (R, ~fcR | (QR < q)))
            row = {"instance": name, "samples": [obj.links[i].size for i in range(obj.n_links)],
                   "grasps": int(G.shape[0]), "enumerate_s": t_enum, "fraction": frac, "q": q,
                   "valid": int((~invalid).sum()), "optimum_smallest": opt_small, "optimum_total": opt_total,
                   "optimum_distinct_smallest": distinct,
                   "paper": _one(obj, counts, q, None, truth=(G, links, invalid)), "budgets": {}}
            for b in budgets:
                row["budgets"][str(b)] = _one(obj, counts, q, b, truth=(G, links, invalid))
            if zones:
                row["zones_only"] = _one(obj, counts, q, budgets[-1], cover=False, truth=(G, links, invalid))
            row["zone_best"] = zone_rule_best(obj, links, G[~invalid], q)
            rows.append(row)
    return {"budgets": list(budgets), "rows": rows, "held_out": list(HELD_OUT + FRESH),
            "paper_ex4": [] if quick else paper_ex4()}


def _frac(r: dict, key: str, opt: float) -> str:
    if "refused" in r:
        return "refused"
    return f"{r[key] / opt:.2f}" if opt > 0 else "-"


def markdown(res: dict) -> str:
    budgets = [str(b) for b in res["budgets"]]
    head = " | ".join(f"{b} s" for b in budgets)
    zones = any("zones_only" in row for row in res["rows"])
    lines = ["## Optimal regions (`bench_optimal.py`, issue 23)", "",
             "Smallest region (and total) of the returned regions as a fraction of the exact optimum (largest box"
             " of valid grasps by smallest arc; total against that box's total), seed 0, `--min-quality q` with q"
             " a fraction of the best Q of the layout; `bound/opt`: the reported upper bound over the optimum at"
             " the largest budget (never below 1 = sound); `cover`: the set returned at the largest budget is"
             " proven by a cover (`zones+enumeration`, `c`) or by its grasp's zone rule (`z`); `unsound`: invalid"
             " grasps of the enumeration inside any returned set (paper mode and every budget); `verify`: every"
             " returned set passed `verify_icrs`.", "",
             "`zone`: the best smallest region the zone rule certifies around 400 random valid grasps (a lower"
             " estimate of what one grasp's zone-rule regions can reach), as a fraction of the optimum."
             + (f" `zones {budgets[-1]} s`: the optimizer with `cover=False` (zone-rule regions only)." if zones else ""),
             "",
             "`optimum`: every grasp of the box judged, two contacts on one sample too (as `verify_icrs` draws"
             " them); `distinct`: the optimum when only grasps of distinct samples are judged, where it differs (a"
             " box of arcs of one link overlapping so much that it holds no grasp of distinct samples then counts"
             " as valid); the bound must be above both.", "",
             f"| instance | grasps | q/Qmax | optimum | distinct | zone | paper | {head} |"
             + (f" zones {budgets[-1]} s |" if zones else "")
             + f" total at {budgets[-1]} s | bound/opt | cover | unsound | verify |",
             "|" + "---|" * (12 + len(budgets) + zones)]
    sound, verified, n_sets, unsound = True, True, 0, 0
    for row in res["rows"]:
        opt = row["optimum_smallest"]
        cells = [_frac(row["budgets"][b], "smallest", opt) for b in budgets]
        last = row["budgets"][budgets[-1]]
        ub = last.get("upper_bound")
        ratio = "-" if ub is None or opt <= 0 else f"{ub / opt:.2f}"
        distinct = row.get("optimum_distinct_smallest", opt)
        sound &= ub is None or ub >= max(opt, distinct) - 1e-12
        dcell = "=" if abs(distinct - opt) <= 1e-12 else f"{distinct:.3g}"
        sets = [row["paper"], *row["budgets"].values()] + ([row["zones_only"]] if "zones_only" in row else [])
        bad = 0
        for r in sets:
            if "verify_ok" in r:
                n_sets += 1
                verified &= r["verify_ok"]
                bad += r.get("unsound") or 0
        unsound += bad
        zone = f"{row['zone_best'] / opt:.2f}" if opt > 0 else "-"
        how = "-" if "certified_by" not in last else ("c" if last["certified_by"] != "zones" else "z")
        lines.append(f"| {row['instance']} | {row['grasps']} | {row['fraction']:g} | {opt:.3g} | {dcell} | {zone} |"
                     f" {_frac(row['paper'], 'smallest', opt)} | {' | '.join(cells)} |"
                     + (f" {_frac(row['zones_only'], 'smallest', opt)} |" if zones else "")
                     + f" {_frac(last, 'total', row['optimum_total'])} | {ratio} | {how} | {bad} |"
                     f" {'ok' if all(r.get('verify_ok', True) for r in sets) else 'FAIL'} |")

    def mean(key, b=None, names=None):
        vals = [(row["budgets"][b] if b else row[key])["smallest"] / row["optimum_smallest"] for row in res["rows"]
                if "smallest" in (row["budgets"][b] if b else row.get(key, {})) and row["optimum_smallest"] > 0
                and (names is None or row["instance"] in names)]
        return f"{np.mean(vals):.2f} ({len(vals)} served)" if vals else "-"

    means = [f"{b} s: {mean(None, b)}" for b in budgets] + ([f"zones only {budgets[-1]} s: {mean('zones_only')}"]
                                                            if zones else [])
    new = [n for n in NEW_INSTANCES if any(row["instance"] == n for row in res["rows"])]
    lines += ["", f"Mean fraction of the optimum (instances with an optimum > 0): {'; '.join(means)}."
              f" Bound never below the optimum (either definition): {sound}. Region sets checked: {n_sets}, all verified: {verified},"
              f" invalid grasps inside them (enumeration): {unsound}.", ""]
    held = [n for n in HELD_OUT if any(row["instance"] == n for row in res["rows"])]
    for label, names in [("the first four instances", [row["instance"] for row in res["rows"]
                                                       if row["instance"] not in NEW_INSTANCES + HELD_OUT + FRESH]),
                         ("the three instances added with the cover", new),
                         ("the earlier seven instances together", [row["instance"] for row in res["rows"]
                                                                   if row["instance"] not in HELD_OUT + FRESH]),
                         ("held out, run once during development by mistake", [n for n in held if n not in UNSEEN]),
                         ("held out, never run before this benchmark", [n for n in held if n in UNSEEN]),
                         ("all five held out", held),
                         ("six more held out, written after the optimizer's last change, never run before this"
                          " benchmark",
                          [n for n in FRESH if any(row["instance"] == n for row in res["rows"])])]:
        if names:
            parts = [f"{b} s: {mean(None, b, names)}" for b in budgets]
            if zones:
                parts.append(f"zones only {budgets[-1]} s: {mean('zones_only', None, names)}")
            lines += [f"- {label}: {'; '.join(parts)}"]
    lines.append("")
    if res.get("paper_ex4"):
        lines += ["paper_ex4 (5 contacts, not enumerable), seed 0:", "",
                  "| cover | budget | smallest | total | upper bound | best / bound | certified_by | enumerated |"
                  " evaluations | verify |", "|" + "---|" * 10]
        for r in res["paper_ex4"]:
            ub = "-" if r["upper_bound"] is None else f"{r['upper_bound']:.3f}"
            br = "-" if r["bound_ratio"] is None else f"{r['bound_ratio']:.3f}"
            lines.append(f"| {r['cover']} | {r['budget']:g} s | {r['smallest']:.4f} | {r['total']:.4f} | {ub} | {br} |"
                         f" {r['certified_by']} | {r['enumerated']} | {r['evaluations']} |"
                         f" {'ok' if r['verify_ok'] else 'FAIL'} |")
        lines.append("")
    return "\n".join(lines)


def groups(res: dict) -> list:
    """``(label, instance names)`` of the instance groups the report's means are given for."""
    names = [row["instance"] for row in res["rows"]]
    present = lambda group: [n for n in dict.fromkeys(names) if n in group]  # noqa: E731
    return [("development (the earlier seven)", present([n for n in names if n not in HELD_OUT + FRESH])),
            ("held out (five)", present(HELD_OUT)), ("held out, written last (six)", present(FRESH))]


def plot(res: dict, path: str) -> None:
    """Two panels against the budget: the smallest region over the optimum, the upper bound over the optimum;
    a thin line per instance and threshold, a thick one per group of instances (their mean)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    budgets = res["budgets"]
    xs = [0.3] + list(budgets)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    for (label, names), colour in zip(groups(res), ("tab:blue", "tab:orange", "tab:green")):
        rows = [row for row in res["rows"] if row["instance"] in names and row["optimum_smallest"] > 0]
        if not rows:
            continue
        fr = np.array([[row["paper"].get("smallest", np.nan) / row["optimum_smallest"]]
                       + [row["budgets"][str(b)].get("smallest", np.nan) / row["optimum_smallest"] for b in budgets]
                       for row in rows])
        ub = np.array([[np.nan if row["budgets"][str(b)].get("upper_bound") is None
                        else row["budgets"][str(b)]["upper_bound"] / row["optimum_smallest"] for b in budgets]
                       for row in rows])
        for y, u in zip(fr, ub):
            ax.plot(xs, y, color=colour, alpha=0.15, lw=0.8)
            bx.plot(budgets, u, color=colour, alpha=0.15, lw=0.8)
        # a refused run has no smallest region (nan): left out of the mean, as in the report's means
        ax.plot(xs, np.nanmean(fr, axis=0), color=colour, lw=2.5, marker="o", label=f"{label}: mean ({len(rows)} rows)")
        bx.plot(budgets, np.nanmean(ub, axis=0), color=colour, lw=2.5, marker="o", label=f"{label}: mean")
    for a in (ax, bx):
        a.set_xscale("log")
        a.set_xlabel("budget (s)")
        a.legend(fontsize=7)
    ax.set_xlabel("budget (s); 0.3 = paper mode")
    ax.set_ylabel("smallest region / exact optimum")
    ax.set_ylim(0, 1.05)
    bx.set_ylabel("reported upper bound / exact optimum")
    bx.set_yscale("log")
    bx.axhline(1.0, color="k", lw=0.8)
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    import argparse
    import json

    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--plot", default=None)
    ap.add_argument("--zones", action="store_true", help="also the largest budget with cover=False")
    a = ap.parse_args()
    result = run(a.quick, a.zones)
    if a.plot:
        plot(result, a.plot)
    print(json.dumps(result, indent=2) if a.json else markdown(result))
