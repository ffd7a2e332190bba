"""Datasets and loaders of a training run, from its settings."""
from __future__ import annotations

from typing import Any, Dict

import torch
from torch.utils.data import DataLoader, Dataset

from dmvsnet.data.augment import Augmentation
from dmvsnet.data.blendedmvs import BlendedMVSDataset
from dmvsnet.data.dtu import LIGHTS, DTUTrainDataset
from dmvsnet.data.train_sample import TrainDataset
from dmvsnet.errors import DMVSNetError
from dmvsnet.training.config import TrainConfig
from dmvsnet.training.sampler import ShardedSampler


def build_dataset(config: TrainConfig, split: str) -> TrainDataset:
    """The ``train`` or ``val`` dataset of ``config`` (augmentation only for training, if enabled)."""
    if split not in ("train", "val"):
        raise ValueError(f"split is 'train' or 'val', got {split!r}")
    if not config.data:
        raise DMVSNetError("no data folder given")
    scans = config.train_list if split == "train" else config.val_list
    views = config.views if split == "train" else config.val_views
    augmentation = Augmentation() if (config.augment and split == "train") else None
    m = config.model
    if config.dataset == "dtu":
        return DTUTrainDataset(config.data, scans, views, m.num_depth, m.interval_scale,
                               config.lights or LIGHTS, augmentation, config.seed)
    return BlendedMVSDataset(config.data, scans, views, m.num_depth, m.interval_scale, augmentation,
                             config.seed, config.min_views, config.median_depth, m.inverse_depth, config.crop)


def make_loader(dataset: Dataset, sampler: ShardedSampler, batch_size: int, workers: int,
                pin_memory: bool = False) -> DataLoader:
    """A loader over the sampler's indices (the sampler already drops what does not fill a step)."""
    return DataLoader(dataset, batch_size=batch_size, sampler=sampler, num_workers=workers,
                      pin_memory=pin_memory, drop_last=False)


def to_device(batch: Dict[str, Any], device: torch.device) -> Dict[str, Any]:
    """Move a collated batch's tensors (and lists of tensors) to ``device``."""
    out = {}
    for k, v in batch.items():
        if isinstance(v, torch.Tensor):
            out[k] = v.to(device, non_blocking=True)
        elif isinstance(v, (list, tuple)) and v and isinstance(v[0], torch.Tensor):
            out[k] = [t.to(device, non_blocking=True) for t in v]
        else:
            out[k] = v
    return out


__all__ = ["build_dataset", "make_loader", "to_device"]
