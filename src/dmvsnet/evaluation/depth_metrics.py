"""Depth-map metrics: absolute error, shares under thresholds, and the depth-cell geometry.

A *cell* is a 2x2 block of neighbouring pixels ``(x, y), (x+1, y), (x, y+1), (x+1, y+1)`` (every
such block, overlapping, as bilinear interpolation sees them). With the estimation error
``e = estimate - truth`` a cell is

* **saddle-shaped** when the signs follow the checkerboard: ``e(x, y)`` and ``e(x+1, y+1)`` on one side
  of the truth and ``e(x+1, y)``, ``e(x, y+1)`` on the other (either phase);
* **one-sided** when all four errors have the same sign.

Zero errors: an exact zero has no side, so a cell with a zero error is neither saddle nor one-sided;
it still counts in the denominator. Cells with any invalid pixel are ignored entirely.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Sequence

import numpy as np

from dmvsnet.errors import DMVSNetError

DEFAULT_THRESHOLDS = (2.0, 4.0, 8.0)


@dataclass
class CellCounts:
    """Numbers of valid 2x2 cells, saddle-shaped cells and one-sided cells."""

    cells: int = 0
    saddle: int = 0
    one_sided: int = 0


def cell_geometry(error: np.ndarray, valid: np.ndarray) -> CellCounts:
    """Count saddle-shaped and one-sided cells of an error map.

    Args:
        error: (H, W) ``estimate - truth``.
        valid: (H, W) bool.
    Raises:
        DMVSNetError: a valid pixel has a non-finite error.
    """
    valid = np.asarray(valid, dtype=bool)
    if not np.isfinite(error[valid]).all():
        raise DMVSNetError("non-finite depth error at valid pixels")
    s = np.sign(np.where(valid, error, 0.0)).astype(np.int8)
    ok = valid[:-1, :-1] & valid[:-1, 1:] & valid[1:, :-1] & valid[1:, 1:]
    a, b, c, d = s[:-1, :-1], s[:-1, 1:], s[1:, :-1], s[1:, 1:]  # (x,y) (x+1,y) (x,y+1) (x+1,y+1)
    nonzero = (a != 0) & (b != 0) & (c != 0) & (d != 0)
    saddle = ok & nonzero & (a == d) & (b == c) & (a != b)
    one_sided = ok & nonzero & (a == b) & (a == c) & (a == d)
    return CellCounts(int(ok.sum()), int(saddle.sum()), int(one_sided.sum()))


@dataclass
class DepthStats:
    """Sums over valid pixels and cells; add several with :meth:`merge` to pool views or scenes."""

    thresholds: Sequence[float] = DEFAULT_THRESHOLDS
    pixels: int = 0
    abs_error_sum: float = 0.0
    under: Dict[float, int] = field(default_factory=dict)
    cells: CellCounts = field(default_factory=CellCounts)

    def merge(self, other: "DepthStats") -> "DepthStats":
        if tuple(self.thresholds) != tuple(other.thresholds):
            raise ValueError("cannot merge depth statistics with different thresholds")
        a, b = self.cells, other.cells
        return DepthStats(self.thresholds, self.pixels + other.pixels,
                          self.abs_error_sum + other.abs_error_sum,
                          {t: self.under.get(t, 0) + other.under.get(t, 0) for t in self.thresholds},
                          CellCounts(a.cells + b.cells, a.saddle + b.saddle, a.one_sided + b.one_sided))

    def _ratio(self, count: int, total: int) -> float:
        return count / total if total else float("nan")

    @property
    def mean_abs_error(self) -> float:
        return self._ratio(self.abs_error_sum, self.pixels)

    def share_under(self, threshold: float) -> float:
        return self._ratio(self.under.get(threshold, 0), self.pixels)

    @property
    def saddle_ratio(self) -> float:
        return self._ratio(self.cells.saddle, self.cells.cells)

    @property
    def one_sided_ratio(self) -> float:
        return self._ratio(self.cells.one_sided, self.cells.cells)

    def row(self) -> dict:
        out = {"abs_error": self.mean_abs_error}
        out.update({f"under_{t:g}": self.share_under(t) for t in self.thresholds})
        out.update({"saddle_ratio": self.saddle_ratio, "one_sided_ratio": self.one_sided_ratio,
                    "pixels": self.pixels, "cells": self.cells.cells})
        return out


def depth_stats(estimate: np.ndarray, truth: np.ndarray, valid: np.ndarray,
                thresholds: Sequence[float] = DEFAULT_THRESHOLDS) -> DepthStats:
    """Statistics of one depth map.

    Args:
        estimate, truth: (H, W) depth in scene units (mm for DTU).
        valid: (H, W) bool, the pixels with ground truth.
        thresholds: error thresholds; ``share_under(t)`` is the share of valid pixels with ``|e| < t``.
    Raises:
        DMVSNetError: shapes differ, or a valid pixel has a non-finite estimate or truth.
    """
    if estimate.shape != truth.shape or valid.shape != truth.shape:
        raise DMVSNetError(f"depth maps differ in size: estimate {estimate.shape}, truth {truth.shape}, "
                           f"mask {valid.shape}")
    error = estimate.astype(np.float64) - truth.astype(np.float64)
    valid = valid.astype(bool)
    if not np.isfinite(error[valid]).all():
        raise DMVSNetError(f"{int((~np.isfinite(error[valid])).sum())} valid pixels have non-finite depth")
    err = np.abs(error[valid])
    return DepthStats(tuple(thresholds), int(valid.sum()), float(err.sum()),
                      {t: int((err < t).sum()) for t in thresholds}, cell_geometry(error, valid))


__all__ = ["CellCounts", "cell_geometry", "DepthStats", "depth_stats", "DEFAULT_THRESHOLDS"]
