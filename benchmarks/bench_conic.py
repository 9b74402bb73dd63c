"""Benchmark: the ``conic`` backend (Clarabel's API) against ``hull`` (Qhull) and against the Clarabel floor.

Per operation — FC test, quality Q, ICRs per rule — both backends run on
the same grasps in this one run, and the tables report median times and
their ratios conic / hull.  Three targets of issue 9, each a ratio measured
in this run:

* conic FC ≤ 1.5× one direct ``clarabel.DefaultSolver`` solve of the same LP
  (the two timed alternately on the same grasp, so they see the same machine
  state);
* cone-rule ICRs on conic (batched Clarabel LPs) ≤ 10× the cone rule on hull;
* conic Q on serial chains of 1–10 links equal to hull Q (1e-9 relative) and
  ≤ 5× its time.

Run: ``python benchmarks/bench_conic.py [--quick]``.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import clarabel
from _common import cli, machine, median

import icr_opt
from icr_opt.backends import conic, hull
from icr_opt.backends.conic import problems, solver
from icr_opt.icr import compute_icrs
from icr_opt.model import link_from_ellipse, serial_object
from icr_opt.search import default_contacts_per_link, find_fc_grasp
from icr_opt.tolerance import DEFAULT, column_scales
from icr_opt.wrench import contact_set


def _random_grasps(obj, n, rng):
    counts = default_contacts_per_link(obj)
    links = np.repeat(np.arange(obj.n_links), counts)
    sizes = np.array([l.size for l in obj.links])
    return [list(zip(links.tolist(), rng.integers(0, sizes[links]).tolist())) for _ in range(n)]


def _timed(fn, items):
    out, times = [], []
    for it in items:
        t0 = time.perf_counter()
        out.append(fn(it))
        times.append(time.perf_counter() - t0)
    return out, times


def fc_floor(cs_list, repeat: int) -> dict:
    """conic.force_closure vs one direct Clarabel solve of the same LP, timed alternately (medians, s).

    The floor is a fresh ``clarabel.DefaultSolver`` with the backend's settings (Clarabel's default
    presolve and equilibration) built and solved on the same LP data.  For reference the table also
    gives Clarabel's own reuse on that LP (a solver kept and ``update``-d with the same data, then
    solved), which the backend's FC test uses for full-rank grasps.
    """
    st = solver.settings(DEFAULT)
    stu = solver.settings(DEFAULT, updatable=True)
    t_full, t_direct, t_kept = [], [], []
    for cs in cs_list:
        X = cs.points / column_scales(cs.points)
        data = problems.fc_polyhedral(X.T)
        args = (data.P, data.q.copy(), data.A.copy(), data.b.copy(), data.cones)
        kept = clarabel.DefaultSolver(*args, stu)
        values = data.A.data.copy()
        for _ in range(repeat):
            t0 = time.perf_counter()
            clarabel.DefaultSolver(*args, st).solve()
            t1 = time.perf_counter()
            conic.force_closure(cs)
            t2 = time.perf_counter()
            kept.update(A=values)
            kept.solve()
            t3 = time.perf_counter()
            t_direct.append(t1 - t0)
            t_full.append(t2 - t1)
            t_kept.append(t3 - t2)
    return {"fc_conic_us": 1e6 * median(t_full), "fc_direct_clarabel_us": 1e6 * median(t_direct),
            "fc_kept_clarabel_us": 1e6 * median(t_kept), "fc_over_floor": median(t_full) / median(t_direct)}


def per_example(name: str, n_grasps: int, n_icr: int, rng) -> dict:
    obj = icr_opt.load_object(name)
    grasps = _random_grasps(obj, n_grasps, rng)
    cs_list = [contact_set(obj, g) for g in grasps]
    fc_grasps = [find_fc_grasp(obj, seed=s).grasp for s in range(n_icr)]
    fc_cs = [contact_set(obj, g.pairs()) for g in fc_grasps]
    floor = fc_floor(fc_cs + cs_list[:10], 20)
    fc_h, t_fc_h = _timed(lambda cs: hull.force_closure(cs), cs_list)
    fc_c, t_fc_c = _timed(lambda cs: conic.force_closure(cs), cs_list)
    q_h, t_q_h = _timed(lambda cs: hull.quality(cs), fc_cs)
    q_c, t_q_c = _timed(lambda cs: conic.quality(cs), fc_cs)
    decided = [(a, b) for a, b in zip(fc_h, fc_c) if not (a.undecided and b.undecided)]
    agree = sum(a.force_closure == b.force_closure for a, b in decided)
    rel = max(abs(a.quality - b.quality) / max(abs(a.quality), 1e-300) for a, b in zip(q_h, q_c))
    row = {"example": name, "links": obj.n_links, "grasps": n_grasps, "fc_fraction": float(np.mean([r.force_closure for r in fc_h])),
           "fc_agree": agree, "fc_decided": len(decided), "q_max_rel_diff": rel,
           "fc_hull_ms": 1e3 * median(t_fc_h), "fc_conic_ms": 1e3 * median(t_fc_c),
           "q_hull_ms": 1e3 * median(t_q_h), "q_conic_ms": 1e3 * median(t_q_c), **floor}
    for rule in ("paper", "primitive", "cone"):
        res = {}
        for be in ("hull", "conic"):
            res[be], ts = _timed(lambda g, rule=rule, be=be: compute_icrs(obj, g, rule=rule, backend=be), fc_grasps)
            row[f"icr_{rule}_{be}_ms"] = 1e3 * median(ts)
        row[f"icr_{rule}_identical"] = all(np.array_equal(a.indices, b.indices) for x, y in zip(res["hull"], res["conic"])
                                           for a, b in zip(x.regions, y.regions))
    return row


def _chain(n: int, samples: int = 48):
    """A serial chain of ``n`` ellipses along a gentle arc (joints 1.5 apart)."""
    angles = 0.3 * np.sin(np.arange(n + 1))
    joints = np.concatenate([[[0.0, 0.0]], 1.5 * np.cumsum(np.c_[np.cos(angles[:n]), np.sin(angles[:n])], axis=0)])
    links = [link_from_ellipse(0.5 * (joints[i] + joints[i + 1]), (0.95, 0.45),
                               float(np.arctan2(*(joints[i + 1] - joints[i])[::-1])), samples) for i in range(n)]
    return serial_object(links, joints, 0.5, f"chain{n}")


def chains(max_links: int, repeat: int) -> list:
    """Conic Q vs hull Q on FC grasps of chains of 1..max_links links (medians).

    Hull and conic are called alternately on the same grasp (so that both see the same machine state:
    on a shared machine a call is sometimes descheduled for a few ms, which blocks of calls of one
    backend would charge to one side), ``repeat`` times each, and 5 times as often below 7 links,
    where a call takes about a millisecond.
    """
    rows = []
    for n in range(1, max_links + 1):
        obj = _chain(n)
        counts = (3,) if n == 1 else tuple([2] + [1] * (n - 2) + [2])
        cs = contact_set(obj, find_fc_grasp(obj, contacts_per_link=counts, seed=1).grasp.pairs())
        th, tc = [], []
        for _ in range(repeat * (5 if n < 7 else 1)):
            t0 = time.perf_counter()
            qh = hull.quality(cs)
            t1 = time.perf_counter()
            qc = conic.quality(cs)
            t2 = time.perf_counter()
            th.append(t1 - t0)
            tc.append(t2 - t1)
        rows.append({"links": n, "primitives": int(cs.points.shape[0]), "q_hull": qh.quality,
                     "q_conic": qc.quality, "rel_diff": abs(qc.quality - qh.quality) / qh.quality,
                     "gap": (qc.upper - qc.lower) / qh.quality, "iterations": qc.iterations,
                     "q_hull_ms": 1e3 * median(th), "q_conic_ms": 1e3 * median(tc), "calls": len(th)})
    return rows


def run(quick: bool = False) -> dict:
    rng = np.random.default_rng(0)
    n_grasps, n_icr = (60, 3) if quick else (300, 10)
    load = [round(x, 2) for x in os.getloadavg()]
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    rows = [per_example(name, n_grasps, n_icr, rng) for name in icr_opt.builtin_examples()]
    chain_rows = chains(6 if quick else 10, 3 if quick else 7)
    return {"machine": machine(), "started": started, "load_before": load,
            "load_after": [round(x, 2) for x in os.getloadavg()], "rows": rows, "chains": chain_rows,
            "targets": {"fc_over_floor": 1.5, "icr_cone_conic_over_hull": 10.0, "chain_q_rel_diff": 1e-9,
                        "chain_q_conic_over_hull": 5.0}}


def markdown(res: dict) -> str:
    out = ["### Conic (Clarabel's API) vs hull (Qhull), same grasps, one run", "",
           "| example | FC hull ms | FC conic ms | ratio | FC conic / direct Clarabel solve | kept solver µs | Q hull ms |"
           " Q conic ms | ratio | FC agree (decided) | both undecided | Q max rel diff |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        out.append(f"| {r['example']} | {r['fc_hull_ms']:.3f} | {r['fc_conic_ms']:.3f} | "
                   f"{r['fc_conic_ms'] / r['fc_hull_ms']:.1f}x | {r['fc_over_floor']:.2f}x "
                   f"({r['fc_conic_us']:.0f} / {r['fc_direct_clarabel_us']:.0f} µs) | {r['fc_kept_clarabel_us']:.0f} | "
                   f"{r['q_hull_ms']:.3f} | "
                   f"{r['q_conic_ms']:.2f} | {r['q_conic_ms'] / r['q_hull_ms']:.1f}x | {r['fc_agree']}/{r['fc_decided']}"
                   f" | {r['grasps'] - r['fc_decided']} | {r['q_max_rel_diff']:.1e} |")
    out += ["", "FC over random grasps (default contacts per link); Q over FC grasps from the search. "
            "'both undecided': both margins inside the shared band (origin on the hull boundary), where the"
            " verdicts may differ; the ratio columns are conic / hull.  'FC conic / direct Clarabel solve':"
            " the whole conic FC test against one `clarabel.DefaultSolver` build and solve of the same LP, timed"
            " alternately on the FC grasps and 10 random ones; 'kept solver': Clarabel's own `update` + `solve` of"
            " that LP on a kept solver (what the backend calls for full-rank grasps), for reference.", "",
            "ICR time (ms, median over FC grasps) per rule and backend:", "",
            "| example | paper hull | paper conic | primitive hull | primitive conic | cone hull (closed form) |"
            " cone conic (LPs) | cone conic / hull | identical regions (cone; paper, primitive) |",
            "|---|---|---|---|---|---|---|---|---|"]
    for r in res["rows"]:
        out.append(f"| {r['example']} | {r['icr_paper_hull_ms']:.2f} | {r['icr_paper_conic_ms']:.2f} | "
                   f"{r['icr_primitive_hull_ms']:.2f} | {r['icr_primitive_conic_ms']:.2f} | "
                   f"{r['icr_cone_hull_ms']:.2f} | {r['icr_cone_conic_ms']:.1f} | "
                   f"{r['icr_cone_conic_ms'] / r['icr_cone_hull_ms']:.1f}x | "
                   f"{'yes' if r['icr_cone_identical'] else 'NO'}; "
                   f"{'yes' if r['icr_paper_identical'] and r['icr_primitive_identical'] else 'NO'} |")
    out += ["", "Conic Q (incremental inner polytope, LP-certified) vs hull Q on serial chains (hull and conic"
            " called alternately on one FC grasp per chain; median of the calls):", "",
            "| links | primitives | Q hull | rel. diff | bound gap / Q | support queries | Q hull ms | Q conic ms |"
            " conic / hull |", "|---|---|---|---|---|---|---|---|---|"]
    for c in res["chains"]:
        out.append(f"| {c['links']} | {c['primitives']} | {c['q_hull']:.4g} | {c['rel_diff']:.1e} | {c['gap']:.1e} | "
                   f"{c['iterations']} | {c['q_hull_ms']:.2f} | {c['q_conic_ms']:.2f} | "
                   f"{c['q_conic_ms'] / c['q_hull_ms']:.2f}x |")
    t = res["targets"]
    if "started" in res:
        out += ["", f"Run started {res['started']}; load average (1, 5, 15 min) "
                f"{', '.join(map(str, res['load_before']))} before and {', '.join(map(str, res['load_after']))} after."]
    out += ["", f"Targets: FC conic ≤ {t['fc_over_floor']}× the direct Clarabel solve; cone rule conic ≤ "
            f"{t['icr_cone_conic_over_hull']:.0f}× cone rule hull; chain Q equal to {t['chain_q_rel_diff']:.0e} "
            f"relative and ≤ {t['chain_q_conic_over_hull']:.0f}× hull's time."]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    cli(run, markdown)
