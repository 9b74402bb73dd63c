"""Figures of 3D grasps (matplotlib 3D) and meshes with region colours (PLY).

Library code only builds figures and writes files it is asked for; it never
selects a matplotlib backend (the CLI does).
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .object3d import Object3D
from .tolerance import TINY
from .wrench3d import pyramid_primitives, tangent_frames

__all__ = ["REGION_COLORS", "contact_label", "drawn_mesh", "export_region_mesh", "face_regions", "figure_3d",
           "region_mesh_ply", "region_vertex_colors", "title_with_quality"]

#: Smallest axis extent of a 3D figure, relative to the object's size (a flat object still gets a box).  A
#: figure's floor, no effect on answers.
PLOT_MIN_BOX = 1e-9

#: RGB colours of the regions of contacts 0, 1, … (cycled); other vertices are light grey.
REGION_COLORS = np.array([[0.89, 0.10, 0.11], [0.22, 0.49, 0.72], [0.30, 0.69, 0.29], [0.60, 0.31, 0.64],
                          [1.00, 0.50, 0.00], [0.65, 0.34, 0.16], [0.97, 0.51, 0.75], [0.40, 0.76, 0.65]])
_GREY = np.array([0.82, 0.82, 0.82])
_BURIED = np.array([0.45, 0.45, 0.45])


def region_vertex_colors(obj: Object3D, result=None) -> list:
    """Per link, an ``(V, 3)`` RGB array: region colours (contact ``c`` → ``REGION_COLORS[c % 8]``),
    dark grey for unreachable vertices, light grey elsewhere."""
    cols = []
    for i, L in enumerate(obj.links):
        C = np.tile(_GREY, (L.size, 1))
        C[~obj.reachable(i)] = _BURIED
        cols.append(C)
    if result is not None:
        for c, r in enumerate(result.regions):
            cols[r.link][r.indices] = REGION_COLORS[c % len(REGION_COLORS)]
    return cols


#: Direction the figures' light comes from (for the faces' shading).
_LIGHT = np.array([0.35, -0.45, 0.82]) / np.linalg.norm([0.35, -0.45, 0.82])


def drawn_mesh(link):
    """The triangle mesh a link is drawn with: its own, or the surface its samples lie on (surface samples)."""
    return getattr(link, "surface", None) or link


def face_regions(obj: Object3D, result) -> list:
    """Per link, the region (contact number) each face of :func:`drawn_mesh` belongs to, or -1; ``(F,)`` ints.

    A face belongs to contact ``c``'s region when at least two of its three
    vertices are in it; on a shared link, the lower contact number wins.  A
    link with surface samples has no region faces (a large face may hold a
    region's sample and much else): its regions are drawn as their samples.
    """
    out = []
    for i, L in enumerate(obj.links):
        fr = np.full(drawn_mesh(L).faces.shape[0], -1, dtype=np.int64)
        if result is not None and drawn_mesh(L) is L:
            for c in range(len(result.regions) - 1, -1, -1):
                r = result.regions[c]
                if r.link != i or r.size == 0:
                    continue
                inside = np.zeros(L.size, dtype=bool)
                inside[r.indices] = True
                fr[inside[L.faces].sum(axis=1) >= 2] = c
        out.append(fr)
    return out


def _link_name(obj, link: int) -> str:
    names = [n for n, i in (getattr(obj, "link_names", None) or {}).items() if i == link]
    return f"link {link} ({names[0]})" if names else f"link {link}"


def contact_label(obj: Object3D, grasp, c: int, result=None) -> str:
    """``"contact 0: link 1 (lid), sample 17 — 12 samples, area 0.0031"`` (``vertex``/``vertices`` on meshes)."""
    link, j = grasp.pairs()[c]
    word = ("sample", "samples") if hasattr(obj.links[link], "sample_faces") else ("vertex", "vertices")
    label = f"contact {c}: {_link_name(obj, link)}, {word[0]} {j}"
    if result is not None:
        r = result.regions[c]
        area = float(obj.links[r.link].vertex_areas[r.indices].sum())
        label += f" — {r.size} {word[r.size != 1]}, area {area:.3g}"
    return label


def title_with_quality(title: str, result=None, grasp_quality: float | None = None) -> str:
    """The figure title with ``Q`` (and the regions' threshold ``q``) appended."""
    parts = [title] if title else []
    if result is not None:
        parts.append(f"Q = {result.quality:.4g}, regions for q = {result.quality_threshold:.4g}")
    elif grasp_quality is not None:
        parts.append(f"Q = {grasp_quality:.4g}")
    return " — ".join(parts)


def figure_3d(obj: Object3D, grasp=None, result=None, title: str = "", cone_edges: int = 8, cone_scale=None,
              view: tuple = (22.0, -58.0)):
    """A matplotlib figure of a 3D grasp: the meshes, the regions, the contacts with their normals and cones.

    * Faces are shaded by a fixed light; faces of no region are light grey
      and translucent, faces of a region (:func:`face_regions`) are opaque in
      ``REGION_COLORS[c % 8]``; faces whose vertices are all unreachable are
      dark grey.
    * Each contact is a large marker in its region's colour, with its
      normal drawn as an arrow pushing into the link (length 25 % of the
      object's size) and its friction pyramid of ``cone_edges`` edges drawn
      small (``cone_scale``, default 8 % of the size; frictionless contacts
      have no pyramid).
    * The axes have equal scale (box aspect from the object's bounding box),
      viewed from elevation/azimuth ``view`` (degrees); a legend names each
      contact's link and region size.

    ``grasp`` (resolved) or ``result`` (an ICR result, whose grasp is used)
    selects the contacts.
    """
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    if result is not None and grasp is None:
        grasp = result.grasp
    fig = plt.figure(figsize=(7.0, 6.0))
    ax = fig.add_subplot(111, projection="3d")
    allv = np.concatenate([drawn_mesh(L).vertices for L in obj.links])
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    size = float(np.max(hi - lo))
    for i, (L, fr) in enumerate(zip(obj.links, face_regions(obj, result))):
        M = drawn_mesh(L)
        T = M.vertices[M.faces]
        n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1), TINY)[:, None]
        shade = 0.55 + 0.45 * np.abs(n @ _LIGHT)                              # (F,)
        rgba = np.empty((M.faces.shape[0], 4))
        rgba[:, :3] = _GREY[None, :] * shade[:, None]
        rgba[:, 3] = 0.35
        buried = (~obj.reachable(i)[L.faces].any(axis=1) if M is L
                  else np.zeros(M.faces.shape[0], dtype=bool))
        rgba[buried, :3] = _BURIED * shade[buried, None]
        rgba[buried, 3] = 0.5
        hit = fr >= 0
        rgba[hit, :3] = REGION_COLORS[fr[hit] % len(REGION_COLORS)] * (0.6 + 0.4 * shade[hit, None])
        rgba[hit, 3] = 1.0
        ax.add_collection3d(Poly3DCollection(T, facecolors=rgba, edgecolors=(0, 0, 0, 0.04), linewidths=0.15))
    if result is not None:  # every region point as a dot: a region of one vertex or sample stays visible
        for c, r in enumerate(result.regions):
            if r.size:
                P = obj.links[r.link].vertices[r.indices]
                ax.scatter(P[:, 0], P[:, 1], P[:, 2], color=REGION_COLORS[c % len(REGION_COLORS)], s=14,
                           edgecolors="k", linewidths=0.3, depthshade=False)
    handles = []
    if grasp is not None:
        s = 0.08 * size if cone_scale is None else float(cone_scale)
        segs, arrows = [], []
        for c, (link, j) in enumerate(grasp.pairs()):
            L = obj.links[link]
            p, n = L.vertices[j], L.normals[j]
            colour = REGION_COLORS[c % len(REGION_COLORS)]
            if obj.friction > 0:  # the pyramid's edge forces, by the backends' own formula (force map: the frame)
                t1, t2 = (t[0] for t in tangent_frames(n[None, :]))
                for e in pyramid_primitives(np.stack([n, t1, t2], axis=1)[None], obj.friction, cone_edges)[0]:
                    segs.append([p - s * e / np.linalg.norm(e), p])
            arrows.append((p - 0.25 * size * n, n))
            ax.scatter(*p, color=colour, edgecolors="k", s=90, depthshade=False, zorder=5)
            handles.append(Patch(facecolor=colour, edgecolor="k", label=contact_label(obj, grasp, c, result)))
        if segs:
            ax.add_collection3d(Line3DCollection(segs, colors=(0.1, 0.1, 0.1, 0.7), linewidths=0.7))
        for tail, n in arrows:  # the normal force pushes into the link
            ax.quiver(*tail, *(0.25 * size * n), color="k", linewidth=1.4, arrow_length_ratio=0.25)
    pad = 0.08 * size
    for setter, a, b in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), lo - pad, hi + pad):
        setter(a, b)
    ax.set_box_aspect(tuple(np.maximum(hi - lo + 2 * pad, PLOT_MIN_BOX * max(size, TINY))))  # equal scale on the axes
    ax.view_init(elev=view[0], azim=view[1])
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.pane.set_alpha(0.0)
    ax.locator_params(nbins=4)
    if handles:
        ax.legend(handles=handles, loc="upper left", fontsize=7, framealpha=0.85)
    title = title_with_quality(title, result)
    if title:
        ax.set_title(title, fontsize=10)
    return fig


def region_mesh_ply(obj: Object3D, result) -> bytes:
    """All links as one PLY mesh (bytes) with per-vertex region colours.

    Vertices are the links' vertices in order (link 0 first); colours as in
    :func:`region_vertex_colors` (a link with surface samples: its surface, in
    grey; ``solve --csv`` lists the regions' samples).
    """
    from .mesh import _trimesh

    trimesh = _trimesh()
    cols = region_vertex_colors(obj, result)
    V, F, C, off = [], [], [], 0
    for L, col, fr in zip(obj.links, cols, face_regions(obj, result)):
        M = drawn_mesh(L)
        if M is not L:  # surface samples: the surface, its vertices grey (the regions are samples, not vertices)
            col = np.tile(_GREY, (M.size, 1))
        V.append(M.vertices)
        F.append(M.faces + off)
        C.append(col)
        off += M.size
    rgba = np.concatenate([np.round(255 * np.concatenate(C)).astype(np.uint8),
                           np.full((off, 1), 255, dtype=np.uint8)], axis=1)
    m = trimesh.Trimesh(np.concatenate(V), np.concatenate(F), vertex_colors=rgba, process=False)
    return m.export(file_type="ply")


def export_region_mesh(obj: Object3D, result, path: str) -> None:
    """Write :func:`region_mesh_ply` to ``path`` (a ``.ply`` file) atomically; opens in any mesh viewer."""
    import os

    from .io import atomic_path

    if os.path.splitext(str(path))[1].lower() != ".ply":
        raise InputError("the exported mesh must be a .ply file", str(path))
    data = region_mesh_ply(obj, result)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
