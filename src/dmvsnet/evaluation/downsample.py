"""Greedy minimum-distance point reduction (the DTU protocol's ``reducePts_haa``).

The DTU scripts visit the points in a random order and keep a point unless an earlier kept point lies
within ``min_dist`` of it (ball search, distance ``<= min_dist``); each kept point removes its
neighbours. The result is the lexicographically-first maximal independent set of the "within
``min_dist``" graph for that visiting order. :func:`reduce_points` computes exactly that set without a
per-point loop: it builds the neighbour graph once with a KD-tree and decides vertices in parallel
rounds (a vertex is kept once every earlier neighbour is removed; it is removed once an earlier
neighbour is kept). For a random order the number of rounds grows only logarithmically with the size
of the cloud. :func:`reduce_points_loop` is the plain per-point reference used in tests and benchmarks.
"""
from __future__ import annotations

import logging
from typing import Optional

import numpy as np
from scipy.spatial import cKDTree

logger = logging.getLogger(__name__)


def visiting_order(num_points: int, seed: Optional[int] = 0) -> np.ndarray:
    """The order in which the greedy reduction visits points: a seeded random permutation (the DTU
    scripts use ``randperm``) or, with ``seed=None``, the input order. Returns (N,) int64."""
    if seed is None:
        return np.arange(num_points, dtype=np.int64)
    return np.random.default_rng(seed).permutation(num_points).astype(np.int64)


def _check(points: np.ndarray, order: np.ndarray) -> None:
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got {points.shape}")
    if order.shape != (len(points),) or (len(points) and
                                         not np.array_equal(np.sort(order), np.arange(len(points)))):
        raise ValueError("order must be a permutation of range(N)")


def _ordered_pairs(points: np.ndarray, radius: float, rank: np.ndarray):
    """All pairs within ``radius`` as (src, dst) index arrays with ``rank[src] < rank[dst]``."""
    # Spatially sorted input makes the KD-tree build and the pair search cache-friendly.
    coarse = np.floor((points - points.min(axis=0)) / (64 * radius)).astype(np.int64)
    span = coarse.max(axis=0) + 1
    if float(np.prod(span.astype(np.float64))) < 2.0 ** 62:
        local = np.argsort((coarse[:, 0] * span[1] + coarse[:, 1]) * span[2] + coarse[:, 2], kind="stable")
    else:  # absurd extent (far outliers): keep the input order
        local = np.arange(len(points))
    tree = cKDTree(points[local], balanced_tree=False, compact_nodes=False)
    pairs = tree.query_pairs(radius, output_type="ndarray")
    index_type = np.int32 if len(points) < 2 ** 31 else np.int64
    local = local.astype(index_type)
    a, b = local[pairs[:, 0]], local[pairs[:, 1]]
    del pairs
    swap = rank[a] > rank[b]
    return np.where(swap, b, a), np.where(swap, a, b)


def reduce_points(points: np.ndarray, min_dist: float, order: Optional[np.ndarray] = None) -> np.ndarray:
    """Greedy reduction so that no two kept points are within ``min_dist`` of each other.

    Args:
        points: (N, 3) float coordinates.
        min_dist: neighbourhood radius (inclusive), e.g. 0.2 mm for DTU.
        order: (N,) permutation giving the visiting order; default :func:`visiting_order` ``(N, 0)``.
    Returns:
        (N,) bool mask of kept points, identical to :func:`reduce_points_loop` for the same order.
    """
    points = np.asarray(points, dtype=np.float64)
    n = len(points)
    order = visiting_order(n) if order is None else np.asarray(order, dtype=np.int64)
    _check(points, order)
    if n == 0:
        return np.zeros(0, dtype=bool)
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    src, dst = _ordered_pairs(points, min_dist, rank)
    logger.debug("reduce_points: %d points, %d neighbour pairs within %g", n, len(src), min_dist)
    undecided = np.ones(n, dtype=bool)
    kept = np.zeros(n, dtype=bool)
    rounds = 0
    while undecided.any():
        rounds += 1
        # Edges only join undecided vertices: no incoming edge means every earlier neighbour is removed.
        blocked = np.zeros(n, dtype=bool)
        blocked[dst] = True
        new_kept = undecided & ~blocked
        kept |= new_kept
        undecided &= ~new_kept
        undecided[dst[new_kept[src]]] = False  # neighbours of a newly kept point are removed
        alive = undecided[src] & undecided[dst]
        src, dst = src[alive], dst[alive]
    logger.debug("reduce_points: kept %d of %d points in %d rounds", int(kept.sum()), n, rounds)
    return kept


def reduce_points_loop(points: np.ndarray, min_dist: float, order: Optional[np.ndarray] = None) -> np.ndarray:
    """Per-point reference of :func:`reduce_points` (same arguments and result), one ball query per
    visited point exactly like the DTU scripts' loop. Slow; for tests and benchmarks."""
    points = np.asarray(points, dtype=np.float64)
    order = visiting_order(len(points)) if order is None else np.asarray(order, dtype=np.int64)
    _check(points, order)
    tree = cKDTree(points)
    keep = np.ones(len(points), dtype=bool)
    for i in order:
        if keep[i]:
            keep[tree.query_ball_point(points[i], min_dist)] = False
            keep[i] = True
    return keep


__all__ = ["visiting_order", "reduce_points", "reduce_points_loop"]
