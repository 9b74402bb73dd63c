"""Run every benchmark and write a report: ``benchmarks/report.md`` and ``benchmarks/report.json``.

Run: ``python benchmarks/run_all.py [--quick] [--out-dir benchmarks]``.

Each benchmark measures the things it compares in this one run, on this
machine, so the ratios are meaningful even on a shared, noisy host; absolute
times vary from run to run.  The report is written atomically.
"""

from __future__ import annotations

import argparse
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_batch  # noqa: E402
import bench_conic  # noqa: E402
import bench_core  # noqa: E402
import bench_icr  # noqa: E402
import bench_kinematics  # noqa: E402
import bench_three_d  # noqa: E402
from _common import machine  # noqa: E402

from icr_opt.io import dumps, write_atomic  # noqa: E402

BENCHMARKS = {"icr": bench_icr, "core": bench_core, "conic": bench_conic, "kinematics": bench_kinematics,
              "three_d": bench_three_d, "batch": bench_batch}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer seeds and grasps (a smoke run)")
    ap.add_argument("--out-dir", default=str(HERE), help="where report.md and report.json go")
    args = ap.parse_args(argv)
    out = Path(args.out_dir)
    results, sections = {}, []
    for name, mod in BENCHMARKS.items():
        print(f"running {name} ...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        results[name] = mod.run(args.quick)
        results[name]["seconds"] = time.perf_counter() - t0
        sections.append(mod.markdown(results[name]))
    m = machine()
    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    cmd = "python benchmarks/run_all.py" + (" --quick" if args.quick else "")
    header = (f"# Benchmark report\n\nMeasured {stamp} with `{cmd}` on {m['cpu']} ({m['cores']} cores), Python "
              f"{m['python']}, numpy {m['numpy']}, scipy {m['scipy']}, cvxpy {m.get('cvxpy', '-')}, clarabel "
              f"{m.get('clarabel', '-')}. The machine is shared: absolute times are noisy, ratios within one run"
              " less so.\n\n")
    write_atomic(out / "report.md", header + "\n".join(sections))
    write_atomic(out / "report.json", dumps({"measured": stamp, "command": cmd, "machine": m, "results": results}))
    print(f"wrote {out / 'report.md'} and {out / 'report.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
