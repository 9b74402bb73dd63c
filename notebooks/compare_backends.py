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
# # `hull` vs `conic`: do the two backends agree, and what do they cost?
#
# `icr_opt` answers every question — is a grasp force closure (FC), what is
# its quality Q, which boundary points qualify for a region — in two
# independent ways:
#
# * `hull`: the convex hull of the primitive wrenches through Qhull
#   (`scipy.spatial.ConvexHull`);
# * `conic`: LP/SOCP problems over the friction cones solved by Clarabel
#   (through cvxpy), with no Qhull at all; FC comes with a certificate.
#
# This notebook runs both on a few hundred grasps on the built-in objects —
# uniformly random grasps (mostly not FC), random grasps with extra contacts
# (FC more often) and grasps found by the search (all FC) — and compares
# verdicts, qualities, regions and run times.

# %%
import time

import matplotlib.pyplot as plt
import numpy as np
from scipy.optimize import linprog

import icr_opt
from icr_opt.backends import conic, get_backend
from icr_opt.icr import compute_icrs
from icr_opt.plotting import draw_grasp, draw_object, draw_regions, region_path
from icr_opt.search import default_contacts_per_link, find_fc_grasp
from icr_opt.wrench import contact_set

hull = get_backend("hull")
RULES = ("paper", "primitive", "cone")  # from the most to the least conservative

# %% [markdown]
# ## The grasps
#
# Per object: 25 uniformly random grasps with the object's default number of
# contacts per link, 15 random grasps with one extra contact on every link that
# has contacts, and the FC grasps found by the search for seeds 0–9.

# %%
EXAMPLES = ["paper_ex1", "paper_ex2", "paper_ex3", "paper_ex4", "rigid_box", "rigid_ellipse"]
objects = {name: icr_opt.load_object(name) for name in EXAMPLES}
rng = np.random.default_rng(2024)


def random_grasp(obj, counts):
    links = np.repeat(np.arange(obj.n_links), counts)
    return icr_opt.Grasp([(int(l), int(rng.integers(obj.links[l].size))) for l in links])


grasps = []  # (example, kind, Grasp)
for name, obj in objects.items():
    counts = np.array(default_contacts_per_link(obj))
    for _ in range(25):
        grasps.append((name, "random", random_grasp(obj, counts)))
    for _ in range(15):
        grasps.append((name, "random, +1 contact/link", random_grasp(obj, counts + (counts > 0))))
    for seed in range(10):
        grasps.append((name, "search (FC)", find_fc_grasp(obj, seed=seed).grasp))
print(f"{len(grasps)} grasps on {len(objects)} objects")

# %% [markdown]
# ## FC verdicts and quality
#
# `analyze_grasp(obj, grasp, backend=...)` for both backends on every grasp.

# %%
rows = []
for name, kind, g in grasps:
    obj = objects[name]
    h = icr_opt.analyze_grasp(obj, g, backend="hull")
    c = icr_opt.analyze_grasp(obj, g, backend="conic")
    rows.append(dict(name=name, kind=kind, grasp=g, hull=h, conic=c))

fc_h = np.array([r["hull"].force_closure for r in rows])
fc_c = np.array([r["conic"].force_closure for r in rows])
undecided = np.array([r["hull"].fc.undecided or r["conic"].fc.undecided for r in rows])
Q_h = np.array([r["hull"].quality for r in rows])
Q_c = np.array([r["conic"].quality for r in rows])

print("FC verdicts (rows: hull, columns: conic)")
print(f"{'':>12} {'conic FC':>9} {'conic not':>10}")
print(f"{'hull FC':>12} {np.sum(fc_h & fc_c):>9} {np.sum(fc_h & ~fc_c):>10}")
print(f"{'hull not':>12} {np.sum(~fc_h & fc_c):>9} {np.sum(~fc_h & ~fc_c):>10}")
print(f"agreement: {np.mean(fc_h == fc_c):.1%} of {len(rows)} grasps; "
      f"{undecided.sum()} grasps within the 'undecided' margin band")
for kind in ("random", "random, +1 contact/link", "search (FC)"):
    sel = np.array([r["kind"] == kind for r in rows])
    print(f"  {kind:<25}: {sel.sum():>3} grasps, {fc_h[sel].sum():>3} FC by hull, {fc_c[sel].sum():>3} FC by conic")

both = fc_h & fc_c
abs_diff = np.abs(Q_h - Q_c)
rel_diff = abs_diff[both] / Q_h[both]
print(f"\nQ on the {both.sum()} grasps FC for both backends: "
      f"max |Q_hull - Q_conic| = {abs_diff[both].max():.3g}, max relative difference = {rel_diff.max():.3g}")
print(f"Q on the other grasps: max |Q_hull - Q_conic| = {abs_diff[~both].max() if (~both).any() else 0:.3g} "
      f"(both report 0 when not FC)")
gap = np.array([r["conic"].q.upper - r["conic"].q.lower for r in rows])
print(f"conic's proven bounds lower ≤ Q ≤ upper: largest gap {gap.max():.3g}")


def strictly_inside(P):
    """Is the origin strictly inside conv(P)?  max t s.t. Σλp = 0, Σλ = 1, λ ≥ t (scipy's HiGHS LP)."""
    N, m = P.shape
    if N == 0 or np.linalg.matrix_rank(P) < m:
        return False
    A_eq = np.block([[P.T, np.zeros((m, 1))], [np.ones((1, N)), np.zeros((1, 1))]])
    lp = linprog(np.r_[np.zeros(N), -1.0], A_ub=np.hstack([-np.eye(N), np.ones((N, 1))]), b_ub=np.zeros(N),
                 A_eq=A_eq, b_eq=np.r_[np.zeros(m), 1.0], bounds=[(None, None)] * (N + 1))
    return lp.status == 0 and -lp.fun > 1e-9


def blocked_subchain(obj, analysis):
    """Serial chains: first joint k whose sub-chain's torques τ_k.. the contacts on links ≥ k cannot balance."""
    W = analysis.contact_set.points / np.abs(analysis.contact_set.points).max()
    links = np.repeat(analysis.grasp.links(), 2)
    for k in range(1, obj.n_links):
        if not strictly_inside(W[links >= k][:, 2 + k:]):
            return k
    return None


on_edge = [r for r, u in zip(rows, undecided) if u]
if on_edge:
    print(f"\nthe {len(on_edge)} 'undecided' grasps: FC by hull {sum(r['hull'].force_closure for r in on_edge)}, "
          f"by conic {sum(r['conic'].force_closure for r in on_edge)}; "
          f"largest |margin| hull {max(abs(r['hull'].fc.margin) for r in on_edge):.1e}, "
          f"conic {max(abs(r['conic'].fc.margin) for r in on_edge):.1e}")
    n_blocked = sum(blocked_subchain(objects[r["name"]], r["hull"]) is not None for r in on_edge)
    print(f"of which the contacts beyond some joint cannot balance that sub-chain's torques: {n_blocked}")

# %%
fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
ax = axes[0]
for name in EXAMPLES:
    sel = np.array([r["name"] == name for r in rows])
    ax.plot(Q_h[sel], Q_c[sel], "o", ms=4, alpha=0.7, label=name)
top = 1.05 * max(Q_h.max(), Q_c.max())
ax.plot([0, top], [0, top], "k-", lw=0.7, label="Q_conic = Q_hull")
ax.set_xlabel("Q, hull backend (Qhull)")
ax.set_ylabel("Q, conic backend (Clarabel)")
ax.set_title(f"{len(rows)} grasps ({both.sum()} FC)", fontsize=10)
ax.legend(fontsize=7)
ax = axes[1]
ax.semilogy(Q_h[both], np.maximum(rel_diff, 1e-17), "o", ms=4)
ax.set_xlabel("Q, hull backend")
ax.set_ylabel("|Q_hull − Q_conic| / Q_hull")
ax.set_title("relative difference on FC grasps (floored at 1e-17)", fontsize=10)
plt.show()

# %% [markdown]
# The two backends give the same verdict on every grasp here, and where the
# grasp is FC the two qualities agree to rounding error: the conic backend
# refits its final facet through the primitive wrenches, so the agreement is
# much tighter than the solver's own tolerance (compare the gap between
# conic's proven bounds, printed above).
#
# The "undecided" grasps are not numerical accidents: in each of them the
# origin lies exactly on the boundary of the hull (both margins are zero up to
# rounding), so the grasp is not FC and both backends say so. That happens
# with positive probability on articulated objects because the wrenches of
# contacts on different links live in different subspaces: a contact on link
# i has τ_k = 0 for every k > i. The typical case, counted above with an
# independent LP (scipy), is a sub-chain whose fingers cannot balance its own
# torques — e.g. both fingers on the last link turn it the same way. Then a
# hyperplane in those torque coordinates supports the hull, and every
# contact on the other links lies on it, so it passes through the origin.
# The remaining cases have other faces of the hull through the origin.
#
# ## Certificates
#
# The conic FC test returns evidence: multipliers λ > 0 with Σ λ_i w_i = 0 when
# the grasp is FC, a direction u with u·w_i ≤ 0 for every primitive wrench
# when it is not. `conic.check_fc_certificate` and
# `conic.check_separating_direction` check that evidence with plain numpy.

# %%
residuals, min_lams, max_dots = [], [], []
for r in rows:
    fc = r["conic"].fc
    pts = r["conic"].contact_set.points
    if fc.force_closure:
        chk = conic.check_fc_certificate(pts, fc.multipliers)
        residuals.append(chk["residual"])
        min_lams.append(chk["min_multiplier"])
    else:
        max_dots.append(conic.check_separating_direction(pts, fc.direction)["max_dot"])
print(f"{len(residuals)} FC certificates: max residual ‖Σλw‖/scale = {max(residuals):.2e}, "
      f"smallest multiplier = {min(min_lams):.3g} (> 0 in all: {min(min_lams) > 0})")
print(f"{len(max_dots)} separating directions: largest max_i u·w_i/(‖u‖·scale) = {max(max_dots):.2e} "
      f"(≤ 1e-9 in all: {max(max_dots) <= 1e-9})")

# %% [markdown]
# ## Time per operation
#
# Each backend's `force_closure` and `quality` called directly on the contact
# set of every grasp (the same work `analyze_grasp` does). The conic times are
# taken after a warm-up pass, so they exclude cvxpy's compilation, which is
# paid once per problem shape (number of contacts and wrench dimension) per
# process; that first-call cost is measured separately on a cleared cache.

# %%
def timed(fn, *args):
    t0 = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t0


sets = [contact_set(objects[r["name"]], r["grasp"].resolve(objects[r["name"]]).pairs()) for r in rows]

i_fc = int(np.flatnonzero(both)[0])  # an FC grasp, so that quality() runs its support LPs
conic.clear_cache()
first_fc = timed(conic.force_closure, sets[i_fc])
conic.clear_cache()
first_q = timed(conic.quality, sets[i_fc])  # compiles the FC LP and the support LP
for cs in sets:  # warm-up: compile every shape once
    conic.quality(cs)

times = {}
for be_name, be in (("hull", hull), ("conic", conic)):
    times[(be_name, "FC test")] = np.array([timed(be.force_closure, cs) for cs in sets])
    times[(be_name, "Q")] = np.array([timed(be.quality, cs) for cs in sets])

print(f"{'operation':<10} {'backend':<7} {'median ms':>10} {'90% ms':>8} {'max ms':>8}   (over {len(sets)} grasps)")
for (be_name, op), t in times.items():
    print(f"{op:<10} {be_name:<7} {np.median(t) * 1e3:>10.3f} {np.percentile(t, 90) * 1e3:>8.3f} {t.max() * 1e3:>8.3f}")
print(f"\nconic, first call on an empty cache: FC test {first_fc * 1e3:.1f} ms, quality {first_q * 1e3:.1f} ms")
ratio = {op: np.median(times[("conic", op)]) / np.median(times[("hull", op)]) for op in ("FC test", "Q")}
print(f"conic/hull median ratio: FC test {ratio['FC test']:.1f}x, Q {ratio['Q']:.1f}x")

# %% [markdown]
# ## Regions: rules and backends
#
# For the search grasps of seeds 0–2 on every object, the regions for
# q = 0.5·Q_0 under the three rules and both backends. With `hull` the `cone`
# rule is decided by an exact closed form; with `conic` by batched Clarabel
# LPs. (The zones themselves come from each backend's own facets: Qhull, or
# the conic backend's Qhull-free enumeration.) Timings are per `compute_icrs`
# call; the conic `cone` rule's first calls include the compilation of its
# batched LP (one per batch shape), so it is timed a second time as well.

# %%
icr_rows = []
for name, obj in objects.items():
    for seed in range(3):
        g = find_fc_grasp(obj, seed=seed).grasp
        for rule in RULES:
            res = {}
            for be_name in ("hull", "conic"):
                t0 = time.perf_counter()
                res[be_name] = compute_icrs(obj, g, fraction=0.5, rule=rule, backend=be_name)
                res[be_name + "_s"] = time.perf_counter() - t0
            same = all(np.array_equal(a.indices, b.indices) for a, b in zip(res["hull"].regions, res["conic"].regions))
            icr_rows.append(dict(name=name, seed=seed, rule=rule, grasp=g, same=same,
                                 sizes=[reg.size for reg in res["hull"].regions],
                                 result=res["hull"], t_hull=res["hull_s"], t_conic=res["conic_s"]))

# the conic cone rule once more on the same grasps, now with its batched LPs compiled
t_cone_warm = []
for r in icr_rows:
    if r["rule"] == "cone":
        t0 = time.perf_counter()
        compute_icrs(objects[r["name"]], r["grasp"], fraction=0.5, rule="cone", backend="conic")
        t_cone_warm.append(time.perf_counter() - t0)
t_cone_warm = np.array(t_cone_warm)

print(f"identical regions from both backends: {sum(r['same'] for r in icr_rows)} of {len(icr_rows)} "
      f"(grasp, rule) cases")
print(f"\n{'rule':<10} {'backend':<7} {'median ms':>10} {'max ms':>9}"
      f"   (per compute_icrs call, {len(icr_rows) // 3} grasps)")
for rule in RULES:
    for be_name in ("hull", "conic"):
        t = np.array([r["t_" + be_name] for r in icr_rows if r["rule"] == rule])
        print(f"{rule:<10} {be_name:<7} {np.median(t) * 1e3:>10.2f} {t.max() * 1e3:>9.1f}")
print(f"{'cone':<10} {'conic':<7} {np.median(t_cone_warm) * 1e3:>10.2f} {t_cone_warm.max() * 1e3:>9.1f}"
      "   (second run, LPs already compiled)")

# %%
print(f"{'example':<14} {'seed':>4}  " + "  ".join(f"{rule + ' total':>15}" for rule in RULES))
totals = {rule: [] for rule in RULES}
for name in EXAMPLES:
    for seed in range(3):
        line = []
        for rule in RULES:
            r = next(x for x in icr_rows if x["name"] == name and x["seed"] == seed and x["rule"] == rule)
            totals[rule].append(sum(r["sizes"]))
            line.append(f"{sum(r['sizes']):>15}")
        print(f"{name:<14} {seed:>4}  " + "  ".join(line))
print(f"{'mean':<14} {'':>4}  " + "  ".join(f"{np.mean(totals[rule]):>15.1f}" for rule in RULES))
contained = all(a <= b <= c for a, b, c in zip(totals["paper"], totals["primitive"], totals["cone"]))
print(f"\npaper ≤ primitive ≤ cone in every case: {contained}")

# %% [markdown]
# The two backends return the same regions point for point. For the FC test
# and Q both take well under a millisecond per grasp at the median, within a
# small factor of each other (the ratios printed above); for the `cone` rule
# the closed form of `hull` is several times faster than the conic backend's
# batched LPs (medians in the table), which is why it is the `hull` default.
# The region totals order as docs/concepts.md says the rules must,
# `paper ⊆ primitive ⊆ cone`: `paper` (one primitive
# wrench in the intersection of all of a contact's zones) is usually empty,
# `cone` (any force of the friction cone may be used to reach each zone) adds a
# few points at the ends of some `primitive` regions.
#
# ## A grasp where the rules' regions differ
#
# The case from the table with the largest `cone` − `primitive` difference,
# drawn under each rule, with a close-up of the contact where the difference is
# largest.

# %%
best = max((r for r in icr_rows if r["rule"] == "cone"),
           key=lambda r: sum(r["sizes"]) - sum(next(x for x in icr_rows if x["name"] == r["name"]
                                                     and x["seed"] == r["seed"] and x["rule"] == "primitive")["sizes"]))
name, seed = best["name"], best["seed"]
obj = objects[name]
by_rule = {rule: next(x for x in icr_rows if x["name"] == name and x["seed"] == seed and x["rule"] == rule)["result"]
           for rule in RULES}
diff = (np.array([reg.size for reg in by_rule["cone"].regions])
        - np.array([reg.size for reg in by_rule["primitive"].regions]))
c_star = int(np.argmax(diff))
print(f"{name}, seed {seed}: region sizes per contact")
for rule in RULES:
    print(f"  {rule:<10} {[reg.size for reg in by_rule[rule].regions]}")

fig, axes = plt.subplots(1, 4, figsize=(18, 4.2), layout="constrained",
                         gridspec_kw={"width_ratios": [1, 1, 1, 0.8]})
for ax, rule in zip(axes[:3], RULES):
    r = by_rule[rule]
    draw_object(ax, obj)
    draw_regions(ax, obj, r)
    draw_grasp(ax, obj, r.grasp)
    ax.set_title(f"rule {rule}: {sum(reg.size for reg in r.regions)} points in total", fontsize=9)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=3, fontsize=6, frameon=False)
ax = axes[3]
draw_object(ax, obj, labels=False)
styles = {"cone": ("tab:orange", 11), "primitive": ("tab:blue", 6), "paper": ("black", 2)}
for rule in ("cone", "primitive", "paper"):
    reg = by_rule[rule].regions[c_star]
    path = region_path(obj, reg)
    color, lw = styles[rule]
    if path.shape[0]:
        ax.plot(path[:, 0], path[:, 1], "-o" if path.shape[0] == 1 else "-", color=color, lw=lw, ms=lw,
                solid_capstyle="butt", label=f"{rule}: {reg.size} pts")
    else:
        ax.plot([], [], "-", color=color, lw=lw, label=f"{rule}: empty")
draw_grasp(ax, obj, by_rule["cone"].grasp)
cone_path = region_path(obj, by_rule["cone"].regions[c_star])
centre = (cone_path.min(axis=0) + cone_path.max(axis=0)) / 2
span = 0.6 * np.ptp(cone_path, axis=0).max() + 0.1
ax.set_xlim(centre[0] - span, centre[0] + span)
ax.set_ylim(centre[1] - span, centre[1] + span)
ax.set_title(f"close-up of contact {c_star}", fontsize=9)
ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=2, frameon=False)
fig.suptitle(f"{name}, search seed {seed}, q = 0.5·Q_0 = {by_rule['cone'].quality_threshold:.4f}")
plt.show()

# %% [markdown]
# Every region is guaranteed (any one point per region gives Q ≥ q); the
# rules differ only in how much of the boundary they are able to certify. The
# `cone` rule is the least conservative because it lets the new contact use
# any force inside its friction cone to reach a search zone, not only the two
# cone edges.

# %% [markdown]
# ## Quality measures: how they rank the same grasps
#
# Besides `l1` (Q, the paper's: the largest ball in the hull of the primitive
# wrenches, the "sum of forces" budget) both backends offer `linf`
# (Ferrari–Canny ε∞: each contact's normal force bounded on its own, the ball
# in the Minkowski sum of the contacts' sets) and `task` (the largest scale
# of a task wrench set that the grasp resists); `hull` also gives `volume`
# (of the hull of the primitive wrenches). Definitions, units and the basis
# each depends on: `docs/concepts.md` §10. Below, 40 force-closure grasps of
# `rigid_box` (3 or 4 contacts), each measured by both backends where both
# offer the measure, with the time per call, and how the measures order the
# grasps (Spearman's rank correlation against `l1`). The task set is a unit
# downward force with a sideways disturbance of ±0.3 and a torque of ±0.05.

# %%
box = icr_opt.load_object("rigid_box")
rng = np.random.default_rng(3)
task = np.array([[sx, -1.0, sz] for sx in (-0.3, 0.3) for sz in (-0.05, 0.05)])
fc_grasps = []
while len(fc_grasps) < 40:
    k = int(rng.integers(3, 5))
    g = [(0, int(j)) for j in rng.choice(box.links[0].size, size=k, replace=False)]
    if icr_opt.analyze_grasp(box, g).force_closure:
        fc_grasps.append(g)
values, seconds = {}, {}
for measure, backends in (("l1", ("hull", "conic")), ("linf", ("hull", "conic")), ("task", ("hull", "conic")),
                          ("volume", ("hull",))):
    for be in backends:
        t0 = time.perf_counter()
        values[measure, be] = np.array([icr_opt.analyze_grasp(box, g, backend=be, measure=measure, task=task).quality
                                        for g in fc_grasps])
        seconds[measure, be] = (time.perf_counter() - t0) / len(fc_grasps)


def ranks(x):
    return np.argsort(np.argsort(x))


for (measure, be), v in values.items():
    other = values.get((measure, "hull"))
    agree = "" if be == "hull" else f", max |conic − hull| / hull = {np.max(np.abs(v - other) / other):.1e}"
    rho = np.corrcoef(ranks(v), ranks(values["l1", "hull"]))[0, 1]
    print(f"{measure:6s} {be:5s}: {1e3 * seconds[measure, be]:6.2f} ms per grasp, rank correlation with l1"
          f" {rho:+.2f}{agree}")

# %%
fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
for ax, measure in zip(axes, ("linf", "task", "volume")):
    ax.scatter(values["l1", "hull"], values[measure, "hull"], s=14)
    ax.set_xlabel("l1 (Q)")
    ax.set_ylabel(measure)
    ax.set_title(f"{measure} against l1, 40 FC grasps of rigid_box", fontsize=9)
fig.tight_layout()
plt.show()

# %% [markdown]
# The measures answer different questions, and the printed rank correlations
# say how far they agree on which of these grasps is better: `l1` shares one
# unit of normal force among all contacts where `linf` gives each contact its
# own, `task` asks only about the wrenches of the task set, and `volume`
# rewards spread in every direction rather than the weakest one. Where both
# backends offer a measure they agree to the printed relative difference
# (`linf` on `conic` without enumerating the Minkowski sum: concepts.md §10).
