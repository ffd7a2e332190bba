"""Large blocks straight from the system and back to it: the C allocator's setting for inference.

PyTorch's CPU tensors come from the C library's ``malloc``. glibc serves a block from its heap unless
it is larger than a threshold that rises, by default, to the size of every mmapped block freed (up to
32 MB). A prediction frees and allocates blocks of a few to a few hundred MB all along, so after the
first stage most of them come from the heap, and a heap with live blocks between free ones keeps its
pages: the resident set then grows far beyond the tensors alive (1152x864, 5 views: a peak of 1.7-1.8 GB
resident for 1.1 GB of live blocks). A fixed threshold of a few MB sends every large tensor to
``mmap`` and returns it when freed, so the resident peak is what is alive (1.17 GB there), at the
price of page faults when a block is first written (measured: within the noise of a prediction's
time; with transparent huge pages, ``GLIBC_TUNABLES=glibc.malloc.hugetlb=1`` in the environment, the
faults fall tenfold).

This changes the whole process's allocator, so it is done where a prediction is prepared
(:func:`dmvsnet.model.fast.prepare_for_inference`), once, and only on glibc.
"""
from __future__ import annotations

import ctypes
import logging
import platform

logger = logging.getLogger(__name__)

MMAP_THRESHOLD = 4 * 2 ** 20  # bytes: blocks from this size are mapped, and unmapped when freed
_M_MMAP_THRESHOLD = -3  # mallopt's parameter number (malloc.h)
_done = False


def return_large_blocks(threshold: int = MMAP_THRESHOLD) -> bool:
    """Fix glibc's mmap threshold at ``threshold`` bytes (once per process); False where the C library
    is not glibc or refuses."""
    global _done
    if _done:
        return True
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    try:
        ok = bool(ctypes.CDLL(None).mallopt(_M_MMAP_THRESHOLD, int(threshold)))
    except (OSError, AttributeError):
        return False
    _done = ok
    logger.debug("glibc mmap threshold fixed at %d bytes: %s", threshold, ok)
    return ok


__all__ = ["MMAP_THRESHOLD", "return_large_blocks"]
