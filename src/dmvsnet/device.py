"""The one rule for a device name: ``cpu``, ``cuda`` or ``cuda:N``, everywhere a device is given.

:func:`check_device` is the spelling alone (options structs check it at construction, on machines
that may have no GPU); :func:`torch_device` adds whether this machine can run it, for the commands
that are about to.
"""
from __future__ import annotations

import re
from typing import TYPE_CHECKING

from dmvsnet.errors import DMVSNetError

if TYPE_CHECKING:  # (imported lazily: options modules load with the CLI's argument set-up, without torch)
    import torch

DEVICE_PATTERN = re.compile(r"cpu|cuda(:\d+)?")
DEVICE_CHOICES = "cpu, cuda or cuda:N"


def check_device(value: object, name: str = "device") -> str:
    """``value`` as a device name; raise :class:`DMVSNetError` naming ``name`` unless it is one of
    :data:`DEVICE_CHOICES`."""
    if not DEVICE_PATTERN.fullmatch(str(value)):
        raise DMVSNetError(f"{name} must be {DEVICE_CHOICES}, got {value!r}")
    return str(value)


def torch_device(value: object, name: str = "--device") -> "torch.device":
    """The :class:`torch.device` of ``value`` (see :func:`check_device`), refused where this machine
    cannot run it: no CUDA in this PyTorch build, or no GPU of that number."""
    import torch

    device = torch.device(check_device(value, name))
    if device.type != "cuda":
        return device
    if not torch.cuda.is_available():
        raise DMVSNetError(f"{name} {value}: CUDA is not available in this PyTorch build "
                           "(install a CUDA build of PyTorch, or use cpu)")
    count = torch.cuda.device_count()
    if device.index is not None and device.index >= count:
        raise DMVSNetError(f"{name} {value}: this machine has {count} GPU(s), numbered from 0")
    return device


__all__ = ["DEVICE_CHOICES", "DEVICE_PATTERN", "check_device", "torch_device"]
