"""``icr-opt verify``: re-test the guarantee of a result file (read and checked by :func:`icr_opt.results_check.load_result`)."""

from __future__ import annotations

import sys

from ..icr import verify_icrs
from ..io import dumps, verify_to_dict
from ..results_check import load_result
from .common import is_3d, load_cli_object, plural

__all__ = ["verify_command"]


def verify_command(args) -> int:
    """Exit 0 when every tested grasp is FC with Q ≥ q (or no grasp can be drawn), 1 when one is not."""
    obj = load_cli_object(args)
    result = load_result(args.result, obj, backend=args.backend)  # Q0 and q recomputed: an edited file is refused
    empty = [c for c, r in enumerate(result.regions) if r.size == 0]
    if empty:  # rule paper: the contact itself did not qualify; no grasp can be drawn, the guarantee is vacuous
        if args.json:
            sys.stdout.write(dumps(verify_to_dict(None, result)))
        else:
            fields = ", ".join(f"regions[{c}]" for c in empty)
            print(f"nothing to re-test: {args.result}: {fields}: {plural(len(empty), 'region')} of"
                  f" {len(result.regions)} {'is' if len(empty) == 1 else 'are'} empty (under rule {result.rule} at"
                  f" q = {result.quality_threshold:.6g} the contact itself does not qualify), so no grasp can be"
                  f" drawn from the regions")
        return 0
    v = verify_icrs(obj, result, samples=args.samples, seed=args.seed, backend=args.backend)
    if args.json:
        sys.stdout.write(dumps(verify_to_dict(v, result)))
    else:
        ends = "region boundary vertices" if is_3d(obj) else "region end points"
        print(f"re-tested {plural(v.n_grasps, 'grasp')} ({v.n_endpoint_grasps} from {ends}, "
              f"{v.n_grasps - v.n_endpoint_grasps} random), {v.method}")
        print(f"threshold q = {v.threshold:.9g} (numerical allowance {v.allowance:.3g});"
              f" worst Q seen = {v.worst_quality:.9g} (at {v.worst_grasp.pairs()})")
        print(f"failures: {v.failures}  -> {v.verdict}")
    return 0 if v.ok else 1
