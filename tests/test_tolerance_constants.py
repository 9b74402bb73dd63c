"""Every numeric threshold of the library is a named constant in ``icr_opt/tolerance.py``.

Four checks: a source scan of every module of ``icr_opt`` for float
literals small enough to be a tolerance (below ``SMALL`` in magnitude), which
may appear in ``tolerance.py`` only; no other module defines a module-level
float constant, whatever its size (``MAX_CONDITION = 1e4`` is a threshold
too; counts, sizes and limits are ints and may stay with their code); every
module-level numeric constant of ``tolerance.py`` carries a ``#:`` comment
saying what it decides; and the constants that used to live in other
modules are still importable from there, as the very objects of
``tolerance.py``.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

import icr_opt
from icr_opt import tolerance

PACKAGE = Path(icr_opt.__file__).resolve().parent

#: A float literal this small in magnitude is a tolerance, a floor or a rounding guard: it belongs in tolerance.py.
SMALL = 1e-2

#: Small floats allowed inline: 0.0 (and -0.0) is an exact value (an initial sum, a lower bound, a
#: fill value), never a tolerance.  Every other float below SMALL is a threshold.
ALLOWED = {0.0}


def inline_small_floats(source: str) -> list[tuple[int, float]]:
    """``(line, value)`` of each float literal in ``source`` with ``0 < |value| < SMALL`` (not in ``ALLOWED``).

    Docstrings are strings, so numbers quoted in them are not float literals
    and are not reported; ``-1e-9`` is the literal ``1e-9`` under a minus.
    """
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Constant) and type(node.value) is float:
            if node.value not in ALLOWED and abs(node.value) < SMALL:
                found.append((node.lineno, node.value))
    return sorted(found)


def test_the_scan_catches_inline_tolerances():
    caught = [
        "ok = vol > 1e-9 * scale\n",
        "u = u / max(norm, 1e-300)\n",
        "x = np.allclose(a, b, atol=1e-9)\n",
        "good = d <= 1.0 - 1e-12\n",
        "if c < -1 + 1e-15:\n    pass\n",
        "EPS = 5e-3\n",
        "def f():\n    '''Docstring quoting 1e-9.'''\n    return g(x, tol=1e-7)\n",
    ]
    for src in caught:
        assert inline_small_floats(src), src
    fine = ("'''Module docstring: rtol 1e-9.'''\n"
            "x = 0.0\ny = 0.5 * a + 2.0\nz = np.clip(v, 0.01, 1.0)\nw = 1e3 * t\n"
            "from .tolerance import TINY\nu = u / max(norm, TINY)\n"
            "s = f'{value:.1e}'\n")
    assert inline_small_floats(fine) == []
    assert inline_small_floats("a = 1e-9\nb = 0.0\nc = -2e-14\n") == [(1, 1e-9), (3, 2e-14)]


def _outside_tolerance(scan) -> dict:
    """``scan(source)`` of every module of the package but tolerance.py: ``{module: its non-empty findings}``."""
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        if path != PACKAGE / "tolerance.py":
            hits = scan(path.read_text(encoding="utf-8"))
            if hits:
                found[str(path.relative_to(PACKAGE))] = hits
    return found


def test_no_module_but_tolerance_has_an_inline_tolerance():
    found = _outside_tolerance(inline_small_floats)
    assert not found, f"float thresholds written inline (name them in icr_opt/tolerance.py): {found}"


def float_constants(source: str) -> list[str]:
    """Module-level names bound to a float literal (or a tuple of them) in ``source``: thresholds of any size."""
    found = []
    for node in ast.parse(source).body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)) and node.value is not None:
            try:
                value = ast.literal_eval(node.value)
            except ValueError:
                continue
            values = value if isinstance(value, tuple) else (value,)
            if values and any(type(v) is float for v in values):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                found += [t.id for t in targets if isinstance(t, ast.Name)]
    return found


def test_the_constant_scan_catches_float_constants():
    assert float_constants("SCREEN_RELAX = 0.3\nMAX_CONDITION = 1e4\nSTEPS = (0.0, 1e2)\n") == [
        "SCREEN_RELAX", "MAX_CONDITION", "STEPS"]
    assert float_constants("MAX_ITER = 200\nNAME = 'conic'\nRULES = ('a', 'b')\n_BITS = 2.0 ** np.arange(53)\n") == []


def test_no_module_but_tolerance_defines_a_float_constant():
    # counts, sizes and limits (ints) may live with their code; a float constant is a threshold, large or small
    found = _outside_tolerance(float_constants)
    assert not found, f"float constants outside icr_opt/tolerance.py: {found}"


def _numeric_constants(tree: ast.Module):
    """Module-level ``NAME = <number or tuple of numbers>`` assignments: ``(name, lineno)``."""
    for node in tree.body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if node.value is None:
                continue
            try:
                value = ast.literal_eval(node.value)
            except ValueError:
                continue
            numbers = value if isinstance(value, tuple) else (value,)
            if numbers and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in numbers):
                for t in targets:
                    if isinstance(t, ast.Name) and t.id.isupper():
                        yield t.id, node.lineno


def test_every_constant_of_tolerance_says_what_it_decides():
    source = (PACKAGE / "tolerance.py").read_text(encoding="utf-8")
    lines = source.splitlines()
    undocumented = []
    names = []
    for name, lineno in _numeric_constants(ast.parse(source)):
        names.append(name)
        # the line right above the assignment ends a "#:" doc comment (Sphinx's form for module attributes)
        if not (lineno >= 2 and lines[lineno - 2].startswith("#:")):
            undocumented.append(name)
    assert len(names) >= 60, names          # the constants are really here
    assert not undocumented, f"constants without a '#:' comment in tolerance.py: {undocumented}"
    assert len(set(names)) == len(names), "a constant is assigned twice"
    for name in names:
        assert name in tolerance.__all__, f"{name} is not exported by icr_opt.tolerance"


#: Constants that moved into tolerance.py and are still read from their old modules (tests, docs, users).
OLD_HOMES = {
    "icr_opt.batch": ["SCREEN_GAP", "SCREEN_RIDGE", "SCREEN_DEPTH", "SCREEN_RELAX", "RECHECK_BAND",
                      "DUAL_NORM_MAX", "BASIS_GAP", "ZERO_RTOL", "LEAN_QHULL_POINTS_PER_DIM"],
    "icr_opt.batch_hull": ["WOLFE_TOL", "WOLFE_ZERO", "MIN_DISTANCE", "MAX_CONDITION", "FLAT_CLEAR",
                           "SUPPORT_RTOL", "ROUNDING_WIDTH", "SIGN_RTOL", "AFFINE_RCOND", "AFFINE_ROUNDING",
                           "AGREE_RTOL"],
    "icr_opt.certificates": ["SIMPLEX_TOL", "POLISH_TOL"],
    "icr_opt.icr": ["RESULT_RTOL", "WHOLE_LINK_BELOW"],
    "icr_opt.backends.conic.quality": ["HULL_EPS", "MERGE_STEPS"],
    "icr_opt.three_d.conic": ["QUALITY_REL_GAP"],
    "icr_opt.model": ["MAX_MAGNITUDE"],
    "icr_opt.cli": ["SNAP_WARN_FRACTION"],
}


@pytest.mark.parametrize("module", sorted(OLD_HOMES))
def test_moved_constants_still_resolve_from_their_old_modules(module):
    mod = importlib.import_module(module)
    for name in OLD_HOMES[module]:
        assert getattr(mod, name) is getattr(tolerance, name), f"{module}.{name}"


def test_tolerance_imports_no_project_module_at_import_time():
    # tolerance.py sits below every other module: a top-level import of the project would be circular
    tree = ast.parse((PACKAGE / "tolerance.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.ImportFrom):
            assert node.level == 0 and node.module.split(".")[0] in {"__future__", "dataclasses", "numpy", "scipy"}
        elif isinstance(node, ast.Import):
            assert all(a.name.split(".")[0] in {"numpy", "scipy", "math"} for a in node.names)
