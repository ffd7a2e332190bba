"""Large blocks go back to the system when freed once the threshold is fixed (glibc)."""
import platform
import subprocess
import sys

import pytest

pytestmark = pytest.mark.skipif(platform.libc_ver()[0] != "glibc", reason="glibc's allocator setting")

# 8 MB tensors between small long-lived ones, after a 16 MB one was freed (glibc's threshold then
# rises past 8 MB, so by default they come from the heap and their pages stay when they are freed)
_PATTERN = """
import sys, torch
from dmvsnet.allocator import return_large_blocks
def rss():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
if sys.argv[1] == "fixed":
    assert return_large_blocks()
t = torch.ones(4 << 20)
del t
base = rss()
blocks, pins = [], []
for _ in range(40):
    blocks.append(torch.ones(2 << 20))
    pins.append(torch.ones(1000))
held = rss() - base
del blocks
print(held, rss() - base)
"""


def _held_and_kept(mode: str):
    out = subprocess.run([sys.executable, "-c", _PATTERN, mode], capture_output=True, text=True, check=True)
    return [float(v) for v in out.stdout.split()]


def test_freed_large_tensors_leave_the_resident_set_only_with_the_fixed_threshold():
    held, kept = _held_and_kept("default")
    assert held > 300 and kept > 250  # the default keeps the pages of freed heap blocks
    held, kept = _held_and_kept("fixed")
    assert held > 300 and kept < 20
