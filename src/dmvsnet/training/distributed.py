"""Process-group set-up for ``torchrun`` (NCCL on GPUs, Gloo on CPU), model wrapping and the few
collectives the training loop needs. A plain ``python`` run is a world of one and needs none of it."""
from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from typing import Any, List, Optional, Tuple

import torch
import torch.distributed as dist
import torch.nn as nn

from dmvsnet.device import torch_device
from dmvsnet.errors import DMVSNetError

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class DistEnv:
    """This process's place in the run; ``device`` is where it computes."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    device: torch.device = torch.device("cpu")

    @property
    def distributed(self) -> bool:
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


def _env_int(name: str, default: int) -> int:
    value = os.environ.get(name)
    if value is None:
        return default
    try:
        return int(value)
    except ValueError:
        raise DMVSNetError(f"environment variable {name}={value!r} is not an integer") from None


def init_distributed(device: Optional[str] = None) -> DistEnv:
    """Join the process group ``torchrun`` describes in the environment (RANK, WORLD_SIZE, LOCAL_RANK,
    MASTER_ADDR, MASTER_PORT); without WORLD_SIZE > 1, a single process.

    Args:
        device: ``cpu``, ``cuda``, ``cuda:N`` (one process on GPU N) or None (CUDA when available).
            NCCL is used on CUDA, Gloo on CPU.
    """
    chosen = None if device is None else torch_device(device, "device")
    use_cuda = torch.cuda.is_available() if chosen is None else chosen.type == "cuda"
    world = _env_int("WORLD_SIZE", 1)
    rank, local_rank = _env_int("RANK", 0), _env_int("LOCAL_RANK", 0)
    if use_cuda:
        index = None if chosen is None else chosen.index
        if index is not None and world > 1:
            raise DMVSNetError(f"device {device} names one GPU, but under torchrun each of the {world} "
                               "processes takes the GPU of its LOCAL_RANK: give cuda")
        gpu = local_rank if index is None else index
        if gpu >= torch.cuda.device_count():
            raise DMVSNetError(f"local rank {local_rank} but only {torch.cuda.device_count()} GPUs are "
                               "visible")
        torch.cuda.set_device(gpu)
        dev = torch.device("cuda", gpu)
    else:
        dev = torch.device("cpu")
    if world > 1 and not dist.is_initialized():
        backend = "nccl" if use_cuda else "gloo"
        dist.init_process_group(backend=backend, init_method="env://", rank=rank, world_size=world)
        logger.info("process %d of %d joined the %s group on %s", rank, world, backend, dev)
    return DistEnv(rank, world, local_rank, dev)


def shutdown(env: DistEnv) -> None:
    if env.distributed and dist.is_initialized():
        dist.destroy_process_group()


def wrap_model(model: nn.Module, env: DistEnv, sync_bn: bool) -> Tuple[nn.Module, nn.Module]:
    """``(model to call, bare model)``: on ``env.device``, SyncBatchNorm (GPUs only) and DDP when
    distributed. The bare model is the one whose state_dict is saved."""
    model = model.to(env.device)
    if not env.distributed:
        return model, model
    if sync_bn:
        if env.device.type == "cuda":
            model = nn.SyncBatchNorm.convert_sync_batchnorm(model)
        else:
            logger.warning("SyncBatchNorm needs GPUs; on CPU each process keeps its own batch statistics")
    ids = [env.device.index] if env.device.type == "cuda" else None
    return nn.parallel.DistributedDataParallel(model, device_ids=ids), model


def all_reduce_sum(values: torch.Tensor, env: DistEnv) -> torch.Tensor:
    """Sum of ``values`` over all processes (a copy; unchanged when not distributed)."""
    values = values.detach().clone().to(env.device)
    if env.distributed:
        dist.all_reduce(values, op=dist.ReduceOp.SUM)
    return values


def all_gather_objects(obj: Any, env: DistEnv) -> List[Any]:
    """Every process's ``obj`` (picklable), rank order."""
    if not env.distributed:
        return [obj]
    out: List[Any] = [None] * env.world_size
    dist.all_gather_object(out, obj)
    return out


def barrier(env: DistEnv) -> None:
    if env.distributed:
        dist.barrier()


__all__ = ["DistEnv", "init_distributed", "shutdown", "wrap_model", "all_reduce_sum", "all_gather_objects",
           "barrier"]
