"""BLAS threads around small dense products.

The zone tests and the batch screens multiply small matrices (a few hundred
rows by ``d ≤ 20`` columns).  A threaded BLAS (OpenBLAS, MKL) splits such a
product over every core; on a loaded machine the threads wait for each
other and a call that takes 2 ms alone takes 15–90 ms
(``benchmarks/report.md``).  :func:`blas_threads` limits the BLAS pools
for the duration of a ``with`` block and restores them after it, so the
library changes no process-wide setting: the answers are the same (the
products are split by output blocks, each entry is computed alike), only
the threads differ.

It needs ``threadpoolctl`` (``pip install "icr_opt[threads]"``); without
it the block runs as it would anyway.  :func:`blas_threads` with
``None`` does nothing.
"""

from __future__ import annotations

import threading
from contextlib import AbstractContextManager, nullcontext

__all__ = ["SMALL_PRODUCT_THREADS", "THREADED_PRODUCT_SIZE", "blas_threads"]

#: BLAS threads for the small products of the zone tests and of batch certification.
SMALL_PRODUCT_THREADS = 1

_lock = threading.Lock()
_controller: list = []  # [ThreadpoolController] once made, [None] when threadpoolctl is missing


def _get_controller():
    with _lock:
        if not _controller:
            try:
                from threadpoolctl import ThreadpoolController
            except ImportError:
                _controller.append(None)
            else:
                _controller.append(ThreadpoolController())  # finds the loaded BLAS libraries once (about 1 ms)
        return _controller[0]


_SMALL = object()


#: Products of at most this many multiply-adds (``m · n · k``) run on one thread in OpenBLAS anyway
#: (its ``GEMM_MULTITHREAD_THRESHOLD · SMP_THRESHOLD_MIN``): :func:`blas_threads` leaves them alone.
THREADED_PRODUCT_SIZE = 262_144


def blas_threads(n: int | None = _SMALL, *, size: int | None = None) -> AbstractContextManager:
    """A context manager: inside it, the BLAS libraries use at most ``n`` threads.

    The libraries are those loaded at the first call (numpy's, and scipy's
    once ``scipy.linalg`` is imported, as ``import icr_opt`` does).

    ``n`` defaults to :data:`SMALL_PRODUCT_THREADS` (read at the call);
    ``None`` (or a missing ``threadpoolctl``): a block that changes nothing.
    ``size``, the multiply-adds of the block's product: at most
    :data:`THREADED_PRODUCT_SIZE` also changes nothing (that product is not
    threaded).  Entering costs about 30 µs.  The limit holds for the whole
    process while the block runs (BLAS pools are per process), so blocks in
    concurrent threads should ask for the same ``n``.
    """
    if n is _SMALL:
        n = SMALL_PRODUCT_THREADS
    if n is None or (size is not None and size <= THREADED_PRODUCT_SIZE):
        return nullcontext()
    controller = _get_controller()
    if controller is None:
        return nullcontext()
    return controller.limit(limits=int(n), user_api="blas")
