"""Bounded nearest-neighbour distances equal the exact ones below the bound, and the grid test never
rejects a point that has a reference point within the bound."""
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from dmvsnet.evaluation.bounded_nn import NearCells, bounded_nearest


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
    maybe = NearCells(ref, 4.0).may_be_near(query)
    assert maybe[exact < 4.0].all()
    assert not maybe[exact > 4.0 * np.sqrt(3) * 2].any()  # far points are rejected (27 cells of 4)


def test_edge_cases():
    ref, query = clouds(1, 50, 20)
    assert (bounded_nearest(query, ref[:0], 3.0) == 3.0).all()
    assert bounded_nearest(query[:0], ref, 3.0).shape == (0,)
    on_top = bounded_nearest(ref[:5], ref, 3.0)
    assert (on_top == 0).all()
