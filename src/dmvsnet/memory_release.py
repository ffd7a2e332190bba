"""Handing freed heap memory back to the system between the large steps of a prediction.

glibc serves allocations below its mmap threshold (which grows to 32 MB as large blocks are freed)
from the heap, and keeps the pages of freed blocks that lie between live ones. A prediction frees and
allocates tens of MB-sized maps per layer, so without this its resident set grows well past the
tensors alive at any moment (at 1152x864: ~1.8 GB resident for ~1.1 GB of tensors). ``malloc_trim``
returns those pages (``MADV_DONTNEED`` on whole free pages anywhere in the heap). A prediction calls it
before each 3-D CNN (six times), when the features and the cost volume of the pass are built and
their temporaries freed: a heap walk and the pages the next layers touch again.
"""
from __future__ import annotations

import ctypes
import ctypes.util
import logging
from typing import Callable, Optional

log = logging.getLogger(__name__)


def _load_trim() -> Optional[Callable[[int], int]]:
    name = ctypes.util.find_library("c")
    if not name:
        return None
    try:
        trim = ctypes.CDLL(name).malloc_trim  # glibc only; musl and other platforms lack it
    except (OSError, AttributeError):
        return None
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    return trim


_TRIM = _load_trim()


def release_free_memory() -> bool:
    """Return the heap's free pages to the system (glibc); False where the C library cannot."""
    if _TRIM is None:
        return False
    return bool(_TRIM(0))


def can_release() -> bool:
    """Whether :func:`release_free_memory` does anything on this platform."""
    return _TRIM is not None


__all__ = ["release_free_memory", "can_release"]
