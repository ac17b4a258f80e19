"""Keep freed memory in the process during training (glibc's malloc settings).

A training step allocates and frees the same tens of megabytes of activations, losses and gradients every
step. glibc hands blocks above its mmap threshold back to the system when they are freed, so each step
touched fresh pages again: ~11,000 page faults per train-day step at 64x128, batch 8 (0.03 s of system time
and the zeroing of ~45 MB), and the first pass over each new buffer ran several times slower than the next
(docs/benchmarks.md, issue 25). Raising the mmap and trim thresholds keeps those blocks in the heap for
reuse. The arithmetic is untouched; the process keeps its peak memory until it exits.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools

M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # glibc's malloc.h
KEEP_BYTES = 1 << 30


@functools.cache
def keep_freed_memory() -> bool:
    """Raise glibc's mmap and trim thresholds to 1 GiB (once per process); False where the C library is not
    glibc or refuses."""
    name = ctypes.util.find_library("c")
    try:
        mallopt = ctypes.CDLL(name).mallopt
    except (OSError, AttributeError, TypeError):
        return False
    return all(mallopt(option, KEEP_BYTES) == 1 for option in (M_MMAP_THRESHOLD, M_TRIM_THRESHOLD))
