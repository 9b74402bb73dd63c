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
# # Region size vs. required quality and friction
#
# An independent contact region (ICR) trades robustness in position for
# quality: asking every grasp drawn from the regions to keep Q ≥ q = α·Q_0
# with a small α allows the fingers to land far from the planned points; α = 1
# (the paper's choice) allows almost no slack. This notebook measures that
# trade-off on two built-in objects, then looks at the friction coefficient μ.
# Region sizes are numbers of boundary samples (the objects are sampled every
# 0.05 length units on polygon edges, and at 140–208 points per ellipse).

# %%
import time

import matplotlib.pyplot as plt
import numpy as np

import icr_opt
from icr_opt.icr import compute_icrs
from icr_opt.search import find_fc_grasp

T_START = time.perf_counter()
EXAMPLES = ["paper_ex2", "paper_ex4"]
RULES = ("paper", "primitive", "cone")
objects = {name: icr_opt.load_object(name) for name in EXAMPLES}
grasps = {name: find_fc_grasp(obj, seed=0).grasp for name, obj in objects.items()}
for name, g in grasps.items():
    print(f"{name}: FC grasp from the search (seed 0) {g.pairs()}, "
          f"Q_0 = {icr_opt.analyze_grasp(objects[name], g).quality:.4f} at μ = {objects[name].friction}")

# %% [markdown]
# ## Against the quality fraction α
#
# Same grasp, α from 0.05 to 1, three rules (`hull` backend; its `cone` rule is
# an exact closed form).

# %%
ALPHAS = np.round(np.linspace(0.05, 1.0, 20), 4)
sizes = {}  # (name, rule) -> array (len(ALPHAS), k)
for name, obj in objects.items():
    for rule in RULES:
        sizes[(name, rule)] = np.array([[r.size for r in compute_icrs(obj, grasps[name], fraction=a, rule=rule).regions]
                                        for a in ALPHAS])

fig, axes = plt.subplots(1, 3, figsize=(16, 4), layout="constrained")
ax = axes[0]
STYLE = {"paper": dict(color="tab:gray", lw=1.5, marker="."), "primitive": dict(color="tab:blue", lw=4, alpha=0.45),
         "cone": dict(color="tab:orange", lw=1.2, marker=".")}
for name, ls in zip(EXAMPLES, ("-", "--")):
    for rule in RULES:
        ax.plot(ALPHAS, sizes[(name, rule)].sum(axis=1), ls=ls, label=f"{name}, {rule}", **STYLE[rule])
ax.set_xlabel("α  (q = α·Q_0)")
ax.set_ylabel("total region size (samples)")
ax.set_title("all contacts together (cone drawn over primitive)", fontsize=10)
ax.legend(fontsize=7)
for ax, name in zip(axes[1:], EXAMPLES):
    S = sizes[(name, "primitive")]
    ax.stackplot(ALPHAS, S.T, labels=[f"contact {c} (link {l})" for c, (l, _) in enumerate(grasps[name].pairs())],
                 alpha=0.8)
    ax.set_xlabel("α")
    ax.set_ylabel("region size (samples), stacked")
    ax.set_title(f"{name}, rule primitive, per contact", fontsize=10)
    ax.legend(fontsize=7, loc="upper right")
plt.show()

print(f"{'example':<10} {'rule':<10} " + " ".join(f"α={a:<5g}" for a in ALPHAS[[0, 4, 9, 14, 19]]))
for (name, rule), S in sizes.items():
    print(f"{name:<10} {rule:<10} " + " ".join(f"{t:<7d}" for t in S.sum(axis=1)[[0, 4, 9, 14, 19]]))
monotone = all(np.all(np.diff(S, axis=0) <= 0) for S in sizes.values())
nested = all(np.all(sizes[(n, "paper")] <= sizes[(n, "primitive")])
             and np.all(sizes[(n, "primitive")] <= sizes[(n, "cone")])
             for n in EXAMPLES)
print(f"every region shrinks (or stays) as α grows: {monotone}; paper ≤ primitive ≤ cone at every α: {nested}")

# %% [markdown]
# The regions shrink as α grows (checked: never larger at a larger α); on
# these two grasps the decline is steady over the whole range. The literal
# `paper` rule is empty on both grasps at every α: a facet through one edge
# of a contact's cone can pass far above the other edge, so no edge lies in
# all of the contact's zones however low q is. The `cone` rule is never
# smaller than `primitive` (here the two coincide: every cone that reaches a
# contact's zones does so at one of its edges). Per contact the sizes differ
# a lot: some fingers can move over a large part of their link, others hardly
# at all, and which ones depends on how their wrenches sit on the facets of
# the hull near the origin.
#
# ## Against the friction coefficient μ
#
# Two ways to look at friction:
#
# 1. **Same grasp, different μ.** Keep the grasp found at μ = 0.5 and
#    recompute its quality and regions for μ from 0.2 to 1.0 (`mu=`
#    argument). Two thresholds: the relative one, q = 0.5·Q_0(μ), and a fixed
#    absolute one, q = 0.5·Q_0(μ = 0.5), the same for every μ (where it is
#    below Q_0(μ)).
# 2. **Re-planned grasp.** Search a new FC grasp on `obj.with_friction(μ)`
#    for seeds 0–4 and take the median total region size at q = 0.5·Q_0.

# %%
MUS = np.round(np.arange(0.2, 1.01, 0.1), 2)
fixed = {}
for name, obj in objects.items():
    g = grasps[name]
    q_abs = 0.5 * icr_opt.analyze_grasp(obj, g).quality
    rows = []
    for mu in MUS:
        a = icr_opt.analyze_grasp(obj, g, mu=mu)
        row = dict(mu=mu, fc=a.force_closure, Q0=a.quality, rel={}, abs={})
        for rule in ("primitive", "cone"):
            if a.force_closure:
                per = [r.size for r in compute_icrs(obj, g, fraction=0.5, rule=rule, mu=mu).regions]
                row["rel"][rule] = sum(per)
                row.setdefault("per", {})[rule] = per
            if a.force_closure and q_abs <= a.quality:
                frac = q_abs / a.quality
                row["abs"][rule] = sum(r.size for r in compute_icrs(obj, g, fraction=frac, rule=rule, mu=mu).regions)
        rows.append(row)
    fixed[name] = dict(q_abs=q_abs, rows=rows)

replanned = {}
for name, obj in objects.items():
    med = []
    for mu in MUS:
        o = obj.with_friction(mu)
        totals = []
        for seed in range(5):
            g = find_fc_grasp(o, seed=seed).grasp
            totals.append(sum(r.size for r in compute_icrs(o, g, fraction=0.5, rule="primitive").regions))
        med.append(np.median(totals))
    replanned[name] = np.array(med)

for name in EXAMPLES:
    print(f"{name}: same grasp, q_abs = {fixed[name]['q_abs']:.4f}")
    print(f"  {'μ':>4} {'FC':>5} {'Q_0(μ)':>8} {'prim rel':>9} {'cone rel':>9} {'prim abs':>9} {'cone abs':>9}"
          f" {'re-planned (median)':>20}")
    for row, rp in zip(fixed[name]["rows"], replanned[name]):
        cells = [row[k].get(rule, "–") for k in ("rel", "abs") for rule in ("primitive", "cone")]
        print(f"  {row['mu']:>4g} {str(row['fc']):>5} {row['Q0']:>8.4f} " + " ".join(f"{str(c):>9}" for c in cells)
              + f" {rp:>20g}")

# %%
fig, axes = plt.subplots(1, 3, figsize=(16, 4), layout="constrained")
for name, color in zip(EXAMPLES, ("tab:blue", "tab:green")):
    rows = fixed[name]["rows"]
    axes[0].plot(MUS, [r["Q0"] for r in rows], "-", marker="o", color=color, label=name)
    for key, ls, what in (("rel", "-", "q = 0.5·Q_0(μ)"), ("abs", "--", f"q = {fixed[name]['q_abs']:.4f} fixed")):
        axes[1].plot(MUS, [r[key].get("primitive", np.nan) for r in rows], ls=ls, color=color, lw=4, alpha=0.4,
                     label=f"{name}, primitive, {what}")
        axes[1].plot(MUS, [r[key].get("cone", np.nan) for r in rows], ls=ls, color=color, lw=1, marker=".",
                     label=f"{name}, cone, {what}")
    axes[2].plot(MUS, replanned[name], "-", marker="o", color=color, label=name)
axes[0].axvline(0.5, color="0.5", lw=0.7)
axes[0].set_title("quality of the μ = 0.5 grasp (0 = not FC)", fontsize=10)
axes[0].set_ylabel("Q_0")
axes[1].set_title("same grasp: total region size", fontsize=10)
axes[1].set_ylabel("samples")
axes[2].set_title("re-planned grasps (seeds 0–4), primitive, q = 0.5·Q_0: median", fontsize=10)
axes[2].set_ylabel("samples")
for ax in axes:
    ax.set_xlabel("μ")
    ax.legend(fontsize=7)
plt.show()

# %% [markdown]
# Per contact, for the same grasp at q = 0.5·Q_0(μ) (rule `primitive`; μ where
# the grasp is FC):

# %%
fig, axes = plt.subplots(1, len(EXAMPLES), figsize=(12, 3.6), layout="constrained")
for ax, name in zip(axes, EXAMPLES):
    ok = [r for r in fixed[name]["rows"] if r["fc"]]
    P = np.array([r["per"]["primitive"] for r in ok])
    ax.stackplot([r["mu"] for r in ok], P.T, alpha=0.8,
                 labels=[f"contact {c} (link {l})" for c, (l, _) in enumerate(grasps[name].pairs())])
    ax.set_xlabel("μ")
    ax.set_ylabel("region size (samples), stacked")
    ax.set_title(f"{name}: the μ = 0.5 grasp, q = 0.5·Q_0(μ)", fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
plt.show()
print(f"notebook computation time: {time.perf_counter() - T_START:.1f} s")

# %% [markdown]
# What friction does: a larger μ widens every friction cone, so the primitive
# wrenches spread out and the same grasp gets a larger Q_0; at low μ the grasp
# planned for μ = 0.5 may stop being FC at all. With a *fixed* quality target
# q, more friction means larger regions, since every candidate point has a
# wider cone with which to reach the search zones. With the *relative* target
# q = 0.5·Q_0(μ) the regions grow too, but more slowly: the bar rises with μ
# as Q_0 does, which takes back part of the gain. Re-planned grasps mix in
# the variation from grasp to grasp, so their curve is noisier; read it as a
# trend, not a law.
