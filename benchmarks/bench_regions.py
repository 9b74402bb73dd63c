"""Benchmark of ``--optimize regions``: region size against the paper's first FC grasp, same guarantee.

For each object and seed, in one run: ``solve`` in paper mode (Algorithm 1,
then Algorithm 2 on the first FC grasp, rule primitive, fraction 0.5) and
``solve --optimize regions --budget 2`` from the same seed.  The optimized
regions keep the paper grasp's threshold ``q``, so both carry the same
guarantee.  Reported: total region samples (the acceptance measure, summed
over every object and seed), the smallest region, Q0 before/after, grasps
evaluated, and two checks on every optimized result: ``verify_icrs`` (random
and end-point grasps drawn from the regions, none below q) and that no
region sample is buried inside another link.

Objects: the six built-in 2D examples and four chains generated here (seeded)
whose links overlap around their joints.

Run: ``python benchmarks/bench_regions.py [--quick]``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import cli, median  # noqa: E402

import icr_opt  # noqa: E402
from icr_opt.icr import verify_icrs  # noqa: E402
from icr_opt.optimize import solve  # noqa: E402

BUILTIN = ["paper_ex1", "paper_ex2", "paper_ex3", "paper_ex4", "rigid_box", "rigid_ellipse"]
FRACTION = 0.5
BUDGET = 2.0


def generated_chain(seed: int, n_links: int = 3):
    """A serial chain of ellipses and boxes, each link reaching past its joints so that neighbours overlap."""
    rng = np.random.default_rng(1000 + seed)
    joints = [np.zeros(2)]
    heading = rng.uniform(0, 2 * np.pi)
    for _ in range(n_links):
        heading += rng.uniform(-1.0, 1.0)
        joints.append(joints[-1] + rng.uniform(1.5, 2.5) * np.array([np.cos(heading), np.sin(heading)]))
    links = []
    for i in range(n_links):
        a, b = joints[i], joints[i + 1]
        mid, d = 0.5 * (a + b), b - a
        half, angle = 0.5 * np.linalg.norm(d) + rng.uniform(0.2, 0.4), float(np.arctan2(d[1], d[0]))
        width = rng.uniform(0.3, 0.6)
        if i % 2 == 0:
            links.append(icr_opt.link_from_ellipse(mid, (half, width), angle, 160))
        else:
            c, s = np.cos(angle), np.sin(angle)
            corners = np.array([[-half, -width], [half, -width], [half, width], [-half, width]]) @ [[c, s], [-s, c]]
            links.append(icr_opt.link_from_polygon(corners + mid, 0.05))
    return icr_opt.serial_object(links, np.array(joints), 0.5, f"generated_{seed}")


def objects(quick: bool) -> list:
    if quick:
        return [icr_opt.load_object("paper_ex4"), generated_chain(0)]
    return [icr_opt.load_object(n) for n in BUILTIN] + [generated_chain(s) for s in range(4)]


def _reachable(obj, result) -> bool:
    return all(obj.reachable(r.link)[r.indices].all() for r in result.regions)


def run(quick: bool = False) -> dict:
    seeds = [0] if quick else [0, 1, 2]
    budget = 0.5 if quick else BUDGET
    rows = []
    for obj in objects(quick):
        buried = sum(int((~obj.reachable(i)).sum()) for i in range(obj.n_links))
        per = []
        for seed in seeds:
            paper = solve(obj, seed=seed, fraction=FRACTION)
            opt = solve(obj, seed=seed, fraction=FRACTION, optimize="regions", budget=budget)
            v = verify_icrs(obj, opt.icrs, samples=100, seed=seed)
            per.append({"seed": seed, "paper_sizes": paper.icrs.sizes, "optimized_sizes": opt.icrs.sizes,
                        "q_paper": paper.icrs.quality_threshold, "q_optimized": opt.icrs.quality_threshold,
                        "Q0_paper": paper.icrs.quality, "Q0_optimized": opt.icrs.quality,
                        "evaluations": opt.evaluations, "verify_ok": v.ok, "verify_grasps": v.n_grasps,
                        "reachable_ok": _reachable(obj, opt.icrs) and _reachable(obj, paper.icrs)})
        rows.append({"object": obj.name, "links": obj.n_links, "buried_samples": buried, "runs": per})
    total_paper = sum(sum(r["paper_sizes"]) for o in rows for r in o["runs"])
    total_opt = sum(sum(r["optimized_sizes"]) for o in rows for r in o["runs"])
    return {"fraction": FRACTION, "budget": budget, "seeds": seeds, "objects": rows, "total_paper": total_paper,
            "total_optimized": total_opt, "ratio": total_opt / total_paper,
            "all_verify_ok": all(r["verify_ok"] for o in rows for r in o["runs"]),
            "all_reachable": all(r["reachable_ok"] for o in rows for r in o["runs"])}


def markdown(res: dict) -> str:
    lines = [f"#### Regions: `solve --optimize regions --budget {res['budget']:g}` against the paper's first FC grasp",
             "",
             "| object | links | buried samples | region samples paper → optimized | ratio | smallest region paper →"
             " optimized | Q0 paper → optimized (median) | grasps evaluated (median) | verify ok | reachable |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for o in res["objects"]:
        runs = o["runs"]
        a, b = sum(sum(r["paper_sizes"]) for r in runs), sum(sum(r["optimized_sizes"]) for r in runs)
        sa, sb = min(min(r["paper_sizes"]) for r in runs), min(min(r["optimized_sizes"]) for r in runs)
        qa, qb = median([r["Q0_paper"] for r in runs]), median([r["Q0_optimized"] for r in runs])
        lines.append(f"| {o['object']} | {o['links']} | {o['buried_samples']} | {a} → {b} | {b / a:.2f}x | {sa} → {sb}"
                     f" | {qa:.3g} → {qb:.3g} | {median([r['evaluations'] for r in runs]):.0f}"
                     f" | {sum(r['verify_ok'] for r in runs)}/{len(runs)}"
                     f" | {sum(r['reachable_ok'] for r in runs)}/{len(runs)} |")
    lines += ["", f"Total over {len(res['objects'])} objects × {len(res['seeds'])} seeds, fraction"
              f" {res['fraction']:g}: **{res['total_paper']} → {res['total_optimized']} region samples,"
              f" {res['ratio']:.2f}x** (target ≥ 2x). Both modes use the same threshold q (the paper grasp's"
              f" {res['fraction']:g}·Q0). Every optimized result passed verify: {res['all_verify_ok']}; every"
              f" region sample reachable: {res['all_reachable']}. 'smallest region' is in samples over all seeds.", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    cli(run, markdown)
