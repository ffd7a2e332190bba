"""BatchNorm running statistics recomputed over many training samples ("precise BN").

Training keeps BatchNorm's running mean and variance as a momentum average (0.1) of the batches it
saw, so with batch 1 they follow the last ten or so samples. On the photographic scenes that made
single checkpoints of one run swing by 20 % in held-out depth error between steps 100 apart, with the
weights themselves barely changed. Replacing the running statistics by their plain average over a
few hundred training samples, with the weights fixed, removes that swing.
"""
from __future__ import annotations

import logging
from typing import Callable, Iterable, Mapping

import numpy as np
import torch
import torch.nn as nn

logger = logging.getLogger(__name__)


def batchnorm_layers(model: nn.Module):
    return [m for m in model.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm)]


@torch.no_grad()
def recompute_batchnorm_stats(model: nn.Module, batches: Iterable[Mapping[str, torch.Tensor]],
                              forward: Callable[[nn.Module, Mapping[str, torch.Tensor]], object]) -> int:
    """Set every BatchNorm layer's running statistics to their cumulative average over ``batches``
    (each run through ``forward(model, batch)`` in training mode, without gradients); weights are left
    as they are, and the model is returned to eval mode with its momenta restored.

    Returns the number of batches used. Raises ValueError if there were none.
    """
    layers = batchnorm_layers(model)
    momenta = [m.momentum for m in layers]
    for m in layers:
        m.reset_running_stats()
        m.momentum = None  # cumulative moving average: every batch counts the same
    model.train()
    count = 0
    try:
        for batch in batches:
            forward(model, batch)
            count += 1
    finally:
        for m, momentum in zip(layers, momenta):
            m.momentum = momentum
        model.eval()
    if count == 0:
        raise ValueError("no batches to recompute the BatchNorm statistics from")
    return count


def _network_forward(model: nn.Module, batch: Mapping[str, torch.Tensor]) -> object:
    return model(batch["images"], batch["intrinsics"], batch["extrinsics"], batch["planes"])


def recompute_from_training_data(model: nn.Module, data, samples: int = 200, seed: int = 0,
                                 progress: bool = True) -> int:
    """:func:`recompute_batchnorm_stats` of a DMVSNet over ``samples`` samples of ``data`` (a training
    dataset, :func:`~dmvsnet.training.datasets.build_dataset`, best without augmentation), drawn
    without replacement with ``seed``, one at a time as training saw them.

    Raises ValueError when ``samples`` is not positive.
    """
    from torch.utils.data import DataLoader, Subset
    from tqdm import tqdm

    if samples < 1:
        raise ValueError(f"samples must be positive, got {samples}")
    pick = np.random.default_rng(seed).choice(len(data), min(samples, len(data)), replace=False)
    loader = DataLoader(Subset(data, sorted(pick.tolist())), batch_size=1)
    batches = tqdm(loader, desc="BatchNorm statistics", unit="sample", disable=not progress)
    used = recompute_batchnorm_stats(model, batches, _network_forward)
    logger.info("BatchNorm statistics recomputed over %d training samples", used)
    return used


__all__ = ["batchnorm_layers", "recompute_batchnorm_stats", "recompute_from_training_data"]
