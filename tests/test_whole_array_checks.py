"""Loading checks arrays as arrays; only a bad one is walked, so its error names the first bad entry as before."""

from __future__ import annotations

import numpy as np
import pytest

from icr_opt.errors import InputError
from icr_opt.io import object_from_dict
from icr_opt.io.fields import _pair, _pairs


def _walked(v, where="links[0].points"):
    """The element-by-element reading (the reference the array checks must agree with)."""
    return np.array([_pair(p, "f.json", f"{where}[{i}]", "points") for i, p in enumerate(v)], dtype=float)


def test_a_good_list_of_pairs_reads_as_the_walk_reads_it():
    rng = np.random.default_rng(0)
    v = rng.normal(size=(500, 2)).tolist() + [[1, 2], [0, -3], [1e11, -1e11]]
    got = _pairs(v, "f.json", "links[0].points", "points")
    assert got.dtype == float and got.shape == (503, 2)
    assert np.array_equal(got, _walked(v))


@pytest.mark.parametrize("bad, field, words", [
    (True, "links[0].points[7][1]", "must be a number, got true"),
    ("1.5", "links[0].points[7][1]", 'must be a number, got "1.5"'),
    (None, "links[0].points[7][1]", "must be a number, got null"),
    (float("nan"), "links[0].points[7][1]", "must be finite"),
    (float("inf"), "links[0].points[7][1]", "must be finite"),
    (10 ** 400, "links[0].points[7][1]", "too large"),
    (1e300, "links[0].points[7][1]", "in magnitude"),
    ([1.0], "links[0].points[7][1]", "must be a number"),
])
def test_the_first_bad_entry_is_named_as_the_walk_names_it(bad, field, words):
    circle = [[float(np.cos(t)), float(np.sin(t))] for t in np.linspace(0, 6, 40)]
    pts = [list(p) for p in circle]
    pts[7] = [pts[7][0], bad]
    pts[20] = [True, 0.0]  # a later bad entry: not the one named
    data = {"friction": 0.5, "links": [{"points": pts, "normals": [[-x, -y] for x, y in circle]}]}
    with pytest.raises(InputError) as exc:
        object_from_dict(data, "f.json")
    assert exc.value.field == field and words in str(exc.value)
    with pytest.raises(InputError) as ref:
        _walked(pts)
    assert str(ref.value) == str(exc.value)


@pytest.mark.parametrize("row, words", [([1.0, 2.0, 3.0], "must be a pair"), ("ab", "must be a pair"),
                                        ([], "must be a pair")])
def test_a_row_that_is_not_a_pair_is_named(row, words):
    pts = [[float(i), 0.0] for i in range(10)]
    pts[4] = row
    with pytest.raises(InputError) as exc:
        _pairs(pts, "f.json", "links[0].points", "points")
    assert exc.value.field == "links[0].points[4]" and words in str(exc.value)
