"""Benchmark: 3D certification and ``verify`` through the batched 3D path (icr_opt.batch3d) vs grasp by grasp.

Two comparisons, CPU time (``time.process_time``) in one process:

* ``certify_many`` on random grasps of 2–7 contacts of each built-in 3D
  example (mostly not FC, as random grasps are) against
  ``analyze_grasp`` called grasp by grasp (what ``certify_many``'s 3D branch
  did before), both backends; the answers are checked equal (FC, and Q to
  1e-12 relative).
* ``verify_icrs`` on the regions of ``solve finger_3d --seed 4`` (the
  ``icr-opt verify finger_3d r.json --samples 50`` case): the chunked
  ``certify_many`` re-test against the grasp-by-grasp loop (the same
  function with the batched re-test switched off: the loop before the
  change), same VerifyResult numbers.

Run: ``nice python benchmarks/bench_verify_3d.py [--quick]``.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from _common import cli  # noqa: E402
from strategies import random_grasps  # noqa: E402

import icr_opt
from icr_opt import icr as icr_module
from icr_opt.batch import certify_many


def _cpu(fn):
    t0 = time.process_time()
    r = fn()
    return r, time.process_time() - t0


def certify_rows(n: int) -> list:
    rows = []
    for name in ("box_3d", "hinged_3d", "finger_3d"):
        obj = icr_opt.load_object(name)
        grasps = random_grasps(obj, n, seed=1)
        for backend in ("hull", "conic"):
            ref, t_one = _cpu(lambda: [icr_opt.analyze_grasp(obj, g, backend=backend) for g in grasps])
            got, t_batch = _cpu(lambda: certify_many(obj, grasps, backend=backend))
            same = (got.force_closure.tolist() == [a.force_closure for a in ref]
                    and np.allclose(got.quality, [a.quality for a in ref], rtol=1e-12, atol=0.0))
            rows.append({"object": name, "backend": backend, "grasps": len(grasps),
                         "fc": int(got.force_closure.sum()), "one_by_one_s": t_one, "batched_s": t_batch,
                         "same": bool(same)})
    return rows


def verify_row(samples: int, cap: int) -> dict:
    obj = icr_opt.load_object("finger_3d")
    found = icr_opt.find_fc_grasp(obj, seed=4)
    result = icr_opt.compute_icrs(obj, found.grasp)
    real = icr_module._retest_batched
    icr_module._retest_batched = lambda *a: None  # the grasp-by-grasp loop (before the change)
    try:
        old, t_old = _cpu(lambda: icr_module.verify_icrs(obj, result, samples=samples, endpoint_cap=cap))
    finally:
        icr_module._retest_batched = real
    new, t_new = _cpu(lambda: icr_module.verify_icrs(obj, result, samples=samples, endpoint_cap=cap))
    same = (old.n_grasps, old.failures, old.worst_quality, old.worst_grasp.pairs()) == \
        (new.n_grasps, new.failures, new.worst_quality, new.worst_grasp.pairs())
    return {"grasps": new.n_grasps, "samples": samples, "endpoint_cap": cap, "one_by_one_s": t_old,
            "batched_s": t_new, "same": bool(same), "method": new.method, "failures": new.failures}


def run(quick: bool = False) -> dict:
    """Both comparisons (quick: 8 grasps per object, verify with 10 samples and 40 end-point grasps)."""
    load0 = os.getloadavg()[0]
    certify = certify_rows(8 if quick else 60)
    verify = verify_row(10, 40) if quick else verify_row(50, 1024)
    return {"certify": certify, "verify": verify, "load": [load0, os.getloadavg()[0]]}


def markdown(r: dict) -> str:
    """The section of ``report.md``."""
    out = ["## 3D certification and verify, batched (`batch3d`) vs grasp by grasp, `bench_verify_3d.py`", "",
           f"CPU time (`time.process_time`). Load average (1 min) {r['load'][0]:.2f} before, "
           f"{r['load'][1]:.2f} after.", "",
           "| object | backend | random grasps | FC | grasp by grasp s | certify_many s | ratio | same answers |",
           "|---|---|---|---|---|---|---|---|"]
    for row in r["certify"]:
        out.append(f"| {row['object']} | {row['backend']} | {row['grasps']} | {row['fc']} | {row['one_by_one_s']:.2f} |"
                   f" {row['batched_s']:.2f} | {row['batched_s'] / row['one_by_one_s']:.2f} | {row['same']} |")
    v = r["verify"]
    out += ["", f"`verify_icrs` on `finger_3d` (regions of `find_fc_grasp(seed=4)`, samples {v['samples']}, "
            f"endpoint_cap {v['endpoint_cap']}): {v['grasps']} grasps, grasp by grasp {v['one_by_one_s']:.1f} s, "
            f"{v['method']} {v['batched_s']:.1f} s (ratio {v['batched_s'] / v['one_by_one_s']:.2f}); same result: "
            f"{v['same']}."]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    cli(run, markdown)
