"""Arithmetic precision of inference: exact float32 (the default), or an opt-in reduced precision.

* ``fp32``: every layer in float32; the fast path gives the plain network's results to ~1e-6.
* ``bf16`` on the CPU: the fast path's convolutions (feature pyramid and the merged 3-D CNNs of the
  dual-branch network: nearly all the multiply-adds) run in bfloat16 on oneDNN's AMX kernels, several
  times faster there; warping, correlation, softmax, depth regression and confidence stay float32
  (so do the 3-D CNNs of the single-branch variants). Only offered where the CPU
  has AMX-BF16: elsewhere bfloat16 convolutions are emulated and slower than float32.
* ``bf16`` / ``fp16`` on CUDA: autocast.

Reduced precision is not exact: ``benchmarks/bench_predict.py --precision bf16`` prints the share of
pixels whose depth moves by more than 0.1 % and the fused cloud's accuracy beside the speed-up.
"""
from __future__ import annotations

import contextlib
import functools
from pathlib import Path

from dmvsnet.errors import DMVSNetError

PRECISIONS = ("fp32", "bf16", "fp16")


@functools.lru_cache(maxsize=1)
def cpu_has_amx_bf16() -> bool:
    """Whether this CPU has AMX with bfloat16 tiles (Linux: the ``amx_bf16`` flag of /proc/cpuinfo)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    return any(line.startswith("flags") and "amx_bf16" in line.split() for line in text.splitlines())


def check_precision(precision: str, device: str, fast: bool) -> None:
    """Raise one :class:`DMVSNetError` if ``precision`` cannot run on ``device`` (``cpu``, ``cuda[:N]``)."""
    if precision not in PRECISIONS:
        raise DMVSNetError(f"predict: precision must be one of {', '.join(PRECISIONS)}, got {precision!r}")
    if precision == "fp32" or str(device).startswith("cuda"):
        return
    if precision == "fp16":
        raise DMVSNetError("predict: precision fp16 runs on CUDA only; on the CPU use bf16 (with AMX) or "
                           "fp32")
    if not fast:
        raise DMVSNetError("predict: precision bf16 (also what --amp means on the CPU) runs in the fast "
                           "path; drop --no-fast")
    if not cpu_has_amx_bf16():
        raise DMVSNetError("predict: precision bf16 (also what --amp means on the CPU) needs a CPU with "
                           "AMX-BF16 (Intel Sapphire Rapids or later); this CPU has none, and emulated "
                           "bfloat16 is slower than fp32")


def autocast_for(precision: str, device):
    """The autocast context of ``precision`` on CUDA; none on the CPU (its bf16 path casts the 3-D CNNs
    itself, see :func:`~dmvsnet.model.inference_rewrite.prepare_for_inference`) or in fp32."""
    if precision == "fp32" or device.type != "cuda":
        return contextlib.nullcontext()
    import torch  # (this module is imported by the CLI's argument set-up, which stays light)

    return torch.autocast(device_type="cuda", dtype=torch.float16 if precision == "fp16" else torch.bfloat16)


__all__ = ["PRECISIONS", "cpu_has_amx_bf16", "check_precision", "autocast_for"]
