"""BLAS on one thread for small dense work, cheaply.

On a machine whose cores are busy, a multi-threaded BLAS (OpenBLAS) spends far longer waiting for
its threads than computing on small matrices: a matrix exponential of order 82 took 0.3 s with two
threads beside another process and 4 ms on one. :func:`one_thread` limits the BLAS libraries to
one thread for the duration of a block; the libraries are found once (threadpoolctl, the ``fast``
extra) and each switch is a direct library call (microseconds). Without threadpoolctl it does
nothing.
"""

from __future__ import annotations

import contextlib

_LIBS: list | None = None


def _blas_libraries() -> list:
    global _LIBS
    if _LIBS is None:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:
            _LIBS = []
        else:
            _LIBS = [lib for lib in ThreadpoolController().lib_controllers if lib.user_api == "blas"]
    return _LIBS


@contextlib.contextmanager
def one_thread():
    """Run the block with every BLAS library limited to one thread (restored afterwards)."""
    libs = _blas_libraries()
    saved = [lib.num_threads for lib in libs]
    try:
        for lib in libs:
            lib.set_num_threads(1)
        yield
    finally:
        for lib, n in zip(libs, saved):
            lib.set_num_threads(n)
