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
# # The paper's examples 1–4
#
# This notebook re-runs the four examples of *Determining independent contact
# regions on 2D articulated objects* (Alvarado, Suárez, Roa) on the built-in
# objects `paper_ex1` … `paper_ex4` (2, 3, 4 and 4 links, friction μ = 0.5).
# For each object it
#
# 1. draws a random initial grasp that is **not** force closure (FC),
# 2. runs the grasp search (the paper's Algorithm 1) until the grasp is FC,
# 3. computes the independent contact regions (ICRs, Algorithm 2) for the
#    paper's threshold `q = Q_0` (fraction α = 1) and for the more common
#    `q = 0.5·Q_0`,
#
# and finally compares the iterations and run times measured here with the
# ones the paper reports.
#
# The objects are our re-creations of the paper's figures, not the paper's
# exact data, so grasps, qualities and region sizes are not expected to match
# the paper number for number; the point is that the same pipeline runs on
# objects of the same kind and size.

# %%
import os
import platform
import time

import matplotlib.pyplot as plt
import numpy as np
import scipy

import icr_opt
from icr_opt.icr import compute_icrs, verify_icrs
from icr_opt.plotting import draw_grasp, draw_object, draw_regions
from icr_opt.search import default_contacts_per_link, find_fc_grasp

EXAMPLES = ["paper_ex1", "paper_ex2", "paper_ex3", "paper_ex4"]
objects = {name: icr_opt.load_object(name) for name in EXAMPLES}
for name, obj in objects.items():
    print(f"{name}: {obj.n_links} links, μ = {obj.friction}, wrench space R^{obj.dim}, "
          f"contacts per link {list(default_contacts_per_link(obj))}, "
          f"boundary samples per link {[link.size for link in obj.links]}")

# %% [markdown]
# `paper_ex4` has `default_contacts = [2, 1, 0, 2]`: like in the paper, the
# search puts no finger on the third link (link 2 here, counting from 0); that
# link is still held because the fourth link hangs from it.
#
# ## Search and regions, one seed per example
#
# For each example we take the first seed whose random initial grasp is not
# already force closure, so panel (a) always shows a grasp the search had to
# repair. The ICRs use the default rule `primitive` and the `hull` backend.
# `verify_icrs` then re-tests the guarantee "any choice of one point per region
# is FC with Q ≥ q" on 200 random grasps drawn from the regions plus all
# combinations of region end points.

# %%
def first_repairing_seed(obj, start=0):
    """The first seed ≥ start whose initial grasp is not FC (the search needs ≥ 1 step)."""
    for seed in range(start, start + 100):
        found = find_fc_grasp(obj, seed=seed)
        if found.iterations > 0:
            return seed, found
    raise RuntimeError("every seed starts FC")


runs = {}
for name, obj in objects.items():
    seed, found = first_repairing_seed(obj)
    initial = icr_opt.analyze_grasp(obj, found.initial_grasp)
    final = icr_opt.analyze_grasp(obj, found.grasp)
    icr1 = compute_icrs(obj, found.grasp, fraction=1.0)
    icr05 = compute_icrs(obj, found.grasp, fraction=0.5)
    checks = [verify_icrs(obj, r, samples=200, seed=0) for r in (icr1, icr05)]
    runs[name] = dict(seed=seed, found=found, initial=initial, final=final, icr1=icr1, icr05=icr05, checks=checks)
    print(f"{name} (seed {seed}): initial grasp FC = {initial.force_closure}; "
          f"{found.iterations} iterations, {found.restarts} restarts, {found.seconds * 1e3:.1f} ms; "
          f"FC grasp Q_0 = {final.quality:.4f}")
    for frac, r, v in zip((1.0, 0.5), (icr1, icr05), checks):
        print(f"    α = {frac}: q = {r.quality_threshold:.4f}, region sizes {[reg.size for reg in r.regions]}, "
              f"re-tested {v.n_grasps} grasps, worst Q = {v.worst_quality:.4f}, failures = {v.failures}")

# %% [markdown]
# ## Figures
#
# Each row: (a) the random initial grasp with its friction cones, (b) the FC
# grasp found by the search with its ICRs for q = Q_0 (the paper's setting),
# (c) the same grasp with the ICRs for q = 0.5·Q_0. Regions are the thick
# coloured arcs; the legend gives the number of boundary samples in each.

# %%
def draw_example(name, run):
    obj = objects[name]
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.2), layout="constrained")
    ax = axes[0]
    draw_object(ax, obj)
    draw_grasp(ax, obj, run["found"].initial_grasp, color="0.25")
    ax.set_title(f"(a) initial grasp (seed {run['seed']}): FC = {run['initial'].force_closure}", fontsize=9)
    for ax, key, label in ((axes[1], "icr1", "(b)"), (axes[2], "icr05", "(c)")):
        r = run[key]
        draw_object(ax, obj)
        draw_regions(ax, obj, r)
        draw_grasp(ax, obj, r.grasp)
        ax.set_title(f"{label} FC grasp after {run['found'].iterations} iterations, Q_0 = {r.quality:.4f}\n"
                     f"ICRs for q = {r.fraction:g}·Q_0 = {r.quality_threshold:.4f}", fontsize=9)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=3, fontsize=7, frameon=False)
    fig.suptitle(f"{name}: {obj.n_links} links, μ = {obj.friction}")
    return fig


for name, run in runs.items():
    draw_example(name, run)
    plt.show()

# %% [markdown]
# What to see: the search moves fingers from a grasp that leaves the origin
# outside the hull of the primitive wrenches to one that encloses it. With
# q = Q_0 the regions are small (several are a single sample: at α = 1 a
# contact may only move where it does not lower the nearest facet at all);
# halving the required quality never shrinks a region and widens most of them
# (compare the two lines of each example above).
#
# The search progress is the distance of the centroid of the primitive
# wrenches from the origin, the quantity Algorithm 1 drives down. It need not
# fall at every step: each step takes the best candidate not visited before,
# which may lie slightly farther out, so a curve can level off (paper_ex3's
# long plateau) or rise a little without a restart. A restart from a new
# random grasp would show as a large jump up; none of the four seeds drawn
# here needed one (0 restarts above).

# %%
fig, ax = plt.subplots(figsize=(7, 3.2), layout="constrained")
for name, run in runs.items():
    d = run["found"].centroid_distances
    ax.plot(np.arange(len(d)), d, ".-", label=f"{name} (seed {run['seed']})")
ax.set_xlabel("iteration")
ax.set_ylabel("‖centroid of primitive wrenches‖")
ax.set_yscale("log")
ax.legend(fontsize=8)
ax.set_title("Algorithm 1: centroid distance per iteration")
plt.show()

# %% [markdown]
# ## Region sizes for q = Q_0 and q = 0.5·Q_0
#
# The paper uses q = Q_0. Two rules are compared (docs/concepts.md §6):
#
# * `paper`, the paper's literal wording: one primitive wrench of the point
#   lies in the intersection of *all* the contact's search zones;
# * `primitive` (the library's default, Krug et al.'s rule): each zone holds
#   one of the point's two primitive wrenches.
#
# Sizes are numbers of boundary samples; "total" is their sum over the
# contacts.

# %%
print(f"{'example':<10} {'rule':<10} {'α':>4} {'q':>8}  {'total':>5}  per contact")
for name, run in runs.items():
    obj = objects[name]
    for rule in ("paper", "primitive"):
        for frac in (1.0, 0.5):
            r = compute_icrs(obj, run["found"].grasp, fraction=frac, rule=rule)
            sizes = [reg.size for reg in r.regions]
            print(f"{name:<10} {rule:<10} {frac:>4g} {r.quality_threshold:>8.4f}  {sum(sizes):>5}  {sizes}")

# %% [markdown]
# The literal `paper` rule leaves almost every region empty, even at α = 0.5:
# both primitive wrenches of a contact are hull vertices here, each has its
# own zone, and a facet through one cone edge can pass far above the other
# edge, so neither edge lies in both zones — not even at the contact itself.
# The `primitive` rule always keeps at least the contact point (at α = 1 its
# own primitives lie exactly on the zone boundaries); as α drops its regions
# never shrink and most of them grow. The figures above use `primitive`.

# %% [markdown]
# ## Optimized regions (`solve --optimize regions`)
#
# Everything above is the paper's algorithm: the regions of the *first* FC
# grasp the search reaches, which is barely force closure, so its regions are
# small. `icr_opt.solve(..., optimize="regions", budget=2.0)` (the command
# line's `solve --optimize regions`) starts from that same grasp (same seed,
# same contacts per link) and spends 2 s exploring other FC grasps — fresh
# Algorithm 1 starts, the Q-raising move of `--improve`, sliding or
# re-centring single contacts — keeping the one whose smallest region is
# longest (ties: largest total), with the *same* threshold q = 0.5·Q_0 of the
# first grasp, so both carry the same guarantee. One panel per example: the
# optimized grasp and its regions; the title gives Q_0 and the region sizes of
# the first grasp against the optimized one (measured in this run; the budget
# is wall time, so the numbers vary a little from run to run).

# %%
fig, axes = plt.subplots(2, 2, figsize=(14, 7.5), layout="constrained")
for ax, (name, run) in zip(axes.flat, runs.items()):
    obj = objects[name]
    sol = icr_opt.solve(obj, run["found"].contacts_per_link, seed=run["seed"], fraction=0.5,
                        optimize="regions", budget=2.0)
    check = verify_icrs(obj, sol.icrs, samples=200, seed=0)
    sm = sol.summary()
    draw_object(ax, obj)
    draw_regions(ax, obj, sol.icrs)
    draw_grasp(ax, obj, sol.grasp)
    ax.set_title(f"{name}: Q_0 {sm['quality_before']:.4f} → {sm['quality_after']:.4f}, q = {sol.icrs.quality_threshold:.4f}\n"
                 f"regions {sm['sizes_before']} → {sm['sizes_after']} samples; verify failures: {check.failures}",
                 fontsize=9)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    print(f"{name}: {sol.evaluations} FC grasps evaluated in {sol.seconds:.1f} s; total region samples "
          f"{sum(sm['sizes_before'])} → {sum(sm['sizes_after'])}; smallest {min(sm['sizes_before'])} → "
          f"{min(sm['sizes_after'])}; re-tested {check.n_grasps} grasps, failures = {check.failures}")
plt.show()

# %% [markdown]
# ## Iterations and run times: measured here vs. reported in the paper
#
# The search is re-run for 20 seeds per example (contacts per link as above,
# `hull` backend); the ICR time is that of `compute_icrs(..., fraction=1.0,
# rule="primitive")` on each seed's FC grasp, i.e. Algorithm 2 with the
# paper's threshold. Times are wall-clock seconds measured in this notebook
# run. The paper's numbers are copied from the paper (they are the only typed-in
# numbers in this notebook) and were obtained on a Core 2 Duo at 2.0 GHz with
# Matlab + C++.

# %%
def cpu_model():
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


try:
    n_cpus = len(os.sched_getaffinity(0))
except (AttributeError, OSError):
    n_cpus = os.cpu_count()
MACHINE = f"{cpu_model()}, {n_cpus} CPUs available, {platform.system()} {platform.release()}"
print("measured on:", MACHINE)
print(f"Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
      f"icr_opt {icr_opt.__version__}")

# %%
PAPER_SEARCH_S = {"paper_ex1": 1.0, "paper_ex2": 4.0, "paper_ex3": 17.0, "paper_ex4": 11.0}  # reported in the paper
PAPER_ICR_S = {"paper_ex1": 0.6, "paper_ex2": 1.3, "paper_ex3": 1.6, "paper_ex4": 2.1}      # reported in the paper
SEEDS = range(20)

stats = {}
for name, obj in objects.items():
    its, rst, t_search, t_icr = [], [], [], []
    for seed in SEEDS:
        found = find_fc_grasp(obj, seed=seed)
        t0 = time.perf_counter()
        compute_icrs(obj, found.grasp, fraction=1.0, rule="primitive")
        t_icr.append(time.perf_counter() - t0)
        its.append(found.iterations)
        rst.append(found.restarts)
        t_search.append(found.seconds)
    stats[name] = dict(its=np.array(its), rst=np.array(rst), t_search=np.array(t_search), t_icr=np.array(t_icr))

print(f"measured here: {len(SEEDS)} seeds per example, on {MACHINE}")
print("paper: one run per example, Core 2 Duo 2.0 GHz, Matlab + C++\n")
hdr = (f"{'example':<10} | {'iterations':>18} | {'restarts':>8} | {'search s (median / max)':>24} | "
       f"{'ICR s (median / max)':>21} || {'paper search s':>14} | {'paper ICR s':>11}")
print(hdr)
print("-" * len(hdr))
for name, s in stats.items():
    it = f"{np.median(s['its']):.0f} (min {s['its'].min()}, max {s['its'].max()})"
    print(f"{name:<10} | {it:>18} | {s['rst'].sum():>8} | "
          f"{np.median(s['t_search']):>11.4f} / {s['t_search'].max():<10.4f} | "
          f"{np.median(s['t_icr']):>9.4f} / {s['t_icr'].max():<9.4f} || "
          f"{PAPER_SEARCH_S[name]:>14g} | {PAPER_ICR_S[name]:>11g}")
print("\n'iterations' = replacement steps until FC (restarts included); 'restarts' = total over the seeds.")
speedup_search = [PAPER_SEARCH_S[n] / np.median(stats[n]["t_search"]) for n in EXAMPLES]
speedup_icr = [PAPER_ICR_S[n] / np.median(stats[n]["t_icr"]) for n in EXAMPLES]
print(f"paper time / median time measured here: search {min(speedup_search):.0f}–{max(speedup_search):.0f}x, "
      f"ICRs {min(speedup_icr):.0f}–{max(speedup_icr):.0f}x")

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), layout="constrained")
x = np.arange(len(EXAMPLES))
for ax, key, paper, title in ((axes[0], "t_search", PAPER_SEARCH_S, "FC grasp search (Algorithm 1)"),
                              (axes[1], "t_icr", PAPER_ICR_S, "ICR computation, q = Q_0 (Algorithm 2)")):
    data = [stats[n][key] for n in EXAMPLES]
    ax.boxplot(data, positions=x, widths=0.5, showfliers=True)
    ax.plot(x, [paper[n] for n in EXAMPLES], "r*", ms=12, label="paper (Core 2 Duo 2.0 GHz, Matlab + C++)")
    ax.set_xticks(x, EXAMPLES)
    ax.set_yscale("log")
    ax.set_ylabel("seconds")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8, loc="center right")
fig.suptitle(f"boxes: measured here over {len(SEEDS)} seeds ({cpu_model()}); stars: the paper's reported times",
             fontsize=9)
plt.show()

# %% [markdown]
# How to read this: the measured times are hundreds to thousands of times
# below the paper's (ratios printed above). Most of that gap is implementation
# and hardware (a
# vectorised numpy/Qhull pipeline on a current CPU against Matlab on a 2008
# laptop), and part of it is the objects: ours are re-creations with their own
# sampling density, so the search may need a different number of steps. The
# spread over seeds matters as much as the median: an unlucky initial grasp
# can take tens of steps or a restart. What carries over from the paper is the
# shape of the method — the median seed needs only a few replacements (ten
# or fewer on these objects), and the median time to compute the
# regions is below the median time to find the grasp.
