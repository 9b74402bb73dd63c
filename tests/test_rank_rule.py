"""One numerical-rank rule (``tolerance.rank_from_singular_values``), used by every module.

Two kinds of test: the helper gives the rank of matrices built with a known
rank, at scales from 1e-150 to 1e150 and with singular values just above and
below the threshold; and a source check that no module of ``icr_opt`` other
than ``tolerance.py`` counts singular values by hand.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import icr_opt
from icr_opt.backends.hull import _is_flat
from icr_opt.polytope import affine_rank as polytope_affine_rank
from icr_opt.tolerance import DEFAULT, affine_rank, numerical_rank, numerical_span, rank_from_singular_values

PACKAGE = Path(icr_opt.__file__).resolve().parent
RTOL = DEFAULT.rank_rtol


def _with_rank(rng, n: int, d: int, r: int, scale: float, spread: float = 1e3) -> np.ndarray:
    """An (n, d) matrix of rank exactly ``r`` in exact arithmetic: U diag(σ) Vᵀ, σ from ``scale`` down by ``spread``."""
    U = np.linalg.qr(rng.standard_normal((n, n)))[0][:, :r]
    V = np.linalg.qr(rng.standard_normal((d, d)))[0][:, :r]
    sigma = scale * np.geomspace(1.0, 1.0 / spread, r) if r else np.zeros(0)
    return (U * sigma) @ V.T


@pytest.mark.parametrize("scale", [1e-150, 1e-8, 1.0, 1e6, 1e150])
@pytest.mark.parametrize("n,d", [(12, 5), (4, 7), (30, 12)])
def test_rank_of_constructed_matrices_at_every_scale(scale, n, d):
    rng = np.random.default_rng(int(np.log10(scale)) % 1000 + n + d)
    for r in range(0, min(n, d) + 1):
        M = _with_rank(rng, n, d, r, scale)
        s = np.linalg.svd(M, compute_uv=False)
        assert rank_from_singular_values(s, RTOL) == r
        assert numerical_rank(M, RTOL) == r
        assert numerical_span(M, RTOL)[0] == r


def test_threshold_is_relative_to_the_largest_singular_value():
    for scale in (1e-100, 1.0, 1e100):
        above = np.array([1.0, 0.5, 2.0 * RTOL]) * scale
        below = np.array([1.0, 0.5, 0.5 * RTOL]) * scale
        assert rank_from_singular_values(above, RTOL) == 3
        assert rank_from_singular_values(below, RTOL) == 2
        # a stack decides each row by its own largest value
        stack = np.stack([above, below, np.zeros(3)])
        assert rank_from_singular_values(stack, RTOL).tolist() == [3, 2, 0]


def test_reference_floors_the_threshold():
    s = np.array([1e-3, 1e-4, 1e-11])
    assert rank_from_singular_values(s, RTOL) == 3            # 1e-11 > 1e-9 · 1e-3
    assert rank_from_singular_values(s, RTOL, reference=1.0) == 2   # not > 1e-9 · 1
    assert rank_from_singular_values(np.stack([s, s]), RTOL, reference=np.array([1e-3, 1.0])).tolist() == [3, 2]
    assert rank_from_singular_values(np.zeros(3), RTOL, reference=1.0) == 0


def test_empty_and_zero():
    assert rank_from_singular_values(np.zeros(0), RTOL) == 0
    assert rank_from_singular_values(np.zeros((4, 0)), RTOL).tolist() == [0] * 4
    assert numerical_rank(np.zeros((3, 4)), RTOL) == 0
    assert affine_rank(np.zeros((0, 3)), RTOL) == -1
    assert affine_rank(np.ones((5, 3)), RTOL) == 0


@pytest.mark.parametrize("scale", [1e-120, 1e-6, 1.0, 1e8, 1e120])
def test_affine_rank_of_points_on_flats(scale):
    rng = np.random.default_rng(7)
    d = 6
    for r in range(0, d + 1):
        # points on an r-dimensional affine flat through an offset point
        offset = scale * rng.standard_normal(d)
        X = offset + _with_rank(rng, 20, d, r, scale, spread=10.0)
        size = float(np.max(np.linalg.norm(X, axis=1)))
        assert affine_rank(X, RTOL, reference=size) == r
        if r:  # coincident points centre to rounding noise, of full rank relative to itself: hence reference
            assert affine_rank(X, RTOL) == r
            assert polytope_affine_rank(X, RTOL) == r
        assert _is_flat(X, DEFAULT) == (r < d)


def test_thin_spread_is_flat_against_the_points_size():
    # a slab 1e-12 thick, 1e-3 wide, 1 away from the origin: full rank on its own, flat against its size
    rng = np.random.default_rng(3)
    X = np.array([1.0, 0.0, 0.0]) + np.c_[1e-12 * rng.standard_normal(10), 1e-3 * rng.standard_normal((10, 2))]
    assert affine_rank(X, RTOL) == 3
    assert affine_rank(X, RTOL, reference=float(np.max(np.linalg.norm(X, axis=1)))) == 2
    assert _is_flat(X, DEFAULT)


# --------------------------------------------------------------------------
# source check: nobody counts singular values by hand
# --------------------------------------------------------------------------

_SPECTRAL_CALLS = {"svd", "svdvals", "dgesdd", "eigvalsh", "_singular_values"}


def _calls_spectral(node: ast.AST) -> bool:
    for sub in ast.walk(node):
        if isinstance(sub, ast.Call):
            f = sub.func
            name = f.attr if isinstance(f, ast.Attribute) else f.id if isinstance(f, ast.Name) else None
            if name in _SPECTRAL_CALLS:
                return True
    return False


def _names(node: ast.AST) -> set[str]:
    return {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}


def _picks_from(value: ast.AST, spectral: set[str]) -> bool:
    """``value`` is an element or slice of a spectral array (``s[-1]``, ``s[-1] if ... else 0.0``)."""
    if isinstance(value, ast.IfExp):
        return _picks_from(value.body, spectral) or _picks_from(value.orelse, spectral)
    return isinstance(value, ast.Subscript) and bool(_names(value.value) & spectral)


def _scopes(tree: ast.Module):
    """The module body and each function, every node in exactly one scope (nested functions apart)."""
    def own(node):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                continue
            yield child
            yield from own(child)
    yield list(own(tree))
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            yield list(own(fn))


def hand_counted_ranks(source: str) -> list[int]:
    """Line numbers of rank decisions made by hand in ``source``.

    Flags any call of ``matrix_rank``, and any comparison with singular (or
    eigen-) values on both sides (``s > rtol * s[0]``, ``smallest <= rtol *
    max(s[0], ...)``): the shape of a relative rank threshold.  Singular
    values are the names assigned, in the same function, from
    ``svd``/``dgesdd``/``eigvalsh`` calls, or picked from those
    (``smallest = s[-1]``).
    """
    tree = ast.parse(source)
    flagged = []
    for nodes in _scopes(tree):
        spectral: set[str] = set()
        assigns = [node for node in nodes if isinstance(node, ast.Assign)]
        while True:
            grown = set(spectral)
            for node in assigns:
                if _calls_spectral(node.value) or _picks_from(node.value, spectral):
                    for target in node.targets:
                        grown |= _names(target) - {"_"}
            if grown == spectral:
                break
            spectral = grown
        for node in nodes:
            if isinstance(node, ast.Call):
                f = node.func
                if (f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", None)) == "matrix_rank":
                    flagged.append(node.lineno)
            elif isinstance(node, ast.Compare):
                sides = [node.left, *node.comparators]
                if sum(bool(_names(side) & spectral) for side in sides) >= 2:
                    flagged.append(node.lineno)
    return sorted(set(flagged))


def test_the_source_check_catches_hand_counts():
    caught = [
        "s = np.linalg.svd(X, compute_uv=False)\nr = int(np.sum(s > 1e-9 * s[0]))\n",
        "_, sv, vt = np.linalg.svd(A)\nr = np.count_nonzero(sv > tol.rank_rtol * sv[:, :1])\n",
        "sm = np.linalg.svd(M, compute_uv=False)\nif sm[-1] <= rtol * max(sm[0], 1.0):\n    pass\n",
        "r = np.linalg.matrix_rank(X)\n",
        "ev = np.linalg.eigvalsh(G)\nok = ev[:, 0] > 1e-12 * ev[:, -1]\n",
        "s = np.linalg.svd(C, compute_uv=False)\nsmallest = s[-1] if s.size == 3 else 0.0\nflat = smallest <= r * s[0]\n",
    ]
    for src in caught:
        assert hand_counted_ranks(src), src
    fine = "s = np.linalg.svd(X, compute_uv=False)\nr = rank_from_singular_values(s, rtol)\nok = s[-1] > 0\n"
    assert hand_counted_ranks(fine) == []


def test_no_module_counts_singular_values_by_hand():
    found = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        if path.name == "tolerance.py" and path.parent == PACKAGE:
            continue
        lines = hand_counted_ranks(path.read_text(encoding="utf-8"))
        if lines:
            found[str(path.relative_to(PACKAGE))] = lines
    assert not found, f"rank decided by hand (use tolerance.rank_from_singular_values): {found}"
