"""``icr-opt certify``: force closure, quality Q and the nearest facet of one grasp, 2D or 3D (``--backend both``:
hull and conic side by side; ``--batch``: :mod:`icr_opt.cli.batch`)."""

from __future__ import annotations

import sys

from ..analysis import analyze_grasp
from ..choices import BOTH
from ..errors import InputError
from ..grasp import check_reachable
from ..io import analysis_to_dict, dumps, load_grasp, load_object
from .batch import certify_batch
from .common import basis, fmt_vec, given, is_3d, load_cli_object, plural, refuse_cone_edges_2d, warn_far_snaps

__all__ = ["certify_command", "certify_both", "measure_options"]


def measure_options(args) -> dict:
    """``measure``, ``task`` (read from ``--task FILE``) and ``torsion`` for ``analyze_grasp`` from the arguments."""
    measure = getattr(args, "measure", "l1")
    path = getattr(args, "task", None)
    task = None
    if path is not None:
        import json

        try:
            with open(path, encoding="utf-8") as fh:
                data = json.load(fh)
        except (OSError, ValueError) as exc:
            raise InputError(f"cannot read the task wrench set: {exc}", path) from None
        task = data.get("vertices") if isinstance(data, dict) else data
        if not isinstance(task, list) or not task:
            raise InputError("the task wrench set must be a non-empty list of d-vectors", path, "vertices")
    elif measure == "task":
        raise InputError("--measure task needs --task TASK.json (the task wrench set's vertices)", field="--task")
    return {"measure": measure, "task": task, "torsion": getattr(args, "torsion", None)}


def certify_command(args) -> int:
    """``icr-opt certify OBJECT GRASP`` (or ``--batch GRASPS.jsonl``, or ``--backend both``)."""
    if (args.grasp is None) == (args.batch is None):
        args.usage_error("give a GRASP file or --batch GRASPS.jsonl (exactly one)")
    if args.batch is not None:
        for flag, value in (("--measure", args.measure != "l1"), ("--task", args.task is not None),
                            ("--torsion", args.torsion is not None)):
            if value:  # never ignored silently
                raise InputError("is not taken with --batch (give each job a 'measure' field and run icr-opt batch)",
                                 field=flag)
        for flag, value in (("--joint-positions", args.joint_positions), ("--surface-samples", args.surface_samples)):
            if value is not None:  # the jobs load the object by its path: never ignored silently
                raise InputError("is not available with --batch (each job loads the object file as it is)",
                                 field=flag)
        if given(args, "cone_edges"):
            refuse_cone_edges_2d(args, load_object(args.object))
        return certify_batch(args)
    for flag, was_given in (("--out", args.out), ("--certificates", args.certificates),
                            ("--retry-failed", getattr(args, "retry_failed", False))):
        if was_given:  # meaningful only with --batch; never ignored silently
            raise InputError("only has a meaning with --batch GRASPS.jsonl (for one grasp, print the result with "
                             "--json and redirect stdout)", field=flag)
    if args.backend == BOTH:
        if given(args, "cone_edges"):
            refuse_cone_edges_2d(args, load_cli_object(args))
        return certify_both(args)
    obj = load_cli_object(args)
    refuse_cone_edges_2d(args, obj)
    grasp = load_grasp(args.grasp, obj)
    if args.max_snap is not None:
        for c, contact in enumerate(grasp.contacts):
            if contact.point is not None and contact.snap_distance > args.max_snap:
                raise InputError(f"the point lies {contact.snap_distance:.6g} from link {contact.link}'s nearest sample"
                                 f" (index {contact.index}), more than --max-snap {args.max_snap:g}", grasp.source,
                                 f"contacts[{c}].point")
    if not args.allow_unreachable:
        check_reachable(obj, grasp)
    warn_far_snaps(obj, grasp)
    res = analyze_grasp(obj, grasp, backend=args.backend, basis=basis(args), mu=args.mu, cone_edges=args.cone_edges,
                        **measure_options(args))
    failed = []
    if args.require_fc and not res.force_closure:
        failed.append("--require-fc: the grasp is not force closure")
    if args.min_quality is not None and not res.quality >= args.min_quality:
        failed.append(f"--min-quality: Q = {res.quality:.6g} is below {args.min_quality:g}")
    gated = args.require_fc or args.min_quality is not None
    if args.json:
        gates = {"passed": not failed, "failed": failed} if gated else None
        sys.stdout.write(dumps(analysis_to_dict(res, obj, gates)))
        return 1 if failed else 0
    print(f"object: {obj.name} ({plural(obj.n_links, 'link')}, mu = {obj.friction if args.mu is None else args.mu:g}),"
          f" backend: {res.backend}")
    for c, contact in enumerate(res.grasp.contacts):
        extra = f" (snapped {contact.snap_distance:.3g} from {fmt_vec(contact.point)})" if contact.point is not None else ""
        print(f"  contact {c}: link {contact.link}, index {contact.index}{extra}")
    print(f"force closure: {'yes' if res.force_closure else 'no'} (margin {res.fc.margin:.6g}, rank {res.fc.rank}/{res.fc.dim})")
    bounds = "" if res.q.upper <= res.q.lower else f" (proven bounds {res.q.lower:.9g} ≤ Q ≤ {res.q.upper:.9g})"
    if res.measure_result is not None:
        m = res.measure_result
        mb = "" if m.upper <= m.lower else f" (proven bounds {m.lower:.9g} ≤ {res.measure} ≤ {m.upper:.9g})"
        print(f"quality ({res.measure}): {res.quality:.9g}{mb}; Q (l1): {res.q.quality:.9g}{bounds}")
    else:
        print(f"quality Q: {res.quality:.9g}{bounds}")
    if res.q.normal is not None:
        print(f"nearest facet: normal {fmt_vec(res.q.normal)}, offset {res.q.offset:.9g}, "
              f"contacts on it: {', '.join(map(str, res.nearest_facet_contacts)) or 'none'}")
    else:
        print("nearest facet: none (degenerate hull)")
    if gated:
        print("gates: " + ("passed" if not failed else "FAILED: " + "; ".join(failed)))
    return 1 if failed else 0


def certify_both(args) -> int:
    """``icr-opt certify OBJECT GRASP --backend both``: hull and conic side by side; 1 when they disagree."""
    from ..batch import BatchCertification, compare_certifications
    from ..jobs.files import BOTH_BACKENDS
    from ..tolerance import BACKEND_Q_RTOL, DEFAULT

    obj = load_cli_object(args)
    grasp = load_grasp(args.grasp, obj)
    if not args.allow_unreachable:
        check_reachable(obj, grasp)
    res = {name: analyze_grasp(obj, grasp, backend=name, basis=basis(args), mu=args.mu, cone_edges=args.cone_edges,
                               **measure_options(args))
           for name in BOTH_BACKENDS}
    one = {name: BatchCertification.from_analyses([r]) for name, r in res.items()}
    cmp = compare_certifications(one["hull"], one["conic"], inscribed=is_3d(obj))
    comparison = {"fc_agree": bool(cmp.fc_agree[0]), "quality_difference": float(cmp.quality_difference[0]),
                  "quality_agree": bool(cmp.quality_agree[0]), "agree": bool(cmp.agree[0]), "rule": cmp.rule,
                  "measure": res["hull"].measure, "tolerances": {"margin_band": DEFAULT.margin_band, "quality_rtol": BACKEND_Q_RTOL,
                                 "scale": float(one["hull"].scale[0])}}
    if args.json:
        sys.stdout.write(dumps({"hull": res["hull"].to_dict(obj), "conic": res["conic"].to_dict(obj),
                                "comparison": comparison}))
    else:
        print(f"object: {obj.name} ({obj.n_links} link{'' if obj.n_links == 1 else 's'}), backends: hull and conic")
        for name, r in res.items():
            print(f"{name:5s}: force closure {'yes' if r.force_closure else 'no'} (margin {r.fc.margin:.6g}, "
                  f"rank {r.fc.rank}/{r.fc.dim}), Q = {r.quality:.9g}")
        same = res["hull"].force_closure == res["conic"].force_closure
        fc_word = ("same" if same else "different but consistent") if comparison["fc_agree"] else "CONTRADICTORY"
        q_word = "within the rule" if comparison["quality_agree"] else "OUTSIDE the rule"
        print(f"difference: Q_hull - Q_conic = {comparison['quality_difference']:.3g} ({q_word}); FC {fc_word}")
        print(f"rule: {cmp.rule} (wrench scale {comparison['tolerances']['scale']:.6g})")
        print(f"the backends {'agree' if comparison['agree'] else 'DISAGREE'}")
    return 0 if comparison["agree"] else 1
