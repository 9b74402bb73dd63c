"""Benchmark: start-up of ``icr-opt`` commands against the imports they cannot avoid.

Wall time of whole processes, the commands alternated ``repeats`` times,
medians: ``python -c "import numpy"``, ``python -c "import numpy,
scipy.spatial"`` (Qhull, which a hull certification needs),
``python -c "import numpy, trimesh"``, ``python -m icr_opt --help``, a 2D
``certify`` (paper_ex1) and a 3D ``certify`` (box_3d); and, from
``python -X importtime -m icr_opt --help``, the modules whose import costs
the most (cumulative).  Run: ``python benchmarks/bench_startup.py [--quick]``; with the environment variable
``ICR_STARTUP_BEFORE=DIR`` (a checkout of an older tree) its ``icr-opt`` commands are timed too, alternated with
this tree's, as rows marked "(before)".
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import cli, machine, median  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _grasp_files(tmp: Path) -> tuple:
    g2 = tmp / "g2.json"
    g2.write_text(json.dumps({"contacts": [{"link": 0, "index": 17}, {"link": 0, "index": 120},
                                           {"link": 1, "index": 40}, {"link": 1, "index": 120}]}), encoding="utf-8")
    g3 = tmp / "g3.json"
    g3.write_text(json.dumps({"contacts": [{"link": 0, "point": p} for p in
                                           ([0.05, 0, 0], [-0.05, 0, 0], [0, 0.05, 0], [0, -0.05, 0])]}),
                  encoding="utf-8")
    return g2, g3


def run(quick: bool = False) -> dict:
    repeats = 2 if quick else 5
    py = sys.executable
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    with tempfile.TemporaryDirectory() as d:
        g2, g3 = _grasp_files(Path(d))
        commands = {
            "import numpy": [py, "-c", "import numpy"],
            "import numpy, scipy.spatial": [py, "-c", "import numpy, scipy.spatial"],
            "import numpy, trimesh": [py, "-c", "import numpy, trimesh"],
            "icr-opt --help": [py, "-m", "icr_opt", "--help"],
            "icr-opt certify paper_ex1 (2D)": [py, "-m", "icr_opt", "certify", "paper_ex1", str(g2)],
            "icr-opt certify box_3d (3D)": [py, "-m", "icr_opt", "certify", "box_3d", str(g3)],
        }
        before = os.environ.get("ICR_STARTUP_BEFORE")
        envs = {k: env for k in commands}
        if before:
            for k in [k for k in commands if k.startswith("icr-opt")]:
                commands[f"{k} (before)"] = commands[k]
                envs[f"{k} (before)"] = dict(os.environ, PYTHONPATH=str(Path(before).resolve()))
        times: dict = {k: [] for k in commands}
        load = [os.getloadavg()[0]]
        for _ in range(repeats):
            for k, c in commands.items():
                t0 = time.perf_counter()
                subprocess.run(c, env=envs[k], capture_output=True, check=False, cwd=d)  # cwd: no tree on sys.path
                times[k].append(time.perf_counter() - t0)
        load.append(os.getloadavg()[0])
        p = subprocess.run([py, "-X", "importtime", "-m", "icr_opt", "--help"], env=env, capture_output=True,
                           text=True)
    rows = []
    for line in p.stderr.splitlines():
        parts = line.split("|")
        if len(parts) == 3 and parts[1].strip().isdigit():
            rows.append((int(parts[1]), parts[2].rstrip()))
    top = [{"module": name.strip(), "cumulative_ms": us / 1e3} for us, name in sorted(rows, reverse=True)[:12]]
    med = {k: median(v) for k, v in times.items()}
    return {"machine": machine(), "repeats": repeats, "wall": med, "load_1min": load, "importtime_top": top,
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}


def markdown(res: dict) -> str:
    s = res["wall"]
    base2, base3 = s["import numpy"], s["import numpy, trimesh"]
    out = ["### Start-up of `icr-opt` (`bench_startup.py`)", "", f"Whole processes, {res['repeats']} alternated runs each, medians, {res['date']},"
           f" 1-minute load average {res['load_1min'][0]:.1f}–{res['load_1min'][1]:.1f}.", "",
           "| command | s | vs `import numpy` | vs `import numpy, trimesh` |", "|---|---|---|---|"]
    for k, v in s.items():
        out.append(f"| `{k}` | {v:.2f} | {v / base2:.2f} | {v / base3:.2f} |")
    out += ["", "Largest cumulative imports of `python -X importtime -m icr_opt --help`: "
            + ", ".join(f"{r['module']} {r['cumulative_ms']:.0f} ms" for r in res["importtime_top"]) + "."]
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    cli(run, markdown)
