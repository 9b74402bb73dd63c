"""Benchmark of general kinematics: search and ICRs on trees, prismatic joints, loops, frictionless contacts.

Per kinematics example (and the serial 4-link examples as the reference,
measured in the same run): the FC search (Algorithm 1) and the ICRs
(Algorithm 2, rule primitive, fraction 0.5), median over seeds, with the
ratio to the serial reference's median.  The serial case's targets (search
≤ 50 ms median and ICRs ≤ 5 ms) apply to every example.  Then the
frictionless search with both candidate sides, which is why frictionless
objects default to the ``origin`` side.

Run: ``python benchmarks/bench_kinematics.py [--quick]``.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import best_of, cli, machine, median  # noqa: E402

import icr_opt  # noqa: E402
from icr_opt.icr import compute_icrs  # noqa: E402
from icr_opt.search import find_fc_grasp  # noqa: E402

SERIAL = ["paper_ex3", "paper_ex4"]
KINEMATICS = ["palm_two_fingers", "slider", "four_bar", "locked_triangle", "frictionless_polygon", "frictionless_pair"]
TARGETS = {"search_ms_median": 50.0, "icr_ms_median": 5.0}


def _kind(obj) -> str:
    parts = []
    if obj.loops:
        parts.append("loop")
    if "prismatic" in obj.joint_types:
        parts.append("prismatic")
    if obj.n_links > 1 and len(set(obj.parents[1:].tolist())) < obj.n_links - 1:
        parts.append("tree")
    if obj.friction == 0:
        parts.append("frictionless")
    return ", ".join(parts) or ("rigid" if obj.n_links == 1 else "serial")


def examples_table(seeds: int) -> list:
    rows = []
    for name in SERIAL + KINEMATICS:
        obj = icr_opt.load_object(name)
        iters, search_t, icr_t, sizes = [], [], [], []
        for seed in range(seeds):
            s = find_fc_grasp(obj, seed=seed)
            iters.append(s.iterations)
            search_t.append(s.seconds)
            icr_t.append(best_of(lambda obj=obj, g=s.grasp: compute_icrs(obj, g), 3))
            sizes.append(sum(r.size for r in compute_icrs(obj, s.grasp).regions))
        rows.append({"example": name, "kind": _kind(obj), "links": obj.n_links, "dim": obj.dim,
                     "contacts": len(s.grasp), "seeds": seeds, "search_iterations_median": median(iters),
                     "search_iterations_max": int(max(iters)), "search_ms_median": 1e3 * median(search_t),
                     "icr_ms_median": 1e3 * median(icr_t), "region_points_median": median(sizes)})
    ref = {k: median([r[k] for r in rows if r["example"] in SERIAL]) for k in TARGETS}
    for r in rows:
        for k in TARGETS:
            r[k.replace("_median", "_over_serial")] = r[k] / ref[k]
        r["within_targets"] = all(r[k] <= TARGETS[k] for k in TARGETS)
    return rows


def frictionless_sides(seeds: int) -> list:
    rows = []
    for name in ("frictionless_polygon", "frictionless_pair"):
        obj = icr_opt.load_object(name)
        for side in ("centroid", "origin"):
            res = [find_fc_grasp(obj, seed=s, candidate_side=side) for s in range(seeds)]
            rows.append({"example": name, "candidate_side": side,
                         "iterations_median": median([r.iterations for r in res]),
                         "iterations_max": int(max(r.iterations for r in res)),
                         "search_ms_median": 1e3 * median([r.seconds for r in res])})
    return rows


def run(quick: bool = False) -> dict:
    seeds = 5 if quick else 20
    return {"machine": machine(), "examples": examples_table(seeds), "frictionless_sides": frictionless_sides(seeds),
            "targets": dict(TARGETS), "serial_reference": SERIAL}


def markdown(res: dict) -> str:
    out = ["### General kinematics: search and ICRs next to the serial 4-link examples", "",
           "| example | kind | links | d | contacts | search iters (median / max) | search ms (median) | × serial |"
           " ICR ms (median) | × serial | region points (median) | within targets |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in res["examples"]:
        out.append(f"| {r['example']} | {r['kind']} | {r['links']} | {r['dim']} | {r['contacts']} | "
                   f"{r['search_iterations_median']:g} / {r['search_iterations_max']} | {r['search_ms_median']:.1f} | "
                   f"{r['search_ms_over_serial']:.2f} | {r['icr_ms_median']:.2f} | {r['icr_ms_over_serial']:.2f} | "
                   f"{r['region_points_median']:g} | {'yes' if r['within_targets'] else 'no'} |")
    t = res["targets"]
    out += ["", f"Medians over {res['examples'][0]['seeds']} seeds; '× serial' divides by the median of"
            f" {' and '.join(res['serial_reference'])} measured in this run. Targets (the serial case's): search ≤"
            f" {t['search_ms_median']:g} ms and ICRs ≤ {t['icr_ms_median']:g} ms.", "",
            "Frictionless search by candidate side (the default for μ = 0 is `origin`):", "",
            "| example | candidate side | iterations (median / max) | search ms (median) |", "|---|---|---|---|"]
    for r in res["frictionless_sides"]:
        out.append(f"| {r['example']} | {r['candidate_side']} | {r['iterations_median']:g} / {r['iterations_max']} |"
                   f" {r['search_ms_median']:.1f} |")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    cli(run, markdown)
