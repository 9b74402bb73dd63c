"""A 3D view a person can turn: plotly figures of 3D grasps and regions, and self-contained HTML pages.

:func:`figure_3d_plotly` returns a ``plotly.graph_objects.Figure`` (shown
inline by notebooks); :func:`html_page` renders it as one HTML page with
plotly's script embedded, so the file opens offline.  The colours, labels
and title are those of the static figure (:mod:`icr_opt.plotting_mesh`).
Needs plotly (the ``plot`` extra), imported when a figure is made.

What the page shows, per link: its mesh (light grey, translucent; the
faces of a region opaque in that contact's colour); every region point
as a dot in its contact's colour (a region of one vertex or sample is
visible); each contact as a large marker with its inward normal and its
friction pyramid (``cone_edges`` edges, or the normal alone when
frictionless).  The legend names each contact's link, its region's point
count and area; clicking an entry hides it.
"""

from __future__ import annotations

import numpy as np

from .errors import InputError
from .plotting_mesh import (
    PLOT_MIN_BOX,
    REGION_COLORS,
    contact_label,
    drawn_mesh,
    face_regions,
    region_vertex_colors,
    title_with_quality,
)
from .wrench3d import pyramid_primitives, tangent_frames

__all__ = ["figure_3d_plotly", "html_page", "write_html"]

_GREY = "rgb(200,200,200)"


def _plotly():
    try:
        import plotly.graph_objects as go
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise InputError(f"HTML figures need plotly ({exc}); install with: pip install \"icr_opt[plot]\"") from None
    return go


def _rgb(c) -> str:
    r, g, b = (int(round(255 * x)) for x in c[:3])
    return f"rgb({r},{g},{b})"


def figure_3d_plotly(obj, grasp=None, result=None, *, title: str = "", cone_edges: int = 8, cone_scale=None):
    """A plotly figure of a 3D object with a grasp (resolved) or an ICR result (whose grasp is used)."""
    go = _plotly()
    if result is not None and grasp is None:
        grasp = result.grasp
    allv = np.concatenate([drawn_mesh(L).vertices for L in obj.links])
    lo, hi = allv.min(axis=0), allv.max(axis=0)
    size = float(np.max(hi - lo)) or 1.0
    traces = []
    for i, (L, fr) in enumerate(zip(obj.links, face_regions(obj, result))):
        M = drawn_mesh(L)
        V, F = M.vertices, M.faces
        colors = np.array([_GREY] * F.shape[0], dtype=object)
        if M is L:  # vertex links: unreachable vertices' faces darker, as in the static figure
            vc = region_vertex_colors(obj, None)[i]
            colors[:] = [_rgb(c) for c in vc[F].mean(axis=1)]
        hit = fr >= 0
        colors[hit] = [_rgb(REGION_COLORS[c % len(REGION_COLORS)]) for c in fr[hit]]
        traces.append(go.Mesh3d(x=V[:, 0], y=V[:, 1], z=V[:, 2], i=F[:, 0], j=F[:, 1], k=F[:, 2],
                                facecolor=list(colors), opacity=0.55 if not hit.any() else 0.8, flatshading=True,
                                name=f"link {i}", legendgroup=f"link {i}", showlegend=True, hoverinfo="name"))
    if grasp is not None:
        s = 0.08 * size if cone_scale is None else float(cone_scale)
        for c, (link, j) in enumerate(grasp.pairs()):
            colour = _rgb(REGION_COLORS[c % len(REGION_COLORS)])
            group = f"contact {c}"
            label = contact_label(obj, grasp, c, result)
            if result is not None and result.regions[c].size:
                P = obj.links[result.regions[c].link].vertices[result.regions[c].indices]
                traces.append(go.Scatter3d(x=P[:, 0], y=P[:, 1], z=P[:, 2], mode="markers", name=label,
                                           legendgroup=group, marker=dict(size=4, color=colour), showlegend=True))
            L = obj.links[link]
            p, n = L.vertices[j], L.normals[j]
            traces.append(go.Scatter3d(x=[p[0]], y=[p[1]], z=[p[2]], mode="markers", name=group, legendgroup=group,
                                       showlegend=result is None or not result.regions[c].size,
                                       marker=dict(size=8, color=colour, line=dict(color="black", width=2)),
                                       hovertext=label, hoverinfo="text"))
            tail = p - 0.25 * size * n
            segs = [tail, p]
            if obj.friction > 0:  # the pyramid's edges, by the backends' own formula
                t1, t2 = (t[0] for t in tangent_frames(n[None, :]))
                for e in pyramid_primitives(np.stack([n, t1, t2], axis=1)[None], obj.friction, cone_edges)[0]:
                    segs += [None, p - s * e / np.linalg.norm(e), p]
            xyz = np.array([q if q is not None else [np.nan] * 3 for q in segs], dtype=float)
            traces.append(go.Scatter3d(x=xyz[:, 0], y=xyz[:, 1], z=xyz[:, 2], mode="lines", legendgroup=group,
                                       showlegend=False, line=dict(color="black", width=3), hoverinfo="skip"))
    fig = go.Figure(traces)
    pad = 0.08 * size
    span = np.maximum(hi - lo + 2 * pad, PLOT_MIN_BOX * size)
    fig.update_layout(title=title_with_quality(title, result), legend=dict(itemsizing="constant"),
                      scene=dict(aspectmode="manual", aspectratio=dict(zip("xyz", span / span.max())),
                                 xaxis=dict(range=[lo[0] - pad, hi[0] + pad]),
                                 yaxis=dict(range=[lo[1] - pad, hi[1] + pad]),
                                 zaxis=dict(range=[lo[2] - pad, hi[2] + pad])),
                      margin=dict(l=0, r=0, t=40, b=0))
    return fig


def html_page(fig) -> str:
    """The figure as one HTML page, plotly's script embedded (opens offline, no network)."""
    return fig.to_html(include_plotlyjs=True, full_html=True, config={"displaylogo": False})


def write_html(fig, path) -> None:
    """Write :func:`html_page` to ``path`` (not atomic: for a temporary path of :func:`icr_opt.io.atomic_paths`)."""
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(html_page(fig))
