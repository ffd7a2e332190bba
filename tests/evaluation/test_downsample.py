import numpy as np
import pytest
from scipy.spatial import cKDTree

from dmvsnet.evaluation.downsample import reduce_points, reduce_points_loop, visiting_order


def _clouds():
    rng = np.random.default_rng(7)
    uniform = rng.random((3000, 3)) * 2.0
    # Clusters with exact duplicates and points on a 0.1 mm lattice (many ties at the radius).
    lattice = np.stack(np.meshgrid(*[np.arange(12) * 0.1] * 3, indexing="ij"), -1).reshape(-1, 3)
    clustered = np.concatenate([rng.normal(0, 0.15, (1500, 3)), uniform[:300], uniform[:300]])
    surface = np.c_[rng.random((4000, 2)) * 6, np.zeros(4000)]
    surface[:, 2] = np.sin(surface[:, 0]) * 0.3 + rng.normal(0, 0.02, 4000)
    return {"uniform": uniform, "lattice": lattice, "clustered": clustered, "surface": surface}


@pytest.mark.parametrize("name", ["uniform", "lattice", "clustered", "surface"])
@pytest.mark.parametrize("seed", [0, 5, None])
def test_identical_to_per_point_loop(name, seed):
    points = _clouds()[name]
    order = visiting_order(len(points), seed)
    fast = reduce_points(points, 0.2, order)
    assert np.array_equal(fast, reduce_points_loop(points, 0.2, order))
    # The result is a maximal set with pairwise distances above 0.2.
    kept = points[fast]
    assert not cKDTree(kept).query_pairs(0.2)
    d, _ = cKDTree(kept).query(points[~fast])
    assert (d <= 0.2).all()


def test_order_matters_and_default_is_seeded():
    points = _clouds()["uniform"]
    a = reduce_points(points, 0.2)
    assert np.array_equal(a, reduce_points(points, 0.2, visiting_order(len(points), 0)))
    assert not np.array_equal(a, reduce_points(points, 0.2, visiting_order(len(points), 1)))


def test_edge_cases():
    assert reduce_points(np.zeros((0, 3)), 0.2).shape == (0,)
    assert reduce_points(np.zeros((5, 3)), 0.2).sum() == 1  # duplicates collapse to one point
    two = np.array([[0, 0, 0], [0.25, 0, 0]], float)
    assert reduce_points(two, 0.2).all()
    with pytest.raises(ValueError):
        reduce_points(two, 0.2, np.array([0, 0]))


@pytest.mark.parametrize("side", [0.5, 2.0, 6.0])
def test_dense_cells_match_loop(side):
    """Hundreds of points per grid cell (side 0.5) down to a few (side 6)."""
    rng = np.random.default_rng(11)
    xy = rng.random((20000, 2)) * side
    points = np.c_[xy, 0.05 * np.sin(7 * xy[:, 0]) + rng.normal(0, 0.01, len(xy))]
    order = visiting_order(len(points), 3)
    assert np.array_equal(reduce_points(points, 0.2, order), reduce_points_loop(points, 0.2, order))


@pytest.mark.parametrize("chunk_points", [50, 700])
def test_many_parallel_runs_match_loop(monkeypatch, chunk_points):
    """Runs of space decided independently (each re-deciding what it needs of its neighbours)."""
    import dmvsnet.evaluation.downsample as ds
    monkeypatch.setattr(ds, "_CHUNK_POINTS", chunk_points)
    for name, points in _clouds().items():
        order = visiting_order(len(points), 9)
        fast = ds.reduce_points(points, 0.2, order)
        assert np.array_equal(fast, reduce_points_loop(points, 0.2, order)), name


def test_far_points_and_aliased_cells():
    # cells 2^21 apart share a hash key; the exact distance test keeps such points apart
    rng = np.random.default_rng(4)
    near = rng.random((500, 3)) * 0.6
    far = near + np.array([2 ** 21 * 0.2, 0, 0])
    points = np.concatenate([near, far, [[1e9, -1e9, 3e8]]])
    order = visiting_order(len(points), 2)
    kept = reduce_points(points, 0.2, order)
    assert np.array_equal(kept, reduce_points_loop(points, 0.2, order))
    assert np.array_equal(kept[:500], reduce_points(near, 0.2, order[order < 500]))


def test_sparse_cloud_grows_the_cell_table():
    # one point per cell: more cells than the first table guess holds
    rng = np.random.default_rng(8)
    points = rng.random((3000, 3)) * 100.0
    order = visiting_order(len(points), 0)
    assert reduce_points(points, 0.2, order).all()
    points[1::2] = points[::2] + 0.05  # pairs: one of each is removed
    assert reduce_points(points, 0.2, order).sum() == 1500


def test_non_finite_is_a_clear_error():
    with pytest.raises(ValueError, match="finite"):
        reduce_points(np.array([[0, 0, np.nan]]), 0.2)


def test_dense_large_cloud_matches_loop():
    rng = np.random.default_rng(12)
    points = np.c_[rng.random((120_000, 2)) * 8.0, rng.normal(0, 0.02, 120_000)]  # ~ 80 neighbours each
    order = visiting_order(len(points), 0)
    assert np.array_equal(reduce_points(points, 0.2, order), reduce_points_loop(points, 0.2, order))
