"""The early stop of the adaptation (``AdaptOptions.patience`` / ``min_delta``)."""
from __future__ import annotations

from typing import List

import numpy as np


class Plateau:
    """Says when the loss has stopped falling: the mean of the last ``patience`` losses is less than
    ``min_delta`` (a fraction) below the mean of the ``patience`` before them. Means over a window,
    not single steps: each step sees another view (or crop), whose loss differs more from the next
    view's than one step of adaptation changes it. ``patience`` 0 never stops."""

    def __init__(self, patience: int, min_delta: float) -> None:
        self.patience, self.min_delta = patience, min_delta
        self.losses: List[float] = []

    def update(self, loss: float) -> bool:
        """Record a step's loss; True when the adaptation should stop here."""
        self.losses.append(loss)
        p = self.patience
        if p == 0 or len(self.losses) < 2 * p:
            return False
        recent, before = np.mean(self.losses[-p:]), np.mean(self.losses[-2 * p:-p])
        return bool(recent > before * (1 - self.min_delta))


__all__ = ["Plateau"]
