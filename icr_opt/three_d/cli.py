"""``icr-opt solve`` on 3D objects (called by :mod:`icr_opt.cli`; ``verify`` reads 3D results through :mod:`icr_opt.io`)."""

from __future__ import annotations

from ..errors import InputError, NotForceClosure
from ..io import check_output_paths, dumps, load_grasp, regions_csv, write_outputs, write_text
from .analysis import basis_3d

__all__ = ["solve_3d"]


def solve_3d(args, obj) -> int:
    """Search an FC grasp (or take ``--grasp``), compute its regions, write ``--out``/``--csv``/``--plot``/``--export-mesh``.

    The same pipeline as 2D (:func:`icr_opt.optimize.solve`): ``--improve``,
    ``--optimize regions``, ``--budget`` and ``--min-quality`` work alike.
    """
    from ..cli import _Progress
    from ..grasp import check_reachable
    from ..optimize import solve

    progress = _Progress(args.quiet)  # as in 2D: the opening lines are held, so an early error is the only line
    say = progress.say

    basis_3d(_basis(args))  # refuses the absolute basis before any work
    export = getattr(args, "export_mesh", None)
    if export and not str(export).lower().endswith(".ply"):
        raise InputError("the exported mesh must be a .ply file", str(export))
    csv_path = getattr(args, "csv", None)
    check_output_paths([p for p in (args.out, csv_path, args.plot, export) if p])  # before any work
    if args.plot:
        from ..plotting import figure_format

        figure_format(args.plot)
    grasp = None
    if args.grasp:
        grasp = load_grasp(args.grasp).resolve(obj)
        if not args.allow_unreachable:
            check_reachable(obj, grasp)
        if args.contacts is not None or args.improve:
            progress.hold("note: --contacts and --improve apply to the grasp search, which --grasp skips")
    else:
        progress.hold(f"searching an FC grasp on {obj.name} (seed {args.seed}, backend {args.backend}) ...")
    try:
        sol = solve(obj, args.contacts, grasp=grasp, seed=args.seed, fraction=args.fraction,
                    min_quality=getattr(args, "min_quality", None), rule=args.rule, backend=args.backend,
                    basis=_basis(args), mu=args.mu, max_iter=args.max_iter, improve=args.improve or 0,
                    optimize=getattr(args, "optimize", None), budget=getattr(args, "budget", 2.0) or 2.0,
                    allow_unreachable=args.allow_unreachable, progress=say, cone_edges=args.cone_edges,
                    redundant=True)
    except NotForceClosure as exc:
        if grasp is None:
            raise
        raise InputError(str(exc), args.grasp, "contacts") from None  # the given grasp file is the bad input
    progress.flush()
    result = sol.icrs
    if sol.search is not None and args.improve:
        say(f"  {sol.search.improve_rounds} improvement rounds: Q {sol.search.quality_at_fc:.6g} ->"
            f" {sol.search.quality:.6g}")
    from ..cli import _plural

    cone = ("frictionless: one normal force per contact" if result.mu == 0
            else _plural(args.cone_edges, "cone edge"))
    print(f"object: {obj.name} (3D, {_plural(obj.n_links, 'link')}, mu = {result.mu:g}, {cone})")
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
        print(f"  contact {c}: link {r.link}, vertex {r.contact_index}: region of {r.size} vertices, area {area:.4g}"
              + (", redundant" if r.redundant else ""))
    print(f"ICR time: {1e3 * result.timings['total']:.2f} ms")
    # every output is rendered first, then all replace their targets together (or none does)
    writers = []
    if args.out:
        text = dumps(sol.to_dict(obj))
        writers.append((args.out, lambda tmp: write_text(tmp, text)))
    if csv_path:
        text_csv = regions_csv(result, obj)
        writers.append((csv_path, lambda tmp: write_text(tmp, text_csv)))
    if args.plot:
        from ..plotting import figure_format, write_figure
        from .plotting import figure_3d

        fig = figure_3d(obj, result=result, title=obj.name, cone_edges=args.cone_edges)
        fmt = figure_format(args.plot)
        writers.append((args.plot, lambda tmp: write_figure(fig, tmp, fmt)))
    if export:
        from .plotting import region_mesh_ply

        ply = region_mesh_ply(obj, result)
        writers.append((export, lambda tmp: _write_bytes(tmp, ply)))
    write_outputs(writers)
    for path, _ in writers:
        print(f"wrote {path}")
    return 0


def _write_bytes(path, data: bytes) -> None:
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()


def _basis(args):
    from ..wrench import WrenchBasis

    return WrenchBasis(args.basis, args.torque_length)
