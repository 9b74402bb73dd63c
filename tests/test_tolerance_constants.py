"""Every numeric tolerance of the library is a named constant in ``icr_opt/tolerance.py``, and only tolerances are.

A *tolerance* is a float threshold that compares a computed number with
another (a relative cutoff, a rounding allowance, a solver floor, a band).
The rule, checked by a source scan of every module of ``icr_opt``:

* a float literal small enough to be a tolerance (below ``SMALL`` in
  magnitude) appears in ``tolerance.py`` only;
* no other module defines a module-level float constant, whatever its size
  (``MAX_CONDITION = 1e4`` is a threshold too; counts, sizes and limits are
  ints and may stay with their code);
* the one exception to both is ``NON_TOLERANCES``: an explicit list, per
  module, of the named float constants that are *not* tolerances
  (performance switches and proposals that choose a faster path or a
  starting guess, the optimizer's search parameters, the figures' floors).
  Each lives in the module that uses it, as ``NAME = <literal>`` with a
  ``#:`` comment; a small float anywhere else in that module is still
  refused.  Adding a name here is a decision a reviewer sees: it says the
  number decides no comparison of a computed value.

Also: every module-level numeric constant of ``tolerance.py`` carries a
``#:`` comment saying what it decides; and the tolerances that used to live
in other modules are still importable from there, as the very objects of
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


#: The named float constants that are not tolerances, per module (path relative to the package), with what they
#: are.  Nothing else outside tolerance.py may be a float constant or a small float literal.
NON_TOLERANCES = {
    "batch_screen.py": {
        "SCREEN_RIDGE": "proposal: ridge of the non-FC test's least-squares start (checked by SCREEN_GAP afterwards)",
        "SCREEN_DEPTH": "proposal: the depth each relaxation step of the non-FC test aims at",
        "SCREEN_RELAX": "proposal: the step length of those relaxation steps",
    },
    "plotting.py": {
        "PLOT_MIN_WIDTH": "figure floor: smallest width used for the aspect ratio",
    },
    "plotting_mesh.py": {
        "PLOT_MIN_BOX": "figure floor: smallest axis extent, relative to the object's size",
    },
    "surface_samples.py": {
        "LINK_RADIUS": "model parameter: the radius, in sample spacings, within which samples are neighbours",
    },
    "urdf.py": {
        "DEFAULT_FRICTION": "model parameter: the friction coefficient of a URDF object when none is given",
    },
}

#: The integer non-tolerances that were moved out of tolerance.py (ints may stay with their code anyway; these are
#: checked to resolve from their homes and to be gone from tolerance.py).
MOVED_INTS = {
    "icr.py": ["WHOLE_LINK_BELOW"],
    "backends/hull_many.py": ["LEAN_QHULL_POINTS_PER_DIM"],
    "optimize.py": ["OPTIMIZE_STALE_PER_CONTACT", "OPTIMIZE_SCREEN_STARTS", "OPTIMIZE_PROBE_EVERY"],
}


def _named_values(tree: ast.Module, names) -> set[int]:
    """``id`` of the value node of each module-level ``NAME = <value>`` whose targets are all in ``names``."""
    ids = set()
    for node in tree.body:
        if isinstance(node, (ast.Assign, ast.AnnAssign)) and node.value is not None:
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            if targets and all(isinstance(t, ast.Name) and t.id in names for t in targets):
                ids |= {id(sub) for sub in ast.walk(node.value)}
    return ids


def inline_small_floats(source: str, non_tolerances=()) -> list[tuple[int, float]]:
    """``(line, value)`` of each float literal in ``source`` with ``0 < |value| < SMALL`` (not in ``ALLOWED``).

    Docstrings are strings, so numbers quoted in them are not float literals
    and are not reported; ``-1e-9`` is the literal ``1e-9`` under a minus.
    The value of a module-level ``NAME = ...`` with ``NAME`` in
    ``non_tolerances`` is not reported (and nothing else is spared).
    """
    tree = ast.parse(source)
    spared = _named_values(tree, set(non_tolerances))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and type(node.value) is float and id(node) not in spared:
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


def test_the_non_tolerance_list_spares_only_its_own_assignments():
    src = "#: a figure's floor\nPLOT_MIN = 1e-12\nEPS = 1e-9\ndef f(x):\n    return x > 1e-9\n"
    assert inline_small_floats(src, {"PLOT_MIN"}) == [(3, 1e-9), (5, 1e-9)]
    # a listed name spares its module-level assignment only: the same name in a function, or a tuple target, is
    # still a literal tolerance
    assert inline_small_floats("def f():\n    PLOT_MIN = 1e-12\n", {"PLOT_MIN"}) == [(2, 1e-12)]
    assert inline_small_floats("PLOT_MIN, EPS = 1e-12, 1e-9\n", {"PLOT_MIN"}) == [(1, 1e-12), (1, 1e-9)]
    assert float_constants("PLOT_MIN = 1e-12\nEPS = 1e-9\n") == ["PLOT_MIN", "EPS"]


def _outside_tolerance(scan) -> dict:
    """``scan(source, module)`` of every module of the package but tolerance.py: ``{module: its non-empty findings}``.

    ``module`` is the path relative to the package, with ``/`` separators (the keys of ``NON_TOLERANCES``).
    """
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        if path != PACKAGE / "tolerance.py":
            module = path.relative_to(PACKAGE).as_posix()
            hits = scan(path.read_text(encoding="utf-8"), module)
            if hits:
                found[module] = hits
    return found


def test_no_module_but_tolerance_has_an_inline_tolerance():
    found = _outside_tolerance(lambda src, module: inline_small_floats(src, NON_TOLERANCES.get(module, ())))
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
    # counts, sizes and limits (ints) may live with their code; a float constant is a threshold, large or small,
    # unless NON_TOLERANCES names it as something else
    found = _outside_tolerance(
        lambda src, module: [n for n in float_constants(src) if n not in NON_TOLERANCES.get(module, {})])
    assert not found, f"float constants outside icr_opt/tolerance.py: {found}"


def _home(module: str):
    return importlib.import_module("icr_opt." + module.removesuffix(".py").replace("/", "."))


@pytest.mark.parametrize("module", sorted(set(NON_TOLERANCES) | set(MOVED_INTS)))
def test_non_tolerances_live_with_their_code(module):
    # each listed name is really a documented module-level constant of its home, and not a name of tolerance.py
    # (so the list cannot hide a tolerance defined twice, nor outlive the constant it excuses)
    source = (PACKAGE / module).read_text(encoding="utf-8")
    lines = source.splitlines()
    defined = dict(_numeric_constants(ast.parse(source)))
    mod = _home(module)
    for name in [*NON_TOLERANCES.get(module, {}), *MOVED_INTS.get(module, [])]:
        assert name in defined, f"{module} defines no numeric constant {name}"
        assert lines[defined[name] - 2].startswith("#:"), f"{module}.{name} has no '#:' comment"
        assert isinstance(getattr(mod, name), (int, float))
        assert not hasattr(tolerance, name), f"{name} is both in {module} and in tolerance.py"
    for name in NON_TOLERANCES.get(module, {}):
        assert type(getattr(mod, name)) is float, f"{module}.{name} is listed as a float non-tolerance"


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
    assert len(names) >= 50, names          # the tolerances are really here (53 when the non-tolerances moved out)
    assert not undocumented, f"constants without a '#:' comment in tolerance.py: {undocumented}"
    assert len(set(names)) == len(names), "a constant is assigned twice"
    for name in names:
        assert name in tolerance.__all__, f"{name} is not exported by icr_opt.tolerance"


#: Constants that moved into tolerance.py and are still read from their old modules (tests, docs, users).
OLD_HOMES = {
    "icr_opt.batch": ["SCREEN_GAP", "RECHECK_BAND", "DUAL_NORM_MAX", "BASIS_GAP", "ZERO_RTOL"],
    "icr_opt.batch_hull": ["WOLFE_TOL", "WOLFE_ZERO", "MIN_DISTANCE", "MAX_CONDITION", "FLAT_CLEAR",
                           "SUPPORT_RTOL", "ROUNDING_WIDTH", "SIGN_RTOL", "AFFINE_RCOND", "AFFINE_ROUNDING",
                           "AGREE_RTOL"],
    "icr_opt.certificates": ["SIMPLEX_TOL", "POLISH_TOL"],
    "icr_opt.icr": ["RESULT_RTOL"],
    "icr_opt.backends.conic.quality": ["HULL_EPS", "MERGE_STEPS"],
    "icr_opt.backends.conic.circular": ["QUALITY_REL_GAP"],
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
