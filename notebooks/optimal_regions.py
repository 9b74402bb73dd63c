# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.7
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Regions against the global optimum, with the proven bound
#
# `solve(..., optimize="regions")` looks for the grasp whose independent
# contact regions are largest (the smallest region's arc length first), and
# reports an **upper bound** on the best any region set could reach: every
# grasp it proved invalid (not FC, or Q below the threshold q) is an
# obstacle no valid box of regions may contain, and the largest box that
# avoids all of them bounds the optimum (`docs/optimal_regions.md`).
#
# On a small object every grasp can be enumerated, so the exact optimum is
# known. This notebook compares both with it, as the search gets more
# evaluations (counts, not seconds, so the run is deterministic), with the
# cover certificate (the default: zone-rule boxes plus a direct test of the
# grasps no zone box covers) and with the zone rule alone (`cover=False`).

# %%
import itertools
import json
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import icr_opt
from icr_opt.batch import certify_many
from icr_opt.icr import verify_icrs
from icr_opt.model import link_from_polygon, serial_object
from icr_opt.optimize import solve
from icr_opt.plotting import draw_object, draw_regions
from icr_opt.region_bound import ObstacleLattice
from icr_opt.wrench import PAPER_BASIS

T_START = time.perf_counter()
pentagon = link_from_polygon([[0, 0], [2.2, 0.1], [2.6, 1.3], [1.2, 2.0], [-0.2, 1.1]], 0.2)
obj = serial_object([pentagon], None, 0.5, name="pentagon")
m = obj.links[0].size

# every grasp of 3 distinct samples, certified in one batched call
G = np.array(list(itertools.combinations(range(m), 3)))
cert = certify_many(obj, np.stack([np.zeros_like(G), G], axis=-1), basis=PAPER_BASIS, margins=False)
Q = np.where(cert.force_closure, cert.quality, 0.0)
print(f"{m} samples, {len(G)} grasps, {int(cert.force_closure.sum())} FC, best Q = {Q.max():.4f}")

# %% [markdown]
# ## The exact optimum
#
# For a threshold q (here 0.4 of the best Q of all grasps), the invalid
# grasps are those with Q < q. The largest box of arcs, one per contact,
# free of every invalid grasp, is the exact optimum: the same obstacle
# lattice the optimizer uses for its bound, given *all* the invalid grasps.

# %%
q = 0.4 * float(Q.max())
invalid = Q < q
lattice = ObstacleLattice(obj, np.zeros(3, dtype=int), max_cells=m ** 3)
lattice.add(G[invalid], np.ones(int(invalid.sum()), dtype=bool))
optimum, _ = lattice.bound()
print(f"q = {q:.4f}: {int(invalid.sum())} invalid grasps; exact optimum of the smallest region: {optimum:.4f}")

# %% [markdown]
# ## More evaluations, never a smaller answer
#
# Each run starts from the same seed; `max_evaluations` caps the grasps whose
# regions the search computes. The ratio `smallest / optimum` is what the
# search certified; `upper_bound / optimum` is how far its proof of "nothing
# better exists" still is from the truth (it never drops below 1). At a
# small count the cover can trail the zone rule: it spends evaluations on
# testing boxes directly before it has climbed far.

# %%
EVALS = (5, 10, 20, 40, 80, 160)
runs = {}
for cover in (True, False):
    for ev in EVALS:
        sol = solve(obj, (3,), seed=0, min_quality=q, optimize="regions", budget=120, max_evaluations=ev, cover=cover)
        runs[(cover, ev)] = sol
print("evaluations | cover: smallest/opt  bound/opt  certified by | zones only: smallest/opt  bound/opt")
for ev in EVALS:
    a, b = runs[(True, ev)], runs[(False, ev)]
    print(f"{ev:11d} | {min(a.icrs.arc_lengths) / optimum:17.3f}  {a.upper_bound / optimum:9.3f}  "
          f"{a.certified_by:17s} | {min(b.icrs.arc_lengths) / optimum:18.3f}  {b.upper_bound / optimum:9.3f}")

fig, ax = plt.subplots(figsize=(7, 3.6), layout="constrained")
for cover, style in ((True, "o-"), (False, "s--")):
    label = "cover (default)" if cover else "zone rule only"
    ax.plot(EVALS, [min(runs[(cover, ev)].icrs.arc_lengths) / optimum for ev in EVALS], style, label=f"{label}: best")
    ax.plot(EVALS, [runs[(cover, ev)].upper_bound / optimum for ev in EVALS], style, alpha=0.4,
            label=f"{label}: bound")
ax.axhline(1.0, color="k", lw=0.8)
ax.set_xscale("log")
ax.set_yscale("log")
ax.set_xlabel("evaluations (max_evaluations)")
ax.set_ylabel("fraction of the exact optimum")
ax.set_title("pentagon, 3 contacts, q = 0.4 · max Q")
ax.legend(fontsize=8)
plt.show()

# %% [markdown]
# ## The answer, checked
#
# The returned regions at the largest count, drawn on the object, and
# re-tested by `verify_icrs` (random grasps and every combination of region
# end points) and against the enumeration (no invalid grasp inside).

# %%
best = runs[(True, EVALS[-1])]
masks = np.zeros((3, m), dtype=bool)
for c, r in enumerate(best.icrs.regions):
    masks[c, r.indices] = True
inside = np.zeros(len(G), dtype=bool)
for perm in itertools.permutations(range(3)):  # a grasp lies in the set when some order of its contacts does
    inside |= masks[0, G[:, perm[0]]] & masks[1, G[:, perm[1]]] & masks[2, G[:, perm[2]]]
check = verify_icrs(obj, best.icrs, samples=300, seed=0)
print(f"certified by {best.certified_by} ({best.enumerated} grasps tested directly); verify: ok = {check.ok}, "
      f"{check.n_grasps} grasps, worst Q = {check.worst_quality:.4f} ≥ q = {q:.4f}; "
      f"enumerated grasps inside the regions: {int(inside.sum())}, invalid among them: {int((inside & invalid).sum())}")

fig, ax = plt.subplots(figsize=(5, 4), layout="constrained")
draw_object(ax, obj)
draw_regions(ax, obj, best.icrs)
ax.set_title(f"smallest region {min(best.icrs.arc_lengths):.3f} of optimum {optimum:.3f}")
plt.show()

# %% [markdown]
# ## The benchmark: eighteen objects, budgets in seconds
#
# `benchmarks/bench_optimal.py` makes the same comparison on eighteen small
# objects (rigid and 2–3-link, 3 or 4 contacts; eleven of them held out of the
# optimizer's development), at thresholds 0.2, 0.4 and 0.6 of the best Q,
# with budgets of 1, 2 and 10 seconds (seed 0), in paper mode, and checks every
# answer against the enumeration. Its results are kept in
# `benchmarks/optimal_regions.json` (the table of `benchmarks/report.md`);
# this cell reads them from the repository, prints the table and plots the
# fraction of the optimum and the bound against the budget.

# %%
places = [Path(icr_opt.__file__).resolve().parents[1], Path.cwd().parent, Path.cwd()]
found = next((p / "benchmarks" / "optimal_regions.json" for p in places
              if (p / "benchmarks" / "optimal_regions.json").is_file()), None)
if found is None:
    print("benchmarks/optimal_regions.json is not here: run the notebook from a checkout of the repository")
else:
    bench = json.loads(found.read_text(encoding="utf-8"))
    budgets = [str(b) for b in bench["budgets"]]
    print(f"{'instance':45s} q/Qmax  paper  " + "  ".join(f"{b:>5s} s" for b in budgets) + "  bound/opt")
    for row in bench["rows"]:
        opt = row["optimum_smallest"]
        if opt <= 0:
            continue
        cells = [row["paper"]] + [row["budgets"][b] for b in budgets]
        fr = ["  -  " if "smallest" not in c else f"{c['smallest'] / opt:5.2f}" for c in cells]
        ub = row["budgets"][budgets[-1]].get("upper_bound")
        print(f"{row['instance']:45s} {row['fraction']:6g}  {fr[0]}  " + "  ".join(f"{x:>7s}" for x in fr[1:])
              + f"  {'-' if ub is None else format(ub / opt, '9.2f')}")
    fig, ax = plt.subplots(figsize=(7, 3.6), layout="constrained")
    xs = [float(b) for b in budgets]
    for held, label in ((False, "development instances"), (True, "held-out instances")):
        rows = [r for r in bench["rows"]
                if r["optimum_smallest"] > 0 and (r["instance"] in bench.get("held_out", [])) == held]
        if not rows:
            continue
        means = [np.mean([r["budgets"][b]["smallest"] / r["optimum_smallest"] for r in rows
                          if "smallest" in r["budgets"][b]]) for b in budgets]
        bounds = [np.mean([r["budgets"][b]["upper_bound"] / r["optimum_smallest"] for r in rows
                           if r["budgets"][b].get("upper_bound") is not None]) for b in budgets]
        line, = ax.plot(xs, means, "o-", label=f"{label}: best / optimum ({len(rows)} rows)")
        ax.plot(xs, bounds, "s--", color=line.get_color(), alpha=0.6, label=f"{label}: bound / optimum")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("budget (s)")
    ax.set_ylabel("mean fraction of the exact optimum")
    ax.legend(fontsize=8)
    plt.show()
print(f"notebook ran in {time.perf_counter() - T_START:.1f} s")
