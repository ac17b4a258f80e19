"""Thread counts changed for a block and restored after it, so that a library call or a benchmark run in-process
leaves its caller's settings as they were."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager


@contextmanager
def _restored(get: Callable[[], int], set_: Callable[[int], None], n: int) -> Iterator[None]:
    before = get()
    set_(n)
    try:
        yield
    finally:
        set_(before)


def torch_threads(n: int):
    """torch's intra-op threads at `n` inside the block."""
    import torch

    return _restored(torch.get_num_threads, torch.set_num_threads, n)


def faiss_threads(n: int):
    """faiss's OpenMP threads at `n` inside the block."""
    import faiss

    return _restored(faiss.omp_get_max_threads, faiss.omp_set_num_threads, n)


@contextmanager
def single_threaded() -> Iterator[None]:
    """Every native thread pool loaded (the BLAS of numpy and of faiss, the OpenMP of faiss and of torch) at one
    thread inside the block, for results that do not depend on the thread count; usable as a decorator."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        yield
