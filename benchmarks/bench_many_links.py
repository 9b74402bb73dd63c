"""Benchmark: the FC search on serial chains of 8–16 links, LP-guided (icr_opt.search_lp) and the paper's.

Chains: ``serial_chain(n)`` of ``tests/strategies.py`` (zig-zag ellipses,
60 samples per link, μ = 0.5; wrench dimension ``n + 2``), the default
contacts ``[2, 1, …, 1, 2]``.  Per chain and backend: CPU time
(``time.process_time``) of ``find_fc_grasp(obj, seed=s)`` with the default
``strategy="auto"`` over seeds ``0..S-1`` (median and largest), and every
grasp found re-checked FC by the conic backend's margin LP.  For contrast,
the paper's search (``strategy="facets"``) on one seed where it finishes in
reasonable time (8 links; 10 links with ``hull`` in the full run).

Run: ``nice python benchmarks/bench_many_links.py [--quick]``.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

from _common import cli, median  # noqa: E402
from strategies import serial_chain  # noqa: E402

import icr_opt  # noqa: E402
from icr_opt.backends import get_backend  # noqa: E402
from icr_opt.search_lp import lp_search_dim, search_strategy  # noqa: E402
from icr_opt.wrench import contact_set  # noqa: E402


def _search(obj, **kw):
    t0 = time.process_time()
    r = icr_opt.find_fc_grasp(obj, **kw)
    return r, time.process_time() - t0


def rows(seeds: int, facets_links: tuple) -> list:
    out = []
    conic = get_backend("conic")
    for n in (8, 10, 12, 14, 16):
        obj = serial_chain(n)
        for backend in ("hull", "conic"):
            be = get_backend(backend)
            mode = search_strategy("auto", obj.dim, be)
            if mode == "facets":
                continue  # the paper's search: the contrast rows below
            times, iters, ok = [], [], True
            for s in range(seeds):
                r, t = _search(obj, seed=s, backend=backend)
                times.append(t)
                iters.append(r.iterations)
                ok &= bool(conic.force_closure(contact_set(obj, r.grasp.pairs())).force_closure)
            out.append({"links": n, "d": obj.dim, "backend": backend, "strategy": mode, "seeds": seeds,
                        "median_s": median(times), "max_s": max(times), "median_iter": median(iters), "all_fc": ok})
        if n in facets_links:
            r, t = _search(obj, seed=0, backend="hull", strategy="facets")
            ok = bool(conic.force_closure(contact_set(obj, r.grasp.pairs())).force_closure)
            out.append({"links": n, "d": obj.dim, "backend": "hull", "strategy": "facets", "seeds": 1,
                        "median_s": t, "max_s": t, "median_iter": r.iterations, "all_fc": ok})
    return out


def run(quick: bool = False) -> dict:
    """The table (quick: 3 seeds, paper's search at 8 links only; full: 20 seeds, and 10 links)."""
    load0 = os.getloadavg()[0]
    got = rows(3 if quick else 20, (8,) if quick else (8, 10))
    return {"rows": got, "load": [load0, os.getloadavg()[0]],
            "lp_dims": {b: lp_search_dim(get_backend(b)) for b in ("hull", "conic")}}


def markdown(r: dict) -> str:
    """The section of ``report.md``."""
    out = ["## FC search on many-link chains, `bench_many_links.py`", "",
           f"CPU time (`time.process_time`) of `find_fc_grasp`; `strategy=\"auto\"` runs the LP-guided search from "
           f"d = {r['lp_dims']['hull']} with hull and d = {r['lp_dims']['conic']} with conic. Load average (1 min) "
           f"{r['load'][0]:.2f} before, {r['load'][1]:.2f} after.", "",
           "| links | d | backend | strategy | seeds | median s | max s | median iterations | all FC (conic LP) |",
           "|---|---|---|---|---|---|---|---|---|"]
    for w in r["rows"]:
        out.append(f"| {w['links']} | {w['d']} | {w['backend']} | {w['strategy']} | {w['seeds']} | {w['median_s']:.3f} |"
                   f" {w['max_s']:.3f} | {w['median_iter']:g} | {w['all_fc']} |")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    cli(run, markdown)
