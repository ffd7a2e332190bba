"""The coarse ordered search returns exactly the nearest distance below the bound, reads every cell that
can hold a nearer point (in order of the least distance), and uses known distances only to prune."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from dmvsnet.evaluation.ball_search import COARSE_CELLS_PER_BOUND, ball_nearest, cell_offsets, coarse_grid
from dmvsnet.evaluation.hash_grid import HashGrid


def test_offsets_cover_the_ball_in_order():
    offsets, lower = cell_offsets(4)
    assert (np.diff(lower) >= 0).all() and lower[0] == 0 and (lower < 4).all()
    assert {tuple(o) for o in offsets[:27]} == {(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1)
                                                 for k in (-1, 0, 1)}
    # any two points less than 4 cells apart lie in cells whose offset is listed
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 1, (20_000, 3))
    b = a + rng.normal(0, 1.6, a.shape)
    close = np.linalg.norm(b - a, axis=1) < 4
    cells = {tuple(o) for o in offsets}
    assert all(tuple(o) in cells for o in np.floor(b[close]).astype(int))
    assert not all(tuple(o) in cells for o in np.floor(b[~close]).astype(int))


@settings(max_examples=20, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from([0.5, 3.0, 20.0]))
def test_equals_the_kd_tree_below_the_bound(seed, bound):
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 60, (4000, 2))
    ref = np.column_stack([xy, 4 * np.cos(xy[:, 1] / 7)])
    ref = ref[~((ref[:, 0] > 20) & (ref[:, 0] < 35))]  # a hole
    query = np.concatenate([rng.uniform(-30, 90, (1500, 3)), ref[:300] + rng.normal(0, bound, (300, 3))])
    exact, _ = cKDTree(ref).query(query, k=1)
    got = ball_nearest(query, coarse_grid(ref, bound), bound)
    np.testing.assert_array_equal(got, np.minimum(exact, bound))


def test_known_distances_prune_without_changing_the_answer():
    rng = np.random.default_rng(3)
    ref = rng.uniform(0, 50, (5000, 3))
    query = rng.uniform(-10, 60, (2000, 3))
    exact, nearest = cKDTree(ref).query(query, k=2)
    grid = coarse_grid(ref, 8.0)
    # the second-nearest is a valid upper bound: the nearest must still be found
    got = ball_nearest(query, grid, 8.0, exact[:, 1] ** 2)
    np.testing.assert_array_equal(got, np.minimum(exact[:, 0], 8.0))
    # unknown (inf) is the same as none; a known distance at the nearest itself comes back as it is
    for known in (np.full(len(query), np.inf), exact[:, 0] ** 2):
        got = ball_nearest(query, grid, 8.0, known)
        np.testing.assert_allclose(got, np.minimum(exact[:, 0], 8.0), rtol=1e-15)


def test_refuses_a_grid_of_other_cells():
    ref = np.random.default_rng(1).uniform(0, 10, (100, 3))
    with pytest.raises(ValueError, match="coarse_grid"):
        ball_nearest(ref, HashGrid.build(ref, 1.0), 20.0 / COARSE_CELLS_PER_BOUND * 3)
    assert ball_nearest(ref[:0], coarse_grid(ref, 2.0), 2.0).shape == (0,)
