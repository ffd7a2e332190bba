"""Thread count of the compiled (numba) loops: the one torch uses, so ``--threads`` governs both."""
from __future__ import annotations

import contextlib
import sys
from typing import Iterator, Optional

import numba


@contextlib.contextmanager
def compiled_threads(threads: Optional[int] = None) -> Iterator[int]:
    """Run the enclosed numba-parallel calls on ``threads`` threads (default: torch's thread count if
    torch is loaded, else numba's default), capped at the threads numba started with."""
    if threads is None and "torch" in sys.modules:
        threads = sys.modules["torch"].get_num_threads()
    previous = numba.get_num_threads()
    n = max(1, min(threads or previous, numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(n)
    try:
        yield n
    finally:
        numba.set_num_threads(previous)


__all__ = ["compiled_threads"]
