"""Figures with matplotlib: objects, grasps with friction cones, ICRs.

Functions draw on a given ``Axes`` and return it; :func:`figure_solution`
builds the paper-style two-panel figure (a: initial grasp, b: FC grasp and
its regions).  matplotlib is imported lazily so the rest of the package does
not need it.  Importing or calling this module changes no process-wide state:
which matplotlib backend draws is left to the caller (the CLI selects the
file-only ``Agg`` backend).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import InputError
from .grasp import Grasp
from .io import atomic_path
from .model import ArticulatedObject

__all__ = ["draw_object", "draw_joints", "draw_grasp", "draw_regions", "figure_solution", "save_figure", "region_path",
           "supported_formats", "figure_format", "write_figure", "figure_interactive"]

#: Smallest object width used for a 2D figure's aspect ratio (a zero-width object still gets a figure).  A figure's
#: floor, no effect on answers.
PLOT_MIN_WIDTH = 1e-12

_COLORS = ["tab:red", "tab:blue", "tab:green", "tab:orange", "tab:purple", "tab:brown", "tab:pink", "tab:olive",
           "tab:cyan", "tab:gray"]


def _plt():
    """pyplot, imported on first use.  The matplotlib backend is the caller's choice (the CLI picks Agg)."""
    import matplotlib.pyplot as plt

    return plt


def _extent(obj: ArticulatedObject) -> float:
    pts = np.concatenate([l.points for l in obj.links] + [obj.anchors])
    return float(np.max(np.ptp(pts, axis=0))) or 1.0


def draw_joints(ax, obj: ArticulatedObject):
    """Joint markers by type: revolute joints as open circles, prismatic joints as a double arrow along
    the axis, loop joints as open diamonds, and the origin (the root's rotation reference) as a cross."""
    rev = [i for i, t in enumerate(obj.joint_types) if t == "revolute"]
    if rev:
        A = obj.anchors[rev]
        ax.plot(A[:, 0], A[:, 1], "o", ms=6, mfc="white", mec="black", zorder=6, label="revolute joints")
    L = 0.06 * _extent(obj)
    for n, i in enumerate(i for i, t in enumerate(obj.joint_types) if t == "prismatic"):
        a, u = obj.anchors[i], obj.axes[i]
        ax.annotate("", xy=a + L * u, xytext=a - L * u, zorder=6,
                    arrowprops={"arrowstyle": "<|-|>", "color": "black", "lw": 1.2, "shrinkA": 0, "shrinkB": 0})
        ax.plot([], [], marker=r"$\leftrightarrow$", ls="", color="black", ms=9,
                label="prismatic joints" if n == 0 else None)
    if obj.loops:
        C = np.array([lp.at for lp in obj.loops])
        ax.plot(C[:, 0], C[:, 1], "D", ms=6, mfc="white", mec="tab:red", mew=1.5, zorder=6, label="loop joints")
    ax.plot(obj.origin[0], obj.origin[1], "+", ms=7, color="black", zorder=6, label="origin")
    return ax


def draw_object(ax, obj: ArticulatedObject, alpha: float = 0.35, labels: bool = True):
    """Links filled (light grey tones), outlines, link numbers and joint markers (:func:`draw_joints`).

    Boundary a finger can reach is drawn solid; boundary buried inside
    another link (docs/concepts.md §8) dashed light grey.

    Returns
    -------
    matplotlib Axes
        ``ax``.
    """
    from matplotlib.collections import LineCollection

    buried_label = True
    for i, link in enumerate(obj.links):
        shade = 0.55 + 0.3 * (i % 2)
        ax.fill(link.points[:, 0], link.points[:, 1], color=(shade, shade, shade), alpha=alpha, zorder=1)
        segs = np.stack([link.points, np.roll(link.points, -1, axis=0)], axis=1)  # (m, 2, 2): sample j to j + 1
        reach = obj.reachable(i)
        open_seg = reach & np.roll(reach, -1)
        ax.add_collection(LineCollection(segs[open_seg], colors="0.3", linewidths=0.8, zorder=2))
        if not open_seg.all():
            ax.add_collection(LineCollection(segs[~open_seg], colors="0.6", linewidths=0.8, linestyles=(0, (3, 2)),
                                             zorder=2, label="unreachable boundary" if buried_label else None))
            buried_label = False
        if labels:
            c = link.points.mean(axis=0)
            if np.linalg.norm(c - obj.origin) < 0.03 * _extent(obj):  # keep the label off the origin marker
                c = c + np.array([0.0, 0.04 * _extent(obj)])
            ax.text(c[0], c[1], f"L{i}", ha="center", va="center", fontsize=8, color="0.2", zorder=5)
    draw_joints(ax, obj)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    return ax


def draw_grasp(ax, obj: ArticulatedObject, grasp: Grasp, mu: float | None = None, cone_length: float | None = None,
               color: str = "black"):
    """Contacts as dots with their friction cones (edges ``n ± μ t``, drawn into the link).

    Returns
    -------
    matplotlib Axes
        ``ax``.
    """
    mu = obj.friction if mu is None else mu
    L = 0.08 * _extent(obj) if cone_length is None else cone_length
    for c, (link, index) in enumerate(grasp.pairs()):
        p = obj.links[link].points[index]
        n = obj.links[link].normals[index]
        t = np.array([-n[1], n[0]])
        fl, fr = n + mu * t, n - mu * t
        tri = np.array([p, p + L * fl / np.linalg.norm(fl), p + L * fr / np.linalg.norm(fr)])
        ax.fill(tri[:, 0], tri[:, 1], color=color, alpha=0.18, zorder=7)
        ax.plot(tri[[1, 0, 2], 0], tri[[1, 0, 2], 1], color=color, lw=0.9, zorder=8)
        ax.plot(p[0], p[1], "o", color=color, ms=4, zorder=9, label="contacts" if c == 0 else None)
    return ax


def region_path(obj: ArticulatedObject, region) -> np.ndarray:
    """Boundary points of a region in contour order, shape (r, 2) (closed if the whole contour)."""
    pts = obj.links[region.link].points
    m = pts.shape[0]
    if region.size == 0:
        return np.zeros((0, 2))
    if region.size == m:
        return np.vstack([pts, pts[:1]])
    order = (region.start + np.arange(region.size)) % m
    return pts[order]


def draw_regions(ax, obj: ArticulatedObject, result, lw: float = 5.0, ticks: bool = True):
    """Each region as a thick coloured arc along its contour, with a legend entry.

    With ``ticks`` each region's two end samples also get a short tick across
    the contour (along the normal, on both sides), so that a region of a few
    samples stays visible beside the contact's dot and cone.

    Returns
    -------
    matplotlib Axes
        ``ax``.
    """
    tick = 0.025 * _extent(obj)
    for c, region in enumerate(result.regions):
        color = _COLORS[c % len(_COLORS)]
        path = region_path(obj, region)
        label = f"ICR {c} (link {region.link}): {region.size} pts"
        if ticks and 0 < region.size < region.link_size:
            L = obj.links[region.link]
            for j in region.ends:
                p, n = L.points[j], L.normals[j]
                seg = np.array([p - tick * n, p + tick * n])
                ax.plot(seg[:, 0], seg[:, 1], "-", color=color, lw=1.5, zorder=4)
        if path.shape[0] == 1:
            ax.plot(path[:, 0], path[:, 1], "s", color=color, ms=lw + 2, zorder=4, label=label)
        elif path.shape[0]:
            ax.plot(path[:, 0], path[:, 1], "-", color=color, lw=lw, solid_capstyle="round", zorder=4, label=label)
        else:
            ax.plot([], [], "-", color=color, lw=lw, label=label + " (empty)")
    return ax


def figure_solution(obj: ArticulatedObject, initial_grasp: Grasp | None, result, title: str | None = None):
    """Two panels like the paper's: (a) the initial grasp, (b) the FC grasp and its ICRs.

    With ``initial_grasp=None`` only panel (b) is drawn.
    """
    plt = _plt()
    panels = 2 if initial_grasp is not None else 1
    pts = np.concatenate([l.points for l in obj.links])
    w, h = np.ptp(pts, axis=0)
    panel_h = float(np.clip(5.5 * h / max(w, PLOT_MIN_WIDTH), 2.0, 6.0)) + 1.0
    fig, axes = plt.subplots(1, panels, figsize=(5.5 * panels + 1.8, panel_h), squeeze=False,
                             layout="constrained")
    axes = axes[0]
    if initial_grasp is not None:
        ax = axes[0]
        draw_object(ax, obj)
        draw_grasp(ax, obj, initial_grasp, result.mu, color="0.25")
        ax.set_title("(a) initial grasp")
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)  # beside the object, never on it
    ax = axes[-1]
    draw_object(ax, obj)
    draw_regions(ax, obj, result)
    draw_grasp(ax, obj, result.grasp, result.mu)
    ax.set_title(f"({'b' if panels == 2 else 'a'}) FC grasp, Q = {result.quality:.4g}; ICRs with Q ≥ {result.quality_threshold:.4g}"
                 f"\nrule {result.rule}, backend {result.backend}", fontsize=9)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=7)
    if title:
        fig.suptitle(title)
    return fig


def supported_formats() -> set:
    """File suffixes matplotlib can write (png, pdf, svg, …)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    return set(FigureCanvasAgg(Figure()).get_supported_filetypes())


def figure_format(path) -> str:
    """The format ``path``'s suffix asks for (png when none); InputError if matplotlib cannot write it."""
    name = Path(path).name
    fmt = name.rsplit(".", 1)[-1].lower() if "." in name else "png"
    if fmt not in supported_formats():
        raise InputError(f"unknown figure format {fmt!r} (use one of: {', '.join(sorted(supported_formats()))})", str(path))
    return fmt


def save_figure(fig, path, dpi: int = 120, fmt: str | None = None) -> None:
    """Save ``fig`` atomically (format ``fmt``, else from the file suffix; png when there is none)."""
    fmt = figure_format(path) if fmt is None else fmt
    with atomic_path(path) as tmp:
        write_figure(fig, tmp, fmt, dpi)


def write_figure(fig, path, fmt: str, dpi: int = 120) -> None:
    """Write ``fig`` to ``path`` in format ``fmt`` (not atomic: for a temporary path of :func:`icr_opt.io.atomic_paths`)."""
    fig.savefig(path, dpi=dpi, format=fmt, bbox_inches="tight")


def figure_interactive(obj, grasp=None, result=None, *, title: str = "", cone_edges: int = 8):
    """A 3D object's grasp or ICR result as a plotly figure you can turn (a notebook shows it inline).

    See :func:`icr_opt.plotting_html.figure_3d_plotly`; ``icr_opt.plotting_html.html_page(fig)`` is the
    self-contained page ``icr-opt solve --plot result.html`` writes.
    """
    from .plotting_html import figure_3d_plotly

    return figure_3d_plotly(obj, grasp, result, title=title, cone_edges=cone_edges)
