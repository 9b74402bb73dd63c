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
# # Four kinds of objects: a tree, a prismatic joint, a closed chain, no friction
#
# The paper's future work, in 2D: objects with prismatic joints, branched
# objects, closed kinematic chains and frictionless contacts. All of them go
# through one wrench map, `W = J_i(p)ᵀ f` (the transpose of the contact
# Jacobian), reduced by an orthonormal basis `N` of the loop constraints'
# null space when the object has loops (the model is in `docs/kinematics.md`).
# Here the four kinds are solved side by side with the same code: search an
# FC grasp (Algorithm 1), grow its independent contact regions (Algorithm 2,
# rule `primitive`, q = 0.5·Q_0), verify them. Region sizes are numbers of
# boundary samples.

# %%
import time

import matplotlib.pyplot as plt
import numpy as np

import icr_opt
from icr_opt.icr import compute_icrs, verify_icrs
from icr_opt.plotting import draw_grasp, draw_object, draw_regions
from icr_opt.search import find_fc_grasp
from icr_opt.wrench import link_primitive_wrenches, loop_null_space, resolve_basis

T_START = time.perf_counter()
KINDS = {"tree": "palm_two_fingers", "prismatic": "slider", "closed chain": "four_bar",
         "frictionless": "frictionless_pair"}
objects = {kind: icr_opt.load_object(name) for kind, name in KINDS.items()}
for kind, obj in objects.items():
    print(f"{kind:13s} {obj.name:18s} links {obj.n_links}  joints {obj.joint_types[1:]}  loops {len(obj.loops)}"
          f"  coordinates {obj.n_coordinates}  d = {obj.dim}  mu = {obj.friction:g}"
          f"  basis (auto) = {resolve_basis(obj).kind}")

# %% [markdown]
# The tree and the frictionless pair have revolute joints only and no loops,
# so they keep the paper's absolute link-angle basis; the slider (prismatic)
# and the four-bar (loop) use relative coordinates. The four-bar has six
# coordinates but one loop joint (two constraints), so its wrench space has
# dimension 4: the three rigid motions plus one internal degree of freedom.

# %%
fb = objects["closed chain"]
N = loop_null_space(fb)
print("N has shape", N.shape, "; orthonormal:", np.allclose(N.T @ N, np.eye(N.shape[1])))

# %% [markdown]
# ## Search and regions, one seed per object

# %%
results = {}
for kind, obj in objects.items():
    t0 = time.perf_counter()
    found = find_fc_grasp(obj, seed=0)
    t1 = time.perf_counter()
    res = compute_icrs(obj, found.grasp, fraction=0.5)
    t2 = time.perf_counter()
    ver = verify_icrs(obj, res, samples=200)
    results[kind] = (found, res, ver)
    sizes = [r.size for r in res.regions]
    print(f"{kind:13s} contacts {len(found.grasp)}  iterations {found.iterations:3d}  search {1e3 * (t1 - t0):6.1f} ms"
          f"  ICRs {1e3 * (t2 - t1):5.1f} ms  Q0 = {res.quality:.4f}  regions {sizes} (total {sum(sizes)})"
          f"  verify: {ver.n_grasps} grasps, worst Q = {ver.worst_quality:.4f} >= q = {res.quality_threshold:.4f}:"
          f" {ver.ok}")

# %%
fig, axes = plt.subplots(2, 2, figsize=(13, 10), layout="constrained")
for ax, (kind, obj) in zip(axes.ravel(), objects.items()):
    found, res, _ = results[kind]
    draw_object(ax, obj)
    draw_regions(ax, obj, res)
    draw_grasp(ax, obj, res.grasp, res.mu)
    ax.set_title(f"{kind}: {obj.name}, d = {obj.dim}, Q0 = {res.quality:.3g}", fontsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=6)
plt.show()

# %% [markdown]
# ## Region sizes over several seeds
#
# One seed says little about region size; the median over ten FC grasps per
# object (each from its own search seed) is steadier.

# %%
print(f"{'kind':13s} {'median total region points':>26s} {'min':>5s} {'max':>5s}")
for kind, obj in objects.items():
    totals = []
    for seed in range(10):
        res = compute_icrs(obj, find_fc_grasp(obj, seed=seed).grasp, fraction=0.5)
        totals.append(sum(r.size for r in res.regions))
    print(f"{kind:13s} {np.median(totals):26.1f} {min(totals):5d} {max(totals):5d}")

# %% [markdown]
# ## Frictionless contacts
#
# With μ = 0 both friction-cone edges are the normal force: one distinct
# primitive per contact. The `cone` rule (any wrench of the cone) then has
# nothing more to offer than the `primitive` rule, and force closure in R^d
# needs at least d + 1 contacts (the default puts one more on every link
# than with friction).

# %%
fr = objects["frictionless"]
P = link_primitive_wrenches(fr, 0)
print("both edges equal on every sample:", np.array_equal(P[:, 0], P[:, 1]))
g = results["frictionless"][0].grasp
prim = compute_icrs(fr, g, rule="primitive")
cone = compute_icrs(fr, g, rule="cone")
print("primitive regions:", [r.size for r in prim.regions])
print("cone regions:     ", [r.size for r in cone.regions])
try:
    find_fc_grasp(fr, (2, 2))
except icr_opt.InputError as exc:
    print("refused up front:", exc)
print(f"notebook ran in {time.perf_counter() - T_START:.1f} s")
