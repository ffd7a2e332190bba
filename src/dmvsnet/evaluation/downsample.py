"""Greedy minimum-distance point reduction (the DTU protocol's ``reducePts_haa``).

The DTU scripts visit the points in a random order and keep a point unless an earlier kept point lies
within ``min_dist`` of it (ball search, distance ``<= min_dist``); each kept point removes its
neighbours. The result is the lexicographically-first maximal independent set of the "within
``min_dist``" graph for that visiting order. :func:`reduce_points` computes exactly that set without a
per-point loop:

* sparse clouds: the neighbour graph is built once with a KD-tree and vertices are decided in
  parallel rounds (a vertex is kept once every earlier neighbour is removed, removed once an earlier
  neighbour is kept); for a random order the number of rounds grows only logarithmically;
* dense clouds (many neighbours per point, where the graph would be large): the first points of the
  visiting order are reduced first (they are a sparse random sample); every later point within
  ``min_dist`` of one of their kept points is removed, and only the rest is reduced further. This is
  exact because the greedy result of a prefix of the order does not depend on later points, and a
  removed point never removes another.

:func:`reduce_points_loop` is the plain per-point reference used in tests and benchmarks.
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
    n = len(points)
    if order.shape != (n,) or (n and (order.min() < 0 or order.max() >= n
                                      or np.bincount(order, minlength=n).max() != 1)):
        raise ValueError("order must be a permutation of range(N)")


def _spatial_order(points: np.ndarray, cell: float) -> np.ndarray:
    """A permutation grouping points by coarse cells (makes the KD-tree work cache-friendly)."""
    coarse = np.floor((points - points.min(axis=0)) / cell).astype(np.int64)
    span = coarse.max(axis=0) + 1
    if float(np.prod(span.astype(np.float64))) >= 2.0 ** 62:  # absurd extent (far outliers)
        return np.arange(len(points))
    return np.argsort((coarse[:, 0] * span[1] + coarse[:, 1]) * span[2] + coarse[:, 2], kind="stable")


def _greedy_rounds(n: int, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """Greedy independent set of the graph with edges ``src -> dst`` (earlier -> later), decided in
    parallel rounds: a vertex with no undecided earlier neighbour is kept, its later neighbours removed."""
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
    logger.debug("reduce_points: %d rounds", rounds)
    return kept


# Below this size, or below this mean number of neighbours, the neighbour graph is built directly.
_DIRECT_SIZE = 50_000
_DIRECT_DEGREE = 12.0
_PREFIX_SHARE = 8  # the prefix reduced first holds 1/_PREFIX_SHARE of the points


def _kdtree(points: np.ndarray) -> cKDTree:
    return cKDTree(points, balanced_tree=False, compact_nodes=False)


def _rounds_from_pairs(n: int, pairs: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """Orient KD-tree pairs (E, 2) from the earlier to the later point and run the rounds."""
    index_type = np.int32 if n < 2 ** 31 else np.int64
    a, b = pairs[:, 0].astype(index_type), pairs[:, 1].astype(index_type)
    swap = rank[a] > rank[b]
    src, dst = np.where(swap, b, a), np.where(swap, a, b)
    del a, b, swap
    logger.debug("reduce_points: %d points, %d neighbour pairs", n, len(src))
    return _greedy_rounds(n, src, dst)


def _pairs(points: np.ndarray, radius: float) -> np.ndarray:
    return _kdtree(points).query_pairs(radius, output_type="ndarray")


def _reduce(points: np.ndarray, rank: np.ndarray, radius: float) -> np.ndarray:
    """Kept mask of ``points`` (N, 3) visited in increasing ``rank`` (N,) (distinct integers)."""
    n = len(points)
    if n < _DIRECT_SIZE:
        return _rounds_from_pairs(n, _pairs(points, radius), rank)
    threshold = np.partition(rank, n // _PREFIX_SHARE)[n // _PREFIX_SHARE]
    prefix_idx = np.flatnonzero(rank < threshold)
    # The prefix is a random sample of 1/k of the points, so its graph has about 1/k^2 of the pairs.
    prefix_pairs = _pairs(points[prefix_idx], radius) if len(prefix_idx) < _DIRECT_SIZE else None
    sample = prefix_pairs if prefix_pairs is not None else _pairs(points[prefix_idx[::8]], radius)
    scale = _PREFIX_SHARE ** 2 * (1 if prefix_pairs is not None else 64)
    degree = 2.0 * len(sample) * scale / n
    if degree <= _DIRECT_DEGREE:
        return _rounds_from_pairs(n, _pairs(points, radius), rank)
    kept = np.zeros(n, dtype=bool)
    if prefix_pairs is not None:
        kept[prefix_idx] = _rounds_from_pairs(len(prefix_idx), prefix_pairs, rank[prefix_idx])
    else:
        kept[prefix_idx] = _reduce(points[prefix_idx], rank[prefix_idx], radius)
    rest_idx = np.flatnonzero(rank >= threshold)
    near = _kdtree(points[kept]).sparse_distance_matrix(_kdtree(points[rest_idx]), radius,
                                                         output_type="ndarray")
    open_ = np.ones(len(rest_idx), dtype=bool)
    open_[near["j"]] = False  # within radius of a kept prefix point: removed
    left = rest_idx[open_]
    logger.debug("reduce_points: %d points (%.1f neighbours each): prefix keeps %d, %d left to reduce", n,
                 degree, int(kept.sum()), len(left))
    if len(left):
        kept[left] = _reduce(points[left], rank[left], radius)
    return kept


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
    # Work in a spatially sorted index space; ``rank`` is each sorted point's place in the visiting order.
    local = _spatial_order(points, 64 * min_dist)
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    kept = np.empty(n, dtype=bool)
    kept[local] = _reduce(points[local], rank[local], min_dist)
    logger.debug("reduce_points: kept %d of %d points", int(kept.sum()), n)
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
