"""``icr-opt solve`` and ``icr-opt verify`` on 3D objects (called by :mod:`icr_opt.cli`)."""

from __future__ import annotations

import sys
import time

from ..errors import InputError
from ..io import atomic_paths, check_output_paths, dumps, load_grasp, read_json, write_text
from .analysis import basis_3d

__all__ = ["solve_3d", "verify_3d"]


def solve_3d(args, obj) -> int:
    """Search an FC grasp (or take ``--grasp``), compute its regions, write ``--out``/``--plot``/``--export-mesh``."""
    from ..grasp import check_reachable
    from .icr import compute_icrs_3d
    from .search import find_fc_grasp_3d

    def say(msg: str) -> None:
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    tl = basis_3d(_basis(args))
    export = getattr(args, "export_mesh", None)
    if export and not str(export).lower().endswith(".ply"):
        raise InputError("the exported mesh must be a .ply file", str(export))
    check_output_paths([p for p in (args.out, args.plot, export) if p])  # before any work
    if args.plot:
        from ..plotting import figure_format

        figure_format(args.plot)
    search = None
    if args.grasp:
        grasp = load_grasp(args.grasp).resolve(obj)
        if not args.allow_unreachable:
            check_reachable(obj, grasp)
    else:
        say(f"searching an FC grasp on {obj.name} (seed {args.seed}, backend {args.backend}) ...")
        last = [time.perf_counter()]

        def progress(it, dist):
            now = time.perf_counter()
            if now - last[0] > 1.0:
                last[0] = now
                say(f"  searching: iteration {it}, centroid distance {dist:.4g}")

        search = find_fc_grasp_3d(obj, args.contacts, seed=args.seed, max_iter=args.max_iter, torque_length=tl,
                                  mu=args.mu, backend=args.backend, cone_edges=args.cone_edges, progress=progress)
        say(f"  FC after {search.iterations} iterations ({search.restarts} restarts) in {1e3 * search.seconds:.1f} ms")
        grasp = search.grasp
    say(f"computing ICRs (rule {args.rule}, backend {args.backend}, fraction {args.fraction:g}) ...")
    result = compute_icrs_3d(obj, grasp, fraction=args.fraction, rule=args.rule, backend=args.backend,
                             torque_length=tl, mu=args.mu, cone_edges=args.cone_edges,
                             allow_unreachable=args.allow_unreachable)
    print(f"object: {obj.name} (3D, {obj.n_links} links, mu = {result.mu:g}, {args.cone_edges} cone edges)")
    print(f"FC grasp: Q0 = {result.quality:.6g}, threshold q = {result.quality_threshold:.6g}")
    for c, r in enumerate(result.regions):
        print(f"  contact {c}: link {r.link}, vertex {r.contact_index}: region of {r.size} vertices")
    print(f"ICR time: {1e3 * result.timings['total']:.2f} ms")
    # every output is rendered first, then all replace their targets together (or none does)
    writers = []
    if args.out:
        data = result.to_dict(obj)
        data["object"] = obj.name
        if search is not None:
            data["search"] = search.to_dict()
        text = dumps(data)
        writers.append((args.out, lambda tmp: write_text(tmp, text)))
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
    if writers:
        with atomic_paths([p for p, _ in writers]) as tmps:
            for (path, write), tmp in zip(writers, tmps):
                try:
                    write(tmp)
                except OSError as exc:
                    raise InputError(f"cannot write: {exc.strerror or exc}", str(path)) from None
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


def verify_3d(args, obj) -> int:
    """Re-test a 3D result file's guarantee."""
    from .icr import icr_result_3d_from_dict, verify_icrs_3d

    result = icr_result_3d_from_dict(read_json(args.result), obj, args.result)
    v = verify_icrs_3d(obj, result, samples=args.samples, seed=args.seed)
    if args.json:
        sys.stdout.write(dumps(v.to_dict()))
    else:
        print(f"re-tested {v.n_grasps} grasps ({v.n_endpoint_grasps} from region boundary vertices, "
              f"{v.n_grasps - v.n_endpoint_grasps} random)")
        print(f"threshold q = {v.threshold:.6g}; worst Q seen = {v.worst_quality:.6g} (at {v.worst_grasp.pairs()})")
        print(f"failures: {v.failures}" + ("  -> guarantee holds on every tested grasp" if v.ok else
                                          "  -> GUARANTEE VIOLATED"))
    return 0 if v.ok else 1
