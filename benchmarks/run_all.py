"""Run every benchmark and write a report: ``benchmarks/report.md`` and ``benchmarks/report.json``.

Run: ``python benchmarks/run_all.py [--quick] [--out-dir DIR]``.

The full run writes ``benchmarks/report.md`` / ``report.json`` (the committed
report) unless ``--out-dir`` says otherwise.  A ``--quick`` smoke run never
touches the committed report: it writes to ``--out-dir`` (default: a
``icr_opt_bench_quick`` folder in the system's temporary directory) and
refuses ``--out-dir benchmarks``.  A missing ``--out-dir`` is created.

Each benchmark measures the things it compares in this one run, on this
machine, so the ratios are meaningful even on a shared, noisy host; absolute
times vary from run to run.  The report is written atomically.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_batch  # noqa: E402
import bench_batch_io  # noqa: E402
import bench_conic  # noqa: E402
import bench_core  # noqa: E402
import bench_icr  # noqa: E402
import bench_icr3d_steps  # noqa: E402
import bench_kinematics  # noqa: E402
import bench_loading  # noqa: E402
import bench_many_links  # noqa: E402
import bench_measures  # noqa: E402
import bench_optimal  # noqa: E402
import bench_regions  # noqa: E402
import bench_startup  # noqa: E402
import bench_threads  # noqa: E402
import bench_three_d  # noqa: E402
import bench_urdf  # noqa: E402
import bench_verify_3d  # noqa: E402
from _common import machine  # noqa: E402

from icr_opt.io import dumps, write_atomic  # noqa: E402

BENCHMARKS = {"icr": bench_icr, "core": bench_core, "conic": bench_conic, "kinematics": bench_kinematics,
              "regions": bench_regions, "optimal": bench_optimal,
              "three_d": bench_three_d, "urdf": bench_urdf, "batch": bench_batch, "batch_io": bench_batch_io,
              "threads": bench_threads,
              "loading": bench_loading, "startup": bench_startup, "measures": bench_measures,
              "icr3d_steps": bench_icr3d_steps, "verify_3d": bench_verify_3d, "many_links": bench_many_links}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer seeds and grasps (a smoke run)")
    ap.add_argument("--out-dir", default=None,
                    help="where report.md and report.json go (default: benchmarks/; with --quick a temporary folder)")
    args = ap.parse_args(argv)
    if args.out_dir is None:
        out = Path(tempfile.gettempdir()) / "icr_opt_bench_quick" if args.quick else HERE
    else:
        out = Path(args.out_dir)
    if args.quick and out.resolve() == HERE.resolve():
        ap.error("--quick never overwrites the committed report in benchmarks/; give another --out-dir")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        ap.error(f"--out-dir {out}: cannot create it ({exc.strerror})")
    if not out.is_dir():
        ap.error(f"--out-dir {out} is not a directory")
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
