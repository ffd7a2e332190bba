"""Keeping a scene's adaptation to the memory of one step.

What a step holds is its autograd graph, freed by its backward pass; nothing is kept from one step to
the next but the weights and Adam's two moments. The resident size still grew step by step (docs/adaptation.md
has the figures): glibc's allocator keeps the freed graph's pages in
its heaps and, as the next step's tensors come in other sizes and orders, takes new pages beside the
fragmented ones. :func:`release_freed_memory` hands them back after each step.

The graph itself is mostly the 3-D regularisers' activations. With
:func:`recomputed_regularisers` each regulariser keeps only its input volume and recomputes its
activations during the backward pass, one regulariser at a time.
"""
from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import functools
import sys
from typing import Iterator, Optional

import torch
from torch.utils.checkpoint import checkpoint

from dmvsnet.model.regularization import CostRegNet3d, RefineRegNet


@functools.lru_cache(maxsize=1)
def _malloc_trim() -> Optional[ctypes._CFuncPtr]:
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        return libc.malloc_trim
    except (OSError, AttributeError):  # not glibc (musl has no malloc_trim)
        return None


def release_freed_memory() -> None:
    """Return the heap pages that freed tensors left behind to the system (glibc's ``malloc_trim``;
    nothing elsewhere)."""
    trim = _malloc_trim()
    if trim is not None:
        trim(0)


def resident_mb() -> float:
    """The process's resident memory now, in MiB (Linux; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            pages = int(f.read().split()[1])
    except OSError:
        return 0.0
    import resource
    return pages * resource.getpagesize() / 2 ** 20


@contextlib.contextmanager
def recomputed_regularisers(model: torch.nn.Module, enabled: bool = True) -> Iterator[None]:
    """Within the block each 3-D regulariser of ``model`` (every ``CostRegNet3d`` and
    ``RefineRegNet``) runs under activation checkpointing: its forward pass keeps only its input, and
    the backward pass recomputes the rest. BatchNorm is in eval mode during adaptation, so the
    recomputation gives the same activations. The modules are as they were after the block (their
    ``state_dict`` is never touched)."""
    if not enabled:
        yield
        return
    patched = [m for m in model.modules() if isinstance(m, (CostRegNet3d, RefineRegNet))]

    def recomputing(forward):
        def run(x: torch.Tensor) -> torch.Tensor:
            if not torch.is_grad_enabled():
                return forward(x)
            return checkpoint(forward, x, use_reentrant=False)
        return run

    for m in patched:
        m.forward = recomputing(m.forward)  # an instance attribute, shadowing the class's forward
    try:
        yield
    finally:
        for m in patched:
            del m.forward


__all__ = ["release_freed_memory", "resident_mb", "recomputed_regularisers"]
