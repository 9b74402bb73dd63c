"""The notebooks in ``notebooks/`` run top to bottom and their ``.ipynb`` twins are in sync.

Each notebook's source is a jupytext percent-format ``.py`` file, paired with
a committed ``.ipynb`` that carries the outputs.  The ``.py`` is run as a plain
script (``MPLBACKEND=Agg``, working directory a fresh temporary directory, so
it must not depend on the checkout's layout); the ``.ipynb`` must have the
pairing metadata, the same code cells and outputs from a complete run.
Neither jupytext nor a Jupyter kernel is needed for these tests.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

MAIN_DIR = Path(__file__).resolve().parent.parent
NB_DIR = MAIN_DIR / "notebooks"
PAIRING = "ipynb,py:percent"


def _is_notebook(path: Path) -> bool:
    head = path.read_text(encoding="utf-8")[:2000]
    return "format_name: percent" in head and "jupytext:" in head


NOTEBOOKS = sorted(p for p in NB_DIR.glob("*.py") if _is_notebook(p))
IDS = [p.stem for p in NOTEBOOKS]


def _code_cells_of_percent_file(text: str) -> list[str]:
    """Sources of the code cells of a jupytext percent-format script (header and markdown cells dropped)."""
    cells, kind, lines = [], None, []
    for line in text.splitlines():
        if re.match(r"^# %%( |$)", line):
            if kind == "code":
                cells.append("\n".join(lines).strip())
            kind = "markdown" if "[markdown]" in line else "code"
            lines = []
        elif kind is not None:
            lines.append(line)
    if kind == "code":
        cells.append("\n".join(lines).strip())
    return cells


def test_notebooks_exist():
    assert len(NOTEBOOKS) >= 4, f"expected the four notebooks in {NB_DIR}, found {IDS}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_notebook_runs(path: Path, tmp_path: Path):
    if "_3d" in path.read_text(encoding="utf-8"):
        pytest.importorskip("trimesh")  # the 3D built-in examples are mesh primitives
    env = dict(os.environ, MPLBACKEND="Agg",
               PYTHONPATH=str(MAIN_DIR) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, str(path)], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, f"{path.name} failed (exit {proc.returncode}):\n{proc.stderr[-4000:]}"
    assert not any(tmp_path.iterdir()), f"{path.name} wrote files into its working directory"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=IDS)
def test_notebook_is_paired_with_outputs(path: Path):
    text = path.read_text(encoding="utf-8")
    assert f"formats: {PAIRING}" in text, f"{path.name}: jupytext header must pair it as {PAIRING}"
    ipynb = path.with_suffix(".ipynb")
    assert ipynb.exists(), f"{ipynb.name} is missing: build it from {path.name} with outputs"
    nb = json.loads(ipynb.read_text(encoding="utf-8"))
    assert nb.get("metadata", {}).get("jupytext", {}).get("formats") == PAIRING, f"{ipynb.name}: pairing metadata"

    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    sources = ["".join(c["source"]).strip() for c in code]
    assert sources == _code_cells_of_percent_file(text), f"{ipynb.name} is out of sync with {path.name}"

    assert all(c.get("execution_count") is not None for c in code), f"{ipynb.name}: not every code cell was run"
    outputs = [o for c in code for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"], f"{ipynb.name} contains an error output"
    assert outputs, f"{ipynb.name} has no outputs"
    assert any("image/png" in o.get("data", {}) for o in outputs), f"{ipynb.name} has no figure"
