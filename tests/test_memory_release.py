"""Freed heap pages go back to the system (glibc), where a live block above them pins the heap."""
import ctypes
import ctypes.util
import sys

import pytest

from dmvsnet.memory_release import can_release, release_free_memory


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise AssertionError("no VmRSS")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc_trim")
def test_freed_blocks_below_a_live_one_are_returned():
    assert can_release()
    libc = ctypes.CDLL(ctypes.util.find_library("c"))
    libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    size = 64 * 1024  # below glibc's mmap threshold: served from the heap
    blocks = [libc.malloc(size) for _ in range(2000)]  # 128 MB
    for b in blocks:
        ctypes.memset(b, 1, size)  # resident
    pin = libc.malloc(size)  # a live block above them: the heap's top cannot shrink past it
    for b in blocks:
        libc.free(b)
    before = _rss_mb()
    assert release_free_memory() is True
    after = _rss_mb()
    libc.free(pin)
    assert before - after > 64, (before, after)
