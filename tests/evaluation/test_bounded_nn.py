"""Bounded nearest-neighbour distances equal the exact ones below the bound (through the fine grid, its
rings and the coarse search alike), and the grid test never rejects a point that has a reference point
within the bound."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from dmvsnet.evaluation.bounded_nn import (GRID_CELLS_PER_BOUND, NearCells, _grid_nearest, _shell_nearest,
                                           bounded_nearest)
from dmvsnet.evaluation.hash_grid import HashGrid


def clouds(seed: int, n_ref: int = 3000, n_query: int = 2000):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 100, (n_ref, 2))
    ref = np.column_stack([xy, 5 * np.sin(xy[:, 0] / 9)])
    near = ref[rng.integers(0, n_ref, n_query // 2)] + rng.normal(0, 0.5, (n_query // 2, 3))
    far = rng.uniform(-80, 180, (n_query - n_query // 2, 3))  # floaters, some beyond the bound
    return ref, np.concatenate([near, far])


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([0.7, 5.0, 20.0]))
def test_equals_the_exact_distance_below_the_bound(seed, bound):
    ref, query = clouds(seed)
    exact, _ = cKDTree(ref).query(query, k=1)
    got = bounded_nearest(query, ref, bound)
    below = exact < bound
    np.testing.assert_array_equal(got[below], exact[below])
    assert (got[~below] == bound).all()
    assert below.any() and (~below).any()


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000))
def test_grid_rejects_only_points_beyond_the_bound(seed):
    ref, query = clouds(seed)
    exact, _ = cKDTree(ref).query(query, k=1)
    cells = NearCells(ref, 4.0)
    maybe = cells.may_be_near(query)
    assert maybe[exact < 4.0].all()
    assert not maybe[exact > 4.0 * np.sqrt(3) * 2].any()  # far points are rejected (27 cells of 4)


def test_edge_cases():
    ref, query = clouds(1, 50, 20)
    assert (bounded_nearest(query, ref[:0], 3.0) == 3.0).all()
    assert bounded_nearest(query[:0], ref, 3.0).shape == (0,)
    on_top = bounded_nearest(ref[:5], ref, 3.0)
    assert (on_top == 0).all()


def test_dense_surface_through_both_the_grid_and_the_tree():
    """A surface sampled like DTU's reduced clouds (0.2 mm) with a hole and floaters: most queries are
    settled in the grid's 27 cells, many of the others in the next ring of cells, the rest (the hole,
    floaters) by the KD-tree; all equal the exact distances."""
    rng = np.random.default_rng(4)
    x, y = np.meshgrid(np.arange(0, 30, 0.2), np.arange(0, 30, 0.2))
    ref = np.column_stack([x.ravel(), y.ravel(), np.sin(x.ravel() / 3)])
    ref = ref[~((ref[:, 0] > 10) & (ref[:, 0] < 16))]  # a hole: its queries' nearest is millimetres away
    qx, qy = rng.uniform(0, 30, (2, 20_000))
    query = np.column_stack([qx, qy, np.sin(qx / 3)]) + rng.normal(0, 0.3, (20_000, 3))
    query = np.concatenate([query, rng.uniform(-30, 60, (2000, 3))])
    bound = 20.0
    grid = HashGrid.build(ref, bound / GRID_CELLS_PER_BOUND)
    best2, settled = _grid_nearest(query, grid.table, grid.local, grid.origin, grid.inv_cell, bound, 4)
    assert 0.5 < settled.mean() < 0.99
    exact, _ = cKDTree(ref).query(query, k=1)
    np.testing.assert_array_equal(np.sqrt(best2[settled]), np.minimum(exact[settled], bound))
    open_ = np.flatnonzero(~settled)
    ring = best2[open_]
    more = _shell_nearest(query[open_], ring, grid.table, grid.local, grid.origin, grid.inv_cell, bound, 2, 4)
    assert 0.2 < more.mean() < 0.95  # noise tails settle; the hole's far points do not
    np.testing.assert_array_equal(np.sqrt(ring[more]), np.minimum(exact[open_][more], bound))
    np.testing.assert_array_equal(bounded_nearest(query, ref, bound), np.minimum(exact, bound))
