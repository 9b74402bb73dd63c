"""Command line: ``icr-opt certify | solve | verify | batch | examples`` (one module per subcommand, for 2D and
3D objects alike; this one holds the parser and :func:`main`).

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

from .. import __version__
from ..backends import backend_names
from ..choices import BOTH, MAX_CONE_EDGES, MAX_VERIFY_SAMPLES, MEASURES, RULES
from ..errors import HullError, IcrError, SolverError
from ..tolerance import SNAP_WARN_FRACTION
from .batch import add_batch_parser, add_certify_batch_arguments

#: SNAP_WARN_FRACTION (tolerance.py) is still found here, where it was first.
__all__ = ["main", "SNAP_WARN_FRACTION"]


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
_gap = _checked(float, lambda v: 0 <= v < 1, "a number in [0, 1)")
_count = _checked(int, lambda v: v >= 0, "a non-negative integer")
_positive_int = _checked(int, lambda v: v >= 1, "a positive integer")
_samples = _checked(int, lambda v: 0 <= v <= MAX_VERIFY_SAMPLES, f"an integer in 0..{MAX_VERIFY_SAMPLES}")
_positive = _checked(float, lambda v: 0 < v < float("inf"), "a finite number > 0")
_nonnegative = _checked(float, lambda v: 0 <= v < float("inf"), "a finite number ≥ 0")


class _Given(argparse.Action):
    """Store the value and remember that the flag was given (``args.given`` holds its dest)."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        given = set(getattr(namespace, "given", None) or ())
        namespace.given = given | {self.dest}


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


def _add_object_options(p: argparse.ArgumentParser) -> None:
    """How the object is loaded: a URDF's configuration, surface samples instead of mesh vertices."""
    p.add_argument("--joint-positions", metavar="NAME=VALUE,...", default=None,
                   help="URDF objects: pose the joints first (radians or lengths; default all 0)")
    p.add_argument("--surface-samples", type=_checked(int, lambda v: 4 <= v <= 1_000_000, "an integer in 4..1000000"),
                   default=None, metavar="N",
                   help="3D objects: contacts at about N evenly spaced points on each link's surface instead of its"
                        " vertices")


def _add_common(p: argparse.ArgumentParser, both: bool = False) -> None:
    p.add_argument("--backend", choices=list(backend_names()) + ([BOTH] if both else []), default="hull",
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
    p.add_argument("object", help="object JSON or URDF file, or built-in example name")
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
    p.add_argument("--measure", choices=list(MEASURES), default="l1",
                   help="quality measure (docs/concepts.md §10): l1 (Q, default), linf (Ferrari-Canny, each normal"
                        " force <= 1), volume (hull backend), task (needs --task)")
    p.add_argument("--task", metavar="TASK.json", default=None,
                   help="--measure task: the task wrench set's vertices, a JSON list of d-vectors (or"
                        " {\"vertices\": [...]})")
    p.add_argument("--torsion", type=_nonnegative, default=None, metavar="G",
                   help="3D objects: soft fingers, |moment about the normal| <= G * normal force for every contact"
                        " (default 0: point contacts)")
    _add_object_options(p)
    p.set_defaults(usage_error=p.error)

    p = sub.add_parser("solve", help="find an FC grasp (Algorithm 1) and its ICRs (Algorithm 2)",
                       description="Find an FC grasp (Algorithm 1) and its independent contact regions (Algorithm 2);"
                                   " with --optimize regions, the FC grasp with the largest regions found within"
                                   " --budget seconds.", **_HELP)
    p.add_argument("object", help="object JSON or URDF file, or built-in example name")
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
                   help="regions: explore FC grasps and return the one whose regions are largest (--objective),"
                        " with a proven upper bound on the best possible; default: the paper's first FC grasp")
    p.add_argument("--budget", type=_positive, default=2.0, metavar="SECONDS",
                   help="time for --optimize after the first FC grasp (default 2)")
    p.add_argument("--objective", choices=["smallest", "total"], default="smallest",
                   help="--optimize maximizes the smallest region's arc length, then the total (default), or the"
                        " total, then the smallest")
    p.add_argument("--gap", type=_gap, default=None, metavar="G",
                   help="--optimize stops once best / upper bound >= 1 - G (e.g. 0.05)")
    p.add_argument("--no-cover", action="store_true",
                   help="--optimize returns zone-rule regions of one grasp only (default: also regions proven by a"
                        " cover, zone-rule boxes plus grasps certified one by one; docs/optimal_regions.md)")
    p.add_argument("--out", metavar="RESULT.json", help="write the result as JSON")
    p.add_argument("--csv", metavar="REGIONS.csv", help="write one row per region sample: contact, link, index, x, y,"
                                                        " nx, ny")
    p.add_argument("--plot", metavar="FIG.png", help="write the two-panel figure (3D objects: a .html page is a view"
                                                      " you can turn, offline)")
    p.add_argument("--export-mesh", metavar="OUT.ply", help="3D objects: write the mesh with region colours (PLY)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.add_argument("--view", metavar="ELEV,AZIM", default=None,
                   help="3D objects: the camera of the static figure, in degrees (default 22,-58)")
    _add_reach(p)
    _add_common(p)
    _add_object_options(p)

    p = sub.add_parser("verify", help="re-test the ICR guarantee of a result file on sampled grasps",
                       description="Re-test the guarantee of a result of solve --out: every grasp with one point"
                                   " from each region is FC with Q >= q. Tests random grasps drawn from the regions"
                                   " and the combinations of region end points. The basis, friction and rule come"
                                   " from the result file; Q0 and q are recomputed and an edited result is refused."
                                   " A result with an empty region (rule paper: the contact itself does not"
                                   " qualify) has no grasp to test: verify reports which regions are empty and"
                                   " exits 0, the guarantee being vacuous.", **_HELP)
    p.add_argument("object", help="object JSON or URDF file, or built-in example name")
    p.add_argument("result", help="RESULT.json written by solve --out")
    p.add_argument("--samples", type=_samples, default=200,
                   help=f"random grasps drawn from the regions (default 200, at most {MAX_VERIFY_SAMPLES})")
    p.add_argument("--seed", type=_count, default=0, help="seed of the random grasps (default 0)")
    p.add_argument("--backend", choices=backend_names(), default="hull",
                   help="backend that recomputes Q0 and the Q of every tested grasp (default hull)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the text report")
    _add_object_options(p)

    add_batch_parser(sub, _add_common, _add_reach)
    p = sub.choices["batch"]
    if not p.epilog:  # the batch parser is built in cli/batch.py; every subcommand lists the exit codes
        p.epilog, p.formatter_class = _EXIT_CODES, argparse.RawDescriptionHelpFormatter

    p = sub.add_parser("examples", help="list the built-in example objects, or print one's JSON",
                       description="List the built-in example objects (2D and 3D) with a line each, or print the"
                                   " object JSON of one of them (save it and edit it to make your own).", **_HELP)
    p.add_argument("name", nargs="?", help="print this example's object JSON")
    return ap


def _examples(args) -> int:
    from ..io import all_examples, builtin_example_text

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
    "measure": "--measure",
    "task": "--task",
    "torsion": "--torsion",
    "fraction": "--fraction",
    "min_quality": "--min-quality",
    "improve": "--improve",
    "budget": "--budget",
    "objective": "--objective",
    "gap": "--gap",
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


def _handler(command: str):
    """The function that runs ``command``, its module imported only now (``--help`` and usage errors load none)."""
    if command == "certify":
        from .certify import certify_command as run
    elif command == "solve":
        from .solve import solve_command as run
    elif command == "verify":
        from .verify import verify_command as run
    elif command == "batch":
        from .batch import run_batch_command as run
    else:
        run = _examples
    return run


def main(argv=None) -> int:
    """Entry point of ``icr-opt``; returns the exit status."""
    args = _parser().parse_args(argv)
    try:
        return _handler(args.command)(args)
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
