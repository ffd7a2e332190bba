"""Depth-map metrics, the one module training, evaluation and the benchmarks take them from: absolute
error, shares within thresholds (absolute or relative to the true depth), and the depth-cell geometry.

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
from typing import Dict, Optional, Sequence, TypeVar

import numpy as np

from dmvsnet.errors import DMVSNetError

DEFAULT_THRESHOLDS = (2.0, 4.0, 8.0)
ArrayLike = TypeVar("ArrayLike")  # a NumPy array or a torch tensor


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


def within(abs_error: ArrayLike, threshold: float) -> ArrayLike:
    """The pixels whose error is within ``threshold``: ``abs_error < threshold`` (bool, the shape of
    ``abs_error``; NumPy or torch). The one convention of every share in this package; training logs
    the released complement (the share *not* within, :mod:`dmvsnet.training.metrics`)."""
    return abs_error < threshold


@dataclass
class DepthStats:
    """Sums over valid pixels and cells; add several with :meth:`merge` to pool views or scenes.

    ``pixels``: valid pixels (with truth); ``missing``: those of them without an estimate, misses in
    the shares and left out of the mean error and the cells. ``under[t]``: pixels within ``t``
    (:func:`within`), of the error itself or, when ``relative``, of the error over the true depth.
    """

    thresholds: Sequence[float] = DEFAULT_THRESHOLDS
    pixels: int = 0
    abs_error_sum: float = 0.0
    under: Dict[float, int] = field(default_factory=dict)
    cells: CellCounts = field(default_factory=CellCounts)
    missing: int = 0
    relative: bool = False

    def merge(self, other: "DepthStats") -> "DepthStats":
        if tuple(self.thresholds) != tuple(other.thresholds) or self.relative != other.relative:
            raise ValueError("cannot merge depth statistics with different thresholds")
        a, b = self.cells, other.cells
        return DepthStats(self.thresholds, self.pixels + other.pixels,
                          self.abs_error_sum + other.abs_error_sum,
                          {t: self.under.get(t, 0) + other.under.get(t, 0) for t in self.thresholds},
                          CellCounts(a.cells + b.cells, a.saddle + b.saddle, a.one_sided + b.one_sided),
                          self.missing + other.missing, self.relative)

    def _ratio(self, count: int, total: int) -> float:
        return count / total if total else float("nan")

    @property
    def mean_abs_error(self) -> float:
        """Mean absolute error over the valid pixels that have an estimate."""
        return self._ratio(self.abs_error_sum, self.pixels - self.missing)

    def share_under(self, threshold: float) -> float:
        """Share of the valid pixels within ``threshold`` (a missing estimate is a miss)."""
        return self._ratio(self.under.get(threshold, 0), self.pixels)

    @property
    def missing_share(self) -> float:
        return self._ratio(self.missing, self.pixels)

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
                thresholds: Sequence[float] = DEFAULT_THRESHOLDS, relative: bool = False,
                estimated: Optional[np.ndarray] = None) -> DepthStats:
    """Statistics of one depth map.

    Args:
        estimate, truth: (H, W) depth in scene units (mm for DTU).
        valid: (H, W) bool, the pixels with ground truth.
        thresholds: error thresholds; ``share_under(t)`` is the share of valid pixels within ``t``
            (:func:`within`): ``|e| < t``, or with ``relative`` ``|e| / truth < t``.
        estimated: (H, W) bool, the pixels that have an estimate (e.g. ``np.isfinite(estimate)``); a
            valid pixel outside it is missing. Default: every valid pixel must have one.
    Raises:
        DMVSNetError: shapes differ, a valid pixel with an estimate has a non-finite estimate or truth,
            or ``relative`` and a valid truth is not positive.
    """
    if estimate.shape != truth.shape or valid.shape != truth.shape:
        raise DMVSNetError(f"depth maps differ in size: estimate {estimate.shape}, truth {truth.shape}, "
                           f"mask {valid.shape}")
    error = estimate.astype(np.float64) - truth.astype(np.float64)
    valid = valid.astype(bool)
    used = valid if estimated is None else valid & estimated.astype(bool)
    if not np.isfinite(error[used]).all():
        raise DMVSNetError(f"{int((~np.isfinite(error[used])).sum())} valid pixels have non-finite depth")
    err = np.abs(error[used])
    if relative:
        true = truth[used].astype(np.float64)
        if not (true > 0).all():
            raise DMVSNetError("relative depth errors need a positive true depth at every valid pixel")
        err_in = err / true
    else:
        err_in = err
    return DepthStats(tuple(thresholds), int(valid.sum()), float(err.sum()),
                      {t: int(within(err_in, t).sum()) for t in thresholds}, cell_geometry(error, used),
                      int(valid.sum() - used.sum()), relative)


__all__ = ["CellCounts", "cell_geometry", "within", "DepthStats", "depth_stats", "DEFAULT_THRESHOLDS"]
