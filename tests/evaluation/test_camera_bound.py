"""The depth a perfect matcher gets with given cameras (dmvsnet.evaluation.camera_bound)."""
import numpy as np
from scipy.spatial.transform import Rotation

from dmvsnet.evaluation.camera_bound import camera_limited_depth, project, triangulated_depth

K = np.array([[80.0, 0, 31.5], [0, 80.0, 23.5], [0, 0, 1]])


def extrinsic(rotation, centre):
    e = np.eye(4)
    e[:3, :3], e[:3, 3] = rotation, -rotation @ centre
    return e


REF = extrinsic(np.eye(3), np.zeros(3))
SRC = extrinsic(Rotation.from_euler("y", -3, degrees=True).as_matrix(), np.array([0.5, 0.1, 0.0]))


def depth_map():
    v, u = np.mgrid[0:48, 0:64]
    depth = 10.0 + 0.05 * u - 0.03 * v
    depth[:4, :4] = 0  # no depth there
    return depth


def test_the_true_cameras_give_the_true_depth():
    depth = depth_map()
    out = camera_limited_depth(depth, (K, REF), (K, SRC), (K, REF), (K, SRC))
    has = depth > 0
    np.testing.assert_allclose(out[has], depth[has], rtol=1e-9)
    assert np.isnan(out[~has]).all()


def test_cameras_moved_by_a_similarity_give_the_depth_times_its_scale():
    turn = Rotation.from_euler("xyz", [10, -20, 5], degrees=True).as_matrix()
    shift, scale = np.array([3.0, -1.0, 2.0]), 2.5

    def moved(e):  # the same cameras in a world x' = scale * turn x + shift
        centre = -e[:3, :3].T @ e[:3, 3]
        return extrinsic(e[:3, :3] @ turn.T, scale * turn @ centre + shift)

    depth = depth_map()
    out = camera_limited_depth(depth, (K, REF), (K, SRC), (K, moved(REF)), (K, moved(SRC)))
    has = depth > 0
    np.testing.assert_allclose(out[has] / depth[has], scale, rtol=1e-9)


def test_a_source_turned_by_a_tenth_of_a_degree_bends_the_depth():
    depth = depth_map()
    turned = extrinsic(Rotation.from_euler("y", -3.1, degrees=True).as_matrix(), np.array([0.5, 0.1, 0.0]))
    out = camera_limited_depth(depth, (K, REF), (K, SRC), (K, REF), (K, turned))
    ratio = out[depth > 0] / depth[depth > 0]
    assert np.ptp(ratio / np.median(ratio)) > 0.01  # no single scale maps it onto the truth


def test_parallel_rays_have_no_depth():
    u, v = np.array([10.0, 40.0]), np.array([20.0, 30.0])
    beside = extrinsic(np.eye(3), np.array([0.5, 0.0, 0.0]))
    assert np.isnan(triangulated_depth((K, REF), (K, beside), u, v, np.column_stack([u, v]))).all()
    far = np.linalg.solve(K, np.stack([u, v, np.ones(2)])).T * 1e4  # the pixels' points at depth 1e4
    seen = project((K, beside), far)
    np.testing.assert_allclose(triangulated_depth((K, REF), (K, beside), u, v, seen), 1e4, rtol=1e-6)
