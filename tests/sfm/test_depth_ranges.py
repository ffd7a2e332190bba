"""Each view's depth range from a model's sparse points (dmvsnet.sfm.depth_ranges)."""
import numpy as np

from dmvsnet.sfm.depth_ranges import RANGE_MIN_POINTS, range_points, view_depth_range


def points_and_visibility(near_points=24, far_points=300, seen_by_three=None):
    """A view at the origin looking along z: ``far_points`` at depths 500-700 seen by 3 views, and
    ``near_points`` at depth 12-16 seen by 2 (mismatches that triangulate near the cameras)."""
    rng = np.random.default_rng(0)
    far = np.column_stack([rng.uniform(-50, 50, (far_points, 2)), rng.uniform(500, 700, far_points)])
    near = np.column_stack([rng.uniform(-1, 1, (near_points, 2)), rng.uniform(12, 16, near_points)])
    points = np.vstack([far, near])
    vis = np.zeros((3, len(points)), bool)
    vis[:, :far_points] = True  # seen by all 3 views
    vis[:2, far_points:] = True  # seen by 2
    if seen_by_three is not None:
        vis[2, seen_by_three:far_points] = False
    return points, vis


def test_points_seen_twice_do_not_pull_the_range_to_the_cameras():
    points, vis = points_and_visibility()
    e = np.eye(4)
    lo_all, _ = view_depth_range(points, vis[0], e)
    lo, step = view_depth_range(points, range_points(vis, 0), e)
    assert lo_all < 0.75 * 16  # 24 of 324 points at 12-16 set the start from every point
    assert 0.75 * 500 <= lo <= 0.75 * 510 and lo + 191 * step >= 700  # from the far points
    assert range_points(vis, 0).sum() == 300


def test_a_view_with_few_points_seen_three_times_keeps_them_all():
    points, vis = points_and_visibility(seen_by_three=RANGE_MIN_POINTS - 1)
    assert (range_points(vis, 0) == vis[0]).all()
    points, vis = points_and_visibility(seen_by_three=RANGE_MIN_POINTS)
    assert range_points(vis, 0).sum() == RANGE_MIN_POINTS
