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
# # 3D objects: meshes, circular friction cones, regions on surfaces
#
# A 3D link is a closed triangle mesh; contacts are its vertices and the
# friction cone is circular. The `hull` backend replaces each cone by an
# inscribed pyramid of `m` edges (Qhull in the wrench space), the `conic`
# backend works on the exact cones (an SOCP for force closure, proven bounds
# on Q). This notebook certifies a grasp on a can with both, shows how
# `Q_hull(m)` approaches the exact quality as `m` grows, inside the bracket
# `Q_exact(μ cos(π/m)) ≤ Q_hull(m, μ) ≤ Q_exact(μ)`, and computes contact
# regions on the hinged two-plate object. Definitions: `docs/three_d.md`.

# %%
import time

import matplotlib.pyplot as plt
import numpy as np

import icr_opt
from icr_opt import analyze_grasp, compute_icrs, find_fc_grasp, verify_icrs
from icr_opt.backends.conic import circular as conic
from icr_opt.plotting_mesh import figure_3d

can = icr_opt.load_object("can_3d")
print(can.name, "—", can.links[0].size, "vertices, μ =", can.friction, ", wrench space R^%d" % can.dim)

# %% [markdown]
# ## Certify a grasp on the can, with both backends
#
# Four fingers given as points (snapped to the nearest vertices): two on the
# side, opposite each other, one on the top and one on the bottom lid.

# %%
points = [[0.35, 0.0, 0.2], [-0.35, 0.0, -0.2], [0.0, 0.1, 0.6], [0.0, -0.1, -0.6]]
grasp = icr_opt.Grasp([icr_opt.grasp.Contact(0, None, tuple(p)) for p in points]).resolve(can)
print("vertices:", [c.index for c in grasp.contacts], " snap distances:",
      [round(c.snap_distance, 4) for c in grasp.contacts])
for backend in ("hull", "conic"):
    t0 = time.perf_counter()
    res = analyze_grasp(can, grasp, backend=backend)
    ms = 1e3 * (time.perf_counter() - t0)
    print(f"{backend:5s}: FC = {res.force_closure}, Q = {res.quality:.6f}, bounds [{res.q.lower:.6f}, "
          f"{res.q.upper:.6f}], {ms:.1f} ms")

# %% [markdown]
# The conic answer comes with evidence that needs no solver to check: the
# contact forces (each strictly inside its circular cone) that balance.

# %%
c = analyze_grasp(can, grasp, backend="conic")
forces = c.fc.multipliers.reshape(-1, 3)
print(np.round(forces, 4))
print(conic.check_contact_forces(c.contact_set.G, c.contact_set.mu, forces))

# %%
fig = figure_3d(can, grasp, title="can_3d: a 4-finger grasp and its friction pyramids (m = 8)")
plt.show()

# %% [markdown]
# ## Q_hull(m) against the exact cones
#
# The inscribed pyramid of `m` edges lies inside the cone of `μ` and contains
# the cone of `μ cos(π/m)`. So the pyramid's quality is squeezed between the
# exact qualities at those two friction coefficients, and tends to the exact
# one as `m` grows (each exact value is a proven interval, printed above; here
# the intervals are thinner than a line, so in the plot the lower bound
# Q_exact(μ cos(π/m)) hardly shows and Q_exact(μ) is the line at the top). The
# approach is not monotone: an `m`-gon is not inside an `(m + 2)`-gon with the
# same first edge, so `Q_hull` may dip from one `m` to the next.

# %%
ms = [3, 4, 5, 6, 8, 10, 12]
q_hull = [analyze_grasp(can, grasp, backend="hull", cone_edges=m).quality for m in ms]
exact = analyze_grasp(can, grasp, backend="conic", rel_gap=1e-6).q
inner = [analyze_grasp(can, grasp, backend="conic", mu=can.friction * np.cos(np.pi / m), rel_gap=1e-6).q for m in ms]
for m, qh, qi in zip(ms, q_hull, inner):
    print(f"m = {m:2d}: Q_exact(μ cos(π/m)) ∈ [{qi.lower:.5f}, {qi.upper:.5f}]  ≤  Q_hull = {qh:.5f}  ≤  "
          f"Q_exact(μ) ∈ [{exact.lower:.5f}, {exact.upper:.5f}]")
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(ms, q_hull, "o-", label="Q_hull(m, μ)")
ax.fill_between(ms, [q.lower for q in inner], [q.upper for q in inner], alpha=0.4, label="Q_exact(μ cos(π/m))")
ax.axhspan(exact.lower, exact.upper, color="k", alpha=0.3, label="Q_exact(μ)")
ax.axhline(exact.upper, color="k", lw=0.8)
ax.set_xlabel("cone edges m")
ax.set_ylabel("Q")
ax.legend()
plt.show()

# %% [markdown]
# ## Regions on the hinged object
#
# `hinged_3d` has two plates joined by a revolute hinge about y, so its wrench
# space is R^7. The search (Algorithm 1, with force closure decided by the
# margin LP and its dual direction as the critical hyperplane) finds an FC
# grasp; the regions are the connected sets of vertices around each contact
# where every search zone is still hit. Any grasp with one vertex from each
# region keeps Q ≥ q, which `verify_icrs` re-tests on region boundary
# vertices and random draws.

# %%
hinged = icr_opt.load_object("hinged_3d")
search = find_fc_grasp(hinged, seed=1)
print("FC grasp:", search.grasp.pairs(), f"after {search.iterations} iterations, Q = {search.quality:.5f}")
rows = []
for rule in ("primitive", "cone"):
    res = compute_icrs(hinged, search.grasp, fraction=0.5, rule=rule)
    v = verify_icrs(hinged, res, samples=20, endpoint_cap=40)
    rows.append(res)
    print(f"rule {rule:9s}: region sizes {[r.size for r in res.regions]}, {1e3 * res.timings['total']:.0f} ms;"
          f" verify: {v.n_grasps} grasps, worst Q {v.worst_quality:.5f} ≥ q = {res.quality_threshold:.5f}:"
          f" {v.ok}")

# %%
fig = figure_3d(hinged, result=rows[1], title="hinged_3d: regions (rule cone, q = 0.5·Q0)")
plt.show()

# %% [markdown]
# ## A URDF object, its vertices and its surface
#
# The package ships a small URDF of its own: a laptop whose lid turns about a
# hinge (`icr_opt.urdf.example_urdf()`; collision meshes in OBJ, feet on a
# fixed joint merged into the base). `load_object` reads it with yourdfpy into
# the same `Object3D` as our JSON, posed here with the lid open by 1.2 rad.
# Its meshes are coarse (156 and 24 vertices), so with contacts at vertices
# every region is one vertex: the neighbours are far apart and outside the
# zones. With `surface_samples` the candidate contacts are about N evenly
# spaced points of each surface, each with its face's normal, and the same
# search and regions find patches of many samples. (The areas below are the
# samples' shares of the surface: a one-vertex region is credited its
# vertex's third of the faces around it although a finger may touch only the
# vertex itself, so the coarse mesh's "areas" are not larger regions; the
# sampled patches are places a finger may land anywhere.)

# %%
import os  # noqa: E402
import tempfile  # noqa: E402

from icr_opt.plotting import figure_interactive  # noqa: E402
from icr_opt.plotting_html import write_html  # noqa: E402
from icr_opt.urdf import example_urdf  # noqa: E402

solutions = {}
for samples in (None, 1500):
    options = {} if samples is None else {"surface_samples": samples}
    laptop = icr_opt.load_object(example_urdf(), joint_positions={"hinge": 1.2}, **options)
    t0 = time.perf_counter()
    sol = icr_opt.solve(laptop, seed=0)
    seconds = time.perf_counter() - t0
    v = verify_icrs(laptop, sol.icrs, samples=30, endpoint_cap=60)
    solutions[samples] = (laptop, sol)
    print(f"{'vertices' if samples is None else f'{samples} surface samples':20s}: links of"
          f" {[L.size for L in laptop.links]} candidates, Q0 = {sol.icrs.quality:.5f}, region sizes"
          f" {sol.icrs.sizes}, areas {[round(a, 4) for a in sol.icrs.areas(laptop)]}; solve {seconds:.2f} s;"
          f" verify {v.n_grasps} grasps: {v.ok}")

# %%
laptop, sol = solutions[1500]
fig = figure_3d(laptop, result=sol.icrs, title="laptop.urdf (lid at 1.2 rad), 1500 surface samples per link")
plt.show()

# %% [markdown]
# The same result as a page one can turn: `icr-opt solve laptop.urdf
# --surface-samples 1500 --plot result.html` writes it, and
# `figure_interactive` returns the plotly figure for a notebook (shown inline
# when plotly's renderer is available; here it is written to a temporary
# folder to keep this notebook small: the page embeds plotly's script so it
# opens offline).

# %%
page = os.path.join(tempfile.mkdtemp(), "laptop.html")
write_html(figure_interactive(laptop, result=sol.icrs, title="laptop.urdf"), page)
print(f"{page}: {os.path.getsize(page) / 1e6:.1f} MB, self-contained")
