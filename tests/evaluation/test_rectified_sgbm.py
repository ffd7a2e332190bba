"""SGBM on a calibrated pair of any baseline direction: the depth it maps back onto the reference grid
is the plane's true depth, whichever side of the reference the source lies on."""
import cv2
import numpy as np
import pytest

from dmvsnet.evaluation.rectified_sgbm import relative_pose, sgbm_disparity, sgbm_view_depth

H, W = 240, 320
K = np.array([[400.0, 0, 160], [0, 400.0, 120], [0, 0, 1]])
NORMAL, OFFSET = np.array([0.15, -0.1, 1.0]) / np.linalg.norm([0.15, -0.1, 1.0]), 4.5  # n . X = d (world)


def rotation(rx: float, ry: float) -> np.ndarray:
    return cv2.Rodrigues(np.array([rx, ry, 0.0]))[0]


def extrinsic(rot: np.ndarray, centre) -> np.ndarray:
    e = np.eye(4)
    e[:3, :3] = rot
    e[:3, 3] = -rot @ np.asarray(centre, np.float64)
    return e


def render(e: np.ndarray, texture: np.ndarray):
    """The textured plane seen by a camera: image (H, W, 3) uint8 and depth (H, W)."""
    u, v = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    rays = e[:3, :3].T @ (np.linalg.inv(K) @ np.stack([u.ravel(), v.ravel(), np.ones(u.size)]))
    centre = -e[:3, :3].T @ e[:3, 3]
    t = (OFFSET - NORMAL @ centre) / (NORMAL @ rays)
    points = centre[:, None] + t * rays
    depth = (e[:3, :3] @ points + e[:3, 3:])[2].reshape(H, W)
    scale = texture.shape[0] / 8.0  # 8 scene units across the texture
    tx = ((points[0] + 4) * scale).reshape(H, W).astype(np.float32)
    ty = ((points[1] + 4) * scale).reshape(H, W).astype(np.float32)
    return cv2.remap(texture, tx, ty, cv2.INTER_LINEAR), depth


@pytest.fixture(scope="module")
def texture():
    rng = np.random.default_rng(3)
    noise = rng.integers(0, 256, (1024, 1024, 3), dtype=np.uint8)
    return cv2.GaussianBlur(noise, (0, 0), 1.2)


@pytest.mark.parametrize("centre", [(0.25, 0, 0), (-0.25, 0, 0), (0, 0.25, 0), (0, -0.25, 0), (0.2, 0.15, 0)],
                         ids=["right", "left", "below", "above", "diagonal"])
def test_depth_of_a_plane_from_any_side(texture, centre):
    ref_e = extrinsic(np.eye(3), (0, 0, 0))
    src_e = extrinsic(rotation(0.01, -0.02), centre)
    ref_img, truth = render(ref_e, texture)
    src_img, _ = render(src_e, texture)
    depth = sgbm_view_depth(ref_img, src_img, (K, ref_e), (K, src_e), (3.0, 7.0))
    assert depth.shape == (H, W) and depth.dtype == np.float32
    found = depth > 0
    assert found.mean() > 0.75  # (a border strip the source does not see is left empty)
    rel = np.abs(depth[found] - truth[found]) / truth[found]
    assert np.mean(rel < 0.02) > 0.95 and np.median(rel) < 0.01  # (about 0.15 px of disparity)
    signed = (depth[found] - truth[found]) / truth[found]
    assert abs(np.median(signed)) < 0.002  # no bias: a wrong scale or axis would show here


def test_relative_pose_maps_reference_points_into_the_source():
    ref_e = extrinsic(rotation(0.1, 0.2), (1, 2, 3))
    src_e = extrinsic(rotation(-0.3, 0.05), (0.5, 2.5, 2))
    r, t = relative_pose((K, ref_e), (K, src_e))
    world = np.array([0.3, -1.0, 9.0, 1.0])
    np.testing.assert_allclose(r @ (ref_e @ world)[:3] + t, (src_e @ world)[:3], atol=1e-12)


def test_disparity_misses_are_nan_and_the_range_rounds_up():
    rng = np.random.default_rng(0)
    left = cv2.GaussianBlur(rng.integers(0, 256, (64, 96), dtype=np.uint8), (0, 0), 1.0)
    right = np.roll(left, -7, axis=1)  # every pixel 7 px further left in the right view
    d = sgbm_disparity(left, right, 2, 20)  # 20 -> 32 disparities searched
    inner = d[8:-8, 40:-8]
    assert np.isnan(d[:, :10]).all()  # (no match can reach left of the search range's start)
    assert np.nanmedian(inner) == pytest.approx(7.0, abs=0.1)
    assert np.isfinite(inner).mean() > 0.9
    with pytest.raises(ValueError, match="differ in size"):
        sgbm_view_depth(np.zeros((8, 8, 3), np.uint8), np.zeros((8, 9, 3), np.uint8),
                        (K, np.eye(4)), (K, np.eye(4)), (1.0, 2.0))
    with pytest.raises(ValueError, match="uint8"):
        sgbm_view_depth(np.zeros((8, 8, 3), np.float32), np.zeros((8, 8, 3), np.float32),
                        (K, np.eye(4)), (K, np.eye(4)), (1.0, 2.0))
