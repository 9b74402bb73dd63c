"""Acceptance benchmarks of the hull path's floor: ICRs, FC search, cone rule (ratios measured in one run).

1. ICRs, rule ``primitive``, backend ``hull``, on paper_ex1–4 against a lean
   baseline that this benchmark runs itself: one ``scipy.spatial.ConvexHull``
   of the grasp's primitive wrenches plus a numpy zone test over every
   boundary sample (same zones, slack and reachable mask, so the regions
   must come out identical; they are compared).  Both read the per-link
   primitive wrenches of the object's cache (``link_primitive_wrenches``).
2. FC search (``find_fc_grasp``, default options) against the code of a
   baseline revision (default: the commit before issue 9's work),
   checked out into a temporary ``git worktree`` and run in subprocesses
   alternating with the current checkout; times are the best of several
   runs per seed.  The whitened hull margin (issue 10) changed some seeds'
   paths, so the speed-up is reported on the seeds whose grasp and
   iteration count are identical in both trees, and as time per evaluated
   grasp (``iterations + 1`` per search) over all seeds.  ``cold``
   builds a new object for every call (no cached link wrenches: what one
   ``icr-opt solve`` does); ``warm`` reuses one object per example.
3. Cone rule against the primitive rule on ``hull`` (same grasps), and the
   ``conic`` backend's cone rule on the same grasps: its time, and whether
   its regions are identical to ``hull``'s.

Run: ``python benchmarks/bench_core.py [--quick] [--json]`` (``--baseline REV``
and ``ICR_BASELINE_REV`` choose the revision of part 2).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))
from _common import best_of, machine, median  # noqa: E402

import icr_opt  # noqa: E402
from icr_opt.icr import compute_icrs, cyclic_run  # noqa: E402
from icr_opt.search import find_fc_grasp  # noqa: E402
from icr_opt.tolerance import DEFAULT, wrench_scale, zone_slack  # noqa: E402
from icr_opt.wrench import link_primitive_wrenches  # noqa: E402

EXAMPLES = ("paper_ex1", "paper_ex2", "paper_ex3", "paper_ex4")

#: The commit before issue 9's work (the next one, 8df2a20, brought the Backend protocol, facet keys, rank shortcut
#: and link cache).
BASELINE_REV = "9f3d923"

#: The benchmark's parts (``run(parts=...)``; ``--search-only`` runs part 2 alone).
PARTS = ("icr", "search", "cone")


# --------------------------------------------------------------------------- 1. ICRs against a lean baseline

def lean_icrs(obj, pairs, fraction: float) -> list:
    """Regions of ``pairs`` (rule primitive) with one ConvexHull and a zone test over every sample."""
    prims = [link_primitive_wrenches(obj, link) for link in range(obj.n_links)]
    W = np.concatenate([prims[link][j] for link, j in pairs])  # (2k, d)
    hull = ConvexHull(W)
    A, h = hull.equations[:, :-1], -hull.equations[:, -1]
    scale = wrench_scale(W)
    q = fraction * float(h.min())
    incident = np.abs(W @ A.T - h) <= DEFAULT.incidence * scale  # (2k, F)
    vertex = np.zeros(W.shape[0], dtype=bool)
    vertex[hull.vertices] = True
    threshold = q - zone_slack(scale)
    regions = []
    for c, (link, j) in enumerate(pairs):
        ok = obj.reachable(link).copy()
        ok[j] = True
        for p in (2 * c, 2 * c + 1):
            if vertex[p]:
                Z = A[incident[p]]
                flat = prims[link].reshape(-1, W.shape[1])  # (2m, d): one 2-D product
                ok &= np.any(np.all((flat @ Z.T >= threshold).reshape(-1, 2, Z.shape[0]), axis=2), axis=1)
        regions.append(cyclic_run(ok, j)[0])
    return regions


def fc_grasps(obj, seeds: int) -> list:
    return [find_fc_grasp(obj, seed=s).grasp.pairs() for s in range(seeds)]


def icr_table(seeds: int, repeat: int) -> list:
    """Default ``compute_icrs`` and ``redundant=True`` (the redundant-contact flags) against the lean baseline.

    The three are timed alternately, grasp by grasp (best of ``repeat``), so they see the same machine load.
    """
    rows = []
    for name in EXAMPLES:
        obj = icr_opt.load_object(name)
        ratios, flag_ratios, ours_t, flag_t, lean_t, same = [], [], [], [], [], True
        for pairs in fc_grasps(obj, seeds):
            res = compute_icrs(obj, pairs)
            flagged = compute_icrs(obj, pairs, redundant=True)
            lean = lean_icrs(obj, pairs, 0.5)
            same &= all(np.array_equal(r.indices, x) for r, x in zip(res.regions, lean))
            same &= all(np.array_equal(r.indices, x) for r, x in zip(flagged.regions, lean))
            best = {"ours": float("inf"), "flags": float("inf"), "lean": float("inf")}
            for _ in range(repeat):
                best["ours"] = min(best["ours"], best_of(lambda pairs=pairs: compute_icrs(obj, pairs), 1))
                best["flags"] = min(best["flags"],
                                    best_of(lambda pairs=pairs: compute_icrs(obj, pairs, redundant=True), 1))
                best["lean"] = min(best["lean"], best_of(lambda pairs=pairs: lean_icrs(obj, pairs, 0.5), 1))
            ours_t.append(best["ours"])
            flag_t.append(best["flags"])
            lean_t.append(best["lean"])
            ratios.append(best["ours"] / best["lean"])
            flag_ratios.append(best["flags"] / best["lean"])
        rows.append({"example": name, "grasps": seeds, "icr_ms": 1e3 * median(ours_t),
                     "icr_redundant_ms": 1e3 * median(flag_t), "lean_ms": 1e3 * median(lean_t),
                     "ratio_median": median(ratios), "ratio_max": float(max(ratios)),
                     "ratio_redundant_median": median(flag_ratios), "ratio_redundant_max": float(max(flag_ratios)),
                     "identical_regions": bool(same)})
    return rows


# --------------------------------------------------------------------------- 2. FC search against a baseline revision

_WORKER = r"""
import json, sys, time
import icr_opt
from icr_opt.search import find_fc_grasp
names, seeds, repeat, fresh = json.loads(sys.argv[1])
out = {}
for name in names:
    shared = icr_opt.load_object(name)
    for seed in range(seeds):
        best, grasp, iters = float("inf"), None, None
        for _ in range(repeat):
            obj = icr_opt.load_object(name) if fresh else shared
            if hasattr(obj, "reachable"):  # the same up-front work in both trees, outside the timing
                [obj.reachable(i) for i in range(obj.n_links)]
            t0 = time.perf_counter()
            s = find_fc_grasp(obj, seed=seed)
            best = min(best, time.perf_counter() - t0)
            grasp, iters = s.grasp.pairs(), s.iterations
        out[f"{name}/{seed}"] = {"seconds": best, "grasp": grasp, "iterations": iters}
print(json.dumps(out))
"""


def _run_worker(tree: Path, names, seeds: int, repeat: int, fresh: bool) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    args = json.dumps([list(names), seeds, repeat, fresh])
    out = subprocess.run([sys.executable, "-c", _WORKER, args], env=env, capture_output=True, text=True, cwd=tree,
                         timeout=1800)
    if out.returncode:
        raise RuntimeError(f"search worker failed in {tree}:\n{out.stderr}")
    return json.loads(out.stdout)


def search_table(seeds: int, repeat: int, rounds: int, rev: str) -> dict:
    with tempfile.TemporaryDirectory(prefix="icr_baseline_") as tmp:
        old = Path(tmp) / "tree"
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(old), rev], check=True,
                       capture_output=True)
        try:
            commit = subprocess.run(["git", "-C", str(old), "rev-parse", "--short", "HEAD"], check=True,
                                    capture_output=True, text=True).stdout.strip()
            result = {"baseline": commit}
            for mode, fresh in (("cold", True), ("warm", False)):
                best = {"old": {}, "new": {}}
                for r in range(rounds):  # alternate per example (and who goes first), so both see the same load
                    for name in EXAMPLES:
                        trees = (("old", old), ("new", REPO)) if r % 2 == 0 else (("new", REPO), ("old", old))
                        for who, tree in trees:
                            for key, v in _run_worker(tree, [name], seeds, repeat, fresh).items():
                                prev = best[who].get(key)
                                if prev is None or v["seconds"] < prev["seconds"]:
                                    best[who][key] = v
                rows = []
                for name in EXAMPLES:
                    keys = [f"{name}/{s}" for s in range(seeds)]
                    old_r, new_r = best["old"], best["new"]
                    same = [k for k in keys if old_r[k]["grasp"] == new_r[k]["grasp"]
                            and old_r[k]["iterations"] == new_r[k]["iterations"]]
                    o = sum(old_r[k]["seconds"] for k in same)
                    n = sum(new_r[k]["seconds"] for k in same)
                    # every search evaluates iterations + 1 grasps (hull, FC test, candidates)
                    evals_old = sum(old_r[k]["iterations"] + 1 for k in keys)
                    evals_new = sum(new_r[k]["iterations"] + 1 for k in keys)
                    per_old = sum(old_r[k]["seconds"] for k in keys) / evals_old
                    per_new = sum(new_r[k]["seconds"] for k in keys) / evals_new
                    rows.append({"example": name, "seeds": seeds, "identical_seeds": len(same),
                                 "iterations_identical": int(sum(new_r[k]["iterations"] for k in same)),
                                 "old_ms_identical": 1e3 * o, "new_ms_identical": 1e3 * n,
                                 "speedup_identical": float(o / n) if n > 0 else float("nan"),
                                 "evaluations_old": int(evals_old), "evaluations_new": int(evals_new),
                                 "old_us_per_evaluation": 1e6 * per_old, "new_us_per_evaluation": 1e6 * per_new,
                                 "speedup_per_evaluation": float(per_old / per_new)})
                result[mode] = rows
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(old)], capture_output=True)
    return result


# --------------------------------------------------------------------------- 3. cone rule against primitive rule

def cone_table(seeds: int, repeat: int, with_conic: bool) -> list:
    rows = []
    for name in EXAMPLES:
        obj = icr_opt.load_object(name)
        ratios, conic_ratios, identical, grown = [], [], True, 0
        for pairs in fc_grasps(obj, seeds):
            t_prim = best_of(lambda pairs=pairs: compute_icrs(obj, pairs, rule="primitive"), repeat)
            t_cone = best_of(lambda pairs=pairs: compute_icrs(obj, pairs, rule="cone"), repeat)
            ratios.append(t_cone / t_prim)
            cone = compute_icrs(obj, pairs, rule="cone")
            prim = compute_icrs(obj, pairs, rule="primitive")
            grown += sum(c.size - p.size for c, p in zip(cone.regions, prim.regions))
            if with_conic:
                t_conic = best_of(lambda pairs=pairs: compute_icrs(obj, pairs, rule="cone", backend="conic"), 1)
                conic_ratios.append(t_conic / t_cone)
                other = compute_icrs(obj, pairs, rule="cone", backend="conic")
                identical &= all(np.array_equal(a.indices, b.indices) for a, b in zip(cone.regions, other.regions))
        row = {"example": name, "grasps": seeds, "cone_over_primitive_median": median(ratios),
               "cone_over_primitive_max": float(max(ratios)), "extra_points_cone": int(grown)}
        if with_conic:
            row.update({"conic_over_hull_cone_median": median(conic_ratios),
                        "conic_over_hull_cone_max": float(max(conic_ratios)), "identical_regions": bool(identical)})
        rows.append(row)
    return rows


def run(quick: bool = False, rev: str | None = None, parts=PARTS) -> dict:
    """The benchmark's ``parts`` (of :data:`PARTS`, default all); the others are left out of the result."""
    seeds = 5 if quick else 20
    rev = rev or os.environ.get("ICR_BASELINE_REV", BASELINE_REV)
    try:
        from icr_opt.backends import available_backends

        with_conic = "conic" in available_backends()
    except Exception:  # pragma: no cover
        with_conic = False
    out = {"machine": machine()}
    if "icr" in parts:
        out["icr"] = icr_table(seeds, 3 if quick else 7)
    if "cone" in parts:
        out["cone"] = cone_table(seeds, 3 if quick else 7, with_conic)
    if "search" in parts:
        try:
            out["search"] = search_table(seeds, 3 if quick else 5, 1 if quick else 4, rev)
        except (subprocess.CalledProcessError, RuntimeError, FileNotFoundError) as exc:
            out["search"] = {"error": f"baseline {rev} could not be run: {exc}"}
    out["targets"] = {"icr_over_lean_max": 1.3, "search_speedup_min": 1.8, "cone_over_primitive_max": 2.0,
                      "conic_over_hull_cone_max": 10.0}
    return out


def markdown(res: dict) -> str:
    """Markdown of the parts ``res`` holds (``--parts`` may leave some out)."""
    out = ["### Hull path against its floor (ICRs, FC search, cone rule)", ""]
    if "icr" in res:
        out += _icr_markdown(res["icr"])
    if "search" in res:
        out += [""] + search_markdown(res["search"])
    if "cone" in res:
        out += [""] + _cone_markdown(res["cone"])
    t = res["targets"]
    out += ["", f"Targets: ICR / lean ≤ {t['icr_over_lean_max']}, search speed-up ≥ {t['search_speedup_min']}x,"
            f" cone / primitive ≤ {t['cone_over_primitive_max']}, conic cone / hull cone ≤"
            f" {t['conic_over_hull_cone_max']}."]
    return "\n".join(out) + "\n"


def _icr_markdown(rows: list) -> list:
    out = ["ICRs (rule primitive, fraction 0.5) against the lean baseline (one `ConvexHull` + a numpy zone test over"
           " every sample), same grasps (FC grasps of seeds 0..n-1); default options, and `redundant=True` (the"
           " redundant-contact flags, which `icr-opt solve` computes; the baseline has no such work):", "",
           "| example | grasps | ICR ms (median) | ICR ms, redundant=True | lean ms (median) |"
           " ICR / lean (median / max) | redundant=True / lean (median / max) | identical regions |",
           "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['example']} | {r['grasps']} | {r['icr_ms']:.3f} | {r['icr_redundant_ms']:.3f} |"
                   f" {r['lean_ms']:.3f} | {r['ratio_median']:.2f} / {r['ratio_max']:.2f} |"
                   f" {r['ratio_redundant_median']:.2f} / {r['ratio_redundant_max']:.2f} |"
                   f" {'yes' if r['identical_regions'] else 'NO'} |")
    return out


def _cone_markdown(rows: list) -> list:
    out = ["Cone rule against the primitive rule (hull, same grasps); the conic backend's cone rule on the same"
           " grasps:", "",
           "| example | grasps | cone / primitive, hull (median / max) | extra points (cone) |"
           " conic cone / hull cone (median / max) | identical regions hull vs conic |", "|---|---|---|---|---|---|"]
    for r in rows:
        conic = (f"{r['conic_over_hull_cone_median']:.1f} / {r['conic_over_hull_cone_max']:.1f} | "
                 f"{'yes' if r['identical_regions'] else 'NO'}") if "identical_regions" in r else "- | -"
        out.append(f"| {r['example']} | {r['grasps']} | {r['cone_over_primitive_median']:.2f} / "
                   f"{r['cone_over_primitive_max']:.2f} | {r['extra_points_cone']} | {conic} |")
    return out


def search_markdown(s: dict) -> list:
    """Markdown lines of part 2 (the FC search against the baseline revision)."""
    out: list = []
    if "error" in s:
        out.append(f"FC search: {s['error']}")
    else:
        out += [f"FC search (default options) against commit `{s['baseline']}` (the code before issue 9), run in"
                " the same benchmark from a temporary git worktree, alternating per example over 4 rounds, best time per seed.  Since"
                " the whitened hull margin (issue 10) some seeds take other paths, so two comparisons: the seeds whose"
                " grasp and iteration count are the same in both trees (same work, timed end to end), and the time"
                " per evaluated grasp (iterations + 1 per search) over all seeds:", "",
                "| example | mode | identical seeds | their iterations | before ms | now ms | speed-up (identical seeds)"
                " | µs per evaluation before / now (all seeds) | speed-up per evaluation |",
                "|---|---|---|---|---|---|---|---|---|"]
        for mode in ("cold", "warm"):
            for r in s[mode]:
                out.append(f"| {r['example']} | {mode} | {r['identical_seeds']} / {r['seeds']} |"
                           f" {r['iterations_identical']} | {r['old_ms_identical']:.1f} | {r['new_ms_identical']:.1f} |"
                           f" {r['speedup_identical']:.2f}x | {r['old_us_per_evaluation']:.0f} /"
                           f" {r['new_us_per_evaluation']:.0f} | {r['speedup_per_evaluation']:.2f}x |")
        out += ["", "`cold`: a new object per call (what one `icr-opt solve` does); `warm`: one object per example"
                " (per-link wrenches cached)."]
    return out


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer seeds and repeats (a smoke run)")
    ap.add_argument("--json", action="store_true", help="print the raw results as JSON")
    ap.add_argument("--baseline", default=None, help=f"revision for the FC search comparison (default {BASELINE_REV})")
    ap.add_argument("--search-only", action="store_true", help="only part 2, the FC search against the baseline")
    ap.add_argument("--parts", default=",".join(PARTS),
                    help=f"comma-separated parts to run, of {','.join(PARTS)} (default all)")
    a = ap.parse_args()
    parts = tuple(p for p in a.parts.split(",") if p)
    if not parts or any(p not in PARTS for p in parts):
        ap.error(f"--parts: choose from {','.join(PARTS)}")
    res = run(a.quick, a.baseline, ("search",) if a.search_only else parts)
    if a.json:
        print(json.dumps(res, indent=2))
    else:
        print("\n".join(search_markdown(res["search"])) + "\n" if a.search_only else markdown(res))


if __name__ == "__main__":
    main()
