"""Command line: ``icr-opt certify | solve | verify | batch | examples``.

Errors of the project (bad files, non-FC grasps, failed searches) print one
line on stderr and exit with status 2; so do usage errors.  A numerical
failure (``SolverError``, ``HullError``: no proven answer) exits with 1 (the check was not passed).  Progress lines
on stderr are held back until their stage succeeds, so an error is the only
line (a search running longer than a second reports as it goes).

Every output path is checked before any work (directory exists and is
writable, not a directory, no two outputs to one file, a figure format
matplotlib can write).  Outputs are written atomically and together: each is
rendered to a temporary file beside its target, and none replaces its target
unless all were written, so a failed or interrupted run leaves no file.
"""

from __future__ import annotations

import argparse
import sys

from . import __version__
from .analysis import analyze_grasp
from .backends import backend_names, get_backend
from .cli_batch import add_batch_parser, add_certify_batch_arguments, certify_batch, certify_both, run_batch_command
from .errors import IcrError, InputError, NotForceClosure, SolverError
from .grasp import check_reachable
from .icr import MAX_VERIFY_SAMPLES, RULES
from .io import (
    analysis_to_dict,
    builtin_example_text,
    check_output_paths,
    dumps,
    load_grasp,
    load_object,
    read_json,
    regions_csv,
    solution_to_dict,
    write_outputs,
    write_text,
)
from .polytope import HullError
from .three_d.wrench import MAX_CONE_EDGES
from .tolerance import SNAP_WARN_FRACTION
from .wrench import WrenchBasis

__all__ = ["main"]


def _contacts(text: str) -> list:
    try:
        values = [int(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers like 2,1,2, got {text!r}") from None
    if any(v < 0 for v in values):
        raise argparse.ArgumentTypeError("contact counts must be ≥ 0")
    return values


def _checked(convert, ok, expected: str):
    """An argparse type: ``convert(text)`` that must satisfy ``ok``; errors say ``expected``."""
    def parse(text: str):
        try:
            v = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
        if not ok(v):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text}")
        return v
    return parse


_fraction = _checked(float, lambda v: 0 < v <= 1, "a number in (0, 1]")
_count = _checked(int, lambda v: v >= 0, "a non-negative integer")
_positive_int = _checked(int, lambda v: v >= 1, "a positive integer")
_samples = _checked(int, lambda v: 0 <= v <= MAX_VERIFY_SAMPLES, f"an integer in 0..{MAX_VERIFY_SAMPLES}")
_positive = _checked(float, lambda v: 0 < v < float("inf"), "a finite number > 0")
_nonnegative = _checked(float, lambda v: 0 <= v < float("inf"), "a finite number ≥ 0")


def _plural(n: int, word: str, plural: str | None = None) -> str:
    """``"1 point"``, ``"3 points"``."""
    return f"{n} {word if n == 1 else (plural or word + 's')}"


class _Given(argparse.Action):
    """Store the value and remember that the flag was given (``args.given`` holds its dest)."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        given = set(getattr(namespace, "given", None) or ())
        namespace.given = given | {self.dest}


def _given(args, dest: str) -> bool:
    return dest in (getattr(args, "given", None) or ())



class _Parser(argparse.ArgumentParser):
    """Usage errors as one line on stderr, exit status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


_EXIT_CODES = """exit status:
  0  done; every requested check passed
  1  a check or gate failed (certify --require-fc / --min-quality, verify: a grasp below q,
     batch: some job failed), or could not be decided: a numerical failure (the conic
     solver or hull returned no proven answer; one line 'could not decide: ...'; the input
     is not blamed: try --backend hull)
  2  bad input: one line on stderr naming the file, the field and why (also usage errors)"""

_HELP = dict(epilog=_EXIT_CODES, formatter_class=argparse.RawDescriptionHelpFormatter)


def _add_reach(p: argparse.ArgumentParser) -> None:
    p.add_argument("--allow-unreachable", action="store_true",
                   help="accept contacts on boundary samples buried inside another link (refused by default)")


def _add_common(p: argparse.ArgumentParser, both: bool = False) -> None:
    p.add_argument("--backend", choices=list(backend_names()) + (["both"] if both else []), default="hull",
                   help="hull (Qhull, default) or conic (LP/SOCP, Clarabel): decides facets, force closure and Q"
                        " (in solve also the grasp search and the regions)"
                        + ("; both: run hull and conic and exit 1 when they disagree" if both else ""))
    p.add_argument("--basis", choices=["auto", "absolute", "relative"], default="auto",
                   help="wrench basis: absolute link angles (the paper's) or relative joint coordinates; auto"
                        " (default): absolute where defined (revolute joints, no loops), else relative")
    p.add_argument("--torque-length", type=_positive, default=1.0, metavar="L", help="divide torques by L (default 1)")
    p.add_argument("--mu", type=_nonnegative, default=None,
                   help="friction coefficient, 0 for frictionless contacts (default: the object file's)")
    p.add_argument("--cone-edges", type=_checked(int, lambda v: 3 <= v <= MAX_CONE_EDGES,
                                                          f"an integer in 3..{MAX_CONE_EDGES}"), default=8,
                   metavar="M", action=_Given,
                   help="3D objects only: edges of the friction pyramid of the hull backend (default 8);"
                        " certify and solve refuse it for a 2D object, batch applies it to the 3D jobs")


def _parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="icr-opt", description="Force-closure grasps and independent contact regions on articulated"
                                             " objects: 2D contours and 3D meshes.", **_HELP)
    ap.add_argument("--version", action="version", version=f"icr-opt {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("certify", help="force closure, quality Q and the nearest facet of a given grasp",
                       description="Certify a grasp: force closure, quality Q and the nearest facet. With the gate"
                                   " options it is a CI check. A 'point' contact is snapped to its link's nearest"
                                   " sample; a snap that is large for the object draws a warning on stderr.",
                       **_HELP)
    p.add_argument("object", help="object JSON file or built-in example name")
    p.add_argument("grasp", nargs="?", help="grasp JSON file (or --batch GRASPS.jsonl)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--require-fc", action="store_true", help="gate: exit 1 when the grasp is not force closure")
    p.add_argument("--min-quality", type=_positive, default=None, metavar="X", help="gate: exit 1 when Q < X")
    p.add_argument("--max-snap", type=_nonnegative, default=None, metavar="D",
                   help="refuse (exit 2) a contact given by 'point' that lies farther than D from its link's"
                        " nearest sample")
    _add_reach(p)
    add_certify_batch_arguments(p)
    _add_common(p, both=True)
    p.set_defaults(usage_error=p.error)

    p = sub.add_parser("solve", help="find an FC grasp (Algorithm 1) and its ICRs (Algorithm 2)",
                       description="Find an FC grasp (Algorithm 1) and its independent contact regions (Algorithm 2);"
                                   " with --optimize regions, the FC grasp with the largest regions found within"
                                   " --budget seconds.", **_HELP)
    p.add_argument("object", help="object JSON file or built-in example name")
    p.add_argument("--grasp", help="start from this FC grasp instead of searching")
    p.add_argument("--contacts", type=_contacts, help="contacts per link, e.g. 2,1,2 (default: the object file's, else 2 on the root and on leaf links, 1 on the others, one more each when frictionless)")
    p.add_argument("--seed", type=_count, default=0, help="seed of the grasp search (default 0)")
    p.add_argument("--max-iter", type=_positive_int, default=2000, help="cap on search iterations (default 2000)")
    p.add_argument("--improve", type=_count, default=0, metavar="N",
                   help="after FC, up to N rounds raising Q (default 0)")
    threshold = p.add_mutually_exclusive_group()
    threshold.add_argument("--fraction", type=_fraction, default=None,
                           help="q = fraction * Q0 (default 0.5; the paper uses 1)")
    threshold.add_argument("--min-quality", type=_positive, default=None, metavar="Q",
                           help="absolute threshold q (0 < q <= Q0) instead of --fraction")
    p.add_argument("--rule", choices=RULES, default="primitive", help="qualification rule")
    p.add_argument("--optimize", choices=["regions"], default=None,
                   help="regions: explore FC grasps and return the one whose smallest region is longest (ties:"
                        " largest total); default: the paper's first FC grasp")
    p.add_argument("--budget", type=_positive, default=2.0, metavar="SECONDS",
                   help="time for --optimize after the first FC grasp (default 2)")
    p.add_argument("--out", metavar="RESULT.json", help="write the result as JSON")
    p.add_argument("--csv", metavar="REGIONS.csv", help="write one row per region sample: contact, link, index, x, y,"
                                                        " nx, ny")
    p.add_argument("--plot", metavar="FIG.png", help="write the two-panel figure")
    p.add_argument("--export-mesh", metavar="OUT.ply", help="3D objects: write the mesh with region colours (PLY)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    _add_reach(p)
    _add_common(p)

    p = sub.add_parser("verify", help="re-test the ICR guarantee of a result file on sampled grasps",
                       description="Re-test the guarantee of a result of solve --out: every grasp with one point"
                                   " from each region is FC with Q >= q. Tests random grasps drawn from the regions"
                                   " and the combinations of region end points. The basis, friction and rule come"
                                   " from the result file; Q0 and q are recomputed and an edited result is refused."
                                   " A result with an empty region (rule paper: the contact itself does not"
                                   " qualify) has no grasp to test: verify reports which regions are empty and"
                                   " exits 0, the guarantee being vacuous.", **_HELP)
    p.add_argument("object", help="object JSON file or built-in example name")
    p.add_argument("result", help="RESULT.json written by solve --out")
    p.add_argument("--samples", type=_samples, default=200,
                   help=f"random grasps drawn from the regions (default 200, at most {MAX_VERIFY_SAMPLES})")
    p.add_argument("--seed", type=_count, default=0, help="seed of the random grasps (default 0)")
    p.add_argument("--backend", choices=backend_names(), default="hull",
                   help="backend that recomputes Q0 and the Q of every tested grasp (default hull)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the text report")

    add_batch_parser(sub, _add_common, _add_reach)
    p = sub.choices["batch"]
    if not p.epilog:  # the batch parser is built in cli_batch; every subcommand lists the exit codes
        p.epilog, p.formatter_class = _EXIT_CODES, argparse.RawDescriptionHelpFormatter

    p = sub.add_parser("examples", help="list the built-in example objects, or print one's JSON",
                       description="List the built-in example objects (2D and 3D) with a line each, or print the"
                                   " object JSON of one of them (save it and edit it to make your own).", **_HELP)
    p.add_argument("name", nargs="?", help="print this example's object JSON")
    return ap


def _use_file_backend() -> None:
    """The CLI only writes figure files: draw with matplotlib's non-interactive Agg backend.

    Process-wide state, so chosen here and never by the library.
    """
    import matplotlib

    matplotlib.use("Agg")


def _basis(args) -> WrenchBasis:
    return WrenchBasis(args.basis, args.torque_length)


def _fmt_vec(v) -> str:
    return "[" + ", ".join(f"{x:.6g}" for x in v) + "]"


def _refuse_cone_edges_2d(args, obj) -> None:
    """``--cone-edges`` shapes the friction pyramid of 3D objects; on a 2D object it would be ignored: refused."""
    if _given(args, "cone_edges") and getattr(obj, "space_dim", 2) != 3:
        raise InputError(f"applies to 3D objects only; {obj.name or 'this object'} is 2D, where each"
                         " friction cone is exactly its two edges", field="--cone-edges")


def _warn_far_snaps(obj, grasp) -> None:
    """A warning on stderr for each ``point`` contact snapped far from where it was asked (see SNAP_WARN_FRACTION)."""
    import numpy as np

    far = [(c, contact) for c, contact in enumerate(grasp.contacts)
           if contact.point is not None and contact.snap_distance > 0]
    if not far:
        return
    every = np.vstack([L.points for L in obj.links])
    size = float(np.linalg.norm(np.ptp(every, axis=0)))
    for c, contact in far:
        pts = obj.links[contact.link].points
        spacing = float(np.max(np.linalg.norm(np.roll(pts, -1, axis=0) - pts, axis=1))) if pts.shape[1] == 2 else 0.0
        if contact.snap_distance > max(SNAP_WARN_FRACTION * size, spacing):
            where = f"{grasp.source}: " if grasp.source else ""
            print(f"icr-opt: warning: {where}contacts[{c}].point lies {contact.snap_distance:.4g} from link"
                  f" {contact.link}'s nearest sample (index {contact.index}), {contact.snap_distance / size:.0%} of"
                  f" the object's size {size:.4g}; it was snapped there (refuse such snaps with --max-snap D)",
                  file=sys.stderr)


def _certify(args) -> int:
    if (args.grasp is None) == (args.batch is None):
        args.usage_error("give a GRASP file or --batch GRASPS.jsonl (exactly one)")
    if args.batch is not None:
        if _given(args, "cone_edges"):
            _refuse_cone_edges_2d(args, load_object(args.object))
        return certify_batch(args)
    for flag, given in (("--out", args.out), ("--certificates", args.certificates),
                        ("--retry-failed", getattr(args, "retry_failed", False))):
        if given:  # meaningful only with --batch; never ignored silently
            raise InputError("only has a meaning with --batch GRASPS.jsonl (for one grasp, print the result with "
                             "--json and redirect stdout)", field=flag)
    if args.backend == "both":
        if _given(args, "cone_edges"):
            _refuse_cone_edges_2d(args, load_object(args.object))
        return certify_both(args)
    obj = load_object(args.object)
    _refuse_cone_edges_2d(args, obj)
    grasp = load_grasp(args.grasp).resolve(obj)
    if args.max_snap is not None:
        for c, contact in enumerate(grasp.contacts):
            if contact.point is not None and contact.snap_distance > args.max_snap:
                raise InputError(f"the point lies {contact.snap_distance:.6g} from link {contact.link}'s nearest sample"
                                 f" (index {contact.index}), more than --max-snap {args.max_snap:g}", grasp.source,
                                 f"contacts[{c}].point")
    if not args.allow_unreachable:
        check_reachable(obj, grasp)
    _warn_far_snaps(obj, grasp)
    res = analyze_grasp(obj, grasp, backend=args.backend, basis=_basis(args), mu=args.mu, cone_edges=args.cone_edges)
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
    print(f"object: {obj.name} ({_plural(obj.n_links, 'link')}, mu = {obj.friction if args.mu is None else args.mu:g}),"
          f" backend: {res.backend}")
    for c, contact in enumerate(res.grasp.contacts):
        extra = f" (snapped {contact.snap_distance:.3g} from {_fmt_vec(contact.point)})" if contact.point is not None else ""
        print(f"  contact {c}: link {contact.link}, index {contact.index}{extra}")
    print(f"force closure: {'yes' if res.force_closure else 'no'} (margin {res.fc.margin:.6g}, rank {res.fc.rank}/{res.fc.dim})")
    bounds = "" if res.q.upper <= res.q.lower else f" (proven bounds {res.q.lower:.9g} ≤ Q ≤ {res.q.upper:.9g})"
    print(f"quality Q: {res.quality:.9g}{bounds}")
    if res.q.normal is not None:
        print(f"nearest facet: normal {_fmt_vec(res.q.normal)}, offset {res.q.offset:.9g}, "
              f"contacts on it: {', '.join(map(str, res.nearest_facet_contacts)) or 'none'}")
    else:
        print("nearest facet: none (degenerate hull)")
    if gated:
        print("gates: " + ("passed" if not failed else "FAILED: " + "; ".join(failed)))
    return 1 if failed else 0


class _Progress:
    """Progress lines on stderr that never come before an error.

    Messages are held back and printed only once the stage they belong to
    has finished or reports periodic progress (a long search), so that a run
    failing early prints its error as the only line.  ``quiet`` drops them.
    """

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.pending: list = []

    def hold(self, msg: str) -> None:
        if not self.quiet:
            self.pending.append(msg)

    def say(self, msg: str | None = None) -> None:
        """Print held messages and then ``msg`` (None: only the held ones)."""
        if self.quiet:
            return
        for m in self.pending + ([] if msg is None else [msg]):
            print(m, file=sys.stderr, flush=True)
        self.pending = []

    def flush(self) -> None:
        """Print the held messages (their stage has finished)."""
        self.say(None)


def _solve_outputs(args) -> list:
    """The output files of ``solve`` as ``(path, kind)``, checked before any work (InputError if one cannot be written)."""
    outputs = [(p, kind) for p, kind in ((args.out, "result"), (args.csv, "csv"), (args.plot, "figure")) if p]
    check_output_paths([p for p, _ in outputs])
    if args.plot:  # refuse an unknown figure format before any work
        from .plotting import figure_format

        figure_format(args.plot)
    return outputs


def _solve(args) -> int:
    from .optimize import solve

    progress = _Progress(args.quiet)
    outputs = _solve_outputs(args)
    obj = load_object(args.object)
    _refuse_cone_edges_2d(args, obj)
    if getattr(obj, "space_dim", 2) == 3:
        from .three_d.cli import solve_3d

        args.fraction = 0.5 if args.fraction is None else args.fraction
        return solve_3d(args, obj)
    if args.export_mesh:
        raise InputError("--export-mesh needs a 3D object")
    basis = _basis(args)
    get_backend("hull"), get_backend(args.backend)  # import (or refuse) the backends before any work
    grasp = None
    if args.grasp:
        grasp = load_grasp(args.grasp).resolve(obj)
        if not args.allow_unreachable:
            check_reachable(obj, grasp)
        _warn_far_snaps(obj, grasp)
        if args.contacts is not None or args.improve:
            progress.hold("note: --contacts and --improve apply to the grasp search, which --grasp skips")
    else:
        progress.hold(f"searching an FC grasp on {obj.name} (seed {args.seed}) ...")
    fraction = 0.5 if args.fraction is None else args.fraction
    try:
        sol = solve(obj, args.contacts, grasp=grasp, seed=args.seed, fraction=fraction, min_quality=args.min_quality,
                    rule=args.rule, backend=args.backend, basis=basis, mu=args.mu, max_iter=args.max_iter,
                    improve=args.improve, optimize=args.optimize, budget=args.budget,
                    allow_unreachable=args.allow_unreachable, progress=progress.say, redundant=True)
    except NotForceClosure as exc:
        if grasp is None:
            raise
        raise InputError(str(exc), args.grasp, "contacts") from None  # the given grasp file is the bad input
    result = sol.icrs
    progress.say(f"computed ICRs (rule {args.rule}, backend {args.backend})")
    print(f"object: {obj.name} ({_plural(obj.n_links, 'link')}, mu = {result.mu:g})")
    if sol.optimize:
        sm = sol.summary()
        print(f"optimized ({sol.optimize}, budget {sol.budget:g} s): {_plural(sol.evaluations, 'FC grasp')} evaluated,"
              f" {_plural(sol.restarts, 'restart')}, {sol.seconds:.2f} s")
        print(f"  Q0: {sm['quality_before']:.6g} (first FC grasp) -> {sm['quality_after']:.6g} (optimized)")
        print(f"  region sizes: {sm['sizes_before']} -> {sm['sizes_after']};"
              f" smallest arc {sm['smallest_arc_before']:.4g} -> {sm['smallest_arc_after']:.4g},"
              f" total arc {sm['total_arc_before']:.4g} -> {sm['total_arc_after']:.4g}")
    if sol.optimize:
        asked = f"{sol.first.fraction:g} * " if sol.first.min_quality is None else "--min-quality, "
        rule = f"q = {asked}the first FC grasp's Q0 {sol.first.quality:.6g}, kept while optimizing"
    else:
        rule = f"q = {result.fraction:g} * Q0" if result.min_quality is None else "--min-quality"
    print(f"FC grasp: Q0 = {result.quality:.6g}, threshold q = {result.quality_threshold:.6g} ({rule})")
    for c, r in enumerate(result.regions):
        print(f"  contact {c}: link {r.link}, index {r.contact_index}: region of {_plural(r.size, 'point')}"
              + (f" ({r.start}..{r.stop}), arc length {r.arc_length:.4g}" if r.size else "")
              + (", redundant" if r.redundant else ""))
    print(f"ICR time: {1e3 * result.timings['total']:.2f} ms")
    writers = []
    for path, kind in outputs:
        if kind == "result":
            text = dumps(solution_to_dict(sol, obj))
            writers.append(lambda tmp, text=text: write_text(tmp, text))
        elif kind == "csv":
            text = regions_csv(result, obj)
            writers.append(lambda tmp, text=text: write_text(tmp, text))
        else:
            _use_file_backend()
            from .plotting import figure_format, figure_solution, write_figure

            fig, fmt = figure_solution(obj, sol.initial_grasp, result, title=obj.name), figure_format(path)
            writers.append(lambda tmp, fig=fig, fmt=fmt: write_figure(fig, tmp, fmt))
    # every output is rendered to a temporary file first; none replaces its target unless all succeeded
    write_outputs([(path, write) for (path, _), write in zip(outputs, writers)])
    for path, _ in outputs:
        print(f"wrote {path}")
    return 0


def _verify(args) -> int:
    from .icr import verify_icrs
    from .io import icr_result_from_dict, verify_to_dict

    obj = load_object(args.object)
    three_d = getattr(obj, "space_dim", 2) == 3
    result = icr_result_from_dict(read_json(args.result), obj, args.result, backend=args.backend)
    empty = [c for c, r in enumerate(result.regions) if r.size == 0]
    if empty:  # rule paper: the contact itself did not qualify; no grasp can be drawn, the guarantee is vacuous
        if args.json:
            sys.stdout.write(dumps(verify_to_dict(None, result)))
        else:
            fields = ", ".join(f"regions[{c}]" for c in empty)
            print(f"nothing to re-test: {args.result}: {fields}: {_plural(len(empty), 'region')} of"
                  f" {len(result.regions)} {'is' if len(empty) == 1 else 'are'} empty (under rule {result.rule} at"
                  f" q = {result.quality_threshold:.6g} the contact itself does not qualify), so no grasp can be"
                  f" drawn from the regions")
        return 0
    v = verify_icrs(obj, result, samples=args.samples, seed=args.seed, backend=args.backend)
    if args.json:
        sys.stdout.write(dumps(verify_to_dict(v, result)))
    else:
        ends = "region boundary vertices" if three_d else "region end points"
        print(f"re-tested {_plural(v.n_grasps, 'grasp')} ({v.n_endpoint_grasps} from {ends}, "
              f"{v.n_grasps - v.n_endpoint_grasps} random)")
        print(f"threshold q = {v.threshold:.9g} (numerical allowance {v.allowance:.3g});"
              f" worst Q seen = {v.worst_quality:.9g} (at {v.worst_grasp.pairs()})")
        print(f"failures: {v.failures}  -> {v.verdict}")
    return 0 if v.ok else 1


def _examples(args) -> int:
    from .io import all_examples

    if args.name is not None:
        sys.stdout.write(builtin_example_text(args.name))
        return 0
    listing = all_examples()
    width = max(map(len, listing))
    for name, desc in listing.items():
        print(f"{name:{width}s}  {desc}")
    return 0


#: API parameter names and the command-line flags that set them (error messages use the flags).
_FLAGS = {
    "allow_unreachable=True": "--allow-unreachable",
    "contacts_per_link": "--contacts",
    "max_iter": "--max-iter",
    "torque_length": "--torque-length",
    "fraction": "--fraction",
    "min_quality": "--min-quality",
    "improve": "--improve",
    "budget": "--budget",
    "seed": "--seed",
    "samples": "--samples",
}


def _cli_words(exc: IcrError) -> str:
    """The error's message with API parameter names replaced by the flags that set them.

    Only errors about arguments (no source file) are reworded, so that a
    field of an input file keeps its name; the override hint always is.
    """
    import re

    message = str(exc)
    names = _FLAGS if getattr(exc, "source", None) is None else {"allow_unreachable=True": "--allow-unreachable"}
    for name, flag in names.items():
        message = re.sub(rf"(?<![\w\-.\[]){re.escape(name)}(?![\w\]])", flag, message)
    return message


def main(argv=None) -> int:
    """Entry point of ``icr-opt``; returns the exit status."""
    args = _parser().parse_args(argv)
    handlers = {"certify": _certify, "solve": _solve, "verify": _verify, "batch": run_batch_command,
                "examples": _examples}
    try:
        return handlers[args.command](args)
    except (SolverError, HullError) as exc:  # not bad input: the check could not be passed
        print(f"icr-opt: error: could not decide: {exc} (a numerical failure, not bad input; try --backend hull)",
              file=sys.stderr)
        return 1
    except IcrError as exc:
        print(f"icr-opt: error: {_cli_words(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("icr-opt: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
