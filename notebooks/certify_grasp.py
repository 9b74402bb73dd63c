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
# # Certify a hand-written grasp
#
# You have an object and a grasp you chose yourself. Is it force closure (FC)?
# How good is it? What is the evidence? And how far can one finger slide before
# the grasp loses quality? This notebook walks through those questions on the
# built-in three-link object `paper_ex2`.

# %%
import json
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import icr_opt
from icr_opt.backends import conic
from icr_opt.icr import compute_icrs
from icr_opt.plotting import draw_grasp, draw_object, draw_regions

np.set_printoptions(precision=4, suppress=True, linewidth=110)

# %% [markdown]
# ## The object and the grasp
#
# The grasp is written as a JSON file, the way you would hand it to the
# command line (`icr-opt certify paper_ex2 grasp.json`). Contacts may be given
# by a point near the boundary (snapped to the nearest boundary sample) or by
# a boundary index. Two fingers squeeze link 0 from above and below, one pushes
# the middle ellipse from below, two squeeze link 2.

# %%
obj = icr_opt.load_object("paper_ex2")
grasp_json = {"contacts": [
    {"link": 0, "point": [0.29, 0.57]},
    {"link": 0, "point": [0.29, -0.45]},
    {"link": 1, "point": [3.40, -0.68]},
    {"link": 2, "index": 116},
    {"link": 2, "point": [6.49, -0.69]},
]}
tmp = tempfile.TemporaryDirectory(prefix="icr_opt_certify_")  # removed when the kernel / script exits
workdir = Path(tmp.name)
grasp_file = workdir / "grasp.json"
grasp_file.write_text(json.dumps(grasp_json, indent=1))

grasp = icr_opt.load_grasp(grasp_file).resolve(obj)
for c in grasp.contacts:
    p = obj.links[c.link].points[c.index]
    asked = "" if c.point is None else f" (asked for {list(c.point)}, snapped {c.snap_distance:.4f} away)"
    print(f"link {c.link}, index {c.index:>3}: point ({p[0]:.3f}, {p[1]:.3f}){asked}")

# %%
fig, ax = plt.subplots(figsize=(8, 3), layout="constrained")
draw_object(ax, obj)
draw_grasp(ax, obj, grasp)
for i, (link, index) in enumerate(grasp.pairs()):
    p = obj.links[link].points[index]
    ax.annotate(f"c{i}", p, xytext=(4, 4), textcoords="offset points", fontsize=9)
ax.set_title("paper_ex2 with the hand-written grasp (friction cones drawn into the links)", fontsize=10)
plt.show()

# %% [markdown]
# ## Certify it with both backends

# %%
res = {be: icr_opt.analyze_grasp(obj, grasp, backend=be) for be in ("hull", "conic")}
for be, r in res.items():
    print(f"{be:>5}: force closure = {r.force_closure}, Q = {r.quality:.10f}, "
          f"bounds [{r.q.lower:.10f}, {r.q.upper:.10f}], margin = {r.fc.margin:.4g}, rank {r.fc.rank}/{r.fc.dim}, "
          f"contacts on the nearest facet: {r.nearest_facet_contacts}")
print(f"|Q_hull - Q_conic| = {abs(res['hull'].quality - res['conic'].quality):.2e}")

# %% [markdown]
# Both backends agree: FC, with the same Q. (`margin` is each backend's own
# dimensionless margin: the nearest facet distance over the wrench scale for
# `hull`, the optimal `t` of the LP `max t s.t. Σλw = 0, Σλ = 1, λ ≥ t` for
# `conic`.)
#
# ## The evidence, checked without a solver
#
# **FC certificate.** The conic backend returns multipliers λ, one per primitive
# wrench (two per contact: the two edges of its friction cone). If every λ_i is
# positive and Σ λ_i w_i = 0, the origin is a strictly positive combination of
# the primitive wrenches; together with full rank (checked below with an SVD),
# that proves FC. `check_fc_certificate` verifies this with numpy only.

# %%
W = res["conic"].contact_set.points          # (2k, d) primitive wrenches
lam = res["conic"].fc.multipliers
print("λ per contact (left edge, right edge):")
print(lam.reshape(-1, 2))
chk = conic.check_fc_certificate(W, lam)
sv = np.linalg.svd(W, compute_uv=False)
print(f"residual ‖Σ λ_i w_i‖ / scale = {chk['residual']:.2e}, min λ = {chk['min_multiplier']:.4f}, "
      f"Σ λ = {chk['sum']:.6f}")
print(f"singular values of the primitive wrenches: {sv}  → rank {np.sum(sv > 1e-9 * sv[0])} of {W.shape[1]}")

# %% [markdown]
# **Quality certificate.** Q comes with the supporting hyperplane that attains
# it: a unit normal a such that every primitive wrench has a·w ≤ Q (so the hull
# lies on one side at distance Q from the origin), with d of them on it.

# %%
for be, r in res.items():
    a = r.q.normal
    gaps = r.q.offset - r.contact_set.points @ a
    print(f"{be:>5}: a = {a}, max_i a·w_i − Q = {-gaps.min():.2e}, primitives on the plane: {np.sum(gaps < 1e-9)}")

# %% [markdown]
# **A grasp that is not FC.** Move finger c1 from the bottom of link 0 to its
# top, next to c0: now nothing pushes link 0 up. The certificate is then a
# direction u in wrench space with u·w_i ≤ 0 for every primitive wrench: no
# combination of contact forces has a positive component along u, so a
# disturbance along −u can never be balanced. Both backends return such a u
# (`hull`: the normal of the most violated facet; `conic`: the dual of the FC
# LP); `check_separating_direction` verifies it.

# %%
bad = list(grasp.pairs())
bad[1] = (0, bad[0][1] - 10)
bad_res = {be: icr_opt.analyze_grasp(obj, bad, backend=be) for be in ("hull", "conic")}
for be, r in bad_res.items():
    u = r.fc.direction
    chk = conic.check_separating_direction(r.contact_set.points, u)
    print(f"{be:>5}: force closure = {r.force_closure}, Q = {r.quality}, margin = {r.fc.margin:.4f}")
    print(f"       u = {u}, max_i u·w_i / (‖u‖·scale) = {chk['max_dot']:.2e}  (≤ 0 proves not FC)")

# %%
fig, ax = plt.subplots(figsize=(8, 3), layout="constrained")
draw_object(ax, obj)
draw_grasp(ax, obj, icr_opt.Grasp(bad), color="tab:red")
ax.set_title("not FC: c1 moved to the top of link 0", fontsize=10)
plt.show()

# %% [markdown]
# ## Sliding one finger along its contour
#
# Keep four fingers fixed and move one of them to every boundary sample of its
# link in turn; at each position compute FC and Q with both backends. On the
# same axis, shade the independent contact region (ICR) of that finger for
# q = 0.5·Q_0 (rule `primitive`; the `cone` rule gives the same regions for
# this grasp, printed below).
#
# Inside the shaded region Q must stay ≥ q: that is the ICR guarantee. Outside
# it Q may still be ≥ q: the region is certified for *all* fingers moving at
# once, anywhere in their regions, so it is smaller than the set of positions
# that are good when only this finger moves.

# %%
FRACTION = 0.5
icr = compute_icrs(obj, grasp, fraction=FRACTION, rule="primitive")
icr_cone = compute_icrs(obj, grasp, fraction=FRACTION, rule="cone", backend="conic")
q0, q = icr.quality, icr.quality_threshold
print(f"Q_0 = {q0:.4f}, q = {FRACTION}·Q_0 = {q:.4f}")
print("region sizes, rule primitive:", [r.size for r in icr.regions])
print("region sizes, rule cone (conic backend):", [r.size for r in icr_cone.regions])


def slide(c, backend):
    """Q and FC with contact c moved to every sample of its link."""
    pairs = grasp.pairs()
    link = pairs[c][0]
    Q, fc = [], []
    for j in range(obj.links[link].size):
        trial = list(pairs)
        trial[c] = (link, j)
        r = icr_opt.analyze_grasp(obj, trial, backend=backend)
        Q.append(r.quality)
        fc.append(r.force_closure)
    return np.array(Q), np.array(fc)


def runs(indices):
    """Split sorted indices into runs of consecutive values: [(first, last), ...]."""
    if len(indices) == 0:
        return []
    breaks = np.flatnonzero(np.diff(indices) > 1)
    starts = np.concatenate([[indices[0]], indices[breaks + 1]])
    ends = np.concatenate([indices[breaks], [indices[-1]]])
    return list(zip(starts, ends))


SLIDE = 2  # the finger on the middle ellipse
Q_h, fc_h = slide(SLIDE, "hull")
Q_c, fc_c = slide(SLIDE, "conic")
region = icr.regions[SLIDE]
print(f"contact c{SLIDE} on link {region.link}: {Q_h.size} positions; FC verdicts agree at all: "
      f"{np.array_equal(fc_h, fc_c)}; max |Q_hull − Q_conic| = {np.abs(Q_h - Q_c).max():.2e}")
print(f"inside its ICR ({region.size} samples): min Q = {Q_h[region.indices].min():.4f} ≥ q = {q:.4f}: "
      f"{Q_h[region.indices].min() >= q - 1e-12}")
print(f"positions with Q ≥ q when only this finger moves: {np.sum(Q_h >= q)}")

# %%
fig, axes = plt.subplots(1, 2, figsize=(15, 4.2), layout="constrained", gridspec_kw={"width_ratios": [1.3, 1]})
ax = axes[0]
idx = np.arange(Q_h.size)
for k, (a, b) in enumerate(runs(region.indices)):
    ax.axvspan(a - 0.5, b + 0.5, color="tab:green", alpha=0.25,
               label=f"ICR of c{SLIDE} (q = {FRACTION}·Q_0)" if k == 0 else None)
ax.plot(idx, Q_h, "-", color="tab:blue", lw=1.5, label="Q, hull")
ax.plot(idx, Q_c, ".", color="tab:orange", ms=3, label="Q, conic")
if (~fc_h).any():
    ax.plot(idx[~fc_h], np.zeros((~fc_h).sum()), "x", color="tab:red", label="not FC")
ax.set_ylim(bottom=0)
ax.axhline(q0, color="0.4", ls=":", lw=1, label=f"Q_0 = {q0:.4f}")
ax.axhline(q, color="black", ls="--", lw=1, label=f"q = {q:.4f}")
ax.axvline(grasp.pairs()[SLIDE][1], color="black", lw=0.8)
ax.set_xlabel(f"boundary index of contact c{SLIDE} on link {region.link}")
ax.set_ylabel("Q of the grasp")
ax.set_title(f"sliding c{SLIDE}, the other fingers fixed", fontsize=10)
ax.legend(fontsize=7, ncol=2)
ax = axes[1]
draw_object(ax, obj)
pts = obj.links[region.link].points
sc = ax.scatter(pts[:, 0], pts[:, 1], c=Q_h, s=14, cmap="viridis", zorder=3)
fig.colorbar(sc, ax=ax, shrink=0.7, label=f"Q with c{SLIDE} at that point")
draw_regions(ax, obj, icr, lw=6)
draw_grasp(ax, obj, grasp)
ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.02), ncol=3, fontsize=6, frameon=False)
ax.set_title(f"colours: Q with c{SLIDE} at each point of link {region.link}; thick arcs: the ICRs", fontsize=10)
plt.show()

# %% [markdown]
# The same experiment for every finger (hull backend), each panel with its
# finger's ICR shaded and the positions where the grasp stops being FC marked
# with red crosses (Q = 0 there). Finger c2 never breaks FC: wherever it
# pushes on the middle link, the other four fingers still hold the object, only
# with less quality.

# %%
fig, axes = plt.subplots(1, len(grasp), figsize=(17, 3), layout="constrained", sharey=True)
ok_all = True
for c, ax in enumerate(axes):
    Qc, fcc = (Q_h, fc_h) if c == SLIDE else slide(c, "hull")
    reg = icr.regions[c]
    for a, b in runs(reg.indices):
        ax.axvspan(a - 0.5, b + 0.5, color="tab:green", alpha=0.3)
    ax.plot(np.arange(Qc.size), Qc, "-", lw=1.2)
    if (~fcc).any():
        ax.plot(np.flatnonzero(~fcc), np.zeros((~fcc).sum()), "x", color="tab:red", ms=3,
                label=f"not FC ({(~fcc).sum()} of {fcc.size})")
        ax.legend(fontsize=7, loc="upper left")
    ax.axhline(q, color="black", ls="--", lw=0.8)
    ax.axvline(grasp.pairs()[c][1], color="black", lw=0.6)
    inside = Qc[reg.indices].min()
    ok_all &= inside >= q - 1e-12
    ax.set_title(f"c{c} (link {reg.link}): min Q in ICR {inside:.3f}", fontsize=8)
    ax.set_xlabel("boundary index", fontsize=8)
axes[0].set_ylabel("Q")
fig.suptitle(f"sliding each finger alone — shaded: its ICR; dashed: q = {FRACTION}·Q_0; "
             "vertical line: its planned position", fontsize=9)
plt.show()
print(f"Q ≥ q inside every finger's ICR: {ok_all}")

# %% [markdown]
# What to conclude: the certificate says more than "yes": a strictly positive
# λ with zero residual is a proof anyone can re-check, and so is a separating
# direction. Q is a single number, but the sliding plots show where it comes
# from: it is high around the chosen contact points (though not always at its
# highest there: sliding c4 alone a little past its region raises Q) and
# drops, sometimes sharply, as a finger approaches places where its cone no
# longer balances the others. The ICRs are a safe, conservative subset of the
# good positions.
