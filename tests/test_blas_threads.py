"""icr_opt.threads: BLAS limited inside a block, restored after it; same zone masks either way."""

from __future__ import annotations

import numpy as np
import pytest

from icr_opt.icr_zones import primitive_zone_masks
from icr_opt.threads import blas_threads


def _blas_threads():
    threadpoolctl = pytest.importorskip("threadpoolctl")
    return [i["num_threads"] for i in threadpoolctl.threadpool_info() if i["user_api"] == "blas"]


def test_blas_threads_limits_inside_the_block_and_restores_after():
    before = _blas_threads()
    with blas_threads(1):
        assert all(n == 1 for n in _blas_threads())
    assert _blas_threads() == before
    with blas_threads(None):
        assert _blas_threads() == before


def test_zone_masks_are_the_same_with_one_thread_or_many():
    rng = np.random.default_rng(3)
    prims = rng.normal(size=(400, 2, 6))
    zones = [[rng.normal(size=(r, 6)) for r in (5, 9, 3)], [rng.normal(size=(7, 6))]]
    with blas_threads(1):
        one = primitive_zone_masks(prims, zones, -1.5)
    with blas_threads(None):
        many = primitive_zone_masks(prims, zones, -1.5)
    assert one.shape == (400, 2) and one.any() and not one.all()
    assert np.array_equal(one, many)


def test_a_product_blas_would_not_thread_is_left_alone():
    before = _blas_threads()
    with blas_threads(1, size=1000):
        assert _blas_threads() == before
