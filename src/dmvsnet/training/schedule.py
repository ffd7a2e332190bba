"""The learning-rate schedule of the released training: linear warm-up from lr/3 over a fraction of
an epoch, then a step decay at milestone epochs, evaluated at fractional epochs after every step."""
from __future__ import annotations

from typing import Sequence

import torch
from torch.optim.lr_scheduler import LambdaLR


class WarmupMultiStep:
    """LR factor as a function of the scheduler's step count, for :class:`~torch.optim.lr_scheduler.LambdaLR`.

    At fractional epoch t: ``1/3 (1 - t/warmup) + t/warmup`` while t < warmup, else
    ``decay ** (number of milestones <= t)``. Like the release, which steps the scheduler with the
    epoch position of the batch just done, step k (k >= 1) of training uses t = (k - 1) / steps_per_epoch.
    (A plain object, not a lambda, so the scheduler's state_dict stores its settings.)
    """

    def __init__(self, steps_per_epoch: int, warmup: float, milestones: Sequence[float], decay: float):
        if steps_per_epoch < 1:
            raise ValueError(f"steps_per_epoch must be at least 1, got {steps_per_epoch}")
        self.steps_per_epoch = int(steps_per_epoch)
        self.warmup = float(warmup)
        self.milestones = [float(m) for m in milestones]
        self.decay = float(decay)

    def factor_at(self, t: float) -> float:
        """The LR factor at fractional epoch ``t``."""
        if t < self.warmup:
            return 1.0 / 3.0 * (1.0 - t / self.warmup) + t / self.warmup
        return self.decay ** sum(1 for m in self.milestones if m <= t)

    def __call__(self, step: int) -> float:
        return self.factor_at(max(step - 1, 0) / self.steps_per_epoch)


def make_scheduler(optimizer: torch.optim.Optimizer, steps_per_epoch: int, warmup: float,
                   milestones: Sequence[float], decay: float) -> LambdaLR:
    """The schedule as a LambdaLR to be stepped after every optimizer step."""
    return LambdaLR(optimizer, WarmupMultiStep(steps_per_epoch, warmup, milestones, decay))


__all__ = ["WarmupMultiStep", "make_scheduler"]
