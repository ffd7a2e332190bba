"""The hash grid's bounds equal NumPy's, and every point sits in the table row of its own cell."""
import numpy as np

from dmvsnet.evaluation.hash_grid import HashGrid, column_bounds


def test_column_bounds_equal_numpys():
    points = np.random.default_rng(0).normal(0, 100, (5000, 3))
    low, high = column_bounds(points)
    np.testing.assert_array_equal(low, points.min(axis=0))
    np.testing.assert_array_equal(high, points.max(axis=0))


def test_every_point_is_in_its_cells_run():
    points = np.random.default_rng(1).uniform(-5, 5, (3000, 3))
    grid = HashGrid.build(points, 0.7)
    np.testing.assert_array_equal(grid.local[grid.position], points)
    rows = grid.table[grid.table[:, 0] != -1]
    assert rows[:, 2].sum() == len(points)
    cells = np.floor((grid.local - grid.origin) * grid.inv_cell).astype(np.int64)
    for _, first, count in rows:  # one cell per run
        assert (cells[first:first + count] == cells[first]).all()
