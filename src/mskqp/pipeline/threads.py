"""One BLAS thread while mskqp computes.

mskqp's linear algebra is many small products and solves, batched over frames; a
multithreaded BLAS starts and synchronises threads for each of them and is several
times slower on them than one thread (measured: the five benchmark cases took 4×
the CPU time with OpenBLAS's threads). :func:`single_threaded` limits BLAS to one
thread for the duration of a call and restores the caller's setting afterwards.
"""

from __future__ import annotations

from contextlib import AbstractContextManager
from functools import cache

from threadpoolctl import ThreadpoolController


@cache
def _controller() -> ThreadpoolController:
    return ThreadpoolController()  # inspecting the loaded libraries is the costly part


def single_threaded() -> AbstractContextManager:
    """A context in which BLAS uses one thread."""
    return _controller().limit(limits=1, user_api="blas")
