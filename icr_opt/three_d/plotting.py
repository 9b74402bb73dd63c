"""Figures of 3D grasps (matplotlib 3D) and meshes with region colours (PLY).

Library code only builds figures and writes files it is asked for; it never
selects a matplotlib backend (the CLI does).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from .model import Object3D
from .wrench import tangent_frames

__all__ = ["REGION_COLORS", "export_region_mesh", "figure_3d", "region_vertex_colors"]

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


def figure_3d(obj: Object3D, grasp=None, result=None, title: str = "", cone_edges: int = 8, cone_scale=None):
    """A matplotlib figure: the meshes (faces coloured by their vertices' regions), contacts and friction cones.

    ``grasp`` (resolved) or ``result`` (an ICR result, whose grasp is used)
    selects the contacts; each gets its inscribed pyramid of ``cone_edges``
    edges drawn as lines of length ``cone_scale`` (default 15 % of the
    object's size).
    """
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    if result is not None and grasp is None:
        grasp = result.grasp
    fig = plt.figure(figsize=(6.4, 5.6))
    ax = fig.add_subplot(111, projection="3d")
    cols = region_vertex_colors(obj, result)
    allv = np.concatenate([L.vertices for L in obj.links])
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    size = float(np.max(hi - lo))
    for L, C in zip(obj.links, cols):
        fc = C[L.faces].mean(axis=1)
        ax.add_collection3d(Poly3DCollection(L.vertices[L.faces], facecolors=fc, edgecolors=(0, 0, 0, 0.08),
                                             linewidths=0.2, alpha=0.9))
    if grasp is not None:
        s = 0.15 * size if cone_scale is None else float(cone_scale)
        segs = []
        for c, (link, j) in enumerate(grasp.pairs()):
            L = obj.links[link]
            p, n = L.vertices[j], L.normals[j]
            t1, t2 = (t[0] for t in tangent_frames(n[None, :]))
            ang = 2 * np.pi * np.arange(cone_edges) / cone_edges
            for a in ang:
                e = n + obj.friction * (np.cos(a) * t1 + np.sin(a) * t2)
                segs.append([p - s * e / np.linalg.norm(e), p])
            ax.scatter(*p, color=REGION_COLORS[c % len(REGION_COLORS)], edgecolors="k", s=30, depthshade=False)
        ax.add_collection3d(Line3DCollection(segs, colors="k", linewidths=0.6))
    mid = (lo + hi) / 2
    for setter, m in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid):
        setter(m - 0.6 * size, m + 0.6 * size)
    ax.set_box_aspect((1, 1, 1))
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    if title:
        ax.set_title(title)
    return fig


def region_mesh_ply(obj: Object3D, result) -> bytes:
    """All links as one PLY mesh (bytes) with per-vertex region colours.

    Vertices are the links' vertices in order (link 0 first); colours as in
    :func:`region_vertex_colors`.
    """
    from .mesh import _trimesh

    trimesh = _trimesh()
    cols = region_vertex_colors(obj, result)
    V, F, C, off = [], [], [], 0
    for L, col in zip(obj.links, cols):
        V.append(L.vertices)
        F.append(L.faces + off)
        C.append(col)
        off += L.size
    rgba = np.concatenate([np.round(255 * np.concatenate(C)).astype(np.uint8),
                           np.full((off, 1), 255, dtype=np.uint8)], axis=1)
    m = trimesh.Trimesh(np.concatenate(V), np.concatenate(F), vertex_colors=rgba, process=False)
    return m.export(file_type="ply")


def export_region_mesh(obj: Object3D, result, path: str) -> None:
    """Write :func:`region_mesh_ply` to ``path`` (a ``.ply`` file) atomically; opens in any mesh viewer."""
    import os

    from ..io import atomic_path

    if os.path.splitext(str(path))[1].lower() != ".ply":
        raise InputError("the exported mesh must be a .ply file", str(path))
    data = region_mesh_ply(obj, result)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
