"""``icr-opt solve``: an FC grasp (searched, or ``--grasp``) and its regions, on a 2D or a 3D object.

One pipeline, :func:`icr_opt.optimize.solve` (as ``icr-opt batch`` and the Python API); the object
decides the report (arc lengths or areas) and the outputs (``--export-mesh`` on 3D objects only).
"""

from __future__ import annotations

import numpy as np

from ..backends import get_backend
from ..errors import InputError, NotForceClosure
from ..grasp import check_reachable
from ..io import check_output_paths, dumps, load_grasp, regions_csv, write_outputs, write_text
from .common import (
    Progress,
    basis,
    is_3d,
    load_cli_object,
    plural,
    refuse_cone_edges_2d,
    use_file_backend,
    warn_far_snaps,
)

__all__ = ["solve_command", "bound_line"]


def bound_line(sol) -> str:
    """One line on the optimized regions against the proven upper bound (figure caption and summary)."""
    what = "total arc" if sol.objective == "total" else "smallest region arc"
    if sol.upper_bound is None:
        return f"{what} {sol.best_value:.4g}; no upper bound (3D object, or the bound was not brought up to date)"
    return (f"{what} {sol.best_value:.4g}, proven upper bound {sol.upper_bound:.4g}:"
            f" best / bound = {sol.bound_ratio:.3f}")


def _check_outputs(args, obj) -> list:
    """The output files as ``(path, kind)``, checked before any work (InputError if one cannot be written)."""
    if is_3d(obj):
        from ..wrench3d import basis_3d

        basis_3d(basis(args))  # refuses the absolute basis before any work
        if args.export_mesh and not str(args.export_mesh).lower().endswith(".ply"):
            raise InputError("the exported mesh must be a .ply file", str(args.export_mesh))
    elif args.export_mesh:
        raise InputError("--export-mesh needs a 3D object")
    outputs = [(p, kind) for p, kind in ((args.out, "result"), (args.csv, "csv"), (args.plot, "figure"),
                                         (args.export_mesh, "mesh")) if p]
    check_output_paths([p for p, _ in outputs])
    return outputs


def solve_command(args) -> int:
    """Search an FC grasp (or take ``--grasp``), compute its regions, write ``--out``/``--csv``/``--plot``/``--export-mesh``."""
    from ..optimize import solve

    progress = Progress(args.quiet)  # the opening lines are held, so an early error is the only line
    check_output_paths([p for p in (args.out, args.csv, args.plot) if p])  # before loading the object
    if args.plot and not _is_html(args.plot):  # refuse an unknown figure format before any work
        from ..plotting import figure_format

        figure_format(args.plot)
    view = _view(args.view) if args.view is not None else None
    obj = load_cli_object(args)
    refuse_cone_edges_2d(args, obj)
    three_d = is_3d(obj)
    outputs = _check_outputs(args, obj)
    if not three_d and (view is not None or (args.plot and _is_html(args.plot))):
        raise InputError("applies to 3D objects only (a 2D figure is drawn flat)",
                         field="--view" if view is not None else "--plot")
    if not three_d:
        get_backend("hull"), get_backend(args.backend)  # import (or refuse) the backends before any work
    grasp = None
    if args.grasp:
        grasp = load_grasp(args.grasp, obj)
        if not args.allow_unreachable:
            check_reachable(obj, grasp)
        if not three_d:
            warn_far_snaps(obj, grasp)
        if args.contacts is not None or args.improve:
            progress.hold("note: --contacts and --improve apply to the grasp search, which --grasp skips")
    else:
        backend = f", backend {args.backend}" if three_d else ""
        progress.hold(f"searching an FC grasp on {obj.name} (seed {args.seed}{backend}) ...")
    fraction = 0.5 if args.fraction is None else args.fraction
    try:
        sol = solve(obj, args.contacts, grasp=grasp, seed=args.seed, fraction=fraction, min_quality=args.min_quality,
                    rule=args.rule, backend=args.backend, basis=basis(args), mu=args.mu, max_iter=args.max_iter,
                    improve=args.improve, optimize=args.optimize, budget=args.budget,
                    allow_unreachable=args.allow_unreachable, progress=progress.say, cone_edges=args.cone_edges,
                    redundant=True, objective=args.objective, gap=args.gap, cover=not args.no_cover)
    except NotForceClosure as exc:
        if grasp is None:
            raise
        raise InputError(str(exc), args.grasp, "contacts") from None  # the given grasp file is the bad input
    (_report_3d if three_d else _report_2d)(args, obj, sol, progress)
    # every output is rendered to a temporary file first; none replaces its target unless all succeeded
    write_outputs([(path, _writer(kind, path, args, obj, sol)) for path, kind in outputs])
    for path, _ in outputs:
        print(f"wrote {path}")
    return 0


def _report_2d(args, obj, sol, progress: Progress) -> None:
    result = sol.icrs
    progress.say(f"computed ICRs (rule {args.rule}, backend {args.backend})")
    print(f"object: {obj.name} ({plural(obj.n_links, 'link')}, mu = {result.mu:g})")
    if sol.optimize:
        sm = sol.summary()
        print(f"optimized ({sol.optimize}, budget {sol.budget:g} s): {plural(sol.evaluations, 'FC grasp')} evaluated,"
              f" {plural(sol.restarts, 'restart')}, {sol.seconds:.2f} s")
        print(f"  Q0: {sm['quality_before']:.6g} (first FC grasp) -> {sm['quality_after']:.6g} (optimized)")
        print(f"  region sizes: {sm['sizes_before']} -> {sm['sizes_after']};"
              f" smallest arc {sm['smallest_arc_before']:.4g} -> {sm['smallest_arc_after']:.4g},"
              f" total arc {sm['total_arc_before']:.4g} -> {sm['total_arc_after']:.4g}")
        print(f"  {bound_line(sol)}")
        if sol.certified_by != "zones":
            print(f"  regions proven by {sol.certified_by}: zone-rule boxes of several grasps, and"
                  f" {plural(sol.enumerated, 'grasp')} certified one by one")
        asked = f"{sol.first.fraction:g} * " if sol.first.min_quality is None else "--min-quality, "
        rule = f"q = {asked}the first FC grasp's Q0 {sol.first.quality:.6g}, kept while optimizing"
    else:
        rule = f"q = {result.fraction:g} * Q0" if result.min_quality is None else "--min-quality"
    print(f"FC grasp: Q0 = {result.quality:.6g}, threshold q = {result.quality_threshold:.6g} ({rule})")
    for c, r in enumerate(result.regions):
        print(f"  contact {c}: link {r.link}, index {r.contact_index}: region of {plural(r.size, 'point')}"
              + (f" ({r.start}..{r.stop}), arc length {r.arc_length:.4g}" if r.size else "")
              + (", redundant" if r.redundant else ""))
    print(f"ICR time: {1e3 * result.timings['total']:.2f} ms")


def _report_3d(args, obj, sol, progress: Progress) -> None:
    result = sol.icrs
    progress.flush()
    if sol.search is not None and args.improve:
        progress.say(f"  {sol.search.improve_rounds} improvement rounds: Q {sol.search.quality_at_fc:.6g} ->"
                     f" {sol.search.quality:.6g}")
    cone = ("frictionless: one normal force per contact" if result.mu == 0
            else plural(args.cone_edges, "cone edge"))
    print(f"object: {obj.name} (3D, {plural(obj.n_links, 'link')}, mu = {result.mu:g}, {cone})")
    if sol.optimize:
        first, best = sol.first.areas(obj), result.areas(obj)
        print(f"optimized ({sol.optimize}, budget {sol.budget:g} s): {sol.evaluations} FC grasps evaluated,"
              f" {sol.restarts} restarts, {sol.seconds:.2f} s")
        print(f"  Q0: {sol.first.quality:.6g} (first FC grasp) -> {result.quality:.6g} (optimized)")
        print(f"  region sizes: {sol.first.sizes} -> {result.sizes} vertices; smallest area {min(first):.4g} ->"
              f" {min(best):.4g}, total area {sum(first):.4g} -> {sum(best):.4g}")
        how = "the first FC grasp's q, kept while optimizing"
    else:
        how = f"q = {result.fraction:g} * Q0" if result.min_quality is None else "--min-quality"
    print(f"FC grasp: Q0 = {result.quality:.6g}, threshold q = {result.quality_threshold:.6g} ({how})")
    for c, (r, area) in enumerate(zip(result.regions, result.areas(obj))):
        sampled = hasattr(obj.links[r.link], "sample_faces")  # surface samples, not mesh vertices
        word, words = ("sample", "samples") if sampled else ("vertex", "vertices")
        print(f"  contact {c}: link {r.link}, {word} {r.contact_index}: region of {plural(r.size, word, words)},"
              f" area {area:.4g}" + (", redundant" if r.redundant else ""))
    print(f"ICR time: {1e3 * result.timings['total']:.2f} ms")


def _is_html(path) -> bool:
    return str(path).lower().endswith((".html", ".htm"))


def _view(text: str) -> tuple:
    """``--view ELEV,AZIM`` in degrees."""
    try:
        elev, azim = (float(x) for x in text.split(","))
    except ValueError:
        elev = azim = float("nan")
    if not (np.isfinite(elev) and np.isfinite(azim)):
        raise InputError(f"expected two numbers ELEV,AZIM in degrees, got {text!r}", field="--view")
    return elev, azim


def _writer(kind: str, path, args, obj, sol):
    """``write(tmp)`` rendering the output ``kind`` (rendered now, written by :func:`write_outputs`)."""
    if kind in ("result", "csv"):
        text = dumps(sol.to_dict(obj)) if kind == "result" else regions_csv(sol.icrs, obj)
        return lambda tmp: write_text(tmp, text)
    if kind == "mesh":
        from ..plotting_mesh import region_mesh_ply

        ply = region_mesh_ply(obj, sol.icrs)
        return lambda tmp: _write_bytes(tmp, ply)
    if _is_html(path):  # a view you can turn, plotly's script embedded
        from ..plotting_html import figure_3d_plotly, write_html

        page = figure_3d_plotly(obj, result=sol.icrs, title=obj.name, cone_edges=args.cone_edges)
        return lambda tmp: write_html(page, tmp)
    from ..plotting import figure_format, figure_solution, write_figure

    use_file_backend()
    if is_3d(obj):
        from ..plotting_mesh import figure_3d

        view = {} if args.view is None else {"view": _view(args.view)}
        fig = figure_3d(obj, result=sol.icrs, title=obj.name, cone_edges=args.cone_edges, **view)
    else:
        title = obj.name if sol.upper_bound is None else f"{obj.name}\n{bound_line(sol)}"
        fig = figure_solution(obj, sol.initial_grasp, sol.icrs, title=title)
    fmt = figure_format(path)
    return lambda tmp: write_figure(fig, tmp, fmt)


def _write_bytes(path, data: bytes) -> None:
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()
